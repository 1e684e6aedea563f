//! `podsearch run`: drives a [`Simulation`] through its iterations and writes every output
//! into the run's directory, with a progress bar on a terminal.
//!
//! # What a run directory holds, and when
//! * `run.json` — written first: the scenario and the command-line overrides, so that
//!   `run --resume DIR` can rebuild the same run;
//! * `podsearch.lock` — while the run is going (a second run on the same directory is refused;
//!   a lock whose process is gone is taken over);
//! * `metrics.jsonl`, `trajectories.csv` — one line per iteration (resp. per robot and step),
//!   appended and flushed after every iteration: memory stays flat in the number of
//!   iterations, and a killed run keeps everything up to its last iteration;
//! * `checkpoint.bin` — every `--checkpoint-every K` iterations and when a run is interrupted:
//!   the simulation's state and the byte lengths of the two streamed files at that point;
//! * at the end (or on SIGINT/SIGTERM, after the current iteration): `final_pod.npy`,
//!   `metrics.json` (the summary) and the figures, each written to a temporary name and
//!   renamed, so a file that is there is complete.
//!
//! A directory that already holds an earlier run has that run's files removed first; a
//! non-empty directory that is not a podsearch run is refused.

use super::figures;
use super::{with_atomic_path, write_atomic, write_json, write_npy};
use crate::backend::Backend;
use crate::error::{Error, Result};
use crate::navfn::NavField;
use crate::scenario::{Failure, Scenario, SensingMode};
use crate::sim::{Checkpoint, IterationRecord, Simulation, StageSeconds};
use crate::strategy::BuiltIn;
use crate::targets::HiddenTarget;
use std::fs::File;
use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// What to write and where.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output directory (created when missing).
    pub out: PathBuf,
    /// Draw the PNG figures.
    pub figures: bool,
    /// At most this many navigation-function figures (one per robot, lowest ids first).
    pub navfn_figures: usize,
    /// Show a progress bar on stderr when it is a terminal.
    pub progress: bool,
    /// Write `checkpoint.bin` every this many iterations (`None`: only when interrupted).
    pub checkpoint_every: Option<u32>,
    /// Continue the run in `out` from its checkpoint instead of starting afresh.
    pub resume: bool,
    /// Set (by a signal handler) to stop after the current iteration.
    pub stop: Arc<AtomicBool>,
    /// Most bytes the streamed `trajectories.csv` may take (an estimate is checked first).
    pub max_output_bytes: u64,
    /// The middle panel of Fig. 1: the map after this many iterations (default 35, or half
    /// the run when it is shorter).
    pub fig1_iteration: Option<usize>,
    /// Write `search.gif`: `Some(true)` always, `Some(false)` never, `None` on maps of at
    /// most 256 x 256 cells.
    pub animate: Option<bool>,
    /// The POD maps' colour scale (Fig. 1 and the animation).
    pub pod_scale: figures::ScaleMode,
    /// How the robots choose their goals (a resumed run takes the checkpoint's).
    pub strategy: BuiltIn,
    /// Hidden targets drawn from the initial map (`--targets K`; a resumed run takes the
    /// checkpoint's).
    pub targets: usize,
}

impl RunOptions {
    /// Options for `out` with figures, 16 navigation figures, no progress bar, no periodic
    /// checkpoint, a 16 GiB output bound, the default Fig. 1, animation and colour scale, the
    /// paper's strategy and no hidden targets.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions {
            out: out.into(),
            figures: true,
            navfn_figures: 16,
            progress: false,
            checkpoint_every: None,
            resume: false,
            stop: Arc::new(AtomicBool::new(false)),
            max_output_bytes: 16 << 30,
            fig1_iteration: None,
            animate: None,
            pod_scale: figures::ScaleMode::Auto,
            strategy: BuiltIn::VoronoiMc,
            targets: 0,
        }
    }
}

/// How a scenario file was changed on the command line: what `run.json` records so that a
/// resumed run uses the same scenario.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunManifest {
    /// The scenario file (absolute path).
    pub scenario: PathBuf,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--iterations`.
    pub iterations: Option<usize>,
    /// `--sensing`.
    pub sensing: Option<SensingMode>,
    /// `--fail` entries.
    pub failures: Vec<Failure>,
    /// `--no-figures` was given.
    pub no_figures: bool,
    /// `--navfn-figures`.
    pub navfn_figures: usize,
    /// `--fig1-iteration`.
    #[serde(default)]
    pub fig1_iteration: Option<usize>,
    /// `--animate` / `--no-animate`.
    #[serde(default)]
    pub animate: Option<bool>,
    /// `--log-scale` / `--linear-scale`.
    #[serde(default)]
    pub pod_scale: figures::ScaleMode,
    /// The SHA-256 of the scenario file when the run started ([`RunManifest::scenario_digest`]);
    /// a resumed run refuses a changed file.
    #[serde(default)]
    pub scenario_sha256: String,
    /// `--strategy` (a run.json without it: the paper's).
    #[serde(default)]
    pub strategy: BuiltIn,
    /// `--targets`.
    #[serde(default)]
    pub targets: usize,
}

impl RunManifest {
    /// Loads the scenario file and applies the overrides (then validates).
    pub fn scenario(&self) -> Result<Scenario> {
        let mut sc = Scenario::load(&self.scenario)?;
        if let Some(s) = self.seed {
            sc = sc.with_seed(s);
        }
        if let Some(n) = self.iterations {
            sc.params.iterations = n;
        }
        if let Some(m) = self.sensing {
            sc.params.sensing = m;
        }
        sc.failures.extend(self.failures.iter().copied());
        sc.validate()?;
        Ok(sc)
    }

    /// Reads `DIR/run.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        use crate::scenario::input::{read_input, text, InputKind};
        let p = dir.join(MANIFEST);
        let bytes = read_input(&p, InputKind::RunState)?;
        serde_json::from_str(text(&p, &bytes)?).map_err(|e| Error::format(&p, e.to_string()))
    }

    /// The SHA-256 of the scenario file and of what `sc`, the scenario just loaded from it,
    /// holds: the maps and arrays as they are now (hex; [`Scenario::digest`]).
    pub fn scenario_digest(&self, sc: &Scenario) -> Result<String> {
        use crate::scenario::input::{read_input, InputKind};
        Ok(sc.digest(&read_input(&self.scenario, InputKind::Toml)?))
    }
}

/// What a finished run reports.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Iterations done.
    pub iterations: usize,
    /// Search time (the sum of the iterations' durations).
    pub search_time: f64,
    /// Detected fraction at the end.
    pub detected_fraction: f64,
    /// Per-stage medians (seconds).
    pub medians: StageSeconds,
    /// The backend that ran it.
    pub backend: crate::backend::BackendInfo,
    /// The files written, in the order written.
    pub files: Vec<PathBuf>,
    /// The strategy that ran (its name).
    pub strategy: String,
    /// The hidden targets and when each was detected.
    pub hidden_targets: Vec<HiddenTarget>,
}

/// The run's manifest file.
pub const MANIFEST: &str = "run.json";
/// The lock file.
pub const LOCK: &str = "podsearch.lock";
/// The checkpoint file.
pub const CHECKPOINT: &str = "checkpoint.bin";
const JSONL: &str = "metrics.jsonl";
const TRAJECTORIES: &str = "trajectories.csv";

/// The state of iteration 0 that Fig. 2 and the navigation-function figures show.
struct FirstIteration {
    labels: Vec<i32>,
    ids: Vec<u32>,
    paths: Vec<Vec<[f64; 2]>>,
    goals: Vec<Option<[f64; 2]>>,
    fields: Vec<(usize, NavField)>,
}

impl FirstIteration {
    fn capture(sim: &Simulation, navfn_figures: usize) -> Self {
        let n = sim.robots().len();
        FirstIteration {
            labels: sim.labels().label.clone(),
            ids: sim.robots().iter().map(|r| r.id).collect(),
            paths: sim.paths().to_vec(),
            goals: sim
                .goals()
                .iter()
                .map(|g| g.map(|g| [g.0 as f64, g.1 as f64]))
                .collect(),
            fields: (0..n.min(navfn_figures))
                .filter_map(|i| sim.full_navigation_field(i).map(|f| (i, f)))
                .collect(),
        }
    }
}

/// Holds `podsearch.lock` in a run directory; removes it when dropped.
pub(crate) struct Lock(PathBuf);

impl Lock {
    pub(crate) fn take(dir: &Path) -> Result<Lock> {
        let p = dir.join(LOCK);
        let me = std::process::id();
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&p)
            {
                Ok(mut f) => {
                    writeln!(f, "{me}").map_err(|e| Error::io(&p, e))?;
                    return Ok(Lock(p));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let pid: Option<u32> = std::fs::read_to_string(&p)
                        .ok()
                        .and_then(|t| t.trim().parse().ok());
                    let alive = pid.is_some_and(|pid| {
                        pid != me && Path::new(&format!("/proc/{pid}")).exists()
                    });
                    if alive {
                        return Err(Error::Usage(format!(
                            "{}: another podsearch run (pid {}) is writing this directory; wait for it or choose another --out",
                            dir.display(),
                            pid.unwrap_or(0)
                        )));
                    }
                    // stale: its process is gone
                    let _ = std::fs::remove_file(&p);
                }
                Err(e) => return Err(Error::io(&p, e)),
            }
        }
        Err(Error::Usage(format!(
            "{}: could not take {LOCK}",
            dir.display()
        )))
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// True for the names a podsearch run writes.
fn is_run_file(name: &str) -> bool {
    matches!(
        name,
        "metrics.json"
            | JSONL
            | TRAJECTORIES
            | "final_pod.npy"
            | CHECKPOINT
            | MANIFEST
            | "search.gif"
    ) || name.contains(".partial")
        || (name.ends_with(".png")
            && (name.starts_with("fig") || name.starts_with("detected_fraction")))
}

/// Makes `dir` ready for a fresh run: created, or emptied of an earlier run's files; refuses a
/// non-empty directory that is not a podsearch run.
fn clean_dir(dir: &Path) -> Result<()> {
    let entries: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != LOCK)
        .collect();
    let is_run = entries.iter().any(|n| n == MANIFEST || n == "metrics.json");
    if !entries.is_empty() && !is_run {
        return Err(Error::Usage(format!(
            "{}: not empty and not a podsearch run directory (no {MANIFEST}); choose a new or empty --out",
            dir.display()
        )));
    }
    for n in entries.iter().filter(|n| is_run_file(n)) {
        let p = dir.join(n);
        std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
    }
    Ok(())
}

/// A file appended to and flushed after every iteration.
struct Stream {
    path: PathBuf,
    w: BufWriter<File>,
    len: u64,
}

impl Stream {
    fn create(path: PathBuf, header: &str) -> Result<Self> {
        let f = super::create_file(&path)?;
        let mut s = Stream {
            w: BufWriter::new(f),
            path,
            len: 0,
        };
        s.write(header.as_bytes())?;
        s.flush()?;
        Ok(s)
    }

    /// Opens `path` for appending after cutting it to `len` bytes (a resumed run).
    fn reopen(path: PathBuf, len: u64) -> Result<Self> {
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        let have = f.metadata().map_err(|e| Error::io(&path, e))?.len();
        if have < len {
            return Err(Error::format(
                &path,
                format!("{have} bytes, but the checkpoint was taken at {len}: the run directory is damaged"),
            ));
        }
        f.set_len(len).map_err(|e| Error::io(&path, e))?;
        let mut f = f;
        use std::io::Seek;
        f.seek(std::io::SeekFrom::End(0))
            .map_err(|e| Error::io(&path, e))?;
        Ok(Stream {
            w: BufWriter::new(f),
            path,
            len,
        })
    }

    fn write(&mut self, b: &[u8]) -> Result<()> {
        self.w.write_all(b).map_err(|e| Error::io(&self.path, e))?;
        self.len += b.len() as u64;
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// A robot in `checkpoint.bin`: floating-point values as their bits, so that they come back
/// exactly whatever a JSON parser does with decimals.
#[derive(serde::Serialize, serde::Deserialize)]
struct RobotBits {
    id: u32,
    x: u64,
    y: u64,
    home: u32,
}

/// What `checkpoint.bin` holds besides the map (`f64` values as bits).
#[derive(serde::Serialize, serde::Deserialize)]
struct CheckpointHeader {
    version: u32,
    iteration: u32,
    time: u64,
    initial_mass: u64,
    robots: Vec<RobotBits>,
    /// Byte lengths of metrics.jsonl and trajectories.csv at this point.
    jsonl_len: u64,
    trajectories_len: u64,
    /// The middle map of Fig. 1 when it was taken already, and the robots then (bits).
    mid: bool,
    #[serde(default)]
    mid_robots: Vec<[u64; 2]>,
    /// The strategy (version 1 files: the paper's).
    #[serde(default)]
    strategy: BuiltIn,
    /// The hidden targets (detection times as bits).
    #[serde(default)]
    targets: Vec<TargetBits>,
    /// Per robot id: the strategy's own progress.
    #[serde(default)]
    progress: Vec<u32>,
}

/// A hidden target in `checkpoint.bin` (its detection time as bits).
#[derive(serde::Serialize, serde::Deserialize)]
struct TargetBits {
    cell: u32,
    detected: Option<u64>,
    iteration: Option<u32>,
}

/// The checkpoint format written: 2 adds the strategy, the hidden targets and the strategy's
/// progress to version 1 (which reads back with the defaults: the paper's strategy, none); 3
/// ends the file with the SHA-256 of everything before it ([`CHECKSUM`] bytes), so that any
/// damaged byte is refused rather than resumed from.
const CHECKPOINT_VERSION: u32 = 3;

/// Bytes of the SHA-256 trailer of version-3 checkpoints.
const CHECKSUM: usize = 32;

/// The first 7 bytes of a checkpoint; the 8th is the format version's digit (`3`), or `1`
/// for versions 1 and 2, which shared one magic.
const MAGIC: &[u8; 7] = b"PODSCKP";

/// The 8th byte of a checkpoint of format `version`.
fn magic_digit(version: u32) -> u8 {
    if version < 3 {
        b'1'
    } else {
        b'0' + version as u8
    }
}

/// Fig. 1's middle panel: the map and the robots' positions.
type Mid = (Vec<f32>, Vec<[f64; 2]>);

fn write_checkpoint(
    dir: &Path,
    ck: &Checkpoint,
    jsonl: u64,
    traj: u64,
    mid: Option<&Mid>,
) -> Result<()> {
    let head = CheckpointHeader {
        version: CHECKPOINT_VERSION,
        iteration: ck.iteration,
        time: ck.time.to_bits(),
        initial_mass: ck.initial_mass.to_bits(),
        robots: ck
            .robots
            .iter()
            .map(|r| RobotBits {
                id: r.id,
                x: r.position[0].to_bits(),
                y: r.position[1].to_bits(),
                home: r.home,
            })
            .collect(),
        jsonl_len: jsonl,
        trajectories_len: traj,
        mid: mid.is_some(),
        mid_robots: mid
            .map(|m| {
                m.1.iter()
                    .map(|p| [p[0].to_bits(), p[1].to_bits()])
                    .collect()
            })
            .unwrap_or_default(),
        strategy: ck.strategy.parse().map_err(|e: crate::strategy::UnknownStrategy| {
            Error::Usage(format!("run --resume runs built-in strategies only: {e}"))
        })?,
        targets: ck
            .targets
            .iter()
            .map(|t| TargetBits {
                cell: t.cell,
                detected: t.detected.map(f64::to_bits),
                iteration: t.iteration,
            })
            .collect(),
        progress: ck.progress.clone(),
    };
    let json = serde_json::to_vec(&head).expect("serialisable");
    let mut bytes = Vec::with_capacity(16 + json.len() + ck.pod.len() * 8);
    bytes.extend_from_slice(MAGIC);
    bytes.push(magic_digit(CHECKPOINT_VERSION));
    bytes.extend_from_slice(&(json.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&json);
    for v in &ck.pod {
        bytes.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    if let Some(m) = mid {
        for v in &m.0 {
            bytes.extend_from_slice(&v.to_bits().to_le_bytes());
        }
    }
    use sha2::Digest;
    let sum = sha2::Sha256::digest(&bytes);
    bytes.extend_from_slice(&sum);
    write_atomic(&dir.join(CHECKPOINT), &bytes)
}

fn read_checkpoint(
    dir: &Path,
    cells: usize,
) -> Result<(CheckpointHeader, Checkpoint, Option<Mid>)> {
    let p = dir.join(CHECKPOINT);
    use crate::scenario::input::{admit, read_input, InputKind};
    // a regular file, and no larger than a header plus two maps: checked before reading (the
    // header holds at most MAX_TARGETS hidden targets of under 80 bytes each)
    let len = admit(&p, InputKind::RunState)?;
    let most = (1 << 20)
        + 8 * cells as u64
        + 16 * (1 << 20)
        + 80 * crate::scenario::MAX_TARGETS as u64
        + CHECKSUM as u64;
    if len > most {
        return Err(Error::format(
            &p,
            format!("is {len} bytes; a checkpoint of a {cells}-cell grid is at most {most}"),
        ));
    }
    let bytes = read_input(&p, InputKind::RunState)?;
    let bad = |m: &str| Error::format(&p, format!("not a podsearch checkpoint: {m}"));
    if bytes.len() < 16 || &bytes[..7] != MAGIC {
        return Err(bad("wrong magic"));
    }
    let n = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes")) as usize;
    let json = bytes
        .get(16..16 + n)
        .ok_or_else(|| bad("truncated header"))?;
    let head: CheckpointHeader = serde_json::from_slice(json).map_err(|e| bad(&e.to_string()))?;
    if head.version == 0 || head.version > CHECKPOINT_VERSION {
        return Err(bad(&format!(
            "format version {} (this podsearch reads 1 to {CHECKPOINT_VERSION})",
            head.version
        )));
    }
    if bytes[7] != magic_digit(head.version) {
        return Err(bad(&format!(
            "its magic is of format version {} but its header says {}",
            char::from(bytes[7]).escape_default(),
            head.version
        )));
    }
    let maps = 1 + head.mid as usize;
    let mut rest = &bytes[16 + n..];
    if head.version >= 3 {
        use sha2::Digest;
        let Some(body) = bytes.len().checked_sub(CHECKSUM).filter(|&b| b >= 16 + n) else {
            return Err(bad("truncated (no checksum)"));
        };
        if sha2::Sha256::digest(&bytes[..body]).as_slice() != &bytes[body..] {
            return Err(bad("its checksum does not match (the file is damaged)"));
        }
        rest = &bytes[16 + n..body];
    }
    if rest.len() != maps * cells * 4 {
        return Err(bad(&format!(
            "{} map bytes for {} cells",
            rest.len(),
            cells
        )));
    }
    let floats: Vec<f32> = rest
        .chunks_exact(4)
        .map(|c| f32::from_bits(u32::from_le_bytes(c.try_into().expect("4 bytes"))))
        .collect();
    let mid = head.mid.then(|| {
        let pos = head
            .mid_robots
            .iter()
            .map(|b| [f64::from_bits(b[0]), f64::from_bits(b[1])])
            .collect();
        (floats[cells..].to_vec(), pos)
    });
    let ck = Checkpoint {
        iteration: head.iteration,
        time: f64::from_bits(head.time),
        initial_mass: f64::from_bits(head.initial_mass),
        robots: head
            .robots
            .iter()
            .map(|r| crate::sim::Robot {
                id: r.id,
                position: [f64::from_bits(r.x), f64::from_bits(r.y)],
                home: r.home,
            })
            .collect(),
        pod: floats[..cells].to_vec(),
        strategy: head.strategy.name().into(),
        targets: head
            .targets
            .iter()
            .map(|t| HiddenTarget {
                cell: t.cell,
                detected: t.detected.map(f64::from_bits),
                iteration: t.iteration,
            })
            .collect(),
        progress: head.progress.clone(),
    };
    Ok((head, ck, mid))
}

/// The per-iteration values the figures and the summary need (kept for every iteration: a few
/// bytes each).
#[derive(Default)]
struct Curve {
    points: Vec<figures::FractionPoint>,
    failures: Vec<(f64, u32)>,
    seconds: Vec<StageSeconds>,
}

impl Curve {
    fn add(&mut self, r: &IterationRecord) {
        self.points.push(figures::FractionPoint {
            time: r.cumulative_time,
            fraction: r.detected_fraction,
        });
        let t0 = r.cumulative_time - r.time;
        self.failures.extend(r.failed.iter().map(|&id| (t0, id)));
        self.seconds.push(r.seconds);
    }

    /// Rebuilds the curve from the first `len` bytes of `metrics.jsonl`.
    fn from_jsonl(path: &Path, len: u64) -> Result<Curve> {
        use std::io::Read;
        let f = File::open(path).map_err(|e| Error::io(path, e))?;
        let mut c = Curve::default();
        for (k, line) in std::io::BufReader::new(f.take(len)).lines().enumerate() {
            let line = line.map_err(|e| Error::io(path, e))?;
            let r: IterationRecord = serde_json::from_str(&line)
                .map_err(|e| Error::format(path, format!("line {}: {e}", k + 1)))?;
            c.add(&r);
        }
        Ok(c)
    }
}

/// An estimate of `trajectories.csv`'s size: one row of about 64 bytes per robot, step and
/// iteration (with `max_control_steps = 0`, 64 steps an iteration are assumed).
pub fn trajectory_bytes(sc: &Scenario) -> u64 {
    sc.robots.len() as u64 * (trajectory_steps(sc) + 1) * sc.params.iterations as u64 * 64
}

/// The control steps per iteration the estimate assumes.
fn trajectory_steps(sc: &Scenario) -> u64 {
    if sc.params.max_control_steps == 0 {
        64
    } else {
        sc.params.max_control_steps as u64
    }
}

/// Runs `sc` on `backend` for `sc.params.iterations` iterations (from the checkpoint in
/// `opts.out` when `opts.resume`) and writes every output into `opts.out`. On a stop request
/// ([`RunOptions::stop`]) it finishes the iteration, writes everything and a checkpoint, and
/// returns [`Error::Interrupted`].
pub fn run(
    sc: &Scenario,
    backend: Box<dyn Backend>,
    opts: &RunOptions,
    manifest: &RunManifest,
) -> Result<RunSummary> {
    let out = &opts.out;
    crate::targets::check_count(opts.targets)
        .map_err(|m| Error::Usage(format!("--targets {}: {m}", opts.targets)))?;
    let traj = trajectory_bytes(sc);
    if traj > opts.max_output_bytes {
        return Err(Error::Usage(format!(
            "trajectories.csv would take about {} ({} robots x {} steps x {} iterations); lower search.iterations or search.max_control_steps, raise search.dt, or allow it with --max-output {}",
            crate::admission::human(traj),
            sc.robots.len(),
            trajectory_steps(sc),
            sc.params.iterations,
            traj
        )));
    }
    super::create_dir(out)?;
    let _lock = Lock::take(out)?;
    let start = Instant::now();
    let iterations = sc.params.iterations;
    let (w, h) = (sc.grid.width, sc.grid.height);
    // Fig. 1 shows the map part-way through the search as well (the paper: after 35)
    let mid_at = opts.fig1_iteration.unwrap_or(if iterations > 35 {
        35
    } else {
        iterations.div_ceil(2)
    });
    let animate = opts.figures
        && opts
            .animate
            .unwrap_or(sc.grid.width <= 256 && sc.grid.height <= 256);
    let initial_max = sc
        .pod
        .iter()
        .zip(&sc.grid.blocked)
        .filter(|(_, &b)| !b)
        .map(|(&v, _)| v as f64)
        .fold(0.0, f64::max);
    // about 360 pixels on the long side, 480 on large maps
    let long_side = if sc.grid.width.max(sc.grid.height) > 500 {
        480
    } else {
        360
    };
    // (a resumed run animates from where it resumed: frames are not checkpointed)
    let mut anim = animate.then(|| super::anim::Animation::new(&sc.grid, initial_max, long_side));
    let frame_at = super::anim::frame_iterations(iterations, 200);
    let (mut sim, jsonl, trajectories, mut curve, mut mid) = if opts.resume {
        let now = manifest.scenario_digest(sc)?;
        if !manifest.scenario_sha256.is_empty() && now != manifest.scenario_sha256 {
            return Err(Error::Usage(format!(
                "{}: the scenario (the file, or a map or array it loads) changed since the run in {} started; resuming would mix two scenarios (start a new run instead)",
                manifest.scenario.display(),
                out.display()
            )));
        }
        if !out.join(CHECKPOINT).exists() {
            let done = std::fs::read(out.join("metrics.json"))
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .filter(|m| m["interrupted"] == false);
            if let Some(m) = done {
                return Err(Error::Usage(format!(
                    "{}: the run is complete ({} of {} iterations); nothing to resume",
                    out.display(),
                    m["iterations_done"],
                    m["iterations_planned"]
                )));
            }
        }
        let (head, ck, mid) = read_checkpoint(out, sc.grid.cells())?;
        if ck.strategy != manifest.strategy.name() || ck.targets.len() != manifest.targets {
            return Err(Error::format(
                out.join(CHECKPOINT),
                format!(
                    "strategy {} with {} hidden targets, but {MANIFEST} says strategy {} with {}: the run directory is damaged",
                    ck.strategy,
                    ck.targets.len(),
                    manifest.strategy,
                    manifest.targets
                ),
            ));
        }
        let curve = Curve::from_jsonl(&out.join(JSONL), head.jsonl_len)?;
        if curve.points.len() != ck.iteration as usize || ck.iteration as usize > iterations {
            return Err(Error::format(
                out.join(CHECKPOINT),
                format!(
                    "is at iteration {}, but {JSONL} records {} and the run plans {iterations}: the run directory is damaged",
                    ck.iteration,
                    curve.points.len()
                ),
            ));
        }
        let sim = Simulation::resume(sc, backend, &ck)?;
        let jsonl = Stream::reopen(out.join(JSONL), head.jsonl_len)?;
        let trajectories = Stream::reopen(out.join(TRAJECTORIES), head.trajectories_len)?;
        (sim, jsonl, trajectories, curve, mid)
    } else {
        clean_dir(out)?;
        let mut manifest = manifest.clone();
        if manifest.scenario.is_file() {
            manifest.scenario_sha256 = manifest.scenario_digest(sc)?;
        }
        manifest.strategy = opts.strategy;
        manifest.targets = opts.targets;
        let mut sim = Simulation::with_backend(sc, backend)?;
        sim.set_strategy(opts.strategy)?;
        sim.hide_targets(opts.targets)
            .map_err(|e| Error::Usage(format!("--targets {}: {e}", opts.targets)))?;
        let mut m = serde_json::to_vec_pretty(&manifest).expect("serialisable");
        m.push(b'\n');
        write_atomic(&out.join(MANIFEST), &m)?;
        let jsonl = Stream::create(out.join(JSONL), "")?;
        let header = if sc.ros.is_some() {
            "iteration,step,robot,x,y,time,x_m,y_m\n"
        } else {
            "iteration,step,robot,x,y,time\n"
        };
        let trajectories = Stream::create(out.join(TRAJECTORIES), header)?;
        (sim, jsonl, trajectories, Curve::default(), None)
    };
    sim.keep_history(Some(1));
    let mut files: Vec<PathBuf> = Vec::new();
    let bar = progress_bar(iterations, opts.progress, sim.iteration() as u64);
    let mut line = Vec::new();
    let mut interrupted = false;
    let (mut jsonl, mut trajectories) = (jsonl, trajectories);
    while (sim.iteration() as usize) < iterations {
        let rec = sim.step()?.clone();
        stream_iteration(sc, &sim, &rec, &mut jsonl, &mut trajectories, &mut line)?;
        if trajectories.len > opts.max_output_bytes {
            return Err(Error::Usage(format!(
                "{}: {} bytes after iteration {}, beyond --max-output {}; lower search.iterations or search.max_control_steps, raise search.dt, or allow more with --max-output",
                trajectories.path.display(),
                trajectories.len,
                rec.iteration,
                opts.max_output_bytes
            )));
        }
        curve.add(&rec);
        bar.set_message(format!("detected {:.1}%", rec.detected_fraction * 100.0));
        bar.set_position(sim.iteration() as u64);
        let done = sim.iteration() as usize;
        if opts.figures && done == 1 {
            // the iteration-0 figures need nothing from later iterations: draw them now
            let first = FirstIteration::capture(&sim, opts.navfn_figures);
            draw_first(sc, out, &first, &mut files)?;
        }
        if opts.figures && done == mid_at && mid_at < iterations {
            let pos = sim.robots().iter().map(|r| r.position).collect();
            mid = Some((sim.pod()?, pos));
        }
        if let Some(a) = anim.as_mut() {
            animate_iteration(a, sc, &mut sim, &rec, frame_at.binary_search(&done).is_ok())?;
        }
        let done = done as u32;
        let stop = opts.stop.load(Ordering::SeqCst) && (done as usize) < iterations;
        if stop
            || opts
                .checkpoint_every
                .is_some_and(|k| k > 0 && done.is_multiple_of(k))
        {
            let ck = sim.checkpoint()?;
            write_checkpoint(out, &ck, jsonl.len, trajectories.len, mid.as_ref())?;
        }
        if stop {
            interrupted = true;
            break;
        }
    }
    bar.finish_and_clear();
    let final_pod = sim.pod()?;
    write_npy(&out.join("final_pod.npy"), &[h, w], &final_pod)?;
    files.push(out.join("final_pod.npy"));
    files.push(out.join(TRAJECTORIES));
    files.push(out.join(JSONL));
    let medians = super::stage_medians(&curve.seconds);
    let fraction = curve.points.last().map(|p| p.fraction).unwrap_or(0.0);
    let metrics = super::Metrics {
        scenario: &sc.name,
        width: w,
        height: h,
        free_cells: sc.grid.free_cells(),
        robots: sc.robots.len(),
        backend: sim.backend_info(),
        params: &sc.params,
        team: &sc.team,
        failures: &sc.failures,
        motion: sc.motion.as_ref(),
        initial_mass: sim.initial_mass(),
        search_time: sim.time(),
        stage_median_seconds: medians,
        total_seconds: start.elapsed().as_secs_f64(),
        iterations_done: sim.iteration(),
        iterations_planned: iterations,
        detected_fraction: fraction,
        interrupted,
        records: JSONL,
        strategy: sim.strategy().name(),
        hidden_targets: sim.hidden_targets(),
    };
    write_json(&out.join("metrics.json"), &metrics)?;
    files.push(out.join("metrics.json"));
    files.push(out.join(MANIFEST));
    if opts.figures {
        let scale = {
            let mut maps: Vec<&[f32]> = vec![&sc.pod];
            if let Some((m, _)) = &mid {
                maps.push(m);
            }
            maps.push(&final_pod);
            figures::pod_scale(&maps, &sc.grid.blocked, opts.pod_scale)
        };
        let moments = Moments {
            initial: &sc.pod,
            mid: mid
                .as_ref()
                .map(|(m, p)| (mid_at, m.as_slice(), p.as_slice())),
            final_pod: &final_pod,
            final_robots: sim.robots().iter().map(|r| r.position).collect(),
            scale,
        };
        draw_last(
            sc,
            out,
            &moments,
            &curve,
            sim.iteration() as usize,
            &mut files,
        )?;
        if let Some(a) = anim.as_ref().filter(|a| a.frames() > 0) {
            let p = out.join("search.gif");
            with_atomic_path(&p, |t| a.write(t, &scale, 8))?;
            files.push(p);
        }
    }
    if !interrupted {
        // the run is complete: its checkpoint would only invite a pointless resume
        let ck = out.join(CHECKPOINT);
        if ck.exists() {
            std::fs::remove_file(&ck).map_err(|e| Error::io(&ck, e))?;
        }
    }
    if interrupted {
        return Err(Error::Interrupted {
            done: sim.iteration(),
            total: iterations,
            dir: out.display().to_string(),
        });
    }
    Ok(RunSummary {
        iterations,
        search_time: sim.time(),
        detected_fraction: fraction,
        medians,
        backend: sim.backend_info(),
        files,
        strategy: sim.strategy().name().into(),
        hidden_targets: sim.hidden_targets().to_vec(),
    })
}

/// Fig. 1's middle panel: the iteration, the map and the robots' positions then.
type MidPanel<'a> = (usize, &'a [f32], &'a [[f64; 2]]);

/// The POD maps Fig. 1 shows and their scale.
struct Moments<'a> {
    initial: &'a [f32],
    mid: Option<MidPanel<'a>>,
    final_pod: &'a [f32],
    final_robots: Vec<[f64; 2]>,
    scale: figures::Scale,
}

/// Appends iteration `rec`'s record to `metrics.jsonl` and every robot's step positions to
/// `trajectories.csv`, and flushes both.
fn stream_iteration(
    sc: &Scenario,
    sim: &Simulation,
    rec: &IterationRecord,
    jsonl: &mut Stream,
    trajectories: &mut Stream,
    line: &mut Vec<u8>,
) -> Result<()> {
    line.clear();
    serde_json::to_writer(&mut *line, rec).expect("serialisable");
    line.push(b'\n');
    jsonl.write(line)?;
    line.clear();
    let t0 = rec.cumulative_time - rec.time;
    for (robot, path) in sim.robots().iter().zip(sim.paths()) {
        for (s, p) in path.iter().enumerate() {
            let t = t0 + s as f64 * sc.params.dt;
            let _ = write!(
                line,
                "{},{s},{},{},{},{t}",
                rec.iteration, robot.id, p[0], p[1]
            );
            if let Some(ros) = &sc.ros {
                let m = ros.to_world(sc.grid.height, p[0], p[1]);
                let _ = write!(line, ",{},{}", m[0], m[1]);
            }
            line.push(b'\n');
        }
    }
    trajectories.write(line)?;
    jsonl.flush()?;
    trajectories.flush()
}

/// Adds iteration `rec` to the animation: the robots' tracks, and a frame when `frame` (frame
/// 0, the start, with the first iteration).
fn animate_iteration(
    a: &mut super::anim::Animation,
    sc: &Scenario,
    sim: &mut Simulation,
    rec: &IterationRecord,
    frame: bool,
) -> Result<()> {
    let iterations = sc.params.iterations;
    let text = |k: usize, f: f64| {
        format!(
            "{}  iteration {k}/{iterations}  detected {:.1}%",
            sc.name,
            f * 100.0
        )
    };
    let done = sim.iteration() as usize;
    if done == 1 {
        // frame 0: the initial map and positions, with the partition they make
        a.capture(
            &sc.grid,
            &sc.pod,
            &sim.labels().label,
            &sc.robots,
            text(0, 0.0),
        );
    }
    let tracks: Vec<(u32, &[[f64; 2]])> = sim
        .robots()
        .iter()
        .zip(sim.tracks())
        .map(|(r, t)| (r.id, t.as_slice()))
        .collect();
    a.push_tracks(&tracks);
    if frame {
        let pod = sim.pod()?;
        let pos: Vec<[f64; 2]> = sim.robots().iter().map(|r| r.position).collect();
        a.capture(
            &sc.grid,
            &pod,
            &sim.labels().label,
            &pos,
            text(done, rec.detected_fraction),
        );
    }
    Ok(())
}

fn progress_bar(iterations: usize, show: bool, done: u64) -> indicatif::ProgressBar {
    let target = if show {
        indicatif::ProgressDrawTarget::stderr()
    } else {
        indicatif::ProgressDrawTarget::hidden()
    };
    let bar = indicatif::ProgressBar::with_draw_target(Some(iterations as u64), target);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} iterations  {msg}  [{elapsed} < {eta}]",
        )
        .expect("valid template"),
    );
    bar.set_position(done);
    bar
}

/// Fig. 2 and the navigation-function figures of iteration 0.
fn draw_first(
    sc: &Scenario,
    out: &Path,
    f: &FirstIteration,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let grid = &sc.grid;
    let units = figures::Units::for_scenario(sc);
    let n = f.ids.len();
    let colours: Vec<[u8; 3]> = figures::partition_colours(&f.labels, grid.width, n)
        .into_iter()
        .map(|k| figures::PALETTE[k])
        .collect();
    let marks: Vec<figures::PathMark> = f
        .paths
        .iter()
        .zip(&f.goals)
        .zip(&f.ids)
        .enumerate()
        .map(|(i, ((p, g), &id))| figures::PathMark {
            id,
            points: p,
            goal: *g,
            colour: colours[i],
        })
        .collect();
    let p = out.join("fig2_partition.png");
    with_atomic_path(&p, |t| {
        figures::partition(
            t,
            grid,
            &units,
            &f.labels,
            &colours,
            &marks,
            "Voronoi partition and iteration-0 trajectories",
        )
    })?;
    files.push(p);
    for (i, field) in &f.fields {
        let mark = &marks[*i];
        let p = out.join(format!("fig3_navfn_robot{}.png", mark.id));
        with_atomic_path(&p, |t| {
            figures::navigation_function(
                t,
                grid,
                &units,
                field,
                mark,
                &format!("navigation function of robot {}, iteration 0", mark.id),
            )
        })?;
        files.push(p);
    }
    Ok(())
}

/// Fig. 1 and the detected-fraction curve, at the end.
fn draw_last(
    sc: &Scenario,
    out: &Path,
    m: &Moments,
    curve: &Curve,
    done: usize,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let units = figures::Units::for_scenario(sc);
    // a moving map ([pod.motion]) says so, and when each panel was
    let moving = sc.motion.is_some();
    let at_time = |k: usize| {
        let t = curve.points.get(k.wrapping_sub(1)).map_or(0.0, |p| p.time);
        if moving {
            format!(", t = {t:.0} (moving targets)")
        } else {
            String::new()
        }
    };
    let mut panels = vec![figures::PodPanel {
        pod: m.initial,
        title: format!("POD map M(q), initial{}", at_time(0)),
        robots: sc.robots.clone(),
    }];
    if let Some((at, pod, pos)) = m.mid {
        panels.push(figures::PodPanel {
            pod,
            title: format!("after {at} iterations{}", at_time(at)),
            robots: pos.to_vec(),
        });
    }
    panels.push(figures::PodPanel {
        pod: m.final_pod,
        title: format!("after {done} iterations{}", at_time(done)),
        robots: m.final_robots.clone(),
    });
    let p = out.join("fig1_pod.png");
    with_atomic_path(&p, |t| {
        figures::pod_panels(t, &sc.grid, &units, &panels, &m.scale)
    })?;
    files.push(p);
    let p = out.join("detected_fraction.png");
    with_atomic_path(&p, |t| {
        figures::detected_fraction(
            t,
            &curve.points,
            &curve.failures,
            &format!(
                "{}: detected fraction ({} sensing, {} iterations{})",
                sc.name,
                sc.params.sensing.name(),
                done,
                if moving { ", moving targets" } else { "" }
            ),
        )
    })?;
    files.push(p);
    Ok(())
}
