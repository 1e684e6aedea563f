//! Properties over random maps, robots and parameters (proptest): the labels partition the
//! free cells, no robot ever leaves its own `D_i` or enters an obstacle, the POD mass never
//! increases, and removing robots mid-run keeps all of it so.

mod common;
use common::*;
use podsearch::scenario::{Failure, SensingMode, TeamParams};
use podsearch::Simulation;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn runs_keep_every_invariant(
        seed in 0u64..100_000,
        w in 4usize..60,
        h in 4usize..60,
        n in 1usize..10,
        density in 0.0f64..0.35,
        beta in 0.05f64..1.0,
        radius in 0.2f64..4.0,
        dt in 0.1f64..1.5,
        steps in 0u32..30,
        at_goal in any::<bool>(),
        fail_at in 0u32..8,
        hetero in any::<bool>(),
    ) {
        let free_needed = n + 2;
        let mut sc = random_scenario(seed, w, h, 1, density);
        if sc.grid.free_cells() < free_needed {
            return Ok(());
        }
        sc = random_scenario(seed, w, h, n.min(sc.grid.free_cells() / 2).max(1), density);
        let n = sc.robots.len();
        sc.params.beta = beta;
        sc.params.sensing_radius = radius;
        sc.params.dt = dt;
        sc.params.max_control_steps = steps;
        sc.params.sensing = if at_goal { SensingMode::AtGoal } else { SensingMode::Swept };
        if hetero {
            sc.team = TeamParams {
                beta: Some((0..n).map(|i| [0.2, 0.5, 0.9][i % 3]).collect()),
                sensing_radius: Some((0..n).map(|i| 0.3 + i as f64 * 0.4).collect()),
                u_max: Some((0..n).map(|i| 0.5 + (i % 4) as f64 * 0.5).collect()),
            };
        }
        if n > 1 {
            sc.failures = vec![Failure { robot: (seed % n as u64) as u32, iteration: fail_at }];
        }
        let mut sim = Simulation::new(&sc).unwrap();
        let mut mass = sim.mass();
        for it in 0..8 {
            let rec = sim.step().unwrap().clone();
            let labels = &sim.labels().label;
            let k = sim.robots().len() as i32;
            // the labels partition the free cells among the active robots
            for (c, &l) in labels.iter().enumerate() {
                if sc.grid.blocked[c] {
                    prop_assert_eq!(l, -1);
                } else {
                    prop_assert!((0..k).contains(&l), "free cell {} labelled {}", c, l);
                }
            }
            // every vertex of every robot's exact path is in its own closed region and never
            // strictly inside an obstacle
            for (i, track) in sim.tracks().iter().enumerate() {
                for p in track {
                    prop_assert!(in_closed_region(labels, w, h, i as i32, *p), "it {} robot {} left D_i at {:?}", it, i, p);
                    let (c, r) = (p[0].floor(), p[1].floor());
                    if p[0] > c && p[1] > r && (c as usize) < w && (r as usize) < h {
                        prop_assert!(!sc.grid.blocked[r as usize * w + c as usize]);
                    }
                }
            }
            // the mass never increases
            prop_assert!(rec.mass <= mass, "it {}: mass rose {} -> {}", it, mass, rec.mass);
            prop_assert!(rec.detected_fraction.is_finite());
            mass = rec.mass;
        }
    }
}
