//! What an environment for learned planners steps through (the Python `podsearch.env`):
//! goals chosen outside the strategy ([`Simulation::set_goals`]), the partition the next
//! plan will use ([`Simulation::partition_now`]), a search started over on the same backend
//! ([`Simulation::reset`]) and each robot's share of the detection
//! ([`Simulation::record_detection`], [`super::RobotRecord::detected`]).

use super::{Goal, Simulation, State, Workspace};
use crate::error::{Error, Result};
use crate::sensing;
use crate::strategy::{BuiltIn, Choice, PlanContext, Strategy};
use crate::voronoi::LabelField;

/// The strategy [`Simulation::set_goals`] plans with: the cells given, by robot id, each
/// checked against the robot's region of this iteration's partition.
struct Given {
    /// `(robot id, its candidate cells in order)`.
    cells: Vec<(u32, Vec<u32>)>,
}

impl Strategy for Given {
    fn name(&self) -> &str {
        "given"
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        let mut mine: Vec<Vec<u32>> = vec![Vec::new(); ctx.robots.len()];
        for (id, cells) in &self.cells {
            // a robot that failed at the start of this iteration is not there any more
            if let Some(i) = ctx.robots.iter().position(|r| r.id == *id) {
                mine[i].clone_from(cells);
            }
        }
        ctx.first_reachable_in_region(&mine)
            .map_err(|e| Error::Usage(format!("set_goals: {e} of this iteration's partition")))
    }
}

impl Simulation {
    /// Plans the current iteration with goals chosen outside the strategy: `goals` lists, per
    /// robot id, its candidate `(col, row)` cells in order of preference; its goal is the first
    /// whose goal vertex it can reach inside its region (a robot not listed, or with none
    /// reachable, stays). Failures due now are applied first, then the
    /// partition; each cell must be free and in its robot's region of that partition
    /// ([`Simulation::partition_now`]). No Monte Carlo sampling runs. Finish the iteration as
    /// after [`Simulation::plan`] ([`Simulation::step`], [`Simulation::drive`] and
    /// [`Simulation::observe`]). In asynchronous execution only the robots that plan now
    /// ([`Simulation::planning_robots`]) take goals, in their regions with the others'
    /// remaining drives taken out. Centralized runs only; an error (and nothing planned) for a
    /// robot that is not active or is under way, a cell off the grid, an obstacle or a cell of
    /// another robot's region.
    pub fn set_goals(&mut self, goals: &[(u32, Vec<(usize, usize)>)]) -> Result<Vec<Option<Goal>>> {
        if self.swarm.is_some() {
            return Err(Error::Usage(
                "set_goals: not in a decentralized run (search.coordination = \"decentralized\"): its robots plan from what they heard".into(),
            ));
        }
        if self.planned.is_some() {
            return Err(Error::Usage(
                "set_goals: this iteration is already planned (plan() or set_goals() was called); finish it with step() or observe(paths) first".into(),
            ));
        }
        let grid = &self.config.grid;
        let (w, h) = (grid.width, grid.height);
        let mut cells: Vec<(u32, Vec<u32>)> = Vec::with_capacity(goals.len());
        for (id, list) in goals {
            let id = *id;
            if !self.state.robots.iter().any(|x| x.id == id) {
                return Err(Error::Usage(format!(
                    "set_goals: robot {id} is not an active robot (active: {:?})",
                    self.state.robots.iter().map(|x| x.id).collect::<Vec<_>>()
                )));
            }
            let it = self.state.iteration;
            if self
                .config
                .failures
                .iter()
                .any(|f| f.robot == id && f.iteration == it)
            {
                return Err(Error::Usage(format!(
                    "set_goals: robot {id} fails at this iteration ([[failures]]): it takes no goal"
                )));
            }
            if !self.planning_robots().contains(&id) {
                return Err(Error::Usage(format!(
                    "set_goals: robot {id} is under way (its drive ends in a later iteration); give goals to the planning robots only"
                )));
            }
            if cells.iter().any(|(j, _)| *j == id) {
                return Err(Error::Usage(format!(
                    "set_goals: robot {id} is given goals twice"
                )));
            }
            let mut mine = Vec::with_capacity(list.len());
            for &(c, r) in list {
                if c >= w || r >= h {
                    return Err(Error::Usage(format!(
                    "set_goals: robot {id}'s goal (col {c}, row {r}) is outside the {w} x {h} grid"
                )));
                }
                if grid.blocked[r * w + c] {
                    return Err(Error::Usage(format!(
                        "set_goals: robot {id}'s goal (col {c}, row {r}) is an obstacle"
                    )));
                }
                mine.push((r * w + c) as u32);
            }
            cells.push((id, mine));
        }
        let old = std::mem::replace(&mut self.strategy, Box::new(Given { cells }));
        match self.plan() {
            Ok(plan) => {
                // the given goals' strategy answers for the regions until the iteration ends
                self.planned.as_mut().expect("planned").displaced = Some(old);
                Ok(plan)
            }
            Err(e) => {
                self.strategy = old;
                Err(e)
            }
        }
    }

    /// The partition of the current positions, as the next [`Simulation::plan`] computes it
    /// (active robot `i` owns label `i`; in asynchronous execution the cells of the others'
    /// remaining drives are taken out of the planning robots' regions). Before an iteration is
    /// planned it applies the failures due at the next iteration (they are recorded in its
    /// record's `failed`) and computes the partition now, on the backend, into a buffer of its
    /// own ([`Simulation::labels`] stays the last plan's); after, it is the plan's.
    pub fn partition_now(&mut self) -> Result<&LabelField> {
        if self.planned.is_some() {
            return Ok(&self.work.labels);
        }
        let failed = self.apply_failures()?;
        self.work.pending_failed.extend(failed);
        // into its own buffer: the last plan's partition stays what its goals and navigation
        // fields refer to
        let replan = self.work.replan.clone();
        std::mem::swap(&mut self.work.labels, &mut self.work.next);
        let made = self.next_partition();
        std::mem::swap(&mut self.work.labels, &mut self.work.next);
        self.work.replan = replan;
        made?;
        Ok(&self.work.next)
    }

    /// The labels stage, and in asynchronous execution the reservation of the drives under
    /// way, into `work.labels`.
    fn next_partition(&mut self) -> Result<()> {
        self.stage_labels()?;
        if self.config.params.execution == crate::params::Execution::Async {
            self.replanning();
            self.reserve_hops()?;
        }
        Ok(())
    }

    /// The ids of the robots that choose a goal at the next plan: every active robot in
    /// synchronous execution; in asynchronous execution those whose drive has ended.
    pub fn planning_robots(&self) -> Vec<u32> {
        let hops = &self.state.hops;
        self.state
            .robots
            .iter()
            .enumerate()
            .filter(|(i, _)| hops.get(*i).is_none_or(|h| h.is_none()))
            .map(|(_, r)| r.id)
            .collect()
    }

    /// Starts the search over on the same backend (a GPU backend keeps its device): the
    /// scenario's robots, map and clock, the strategy's state cleared (a built-in strategy
    /// is made anew, another is given an empty [`Strategy::restore`]), hidden targets
    /// removed. The seed is `seed`, or the scenario's when `None`; robots the scenario placed
    /// at random (`robots.random`) are drawn again with it, as [`crate::Scenario::with_seed`]
    /// does. Not in decentralized runs.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        if self.swarm.is_some() {
            return Err(Error::Usage(
                "reset: not in a decentralized run (search.coordination = \"decentralized\"): build a new Simulation".into(),
            ));
        }
        let seed = seed.unwrap_or(self.config.scenario_seed);
        self.config.params.seed = seed;
        if let Some(n) = self.config.random_robots {
            let grid = &self.config.grid;
            if let Some(p) = crate::scenario::random_positions(grid, n, seed) {
                for (r, q) in self.config.initial.iter_mut().zip(p) {
                    let (row, col) = grid.cell_of(q[0], q[1]).expect("drawn on the grid");
                    (r.position, r.home) = (q, grid.index(row, col) as u32);
                }
            }
        }
        if let Some(s) = self.planned.take().and_then(|p| p.displaced) {
            self.strategy = s;
        }
        let c = &self.config;
        let n = c.initial.len();
        self.backend
            .prepare(&c.grid, &c.prior, n, c.sweep_points(n), c.params.samples)?;
        if let Some(rates) = &c.motion {
            self.backend.prepare_motion(rates)?;
        }
        let detect = self.work.detect;
        self.work = Workspace {
            detect,
            ..Workspace::default()
        };
        self.backend.mass_blocks(&mut self.work.blocks)?;
        let mass = sensing::total_mass(&self.work.blocks);
        let keep_history = self.state.keep_history;
        self.state = State {
            robots: self.config.initial.clone(),
            initial_mass: mass,
            mass,
            keep_history,
            ..State::default()
        };
        match self.strategy.name().parse::<BuiltIn>() {
            Ok(b) => self.strategy = b.make(),
            Err(_) => self.strategy.restore(&[]),
        }
        Ok(())
    }

    /// Records, from the next iteration on (`on`), each robot's share of the detection in
    /// [`super::RobotRecord::detected`]; off by default (it reads the map before each
    /// sensing).
    pub fn record_detection(&mut self, on: bool) {
        self.work.detect = on;
    }

    /// Before the sweeps of `beta` are sensed (with [`Simulation::record_detection`]): adds to
    /// each sensing robot's raw detection (`robots[j]` is the active index of sweep `j`) its
    /// share of every cell it sees, `(m - m beta^k) / k` for a cell of map value `m` seen by
    /// `k` sweeps, computed exactly as the backends decay it ([`sensing::decay`]), from the
    /// cells each sweep saw (the workspace's lists, [`sensing::sweep_lists`]).
    pub(super) fn attribute(&mut self, robots: &[usize], beta: f32) -> Result<()> {
        let cells = self.config.grid.cells();
        let work = &mut self.work;
        self.backend.read_pod(&mut work.before)?;
        work.raw
            .resize(work.raw.len().max(self.state.robots.len()), 0.0);
        work.hits.resize(cells, 0);
        let seen = &work.seen;
        for list in seen {
            for &c in list {
                work.hits[c as usize] += 1;
            }
        }
        for (j, list) in seen.iter().enumerate() {
            let mut d = 0.0f64;
            for &c in list {
                let (m, k) = (work.before[c as usize], work.hits[c as usize]);
                d += (m as f64 - sensing::decay(m, beta, k) as f64) / k as f64;
            }
            work.raw[robots[j]] += d;
            work.sensed[robots[j]] = true;
        }
        for list in seen {
            for &c in list {
                work.hits[c as usize] = 0;
            }
        }
        Ok(())
    }

    /// Each active robot's share of the detected fraction gained in the iteration just sensed
    /// (all `None` without [`Simulation::record_detection`]): the gain times its raw detection
    /// over the team's; when nothing was detected, the gain (a motion model's rounding) split
    /// evenly among the robots that sensed (or all, when none did). The shares add up to the
    /// gain, to rounding.
    pub(super) fn detected_shares(&self, gain: f64) -> Vec<Option<f64>> {
        let (work, n) = (&self.work, self.state.robots.len());
        if !work.detect {
            return vec![None; n];
        }
        let raw = |i: usize| work.raw.get(i).copied().unwrap_or(0.0);
        let sensed = |i: usize| work.sensed.get(i) == Some(&true);
        let total: f64 = work.raw.iter().take(n).sum();
        let k = (0..n).filter(|&i| sensed(i)).count();
        (0..n)
            .map(|i| {
                Some(if total > 0.0 {
                    gain * (raw(i) / total)
                } else if k == 0 {
                    gain / n.max(1) as f64
                } else if sensed(i) {
                    gain / k as f64
                } else {
                    0.0
                })
            })
            .collect()
    }
}
