//! `podsearch swarm` (feature `zenoh`): one agent process per robot over Zenoh on localhost.
//! Perfect links give the centralized run byte for byte; lossy, short, slow, line-of-sight
//! links give the one-process decentralized run (`run --decentralized`) byte for byte, the
//! agents' own maps included; an agent killed with SIGKILL is noticed by its silence, the
//! others take its region over and the swarm ends with exit 0 naming it; garbage published
//! on the swarm's keys is dropped.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_podsearch"))
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A random obstacle map (polygons, Gaussian map, random robots) from `seed`.
fn random_scenario(dir: &Path, seed: u64, robots: usize) -> PathBuf {
    let p = dir.join(format!("random-{seed}.toml"));
    std::fs::write(
        &p,
        podsearch::scenario::synthetic_toml(36, robots, seed, 14),
    )
    .unwrap();
    p
}

fn swarm(sc: &Path, out: &Path, extra: &[&str]) -> Output {
    let o = bin()
        .args([
            "swarm",
            sc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .arg("--no-figures")
        .args(extra)
        .output()
        .unwrap();
    ok(&o, "swarm");
    o
}

fn run(sc: &Path, out: &Path, extra: &[&str]) {
    let o = bin()
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--backend", "cpu", "--no-figures", "--no-animate"])
        .args(extra)
        .output()
        .unwrap();
    ok(&o, "run");
}

fn same(a: &Path, b: &Path, file: &str) {
    let (x, y) = (std::fs::read(a.join(file)), std::fs::read(b.join(file)));
    let (x, y) = (x.unwrap_or_else(|e| panic!("{file}: {e}")), y.unwrap());
    assert!(
        x == y,
        "{file} differs between {} and {}",
        a.display(),
        b.display()
    );
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

fn records(p: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn perfect_links_give_the_centralized_run_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let paper = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let random = random_scenario(dir.path(), 7, 5);
    for (k, (sc, strategy)) in [
        (&paper, "voronoi-mc"),
        (&random, "lloyd"),
        (&random, "voronoi-rate"),
    ]
    .into_iter()
    .enumerate()
    {
        let (s, c) = (
            dir.path().join(format!("s{k}")),
            dir.path().join(format!("c{k}")),
        );
        let extra = ["--iterations", "12", "--strategy", strategy];
        swarm(sc, &s, &extra);
        run(sc, &c, &extra);
        same(&s, &c, "final_pod.npy");
        same(&s, &c, "trajectories.csv");
        let m = json(&s.join("metrics.json"));
        let robots = m["robots"].as_u64().unwrap();
        assert_eq!(m["comm"]["agents"], robots, "{strategy}");
        assert_eq!(m["comm"]["agents_equal_to_world"], robots, "{strategy}");
        assert_eq!(m["comm"]["settled"], true);
        assert_eq!(m["iterations_done"], 12);
        // every agent wrote its own map, equal to the world's
        for id in 0..robots {
            let a = std::fs::read(s.join(format!("agents/robot-{id}/final_pod.npy"))).unwrap();
            assert_eq!(a, std::fs::read(s.join("final_pod.npy")).unwrap());
        }
    }
}

#[test]
fn lossy_links_give_the_one_process_decentralized_run_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let plain = random_scenario(dir.path(), 11, 6);
    // the line-of-sight variant also has a scheduled partition
    let cut = dir.path().join("cut.toml");
    let text = std::fs::read_to_string(&plain).unwrap();
    std::fs::write(
        &cut,
        format!("{text}\n[[comm_cuts]]\nstart = 8.0\nend = 30.0\nrobots = [0, 2, 4]\n"),
    )
    .unwrap();
    let links = [
        "--loss",
        "0.3",
        "--comm-range",
        "18",
        "--latency",
        "1.5",
        "--comm-timeout",
        "12",
    ];
    for (k, sight) in [false, true].into_iter().enumerate() {
        let mut extra: Vec<&str> = links.to_vec();
        let sc = if sight {
            extra.push("--line-of-sight");
            &cut
        } else {
            &plain
        };
        let (s, d) = (
            dir.path().join(format!("s{k}")),
            dir.path().join(format!("d{k}")),
        );
        swarm(sc, &s, &extra);
        let mut one = extra.clone();
        one.push("--decentralized");
        run(sc, &d, &one);
        same(&s, &d, "final_pod.npy");
        same(&s, &d, "trajectories.csv");
        let (ms, md) = (json(&s.join("metrics.json")), json(&d.join("metrics.json")));
        assert_eq!(ms["comm"], md["comm"], "message totals and settle rounds");
        assert!(
            ms["comm"]["totals"]["lost"].as_u64().unwrap() > 0,
            "some messages lost"
        );
        assert!(ms["comm"]["totals"]["messages"].as_u64().unwrap() > 0);
        let (rs, rd) = (records(&s), records(&d));
        assert_eq!(rs.len(), rd.len());
        for (a, b) in rs.iter().zip(&rd) {
            assert_eq!(a["comm"], b["comm"], "iteration {}", a["iteration"]);
            assert_eq!(a["robots"], b["robots"], "iteration {}", a["iteration"]);
        }
        for id in 0..6 {
            same(&s, &d, &format!("agents/robot-{id}/final_pod.npy"));
        }
    }
}

/// Three robots; robot 1 is slow (u_max 0.25), so the disc it may have reached when it went
/// silent stays small, and the heavier of the two hot spots lies in its region.
const SLOW: &str = r#"
name = "slow-robot"
[grid]
width = 30
height = 30
[pod]
gaussians = [{ x = 21.0, y = 21.0, sigma = 3.0, weight = 1.0 }, { x = 5.0, y = 5.0, sigma = 2.0, weight = 0.3 }]
floor = 0.001
[robots]
positions = [[4.5, 4.5], [27.5, 27.5], [27.5, 4.5]]
u_max = [1.0, 0.25, 1.0]
[search]
beta = 0.2
sensing_radius = 1.5
u_max = 1.0
samples = 200
iterations = 30
seed = 3
sensing = "swept"
"#;

#[test]
fn a_killed_agent_is_noticed_and_its_region_taken_over() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("slow.toml");
    std::fs::write(&sc, SLOW).unwrap();
    let out = dir.path().join("s");
    let timeout = 8.0;
    let o = swarm(
        &sc,
        &out,
        &[
            "--kill",
            "1@2",
            "--comm-timeout",
            "8",
            "--heartbeat-timeout",
            "1",
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("lost robot 1 at iteration"), "{stdout}");
    let recs = records(&out);
    assert_eq!(recs.len(), 30, "the search went on to the end");
    // SIGKILL lands before or after the agent's report of iteration 2
    let gone = recs
        .iter()
        .position(|r| r["failed"].as_array().unwrap().iter().any(|x| x == 1))
        .expect("robot 1 recorded as failed");
    // (the agents may be an iteration or two ahead of the world that kills)
    assert!((2..=6).contains(&gone), "killed at 2, gone from {gone}");
    for r in &recs[gone..] {
        assert!(r["robots"].as_array().unwrap().iter().all(|x| x["id"] != 1));
    }
    assert!(
        recs[gone..]
            .iter()
            .any(|r| r["comm"]["taken_for_failed"] == 1),
        "the others take robot 1 for failed after comm_timeout"
    );
    // its region when it went: the cells nearer its last position than any other robot's;
    // outside the disc it may have reached before it was taken for failed (u_max 0.25 times
    // comm_timeout), a survivor drives in
    let e = ends(&out);
    let at = |it: usize, id: u32| {
        e.iter()
            .find(|x| x.0 == it as u32 && x.1 == id)
            .map(|x| x.2)
    };
    let k = gone - 1;
    let p1 = at(k, 1).expect("robot 1 before the kill");
    let others: Vec<[f64; 2]> = [0, 2].iter().filter_map(|&id| at(k, id)).collect();
    let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let in_its_region =
        |p: [f64; 2]| others.iter().all(|&q| d(p, p1) < d(p, q)) && d(p, p1) > 0.25 * timeout + 1.0;
    let steps = steps(&out);
    let entered = steps
        .iter()
        .any(|&(it, id, p)| it as usize > gone && id != 1 && in_its_region(p));
    assert!(
        entered,
        "no survivor ever went into robot 1's former region"
    );
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["comm"]["agents"], 2);
    assert_eq!(m["comm"]["settled"], true);
    assert!(!out.join("agents/robot-1").exists());
    for id in [0, 2] {
        assert!(out
            .join(format!("agents/robot-{id}/final_pod.npy"))
            .is_file());
    }
}

/// Every (iteration, robot, position) row of `trajectories.csv`.
fn steps(dir: &Path) -> Vec<(u32, u32, [f64; 2])> {
    let text = std::fs::read_to_string(dir.join("trajectories.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let p = [f[3].parse().unwrap(), f[4].parse().unwrap()];
            (f[0].parse().unwrap(), f[2].parse().unwrap(), p)
        })
        .collect()
}

/// Each robot's position at the end of every iteration.
fn ends(dir: &Path) -> Vec<(u32, u32, [f64; 2])> {
    let mut last: std::collections::BTreeMap<(u32, u32), [f64; 2]> = Default::default();
    for (it, robot, p) in steps(dir) {
        last.insert((it, robot), p);
    }
    last.into_iter().map(|((i, r), p)| (i, r, p)).collect()
}

/// A stranger floods the swarm's keys from as soon as the swarm's router accepts it (most
/// often before the agents subscribe) until the run ends (junk under robots' keys, hellos and
/// ends with bytes, robots that do not exist, settle rounds far ahead): the run completes with
/// every agent equal to the world. (Junk under robot 2's packet key once counted as its hello:
/// the swarm started before robot 2's agent subscribed, and that agent never saw the start.)
#[test]
fn garbage_on_the_swarm_keys_is_dropped() {
    use podsearch::cli::swarm::bus::{Endpoints, From, Inbox};
    let dir = tempfile::tempdir().unwrap();
    let sc = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = dir.path().join("s");
    let mut child = bin()
        .args([
            "swarm",
            sc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args([
            "--no-figures",
            "--iterations",
            "25",
            "--port",
            &port.to_string(),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // a stranger on the swarm's router: the scenario's digest, but bytes of its own
    let loaded = podsearch::Scenario::load(&sc).unwrap();
    let mut decentral = loaded.clone();
    decentral
        .set("iterations", podsearch::params::Value::UInt(25))
        .unwrap();
    decentral
        .set(
            "coordination",
            podsearch::params::Value::Text("decentralized"),
        )
        .unwrap();
    let digest = podsearch::agent::scenario_digest(&decentral);
    let ends = Endpoints {
        mode: "client",
        listen: vec![],
        connect: vec![format!("tcp/127.0.0.1:{port}")],
    };
    let mut opened = None;
    for _ in 0..100 {
        if let Ok(i) = Inbox::open(
            &ends,
            digest,
            4,
            From::Observer,
            std::time::Duration::from_secs(5),
        ) {
            opened = Some(i);
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let stranger = opened.expect("the swarm's router");
    let mut state = 0x9E37_79B9u32;
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() && start.elapsed().as_secs() < 120 {
        for t in 0..25 {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let junk: Vec<u8> = (0..(state % 300))
                .map(|k| (state >> (k % 24)) as u8)
                .collect();
            let _ = stranger.put(&format!("robot/9/packet/{t}"), junk.clone());
            let _ = stranger.put(&format!("robot/0/report/{}", t + 1000), junk.clone());
            let _ = stranger.put(&format!("robot/2/packet/{t}"), junk.clone());
            let _ = stranger.put("robot/x/hello", junk);
            // a hello with bytes is no hello: it must not make robot 1 look alive
            let _ = stranger.put("robot/1/hello", vec![1; 1 + (state % 7) as usize]);
            // the swarm's words with bytes, and rounds far ahead: none may crowd out or
            // replace the real settle round and end
            let _ = stranger.put("swarm/end", vec![2; 1 + (state % 5) as usize]);
            let _ = stranger.put(&format!("swarm/round/{}", t + 1000), Vec::new());
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let o = child.wait_with_output().unwrap();
    ok(&o, "swarm with a stranger");
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["iterations_done"], 25);
    assert_eq!(
        m["comm"]["agents_equal_to_world"],
        4,
        "{}\n{}",
        m["comm"],
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn an_interrupted_swarm_stops_its_agents_and_keeps_its_records() {
    let dir = tempfile::tempdir().unwrap();
    let sc = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/room-64.toml");
    let out = dir.path().join("s");
    let child = bin()
        .args([
            "swarm",
            sc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--no-figures", "--iterations", "100000"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    let at = || {
        std::fs::read_to_string(out.join("metrics.jsonl"))
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    while at() < 5 {
        assert!(start.elapsed().as_secs() < 120, "the swarm never got going");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(start.elapsed().as_secs() < 60, "it stopped promptly");
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["interrupted"], true);
    let done = m["iterations_done"].as_u64().unwrap();
    assert_eq!(
        records(&out).len() as u64,
        done,
        "every iteration done is recorded"
    );
    assert!(
        !out.join("checkpoint.bin").exists(),
        "no checkpoint of a swarm"
    );
    // no agent process is left behind
    let ps = Command::new("ps").args(["-eo", "args"]).output().unwrap();
    let mine = out.join("run.json");
    let left = String::from_utf8_lossy(&ps.stdout)
        .lines()
        .filter(|l| l.contains(mine.to_str().unwrap()))
        .count();
    assert_eq!(left, 0, "agent processes still running");
}
