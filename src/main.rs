//! The `podsearch` command-line tool: `run`, `voronoi`, `navfn`.

use clap::{Parser, Subcommand};
use podsearch::backend::{self, BackendChoice};
use podsearch::navfn::{NavField, Stop};
use podsearch::output;
use podsearch::scenario::{npy, SensingMode};
use podsearch::{Error, Result, Scenario};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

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
    Run {
        /// Scenario file (TOML); not with --resume.
        #[arg(required_unless_present = "resume", conflicts_with = "resume")]
        scenario: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Continue the interrupted run in DIR from its checkpoint (same scenario and options).
        #[arg(long, value_name = "DIR")]
        resume: Option<PathBuf>,
        /// Write a checkpoint every K iterations (a run stopped by SIGINT/SIGTERM writes one
        /// anyway).
        #[arg(long, value_name = "K")]
        checkpoint_every: Option<u32>,
        /// Most bytes `trajectories.csv` may take (checked against an estimate before running).
        #[arg(long, value_name = "BYTES", default_value_t = 16u64 << 30)]
        max_output: u64,
        /// Iterations (default: the scenario's `search.iterations`).
        #[arg(long)]
        iterations: Option<usize>,
        /// Seed (default: the scenario's `search.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Backend.
        #[arg(long, value_enum, default_value = "auto")]
        backend: BackendArg,
        /// At most this many navigation-function figures (one per robot, lowest ids first).
        #[arg(long, default_value_t = 16)]
        navfn_figures: usize,
        /// Skip the PNG figures.
        #[arg(long)]
        no_figures: bool,
        /// Sensing mode (default: the scenario's `search.sensing`).
        #[arg(long, value_enum)]
        sensing: Option<SensingArg>,
        /// A robot failure `ROBOT@ITERATION`: robot ROBOT (0-based, scenario order) stops before
        /// iteration ITERATION (0-based). Repeatable; added to the scenario's `[[failures]]`.
        #[arg(long = "fail", value_name = "ROBOT@ITERATION")]
        fail: Vec<String>,
    },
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
    /// Write the Voronoi labels of the initial positions as int32 [row, col], -1 on obstacles.
    Voronoi {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output `.npy`.
        #[arg(long)]
        out: PathBuf,
        /// Backend.
        #[arg(long, value_enum, default_value = "auto")]
        backend: BackendArg,
    },
    /// Write robot I's navigation function for a goal vertex, float32 (H+1, W+1), +inf where
    /// a vertex is not in its graph or not reachable.
    Navfn {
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
        #[arg(long, value_enum, default_value = "auto")]
        backend: BackendArg,
    },
}

/// `--sensing` values (the scenario spelling).
#[derive(Clone, Copy, clap::ValueEnum)]
enum SensingArg {
    /// Along the whole trajectory, once per robot and iteration.
    Swept,
    /// Where the robot's actuation ended.
    #[value(name = "at_goal")]
    AtGoal,
}

/// `println!` that returns an error naming stdout instead of panicking (a full device, a
/// closed pipe).
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($t)*).map_err(|e| Error::io("<stdout>", e))?;
    }};
}

/// `--backend` values.
#[derive(Clone, Copy, clap::ValueEnum)]
enum BackendArg {
    /// A GPU when an adapter exists, else the CPU (says which on stderr).
    Auto,
    /// The CPU.
    Cpu,
    /// The GPU; an error when there is no adapter.
    Gpu,
}

impl From<BackendArg> for BackendChoice {
    fn from(a: BackendArg) -> Self {
        match a {
            BackendArg::Auto => BackendChoice::Auto,
            BackendArg::Cpu => BackendChoice::Cpu,
            BackendArg::Gpu => BackendChoice::Gpu,
        }
    }
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = real_main(cli) {
        eprintln!("error: {e}");
        // 130: stopped by a signal (the shell's convention), after writing everything
        let code = if matches!(e, Error::Interrupted { .. }) {
            130
        } else {
            1
        };
        std::process::exit(code);
    }
}

fn make_backend(choice: BackendChoice, sc: &Scenario) -> Result<Box<dyn backend::Backend>> {
    let work = backend::Workload::of(sc);
    backend::create_for(choice, Some(work), &mut |msg| eprintln!("{msg}"))
}

fn real_main(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Generate {
            size,
            robots,
            seed,
            iterations,
            out,
        } => {
            if size == 0 || size > podsearch::grid::MAX_SIDE {
                return Err(Error::Usage(format!(
                    "--size {size}: must be in 1..={}",
                    podsearch::grid::MAX_SIDE
                )));
            }
            let text = podsearch::scenario::synthetic_toml(size, robots, seed, iterations);
            // validate (and admit) before writing anything
            Scenario::parse(&text, &out)?;
            std::fs::write(&out, text).map_err(|e| Error::io(&out, e))?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        Cmd::GpuInfo => {
            let b = backend::create(BackendChoice::Gpu, &mut |msg| eprintln!("{msg}"))?;
            say!("{}", b.info().device);
            Ok(())
        }
        Cmd::Run {
            scenario,
            out,
            resume,
            checkpoint_every,
            max_output,
            iterations,
            seed,
            backend,
            navfn_figures,
            no_figures,
            sensing,
            fail,
        } => {
            let (manifest, out) = match (&resume, scenario) {
                (Some(dir), _) => (output::run::RunManifest::read(dir)?, dir.clone()),
                (None, Some(path)) => {
                    let mut failures = Vec::new();
                    for f in &fail {
                        failures.push(parse_failure(f)?);
                    }
                    let abs = std::fs::canonicalize(&path).map_err(|e| Error::io(&path, e))?;
                    let m = output::run::RunManifest {
                        scenario: abs,
                        seed,
                        iterations,
                        sensing: sensing.map(|m| match m {
                            SensingArg::Swept => SensingMode::Swept,
                            SensingArg::AtGoal => SensingMode::AtGoal,
                        }),
                        failures,
                        no_figures,
                        navfn_figures,
                    };
                    (m, out)
                }
                (None, None) => unreachable!("clap requires a scenario or --resume"),
            };
            let sc = manifest.scenario()?;
            let stop = Arc::new(AtomicBool::new(false));
            for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(sig, Arc::clone(&stop))
                    .map_err(|e| Error::Usage(format!("installing the signal handler: {e}")))?;
            }
            let opts = output::run::RunOptions {
                out,
                figures: !manifest.no_figures,
                navfn_figures: manifest.navfn_figures,
                progress: true,
                checkpoint_every,
                resume: resume.is_some(),
                stop,
                max_output_bytes: max_output,
            };
            let sum = output::run::run(&sc, make_backend(backend.into(), &sc)?, &opts, &manifest)?;
            let m = &sum.medians;
            say!(
                "{}: {} iterations ({:.1} time units), {} robots, {}x{} grid on {} ({}): detected {:.2}% of the POD mass",
                sc.name,
                sum.iterations,
                sum.search_time,
                sc.robots.len(),
                sc.grid.width,
                sc.grid.height,
                sum.backend.kind,
                sum.backend.device,
                sum.detected_fraction * 100.0
            );
            say!(
                "median ms per iteration: labels {:.3}  sampling {:.3}  navfn {:.3}  control {:.3}  sensing {:.3}  total {:.3}",
                m.labels * 1e3,
                m.sampling * 1e3,
                m.navfn * 1e3,
                m.control * 1e3,
                m.sensing * 1e3,
                m.total * 1e3
            );
            say!("wrote {}", opts.out.display());
            Ok(())
        }
        Cmd::Voronoi {
            scenario,
            out,
            backend,
        } => {
            let sc = Scenario::load(&scenario)?;
            let (labels, _) = initial_labels(&sc, backend.into())?;
            npy::write_i32(&out, &[sc.grid.height, sc.grid.width], &labels.label)?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        Cmd::Navfn {
            scenario,
            robot,
            goal,
            out,
            backend,
        } => {
            let sc = Scenario::load(&scenario)?;
            let n = sc.robots.len();
            if robot >= n {
                return Err(Error::Usage(format!(
                    "--robot {robot}: the scenario has {n} robots (0..{n})"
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
            let (labels, _) = initial_labels(&sc, backend.into())?;
            if !podsearch::navfn::is_region_corner(&labels, robot, (gc, gr)) {
                return Err(Error::Usage(format!(
                    "--goal {gc},{gr}: not a corner of any cell of robot {robot}'s region D_{robot}"
                )));
            }
            let mut field = NavField::default();
            field.prepare(&labels, robot, labels.boxes[robot]);
            field.search((gc, gr), Stop::Never);
            npy::write_f32(&out, &[h + 1, w + 1], &field.to_grid(w, h))?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
    }
}

/// Parses `--fail ROBOT@ITERATION`.
fn parse_failure(text: &str) -> Result<podsearch::scenario::Failure> {
    let parsed = text
        .split_once('@')
        .and_then(|(r, i)| Some((r.trim().parse().ok()?, i.trim().parse().ok()?)));
    match parsed {
        Some((robot, iteration)) => Ok(podsearch::scenario::Failure { robot, iteration }),
        None => Err(Error::Usage(format!(
            "--fail `{text}`: expected ROBOT@ITERATION (two non-negative integers, e.g. 2@30)"
        ))),
    }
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
    b.labels(&sites, &homes, &mut labels)?;
    Ok((labels, b.info().kind))
}
