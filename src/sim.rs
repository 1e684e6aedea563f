//! The search loop (paper, Sec. III-B): [`Simulation::step`] runs one iteration of all
//! stages, [`Simulation::run`] runs them all; [`plan_robot`] is the per-robot planner for a
//! robot that computes its own goal on board.

use crate::backend::{Backend, BackendInfo, CpuBackend};
use crate::control::{self, ControlParams};
use crate::error::{Error, Result};
use crate::grid::{cell_centre, to_fixed, Grid};
use crate::motion::{self, MotionRates};
use crate::navfn::{nearest_corner, NavField, Stop};
use crate::sampling::{self, Candidates, SampleParams};
use crate::scenario::{Failure, RobotParams, Scenario, SearchParams};
use crate::sensing::{self, SensingMode, SweepList};
use crate::strategy::Strategy;
use crate::targets::{self, HiddenTarget};
use crate::voronoi::{self, LabelField};
use nalgebra::Point2;
use rayon::prelude::*;
use std::time::Instant;

/// One robot of the team.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Robot {
    /// Stable id (its index in the scenario); kept when other robots are removed.
    pub id: u32,
    /// Position `(x, y)` in cells.
    pub position: [f64; 2],
    /// The cell of `D_i` it stands in (row-major index); it keeps that cell in the next
    /// partition (see [`crate::voronoi`]).
    pub home: u32,
}

/// Wall-clock seconds spent in each stage of one iteration.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageSeconds {
    /// Voronoi labels (with the GPU: dispatch and read-back).
    pub labels: f64,
    /// Monte Carlo samples and candidate selection.
    pub sampling: f64,
    /// Feasibility and navigation functions (for the baseline strategies, which draw no samples:
    /// their goal choice and navigation functions).
    pub navfn: f64,
    /// Control-law integration.
    pub control: f64,
    /// Sensing decay and the remaining-mass reduction.
    pub sensing: f64,
    /// The motion model's sub-steps and the remaining mass after them (zero without one).
    #[serde(default)]
    pub motion: f64,
    /// The whole iteration.
    pub total: f64,
}

/// What one robot did in one iteration.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotRecord {
    /// Robot id.
    pub id: u32,
    /// Position at the start of the iteration.
    pub start: [f64; 2],
    /// Goal vertex `(x, y)`, or `None` when no candidate was reachable (the robot stays).
    pub goal: Option<[f64; 2]>,
    /// The sampled cell's centre `(x, y)`, where the final leg from the goal vertex ends.
    pub target: Option<[f64; 2]>,
    /// True when the robot reached the target within the iteration.
    pub reached: bool,
    /// Position at the end.
    pub end: [f64; 2],
    /// Control steps taken.
    pub steps: usize,
    /// Length of the path driven, in cells.
    pub distance: f64,
    /// True when a vertex of an observed path ([`Simulation::observe`]) lay outside the
    /// robot's `D_i` (never with the built-in control law).
    pub left_region: bool,
    /// True when a vertex of an observed path lay strictly inside an obstacle cell.
    pub in_obstacle: bool,
}

/// One robot's goal for the current iteration ([`Simulation::plan`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// Robot id.
    pub id: u32,
    /// The goal vertex `(col, row)` its navigation function leads to.
    pub vertex: (usize, usize),
    /// The sampled cell (row-major index), which has `vertex` as a corner.
    pub cell: u32,
    /// The sampled cell's centre `(x, y)`: where the final leg ends.
    pub target: [f64; 2],
}

/// The metrics of one iteration.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IterationRecord {
    /// Iteration number (0-based).
    pub iteration: u32,
    /// Duration of the iteration: the most control steps any robot took, times `dt`.
    pub time: f64,
    /// Time since the start of the search, this iteration included.
    pub cumulative_time: f64,
    /// Robots (ids) that failed before this iteration.
    pub failed: Vec<u32>,
    /// POD mass left after the iteration's sensing.
    pub mass: f64,
    /// `max(0, 1 - mass / initial mass)` (motion may add an f32 rounding of mass).
    pub detected_fraction: f64,
    /// Per robot.
    pub robots: Vec<RobotRecord>,
    /// Hidden targets ([`Simulation::hide_targets`]) detected so far, this iteration included.
    #[serde(default)]
    pub targets_found: u32,
    /// Per stage.
    pub seconds: StageSeconds,
}

/// A search in progress.
pub struct Simulation {
    grid: Grid,
    params: SearchParams,
    /// Per robot id: its parameters, control parameters and fixed-point squared radius.
    team: Vec<RobotParams>,
    controls: Vec<ControlParams>,
    radius2: Vec<u32>,
    /// Per robot id: its group of equal `beta`; the groups' `beta`, ascending.
    beta_group: Vec<usize>,
    group_beta: Vec<f32>,
    failures: Vec<Failure>,
    time: f64,
    robots: Vec<Robot>,
    backend: Box<dyn Backend>,
    iteration: u32,
    labels: LabelField,
    cands: Candidates,
    fields: Vec<NavField>,
    goals: Vec<Option<(usize, usize)>>,
    targets: Vec<Option<u32>>,
    paths: Vec<Vec<[f64; 2]>>,
    tracks: Vec<Vec<[f64; 2]>>,
    outcomes: Vec<control::DriveOutcome>,
    sweeps: SweepList,
    history: Vec<IterationRecord>,
    keep_history: Option<usize>,
    initial_mass: f64,
    mass: f64,
    blocks: Vec<f32>,
    sites: Vec<[i32; 2]>,
    homes: Vec<u32>,
    /// Set by [`Simulation::plan`], cleared when the iteration is committed.
    planned: Option<PlanState>,
    flags: Vec<(bool, bool)>,
    ids: Vec<u32>,
    next_homes: Vec<u32>,
    strategy: Strategy,
    hidden: Vec<HiddenTarget>,
    /// Per robot id: the strategy's own progress (see [`Checkpoint::progress`]).
    progress: Vec<u32>,
    /// The scenario's file (for messages), or `<scenario>`.
    source: std::path::PathBuf,
    /// The memory the run was admitted with ([`crate::admission`]).
    need: u64,
    /// The scenario's starting sites and homes (the lawnmower's fixed partition).
    initial_sites: Vec<[i32; 2]>,
    initial_homes: Vec<u32>,
    /// The regions of the strategies that do not move in the current partition, made on first
    /// use: the initial partition and each robot id's waypoints (lawnmower), the free space.
    fixed: Option<(LabelField, Vec<Vec<u32>>)>,
    free: Option<LabelField>,
    /// The free cells (row-major), with `free`.
    free_cells: Vec<u32>,
    /// The map on the CPU, for the strategies that read it whole.
    pod_cpu: Vec<f32>,
    /// Per active robot, the index of its lawnmower waypoint in this iteration.
    waypoint: Vec<Option<u32>>,
    /// The motion model's rates (`[pod.motion]`), uploaded to the backend once.
    motion: Option<MotionRates>,
}

/// A search's state between iterations ([`Simulation::checkpoint`], [`Simulation::resume`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// The next iteration.
    pub iteration: u32,
    /// Search time so far.
    pub time: f64,
    /// POD mass at the start of the search.
    pub initial_mass: f64,
    /// The active robots.
    pub robots: Vec<Robot>,
    /// The map now (row-major).
    pub pod: Vec<f32>,
    /// The strategy in use.
    #[serde(default)]
    pub strategy: Strategy,
    /// The hidden targets ([`Simulation::hide_targets`]).
    #[serde(default)]
    pub targets: Vec<HiddenTarget>,
    /// Per robot id: the strategy's own progress (the lawnmower's next waypoint).
    #[serde(default)]
    pub progress: Vec<u32>,
}

/// What [`Simulation::plan`] leaves for the rest of the iteration.
#[derive(Clone, Debug)]
struct PlanState {
    failed: Vec<u32>,
    /// Seconds of labels, sampling, navfn.
    seconds: [f64; 3],
}

/// A baseline's goal: the goal vertex, the cell, the lawnmower waypoint index.
type Chosen = ((usize, usize), u32, Option<u32>);

/// Outcome of walking a candidate list.
enum Plan {
    /// The goal vertex and the sampled cell it is a corner of.
    Goal((usize, usize), u32),
    NoGoal,
    /// All `k` candidates given were valid and unreachable: the full list is needed.
    Exhausted,
}

fn try_candidates(
    field: &mut NavField,
    width: usize,
    pos: [f64; 2],
    home: u32,
    cells: impl Iterator<Item = u32>,
    k: usize,
) -> Plan {
    let home_rc = (home as usize / width, home as usize % width);
    let mut tried = 0;
    for cell in cells {
        tried += 1;
        let g = nearest_corner(cell as usize, width, pos);
        if field.is_dead(g.0, g.1) {
            continue;
        }
        if field
            .search(g, Stop::Robot(home_rc.0, home_rc.1))
            .reached_robot
        {
            return Plan::Goal(g, cell);
        }
        field.mark_dead();
    }
    if tried == k {
        Plan::Exhausted
    } else {
        Plan::NoGoal
    }
}

impl Simulation {
    /// A simulation of `scenario` on the CPU backend.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        Self::with_backend(scenario, Box::new(CpuBackend::new()))
    }

    /// A simulation of `scenario` on `backend` (validates the scenario first).
    pub fn with_backend(scenario: &Scenario, mut backend: Box<dyn Backend>) -> Result<Self> {
        scenario.validate()?;
        let cells = scenario.grid.cells() as u64;
        let motion = scenario.motion.is_some() as u64 * crate::admission::BYTES_PER_MOTION_CELL;
        let need = crate::admission::estimate(
            cells,
            scenario.robots.len() as u64,
            scenario.params.samples as u64,
        )
        .saturating_add(cells.saturating_mul(motion));
        let file = scenario
            .source
            .clone()
            .unwrap_or_else(|| "<scenario>".into());
        crate::admission::check(&file, "scenario", need)?;
        let p = scenario.params.clone();
        let grid = scenario.grid.clone();
        let n = scenario.robots.len();
        let max_points = n * 4 * (p.max_control_steps as usize).max(16);
        backend.prepare(&grid, &scenario.pod, n, max_points, p.samples)?;
        let team: Vec<RobotParams> = (0..n).map(|i| scenario.robot_params(i)).collect();
        let controls = team
            .iter()
            .map(|t| ControlParams {
                u_max: t.u_max,
                dt: p.dt,
                max_steps: p.max_control_steps,
                goal_tolerance: p.goal_tolerance,
            })
            .collect();
        let radius2 = team
            .iter()
            .map(|t| sensing::radius2_fixed(t.sensing_radius))
            .collect();
        let mut group_beta: Vec<f32> = team.iter().map(|t| t.beta as f32).collect();
        group_beta.sort_by(f32::total_cmp);
        group_beta.dedup();
        let beta_group = team
            .iter()
            .map(|t| {
                group_beta
                    .iter()
                    .position(|&b| b == t.beta as f32)
                    .expect("listed")
            })
            .collect();
        let robots: Vec<Robot> = scenario
            .robots
            .iter()
            .zip(scenario.home_cells())
            .enumerate()
            .map(|(i, (&position, home))| Robot {
                id: i as u32,
                position,
                home,
            })
            .collect();
        let initial_sites = robots.iter().map(|r| to_fixed(r.position)).collect();
        let initial_homes = robots.iter().map(|r| r.home).collect();
        let motion = scenario.motion.as_ref().map(|m| MotionRates::new(&grid, m));
        if let Some(rates) = &motion {
            backend.prepare_motion(rates)?;
        }
        let mut blocks = Vec::new();
        backend.mass_blocks(&mut blocks)?;
        let mass = sensing::total_mass(&blocks);
        Ok(Simulation {
            team,
            controls,
            radius2,
            beta_group,
            group_beta,
            failures: scenario.failures.clone(),
            time: 0.0,
            grid,
            params: p,
            robots,
            backend,
            iteration: 0,
            labels: LabelField::default(),
            cands: Candidates::default(),
            fields: Vec::new(),
            goals: Vec::new(),
            targets: Vec::new(),
            paths: Vec::new(),
            tracks: Vec::new(),
            outcomes: Vec::new(),
            sweeps: SweepList::default(),
            history: Vec::new(),
            keep_history: None,
            initial_mass: mass,
            mass,
            blocks,
            sites: Vec::new(),
            homes: Vec::new(),
            planned: None,
            flags: Vec::new(),
            ids: Vec::new(),
            next_homes: Vec::new(),
            strategy: Strategy::VoronoiMc,
            hidden: Vec::new(),
            progress: vec![0; n],
            initial_sites,
            initial_homes,
            source: file,
            need,
            fixed: None,
            free: None,
            free_cells: Vec::new(),
            pod_cpu: Vec::new(),
            waypoint: Vec::new(),
            motion,
        })
    }

    /// The backend in use.
    pub fn backend_info(&self) -> BackendInfo {
        self.backend.info()
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The search parameters.
    pub fn params(&self) -> &SearchParams {
        &self.params
    }

    /// The active robots, in partition order (ascending id).
    pub fn robots(&self) -> &[Robot] {
        &self.robots
    }

    /// The active robots' positions, in partition order.
    pub fn positions(&self) -> Vec<Point2<f64>> {
        self.robots
            .iter()
            .map(|r| Point2::new(r.position[0], r.position[1]))
            .collect()
    }

    /// Iterations done so far.
    pub fn iteration(&self) -> u32 {
        self.iteration
    }

    /// The partition of the last iteration (robot `i` of [`Simulation::robots`] owns label `i`).
    pub fn labels(&self) -> &LabelField {
        &self.labels
    }

    /// The goal vertices `(col, row)` of the last iteration, per active robot.
    pub fn goals(&self) -> &[Option<(usize, usize)>] {
        &self.goals
    }

    /// The navigation fields of the last iteration, per active robot (computed as far as the
    /// robot needed; use [`Simulation::full_navigation_field`] for the whole field).
    pub fn navigation_fields(&self) -> &[NavField] {
        &self.fields
    }

    /// The path of each active robot in the last iteration: its start, then its position after
    /// each control step.
    pub fn paths(&self) -> &[Vec<[f64; 2]>] {
        &self.paths
    }

    /// The exact trajectory of each active robot in the last iteration: its start, then the end
    /// of every straight segment the control law drove (what [`SensingMode::Swept`] senses).
    pub fn tracks(&self) -> &[Vec<[f64; 2]>] {
        &self.tracks
    }

    /// The sampled cell (row-major index) behind each active robot's goal in the last
    /// iteration.
    pub fn targets(&self) -> &[Option<u32>] {
        &self.targets
    }

    /// The parameters of robot `id` (scenario index).
    pub fn robot_params(&self, id: u32) -> Option<RobotParams> {
        self.team.get(id as usize).copied()
    }

    /// Time since the start of the search (the sum of the iterations' durations).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The records of the iterations so far: all of them, or the last ones only after
    /// [`Simulation::keep_history`].
    pub fn history(&self) -> &[IterationRecord] {
        &self.history
    }

    /// Keep the records of only the last `last` iterations (`None`: all, the default), so that
    /// memory stays flat over long runs whose records are streamed elsewhere.
    pub fn keep_history(&mut self, last: Option<usize>) {
        self.keep_history = last;
        self.trim_history();
    }

    fn trim_history(&mut self) {
        if let Some(k) = self.keep_history {
            let n = self.history.len();
            if n > k {
                self.history.drain(..n - k);
            }
        }
    }

    /// Everything needed to continue this search exactly where it is (between iterations).
    pub fn checkpoint(&mut self) -> Result<Checkpoint> {
        if self.planned.is_some() {
            return Err(Error::Usage(
                "checkpoint between plan() and observe(): finish the iteration first".into(),
            ));
        }
        Ok(Checkpoint {
            iteration: self.iteration,
            time: self.time,
            initial_mass: self.initial_mass,
            robots: self.robots.clone(),
            pod: self.pod()?,
            strategy: self.strategy,
            targets: self.hidden.clone(),
            progress: self.progress.clone(),
        })
    }

    /// Continues the search of `scenario` from `checkpoint` on `backend`: the next iteration,
    /// the map, the robots and the clock are the checkpoint's, so the run goes on exactly as if
    /// it had not stopped.
    pub fn resume(
        scenario: &Scenario,
        backend: Box<dyn Backend>,
        checkpoint: &Checkpoint,
    ) -> Result<Self> {
        let bad = |m: String| Error::Usage(format!("checkpoint does not fit the scenario: {m}"));
        if checkpoint.pod.len() != scenario.grid.cells() {
            return Err(bad(format!(
                "{} map values for {} cells",
                checkpoint.pod.len(),
                scenario.grid.cells()
            )));
        }
        for r in &checkpoint.robots {
            if r.id as usize >= scenario.robots.len() || r.home as usize >= scenario.grid.cells() {
                return Err(bad(format!("robot {} (home {})", r.id, r.home)));
            }
        }
        if checkpoint.robots.is_empty() {
            return Err(bad("no robots".into()));
        }
        let mut sc = scenario.clone();
        sc.pod.clone_from(&checkpoint.pod);
        let mut sim = Simulation::with_backend(&sc, backend)?;
        sim.iteration = checkpoint.iteration;
        sim.time = checkpoint.time;
        sim.initial_mass = checkpoint.initial_mass;
        sim.robots.clone_from(&checkpoint.robots);
        sim.strategy = checkpoint.strategy;
        if checkpoint
            .targets
            .iter()
            .any(|t| t.cell as usize >= scenario.grid.cells())
        {
            return Err(bad("a hidden target outside the grid".into()));
        }
        sim.hidden.clone_from(&checkpoint.targets);
        if !checkpoint.progress.is_empty() {
            if checkpoint.progress.len() != scenario.robots.len() {
                return Err(bad(format!(
                    "{} progress entries for {} robots",
                    checkpoint.progress.len(),
                    scenario.robots.len()
                )));
            }
            sim.progress.clone_from(&checkpoint.progress);
        }
        Ok(sim)
    }

    /// The strategy in use ([`Simulation::set_strategy`]; default [`Strategy::VoronoiMc`]).
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    /// Chooses how the robots pick their goals from the next iteration on ([`crate::strategy`]).
    pub fn set_strategy(&mut self, strategy: Strategy) -> Result<()> {
        if self.planned.is_some() {
            return Err(Error::Usage(
                "cannot change the strategy between plan() and observe(): finish the iteration first"
                    .into(),
            ));
        }
        if strategy != Strategy::VoronoiMc {
            // the baselines hold a copy of the map and regions of their own
            let cells = self.grid.cells() as u64;
            let need = self
                .need
                .saturating_add(cells.saturating_mul(crate::admission::BYTES_PER_STRATEGY_CELL));
            let what = format!("strategy {strategy}");
            crate::admission::check(&self.source, &what, need)?;
        }
        self.strategy = strategy;
        Ok(())
    }

    /// Hides `k` targets drawn from the current map (the prior) with the scenario's seed
    /// ([`crate::targets`]); replaces any hidden before. Each iteration's record counts those
    /// detected so far ([`IterationRecord::targets_found`]).
    pub fn hide_targets(&mut self, k: usize) -> Result<()> {
        targets::check_count(k).map_err(|m| Error::Usage(format!("{k} hidden targets: {m}")))?;
        if k > 0 && self.mass.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::Usage(
                "hidden targets need a map with positive mass to draw them from".into(),
            ));
        }
        let pod = self.pod()?;
        self.hidden = targets::draw(&pod, k, self.params.seed);
        Ok(())
    }

    /// The hidden targets: where each is and when it was detected.
    pub fn hidden_targets(&self) -> &[HiddenTarget] {
        &self.hidden
    }

    /// POD mass at the start.
    pub fn initial_mass(&self) -> f64 {
        self.initial_mass
    }

    /// POD mass now.
    pub fn mass(&self) -> f64 {
        self.mass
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
        let g = self.goals.get(i).copied().flatten()?;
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
            .robots
            .iter()
            .position(|r| r.id == id)
            .ok_or_else(|| Error::Usage(format!("no active robot with id {id}")))?;
        if self.robots.len() == 1 {
            return Err(Error::Usage("cannot remove the last robot".into()));
        }
        if self.planned.is_some() {
            return Err(Error::Usage(
                "cannot remove a robot between plan() and observe(): finish the iteration first"
                    .into(),
            ));
        }
        self.robots.remove(i);
        Ok(())
    }

    /// The region active robot `i` moves in under the current strategy: a label field and the
    /// label of its own cells ([`Strategy`]: its cell of the partition of the last iteration,
    /// its initial cell for the lawnmower, the whole free space for greedy and random).
    pub fn region(&self, i: usize) -> (&LabelField, usize) {
        let id = self.robots[i].id;
        region_in(self.strategy, &self.fixed, &self.free, &self.labels, id, i)
    }

    /// Makes the fixed regions the current strategy needs (once).
    fn prepare_regions(&mut self) {
        match self.strategy {
            Strategy::Lawnmower if self.fixed.is_none() => {
                let mut labels = LabelField::default();
                voronoi::compute_labels(
                    &self.grid,
                    &self.initial_sites,
                    &self.initial_homes,
                    &mut labels,
                );
                let lanes = (0..self.initial_sites.len())
                    .map(|id| {
                        let r = self.team[id].sensing_radius;
                        crate::strategy::lawnmower_waypoints(&labels, id, r)
                    })
                    .collect();
                self.fixed = Some((labels, lanes));
            }
            Strategy::Greedy | Strategy::Random if self.free.is_none() => {
                self.free = Some(crate::strategy::free_space_labels(&self.grid));
                self.free_cells = crate::strategy::free_cells(&self.grid);
            }
            _ => {}
        }
    }

    /// Stages 3-4 for the baseline strategies ([`crate::strategy`]): each robot's candidate
    /// cells in its strategy's order, the first reachable one in its region is the goal.
    fn stage_goals(&mut self) -> Result<()> {
        use crate::strategy as st;
        self.prepare_regions();
        let strategy = self.strategy;
        if matches!(
            strategy,
            Strategy::VoronoiArgmax | Strategy::Lloyd | Strategy::Greedy
        ) {
            self.backend.read_pod(&mut self.pod_cpu)?;
        }
        let n = self.robots.len();
        let w = self.grid.width;
        // greedy: one order of the free cells for every robot; random draws from them
        let greedy = match strategy {
            Strategy::Greedy => st::greedy_order(&self.free_cells, &self.pod_cpu),
            _ => Vec::new(),
        };
        let shared: &[u32] = match strategy {
            Strategy::Greedy => &greedy,
            _ => &self.free_cells,
        };
        self.fields.resize_with(n, NavField::default);
        let (seed, it) = (self.params.seed, self.iteration);
        let (fixed, free, partition) = (&self.fixed, &self.free, &self.labels);
        let (robots, pod, progress) = (&self.robots, &self.pod_cpu, &self.progress);
        let chosen: Vec<Option<Chosen>> = self
            .fields
            .par_iter_mut()
            .enumerate()
            .map(|(i, field)| {
                let r = robots[i];
                let (labels, me) = region_in(strategy, fixed, free, partition, r.id, i);
                field.prepare(labels, me, labels.boxes[me]);
                let mut lane_start = 0;
                // greedy: every robot walks the one shared order (no copy per robot)
                let cands: std::borrow::Cow<'_, [u32]> = match strategy {
                    Strategy::VoronoiArgmax => st::argmax_order(labels, me, pod).into(),
                    Strategy::Lloyd => st::centroid_order(labels, me, pod).into(),
                    Strategy::Greedy => shared.into(),
                    Strategy::Random => st::random_goals(shared, seed, r.id, it).into(),
                    Strategy::Lawnmower => {
                        let lanes = &fixed.as_ref().expect("prepared").1[r.id as usize];
                        if lanes.is_empty() {
                            Vec::new().into()
                        } else {
                            lane_start = progress[r.id as usize] as usize % lanes.len();
                            let v: Vec<u32> = lanes[lane_start..]
                                .iter()
                                .chain(&lanes[..lane_start])
                                .copied()
                                .collect();
                            v.into()
                        }
                    }
                    Strategy::VoronoiMc => unreachable!("planned by stage_navfn"),
                };
                match try_candidates(
                    field,
                    w,
                    r.position,
                    r.home,
                    cands.iter().copied(),
                    usize::MAX,
                ) {
                    Plan::Goal(g, cell) => {
                        let lane = (strategy == Strategy::Lawnmower).then(|| {
                            let k = cands.iter().position(|&c| c == cell).expect("listed");
                            let len = cands.len();
                            ((lane_start + k) % len) as u32
                        });
                        Some((g, cell, lane))
                    }
                    _ => None,
                }
            })
            .collect();
        self.goals.clear();
        self.targets.clear();
        self.waypoint.clear();
        for c in chosen {
            self.goals.push(c.map(|c| c.0));
            self.targets.push(c.map(|c| c.1));
            self.waypoint.push(c.and_then(|c| c.2));
        }
        Ok(())
    }

    /// The sample parameters of the current iteration.
    pub fn sample_params(&self) -> SampleParams {
        SampleParams::new(&self.params, self.iteration)
    }

    /// Stage 1: labels for the current positions.
    pub fn stage_labels(&mut self) -> Result<()> {
        self.sites.clear();
        self.sites
            .extend(self.robots.iter().map(|r| to_fixed(r.position)));
        self.homes.clear();
        self.homes.extend(self.robots.iter().map(|r| r.home));
        self.backend
            .labels(&self.sites, &self.homes, &mut self.labels)
    }

    /// Stage 2: Monte Carlo candidates from the labels of [`Simulation::stage_labels`].
    pub fn stage_sampling(&mut self) -> Result<()> {
        self.ids.clear();
        self.ids.extend(self.robots.iter().map(|r| r.id));
        let sp = self.sample_params();
        let k = self.params.candidates.min(self.params.samples).max(1);
        self.backend
            .candidates(&self.labels, &self.ids, &sp, k, &mut self.cands)
    }

    /// Stages 3-4: the first reachable candidate of each robot and its navigation function.
    pub fn stage_navfn(&mut self) -> Result<()> {
        let n = self.robots.len();
        let w = self.grid.width;
        let k = self.cands.k;
        self.fields.resize_with(n, NavField::default);
        let (labels, cands, robots) = (&self.labels, &self.cands, &self.robots);
        let plans: Vec<Plan> = self
            .fields
            .par_iter_mut()
            .enumerate()
            .map(|(i, field)| {
                field.prepare(labels, i, labels.boxes[i]);
                let r = &robots[i];
                try_candidates(field, w, r.position, r.home, cands.of(i), k)
            })
            .collect();
        self.goals.clear();
        self.targets.clear();
        let mut all = Vec::new();
        for (i, plan) in plans.into_iter().enumerate() {
            let goal = match plan {
                Plan::Goal(g, cell) => Some((g, cell)),
                Plan::NoGoal => None,
                Plan::Exhausted => {
                    self.backend
                        .all_samples(&self.labels, &self.cands, i, &mut all)?;
                    let mut order = Vec::new();
                    sampling::top_k(&all, all.len(), &mut order);
                    let r = self.robots[i];
                    let rest = order.iter().skip(k).map(|&s| all[s as usize].cell);
                    match try_candidates(
                        &mut self.fields[i],
                        w,
                        r.position,
                        r.home,
                        rest,
                        usize::MAX,
                    ) {
                        Plan::Goal(g, cell) => Some((g, cell)),
                        _ => None,
                    }
                }
            };
            self.goals.push(goal.map(|g| g.0));
            self.targets.push(goal.map(|g| g.1));
        }
        Ok(())
    }

    /// Stage 5: each robot's path for this iteration into [`Simulation::paths`] (start, then one
    /// point per control step) and [`Simulation::tracks`] (the exact trajectory), ending with
    /// the final leg to the sampled cell's centre ([`control::drive`]); the robots move when
    /// [`Simulation::stage_sensing`] commits.
    pub fn stage_control(&mut self) {
        let n = self.robots.len();
        let w = self.grid.width;
        self.size_path_buffers(n);
        let (fields, targets, controls) = (&self.fields, &self.targets, &self.controls);
        self.robots
            .par_iter()
            .zip(self.paths.par_iter_mut())
            .zip(self.tracks.par_iter_mut())
            .zip(self.outcomes.par_iter_mut())
            .zip(self.next_homes.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((((robot, path), track), outcome), home))| {
                path.clear();
                path.push(robot.position);
                track.clear();
                track.push(robot.position);
                *home = robot.home;
                let field = &fields[i];
                match targets[i] {
                    Some(cell) => {
                        let c = cell as usize;
                        let centre = cell_centre(c, w);
                        let ctl = &controls[robot.id as usize];
                        *outcome = control::drive(field, robot.position, centre, ctl, path, track);
                        let end = *path.last().expect("one step at least");
                        let local = [end[0] - field.c0 as f64, end[1] - field.r0 as f64];
                        if let Some((li, lj)) = control::cell_holding(field, local) {
                            *home = ((li + field.r0) * w + lj + field.c0) as u32;
                        }
                    }
                    None => {
                        path.push(robot.position);
                        *outcome = control::DriveOutcome {
                            steps: 1,
                            reached: false,
                        };
                    }
                }
            });
    }

    /// Sizes the per-robot path, track, outcome and home buffers for `n` robots.
    fn size_path_buffers(&mut self, n: usize) {
        self.paths.resize_with(n, Vec::new);
        self.tracks.resize_with(n, Vec::new);
        let none = control::DriveOutcome {
            steps: 0,
            reached: false,
        };
        self.outcomes.resize(n, none);
        self.next_homes.resize(n, 0);
    }

    /// Stages 6-7: every robot senses ([`crate::sensing`]): along its whole trajectory
    /// ([`SensingMode::Swept`]) or where it stopped ([`SensingMode::AtGoal`]), once, into the
    /// one global map, one backend call per group of equal `beta`; then the robots move to the
    /// ends of their paths and the remaining mass is summed.
    pub fn stage_sensing(&mut self) -> Result<()> {
        let (w, h) = (self.grid.width, self.grid.height);
        for g in 0..self.group_beta.len() {
            let beta = self.group_beta[g];
            self.sweeps.clear();
            for (i, robot) in self.robots.iter().enumerate() {
                let id = robot.id as usize;
                if self.beta_group[id] != g {
                    continue;
                }
                let r2 = self.radius2[id];
                match self.params.sensing {
                    SensingMode::Swept => {
                        self.sweeps.push(self.tracks[i].iter().copied(), r2, w, h)
                    }
                    SensingMode::AtGoal => {
                        let end = *self.paths[i].last().expect("start at least");
                        self.sweeps.push([end], r2, w, h)
                    }
                }
            }
            if !self.sweeps.is_empty() {
                self.backend.sense(&self.sweeps, beta)?;
                self.detect_targets(g);
            }
        }
        for ((robot, path), &home) in self
            .robots
            .iter_mut()
            .zip(&self.paths)
            .zip(&self.next_homes)
        {
            robot.position = *path.last().expect("start at least");
            robot.home = home;
        }
        self.backend.mass_blocks(&mut self.blocks)?;
        self.mass = sensing::total_mass(&self.blocks);
        Ok(())
    }

    /// Marks the hidden targets that the sweeps of `beta` group `g` (one per robot of the group,
    /// in partition order) detect in this iteration ([`targets::detects`]).
    fn detect_targets(&mut self, g: usize) {
        if self.hidden.is_empty() {
            return;
        }
        let w = self.grid.width as u32;
        let (seed, it, beta) = (self.params.seed, self.iteration, self.group_beta[g]);
        let group = &self.beta_group;
        let ids: Vec<u32> = self
            .robots
            .iter()
            .filter(|r| group[r.id as usize] == g)
            .map(|r| r.id)
            .collect();
        for (t, target) in self.hidden.iter_mut().enumerate() {
            if target.iteration.is_some() {
                continue;
            }
            let (r, c) = ((target.cell / w) as i32, (target.cell % w) as i32);
            let found = self.sweeps.sweeps.iter().zip(&ids).any(|(s, &id)| {
                targets::sweep_covers(s, &self.sweeps.points, r, c)
                    && targets::detects(seed, t as u32, it, id, beta)
            });
            if found {
                target.iteration = Some(it);
            }
        }
    }

    /// Removes the robots whose [`Failure`] is due at the current iteration; returns their ids.
    fn apply_failures(&mut self) -> Result<Vec<u32>> {
        let due: Vec<u32> = self
            .failures
            .iter()
            .filter(|f| f.iteration == self.iteration)
            .map(|f| f.robot)
            .collect();
        let mut failed = Vec::new();
        for id in due {
            if self.robots.iter().any(|r| r.id == id) {
                self.remove_robot(id)?;
                failed.push(id);
            }
        }
        Ok(failed)
    }

    /// Stages 1-4 for the current positions: applies the failures due now, then partition,
    /// samples, feasibility and navigation functions ([`Simulation::navigation_fields`]);
    /// returns each active robot's goal (`None` when nothing reachable was sampled). Nobody
    /// moves: finish the iteration with [`Simulation::observe`] (the robots' own paths) or
    /// [`Simulation::drive`] (the built-in control law). Calling it again before that returns
    /// the same plan.
    pub fn plan(&mut self) -> Result<Vec<Option<Goal>>> {
        if self.planned.is_none() {
            let failed = self.apply_failures()?;
            let t0 = Instant::now();
            self.stage_labels()?;
            let t1 = Instant::now();
            let t2 = if self.strategy == Strategy::VoronoiMc {
                self.stage_sampling()?;
                let t2 = Instant::now();
                self.stage_navfn()?;
                t2
            } else {
                let t2 = Instant::now();
                self.stage_goals()?;
                t2
            };
            let t3 = Instant::now();
            let secs = |a: Instant, b: Instant| (b - a).as_secs_f64();
            self.planned = Some(PlanState {
                failed,
                seconds: [secs(t0, t1), secs(t1, t2), secs(t2, t3)],
            });
        }
        let w = self.grid.width;
        Ok(self
            .robots
            .iter()
            .zip(self.goals.iter().zip(&self.targets))
            .map(|(r, (g, c))| match (g, c) {
                (Some(v), Some(c)) => Some(Goal {
                    id: r.id,
                    vertex: *v,
                    cell: *c,
                    target: cell_centre(*c as usize, w),
                }),
                _ => None,
            })
            .collect())
    }

    /// The built-in control law for the planned iteration: each active robot's exact path
    /// (its start, then every straight segment's end), as [`Simulation::observe`] takes it.
    /// Moves nobody; [`Simulation::step`] is [`Simulation::plan`], this, and
    /// [`Simulation::observe`] in one.
    pub fn drive(&mut self) -> Result<Vec<Vec<[f64; 2]>>> {
        self.plan()?;
        self.stage_control();
        Ok(self.tracks.clone())
    }

    /// Finishes the planned iteration with the paths the robots actually drove (one polyline
    /// per active robot, in grid coordinates, from wherever their own controllers took them; a
    /// path that does not start at the robot's position is taken to start there). Applies the
    /// sensing of [`SearchParams::sensing`] along them, moves the robots to their ends and
    /// records the iteration; its `time` is the longest `length / u_max` of the paths. A path
    /// that leaves the robot's `D_i` or enters an obstacle is accepted and reported in the
    /// record (`left_region`, `in_obstacle`); one that leaves the grid, holds a non-finite
    /// point, or a wrong number of paths is an error (and nothing changes).
    pub fn observe(&mut self, paths: &[Vec<[f64; 2]>]) -> Result<&IterationRecord> {
        self.plan()?;
        let n = self.robots.len();
        if paths.len() != n {
            return Err(Error::Usage(format!(
                "observe: {} paths for {n} active robots",
                paths.len()
            )));
        }
        let (w, h) = (self.grid.width as f64, self.grid.height as f64);
        for (i, path) in paths.iter().enumerate() {
            if let Some(p) = path.iter().find(|p| {
                !(p[0].is_finite()
                    && p[1].is_finite()
                    && p[0] >= 0.0
                    && p[1] >= 0.0
                    && p[0] <= w
                    && p[1] <= h)
            }) {
                return Err(Error::Usage(format!(
                    "observe: path of robot {} (id {}) leaves the {w} x {h} grid at ({}, {})",
                    i, self.robots[i].id, p[0], p[1]
                )));
            }
        }
        let t3 = Instant::now();
        let width = self.grid.width;
        self.size_path_buffers(n);
        self.flags.clear();
        let mut elapsed: f64 = 0.0;
        for (i, path) in paths.iter().enumerate() {
            let r = self.robots[i];
            let track = &mut self.tracks[i];
            track.clear();
            track.push(r.position);
            track.extend(path.iter().copied().skip_while(|&p| p == r.position));
            if track.len() == 1 {
                track.push(r.position);
            }
            self.paths[i].clone_from(track);
            let end = *track.last().expect("two points");
            let target = self.targets[i].map(|c| cell_centre(c as usize, width));
            let reached = target.is_some_and(|t| {
                ((t[0] - end[0]).powi(2) + (t[1] - end[1]).powi(2)).sqrt()
                    <= self.params.goal_tolerance
            });
            self.outcomes[i] = control::DriveOutcome {
                steps: (track.len() - 1) as u32,
                reached,
            };
            let u = self.team[r.id as usize].u_max;
            elapsed = elapsed.max(path_length(track) / u);
            let (region, me) = region_in(
                self.strategy,
                &self.fixed,
                &self.free,
                &self.labels,
                r.id,
                i,
            );
            let labels = &region.label;
            let left = track
                .iter()
                .any(|&p| !in_closed_cells(&self.grid, p, |c| labels[c] == me as i32));
            let blocked = track.iter().any(|&p| strictly_in_obstacle(&self.grid, p));
            self.flags.push((left, blocked));
            self.next_homes[i] = home_cell(&self.grid, labels, me as i32, end, r.home);
        }
        self.motion_step(elapsed)?;
        self.stage_sensing()?;
        let t4 = Instant::now();
        self.stage_motion(elapsed)?;
        let t5 = Instant::now();
        Ok(self.commit(
            elapsed,
            0.0,
            (t4 - t3).as_secs_f64(),
            (t5 - t4).as_secs_f64(),
        ))
    }

    /// Runs one iteration: labels, samples, feasibility and navigation functions
    /// ([`Simulation::plan`]), control ([`Simulation::drive`]), sensing, mass.
    pub fn step(&mut self) -> Result<&IterationRecord> {
        self.plan()?;
        let t3 = Instant::now();
        self.stage_control();
        let t4 = Instant::now();
        let most_steps = self.outcomes.iter().map(|o| o.steps).max().unwrap_or(1);
        let elapsed = most_steps as f64 * self.params.dt;
        self.motion_step(elapsed)?;
        self.stage_sensing()?;
        let t5 = Instant::now();
        self.stage_motion(elapsed)?;
        let t6 = Instant::now();
        self.flags.clear();
        self.flags.resize(self.robots.len(), (false, false));
        Ok(self.commit(
            elapsed,
            (t4 - t3).as_secs_f64(),
            (t5 - t4).as_secs_f64(),
            (t6 - t5).as_secs_f64(),
        ))
    }

    /// The sub-steps the motion model takes for an iteration of `elapsed` time units (`None`
    /// without a model or when nothing moves); an error, before anything changes, when they
    /// are more than [`motion::MAX_SUBSTEPS`].
    fn motion_step(&self, elapsed: f64) -> Result<Option<motion::MotionStep>> {
        match &self.motion {
            Some(rates) => rates.substeps(elapsed),
            None => Ok(None),
        }
    }

    /// Stage 7 ([`crate::motion`], only with `[pod.motion]`): advances the map by the
    /// iteration's `elapsed` time on the backend, moves the hidden targets not yet detected
    /// with the same model ([`motion::move_targets`]) and sums the remaining mass again.
    pub fn stage_motion(&mut self, elapsed: f64) -> Result<()> {
        let Some(step) = self.motion_step(elapsed)? else {
            return Ok(());
        };
        let rates = self.motion.as_ref().expect("a step needs rates");
        self.backend.advance(step)?;
        let (it, seed) = (self.iteration, self.params.seed);
        motion::move_targets(rates, step, &mut self.hidden, it, seed);
        self.backend.mass_blocks(&mut self.blocks)?;
        self.mass = sensing::total_mass(&self.blocks);
        Ok(())
    }

    /// Records the iteration whose paths and sensing are done and clears the plan.
    fn commit(
        &mut self,
        elapsed: f64,
        control_s: f64,
        sensing_s: f64,
        motion_s: f64,
    ) -> &IterationRecord {
        let plan = self.planned.take().expect("planned");
        let n = self.robots.len();
        self.time += elapsed;
        let w = self.grid.width;
        for t in &mut self.hidden {
            if t.iteration == Some(self.iteration) {
                t.detected = Some(self.time);
            }
        }
        let targets_found = self.hidden.iter().filter(|t| t.detected.is_some()).count() as u32;
        if self.strategy == Strategy::Lawnmower {
            for (i, k) in self.waypoint.iter().enumerate() {
                if let (Some(k), true) = (k, self.outcomes[i].reached) {
                    let id = self.robots[i].id as usize;
                    let len = self.fixed.as_ref().map_or(1, |f| f.1[id].len().max(1));
                    self.progress[id] = (k + 1) % len as u32;
                }
            }
        }
        let [labels, sampling, navfn] = plan.seconds;
        let record = IterationRecord {
            iteration: self.iteration,
            time: elapsed,
            cumulative_time: self.time,
            failed: plan.failed,
            mass: self.mass,
            // at least 0: motion may add an f32 rounding's worth of mass (`crate::motion`)
            detected_fraction: if self.initial_mass > 0.0 {
                (1.0 - self.mass / self.initial_mass).max(0.0)
            } else {
                0.0
            },
            robots: (0..n)
                .map(|i| RobotRecord {
                    id: self.robots[i].id,
                    start: self.paths[i][0],
                    goal: self.goals[i].map(|g| [g.0 as f64, g.1 as f64]),
                    target: self.targets[i].map(|c| cell_centre(c as usize, w)),
                    reached: self.outcomes[i].reached,
                    end: self.robots[i].position,
                    steps: self.paths[i].len() - 1,
                    distance: path_length(&self.tracks[i]),
                    left_region: self.flags[i].0,
                    in_obstacle: self.flags[i].1,
                })
                .collect(),
            targets_found,
            seconds: StageSeconds {
                labels,
                sampling,
                navfn,
                control: control_s,
                sensing: sensing_s,
                motion: motion_s,
                total: labels + sampling + navfn + control_s + sensing_s + motion_s,
            },
        };
        self.iteration += 1;
        self.history.push(record);
        self.trim_history();
        self.history.last().expect("just pushed")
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

/// The region of active robot `i` (id `id`) under `strategy` (see [`Simulation::region`]).
fn region_in<'a>(
    strategy: Strategy,
    fixed: &'a Option<(LabelField, Vec<Vec<u32>>)>,
    free: &'a Option<LabelField>,
    partition: &'a LabelField,
    id: u32,
    i: usize,
) -> (&'a LabelField, usize) {
    match (strategy, fixed, free) {
        (Strategy::Lawnmower, Some((labels, _)), _) => (labels, id as usize),
        (Strategy::Greedy | Strategy::Random, _, Some(labels)) => (labels, 0),
        _ => (partition, i),
    }
}

/// The cells (row-major indices) whose closed squares hold `p`, within 1e-9 of their sides:
/// one to four cells, in row, column order (a cell may repeat where `p` is mid-edge).
fn closed_cells(grid: &Grid, p: [f64; 2]) -> impl Iterator<Item = usize> + '_ {
    let eps = 1e-9;
    let ys = [(p[1] - eps).floor(), (p[1] + eps).floor()];
    let xs = [(p[0] - eps).floor(), (p[0] + eps).floor()];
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

/// True when `p` is strictly inside a blocked cell.
fn strictly_in_obstacle(grid: &Grid, p: [f64; 2]) -> bool {
    let (x, y) = (p[0].floor(), p[1].floor());
    p[0] > x
        && p[1] > y
        && (x as usize) < grid.width
        && (y as usize) < grid.height
        && grid.blocked[y as usize * grid.width + x as usize]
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

/// A robot as another robot knows it: its id, position and home cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotView {
    /// Robot id (the tie-break order and the random-number stream).
    pub id: u32,
    /// Position `(x, y)` in cells (`x` = column, `y` = row).
    pub position: Point2<f64>,
    /// Home cell (row-major index): the cell it stands in.
    pub home: u32,
}

impl From<&Robot> for RobotView {
    fn from(r: &Robot) -> Self {
        RobotView {
            id: r.id,
            position: Point2::new(r.position[0], r.position[1]),
            home: r.home,
        }
    }
}

/// A robot's own plan for one iteration.
#[derive(Clone, Debug)]
pub struct RobotPlan {
    /// The robot's `D_i`, as labels over the grid (`true` where the cell is its own).
    pub own_cells: Vec<bool>,
    /// The goal vertex `(col, row)`, or `None` when nothing reachable was sampled.
    pub goal: Option<(usize, usize)>,
    /// The sampled cell (row-major index) the goal vertex is a corner of; the robot ends its
    /// iteration at its centre.
    pub target: Option<u32>,
    /// Its whole navigation function (over its box), when it has a goal.
    pub field: Option<NavField>,
}

/// The per-robot planner, for a robot that plans on board from its own view: its own state,
/// its neighbours' positions (the robots whose Voronoi cells touch its own; more robots do no
/// harm), the map and the POD map. It gives the same goal as [`Simulation::step`] for the same
/// iteration when the neighbours are complete.
pub fn plan_robot(
    grid: &Grid,
    pod: &[f32],
    params: &SearchParams,
    iteration: u32,
    me: RobotView,
    neighbours: &[RobotView],
) -> Result<RobotPlan> {
    let mut team: Vec<RobotView> = neighbours
        .iter()
        .copied()
        .filter(|r| r.id != me.id)
        .collect();
    team.push(me);
    team.sort_by_key(|r| r.id);
    let sites: Vec<[i32; 2]> = team
        .iter()
        .map(|r| to_fixed([r.position.x, r.position.y]))
        .collect();
    let homes: Vec<u32> = team.iter().map(|r| r.home).collect();
    let mut labels = LabelField::default();
    voronoi::compute_labels(grid, &sites, &homes, &mut labels);
    let i = team.iter().position(|r| r.id == me.id).expect("pushed");
    let sp = SampleParams::new(params, iteration);
    let mut samples = Vec::new();
    sampling::draw_samples(
        &labels.label,
        grid.width,
        labels.boxes[i],
        i as u32,
        me.id,
        &sp,
        pod,
        &mut samples,
    );
    let mut order = Vec::new();
    sampling::top_k(&samples, samples.len(), &mut order);
    let mut field = NavField::default();
    field.prepare(&labels, i, labels.boxes[i]);
    let cells = order.iter().map(|&s| samples[s as usize].cell);
    let (goal, target) = match try_candidates(
        &mut field,
        grid.width,
        [me.position.x, me.position.y],
        me.home,
        cells,
        usize::MAX,
    ) {
        Plan::Goal(g, cell) => (Some(g), Some(cell)),
        _ => (None, None),
    };
    let field = goal.map(|g| {
        field.search(g, Stop::Never);
        field
    });
    Ok(RobotPlan {
        own_cells: labels.label.iter().map(|&l| l == i as i32).collect(),
        goal,
        target,
        field,
    })
}
