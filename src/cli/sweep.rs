//! Strategy comparison (`podsearch compare`, `podsearch merge`): one scenario searched by
//! several strategies ([`crate::strategy::Registry`]) over several seeds, each (strategy, seed) pair for the same physical
//! time budget, and the statistics that compare them. No files and no plotting here: the
//! directories, tables and figure are in [`crate::cli::compare`].
//!
//! # A sweep
//! A [`Sweep`] is everything that determines the numbers: the scenario (by the SHA-256 of its
//! file and of what it loads, [`crate::Scenario::file_digest`]), the strategies in the order given, `K` seeds, the hidden targets `M` and the time
//! budget `T`. Seed `k` (`k = 0..K-1`) is the scenario's `[search] seed + k` (wrapping): it
//! seeds the Monte Carlo samples, the hidden targets and their detections, the `random`
//! strategy's goals, and the placement of robots the file places at random
//! ([`crate::Scenario::with_seed`]). Its [`Pair`]s are
//! the strategies x the seeds, strategy-major in the order given, seeds ascending by `k`
//! ([`Sweep::pairs`]); [`Shard`] `I/N` takes the pairs whose position in that list is `I`
//! modulo `N`.
//!
//! # A pair's rows
//! [`run_pair`] builds a fresh [`Simulation`] with the pair's seed, sets the strategy, hides
//! `M` targets and steps until the search time reaches `T` (at most [`iteration_cap`]
//! iterations). It returns one [`Row`] for the start (iteration `-1`, time 0) and one per
//! iteration: the time at the end of the iteration, the detected fraction, the team's total
//! distance so far, the closest distance between two robots during the iteration
//! ([`min_separation`]) and the hidden targets found so far. The last iteration may end past
//! `T`: its row is kept, but the statistics use the rows up to `T` only.
//!
//! # Statistics ([`summarize`])
//! Per strategy, over its `K` runs: the detected fraction at 25 %, 50 % and 100 % of `T` (a
//! run's value at time `t` is that of its last row with `time <= t`, [`value_at`]) as median,
//! 10th and 90th percentile ([`percentile`]: linear interpolation between order statistics,
//! numpy's default); the median time to 50 % and 90 % of the mass (the time of a run's first
//! row up to `T` with that fraction; a run that never reaches it counts as `+inf`, so a median
//! may be `inf`) with the number of runs that reached it; the median distance per detected
//! mass (team distance at `T` / detected fraction at `T`, `inf` when nothing was detected);
//! the median detection time of all runs' hidden targets pooled (target `j` of a run is
//! detected at the first row whose count reaches `j`; undetected: `inf`); the median over the
//! runs of each run's closest robot-robot distance, and the number of iterations (all runs)
//! with a close encounter, closer than one cell.

use crate::backend::Backend;
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::Simulation;
use crate::strategy::Registry;
use std::fmt::Write as _;
use std::path::Path;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// The fractions of the time budget at which [`summarize`] reports the detected fraction.
pub const BUDGET_FRACTIONS: [f64; 3] = [0.25, 0.5, 1.0];

/// A robot-robot distance below this (in cells) is a close encounter.
pub const CLOSE_ENCOUNTER: f64 = 1.0;

/// Most seeds a sweep may have.
pub const MAX_SEEDS: u32 = 1 << 20;

/// Everything that determines a sweep's rows (what every shard of one sweep shares).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sweep {
    /// The scenario's `name`.
    pub scenario_name: String,
    /// SHA-256 (hex) of the scenario file and everything it loads ([`crate::Scenario::file_digest`]).
    pub scenario_sha256: String,
    /// The strategies' names, in the order given (the order of the rows and of the tables).
    pub strategies: Vec<String>,
    /// The scenario's `[search] seed`: seed `k` is `base_seed + k` (wrapping).
    pub base_seed: u64,
    /// Seeds per strategy, `K`.
    pub seeds: u32,
    /// Hidden targets per run, `M`.
    pub targets: usize,
    /// The time budget `T` every run searches for (time units: cells / `u_max`).
    pub time_budget: f64,
}

/// One (strategy, seed) run of a sweep.
#[derive(Clone, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Pair {
    /// The strategy's name.
    pub strategy: String,
    /// The seed (`base_seed + k`).
    pub seed: u64,
}

impl Pair {
    /// `<strategy>-<seed>`, the stem of the pair's file.
    pub fn stem(&self) -> String {
        format!("{}-{}", self.strategy, self.seed)
    }
}

impl Sweep {
    /// Checks the strategies (at least one, none twice), the seeds (`1..=MAX_SEEDS`), the
    /// targets and the budget (positive and finite).
    pub fn validate(&self) -> Result<()> {
        if self.strategies.is_empty() {
            return Err(Error::Usage("--strategies: no strategy given".into()));
        }
        for (i, s) in self.strategies.iter().enumerate() {
            crate::strategy::check_name(s).map_err(Error::Usage)?;
            if self.strategies[..i].contains(s) {
                return Err(Error::Usage(format!("--strategies: {s} is given twice")));
            }
        }
        if self.seeds == 0 || self.seeds > MAX_SEEDS {
            return Err(Error::Usage(format!(
                "--seeds {}: must be in 1..={MAX_SEEDS}",
                self.seeds
            )));
        }
        crate::targets::check_count(self.targets)
            .map_err(|m| Error::Usage(format!("--targets {}: {m}", self.targets)))?;
        if !(self.time_budget.is_finite() && self.time_budget > 0.0) {
            return Err(Error::Usage(format!(
                "--time-budget {}: must be a positive number of time units",
                crate::scenario::input::num(self.time_budget)
            )));
        }
        Ok(())
    }

    /// Seed number `k` (0-based): `base_seed + k`, wrapping.
    pub fn seed(&self, k: u32) -> u64 {
        self.base_seed.wrapping_add(k as u64)
    }

    /// Seed `seed`'s number `k`, if it is one of the sweep's.
    pub fn seed_index(&self, seed: u64) -> Option<u32> {
        let k = seed.wrapping_sub(self.base_seed);
        (k < self.seeds as u64).then_some(k as u32)
    }

    /// Every pair, in canonical order: strategy-major in the order given, seeds ascending.
    pub fn pairs(&self) -> Vec<Pair> {
        self.strategies
            .iter()
            .flat_map(|strategy| {
                (0..self.seeds).map(move |k| Pair {
                    strategy: strategy.clone(),
                    seed: self.seed(k),
                })
            })
            .collect()
    }

    /// The canonical position of `pair` ([`Sweep::pairs`]), if it is one of the sweep's.
    pub fn position(&self, pair: &Pair) -> Option<usize> {
        let s = self.strategies.iter().position(|x| *x == pair.strategy)?;
        let k = self.seed_index(pair.seed)?;
        Some(s * self.seeds as usize + k as usize)
    }

    /// The first field in which `other` differs from this sweep, with both values, or `None`
    /// when they are the same sweep.
    pub fn difference(&self, other: &Sweep) -> Option<(&'static str, String, String)> {
        let names = |v: &[String]| v.join(",");
        let fields = [
            (
                "scenario_sha256",
                self.scenario_sha256.clone(),
                other.scenario_sha256.clone(),
            ),
            (
                "scenario_name",
                self.scenario_name.clone(),
                other.scenario_name.clone(),
            ),
            (
                "strategies",
                names(&self.strategies),
                names(&other.strategies),
            ),
            (
                "base_seed",
                self.base_seed.to_string(),
                other.base_seed.to_string(),
            ),
            ("seeds", self.seeds.to_string(), other.seeds.to_string()),
            (
                "targets",
                self.targets.to_string(),
                other.targets.to_string(),
            ),
            (
                "time_budget",
                crate::scenario::input::num(self.time_budget),
                crate::scenario::input::num(other.time_budget),
            ),
        ];
        fields.into_iter().find(|(_, a, b)| a != b)
    }
}

/// The time budget of a compare: `given` (`--time-budget`), else the scenario's
/// `iterations x max_control_steps x dt`; an error when neither is there (`max_control_steps
/// = 0`, "until the goal", has no such bound) or `given` is not a positive number.
pub fn time_budget(params: &crate::SearchParams, given: Option<f64>) -> Result<f64> {
    let t = budget_of(params, given)?;
    let need = (t / params.dt).ceil() + 1.0;
    if need.is_nan() || need > MAX_RUN_ITERATIONS as f64 {
        return Err(Error::Usage(format!(
            "--time-budget {}: a run could take ceil(T / dt) + 1 = {need:e} iterations of dt = {}; at most {MAX_RUN_ITERATIONS} are allowed: give a smaller budget",
            number(t),
            params.dt
        )));
    }
    Ok(t)
}

/// `v` for a message or a table ([`crate::scenario::input::num`]).
pub fn number(v: f64) -> String {
    crate::scenario::input::num(v)
}

/// The budget given or the scenario's (see [`time_budget`]), not yet bounded.
fn budget_of(params: &crate::SearchParams, given: Option<f64>) -> Result<f64> {
    match given {
        Some(t) if t.is_finite() && t > 0.0 => Ok(t),
        Some(t) => Err(Error::Usage(format!(
            "--time-budget {t}: must be a positive number of time units"
        ))),
        None if params.max_control_steps == 0 => Err(Error::Usage(
            "the scenario runs every iteration until the goal (search.max_control_steps = 0), so it sets no time budget: give one with --time-budget T (time units: cells / u_max)".into(),
        )),
        None => {
            let t = params.iterations as f64 * params.max_control_steps as f64 * params.dt;
            if t > 0.0 && t.is_finite() {
                Ok(t)
            } else {
                Err(Error::Usage(format!(
                    "the scenario's time budget (search.iterations x max_control_steps x dt) is {t}: give one with --time-budget T"
                )))
            }
        }
    }
}

/// The most iterations a run of budget `budget` takes: every iteration lasts at least one
/// control step `dt` when a robot moves, so `ceil(budget / dt) + 1` reach it; never more than
/// [`MAX_RUN_ITERATIONS`], which [`time_budget`] keeps the budget within.
pub fn iteration_cap(budget: f64, dt: f64) -> u64 {
    let steps = (budget / dt).ceil();
    if steps.is_finite() && steps + 1.0 < MAX_RUN_ITERATIONS as f64 {
        steps as u64 + 1
    } else {
        MAX_RUN_ITERATIONS
    }
}

/// The most iterations one run of a compare may need ([`iteration_cap`]): a run keeps its rows
/// in memory until it finishes (about 70 bytes each), so a budget that could need more is
/// refused up front ([`time_budget`]).
pub const MAX_RUN_ITERATIONS: u64 = 1 << 20;

/// `I/N`: the `I`-th (0-based) of `N` slices of a sweep's pairs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// `I`, in `0..count`.
    pub index: u32,
    /// `N`, at least 1.
    pub count: u32,
}

impl Shard {
    /// The whole sweep: `0/1`.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// The pairs of this shard: those at positions `p` of `pairs` with `p % N == I`.
    pub fn select(&self, pairs: &[Pair]) -> Vec<Pair> {
        pairs
            .iter()
            .enumerate()
            .filter(|(p, _)| *p as u64 % self.count as u64 == self.index as u64)
            .map(|(_, pair)| pair.clone())
            .collect()
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// `I/N` with `N >= 1` and `0 <= I < N`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let bad = |why: &str| format!("--shard `{s}`: {why}");
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected I/N (slice I of N, 0-based: 0/4 to 3/4)"))?;
        let num = |t: &str| t.trim().parse::<u32>().ok();
        let (Some(index), Some(count)) = (num(i), num(n)) else {
            return Err(bad(
                "expected I/N, two non-negative integers (slice I of N, 0-based: 0/4 to 3/4)",
            ));
        };
        if count == 0 {
            return Err(bad("N must be at least 1"));
        }
        if index >= count {
            return Err(bad(&format!(
                "I must be in 0..={} (shards are numbered from 0)",
                count - 1
            )));
        }
        Ok(Shard { index, count })
    }
}

/// One line of `compare.csv`: a run's state at the end of an iteration (or at its start).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The strategy's name.
    pub strategy: String,
    /// The seed.
    pub seed: u64,
    /// The iteration (0-based); `-1` for the start.
    pub iteration: i64,
    /// Search time at the end of the iteration (0 at the start).
    pub time: f64,
    /// Detected fraction `1 - mass / initial mass` then.
    pub detected_fraction: f64,
    /// Distance driven by the whole team so far, in cells.
    pub distance: f64,
    /// The closest distance between two active robots at the same control step during the
    /// iteration (at the start: between the starting positions), in cells; `inf` with fewer
    /// than two robots.
    pub min_separation: f64,
    /// Hidden targets detected so far.
    pub targets_found: u32,
}

/// The header of `compare.csv` (and of every pair's file).
pub const CSV_HEADER: &str =
    "strategy,seed,iteration,time,detected_fraction,distance,min_separation,targets_found";

impl Row {
    /// The row as a CSV line (no newline); floating-point values in Rust's shortest form
    /// that parses back to the same bits (`inf` for infinity).
    pub fn csv_line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{}",
            self.strategy,
            self.seed,
            self.iteration,
            self.time,
            self.detected_fraction,
            self.distance,
            self.min_separation,
            self.targets_found
        )
    }

    /// Parses [`Row::csv_line`]'s form.
    pub fn parse(line: &str) -> std::result::Result<Row, String> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 8 {
            return Err(format!("{} fields, expected 8 ({CSV_HEADER})", f.len()));
        }
        let num = |i: usize, name: &str| -> std::result::Result<f64, String> {
            let v: f64 = f[i]
                .parse()
                .map_err(|_| format!("{name} `{}` is not a number", f[i]))?;
            if v.is_nan() {
                return Err(format!("{name} is NaN"));
            }
            Ok(v)
        };
        Ok(Row {
            strategy: {
                crate::strategy::check_name(f[0])?;
                f[0].to_string()
            },
            seed: f[1]
                .parse()
                .map_err(|_| format!("seed `{}` is not an unsigned integer", f[1]))?,
            iteration: f[2]
                .parse()
                .map_err(|_| format!("iteration `{}` is not an integer", f[2]))?,
            time: num(3, "time")?,
            detected_fraction: num(4, "detected_fraction")?,
            distance: num(5, "distance")?,
            min_separation: num(6, "min_separation")?,
            targets_found: f[7]
                .parse()
                .map_err(|_| format!("targets_found `{}` is not an unsigned integer", f[7]))?,
        })
    }

    /// The pair the row belongs to.
    pub fn pair(&self) -> Pair {
        Pair {
            strategy: self.strategy.clone(),
            seed: self.seed,
        }
    }
}

/// `rows` as CSV text: the header, then one line per row.
pub fn rows_csv(rows: &[Row]) -> String {
    let mut s = String::with_capacity(64 * (rows.len() + 1));
    s.push_str(CSV_HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv_line());
        s.push('\n');
    }
    s
}

/// Parses CSV text of [`rows_csv`]'s form; errors name `file` and the line.
pub fn parse_rows(text: &str, file: &Path) -> Result<Vec<Row>> {
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h == CSV_HEADER => {}
        _ => {
            return Err(Error::format(
                file,
                format!("not a compare table: the first line must be `{CSV_HEADER}`"),
            ))
        }
    }
    lines
        .enumerate()
        .map(|(k, l)| {
            Row::parse(l).map_err(|e| Error::format(file, format!("line {}: {e}", k + 2)))
        })
        .collect()
}

/// How much a run's detected fraction may fall from one row to the next: moving targets
/// (`[pod.motion]`) conserve the map's mass only up to `f32` rounding (a few `2^-24` per
/// sub-step), so a fraction can dip by that much; anything larger is not a run's.
pub const FRACTION_SLACK: f64 = 1e-6;

/// Checks that row `r` (the `k`-th of its run, after `prev`) holds values a run can produce
/// with `targets` hidden targets: the start row (`k = 0`) at time 0 with nothing detected,
/// driven or found; times finite and non-decreasing; the detected fraction in `[0, 1]` and
/// non-decreasing (up to [`FRACTION_SLACK`]); the distance finite, `>= 0` and non-decreasing;
/// the closest separation `>= 0` (or `inf`); targets found at most `targets` and
/// non-decreasing.
pub fn check_row(
    r: &Row,
    prev: Option<&Row>,
    targets: usize,
) -> std::result::Result<(), String> {
    use crate::scenario::input::num;
    let at = || format!("{}: iteration {}", r.pair().stem(), r.iteration);
    let bad = |what: String| Err(format!("{}: {what}, which no run produces", at()));
    if !r.time.is_finite() || r.time < 0.0 {
        return bad(format!("time {}", num(r.time)));
    }
    if !(0.0..=1.0).contains(&r.detected_fraction) {
        return bad(format!(
            "detected fraction {} (outside [0, 1])",
            num(r.detected_fraction)
        ));
    }
    if !r.distance.is_finite() || r.distance < 0.0 {
        return bad(format!("distance {}", num(r.distance)));
    }
    if !(r.min_separation >= 0.0) {
        return bad(format!("min separation {}", num(r.min_separation)));
    }
    if r.targets_found as u64 > targets as u64 {
        return bad(format!(
            "{} targets found of {targets} hidden",
            r.targets_found
        ));
    }
    match prev {
        None if r.time != 0.0 || r.detected_fraction != 0.0 || r.distance != 0.0 => bad(format!(
            "a start row at time {}, fraction {}, distance {} (a run starts at 0, 0, 0)",
            num(r.time),
            num(r.detected_fraction),
            num(r.distance)
        )),
        None if r.targets_found != 0 => bad(format!("{} targets found at the start", r.targets_found)),
        Some(p) if r.time < p.time || r.targets_found < p.targets_found => Err(format!(
            "{}: goes back in time or in targets found",
            at()
        )),
        Some(p) if r.distance < p.distance => bad(format!(
            "distance {} after {}",
            num(r.distance),
            num(p.distance)
        )),
        Some(p) if r.detected_fraction < p.detected_fraction - FRACTION_SLACK => bad(format!(
            "detected fraction {} after {} (it never falls)",
            num(r.detected_fraction),
            num(p.detected_fraction)
        )),
        _ => Ok(()),
    }
}

/// Checks that `rows` are one whole run of `pair` with time budget `budget` and `targets`
/// hidden targets: its rows only, iterations `-1, 0, 1, ...` in order, every row's values
/// possible ([`check_row`]), and complete: the last row reaches the budget and no earlier one
/// does (a run always gets there within [`iteration_cap`] iterations, so a run that ends
/// short was cut off).
pub fn check_run(
    pair: &Pair,
    rows: &[Row],
    budget: f64,
    targets: usize,
) -> std::result::Result<(), String> {
    use crate::scenario::input::num;
    if rows.is_empty() {
        return Err(format!("no rows for {}", pair.stem()));
    }
    let n = rows.len();
    if rows[n - 1].time.is_nan() || rows[n - 1].time < budget {
        return Err(format!(
            "{}: ends at iteration {}, search time {} < the time budget {}: the run is cut off",
            pair.stem(),
            rows[n - 1].iteration,
            num(rows[n - 1].time),
            num(budget)
        ));
    }
    if let Some(r) = rows[..n - 1].iter().find(|r| r.time >= budget) {
        return Err(format!(
            "{}: goes on after iteration {} reached the time budget {}",
            pair.stem(),
            r.iteration,
            num(budget)
        ));
    }
    for (k, r) in rows.iter().enumerate() {
        if r.pair() != *pair {
            return Err(format!(
                "a row of {} among the rows of {}",
                r.pair().stem(),
                pair.stem()
            ));
        }
        if r.iteration != k as i64 - 1 {
            return Err(format!(
                "{}: iteration {} where {} was due",
                pair.stem(),
                r.iteration,
                k as i64 - 1
            ));
        }
        check_row(r, k.checked_sub(1).map(|j| &rows[j]), targets)?;
    }
    Ok(())
}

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
    let strategy = registry
        .make(&pair.strategy)
        .map_err(|e| ctx(Error::Usage(e.to_string())))?;
    let sc = scenario.clone().with_seed(pair.seed);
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
    }];
    let mut distance = 0.0;
    for _ in 0..iteration_cap(sweep.time_budget, sc.params.dt) {
        if sim.time() >= sweep.time_budget {
            break;
        }
        if stop() {
            return Ok(None);
        }
        let rec = sim.step().map_err(ctx)?;
        distance += rec.robots.iter().map(|r| r.distance).sum::<f64>();
        let (iteration, time, fraction, found) = (
            rec.iteration,
            rec.cumulative_time,
            rec.detected_fraction,
            rec.targets_found,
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

/// Median, 10th and 90th percentile of a set of values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// The median (50th percentile).
    pub median: f64,
    /// The 10th percentile.
    pub p10: f64,
    /// The 90th percentile.
    pub p90: f64,
}

impl Spread {
    /// The spread of `values` (not empty; `inf` allowed, no NaN).
    pub fn of(values: &[f64]) -> Spread {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Spread {
            median: percentile(&v, 0.5),
            p10: percentile(&v, 0.1),
            p90: percentile(&v, 0.9),
        }
    }
}

/// The `p`-th quantile (`p` in `[0, 1]`) of `sorted` (ascending, not empty), numpy's default
/// method ("linear"): with `h = (n - 1) p`, `x[floor(h)] + (h - floor(h)) (x[floor(h) + 1] -
/// x[floor(h)])`, evaluated in exactly this form (numpy's own evaluation may differ in the
/// last bit). Infinite values stay infinite (never NaN): a quantile that interpolates towards
/// `inf` is `inf`, and one that falls on an order statistic is that statistic.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    assert!(!sorted.is_empty(), "percentile of no values");
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let frac = h - lo as f64;
    let a = sorted[lo];
    if frac == 0.0 || lo + 1 >= sorted.len() {
        return a;
    }
    let b = sorted[lo + 1];
    if a == b {
        a
    } else {
        a + frac * (b - a)
    }
}

/// A multiset of values held as (value, count) pairs, ascending by value: the pooled
/// detection times of a strategy's hidden targets, without one entry per target (a sweep of
/// `K` seeds with `M` targets each holds at most one pair per row, not `K M` values).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counted {
    items: Vec<(f64, u64)>,
}

impl Counted {
    /// The multiset of `items` (value, count), in any order; values not NaN.
    pub fn new(mut items: Vec<(f64, u64)>) -> Self {
        items.retain(|&(_, c)| c > 0);
        items.sort_by(|a, b| a.0.total_cmp(&b.0));
        Counted { items }
    }

    /// How many values there are.
    pub fn total(&self) -> u64 {
        self.items.iter().map(|&(_, c)| c).sum()
    }

    /// How many values are finite.
    pub fn finite(&self) -> u64 {
        self.items
            .iter()
            .filter(|(v, _)| v.is_finite())
            .map(|&(_, c)| c)
            .sum()
    }

    /// The value of rank `i` (0-based) in ascending order.
    fn at(&self, mut i: u64) -> f64 {
        for &(v, c) in &self.items {
            if i < c {
                return v;
            }
            i -= c;
        }
        unreachable!("rank below total")
    }

    /// [`percentile`] `p` of the values, exactly as of the expanded sorted list; `None` when
    /// there are none.
    pub fn percentile(&self, p: f64) -> Option<f64> {
        let n = self.total();
        if n == 0 {
            return None;
        }
        let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
        let lo = h.floor() as u64;
        let frac = h - lo as f64;
        let a = self.at(lo);
        if frac == 0.0 || lo + 1 >= n {
            return Some(a);
        }
        let b = self.at(lo + 1);
        Some(if a == b { a } else { a + frac * (b - a) })
    }

    /// The median ([`Counted::percentile`] 0.5).
    pub fn median(&self) -> Option<f64> {
        self.percentile(0.5)
    }
}

/// The detection times of the `targets` hidden targets of each of `runs` up to `budget`,
/// pooled: target `j` of a run is detected at the first row whose count reaches `j`; the
/// targets a run has not found by `budget` count as `inf`.
pub fn detection_times(runs: &[Vec<Row>], targets: usize, budget: f64) -> Counted {
    let mut items = Vec::new();
    for r in runs {
        let mut found = 0u64;
        for x in r.iter().take_while(|x| x.time <= budget) {
            let now = (x.targets_found as u64).min(targets as u64);
            if now > found {
                items.push((x.time, now - found));
                found = now;
            }
        }
        items.push((f64::INFINITY, targets as u64 - found));
    }
    Counted::new(items)
}

/// The median of `values` ([`percentile`] 0.5); `None` when there are none.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    Some(percentile(&v, 0.5))
}

/// A run's value of `get` at time `t`: that of its last row with `time <= t` (0 before the
/// first). `rows` in iteration order.
pub fn value_at(rows: &[Row], t: f64, get: impl Fn(&Row) -> f64) -> f64 {
    let n = rows.partition_point(|r| r.time <= t);
    if n == 0 {
        0.0
    } else {
        get(&rows[n - 1])
    }
}

/// The time of a run's first row up to `budget` whose detected fraction reaches `level`
/// (`inf` when none does).
pub fn time_to(rows: &[Row], level: f64, budget: f64) -> f64 {
    rows.iter()
        .take_while(|r| r.time <= budget)
        .find(|r| r.detected_fraction >= level)
        .map_or(f64::INFINITY, |r| r.time)
}

/// Per strategy: what `summary.csv` and the table hold ([`summarize`]).
#[derive(Clone, Debug, PartialEq)]
pub struct StrategySummary {
    /// The strategy's name.
    pub strategy: String,
    /// Runs (seeds).
    pub n_seeds: usize,
    /// Detected fraction at 25 %, 50 % and 100 % of the time budget ([`BUDGET_FRACTIONS`]).
    pub fraction: [Spread; 3],
    /// Median time to 50 % of the mass (`inf` when at most half of the runs got there).
    pub t50: f64,
    /// Runs that reached 50 % within the budget.
    pub t50_reached: usize,
    /// Median time to 90 % of the mass.
    pub t90: f64,
    /// Runs that reached 90 % within the budget.
    pub t90_reached: usize,
    /// Median over the runs of the team distance at the budget / the fraction detected by then.
    pub distance_per_mass: f64,
    /// Median detection time of all runs' hidden targets pooled (`inf` when at most half were
    /// detected; `None` without hidden targets).
    pub target_time: Option<f64>,
    /// Hidden targets detected within the budget, all runs.
    pub targets_detected: usize,
    /// Hidden targets, all runs.
    pub targets_hidden: usize,
    /// Median over the runs of each run's closest robot-robot distance (`inf` with one robot).
    pub min_separation: f64,
    /// Iterations, all runs, with two robots closer than [`CLOSE_ENCOUNTER`].
    pub close_encounters: usize,
}

/// The rows of each pair of `sweep`, in canonical pair order; an error when a pair's rows are
/// missing or broken ([`check_run`]) or a row is of no pair of the sweep. `rows` in any order.
pub fn group_runs(sweep: &Sweep, rows: &[Row]) -> std::result::Result<Vec<Vec<Row>>, String> {
    let pairs = sweep.pairs();
    let mut runs: Vec<Vec<Row>> = vec![Vec::new(); pairs.len()];
    for r in rows {
        let p = sweep
            .position(&r.pair())
            .ok_or_else(|| format!("a row of {}, which is not in the sweep", r.pair().stem()))?;
        runs[p].push(r.clone());
    }
    for (pair, run) in pairs.iter().zip(&mut runs) {
        run.sort_by_key(|r| r.iteration);
        check_run(pair, run, sweep.time_budget, sweep.targets)?;
    }
    Ok(runs)
}

/// `rows` sorted canonically: pairs in [`Sweep::pairs`] order, iterations ascending (rows of
/// pairs not in the sweep last, in the order given).
pub fn sort_rows(sweep: &Sweep, rows: &mut [Row]) {
    rows.sort_by_key(|r| (sweep.position(&r.pair()).unwrap_or(usize::MAX), r.iteration));
}

/// The statistics of every strategy of `sweep` (in its order) from the rows of all its pairs
/// (see the module documentation for the definitions).
pub fn summarize(sweep: &Sweep, rows: &[Row]) -> std::result::Result<Vec<StrategySummary>, String> {
    Ok(summarize_runs(sweep, &group_runs(sweep, rows)?))
}

/// [`summarize`] of the runs [`group_runs`] made (checked, in [`Sweep::pairs`] order).
pub fn summarize_runs(sweep: &Sweep, runs: &[Vec<Row>]) -> Vec<StrategySummary> {
    let t = sweep.time_budget;
    let k = sweep.seeds as usize;
    sweep
        .strategies
        .iter()
        .enumerate()
        .map(|(s, strategy)| {
            let runs = &runs[s * k..(s + 1) * k];
            let fraction = BUDGET_FRACTIONS.map(|f| {
                let v: Vec<f64> = runs
                    .iter()
                    .map(|r| value_at(r, f * t, |x| x.detected_fraction))
                    .collect();
                Spread::of(&v)
            });
            let times = |level: f64| -> (f64, usize) {
                let v: Vec<f64> = runs.iter().map(|r| time_to(r, level, t)).collect();
                let reached = v.iter().filter(|x| x.is_finite()).count();
                (median(&v).expect("K >= 1"), reached)
            };
            let (t50, t50_reached) = times(0.5);
            let (t90, t90_reached) = times(0.9);
            let per_mass: Vec<f64> = runs
                .iter()
                .map(|r| {
                    let d = value_at(r, t, |x| x.distance);
                    let f = value_at(r, t, |x| x.detected_fraction);
                    if f > 0.0 {
                        d / f
                    } else {
                        f64::INFINITY
                    }
                })
                .collect();
            let detections = detection_times(runs, sweep.targets, t);
            let minima: Vec<f64> = runs
                .iter()
                .map(|r| {
                    r.iter()
                        .take_while(|x| x.time <= t)
                        .map(|x| x.min_separation)
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
            let close_encounters = runs
                .iter()
                .flat_map(|r| r.iter().take_while(|x| x.time <= t))
                .filter(|x| x.iteration >= 0 && x.min_separation < CLOSE_ENCOUNTER)
                .count();
            StrategySummary {
                strategy: strategy.clone(),
                n_seeds: runs.len(),
                fraction,
                t50,
                t50_reached,
                t90,
                t90_reached,
                distance_per_mass: median(&per_mass).expect("K >= 1"),
                target_time: detections.median(),
                targets_detected: detections.finite() as usize,
                targets_hidden: detections.total() as usize,
                min_separation: median(&minima).expect("K >= 1"),
                close_encounters,
            }
        })
        .collect()
}

/// The header of `summary.csv`.
pub const SUMMARY_HEADER: &str = "strategy,n_seeds,\
fraction_25_median,fraction_25_p10,fraction_25_p90,\
fraction_50_median,fraction_50_p10,fraction_50_p90,\
fraction_100_median,fraction_100_p10,fraction_100_p90,\
t50_median,t50_reached,t90_median,t90_reached,distance_per_mass_median,\
target_time_median,targets_detected,targets_hidden,min_separation_median,close_encounters";

/// `summary.csv`'s text: [`SUMMARY_HEADER`], then one line per strategy (floating-point
/// values as in [`Row::csv_line`]; `target_time_median` empty without hidden targets).
pub fn summary_csv(summaries: &[StrategySummary]) -> String {
    let mut s = String::new();
    s.push_str(SUMMARY_HEADER);
    s.push('\n');
    for m in summaries {
        let _ = write!(s, "{},{}", m.strategy, m.n_seeds);
        for f in &m.fraction {
            let _ = write!(s, ",{},{},{}", f.median, f.p10, f.p90);
        }
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{},{},{},{},{}",
            m.t50,
            m.t50_reached,
            m.t90,
            m.t90_reached,
            m.distance_per_mass,
            m.target_time.map(|t| t.to_string()).unwrap_or_default(),
            m.targets_detected,
            m.targets_hidden,
            m.min_separation,
            m.close_encounters
        );
    }
    s
}

/// What a shard directory's `shard.json` holds: the sweep, where its scenario was, the backend
/// that ran it, which slice it is and its pairs.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShardManifest {
    /// Always [`SHARD_FORMAT`].
    pub format: String,
    /// The scenario file (absolute path, on the machine that ran the shard).
    pub scenario: std::path::PathBuf,
    /// The sweep.
    #[serde(flatten)]
    pub sweep: Sweep,
    /// The backend kind that ran it (`cpu`, `gpu`): every backend computes the same numbers,
    /// so shards of one sweep may differ in it.
    pub backend: String,
    /// Which slice.
    pub shard: Shard,
    /// Its pairs, in canonical order.
    pub pairs: Vec<Pair>,
    /// SHA-256 (hex, [`sha256_hex`]) of the shard's `compare.csv`, recorded once it is
    /// written (absent while the shard runs): `merge` refuses a table that does not match.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows_sha256: Option<String>,
}

/// The `format` of a `shard.json` (version 2: with [`ShardManifest::rows_sha256`]).
pub const SHARD_FORMAT: &str = "podsearch-compare-shard/2";

/// SHA-256 (hex) of `bytes`: the digest a shard's manifest records of its `compare.csv`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl ShardManifest {
    /// The manifest of slice `shard` of `sweep`.
    pub fn new(scenario: std::path::PathBuf, sweep: Sweep, backend: String, shard: Shard) -> Self {
        let pairs = shard.select(&sweep.pairs());
        ShardManifest {
            format: SHARD_FORMAT.into(),
            scenario,
            sweep,
            backend,
            shard,
            pairs,
            rows_sha256: None,
        }
    }

    /// Checks what a manifest read from disk claims before anything is allocated for it:
    /// its format, the sweep's counts and budget against the command line's bounds
    /// ([`Sweep::validate`]), the shard (`N` in `1..=` the sweep's pairs, so that every shard
    /// holds at least one pair; `I < N`) and that its pairs are those of its slice.
    pub fn validate(&self) -> Result<()> {
        if self.format != SHARD_FORMAT {
            return Err(Error::Usage(format!(
                "format `{}`, expected `{SHARD_FORMAT}` (a shard of another podsearch version: run it again)",
                crate::scenario::input::quote(&self.format)
            )));
        }
        self.sweep.validate()?;
        let pairs = self.sweep.strategies.len() as u64 * self.sweep.seeds as u64;
        check_shard(self.shard, pairs)?;
        if self.pairs != self.shard.select(&self.sweep.pairs()) {
            return Err(Error::Usage(format!(
                "its pairs are not those of shard {} of the sweep",
                self.shard
            )));
        }
        Ok(())
    }
}

/// Checks that `shard` is a slice of a sweep of `pairs` pairs: `N` in `1..=pairs` (each shard
/// holds at least one pair) and `I < N`.
pub fn check_shard(shard: Shard, pairs: u64) -> Result<()> {
    if shard.count == 0 || shard.index >= shard.count {
        return Err(Error::Usage(format!(
            "shard {shard}: I must be in 0..N and N at least 1"
        )));
    }
    if shard.count as u64 > pairs {
        return Err(Error::Usage(format!(
            "shard {shard}: the sweep has {pairs} (strategy x seed) pair{}, so N may be at most {pairs}",
            if pairs == 1 { "" } else { "s" }
        )));
    }
    Ok(())
}

/// One shard as `merge` reads it: where it came from, its manifest and its rows.
#[derive(Clone, Debug)]
pub struct ShardInput {
    /// Its directory (for messages).
    pub dir: std::path::PathBuf,
    /// Its `shard.json`.
    pub manifest: ShardManifest,
    /// Its `compare.csv`.
    pub rows: Vec<Row>,
    /// SHA-256 (hex) of its `compare.csv` as read.
    pub rows_sha256: String,
}

/// Up to five of the shards `missing` of `n` as `I/N`, with `...` when there are more.
fn few(missing: &[u32], n: u32) -> String {
    let mut s: Vec<String> = missing.iter().take(5).map(|i| format!("{i}/{n}")).collect();
    if missing.len() > 5 {
        s.push("...".into());
    }
    s.join(", ")
}

/// Combines the shards of one sweep into the rows of the whole sweep, in canonical order.
/// Refuses shards of different sweeps (the field that differs is named), of different `N`, a
/// shard given twice, a missing one, and a shard whose rows are not exactly its pairs' whole
/// runs.
pub fn merge(shards: &[ShardInput]) -> Result<(Sweep, Vec<Row>)> {
    let first = shards
        .first()
        .ok_or_else(|| Error::Usage("merge: no shard directories given".into()))?;
    let at = |s: &ShardInput| s.dir.join("shard.json");
    for s in shards {
        s.manifest
            .validate()
            .map_err(|e| Error::format(at(s), e.to_string()))?;
    }
    let sweep = &first.manifest.sweep;
    let n = first.manifest.shard.count;
    let mut seen: Vec<Option<&ShardInput>> = vec![None; n as usize];
    for s in shards {
        let m = &s.manifest;
        if let Some((field, a, b)) = sweep.difference(&m.sweep) {
            return Err(Error::Usage(format!(
                "merge: {} is of another sweep than {}: {field} is {b} there, {a} here (shards of one sweep share scenario file, strategies, seeds, targets and time budget)",
                s.dir.display(),
                first.dir.display()
            )));
        }
        if m.shard.count != n {
            return Err(Error::Usage(format!(
                "merge: {} is shard {} but {} is shard {}: shards of one sweep share N",
                s.dir.display(),
                m.shard,
                first.dir.display(),
                first.manifest.shard
            )));
        }
        if m.shard.index >= n {
            return Err(Error::format(
                at(s),
                format!("shard {} is not in 0..{n}", m.shard),
            ));
        }
        if let Some(other) = seen[m.shard.index as usize] {
            return Err(Error::Usage(format!(
                "merge: shard {} is given twice: {} and {}",
                m.shard,
                other.dir.display(),
                s.dir.display()
            )));
        }
        seen[m.shard.index as usize] = Some(s);
        if m.pairs != m.shard.select(&sweep.pairs()) {
            return Err(Error::format(
                at(s),
                format!("its pairs are not those of shard {} of the sweep", m.shard),
            ));
        }
    }
    let missing: Vec<u32> = (0..n).filter(|&i| seen[i as usize].is_none()).collect();
    if !missing.is_empty() {
        return Err(Error::Usage(format!(
            "merge: {} of the sweep's {n} shards {} missing ({}); every shard 0..{} of the sweep is needed",
            missing.len(),
            if missing.len() == 1 { "is" } else { "are" },
            few(&missing, n),
            n - 1
        )));
    }
    let mut rows = Vec::new();
    for s in shards {
        let csv = s.dir.join("compare.csv");
        match &s.manifest.rows_sha256 {
            Some(d) if *d == s.rows_sha256 => {}
            Some(_) => {
                return Err(Error::format(
                    &csv,
                    format!(
                        "its SHA-256 is not the one {} records: the table was changed after shard {} wrote it",
                        at(s).display(),
                        s.manifest.shard
                    ),
                ))
            }
            None => {
                return Err(Error::format(
                    at(s),
                    format!(
                        "records no digest of compare.csv: shard {} has not finished (run its compare again)",
                        s.manifest.shard
                    ),
                ))
            }
        }
        let mut runs: std::collections::BTreeMap<usize, Vec<Row>> = Default::default();
        for r in &s.rows {
            let p = sweep
                .position(&r.pair())
                .filter(|_| s.manifest.pairs.contains(&r.pair()))
                .ok_or_else(|| {
                    Error::format(
                        &csv,
                        format!(
                            "holds rows of {}, which is not a pair of shard {}",
                            r.pair().stem(),
                            s.manifest.shard
                        ),
                    )
                })?;
            runs.entry(p).or_default().push(r.clone());
        }
        for pair in &s.manifest.pairs {
            let p = sweep.position(pair).expect("a pair of the sweep");
            let mut run = runs.remove(&p).unwrap_or_default();
            run.sort_by_key(|r| r.iteration);
            check_run(pair, &run, sweep.time_budget, sweep.targets)
                .map_err(|e| Error::format(&csv, e))?;
            rows.extend(run);
        }
    }
    sort_rows(sweep, &mut rows);
    Ok((sweep.clone(), rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_numpys_and_keep_infinity() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&v, 0.5), 2.5);
        assert!((percentile(&v, 0.1) - 1.3).abs() < 1e-12);
        assert!((percentile(&v, 0.9) - 3.7).abs() < 1e-12);
        assert_eq!(percentile(&v, 1.0), 4.0);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&[5.0], 0.9), 5.0);
        let inf = f64::INFINITY;
        assert_eq!(percentile(&[1.0, inf], 0.5), inf);
        assert_eq!(percentile(&[1.0, 2.0, inf], 0.5), 2.0);
        assert_eq!(percentile(&[inf, inf], 0.5), inf);
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn shards_partition_the_pairs() {
        let sweep = Sweep {
            scenario_name: "s".into(),
            scenario_sha256: "x".into(),
            strategies: vec!["greedy".into(), "voronoi-mc".into()],
            base_seed: u64::MAX,
            seeds: 3,
            targets: 0,
            time_budget: 1.0,
        };
        let pairs = sweep.pairs();
        assert_eq!(pairs[0].seed, u64::MAX);
        assert_eq!(pairs[1].seed, 0, "seeds wrap");
        assert_eq!(pairs[3].strategy, "voronoi-mc");
        for (p, pair) in pairs.iter().enumerate() {
            assert_eq!(sweep.position(pair), Some(p));
        }
        let mut all: Vec<Pair> = (0..4)
            .flat_map(|i| Shard { index: i, count: 4 }.select(&pairs))
            .collect();
        all.sort_by_key(|p| sweep.position(p));
        assert_eq!(all, pairs);
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["4/4", "0/0", "x/2", "1", "", "1/2/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn rows_read_back_to_the_same_bits() {
        let r = Row {
            strategy: "lloyd".into(),
            seed: 7,
            iteration: -1,
            time: 0.1 + 0.2,
            detected_fraction: 1.0 / 3.0,
            distance: 1e-300,
            min_separation: f64::INFINITY,
            targets_found: 3,
        };
        let back = Row::parse(&r.csv_line()).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.time.to_bits(), r.time.to_bits());
        assert!(Row::parse("lloyd,7,0,NaN,0,0,0,0").is_err());
        let text = rows_csv(&[r.clone(), r.clone()]);
        assert_eq!(parse_rows(&text, Path::new("t.csv")).unwrap(), vec![r.clone(), r]);
    }

    #[test]
    fn min_separation_is_the_closest_pair_at_one_step() {
        // robot 1 arrives after one step and holds its place; robot 0 passes it at step 3
        let paths = vec![
            vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0]],
            vec![[9.0, 1.0], [3.0, 0.5]],
            vec![[20.0, 20.0]],
        ];
        assert_eq!(min_separation(&paths), 0.5);
        assert_eq!(min_separation(&paths[..1]), f64::INFINITY);
        // brute force on random points
        let mut x = 1u64;
        let mut rnd = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 * 50.0
        };
        let paths: Vec<Vec<[f64; 2]>> = (0..30)
            .map(|i| (0..(i % 5 + 1)).map(|_| [rnd(), rnd()]).collect())
            .collect();
        let mut best = f64::INFINITY;
        for s in 0..5 {
            for i in 0..30 {
                for j in i + 1..30 {
                    let a = paths[i][s.min(paths[i].len() - 1)];
                    let b = paths[j][s.min(paths[j].len() - 1)];
                    best = best.min(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
                }
            }
        }
        assert_eq!(min_separation(&paths), best);
    }
}
