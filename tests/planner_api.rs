//! The plan/observe API for planners that drive their own robots: `step()` is `plan()` +
//! the built-in control law + `observe()`, and observed paths are sensed, reported and
//! validated.

mod common;
use common::*;
use podsearch::scenario::{Failure, SensingMode};
use podsearch::{Scenario, Simulation};
use std::path::Path;

fn paper() -> Scenario {
    Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"))
        .unwrap()
}

#[test]
fn plan_then_observe_the_control_law_paths_equals_step() {
    let mut random = random_scenario(4, 50, 40, 7, 0.25);
    random.failures = vec![Failure {
        robot: 2,
        iteration: 5,
    }];
    for base in [paper(), random] {
        for mode in [SensingMode::Swept, SensingMode::AtGoal] {
            let mut sc = base.clone();
            sc.params.sensing = mode;
            let mut a = Simulation::new(&sc).unwrap();
            let mut b = Simulation::new(&sc).unwrap();
            for it in 0..15 {
                a.step().unwrap();
                let goals = b.plan().unwrap();
                // planning twice is the same plan, and nobody moved
                assert_eq!(b.plan().unwrap(), goals);
                let paths = b.drive().unwrap();
                b.observe(&paths).unwrap();
                let what = format!("{} {mode:?} iteration {it}", sc.name);
                assert_eq!(a.labels().label, b.labels().label, "{what}: labels");
                assert_eq!(a.goals(), b.goals(), "{what}: goals");
                for (g, v) in goals.iter().zip(b.goals()) {
                    assert_eq!(g.map(|g| g.vertex), *v);
                }
                assert_eq!(a.positions(), b.positions(), "{what}: positions");
                let (pa, pb) = (a.pod().unwrap(), b.pod().unwrap());
                assert_eq!(
                    pa.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    pb.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "{what}: map"
                );
                assert_eq!(a.mass().to_bits(), b.mass().to_bits());
                let (ra, rb) = (a.history().last().unwrap(), b.history().last().unwrap());
                assert_eq!(ra.failed, rb.failed);
                for (x, y) in ra.robots.iter().zip(&rb.robots) {
                    assert_eq!(
                        (x.id, x.end, x.goal, x.goal_centre),
                        (y.id, y.end, y.goal, y.goal_centre)
                    );
                    assert!((x.distance - y.distance).abs() < 1e-9);
                    assert!(
                        !y.left_region && !y.in_obstacle,
                        "{what}: control-law path flagged"
                    );
                }
            }
        }
    }
}

#[test]
fn observed_paths_of_an_own_controller_are_sensed_and_reported() {
    let sc = paper();
    let mut sim = Simulation::new(&sc).unwrap();
    let beta = sc.params.beta as f32;
    let w = sc.grid.width;
    for it in 0..20 {
        let goals = sim.plan().unwrap();
        let before = sim.pod().unwrap();
        // a naive controller: straight to the target in ten points, ignoring walls and regions
        let starts = sim.positions();
        let paths: Vec<Vec<[f64; 2]>> = starts
            .iter()
            .zip(&goals)
            .map(|(p, g)| {
                let t = g.map(|g| g.centre).unwrap_or(*p);
                (0..=10)
                    .map(|k| {
                        let f = k as f64 / 10.0;
                        [p[0] + (t[0] - p[0]) * f, p[1] + (t[1] - p[1]) * f]
                    })
                    .collect()
            })
            .collect();
        let rec = sim.observe(&paths).unwrap().clone();
        let after = sim.pod().unwrap();
        for (k, (r, g)) in rec.robots.iter().zip(&goals).enumerate() {
            assert_eq!(
                r.end,
                *paths[k].last().unwrap(),
                "robots move to their paths' ends"
            );
            if let Some(g) = g {
                assert!(r.reached);
                let c = g.cell as usize;
                assert_eq!(g.centre, [(c % w) as f64 + 0.5, (c / w) as f64 + 0.5]);
                // at_goal (the paper scenario): the end point is sensed
                assert!(
                    after[c] <= before[c] * beta,
                    "it {it}: target cell not sensed"
                );
            }
            // the flags agree with a direct check of the vertices
            let labels = &sim.labels().label;
            let left = paths[k]
                .iter()
                .any(|p| !in_closed_region(labels, w, sc.grid.height, k as i32, *p));
            assert_eq!(r.left_region, left, "it {it} robot {k}");
        }
    }
    assert!(
        sim.history().iter().any(|r| r.robots.iter().any(|x| x.left_region || x.in_obstacle)),
        "a straight-line controller should cut through a wall or a neighbour's region at least once"
    );
}

#[test]
fn bad_observations_are_errors_and_change_nothing() {
    let sc = paper();
    let mut sim = Simulation::new(&sc).unwrap();
    sim.plan().unwrap();
    let n = sim.robots().len();
    let good: Vec<Vec<[f64; 2]>> = sim.positions().iter().map(|p| vec![*p]).collect();
    let e = sim.observe(&good[..n - 1]).unwrap_err().to_string();
    assert!(e.contains("3 paths for 4"), "{e}");
    let mut off = good.clone();
    off[2].push([31.0, 5.0]);
    let e = sim.observe(&off).unwrap_err().to_string();
    assert!(
        e.contains("robot 2") && e.contains("leaves the 30 x 30 grid") && e.contains("31"),
        "{e}"
    );
    let mut nan = good.clone();
    nan[1].push([f64::NAN, 1.0]);
    assert!(sim.observe(&nan).is_err());
    assert_eq!(sim.iteration(), 0);
    assert!(
        sim.remove_robot(1).is_err(),
        "no removal between plan and observe"
    );
    // a robot that stays senses where it stands; the iteration then completes
    let rec = sim.observe(&good).unwrap();
    assert_eq!(rec.iteration, 0);
    assert!(rec.robots.iter().all(|r| r.distance == 0.0 && !r.reached));
    assert_eq!(sim.iteration(), 1);
}

/// A 60 x 60 map with a block of cells (10..18) x (35..45) and one robot at (5.5, 50.5).
fn walled() -> Scenario {
    use podsearch::grid::Grid;
    let mut grid = Grid::new(60, 60);
    for r in 35..45 {
        for c in 10..18 {
            grid.blocked[r * 60 + c] = true;
        }
    }
    let pod = podsearch::scenario::gaussian_pod(
        &grid,
        &[podsearch::scenario::Gaussian {
            x: 30.0,
            y: 30.0,
            sigma: 8.0,
            weight: 1.0,
        }],
        0.01,
    );
    let params = podsearch::SearchParams {
        iterations: 3,
        ..Default::default()
    };
    Scenario::new(grid, pod, vec![[5.5, 50.5]], params)
}

#[test]
fn an_observed_segment_through_a_wall_is_flagged_and_one_ending_inside_is_refused() {
    let sc = walled();
    // each segment's own vertices are free: only the crossing tells
    let cases: [(&[[f64; 2]], bool); 4] = [
        (&[[5.5, 50.5], [22.0, 30.0]], true), // straight across the block
        (&[[5.5, 50.5], [10.0, 36.0], [10.0, 44.0]], false), // along its west side
        (&[[5.5, 50.5], [9.0, 46.0], [19.0, 34.0]], true), // diagonally through its corner region
        (&[[5.5, 50.5], [10.0, 45.0], [20.0, 45.0]], false), // touching a corner, then its south side
    ];
    for (path, crosses) in cases {
        let mut sim = Simulation::new(&sc).unwrap();
        sim.plan().unwrap();
        let rec = sim.observe(&[path.to_vec()]).unwrap();
        assert_eq!(rec.robots[0].in_obstacle, crosses, "{path:?}");
    }
    // a path that ends inside the block is refused and nothing changes
    let mut sim = Simulation::new(&sc).unwrap();
    sim.plan().unwrap();
    let before = (sim.positions(), sim.pod().unwrap(), sim.iteration());
    let e = sim
        .observe(&[vec![[5.5, 50.5], [14.5, 40.5]]])
        .unwrap_err()
        .to_string();
    assert!(e.contains("ends inside an obstacle at (14.5, 40.5)"), "{e}");
    assert_eq!(
        (sim.positions(), sim.pod().unwrap(), sim.iteration()),
        before
    );
    // the same iteration can still be finished with a good path
    sim.observe(&[vec![[5.5, 50.5], [6.5, 49.5]]]).unwrap();
}
