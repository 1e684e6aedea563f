//! `podsearch compare --sweep KEY=V1,V2,...`: the same compare for each value of one parameter
//! (a sensitivity study), each in its own directory `OUT/KEY=V/` (a whole compare directory:
//! `shard.json` records the value, so a rerun continues it and `merge` combines its shards),
//! then `OUT/sweep.csv` and `OUT/sweep.png`: per strategy the median EDT (and its 10-90 %
//! band) and the median POS at `T` against the value. With `--shard I/N` every value's
//! directory is that shard; `podsearch merge` of the shards' `OUT`s merges every value and
//! writes the same `sweep.csv` and `sweep.png` ([`merge_values`]).
//!
//! `KEY` is `search.NAME` for any `[search]` parameter ([`crate::params::SEARCH_PARAMS`],
//! set through the one override path, [`crate::Scenario::set`]) or `robots.random` (that many
//! robots at random free cells, drawn from each run's seed). Every value is applied to the
//! scenario and checked before anything runs.

use super::figures::{self, PALETTE};
use super::write_atomic;
use crate::cli::sweep::StrategySummary;
use crate::error::{Error, Result};
use crate::params::Value;
use crate::scenario::Scenario;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One parameter and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSweep {
    /// `search.NAME` or `robots.random`.
    pub key: String,
    /// The values as given.
    pub values: Vec<String>,
}

impl std::str::FromStr for ParamSweep {
    type Err = Error;

    /// Reads `KEY=V1,V2,...`.
    fn from_str(s: &str) -> Result<ParamSweep> {
        let quote = crate::scenario::input::quote;
        let (key, list) = s.split_once('=').ok_or_else(|| {
            Error::Usage(format!(
                "--sweep `{}`: expected KEY=V1,V2,... (e.g. search.beta=0.05,0.2,0.5)",
                quote(s)
            ))
        })?;
        let values: Vec<String> = list.split(',').map(|v| v.trim().to_string()).collect();
        if values.iter().any(|v| v.is_empty()) {
            return Err(Error::Usage(format!(
                "--sweep `{}`: an empty value",
                quote(s)
            )));
        }
        // the same number written twice (`0.5,0.50`) is the same value
        let same = |a: &str, b: &str| a == b || value_of(a) == value_of(b);
        for (i, v) in values.iter().enumerate() {
            if values[..i].iter().any(|w| same(w, v)) {
                return Err(Error::Usage(format!(
                    "--sweep: value {} given twice",
                    quote(v)
                )));
            }
        }
        let key = key.trim().to_string();
        let known = key == "robots.random"
            || key
                .strip_prefix("search.")
                .is_some_and(|n| crate::params::param(n).is_some());
        if !known {
            let mut keys: Vec<String> = crate::params::SEARCH_PARAMS
                .iter()
                .map(|p| format!("search.{}", p.name))
                .collect();
            keys.push("robots.random".into());
            return Err(Error::Usage(format!(
                "--sweep: unknown key `{}` (keys: {})",
                quote(&key),
                keys.join(", ")
            )));
        }
        Ok(ParamSweep { key, values })
    }
}

/// `sc` with `key = value`: a `[search]` parameter through [`Scenario::set`], or
/// `robots.random`; then validated. Errors name the key and the value.
pub fn apply(sc: &Scenario, key: &str, value: &str) -> Result<Scenario> {
    let mut out = sc.clone();
    let bad = |m: String| Error::Usage(format!("--sweep {key}={value}: {m}"));
    if key == "robots.random" {
        let n: usize = value
            .parse()
            .ok()
            .filter(|&n| n >= 1 && n as u64 <= crate::params::MAX_ROBOTS)
            .ok_or_else(|| bad(format!("must be in 1..={}", crate::params::MAX_ROBOTS)))?;
        if out.team != crate::params::TeamParams::default() {
            return Err(bad(
                "the scenario gives per-robot values; a new team size has none".into(),
            ));
        }
        out.robots = crate::scenario::random_positions(&out.grid, n, out.params.seed)
            .ok_or_else(|| bad(format!("only {} free cells", out.grid.free_cells())))?;
        out.random_robots = Some(n);
    } else {
        let name = key.strip_prefix("search.").unwrap_or(key);
        out.set(name, value_of(value)).map_err(|e| bad(e.message))?;
    }
    out.validate().map_err(|e| bad(e.to_string()))?;
    Ok(out)
}

/// A `--sweep` value as the scenario's parameter path takes it: an integer when it reads as
/// one, else a number, else a word.
fn value_of(text: &str) -> Value<'_> {
    match text.parse::<i64>() {
        Ok(i) => Value::Int(i),
        Err(_) => match text.parse::<f64>() {
            Ok(f) => Value::Float(f),
            Err(_) => Value::Text(text),
        },
    }
}

/// The directory of one value: `OUT/KEY=VALUE`.
pub fn value_dir(out: &Path, key: &str, value: &str) -> PathBuf {
    out.join(format!("{key}={value}"))
}

/// `sweep.csv`'s text: `key,value,time_budget,strategy,edt_median,edt_p10,edt_p90,
/// fraction_100_median,edt_of_bound`, one line per value and strategy (every value has the
/// same time budget: the scenario file's, or `--time-budget`).
pub fn sweep_csv(key: &str, budget: f64, results: &[(String, Vec<StrategySummary>)]) -> String {
    let mut s = String::from(
        "key,value,time_budget,strategy,edt_median,edt_p10,edt_p90,fraction_100_median,edt_of_bound\n",
    );
    for (value, sums) in results {
        for m in sums {
            s.push_str(&format!(
                "{key},{value},{budget},{},{},{},{},{},{}\n",
                m.strategy,
                m.edt.median,
                m.edt.p10,
                m.edt.p90,
                m.fraction[3].median,
                m.edt_of_bound.map(|v| v.to_string()).unwrap_or_default()
            ));
        }
    }
    s
}

/// Writes `sweep.csv` and `sweep.png` into `out`; returns their paths.
pub fn write(
    out: &Path,
    name: &str,
    key: &str,
    budget: f64,
    results: &[(String, Vec<StrategySummary>)],
) -> Result<Vec<PathBuf>> {
    let csv = out.join("sweep.csv");
    write_atomic(&csv, sweep_csv(key, budget, results).as_bytes())?;
    let png = out.join("sweep.png");
    super::with_atomic_path(&png, |p| figure(p, name, key, results))?;
    Ok(vec![csv, png])
}

/// `sweep.png`: the median EDT against the value per strategy, its 10-90 % band as bars; the
/// values equally spaced in the order given (numbers or words alike).
fn figure(
    path: &Path,
    name: &str,
    key: &str,
    results: &[(String, Vec<StrategySummary>)],
) -> Result<()> {
    figures::register_font();
    let e =
        |e: &dyn std::fmt::Display| Error::format(path, format!("drawing the figure failed: {e}"));
    let root = BitMapBackend::new(path, (820, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let n = results.len();
    let top = results
        .iter()
        .flat_map(|(_, s)| s.iter().map(|m| m.edt.p90))
        .filter(|v| v.is_finite())
        .fold(1.0f64, f64::max)
        * 1.35; // headroom: the legend sits above the data
    let labels: Vec<String> = results.iter().map(|(v, _)| v.clone()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{name}: expected detection time against {key} (median, 10-90 % band)"),
            ("sans-serif", 16),
        )
        .margin(14)
        .margin_right(24)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), 0f64..top)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc(key)
        .y_desc("EDT (time units; lower is better)")
        .x_labels(n.max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|v| figures::tick(*v))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|x| e(&x))?;
    let strategies: Vec<String> = results
        .first()
        .map(|(_, s)| s.iter().map(|m| m.strategy.clone()).collect())
        .unwrap_or_default();
    let k = strategies.len().max(1) as f64;
    for (si, name) in strategies.iter().enumerate() {
        let c = PALETTE[si % PALETTE.len()];
        let colour = RGBColor(c[0], c[1], c[2]);
        // a small offset per strategy so that bands do not hide each other
        let dx = (si as f64 - (k - 1.0) / 2.0) * 0.6 / k;
        let pts: Vec<(f64, f64)> = results
            .iter()
            .enumerate()
            .filter_map(|(i, (_, s))| s.get(si).map(|m| (i as f64 + dx, m.edt.median)))
            .collect();
        for (i, (_, s)) in results.iter().enumerate() {
            if let Some(m) = s.get(si) {
                let x = i as f64 + dx;
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x, m.edt.p10), (x, m.edt.p90.min(top))],
                        colour.mix(0.45).stroke_width(3),
                    )))
                    .map_err(|x| e(&x))?;
            }
        }
        chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label(name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
            .map_err(|x| e(&x))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}

/// What [`merge_values`] merged: the key, and per value (ascending) its results.
pub type MergedSweep = (String, Vec<(String, super::compare::Results)>);

/// `podsearch merge` of the shards of a `compare --sweep` (`dirs` are the `--out` of each
/// `--shard I/N`, each holding one `KEY=V/` compare directory per value): merges each value's
/// shards into `out/KEY=V/` ([`super::compare::merge`]) and writes `out/sweep.csv` and
/// `out/sweep.png`. `None` when `dirs` are plain compare directories (no sweep). Values in
/// ascending order (numbers by value).
pub fn merge_values(dirs: &[PathBuf], out: &Path) -> Result<Option<MergedSweep>> {
    let manifest = super::compare::SHARD_MANIFEST;
    if dirs.is_empty() || dirs[0].join(manifest).exists() {
        return Ok(None);
    }
    let values_in = |d: &Path| -> Result<Vec<String>> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .map_err(|e| Error::io(d, e))?
            .filter_map(|e| e.ok())
            .filter(|e| e.path().join(manifest).is_file())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains('='))
            .collect();
        v.sort();
        Ok(v)
    };
    let names = values_in(&dirs[0])?;
    if names.is_empty() {
        return Ok(None);
    }
    for d in &dirs[1..] {
        if values_in(d)? != names {
            return Err(Error::Usage(format!(
                "merge: {} and {} hold different values of the sweep ({})",
                dirs[0].display(),
                d.display(),
                names.join(", ")
            )));
        }
    }
    let key = names[0].split_once('=').map_or("", |x| x.0).to_string();
    if names.iter().any(|n| !n.starts_with(&format!("{key}="))) {
        return Err(Error::Usage(format!(
            "merge: {} holds the values of more than one key ({})",
            dirs[0].display(),
            names.join(", ")
        )));
    }
    let mut ordered: Vec<(String, String)> = names
        .iter()
        .map(|n| (n.clone(), n[key.len() + 1..].to_string()))
        .collect();
    ordered.sort_by(|a, b| match (a.1.parse::<f64>(), b.1.parse::<f64>()) {
        (Ok(x), Ok(y)) => x.total_cmp(&y),
        _ => a.1.cmp(&b.1),
    });
    super::create_dir(out)?;
    let mut results = Vec::new();
    for (name, value) in ordered {
        let shards: Vec<PathBuf> = dirs.iter().map(|d| d.join(&name)).collect();
        let (_, res) = super::compare::merge(&shards, &out.join(&name))?;
        results.push((value, res));
    }
    let sums: Vec<(String, Vec<StrategySummary>)> = results
        .iter()
        .map(|(v, r)| (v.clone(), r.summaries.clone()))
        .collect();
    let first = super::compare::read_manifest(&dirs[0].join(&names[0]))?;
    let sweep = &first.sweep;
    write(out, &sweep.scenario_name, &key, sweep.time_budget, &sums)?;
    Ok(Some((key, results)))
}
