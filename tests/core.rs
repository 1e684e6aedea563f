//! Properties of the CPU search loop, each against an independent expectation.

mod common;
use common::*;
use podsearch::control::{self, ControlParams};
use podsearch::grid::{to_fixed, Grid};
use podsearch::navfn::{NavField, Stop, UNREACHED};
use podsearch::rng::philox4x32_10;
use podsearch::sampling::sample_count;
use podsearch::voronoi::{compute_labels, LabelField};
use podsearch::{Error, Scenario, Simulation};
use proptest::prelude::*;
use std::path::Path;

fn homes_of(grid: &Grid, positions: &[[f64; 2]]) -> Vec<u32> {
    positions
        .iter()
        .map(|p| {
            let (r, c) = grid.cell_of(p[0], p[1]).unwrap();
            grid.index(r, c) as u32
        })
        .collect()
}

fn labels_of(grid: &Grid, positions: &[[f64; 2]]) -> LabelField {
    let sites: Vec<[i32; 2]> = positions.iter().map(|&p| to_fixed(p)).collect();
    let mut lf = LabelField::default();
    compute_labels(grid, &sites, &homes_of(grid, positions), &mut lf);
    lf
}

#[test]
fn philox_matches_random123_known_answers() {
    // Random123 kat_vectors, philox4x32 with 10 rounds.
    assert_eq!(
        philox4x32_10([0; 4], [0; 2]),
        [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
    );
    assert_eq!(
        philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
        [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
    );
    assert_eq!(
        philox4x32_10(
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0]
        ),
        [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
    );
}

#[test]
fn sample_count_matches_the_formula() {
    assert_eq!(sample_count(0.01, 0.98), 390);
    for (a, c) in [(0.05, 0.9), (0.001, 0.99), (0.2, 0.5), (0.01, 0.999)] {
        let n = sample_count(a, c) as i32;
        // n is the smallest count with 1 - (1 - a)^n >= c
        assert!(1.0 - (1.0 - a).powi(n) >= c - 1e-12, "{a} {c} {n}");
        assert!(1.0 - (1.0 - a).powi(n - 1) < c, "{a} {c} {n}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn labels_equal_brute_force(seed in 0u64..10_000, w in 1usize..90, h in 1usize..90, n in 1usize..40, density in 0.0f64..0.4) {
        let sc = random_scenario(seed, w, h, n.min(w * h / 3).max(1), density);
        let lf = labels_of(&sc.grid, &sc.robots);
        let mut expect = brute_force_labels(&sc.grid, &sc.robots);
        for (i, hc) in homes_of(&sc.grid, &sc.robots).into_iter().enumerate() {
            expect[hc as usize] = i as i32; // each robot keeps the cell it stands in
        }
        prop_assert_eq!(&lf.label, &expect);
        // boxes hold every cell of their robot
        for (k, &l) in lf.label.iter().enumerate() {
            if l >= 0 {
                let b = lf.boxes[l as usize];
                let (r, c) = ((k / w) as u32, (k % w) as u32);
                prop_assert!(b.r0 <= r && r <= b.r1 && b.c0 <= c && c <= b.c1);
            }
        }
    }
}

/// Grids wider and taller than the CPU's pruning blocks (256 cells), crowded enough that most
/// tiles have several candidates and are labelled by quarters: the labels are the brute-force
/// ones and every box is exactly the bounding box of its robot's cells.
#[test]
fn labels_equal_brute_force_on_large_crowded_grids() {
    // robots on a lattice of cell centres 10 cells apart (the centres midway between two or
    // four of them are exactly equidistant), numbered against the lattice's order, so that the
    // ties go through the quarters and the block pass
    let (w, h) = (330, 290);
    let lattice: Vec<[f64; 2]> = (0..29)
        .flat_map(|i| (0..33).map(move |j| [325.5 - (10 * j) as f64, (10 * i) as f64 + 5.5]))
        .collect();
    let grid = Grid::new(w, h);
    let lf = labels_of(&grid, &lattice);
    let mut expect = brute_force_labels(&grid, &lattice);
    for (i, hc) in homes_of(&grid, &lattice).into_iter().enumerate() {
        expect[hc as usize] = i as i32;
    }
    assert!(lf.label == expect, "lattice: labels differ");
    for (seed, w, h, n) in [(5u64, 610, 300, 700), (6, 300, 530, 40), (7, 520, 520, 1)] {
        let sc = random_scenario(seed, w, h, n, 0.15);
        let lf = labels_of(&sc.grid, &sc.robots);
        let mut expect = brute_force_labels(&sc.grid, &sc.robots);
        for (i, hc) in homes_of(&sc.grid, &sc.robots).into_iter().enumerate() {
            expect[hc as usize] = i as i32;
        }
        assert!(lf.label == expect, "seed {seed}: labels differ");
        let mut boxes = vec![podsearch::voronoi::CellBox::EMPTY; n];
        for (k, &l) in expect.iter().enumerate() {
            if l >= 0 {
                boxes[l as usize].add((k / w) as u32, (k % w) as u32);
            }
        }
        assert_eq!(lf.boxes, boxes, "seed {seed}");
    }
}

#[test]
fn exact_ties_go_to_the_lowest_index() {
    let grid = Grid::new(11, 3);
    // cell column 5 (centre 5.5) is exactly between x = 2.5 and x = 8.5
    let lf = labels_of(&grid, &[[8.5, 1.5], [2.5, 1.5]]);
    assert_eq!(lf.label[grid.index(1, 5)], 0);
    let lf = labels_of(&grid, &[[2.5, 1.5], [8.5, 1.5]]);
    assert_eq!(lf.label[grid.index(1, 5)], 0);
    assert_eq!(lf.label[grid.index(1, 6)], 1);
}

/// One field reused robot after robot (boxes of every size, in both orders, early-stopped and
/// whole searches, with and without dead marks) holds what a fresh field computes: the
/// values, the outcome and the dead marks.
#[test]
fn a_reused_field_equals_a_fresh_one() {
    for seed in [3u64, 4] {
        let (w, h) = (70, 50);
        let sc = random_scenario(seed, w, h, 9, 0.2);
        let lf = labels_of(&sc.grid, &sc.robots);
        let homes = homes_of(&sc.grid, &sc.robots);
        let n = sc.robots.len();
        let mut reused = NavField::default();
        for round in 0..4 {
            let order: Vec<usize> = match round % 2 {
                0 => (0..n).collect(),
                _ => (0..n).rev().collect(),
            };
            for i in order {
                let cells: Vec<usize> = (0..lf.label.len())
                    .filter(|&k| lf.label[k] == i as i32)
                    .collect();
                let cell = cells[(round * 131 + i * 17) % cells.len()];
                let goal = (cell % w, cell / w);
                let home = homes[i] as usize;
                let stop = match round {
                    3 => Stop::Never,
                    _ => Stop::Robot(home / w, home % w),
                };
                let mut fresh = NavField::default();
                for f in [&mut reused, &mut fresh] {
                    f.prepare(&lf, i, lf.boxes[i]);
                    if round == 2 {
                        f.search(goal, stop);
                        f.mark_dead();
                    }
                }
                let (a, b) = (reused.search(goal, stop), fresh.search(goal, stop));
                assert_eq!(a, b, "seed {seed} round {round} robot {i}");
                assert_eq!(reused.to_grid(w, h), fresh.to_grid(w, h), "robot {i}");
                let bx = lf.boxes[i];
                for row in bx.r0 as usize..=bx.r1 as usize + 1 {
                    for col in bx.c0 as usize..=bx.c1 as usize + 1 {
                        let dead = (reused.is_dead(col, row), fresh.is_dead(col, row));
                        assert_eq!(dead.0, dead.1, "robot {i}: vertex ({col}, {row})");
                    }
                }
            }
        }
    }
}

/// Fields for every robot, to a goal at a corner of a random cell of its region.
fn fields_for(sc: &Scenario, lf: &LabelField, pick: u64) -> Vec<(usize, NavField)> {
    let w = sc.grid.width;
    let mut out = Vec::new();
    for i in 0..sc.robots.len() {
        let cells: Vec<usize> = (0..lf.label.len())
            .filter(|&k| lf.label[k] == i as i32)
            .collect();
        let cell = cells[(pick as usize * 7919 + i * 31) % cells.len()];
        let goal = (cell % w, cell / w);
        let mut f = NavField::default();
        f.prepare(lf, i, lf.boxes[i]);
        f.search(goal, Stop::Never);
        out.push((i, f));
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn navigation_values_equal_plain_bfs_and_have_one_minimum(seed in 0u64..10_000, w in 2usize..70, h in 2usize..70, n in 1usize..12) {
        let sc = random_scenario(seed, w, h, n.min(w * h / 4).max(1), 0.3);
        let lf = labels_of(&sc.grid, &sc.robots);
        for (i, f) in fields_for(&sc, &lf, seed) {
            let expect = brute_force_bfs(&lf.label, w, h, i as i32, f.goal);
            let got = f.to_grid(w, h);
            prop_assert_eq!(&got, &expect);
            // the goal is the only local minimum: every other reached vertex has a lower neighbour
            let vw = w + 1;
            for r in 0..=h {
                for c in 0..=w {
                    let v = got[r * vw + c];
                    if !v.is_finite() || (c, r) == f.goal { continue; }
                    let nbs = [(c.wrapping_sub(1), r), (c + 1, r), (c, r.wrapping_sub(1)), (c, r + 1)];
                    let lower = nbs.iter().any(|&(nc, nr)| nc <= w && nr <= h && got[nr * vw + nc] == v - 1.0);
                    prop_assert!(lower, "vertex ({}, {}) value {} has no lower neighbour", c, r, v);
                }
            }
        }
    }

    #[test]
    fn descent_from_any_point_reaches_the_goal_inside_the_region(seed in 0u64..10_000, w in 3usize..50, h in 3usize..50, n in 1usize..8) {
        let sc = random_scenario(seed, w, h, n.min(w * h / 4).max(1), 0.3);
        let lf = labels_of(&sc.grid, &sc.robots);
        let params = ControlParams { u_max: 1.0, dt: 0.5, max_steps: 1, goal_tolerance: 0.0 };
        for (i, f) in fields_for(&sc, &lf, seed) {
            // start points: random points of cells whose four corners are reached
            for k in 0..20u64 {
                let (a, b) = ((seed * 13 + k * 7) % 97, (seed * 5 + k * 11) % 89);
                let cells: Vec<usize> = (0..lf.label.len())
                    .filter(|&q| lf.label[q] == i as i32)
                    .filter(|&q| {
                        let (r, c) = (q / w, q % w);
                        [(c, r), (c + 1, r), (c, r + 1), (c + 1, r + 1)].iter().all(|&(vc, vr)| f.value(vc, vr).is_some())
                    })
                    .collect();
                if cells.is_empty() { continue; }
                let q = cells[(a as usize * 131 + b as usize) % cells.len()];
                let p0 = [(q % w) as f64 + a as f64 / 97.0, (q / w) as f64 + b as f64 / 89.0];
                let (ox, oy) = (f.c0 as f64, f.r0 as f64);
                let goal = [f.goal.0 as f64 - ox, f.goal.1 as f64 - oy];
                let mut p = [p0[0] - ox, p0[1] - oy];
                let d0 = f.interpolate(p0[0], p0[1]).unwrap();
                let mut last = d0;
                let mut track = Vec::new();
                for _ in 0..20_000 {
                    track.clear();
                    p = control::step(&f, p, goal, &params, &mut track);
                    for v in &track {
                        let g = [v[0] + ox, v[1] + oy];
                        prop_assert!(in_closed_region(&lf.label, w, h, i as i32, g), "segment end left D_{} at {:?}", i, g);
                    }
                    let g = [p[0] + ox, p[1] + oy];
                    prop_assert!(in_closed_region(&lf.label, w, h, i as i32, g), "left D_{} at {:?}", i, g);
                    let fv = f.interpolate(g[0], g[1]).unwrap();
                    prop_assert!(fv <= last + 1e-9, "f rose from {} to {} at {:?}", last, fv, g);
                    last = fv;
                    if ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2)).sqrt() < 1e-3 { break; }
                }
                let d = ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2)).sqrt();
                prop_assert!(d < 1e-3, "robot {} from {:?} stopped {} from the goal {:?}", i, p0, d, f.goal);
            }
        }
    }
}

#[test]
fn robots_never_enter_obstacles_nor_leave_their_cells() {
    for (seed, w, h, n) in [(1u64, 60, 50, 12), (2, 40, 40, 30), (3, 90, 30, 5)] {
        let sc = random_scenario(seed, w, h, n, 0.35);
        let mut sim = Simulation::new(&sc).unwrap();
        for _ in 0..15 {
            sim.step().unwrap();
            let labels = sim.labels().label.clone();
            for (i, (path, track)) in sim.paths().iter().zip(sim.tracks()).enumerate() {
                for p in path.iter().chain(track) {
                    assert!(
                        in_closed_region(&labels, w, h, i as i32, *p),
                        "robot {i} at {p:?} outside D_{i}"
                    );
                    // inside a free cell's closed square, never strictly inside an obstacle
                    let (c, r) = (p[0].floor() as usize, p[1].floor() as usize);
                    let strictly_inside = p[0] > p[0].floor() && p[1] > p[1].floor();
                    if strictly_inside && c < w && r < h {
                        assert!(
                            sc.grid.is_free(r, c),
                            "robot {i} inside obstacle cell ({r}, {c})"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn same_seed_same_result_other_seed_other_result() {
    let run = |seed: u64| {
        let mut sc = random_scenario(11, 50, 40, 6, 0.2);
        sc.params.seed = seed;
        let mut sim = Simulation::new(&sc).unwrap();
        sim.run(12, |_| {}).unwrap();
        let pos: Vec<_> = sim
            .history()
            .iter()
            .flat_map(|h| h.robots.iter().map(|r| r.end))
            .collect();
        (sim.pod().unwrap(), pos)
    };
    let (a, pa) = run(5);
    let (b, pb) = run(5);
    assert_eq!(a, b);
    assert_eq!(pa, pb);
    let (c, pc) = run(6);
    assert!(a != c || pa != pc);
}

fn paper() -> Scenario {
    Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"))
        .unwrap()
}

#[test]
fn paper_scenario_detects_more_every_iteration_and_starts_at_high_pod() {
    let sc = paper();
    assert_eq!(sc.params.samples, 390);
    assert_eq!(sc.params.iterations, 75);
    let mut sim = Simulation::new(&sc).unwrap();
    sim.step().unwrap();
    // first goals: the goal vertex is a corner of the chosen cell; the chosen cells lie in the
    // top decile of the POD values of the robot's region.
    let labels = sim.labels().label.clone();
    for (i, g) in sim.goals().iter().enumerate() {
        let g = g.expect("a goal");
        let mut vals: Vec<f32> = (0..labels.len())
            .filter(|&k| labels[k] == i as i32)
            .map(|k| sc.pod[k])
            .collect();
        vals.sort_by(|a, b| b.total_cmp(a));
        let top_decile = vals[vals.len() / 10];
        let w = sc.grid.width;
        let best_corner_cell = [(0, 0), (0, 1), (1, 0), (1, 1)]
            .iter()
            .filter_map(|&(dr, dc): &(usize, usize)| {
                let (r, c) = (g.1.checked_sub(dr)?, g.0.checked_sub(dc)?);
                (r < sc.grid.height && c < w && labels[r * w + c] == i as i32)
                    .then(|| sc.pod[r * w + c])
            })
            .fold(0f32, f32::max);
        assert!(
            best_corner_cell >= top_decile,
            "robot {i}: goal POD {best_corner_cell} below top decile {top_decile}"
        );
    }
    let mut last = sim.history()[0].detected_fraction;
    assert!(last > 0.0);
    for _ in 1..sc.params.iterations {
        let f = sim.step().unwrap().detected_fraction;
        assert!(f > last, "detected fraction did not rise: {last} -> {f}");
        last = f;
    }
}

#[test]
fn a_removed_robot_leaves_no_gap() {
    let sc = random_scenario(21, 40, 30, 6, 0.15);
    let mut sim = Simulation::new(&sc).unwrap();
    sim.step().unwrap();
    sim.remove_robot(2).unwrap();
    sim.step().unwrap();
    let ids: Vec<u32> = sim.robots().iter().map(|r| r.id).collect();
    assert_eq!(ids, vec![0, 1, 3, 4, 5]);
    let lf = sim.labels();
    let expect = brute_force_labels(&sc.grid, &sc.robots); // sizes only
    for (k, &l) in lf.label.iter().enumerate() {
        assert_eq!(
            l < 0,
            expect[k] < 0,
            "free cells are all labelled, obstacles never"
        );
        assert!(l < 5);
    }
    assert!(matches!(sim.remove_robot(2), Err(Error::Usage(_))));
}

#[test]
fn onboard_planner_agrees_with_the_simulation() {
    let sc = random_scenario(8, 45, 35, 7, 0.2);
    let mut sim = Simulation::new(&sc).unwrap();
    sim.step().unwrap();
    sim.step().unwrap();
    // plan iteration 2 from each robot's own view and compare with the simulation's step
    let pod = sim.pod().unwrap();
    let views: Vec<podsearch::sim::RobotView> = sim
        .robots()
        .iter()
        .map(podsearch::sim::RobotView::from)
        .collect();
    let plans: Vec<_> = views
        .iter()
        .map(|me| podsearch::plan_robot(&sc.grid, &pod, &sc.params, 2, *me, &views).unwrap())
        .collect();
    sim.step().unwrap();
    for (i, p) in plans.iter().enumerate() {
        assert_eq!(p.goal, sim.goals()[i], "robot {i}");
        let own: Vec<bool> = sim.labels().label.iter().map(|&l| l == i as i32).collect();
        assert_eq!(p.own_cells, own);
    }
}

#[test]
fn real_maps_read_as_their_files_say() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/maps");
    let g = podsearch::scenario::maps::read_movingai(&dir.join("den312d.map")).unwrap();
    let text = std::fs::read_to_string(dir.join("den312d.map")).unwrap();
    let rows: Vec<&str> = text.lines().skip(4).collect();
    assert_eq!((g.width, g.height), (rows[0].len(), rows.len()));
    let free = rows
        .iter()
        .flat_map(|r| r.bytes())
        .filter(|b| matches!(b, b'.' | b'G' | b'S'))
        .count();
    assert_eq!(g.free_cells(), free);
    let (g, info) =
        podsearch::scenario::maps::read_ros(&dir.join("ros/warehouse.yaml"), false).unwrap();
    assert_eq!((g.width, g.height), (1006, 1674));
    assert_eq!(info.resolution, 0.03);
    let w = info.to_world(g.height, 10.0, 20.0);
    let back = info.to_grid(g.height, w[0], w[1]);
    assert!((back[0] - 10.0).abs() < 1e-9 && (back[1] - 20.0).abs() < 1e-9);
}

#[test]
fn shipped_real_map_scenario_runs() {
    let sc =
        Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/room-64.toml"))
            .unwrap();
    let mut sim = Simulation::new(&sc).unwrap();
    sim.run(10, |_| {}).unwrap();
    let h = sim.history();
    assert!(h
        .windows(2)
        .all(|p| p[1].detected_fraction >= p[0].detected_fraction));
    assert!(h.last().unwrap().detected_fraction > 0.01);
}

#[test]
fn never_unreached_inside_the_robot_cell() {
    // the early-stopped search always knows the robot's own cell
    let sc = random_scenario(4, 64, 64, 16, 0.25);
    let mut sim = Simulation::new(&sc).unwrap();
    for _ in 0..5 {
        let homes: Vec<u32> = sim.robots().iter().map(|r| r.home).collect();
        sim.step().unwrap();
        for (i, f) in sim.navigation_fields().iter().enumerate() {
            if sim.goals()[i].is_none() {
                continue;
            }
            let (r, c) = (homes[i] as usize / 64, homes[i] as usize % 64);
            for (vc, vr) in [(c, r), (c + 1, r), (c, r + 1), (c + 1, r + 1)] {
                assert!(f.value(vc, vr).is_some_and(|v| v != UNREACHED));
            }
        }
    }
}

#[test]
fn batched_sampling_equals_one_sample_at_a_time() {
    use podsearch::sampling::{draw_sample, draw_samples, SampleParams};
    let sc = random_scenario(31, 120, 90, 9, 0.3);
    let lf = labels_of(&sc.grid, &sc.robots);
    for attempts in [1u32, 3, 64] {
        let p = SampleParams {
            seed: 99,
            iteration: 4,
            samples: 390,
            attempts,
        };
        for i in 0..sc.robots.len() {
            let mut batch = Vec::new();
            draw_samples(
                &lf.label,
                sc.grid.width,
                lf.boxes[i],
                i as u32,
                100 + i as u32,
                &p,
                &sc.pod,
                &mut batch,
            );
            let single: Vec<_> = (0..390)
                .map(|s| {
                    draw_sample(
                        &lf.label,
                        sc.grid.width,
                        lf.boxes[i],
                        i as u32,
                        100 + i as u32,
                        s,
                        &p,
                        &sc.pod,
                    )
                })
                .collect();
            assert_eq!(batch, single);
        }
    }
}

#[test]
fn top_k_is_the_sorted_prefix() {
    use podsearch::sampling::{order_key, top_k, Sample};
    let mut rng_state = 12345u64;
    let mut next = || {
        rng_state = rng_state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (rng_state >> 40) as u32
    };
    for n in [0usize, 1, 5, 390, 1000] {
        let samples: Vec<Sample> = (0..n)
            .map(|_| {
                if next() % 5 == 0 {
                    Sample::VOID
                } else {
                    Sample {
                        key: 1 + next() % 50,
                        cell: next(),
                    }
                }
            })
            .collect();
        let mut all: Vec<u64> = samples
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.is_void())
            .map(|(i, s)| order_key(s.key, i as u32))
            .collect();
        all.sort();
        for k in [1usize, 3, 16, 32, 33, 2000] {
            let mut got = Vec::new();
            top_k(&samples, k, &mut got);
            let expect: Vec<u32> = all.iter().take(k).map(|&x| x as u32).collect();
            assert_eq!(got, expect, "n {n} k {k}");
        }
    }
}

#[test]
fn philox_eight_lanes_equal_single_calls() {
    use podsearch::rng::{philox4x32_10_x8, seed_key};
    for seed in [0u64, 1, 0xdead_beef_0123_4567, u64::MAX] {
        let key = seed_key(seed);
        let lane = |l: u32| {
            [
                l.wrapping_mul(0x9E37_79B9),
                u32::MAX - l,
                0x8000_0000 ^ (l * 31),
                seed as u32 ^ l,
            ]
        };
        let mut ctr: [[u32; 8]; 4] =
            std::array::from_fn(|w| std::array::from_fn(|l| lane(l as u32)[w]));
        let input = ctr;
        philox4x32_10_x8(&mut ctr, key);
        for l in 0..8 {
            let one = philox4x32_10([input[0][l], input[1][l], input[2][l], input[3][l]], key);
            assert_eq!(
                [ctr[0][l], ctr[1][l], ctr[2][l], ctr[3][l]],
                one,
                "seed {seed} lane {l}"
            );
        }
    }
}

#[test]
fn placement_draws_through_the_rand_face_of_philox() {
    use podsearch::rng::{below, philox4x32_10, seed_key, stream, PhiloxRng};
    use rand::RngCore;
    // the stream is word 0 of philox([j, lane, 0, stream]) for j = 0, 1, ...
    let mut rng = PhiloxRng::new(42, stream::PLACEMENT, 3);
    for j in 0..100u32 {
        let want = philox4x32_10([j, 3, 0, stream::PLACEMENT], seed_key(42))[0];
        assert_eq!(rng.next_u32(), want);
    }
    // random placement is that stream, mapped to cells, first free distinct cells kept
    let mut grid = Grid::new(37, 23);
    for i in (0..grid.cells()).step_by(3) {
        grid.blocked[i] = true;
    }
    let got = podsearch::scenario::random_positions(&grid, 50, 9).unwrap();
    let mut want = Vec::new();
    let mut used = std::collections::HashSet::new();
    let mut j = 0u32;
    while want.len() < 50 {
        let r = philox4x32_10([j, 0, 0, stream::PLACEMENT], seed_key(9))[0];
        j += 1;
        let cell = below(r, grid.cells() as u32) as usize;
        if !grid.blocked[cell] && used.insert(cell) {
            want.push([(cell % 37) as f64 + 0.5, (cell / 37) as f64 + 0.5]);
        }
    }
    assert_eq!(got, want);
}
