//! The `podsearch` command-line tool: `run`, `voronoi`, `navfn`.

use clap::{Parser, Subcommand};
use podsearch::backend::{self, BackendChoice};
use podsearch::navfn::{NavField, Stop};
use podsearch::output::{self, figures};
use podsearch::scenario::{npy, SensingMode};
use podsearch::{Error, Result, Scenario, Simulation};
use std::path::{Path, PathBuf};
use std::time::Instant;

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
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Iterations (default: the scenario's `search.iterations`).
        #[arg(long)]
        iterations: Option<usize>,
        /// Seed (default: the scenario's `search.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Backend.
        #[arg(long, value_enum, default_value = "auto")]
        backend: BackendChoice,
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
        backend: BackendChoice,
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
        backend: BackendChoice,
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

fn main() {
    let cli = Cli::parse();
    if let Err(e) = real_main(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn make_backend(choice: BackendChoice) -> Result<Box<dyn backend::Backend>> {
    backend::create(choice, &mut |msg| eprintln!("{msg}"))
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
            let text = podsearch::scenario::synthetic_toml(size, robots, seed, iterations);
            std::fs::write(&out, text).map_err(|e| Error::io(&out, e))?;
            Scenario::load(&out)?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        Cmd::GpuInfo => {
            let b = make_backend(BackendChoice::Gpu)?;
            println!("{}", b.info().device);
            Ok(())
        }
        Cmd::Run {
            scenario,
            out,
            iterations,
            seed,
            backend,
            navfn_figures,
            no_figures,
            sensing,
            fail,
        } => {
            let mut sc = Scenario::load(&scenario)?;
            if let Some(m) = sensing {
                sc.params.sensing = match m {
                    SensingArg::Swept => SensingMode::Swept,
                    SensingArg::AtGoal => SensingMode::AtGoal,
                };
            }
            if let Some(s) = seed {
                sc.params.seed = s;
            }
            if let Some(n) = iterations {
                sc.params.iterations = n;
            }
            for f in &fail {
                sc.failures.push(parse_failure(f)?);
            }
            sc.validate()?;
            run(&sc, &out, backend, navfn_figures, !no_figures)
        }
        Cmd::Voronoi {
            scenario,
            out,
            backend,
        } => {
            let sc = Scenario::load(&scenario)?;
            let (labels, _) = initial_labels(&sc, backend)?;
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
            let (labels, _) = initial_labels(&sc, backend)?;
            let own = |r: isize, c: isize| {
                r >= 0
                    && c >= 0
                    && (r as usize) < h
                    && (c as usize) < w
                    && labels.label[r as usize * w + c as usize] == robot as i32
            };
            let (gr_i, gc_i) = (gr as isize, gc as isize);
            if !(own(gr_i - 1, gc_i - 1)
                || own(gr_i - 1, gc_i)
                || own(gr_i, gc_i - 1)
                || own(gr_i, gc_i))
            {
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
    let mut b = make_backend(choice)?;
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

fn run(
    sc: &Scenario,
    out: &Path,
    choice: BackendChoice,
    navfn_figures: usize,
    draw: bool,
) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let start = Instant::now();
    let backend = make_backend(choice)?;
    let mut sim = Simulation::with_backend(sc, backend)?;
    let initial = sim.pod()?;
    let iterations = sc.params.iterations;
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(iterations as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} iterations  {msg}  [{elapsed} < {eta}]",
        )
        .expect("valid template"),
    );
    let mut rows = Vec::new();
    // the paper's Fig. 1 shows the map part-way through the search as well
    let mid_at = iterations.div_ceil(2);
    let mut mid: Option<Vec<f32>> = None;
    let mut first: Option<(
        Vec<i32>,
        Vec<Vec<[f64; 2]>>,
        Vec<Option<[f64; 2]>>,
        Vec<(u32, NavField)>,
    )> = None;
    for _ in 0..iterations {
        let rec = sim.step()?.clone();
        bar.set_message(format!("detected {:.1}%", rec.detected_fraction * 100.0));
        bar.inc(1);
        let it = sim.iteration() - 1;
        let t0 = rec.cumulative_time - rec.time;
        for (robot, path) in sim.robots().iter().zip(sim.paths()) {
            for (s, p) in path.iter().enumerate() {
                rows.push((it, s, robot.id, *p, t0 + s as f64 * sc.params.dt));
            }
        }
        if draw && iterations >= 4 && sim.iteration() as usize == mid_at {
            mid = Some(sim.pod()?);
        }
        if first.is_none() && draw {
            let fields = (0..sim.robots().len().min(navfn_figures))
                .filter_map(|i| {
                    sim.full_navigation_field(i)
                        .map(|f| (sim.robots()[i].id, f))
                })
                .collect();
            first = Some((
                sim.labels().label.clone(),
                sim.paths().to_vec(),
                sim.goals()
                    .iter()
                    .map(|g| g.map(|g| [g.0 as f64, g.1 as f64]))
                    .collect(),
                fields,
            ));
        }
    }
    bar.finish_and_clear();
    let final_pod = sim.pod()?;
    let (w, h) = (sc.grid.width, sc.grid.height);
    npy::write_f32(&out.join("final_pod.npy"), &[h, w], &final_pod)?;
    output::write_trajectories(&out.join("trajectories.csv"), &rows)?;
    let medians = output::stage_medians(sim.history());
    let metrics = output::Metrics {
        scenario: &sc.name,
        width: w,
        height: h,
        free_cells: sc.grid.free_cells(),
        robots: sc.robots.len(),
        backend: sim.backend_info(),
        params: &sc.params,
        team: &sc.team,
        failures: &sc.failures,
        initial_mass: sim.initial_mass(),
        search_time: sim.time(),
        stage_median_seconds: medians,
        total_seconds: start.elapsed().as_secs_f64(),
        iterations: sim.history(),
    };
    output::write_json(&out.join("metrics.json"), &metrics)?;
    if draw {
        let grid = &sc.grid;
        let mut panels: Vec<(&[f32], String)> = vec![(&initial, "POD map M(q), initial".into())];
        if let Some(m) = &mid {
            panels.push((m, format!("after {mid_at} iterations")));
        }
        panels.push((&final_pod, format!("after {iterations} iterations")));
        figures::pod_panels(&out.join("fig1_pod.png"), grid, &panels)?;
        if let Some((labels, paths, goals, fields)) = &first {
            let ids: Vec<u32> = sc
                .robots
                .iter()
                .enumerate()
                .map(|(i, _)| i as u32)
                .collect();
            let marks: Vec<figures::PathMark> = paths
                .iter()
                .zip(goals)
                .zip(&ids)
                .map(|((p, g), &id)| figures::PathMark {
                    id,
                    points: p,
                    goal: *g,
                })
                .collect();
            figures::partition(
                &out.join("fig2_partition.png"),
                grid,
                labels,
                &marks,
                "Voronoi partition and iteration-0 trajectories",
            )?;
            for (id, f) in fields {
                let mark = &marks[*id as usize];
                figures::navigation_function(
                    &out.join(format!("fig3_navfn_robot{id}.png")),
                    grid,
                    f,
                    mark,
                    &format!("navigation function of robot {id}, iteration 0"),
                )?;
            }
        }
        let fr: Vec<figures::FractionPoint> = sim
            .history()
            .iter()
            .map(|r| figures::FractionPoint {
                time: r.cumulative_time,
                fraction: r.detected_fraction,
            })
            .collect();
        let failed: Vec<(f64, u32)> = sim
            .history()
            .iter()
            .flat_map(|r| {
                r.failed
                    .iter()
                    .map(move |&id| (r.cumulative_time - r.time, id))
            })
            .collect();
        figures::detected_fraction(
            &out.join("detected_fraction.png"),
            &fr,
            &failed,
            &format!(
                "{}: detected fraction ({} sensing, {} iterations)",
                sc.name,
                sc.params.sensing.name(),
                iterations
            ),
        )?;
    }
    let last = sim
        .history()
        .last()
        .map(|r| r.detected_fraction)
        .unwrap_or(0.0);
    println!(
        "{}: {} iterations ({:.1} time units), {} robots, {}x{} grid on {} ({}): detected {:.2}% of the POD mass",
        sc.name,
        iterations,
        sim.time(),
        sc.robots.len(),
        w,
        h,
        metrics.backend.kind,
        metrics.backend.device,
        last * 100.0
    );
    println!(
        "median ms per iteration: labels {:.3}  sampling {:.3}  navfn {:.3}  control {:.3}  sensing {:.3}  total {:.3}",
        medians.labels * 1e3,
        medians.sampling * 1e3,
        medians.navfn * 1e3,
        medians.control * 1e3,
        medians.sensing * 1e3,
        medians.total * 1e3
    );
    println!("wrote {}", out.display());
    Ok(())
}
