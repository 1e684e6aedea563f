//! Results on disk: `metrics.json`, `trajectories.csv`, `.npy` arrays and PNG figures.
//! Kept out of the core: the simulation never calls into this module.

pub mod anim;
pub mod figures;
pub mod run;

use crate::backend::BackendInfo;
use crate::error::{Error, Result};
use crate::scenario::maps::RosMapInfo;
use crate::scenario::{Failure, SearchParams, TeamParams};
use crate::sim::{IterationRecord, StageSeconds};
use std::io::Write;
use std::path::Path;

/// The median of each stage's wall time over `records` (seconds).
pub fn stage_medians(records: &[IterationRecord]) -> StageSeconds {
    let med = |f: fn(&StageSeconds) -> f64| -> f64 {
        let mut v: Vec<f64> = records.iter().map(|r| f(&r.seconds)).collect();
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    StageSeconds {
        labels: med(|s| s.labels),
        sampling: med(|s| s.sampling),
        navfn: med(|s| s.navfn),
        control: med(|s| s.control),
        sensing: med(|s| s.sensing),
        total: med(|s| s.total),
    }
}

/// The content of `metrics.json`.
#[derive(serde::Serialize)]
pub struct Metrics<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Grid width.
    pub width: usize,
    /// Grid height.
    pub height: usize,
    /// Free cells.
    pub free_cells: usize,
    /// Robots at the start.
    pub robots: usize,
    /// The backend and its adapter.
    pub backend: BackendInfo,
    /// The parameters used.
    pub params: &'a SearchParams,
    /// Per-robot overrides of the parameters.
    pub team: &'a TeamParams,
    /// Robot failures.
    pub failures: &'a [Failure],
    /// POD mass at the start.
    pub initial_mass: f64,
    /// Search time at the end (the sum of the iterations' `time`).
    pub search_time: f64,
    /// Per-stage medians over the iterations (seconds).
    pub stage_median_seconds: StageSeconds,
    /// Wall seconds of the whole run.
    pub total_seconds: f64,
    /// Per iteration.
    pub iterations: &'a [IterationRecord],
}

/// Writes `value` as pretty JSON.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    serde_json::to_writer_pretty(std::io::BufWriter::new(f), value)
        .map_err(|e| Error::format(path, e.to_string()))
}

/// One row of `trajectories.csv`: iteration, step, robot id, position, time.
pub type TrajectoryRow = (u32, usize, u32, [f64; 2], f64);

/// Writes `iteration,step,robot,x,y,time` rows (step 0 is the start of the iteration; `x`,
/// `y` in cells; `time` is the search time at that step, `dt` per step). With `ros` (a ROS
/// map's placement and the grid's height) two more columns `x_m,y_m` give the position in the
/// map's world frame, metres.
pub fn write_trajectories(
    path: &Path,
    rows: &[TrajectoryRow],
    ros: Option<(&RosMapInfo, usize)>,
) -> Result<()> {
    let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    let io = |e| Error::io(path, e);
    if ros.is_some() {
        writeln!(w, "iteration,step,robot,x,y,time,x_m,y_m").map_err(io)?;
    } else {
        writeln!(w, "iteration,step,robot,x,y,time").map_err(io)?;
    }
    for (it, step, robot, p, t) in rows {
        write!(w, "{it},{step},{robot},{},{},{t}", p[0], p[1]).map_err(io)?;
        if let Some((r, h)) = ros {
            let m = r.to_world(h, p[0], p[1]);
            write!(w, ",{},{}", m[0], m[1]).map_err(io)?;
        }
        writeln!(w).map_err(io)?;
    }
    w.flush().map_err(io)
}
