//! Long runs and interruptions, through the CLI: records stream to disk as the run goes, a run
//! owns its directory, SIGINT/SIGTERM/SIGKILL lose nothing, and `--resume` ends with exactly
//! what an uninterrupted run writes.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_podsearch"))
}

/// A scenario of a few milliseconds per iteration (many samples) but few trajectory rows.
fn scenario(dir: &Path, iterations: usize) -> PathBuf {
    let p = dir.join("long.toml");
    let text = podsearch::scenario::synthetic_toml(80, 4, 5, iterations)
        .replace("alpha = 0.01\nconfidence = 0.98", "samples = 20000");
    assert!(text.contains("samples = 20000"));
    std::fs::write(&p, text).unwrap();
    p
}

/// `podsearch run SCENARIO --out OUT --backend cpu EXTRA...`, to completion.
fn run_cpu(sc: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--backend", "cpu"])
        .args(extra)
        .output()
        .unwrap()
}

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p)
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

/// Starts `podsearch ARGS` (CPU backend, no figures for a new run) and waits until the run's
/// `metrics.jsonl` in `out` has at least `at` lines.
fn start_and_wait(args: &[&str], out: &Path, at: usize) -> std::process::Child {
    let mut child = bin()
        .args(args)
        .args(["--backend", "cpu"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while lines(&out.join("metrics.jsonl")) < at {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before {at} iterations were on disk");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no progress on disk"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

fn signal(child: &std::process::Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

fn file(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The records of a run's `metrics.jsonl`, but for their wall-clock `seconds`.
fn records(p: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("seconds");
            v
        })
        .collect()
}

/// `final_pod.npy` and `trajectories.csv` of a resumed run (`part`) are byte for byte those
/// of the uninterrupted one (`full`).
#[track_caller]
fn assert_same_map_and_trajectories(full: &Path, part: &Path) {
    for f in ["final_pod.npy", "trajectories.csv"] {
        assert!(
            file(&full.join(f)) == file(&part.join(f)),
            "{f} differs from the uninterrupted run"
        );
    }
}

#[test]
fn interrupted_and_resumed_runs_write_what_an_uninterrupted_run_writes() {
    let dir = tempfile::tempdir().unwrap();
    let n = 1500;
    let sc = scenario(dir.path(), n);
    // the reference: one uninterrupted run
    let full = dir.path().join("full");
    let o = run_cpu(&sc, &full, &["--no-figures"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(lines(&full.join("metrics.jsonl")), n);

    // SIGINT, resume; SIGTERM, resume again; then SIGKILL after a periodic checkpoint
    let part = dir.path().join("part");
    for (sig, at) in [("-INT", 100), ("-TERM", 500)] {
        let (scs, parts) = (sc.to_str().unwrap(), part.to_str().unwrap());
        let args: &[&str] = if at == 100 {
            &["run", scs, "--out", parts, "--no-figures"]
        } else {
            &["run", "--resume", parts]
        };
        let child = start_and_wait(args, &part, at);
        signal(&child, sig);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(130), "{sig}: {err}");
        assert!(
            err.contains("interrupted after") && err.contains("--resume"),
            "{err}"
        );
        // everything for what it did is there, and consistent
        let m: serde_json::Value =
            serde_json::from_slice(&file(&part.join("metrics.json"))).unwrap();
        assert_eq!(m["interrupted"], true);
        let done = m["iterations_done"].as_u64().unwrap() as usize;
        assert!(done >= at && done < n, "{sig}: {done}");
        assert_eq!(lines(&part.join("metrics.jsonl")), done);
        assert!(part.join("final_pod.npy").is_file() && part.join("checkpoint.bin").is_file());
        assert!(!part.join("podsearch.lock").exists());
    }
    // SIGKILL: nothing is written at the kill, the periodic checkpoint and the streams survive
    let resume = [
        "run",
        "--resume",
        part.to_str().unwrap(),
        "--checkpoint-every",
        "50",
    ];
    let c = start_and_wait(&resume, &part, 900);
    signal(&c, "-KILL");
    let _ = c.wait_with_output();
    assert!(
        part.join("podsearch.lock").exists(),
        "a killed run leaves its lock"
    );
    let o = bin()
        .args([
            "run",
            "--resume",
            part.to_str().unwrap(),
            "--backend",
            "cpu",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_map_and_trajectories(&full, &part);
    // the records too, but for the wall-clock seconds
    assert_eq!(
        records(&full.join("metrics.jsonl")),
        records(&part.join("metrics.jsonl"))
    );
    let (a, b): (serde_json::Value, serde_json::Value) = (
        serde_json::from_slice(&file(&full.join("metrics.json"))).unwrap(),
        serde_json::from_slice(&file(&part.join("metrics.json"))).unwrap(),
    );
    for k in [
        "iterations_done",
        "detected_fraction",
        "search_time",
        "initial_mass",
        "interrupted",
    ] {
        assert_eq!(a[k], b[k], "metrics.json {k}");
    }
}

#[test]
fn a_resumed_run_keeps_its_strategy_and_hidden_targets() {
    let dir = tempfile::tempdir().unwrap();
    let (n, k) = (600, 200);
    let sc = scenario(dir.path(), n);
    let targets = ["--targets", "200", "--no-figures"];
    let full = dir.path().join("full");
    let o = run_cpu(&sc, &full, &targets);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let part = dir.path().join("part");
    let (scs, parts) = (sc.to_str().unwrap(), part.to_str().unwrap());
    let child = start_and_wait(
        &[&["run", scs, "--out", parts][..], &targets[..]].concat(),
        &part,
        100,
    );
    signal(&child, "-INT");
    assert_eq!(child.wait_with_output().unwrap().status.code(), Some(130));
    let manifest: serde_json::Value =
        serde_json::from_slice(&file(&part.join("run.json"))).unwrap();
    assert_eq!(manifest["strategy"], "voronoi-mc");
    assert_eq!(manifest["targets"], k);
    // a different strategy or target count than the run's is refused, naming both
    for (opt, val, says) in [
        ("--strategy", "lawnmower", "uses strategy voronoi-mc"),
        ("--targets", "5", "hides 200 targets"),
    ] {
        let o = bin()
            .args(["run", "--resume", parts, "--backend", "cpu", opt, val])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(&format!("{opt} {val}")) && err.contains(says),
            "{err}"
        );
    }
    let o = bin()
        .args(["run", "--resume", parts, "--backend", "cpu"])
        .args(["--strategy", "voronoi-mc", "--targets", "200"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the targets' counts per iteration, and every target's detection, as if never stopped
    let found = |p: &Path| -> Vec<u64> {
        std::fs::read_to_string(p.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                v["targets_found"].as_u64().unwrap()
            })
            .collect()
    };
    let (a, b) = (found(&full), found(&part));
    assert_eq!(a, b);
    assert_eq!(a.len(), n);
    assert!(
        a[99] > 0 && a[n - 1] > a[110],
        "targets found before and after the interruption: {} {} {}",
        a[99],
        a[110],
        a[n - 1]
    );
    let hidden = |p: &Path| -> serde_json::Value {
        let m: serde_json::Value = serde_json::from_slice(&file(&p.join("metrics.json"))).unwrap();
        assert_eq!(m["strategy"], "voronoi-mc");
        m["hidden_targets"].clone()
    };
    assert_eq!(hidden(&full), hidden(&part));
    assert_eq!(hidden(&full).as_array().unwrap().len(), k);
    for f in ["final_pod.npy", "trajectories.csv"] {
        assert!(file(&full.join(f)) == file(&part.join(f)), "{f} differs");
    }
}

#[test]
fn a_run_owns_its_directory() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let out = dir.path().join("o");
    let run = |extra: &[&str]| run_cpu(&sc, &out, &[&["--iterations", "4"], extra].concat());
    let o = run(&[]);
    assert!(o.status.success());
    assert!(out.join("fig1_pod.png").is_file());
    // a second run removes the first one's files: no stale figures next to new numbers
    let o = run(&["--no-figures"]);
    assert!(o.status.success());
    assert!(!out.join("fig1_pod.png").exists() && !out.join("fig2_partition.png").exists());
    assert!(out.join("metrics.json").is_file());
    // a live lock refuses a concurrent run (this test process is alive)
    std::fs::write(
        out.join("podsearch.lock"),
        format!("{}\n", std::process::id()),
    )
    .unwrap();
    let o = run(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("another podsearch run") && err.contains(&std::process::id().to_string()),
        "{err}"
    );
    // the same with the process's start time, as a run writes its lock
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap();
    let started: u64 = stat[stat.rfind(')').unwrap() + 1..]
        .split_whitespace()
        .nth(19)
        .unwrap()
        .parse()
        .unwrap();
    let me = std::process::id();
    std::fs::write(out.join("podsearch.lock"), format!("{me} {started}\n")).unwrap();
    assert_eq!(run(&[]).status.code(), Some(1), "a live lock");
    // a stale lock (no such process) is taken over, and so is one whose process id a later
    // process took (another start time: a reboot or a container restart)
    std::fs::write(out.join("podsearch.lock"), "4194303\n").unwrap();
    assert!(run(&[]).status.success());
    std::fs::write(
        out.join("podsearch.lock"),
        format!("{me} {}\n", started + 1),
    )
    .unwrap();
    assert!(run(&[]).status.success(), "a reused process id");
    // a directory with other files is not a run directory: refused, untouched
    let other = dir.path().join("mine");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("thesis.tex"), "x").unwrap();
    let o = run_cpu(&sc, &other, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("not a podsearch run directory"), "{err}");
    assert_eq!(std::fs::read_dir(&other).unwrap().count(), 1);
}

#[test]
fn write_errors_are_errors_that_name_the_file() {
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    // stdout on a full device: an error, not a panic
    let full = std::fs::File::create("/dev/full").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let o = bin()
        .args([
            "run",
            sc.to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ])
        .args(["--backend", "cpu", "--iterations", "3", "--no-figures"])
        .stdout(full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("<stdout>") && !err.contains("panicked"),
        "{err}"
    );
    // so are help and version text that cannot be written
    for flag in ["--help", "--version"] {
        let full = std::fs::File::create("/dev/full").unwrap();
        let o = bin().arg(flag).stdout(full).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{flag}: {err}");
        assert!(err.contains("<stdout>"), "{flag}: {err}");
    }
    // a full disk: a small tmpfs (needs root and mount; CI runs as root)
    let mnt = dir.path().join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=64k",
            "tmpfs",
            mnt.to_str().unwrap(),
        ])
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        assert!(
            std::env::var("CI").is_err(),
            "CI runs as root and can mount a tmpfs"
        );
        eprintln!("note: cannot mount a tmpfs here; the full-disk case is not run");
        return;
    }
    let o = run_cpu(
        &sc,
        &mnt.join("o"),
        &["--iterations", "200", "--no-figures"],
    );
    let _ = Command::new("umount").arg(&mnt).status();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("No space left on device") && err.contains("mnt/o/"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

#[test]
fn output_beyond_the_bound_is_refused_before_running() {
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let dir = tempfile::tempdir().unwrap();
    let o = run_cpu(
        &sc,
        &dir.path().join("o"),
        &["--iterations", "100000", "--max-output", "1000000"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("trajectories.csv would take about") && err.contains("--max-output"),
        "{err}"
    );
    assert!(!dir.path().join("o").exists(), "nothing written");
}

#[test]
fn resume_refuses_what_would_mix_or_hang() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(dir.path(), 400);
    let out = dir.path().join("o");
    let (scs, outs) = (sc.to_str().unwrap(), out.to_str().unwrap());
    let child = start_and_wait(&["run", scs, "--out", outs, "--no-figures"], &out, 20);
    signal(&child, "-INT");
    assert_eq!(child.wait_with_output().unwrap().status.code(), Some(130));
    let resume = |extra: &[&str]| {
        bin()
            .args(["run", "--resume", outs, "--backend", "cpu"])
            .args(extra)
            .output()
            .unwrap()
    };
    // options that would change the run are refused with --resume
    let o = resume(&["--seed", "5"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // a checkpoint that is a FIFO or a device is refused at once, not waited on or read
    let ck = out.join("checkpoint.bin");
    let saved = std::fs::read(&ck).unwrap();
    // one flipped bit anywhere (header or map) is refused by the checksum, not resumed from
    for at in [20, saved.len() / 2, saved.len() - 40, saved.len() - 1] {
        let mut bad = saved.clone();
        bad[at] ^= 1;
        std::fs::write(&ck, &bad).unwrap();
        let o = resume(&[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "byte {at}: {err}");
        assert!(
            err.contains("checkpoint.bin") && err.contains("not a podsearch checkpoint"),
            "byte {at}: {err}"
        );
    }
    std::fs::write(&ck, &saved).unwrap();
    std::fs::remove_file(&ck).unwrap();
    assert!(Command::new("mkfifo").arg(&ck).status().unwrap().success());
    let t0 = Instant::now();
    let o = resume(&[]);
    assert!(t0.elapsed() < Duration::from_secs(20));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("checkpoint.bin") && err.contains("FIFO"),
        "{err}"
    );
    std::fs::remove_file(&ck).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &ck).unwrap();
    let o = resume(&[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("character device"));
    std::fs::remove_file(&ck).unwrap();
    std::fs::write(&ck, &saved).unwrap();
    // the scenario file changed since: refused, nothing mixed
    let text = std::fs::read_to_string(&sc).unwrap();
    std::fs::write(&sc, text.replace("seed = 5", "seed = 6")).unwrap();
    let o = resume(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("scenario (the file, or a map or array it loads) changed"),
        "{err}"
    );
    std::fs::write(&sc, text).unwrap();
    // back as it was: the run completes, drops its checkpoint, and a second resume says so
    let o = resume(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!ck.exists(), "a complete run keeps no checkpoint");
    let o = resume(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("the run is complete") && err.contains("400 of 400"),
        "{err}"
    );
}

#[test]
fn output_that_outgrows_its_bound_during_the_run_stops_it() {
    // "until the goal" with a tiny dt: far more steps than the estimate assumed
    let dir = tempfile::tempdir().unwrap();
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let text = std::fs::read_to_string(paper).unwrap().replace(
        "sensing = \"at_goal\"",
        "sensing = \"at_goal\"\nmax_control_steps = 0\ndt = 0.0001",
    );
    let sc = dir.path().join("tiny-dt.toml");
    std::fs::write(&sc, text).unwrap();
    let out = dir.path().join("o");
    let o = run_cpu(
        &sc,
        &out,
        &[
            "--no-figures",
            "--iterations",
            "20",
            "--max-output",
            "3000000",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("trajectories.csv") && err.contains("beyond --max-output 3000000"),
        "{err}"
    );
    let len = std::fs::metadata(out.join("trajectories.csv"))
        .unwrap()
        .len();
    assert!(
        len < 3_000_000 * 20,
        "stopped after the iteration that crossed it: {len} bytes"
    );
}

#[test]
fn an_interrupted_drift_run_resumes_to_what_an_uninterrupted_one_writes() {
    // the moving map needs nothing new in the checkpoint: the map is the state
    let dir = tempfile::tempdir().unwrap();
    let n = 300;
    let sc = dir.path().join("drift.toml");
    let text = std::fs::read_to_string(scenario(dir.path(), n)).unwrap()
        + "\n[pod.motion]\ndrift = [0.04, -0.03]\ndiffusion = 0.02\n";
    std::fs::write(&sc, text).unwrap();
    let full = dir.path().join("full");
    let o = run_cpu(&sc, &full, &["--no-figures"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let part = dir.path().join("part");
    let (scs, parts) = (sc.to_str().unwrap(), part.to_str().unwrap());
    let child = start_and_wait(&["run", scs, "--out", parts, "--no-figures"], &part, 60);
    signal(&child, "-INT");
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = bin()
        .args(["run", "--resume", parts, "--backend", "cpu"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_map_and_trajectories(&full, &part);
    let done = records(&full.join("metrics.jsonl"));
    assert_eq!(done.len(), n);
    assert_eq!(done, records(&part.join("metrics.jsonl")));
    // and the map did move: the final map differs from a run without motion
    let still = dir.path().join("still");
    let o = run_cpu(&scenario(dir.path(), n), &still, &["--no-figures"]);
    assert!(o.status.success());
    assert!(file(&still.join("final_pod.npy")) != file(&full.join("final_pod.npy")));
}

#[test]
fn an_interrupted_async_run_resumes_to_what_an_uninterrupted_one_writes() {
    // the hops in progress go into the checkpoint: the resumed robots finish their drives
    let dir = tempfile::tempdir().unwrap();
    let n = 400;
    let sc = scenario(dir.path(), n);
    let full = dir.path().join("full");
    let o = run_cpu(&sc, &full, &["--no-figures", "--execution", "async"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains("async execution (an iteration ends when any robot's drive ends")
            && said.contains("robots busy 100%"),
        "{said}"
    );
    let part = dir.path().join("part");
    let (scs, parts) = (sc.to_str().unwrap(), part.to_str().unwrap());
    let args = [
        "run",
        scs,
        "--out",
        parts,
        "--no-figures",
        "--execution",
        "async",
    ];
    let child = start_and_wait(&args, &part, 90);
    signal(&child, "-INT");
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = bin()
        .args(["run", "--resume", parts, "--backend", "cpu"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_map_and_trajectories(&full, &part);
    let done = records(&full.join("metrics.jsonl"));
    assert_eq!(done.len(), n);
    assert_eq!(done, records(&part.join("metrics.jsonl")));
    let m: serde_json::Value = serde_json::from_slice(&file(&full.join("metrics.json"))).unwrap();
    assert_eq!(m["params"]["execution"], "async");
    assert_eq!(m["utilisation"], 1.0);
    // the drives the overhead median is over: every robot record with an overhead, and how
    // many of them reached their goal
    let robots: Vec<&serde_json::Value> = done
        .iter()
        .flat_map(|r| r["robots"].as_array().unwrap())
        .filter(|x| !x["overhead"].is_null())
        .collect();
    let reached = robots.iter().filter(|x| x["reached"] == true).count();
    assert_eq!(m["goals_ended"], robots.len(), "{m}");
    assert_eq!(m["goals_reached"], reached, "{m}");
    assert!(!robots.is_empty());
    let mp: serde_json::Value = serde_json::from_slice(&file(&part.join("metrics.json"))).unwrap();
    for k in ["goals_ended", "goals_reached", "goal_overhead_median"] {
        assert_eq!(mp[k], m[k], "{k} after the resume");
    }
}
