//! The `podsearch` command-line tool: `run`, `compare`, `merge`, `voronoi`, `navfn`, `generate`,
//! `gpu-info`.

use clap::{CommandFactory, Parser, Subcommand};
use podsearch::backend::{self, BackendChoice};
use podsearch::cli as output;
use podsearch::navfn::{NavField, Stop};
use podsearch::params::{Execution, Partition};
use podsearch::scenario::SensingMode;
use podsearch::strategy::{BuiltIn, Registry};
use podsearch::{Error, Result, Scenario};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// `println!` that returns an error naming stdout instead of panicking (a full device, a
/// closed pipe).
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($t)*).map_err(|e| Error::io("<stdout>", e))?;
    }};
}

#[derive(Parser)]
#[command(
    name = "podsearch",
    version,
    about = "Prioritized multi-robot search (Voronoi + Monte Carlo + navigation functions)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the search and write metrics, trajectories, the final map and figures.
    Run(RunArgs),
    /// Write a synthetic scenario (square grid, random polygon obstacles, Gaussian POD, random
    /// robots), all drawn from `--seed`.
    Generate {
        /// Grid side in cells.
        #[arg(long)]
        size: usize,
        /// Number of robots.
        #[arg(long)]
        robots: usize,
        /// Seed of the obstacles, POD, robots and search.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Iterations written into the scenario.
        #[arg(long, default_value_t = 50)]
        iterations: usize,
        /// Output `.toml`.
        #[arg(long)]
        out: PathBuf,
    },
    /// Print the GPU adapter that `--backend gpu` would use (exit status 1 when there is none).
    GpuInfo,
    /// List the strategies `run --strategy` and `compare --strategies` take, one a line with
    /// what it does.
    Strategies,
    /// Write the partition of the initial positions (the scenario's `search.partition`) as int32
    /// [row, col]: the robot per cell, -1 on obstacles, -2 for free cells no robot owns.
    Voronoi {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output `.npy`.
        #[arg(long)]
        out: PathBuf,
        /// Backend.
        #[arg(long, default_value = "auto", value_parser = named::<BackendChoice>(BackendChoice::NAMES))]
        backend: BackendChoice,
    },
    /// Write robot I's navigation function for a goal vertex, float32 (H+1, W+1), +inf where
    /// a vertex is not in its graph or not reachable.
    Navfn(NavfnArgs),
    /// Search one scenario with several strategies over several seeds for one time budget:
    /// compare.csv, summary.csv, compare.png and a table (with --shard, one slice's
    /// compare.csv, for `merge`).
    Compare(CompareArgs),
    /// Combine the directories of `compare --shard I/N` (all N of them) into exactly the
    /// compare.csv, summary.csv and compare.png that the unsharded compare writes.
    Merge(MergeArgs),
    /// One robot as its own process: plans, drives and senses on board and talks to the other
    /// robots' agents over Zenoh (feature `zenoh`).
    #[cfg(feature = "zenoh")]
    Agent(output::swarm::AgentArgs),
    /// One agent process per robot on this machine over Zenoh (a router on localhost), their
    /// search written into --out with the files of `run` (feature `zenoh`).
    #[cfg(feature = "zenoh")]
    Swarm(output::swarm::SwarmArgs),
}

/// The arguments of `podsearch compare`.
#[derive(clap::Args)]
struct CompareArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Strategies, comma-separated, in the order of the rows and tables (default: all; the
    /// list is the registry's, filled in by `main`).
    #[arg(long, value_name = "A,B,...")]
    strategies: Option<String>,
    /// Seeds per strategy: seed k is the scenario's `search.seed` + k, k = 0..K-1.
    #[arg(
        long,
        value_name = "K",
        default_value_t = 10,
        allow_negative_numbers = true
    )]
    seeds: u32,
    /// Hidden targets per run, drawn from the initial POD map with the run's seed.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0,
        allow_negative_numbers = true
    )]
    targets: usize,
    /// Search time of every run, in time units (cells / u_max) (default: the scenario's
    /// iterations x max_control_steps x dt).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    time_budget: Option<f64>,
    /// Output directory (a rerun of the same command continues it).
    #[arg(long, default_value = "compare-out")]
    out: PathBuf,
    /// Run only slice I of N (0-based) of the (strategy, seed) pairs and write its
    /// compare.csv; combine the N directories with `podsearch merge`.
    #[arg(long, value_name = "I/N", allow_hyphen_values = true)]
    shard: Option<String>,
    /// Backend (with a GPU the runs take turns on the one device).
    #[arg(long, default_value = "cpu", value_parser = named::<BackendChoice>(BackendChoice::NAMES))]
    backend: BackendChoice,
    /// Runs at a time (default: the CPU cores, as many as the memory holds; 1 on a GPU).
    #[arg(long, value_name = "J", allow_negative_numbers = true)]
    jobs: Option<usize>,
    /// No progress bar and no notes on stderr (the table still goes to stdout).
    #[arg(long)]
    quiet: bool,
    /// A sensitivity study: the compare once per value of KEY (`search.NAME` or
    /// `robots.random`), each in OUT/KEY=V/, then OUT/sweep.csv and OUT/sweep.png (EDT
    /// against the value per strategy).
    #[arg(long, value_name = "KEY=V1,V2,...")]
    sweep: Option<String>,
    /// When robots replan, for every strategy without its own `@sync`/`@async` (default: the
    /// scenario's `search.execution`).
    #[arg(long, value_parser = named::<Execution>(Execution::NAMES))]
    execution: Option<Execution>,
    /// The regions' partition, for every strategy without its own `@euclidean`/`@geodesic`
    /// (default: the scenario's `search.partition`).
    #[arg(long, value_parser = named::<Partition>(Partition::NAMES))]
    partition: Option<Partition>,
    #[command(flatten)]
    comm: podsearch::cli::run::comm::CompareCommFlags,
}

/// The arguments of `podsearch merge`.
#[derive(clap::Args)]
struct MergeArgs {
    /// The shard directories (`compare --shard I/N --out DIR`), every I of 0..N once.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Where to write compare.csv, summary.csv and compare.png.
    #[arg(long)]
    out: PathBuf,
}

/// Sets `stop` on SIGINT and SIGTERM.
fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .map_err(|e| Error::Usage(format!("installing the signal handler: {e}")))?;
    }
    Ok(stop)
}

/// `podsearch compare`: the sweep from the options and the scenario, its shard run
/// ([`output::compare::compare`]), then the table (a whole sweep) or a note (a shard).
fn cmd_compare(a: CompareArgs) -> Result<()> {
    use podsearch::cli::sensitivity;
    let shard = match &a.shard {
        None => podsearch::cli::sweep::Shard::ALL,
        Some(s) => s.parse().map_err(Error::Usage)?,
    };
    if a.jobs == Some(0) {
        return Err(Error::Usage("--jobs 0: must be at least 1".into()));
    }
    let strategies = strategy_names(a.strategies.as_deref())?;
    let (mut sc, digest) = Scenario::load_with_digest(&a.scenario)?;
    // --execution and --partition: overrides of the file, recorded as such
    let mut fixed = Vec::new();
    let (comm, sweep) = a.comm.resolve(a.sweep.as_deref())?;
    let comm = comm.iter().map(|(k, v)| (*k, Some(v.as_str())));
    for (key, v) in [
        ("search.execution", a.execution.map(Execution::name)),
        ("search.partition", a.partition.map(Partition::name)),
    ]
    .into_iter()
    .chain(comm)
    {
        if let Some(v) = v {
            sc = sensitivity::apply(&sc, key, v)?;
            fixed.push(format!("{key}={v}"));
        }
    }
    let abs = std::fs::canonicalize(&a.scenario).map_err(|e| Error::io(&a.scenario, e))?;
    // one compare of the file as it is, or one per value of --sweep (every value checked first)
    let mut plan = Vec::new();
    let study = sweep
        .as_deref()
        .map(str::parse::<sensitivity::ParamSweep>)
        .transpose()?;
    match &study {
        None => plan.push((sc.clone(), fixed.clone(), a.out.clone())),
        Some(ps) => {
            for v in &ps.values {
                let scv = sensitivity::apply(&sc, &ps.key, v)?;
                let dir = sensitivity::value_dir(&a.out, &ps.key, v);
                let mut o = vec![format!("{}={v}", ps.key)];
                o.extend(fixed.iter().cloned());
                plan.push((scv, o, dir));
            }
        }
    }
    if let Some(ps) = &study {
        podsearch::cli::sweep::Variant::check_sweep(&ps.key, &strategies)?;
    }
    let stop = stop_on_signals()?;
    let mut results = Vec::new();
    // one time budget for every value (the file's, or --time-budget), so EDTs compare
    let budget = podsearch::cli::sweep::time_budget(&sc.params, a.time_budget)?;
    for (scv, overrides, out) in plan {
        let budget = podsearch::cli::sweep::time_budget(&scv.params, Some(budget))?;
        let sweep = podsearch::cli::sweep::Sweep {
            scenario_name: sc.name.clone(),
            scenario_sha256: digest.clone(),
            strategies: strategies.clone(),
            base_seed: scv.params.seed,
            seeds: a.seeds,
            targets: a.targets,
            time_budget: budget,
            overrides: overrides.clone(),
        };
        sweep.validate()?;
        let pairs = sweep.strategies.len() as u64 * sweep.seeds as u64;
        podsearch::cli::sweep::check_shard(shard, pairs)
            .map_err(|e| Error::Usage(format!("--{e}")))?;
        let (kind, backends) = output::compare::backends(a.backend, &scv, a.quiet)?;
        let jobs = a
            .jobs
            .unwrap_or_else(|| output::compare::default_jobs(&scv, &kind));
        let manifest = podsearch::cli::sweep::ShardManifest::new(abs.clone(), sweep, kind, shard);
        let opts = output::compare::CompareOptions {
            registry: Arc::new(Registry::builtin()),
            out,
            jobs,
            progress: !a.quiet,
            stop: Arc::clone(&stop),
        };
        let report = output::compare::compare(&scv, &manifest, &*backends, &opts)?;
        say!(
            "{}",
            output::compare::report_text(&manifest, &report, &opts.out)
        );
        if let (Some(sums), Some(o)) = (report.summaries, overrides.first()) {
            results.push((o.split_once('=').map_or("", |x| x.1).to_string(), sums));
        }
    }
    if let (Some(ps), true) = (&study, shard == podsearch::cli::sweep::Shard::ALL) {
        let files = sensitivity::write(&a.out, &sc.name, &ps.key, budget, &results)?;
        say!(
            "sensitivity of the EDT to {}: wrote {}",
            ps.key,
            output::compare::file_names(&files)
        );
    }
    Ok(())
}

/// `--strategies A,B,...` as the strategies' names (default: every built-in one).
fn strategy_names(list: Option<&str>) -> Result<Vec<String>> {
    match list {
        None => Ok(Registry::builtin().names().map(String::from).collect()),
        Some(list) => list
            .split(',')
            .map(|s| {
                if s.trim().is_empty() {
                    return Err(Error::Usage(format!(
                        "--strategies `{list}`: an empty name; give names separated by commas, e.g. voronoi-mc,greedy"
                    )));
                }
                let v = podsearch::cli::sweep::Variant::parse(s.trim())
                    .map_err(|e| Error::Usage(format!("--strategies: {e}")))?;
                parse_strategy("--strategies", v.strategy)?;
                Ok(s.trim().to_string())
            })
            .collect::<Result<Vec<_>>>(),
    }
}

fn cmd_merge(a: MergeArgs) -> Result<()> {
    if let Some((key, values)) = podsearch::cli::sensitivity::merge_values(&a.dirs, &a.out)? {
        say!(
            "merged {} of {} values of {key} into {}: each value's compare directory, sweep.csv, sweep.png",
            output::compare::plural(a.dirs.len(), "shard", "shards"),
            values.len(),
            a.out.display()
        );
        return Ok(());
    }
    let (sweep, res) = output::compare::merge(&a.dirs, &a.out)?;
    let (files, sums) = (res.files, res.summaries);
    let table = output::compare::summary_table(&sweep, &sums, res.bound.as_ref());
    say!("{}", table.trim_end());
    say!(
        "merged {} into {}: {}",
        output::compare::plural(a.dirs.len(), "shard", "shards"),
        a.out.display(),
        output::compare::file_names(&files)
    );
    Ok(())
}

/// A clap parser for a library type read by its `FromStr` from one of `names` (the library's
/// one list: [`BackendChoice::NAMES`], [`SensingMode::NAMES`]), so that `--help` shows them.
fn named<T>(names: &'static [&'static str]) -> impl clap::builder::TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
    T::Err: std::fmt::Debug,
{
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(names)
        .map(|s| s.parse::<T>().expect("one of the names the parser allows"))
}

/// The command line, with the strategies' names and docs from the one registry
/// ([`Registry::builtin`]) in the help of `run --strategy` and `compare --strategies`.
fn command() -> clap::Command {
    let registry = Registry::builtin();
    let names: Vec<&str> = registry.names().collect();
    let list = names.join(", ");
    Cli::command()
        .mut_subcommand("compare", |c| {
            c.mut_arg("strategies", |a| {
                a.help(format!(
                    "Strategies, comma-separated, in the order of the rows and tables (default: all: {}); `podsearch strategies` says what each does",
                    names.join(",")
                ))
            })
        })
        .mut_subcommand("run", |c| {
            c.mut_arg("strategy", |a| {
                a.help(format!(
                    "How the robots choose their goals: one of {list} (default {}, the paper's); `podsearch strategies` says what each does. With --resume: must be the run's",
                    BuiltIn::VoronoiMc.name()
                ))
            })
        })
}

fn main() {
    use clap::FromArgMatches;
    let cli = command()
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m))
        .unwrap_or_else(|e| exit_with_suggestion(e));
    if let Err(e) = real_main(cli) {
        eprintln!("error: {}", message(&e));
        // 130: stopped by a signal (the shell's convention), after writing everything
        let code = if matches!(
            e,
            Error::Interrupted { .. } | Error::CompareInterrupted { .. }
        ) {
            130
        } else {
            1
        };
        std::process::exit(code);
    }
}

/// What the command line says for `e`: the library's message, and for an interrupted run
/// the command that continues it (library messages name no command-line options).
fn message(e: &Error) -> String {
    match e {
        Error::Interrupted { done, total, dir } => format!(
            "interrupted after {done} of {total} iterations; {dir} holds everything up to there; continue with `podsearch run --resume {dir}`"
        ),
        _ => e.to_string(),
    }
}

/// Exits with clap's message, adding a suggestion for a mistyped subcommand where clap has none
/// (it suggests only close matches of longer names: `rn` gets no `run`).
fn exit_with_suggestion(e: clap::Error) -> ! {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if e.kind() == ErrorKind::InvalidSubcommand && e.get(ContextKind::SuggestedSubcommand).is_none()
    {
        if let Some(ContextValue::String(bad)) = e.get(ContextKind::InvalidSubcommand) {
            let names: Vec<String> = command()
                .get_subcommands()
                .map(|c| c.get_name().to_string())
                .collect();
            if let Some(best) = suggest(bad, &names) {
                let msg = e.render().to_string();
                let tip = format!("  tip: a similar subcommand exists: '{best}'\n\n");
                let msg = match msg.find("Usage:") {
                    Some(i) => format!("{}{tip}{}", &msg[..i], &msg[i..]),
                    None => format!("{msg}\n{tip}"),
                };
                eprint!("{msg}");
                if !msg.ends_with('\n') {
                    eprintln!();
                }
                std::process::exit(2);
            }
        }
    }
    // clap's own exit ignores a failed write (`--help > /dev/full` would exit 0)
    let code = e.exit_code();
    if let Err(w) = e.print() {
        // a broken stderr takes no message (eprintln! would panic on it)
        if !e.use_stderr() {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "error: <stdout>: {w}");
        }
        std::process::exit(1);
    }
    std::process::exit(code)
}

/// The name nearest to `bad` by edit distance, if at most two edits and fewer than its length.
fn suggest(bad: &str, names: &[String]) -> Option<String> {
    let lev = podsearch::scenario::input::edit_distance;
    names
        .iter()
        .map(|n| (lev(&bad.to_lowercase(), n), n))
        .filter(|(d, n)| *d <= 2 && *d < n.len())
        .min()
        .map(|(_, n)| n.clone())
}

fn make_backend(choice: BackendChoice, sc: &Scenario) -> Result<Box<dyn backend::Backend>> {
    let work = backend::Workload::of(sc);
    backend::create_for(choice, Some(work), &mut |msg| eprintln!("{msg}"))
}

/// The arguments of `podsearch run`.
#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML); not with --resume.
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Continue the interrupted run in DIR from its checkpoint (same scenario and options; only
    /// --backend, --checkpoint-every and --max-output may be given with it).
    #[arg(
        long,
        value_name = "DIR",
        conflicts_with_all = [
            "out", "iterations", "seed", "navfn_figures", "no_figures", "sensing", "execution", "partition", "fail",
            "fig1_iteration", "animate", "no_animate", "log_scale", "linear_scale",
        ]
    )]
    resume: Option<PathBuf>,
    /// Write a checkpoint every K iterations (a run stopped by SIGINT/SIGTERM writes one
    /// anyway).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..))]
    checkpoint_every: Option<u32>,
    /// Most bytes `trajectories.csv` may take (checked against an estimate before running).
    #[arg(long, value_name = "BYTES", default_value_t = 16u64 << 30)]
    max_output: u64,
    /// Iterations (default: the scenario's `search.iterations`).
    #[arg(long)]
    iterations: Option<usize>,
    /// Seed (default: the scenario's `search.seed`); robots placed at random (`robots.random`)
    /// are drawn again from it.
    #[arg(long)]
    seed: Option<u64>,
    /// Backend.
    #[arg(long, default_value = "auto", value_parser = named::<BackendChoice>(BackendChoice::NAMES))]
    backend: BackendChoice,
    /// At most this many navigation-function figures (one per robot, lowest ids first).
    #[arg(long, default_value_t = 16)]
    navfn_figures: usize,
    /// Skip the PNG figures and the animation.
    #[arg(long)]
    no_figures: bool,
    /// Sensing mode (default: the scenario's `search.sensing`).
    #[arg(long, value_parser = named::<SensingMode>(SensingMode::NAMES))]
    sensing: Option<SensingMode>,
    /// When robots replan (default: the scenario's `search.execution`).
    #[arg(long, value_parser = named::<Execution>(Execution::NAMES))]
    execution: Option<Execution>,
    /// The regions' partition (default: the scenario's `search.partition`).
    #[arg(long, value_parser = named::<Partition>(Partition::NAMES))]
    partition: Option<Partition>,
    /// A robot failure `ROBOT@ITERATION`: robot ROBOT (0-based, scenario order) stops before
    /// iteration ITERATION (0-based). Repeatable; added to the scenario's `[[failures]]`.
    #[arg(long = "fail", value_name = "ROBOT@ITERATION")]
    fail: Vec<String>,
    #[command(flatten)]
    comm: podsearch::cli::run::comm::CommFlags,
    /// The middle panel of Fig. 1: the map after K iterations (default 35, or half the run
    /// when it is shorter).
    #[arg(long, value_name = "K")]
    fig1_iteration: Option<usize>,
    /// Write the animation `search.gif` (default: on maps of at most 256 x 256 cells).
    #[arg(long, conflicts_with = "no_animate")]
    animate: bool,
    /// Do not write `search.gif`.
    #[arg(long)]
    no_animate: bool,
    /// POD maps on a logarithmic colour scale (default: logarithmic when the final map's
    /// median cell is below a tenth of the initial maximum).
    #[arg(long, conflicts_with = "linear_scale")]
    log_scale: bool,
    /// POD maps on a linear colour scale.
    #[arg(long)]
    linear_scale: bool,
    /// How the robots choose their goals (the registry's names, filled in by `main`). With
    /// --resume: must be the run's.
    #[arg(long, value_name = "NAME")]
    strategy: Option<String>,
    /// Hide K targets drawn from the initial POD map (seeded) and record when each is
    /// detected. With --resume: must be the run's.
    #[arg(long, value_name = "K")]
    targets: Option<usize>,
}

/// `podsearch run`: the run's manifest (read back with `--resume`, else from the options),
/// the run ([`output::run::run`]), then its summary lines.
fn cmd_run(a: RunArgs) -> Result<()> {
    let strategy = a
        .strategy
        .as_deref()
        .map(|s| parse_strategy("--strategy", s))
        .transpose()?;
    let (manifest, out) = match (&a.resume, &a.scenario) {
        (Some(dir), _) => (resumed_manifest(dir, strategy, a.targets)?, dir.clone()),
        (None, Some(path)) => (fresh_manifest(&a, path, strategy)?, a.out.clone()),
        (None, None) => unreachable!("clap requires a scenario or --resume"),
    };
    let sc = manifest.scenario()?;
    let stop = stop_on_signals()?;
    let opts = output::run::RunOptions {
        figures: !manifest.no_figures,
        navfn_figures: manifest.navfn_figures,
        progress: true,
        checkpoint_every: a.checkpoint_every,
        resume: a.resume.is_some(),
        stop,
        max_output_bytes: a.max_output,
        fig1_iteration: manifest.fig1_iteration,
        animate: manifest.animate,
        pod_scale: manifest.pod_scale,
        strategy: manifest.strategy,
        targets: manifest.targets,
        ..output::run::RunOptions::new(out)
    };
    let sum = output::run::run(&sc, make_backend(a.backend, &sc)?, &opts, &manifest)?;
    report_run(&sc, &sum, &opts.out)
}

/// The manifest of the run in `dir` (`--resume DIR`); `--strategy` and `--targets`, when
/// given, must be the run's.
fn resumed_manifest(
    dir: &std::path::Path,
    strategy: Option<BuiltIn>,
    targets: Option<usize>,
) -> Result<output::run::RunManifest> {
    let m = output::run::RunManifest::read(dir)?;
    if let Some(s) = strategy.filter(|&s| s != m.strategy) {
        return Err(Error::Usage(format!(
            "--strategy {s}: the run in {} uses strategy {}; a resumed run keeps its strategy (leave --strategy out, or start a new run)",
            dir.display(),
            m.strategy
        )));
    }
    if let Some(k) = targets.filter(|&k| k != m.targets) {
        return Err(Error::Usage(format!(
            "--targets {k}: the run in {} hides {} targets; a resumed run keeps its targets (leave --targets out, or start a new run)",
            dir.display(),
            m.targets
        )));
    }
    Ok(m)
}

/// The manifest of a new run of the scenario file `path` with the options of `a`.
fn fresh_manifest(
    a: &RunArgs,
    path: &std::path::Path,
    strategy: Option<BuiltIn>,
) -> Result<output::run::RunManifest> {
    let mut failures = Vec::new();
    for f in &a.fail {
        failures.push(output::run::parse_failure(f)?);
    }
    let abs = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
    Ok(output::run::RunManifest {
        scenario: abs,
        seed: a.seed,
        iterations: a.iterations,
        sensing: a.sensing,
        execution: a.execution,
        partition: a.partition,
        failures,
        no_figures: a.no_figures,
        navfn_figures: a.navfn_figures,
        fig1_iteration: a.fig1_iteration,
        animate: match (a.animate, a.no_animate) {
            (true, _) => Some(true),
            (_, true) => Some(false),
            _ => None,
        },
        pod_scale: match (a.log_scale, a.linear_scale) {
            (true, _) => output::figures::ScaleMode::Log,
            (_, true) => output::figures::ScaleMode::Linear,
            _ => output::figures::ScaleMode::Auto,
        },
        scenario_sha256: String::new(),
        strategy: strategy.unwrap_or_default(),
        targets: a.targets.unwrap_or(0),
        comm: a.comm.clone(),
    })
}

/// The lines a finished run prints ([`output::run::summary_lines`]).
fn report_run(sc: &Scenario, sum: &output::run::RunSummary, out: &std::path::Path) -> Result<()> {
    say!("{}", output::run::summary_lines(sc, sum, out));
    Ok(())
}

/// The arguments of `podsearch navfn`.
#[derive(clap::Args)]
struct NavfnArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Robot index (0-based, scenario order).
    #[arg(long)]
    robot: usize,
    /// Goal corner vertex `COL,ROW`.
    #[arg(long)]
    goal: String,
    /// Output `.npy`.
    #[arg(long)]
    out: PathBuf,
    /// Backend.
    #[arg(long, default_value = "auto", value_parser = named::<BackendChoice>(BackendChoice::NAMES))]
    backend: BackendChoice,
}

fn cmd_navfn(a: NavfnArgs) -> Result<()> {
    let NavfnArgs {
        scenario,
        robot,
        goal,
        out,
        backend,
    } = a;
    let sc = Scenario::load(&scenario)?;
    output::check_target(&out)?;
    let n = sc.robots.len();
    if robot >= n {
        return Err(Error::Usage(format!(
            "--robot {robot}: the scenario has {n} robot{}, numbered 0 to {}",
            if n == 1 { "" } else { "s" },
            n.saturating_sub(1)
        )));
    }
    let parse = || -> Option<(usize, usize)> {
        let (a, b) = goal.split_once(',')?;
        Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
    };
    let (gc, gr) = parse().ok_or_else(|| {
        Error::Usage(format!(
            "--goal `{goal}`: expected COL,ROW (two non-negative integers)"
        ))
    })?;
    let (w, h) = (sc.grid.width, sc.grid.height);
    if gc > w || gr > h {
        return Err(Error::Usage(format!(
            "--goal {gc},{gr}: vertices run 0..={w}, 0..={h}"
        )));
    }
    let (labels, _) = initial_labels(&sc, backend)?;
    if !podsearch::navfn::is_region_corner(&labels, robot, (gc, gr)) {
        return Err(Error::Usage(output::figures::goal_hint(
            &labels,
            robot,
            (gc, gr),
        )));
    }
    let mut field = NavField::default();
    field.prepare(&labels, robot, labels.boxes[robot]);
    field.search((gc, gr), Stop::Never);
    create_parent(&out)?;
    output::write_npy(&out, &[h + 1, w + 1], &field.to_grid(w, h))?;
    eprintln!("wrote {}", podsearch::scenario::input::shown(out.display()));
    Ok(())
}

fn real_main(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Generate {
            size,
            robots,
            seed,
            iterations,
            out,
        } => cmd_generate(size, robots, seed, iterations, &out),
        Cmd::GpuInfo => {
            let b = backend::create(BackendChoice::Gpu, &mut |msg| eprintln!("{msg}"))?;
            say!("{}", b.info().device);
            Ok(())
        }
        Cmd::Strategies => {
            let registry = Registry::builtin();
            let width = registry.names().map(str::len).max().unwrap_or(0);
            for (name, summary) in registry.summaries() {
                say!("{name:width$}  {summary}");
            }
            Ok(())
        }
        Cmd::Run(a) => cmd_run(a),
        Cmd::Voronoi {
            scenario,
            out,
            backend,
        } => {
            let sc = Scenario::load(&scenario)?;
            output::check_target(&out)?;
            let (labels, _) = initial_labels(&sc, backend)?;
            create_parent(&out)?;
            output::write_npy(&out, &[sc.grid.height, sc.grid.width], &labels.label)?;
            eprintln!("wrote {}", podsearch::scenario::input::shown(out.display()));
            Ok(())
        }
        Cmd::Navfn(a) => cmd_navfn(a),
        Cmd::Compare(a) => cmd_compare(a),
        Cmd::Merge(a) => cmd_merge(a),
        #[cfg(feature = "zenoh")]
        Cmd::Agent(a) => {
            eprintln!("{}", output::swarm::cmd_agent(a)?);
            Ok(())
        }
        #[cfg(feature = "zenoh")]
        Cmd::Swarm(a) => {
            let out = a.out.clone();
            let (sc, sum, lost) = output::swarm::cmd_swarm(a, stop_on_signals()?)?;
            report_run(&sc, &sum, &out)?;
            for l in lost {
                let how = if l.killed { "killed" } else { "silent" };
                say!(
                    "lost robot {} at iteration {} ({how}): the others took over its region",
                    l.robot,
                    l.iteration
                );
            }
            Ok(())
        }
    }
}

/// The smallest grid side `generate` writes (smaller grids round the obstacles and Gaussians
/// of [`podsearch::scenario::synthetic_toml`] to nothing).
const MIN_GENERATE_SIZE: usize = 8;

/// `podsearch generate`: checks every option up front (naming it), writes the scenario
/// atomically, and validates it by loading it when this machine could (a grid too large to
/// hold here is written with a note of what a run of it needs, since the TOML itself is small).
fn cmd_generate(
    size: usize,
    robots: usize,
    seed: u64,
    iterations: usize,
    out: &std::path::Path,
) -> Result<()> {
    use podsearch::scenario::{MAX_ITERATIONS, MAX_ROBOTS};
    let max = podsearch::grid::MAX_SIDE;
    if !(MIN_GENERATE_SIZE..=max).contains(&size) {
        return Err(Error::Usage(format!(
            "--size {size}: must be in {MIN_GENERATE_SIZE}..={max}"
        )));
    }
    let free_guess = size * size / 2;
    if robots == 0 || robots as u64 > MAX_ROBOTS || robots > free_guess {
        return Err(Error::Usage(format!(
            "--robots {robots}: must be in 1..={} for --size {size} (at most half the cells, at most {MAX_ROBOTS})",
            free_guess.min(MAX_ROBOTS as usize)
        )));
    }
    if seed > i64::MAX as u64 {
        return Err(Error::Usage(format!(
            "--seed {seed}: must be in 0..={} (a TOML integer is a signed 64-bit number)",
            i64::MAX
        )));
    }
    if iterations == 0 || iterations as u64 > MAX_ITERATIONS {
        return Err(Error::Usage(format!(
            "--iterations {iterations}: must be in 1..={MAX_ITERATIONS}"
        )));
    }
    output::check_target(out)?;
    let text = podsearch::scenario::synthetic_toml(size, robots, seed, iterations);
    let cells = (size * size) as u64;
    let run_needs = podsearch::admission::estimate(cells, robots as u64, 0);
    let loadable = podsearch::admission::limit().is_none_or(|have| run_needs <= have);
    if loadable {
        // validate before writing anything (the TOML names `out` in its errors)
        Scenario::parse(&text, out)?;
    }
    create_parent(out)?;
    output::write_atomic(out, text.as_bytes())?;
    eprintln!("wrote {}", podsearch::scenario::input::shown(out.display()));
    if !loadable {
        eprintln!(
            "note: not loaded to check it: a run of this {size} x {size} scenario needs about {}, more than this machine has",
            podsearch::admission::human(run_needs)
        );
    }
    Ok(())
}

/// Creates the folder `out` is to be written in, when missing.
fn create_parent(out: &std::path::Path) -> Result<()> {
    match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => {
            std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))
        }
        _ => Ok(()),
    }
}

/// Parses a strategy name given to `option`; an unknown one lists the valid names.
fn parse_strategy(option: &str, text: &str) -> Result<BuiltIn> {
    text.parse()
        .map_err(|e: podsearch::strategy::UnknownStrategy| Error::Usage(format!("{option}: {e}")))
}

fn initial_labels(
    sc: &Scenario,
    choice: BackendChoice,
) -> Result<(podsearch::voronoi::LabelField, String)> {
    sc.validate()?;
    let mut b = make_backend(choice, sc)?;
    b.prepare(
        &sc.grid,
        &sc.pod,
        sc.robots.len(),
        sc.robots.len(),
        sc.params.samples,
    )?;
    let sites: Vec<[i32; 2]> = sc
        .robots
        .iter()
        .map(|&p| podsearch::grid::to_fixed(p))
        .collect();
    let homes = sc.home_cells();
    let mut labels = podsearch::voronoi::LabelField::default();
    match sc.params.partition {
        Partition::Euclidean => b.labels(&sites, &homes, &mut labels)?,
        Partition::Geodesic => b.geodesic_labels(&homes, &mut labels, &mut Vec::new())?,
    }
    Ok((labels, b.info().kind))
}
