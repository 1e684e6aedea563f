//! One parity suite, written once and run against every backend (cubecl-style): each backend's
//! stages must equal the CPU reference (and the brute-force expectations) bit for bit, and whole
//! runs must give identical labels, goals, trajectories and final POD maps.
//!
//! No tolerance is used anywhere: every per-cell computation is exact integer arithmetic or
//! correctly rounded f32 multiplication in a fixed order, so CPU and GPU agree exactly.
//!
//! With the `gpu` feature and no adapter the GPU cases are skipped with a note, unless
//! `PODSEARCH_REQUIRE_GPU=1` (set by `.ci/run`), which turns "no adapter" into a failure.

mod common;
use common::*;
use podsearch::backend::{Backend, CpuBackend};
use podsearch::grid::to_fixed;
use podsearch::sampling::{Candidates, SampleParams};
use podsearch::voronoi::LabelField;
use podsearch::{Scenario, Simulation};
use std::path::Path;

/// The backends under test (the CPU is always first and is the reference).
fn backends() -> Vec<(&'static str, Factory)> {
    common::backends("parity")
}

fn scenarios() -> Vec<Scenario> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios");
    let mut v = vec![
        Scenario::load(root.join("paper-30x30.toml")).unwrap(),
        Scenario::load(root.join("room-64.toml")).unwrap(),
    ];
    // a real map with more robots
    let mut maze = random_scenario(9, 10, 10, 1, 0.0);
    maze.grid =
        podsearch::scenario::maps::read_movingai(&root.join("maps/maze-128-128-10.map")).unwrap();
    maze.pod = podsearch::scenario::gaussian_pod(
        &maze.grid,
        &[podsearch::scenario::Gaussian {
            x: 30.0,
            y: 90.0,
            sigma: 25.0,
            weight: 1.0,
        }],
        0.02,
    );
    for (v, &b) in maze.pod.iter_mut().zip(&maze.grid.blocked) {
        if b {
            *v = 0.0;
        }
    }
    maze.robots = podsearch::scenario::random_positions(&maze.grid, 40, 3).unwrap();
    v.push(maze);
    for (seed, w, h, n) in [
        (1u64, 97, 61, 23),
        (2, 150, 40, 70),
        (3, 33, 33, 1),
        (4, 200, 180, 300),
    ] {
        v.push(random_scenario(seed, w, h, n, 0.25));
    }
    v
}

#[test]
fn labels_match_the_reference_and_brute_force() {
    for (name, make) in backends() {
        for sc in scenarios() {
            let mut b = make();
            b.prepare(&sc.grid, &sc.pod, sc.robots.len(), 16, sc.params.samples)
                .unwrap();
            let sites: Vec<[i32; 2]> = sc.robots.iter().map(|&p| to_fixed(p)).collect();
            let mut got = LabelField::default();
            b.labels(&sites, &sc.home_cells(), &mut got).unwrap();
            let mut expect = brute_force_labels(&sc.grid, &sc.robots);
            for (i, hc) in sc.home_cells().into_iter().enumerate() {
                expect[hc as usize] = i as i32;
            }
            assert_eq!(got.label, expect, "{name}: labels of {}", sc.name);
            let mut reference = LabelField::default();
            CpuBackend::new().tap_labels(&sc, &sites, &mut reference);
            assert_eq!(got.boxes, reference.boxes, "{name}: boxes");
        }
    }
}

#[test]
fn dense_robots_overflow_the_tile_candidate_list() {
    // 400 robots packed in a 20 x 20 block: more than 256 candidates for some tiles.
    let mut sc = random_scenario(5, 64, 64, 1, 0.0);
    sc.robots = (0..400)
        .map(|k| [22.0 + (k % 20) as f64 + 0.5, 22.0 + (k / 20) as f64 + 0.25])
        .collect();
    for (name, make) in backends() {
        let mut b = make();
        b.prepare(&sc.grid, &sc.pod, 400, 16, 8).unwrap();
        let sites: Vec<[i32; 2]> = sc.robots.iter().map(|&p| to_fixed(p)).collect();
        let mut got = LabelField::default();
        b.labels(&sites, &sc.home_cells(), &mut got).unwrap();
        let expect = brute_force_labels(&sc.grid, &sc.robots);
        assert_eq!(got.label, expect, "{name}");
    }
}

trait TapLabels {
    fn tap_labels(&mut self, sc: &Scenario, sites: &[[i32; 2]], out: &mut LabelField);
}
impl TapLabels for CpuBackend {
    fn tap_labels(&mut self, sc: &Scenario, sites: &[[i32; 2]], out: &mut LabelField) {
        self.prepare(&sc.grid, &sc.pod, sites.len(), 16, sc.params.samples)
            .unwrap();
        self.labels(sites, &sc.home_cells(), out).unwrap();
    }
}

#[test]
fn samples_and_candidates_are_identical() {
    for (name, make) in backends().into_iter().skip(1) {
        for sc in scenarios() {
            let n = sc.robots.len();
            let sites: Vec<[i32; 2]> = sc.robots.iter().map(|&p| to_fixed(p)).collect();
            let ids: Vec<u32> = (0..n as u32).map(|i| i * 3 + 1).collect();
            let mut cpu = CpuBackend::new();
            let mut gpu = make();
            let mut lc = LabelField::default();
            let mut lg = LabelField::default();
            for b in [&mut cpu as &mut dyn Backend, gpu.as_mut()] {
                b.prepare(&sc.grid, &sc.pod, n, 16, sc.params.samples)
                    .unwrap();
            }
            cpu.labels(&sites, &sc.home_cells(), &mut lc).unwrap();
            gpu.labels(&sites, &sc.home_cells(), &mut lg).unwrap();
            for (iteration, k, attempts) in [(0u32, 16usize, 64u32), (7, 5, 3), (1234, 40, 64)] {
                let p = SampleParams {
                    seed: 0xDEAD_BEEF_1234,
                    iteration,
                    samples: sc.params.samples as u32,
                    attempts,
                };
                let (mut cc, mut cg) = (Candidates::default(), Candidates::default());
                cpu.candidates(&lc, &ids, &p, k, &mut cc).unwrap();
                gpu.candidates(&lg, &ids, &p, k, &mut cg).unwrap();
                assert_eq!(cc.cells, cg.cells, "{name}: candidate cells of {}", sc.name);
                assert_eq!(
                    cc.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    cg.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "{name}: candidate values"
                );
                for robot in [0, n / 2, n - 1] {
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    cpu.all_samples(&lc, &cc, robot, &mut a).unwrap();
                    gpu.all_samples(&lg, &cg, robot, &mut b).unwrap();
                    assert_eq!(a, b, "{name}: samples of robot {robot}");
                    // every valid sample lies in D_i and carries the map's value there
                    for s in &a {
                        if let Some(v) = s.value() {
                            assert_eq!(lc.label[s.cell as usize], robot as i32);
                            assert_eq!(v.to_bits(), sc.pod[s.cell as usize].to_bits());
                        }
                    }
                }
            }
        }
    }
}

/// Per robot: radii from half a cell to four cells, overheads from 1 to 97.
fn rate_robots(n: usize) -> podsearch::rate::RateRobots {
    podsearch::rate::RateRobots {
        radius2: (0..n)
            .map(|i| podsearch::sensing::radius2_fixed(0.5 + (i % 8) as f64 * 0.5))
            .collect(),
        overhead: (0..n).map(|i| 1 + (i as u32 * 37) % 97).collect(),
    }
}

#[test]
fn geodesic_region_and_rate_kernels_are_bit_identical() {
    for (name, make) in backends().into_iter().skip(1) {
        for sc in scenarios() {
            let n = sc.robots.len();
            let homes = sc.home_cells();
            let robots = rate_robots(n);
            let mut cpu = CpuBackend::new();
            let mut gpu = make();
            for b in [&mut cpu as &mut dyn Backend, gpu.as_mut()] {
                b.prepare(&sc.grid, &sc.pod, n, 16, sc.params.samples)
                    .unwrap();
            }
            let what = format!("{name}: {}", sc.name);
            let (mut lc, mut lg) = (LabelField::default(), LabelField::default());
            let (mut dc, mut dg) = (Vec::new(), Vec::new());
            cpu.geodesic_labels(&homes, &mut lc, &mut dc).unwrap();
            gpu.geodesic_labels(&homes, &mut lg, &mut dg).unwrap();
            assert_eq!(lc.label, lg.label, "{what}: geodesic labels");
            assert_eq!(lc.boxes, lg.boxes, "{what}: geodesic boxes");
            assert_eq!(dc, dg, "{what}: geodesic dist");
            let (mut gc, mut gg) = (Vec::new(), Vec::new());
            cpu.rate_goals(&lc, &robots, &mut gc).unwrap();
            gpu.rate_goals(&lg, &robots, &mut gg).unwrap();
            assert_eq!(gc, gg, "{what}: rate goals (geodesic)");
            assert!(
                gc.iter().all(|g| g.is_some()),
                "{what}: every home is owned"
            );
            // some cells (and every third robot's home) handed to NOBODY
            let mut cut = lc.clone();
            for (c, l) in cut.label.iter_mut().enumerate() {
                if *l >= 0 && c % 7 == 3 {
                    *l = podsearch::voronoi::NOBODY;
                }
            }
            for (i, &hc) in homes.iter().enumerate() {
                cut.label[hc as usize] = if i % 3 == 2 {
                    podsearch::voronoi::NOBODY
                } else {
                    i as i32
                };
            }
            cpu.set_labels(&cut).unwrap();
            gpu.set_labels(&cut).unwrap();
            cpu.region_distances(&cut, &homes, &mut dc).unwrap();
            gpu.region_distances(&cut, &homes, &mut dg).unwrap();
            assert_eq!(dc, dg, "{what}: region distances");
            cpu.rate_goals(&cut, &robots, &mut gc).unwrap();
            gpu.rate_goals(&cut, &robots, &mut gg).unwrap();
            assert_eq!(gc, gg, "{what}: rate goals (cut)");
            assert!(gc.iter().skip(2).step_by(3).all(|g| g.is_none()), "{what}");
            // Euclidean labels, then the sampling kernel reads the resident cut labels
            let sites: Vec<[i32; 2]> = sc.robots.iter().map(|&p| to_fixed(p)).collect();
            cpu.labels(&sites, &homes, &mut lc).unwrap();
            gpu.labels(&sites, &homes, &mut lg).unwrap();
            cpu.region_distances(&lc, &homes, &mut dc).unwrap();
            gpu.region_distances(&lg, &homes, &mut dg).unwrap();
            assert_eq!(dc, dg, "{what}: region distances (Voronoi)");
            cpu.rate_goals(&lc, &robots, &mut gc).unwrap();
            gpu.rate_goals(&lg, &robots, &mut gg).unwrap();
            assert_eq!(gc, gg, "{what}: rate goals (Voronoi)");
            cpu.set_labels(&cut).unwrap();
            gpu.set_labels(&cut).unwrap();
            let ids: Vec<u32> = (0..n as u32).collect();
            let p = SampleParams {
                seed: 99,
                iteration: 3,
                samples: sc.params.samples as u32,
                attempts: 16,
            };
            let (mut cc, mut cg) = (Candidates::default(), Candidates::default());
            cpu.candidates(&cut, &ids, &p, 4, &mut cc).unwrap();
            gpu.candidates(&cut, &ids, &p, 4, &mut cg).unwrap();
            assert_eq!(
                cc.cells, cg.cells,
                "{what}: candidates of the uploaded labels"
            );
        }
    }
}

#[test]
fn sensing_and_mass_are_bit_identical_and_equal_brute_force() {
    use rand::SeedableRng;
    let all = backends();
    for sc in scenarios().into_iter().take(5) {
        let (w, h) = (sc.grid.width, sc.grid.height);
        let mut rng = rand::rngs::StdRng::seed_from_u64(w as u64 * 31 + h as u64);
        let robots = 12;
        let mut maps = Vec::new();
        let mut bs: Vec<Box<dyn Backend>> = all.iter().map(|(_, make)| make()).collect();
        for b in bs.iter_mut() {
            b.prepare(&sc.grid, &sc.pod, robots, 8, 8).unwrap();
        }
        let mut expect = sc.pod.clone();
        for round in 0..6usize {
            // one call per beta: robots with random paths (points, short and long segments) and
            // random radii
            let beta = [0.2f32, 0.5, 0.01, 0.9, 1.0, 0.2][round];
            let mut list = podsearch::sensing::SweepList::default();
            // each robot's sweep also pushed into a list of its own, the lists appended
            let mut parts = Vec::new();
            let mut reference = Vec::new();
            for k in 0..robots {
                let r = [0.3, 0.5, 1.0, 2.0, 3.7, 9.0][(k + round) % 6];
                let r2 = podsearch::sensing::radius2_fixed(r);
                let n = 1 + (k * 7 + round) % 30;
                let path = random_polyline(&mut rng, w, h, n, [0.3, 1.5, 25.0][k % 3]);
                list.push(path.iter().copied(), r2, w, h);
                let s = list.sweeps.last().unwrap();
                let pts = list.points[s.first as usize..(s.first + s.count) as usize].to_vec();
                reference.push((pts, r2, beta));
                let mut one = podsearch::sensing::SweepList::default();
                one.push(path.iter().copied(), r2, w, h);
                parts.push(one);
            }
            let mut appended = podsearch::sensing::SweepList::default();
            for part in &parts {
                appended.append(part);
            }
            assert_eq!(appended, list, "appended lists equal one list");
            expect = brute_force_sensing(w, h, &expect, &reference);
            // odd rounds: with the cells listed by the caller (the simulation's way)
            let mut cells = Vec::new();
            podsearch::sensing::sweep_lists(w, &list, &mut cells);
            for b in bs.iter_mut() {
                if round % 2 == 0 {
                    b.sense(&list, beta).unwrap();
                } else {
                    b.sense_listed(&list, &cells, beta).unwrap();
                }
            }
            maps.clear();
            for ((name, _), b) in all.iter().zip(bs.iter_mut()) {
                let (mut a, mut m) = (Vec::new(), Vec::new());
                b.read_pod(&mut a).unwrap();
                b.mass_blocks(&mut m).unwrap();
                assert_eq!(
                    a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    expect.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "{name}: map of {} after round {round} vs brute force",
                    sc.name
                );
                maps.push(m.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
            }
            for (k, m) in maps.iter().enumerate().skip(1) {
                assert_eq!(&maps[0], m, "{}: block sums", all[k].0);
            }
        }
    }
}

/// Cell lists that do not match the sweeps are refused, naming what is wrong, and the map is
/// left as it was: a wrong number of lists on every backend, a cell off the grid on the CPU
/// (the only backend that reads the lists).
#[test]
fn sensing_with_wrong_cell_lists_is_refused() {
    use podsearch::sensing::{radius2_fixed, SweepList};
    let sc = scenarios().remove(0);
    let (w, h) = (sc.grid.width, sc.grid.height);
    let mut list = SweepList::default();
    list.push([[1.5, 1.5], [3.5, 2.0]], radius2_fixed(1.0), w, h);
    for (name, make) in backends() {
        let mut b = make();
        b.prepare(&sc.grid, &sc.pod, 4, 8, 8).unwrap();
        let mut cases = vec![
            (vec![], "0 cell lists for 1 sweeps"),
            (vec![vec![0], vec![1]], "2 cell lists for 1 sweeps"),
        ];
        if name == "cpu" {
            cases.push((vec![vec![(w * h) as u32]], "outside the"));
        }
        for (cells, what) in cases {
            let err = b.sense_listed(&list, &cells, 0.5).unwrap_err().to_string();
            assert!(err.contains(what), "{name}: {err}");
            let mut map = Vec::new();
            b.read_pod(&mut map).unwrap();
            assert_eq!(map, sc.pod, "{name}, {what}: the map is unchanged");
        }
    }
}

#[test]
fn motion_is_bit_identical_on_every_backend() {
    use podsearch::motion::{MotionModel, MotionRates};
    let all = backends();
    for sc in scenarios().into_iter().take(6) {
        let (w, h) = (sc.grid.width, sc.grid.height);
        // part of the map near the flush threshold, so that the flushes are exercised
        let mut pod = sc.pod.clone();
        for (i, v) in pod.iter_mut().enumerate() {
            if (i / w) % 5 == 0 {
                *v *= 2e-36;
            }
        }
        let models = [
            (
                "drift and diffusion",
                MotionModel::uniform([0.45, -0.3], 0.06),
            ),
            ("diffusion", MotionModel::uniform([0.0, 0.0], 0.21)),
            ("drift", MotionModel::uniform([-1.7, 0.9], 0.0)),
            (
                "field",
                MotionModel::field(swirl(w, h, w as u64, 1.5, 0.4), 0.03),
            ),
        ];
        for (model, model_name) in models.iter().map(|(n, m)| (m, n)) {
            let rates = MotionRates::new(&sc.grid, model);
            let mut bs: Vec<Box<dyn Backend>> = all.iter().map(|(_, make)| make()).collect();
            for b in bs.iter_mut() {
                b.prepare(&sc.grid, &pod, 4, 8, 8).unwrap();
                b.prepare_motion(&rates).unwrap();
            }
            for (round, elapsed) in [0.5, 3.0, 20.0, 0.01].into_iter().enumerate() {
                let step = rates.substeps(elapsed).unwrap().unwrap();
                let mut results = Vec::new();
                for b in bs.iter_mut() {
                    b.advance(step).unwrap();
                    let (mut a, mut m) = (Vec::new(), Vec::new());
                    b.read_pod(&mut a).unwrap();
                    b.mass_blocks(&mut m).unwrap();
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    results.push((bits(&a), bits(&m)));
                }
                for (k, r) in results.iter().enumerate().skip(1) {
                    assert!(
                        r.0 == results[0].0,
                        "{}: map of {} under {model_name} after round {round}",
                        all[k].0,
                        sc.name
                    );
                    assert!(r.1 == results[0].1, "{}: block sums", all[k].0);
                }
            }
        }
    }
}

/// Variants of the shipped and random scenarios that exercise every modelling option: the
/// at-goal mode, small radii, "until the goal", a heterogeneous team with failures.
fn variants() -> Vec<Scenario> {
    use podsearch::scenario::{Failure, SensingMode, TeamParams};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios");
    let paper = Scenario::load(root.join("paper-30x30.toml")).unwrap();
    let mut v = Vec::new();
    let mut a = paper.clone();
    a.name = "paper, swept, R 0.3".into();
    a.params.sensing = SensingMode::Swept;
    a.params.sensing_radius = 0.3;
    v.push(a);
    let mut b = paper.clone();
    b.name = "paper, at_goal, until the goal".into();
    b.params.sensing = SensingMode::AtGoal;
    b.params.max_control_steps = 0;
    v.push(b);
    let mut c = random_scenario(12, 80, 60, 9, 0.25);
    c.name = "heterogeneous team with failures".into();
    c.team = TeamParams {
        sensing_radius: Some(vec![0.4, 1.0, 2.5, 1.0, 0.7, 3.0, 1.0, 1.5, 0.5]),
        u_max: Some(vec![1.0, 0.5, 2.0, 1.0, 0.3, 1.0, 1.2, 0.8, 1.0]),
        beta: Some(vec![0.2, 0.5, 0.2, 0.9, 0.5, 0.2, 0.7, 0.2, 0.3]),
    };
    c.failures = vec![
        Failure {
            robot: 3,
            iteration: 4,
        },
        Failure {
            robot: 7,
            iteration: 11,
        },
    ];
    v.push(c);
    // moving targets: the paper's map under a uniform current, a random map under a field
    let mut d = paper.clone();
    d.name = "paper, drift and diffusion".into();
    d.motion = Some(podsearch::motion::MotionModel::uniform([0.2, -0.15], 0.05));
    v.push(d);
    let mut e = random_scenario(13, 90, 70, 12, 0.25);
    e.name = "random map, current field".into();
    e.motion = Some(podsearch::motion::MotionModel::field(
        swirl(90, 70, 5, 1.5, 0.4),
        0.02,
    ));
    v.push(e);
    v
}

#[test]
fn whole_runs_are_identical_on_every_backend() {
    let all = backends();
    for sc in scenarios().into_iter().chain(variants()) {
        let iterations = if sc.grid.cells() > 20_000 { 12 } else { 40 };
        let mut results = Vec::new();
        for (name, make) in &all {
            let mut sim = Simulation::with_backend(&sc, make()).unwrap();
            let mut labels = Vec::new();
            for _ in 0..iterations {
                sim.step().unwrap();
                labels.push(sim.labels().label.clone());
            }
            let robots: Vec<_> = sim
                .history()
                .iter()
                .map(|h| (h.robots.clone(), h.mass.to_bits()))
                .collect();
            let paths = (sim.paths().to_vec(), sim.tracks().to_vec());
            let pod: Vec<u32> = sim.pod().unwrap().iter().map(|v| v.to_bits()).collect();
            results.push((*name, labels, robots, paths, pod));
        }
        let r0 = &results[0];
        for r in &results[1..] {
            assert_eq!(r0.1, r.1, "{} vs {}: labels of {}", r0.0, r.0, sc.name);
            assert_eq!(
                r0.2, r.2,
                "{} vs {}: goals, trajectories and mass of {}",
                r0.0, r.0, sc.name
            );
            assert_eq!(r0.3, r.3, "{} vs {}: paths", r0.0, r.0);
            assert_eq!(
                r0.4, r.4,
                "{} vs {}: final POD map of {}",
                r0.0, r.0, sc.name
            );
        }
    }
}

#[test]
fn every_strategy_runs_identically_on_every_backend() {
    use podsearch::strategy::BuiltIn as Strategy;
    let all = backends();
    let mut sc = random_scenario(31, 48, 40, 5, 0.2);
    sc.params.sensing = podsearch::scenario::SensingMode::Swept;
    for strategy in Strategy::ALL {
        let mut results = Vec::new();
        for (name, make) in &all {
            let mut sim = Simulation::with_backend(&sc, make()).unwrap();
            sim.set_strategy(strategy).unwrap();
            sim.hide_targets(200).unwrap();
            sim.run(15, |_| {}).unwrap();
            let robots: Vec<_> = sim
                .history()
                .iter()
                .map(|h| (h.robots.clone(), h.mass.to_bits(), h.targets_found))
                .collect();
            let pod: Vec<u32> = sim.pod().unwrap().iter().map(|v| v.to_bits()).collect();
            results.push((*name, robots, pod, sim.hidden_targets().to_vec()));
        }
        for r in &results[1..] {
            let r0 = &results[0];
            assert_eq!(r0.1, r.1, "{strategy}: {} vs {}: records", r0.0, r.0);
            assert_eq!(r0.2, r.2, "{strategy}: {} vs {}: final map", r0.0, r.0);
            assert_eq!(r0.3, r.3, "{strategy}: {} vs {}: targets", r0.0, r.0);
        }
    }
}

#[cfg(feature = "gpu")]
#[test]
fn cli_gpu_and_cpu_write_the_same_final_map() {
    if backends().len() < 2 {
        return; // skipped with a note by backends()
    }
    let dir = tempfile::tempdir().unwrap();
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let mut maps = Vec::new();
    for b in ["cpu", "gpu"] {
        let out = dir.path().join(b);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
            .args([
                "run",
                sc.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--backend",
                b,
                "--no-figures",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        maps.push(std::fs::read(out.join("final_pod.npy")).unwrap());
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
        assert_eq!(m["backend"]["kind"], b);
    }
    assert_eq!(maps[0], maps[1]);
}

#[cfg(feature = "gpu")]
#[test]
fn a_grid_beyond_the_device_limits_is_a_clear_error() {
    if backends().len() < 2 {
        return;
    }
    use podsearch::backend::{GpuBackend, GpuContext};
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter =
        pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
            .unwrap();
    let limits = wgpu::Limits {
        max_storage_buffer_binding_size: 1 << 20,
        ..adapter.limits()
    };
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        required_limits: limits,
        ..Default::default()
    }))
    .unwrap();
    // the caller's own device and queue
    let mut b =
        GpuBackend::with_context(GpuContext::from_device(device, queue, adapter.get_info()))
            .unwrap();
    let sc = random_scenario(1, 1024, 512, 3, 0.0);
    let e = b
        .prepare(&sc.grid, &sc.pod, 3, 16, 16)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("max_storage_buffer_binding_size") && e.contains("labels"),
        "{e}"
    );
    // a grid within the limits works on the same device
    let small = random_scenario(1, 100, 100, 3, 0.1);
    b.prepare(&small.grid, &small.pod, 3, 16, 16).unwrap();
}

#[test]
fn unreachable_best_candidates_fall_back_to_the_full_list() {
    // One robot; a wall cuts the grid in two. The right half holds all the high POD but cannot
    // be reached, so the best `k` candidates are all unreachable and the robot must find its
    // goal further down the full candidate list, on every backend alike.
    let (w, h) = (40, 20);
    let mut grid = podsearch::grid::Grid::new(w, h);
    for r in 0..h {
        grid.blocked[r * w + 12] = true;
        grid.blocked[r * w + 13] = true;
    }
    let pod: Vec<f32> = (0..w * h)
        .map(|i| {
            if i % w > 13 {
                1.0 + (i % 7) as f32
            } else {
                0.01 * (i % 5) as f32
            }
        })
        .collect();
    let params = podsearch::SearchParams {
        candidates: 4,
        samples: 200,
        iterations: 3,
        ..Default::default()
    };
    let sc = Scenario::new(grid, pod, vec![[3.5, 10.5]], params);
    let mut goals = Vec::new();
    for (name, make) in backends() {
        let mut sim = Simulation::with_backend(&sc, make()).unwrap();
        sim.step().unwrap();
        let g = sim.goals()[0].unwrap_or_else(|| panic!("{name}: no goal"));
        assert!(g.0 <= 12, "{name}: goal {g:?} is beyond the wall");
        // the chosen cell is the best reachable sample: no reachable sample has a larger value
        let mut all = Vec::new();
        let p = sim.sample_params();
        let p = podsearch::sampling::SampleParams { iteration: 0, ..p };
        let mut cpu = CpuBackend::new();
        cpu.prepare(&sc.grid, &sc.pod, 1, 8, 200).unwrap();
        let cands = Candidates {
            params: p,
            ids: vec![0],
            ..Candidates::default()
        };
        cpu.all_samples(sim.labels(), &cands, 0, &mut all).unwrap();
        // candidates in order: value descending, then sample index; the first on the left wins
        let mut order: Vec<(u64, u32)> = all
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.is_void() && (s.cell as usize % w) < 12)
            .map(|(i, s)| (podsearch::sampling::order_key(s.key, i as u32), s.cell))
            .collect();
        order.sort();
        let expect = podsearch::navfn::nearest_corner(order[0].1 as usize, w, [3.5, 10.5]);
        assert_eq!(g, expect, "{name}");
        // and more than `k` better samples lay beyond the wall, so the fallback was needed
        let better = all
            .iter()
            .filter(|s| {
                !s.is_void() && s.key > all.iter().find(|t| t.cell == order[0].1).unwrap().key
            })
            .count();
        assert!(
            better > 4,
            "{name}: only {better} better samples; the test must exhaust k = 4"
        );
        goals.push(g);
    }
    assert!(goals.windows(2).all(|p| p[0] == p[1]), "{goals:?}");
}
