//! The figures a run draws as it goes: Fig. 2 (the partition and the iteration-0 paths) and
//! the navigation-function figures after the first iteration, the animation's tracks and
//! frames every iteration, and at the end Fig. 1 (the POD maps: initial, part-way, final) and
//! the detected-fraction curve. Each figure is written to a temporary name and renamed.

use super::super::anim::Animation;
use super::super::{figures, with_atomic_path};
use super::Curve;
use crate::error::Result;
use crate::navfn::NavField;
use crate::scenario::Scenario;
use crate::sim::{IterationRecord, Simulation};
use std::path::{Path, PathBuf};

/// The state of iteration 0 that Fig. 2 and the navigation-function figures show.
pub(super) struct FirstIteration {
    labels: Vec<i32>,
    ids: Vec<u32>,
    paths: Vec<Vec<[f64; 2]>>,
    goals: Vec<Option<[f64; 2]>>,
    fields: Vec<(usize, NavField)>,
}

impl FirstIteration {
    /// What `sim`, one iteration in, shows; the navigation functions of at most `navfn_figures`
    /// robots.
    pub(super) fn capture(sim: &Simulation, navfn_figures: usize) -> Self {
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

/// Fig. 1's middle panel: the iteration, the map and the robots' positions then.
pub(super) type MidPanel<'a> = (usize, &'a [f32], &'a [[f64; 2]]);

/// The POD maps Fig. 1 shows and their scale.
pub(super) struct Moments<'a> {
    /// The initial map.
    pub(super) initial: &'a [f32],
    /// The middle panel, when the run got there.
    pub(super) mid: Option<MidPanel<'a>>,
    /// The final map and the robots' positions then.
    pub(super) final_pod: &'a [f32],
    pub(super) final_robots: Vec<[f64; 2]>,
    /// The colour scale of all three.
    pub(super) scale: figures::Scale,
}

/// Adds iteration `rec` to the animation: the robots' tracks, and a frame when `frame` (frame
/// 0, the start, with the first iteration).
pub(super) fn animate_iteration(
    a: &mut Animation,
    sc: &Scenario,
    sim: &mut Simulation,
    rec: &IterationRecord,
    frame: bool,
) -> Result<()> {
    let iterations = sc.params.iterations;
    let text = |k: usize, f: f64| {
        format!(
            "{}  iteration {k}/{iterations}  detected {:.1}%",
            sc.name,
            f * 100.0
        )
    };
    let done = sim.iteration() as usize;
    if done == 1 {
        // frame 0: the initial map and positions, with the partition they make
        a.capture(
            &sc.grid,
            &sc.pod,
            &sim.labels().label,
            &sc.robots,
            text(0, 0.0),
        );
    }
    let tracks: Vec<(u32, &[[f64; 2]])> = sim
        .robots()
        .iter()
        .zip(sim.tracks())
        .map(|(r, t)| (r.id, t.as_slice()))
        .collect();
    a.push_tracks(&tracks);
    if frame {
        let pod = sim.pod()?;
        let pos: Vec<[f64; 2]> = sim.robots().iter().map(|r| r.position).collect();
        a.capture(
            &sc.grid,
            &pod,
            &sim.labels().label,
            &pos,
            text(done, rec.detected_fraction),
        );
    }
    Ok(())
}

/// Fig. 2 and the navigation-function figures of iteration 0.
pub(super) fn draw_first(
    sc: &Scenario,
    out: &Path,
    f: &FirstIteration,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let grid = &sc.grid;
    let units = figures::Units::for_scenario(sc);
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
    with_atomic_path(&p, |t| {
        figures::partition(
            t,
            grid,
            &units,
            &f.labels,
            &colours,
            &marks,
            match sc.params.partition {
                crate::params::Partition::Euclidean => {
                    "Voronoi partition and iteration-0 trajectories"
                }
                crate::params::Partition::Geodesic => {
                    "Geodesic partition (white: reached by no robot) and iteration-0 trajectories"
                }
            },
        )
    })?;
    files.push(p);
    for (i, field) in &f.fields {
        let mark = &marks[*i];
        let p = out.join(format!("fig3_navfn_robot{}.png", mark.id));
        with_atomic_path(&p, |t| {
            figures::navigation_function(
                t,
                grid,
                &units,
                field,
                mark,
                &format!("navigation function of robot {}, iteration 0", mark.id),
            )
        })?;
        files.push(p);
    }
    Ok(())
}

/// Fig. 1 and the detected-fraction curve, at the end.
pub(super) fn draw_last(
    sc: &Scenario,
    out: &Path,
    m: &Moments,
    curve: &Curve,
    done: usize,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let units = figures::Units::for_scenario(sc);
    // a moving map ([pod.motion]) says so, and when each panel was
    let moving = sc.motion.is_some();
    let at_time = |k: usize| {
        let t = curve.points.get(k.wrapping_sub(1)).map_or(0.0, |p| p.time);
        if moving {
            format!(", t = {t:.0} (moving targets)")
        } else {
            String::new()
        }
    };
    let mut panels = vec![figures::PodPanel {
        pod: m.initial,
        title: format!("POD map M(q), initial{}", at_time(0)),
        robots: sc.robots.clone(),
    }];
    if let Some((at, pod, pos)) = m.mid {
        panels.push(figures::PodPanel {
            pod,
            title: format!("after {at} iterations{}", at_time(at)),
            robots: pos.to_vec(),
        });
    }
    panels.push(figures::PodPanel {
        pod: m.final_pod,
        title: format!("after {done} iterations{}", at_time(done)),
        robots: m.final_robots.clone(),
    });
    let p = out.join("fig1_pod.png");
    with_atomic_path(&p, |t| {
        figures::pod_panels(t, &sc.grid, &units, &panels, &m.scale)
    })?;
    files.push(p);
    let p = out.join("detected_fraction.png");
    with_atomic_path(&p, |t| {
        figures::detected_fraction(
            t,
            &curve.points,
            &curve.failures,
            &format!(
                "{}: detected fraction ({} sensing, {} iterations{}{})",
                sc.name,
                sc.params.sensing.name(),
                done,
                match sc.params.execution {
                    crate::params::Execution::Sync => "",
                    crate::params::Execution::Async => " of async execution",
                },
                if moving { ", moving targets" } else { "" }
            ),
        )
    })?;
    files.push(p);
    Ok(())
}
