//! The search loop (paper, Sec. III-B): [`Simulation::step`] runs one iteration of all
//! stages, [`Simulation::run`] runs them all; [`plan_robot`] is the per-robot planner for a
//! robot that computes its own goal on board.
//!
//! # One iteration
//! [`Simulation::step`] is [`Simulation::plan`] (failures due now, the partition
//! [`stages`](Simulation::plan), then the strategy's goals: [`crate::strategy::Strategy::plan`]),
//! the built-in control law ([`Simulation::drive`]) and the one finishing path that
//! [`Simulation::observe`] shares: sensing along the paths, the motion model, the record.
//!
//! # Asynchronous execution
//! With [`crate::Execution::Async`] [`Simulation::step`] runs from one event to the next: the
//! robots whose drive ended plan, every robot drives on to the next end of a drive, and the drives
//! that end are sensed (`events.rs`, its module documentation has the rules and why no two robots
//! meet). [`Simulation::hops`] shows the drives in progress; [`Simulation::drive`] and
//! [`Simulation::observe`] are synchronous only.
//!
//! # What the simulation holds
//! Its configuration (grid, parameters, the team's derived parameters: set once), its state
//! (clock, robots, map mass, hidden targets, records: what a [`Checkpoint`] saves), the
//! per-iteration workspace (labels, navigation fields, paths: rebuilt every iteration), the
//! backend and the strategy, each in its own struct.

mod config;
mod decentral;
mod events;
mod external;
mod onboard;
mod paths;
mod record;
mod records;
mod replay;
mod stages;

#[cfg(feature = "zenoh")]
pub(crate) use decentral::check_decentralized;
pub use decentral::CommCounts;
pub use onboard::{plan_robot, RobotPlan, RobotView};
pub use paths::path_length;
pub use records::{Checkpoint, Goal, Hop, IterationRecord, Robot, RobotRecord, StageSeconds};
pub use replay::Drive;
#[cfg(feature = "zenoh")]
pub(crate) use stages::drive_robot;

use crate::backend::{Backend, BackendInfo, CpuBackend};
use crate::control::{self, ControlParams};
use crate::error::{Error, Result};
use crate::grid::{cell_centre, Grid};
use crate::motion::MotionRates;
use crate::navfn::{NavField, Stop};
use crate::params::Execution;
use crate::sampling::SampleParams;
use crate::scenario::{Failure, RobotParams, Scenario, SearchParams};
use crate::sensing::{self, SweepList};
use crate::strategy::{BuiltIn, Choice, IntoStrategy, PlanContext, Strategy};
use crate::targets::{self, HiddenTarget};
use crate::voronoi::LabelField;
use std::time::Instant;

/// What a simulation is given and derives once: the grid, the parameters, each robot's own.
pub(crate) struct Config {
    pub(crate) grid: Grid,
    pub(crate) params: SearchParams,
    /// Per robot id: its parameters, control parameters and fixed-point squared radius.
    pub(crate) team: Vec<RobotParams>,
    pub(crate) controls: Vec<ControlParams>,
    pub(crate) radius2: Vec<u32>,
    /// Per robot id: its group of equal `beta`; the groups' `beta`, ascending.
    pub(crate) beta_group: Vec<usize>,
    pub(crate) group_beta: Vec<f32>,
    pub(crate) failures: Vec<Failure>,
    /// Every robot as it started, by id.
    pub(crate) initial: Vec<Robot>,
    /// The map at the start of the search (the prior; a resumed search's too).
    pub(crate) prior: Vec<f32>,
    /// The motion model's rates (`[pod.motion]`), uploaded to the backend once.
    pub(crate) motion: Option<MotionRates>,
    /// The scenario's seed, and the robots it placed at random (`robots.random`), which a
    /// new seed redraws ([`Simulation::reset`]).
    pub(crate) scenario_seed: u64,
    pub(crate) random_robots: Option<usize>,
}

/// What changes from iteration to iteration and a checkpoint saves.
#[derive(Default)]
pub(crate) struct State {
    iteration: u32,
    time: f64,
    robots: Vec<Robot>,
    initial_mass: f64,
    mass: f64,
    hidden: Vec<HiddenTarget>,
    /// Looks so far ([`IterationRecord::looks`]).
    looks: u64,
    history: Vec<IterationRecord>,
    keep_history: Option<usize>,
    /// Asynchronous execution: each active robot's hop in progress (`None`: it plans next).
    hops: Vec<Option<Hop>>,
    /// Decentralized: the sensing records made so far (one per active robot and iteration).
    records_made: u64,
}

/// How an observed path went ([`Simulation::observe`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct PathFlags {
    left_region: bool,
    in_obstacle: bool,
}

/// The per-iteration buffers, rebuilt every iteration.
#[derive(Default)]
pub(crate) struct Workspace {
    labels: LabelField,
    fields: Vec<NavField>,
    goals: Vec<Option<(usize, usize)>>,
    cells: Vec<Option<u32>>,
    paths: Vec<Vec<[f64; 2]>>,
    tracks: Vec<Vec<[f64; 2]>>,
    outcomes: Vec<control::DriveOutcome>,
    next_homes: Vec<u32>,
    flags: Vec<PathFlags>,
    sweeps: SweepList,
    blocks: Vec<f32>,
    sites: Vec<[i32; 2]>,
    homes: Vec<u32>,
    /// The map read back for strategies that read it whole.
    map: Vec<f32>,
    /// Looks of this iteration ([`IterationRecord::looks`]), and the cells each sweep of the
    /// group being sensed saw ([`crate::sensing::sweep_lists`]).
    looks: u64,
    seen: Vec<Vec<u32>>,
    /// Geodesic partition: each cell's steps from its robot.
    dist: Vec<u32>,
    /// Per active robot: true when it chooses a goal in this iteration.
    replan: Vec<bool>,
    /// Asynchronous execution: the hops that ended in this iteration (they are sensed).
    finished: Vec<Option<Hop>>,
    /// Per active robot: its time driving towards a goal in this iteration.
    busy: Vec<f64>,
    /// [`Simulation::record_detection`]: on; per active robot its raw detection of this
    /// iteration and whether it sensed; per cell the sweeps that saw it (scratch); the map
    /// and the mass before the sensing.
    detect: bool,
    raw: Vec<f64>,
    sensed: Vec<bool>,
    hits: Vec<u32>,
    before: Vec<f32>,
    mass_before: f64,
    /// [`Simulation::partition_now`]: the next plan's partition, and the failures it applied
    /// (recorded by the next iteration).
    next: LabelField,
    pending_failed: Vec<u32>,
    /// The ids of the robots of the last plan (label order).
    plan_ids: Vec<u32>,
}

/// What [`Simulation::plan`] leaves for the rest of the iteration.
struct PlanState {
    failed: Vec<u32>,
    /// Seconds of the labels, sampling and navfn stages.
    seconds: StageSeconds,
    /// [`Simulation::set_goals`]: the strategy in use, put back when the iteration is
    /// committed (until then the given goals' strategy answers for the regions).
    displaced: Option<Box<dyn Strategy>>,
}

/// A search in progress.
pub struct Simulation {
    config: Config,
    state: State,
    work: Workspace,
    backend: Box<dyn Backend>,
    strategy: Box<dyn Strategy>,
    /// Set by [`Simulation::plan`], cleared when the iteration is committed.
    planned: Option<PlanState>,
    /// Decentralized runs: the agents and their messages ([`crate::agent`]).
    swarm: Option<decentral::Swarm>,
}

impl Simulation {
    /// A simulation of `scenario` on the CPU backend.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        Self::with_backend(scenario, Box::new(CpuBackend::new()))
    }

    /// A simulation of `scenario` on `backend` (validates the scenario first).
    pub fn with_backend(scenario: &Scenario, backend: Box<dyn Backend>) -> Result<Self> {
        Self::build(scenario, backend, true)
    }

    /// [`Simulation::with_backend`]; `require_mass = false` accepts a map without mass (a
    /// resumed run's, searched down to nothing: the run it continues went on with it).
    fn build(
        scenario: &Scenario,
        mut backend: Box<dyn Backend>,
        require_mass: bool,
    ) -> Result<Self> {
        scenario.validate_with(require_mass)?;
        let config = Config::of(scenario)?;
        let n = scenario.robots.len();
        let max_points = config.sweep_points(n);
        backend.prepare(
            &config.grid,
            &scenario.pod,
            n,
            max_points,
            config.params.samples,
        )?;
        if let Some(rates) = &config.motion {
            backend.prepare_motion(rates)?;
        }
        let mut work = Workspace::default();
        backend.mass_blocks(&mut work.blocks)?;
        let mass = sensing::total_mass(&work.blocks);
        let state = State {
            iteration: 0,
            time: 0.0,
            robots: config.initial.clone(),
            initial_mass: mass,
            mass,
            hidden: Vec::new(),
            looks: 0,
            history: Vec::new(),
            keep_history: None,
            hops: Vec::new(),
            records_made: 0,
        };
        Ok(Simulation {
            config,
            state,
            work,
            backend,
            strategy: BuiltIn::VoronoiMc.make(),
            planned: None,
            swarm: decentral::swarm_of(scenario)?,
        })
    }

    /// The backend in use.
    pub fn backend_info(&self) -> BackendInfo {
        self.backend.info()
    }

    /// The backend's kernel times since the last call ([`Backend::kernel_times`]).
    pub fn kernel_times(&mut self) -> Result<Vec<crate::backend::KernelTime>> {
        self.backend.kernel_times()
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.config.grid
    }

    /// The search parameters.
    pub fn params(&self) -> &SearchParams {
        &self.config.params
    }

    /// The active robots, in partition order (ascending id).
    pub fn robots(&self) -> &[Robot] {
        &self.state.robots
    }

    /// The active robots' positions `(x, y)`, in partition order.
    pub fn positions(&self) -> Vec<[f64; 2]> {
        self.state.robots.iter().map(|r| r.position).collect()
    }

    /// Iterations done so far.
    pub fn iteration(&self) -> u32 {
        self.state.iteration
    }

    /// The partition of the last iteration (robot `i` of [`Simulation::robots`] owns label `i`).
    pub fn labels(&self) -> &LabelField {
        &self.work.labels
    }

    /// The ids of the robots of the last plan, in label order (label `i` is robot
    /// `labels_ids()[i]`; empty before the first plan).
    pub fn labels_ids(&self) -> &[u32] {
        &self.work.plan_ids
    }

    /// Asynchronous execution: each active robot's drive in progress after the last iteration
    /// (`None`: its drive ended and it plans in the next iteration; empty in synchronous
    /// execution).
    pub fn hops(&self) -> &[Option<Hop>] {
        &self.state.hops
    }

    /// The goal vertices `(col, row)` of the last iteration, per active robot.
    pub fn goals(&self) -> &[Option<(usize, usize)>] {
        &self.work.goals
    }

    /// The cell (row-major index) each active robot's strategy chose in the last iteration
    /// (its goal vertex is a corner of it).
    pub fn goal_cells(&self) -> &[Option<u32>] {
        &self.work.cells
    }

    /// The navigation fields of the last iteration, per active robot (computed as far as the
    /// robot needed; use [`Simulation::full_navigation_field`] for the whole field).
    pub fn navigation_fields(&self) -> &[NavField] {
        &self.work.fields
    }

    /// The path of each active robot in the last iteration: its start, then its position after
    /// each control step.
    pub fn paths(&self) -> &[Vec<[f64; 2]>] {
        &self.work.paths
    }

    /// The exact trajectory of each active robot in the last iteration: its start, then the end
    /// of every straight segment the control law drove (what
    /// [`crate::sensing::SensingMode::Swept`] senses).
    pub fn tracks(&self) -> &[Vec<[f64; 2]>] {
        &self.work.tracks
    }

    /// The parameters of robot `id` (scenario index).
    pub fn robot_params(&self, id: u32) -> Option<RobotParams> {
        self.config.team.get(id as usize).copied()
    }

    /// Time since the start of the search (the sum of the iterations' durations).
    pub fn time(&self) -> f64 {
        self.state.time
    }

    /// The records of the iterations so far: all of them, or the last ones only after
    /// [`Simulation::keep_history`].
    pub fn history(&self) -> &[IterationRecord] {
        &self.state.history
    }

    /// Keep the records of only the last `last` iterations (`None`: all, the default), so that
    /// memory stays flat over long runs whose records are streamed elsewhere.
    pub fn keep_history(&mut self, last: Option<usize>) {
        self.state.keep_history = last;
        self.trim_history();
    }

    fn trim_history(&mut self) {
        if let Some(k) = self.state.keep_history {
            let n = self.state.history.len();
            if n > k {
                self.state.history.drain(..n - k);
            }
        }
    }

    /// An error when called between [`Simulation::plan`] and [`Simulation::observe`].
    fn between_iterations(&self, what: &str) -> Result<()> {
        match self.planned {
            Some(_) => Err(Error::Usage(format!(
                "cannot {what} between plan() and observe(): finish the iteration first"
            ))),
            None => Ok(()),
        }
    }

    /// Everything needed to continue this search exactly where it is (between iterations).
    pub fn checkpoint(&mut self) -> Result<Checkpoint> {
        self.between_iterations("checkpoint")?;
        if self.swarm.is_some() {
            return Err(Error::Usage(
                "decentralized runs cannot be checkpointed yet (the agents' maps and messages are not saved)".into(),
            ));
        }
        Ok(Checkpoint {
            iteration: self.state.iteration,
            time: self.state.time,
            initial_mass: self.state.initial_mass,
            robots: self.state.robots.clone(),
            pod: self.pod()?,
            strategy: self.strategy.name().into(),
            targets: self.state.hidden.clone(),
            progress: self.strategy.progress(),
            looks: self.state.looks,
            hops: self.state.hops.iter().flatten().cloned().collect(),
        })
    }

    /// Continues the search of `scenario` from `checkpoint` on `backend`: the next iteration,
    /// the map, the robots, the clock and the (built-in) strategy are the checkpoint's, so the
    /// run goes on exactly as if it had not stopped.
    pub fn resume(
        scenario: &Scenario,
        backend: Box<dyn Backend>,
        checkpoint: &Checkpoint,
    ) -> Result<Self> {
        let strategy: BuiltIn = checkpoint.strategy.parse().map_err(|e: crate::strategy::UnknownStrategy| {
            Error::Usage(format!(
                "checkpoint does not fit the scenario: {e} (resume a strategy of your own with Simulation::resume_with)"
            ))
        })?;
        Self::resume_with(scenario, backend, checkpoint, strategy)
    }

    /// [`Simulation::resume`] with `strategy`, the one the checkpoint was taken with (its name
    /// must be the checkpoint's): for strategies of your own.
    pub fn resume_with(
        scenario: &Scenario,
        backend: Box<dyn Backend>,
        checkpoint: &Checkpoint,
        strategy: impl IntoStrategy,
    ) -> Result<Self> {
        let strategy = strategy.into_strategy();
        let bad = |m: String| Error::Usage(format!("checkpoint does not fit the scenario: {m}"));
        let cells = scenario.grid.cells();
        if checkpoint.pod.len() != cells {
            return Err(bad(format!(
                "{} map values for {cells} cells",
                checkpoint.pod.len()
            )));
        }
        for r in &checkpoint.robots {
            if r.id as usize >= scenario.robots.len() || r.home as usize >= cells {
                return Err(bad(format!("robot {} (home {})", r.id, r.home)));
            }
        }
        if checkpoint.robots.is_empty() {
            return Err(bad("no robots".into()));
        }
        if checkpoint.targets.iter().any(|t| t.cell as usize >= cells) {
            return Err(bad("a hidden target outside the grid".into()));
        }
        if let Some(h) = checkpoint
            .hops
            .iter()
            .find(|h| !events::hop_fits(h, &checkpoint.robots, cells))
        {
            return Err(bad(format!("the hop of robot {} does not fit", h.id)));
        }
        if !(checkpoint.time.is_finite() && checkpoint.time >= 0.0) {
            return Err(bad(format!("search time {}", checkpoint.time)));
        }
        let mut ids: Vec<u32> = checkpoint.hops.iter().map(|h| h.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad(format!("two drives in progress of robot {}", w[0])));
        }
        if !checkpoint.hops.is_empty() && scenario.params.execution == Execution::Sync {
            return Err(bad(
                "it holds drives in progress of asynchronous execution, and the scenario's is synchronous (search.execution)".into(),
            ));
        }
        if strategy.name() != checkpoint.strategy {
            return Err(bad(format!(
                "it was taken with strategy `{}`, not `{}`",
                crate::scenario::input::quote(&checkpoint.strategy),
                strategy.name()
            )));
        }
        scenario.validate()?;
        let mut sc = scenario.clone();
        sc.pod.clone_from(&checkpoint.pod);
        let mut sim = Simulation::build(&sc, backend, false)?;
        sim.config.prior.clone_from(&scenario.pod);
        sim.set_strategy(strategy)?;
        sim.strategy.restore(&checkpoint.progress);
        let s = &mut sim.state;
        s.iteration = checkpoint.iteration;
        s.time = checkpoint.time;
        s.initial_mass = checkpoint.initial_mass;
        s.robots.clone_from(&checkpoint.robots);
        s.hidden.clone_from(&checkpoint.targets);
        s.looks = checkpoint.looks;
        s.hops = s
            .robots
            .iter()
            .map(|r| checkpoint.hops.iter().find(|h| h.id == r.id).cloned())
            .collect();
        Ok(sim)
    }

    /// The strategy in use ([`Simulation::set_strategy`]; default
    /// [`crate::strategy::VoronoiMc`], the paper's).
    pub fn strategy(&self) -> &dyn Strategy {
        &*self.strategy
    }

    /// Chooses how the robots pick their goals from the next iteration on: a
    /// [`BuiltIn`] strategy or any `Box<dyn Strategy>` ([`crate::strategy`]).
    pub fn set_strategy(&mut self, strategy: impl IntoStrategy) -> Result<()> {
        self.between_iterations("change the strategy")?;
        let strategy = strategy.into_strategy();
        if self.swarm.is_some() {
            crate::agent::check_strategy(strategy.name())?;
        }
        self.strategy = strategy;
        Ok(())
    }

    /// Hides `k` targets drawn from the current map (the prior) with the scenario's seed
    /// ([`crate::targets`]); replaces any hidden before. Each iteration's record counts those
    /// detected so far ([`IterationRecord::targets_found`]).
    pub fn hide_targets(&mut self, k: usize) -> Result<()> {
        targets::check_count(k).map_err(|m| Error::Usage(format!("{k} hidden targets: {m}")))?;
        if k > 0 && self.state.mass.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::Usage(
                "hidden targets need a map with positive mass to draw them from".into(),
            ));
        }
        let pod = self.pod()?;
        self.state.hidden = targets::draw(&pod, k, self.config.params.seed);
        Ok(())
    }

    /// The hidden targets: where each is and when it was detected.
    pub fn hidden_targets(&self) -> &[HiddenTarget] {
        &self.state.hidden
    }

    /// POD mass at the start.
    pub fn initial_mass(&self) -> f64 {
        self.state.initial_mass
    }

    /// POD mass now.
    pub fn mass(&self) -> f64 {
        self.state.mass
    }

    /// The current POD map (row-major).
    pub fn pod(&mut self) -> Result<Vec<f32>> {
        let mut v = Vec::new();
        self.backend.read_pod(&mut v)?;
        Ok(v)
    }

    /// The whole navigation function of active robot `i` for its last goal (`None` when it
    /// had none), over its box.
    pub fn full_navigation_field(&self, i: usize) -> Option<NavField> {
        let g = self.work.goals.get(i).copied().flatten()?;
        let mut f = NavField::default();
        let (labels, me) = self.region(i);
        f.prepare(labels, me, labels.boxes[me]);
        f.search(g, Stop::Never);
        Some(f)
    }

    /// Removes the robot with id `id` (a failed robot); from the next iteration on the others
    /// partition its area among themselves.
    pub fn remove_robot(&mut self, id: u32) -> Result<()> {
        let i = self
            .state
            .robots
            .iter()
            .position(|r| r.id == id)
            .ok_or_else(|| Error::Usage(format!("no active robot with id {id}")))?;
        if self.state.robots.len() == 1 {
            return Err(Error::Usage("cannot remove the last robot".into()));
        }
        self.between_iterations("remove a robot")?;
        self.state.robots.remove(i);
        if i < self.state.hops.len() {
            self.state.hops.remove(i);
        }
        if i < self.work.fields.len() {
            self.work.fields.remove(i);
        }
        Ok(())
    }

    /// The region active robot `i` moves in under the current strategy: a label field and the
    /// label of its own cells ([`Strategy::region`]: its cell of the partition of the last
    /// iteration, its initial cell for the lawnmower, the whole free space for greedy and
    /// random).
    pub fn region(&self, i: usize) -> (&LabelField, usize) {
        self.strategy
            .region(&self.work.labels, &self.state.robots[i], i)
    }

    /// The sample parameters of the current iteration.
    pub fn sample_params(&self) -> SampleParams {
        SampleParams::new(&self.config.params, self.state.iteration)
    }

    /// Runs `f` with the context the strategy plans from in the current iteration (the
    /// labels of the last [`Simulation::plan`]): for timing or testing one strategy stage by
    /// hand. Nothing is committed.
    pub fn plan_context<R>(&mut self, f: impl FnOnce(&mut PlanContext<'_>) -> R) -> R {
        let mut ctx = context(
            &self.config,
            &self.state,
            &mut self.work,
            &mut *self.backend,
        );
        f(&mut ctx)
    }

    /// Stages 1-4 for the current positions: applies the failures due now, then the partition
    /// and the strategy's goals with their navigation functions
    /// ([`Simulation::navigation_fields`]); returns each active robot's goal (`None` when it
    /// has none). Nobody moves: finish the iteration with [`Simulation::observe`] (the robots'
    /// own paths) or [`Simulation::drive`] (the built-in control law). Calling it again before
    /// that returns the same plan.
    pub fn plan(&mut self) -> Result<Vec<Option<Goal>>> {
        if self.planned.is_none() {
            // a plan that fails changes nothing: the robots due to fail are back, with their
            // drives in progress
            let (robots, hops) = (self.state.robots.clone(), self.state.hops.clone());
            let planned = self.plan_stages();
            let (failed, [t0, t1, t2], sampling) = match planned {
                Ok(p) => p,
                Err(e) => {
                    self.state.robots = robots;
                    self.state.hops = hops;
                    return Err(e);
                }
            };
            let labels = (t1 - t0).as_secs_f64();
            self.planned = Some(PlanState {
                failed,
                displaced: None,
                seconds: StageSeconds {
                    labels,
                    sampling,
                    navfn: ((t2 - t1).as_secs_f64() - sampling).max(0.0),
                    ..StageSeconds::default()
                },
            });
        }
        let w = self.config.grid.width;
        Ok(self
            .state
            .robots
            .iter()
            .zip(self.work.goals.iter().zip(&self.work.cells))
            .map(|(r, (g, c))| match (g, c) {
                (Some(v), Some(c)) => Some(Goal {
                    id: r.id,
                    vertex: *v,
                    cell: *c,
                    centre: cell_centre(*c as usize, w),
                }),
                _ => None,
            })
            .collect())
    }

    /// The failures due, the labels and the strategy's plan, checked ([`Simulation::plan`]):
    /// the ids that failed, the stage instants and the sampling seconds.
    fn plan_stages(&mut self) -> Result<(Vec<u32>, [Instant; 3], f64)> {
        let mut failed = std::mem::take(&mut self.work.pending_failed);
        failed.extend(self.apply_failures()?);
        self.work.plan_ids.clear();
        let ids = self.state.robots.iter().map(|r| r.id);
        self.work.plan_ids.extend(ids);
        let t0 = Instant::now();
        self.stage_labels()?;
        let asynchronous = self.config.params.execution == Execution::Async;
        if asynchronous {
            self.replanning();
            self.reserve_hops()?;
        } else {
            self.work.replan.clear();
            self.work.replan.resize(self.state.robots.len(), true);
        }
        let t1 = Instant::now();
        let (choices, sampling) = if self.swarm.is_some() {
            (self.plan_agents()?, 0.0)
        } else {
            let mut ctx = context(
                &self.config,
                &self.state,
                &mut self.work,
                &mut *self.backend,
            );
            let choices = self.strategy.plan(&mut ctx)?;
            (choices, ctx.sampling_seconds)
        };
        let t2 = Instant::now();
        self.set_choices(&choices)?;
        Ok((failed, [t0, t1, t2], sampling))
    }

    /// Keeps the strategy's `choices` as this iteration's goals; an error when it gave a
    /// wrong number of them or a cell outside the grid.
    fn set_choices(&mut self, choices: &[Option<Choice>]) -> Result<()> {
        let n = self.state.robots.len();
        let cells = self.config.grid.cells();
        let name = self.strategy.name();
        if choices.len() != n || self.work.fields.len() != n {
            return Err(Error::Usage(format!(
                "strategy {name}: {} goals and {} navigation fields for {n} active robots",
                choices.len(),
                self.work.fields.len()
            )));
        }
        if let Some(c) = choices.iter().flatten().find(|c| c.cell as usize >= cells) {
            return Err(Error::Usage(format!(
                "strategy {name}: goal cell {} outside the {cells}-cell grid",
                c.cell
            )));
        }
        self.work.goals.clear();
        self.work.cells.clear();
        for (i, c) in choices.iter().enumerate() {
            let hop = self.state.hops.get(i).and_then(|h| h.as_ref());
            let (goal, cell) = match hop {
                Some(h) => (h.goal, h.cell), // under way: its choice is ignored
                None => (c.map(|c| c.vertex), c.map(|c| c.cell)),
            };
            self.work.goals.push(goal);
            self.work.cells.push(cell);
        }
        Ok(())
    }

    /// The built-in control law for the planned iteration: each active robot's exact path
    /// (its start, then every straight segment's end), as [`Simulation::observe`] takes it.
    /// Moves nobody; [`Simulation::step`] is [`Simulation::plan`], this, and
    /// [`Simulation::observe`] in one.
    pub fn drive(&mut self) -> Result<Vec<Vec<[f64; 2]>>> {
        self.synchronous("drive")?;
        self.plan()?;
        self.stage_control();
        Ok(self.work.tracks.clone())
    }

    /// Finishes the planned iteration with the paths the robots actually drove (one polyline
    /// per active robot, in grid coordinates, from wherever their own controllers took them; a
    /// path that does not start at the robot's position is taken to start there). Applies the
    /// sensing of [`SearchParams::sensing`] along them, moves the robots to their ends and
    /// records the iteration; its `time` is the longest `length / u_max` of the paths. A path
    /// that leaves the robot's region or crosses the inside of an obstacle cell is accepted and
    /// reported in the record (`left_region`, `in_obstacle`); one that leaves the grid, holds a
    /// non-finite point or ends inside an obstacle, or a wrong number of paths, is an error (and
    /// nothing changes).
    pub fn observe(&mut self, paths: &[Vec<[f64; 2]>]) -> Result<&IterationRecord> {
        self.synchronous("observe")?;
        self.plan()?;
        self.check_observed(paths)?;
        let t3 = Instant::now();
        let elapsed = self.take_observed(paths);
        let seconds = StageSeconds {
            control: 0.0,
            ..self.plan_seconds()
        };
        self.finish(elapsed, seconds, t3)
    }

    /// Runs one iteration: labels, the strategy's goals and their navigation functions
    /// ([`Simulation::plan`]), control ([`Simulation::drive`]), sensing, motion, the record.
    pub fn step(&mut self) -> Result<&IterationRecord> {
        self.plan()?;
        let t3 = Instant::now();
        let elapsed = match self.config.params.execution {
            Execution::Async => {
                self.start_hops();
                self.advance_hops()
            }
            Execution::Sync => {
                self.stage_control();
                self.work.finished.clear();
                let work = &self.work;
                let most_steps = work.outcomes.iter().map(|o| o.steps).max().unwrap_or(1);
                // an iteration lasts at least one control step: sensing takes time (crate::bound)
                most_steps.max(1) as f64 * self.config.params.dt
            }
        };
        let t4 = Instant::now();
        self.work.flags.clear();
        let n = self.state.robots.len();
        self.work.flags.resize(n, PathFlags::default());
        let seconds = StageSeconds {
            control: (t4 - t3).as_secs_f64(),
            ..self.plan_seconds()
        };
        self.finish(elapsed, seconds, t4)?;
        self.exchange();
        Ok(self.state.history.last().expect("just recorded"))
    }

    /// The plan's stage seconds (labels, sampling, navfn).
    fn plan_seconds(&self) -> StageSeconds {
        self.planned.as_ref().map(|p| p.seconds).unwrap_or_default()
    }

    /// The one end of every iteration, after the paths are known (`t` when control ended):
    /// the motion model's sub-steps checked before anything changes, sensing along the
    /// paths, the motion stage, the record.
    fn finish(
        &mut self,
        elapsed: f64,
        mut seconds: StageSeconds,
        t: Instant,
    ) -> Result<&IterationRecord> {
        let step = match &self.config.motion {
            Some(rates) => rates.substeps(elapsed)?,
            None => None,
        };
        self.stage_sensing()?;
        let t1 = Instant::now();
        self.advance_motion(step)?;
        let t2 = Instant::now();
        seconds.sensing = (t1 - t).as_secs_f64();
        seconds.motion = (t2 - t1).as_secs_f64();
        seconds.total = seconds.labels
            + seconds.sampling
            + seconds.navfn
            + seconds.control
            + seconds.sensing
            + seconds.motion;
        Ok(self.commit(elapsed, seconds))
    }

    /// Runs `iterations` iterations, calling `progress` after each.
    pub fn run(
        &mut self,
        iterations: usize,
        mut progress: impl FnMut(&IterationRecord),
    ) -> Result<()> {
        for _ in 0..iterations {
            let rec = self.step()?;
            progress(rec);
        }
        Ok(())
    }
}

/// The context a strategy plans from, borrowed from the simulation's parts.
fn context<'a>(
    config: &'a Config,
    state: &'a State,
    work: &'a mut Workspace,
    backend: &'a mut dyn Backend,
) -> PlanContext<'a> {
    PlanContext {
        grid: &config.grid,
        params: &config.params,
        team: &config.team,
        robots: &state.robots,
        initial: &config.initial,
        prior: &config.prior,
        partition: &work.labels,
        iteration: state.iteration,
        time: state.time,
        replan: &work.replan,
        fields: &mut work.fields,
        sampling_seconds: 0.0,
        backend,
        map: &mut work.map,
    }
}

/// `max(0, 1 - mass / initial)` (0 without initial mass): the detected fraction, the
/// probability of success so far. At least 0: motion may add an `f32` rounding's worth of
/// mass ([`crate::motion`]).
pub fn detected_fraction(mass: f64, initial: f64) -> f64 {
    if initial > 0.0 {
        (1.0 - mass / initial).max(0.0)
    } else {
        0.0
    }
}
