//! Asynchronous execution ([`Execution::Async`]): each robot replans the moment its drive ends.
//!
//! # Events
//! A robot's drive to one goal is a [`Hop`]: the control law's whole path towards the goal,
//! computed when the robot plans (the same strategy, navigation function, control law and step
//! limit as in synchronous execution). An iteration runs from one event to the next: it lasts
//! as many control steps as the hop nearest its end still needs (at least one), every robot
//! drives that many steps of its hop, and the robots whose hop ends then (ties: all of them)
//! sense it and plan again at the start of the next iteration, from the positions of all robots
//! at that moment. A robot with no reachable goal waits one control step and tries again. Time
//! advances in control steps of `dt` as in synchronous execution, but no robot waits for the
//! slowest: the event queue is the hops' remaining steps, ties broken by robot index (every
//! robot whose hop ends at the event replans at once, from one partition), so a run is
//! deterministic per seed and the same on every backend.
//!
//! # Sensing
//! A hop is sensed once, when it ends, like a synchronous iteration's path: along its whole
//! trajectory ([`crate::sensing::SensingMode::Swept`]) or at its end
//! ([`crate::sensing::SensingMode::AtGoal`]); the hops that end at one event are sensed
//! together, in robot order. The hidden targets are drawn against the event's iteration
//! number, and the motion model advances the map by each iteration's time.
//!
//! # No two robots in one cell (the paper's Proposition 1)
//! The robots that plan get the cells of the partition of the current positions minus every
//! cell that another robot's remaining hop touches (the closed cell squares holding its
//! trajectory's vertices and segment midpoints: every control-law segment lies in one closed
//! cell square), widened by one cell; those cells are labelled [`crate::voronoi::NOBODY`] and
//! the labels handed back to the backend, so every strategy that plans in the partition
//! (voronoi-mc, voronoi-argmax, voronoi-rate, lloyd) plans around them. A planning robot's own
//! home cell stays its own. A new hop therefore never enters a cell that another robot's hop
//! still needs, and by induction the hops in progress never share a cell. (The lawnmower
//! sweeps its fixed initial region, disjoint from the others'; greedy, random and ergodic roam
//! the free space in both modes and are not partitioned.)
//!
//! # What is not sensed
//! A drive is sensed when it ends, so a drive still under way when a run stops (its iterations
//! or a compare's time budget) is not, and neither is the drive of a robot that fails under
//! way (its data is lost with it; the others take over its region from the next plan). Both
//! make asynchronous results slightly pessimistic, never optimistic.
//!
//! # Strategies
//! Every strategy runs unchanged: it is asked for the goals of the robots that plan
//! ([`crate::strategy::PlanContext::replan`]) and the others' choices are ignored. The
//! whole-map work of a plan (voronoi-mc's samples, voronoi-rate's rate kernel) is done at
//! every event, for the planning robots' sake; ergodic adds every robot's position to its
//! time average at every event, not per unit of time.
//!
//! A checkpoint holds the hops in progress ([`crate::sim::Checkpoint::hops`]), so a resumed run
//! continues exactly.

use super::{path_length, Hop, Robot, Simulation};
use crate::control::{self, DriveOutcome};
use crate::error::Error;
use crate::error::Result;
use crate::grid::cell_centre;
use crate::navfn::cells_at;
use crate::params::Execution;
use crate::voronoi::NOBODY;
use rayon::prelude::*;

impl Simulation {
    /// The robots that choose a goal now: those without a hop in progress.
    pub(crate) fn replanning(&mut self) {
        let n = self.state.robots.len();
        self.state.hops.resize(n, None);
        self.work.replan.clear();
        self.work
            .replan
            .extend(self.state.hops.iter().map(|h| h.is_none()));
    }

    /// Takes from the planning robots' regions every cell another robot's remaining hop touches,
    /// widened by one cell (module docs), and hands the labels to the backend.
    pub(crate) fn reserve_hops(&mut self) -> Result<()> {
        let (w, h) = (self.config.grid.width, self.config.grid.height);
        let work = &mut self.work;
        if !work.replan.iter().any(|&r| r) || work.replan.iter().all(|&r| r) {
            return Ok(()); // nobody plans, or nobody is under way
        }
        let homes: Vec<Option<u32>> = self
            .state
            .robots
            .iter()
            .zip(&work.replan)
            .map(|(r, &p)| p.then_some(r.home))
            .collect();
        let labels = &mut work.labels;
        let mut touched = Vec::new();
        for hop in self.state.hops.iter().flatten() {
            touched.clear();
            hop_cells(&hop.track[hop.at()..], w, h, &mut touched);
            for &c in &touched {
                let (r, col) = ((c / w) as isize, (c % w) as isize);
                for dr in -1..=1 {
                    for dc in -1..=1 {
                        let (rr, cc) = (r + dr, col + dc);
                        if rr < 0 || cc < 0 || rr >= h as isize || cc >= w as isize {
                            continue;
                        }
                        let k = rr as usize * w + cc as usize;
                        let l = labels.label[k];
                        if l >= 0 && homes[l as usize].is_some_and(|home| home as usize != k) {
                            labels.label[k] = NOBODY;
                        }
                    }
                }
            }
        }
        self.backend.set_labels(&self.work.labels)
    }

    /// The new hops: for every robot that planned, the control law's whole path towards its
    /// chosen cell (one waiting step without one), on the navigation field its strategy
    /// prepared.
    pub(crate) fn start_hops(&mut self) {
        let w = self.config.grid.width;
        let (work, state) = (&self.work, &mut self.state);
        let controls = &self.config.controls;
        let robots = &state.robots;
        let made: Vec<Option<Hop>> = (0..robots.len())
            .into_par_iter()
            .map(|i| {
                if !work.replan[i] {
                    return None;
                }
                let r = robots[i];
                let mut hop = Hop {
                    id: r.id,
                    goal: work.goals[i],
                    cell: work.cells[i],
                    steps: Vec::new(),
                    homes: Vec::new(),
                    track: vec![r.position],
                    marks: Vec::new(),
                    done: 0,
                    reached: false,
                };
                match work.cells[i] {
                    Some(cell) => {
                        let field = &work.fields[i];
                        let centre = cell_centre(cell as usize, w);
                        let ctl = &controls[r.id as usize];
                        let out = control::drive_marked(
                            field,
                            r.position,
                            centre,
                            ctl,
                            &mut hop.steps,
                            &mut hop.track,
                            Some(&mut hop.marks),
                        );
                        hop.reached = out.reached;
                        let mut home = r.home;
                        for &p in &hop.steps {
                            home = control::home_cell(field, p, w).unwrap_or(home);
                            hop.homes.push(home);
                        }
                    }
                    None => {
                        hop.steps.push(r.position);
                        hop.homes.push(r.home);
                        hop.marks.push(1);
                    }
                }
                Some(hop)
            })
            .collect();
        for (slot, hop) in state.hops.iter_mut().zip(made) {
            if hop.is_some() {
                *slot = hop;
            }
        }
    }

    /// Drives every robot to the next event: the steps the hop nearest its end still needs.
    /// Fills the iteration's paths, tracks, outcomes and next homes (as the control stage
    /// does), moves the hops that end into [`super::Workspace::finished`] and returns the
    /// iteration's time.
    pub(crate) fn advance_hops(&mut self) -> f64 {
        let n = self.state.robots.len();
        self.size_path_buffers(n);
        let dt = self.config.params.dt;
        let k = self
            .state
            .hops
            .iter()
            .flatten()
            .map(Hop::remaining)
            .min()
            .unwrap_or(1)
            .max(1);
        let work = &mut self.work;
        work.finished.clear();
        work.finished.resize(n, None);
        work.busy.clear();
        work.busy.resize(n, 0.0);
        for (i, slot) in self.state.hops.iter_mut().enumerate() {
            let hop = slot.as_mut().expect("every robot has a hop");
            let from = hop.at();
            let first = hop.done as usize;
            let last = first + k - 1;
            let path = &mut work.paths[i];
            path.clear();
            path.push(hop.track[from]);
            path.extend_from_slice(&hop.steps[first..=last]);
            let track = &mut work.tracks[i];
            track.clear();
            track.extend_from_slice(&hop.track[from..hop.marks[last] as usize]);
            work.next_homes[i] = hop.homes[last];
            hop.done += k as u32;
            let ended = hop.remaining() == 0;
            work.outcomes[i] = DriveOutcome {
                steps: k as u32,
                reached: ended && hop.reached,
            };
            if hop.goal.is_some() {
                work.busy[i] = k as f64 * dt;
            }
            work.goals[i] = hop.goal;
            work.cells[i] = hop.cell;
            if ended {
                work.finished[i] = slot.take();
            }
        }
        k as f64 * dt
    }
}

impl Simulation {
    /// An error in asynchronous execution, which drives with the built-in control law only.
    pub(crate) fn synchronous(&self, what: &str) -> Result<()> {
        if self.swarm.is_some() {
            return Err(Error::Usage(format!(
                "cannot {what}() in a decentralized run (search.coordination = \"decentralized\"): its robots drive their agents' plans; use step()"
            )));
        }
        match self.config.params.execution {
            Execution::Sync => Ok(()),
            Execution::Async => Err(Error::Usage(format!(
                "cannot {what}() in asynchronous execution (search.execution = \"async\"): its robots drive the built-in control law's hops; use step()"
            ))),
        }
    }

    /// Active robot `i`'s time driving towards a goal in the iteration just sensed.
    pub(crate) fn busy(&self, i: usize) -> f64 {
        let work = &self.work;
        if self.config.params.execution == Execution::Async {
            return work.busy[i];
        }
        match work.cells[i] {
            Some(_) => work.outcomes[i].steps as f64 * self.config.params.dt,
            None => 0.0,
        }
    }

    /// When active robot `i`'s drive to a goal ended in the iteration just sensed: its time
    /// beyond its length at full speed ([`RobotRecord::overhead`]).
    pub(crate) fn overhead(&self, i: usize) -> Option<f64> {
        let (work, dt) = (&self.work, self.config.params.dt);
        let u_max = self.config.team[self.state.robots[i].id as usize].u_max;
        let (steps, track) = match work.finished.get(i) {
            Some(Some(h)) if h.goal.is_some() => (h.steps.len(), &h.track),
            Some(_) => return None,
            None if work.cells[i].is_some() => (work.outcomes[i].steps as usize, &work.tracks[i]),
            None => return None,
        };
        Some(steps as f64 * dt - path_length(track) / u_max)
    }
}

/// True when hop `h` belongs to one of `robots` and its indices are consistent.
pub(crate) fn hop_fits(h: &Hop, robots: &[Robot], cells: usize) -> bool {
    let k = h.steps.len();
    robots.iter().any(|r| r.id == h.id)
        && k > 0
        && h.homes.len() == k
        && h.marks.len() == k
        && (h.done as usize) < k
        && h.homes.iter().all(|&c| (c as usize) < cells)
        && h.cell.is_none_or(|c| (c as usize) < cells)
        && h.marks.windows(2).all(|m| m[0] <= m[1])
        && h.marks
            .iter()
            .all(|&m| m >= 1 && m as usize <= h.track.len())
}

/// The cells (row-major) whose closed squares hold a vertex or a segment midpoint of `track`
/// (each control-law segment lies in one closed cell square, so these are all the cells the
/// track touches), appended to `out`.
pub(crate) fn hop_cells(track: &[[f64; 2]], w: usize, h: usize, out: &mut Vec<usize>) {
    let mut add = |p: [f64; 2]| {
        for r in cells_at(p[1], h) {
            for c in cells_at(p[0], w) {
                out.push(r as usize * w + c as usize);
            }
        }
    };
    for (i, &p) in track.iter().enumerate() {
        add(p);
        if let Some(q) = track.get(i + 1) {
            add([(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0]);
        }
    }
    out.sort_unstable();
    out.dedup();
}
