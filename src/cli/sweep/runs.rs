//! Running pairs: one (strategy, seed) run for the sweep's time budget ([`run_pair`]), the
//! closest robot-robot distance its rows record ([`min_separation`]), and a pool of worker
//! threads over a list of pairs ([`run_pairs`]).

use super::{iteration_cap, Pair, Row, Sweep};
use crate::backend::Backend;
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::Simulation;
use crate::strategy::Registry;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// The closest distance between two robots at the same control step, over `paths` (per
/// robot its start, then its position after each control step, `dt` apart; a robot whose
/// path is shorter holds its last point). `inf` with fewer than two robots.
pub fn min_separation(paths: &[Vec<[f64; 2]>]) -> f64 {
    if paths.len() < 2 {
        return f64::INFINITY;
    }
    let steps = paths.iter().map(|p| p.len()).max().unwrap_or(0);
    let mut best2 = f64::INFINITY;
    let mut pts: Vec<[f64; 2]> = Vec::with_capacity(paths.len());
    for s in 0..steps {
        pts.clear();
        pts.extend(
            paths
                .iter()
                .filter_map(|p| p.get(s).or_else(|| p.last()).copied()),
        );
        // sweep along x: only points closer in x than the best distance so far can beat it
        pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let dx = pts[j][0] - pts[i][0];
                if dx * dx >= best2 {
                    break;
                }
                let dy = pts[j][1] - pts[i][1];
                best2 = best2.min(dx * dx + dy * dy);
            }
        }
    }
    best2.sqrt()
}

/// Runs one pair of `sweep` on `scenario` with `backend`: the scenario with the pair's seed,
/// [`Simulation::set_strategy`] with a fresh strategy of the pair's name from `registry`,
/// [`Simulation::hide_targets`], then iterations until the search time reaches the budget (at
/// most [`iteration_cap`]). Returns the start row and one row per iteration, or `None` when
/// `stop()` said so (asked before every iteration). Errors name the pair
/// ([`Error::Context`]).
pub fn run_pair(
    scenario: &Scenario,
    sweep: &Sweep,
    pair: &Pair,
    registry: &Registry,
    backend: Box<dyn Backend>,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Vec<Row>>> {
    let ctx = |e: Error| e.context(format!("strategy {}, seed {}", pair.strategy, pair.seed));
    let variant = super::Variant::parse(&pair.strategy).map_err(|e| ctx(Error::Usage(e)))?;
    let strategy = registry.make(variant.strategy).map_err(|e| ctx(e.into()))?;
    let sc = variant.apply(scenario).map_err(ctx)?.with_seed(pair.seed);
    crate::admission::admit(&sc, &*strategy).map_err(ctx)?;
    let mut sim = Simulation::with_backend(&sc, backend).map_err(ctx)?;
    sim.set_strategy(strategy).map_err(ctx)?;
    sim.hide_targets(sweep.targets).map_err(ctx)?;
    sim.keep_history(Some(1));
    let start: Vec<Vec<[f64; 2]>> = sim.robots().iter().map(|r| vec![r.position]).collect();
    let mut rows = vec![Row {
        strategy: pair.strategy.clone(),
        seed: pair.seed,
        iteration: -1,
        time: 0.0,
        detected_fraction: 0.0,
        distance: 0.0,
        min_separation: min_separation(&start),
        targets_found: 0,
        looks: 0,
        busy: 0.0,
        robot_time: 0.0,
        overhead: 0.0,
        goals: 0,
    }];
    let mut distance = 0.0;
    let (mut busy, mut robot_time, mut overhead, mut goals) = (0.0, 0.0, 0.0, 0u64);
    for _ in 0..iteration_cap(sweep.time_budget, sc.params.dt) {
        if sim.time() >= sweep.time_budget {
            break;
        }
        if stop() {
            return Ok(None);
        }
        let rec = sim.step().map_err(ctx)?;
        distance += rec.robots.iter().map(|r| r.distance).sum::<f64>();
        busy += rec.robots.iter().map(|r| r.busy).sum::<f64>();
        robot_time += rec.time * rec.robots.len() as f64;
        for o in rec.robots.iter().filter_map(|r| r.overhead) {
            overhead += o;
            goals += 1;
        }
        let (iteration, time, fraction, found, looks) = (
            rec.iteration,
            rec.cumulative_time,
            rec.detected_fraction,
            rec.targets_found,
            rec.cumulative_looks,
        );
        rows.push(Row {
            strategy: pair.strategy.clone(),
            seed: pair.seed,
            iteration: iteration as i64,
            time,
            detected_fraction: fraction,
            distance,
            min_separation: min_separation(sim.paths()),
            targets_found: found,
            looks,
            busy,
            robot_time,
            overhead,
            goals,
        });
    }
    Ok(Some(rows))
}

/// How [`run_pairs`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunsDone {
    /// Pairs finished (and handed to `done`).
    pub finished: usize,
    /// True when `stop` ended it before every pair was done.
    pub interrupted: bool,
}

/// Runs `pairs` of `sweep`, `jobs` at a time (each on a backend from `backends`, its strategy
/// from `registry`), and hands each finished pair's rows to `done` as it finishes (from the
/// worker thread, in completion order). Stops taking pairs and abandons the ones in flight
/// when `stop` is set or a pair fails; the error returned is that of the failed pair first in
/// `pairs`.
#[allow(clippy::too_many_arguments)]
pub fn run_pairs(
    scenario: &Scenario,
    sweep: &Sweep,
    pairs: &[Pair],
    registry: &Registry,
    jobs: usize,
    backends: &(dyn Fn() -> Result<Box<dyn Backend>> + Sync),
    stop: &AtomicBool,
    done: &(dyn Fn(&Pair, Vec<Row>) -> Result<()> + Sync),
) -> Result<RunsDone> {
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let abort = AtomicBool::new(false);
    let errors: Mutex<Vec<(usize, Error)>> = Mutex::new(Vec::new());
    // the workers stop on either flag
    let halt = || stop.load(Ordering::Relaxed) || abort.load(Ordering::Relaxed);
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, pairs.len().max(1)) {
            scope.spawn(|| loop {
                if halt() {
                    return;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(pair) = pairs.get(i) else { return };
                let r = backends()
                    .and_then(|b| run_pair(scenario, sweep, pair, registry, b, &halt))
                    .and_then(|rows| match rows {
                        Some(rows) => done(pair, rows).map(|()| true),
                        None => Ok(false),
                    });
                match r {
                    Ok(true) => {
                        finished.fetch_add(1, Ordering::SeqCst);
                    }
                    Ok(false) => return,
                    Err(e) => {
                        abort.store(true, Ordering::SeqCst);
                        errors.lock().expect("not poisoned").push((i, e));
                        return;
                    }
                }
            });
        }
    });
    let mut errors = errors.into_inner().expect("not poisoned");
    errors.sort_by_key(|(i, _)| *i);
    if let Some((_, e)) = errors.into_iter().next() {
        return Err(e);
    }
    let finished = finished.into_inner();
    Ok(RunsDone {
        finished,
        interrupted: finished < pairs.len(),
    })
}
