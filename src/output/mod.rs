//! Results on disk: `metrics.json` (summary), `metrics.jsonl` (one record per iteration),
//! `trajectories.csv`, `.npy` arrays and PNG figures; `podsearch compare`'s tables and figure
//! ([`compare`]). Kept out of the core: the simulation
//! never calls into this module. Final files are written atomically ([`write_atomic`]).

pub mod anim;
pub mod compare;
pub mod figures;
pub mod run;

use crate::backend::BackendInfo;
use crate::error::{Error, Result};
use crate::scenario::{Failure, SearchParams, TeamParams};
use crate::sim::StageSeconds;
use std::io::Write;
use std::path::Path;

/// The median of each stage's wall time over `seconds` (one entry per iteration).
pub fn stage_medians(seconds: &[StageSeconds]) -> StageSeconds {
    let med = |f: fn(&StageSeconds) -> f64| -> f64 {
        let mut v: Vec<f64> = seconds.iter().map(f).collect();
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
        motion: med(|s| s.motion),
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
    /// How the targets move (`[pod.motion]`; absent when they stay put).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion: Option<&'a crate::motion::MotionModel>,
    /// POD mass at the start.
    pub initial_mass: f64,
    /// Search time at the end (the sum of the iterations' `time`).
    pub search_time: f64,
    /// Per-stage medians over the iterations (seconds).
    pub stage_median_seconds: StageSeconds,
    /// Wall seconds of the whole run (of this invocation, when resumed).
    pub total_seconds: f64,
    /// Iterations done.
    pub iterations_done: u32,
    /// Iterations asked for.
    pub iterations_planned: usize,
    /// Detected fraction at the end.
    pub detected_fraction: f64,
    /// True when the run was stopped by a signal before its last iteration.
    pub interrupted: bool,
    /// Where the per-iteration records are (`metrics.jsonl`, one JSON object a line).
    pub records: &'a str,
    /// How the robots chose their goals.
    pub strategy: crate::strategy::Strategy,
    /// The hidden targets (`--targets`): cell, and the search time and iteration that
    /// detected each (`null`: not detected).
    pub hidden_targets: &'a [crate::targets::HiddenTarget],
}

/// Writes `bytes` to `path` atomically: into a temporary file beside it, flushed and synced,
/// then renamed over `path` (a reader never sees a half-written file; a full disk is an error
/// naming the file, and the old file, if any, stays).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = partial_path(path);
    let io = |e| Error::io(path, e);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// The temporary name [`write_atomic`] uses for `path`: `NAME.partial.EXT` (the extension
/// kept, for writers that pick the format by it).
pub fn partial_path(path: &Path) -> std::path::PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy())
        .unwrap_or_default();
    match path.extension() {
        Some(ext) => path.with_file_name(format!("{stem}.partial.{}", ext.to_string_lossy())),
        None => path.with_file_name(format!("{stem}.partial")),
    }
}

/// Runs `draw` on the temporary path of `path`, then renames the result over `path`
/// (figures are written by libraries that take a path).
pub fn with_atomic_path(path: &Path, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = partial_path(path);
    let r = draw(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut bytes =
        serde_json::to_vec_pretty(value).map_err(|e| Error::format(path, e.to_string()))?;
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}

/// A `.npy` file's bytes (C order, little-endian) for `data` of `shape`.
pub fn npy_bytes<T: npyz::AutoSerialize + Copy>(shape: &[usize], data: &[T]) -> Vec<u8> {
    use npyz::WriterBuilder;
    let shape: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = npyz::WriteOptions::<T>::new()
            .default_dtype()
            .shape(&shape)
            .writer(&mut buf)
            .begin_nd()
            .expect("writing to memory");
        w.extend(data.iter().copied()).expect("writing to memory");
        w.finish().expect("writing to memory");
    }
    buf.into_inner()
}

/// Writes a `.npy` array atomically.
pub fn write_npy<T: npyz::AutoSerialize + Copy>(
    path: &Path,
    shape: &[usize],
    data: &[T],
) -> Result<()> {
    write_atomic(path, &npy_bytes(shape, data))
}
