//! The application side (cargo feature `cli`, on by default): what the `podsearch` command
//! line does with the library. Run directories with their lock, checkpoint and streams
//! ([`run`]); strategy sweeps, their rows, statistics, shards and merge ([`sweep`]) and their
//! directory, tables and figure ([`compare`]); figures ([`figures`]) and the animation
//! ([`anim`]). Results on disk: `metrics.json` (summary), `metrics.jsonl` (one record per
//! iteration), `trajectories.csv`, `.npy` arrays and PNG figures. The core never calls into
//! this module; a planner that embeds the library builds without it
//! (`default-features = false`). Final files are written atomically ([`write_atomic`]).
//!
//! # What an output path may be
//! Every file podsearch writes goes through [`check_target`] first (from [`write_atomic`],
//! [`with_atomic_path`] and the run's appended streams), so no command can replace what is not
//! its own:
//! * a path that does not exist, or names a regular file, is written (a regular file is
//!   replaced atomically);
//! * a path that exists and is anything else (a character or block device such as
//!   `/dev/null`, a FIFO, a socket, a directory) is refused, and so is a **symbolic link**,
//!   whatever it points to: podsearch replaces no link and writes through none (write to the
//!   file the link names instead);
//! * a file the same process has read as input (the scenario, its map, POD or current field,
//!   a shard's table; [`crate::scenario::input::is_input`], by device and inode, so another
//!   name or a hard link is caught too) is refused.
//!
//! The refusal is [`Error::Output`], one line naming the path and the reason; nothing is
//! written.

pub mod anim;
pub mod compare;
pub mod figures;
pub mod run;
pub mod sensitivity;
#[cfg(feature = "zenoh")]
pub mod swarm;
pub mod sweep;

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
    pub strategy: &'a str,
    /// The hidden targets (`--targets`): cell, and the search time and iteration that
    /// detected each (`null`: not detected).
    pub hidden_targets: &'a [crate::targets::HiddenTarget],
    /// The share of robot-time spent driving towards a goal.
    pub utilisation: f64,
    /// The median overhead of a drive to a goal (time beyond its length at full speed), over
    /// every drive that ended (`goals_ended`), cut off or not.
    pub goal_overhead_median: Option<f64>,
    /// Drives to a goal that ended.
    pub goals_ended: u64,
    /// How many of them reached their goal (the rest were cut off by `max_control_steps`).
    pub goals_reached: u64,
    /// Decentralized runs: the messages and the agents' maps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub comm: Option<run::comm::CommSummary>,
}

/// What a file that is not a regular file is, in words.
fn kind_of(ft: &std::fs::FileType) -> &'static str {
    crate::scenario::input::describe(ft)
}

/// Checks that `path` may be written (see the module documentation): it does not exist, or
/// it is a regular file (not a link) that this process did not read as input.
pub fn check_target(path: &Path) -> Result<()> {
    let md = match std::fs::symlink_metadata(path) {
        Ok(md) => md,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io(path, e)),
    };
    let refuse = |message: String| {
        Err(Error::Output {
            path: path.to_path_buf(),
            message,
        })
    };
    if !md.file_type().is_file() {
        return refuse(format!(
            "exists and is {}; podsearch only writes regular files and replaces nothing else: choose another output path",
            kind_of(&md.file_type())
        ));
    }
    refuse_input(path)
}

/// Refuses `path` when it is (or, for a link, leads to) a file this process read as input.
pub(crate) fn refuse_input(path: &Path) -> Result<()> {
    match crate::scenario::input::is_input(path) {
        Some(read) => Err(Error::Output {
            path: path.to_path_buf(),
            message: format!(
                "is an input of this command (read as {}); podsearch never overwrites its inputs: choose another output path",
                crate::scenario::input::quote(&read.to_string_lossy())
            ),
        }),
        None => Ok(()),
    }
}

/// Creates the output directory `dir` and its parents, refusing a path that exists and is not
/// a directory (after links) with [`Error::Output`].
pub fn create_dir(dir: &Path) -> Result<()> {
    if let Ok(md) = std::fs::metadata(dir) {
        if !md.is_dir() {
            return Err(Error::Output {
                path: dir.to_path_buf(),
                message: "exists and is not a directory; podsearch writes its results into a directory here: choose a new or empty one".into(),
            });
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Creates (or truncates) `path` for writing, refusing a `path` that is not a regular file
/// and never following a link there.
fn open_truncated(path: &Path) -> std::io::Result<std::fs::File> {
    if let Ok(md) = std::fs::symlink_metadata(path) {
        if !md.file_type().is_file() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                format!(
                    "the temporary file {} exists and is {}",
                    path.display(),
                    kind_of(&md.file_type())
                ),
            ));
        }
    }
    let mut opts = std::fs::OpenOptions::new();
    opts.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    opts.open(path)
}

/// Creates `path` for writing from the start (a stream appended to as a run goes), after
/// [`check_target`].
pub fn create_file(path: &Path) -> Result<std::fs::File> {
    check_target(path)?;
    open_truncated(path).map_err(|e| Error::io(path, e))
}

/// Writes `bytes` to `path` atomically: into a new temporary file beside it
/// (`reserve_temporary`: created exclusively), flushed and synced, then renamed over `path` (a reader never sees a
/// half-written file; a full disk is an error naming the file, and the old file, if any,
/// stays). `path` must pass [`check_target`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    check_target(path)?;
    let (tmp, mut f) = reserve_temporary(path)?;
    let result = (|| {
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| Error::io(path, e))
}

/// Creates a new temporary file beside `path` for an atomic write: `NAME.partial-PID-N.EXT`
/// (this process's id, the first free `N`, the extension kept for writers that pick the
/// format by it). It is created exclusively (`O_EXCL`: never an existing file, never through a
/// link), so no file already there, a user's or an interrupted run's, is truncated or
/// replaced.
fn reserve_temporary(path: &Path) -> Result<(std::path::PathBuf, std::fs::File)> {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy())
        .unwrap_or_default();
    let pid = std::process::id();
    for n in 0..1000 {
        let name = match path.extension() {
            Some(ext) => format!("{stem}.partial-{pid}-{n}.{}", ext.to_string_lossy()),
            None => format!("{stem}.partial-{pid}-{n}"),
        };
        let tmp = path.with_file_name(name);
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            opts.custom_flags(libc::O_NOFOLLOW);
        }
        match opts.open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(Error::io(path, e)),
        }
    }
    Err(Error::Output {
        path: path.to_path_buf(),
        message: "no free name for a temporary file beside it (1000 taken)".into(),
    })
}

/// Runs `draw` on a new temporary path beside `path` (created exclusively), then renames the
/// result over `path` (figures are written by libraries that take a path); `path` must pass
/// [`check_target`].
pub fn with_atomic_path(path: &Path, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    check_target(path)?;
    let (tmp, f) = reserve_temporary(path)?;
    drop(f);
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
