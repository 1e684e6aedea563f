//! A pair's rows: [`Row`], one line of `compare.csv`, its CSV form (read back to the same
//! bits), and the checks that a row, and a whole run of rows, hold values a run can produce.
//! `merge` and a compare that finds earlier runs rely on them: rows read from disk are
//! checked before they count.

use super::Pair;
use crate::error::{Error, Result};
use std::path::Path;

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
    /// Looks made so far ([`crate::sim::IterationRecord::cumulative_looks`]).
    pub looks: u64,
    /// Robot-time spent driving towards goals so far ([`crate::sim::RobotRecord::busy`]).
    pub busy: f64,
    /// Robot-time so far: each iteration's time times its active robots.
    pub robot_time: f64,
    /// The goals' overheads so far, summed ([`crate::sim::RobotRecord::overhead`]).
    pub overhead: f64,
    /// Drives to a goal that ended so far (the overheads summed).
    pub goals: u64,
}

/// The header of `compare.csv` (and of every pair's file).
pub const CSV_HEADER: &str = "strategy,seed,iteration,time,detected_fraction,distance,\
min_separation,targets_found,looks,busy,robot_time,overhead,goals";

impl Row {
    /// The row as a CSV line (no newline); floating-point values in Rust's shortest form
    /// that parses back to the same bits (`inf` for infinity).
    pub fn csv_line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.strategy,
            self.seed,
            self.iteration,
            self.time,
            self.detected_fraction,
            self.distance,
            self.min_separation,
            self.targets_found,
            self.looks,
            self.busy,
            self.robot_time,
            self.overhead,
            self.goals
        )
    }

    /// Parses [`Row::csv_line`]'s form.
    pub fn parse(line: &str) -> std::result::Result<Row, String> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 13 {
            return Err(format!("{} fields, expected 13 ({CSV_HEADER})", f.len()));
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
                super::Variant::check(f[0])?;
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
            looks: f[8]
                .parse()
                .map_err(|_| format!("looks `{}` is not an unsigned integer", f[8]))?,
            busy: num(9, "busy")?,
            robot_time: num(10, "robot_time")?,
            overhead: num(11, "overhead")?,
            goals: f[12]
                .parse()
                .map_err(|_| format!("goals `{}` is not an unsigned integer", f[12]))?,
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
/// non-decreasing; looks non-decreasing.
pub fn check_row(r: &Row, prev: Option<&Row>, targets: usize) -> std::result::Result<(), String> {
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
    if r.min_separation.is_nan() || r.min_separation < 0.0 {
        return bad(format!("min separation {}", num(r.min_separation)));
    }
    let slack = 1e-9 * r.robot_time.abs().max(1.0);
    let busy_ok = r.robot_time.is_finite() && r.busy >= 0.0 && r.busy <= r.robot_time + slack;
    if !(busy_ok && r.overhead.is_finite()) {
        return bad(format!(
            "busy {} of robot-time {}, overhead {}",
            num(r.busy),
            num(r.robot_time),
            num(r.overhead)
        ));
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
        None if r.targets_found != 0 || r.looks != 0 || r.robot_time != 0.0 || r.goals != 0 => {
            bad(format!(
                "{} targets found, {} looks, robot-time {} and {} goals at the start",
                r.targets_found,
                r.looks,
                num(r.robot_time),
                r.goals
            ))
        }
        Some(p)
            if r.time < p.time
                || r.targets_found < p.targets_found
                || r.looks < p.looks
                || r.busy < p.busy
                || r.robot_time < p.robot_time
                || r.goals < p.goals =>
        {
            Err(format!(
                "{}: goes back in time, targets found, looks, busy time or goals",
                at()
            ))
        }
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
/// does (a run always gets there within [`iteration_cap`](super::iteration_cap) iterations, so a run that ends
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
