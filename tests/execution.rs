//! Asynchronous execution (`search.execution = "async"`): robots replan the moment their
//! drive ends. Checked against the synchronous iteration and against the paper's Proposition 1
//! (no two robots in one cell, none leaves its region), on every backend.

mod common;

use podsearch::grid::Grid;
use podsearch::params::Value;
use podsearch::scenario::{Failure, Scenario};
use podsearch::{Execution, Simulation};
use std::collections::{HashMap, HashSet};

fn asynchronous(mut sc: Scenario) -> Scenario {
    sc.set("execution", Value::Text("async")).unwrap();
    sc
}

/// The cells (row-major) of `region` whose closed squares hold `p`.
fn holding(region: &HashSet<usize>, w: usize, h: usize, p: [f64; 2]) -> Vec<usize> {
    let mut cells = common::squares(w, h, p);
    cells.retain(|c| region.contains(c));
    cells
}

/// Records the records without their wall-clock seconds, as JSON.
fn history_json(sim: &Simulation) -> Vec<serde_json::Value> {
    sim.history()
        .iter()
        .map(|r| {
            let mut v = serde_json::to_value(r).unwrap();
            v.as_object_mut().unwrap().remove("seconds");
            v
        })
        .collect()
}

/// Runs `sc` for `iterations` iterations, checking at every control step that every robot is
/// inside the region it planned its drive in (the partition of the iteration it planned in:
/// its label there) and that no two robots stand in one cell of their regions.
fn check_proposition_1(
    sc: &Scenario,
    backend: Box<dyn podsearch::backend::Backend>,
    strategy: podsearch::strategy::BuiltIn,
    iterations: usize,
) {
    let (w, h) = (sc.grid.width, sc.grid.height);
    let mut sim = Simulation::with_backend(sc, backend).unwrap();
    sim.set_strategy(strategy).unwrap();
    let mut regions: HashMap<u32, HashSet<usize>> = HashMap::new();
    let mut partial = false;
    for it in 0..iterations {
        // who plans in this step: every robot without a drive in progress
        let planning: HashMap<u32, bool> = match sim.hops() {
            [] => sim.robots().iter().map(|r| (r.id, true)).collect(),
            hops => sim
                .robots()
                .iter()
                .zip(hops)
                .map(|(r, h)| (r.id, h.is_none()))
                .collect(),
        };
        partial |= planning.values().any(|&p| p) && planning.values().any(|&p| !p);
        sim.step().unwrap();
        let ids: Vec<u32> = sim.robots().iter().map(|r| r.id).collect();
        // the robots that planned now: their region is the strategy's region of this plan
        for (i, &id) in ids.iter().enumerate() {
            if planning[&id] {
                let (labels, me) = sim.region(i);
                let cells = (0..w * h)
                    .filter(|&c| labels.label[c] == me as i32)
                    .collect();
                regions.insert(id, cells);
            }
        }
        // the drives in progress never need the same cell of their regions, now or later, nor
        // the cell a robot whose drive ended stands in
        let mut needed: HashMap<usize, u32> = HashMap::new();
        let standing = sim
            .robots()
            .iter()
            .zip(sim.hops())
            .filter(|(_, h)| h.is_none());
        let standing: Vec<(u32, Vec<[f64; 2]>)> =
            standing.map(|(r, _)| (r.id, vec![r.position])).collect();
        let moving = sim
            .hops()
            .iter()
            .flatten()
            .map(|h| (h.id, h.track[h.at()..].to_vec()));
        for (id, track) in moving.chain(standing) {
            let mut points = track.to_vec();
            points.extend(
                track
                    .windows(2)
                    .map(|s| [(s[0][0] + s[1][0]) / 2.0, (s[0][1] + s[1][1]) / 2.0]),
            );
            for p in points {
                for c in holding(&regions[&id], w, h, p) {
                    if let Some(other) = needed.insert(c, id) {
                        assert_eq!(
                            other, id,
                            "iteration {it}: robots {other} and {id} both need cell {c}"
                        );
                    }
                }
            }
        }
        let paths = sim.paths();
        let steps = paths[0].len();
        assert!(paths.iter().all(|p| p.len() == steps), "one clock for all");
        for k in 0..steps {
            let mut taken: HashMap<usize, u32> = HashMap::new();
            for (path, &id) in paths.iter().zip(&ids) {
                let p = path[k];
                let cells = holding(&regions[&id], w, h, p);
                assert!(
                    !cells.is_empty(),
                    "iteration {it}, step {k}: robot {id} at {p:?} left the region it planned in"
                );
                for c in cells {
                    if let Some(other) = taken.insert(c, id) {
                        assert_eq!(
                            other, id,
                            "iteration {it}, step {k}: robots {other} and {id} both in cell {c}"
                        );
                    }
                }
            }
        }
    }
    assert!(partial, "some robots planned while others drove on");
}

#[test]
fn async_robots_never_share_a_cell_nor_leave_their_region() {
    use podsearch::strategy::BuiltIn;
    for (name, make) in common::backends("execution") {
        for seed in 0..6u64 {
            let n = 3 + 3 * seed as usize;
            let mut sc = asynchronous(common::random_scenario(seed, 44, 36, n, 0.15));
            // fast and slow robots (a fast one overtakes a slow one's drive), and failures
            sc.team.u_max = Some((0..n).map(|i| [0.25, 2.0, 1.0][i % 3]).collect());
            sc.failures = vec![
                Failure {
                    robot: 1,
                    iteration: 7,
                },
                Failure {
                    robot: n as u32 - 1,
                    iteration: 19,
                },
            ];
            sc.params.max_control_steps = [0, 40, 7][seed as usize % 3];
            let partition = ["euclidean", "geodesic"][seed as usize % 2];
            sc.set("partition", Value::Text(partition)).unwrap();
            for strategy in [
                BuiltIn::VoronoiMc,
                BuiltIn::VoronoiArgmax,
                BuiltIn::VoronoiRate,
                BuiltIn::Lloyd,
                BuiltIn::Lawnmower,
            ] {
                eprintln!("{name}: seed {seed}, {partition}, {strategy}");
                check_proposition_1(&sc, make(), strategy, 40);
            }
        }
    }
}

/// A corridor where a fast robot, replanning, is nearer a slow robot's goal than the slow
/// robot is: without the reservation of the slow robot's drive it would take that goal.
#[test]
fn a_fast_robot_does_not_take_the_cells_of_a_slow_robots_drive() {
    let w = 40;
    let mut grid = Grid::new(w, 3);
    for c in 0..w {
        grid.blocked[c] = true;
        grid.blocked[2 * w + c] = true;
    }
    let mut pod = vec![0.0f32; 3 * w];
    for c in 0..w {
        let peak = |x: f64, s: f64| (-(c as f64 + 0.5 - x).powi(2) / (2.0 * s * s)).exp();
        pod[w + c] = (peak(10.5, 1.0) + 0.6 * peak(12.5, 0.6) + 0.01) as f32;
    }
    let params = podsearch::SearchParams {
        iterations: 30,
        ..Default::default()
    };
    let mut sc = asynchronous(Scenario::new(
        grid,
        pod,
        vec![[1.5, 1.5], [20.5, 1.5]],
        params,
    ));
    sc.team.u_max = Some(vec![0.25, 2.0]);
    sc.params.max_control_steps = 0; // the slow robot's drive goes all the way
    for (name, make) in common::backends("execution") {
        eprintln!("{name}: corridor");
        check_proposition_1(&sc, make(), podsearch::strategy::BuiltIn::VoronoiArgmax, 30);
    }
}

#[test]
fn async_runs_are_deterministic_and_the_same_on_every_backend() {
    let mut sc = asynchronous(common::random_scenario(11, 36, 28, 5, 0.12));
    // moving targets: the map advances by each event's time
    sc.motion = Some(podsearch::motion::MotionModel::uniform([0.15, -0.1], 0.05));
    sc.failures = vec![Failure {
        robot: 2,
        iteration: 9,
    }];
    sc.params.sensing = podsearch::scenario::SensingMode::Swept;
    let mut reference: Option<Vec<serde_json::Value>> = None;
    for (name, make) in common::backends("execution") {
        let mut runs = Vec::new();
        for _ in 0..2 {
            let mut sim = Simulation::with_backend(&sc, make()).unwrap();
            sim.hide_targets(20).unwrap();
            sim.run(40, |_| {}).unwrap();
            runs.push((history_json(&sim), sim.pod().unwrap()));
        }
        assert_eq!(runs[0], runs[1], "{name}: two runs differ");
        match &reference {
            None => reference = Some(runs[0].0.clone()),
            Some(r) => assert_eq!(r, &runs[0].0, "{name} differs from the CPU"),
        }
    }
}

#[test]
fn async_with_one_robot_is_sync_with_one_robot() {
    for seed in 0..4u64 {
        let sync = common::random_scenario(seed + 20, 30, 30, 1, 0.1);
        let a = asynchronous(sync.clone());
        let mut s1 = Simulation::new(&sync).unwrap();
        let mut s2 = Simulation::new(&a).unwrap();
        s1.run(25, |_| {}).unwrap();
        s2.run(25, |_| {}).unwrap();
        assert_eq!(history_json(&s1), history_json(&s2), "seed {seed}");
        assert_eq!(s1.pod().unwrap(), s2.pod().unwrap());
        assert_eq!(s2.params().execution, Execution::Async);
    }
}

#[test]
fn a_resumed_async_run_is_the_uninterrupted_run() {
    use podsearch::strategy::BuiltIn;
    let mut sc = asynchronous(common::random_scenario(5, 34, 30, 4, 0.12));
    sc.failures = vec![Failure {
        robot: 1,
        iteration: 14,
    }];
    for (name, make) in common::backends("execution") {
        for strategy in [
            BuiltIn::VoronoiMc,
            BuiltIn::VoronoiRate,
            BuiltIn::Lawnmower,
            BuiltIn::Ergodic,
        ] {
            let start = |b| {
                let mut sim = Simulation::with_backend(&sc, b).unwrap();
                sim.set_strategy(strategy).unwrap();
                sim.hide_targets(10).unwrap();
                sim
            };
            let mut full = start(make());
            full.run(40, |_| {}).unwrap();
            for at in [3, 17, 29] {
                let mut part = start(make());
                part.run(at, |_| {}).unwrap();
                let ck = part.checkpoint().unwrap();
                assert!(
                    !ck.hops.is_empty(),
                    "a checkpoint mid-run holds hops in progress"
                );
                let mut resumed = Simulation::resume(&sc, make(), &ck).unwrap();
                resumed.run(40 - at, |_| {}).unwrap();
                let mut expect = history_json(&full);
                expect.drain(..at);
                let what = format!("{name}, {strategy}, resumed at {at}");
                assert_eq!(history_json(&resumed), expect, "{what}");
                assert_eq!(resumed.pod().unwrap(), full.pod().unwrap(), "{what}");
            }
        }
    }
    // a checkpoint with drives in progress does not resume a synchronous scenario
    let mut sim = Simulation::new(&sc).unwrap();
    sim.run(5, |_| {}).unwrap();
    let ck = sim.checkpoint().unwrap();
    let mut sync = sc.clone();
    sync.set("execution", Value::Text("sync")).unwrap();
    let e = Simulation::resume(&sync, Box::new(podsearch::backend::CpuBackend::new()), &ck)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("asynchronous") && e.contains("search.execution"),
        "{e}"
    );
}

#[test]
fn async_keeps_every_robot_busy_and_sync_does_not() {
    // four robots, goals of very different lengths: in sync they wait for the slowest
    let mut grid = Grid::new(30, 30);
    for r in 10..20 {
        grid.blocked[r * 30 + 15] = true;
    }
    let sc = common::random_scenario(3, 30, 30, 4, 0.0);
    let sc = Scenario::new(
        grid.clone(),
        podsearch::scenario::gaussian_pod(&grid, &[], 1.0),
        sc.robots.clone(),
        sc.params.clone(),
    );
    let util = |sc: &Scenario| {
        let mut sim = Simulation::new(sc).unwrap();
        sim.run(60, |_| {}).unwrap();
        let busy: f64 = sim
            .history()
            .iter()
            .flat_map(|r| &r.robots)
            .map(|r| r.busy)
            .sum();
        let total: f64 = sim
            .history()
            .iter()
            .map(|r| r.time * r.robots.len() as f64)
            .sum();
        // the overhead is the drive's time beyond its length at full speed: never negative
        for r in sim.history().iter().flat_map(|r| &r.robots) {
            if let Some(o) = r.overhead {
                assert!(o >= -1e-9, "overhead {o}");
            }
        }
        busy / total
    };
    let (s, a) = (util(&sc), util(&asynchronous(sc.clone())));
    assert!(a > 0.999, "async utilisation {a}");
    assert!(s < a, "sync {s} async {a}");
}

#[test]
fn observe_and_drive_are_refused_in_async_execution() {
    let sc = asynchronous(common::random_scenario(1, 20, 20, 2, 0.1));
    let mut sim = Simulation::new(&sc).unwrap();
    let e = sim.drive().unwrap_err().to_string();
    assert!(e.contains("asynchronous") && e.contains("step()"), "{e}");
    let e = sim.observe(&[vec![], vec![]]).unwrap_err().to_string();
    assert!(e.contains("asynchronous"), "{e}");
    sim.step().unwrap();
}

/// A map searched down to no mass: the run goes on, and a checkpoint taken after that resumes
/// (the scenario's rule that a map must have mass to search holds for its starting map, not
/// for the checkpoint's) and ends as the uninterrupted run does.
#[test]
fn a_run_searched_down_to_no_mass_resumes_like_the_uninterrupted_one() {
    let mut sc = common::random_scenario(11, 10, 10, 4, 0.0);
    sc.set("beta", Value::Float(1e-9)).unwrap();
    for (name, make) in common::backends("execution") {
        let mut full = Simulation::with_backend(&sc, make()).unwrap();
        full.run(40, |_| {}).unwrap();
        let empty = full
            .history()
            .iter()
            .position(|r| r.mass == 0.0)
            .expect("the map runs out of mass within 40 iterations");
        let at = empty + 2;
        assert!(at < 40, "{name}: room to resume after the mass is gone");
        let mut part = Simulation::with_backend(&sc, make()).unwrap();
        part.run(at, |_| {}).unwrap();
        let ck = part.checkpoint().unwrap();
        assert_eq!(part.history().last().unwrap().mass, 0.0, "{name}");
        let mut resumed = Simulation::resume(&sc, make(), &ck).unwrap();
        resumed.run(40 - at, |_| {}).unwrap();
        let mut expect = history_json(&full);
        expect.drain(..at);
        assert_eq!(history_json(&resumed), expect, "{name}");
        assert_eq!(resumed.pod().unwrap(), full.pod().unwrap(), "{name}");
    }
    // the scenario's own map must still have mass
    let mut bare = sc.clone();
    bare.pod.iter_mut().for_each(|v| *v = 0.0);
    let e = Simulation::new(&bare).err().expect("refused").to_string();
    assert!(e.contains("no probability mass"), "{e}");
}
