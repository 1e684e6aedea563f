//! Paths a planner's own robots drove ([`Simulation::observe`]): checked against the grid,
//! their region and the obstacles, taken as the iteration's paths.
//!
//! A path crosses an obstacle when one of its straight segments runs through the inside of a
//! blocked cell, corners included (a segment from one free cell to another diagonally through
//! a blocked cell's corner region counts when it passes through that cell's inside); running
//! along an obstacle's boundary, or touching a corner, does not. A point within
//! [`EDGE_EPS`] of a grid line counts as on it.

use super::{PathFlags, Simulation};
use crate::control;
use crate::error::{Error, Result};
use crate::grid::{cell_centre, Grid};

/// How close (in cells) to a grid line a point counts as on it.
pub const EDGE_EPS: f64 = 1e-9;

impl Simulation {
    /// Refuses, before anything changes, observed `paths` of the wrong number, with a point
    /// off the grid or not finite, or that end strictly inside an obstacle cell.
    pub(crate) fn check_observed(&self, paths: &[Vec<[f64; 2]>]) -> Result<()> {
        use crate::scenario::input::num;
        let n = self.state.robots.len();
        if paths.len() != n {
            return Err(Error::Usage(format!(
                "observe: {} paths for {n} active robots",
                paths.len()
            )));
        }
        let grid = &self.config.grid;
        let (w, h) = (grid.width as f64, grid.height as f64);
        for (i, path) in paths.iter().enumerate() {
            let id = self.state.robots[i].id;
            if let Some(p) = path.iter().find(|p| {
                !(p[0].is_finite()
                    && p[1].is_finite()
                    && p[0] >= 0.0
                    && p[1] >= 0.0
                    && p[0] <= w
                    && p[1] <= h)
            }) {
                return Err(Error::Usage(format!(
                    "observe: path of robot {i} (id {id}) leaves the {w} x {h} grid at ({}, {})",
                    num(p[0]),
                    num(p[1])
                )));
            }
            if let Some(end) = path.last().filter(|&&p| inside_obstacle(grid, p)) {
                return Err(Error::Usage(format!(
                    "observe: path of robot {i} (id {id}) ends inside an obstacle at ({}, {}); a robot cannot stand there",
                    num(end[0]),
                    num(end[1])
                )));
            }
        }
        Ok(())
    }

    /// Takes checked observed `paths` as the iteration's tracks and paths, with each robot's
    /// outcome, flags and next home cell; returns the iteration's time (the longest
    /// `length / u_max`).
    pub(crate) fn take_observed(&mut self, paths: &[Vec<[f64; 2]>]) -> f64 {
        let n = self.state.robots.len();
        let width = self.config.grid.width;
        self.size_path_buffers(n);
        self.work.flags.clear();
        let mut elapsed: f64 = 0.0;
        for (i, path) in paths.iter().enumerate() {
            let r = self.state.robots[i];
            let work = &mut self.work;
            let track = &mut work.tracks[i];
            track.clear();
            track.push(r.position);
            track.extend(path.iter().copied().skip_while(|&p| p == r.position));
            if track.len() == 1 {
                track.push(r.position);
            }
            work.paths[i].clone_from(track);
            let end = *track.last().expect("two points");
            let centre = work.cells[i].map(|c| cell_centre(c as usize, width));
            let reached = centre.is_some_and(|t| {
                ((t[0] - end[0]).powi(2) + (t[1] - end[1]).powi(2)).sqrt()
                    <= self.config.params.goal_tolerance
            });
            work.outcomes[i] = control::DriveOutcome {
                steps: (track.len() - 1) as u32,
                reached,
            };
            let u = self.config.team[r.id as usize].u_max;
            elapsed = elapsed.max(path_length(track) / u);
            let grid = &self.config.grid;
            let (region, me) = self.strategy.region(&work.labels, &r, i);
            let labels = &region.label;
            let left = track
                .iter()
                .any(|&p| !in_closed_cells(grid, p, |c| labels[c] == me as i32));
            let in_obstacle = track.windows(2).any(|s| crosses_obstacle(grid, s[0], s[1]));
            work.flags.push(PathFlags {
                left_region: left,
                in_obstacle,
            });
            work.next_homes[i] = home_cell(grid, labels, me as i32, end, r.home);
        }
        // at least one control step, as an iteration the simulation drives (crate::bound)
        elapsed.max(self.config.params.dt)
    }
}

/// The cells (row-major indices) whose closed squares hold `p`, within [`EDGE_EPS`] of their
/// sides: one to four cells, in row, column order (a cell may repeat where `p` is mid-edge).
fn closed_cells(grid: &Grid, p: [f64; 2]) -> impl Iterator<Item = usize> + '_ {
    let ys = [(p[1] - EDGE_EPS).floor(), (p[1] + EDGE_EPS).floor()];
    let xs = [(p[0] - EDGE_EPS).floor(), (p[0] + EDGE_EPS).floor()];
    ys.into_iter()
        .flat_map(move |y| xs.into_iter().map(move |x| (x, y)))
        .filter(|&(x, y)| {
            x >= 0.0 && y >= 0.0 && (x as usize) < grid.width && (y as usize) < grid.height
        })
        .map(|(x, y)| y as usize * grid.width + x as usize)
}

/// True when `p` lies in the closed square of a cell `c` with `own(c)`.
fn in_closed_cells(grid: &Grid, p: [f64; 2], own: impl Fn(usize) -> bool) -> bool {
    closed_cells(grid, p).any(own)
}

/// The blocked cell whose inside holds `p` (farther than [`EDGE_EPS`] from its sides), if any.
fn inside_obstacle(grid: &Grid, p: [f64; 2]) -> bool {
    let on_line = |v: f64| (v - v.round()).abs() <= EDGE_EPS;
    if on_line(p[0]) || on_line(p[1]) {
        return false;
    }
    let (x, y) = (p[0].floor(), p[1].floor());
    x >= 0.0
        && y >= 0.0
        && (x as usize) < grid.width
        && (y as usize) < grid.height
        && grid.blocked[y as usize * grid.width + x as usize]
}

/// True when the segment `a`-`b` runs through the inside of a blocked cell: it is cut where it
/// crosses grid lines, and each piece's midpoint tells the cell the piece lies in (a piece on a
/// grid line lies in no cell's inside).
pub(crate) fn crosses_obstacle(grid: &Grid, a: [f64; 2], b: [f64; 2]) -> bool {
    let mut ts = vec![0.0, 1.0];
    for axis in 0..2 {
        let (p, q) = (a[axis], b[axis]);
        if p == q {
            continue;
        }
        let (lo, hi) = (p.min(q).ceil() as i64, p.max(q).floor() as i64);
        for k in lo..=hi {
            let t = (k as f64 - p) / (q - p);
            if t > 0.0 && t < 1.0 {
                ts.push(t);
            }
        }
    }
    ts.sort_by(f64::total_cmp);
    ts.windows(2).filter(|t| t[1] > t[0]).any(|t| {
        let m = 0.5 * (t[0] + t[1]);
        inside_obstacle(grid, [a[0] + m * (b[0] - a[0]), a[1] + m * (b[1] - a[1])])
    })
}

/// The home cell of a robot that ended at `p`: its old home if that holds `p`, else a free
/// cell of its own region holding `p`, else any free cell holding `p`, else the old home.
fn home_cell(grid: &Grid, labels: &[i32], me: i32, p: [f64; 2], old: u32) -> u32 {
    let cells: Vec<usize> = closed_cells(grid, p).collect();
    if cells.contains(&(old as usize)) {
        return old;
    }
    let free = || cells.iter().copied().filter(|&c| !grid.blocked[c]);
    free()
        .find(|&c| labels[c] == me)
        .or_else(|| free().next())
        .map_or(old, |c| c as u32)
}

/// The length of a polyline.
pub fn path_length(points: &[[f64; 2]]) -> f64 {
    points
        .windows(2)
        .map(|p| ((p[1][0] - p[0][0]).powi(2) + (p[1][1] - p[0][1]).powi(2)).sqrt())
        .sum()
}
