//! Decentralized runs (`search.coordination = "decentralized"`, `podsearch::agent`): perfect
//! links give the one-process run bit for bit; over short, slow and lossy links no two robots
//! are ever in one cell and every agent's map is exactly the map of the records it holds; the
//! merge is a set union; hostile bytes are dropped. On every backend (the world's).

mod common;

use podsearch::agent::wire::{self, Packet, Record};
use podsearch::agent::{scenario_digest, Agent};
use podsearch::grid::to_fixed;
use podsearch::params::Value;
use podsearch::scenario::{Failure, Scenario};
use podsearch::strategy::BuiltIn;
use podsearch::Simulation;
use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use std::collections::{HashMap, HashSet};

fn decentralized(mut sc: Scenario, links: &[(&str, f64)]) -> Scenario {
    sc.set("coordination", Value::Text("decentralized"))
        .unwrap();
    for &(k, v) in links {
        sc.set(k, Value::Float(v)).unwrap();
    }
    sc
}

/// The records without their wall-clock seconds and message counts, as JSON.
fn history_json(sim: &Simulation) -> Vec<serde_json::Value> {
    sim.history()
        .iter()
        .map(|r| {
            let mut v = serde_json::to_value(r).unwrap();
            let o = v.as_object_mut().unwrap();
            o.remove("seconds");
            o.remove("comm");
            v
        })
        .collect()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The map of `records` by brute force: the prior, then iteration by iteration every record's
/// cells decayed by its robot's beta (groups of equal beta in increasing order).
fn map_of(sc: &Scenario, records: &[Record]) -> Vec<f32> {
    let (w, h) = (sc.grid.width, sc.grid.height);
    let mut by_seq: std::collections::BTreeMap<u32, Vec<&Record>> = Default::default();
    for r in records {
        by_seq.entry(r.seq).or_default().push(r);
    }
    let mut pod = sc.pod.clone();
    for rs in by_seq.values() {
        let robots: Vec<(Vec<[i32; 2]>, u32, f32)> = rs
            .iter()
            .map(|r| {
                let p = sc.robot_params(r.robot as usize);
                let pts = r.points.iter().map(|&q| to_fixed(q)).collect();
                (
                    pts,
                    podsearch::sensing::radius2_fixed(p.sensing_radius),
                    p.beta as f32,
                )
            })
            .collect();
        pod = common::brute_force_sensing(w, h, &pod, &robots);
    }
    pod
}

#[test]
fn perfect_links_give_the_one_process_run_bit_for_bit() {
    let strategies = [
        BuiltIn::VoronoiMc,
        BuiltIn::VoronoiArgmax,
        BuiltIn::VoronoiRate,
        BuiltIn::Lloyd,
    ];
    for (name, make) in common::backends("decentralized") {
        for (k, strategy) in strategies.into_iter().enumerate() {
            let seed = 40 + k as u64;
            let mut sc = common::random_scenario(seed, 28, 24, 5 + k, 0.12);
            if k == 1 {
                sc.set("sensing", Value::Text("at_goal")).unwrap();
            }
            if k == 2 {
                // two classes of robot: two beta groups
                sc.set(
                    "beta",
                    Value::PerRobot(&[0.2, 0.5, 0.2, 0.5, 0.2, 0.5, 0.2]),
                )
                .unwrap();
            }
            let mut central = Simulation::with_backend(&sc, make()).unwrap();
            central.set_strategy(strategy).unwrap();
            central.run(8, |_| {}).unwrap();
            let dsc = decentralized(sc.clone(), &[]);
            let mut dec = Simulation::with_backend(&dsc, make()).unwrap();
            dec.set_strategy(strategy).unwrap();
            dec.run(8, |_| {}).unwrap();
            let what = format!("{name}, {strategy}");
            assert_eq!(
                history_json(&central),
                history_json(&dec),
                "{what}: records"
            );
            let world = dec.pod().unwrap();
            assert_eq!(bits(&central.pod().unwrap()), bits(&world), "{what}: map");
            let c = dec.history().last().unwrap().comm.unwrap();
            let n = sc.robots.len() as u64;
            assert_eq!(c.messages, n * (n - 1), "{what}: one packet per pair");
            assert_eq!((c.lost, c.rejected, c.frozen), (0, 0, 0), "{what}");
            let (_, complete) = dec.settle_agents(50).unwrap();
            assert!(complete, "{what}: every agent holds every record");
            for id in 0..sc.robots.len() as u32 {
                let m = dec.agent_map(id).unwrap().unwrap();
                assert_eq!(bits(&m), bits(&world), "{what}: agent {id}'s map");
            }
        }
    }
}

/// Cells (row-major) of a one-robot label field (label 0).
fn region_cells(labels: &podsearch::voronoi::LabelField) -> HashSet<usize> {
    (0..labels.label.len())
        .filter(|&c| labels.label[c] == 0)
        .collect()
}

/// Runs `sc` checking, every iteration, that the agents' safe regions are pairwise disjoint and
/// that every robot's path stays inside its own (so no two robots are ever in one cell);
/// returns the simulation.
fn run_checking_regions(sc: &Scenario, make: &common::Factory, iterations: usize) -> Simulation {
    let (w, h) = (sc.grid.width, sc.grid.height);
    let mut sim = Simulation::with_backend(sc, make()).unwrap();
    for it in 0..iterations {
        sim.step().unwrap();
        let mut owner: HashMap<usize, u32> = HashMap::new();
        let mut regions = HashMap::new();
        for a in sim.agents().iter().flatten() {
            let cells = region_cells(a.region());
            for &c in &cells {
                if let Some(o) = owner.insert(c, a.id()) {
                    panic!(
                        "iteration {it}: cell {c} in the regions of robots {o} and {}",
                        a.id()
                    );
                }
            }
            regions.insert(a.id(), cells);
        }
        for (r, path) in sim.robots().iter().zip(sim.paths()) {
            for &p in path {
                let inside = common::squares(w, h, p)
                    .iter()
                    .any(|c| regions[&r.id].contains(c));
                assert!(
                    inside,
                    "iteration {it}: robot {} at {p:?} outside its region",
                    r.id
                );
            }
        }
    }
    sim
}

#[test]
fn lossy_short_slow_links_keep_robots_apart_and_maps_exact() {
    for (name, make) in common::backends("decentralized") {
        for seed in 0..3u64 {
            let sc = common::random_scenario(70 + seed, 32, 28, 6 + 3 * seed as usize, 0.15);
            let timeout = if seed == 1 { 6.0 } else { f64::INFINITY };
            let links = [
                ("comm_range", 9.0 + 3.0 * seed as f64),
                ("comm_latency", [0.0, 0.5, 2.0][seed as usize]),
                ("comm_loss", 0.3),
                ("comm_timeout", timeout),
            ];
            let mut dsc = decentralized(sc.clone(), &links);
            if seed == 2 {
                dsc.set("comm_model", Value::Text("sight")).unwrap();
            }
            let mut sim = run_checking_regions(&dsc, &make, 12);
            let c = sim.comm_totals().unwrap();
            assert!(
                c.lost > 0 && c.delivered > 0,
                "{name}: links carried and lost"
            );
            sim.settle_agents(400).unwrap();
            let world = sim.pod().unwrap();
            let ids: Vec<u32> = sim.robots().iter().map(|r| r.id).collect();
            for id in ids {
                let a = sim.agents()[id as usize].as_ref().unwrap();
                let held: Vec<Record> = a.records().cloned().collect();
                let expected = map_of(&dsc, &held);
                let complete = held.len() == 12 * dsc.robots.len();
                let m = sim.agent_map(id).unwrap().unwrap();
                assert_eq!(
                    bits(&m),
                    bits(&expected),
                    "{name}, seed {seed}: agent {id}'s map"
                );
                if complete {
                    assert_eq!(bits(&m), bits(&world), "{name}, seed {seed}: agent {id}");
                }
            }
        }
    }
}

#[test]
fn a_failed_robot_is_noticed_and_its_cell_shared_out() {
    let mut sc = common::random_scenario(5, 30, 30, 5, 0.0);
    sc.failures = vec![Failure {
        robot: 2,
        iteration: 2,
    }];
    // short drives (two time units an iteration), so that a silent robot's disc stays small
    sc.set("max_control_steps", Value::Int(4)).unwrap();
    let dsc = decentralized(sc, &[("comm_timeout", 3.0)]);
    let mut sim =
        Simulation::with_backend(&dsc, Box::new(podsearch::backend::CpuBackend::new())).unwrap();
    let covered = |sim: &Simulation| -> usize {
        sim.agents()
            .iter()
            .flatten()
            .filter(|a| a.id() != 2)
            .map(|a| region_cells(a.region()).len())
            .sum()
    };
    sim.run(2, |_| {}).unwrap();
    let before = covered(&sim);
    let mut noticed = false;
    for _ in 0..12 {
        sim.step().unwrap();
        let all = sim
            .agents()
            .iter()
            .flatten()
            .all(|a| a.known()[2].dead_since.is_some());
        noticed |= all;
    }
    assert!(
        noticed,
        "every agent takes robot 2 for failed after the timeout"
    );
    assert!(
        covered(&sim) > before,
        "the others' regions grow into the failed robot's cell"
    );
    let free = dsc.grid.free_cells();
    assert!(covered(&sim) <= free);
}

fn record(rng: &mut impl Rng, robot: u32, seq: u32, w: f64, h: f64) -> Record {
    let n = rng.random_range(1..5);
    Record {
        robot,
        seq,
        time: seq as f64 + 1.0,
        points: (0..n)
            .map(|_| [rng.random_range(0.0..w), rng.random_range(0.0..h)])
            .collect(),
    }
}

#[test]
fn merging_records_is_a_set_union() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    for case in 0..6 {
        let mut sc = common::random_scenario(100 + case, 20, 16, 4, 0.1);
        if case % 2 == 1 {
            sc.set("beta", Value::PerRobot(&[0.3, 0.6, 0.3, 0.9]))
                .unwrap();
        }
        let (w, h) = (sc.grid.width as f64, sc.grid.height as f64);
        let records: Vec<Record> = (0..5)
            .flat_map(|s| (0..4).map(move |r| (r, s)))
            .map(|(r, s)| record(&mut rng, r, s, w, h))
            .collect();
        let expected = map_of(&sc, &records);
        let map_after = |order: &[Record]| {
            let mut a = Agent::new(&sc, 0, BuiltIn::VoronoiMc).unwrap();
            for (i, r) in order.iter().enumerate() {
                a.insert(r.clone());
                if i % 3 == 0 {
                    a.map().unwrap(); // applied in between: later records arrive late
                }
            }
            a.map().unwrap()
        };
        for _ in 0..4 {
            // any order, with duplicates
            let mut order = records.clone();
            order.extend(records.choose_multiple(&mut rng, 7).cloned());
            order.shuffle(&mut rng);
            assert_eq!(bits(&map_after(&order)), bits(&expected), "case {case}");
        }
        // (A u B) u C = A u (B u C), through packets
        let (a, rest) = records.split_at(6);
        let (b, c) = rest.split_at(7);
        let packet = |rs: &[Record]| Packet {
            scenario: scenario_digest(&sc),
            sender: 1,
            time: 10.0,
            states: Vec::new(),
            digest: Vec::new(),
            records: rs.to_vec(),
        };
        let mut left = Agent::new(&sc, 0, BuiltIn::VoronoiMc).unwrap();
        let ab: Vec<Record> = a.iter().chain(b).cloned().collect();
        left.merge(packet(&ab));
        left.merge(packet(c));
        let mut right = Agent::new(&sc, 0, BuiltIn::VoronoiMc).unwrap();
        let bc: Vec<Record> = b.iter().chain(c).cloned().collect();
        right.merge(packet(a));
        right.merge(packet(&bc));
        right.merge(packet(&bc)); // idempotent
        assert_eq!(bits(&left.map().unwrap()), bits(&right.map().unwrap()));
        assert_eq!(bits(&left.map().unwrap()), bits(&expected));
    }
}

#[test]
fn hostile_messages_are_dropped_never_trusted() {
    let sc = decentralized(
        common::random_scenario(3, 24, 20, 4, 0.1),
        &[("comm_loss", 0.2)],
    );
    let mut sim = Simulation::new(&sc).unwrap();
    sim.run(3, |_| {}).unwrap();
    let mut a = Agent::new(&sc, 1, BuiltIn::VoronoiMc).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(4);
    let (w, h) = (sc.grid.width as f64, sc.grid.height as f64);
    let good = Packet {
        scenario: scenario_digest(&sc),
        sender: 0,
        time: 2.0,
        states: Vec::new(),
        digest: vec![1, 0, 0, 0],
        records: vec![record(&mut rng, 0, 0, w, h)],
    };
    let bytes = wire::encode(&good);
    assert_eq!(a.receive(&bytes), Ok(()));
    let mut other = good.clone();
    other.scenario ^= 1;
    assert!(matches!(
        a.receive(&wire::encode(&other)),
        Err(wire::WireError::Scenario(_))
    ));
    let mut version = bytes.clone();
    version[4] = 9;
    assert!(matches!(
        a.receive(&version),
        Err(wire::WireError::Version(9))
    ));
    let mut robot = good.clone();
    robot.sender = 99;
    assert!(matches!(
        a.receive(&wire::encode(&robot)),
        Err(wire::WireError::Robot(99))
    ));
    let mut far = good.clone();
    far.records[0].points[0] = [w + 5.0, 1.0];
    assert!(a.receive(&wire::encode(&far)).is_err());
    let huge = vec![0u8; wire::MAX_PACKET + 1];
    assert!(matches!(
        a.receive(&huge),
        Err(wire::WireError::TooLarge(_))
    ));
    for cut in 0..bytes.len() {
        assert!(a.receive(&bytes[..cut]).is_err(), "cut at {cut}");
    }
    // random bytes and random bit flips of a good packet: an error or a valid packet, never a
    // panic; the agent still plans inside its own region afterwards
    for _ in 0..3000 {
        let mut b = if rng.random_bool(0.5) {
            bytes.clone()
        } else {
            (0..rng.random_range(0..200))
                .map(|_| rng.random())
                .collect()
        };
        for _ in 0..rng.random_range(1..4) {
            if !b.is_empty() {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
        }
        let _ = a.receive(&b);
    }
    assert!(a.rejected() > 1500, "{} of 3000 rejected", a.rejected());
    let me = sim.robots()[1];
    let plan = a.plan(sim.time(), sim.iteration(), me).unwrap();
    if let Some(c) = plan.choice {
        assert_eq!(
            a.region().label[c.cell as usize],
            0,
            "its goal is in its own region"
        );
    }
}

#[test]
fn decentralized_refuses_what_it_does_not_run() {
    let sc = decentralized(common::random_scenario(1, 16, 16, 3, 0.0), &[]);
    let mut async_sc = sc.clone();
    async_sc.set("execution", Value::Text("async")).unwrap();
    let e = Simulation::new(&async_sc).err().unwrap().to_string();
    assert!(e.contains("synchronous"), "{e}");
    let mut sim = Simulation::new(&sc).unwrap();
    let e = sim.set_strategy(BuiltIn::Greedy).unwrap_err().to_string();
    assert!(e.contains("greedy") && e.contains("voronoi-mc"), "{e}");
    assert!(sim.checkpoint().is_err());
    assert!(sim.drive().is_err());
}

#[test]
fn a_scheduled_cut_stops_messages_across_it_until_it_heals() {
    use podsearch::params::CommCut;
    for (name, make) in common::backends("decentralized cut") {
        let sc = common::random_scenario(90, 32, 28, 5, 0.15);
        let mut dsc = decentralized(sc, &[("comm_latency", 0.5)]);
        let (start, end) = (10.0, 40.0);
        dsc.comm_cuts = vec![CommCut {
            start,
            end,
            robots: vec![0, 1],
        }];
        dsc.validate().unwrap();
        let side = |id: u32| id <= 1;
        let mut sim = run_checking_regions(&dsc, &make, 0);
        let mut during = 0;
        while sim.time() < end + 20.0 {
            sim.step().unwrap();
            let now = sim.time();
            if now >= end {
                continue;
            }
            during += (now > start) as u32;
            for a in sim.agents().iter().flatten() {
                for r in a.records() {
                    assert!(
                        side(r.robot) == side(a.id()) || r.time < start,
                        "{name}: at {now} agent {} holds robot {}'s record of time {} across the cut",
                        a.id(),
                        r.robot,
                        r.time
                    );
                }
            }
        }
        assert!(during >= 2, "{name}: iterations inside the cut");
        let (_, settled) = sim.settle_agents(400).unwrap();
        assert!(
            settled,
            "{name}: after the cut healed every agent holds every record"
        );
        let world = bits(&sim.pod().unwrap());
        for id in 0..5 {
            let m = sim.agent_map(id).unwrap().unwrap();
            assert_eq!(bits(&m), world, "{name}: agent {id}'s map");
        }
    }
    // a cut that ends before it starts is refused, naming the field
    let mut sc = decentralized(common::random_scenario(91, 16, 16, 3, 0.1), &[]);
    sc.comm_cuts = vec![CommCut {
        start: 5.0,
        end: 2.0,
        robots: vec![0],
    }];
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("comm_cuts[0].end"), "{e}");
    sc.comm_cuts[0].end = 9.0;
    sc.comm_cuts[0].robots = vec![7];
    let e = sc.validate().unwrap_err().to_string();
    assert!(
        e.contains("comm_cuts[0].robots") && e.contains("robot 7"),
        "{e}"
    );
}
