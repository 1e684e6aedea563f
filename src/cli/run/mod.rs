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
//!
//! Here: the driver ([`run`]: setup, the loop over the iterations, the end); in `dir.rs` the
//! lock, the clean-up and the streamed files; in `checkpoint.rs` the codec of
//! `checkpoint.bin`; in `draw.rs` the figures and the animation frames a run draws.

mod checkpoint;
pub mod comm;
mod dir;
mod draw;
mod fail;
mod report;

use super::figures;
use super::{with_atomic_path, write_atomic, write_json, write_npy};
use crate::backend::Backend;
use crate::error::{Error, Result};
use crate::scenario::{Failure, Scenario, SensingMode};
use crate::sim::{IterationRecord, Simulation, StageSeconds};
use crate::strategy::BuiltIn;
use crate::targets::HiddenTarget;
use checkpoint::{read_checkpoint, write_checkpoint, Mid};
pub(crate) use dir::Lock;
use dir::{clean_dir, Stream};
use draw::{animate_iteration, draw_first, draw_last, FirstIteration, Moments};
use fail::fail_flag_error;
pub use fail::parse_failure;
pub use report::summary_lines;
use std::fs::File;
use std::io::{BufRead, Write};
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
    /// `--execution`.
    #[serde(default)]
    pub execution: Option<crate::params::Execution>,
    /// `--partition`.
    #[serde(default)]
    pub partition: Option<crate::params::Partition>,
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
    /// `--decentralized` and the link flags.
    #[serde(default)]
    pub comm: comm::CommFlags,
}

impl RunManifest {
    /// Loads the scenario file and applies the overrides (then validates).
    pub fn scenario(&self) -> Result<Scenario> {
        use crate::params::Value::{Text, UInt};
        let mut sc = Scenario::load(&self.scenario)?;
        let flags = [
            ("seed", self.seed.map(UInt)),
            ("iterations", self.iterations.map(|n| UInt(n as u64))),
            ("sensing", self.sensing.map(|m| Text(m.name()))),
            ("execution", self.execution.map(|m| Text(m.name()))),
            ("partition", self.partition.map(|m| Text(m.name()))),
        ];
        let given = flags
            .into_iter()
            .filter_map(|(name, v)| v.map(|v| (name, name, v)))
            .chain(self.comm.overrides());
        for (flag, name, v) in given {
            sc.set(name, v)
                .map_err(|e| Error::Usage(format!("--{flag} (`{}`): {}", e.field, e.message)))?;
        }
        let from_file = sc.failures.len();
        sc.failures.extend(self.failures.iter().copied());
        sc.validate()
            .map_err(|e| fail_flag_error(e, from_file, &self.failures))?;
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
    /// The share of robot-time spent driving towards a goal.
    pub utilisation: f64,
    /// The median time a drive to a goal took beyond its length at full speed
    /// ([`crate::sim::RobotRecord::overhead`]), over every drive that ended, at its goal or cut
    /// off by `max_control_steps` (which drove at about full speed: see
    /// [`RunSummary::goals_reached`]); `None` when no drive ended.
    pub goal_overhead_median: Option<f64>,
    /// Drives to a goal that ended.
    pub goals_ended: u64,
    /// How many of them reached their goal (the rest were cut off by `max_control_steps`).
    pub goals_reached: u64,
    /// Decentralized runs: the messages and the agents' maps.
    pub comm: Option<comm::CommSummary>,
}

/// The run's manifest file.
pub const MANIFEST: &str = "run.json";
/// The lock file.
pub const LOCK: &str = "podsearch.lock";
/// The checkpoint file.
pub const CHECKPOINT: &str = "checkpoint.bin";
const JSONL: &str = "metrics.jsonl";
const TRAJECTORIES: &str = "trajectories.csv";

/// The per-iteration values the figures and the summary need (kept for every iteration: a few
/// bytes each).
#[derive(Default)]
struct Curve {
    points: Vec<figures::FractionPoint>,
    failures: Vec<(f64, u32)>,
    seconds: Vec<StageSeconds>,
    /// Robot-time driving towards goals, and robot-time ([`RunSummary::utilisation`]).
    busy: f64,
    robot_time: f64,
    /// Every ended drive's overhead.
    overheads: Vec<f64>,
    /// How many of those drives reached their goal (the others were cut off by
    /// `max_control_steps`).
    reached: u64,
    /// The active robots summed over the iterations.
    robot_iterations: u64,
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
        self.busy += r.robots.iter().map(|x| x.busy).sum::<f64>();
        self.robot_time += r.time * r.robots.len() as f64;
        self.robot_iterations += r.robots.len() as u64;
        for x in &r.robots {
            if let Some(o) = x.overhead {
                self.overheads.push(o);
                self.reached += x.reached as u64;
            }
        }
    }

    /// The share of robot-time spent driving towards a goal (0 before any iteration).
    fn utilisation(&self) -> f64 {
        if self.robot_time > 0.0 {
            self.busy / self.robot_time
        } else {
            0.0
        }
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
///
/// Three parts: the setup (what to draw when, then `resume` or `begin`), the loop over the
/// iterations (`drive`) and the end (`finish`: the final map, the summary and the figures).
pub fn run(
    sc: &Scenario,
    backend: Box<dyn Backend>,
    opts: &RunOptions,
    manifest: &RunManifest,
) -> Result<RunSummary> {
    run_world(sc, backend, opts, manifest, &mut OneProcess)
}

/// Where a run's iterations come from: the simulation's own [`Simulation::step`] in this
/// process ([`OneProcess`]), or robots that plan and drive on board in processes of their
/// own (`podsearch swarm`, [`Simulation::replay`]).
pub(crate) trait World {
    /// The simulation of `sc` on `backend` that this world steps.
    fn build(&mut self, sc: &Scenario, backend: Box<dyn Backend>) -> Result<Simulation>;
    /// Whether an interrupted run writes a checkpoint (a decentralized one cannot: the agents'
    /// maps and messages are not saved).
    fn checkpoints(&self, sim: &Simulation) -> bool;
    /// The next iteration.
    fn step(&mut self, sim: &mut Simulation) -> Result<IterationRecord>;
    /// After the last iteration (`final_pod`: the true map): the agents' maps under
    /// `out/agents/` and the message summary, `None` when the run had no agents.
    fn finish(
        &mut self,
        sim: &mut Simulation,
        out: &Path,
        final_pod: &[f32],
        robot_iterations: u64,
    ) -> Result<Option<comm::Agents>>;
}

/// The whole team in this process: [`Simulation::step`] (with the agents of a decentralized
/// run in it).
pub(crate) struct OneProcess;

impl World for OneProcess {
    fn build(&mut self, sc: &Scenario, backend: Box<dyn Backend>) -> Result<Simulation> {
        Simulation::with_backend(sc, backend)
    }

    fn checkpoints(&self, sim: &Simulation) -> bool {
        sim.agents().is_empty()
    }

    fn step(&mut self, sim: &mut Simulation) -> Result<IterationRecord> {
        Ok(sim.step()?.clone())
    }

    fn finish(
        &mut self,
        sim: &mut Simulation,
        out: &Path,
        final_pod: &[f32],
        robot_iterations: u64,
    ) -> Result<Option<comm::Agents>> {
        comm::finish_agents(sim, out, final_pod, robot_iterations)
    }
}

/// [`run`] with the iterations of `world`.
pub(crate) fn run_world(
    sc: &Scenario,
    backend: Box<dyn Backend>,
    opts: &RunOptions,
    manifest: &RunManifest,
    world: &mut dyn World,
) -> Result<RunSummary> {
    let out = &opts.out;
    check_size(sc, opts)?;
    let decentralized = sc.params.coordination == crate::params::Coordination::Decentralized;
    if decentralized && (opts.checkpoint_every.is_some() || opts.resume) {
        return Err(Error::Usage(
            "--checkpoint-every and --resume: decentralized runs cannot be checkpointed yet (the agents' maps and messages are not saved); an interrupted one keeps its records and metrics".into(),
        ));
    }
    crate::admission::admit(sc, &*opts.strategy.make())?;
    super::create_dir(out)?;
    let _lock = Lock::take(out)?;
    let plan = Plan::new(sc, opts);
    // (a resumed run animates from where it resumed: frames are not checkpointed)
    let mut anim = animation(sc, opts);
    let mut state = if opts.resume {
        resume(sc, backend, opts, manifest)?
    } else {
        begin(sc, world.build(sc, backend)?, opts, manifest)?
    };
    let interrupted = drive(sc, opts, &plan, &mut state, anim.as_mut(), world)?;
    finish(sc, opts, &plan, state, anim.as_ref(), interrupted, world)
}

/// Refuses a run before it starts when its hidden targets are too many or its
/// `trajectories.csv` would outgrow [`RunOptions::max_output_bytes`].
fn check_size(sc: &Scenario, opts: &RunOptions) -> Result<()> {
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
    Ok(())
}

/// When a run draws what, fixed before its first iteration.
struct Plan {
    /// The iterations planned.
    iterations: usize,
    /// Fig. 1's middle panel: the map after this many iterations.
    mid_at: usize,
    /// The iterations after which the animation takes a frame.
    frame_at: Vec<usize>,
    /// When the run started.
    start: Instant,
}

impl Plan {
    fn new(sc: &Scenario, opts: &RunOptions) -> Plan {
        let iterations = sc.params.iterations;
        // Fig. 1 shows the map part-way through the search as well (the paper: after 35)
        let mid_at = opts.fig1_iteration.unwrap_or(if iterations > 35 {
            35
        } else {
            iterations.div_ceil(2)
        });
        Plan {
            iterations,
            mid_at,
            frame_at: super::anim::frame_iterations(iterations, 200),
            start: Instant::now(),
        }
    }
}

/// The animation a run writes (`None`: no `search.gif`), scaled to the initial map's maximum
/// on a free cell.
fn animation(sc: &Scenario, opts: &RunOptions) -> Option<super::anim::Animation> {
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
    animate.then(|| super::anim::Animation::new(&sc.grid, initial_max, long_side))
}

/// A run under way: the simulation, the two streamed files, what the figures and the summary
/// need, and the files written so far.
struct Underway {
    sim: Simulation,
    jsonl: Stream,
    trajectories: Stream,
    curve: Curve,
    mid: Option<Mid>,
    files: Vec<PathBuf>,
}

/// The setup of `run --resume`: the scenario unchanged since the run started, the checkpoint
/// consistent with `run.json` and `metrics.jsonl`, the streamed files cut back to it.
fn resume(
    sc: &Scenario,
    backend: Box<dyn Backend>,
    opts: &RunOptions,
    manifest: &RunManifest,
) -> Result<Underway> {
    let out = &opts.out;
    let iterations = sc.params.iterations;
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
    Ok(Underway {
        sim,
        jsonl,
        trajectories,
        curve,
        mid,
        files: Vec::new(),
    })
}

/// The setup of a fresh run: the directory emptied of an earlier run, the simulation with its
/// strategy and hidden targets, `run.json` written, the streamed files created.
fn begin(
    sc: &Scenario,
    mut sim: Simulation,
    opts: &RunOptions,
    manifest: &RunManifest,
) -> Result<Underway> {
    let out = &opts.out;
    clean_dir(out)?;
    let mut manifest = manifest.clone();
    if manifest.scenario.is_file() {
        manifest.scenario_sha256 = manifest.scenario_digest(sc)?;
    }
    manifest.strategy = opts.strategy;
    manifest.targets = opts.targets;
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
    Ok(Underway {
        sim,
        jsonl,
        trajectories,
        curve: Curve::default(),
        mid: None,
        files: Vec::new(),
    })
}

/// The loop: steps the simulation to the planned iterations, streaming each one, drawing the
/// iteration-0 figures after the first, keeping Fig. 1's middle map and the animation's frames,
/// and writing checkpoints. Returns whether a stop request ended it early.
fn drive(
    sc: &Scenario,
    opts: &RunOptions,
    plan: &Plan,
    u: &mut Underway,
    mut anim: Option<&mut super::anim::Animation>,
    world: &mut dyn World,
) -> Result<bool> {
    let out = &opts.out;
    let (iterations, mid_at) = (plan.iterations, plan.mid_at);
    let sim = &mut u.sim;
    sim.keep_history(Some(1));
    let bar = progress_bar(iterations, opts.progress, sim.iteration() as u64);
    let mut line = Vec::new();
    let mut interrupted = false;
    while (sim.iteration() as usize) < iterations {
        let rec = world.step(sim)?;
        stream_iteration(sc, sim, &rec, &mut u.jsonl, &mut u.trajectories, &mut line)?;
        if u.trajectories.len > opts.max_output_bytes {
            return Err(Error::Usage(format!(
                "{}: {} bytes after iteration {}, beyond --max-output {}; lower search.iterations or search.max_control_steps, raise search.dt, or allow more with --max-output",
                u.trajectories.path.display(),
                u.trajectories.len,
                rec.iteration,
                opts.max_output_bytes
            )));
        }
        u.curve.add(&rec);
        bar.set_message(format!("detected {:.1}%", rec.detected_fraction * 100.0));
        bar.set_position(sim.iteration() as u64);
        let done = sim.iteration() as usize;
        if opts.figures && done == 1 {
            // the iteration-0 figures need nothing from later iterations: draw them now
            let first = FirstIteration::capture(sim, opts.navfn_figures);
            draw_first(sc, out, &first, &mut u.files)?;
        }
        if opts.figures && done == mid_at && mid_at < iterations {
            let pos = sim.robots().iter().map(|r| r.position).collect();
            u.mid = Some((sim.pod()?, pos));
        }
        if let Some(a) = anim.as_mut() {
            animate_iteration(a, sc, sim, &rec, plan.frame_at.binary_search(&done).is_ok())?;
        }
        let done = done as u32;
        let stop = opts.stop.load(Ordering::SeqCst) && (done as usize) < iterations;
        let keep = world.checkpoints(sim);
        if (keep && stop)
            || opts
                .checkpoint_every
                .is_some_and(|k| k > 0 && done.is_multiple_of(k))
        {
            let ck = sim.checkpoint()?;
            write_checkpoint(out, &ck, u.jsonl.len, u.trajectories.len, u.mid.as_ref())?;
        }
        if stop {
            interrupted = true;
            break;
        }
    }
    bar.finish_and_clear();
    Ok(interrupted)
}

/// The end of a run, complete or interrupted after `iterations` of the plan: the final map,
/// `metrics.json`, Fig. 1, the detected-fraction curve and the animation; the checkpoint of a
/// complete run removed. An interrupted run returns [`Error::Interrupted`].
fn finish(
    sc: &Scenario,
    opts: &RunOptions,
    plan: &Plan,
    mut u: Underway,
    anim: Option<&super::anim::Animation>,
    interrupted: bool,
    world: &mut dyn World,
) -> Result<RunSummary> {
    let out = &opts.out;
    let iterations = plan.iterations;
    let (w, h) = (sc.grid.width, sc.grid.height);
    let sim = &mut u.sim;
    let final_pod = sim.pod()?;
    write_npy(&out.join("final_pod.npy"), &[h, w], &final_pod)?;
    u.files.push(out.join("final_pod.npy"));
    let comm = match world.finish(sim, out, &final_pod, u.curve.robot_iterations)? {
        Some((summary, files)) => {
            u.files.extend(files);
            Some(summary)
        }
        None => None,
    };
    u.files.push(out.join(TRAJECTORIES));
    u.files.push(out.join(JSONL));
    let medians = super::stage_medians(&u.curve.seconds);
    let fraction = u.curve.points.last().map(|p| p.fraction).unwrap_or(0.0);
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
        total_seconds: plan.start.elapsed().as_secs_f64(),
        iterations_done: sim.iteration(),
        iterations_planned: iterations,
        detected_fraction: fraction,
        interrupted,
        records: JSONL,
        strategy: sim.strategy().name(),
        hidden_targets: sim.hidden_targets(),
        utilisation: u.curve.utilisation(),
        goal_overhead_median: crate::cli::sweep::median(&u.curve.overheads),
        goals_ended: u.curve.overheads.len() as u64,
        goals_reached: u.curve.reached,
        comm: comm.clone(),
    };
    write_json(&out.join("metrics.json"), &metrics)?;
    u.files.push(out.join("metrics.json"));
    u.files.push(out.join(MANIFEST));
    if opts.figures {
        draw_end(sc, opts, plan, &mut u, &final_pod, anim)?;
    }
    if !interrupted {
        // the run is complete: its checkpoint would only invite a pointless resume
        let ck = out.join(CHECKPOINT);
        if ck.exists() {
            std::fs::remove_file(&ck).map_err(|e| Error::io(&ck, e))?;
        }
    }
    let sim = &u.sim;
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
        files: u.files,
        strategy: sim.strategy().name().into(),
        hidden_targets: sim.hidden_targets().to_vec(),
        utilisation: u.curve.utilisation(),
        goal_overhead_median: crate::cli::sweep::median(&u.curve.overheads),
        goals_ended: u.curve.overheads.len() as u64,
        goals_reached: u.curve.reached,
        comm,
    })
}

/// The figures of the end: Fig. 1 and the detected-fraction curve on one colour scale for the
/// maps ([`draw_last`]), then `search.gif` when the animation has frames.
fn draw_end(
    sc: &Scenario,
    opts: &RunOptions,
    plan: &Plan,
    u: &mut Underway,
    final_pod: &[f32],
    anim: Option<&super::anim::Animation>,
) -> Result<()> {
    let out = &opts.out;
    let scale = {
        let mut maps: Vec<&[f32]> = vec![&sc.pod];
        if let Some((m, _)) = &u.mid {
            maps.push(m);
        }
        maps.push(final_pod);
        figures::pod_scale(&maps, &sc.grid.blocked, opts.pod_scale)
    };
    let moments = Moments {
        initial: &sc.pod,
        mid: u
            .mid
            .as_ref()
            .map(|(m, p)| (plan.mid_at, m.as_slice(), p.as_slice())),
        final_pod,
        final_robots: u.sim.robots().iter().map(|r| r.position).collect(),
        scale,
    };
    draw_last(
        sc,
        out,
        &moments,
        &u.curve,
        u.sim.iteration() as usize,
        &mut u.files,
    )?;
    if let Some(a) = anim.filter(|a| a.frames() > 0) {
        let p = out.join("search.gif");
        with_atomic_path(&p, |t| a.write(t, &scale, 8))?;
        u.files.push(p);
    }
    Ok(())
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
