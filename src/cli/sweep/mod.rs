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
//! [`run_pair`] builds a fresh [`Simulation`](crate::Simulation) with the pair's seed, sets the strategy, hides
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

//!
//! # Where
//! Here the sweep itself ([`Sweep`], [`Pair`], [`Shard`], the time budget); in `rows.rs` the
//! rows and their checks; in `runs.rs` running pairs; in `stats.rs` the statistics; in
//! `shards.rs` the shard manifest and [`merge`]. Everything is re-exported here.

mod rows;
mod runs;
mod shards;
mod stats;
mod variant;
mod wilcoxon;

pub use rows::{check_row, check_run, parse_rows, rows_csv, Row, CSV_HEADER, FRACTION_SLACK};
pub use runs::{min_separation, run_pair, run_pairs, RunsDone};
pub use shards::{check_shard, merge, sha256_hex, ShardInput, ShardManifest, SHARD_FORMAT};
pub use stats::{
    detection_times, group_runs, median, percentile, sort_rows, summarize, summarize_runs,
    summary_csv, time_to, value_at, Counted, Spread, StrategySummary, SUMMARY_HEADER,
};
pub use stats::{edt, BoundSummary};
pub use variant::Variant;
pub use wilcoxon::signed_rank_p;

use crate::error::{Error, Result};
use std::str::FromStr;

/// The fractions of the time budget at which [`summarize`] reports the detected fraction.
pub const BUDGET_FRACTIONS: [f64; 4] = [0.125, 0.25, 0.5, 1.0];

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
    /// Parameters set on the scenario file's values, `KEY=VALUE` (`compare --sweep`,
    /// [`crate::cli::sensitivity`]); empty for the file as it is.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub overrides: Vec<String>,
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
            Variant::check(s).map_err(Error::Usage)?;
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
            ("overrides", shown(&self.overrides), shown(&other.overrides)),
        ];
        fields.into_iter().find(|(_, a, b)| a != b)
    }
}

/// A sweep's overrides as a message shows them: `KEY=V ...`, or `none`.
fn shown(overrides: &[String]) -> String {
    if overrides.is_empty() {
        "none".into()
    } else {
        overrides.join(" ")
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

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
            overrides: Vec::new(),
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
            looks: 12,
            busy: 0.75,
            robot_time: 1.5,
            overhead: -1e-17,
            goals: 2,
        };
        let back = Row::parse(&r.csv_line()).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.time.to_bits(), r.time.to_bits());
        assert!(Row::parse("lloyd,7,0,NaN,0,0,0,0,0,0,0,0,0").is_err());
        let text = rows_csv(&[r.clone(), r.clone()]);
        assert_eq!(
            parse_rows(&text, Path::new("t.csv")).unwrap(),
            vec![r.clone(), r]
        );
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
