//! Sensing that means what `beta` means (the sensing modes, dt-independence, any radius,
//! physical time, failures, heterogeneous teams), against brute-force references. The
//! backend-parameterised checks (the same on CPU and GPU) are in `tests/parity.rs`.

mod common;
use common::*;
use podsearch::control::{self, ControlParams};
use podsearch::grid::{to_fixed, Grid};
use podsearch::navfn::{NavField, Stop};
use podsearch::scenario::{Failure, Scenario, SensingMode, TeamParams};
use podsearch::sensing::{self, SweepList};
use podsearch::voronoi::{compute_labels, LabelField};
use podsearch::Simulation;
use rand::{Rng, SeedableRng};
use std::collections::BTreeSet;
use std::path::Path;

fn paper() -> Scenario {
    Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"))
        .unwrap()
}

fn cells_of(list: &SweepList, k: usize, w: usize) -> BTreeSet<u32> {
    let mut seen = Vec::new();
    let mut out = Vec::new();
    sensing::sweep_cells(w, &list.sweeps[k], &list.points, &mut seen, &mut out);
    let set: BTreeSet<u32> = out.iter().copied().collect();
    assert_eq!(set.len(), out.len(), "a cell listed twice by one sweep");
    set
}

fn set_of(hits: &[bool]) -> BTreeSet<u32> {
    hits.iter()
        .enumerate()
        .filter(|(_, &h)| h)
        .map(|(i, _)| i as u32)
        .collect()
}

#[test]
fn swept_cells_equal_the_brute_force_distance_to_every_segment() {
    let (w, h) = (48, 37);
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for case in 0..300 {
        let r = [0.3, 0.5, 0.7, 1.0, 1.5, 2.5, 7.0][case % 7];
        let r2 = sensing::radius2_fixed(r);
        let n = 1 + case % 23;
        let path = random_polyline(&mut rng, w, h, n, [0.2, 1.0, 3.0][case % 3]);
        let raw: Vec<[i32; 2]> = path.iter().map(|&p| to_fixed(p)).collect();
        let mut list = SweepList::default();
        list.push(path.iter().copied(), r2, w, h);
        // the exact reference on the raw fixed-point polyline (no segment is long enough to be
        // split here, so merging must not change the set)
        let expect = set_of(&brute_force_swept(w, h, &raw, r2));
        assert_eq!(
            cells_of(&list, 0, w),
            expect,
            "case {case}: R {r}, path {path:?}"
        );
        // and a floating-point check away from the boundary: clearly inside is seen, clearly
        // outside is not
        let got = cells_of(&list, 0, w);
        for row in 0..h {
            for col in 0..w {
                let q = [col as f64 + 0.5, row as f64 + 0.5];
                let d = raw
                    .windows(2)
                    .map(|s| seg_dist(s[0], s[1], q))
                    .fold(pt_dist(raw[0], q), f64::min);
                let idx = (row * w + col) as u32;
                if d < r - 1e-6 {
                    assert!(
                        got.contains(&idx),
                        "case {case}: ({row}, {col}) at {d} < R {r}"
                    );
                }
                if d > r + 1e-6 {
                    assert!(
                        !got.contains(&idx),
                        "case {case}: ({row}, {col}) at {d} > R {r}"
                    );
                }
            }
        }
        // the GPU's loop structure (every cell of the box, every segment) gives the same set
        let mut counts = vec![0u32; w * h];
        let mut touched = Vec::new();
        sensing::scatter(w, &list.sweeps, &list.points, &mut counts, &mut touched);
        let from_scatter: BTreeSet<u32> = touched.iter().copied().collect();
        assert_eq!(from_scatter, expect, "case {case}: scatter");
        assert!(
            counts.iter().all(|&k| k <= 1),
            "one sweep counts a cell once"
        );
    }
}

fn pt_dist(a: [i32; 2], q: [f64; 2]) -> f64 {
    let a = [a[0] as f64 / 256.0, a[1] as f64 / 256.0];
    ((a[0] - q[0]).powi(2) + (a[1] - q[1]).powi(2)).sqrt()
}

fn seg_dist(a: [i32; 2], b: [i32; 2], q: [f64; 2]) -> f64 {
    let a = [a[0] as f64 / 256.0, a[1] as f64 / 256.0];
    let b = [b[0] as f64 / 256.0, b[1] as f64 / 256.0];
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 == 0.0 {
        0.0
    } else {
        (((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    };
    ((a[0] + t * d[0] - q[0]).powi(2) + (a[1] + t * d[1] - q[1]).powi(2)).sqrt()
}

#[test]
fn long_segments_are_split_within_one_fixed_point_unit() {
    let (w, h) = (120, 90);
    for (a, b, r) in [
        ([1.3, 2.7], [118.2, 87.9], 1.0),
        ([0.5, 45.5], [119.5, 45.5], 0.5),
        ([3.0, 88.0], [100.25, 1.75], 2.5),
    ] {
        let r2 = sensing::radius2_fixed(r);
        let mut list = SweepList::default();
        list.push([a, b], r2, w, h);
        let pts = &list.points;
        assert!(
            pts.len() > 2,
            "a {}-cell segment is split",
            (b[0] - a[0]) as i32
        );
        for s in pts.windows(2) {
            assert!((s[1][0] - s[0][0]).abs() <= sensing::MAX_SEGMENT);
            assert!((s[1][1] - s[0][1]).abs() <= sensing::MAX_SEGMENT);
        }
        let got = cells_of(&list, 0, w);
        assert_eq!(got, set_of(&brute_force_swept(w, h, pts, r2)));
        // within one fixed-point unit of the straight segment
        let (fa, fb) = (to_fixed(a), to_fixed(b));
        for row in 0..h {
            for col in 0..w {
                let q = [col as f64 + 0.5, row as f64 + 0.5];
                let d = seg_dist(fa, fb, q);
                let idx = (row * w + col) as u32;
                if d < r - 2.0 / 256.0 {
                    assert!(got.contains(&idx));
                }
                if d > r + 2.0 / 256.0 {
                    assert!(!got.contains(&idx));
                }
            }
        }
    }
}

/// One robot on an open grid driving from a cell centre towards a far corner.
fn straight_drive(dt: f64, max_steps: u32) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let grid = Grid::new(40, 40);
    let start = [5.5, 5.5];
    let mut lf = LabelField::default();
    compute_labels(&grid, &[to_fixed(start)], &[5 * 40 + 5], &mut lf);
    let mut f = NavField::default();
    f.prepare(&lf, 0, lf.boxes[0]);
    f.search((34, 34), Stop::Never);
    let params = ControlParams {
        u_max: 1.0,
        dt,
        max_steps,
        goal_tolerance: 0.05,
    };
    let (mut steps, mut track) = (Vec::new(), vec![start]);
    let out = control::drive(&f, start, [33.5, 33.5], &params, &mut steps, &mut track);
    assert!(!out.reached);
    (steps, track)
}

#[test]
fn dt_does_not_change_what_a_straight_path_senses() {
    let (w, h) = (40, 40);
    let (s1, t1) = straight_drive(1.0, 10);
    let (s8, t8) = straight_drive(0.125, 80);
    assert_eq!(s1.len(), 10);
    assert_eq!(s8.len(), 80);
    // the same time budget ends at the same point (up to rounding of the integration)
    let (e1, e8) = (s1.last().unwrap(), s8.last().unwrap());
    assert!((e1[0] - e8[0]).abs() < 1e-9 && (e1[1] - e8[1]).abs() < 1e-9);
    for r in [0.3, 1.0, 2.0] {
        let r2 = sensing::radius2_fixed(r);
        let (mut a, mut b) = (SweepList::default(), SweepList::default());
        a.push(t1.iter().copied(), r2, w, h);
        b.push(t8.iter().copied(), r2, w, h);
        assert_eq!(cells_of(&a, 0, w), cells_of(&b, 0, w), "R {r}");
        // sensing positions sampled every dt would not agree: more steps, more hits
        assert!(t8.len() >= t1.len());
    }
}

/// The detected fraction after each iteration of `sc`.
fn fractions(sc: &Scenario, iterations: usize) -> Vec<f64> {
    let mut sim = Simulation::new(sc).unwrap();
    sim.run(iterations, |_| {}).unwrap();
    sim.history().iter().map(|r| r.detected_fraction).collect()
}

#[test]
fn whole_runs_barely_depend_on_dt_when_swept() {
    let mut a = paper();
    a.params.sensing = SensingMode::Swept;
    a.params.beta = 0.5;
    let mut b = a.clone();
    a.params.dt = 1.0;
    a.params.max_control_steps = 20;
    b.params.dt = 0.125;
    b.params.max_control_steps = 160;
    let (fa, fb) = (fractions(&a, 40), fractions(&b, 40));
    for (k, (x, y)) in fa.iter().zip(&fb).enumerate() {
        assert!(
            (x - y).abs() < 0.06,
            "iteration {k}: dt 1.0 detects {x}, dt 0.125 detects {y}"
        );
    }
    // with per-step sensing (the old model) the same change of dt moved the result from 55.9 %
    // to 98.7 % at beta = 0.9; here the end points agree closely
    assert!((fa[39] - fb[39]).abs() < 0.03, "{} vs {}", fa[39], fb[39]);
}

#[test]
fn any_radius_senses_the_sampled_cell_and_goals_do_not_repeat() {
    for mode in [SensingMode::Swept, SensingMode::AtGoal] {
        for r in [0.3, 0.5] {
            let mut sc = paper();
            sc.params.sensing = mode;
            sc.params.sensing_radius = r;
            let beta = sc.params.beta as f32;
            let w = sc.grid.width;
            let mut sim = Simulation::new(&sc).unwrap();
            let (mut repeats, mut total, mut reached) = (0, 0, 0);
            let mut last: Vec<Option<u32>> = vec![None; sc.robots.len()];
            let mut prev_fraction = 0.0;
            for it in 0..75 {
                let before = sim.pod().unwrap();
                sim.step().unwrap();
                let after = sim.pod().unwrap();
                let rec = sim.history().last().unwrap().clone();
                for (k, rr) in rec.robots.iter().enumerate() {
                    let target = sim.goal_cells()[k];
                    if rr.reached {
                        reached += 1;
                        let c = target.expect("a robot that reached had a target") as usize;
                        assert_eq!(rr.end, [(c % w) as f64 + 0.5, (c / w) as f64 + 0.5]);
                        assert!(
                            after[c] <= before[c] * beta,
                            "{mode:?} R {r} it {it}: robot {} reached cell {c} but it went {} -> {}",
                            rr.id,
                            before[c],
                            after[c]
                        );
                    }
                    total += 1;
                    if target.is_some() && target == last[rr.id as usize] {
                        repeats += 1;
                    }
                    last[rr.id as usize] = target;
                }
                assert!(
                    rec.detected_fraction > prev_fraction,
                    "{mode:?} R {r} it {it}: no progress"
                );
                prev_fraction = rec.detected_fraction;
            }
            assert!(
                reached * 10 >= total * 9,
                "{mode:?} R {r}: only {reached} of {total} reached"
            );
            assert!(
                repeats * 20 <= total,
                "{mode:?} R {r}: {repeats} of {total} goals repeated"
            );
        }
    }
}

#[test]
fn time_is_the_longest_robot_and_distance_respects_the_speed_limit() {
    let mut sc = random_scenario(21, 45, 35, 7, 0.2);
    sc.params.dt = 0.25;
    sc.team = TeamParams {
        u_max: Some(vec![1.0, 0.5, 2.0, 1.0, 0.25, 1.5, 1.0]),
        ..TeamParams::default()
    };
    let mut sim = Simulation::new(&sc).unwrap();
    let mut t = 0.0;
    for _ in 0..20 {
        let rec = sim.step().unwrap().clone();
        let most = rec.robots.iter().map(|r| r.steps).max().unwrap();
        assert_eq!(rec.time, most as f64 * sc.params.dt);
        t += rec.time;
        assert!((rec.cumulative_time - t).abs() < 1e-9);
        for (k, r) in rec.robots.iter().enumerate() {
            let u = sc.team.u_max.as_ref().unwrap()[r.id as usize];
            let track = &sim.tracks()[k];
            let len: f64 = track
                .windows(2)
                .map(|p| ((p[1][0] - p[0][0]).powi(2) + (p[1][1] - p[0][1]).powi(2)).sqrt())
                .sum();
            assert!((len - r.distance).abs() < 1e-9);
            assert!(
                r.distance <= r.steps as f64 * sc.params.dt * u + 1e-9,
                "robot {} drove {} in {} steps at u_max {u}",
                r.id,
                r.distance,
                r.steps
            );
            // the step positions lie on the exact track, which starts and ends with them
            assert_eq!(track[0], r.start);
            assert_eq!(*track.last().unwrap(), r.end);
        }
    }
    assert!((sim.time() - t).abs() < 1e-9);
}

#[test]
fn until_the_goal_every_robot_reaches_it() {
    for mut sc in [paper(), random_scenario(5, 40, 30, 6, 0.25)] {
        sc.params.max_control_steps = 0;
        let mut sim = Simulation::new(&sc).unwrap();
        for it in 0..15 {
            let rec = sim.step().unwrap().clone();
            for (k, r) in rec.robots.iter().enumerate() {
                if sim.goal_cells()[k].is_some() {
                    assert!(
                        r.reached,
                        "{} it {it}: robot {} stopped short",
                        sc.name, r.id
                    );
                }
            }
        }
    }
}

#[test]
fn a_failed_robot_stops_and_the_others_cover_its_area() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"),
    )
    .unwrap()
        + "\n[[failures]]\nrobot = 2\niteration = 5\n\n[[failures]]\nrobot = 0\niteration = 9\n";
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/failures.toml");
    let sc = Scenario::parse(&text, &dir).unwrap();
    assert_eq!(
        sc.failures,
        vec![
            Failure {
                robot: 2,
                iteration: 5
            },
            Failure {
                robot: 0,
                iteration: 9
            }
        ]
    );
    let mut sim = Simulation::new(&sc).unwrap();
    for it in 0..14u32 {
        let rec = sim.step().unwrap().clone();
        let ids: Vec<u32> = rec.robots.iter().map(|r| r.id).collect();
        let expect: Vec<u32> = (0..4)
            .filter(|&id| !((id == 2 && it >= 5) || (id == 0 && it >= 9)))
            .collect();
        assert_eq!(ids, expect, "iteration {it}");
        match it {
            5 => assert_eq!(rec.failed, vec![2]),
            9 => assert_eq!(rec.failed, vec![0]),
            _ => assert!(rec.failed.is_empty()),
        }
        // the partition covers every free cell with the remaining robots
        let n = ids.len() as i32;
        for (i, &l) in sim.labels().label.iter().enumerate() {
            if sc.grid.blocked[i] {
                assert_eq!(l, -1);
            } else {
                assert!((0..n).contains(&l), "cell {i} unlabelled after a failure");
            }
        }
    }
}

#[test]
fn the_cli_fail_flag_stops_a_robot() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--iterations", "8", "--backend", "cpu", "--no-figures"])
        .args(["--fail", "1@3", "--fail", "3@6"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["failures"][0]["robot"], 1);
    assert_eq!(m["failures"][1]["iteration"], 6);
    let its: Vec<serde_json::Value> = std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(its[3]["failed"][0], 1);
    assert_eq!(its[6]["failed"][0], 3);
    assert_eq!(its[7]["robots"].as_array().unwrap().len(), 2);
    for bad in ["7@2", "x@1", "1"] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
            .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args([
                "--iterations",
                "2",
                "--backend",
                "cpu",
                "--no-figures",
                "--fail",
                bad,
            ])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "--fail {bad}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(bad), "{err}");
        if bad == "7@2" {
            // the flag is named, not the scenario file (which has no [[failures]])
            assert!(
                err.contains("--fail 7@2") && err.contains("does not exist"),
                "{err}"
            );
            assert!(!err.contains("paper-30x30.toml"), "{err}");
        }
    }
}

#[test]
fn heterogeneous_teams_sense_with_their_own_radius_and_beta() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    for mode in [SensingMode::Swept, SensingMode::AtGoal] {
        let mut sc = random_scenario(8, 36, 28, 6, 0.2);
        sc.params.sensing = mode;
        sc.team = TeamParams {
            sensing_radius: Some((0..6).map(|_| rng.random_range(0.3..3.0)).collect()),
            u_max: Some((0..6).map(|_| rng.random_range(0.3..2.0)).collect()),
            beta: Some(vec![0.2, 0.7, 0.2, 0.5, 0.7, 0.9]),
        };
        let (w, h) = (sc.grid.width, sc.grid.height);
        let mut sim = Simulation::new(&sc).unwrap();
        for it in 0..8 {
            let before = sim.pod().unwrap();
            sim.step().unwrap();
            let robots: Vec<(Vec<[i32; 2]>, u32, f32)> = sim
                .robots()
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    let p = sc.robot_params(r.id as usize);
                    let pts: Vec<[i32; 2]> = match mode {
                        SensingMode::Swept => {
                            sim.tracks()[k].iter().map(|&q| to_fixed(q)).collect()
                        }
                        SensingMode::AtGoal => vec![to_fixed(*sim.paths()[k].last().unwrap())],
                    };
                    (pts, sensing::radius2_fixed(p.sensing_radius), p.beta as f32)
                })
                .collect();
            let expect = brute_force_sensing(w, h, &before, &robots);
            let got = sim.pod().unwrap();
            assert_eq!(
                got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                expect.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "{mode:?} iteration {it}"
            );
        }
    }
}

#[test]
fn the_scenario_file_reads_modes_teams_and_failures() {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"),
    )
    .unwrap()
    .replace("sensing = \"at_goal\"\n", "");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/x.toml");
    let with = |robots_extra: &str, search_extra: &str| {
        base.replace(
            "positions = [[13.6, 14.2], [16.3, 13.8], [13.9, 16.4], [16.2, 16.1]]",
            &format!("positions = [[13.6, 14.2], [16.3, 13.8], [13.9, 16.4], [16.2, 16.1]]\n{robots_extra}"),
        )
        .replace("seed = 1\n", &format!("seed = 1\n{search_extra}\n"))
    };
    let sc = Scenario::parse(
        &with(
            "sensing_radius = [0.5, 1.0, 1.5, 2.0]\nbeta = 0.5",
            "sensing = \"at_goal\"\nmax_control_steps = 0",
        ),
        &path,
    )
    .unwrap();
    assert_eq!(sc.params.sensing, SensingMode::AtGoal);
    assert_eq!(sc.params.max_control_steps, 0);
    assert_eq!(sc.robot_params(2).sensing_radius, 1.5);
    assert_eq!(sc.robot_params(3).beta, 0.5);
    assert_eq!(sc.robot_params(1).u_max, sc.params.u_max);
    let msg = |robots_extra: &str, search_extra: &str| {
        Scenario::parse(&with(robots_extra, search_extra), &path)
            .unwrap_err()
            .to_string()
    };
    let e = msg("beta = [0.5, 0.2]", "");
    assert!(
        e.contains("robots.beta") && e.contains("2 values for 4 robots"),
        "{e}"
    );
    let e = msg("sensing_radius = [0.5, 1.0, -1.0, 2.0]", "");
    assert!(
        e.contains("robots.sensing_radius[2]") && e.contains("-1"),
        "{e}"
    );
    let e = msg("u_max = [1.0, 1.0, 1.0, 0.0]", "");
    assert!(e.contains("robots.u_max[3]"), "{e}");
    let e = msg("", "sensing = \"everywhere\"");
    assert!(
        e.contains("search.sensing") && e.contains("everywhere") && e.contains("at_goal"),
        "{e}"
    );
    let e = msg("", "goal_tolerance = 1.5");
    assert!(
        e.contains("search.goal_tolerance") && e.contains("1.5"),
        "{e}"
    );
    let fail = |extra: &str| {
        Scenario::parse(&(base.clone() + extra), &path)
            .unwrap_err()
            .to_string()
    };
    let e = fail("\n[[failures]]\nrobot = 4\niteration = 1\n");
    assert!(
        e.contains("failures[0].robot") && e.contains("robot 4"),
        "{e}"
    );
    let all = (0..4)
        .map(|r| format!("\n[[failures]]\nrobot = {r}\niteration = 3\n"))
        .collect::<String>();
    let e = fail(&all);
    assert!(e.contains("all 4 robots fail"), "{e}");
}
