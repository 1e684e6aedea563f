//! The motion model ([`podsearch::motion`]): conservation, drift and diffusion against their
//! analytic moments, walls, hidden targets that follow the map, resume, caps — on every
//! backend where the property is per cell (`tests/parity.rs` has the bit-for-bit suite).

mod common;
use common::*;
use podsearch::backend::{Backend, CpuBackend};
use podsearch::grid::Grid;
use podsearch::motion::{self, MotionModel, MotionRates};
use podsearch::{Scenario, SearchParams, Simulation};

fn backends() -> Vec<(&'static str, Factory)> {
    common::backends("motion")
}

/// f32 unit roundoff.
const U: f64 = 1.0 / 16_777_216.0;

/// A backend holding `pod` on `grid` with `model`'s rates.
fn prepared(make: &Factory, grid: &Grid, pod: &[f32], model: &MotionModel) -> Box<dyn Backend> {
    let mut b = make();
    b.prepare(grid, pod, 1, 16, 8).unwrap();
    b.prepare_motion(&MotionRates::new(grid, model)).unwrap();
    b
}

fn read(b: &mut Box<dyn Backend>) -> Vec<f32> {
    let mut v = Vec::new();
    b.read_pod(&mut v).unwrap();
    v
}

fn mass(b: &mut Box<dyn Backend>) -> f64 {
    let mut v = Vec::new();
    b.mass_blocks(&mut v).unwrap();
    podsearch::sensing::total_mass(&v)
}

/// Centroid and variance per axis `[(mean x, var x), (mean y, var y)]` of a map (cell centres).
fn moments(pod: &[f32], w: usize) -> [(f64, f64); 2] {
    let total: f64 = pod.iter().map(|&v| v as f64).sum();
    let mut m = [0.0f64; 2];
    for (i, &v) in pod.iter().enumerate() {
        m[0] += v as f64 * ((i % w) as f64 + 0.5);
        m[1] += v as f64 * ((i / w) as f64 + 0.5);
    }
    let mean = [m[0] / total, m[1] / total];
    let mut var = [0.0f64; 2];
    for (i, &v) in pod.iter().enumerate() {
        var[0] += v as f64 * ((i % w) as f64 + 0.5 - mean[0]).powi(2);
        var[1] += v as f64 * ((i / w) as f64 + 0.5 - mean[1]).powi(2);
    }
    [(mean[0], var[0] / total), (mean[1], var[1] / total)]
}

#[test]
fn the_fused_cpu_sub_step_equals_the_kernel_mirrors() {
    // the CPU backend's one-pass sub-step against `flux` then `transport` (the mirrors of the
    // WGSL entry points), on a map with obstacles and values near the flush threshold
    let sc = random_scenario(7, 53, 37, 1, 0.3);
    let (w, h) = (sc.grid.width, sc.grid.height);
    let mut pod = sc.pod.clone();
    for (i, v) in pod.iter_mut().enumerate() {
        if i % 7 == 0 {
            *v *= 1e-36; // products and kept masses below 2^-125: flushed
        }
    }
    for model in [
        MotionModel::uniform([0.6, -0.35], 0.07),
        MotionModel::uniform([0.0, 0.0], 0.2),
        MotionModel::field(swirl(w, h, 3, 1.2, 0.3), 0.05),
    ] {
        let rates = MotionRates::new(&sc.grid, &model);
        let step = rates.substeps(3.0).unwrap().unwrap();
        let mut b: Box<dyn Backend> = Box::new(CpuBackend::new());
        b.prepare(&sc.grid, &pod, 1, 16, 8).unwrap();
        b.prepare_motion(&rates).unwrap();
        b.advance(step).unwrap();
        let got = read(&mut b);
        let per_cell = rates.per_cell();
        let mut expect = pod.clone();
        let mut fluxes = vec![[0.0f32; 4]; w * h];
        for _ in 0..step.substeps {
            motion::flux(&expect, &per_cell, step.dt, &mut fluxes);
            motion::transport(w, h, &mut expect, &fluxes);
        }
        assert_eq!(
            got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            expect.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{model:?}"
        );
        assert!(got.iter().all(|&v| v == 0.0 || v >= motion::FLUSH_BELOW));
    }
}

#[test]
fn mass_is_conserved_to_f32_rounding_over_1000_iterations_without_sensing() {
    // beta = 1: sensing changes nothing, so only the motion model changes the map. Bound: the
    // products m * a are the same number in the sender and the receiver, so only the sums
    // round: per cell and sub-step three sums of `sent`, one subtraction and four additions,
    // each by at most U of a value at most the cell's old or new mass, so |change| <= 8 U M
    // per sub-step (plus the flush, < 2^-125 a cell); the f32 block sums of the reported mass
    // (a pairwise tree of depth 8) are within 8 U M, twice. Total: (8 S + 16) U M.
    let mut sc = random_scenario(21, 48, 40, 3, 0.2);
    sc.params.beta = 1.0;
    sc.params.iterations = 1000;
    sc.motion = Some(MotionModel::uniform([0.15, -0.1], 0.05));
    let rates = MotionRates::new(&sc.grid, sc.motion.as_ref().unwrap());
    let mut sim = Simulation::new(&sc).unwrap();
    let m0 = sim.initial_mass();
    let before = moments(&sc.pod, sc.grid.width);
    let mut substeps = 0u64;
    let mut worst = 0.0f64;
    for _ in 0..1000 {
        let rec = sim.step().unwrap();
        substeps += rates
            .substeps(rec.time)
            .unwrap()
            .map_or(0, |s| s.substeps as u64);
        let err = (rec.mass - m0).abs() / m0;
        let bound = (8.0 * substeps as f64 + 16.0) * U;
        assert!(
            err <= bound,
            "iteration {}: relative mass error {err:e} above {bound:e}",
            rec.iteration
        );
        worst = worst.max(err);
    }
    eprintln!("worst relative mass error {worst:e} over {substeps} sub-steps");
    assert!(substeps >= 1000);
    let pod = sim.pod().unwrap();
    for (i, &b) in sc.grid.blocked.iter().enumerate() {
        if b {
            assert_eq!(pod[i].to_bits(), 0, "obstacle cell {i} holds mass");
        }
    }
    // and the map did move, with the current (east and north)
    let after = moments(&pod, sc.grid.width);
    assert!(
        after[0].0 > before[0].0 && after[1].0 < before[1].0,
        "{before:?} -> {after:?}"
    );
    let moved: f64 = pod
        .iter()
        .zip(&sc.pod)
        .map(|(&a, &b)| (a as f64 - b as f64).abs())
        .sum();
    assert!(moved > 0.5 * m0, "{moved} of {m0}");
}

#[test]
fn obstacles_stay_empty_and_nothing_leaves_the_grid() {
    // a strong current into the east border and the obstacles: the mass piles up against them
    let sc = random_scenario(4, 60, 40, 1, 0.3);
    let grid = &sc.grid;
    let model = MotionModel::uniform([3.0, -1.0], 0.2);
    let rates = MotionRates::new(grid, &model);
    let open = motion::open_faces(grid);
    for (name, make) in backends() {
        let mut b = prepared(&make, grid, &sc.pod, &model);
        let m0 = mass(&mut b);
        let mut substeps = 0u64;
        for it in 0..50 {
            let step = rates.substeps(1.0).unwrap().unwrap();
            substeps += step.substeps as u64;
            b.advance(step).unwrap();
            let pod = read(&mut b);
            for (i, &v) in pod.iter().enumerate() {
                assert!(v.is_finite() && v >= 0.0, "{name}: cell {i} = {v}");
                if grid.blocked[i] {
                    assert_eq!(v.to_bits(), 0, "{name}: obstacle {i} at {it}");
                }
            }
            let err = (mass(&mut b) - m0).abs() / m0;
            assert!(err <= (8.0 * substeps as f64 + 16.0) * U, "{name}: {err:e}");
        }
        // nearly all of it now sits in cells whose east face is closed (the border or a wall)
        let pod = read(&mut b);
        let total: f64 = pod.iter().map(|&v| v as f64).sum();
        let at_walls: f64 = pod
            .iter()
            .zip(&open)
            .filter(|(_, &k)| k & (1 << motion::E) == 0)
            .map(|(&v, _)| v as f64)
            .sum();
        assert!(at_walls > 0.85 * total, "{name}: {at_walls} of {total}");
    }
}

/// A unit pulse in cell `(row, col)` of an open `size x size` grid.
fn pulse(size: usize, row: usize, col: usize) -> (Grid, Vec<f32>) {
    let grid = Grid::new(size, size);
    let mut pod = vec![0.0f32; size * size];
    pod[row * size + col] = 1.0;
    (grid, pod)
}

#[test]
fn a_pulse_under_pure_drift_moves_its_centroid_by_v_t() {
    let (grid, pod) = pulse(200, 120, 60);
    let v = [0.7, -0.4];
    let model = MotionModel::uniform(v, 0.0);
    let rates = MotionRates::new(&grid, &model);
    let mut maps = Vec::new();
    for (name, make) in backends() {
        let mut b = prepared(&make, &grid, &pod, &model);
        let mut t = 0.0;
        for k in 0..40 {
            let elapsed = [1.0, 0.5, 2.25][k % 3];
            b.advance(rates.substeps(elapsed).unwrap().unwrap())
                .unwrap();
            t += elapsed;
            let m = moments(&read(&mut b), 200);
            let expect = [60.5 + v[0] * t, 120.5 + v[1] * t];
            // the issue asks for one cell; the scheme's mean displacement is exact, so the
            // centroid is within rounding of v t
            for a in 0..2 {
                assert!(
                    (m[a].0 - expect[a]).abs() < 0.01,
                    "{name}: axis {a} at t = {t}: {} vs {}",
                    m[a].0,
                    expect[a]
                );
            }
        }
        maps.push(read(&mut b));
    }
    for m in &maps[1..] {
        assert_eq!(
            m.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            maps[0].iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}

#[test]
fn a_pulse_under_pure_diffusion_spreads_with_variance_2_d_t() {
    let (grid, pod) = pulse(200, 100, 100);
    let d = 0.3;
    let model = MotionModel::uniform([0.0, 0.0], d);
    let rates = MotionRates::new(&grid, &model);
    for (name, make) in backends() {
        let mut b = prepared(&make, &grid, &pod, &model);
        let mut t = 0.0;
        for _ in 0..50 {
            b.advance(rates.substeps(2.0).unwrap().unwrap()).unwrap();
            t += 2.0;
            let m = moments(&read(&mut b), 200);
            for (a, &(mean, var)) in m.iter().enumerate() {
                let expect = 2.0 * d * t;
                assert!(
                    ((var - expect) / expect).abs() < 0.05,
                    "{name}: axis {a} at t = {t}: variance {var} vs 2 D t = {expect}"
                );
                assert!((mean - 100.5).abs() < 1e-3, "{name}: centroid {mean}");
            }
        }
        // 100 cells from every wall, 13 standard deviations: the walls played no part
        let pod = read(&mut b);
        assert!(pod[..200].iter().all(|&v| v == 0.0));
    }
}

#[test]
fn substeps_are_the_fewest_that_keep_the_cfl_bound_and_capped() {
    let grid = Grid::new(30, 20);
    for (v, d, elapsed) in [
        ([0.3, 0.1], 0.05, 20.0),
        ([2.0, -1.5], 0.0, 7.3),
        ([0.0, 0.0], 0.25, 1.0),
        ([0.999, 0.0], 0.0, 1.0),
    ] {
        let rates = MotionRates::new(&grid, &MotionModel::uniform(v, d));
        let s = rates.substeps(elapsed).unwrap().unwrap();
        assert!(s.dt as f64 * rates.max_out <= motion::CFL_LIMIT);
        assert!(
            s.substeps == 1
                || (elapsed / (s.substeps - 1) as f64) as f32 as f64 * rates.max_out
                    > motion::CFL_LIMIT,
            "{s:?} is not the fewest"
        );
        // the interior cells have all four faces: max_out is the sum of the four rates
        let expect = v[0].abs() + v[1].abs() + 4.0 * d;
        assert!((rates.max_out - expect).abs() < 1e-6, "{}", rates.max_out);
    }
    let rates = MotionRates::new(&grid, &MotionModel::uniform([0.0, 0.0], 0.0));
    assert_eq!(rates.substeps(5.0).unwrap(), None);
    let rates = MotionRates::new(&grid, &MotionModel::uniform([1.0, 0.0], 100.0));
    assert_eq!(rates.substeps(0.0).unwrap(), None);
    let e = rates.substeps(1e3).unwrap_err().to_string();
    assert!(e.contains("sub-steps") && e.contains("4096"), "{e}");
    assert!(rates.substeps(f64::INFINITY).is_err());
}

/// A small open-water scenario with an island and a Gaussian prior.
fn water(motion: Option<MotionModel>) -> Scenario {
    let mut grid = Grid::new(40, 32);
    for r in 12..17 {
        for c in 22..26 {
            grid.blocked[r * 40 + c] = true;
        }
    }
    let pod = podsearch::scenario::gaussian_pod(
        &grid,
        &[podsearch::scenario::Gaussian {
            x: 12.0,
            y: 16.0,
            sigma: 4.0,
            weight: 1.0,
        }],
        0.0,
    );
    let params = SearchParams {
        iterations: 30,
        samples: 200,
        seed: 11,
        max_control_steps: 12,
        ..SearchParams::default()
    };
    let mut sc = Scenario::new(
        grid,
        pod,
        vec![[3.5, 3.5], [36.5, 4.5], [5.5, 28.5], [35.5, 27.5]],
        params,
    );
    sc.motion = motion;
    sc
}

#[test]
fn hidden_targets_move_with_the_map_and_the_detection_check_holds() {
    // P(a target is still undetected) = mass(t) / mass(0) holds when the targets move with the
    // map's own model: 2000 targets, the undetected fraction within 4.5 binomial sigmas of it
    // after every iteration
    let sc = water(Some(MotionModel::uniform([0.25, 0.1], 0.08)));
    let k = 2000usize;
    let mut sim = Simulation::new(&sc).unwrap();
    sim.hide_targets(k).unwrap();
    let start: Vec<u32> = sim.hidden_targets().iter().map(|t| t.cell).collect();
    let m0 = sim.initial_mass();
    for _ in 0..30 {
        let rec = sim.step().unwrap();
        let p = rec.mass / m0;
        let undetected = 1.0 - rec.targets_found as f64 / k as f64;
        let sigma = (p * (1.0 - p) / k as f64).sqrt();
        assert!(
            (undetected - p).abs() <= 4.5 * sigma + 1.0 / k as f64,
            "iteration {}: {undetected} undetected vs mass ratio {p} (sigma {sigma})",
            rec.iteration
        );
    }
    let last = sim.history().last().unwrap();
    assert!(last.detected_fraction > 0.1, "the search found something");
    // the targets not found moved, and never into the island
    let moved = sim
        .hidden_targets()
        .iter()
        .zip(&start)
        .filter(|(t, &c)| t.iteration.is_none() && t.cell != c)
        .count();
    let left = sim
        .hidden_targets()
        .iter()
        .filter(|t| t.iteration.is_none())
        .count();
    assert!(moved * 10 > left * 9, "{moved} of {left} moved");
    assert!(sim
        .hidden_targets()
        .iter()
        .all(|t| !sc.grid.blocked[t.cell as usize]));
}

#[test]
fn without_motion_or_with_zero_rates_nothing_changes() {
    let runs: Vec<_> = [None, Some(MotionModel::uniform([0.0, 0.0], 0.0))]
        .into_iter()
        .map(|m| {
            let sc = water(m);
            let mut sim = Simulation::new(&sc).unwrap();
            sim.hide_targets(50).unwrap();
            sim.run(15, |_| {}).unwrap();
            let recs: Vec<_> = sim
                .history()
                .iter()
                .map(|r| (r.robots.clone(), r.mass.to_bits(), r.targets_found))
                .collect();
            let pod: Vec<u32> = sim.pod().unwrap().iter().map(|v| v.to_bits()).collect();
            (recs, pod, sim.hidden_targets().to_vec())
        })
        .collect();
    assert_eq!(runs[0], runs[1]);
    // and a moving map does change the search
    let sc = water(Some(MotionModel::uniform([0.3, 0.0], 0.05)));
    let mut sim = Simulation::new(&sc).unwrap();
    sim.run(15, |_| {}).unwrap();
    let pod: Vec<u32> = sim.pod().unwrap().iter().map(|v| v.to_bits()).collect();
    assert_ne!(pod, runs[0].1);
}

#[test]
fn a_resumed_drift_run_equals_an_uninterrupted_one() {
    let (w, h) = (40, 32);
    let sc = water(Some(MotionModel::field(swirl(w, h, 9, 1.2, 0.3), 0.04)));
    let strip = |sim: &Simulation| -> Vec<_> {
        sim.history()
            .iter()
            .map(|r| {
                (
                    r.iteration,
                    r.time.to_bits(),
                    r.mass.to_bits(),
                    r.robots.clone(),
                    r.targets_found,
                )
            })
            .collect()
    };
    for (name, make) in backends() {
        let mut full = Simulation::with_backend(&sc, make()).unwrap();
        full.hide_targets(300).unwrap();
        full.run(20, |_| {}).unwrap();

        let mut part = Simulation::with_backend(&sc, make()).unwrap();
        part.hide_targets(300).unwrap();
        part.run(8, |_| {}).unwrap();
        let ck = part.checkpoint().unwrap();
        let ck: podsearch::sim::Checkpoint =
            serde_json::from_str(&serde_json::to_string(&ck).unwrap()).unwrap();
        let first = strip(&part);
        drop(part);
        let mut resumed = Simulation::resume(&sc, make(), &ck).unwrap();
        resumed.run(12, |_| {}).unwrap();

        let mut records = first;
        records.extend(strip(&resumed));
        assert_eq!(records, strip(&full), "{name}: records");
        assert_eq!(
            resumed.hidden_targets(),
            full.hidden_targets(),
            "{name}: targets"
        );
        let bits = |s: &mut Simulation| -> Vec<u32> {
            s.pod().unwrap().iter().map(|v| v.to_bits()).collect()
        };
        assert_eq!(bits(&mut resumed), bits(&mut full), "{name}: final map");
    }
}

#[test]
fn an_iteration_beyond_the_sub_step_cap_is_an_error_and_changes_nothing() {
    // at the largest diffusion a path of 2 cells (2 time units) needs 32,000 sub-steps
    let mut sc = water(Some(MotionModel::uniform([0.0, 0.0], 1000.0)));
    sc.params.max_control_steps = 0; // (a bounded control law is checked at load instead)
    let mut sim = Simulation::new(&sc).unwrap();
    let goals = sim.plan().unwrap();
    assert_eq!(goals.len(), 4);
    let before: Vec<u32> = sim.pod().unwrap().iter().map(|v| v.to_bits()).collect();
    let starts: Vec<[f64; 2]> = sim.robots().iter().map(|r| r.position).collect();
    let long: Vec<Vec<[f64; 2]>> = starts
        .iter()
        .map(|&p| vec![p, [p[0] + 2.0, p[1]]])
        .collect();
    let e = sim.observe(&long).unwrap_err().to_string();
    assert!(e.contains("sub-steps") && e.contains("4096"), "{e}");
    let after: Vec<u32> = sim.pod().unwrap().iter().map(|v| v.to_bits()).collect();
    assert_eq!(before, after);
    assert_eq!(sim.iteration(), 0);
    assert_eq!(
        sim.robots().iter().map(|r| r.position).collect::<Vec<_>>(),
        starts
    );
    // a short enough iteration goes through
    let short: Vec<Vec<[f64; 2]>> = starts
        .iter()
        .map(|&p| vec![p, [p[0] + 0.001, p[1]]])
        .collect();
    sim.observe(&short).unwrap();
    assert_eq!(sim.iteration(), 1);
    // and with the control law bounded, the scenario itself is refused at load
    let mut bounded = sc.clone();
    bounded.params.max_control_steps = 40;
    let e = Simulation::new(&bounded).err().unwrap().to_string();
    assert!(e.contains("pod.motion") && e.contains("sub-steps"), "{e}");
}

#[test]
fn the_cpu_products_never_subnormal_equal_the_plain_f32_ones() {
    // flushed_product (f64, no subnormal ever made) == flush(x * y) (what the kernels compute)
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let check = |x: f32, y: f32| {
        assert_eq!(
            motion::flushed_product(x, y).to_bits(),
            motion::flush(x * y).to_bits(),
            "{x:e} * {y:e}"
        );
    };
    for _ in 0..1_000_000 {
        let e = |rng: &mut rand::rngs::StdRng| 2f32.powi(rng.random_range(-130..4));
        let x = e(&mut rng) * rng.random_range(1.0f32..2.0);
        let y = e(&mut rng) * rng.random_range(1.0f32..2.0);
        check(x, y);
    }
    // products within a few ulps of the threshold and of the smallest normal
    for _ in 0..100_000 {
        let y = rng.random_range(1e-6f32..1.0);
        for target in [motion::FLUSH_BELOW, f32::MIN_POSITIVE] {
            let x = target / y;
            for k in -3i32..=3 {
                check(f32::from_bits((x.to_bits() as i32 + k) as u32), y);
            }
        }
    }
    for (x, y) in [
        (0.0, 1.0),
        (1.0, 0.0),
        (f32::MAX, 1.0),
        (motion::FLUSH_BELOW, 1.0),
    ] {
        check(x, y);
    }
}
