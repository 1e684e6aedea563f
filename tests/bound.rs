//! The optimal-search bound holds: on random scenarios (obstacles, both sensing modes, several
//! radii, speeds and control steps, every built-in strategy) no run ever detects more than
//! `detected_bound` at the same time, and no run makes more looks than `looks(t)`. The looks a
//! run counts are checked against a brute force over its recorded paths.

mod common;

use podsearch::bound::SearchBound;
use podsearch::scenario::SensingMode;
use podsearch::strategy::BuiltIn;
use podsearch::Simulation;

#[test]
fn no_strategy_beats_the_bound_nor_makes_more_looks() {
    let mut checked = 0;
    for case in 0..24u64 {
        let mut sc = common::random_scenario(100 + case, 24, 20, 2 + (case % 3) as usize, 0.15);
        sc.params.sensing = if case % 2 == 0 {
            SensingMode::Swept
        } else {
            SensingMode::AtGoal
        };
        sc.params.sensing_radius = [0.5, 1.0, 1.5, 2.5][(case / 2 % 4) as usize];
        sc.params.dt = [0.25, 0.5, 1.0][(case % 3) as usize];
        sc.params.u_max = [1.0, 0.7, 2.0][(case / 3 % 3) as usize];
        sc.params.samples = 40;
        sc.params.max_control_steps = [0, 4, 40][(case / 5 % 3) as usize];
        if case % 4 == 3 {
            // a mixed team: the bound takes the smallest beta
            let n = sc.robots.len();
            sc.team.beta = Some((0..n).map(|i| 0.1 + 0.3 * i as f64).collect());
        }
        let bound = SearchBound::of(&sc).expect("no motion model");
        let strategy = BuiltIn::ALL[case as usize % BuiltIn::ALL.len()];
        let mut sim = Simulation::new(&sc).unwrap();
        sim.set_strategy(strategy).unwrap();
        for _ in 0..12 {
            let rec = sim.step().unwrap().clone();
            let t = rec.cumulative_time;
            let (looks, detected) = bound.at(t);
            assert!(
                rec.cumulative_looks <= looks,
                "case {case} ({strategy}): {} looks by t = {t}, bound {looks}",
                rec.cumulative_looks
            );
            assert!(
                rec.detected_fraction <= detected + 1e-6,
                "case {case} ({strategy}): detected {} at t = {t}, bound {detected}",
                rec.detected_fraction
            );
            // the run's own looks, allocated at best, detect at least what the run did
            let best = bound.detected(rec.cumulative_looks);
            assert!(
                rec.detected_fraction <= best + 1e-6,
                "case {case}: {} > {best}",
                rec.detected_fraction
            );
            assert!(rec.time >= sc.params.dt, "an iteration lasts at least dt");
            checked += 1;
        }
    }
    assert_eq!(checked, 24 * 12);
}

#[test]
fn looks_are_the_free_cells_each_robot_sensed() {
    // at-goal sensing: each robot's looks are the free cells whose centres lie within R of
    // where it stopped (brute force over the grid)
    let mut sc = common::random_scenario(7, 20, 16, 3, 0.2);
    sc.params.sensing = SensingMode::AtGoal;
    sc.params.sensing_radius = 1.5;
    sc.params.samples = 40;
    let mut sim = Simulation::new(&sc).unwrap();
    for _ in 0..6 {
        let rec = sim.step().unwrap().clone();
        let r2 = podsearch::sensing::radius2_fixed(sc.params.sensing_radius) as i64;
        let mut expected = 0u64;
        for robot in &rec.robots {
            let end = podsearch::grid::to_fixed(robot.end);
            for r in 0..sc.grid.height {
                for c in 0..sc.grid.width {
                    let q = podsearch::sensing::centre(r as i32, c as i32);
                    let (dx, dy) = ((q[0] - end[0]) as i64, (q[1] - end[1]) as i64);
                    if dx * dx + dy * dy <= r2 && sc.grid.is_free(r, c) {
                        expected += 1;
                    }
                }
            }
        }
        assert_eq!(rec.looks, expected);
    }
}

#[test]
fn a_moving_map_has_no_bound() {
    let mut sc = common::random_scenario(1, 16, 16, 2, 0.1);
    assert!(SearchBound::of(&sc).is_some());
    sc.motion = Some(podsearch::motion::MotionModel::uniform([0.1, 0.0], 0.0));
    assert!(SearchBound::of(&sc).is_none());
}
