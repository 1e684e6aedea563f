//! [`VoronoiRate`]: the paper's partition and navigation; the goal is the cell of the robot's
//! region with the best expected detection per unit of time, not the best map value wherever
//! it lies.
//!
//! For a cell `c` of robot `i`'s region the rate is `gain(c) / (travel(c) + overhead_i)`:
//! * `gain(c)`: the map mass a sensing pass at the centre of `c` would see, the disk sum of
//!   the map over the sensor's footprint (times `1 - beta`, the same factor for every cell of
//!   the region, so left out). With at-goal sensing that is exactly what the drive detects at
//!   its end; with swept sensing the drive also detects along the way, which the gain leaves
//!   out: a lower bound of the drive's detection that ranks goals by what they add at the end.
//! * `travel(c)`: the robot's distance to `c` in 4-connected steps through its own region (one
//!   breadth-first search from the robot's cell, [`crate::backend::Backend::region_distances`]),
//!   over `u_max`: an upper bound of the drive's length (the control law cuts diagonals).
//! * `overhead_i`: what a drive costs beyond its length at full speed, measured: the mean of
//!   the robot's own drives so far ([`crate::sim::RobotRecord::overhead`]), exponentially
//!   weighted (weight [`OVERHEAD_WEIGHT`] for the newest), one control step `dt` before the
//!   first drive ends.
//!
//! The per-cell work (the disk sums, the keys and the per-region arg-max) is the backend's
//! [`crate::backend::Backend::rate_goals`], in exact integers ([`crate::rate`]), so the CPU
//! and the GPU pick the same cell.

use super::{Arrival, Choice, PlanContext, Strategy};
use crate::error::Result;
use crate::rate::{RateRobots, DIST_SCALE};
use crate::sensing::radius2_fixed;

/// The weight of a robot's newest drive in its overhead estimate.
pub const OVERHEAD_WEIGHT: f64 = 0.25;

/// The goal of robot `i` is the cell of `D_i` of the best rate (module docs; ties: lowest cell
/// index).
#[derive(Clone, Debug, Default)]
pub struct VoronoiRate {
    /// Per robot id: the overhead estimate (`NaN`: no drive ended yet), kept as `f32` so that
    /// a checkpoint holds it exactly.
    overhead: Vec<f32>,
    dist: Vec<u32>,
    robots: RateRobots,
    best: Vec<Option<u32>>,
}

impl VoronoiRate {
    /// Robot `id`'s overhead estimate, in time units (`dt` before its first drive ends).
    pub fn overhead(&self, id: u32, dt: f64) -> f64 {
        match self.overhead.get(id as usize) {
            Some(o) if !o.is_nan() => *o as f64,
            _ => dt,
        }
    }
}

impl Strategy for VoronoiRate {
    fn name(&self) -> &str {
        super::BuiltIn::VoronoiRate.name()
    }

    fn bytes_per_cell(&self) -> u64 {
        // its distances, the CPU backend's copy of them and its prefix sums of the map
        crate::admission::BYTES_PER_STRATEGY_CELL + 12
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        self.overhead.resize(ctx.team.len(), f32::NAN); // one per robot id, in checkpoints too
        let homes: Vec<u32> = ctx.robots.iter().map(|r| r.home).collect();
        ctx.backend
            .region_distances(ctx.partition, &homes, &mut self.dist)?;
        let dt = ctx.params.dt;
        let (radius2, overhead): (Vec<u32>, Vec<u32>) = ctx
            .robots
            .iter()
            .map(|r| {
                let t = &ctx.team[r.id as usize];
                let steps = self.overhead(r.id, dt) * t.u_max * DIST_SCALE as f64;
                (
                    radius2_fixed(t.sensing_radius),
                    steps.round().clamp(1.0, u32::MAX as f64) as u32,
                )
            })
            .unzip();
        self.robots = RateRobots { radius2, overhead };
        ctx.backend
            .rate_goals(ctx.partition, &self.robots, &mut self.best)?;
        let (partition, best) = (ctx.partition, &self.best);
        Ok(ctx.first_reachable(
            |i| (partition, i),
            |i, _, _, _| best[i].map_or_else(Vec::new, |c| vec![c]).into(),
        ))
    }

    fn finish(&mut self, arrivals: &[Arrival]) {
        for a in arrivals {
            let Some(o) = a.overhead else { continue };
            let k = a.id as usize;
            if self.overhead.len() <= k {
                self.overhead.resize(k + 1, f32::NAN);
            }
            let old = self.overhead[k];
            let new = if old.is_nan() {
                o
            } else {
                (1.0 - OVERHEAD_WEIGHT) * old as f64 + OVERHEAD_WEIGHT * o
            };
            self.overhead[k] = new as f32;
        }
    }

    fn progress(&self) -> Vec<u32> {
        self.overhead.iter().map(|o| o.to_bits()).collect()
    }

    fn restore(&mut self, progress: &[u32]) {
        self.overhead = progress.iter().map(|&b| f32::from_bits(b)).collect();
    }
}
