//! [`Lawnmower`]: an exhaustive sweep; each robot mows its own initial Voronoi cell along
//! boustrophedon strips that cover every free cell of it, the strips of most prior mass first.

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
    /// Per robot id: the index of the waypoint it went for when it last planned.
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
        let pod = ctx.prior;
        let (labels, lanes) = &*self.fixed.get_or_insert_with(|| {
            let sites: Vec<[i32; 2]> = initial.iter().map(|r| to_fixed(r.position)).collect();
            let homes: Vec<u32> = initial.iter().map(|r| r.home).collect();
            let mut labels = LabelField::default();
            voronoi::compute_labels(grid, &sites, &homes, &mut labels);
            let lanes = (0..sites.len())
                .map(|id| lawnmower_waypoints(&labels, id, team[id].sensing_radius, pod))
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
        // the waypoint each robot that planned now goes for, by id (a robot under way in
        // asynchronous execution keeps the one it planned)
        self.waypoint.resize(initial.len(), None);
        for (i, c) in choices.iter().enumerate() {
            if ctx.replan[i] {
                let lane = lanes[robots[i].id as usize].len();
                self.waypoint[robots[i].id as usize] =
                    c.map(|c| ((start(i) + c.rank) % lane) as u32);
            }
        }
        Ok(choices)
    }

    fn finish(&mut self, arrivals: &[Arrival]) {
        let Some((_, lanes)) = &self.fixed else {
            return;
        };
        for a in arrivals {
            let k = self.waypoint.get(a.id as usize).copied().flatten();
            if let (Some(k), true) = (k, a.reached) {
                let id = a.id as usize;
                let len = lanes[id].len().max(1) as u32;
                self.progress[id] = (k + 1) % len;
            }
        }
    }

    /// `[u32::MAX, n, next waypoint per robot id (n), waypoint under way + 1 per robot id (n;
    /// 0: none)]`: the drives under way of asynchronous execution finish their waypoint after
    /// a resume. (A list without the leading `u32::MAX` is the next waypoints alone.)
    fn progress(&self) -> Vec<u32> {
        let n = self.progress.len();
        let mut out = vec![u32::MAX, n as u32];
        out.extend_from_slice(&self.progress);
        out.extend(
            (0..n).map(|id| match self.waypoint.get(id).copied().flatten() {
                Some(k) => k.saturating_add(1),
                None => 0,
            }),
        );
        out
    }

    fn restore(&mut self, progress: &[u32]) {
        match progress {
            [u32::MAX, n, rest @ ..] if rest.len() == 2 * *n as usize => {
                let (next, under_way) = rest.split_at(*n as usize);
                self.progress = next.to_vec();
                self.waypoint = under_way.iter().map(|&k| k.checked_sub(1)).collect();
            }
            _ => self.progress = progress.to_vec(),
        }
    }
}

/// The half-sizes `(rows, cols)` of the largest block of cells a sensor of radius `radius`
/// at a cell centre covers whole: the cells `(dr, dc)` with `|dr| <= a`, `|dc| <= b` all lie
/// within the radius (the sensing test, in fixed point: `256^2 (dr^2 + dc^2) <=
/// radius2_fixed(R)`), of most cells, then fewer rows.
fn block(radius: f64) -> (usize, usize) {
    let r2 = crate::sensing::radius2_fixed(radius) as u64;
    let within = |dr: usize, dc: usize| 65536 * (dr * dr + dc * dc) as u64 <= r2;
    let mut best = (0, 0);
    let lim = radius.max(0.0).ceil() as usize + 1;
    for a in 0..=lim {
        for b in 0..=lim {
            let area = (2 * a + 1) * (2 * b + 1);
            let best_area = (2 * best.0 + 1) * (2 * best.1 + 1);
            if within(a, b) && (area > best_area || (area == best_area && a < best.0)) {
                best = (a, b);
            }
        }
    }
    best
}

/// [`Lawnmower`]: the waypoints (cells) of `D_me` for a sensor of radius `radius` that sense
/// every cell of `D_me` when the robot stops at each ([`crate::sensing::SensingMode::AtGoal`];
/// a swept path through them senses more). The region's box is cut into strips of `2a + 1`
/// rows, `(a, b)` the largest block a sensor covers whole (`block`); in each strip's middle
/// row every run of own cells gets waypoints `2b + 1` cells apart, from its first cell to its
/// last. Cells that no waypoint covers (beside obstacles and the region's border) become
/// waypoints themselves, in their strip. Strips are visited in decreasing prior mass `pod`
/// (ties: top first), alternating direction (left to right first).
pub fn lawnmower_waypoints(labels: &LabelField, me: usize, radius: f64, pod: &[f32]) -> Vec<u32> {
    let bx = labels.boxes[me];
    if bx.is_empty() {
        return Vec::new();
    }
    let w = labels.width;
    let (a, b) = block(radius);
    let (rows, step) = (2 * a + 1, 2 * b + 1);
    let (r0, r1, c0, c1) = (
        bx.r0 as usize,
        bx.r1 as usize,
        bx.c0 as usize,
        bx.c1 as usize,
    );
    let own = |r: usize, c: usize| labels.label[r * w + c] == me as i32;
    let strips = (r1 - r0) / rows + 1;
    // per strip: its waypoints (row, col)
    let mut points: Vec<Vec<(usize, usize)>> = vec![Vec::new(); strips];
    for (k, strip) in points.iter_mut().enumerate() {
        let r = (r0 + k * rows + a).min(r1);
        let mut c = c0;
        while c <= c1 {
            if !own(r, c) {
                c += 1;
                continue;
            }
            let start = c;
            while c <= c1 && own(r, c) {
                c += 1;
            }
            let end = c - 1;
            let mut cols: Vec<usize> = (start..=end).step_by(step).collect();
            if cols.last() != Some(&end) {
                cols.push(end);
            }
            strip.extend(cols.into_iter().map(|col| (r, col)));
        }
    }
    // the cells no waypoint covers become waypoints (row-major: each then covers what it can)
    let r2 = crate::sensing::radius2_fixed(radius) as i64;
    let reach = radius.max(0.0).ceil() as i64;
    let (bw, bh) = (c1 - c0 + 1, r1 - r0 + 1);
    let mut covered = vec![false; bw * bh];
    let cover = |covered: &mut Vec<bool>, (r, c): (usize, usize)| {
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                if rr < r0 as i64 || rr > r1 as i64 || cc < c0 as i64 || cc > c1 as i64 {
                    continue;
                }
                if 65536 * (dr * dr + dc * dc) <= r2 {
                    covered[(rr as usize - r0) * bw + (cc as usize - c0)] = true;
                }
            }
        }
    };
    for p in points.iter().flatten() {
        cover(&mut covered, *p);
    }
    for r in r0..=r1 {
        for c in c0..=c1 {
            if own(r, c) && !covered[(r - r0) * bw + (c - c0)] {
                cover(&mut covered, (r, c));
                points[(r - r0) / rows].push((r, c));
            }
        }
    }
    // strips by decreasing prior mass, alternating direction
    let mass = |k: usize| -> f64 {
        let (ra, rb) = (r0 + k * rows, (r0 + (k + 1) * rows - 1).min(r1));
        (ra..=rb)
            .flat_map(|r| (c0..=c1).map(move |c| (r, c)))
            .filter(|&(r, c)| own(r, c))
            .map(|(r, c)| pod.get(r * w + c).copied().unwrap_or(0.0) as f64)
            .sum()
    };
    let mut order: Vec<(usize, f64)> = (0..strips).map(|k| (k, mass(k))).collect();
    order.sort_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
    let mut out = Vec::new();
    for (n, &(k, _)) in order.iter().enumerate() {
        let strip = &mut points[k];
        strip.sort_by_key(|&(r, c)| (c, r));
        if n % 2 == 1 {
            strip.reverse();
        }
        out.extend(strip.iter().map(|&(r, c)| (r * w + c) as u32));
    }
    out
}
