//! `podsearch run`: drives a [`Simulation`] through its iterations and writes every output
//! (`metrics.json`, `trajectories.csv`, `final_pod.npy`, the figures), with a progress bar on a
//! terminal.

use super::figures;
use crate::backend::Backend;
use crate::error::{Error, Result};
use crate::navfn::NavField;
use crate::scenario::{npy, Scenario};
use crate::sim::Simulation;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to write and where.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output directory (created when missing).
    pub out: PathBuf,
    /// Draw the PNG figures.
    pub figures: bool,
    /// At most this many navigation-function figures (one per robot, lowest ids first).
    pub navfn_figures: usize,
    /// Show a progress bar on stderr when it is a terminal.
    pub progress: bool,
    /// The middle panel of Fig. 1: the map after this many iterations (default 35, or half
    /// the run when it is shorter).
    pub fig1_iteration: Option<usize>,
    /// Write `search.gif`: `Some(true)` always, `Some(false)` never, `None` on maps of at
    /// most 256 x 256 cells.
    pub animate: Option<bool>,
    /// The POD maps' colour scale (Fig. 1 and the animation).
    pub pod_scale: figures::ScaleMode,
}

impl RunOptions {
    /// Figures into `out`, at most 16 navigation figures, no progress bar, the defaults above.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions {
            out: out.into(),
            figures: true,
            navfn_figures: 16,
            progress: false,
            fig1_iteration: None,
            animate: None,
            pod_scale: figures::ScaleMode::Auto,
        }
    }
}

/// What a finished run reports.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Iterations run.
    pub iterations: usize,
    /// Search time (the sum of the iterations' durations).
    pub search_time: f64,
    /// Detected fraction at the end.
    pub detected_fraction: f64,
    /// Per-stage medians (seconds).
    pub medians: crate::sim::StageSeconds,
    /// The backend that ran it.
    pub backend: crate::backend::BackendInfo,
    /// The files written, in the order written.
    pub files: Vec<PathBuf>,
}

/// The state of iteration 0 that Fig. 2 and the navigation-function figures show.
struct FirstIteration {
    labels: Vec<i32>,
    ids: Vec<u32>,
    paths: Vec<Vec<[f64; 2]>>,
    goals: Vec<Option<[f64; 2]>>,
    fields: Vec<(usize, NavField)>,
}

impl FirstIteration {
    fn capture(sim: &Simulation, navfn_figures: usize) -> Self {
        let n = sim.robots().len();
        FirstIteration {
            labels: sim.labels().label.clone(),
            ids: sim.robots().iter().map(|r| r.id).collect(),
            paths: sim.paths().to_vec(),
            goals: sim
                .goals()
                .iter()
                .map(|g| g.map(|g| [g.0 as f64, g.1 as f64]))
                .collect(),
            fields: (0..n.min(navfn_figures))
                .filter_map(|i| sim.full_navigation_field(i).map(|f| (i, f)))
                .collect(),
        }
    }
}

/// Runs `sc` on `backend` for `sc.params.iterations` iterations and writes every output into
/// `opts.out`.
pub fn run(sc: &Scenario, backend: Box<dyn Backend>, opts: &RunOptions) -> Result<RunSummary> {
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let start = Instant::now();
    let mut sim = Simulation::with_backend(sc, backend)?;
    let initial = sim.pod()?;
    let iterations = sc.params.iterations;
    let bar = progress_bar(iterations, opts.progress);
    let mut rows = Vec::new();
    // Fig. 1 shows the map part-way through the search as well (the paper: after 35)
    let mid_at = opts.fig1_iteration.unwrap_or(if iterations > 35 {
        35
    } else {
        iterations.div_ceil(2)
    });
    let mut mid: Option<(Vec<f32>, Vec<[f64; 2]>)> = None;
    let mut first: Option<FirstIteration> = None;
    let animate = opts.figures
        && opts
            .animate
            .unwrap_or(sc.grid.width <= 256 && sc.grid.height <= 256);
    let initial_max = initial
        .iter()
        .zip(&sc.grid.blocked)
        .filter(|(_, &b)| !b)
        .map(|(&v, _)| v as f64)
        .fold(0.0, f64::max);
    // about 360 pixels on the long side, 480 on large maps
    let long_side = if sc.grid.width.max(sc.grid.height) > 500 {
        480
    } else {
        360
    };
    let mut anim = animate.then(|| super::anim::Animation::new(&sc.grid, initial_max, long_side));
    let frame_at = super::anim::frame_iterations(iterations, 200);
    let frame_text = |k: usize, f: f64| {
        format!(
            "{}  iteration {k}/{iterations}  detected {:.1}%",
            sc.name,
            f * 100.0
        )
    };
    for _ in 0..iterations {
        let rec = sim.step()?.clone();
        bar.set_message(format!("detected {:.1}%", rec.detected_fraction * 100.0));
        bar.set_position(sim.iteration() as u64);
        let t0 = rec.cumulative_time - rec.time;
        for (robot, path) in sim.robots().iter().zip(sim.paths()) {
            for (s, p) in path.iter().enumerate() {
                rows.push((rec.iteration, s, robot.id, *p, t0 + s as f64 * sc.params.dt));
            }
        }
        let done = sim.iteration() as usize;
        if opts.figures && done == mid_at && mid_at < iterations {
            let pos = sim.robots().iter().map(|r| r.position).collect();
            mid = Some((sim.pod()?, pos));
        }
        if first.is_none() && opts.figures {
            first = Some(FirstIteration::capture(&sim, opts.navfn_figures));
        }
        if let Some(a) = anim.as_mut() {
            if done == 1 {
                // frame 0: the initial map and positions, with the partition they make
                let text = frame_text(0, 0.0);
                a.capture(&sc.grid, &initial, &sim.labels().label, &sc.robots, text);
            }
            let tracks: Vec<(u32, &[[f64; 2]])> = sim
                .robots()
                .iter()
                .zip(sim.tracks())
                .map(|(r, t)| (r.id, t.as_slice()))
                .collect();
            a.push_tracks(&tracks);
            if frame_at.binary_search(&done).is_ok() {
                let pod = sim.pod()?;
                let pos: Vec<[f64; 2]> = sim.robots().iter().map(|r| r.position).collect();
                let text = frame_text(done, rec.detected_fraction);
                a.capture(&sc.grid, &pod, &sim.labels().label, &pos, text);
            }
        }
    }
    bar.finish_and_clear();
    let final_pod = sim.pod()?;
    let (w, h) = (sc.grid.width, sc.grid.height);
    let mut files = Vec::new();
    npy::write_f32(&out.join("final_pod.npy"), &[h, w], &final_pod)?;
    files.push(out.join("final_pod.npy"));
    let ros = sc.ros.as_ref().map(|r| (r, h));
    super::write_trajectories(&out.join("trajectories.csv"), &rows, ros)?;
    files.push(out.join("trajectories.csv"));
    let medians = super::stage_medians(sim.history());
    let metrics = super::Metrics {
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
    super::write_json(&out.join("metrics.json"), &metrics)?;
    files.push(out.join("metrics.json"));
    if opts.figures {
        let scale = {
            let mut maps: Vec<&[f32]> = vec![&initial];
            if let Some((m, _)) = &mid {
                maps.push(m);
            }
            maps.push(&final_pod);
            figures::pod_scale(&maps, &sc.grid.blocked, opts.pod_scale)
        };
        let moments = Moments {
            initial: &initial,
            mid: mid
                .as_ref()
                .map(|(m, p)| (mid_at, m.as_slice(), p.as_slice())),
            final_pod: &final_pod,
            scale,
        };
        draw_figures(sc, &sim, out, &moments, first.as_ref(), &mut files)?;
        if let Some(a) = anim.as_ref().filter(|a| a.frames() > 0) {
            let p = out.join("search.gif");
            a.write(&p, &scale, 8)?;
            files.push(p);
        }
    }
    Ok(RunSummary {
        iterations,
        search_time: sim.time(),
        detected_fraction: sim
            .history()
            .last()
            .map(|r| r.detected_fraction)
            .unwrap_or(0.0),
        medians,
        backend: sim.backend_info(),
        files,
    })
}

/// Fig. 1's middle panel: the iteration, the map and the robots' positions then.
type MidPanel<'a> = (usize, &'a [f32], &'a [[f64; 2]]);

/// The POD maps Fig. 1 shows and their scale.
struct Moments<'a> {
    initial: &'a [f32],
    mid: Option<MidPanel<'a>>,
    final_pod: &'a [f32],
    scale: figures::Scale,
}

fn progress_bar(iterations: usize, show: bool) -> indicatif::ProgressBar {
    let target = if show {
        indicatif::ProgressDrawTarget::stderr()
    } else {
        indicatif::ProgressDrawTarget::hidden()
    };
    let bar = indicatif::ProgressBar::with_draw_target(Some(iterations as u64), target);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} iterations  {msg}  [{elapsed} < {eta}]",
        )
        .expect("valid template"),
    );
    bar
}

fn draw_figures(
    sc: &Scenario,
    sim: &Simulation,
    out: &Path,
    m: &Moments,
    first: Option<&FirstIteration>,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let grid = &sc.grid;
    let units = figures::Units::for_scenario(sc);
    let iterations = sc.params.iterations;
    let mut panels = vec![figures::PodPanel {
        pod: m.initial,
        title: "POD map M(q), initial".into(),
        robots: sc.robots.clone(),
    }];
    if let Some((at, pod, pos)) = m.mid {
        panels.push(figures::PodPanel {
            pod,
            title: format!("after {at} iterations"),
            robots: pos.to_vec(),
        });
    }
    panels.push(figures::PodPanel {
        pod: m.final_pod,
        title: format!("after {iterations} iterations"),
        robots: sim.robots().iter().map(|r| r.position).collect(),
    });
    let p = out.join("fig1_pod.png");
    figures::pod_panels(&p, grid, &units, &panels, &m.scale)?;
    files.push(p);
    if let Some(f) = first {
        let n = f.ids.len();
        let colours: Vec<[u8; 3]> = figures::partition_colours(&f.labels, grid.width, n)
            .into_iter()
            .map(|k| figures::PALETTE[k])
            .collect();
        let marks: Vec<figures::PathMark> = f
            .paths
            .iter()
            .zip(&f.goals)
            .zip(&f.ids)
            .enumerate()
            .map(|(i, ((p, g), &id))| figures::PathMark {
                id,
                points: p,
                goal: *g,
                colour: colours[i],
            })
            .collect();
        let p = out.join("fig2_partition.png");
        figures::partition(
            &p,
            grid,
            &units,
            &f.labels,
            &colours,
            &marks,
            "Voronoi partition and iteration-0 trajectories",
        )?;
        files.push(p);
        for (i, field) in &f.fields {
            let mark = &marks[*i];
            let p = out.join(format!("fig3_navfn_robot{}.png", mark.id));
            figures::navigation_function(
                &p,
                grid,
                &units,
                field,
                mark,
                &format!("navigation function of robot {}, iteration 0", mark.id),
            )?;
            files.push(p);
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
    let p = out.join("detected_fraction.png");
    files.push(p.clone());
    figures::detected_fraction(
        &p,
        &fr,
        &failed,
        &format!(
            "{}: detected fraction ({} sensing, {} iterations)",
            sc.name,
            sc.params.sensing.name(),
            iterations
        ),
    )
}
