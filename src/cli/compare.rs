//! `podsearch compare` and `podsearch merge` on disk: the sweep's directory, its tables and
//! its figure. The runs and the statistics are [`crate::cli::sweep`]'s.
//!
//! # What a compare directory holds
//! * `shard.json` — written first: the sweep ([`ShardManifest`]); a directory holds one sweep,
//!   and the same command again continues it;
//! * `podsearch.lock` — while a compare is writing it;
//! * `runs/<strategy>-<seed>.csv` — each (strategy, seed) pair's rows, written (atomically) as
//!   the pair finishes: a killed compare loses only the pairs in flight, and the same command
//!   again skips the pairs whose file is there;
//! * `compare.csv` — every row of the shard's pairs, in canonical order;
//! * for a whole sweep (no `--shard`, or `0/1`) also `summary.csv`, `summary.md` and
//!   `compare.png`; `podsearch merge` writes these four files from the shards' `compare.csv`, byte for byte
//!   what the unsharded compare writes (both go through [`write_results`] with the same rows).

mod table;

use table::seed_range;
pub use table::{summary_markdown, summary_table};

use super::figures::{self, PALETTE};
use super::{write_atomic, write_json};
use crate::backend::Backend;
use crate::cli::sweep::{
    self as compare, Pair, Row, Shard, ShardInput, ShardManifest, StrategySummary, Sweep,
};
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The sweep's manifest in a compare directory.
pub const SHARD_MANIFEST: &str = "shard.json";
/// The rows.
pub const ROWS: &str = "compare.csv";
/// The per-strategy statistics.
pub const SUMMARY: &str = "summary.csv";
/// The table of [`summary_table`] as Markdown ([`summary_markdown`]), for reports.
pub const SUMMARY_MD: &str = "summary.md";
/// The figure.
pub const FIGURE: &str = "compare.png";
/// The optimal-search bound against time ([`crate::bound`]), for static targets.
pub const BOUND: &str = "bound.csv";

/// The folder of the finished pairs' rows.
pub const RUNS: &str = "runs";

/// Where and how to run a compare.
#[derive(Clone, Debug)]
pub struct CompareOptions {
    /// Output directory (created when missing).
    pub out: PathBuf,
    /// Pairs run at a time (at least 1).
    pub jobs: usize,
    /// Show a progress bar on stderr (when it is a terminal).
    pub progress: bool,
    /// Set (by a signal handler) to stop: the pairs in flight are abandoned.
    pub stop: Arc<AtomicBool>,
    /// Where the sweep's strategy names come from (default: the built-in ones); a planner
    /// adds its own strategies here to compare them with the built-in ones.
    pub registry: Arc<crate::strategy::Registry>,
}

impl CompareOptions {
    /// Options for `out`: one pair at a time, no progress bar.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        CompareOptions {
            out: out.into(),
            jobs: 1,
            progress: false,
            stop: Arc::new(AtomicBool::new(false)),
            registry: Arc::new(crate::strategy::Registry::builtin()),
        }
    }
}

/// Makes the backend of each (strategy, seed) run of a compare.
pub type BackendFactory = Box<dyn Fn() -> Result<Box<dyn Backend>> + Sync>;

/// The backend kind a compare of `sc` runs on (`cpu`, `gpu`) for `choice`, and the maker of
/// its backends: a CPU backend per run, or GPU backends sharing one device. The notes of the
/// choice go to stderr unless `quiet`.
pub fn backends(
    choice: crate::backend::BackendChoice,
    sc: &Scenario,
    quiet: bool,
) -> Result<(String, BackendFactory)> {
    use crate::backend;
    let cpu: BackendFactory =
        Box::new(|| Ok(Box::new(backend::CpuBackend::new()) as Box<dyn backend::Backend>));
    if choice == backend::BackendChoice::Cpu {
        return Ok(("cpu".into(), cpu));
    }
    let mut log = |m: &str| {
        if !quiet {
            eprintln!("{m}")
        }
    };
    let first = backend::create_for(choice, Some(backend::Workload::of(sc)), &mut log)?;
    if first.info().kind != "gpu" {
        return Ok(("cpu".into(), cpu));
    }
    #[cfg(feature = "gpu")]
    {
        drop(first);
        let ctx = backend::GpuContext::new()?;
        let gpu: BackendFactory = Box::new(move || {
            Ok(Box::new(backend::GpuBackend::with_context(ctx.clone())?)
                as Box<dyn backend::Backend>)
        });
        Ok(("gpu".into(), gpu))
    }
    #[cfg(not(feature = "gpu"))]
    unreachable!("without the gpu feature every backend is the CPU's")
}

/// The runs a compare of `sc` takes at a time when `--jobs` is not given, on backends of
/// `kind`: one on a GPU (the runs take turns on the device), else the CPU cores, but no more
/// runs at a time than the memory holds ([`crate::admission`]).
pub fn default_jobs(sc: &Scenario, kind: &str) -> usize {
    if kind == "gpu" {
        return 1;
    }
    // the cores, but no more runs at a time than the memory holds
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let w = crate::backend::Workload::of(sc);
    let cells = w.cells as u64;
    let per_cell = sc.motion.is_some() as u64 * crate::admission::BYTES_PER_MOTION_CELL
        + crate::admission::BYTES_PER_STRATEGY_CELL;
    let need = crate::admission::estimate(cells, w.robots as u64, w.samples as u64)
        .saturating_add(cells.saturating_mul(per_cell));
    let fit = crate::admission::available().map_or(cores as u64, |a| a / need.max(1));
    cores.min(fit as usize).max(1)
}

/// What a compare did.
#[derive(Clone, Debug, PartialEq)]
pub struct CompareReport {
    /// Pairs of the shard.
    pub pairs: usize,
    /// Pairs run now.
    pub ran: usize,
    /// Pairs whose rows an earlier invocation had left in `runs/`.
    pub reused: usize,
    /// The statistics (a whole sweep only; a shard's are `merge`'s).
    pub summaries: Option<Vec<StrategySummary>>,
    /// The optimal-search bound at the budget (a whole sweep with static targets).
    pub bound: Option<compare::BoundSummary>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// What [`write_results`] wrote and computed.
#[derive(Clone, Debug)]
pub struct Results {
    /// The files written.
    pub files: Vec<PathBuf>,
    /// Per strategy.
    pub summaries: Vec<StrategySummary>,
    /// The bound at the budget, with static targets.
    pub bound: Option<compare::BoundSummary>,
}

/// The file of `pair`'s rows in `dir`.
pub fn run_file(dir: &Path, pair: &Pair) -> PathBuf {
    dir.join(RUNS).join(format!("{}.csv", pair.stem()))
}

/// Reads a compare table (`compare.csv`, a pair's file).
pub fn read_rows(path: &Path) -> Result<Vec<Row>> {
    Ok(read_rows_digest(path)?.0)
}

/// Reads a compare table and the SHA-256 of its bytes ([`compare::sha256_hex`]).
fn read_rows_digest(path: &Path) -> Result<(Vec<Row>, String)> {
    use crate::scenario::input::{read_input, text, InputKind};
    let bytes = read_input(path, InputKind::RunState)?;
    let rows = compare::parse_rows(text(path, &bytes)?, path)?;
    Ok((rows, compare::sha256_hex(&bytes)))
}

/// Bytes of memory per byte of compare tables that the rows may take while the results are
/// written: a CSV line is at least 22 bytes and a [`Row`] 64, held at most three times at
/// once (as read, merged in canonical order, grouped per run).
pub const ROW_MEMORY_PER_CSV_BYTE: u64 = 9;

/// Refuses, before reading them, tables `files` whose rows would not fit in memory
/// ([`crate::admission::check`]).
fn admit_tables(files: &[PathBuf]) -> Result<()> {
    let bytes: u64 = files
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok())
        .map(|m| m.len())
        .sum();
    let first = files
        .first()
        .map(PathBuf::as_path)
        .unwrap_or(Path::new("."));
    crate::admission::check_bytes(
        first,
        "rows",
        bytes.saturating_mul(ROW_MEMORY_PER_CSV_BYTE),
        &format!(
            "reading {} of compare tables",
            crate::admission::human(bytes)
        ),
    )
}

/// Reads `dir/shard.json`.
pub fn read_manifest(dir: &Path) -> Result<ShardManifest> {
    use crate::scenario::input::{read_input, text, InputKind};
    let p = dir.join(SHARD_MANIFEST);
    let bytes = read_input(&p, InputKind::RunState)?;
    serde_json::from_str(text(&p, &bytes)?).map_err(|e| Error::format(&p, e.to_string()))
}

/// Makes `dir` ready for `manifest`'s sweep: an empty or new directory, or one holding the
/// same sweep (which it continues); anything else is refused.
fn prepare_dir(dir: &Path, manifest: &ShardManifest) -> Result<()> {
    if dir.join(SHARD_MANIFEST).exists() {
        let old = read_manifest(dir)?;
        if let Some((field, was, now)) = old.sweep.difference(&manifest.sweep) {
            return Err(Error::Usage(format!(
                "{}: holds another sweep ({field} {was} there, {now} now); choose another --out, or remove it to start over",
                dir.display()
            )));
        }
        if old.shard != manifest.shard {
            return Err(Error::Usage(format!(
                "{}: holds shard {} of this sweep, not {}; give each shard its own --out",
                dir.display(),
                old.shard,
                manifest.shard
            )));
        }
        return Ok(());
    }
    let entries: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != super::run::LOCK)
        .collect();
    if !entries.is_empty() {
        return Err(Error::Usage(format!(
            "{}: not empty and not a podsearch compare directory (no {SHARD_MANIFEST}); choose a new or empty --out",
            dir.display()
        )));
    }
    Ok(())
}

/// Runs the pairs of `manifest` (its shard of its sweep) on `scenario` that `opts.out` does
/// not hold yet, `opts.jobs` at a time, each on a backend from `backends`, and writes the
/// directory (see the module documentation). On a stop request it returns
/// [`Error::CompareInterrupted`] once the pairs in flight are abandoned; what finished is on
/// disk.
pub fn compare(
    scenario: &Scenario,
    manifest: &ShardManifest,
    backends: &(dyn Fn() -> Result<Box<dyn Backend>> + Sync),
    opts: &CompareOptions,
) -> Result<CompareReport> {
    let sweep = &manifest.sweep;
    manifest.validate()?;
    compare::Variant::check_entries(&sweep.strategies, &opts.registry, scenario)?;
    let out = &opts.out;
    super::create_dir(out)?;
    let _lock = super::run::Lock::take(out)?;
    prepare_dir(out, manifest)?;
    write_json(&out.join(SHARD_MANIFEST), manifest)?;
    let runs = out.join(RUNS);
    std::fs::create_dir_all(&runs).map_err(|e| Error::io(&runs, e))?;
    let mut pending = Vec::new();
    for pair in &manifest.pairs {
        let f = run_file(out, pair);
        if f.exists() {
            let rows = read_rows(&f)?;
            compare::check_run(pair, &rows, sweep.time_budget, sweep.targets)
                .map_err(|e| Error::format(&f, e))?;
        } else {
            pending.push(pair.clone());
        }
    }
    let total = manifest.pairs.len();
    let reused = total - pending.len();
    let bar = progress_bar(total as u64, reused as u64, opts.progress);
    let done = |pair: &Pair, rows: Vec<Row>| -> Result<()> {
        write_atomic(&run_file(out, pair), compare::rows_csv(&rows).as_bytes())?;
        bar.inc(1);
        Ok(())
    };
    let stop = &*opts.stop;
    let registry = &*opts.registry;
    let r = compare::run_pairs(
        scenario, sweep, &pending, registry, opts.jobs, backends, stop, &done,
    );
    bar.finish_and_clear();
    let r = r?;
    if r.interrupted {
        return Err(Error::CompareInterrupted {
            done: reused + r.finished,
            total,
            dir: out.display().to_string(),
        });
    }
    // every pair's rows from its file: the same parsed rows that `merge` reads back
    let files: Vec<PathBuf> = manifest.pairs.iter().map(|p| run_file(out, p)).collect();
    admit_tables(&files)?;
    let mut rows = Vec::new();
    for f in &files {
        rows.extend(read_rows(f)?);
    }
    let mut report = CompareReport {
        pairs: total,
        ran: r.finished,
        reused,
        summaries: None,
        bound: None,
        files: Vec::new(),
    };
    if manifest.shard == Shard::ALL {
        let bound = crate::bound::SearchBound::of(scenario);
        let res = write_results(out, sweep, rows, bound.as_ref())?;
        report.files = res.files;
        report.summaries = Some(res.summaries);
        report.bound = res.bound;
    } else {
        let text = compare::rows_csv(&rows);
        write_atomic(&out.join(ROWS), text.as_bytes())?;
        report.files.push(out.join(ROWS));
        // the digest merge checks the table against
        let done = ShardManifest {
            rows_sha256: Some(compare::sha256_hex(text.as_bytes())),
            ..manifest.clone()
        };
        write_json(&out.join(SHARD_MANIFEST), &done)?;
        // a whole sweep's results from an earlier invocation would not be this shard's
        for f in [SUMMARY, SUMMARY_MD, FIGURE, BOUND] {
            let p = out.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
            }
        }
    }
    report.files.push(out.join(SHARD_MANIFEST));
    Ok(report)
}

/// Writes `rows` as `compare.csv` text, atomically.
pub fn write_rows(path: &Path, rows: &[Row]) -> Result<()> {
    write_atomic(path, compare::rows_csv(rows).as_bytes())
}

/// Writes a whole sweep's `compare.csv`, `summary.csv`, `summary.md`, `compare.png` and, with
/// a `bound` (static targets), `bound.csv` into `dir` from its rows (in any order: written in
/// canonical order, [`compare::sort_rows`]); returns the files and the statistics.
pub fn write_results(
    dir: &Path,
    sweep: &Sweep,
    mut rows: Vec<Row>,
    bound: Option<&crate::bound::SearchBound>,
) -> Result<Results> {
    compare::sort_rows(sweep, &mut rows);
    let rows_path = dir.join(ROWS);
    let runs = compare::group_runs(sweep, &rows).map_err(|e| Error::format(&rows_path, e))?;
    write_rows(&rows_path, &rows)?;
    drop(rows);
    let ceiling = bound.map(|b| b.curve(sweep.time_budget, crate::bound::CURVE_POINTS));
    let edge = bound
        .zip(ceiling.as_ref())
        .map(|(b, c)| compare::BoundSummary::of(b, sweep.time_budget, c));
    let summaries = compare::summarize_runs(sweep, &runs, bound.zip(edge.as_ref()));
    let mut files = vec![rows_path];
    let bound_path = dir.join(BOUND);
    match (&ceiling, bound) {
        (Some(curve), Some(b)) => {
            write_atomic(&bound_path, bound_csv(curve, b).as_bytes())?;
            files.push(bound_path);
        }
        _ if bound_path.exists() => {
            std::fs::remove_file(&bound_path).map_err(|e| Error::io(&bound_path, e))?
        }
        _ => {}
    }
    let summary = dir.join(SUMMARY);
    write_atomic(&summary, compare::summary_csv(&summaries).as_bytes())?;
    let md = dir.join(SUMMARY_MD);
    write_atomic(
        &md,
        summary_markdown(sweep, &summaries, edge.as_ref()).as_bytes(),
    )?;
    let fig = dir.join(FIGURE);
    super::with_atomic_path(&fig, |p| figure(p, sweep, &runs, ceiling.as_deref()))?;
    files.extend([summary, md, fig]);
    Ok(Results {
        files,
        summaries,
        bound: edge,
    })
}

/// `bound.csv`'s text: `time,looks,detected_bound`, one line per time of `curve`, after a
/// comment line on how it was derived.
fn bound_csv(curve: &[(f64, u64, f64)], b: &crate::bound::SearchBound) -> String {
    let mut s = format!(
        "# optimal-search bound (podsearch::bound): looks(t) <= {} t + {} floor(t / {}), best allocation with beta {}\n",
        b.looks.per_time, b.looks.per_iteration, b.looks.dt, b.beta
    );
    s.push_str("time,looks,detected_bound\n");
    for (t, l, d) in curve {
        s.push_str(&format!("{t},{l},{d}\n"));
    }
    s
}

/// The bound of the scenario a merge's shards ran, when its file is still where the shards
/// say and unchanged (same SHA-256); else `None`, and the bound's columns stay empty.
fn merge_bound(manifest: &ShardManifest) -> Option<crate::bound::SearchBound> {
    let (mut sc, digest) = Scenario::load_with_digest(&manifest.scenario).ok()?;
    if digest != manifest.sweep.scenario_sha256 {
        return None;
    }
    for o in &manifest.sweep.overrides {
        let (key, value) = o.split_once('=')?;
        sc = super::sensitivity::apply(&sc, key, value).ok()?;
    }
    crate::bound::SearchBound::of(&sc)
}

/// Reads the shard directories `dirs`, checks that they are exactly the shards of one sweep
/// ([`compare::merge`]) and writes the whole sweep's results into `out` ([`write_results`]).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(Sweep, Results)> {
    let canon = |p: &Path| std::fs::canonicalize(p).ok();
    let out_c = canon(out);
    if out_c.is_some() && dirs.iter().any(|d| canon(d) == out_c) {
        return Err(Error::Usage(format!(
            "merge --out {}: is one of the shard directories; choose another",
            out.display()
        )));
    }
    if out.join(SHARD_MANIFEST).exists() {
        return Err(Error::Usage(format!(
            "merge --out {}: is a compare directory (it holds {SHARD_MANIFEST}); a merge writes into a new or empty directory, or one it wrote before",
            out.display()
        )));
    }
    if out.is_dir() {
        // a merge writes only the results: another directory's files would mix with them
        let results = [ROWS, SUMMARY, SUMMARY_MD, FIGURE, BOUND];
        let other = std::fs::read_dir(out)
            .map_err(|e| Error::io(out, e))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .find(|n| !results.contains(&n.as_str()) && n != super::run::LOCK);
        if let Some(n) = other {
            return Err(Error::Usage(format!(
                "merge --out {}: holds {n}, which a merge does not write; choose a new or empty directory",
                out.display()
            )));
        }
    } else if out.exists() {
        return Err(Error::Usage(format!(
            "merge --out {}: is not a directory",
            out.display()
        )));
    }
    let tables: Vec<PathBuf> = dirs.iter().map(|d| d.join(ROWS)).collect();
    admit_tables(&tables)?;
    let mut shards = Vec::with_capacity(dirs.len());
    let mut bound = None;
    for d in dirs {
        if !d.join(SHARD_MANIFEST).exists() {
            return Err(Error::Usage(format!(
                "merge: {} is not a compare directory (no {SHARD_MANIFEST})",
                d.display()
            )));
        }
        let manifest = read_manifest(d)?;
        let csv = d.join(ROWS);
        if !csv.exists() {
            return Err(Error::Usage(format!(
                "merge: {} has no {ROWS}: shard {} has not finished (run its compare again)",
                d.display(),
                manifest.shard
            )));
        }
        let (rows, rows_sha256) = read_rows_digest(&csv)?;
        if bound.is_none() {
            bound = Some(merge_bound(&manifest));
        }
        shards.push(ShardInput {
            dir: d.clone(),
            rows,
            rows_sha256,
            manifest,
        });
    }
    let (sweep, rows) = compare::merge(&shards)?;
    drop(shards);
    super::create_dir(out)?;
    let bound = bound.flatten();
    let res = write_results(out, &sweep, rows, bound.as_ref())?;
    Ok((sweep, res))
}

fn progress_bar(total: u64, done: u64, show: bool) -> indicatif::ProgressBar {
    let target = if show {
        indicatif::ProgressDrawTarget::stderr()
    } else {
        indicatif::ProgressDrawTarget::hidden()
    };
    let bar = indicatif::ProgressBar::with_draw_target(Some(total), target);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs (strategy x seed)  [{elapsed} < {eta}]",
        )
        .expect("valid template"),
    );
    bar.set_position(done);
    bar.reset_eta();
    bar
}

/// What `podsearch compare` prints for `report`: the table (a whole sweep) or a note (a
/// shard), then the files written into `out` (no newline at the end).
pub fn report_text(manifest: &ShardManifest, report: &CompareReport, out: &Path) -> String {
    let head = match &report.summaries {
        Some(sums) => summary_table(&manifest.sweep, sums, report.bound.as_ref())
            .trim_end()
            .to_string(),
        None => format!(
            "shard {}: {} (strategy x seed) done; combine all {} shards with `podsearch merge DIR... --out OUT`",
            manifest.shard,
            plural(report.pairs, "run", "runs"),
            manifest.shard.count
        ),
    };
    format!(
        "{head}\nwrote into {}: {} ({} now, {} from before in {RUNS}/)",
        crate::scenario::input::shown(out.display()),
        file_names(&report.files),
        plural(report.ran, "run", "runs"),
        plural(report.reused, "run", "runs"),
    )
}

/// The names of `files`, comma-separated (what the commands say they wrote).
pub fn file_names(files: &[PathBuf]) -> String {
    let names: Vec<String> = files
        .iter()
        .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    names.join(", ")
}

/// `n` and the noun for it.
pub fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// Per strategy of `sweep`, the spread over its runs of the detected fraction at each time of
/// `grid` ([`compare::value_at`]).
fn spreads(sweep: &Sweep, runs: &[Vec<Row>], grid: &[f64]) -> Vec<Vec<compare::Spread>> {
    let k = sweep.seeds as usize;
    (0..sweep.strategies.len())
        .map(|s| {
            grid.iter()
                .map(|&t| {
                    let v: Vec<f64> = runs[s * k..(s + 1) * k]
                        .iter()
                        .map(|r| compare::value_at(r, t, |x| x.detected_fraction))
                        .collect();
                    compare::Spread::of(&v)
                })
                .collect()
        })
        .collect()
}

/// The bound curve as a step function up to `t_end` (its value holds from each time to the
/// next), as points of a line.
fn steps(curve: &[(f64, u64, f64)], t_end: f64) -> Vec<(f64, f64)> {
    curve
        .windows(2)
        .flat_map(|w| [(w[0].0, w[0].2), (w[1].0, w[0].2)])
        .chain(curve.last().map(|p| (p.0, p.2)))
        .map(|(t, v)| (t.min(t_end), v.min(1.0)))
        .collect()
}

/// Intervals of the common time grid of [`figure`] (it evaluates `GRID_POINTS + 1` times).
pub const GRID_POINTS: usize = 400;

/// `compare.png`: the detected fraction against search time up to the budget, per strategy
/// the median over the seeds (line) and the 10-90 % band (shaded), on a common time grid of
/// [`GRID_POINTS`] + 1 times (each run's value at `t`: [`compare::value_at`]).
pub fn figure(
    path: &Path,
    sweep: &Sweep,
    runs: &[Vec<Row>],
    ceiling: Option<&[(f64, u64, f64)]>,
) -> Result<()> {
    figures::register_font();
    let e =
        |e: &dyn std::fmt::Display| Error::format(path, format!("drawing the figure failed: {e}"));
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let t_end = sweep.time_budget;
    let k = sweep.seeds as usize;
    let title = format!(
        "{}: probability of success, {} {}: median and 10-90 % band",
        sweep.scenario_name,
        if k == 1 { "seed" } else { "seeds" },
        seed_range(sweep)
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 17))
        .margin(14)
        .margin_right(26)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..t_end, 0f64..1.02f64)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("search time (cells / u_max)")
        .y_desc("POS: detected fraction of the probability of containment")
        .x_label_formatter(&|v| figures::tick(*v))
        .y_label_formatter(&|v| format!("{:.0}%", v * 100.0))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(|x| e(&x))?;
    let grid: Vec<f64> = (0..=GRID_POINTS)
        .map(|g| t_end * g as f64 / GRID_POINTS as f64)
        .collect();
    let curves = spreads(sweep, runs, &grid);
    let colour = |s: usize| {
        let c = PALETTE[s % PALETTE.len()];
        RGBColor(c[0], c[1], c[2])
    };
    // the bands first, so that every median line stays on top
    for (s, curve) in curves.iter().enumerate() {
        let band: Vec<(f64, f64)> = grid
            .iter()
            .zip(curve)
            .map(|(&t, p)| (t, p.p90))
            .chain(grid.iter().zip(curve).rev().map(|(&t, p)| (t, p.p10)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                colour(s).mix(0.18).filled(),
            )))
            .map_err(|x| e(&x))?;
    }
    for (s, curve) in curves.iter().enumerate() {
        let c = colour(s);
        chart
            .draw_series(LineSeries::new(
                grid.iter().zip(curve).map(|(&t, p)| (t, p.median)),
                c.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label(sweep.strategies[s].as_str())
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + Rectangle::new([(0, -6), (20, 6)], c.mix(0.18).filled())
                    + PathElement::new(vec![(0, 0), (20, 0)], c.stroke_width(2))
            });
    }
    if let Some(c) = ceiling {
        let steps = steps(c, t_end);
        let grey = RGBColor(60, 60, 60);
        chart
            .draw_series(DashedLineSeries::new(steps, 9, 6, grey.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label("ceiling (optimal-search bound)")
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (8, 0)], grey.stroke_width(2))
                    + PathElement::new(vec![(12, 0), (20, 0)], grey.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::MiddleRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}
