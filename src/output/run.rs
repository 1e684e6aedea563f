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
    // the paper's Fig. 1 shows the map part-way through the search as well
    let mid_at = iterations.div_ceil(2);
    let mut mid: Option<Vec<f32>> = None;
    let mut first: Option<FirstIteration> = None;
    for _ in 0..iterations {
        let rec = sim.step()?.clone();
        bar.inc(1);
        bar.set_message(format!("detected {:.1}%", rec.detected_fraction * 100.0));
        let t0 = rec.cumulative_time - rec.time;
        for (robot, path) in sim.robots().iter().zip(sim.paths()) {
            for (s, p) in path.iter().enumerate() {
                rows.push((rec.iteration, s, robot.id, *p, t0 + s as f64 * sc.params.dt));
            }
        }
        if opts.figures && iterations >= 4 && sim.iteration() as usize == mid_at {
            mid = Some(sim.pod()?);
        }
        if first.is_none() && opts.figures {
            first = Some(FirstIteration::capture(&sim, opts.navfn_figures));
        }
    }
    bar.finish_and_clear();
    let final_pod = sim.pod()?;
    let (w, h) = (sc.grid.width, sc.grid.height);
    npy::write_f32(&out.join("final_pod.npy"), &[h, w], &final_pod)?;
    super::write_trajectories(&out.join("trajectories.csv"), &rows)?;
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
    if opts.figures {
        draw_figures(
            sc,
            &sim,
            out,
            &initial,
            mid.as_deref().map(|m| (mid_at, m)),
            &final_pod,
            first.as_ref(),
        )?;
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
    })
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
    initial: &[f32],
    mid: Option<(usize, &[f32])>,
    final_pod: &[f32],
    first: Option<&FirstIteration>,
) -> Result<()> {
    let grid = &sc.grid;
    let iterations = sc.params.iterations;
    let mut panels: Vec<(&[f32], String)> = vec![(initial, "POD map M(q), initial".into())];
    if let Some((at, m)) = mid {
        panels.push((m, format!("after {at} iterations")));
    }
    panels.push((final_pod, format!("after {iterations} iterations")));
    figures::pod_panels(&out.join("fig1_pod.png"), grid, &panels)?;
    if let Some(f) = first {
        let marks: Vec<figures::PathMark> = f
            .paths
            .iter()
            .zip(&f.goals)
            .zip(&f.ids)
            .map(|((p, g), &id)| figures::PathMark {
                id,
                points: p,
                goal: *g,
            })
            .collect();
        figures::partition(
            &out.join("fig2_partition.png"),
            grid,
            &f.labels,
            &marks,
            "Voronoi partition and iteration-0 trajectories",
        )?;
        for (i, field) in &f.fields {
            let mark = &marks[*i];
            figures::navigation_function(
                &out.join(format!("fig3_navfn_robot{}.png", mark.id)),
                grid,
                field,
                mark,
                &format!("navigation function of robot {}, iteration 0", mark.id),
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
    )
}
