//! [`Lawnmower`]: an exhaustive sweep; each robot mows its own initial Voronoi cell along
//! boustrophedon lanes.

use super::{Arrival, Choice, PlanContext, Strategy};
use crate::error::Result;
use crate::grid::to_fixed;
use crate::sim::Robot;
use crate::voronoi::{self, LabelField};

/// Each robot walks the waypoints of its initial Voronoi cell ([`lawnmower_waypoints`]) in
/// order, starting each iteration at the first waypoint it has not reached.
#[derive(Clone, Debug, Default)]
pub struct Lawnmower {
    /// The initial partition and each robot id's waypoints, made on first use.
    fixed: Option<(LabelField, Vec<Vec<u32>>)>,
    /// Per robot id: the index of its next waypoint.
    progress: Vec<u32>,
    /// Per active robot: the index of the waypoint it went for in the last plan.
    waypoint: Vec<Option<u32>>,
}

impl Strategy for Lawnmower {
    fn name(&self) -> &str {
        super::BuiltIn::Lawnmower.name()
    }

    fn region<'a>(
        &'a self,
        partition: &'a LabelField,
        robot: &Robot,
        i: usize,
    ) -> (&'a LabelField, usize) {
        match &self.fixed {
            Some((labels, _)) => (labels, robot.id as usize),
            None => (partition, i),
        }
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        let (grid, initial, team) = (ctx.grid, ctx.initial, ctx.team);
        let (labels, lanes) = &*self.fixed.get_or_insert_with(|| {
            let sites: Vec<[i32; 2]> = initial.iter().map(|r| to_fixed(r.position)).collect();
            let homes: Vec<u32> = initial.iter().map(|r| r.home).collect();
            let mut labels = LabelField::default();
            voronoi::compute_labels(grid, &sites, &homes, &mut labels);
            let lanes = (0..sites.len())
                .map(|id| lawnmower_waypoints(&labels, id, team[id].sensing_radius))
                .collect();
            (labels, lanes)
        });
        self.progress.resize(initial.len(), 0);
        let (robots, progress) = (ctx.robots, &self.progress);
        let start = |i: usize| {
            let id = robots[i].id as usize;
            let n = lanes[id].len().max(1);
            progress[id] as usize % n
        };
        let choices = ctx.first_reachable(
            |i| (labels, robots[i].id as usize),
            |i, _, _, _| {
                let lane = &lanes[robots[i].id as usize];
                let k = start(i);
                lane[k..]
                    .iter()
                    .chain(&lane[..k])
                    .copied()
                    .collect::<Vec<u32>>()
                    .into()
            },
        );
        self.waypoint = choices
            .iter()
            .enumerate()
            .map(|(i, c)| {
                c.map(|c| {
                    let len = lanes[robots[i].id as usize].len();
                    ((start(i) + c.rank) % len) as u32
                })
            })
            .collect();
        Ok(choices)
    }

    fn finish(&mut self, arrivals: &[Arrival]) {
        let Some((_, lanes)) = &self.fixed else {
            return;
        };
        for (a, k) in arrivals.iter().zip(&self.waypoint) {
            if let (Some(k), true) = (k, a.reached) {
                let id = a.id as usize;
                let len = lanes[id].len().max(1) as u32;
                self.progress[id] = (k + 1) % len;
            }
        }
    }

    fn progress(&self) -> Vec<u32> {
        self.progress.clone()
    }

    fn restore(&mut self, progress: &[u32]) {
        self.progress = progress.to_vec();
    }
}

/// [`Lawnmower`]: the boustrophedon waypoints of `D_me` for a sensor of radius
/// `radius`: lanes are rows `2R` apart (at least one row) starting `R` below the top of the
/// region's box, the last row added when the lanes would leave it unswept; lanes alternate
/// direction (left to right first) and along each lane every run of consecutive own cells
/// gives waypoints `max(1, floor(2R))` cells apart from its first cell to its last (so that a
/// robot that senses only where it stops, [`crate::sensing::SensingMode::AtGoal`], still
/// covers the lane).
pub fn lawnmower_waypoints(labels: &LabelField, me: usize, radius: f64) -> Vec<u32> {
    let bx = labels.boxes[me];
    let mut out = Vec::new();
    if bx.is_empty() {
        return out;
    }
    let w = labels.width;
    let spacing = (2.0 * radius).max(1.0);
    let stride = spacing.floor() as usize;
    let mut rows = Vec::new();
    let height = (bx.r1 - bx.r0 + 1) as f64;
    let mut y = radius.min(height - 0.5).max(0.5);
    while y < height {
        let r = bx.r0 as usize + y.floor() as usize;
        if rows.last() != Some(&r) {
            rows.push(r);
        }
        y += spacing;
    }
    let last = bx.r1 as usize;
    if (rows.last().copied().unwrap_or(0) as f64 + 0.5 + radius) < (last + 1) as f64
        && rows.last() != Some(&last)
    {
        rows.push(last);
    }
    for (k, &r) in rows.iter().enumerate() {
        let mut runs: Vec<(usize, usize)> = Vec::new();
        let mut start: Option<usize> = None;
        for c in bx.c0 as usize..=bx.c1 as usize + 1 {
            let own = c <= bx.c1 as usize && labels.label[r * w + c] == me as i32;
            match (own, start) {
                (true, None) => start = Some(c),
                (false, Some(s)) => {
                    runs.push((s, c - 1));
                    start = None;
                }
                _ => {}
            }
        }
        let reverse = k % 2 == 1;
        if reverse {
            runs.reverse();
        }
        for (a, b) in runs {
            let mut cols: Vec<usize> = (a..=b).step_by(stride).collect();
            if cols.last() != Some(&b) {
                cols.push(b);
            }
            if reverse {
                cols.reverse();
            }
            out.extend(cols.into_iter().map(|c| (r * w + c) as u32));
        }
    }
    out
}
