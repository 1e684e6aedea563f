//! The statistics of a sweep (see the module docs of [`super`]): percentiles, the pooled
//! detection times of the hidden targets, a run's value at a time and its time to a level,
//! and per strategy the [`StrategySummary`] that `summary.csv` and the table print.

use super::{check_run, Row, Sweep, BUDGET_FRACTIONS, CLOSE_ENCOUNTER};
use std::fmt::Write as _;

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

/// A run's expected detection time up to `budget`: `integral over [0, budget] of (1 - P(t))
/// dt`, `P(t)` the detected fraction at `t` as [`value_at`] reads it (the last row with
/// `time <= t`).
pub fn edt(rows: &[Row], budget: f64) -> f64 {
    let (mut e, mut prev_t, mut prev_p) = (0.0, 0.0, 0.0);
    for r in rows {
        let t = r.time.min(budget);
        if t > prev_t {
            e += (1.0 - prev_p) * (t - prev_t);
            prev_t = t;
        }
        if r.time > budget {
            break;
        }
        prev_p = r.detected_fraction;
    }
    if budget > prev_t {
        e += (1.0 - prev_p) * (budget - prev_t);
    }
    e
}

/// The optimal-search bound of a sweep's scenario ([`crate::bound::SearchBound`]) at the
/// budget: what `summary.csv` compares every strategy with.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundSummary {
    /// The bound's expected detection time up to the budget (no strategy's is lower).
    pub edt: f64,
    /// The bound's detected fraction at the [`BUDGET_FRACTIONS`] of the budget.
    pub fraction: [f64; 4],
}

impl BoundSummary {
    /// The summary of `bound` for time budget `budget`, its EDT from `curve` (the bound's
    /// [`crate::bound::SearchBound::curve`] up to `budget`).
    pub fn of(
        bound: &crate::bound::SearchBound,
        budget: f64,
        curve: &[(f64, u64, f64)],
    ) -> BoundSummary {
        BoundSummary {
            edt: crate::bound::curve_edt(curve),
            fraction: BUDGET_FRACTIONS.map(|f| bound.at(f * budget).1),
        }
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
    /// Detected fraction at 12.5 %, 25 %, 50 % and 100 % of the time budget
    /// ([`BUDGET_FRACTIONS`]).
    pub fraction: [Spread; 4],
    /// Expected detection time up to the budget ([`edt`]).
    pub edt: Spread,
    /// The paired Wilcoxon signed-rank p-value of the runs' EDT against the first strategy's,
    /// seeds paired ([`super::signed_rank_p`]); `None` for the first strategy and where every
    /// pair is equal.
    pub p_value_edt: Option<f64>,
    /// Median over the runs of the detected fraction at the budget divided by the best
    /// allocation of the looks the run made ([`crate::bound::SearchBound::detected`]): below 1
    /// a strategy looked in the wrong places. `None` without a bound (a motion model).
    pub look_efficiency: Option<f64>,
    /// The same at an eighth of the budget, where the looks are still few and their placement
    /// tells most.
    pub look_efficiency_12: Option<f64>,
    /// The median EDT divided by the bound's (at least 1). `None` without a bound.
    pub edt_of_bound: Option<f64>,
    /// The median fraction at the budget divided by the bound's there (at most 1).
    pub fraction_of_bound: Option<f64>,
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
    /// Median over the runs of the share of robot-time spent driving towards a goal, up to
    /// the budget ([`Row::busy`] / [`Row::robot_time`]).
    pub utilisation: f64,
    /// Median over the runs of the mean overhead of a goal (time beyond its length at full
    /// speed, [`crate::sim::RobotRecord::overhead`]), up to the budget; `None` when no run
    /// ended a drive.
    pub overhead: Option<f64>,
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
pub fn summarize(
    sweep: &Sweep,
    rows: &[Row],
    bound: Option<&crate::bound::SearchBound>,
) -> std::result::Result<Vec<StrategySummary>, String> {
    let t = sweep.time_budget;
    let ceiling = bound.map(|b| {
        (
            b,
            BoundSummary::of(b, t, &b.curve(t, crate::bound::CURVE_POINTS)),
        )
    });
    let ceiling = ceiling.as_ref().map(|(b, s)| (*b, s));
    Ok(summarize_runs(sweep, &group_runs(sweep, rows)?, ceiling))
}

/// [`summarize`] of the runs [`group_runs`] made (checked, in [`Sweep::pairs`] order), with the
/// bound and its [`BoundSummary`] at the sweep's budget when there is one (computed once by
/// the caller, who also writes them).
pub fn summarize_runs(
    sweep: &Sweep,
    runs: &[Vec<Row>],
    ceiling: Option<(&crate::bound::SearchBound, &BoundSummary)>,
) -> Vec<StrategySummary> {
    let t = sweep.time_budget;
    let k = sweep.seeds as usize;
    let edts: Vec<f64> = runs.iter().map(|r| edt(r, t)).collect();
    let (bound, ceiling) = (ceiling.map(|c| c.0), ceiling.map(|c| c.1));
    sweep
        .strategies
        .iter()
        .enumerate()
        .map(|(s, strategy)| {
            let runs = &runs[s * k..(s + 1) * k];
            let own_edt = &edts[s * k..(s + 1) * k];
            let edt = Spread::of(own_edt);
            let p_value_edt = (s > 0)
                .then(|| super::signed_rank_p(own_edt, &edts[..k]))
                .flatten();
            let efficiency = |at: f64| -> Vec<f64> {
                bound
                    .map(|b| {
                        runs.iter()
                            .filter_map(|r| {
                                let best = b.detected(value_at(r, at, |x| x.looks as f64) as u64);
                                let got = value_at(r, at, |x| x.detected_fraction);
                                (best > 0.0).then(|| got / best)
                            })
                            .collect()
                    })
                    .unwrap_or_default()
            };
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
            let (min_separation, close_encounters) = separation(runs, t);
            let (utilisation, overhead) = busy_and_overhead(runs, t);
            StrategySummary {
                strategy: strategy.clone(),
                n_seeds: runs.len(),
                edt_of_bound: ceiling.as_ref().map(|c| edt.median / c.edt),
                fraction_of_bound: ceiling.as_ref().map(|c| fraction[3].median / c.fraction[3]),
                fraction,
                edt,
                p_value_edt,
                look_efficiency: median(&efficiency(t)),
                look_efficiency_12: median(&efficiency(BUDGET_FRACTIONS[0] * t)),
                t50,
                t50_reached,
                t90,
                t90_reached,
                distance_per_mass: median(&per_mass).expect("K >= 1"),
                target_time: detections.median(),
                targets_detected: detections.finite() as usize,
                targets_hidden: detections.total() as usize,
                min_separation,
                close_encounters,
                utilisation,
                overhead,
            }
        })
        .collect()
}

/// The median over `runs` of each run's closest robot-robot distance up to `t`, and the
/// iterations (all runs) with two robots closer than [`CLOSE_ENCOUNTER`].
fn separation(runs: &[Vec<Row>], t: f64) -> (f64, usize) {
    let minima: Vec<f64> = runs
        .iter()
        .map(|r| {
            r.iter()
                .take_while(|x| x.time <= t)
                .map(|x| x.min_separation)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let close = runs
        .iter()
        .flat_map(|r| r.iter().take_while(|x| x.time <= t))
        .filter(|x| x.iteration >= 0 && x.min_separation < CLOSE_ENCOUNTER)
        .count();
    (median(&minima).expect("K >= 1"), close)
}

/// The medians over `runs` of each run's share of robot-time driving towards a goal and of
/// its mean overhead per drive, at `t` ([`StrategySummary::utilisation`],
/// [`StrategySummary::overhead`]).
fn busy_and_overhead(runs: &[Vec<Row>], t: f64) -> (f64, Option<f64>) {
    let at = |r: &[Row], get: fn(&Row) -> f64| value_at(r, t, get);
    let utilisation: Vec<f64> = runs
        .iter()
        .filter(|r| at(r, |x| x.robot_time) > 0.0)
        .map(|r| at(r, |x| x.busy) / at(r, |x| x.robot_time))
        .collect();
    let overhead: Vec<f64> = runs
        .iter()
        .filter(|r| at(r, |x| x.goals as f64) > 0.0)
        .map(|r| at(r, |x| x.overhead) / at(r, |x| x.goals as f64))
        .collect();
    (median(&utilisation).unwrap_or(0.0), median(&overhead))
}

/// The header of `summary.csv`.
pub const SUMMARY_HEADER: &str = "strategy,n_seeds,\
edt_median,edt_p10,edt_p90,p_value_edt,edt_of_bound,fraction_100_of_bound,look_efficiency,look_efficiency_12,\
fraction_12_median,fraction_12_p10,fraction_12_p90,\
fraction_25_median,fraction_25_p10,fraction_25_p90,\
fraction_50_median,fraction_50_p10,fraction_50_p90,\
fraction_100_median,fraction_100_p10,fraction_100_p90,\
t50_median,t50_reached,t90_median,t90_reached,distance_per_mass_median,\
target_time_median,targets_detected,targets_hidden,min_separation_median,close_encounters,\
utilisation_median,overhead_median";

/// `summary.csv`'s text: [`SUMMARY_HEADER`], then one line per strategy (floating-point
/// values as in [`Row::csv_line`]; `target_time_median` empty without hidden targets;
/// `p_value_edt` empty for the first strategy, the bound's columns without a bound).
pub fn summary_csv(summaries: &[StrategySummary]) -> String {
    let mut s = String::new();
    s.push_str(SUMMARY_HEADER);
    s.push('\n');
    for m in summaries {
        let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{}",
            m.strategy,
            m.n_seeds,
            m.edt.median,
            m.edt.p10,
            m.edt.p90,
            opt(m.p_value_edt),
            opt(m.edt_of_bound),
            opt(m.fraction_of_bound),
            opt(m.look_efficiency),
            opt(m.look_efficiency_12)
        );
        for f in &m.fraction {
            let _ = write!(s, ",{},{},{}", f.median, f.p10, f.p90);
        }
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{},{},{},{},{},{},{}",
            m.t50,
            m.t50_reached,
            m.t90,
            m.t90_reached,
            m.distance_per_mass,
            m.target_time.map(|t| t.to_string()).unwrap_or_default(),
            m.targets_detected,
            m.targets_hidden,
            m.min_separation,
            m.close_encounters,
            m.utilisation,
            opt(m.overhead)
        );
    }
    s
}
