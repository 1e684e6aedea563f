//! `podsearch compare` and `podsearch merge` through the CLI: a compare is deterministic, shards
//! merged give the unsharded files byte for byte, every row obeys the invariants and equals
//! what `podsearch run` records for the same seed, the summary equals an independent
//! computation from the rows, an interrupted compare loses only the runs in flight, and bad
//! options and mismatched shards are one-line errors.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The strategies the sweeps of these tests compare. (Until the baselines are implemented
/// only the paper's strategy runs; every test holds for any list.)
const STRATEGIES: &str = "voronoi-mc,greedy,lawnmower";

/// The three files a whole sweep writes.
const RESULTS: [&str; 5] = [
    "compare.csv",
    "summary.csv",
    "summary.md",
    "compare.png",
    "bound.csv",
];

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_podsearch"))
}

fn paper() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml")
}

/// `podsearch compare SCENARIO --out OUT --strategies STRATEGIES --backend cpu EXTRA...`
/// (without `--strategies STRATEGIES` when `extra` has its own).
fn compare(sc: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut cmd = bin();
    cmd.args([
        "compare",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .args(["--backend", "cpu"]);
    if !extra.contains(&"--strategies") {
        cmd.args(["--strategies", STRATEGIES]);
    }
    cmd.args(extra).output().unwrap()
}

fn merge(dirs: &[&Path], out: &Path) -> Output {
    bin()
        .arg("merge")
        .args(dirs)
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap()
}

#[track_caller]
fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "status {:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The error of a command that must fail with status 1 and one line on stderr.
#[track_caller]
fn fails(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.starts_with("error: ") && !err.contains("panicked"),
        "{err}"
    );
    err
}

fn file(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A CSV file as its header and rows of fields.
fn csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = String::from_utf8(file(p)).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// One row of compare.csv, parsed here (not with the library).
#[derive(Clone, Debug)]
struct R {
    strategy: String,
    seed: u64,
    iteration: i64,
    time: f64,
    fraction: f64,
    distance: f64,
    min_sep: f64,
    found: u32,
    looks: u64,
    busy: f64,
    robot_time: f64,
    overhead: f64,
    goals: u64,
}

/// compare.csv's runs, keyed by (position of the strategy in STRATEGIES, seed), rows in file
/// order.
fn runs(p: &Path) -> BTreeMap<(usize, u64), Vec<R>> {
    let (h, rows) = csv(p);
    assert_eq!(
        h.join(","),
        "strategy,seed,iteration,time,detected_fraction,distance,min_separation,targets_found,looks,busy,robot_time,overhead,goals"
    );
    let order: Vec<&str> = STRATEGIES.split(',').collect();
    let mut out: BTreeMap<(usize, u64), Vec<R>> = BTreeMap::new();
    let mut last_key = None;
    for f in rows {
        assert_eq!(f.len(), 13, "{f:?}");
        let r = R {
            strategy: f[0].clone(),
            seed: f[1].parse().unwrap(),
            iteration: f[2].parse().unwrap(),
            time: f[3].parse().unwrap(),
            fraction: f[4].parse().unwrap(),
            distance: f[5].parse().unwrap(),
            min_sep: f[6].parse().unwrap(),
            found: f[7].parse().unwrap(),
            looks: f[8].parse().unwrap(),
            busy: f[9].parse().unwrap(),
            robot_time: f[10].parse().unwrap(),
            overhead: f[11].parse().unwrap(),
            goals: f[12].parse().unwrap(),
        };
        let s = order.iter().position(|&x| x == r.strategy).unwrap();
        let key = (s, r.seed);
        // canonical order: strategy as given, seed ascending, iteration ascending
        if let Some(prev) = last_key {
            assert!(key >= prev, "rows out of order: {key:?} after {prev:?}");
        }
        last_key = Some(key);
        out.entry(key).or_default().push(r);
    }
    out
}

#[test]
fn compare_is_deterministic_and_merged_shards_equal_the_unsharded_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = ["--seeds", "5", "--targets", "8", "--time-budget", "300"];
    let (a, b) = (d.join("a"), d.join("b"));
    let table = ok(&compare(&paper(), &a, &args));
    ok(&compare(
        &paper(),
        &b,
        &[&args[..], &["--jobs", "1"]].concat(),
    ));
    for f in RESULTS {
        assert!(
            file(&a.join(f)) == file(&b.join(f)),
            "{f} differs between two compares"
        );
    }
    // three shards: each writes its slice of the pairs (pair p goes to shard p % 3)
    let shards: Vec<PathBuf> = (0..3).map(|i| d.join(format!("shard-{i}"))).collect();
    let all = runs(&a.join("compare.csv"));
    let keys: Vec<(usize, u64)> = all.keys().copied().collect();
    for (i, s) in shards.iter().enumerate() {
        ok(&compare(
            &paper(),
            s,
            &[&args[..], &["--shard", &format!("{i}/3")]].concat(),
        ));
        assert!(s.join("compare.csv").is_file() && s.join("shard.json").is_file());
        assert!(!s.join("summary.csv").exists() && !s.join("compare.png").exists());
        let mine: Vec<(usize, u64)> = runs(&s.join("compare.csv")).keys().copied().collect();
        let expect: Vec<(usize, u64)> = keys
            .iter()
            .enumerate()
            .filter(|(p, _)| p % 3 == i)
            .map(|(_, &k)| k)
            .collect();
        assert_eq!(mine, expect, "shard {i}/3");
    }
    // merged in any order: the unsharded files, byte for byte, and the same table
    let m = d.join("merged");
    let merged_table = ok(&merge(&[&shards[2], &shards[0], &shards[1]], &m));
    for f in RESULTS {
        assert!(
            file(&a.join(f)) == file(&m.join(f)),
            "{f}: merged shards differ from the unsharded compare"
        );
    }
    let head = |t: &str| {
        t.lines()
            .take_while(|l| !l.starts_with("wrote") && !l.starts_with("merged"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(head(&table), head(&merged_table));
    assert!(table.contains("voronoi-mc"), "{table}");
    // the same command again does nothing new and writes the same bytes
    let again = ok(&compare(&paper(), &a, &args));
    let pairs = 5 * STRATEGIES.split(',').count();
    assert!(
        again.contains(&format!("0 runs now, {pairs} runs from before")),
        "{again}"
    );
    for f in RESULTS {
        assert!(
            file(&a.join(f)) == file(&b.join(f)),
            "{f} differs after a rerun"
        );
    }
    // a shard's rerun likewise
    let before = file(&shards[1].join("compare.csv"));
    ok(&compare(
        &paper(),
        &shards[1],
        &[&args[..], &["--shard", "1/3"]].concat(),
    ));
    assert!(before == file(&shards[1].join("compare.csv")));
}

/// A generated scenario of `robots` robots.
fn generated(dir: &Path, robots: usize) -> PathBuf {
    let p = dir.join(format!("gen-{robots}.toml"));
    let o = bin()
        .args(["generate", "--size", "24", "--robots", &robots.to_string()])
        .args([
            "--seed",
            "3",
            "--iterations",
            "20",
            "--out",
            p.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    ok(&o);
    p
}

#[test]
fn rows_hold_their_invariants_and_equal_what_run_records() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (k, budget) = (20u32, 250.0);
    let out = d.join("c");
    ok(&compare(
        &paper(),
        &out,
        &["--seeds", "3", "--targets", "20", "--time-budget", "250"],
    ));
    let all = runs(&out.join("compare.csv"));
    let n_strategies = STRATEGIES.split(',').count();
    assert_eq!(all.len(), 3 * n_strategies);
    for (&(_, seed), rows) in &all {
        assert!(
            (1..=3).contains(&seed),
            "seeds are the scenario's 1 + k: {seed}"
        );
        let r0 = &rows[0];
        assert_eq!(
            (r0.iteration, r0.time, r0.fraction, r0.distance, r0.found),
            (-1, 0.0, 0.0, 0.0, 0)
        );
        for (i, w) in rows.windows(2).enumerate() {
            let (p, r) = (&w[0], &w[1]);
            assert_eq!(r.iteration, i as i64, "iterations in order");
            assert!(r.time > p.time, "time increases: {r:?}");
            assert!(
                (0.0..=1.0).contains(&r.fraction) && r.fraction >= p.fraction,
                "{r:?}"
            );
            assert!(r.distance >= p.distance, "{r:?}");
            assert!(r.found >= p.found && r.found <= k, "{r:?}");
        }
        // robots of a partition strategy never share a point; greedy ones may
        let partitioned = r0
            .strategy
            .parse::<podsearch::strategy::BuiltIn>()
            .unwrap()
            .is_partitioned();
        for r in rows {
            assert!(r.min_sep.is_finite() && r.min_sep >= 0.0, "{r:?}");
            assert!(!partitioned || r.min_sep > 0.0, "{r:?}");
        }
        // it searched until the budget, and not an iteration longer
        let n = rows.len();
        assert!(rows[n - 1].time >= budget && rows[n - 2].time < budget);
    }
    // the paper strategy's rows are what `run` records with that seed and targets
    let (_, rows) = all.iter().next().unwrap();
    let seed = rows[0].seed;
    assert_eq!(rows[0].strategy, "voronoi-mc");
    let iterations = rows.len() - 1;
    let r = d.join("run");
    let o = bin()
        .args([
            "run",
            paper().to_str().unwrap(),
            "--out",
            r.to_str().unwrap(),
        ])
        .args([
            "--backend",
            "cpu",
            "--no-figures",
            "--seed",
            &seed.to_string(),
        ])
        .args(["--targets", "20", "--iterations", &iterations.to_string()])
        .output()
        .unwrap();
    ok(&o);
    let text = String::from_utf8(file(&r.join("metrics.jsonl"))).unwrap();
    let mut distance = 0.0;
    let (mut busy, mut robot_time, mut overhead, mut goals) = (0.0, 0.0, 0.0, 0u64);
    let dt = 0.5; // the paper scenario's, u_max 1
    let mut steps: BTreeMap<(i64, u64), Vec<[f64; 2]>> = BTreeMap::new();
    let (_, traj) = csv(&r.join("trajectories.csv"));
    for f in &traj {
        let (it, robot): (i64, u64) = (f[0].parse().unwrap(), f[2].parse().unwrap());
        steps
            .entry((it, robot))
            .or_default()
            .push([f[3].parse().unwrap(), f[4].parse().unwrap()]);
    }
    for (line, row) in text.lines().zip(&rows[1..]) {
        let rec: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(rec["iteration"].as_i64().unwrap(), row.iteration);
        assert_eq!(rec["cumulative_time"].as_f64().unwrap(), row.time);
        assert_eq!(rec["detected_fraction"].as_f64().unwrap(), row.fraction);
        assert_eq!(rec["targets_found"].as_u64().unwrap(), row.found as u64);
        distance += rec["robots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["distance"].as_f64().unwrap())
            .sum::<f64>();
        assert_eq!(distance, row.distance, "iteration {}", row.iteration);
        // busy: the control steps of the robots that had a goal; the overhead of each drive:
        // its time beyond its length at u_max = 1 (synchronous: every drive ends in its iteration)
        let robots = rec["robots"].as_array().unwrap();
        robot_time += rec["time"].as_f64().unwrap() * robots.len() as f64;
        for x in robots.iter().filter(|x| !x["goal"].is_null()) {
            let t = x["steps"].as_f64().unwrap() * dt;
            busy += t;
            overhead += t - x["distance"].as_f64().unwrap();
            goals += 1;
        }
        assert!(
            (busy - row.busy).abs() <= 1e-9 * busy.max(1.0),
            "busy {busy} vs {}",
            row.busy
        );
        assert!((robot_time - row.robot_time).abs() <= 1e-9 * robot_time.max(1.0));
        assert!((overhead - row.overhead).abs() <= 1e-9 * overhead.abs().max(1.0));
        assert_eq!(goals, row.goals);
        // the closest two robots at one control step (a robot that arrived holds its place),
        // by brute force over the trajectories
        let paths: Vec<&Vec<[f64; 2]>> = (0..4).map(|i| &steps[&(row.iteration, i)]).collect();
        let most = paths.iter().map(|p| p.len()).max().unwrap();
        let mut best = f64::INFINITY;
        for s in 0..most {
            for i in 0..4 {
                for j in i + 1..4 {
                    let (a, b) = (
                        paths[i][s.min(paths[i].len() - 1)],
                        paths[j][s.min(paths[j].len() - 1)],
                    );
                    best = best.min(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
                }
            }
        }
        assert!(
            (best - row.min_sep).abs() <= 1e-12,
            "iteration {}: min separation {} vs {best}",
            row.iteration,
            row.min_sep
        );
    }
    assert_eq!(text.lines().count(), iterations);
    // one robot: no separation to speak of, written as inf, and no close encounters
    let one = d.join("one");
    ok(&compare(
        &generated(d, 1),
        &one,
        &["--seeds", "2", "--time-budget", "60"],
    ));
    for rows in runs(&one.join("compare.csv")).values() {
        assert!(rows.iter().all(|r| r.min_sep == f64::INFINITY));
    }
    let (h, s) = csv(&one.join("summary.csv"));
    let col = |name: &str| h.iter().position(|x| x == name).unwrap();
    assert_eq!(s[0][col("min_separation_median")], "inf");
    assert_eq!(s[0][col("close_encounters")], "0");
    assert_eq!(s[0][col("target_time_median")], "", "no targets hidden");
}

/// numpy's default percentile: linear interpolation between the order statistics.
fn np_percentile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let h = (v.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    if lo == hi || v[lo] == v[hi] {
        return v[lo];
    }
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

#[track_caller]
fn close(a: f64, b: f64, what: &str) {
    assert!(
        a == b || (a - b).abs() <= 1e-12 * a.abs().max(1.0),
        "{what}: summary says {a}, the rows give {b}"
    );
}

#[test]
fn summary_equals_an_independent_computation_from_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let (k, m, t) = (7usize, 15u32, 400.0);
    let table = ok(&compare(
        &paper(),
        &out,
        &["--seeds", "7", "--targets", "15", "--time-budget", "400"],
    ));
    let all = runs(&out.join("compare.csv"));
    let (h, sums) = csv(&out.join("summary.csv"));
    let names: Vec<&str> = STRATEGIES.split(',').collect();
    assert_eq!(sums.len(), names.len());
    for (si, row) in sums.iter().enumerate() {
        let get = |name: &str| -> &str { &row[h.iter().position(|x| x == name).unwrap()] };
        let num = |name: &str| -> f64 { get(name).parse().unwrap() };
        assert_eq!(get("strategy"), names[si]);
        assert_eq!(num("n_seeds") as usize, k);
        let seeds: Vec<&Vec<R>> = all.range((si, 0)..(si + 1, 0)).map(|(_, v)| v).collect();
        assert_eq!(seeds.len(), k);
        // within the budget
        let rows_in: Vec<Vec<&R>> = seeds
            .iter()
            .map(|r| r.iter().filter(|x| x.time <= t).collect())
            .collect();
        let at = |r: &Vec<&R>, time: f64, f: &dyn Fn(&R) -> f64| {
            r.iter()
                .rev()
                .find(|x| x.time <= time)
                .map_or(0.0, |x| f(x))
        };
        for (pct, name) in [(0.125, "12"), (0.25, "25"), (0.5, "50"), (1.0, "100")] {
            let v: Vec<f64> = rows_in
                .iter()
                .map(|r| at(r, pct * t, &|x| x.fraction))
                .collect();
            for (q, stat) in [(0.5, "median"), (0.1, "p10"), (0.9, "p90")] {
                close(
                    num(&format!("fraction_{name}_{stat}")),
                    np_percentile(&v, q),
                    &format!("fraction_{name}_{stat}"),
                );
            }
        }
        // EDT: the integral of 1 - POS(t) over [0, T], by the midpoint rule on a fine grid
        let edts: Vec<f64> = rows_in
            .iter()
            .map(|r| {
                let n = 200_000;
                (0..n)
                    .map(|i| {
                        (1.0 - at(r, (i as f64 + 0.5) * t / n as f64, &|x| x.fraction)) * t
                            / n as f64
                    })
                    .sum()
            })
            .collect();
        for (q, stat) in [(0.5, "median"), (0.1, "p10"), (0.9, "p90")] {
            let want = np_percentile(&edts, q);
            let got = num(&format!("edt_{stat}"));
            assert!(
                (got - want).abs() <= 1e-2 * want.max(1.0),
                "edt_{stat}: {got} vs {want}"
            );
        }
        // look efficiency: POS at T over the best allocation of the run's looks, that best
        // allocation by brute force (the largest marginal gain, one look at a time)
        let sc = podsearch::Scenario::load(paper()).unwrap();
        let best = |looks: u64| -> f64 {
            let beta = sc.params.beta;
            let total: f64 = sc.pod.iter().map(|&v| v as f64).sum();
            let mut heap: std::collections::BinaryHeap<(u64, usize)> = sc
                .pod
                .iter()
                .enumerate()
                .filter(|(_, &v)| v > 0.0)
                .map(|(i, &v)| (((v as f64) * (1.0 - beta)).to_bits(), i))
                .collect();
            let mut got = 0.0;
            for _ in 0..looks {
                let Some((g, i)) = heap.pop() else { break };
                let g = f64::from_bits(g);
                got += g;
                heap.push(((g * beta).to_bits(), i));
            }
            got / total
        };
        for (name, when) in [("look_efficiency", t), ("look_efficiency_12", t / 8.0)] {
            let eff: Vec<f64> = rows_in
                .iter()
                .map(|r| {
                    at(r, when, &|x| x.fraction) / best(at(r, when, &|x| x.looks as f64) as u64)
                })
                .collect();
            let got = num(name);
            let want = np_percentile(&eff, 0.5);
            assert!((got - want).abs() <= 1e-9, "{name} {got} vs {want}");
            assert!(got <= 1.0 + 1e-9);
        }
        for (level, name) in [(0.5, "t50"), (0.9, "t90")] {
            let v: Vec<f64> = rows_in
                .iter()
                .map(|r| {
                    r.iter()
                        .find(|x| x.fraction >= level)
                        .map_or(f64::INFINITY, |x| x.time)
                })
                .collect();
            let reached = v.iter().filter(|x| x.is_finite()).count();
            assert_eq!(num(&format!("{name}_reached")) as usize, reached);
            close(num(&format!("{name}_median")), np_percentile(&v, 0.5), name);
            assert!(table.contains(&format!("({reached}/{k})")), "{table}");
        }
        let per_mass: Vec<f64> = rows_in
            .iter()
            .map(|r| at(r, t, &|x| x.distance) / at(r, t, &|x| x.fraction))
            .collect();
        close(
            num("distance_per_mass_median"),
            np_percentile(&per_mass, 0.5),
            "distance per mass",
        );
        // every target of every run: the time its count was first reached
        let mut times = Vec::new();
        for r in &rows_in {
            for j in 1..=m {
                times.push(
                    r.iter()
                        .find(|x| x.found >= j)
                        .map_or(f64::INFINITY, |x| x.time),
                );
            }
        }
        close(
            num("target_time_median"),
            np_percentile(&times, 0.5),
            "target time",
        );
        assert_eq!(num("targets_hidden") as usize, k * m as usize);
        assert_eq!(
            num("targets_detected") as usize,
            times.iter().filter(|x| x.is_finite()).count()
        );
        let minima: Vec<f64> = rows_in
            .iter()
            .map(|r| r.iter().map(|x| x.min_sep).fold(f64::INFINITY, f64::min))
            .collect();
        close(
            num("min_separation_median"),
            np_percentile(&minima, 0.5),
            "min separation",
        );
        let encounters = rows_in
            .iter()
            .flatten()
            .filter(|x| x.iteration >= 0 && x.min_sep < 1.0)
            .count();
        assert_eq!(num("close_encounters") as usize, encounters);
        // utilisation and overhead: each run's last row up to T
        fn last<'a>(r: &[&'a R], t: f64) -> &'a R {
            r.iter().take_while(|x| x.time <= t).last().unwrap()
        }
        let util: Vec<f64> = rows_in
            .iter()
            .map(|r| last(r, t).busy / last(r, t).robot_time)
            .collect();
        close(
            num("utilisation_median"),
            np_percentile(&util, 0.5),
            "utilisation",
        );
        assert!(util.iter().all(|&u| u > 0.0 && u <= 1.0 + 1e-12));
        let per_goal: Vec<f64> = rows_in
            .iter()
            .map(|r| last(r, t).overhead / last(r, t).goals as f64)
            .collect();
        close(
            num("overhead_median"),
            np_percentile(&per_goal, 0.5),
            "overhead",
        );
        assert!(table.lines().any(|l| l.starts_with(names[si])), "{table}");
    }
}

fn count_runs(dir: &Path) -> usize {
    std::fs::read_dir(dir.join("runs"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| {
                    e.file_name().to_string_lossy().ends_with(".csv")
                        && !e.file_name().to_string_lossy().contains(".partial")
                })
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn an_interrupted_compare_loses_only_the_runs_in_flight() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // runs of a few tenths of a second each (many samples)
    let sc = d.join("slow.toml");
    let text = podsearch::scenario::synthetic_toml(80, 4, 5, 50)
        .replace("alpha = 0.01\nconfidence = 0.98", "samples = 20000");
    assert!(text.contains("samples = 20000"));
    std::fs::write(&sc, text).unwrap();
    // one strategy: 12 runs of about the same length
    let args = [
        "--seeds",
        "12",
        "--time-budget",
        "3000",
        "--jobs",
        "2",
        "--strategies",
        "voronoi-mc",
    ];
    let full = d.join("full");
    ok(&compare(&sc, &full, &args));
    let part = d.join("part");
    for sig in ["-INT", "-TERM", "-KILL"] {
        let child = bin()
            .args([
                "compare",
                sc.to_str().unwrap(),
                "--out",
                part.to_str().unwrap(),
            ])
            .args(["--backend", "cpu"])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let before = count_runs(&part);
        let wait_for = before + if sig == "-KILL" { 1 } else { 2 };
        let t0 = Instant::now();
        while count_runs(&part) < wait_for {
            assert!(
                t0.elapsed() < Duration::from_secs(120),
                "no progress on disk"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        let ok_kill = Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok_kill.success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let done = count_runs(&part);
        assert!(done >= wait_for, "{sig}: finished runs are kept");
        if sig == "-KILL" {
            assert!(o.status.code().is_none());
            continue;
        }
        assert_eq!(o.status.code(), Some(130), "{sig}: {err}");
        assert!(
            err.contains(&format!("interrupted after {done} of 12 runs"))
                && err.contains("run the same command again"),
            "{sig}: {err}"
        );
        assert!(done < 12, "{sig}: stopped before the end ({done})");
        assert!(!part.join("compare.csv").exists() && !part.join("podsearch.lock").exists());
    }
    // the same command finishes the rest (taking over the killed one's lock) with the bytes
    // of an uninterrupted compare
    let kept = count_runs(&part);
    let out = ok(&compare(&sc, &part, &args));
    let runs = |n: usize| format!("{n} run{}", if n == 1 { "" } else { "s" });
    assert!(
        out.contains(&format!(
            "({} now, {} from before",
            runs(12 - kept),
            runs(kept)
        )),
        "{out}"
    );
    for f in RESULTS {
        assert!(file(&full.join(f)) == file(&part.join(f)), "{f} differs");
    }
}

#[test]
fn bad_options_and_mismatched_shards_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let quick = ["--seeds", "3", "--time-budget", "40"];
    let c =
        |out: &str, extra: &[&str]| compare(&paper(), &d.join(out), &[&quick[..], extra].concat());
    for (spec, says) in [
        ("3/3", "I must be in 0..=2"),
        ("0/0", "N must be at least 1"),
        ("a/b", "expected I/N"),
        ("1", "expected I/N"),
        ("-1/3", "expected I/N"),
    ] {
        let err = fails(&c("x", &[&format!("--shard={spec}")]));
        assert!(
            err.contains(&format!("--shard `{spec}`")) && err.contains(says),
            "{err}"
        );
    }
    let err = fails(&c("x", &["--strategies", "voronoi-mc,sweep"]));
    assert!(
        err.contains("--strategies: unknown strategy `sweep`")
            && err.contains("voronoi-argmax, voronoi-rate, lawnmower, lloyd, greedy, random"),
        "{err}"
    );
    let err = fails(&c("x", &["--strategies", "voronoi-mc,voronoi-mc"]));
    assert!(err.contains("voronoi-mc is given twice"), "{err}");
    // entries that stand for the same runs: modes in another order, or the scenario's own
    for (list, same) in [
        (
            "voronoi-rate@async+geodesic,voronoi-rate@geodesic+async",
            "voronoi-rate@async+geodesic",
        ),
        ("voronoi-mc,voronoi-mc@sync", "voronoi-mc@sync+euclidean"),
        ("lloyd@euclidean,lloyd", "lloyd@sync+euclidean"),
    ] {
        let err = fails(&c("x", &["--strategies", list]));
        assert!(
            err.contains("are the same runs") && err.contains(same),
            "{err}"
        );
    }
    for (list, says) in [
        ("voronoi-rate@fast", "unknown mode `fast`"),
        ("voronoi-rate@async+sync", "two values of search.execution"),
        ("nosuch@async", "unknown strategy `nosuch`"),
    ] {
        let err = fails(&c("x", &["--strategies", list]));
        assert!(err.contains(says), "{err}");
    }
    let err = fails(&c(
        "x",
        &[
            "--strategies",
            "voronoi-mc@async",
            "--sweep",
            "search.execution=sync,async",
        ],
    ));
    assert!(err.contains("sets it itself"), "{err}");
    let x = d.join("x");
    let err = fails(&compare(
        &paper(),
        &x,
        &["--seeds", "0", "--time-budget", "40"],
    ));
    assert!(err.contains("--seeds 0"), "{err}");
    let err = fails(&compare(
        &paper(),
        &x,
        &["--seeds", "2", "--time-budget", "0"],
    ));
    assert!(err.contains("--time-budget 0"), "{err}");
    let err = fails(&compare(
        &paper(),
        &x,
        &["--seeds", "2", "--time-budget=-3"],
    ));
    assert!(err.contains("--time-budget -3"), "{err}");
    let err = fails(&c("x", &["--jobs", "0"]));
    assert!(err.contains("--jobs 0"), "{err}");
    // a budget that would need more iterations than a run may keep is refused up front
    let err = fails(&compare(
        &paper(),
        &x,
        &["--seeds", "1", "--time-budget", "1e300"],
    ));
    assert!(
        err.contains("--time-budget 1e300") && err.contains("smaller budget"),
        "{err}"
    );
    assert!(!d.join("x").exists(), "nothing written for bad options");
    // "until the goal" has no time budget of its own
    let until = d.join("until.toml");
    let text = std::fs::read_to_string(paper()).unwrap().replace(
        "sensing = \"at_goal\"",
        "sensing = \"at_goal\"\nmax_control_steps = 0",
    );
    std::fs::write(&until, text).unwrap();
    let err = fails(&compare(&until, &d.join("x"), &["--seeds", "2"]));
    assert!(
        err.contains("max_control_steps = 0") && err.contains("--time-budget T"),
        "{err}"
    );
    ok(&compare(
        &until,
        &d.join("u"),
        &["--seeds", "2", "--time-budget", "100"],
    ));
    // `run --strategy` names the valid ones too
    let o = bin()
        .args([
            "run",
            paper().to_str().unwrap(),
            "--out",
            d.join("r").to_str().unwrap(),
        ])
        .args(["--strategy", "best"])
        .output()
        .unwrap();
    let err = fails(&o);
    assert!(
        err.contains("--strategy: unknown strategy `best`")
            && err.contains("voronoi-mc, voronoi-argmax"),
        "{err}"
    );

    // shards: 0/3, 1/3, 2/3 of one sweep, and look-alikes of other sweeps
    let shard = |name: &str, spec: &str, extra: &[&str]| -> PathBuf {
        ok(&c(name, &[&["--shard", spec][..], extra].concat()));
        d.join(name)
    };
    let s: Vec<PathBuf> = (0..3)
        .map(|i| shard(&format!("s{i}"), &format!("{i}/3"), &[]))
        .collect();
    // another shard of the same sweep into a shard's directory: refused (its runs would mix)
    let err = fails(&c("s0", &["--shard", "1/3"]));
    assert!(
        err.contains("holds shard 0/3") && err.contains("not 1/3"),
        "{err}"
    );
    // merge --out: not a file, not a directory holding other files
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let err = fails(&merge(&[&s[0], &s[1], &s[2]], &file));
    assert!(err.contains("is not a directory"), "{err}");
    let busy = d.join("busy");
    std::fs::create_dir(&busy).unwrap();
    std::fs::write(busy.join("notes.txt"), "mine").unwrap();
    let err = fails(&merge(&[&s[0], &s[1], &s[2]], &busy));
    assert!(err.contains("holds notes.txt"), "{err}");
    assert!(!busy.join("compare.csv").exists(), "nothing written there");
    let m = d.join("m");
    let err = fails(&merge(&[&s[0], &s[2]], &m));
    assert!(
        err.contains("1 of the sweep's 3 shards is missing (1/3)"),
        "{err}"
    );
    let err = fails(&merge(&[&s[0], &s[1], &s[1], &s[2]], &m));
    assert!(err.contains("shard 1/3 is given twice"), "{err}");
    let copy = d.join("s1-copy");
    std::fs::create_dir(&copy).unwrap();
    for f in ["shard.json", "compare.csv"] {
        std::fs::copy(s[1].join(f), copy.join(f)).unwrap();
    }
    let err = fails(&merge(&[&s[0], &s[1], &copy, &s[2]], &m));
    assert!(err.contains("given twice"), "{err}");
    // a shard whose compare.csv lost its last lines (a torn copy): not the table its manifest
    // records, refused
    let torn = d.join("s1-torn");
    std::fs::create_dir(&torn).unwrap();
    std::fs::copy(s[1].join("shard.json"), torn.join("shard.json")).unwrap();
    let csv = std::fs::read_to_string(s[1].join("compare.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    let cut = lines[..lines.len() - 2].join("\n") + "\n";
    std::fs::write(torn.join("compare.csv"), cut).unwrap();
    let err = fails(&merge(&[&s[0], &torn, &s[2]], &m));
    assert!(
        err.contains("SHA-256") && err.contains("compare.csv"),
        "{err}"
    );
    // another scenario file (the same but for a comment) is another sweep
    let other = d.join("other.toml");
    let text = std::fs::read_to_string(paper()).unwrap() + "\n# changed\n";
    std::fs::write(&other, text).unwrap();
    ok(&compare(
        &other,
        &d.join("o1"),
        &[&quick[..], &["--shard", "1/3"]].concat(),
    ));
    let err = fails(&merge(&[&s[0], &d.join("o1"), &s[2]], &m));
    assert!(
        err.contains("another sweep") && err.contains("scenario_sha256"),
        "{err}"
    );
    // other seeds, other targets, another N
    let seeds4 = d.join("seeds4");
    ok(&compare(
        &paper(),
        &seeds4,
        &["--seeds", "4", "--time-budget", "40", "--shard", "1/3"],
    ));
    let err = fails(&merge(&[&s[0], &seeds4, &s[2]], &m));
    assert!(
        err.contains("another sweep") && err.contains("seeds is 4 there, 3 here"),
        "{err}"
    );
    let t2 = shard("t2", "1/3", &["--targets", "2"]);
    let err = fails(&merge(&[&s[0], &t2, &s[2]], &m));
    assert!(err.contains("targets"), "{err}");
    let n2 = shard("n2", "1/2", &[]);
    let err = fails(&merge(&[&s[0], &n2, &s[2]], &m));
    assert!(err.contains("share N"), "{err}");
    // a shard that has not finished, a directory that is no shard, writing over a shard
    let unfinished = d.join("unfinished");
    std::fs::create_dir(&unfinished).unwrap();
    std::fs::copy(s[1].join("shard.json"), unfinished.join("shard.json")).unwrap();
    let err = fails(&merge(&[&s[0], &unfinished, &s[2]], &m));
    assert!(err.contains("has no compare.csv"), "{err}");
    let err = fails(&merge(&[&s[0], &d.join("x"), &s[2]], &m));
    assert!(err.contains("not a compare directory"), "{err}");
    let err = fails(&merge(&[&s[0], &s[1], &s[2]], &s[0]));
    assert!(err.contains("is one of the shard directories"), "{err}");
    assert!(!m.exists(), "nothing merged from bad shards");
    ok(&merge(&[&s[0], &s[1], &s[2]], &m));
    // a compare directory holds one sweep; other files make it no compare directory
    let err = fails(&c("s0", &["--shard", "0/3", "--targets", "1"]));
    assert!(
        err.contains("holds another sweep") && err.contains("targets 0 there, 1 now"),
        "{err}"
    );
    let mine = d.join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "x").unwrap();
    let err = fails(&c("mine", &[]));
    assert!(err.contains("not a podsearch compare directory"), "{err}");
}

#[test]
fn shards_on_the_gpu_and_the_cpu_merge_to_the_cpu_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = ["--seeds", "4", "--targets", "6", "--time-budget", "150"];
    let cpu = d.join("cpu");
    ok(&compare(&paper(), &cpu, &args));
    // shard 0 on the CPU, shards 1 and 2 on the GPU (two runs at a time on its one device)
    let s0 = d.join("s0");
    ok(&compare(
        &paper(),
        &s0,
        &[&args[..], &["--shard", "0/3"]].concat(),
    ));
    let gpu_shard = |i: usize| -> Option<PathBuf> {
        let s = d.join(format!("s{i}"));
        let o = bin()
            .args([
                "compare",
                paper().to_str().unwrap(),
                "--out",
                s.to_str().unwrap(),
            ])
            .args([
                "--strategies",
                STRATEGIES,
                "--backend",
                "gpu",
                "--jobs",
                "2",
            ])
            .args(args)
            .args(["--shard", &format!("{i}/3")])
            .output()
            .unwrap();
        if o.status.success() {
            return Some(s);
        }
        let err = String::from_utf8_lossy(&o.stderr);
        if std::env::var("PODSEARCH_REQUIRE_GPU").as_deref() == Ok("1") {
            panic!("PODSEARCH_REQUIRE_GPU=1 but compare --backend gpu failed: {err}");
        }
        assert!(err.contains("GPU"), "not a missing adapter: {err}");
        eprintln!("compare: GPU case skipped: {err}");
        None
    };
    let Some(s1) = gpu_shard(1) else { return };
    let s2 = gpu_shard(2).expect("the adapter of shard 1");
    let manifest: serde_json::Value =
        serde_json::from_slice(&file(&s1.join("shard.json"))).unwrap();
    assert_eq!(manifest["backend"], "gpu");
    let m = d.join("m");
    ok(&merge(&[&s0, &s1, &s2], &m));
    for f in RESULTS {
        assert!(
            file(&cpu.join(f)) == file(&m.join(f)),
            "{f}: GPU shards differ from the CPU"
        );
    }
}

#[test]
fn a_sweep_is_recognised_by_what_its_scenario_loads_not_only_its_file() {
    // the same TOML naming a map that changed in between: another sweep, refused
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios");
    let map = std::fs::read_to_string(root.join("maps/room-64-64-16.map")).unwrap();
    std::fs::write(d.join("room.map"), &map).unwrap();
    let toml = std::fs::read_to_string(root.join("room-64.toml"))
        .unwrap()
        .replace("maps/room-64-64-16.map", "room.map")
        .replace("iterations = 60", "iterations = 4");
    let sc = d.join("room.toml");
    std::fs::write(&sc, toml).unwrap();
    let args = ["--seeds", "1", "--strategies", "voronoi-mc"];
    let out = d.join("out");
    ok(&compare(&sc, &out, &args));
    let digest = podsearch::Scenario::file_digest(&sc).unwrap();
    // block one more free cell (the first '.' of the grid), same size and TOML
    let at = map.find("map\n").unwrap() + 4;
    let dot = at + map[at..].find('.').unwrap();
    let mut changed = map.clone();
    changed.replace_range(dot..dot + 1, "@");
    std::fs::write(d.join("room.map"), &changed).unwrap();
    assert_ne!(podsearch::Scenario::file_digest(&sc).unwrap(), digest);
    let err = fails(&compare(&sc, &out, &args));
    assert!(
        err.contains("holds another sweep") && err.contains("scenario_sha256"),
        "{err}"
    );
    // and back: the same sweep again, continued (nothing to do)
    std::fs::write(d.join("room.map"), &map).unwrap();
    assert_eq!(podsearch::Scenario::file_digest(&sc).unwrap(), digest);
    let again = ok(&compare(&sc, &out, &args));
    assert!(again.contains("0 runs now, 1 run from before"), "{again}");
}

#[test]
fn a_parameter_sweep_runs_one_compare_per_value_and_plots_the_edt() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let args = [
        "--seeds",
        "2",
        "--time-budget",
        "120",
        "--strategies",
        "voronoi-mc,greedy",
        "--sweep",
        "search.beta=0.1,0.6",
    ];
    ok(&compare(&paper(), &out, &args));
    let (h, rows) = csv(&out.join("sweep.csv"));
    assert_eq!(
        h.join(","),
        "key,value,time_budget,strategy,edt_median,edt_p10,edt_p90,fraction_100_median,edt_of_bound"
    );
    assert_eq!(rows.len(), 4);
    for r in &rows {
        // each line is its value's own compare: the same EDT as that directory's summary
        let (sh, sums) = csv(&out
            .join(format!("search.beta={}", r[1]))
            .join("summary.csv"));
        let col = |n: &str| sh.iter().position(|x| x == n).unwrap();
        let s = sums.iter().find(|s| s[col("strategy")] == r[3]).unwrap();
        assert_eq!(s[col("edt_median")], r[4]);
        assert_eq!(r[2], "120", "one time budget for every value");
        let manifest: serde_json::Value = serde_json::from_slice(&file(
            &out.join(format!("search.beta={}", r[1])).join("shard.json"),
        ))
        .unwrap();
        assert_eq!(manifest["overrides"][0], format!("search.beta={}", r[1]));
    }
    // a more effective sensor finds sooner: beta 0.1 beats 0.6 for both strategies
    for s in ["voronoi-mc", "greedy"] {
        let edt = |v: &str| -> f64 {
            rows.iter().find(|r| r[1] == v && r[3] == s).unwrap()[4]
                .parse()
                .unwrap()
        };
        assert!(edt("0.1") < edt("0.6"), "{s}");
    }
    assert!(out.join("sweep.png").is_file());
    // sharded: each value's directory is the shard; merging the shards' OUTs gives the same
    let shards: Vec<PathBuf> = (0..2)
        .map(|i| dir.path().join(format!("part{i}")))
        .collect();
    for (i, s) in shards.iter().enumerate() {
        ok(&compare(
            &paper(),
            s,
            &[&args[..], &["--shard", &format!("{i}/2")]].concat(),
        ));
        assert!(!s.join("sweep.csv").exists(), "a shard writes no sweep.csv");
    }
    let m = dir.path().join("merged");
    ok(&merge(&[&shards[1], &shards[0]], &m));
    assert!(
        file(&m.join("sweep.csv")) == file(&out.join("sweep.csv")),
        "merged sweep.csv"
    );
    for v in ["0.1", "0.6"] {
        let d = format!("search.beta={v}");
        assert!(file(&m.join(&d).join("summary.csv")) == file(&out.join(&d).join("summary.csv")));
    }
    // bad keys and values are refused before anything runs, naming them
    for (sweep, says) in [
        ("search.betta=0.1", "unknown key `search.betta`"),
        (
            "search.beta=0.1,1.5",
            "search.beta=1.5: must be in (0, 1], got 1.5",
        ),
        ("robots.random=0", "robots.random=0: must be in 1..="),
        (
            "search.samples=2.5",
            "search.samples=2.5: must be an integer",
        ),
        // the same number written two ways is one value
        ("search.beta=0.5,0.50", "value 0.50 given twice"),
        ("search.beta=0.5,5e-1", "value 5e-1 given twice"),
        // two integers one apart above 2^53 are two values (the bad third one is refused)
        (
            "search.seed=9007199254740993,9007199254740992,x",
            "search.seed=x",
        ),
    ] {
        let fresh = dir.path().join("bad");
        let e = fails(&compare(
            &paper(),
            &fresh,
            &["--seeds", "1", "--sweep", sweep],
        ));
        assert!(e.contains(says), "{sweep}: {e}");
        assert!(!fresh.exists(), "{sweep}: nothing is written");
    }
}

#[test]
fn summary_table_marks_the_best_value_of_each_column_in_its_direction() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    ok(&compare(
        &paper(),
        &out,
        &[
            "--strategies",
            "voronoi-mc,random,lawnmower",
            "--seeds",
            "2",
        ],
    ));
    let (header, rows) = csv(&out.join("summary.csv"));
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    let md = String::from_utf8(file(&out.join("summary.md"))).unwrap();
    let lines: Vec<&str> = md.lines().filter(|l| l.starts_with("| `")).collect();
    assert_eq!(lines.len(), 3);
    let cells = |l: &str| -> Vec<String> { l.split(" | ").map(|c| c.trim().to_string()).collect() };
    // EDT (lower is better, column 1) and POS at T (higher, column 6), from summary.csv
    for (md_col, csv_col, lower) in [(1, "edt_median", true), (6, "fraction_100_median", false)] {
        let v: Vec<f64> = rows
            .iter()
            .map(|r| r[col(csv_col)].parse().unwrap())
            .collect();
        let best = if lower {
            v.iter().cloned().fold(f64::INFINITY, f64::min)
        } else {
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        };
        for (i, l) in lines.iter().enumerate() {
            let bold = cells(l)[md_col].starts_with("**");
            let shown_best = if lower {
                format!("{:.1}", v[i]) == format!("{best:.1}")
            } else {
                format!("{:.1}", v[i] * 100.0) == format!("{:.1}", best * 100.0)
            };
            assert_eq!(bold, shown_best, "{csv_col}: {l}");
        }
    }
    let head = md.lines().find(|l| l.starts_with("| strategy")).unwrap();
    assert!(head.contains("EDT ↓") && head.contains("| T ↑ |") && head.contains("| p |"));
}
