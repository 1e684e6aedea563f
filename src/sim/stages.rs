//! The stages of an iteration that the simulation runs itself, one method each, on the
//! backend and the CPU: the partition (stage 1), the control law (stage 5), sensing (stages
//! 6-7), the motion model, and the failures due.

use super::Simulation;
use crate::control;
use crate::error::Result;
use crate::grid::{cell_centre, to_fixed};
use crate::motion::{self, MotionStep};
use crate::params::Partition;
use crate::sensing::{self, SensingMode};
use crate::targets;
use rayon::prelude::*;

/// Stage 5 for one robot: its path (start, then one point per control step) and exact track
/// into `path` and `track` (both cleared first) towards the centre of `cell` by the
/// navigation field `field` ([`control::drive`]), or one step standing still without a cell;
/// returns the outcome and the cell of its region it ends in. The one control stage of the
/// simulation and of an agent driving on board.
pub(crate) fn drive_robot(
    field: &crate::navfn::NavField,
    robot: &super::Robot,
    cell: Option<u32>,
    width: usize,
    ctl: &control::ControlParams,
    path: &mut Vec<[f64; 2]>,
    track: &mut Vec<[f64; 2]>,
) -> (control::DriveOutcome, u32) {
    path.clear();
    path.push(robot.position);
    track.clear();
    track.push(robot.position);
    match cell {
        Some(cell) => {
            let centre = cell_centre(cell as usize, width);
            let outcome = control::drive(field, robot.position, centre, ctl, path, track);
            let end = *path.last().expect("one step at least");
            let home = control::home_cell(field, end, width).unwrap_or(robot.home);
            (outcome, home)
        }
        None => {
            path.push(robot.position);
            let stay = control::DriveOutcome {
                steps: 1,
                reached: false,
            };
            (stay, robot.home)
        }
    }
}

impl Simulation {
    /// Stage 1: labels for the current positions, of the scenario's partition
    /// ([`crate::params::Partition`]: Euclidean or geodesic). (One stage by hand, for benchmarks and
    /// tests: the stages are order-sensitive; [`Simulation::step`] runs them in order.)
    #[doc(hidden)]
    pub fn stage_labels(&mut self) -> Result<()> {
        let (robots, work) = (&self.state.robots, &mut self.work);
        work.sites.clear();
        work.sites
            .extend(robots.iter().map(|r| to_fixed(r.position)));
        work.homes.clear();
        work.homes.extend(robots.iter().map(|r| r.home));
        match self.config.params.partition {
            Partition::Euclidean => self
                .backend
                .labels(&work.sites, &work.homes, &mut work.labels),
            Partition::Geodesic => {
                self.backend
                    .geodesic_labels(&work.homes, &mut work.labels, &mut work.dist)
            }
        }
    }

    /// Stage 5: each robot's path for this iteration into [`Simulation::paths`] (start, then one
    /// point per control step) and [`Simulation::tracks`] (the exact trajectory), ending with
    /// the final leg to the chosen cell's centre ([`control::drive`]); the robots move when
    /// [`Simulation::stage_sensing`] commits.
    #[doc(hidden)]
    pub fn stage_control(&mut self) {
        let n = self.state.robots.len();
        let w = self.config.grid.width;
        self.size_path_buffers(n);
        let work = &mut self.work;
        let (fields, cells, controls) = (&work.fields, &work.cells, &self.config.controls);
        self.state
            .robots
            .par_iter()
            .zip(work.paths.par_iter_mut())
            .zip(work.tracks.par_iter_mut())
            .zip(work.outcomes.par_iter_mut())
            .zip(work.next_homes.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((((robot, path), track), outcome), home))| {
                let ctl = &controls[robot.id as usize];
                (*outcome, *home) = drive_robot(&fields[i], robot, cells[i], w, ctl, path, track);
            });
    }

    /// Sizes the per-robot path, track, outcome and home buffers for `n` robots.
    pub(crate) fn size_path_buffers(&mut self, n: usize) {
        let work = &mut self.work;
        work.paths.resize_with(n, Vec::new);
        work.tracks.resize_with(n, Vec::new);
        let none = control::DriveOutcome {
            steps: 0,
            reached: false,
        };
        work.outcomes.resize(n, none);
        work.next_homes.resize(n, 0);
    }

    /// Stages 6-7: every robot senses ([`crate::sensing`]): along its whole trajectory
    /// ([`SensingMode::Swept`]) or where it stopped ([`SensingMode::AtGoal`]), once, into the
    /// one global map, one backend call per group of equal `beta`; then the robots move to the
    /// ends of their paths and the remaining mass is summed.
    #[doc(hidden)]
    pub fn stage_sensing(&mut self) -> Result<()> {
        let (w, h) = (self.config.grid.width, self.config.grid.height);
        self.work.looks = 0;
        let asynchronous = self.config.params.execution == crate::params::Execution::Async;
        let mut ids = Vec::new();
        let mut idx = Vec::new();
        if self.work.detect {
            let n = self.state.robots.len();
            self.work.raw.clear();
            self.work.raw.resize(n, 0.0);
            self.work.sensed.clear();
            self.work.sensed.resize(n, false);
        }
        self.work.mass_before = self.state.mass;
        for g in 0..self.config.group_beta.len() {
            let beta = self.config.group_beta[g];
            let work = &mut self.work;
            ids.clear();
            idx.clear();
            // each sensing robot's points and radius, in partition order
            let mut from: Vec<(&[[f64; 2]], u32)> = Vec::new();
            for (i, robot) in self.state.robots.iter().enumerate() {
                let id = robot.id as usize;
                if self.config.beta_group[id] != g {
                    continue;
                }
                // synchronous: the iteration's path; asynchronous: the hops that ended
                let (track, end) = match (asynchronous, &work.finished.get(i)) {
                    (false, _) => (&work.tracks[i], work.paths[i].last()),
                    (true, Some(Some(hop))) => (&hop.track, hop.steps.last()),
                    (true, _) => continue,
                };
                let points = match self.config.params.sensing {
                    SensingMode::Swept => &track[..],
                    SensingMode::AtGoal => std::slice::from_ref(end.expect("start at least")),
                };
                from.push((points, self.config.radius2[id]));
                ids.push(robot.id);
                idx.push(i);
            }
            // the sweeps built in parallel, then put together in order
            let parts: Vec<sensing::SweepList> = from
                .par_iter()
                .with_min_len(sensing::SWEEPS_PER_TASK)
                .map(|&(points, r2)| {
                    let mut one = sensing::SweepList::default();
                    one.push(points.iter().copied(), r2, w, h);
                    one
                })
                .collect();
            work.sweeps.clear();
            for part in &parts {
                work.sweeps.append(part);
            }
            if !work.sweeps.is_empty() {
                // the cells each sweep sees, listed once (in parallel) for the looks, the
                // detection shares and the CPU backend's sensing
                sensing::sweep_lists(w, &work.sweeps, &mut work.seen);
                if work.detect {
                    self.attribute(&idx, beta)?;
                }
                let work = &mut self.work;
                self.backend.sense_listed(&work.sweeps, &work.seen, beta)?;
                self.count_looks();
                self.detect_targets(g, &ids);
            }
        }
        let work = &self.work;
        for ((robot, path), &home) in self
            .state
            .robots
            .iter_mut()
            .zip(&work.paths)
            .zip(&work.next_homes)
        {
            robot.position = *path.last().expect("start at least");
            robot.home = home;
        }
        self.backend.mass_blocks(&mut self.work.blocks)?;
        self.state.mass = sensing::total_mass(&self.work.blocks);
        Ok(())
    }

    /// Adds the looks of the sweeps just sensed: the free cells each sweep saw, once per sweep
    /// (the lists [`sensing::sweep_lists`] made: the cells the backends decayed).
    fn count_looks(&mut self) {
        let blocked = &self.config.grid.blocked;
        let free = |cells: &Vec<u32>| cells.iter().filter(|&&c| !blocked[c as usize]).count();
        let work = &mut self.work;
        let seen = work.seen.par_iter().with_min_len(sensing::SWEEPS_PER_TASK);
        work.looks += seen.map(free).sum::<usize>() as u64;
    }

    /// Marks the hidden targets that the sweeps of `beta` group `g` (one per robot `ids` of the
    /// group that sensed, in partition order) detect in this iteration ([`targets::detects`]).
    fn detect_targets(&mut self, g: usize, ids: &[u32]) {
        if self.state.hidden.is_empty() {
            return;
        }
        let w = self.config.grid.width as u32;
        let (seed, it) = (self.config.params.seed, self.state.iteration);
        let beta = self.config.group_beta[g];
        let sweeps = &self.work.sweeps;
        for (t, target) in self.state.hidden.iter_mut().enumerate() {
            if target.iteration.is_some() {
                continue;
            }
            let (r, c) = ((target.cell / w) as i32, (target.cell % w) as i32);
            let found = sweeps.sweeps.iter().zip(ids).any(|(s, &id)| {
                targets::sweep_covers(s, &sweeps.points, r, c)
                    && targets::detects(seed, t as u32, it, id, beta)
            });
            if found {
                target.iteration = Some(it);
            }
        }
    }

    /// Removes the robots whose [`crate::scenario::Failure`] is due at the current iteration;
    /// returns their ids.
    pub(crate) fn apply_failures(&mut self) -> Result<Vec<u32>> {
        let it = self.state.iteration;
        let due: Vec<u32> = self
            .config
            .failures
            .iter()
            .filter(|f| f.iteration == it)
            .map(|f| f.robot)
            .collect();
        let mut failed = Vec::new();
        for id in due {
            if self.state.robots.iter().any(|r| r.id == id) {
                self.remove_robot(id)?;
                failed.push(id);
            }
        }
        Ok(failed)
    }

    /// The motion stage ([`crate::motion`], only with `[pod.motion]`): advances the map by the
    /// iteration's `elapsed` time on the backend, moves the hidden targets not yet detected
    /// with the same model ([`motion::move_targets`]) and sums the remaining mass again. An
    /// error, before anything changes, when it needs more than [`motion::MAX_SUBSTEPS`]
    /// sub-steps.
    #[doc(hidden)]
    pub fn stage_motion(&mut self, elapsed: f64) -> Result<()> {
        let step = match &self.config.motion {
            Some(rates) => rates.substeps(elapsed)?,
            None => None,
        };
        self.advance_motion(step)
    }

    /// The motion stage for sub-steps `step` (`None`: nothing moves).
    pub(crate) fn advance_motion(&mut self, step: Option<MotionStep>) -> Result<()> {
        let (Some(step), Some(rates)) = (step, &self.config.motion) else {
            return Ok(());
        };
        self.backend.advance(step)?;
        let (it, seed) = (self.state.iteration, self.config.params.seed);
        motion::move_targets(rates, step, &mut self.state.hidden, it, seed);
        self.backend.mass_blocks(&mut self.work.blocks)?;
        self.state.mass = sensing::total_mass(&self.work.blocks);
        Ok(())
    }
}
