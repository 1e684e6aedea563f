//! Nothing destroyed, nothing absurd accepted: every command that writes refuses an output
//! path that is not a regular file or is one of its own inputs, `compare` and `merge` check
//! every count in a manifest and every value in a row before they use it, a huge sweep is
//! summarised without one block per target, and memory admission counts the process's own
//! limits. Each case asserts the exit status (1, never 101 or 134), one line on stderr with
//! its first words, and that nothing outside the output folder changed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_podsearch"))
}

/// A 12 x 12 scenario with one obstacle, two robots and three iterations: fast to run.
const SMALL: &str = r#"
name = "small"
[grid]
width = 12
height = 12
[[obstacles]]
points = [[3.0, 3.0], [5.0, 3.0], [5.0, 5.0], [3.0, 5.0]]
[pod]
gaussians = [{ x = 8.0, y = 8.0, sigma = 2.0, weight = 1.0 }]
floor = 0.01
[robots]
positions = [[1.5, 1.5], [10.5, 10.5]]
[search]
beta = 0.2
sensing_radius = 1.0
u_max = 1.0
samples = 20
iterations = 3
max_control_steps = 4
seed = 3
"#;

fn small(dir: &Path) -> PathBuf {
    let p = dir.join("small.toml");
    std::fs::write(&p, SMALL).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The error of a command that must fail with status 1, one line on stderr starting with
/// `error: `, and no panic or abort.
#[track_caller]
fn fails(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "status {:?}: {err}", o.status);
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errors.len(), 1, "one error line: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "{err}"
    );
    errors[0].to_string()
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

/// What a directory holds, recursively: each path with its file type, size and bytes (for
/// regular files), so that "nothing changed" is a comparison of two snapshots.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, (String, Vec<u8>)> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            let md = std::fs::symlink_metadata(&p).unwrap();
            let ft = md.file_type();
            let kind = format!("{ft:?}");
            let bytes = if ft.is_file() {
                std::fs::read(&p).unwrap()
            } else if ft.is_symlink() {
                std::fs::read_link(&p)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned()
                    .into_bytes()
            } else {
                Vec::new()
            };
            if ft.is_dir() {
                stack.push(p.clone());
            }
            out.insert(p, (kind, bytes));
        }
    }
    out
}

/// Special files in `dir`: a FIFO, a socket, a directory, a symbolic link to the scenario
/// and, as root, a character device (the null device's numbers); their names and what they
/// are.
fn special_files(dir: &Path, scenario: &Path) -> Vec<(PathBuf, &'static str)> {
    let mut v = Vec::new();
    let fifo = dir.join("fifo.npy");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    v.push((fifo, "a FIFO"));
    let sock = dir.join("sock.npy");
    let _listener = std::os::unix::net::UnixListener::bind(&sock).unwrap();
    std::mem::forget(_listener);
    v.push((sock, "a socket"));
    let d = dir.join("dir.npy");
    std::fs::create_dir(&d).unwrap();
    v.push((d, "a directory"));
    let link = dir.join("link.npy");
    std::os::unix::fs::symlink(scenario, &link).unwrap();
    v.push((link, "a symbolic link"));
    let dev = dir.join("null.npy");
    let made = Command::new("mknod")
        .arg(&dev)
        .args(["c", "1", "3"])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if made {
        v.push((dev, "a character device"));
    } else {
        eprintln!("not root: no device node made, the other special files are tested");
    }
    v
}

#[test]
fn voronoi_navfn_and_generate_refuse_special_files_and_their_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    let specials = special_files(dir.path(), &sc);
    let before = snapshot(dir.path());
    let commands: Vec<Vec<String>> = vec![
        vec![
            "voronoi".into(),
            s(&sc).into(),
            "--backend".into(),
            "cpu".into(),
        ],
        vec![
            "navfn".into(),
            s(&sc).into(),
            "--robot".into(),
            "0".into(),
            "--goal".into(),
            "1,1".into(),
            "--backend".into(),
            "cpu".into(),
        ],
        vec![
            "generate".into(),
            "--size".into(),
            "16".into(),
            "--robots".into(),
            "2".into(),
        ],
    ];
    for cmd in &commands {
        for (path, what) in &specials {
            let o = bin().args(cmd).arg("--out").arg(path).output().unwrap();
            let e = fails(&o);
            assert!(
                e.contains(&format!("exists and is {what}")),
                "{} --out {}: {e}",
                cmd[0],
                path.display()
            );
        }
        if cmd[0] != "generate" {
            // the scenario itself, by its own name and through a hard link
            let hard = dir.path().join("hard.npy");
            std::fs::hard_link(&sc, &hard).unwrap();
            for target in [&sc, &hard] {
                let o = bin().args(cmd).arg("--out").arg(target).output().unwrap();
                let e = fails(&o);
                assert!(e.contains("is an input of this command"), "{e}");
            }
            std::fs::remove_file(&hard).unwrap();
        }
        assert_eq!(
            snapshot(dir.path()),
            before,
            "{}: something changed",
            cmd[0]
        );
    }
    // and a regular file is still written
    let out = dir.path().join("labels.npy");
    ok(&bin()
        .args(["voronoi", s(&sc), "--backend", "cpu", "--out", s(&out)])
        .output()
        .unwrap());
    assert!(std::fs::read(&out).unwrap().starts_with(b"\x93NUMPY"));
}

#[test]
fn a_map_the_scenario_loads_is_an_input_too() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let map = dir.path().join("room.map");
    std::fs::copy(root.join("large-scenarios/maps/room-64-64-16.map"), &map).unwrap();
    let text = std::fs::read_to_string(root.join("large-scenarios/room-64.toml"))
        .unwrap()
        .replace("maps/room-64-64-16.map", "room.map");
    assert!(text.contains("room.map"), "room-64.toml names its map");
    let sc = dir.path().join("room.toml");
    std::fs::write(&sc, text).unwrap();
    let before = snapshot(dir.path());
    let o = bin()
        .args(["voronoi", s(&sc), "--backend", "cpu", "--out", s(&map)])
        .output()
        .unwrap();
    assert!(fails(&o).contains("is an input of this command"));
    assert_eq!(snapshot(dir.path()), before);
}

#[test]
fn run_and_compare_refuse_an_output_that_is_not_a_directory() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    let file = dir.path().join("taken");
    std::fs::write(&file, "mine").unwrap();
    let before = snapshot(dir.path());
    for args in [
        vec!["run", s(&sc), "--backend", "cpu", "--out", s(&file)],
        vec![
            "compare",
            s(&sc),
            "--seeds",
            "1",
            "--strategies",
            "greedy",
            "--out",
            s(&file),
        ],
    ] {
        let e = fails(&bin().args(&args).output().unwrap());
        assert!(e.contains("exists and is not a directory"), "{e}");
    }
    assert_eq!(snapshot(dir.path()), before);
}

/// A finished 2-shard sweep of `small` (greedy, `seeds` seeds): the two shard directories.
fn two_shards(dir: &Path, sc: &Path, seeds: &str) -> [PathBuf; 2] {
    let shards = [dir.join("s0"), dir.join("s1")];
    for (i, d) in shards.iter().enumerate() {
        ok(&bin()
            .args([
                "compare",
                s(sc),
                "--strategies",
                "greedy,random",
                "--seeds",
                seeds,
            ])
            .args(["--targets", "3", "--backend", "cpu", "--quiet"])
            .args(["--shard", &format!("{i}/2"), "--out", s(d)])
            .output()
            .unwrap());
    }
    shards
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn manifests_with_absurd_counts_are_refused_before_anything_is_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    // the command line's own bound: at most one shard per pair
    let e = fails(
        &bin()
            .args(["compare", s(&sc), "--strategies", "greedy", "--seeds", "2"])
            .args(["--shard", "0/4294967295", "--out", s(&dir.path().join("x"))])
            .output()
            .unwrap(),
    );
    assert!(e.contains("N may be at most 2"), "{e}");
    let shards = two_shards(dir.path(), &sc, "2");
    let out = dir.path().join("merged");
    ok(&bin()
        .arg("merge")
        .args(&shards)
        .args(["--out", s(&out)])
        .output()
        .unwrap());
    let manifest = shards[1].join("shard.json");
    let good = std::fs::read(&manifest).unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "N = 2^32-1",
            Box::new(|v| v["shard"]["count"] = 4294967295u32.into()),
            "N may be at most",
        ),
        (
            "N = 1e8",
            Box::new(|v| v["shard"]["count"] = 100_000_000u32.into()),
            "N may be at most",
        ),
        (
            "seeds = 2^32-1",
            Box::new(|v| v["seeds"] = 4294967295u32.into()),
            "--seeds 4294967295",
        ),
        (
            "seeds = 0",
            Box::new(|v| v["seeds"] = 0.into()),
            "--seeds 0",
        ),
        (
            "targets = 2^64-1",
            Box::new(|v| v["targets"] = u64::MAX.into()),
            "hidden targets are allowed",
        ),
        (
            "targets = 2^32",
            Box::new(|v| v["targets"] = (1u64 << 32).into()),
            "hidden targets are allowed",
        ),
        (
            "time_budget = 1e308",
            Box::new(|v| v["time_budget"] = 1e308.into()),
            "1e308",
        ),
        (
            "format",
            Box::new(|v| v["format"] = "podsearch-compare-shard/1".into()),
            "format",
        ),
    ];
    for (name, edit, want) in cases {
        edit_json(&manifest, edit);
        let o = bin()
            .arg("merge")
            .args(&shards)
            .args(["--out", s(&dir.path().join("m2"))])
            .output()
            .unwrap();
        let e = fails(&o);
        assert!(e.contains(want), "{name}: {e}");
        assert!(e.len() < 400, "{name}: bounded message: {e}");
        std::fs::write(&manifest, &good).unwrap();
    }
    assert!(
        !dir.path().join("m2").exists(),
        "nothing written for a refused merge"
    );
}

#[test]
fn merge_names_missing_shards_as_a_count_with_a_few() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    let d = dir.path().join("s0");
    ok(&bin()
        .args(["compare", s(&sc), "--strategies", "greedy", "--seeds", "8"])
        .args([
            "--backend",
            "cpu",
            "--quiet",
            "--shard",
            "0/8",
            "--out",
            s(&d),
        ])
        .output()
        .unwrap());
    let e = fails(
        &bin()
            .args(["merge", s(&d), "--out", s(&dir.path().join("m"))])
            .output()
            .unwrap(),
    );
    assert!(
        e.contains("7 of the sweep's 8 shards are missing (1/8, 2/8, 3/8, 4/8, 5/8, ...)"),
        "{e}"
    );
}

/// Rewrites line `line` (1-based, after the header) of `csv`'s field `field` to `value`.
fn edit_row(csv: &Path, line: usize, field: usize, value: &str) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[line].split(',').map(String::from).collect();
    f[field] = value.into();
    lines[line] = f.join(",");
    std::fs::write(csv, lines.join("\n") + "\n").unwrap();
}

#[test]
fn merge_refuses_edited_tables_and_impossible_rows() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    let shards = two_shards(dir.path(), &sc, "2");
    let csv = shards[0].join("compare.csv");
    let manifest = shards[0].join("shard.json");
    let (good_csv, good_manifest) = (
        std::fs::read(&csv).unwrap(),
        std::fs::read(&manifest).unwrap(),
    );
    let merge = || {
        bin()
            .arg("merge")
            .args(&shards)
            .args(["--out", s(&dir.path().join("m"))])
            .output()
            .unwrap()
    };
    // a hand edit is caught by the digest the manifest records
    edit_row(&csv, 2, 4, "0.5");
    assert!(fails(&merge()).contains("SHA-256"));
    // ... and an edit that also fixes the digest by the row checks
    // (fields: strategy,seed,iteration,time,detected_fraction,distance,min_separation,targets_found)
    let cases = [
        (2, 4, "7.5", "outside [0, 1]"),
        (2, 4, "-3", "outside [0, 1]"),
        (2, 4, "inf", "outside [0, 1]"),
        (3, 4, "0", "it never falls"),
        (2, 5, "-100", "distance -100"),
        (2, 6, "-1", "min separation -1"),
        (1, 3, "5", "a start row at time 5"),
        (2, 7, "4000000000", "4000000000 targets found of 3 hidden"),
    ];
    for (line, field, value, want) in cases {
        std::fs::write(&csv, &good_csv).unwrap();
        if (line, field) == (3, 4) {
            // the fraction must really fall: make the row before it the largest
            edit_row(&csv, 2, 4, "0.99");
        }
        edit_row(&csv, line, field, value);
        let digest = {
            use sha2::Digest;
            let d = sha2::Sha256::digest(std::fs::read(&csv).unwrap());
            d.iter().map(|b| format!("{b:02x}")).collect::<String>()
        };
        std::fs::write(&manifest, &good_manifest).unwrap();
        edit_json(&manifest, |v| v["rows_sha256"] = digest.into());
        let e = fails(&merge());
        assert!(e.contains(want), "{value}: {e}");
        assert!(
            e.contains("which no run produces") || e.contains("goes back"),
            "{e}"
        );
    }
    std::fs::write(&csv, &good_csv).unwrap();
    std::fs::write(&manifest, &good_manifest).unwrap();
    ok(&merge());
}

#[test]
fn a_compare_rerun_refuses_an_impossible_run_file() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    let out = dir.path().join("c");
    let args = |out: &Path| {
        let mut c = bin();
        c.args(["compare", s(&sc), "--strategies", "greedy", "--seeds", "1"])
            .args(["--backend", "cpu", "--quiet", "--out", s(out)]);
        c
    };
    ok(&args(&out).output().unwrap());
    let run = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    edit_row(&run, 2, 4, "7.5");
    let e = fails(&args(&out).output().unwrap());
    assert!(e.contains("outside [0, 1]"), "{e}");
}

#[test]
fn merge_out_refuses_another_sweeps_shard_directory() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    let a = two_shards(&dir.path().join("a"), &sc, "2");
    let b = two_shards(&dir.path().join("b"), &sc, "3");
    let before = snapshot(&b[1]);
    let e = fails(
        &bin()
            .arg("merge")
            .args(&a)
            .args(["--out", s(&b[1])])
            .output()
            .unwrap(),
    );
    assert!(e.contains("is a compare directory"), "{e}");
    assert_eq!(snapshot(&b[1]), before);
}

/// Runs `cmd` with its address space limited to `bytes` (`ulimit -v`, RLIMIT_AS).
fn with_address_limit(cmd: &mut Command, bytes: u64) -> Output {
    use std::os::unix::process::CommandExt;
    // SAFETY: setrlimit is async-signal-safe and touches only the child.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: bytes as libc::rlim_t,
                rlim_max: bytes as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.env_remove("PODSEARCH_MEMORY_LIMIT").output().unwrap()
}

/// `run SC --out OUT` on the CPU, without figures.
fn run_cmd(sc: &Path, out: &Path) -> Command {
    let mut c = bin();
    c.args([
        "run",
        s(sc),
        "--backend",
        "cpu",
        "--no-figures",
        "--out",
        s(out),
    ]);
    c
}

/// [`run_cmd`], run.
fn run_cpu(sc: &Path, out: &Path) -> Output {
    run_cmd(sc, out).output().unwrap()
}

/// [`run_cmd`] under an address space of `bytes`.
fn run_with_address_limit(sc: &Path, out: &Path, bytes: u64) -> Output {
    with_address_limit(&mut run_cmd(sc, out), bytes)
}

#[test]
fn memory_admission_counts_the_address_space_limit() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("big.toml");
    // 12000 x 12000 cells need about 6.4 GiB; the TOML itself is small
    let o = bin()
        .args([
            "generate",
            "--size",
            "12000",
            "--robots",
            "4",
            "--out",
            s(&sc),
        ])
        .env("PODSEARCH_MEMORY_LIMIT", "1000000000")
        .output()
        .unwrap();
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stderr).contains("note: not loaded"));
    let o = run_with_address_limit(&sc, &dir.path().join("o"), 3_000_000_000);
    let e = fails(&o);
    assert!(e.contains("needs about") && e.contains("available"), "{e}");
}

#[test]
fn a_sweep_with_a_million_targets_per_run_is_summarised_within_a_small_address_space() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    // 96 seeds x 2^20 targets: one f64 per target, as the summary once held them, would be
    // 768 MiB in one block (that aborted under this limit)
    let o = with_address_limit(
        bin()
            .args(["compare", s(&sc), "--strategies", "greedy", "--seeds", "96"])
            .args([
                "--targets",
                "1048576",
                "--time-budget",
                "0.5",
                "--jobs",
                "1",
            ])
            .args([
                "--backend",
                "cpu",
                "--quiet",
                "--out",
                s(&dir.path().join("c")),
            ]),
        700_000_000,
    );
    let table = ok(&o);
    assert!(table.contains("greedy"), "{table}");
    let summary = std::fs::read_to_string(dir.path().join("c/summary.csv")).unwrap();
    let header: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = summary.lines().nth(1).unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "targets_hidden").unwrap();
    assert_eq!(row[col], (96u64 << 20).to_string(), "targets_hidden");
    assert!(!dir.path().join("c/podsearch.lock").exists());
}

#[test]
fn generate_checks_its_options_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g.toml");
    for (args, want) in [
        (
            vec!["--size", "1", "--robots", "2"],
            "--size 1: must be in 8..=",
        ),
        (vec!["--size", "65537", "--robots", "2"], "--size 65537"),
        (vec!["--size", "16", "--robots", "0"], "--robots 0"),
        (
            vec![
                "--size",
                "16",
                "--robots",
                "2",
                "--seed",
                "18446744073709551615",
            ],
            "--seed 18446744073709551615: must be in 0..=9223372036854775807",
        ),
        (
            vec!["--size", "16", "--robots", "2", "--iterations", "0"],
            "--iterations 0",
        ),
    ] {
        let o = bin()
            .arg("generate")
            .args(&args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let e = fails(&o);
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!out.exists(), "nothing written");
    }
    // the largest seed a TOML holds works, and the file it names is there and loads
    let o = bin()
        .args([
            "generate",
            "--size",
            "16",
            "--robots",
            "2",
            "--seed",
            "9223372036854775807",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    ok(&o);
    podsearch::Scenario::load(&out).unwrap();
    // a side this machine cannot hold is still written (the TOML is small), with a note
    let huge = dir.path().join("huge.toml");
    let o = bin()
        .args([
            "generate",
            "--size",
            "65536",
            "--robots",
            "2",
            "--out",
            s(&huge),
        ])
        .output()
        .unwrap();
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stderr).contains("note: not loaded"));
    assert!(std::fs::metadata(&huge).unwrap().len() < 1 << 20);
}

#[test]
fn pooled_target_times_equal_the_expanded_list() {
    use podsearch::cli::sweep::{detection_times, median, percentile, Row};
    // random runs, each target's time listed out one by one as the old summary did
    let mut x = 7u64;
    let mut rnd = |n: u64| {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 33) % n
    };
    for case in 0..200 {
        let targets = rnd(6) as usize;
        let runs: Vec<Vec<Row>> = (0..1 + rnd(5))
            .map(|seed| {
                let mut found = 0u32;
                (0..1 + rnd(6))
                    .map(|k| {
                        if k > 0 {
                            found = (found + rnd(3) as u32).min(targets as u32);
                        }
                        Row {
                            strategy: "greedy".into(),
                            seed,
                            iteration: k as i64 - 1,
                            time: k as f64 * 0.5,
                            detected_fraction: 0.0,
                            distance: 0.0,
                            min_separation: f64::INFINITY,
                            targets_found: found,
                            looks: 0,
                            busy: 0.0,
                            robot_time: 0.0,
                            overhead: 0.0,
                            goals: 0,
                        }
                    })
                    .collect()
            })
            .collect();
        let budget = rnd(4) as f64 * 0.5;
        let mut expanded = Vec::new();
        for r in &runs {
            let within: Vec<&Row> = r.iter().take_while(|x| x.time <= budget).collect();
            for j in 1..=targets as u32 {
                expanded.push(
                    within
                        .iter()
                        .find(|x| x.targets_found >= j)
                        .map_or(f64::INFINITY, |x| x.time),
                );
            }
        }
        let pooled = detection_times(&runs, targets, budget);
        assert_eq!(pooled.total() as usize, expanded.len(), "case {case}");
        assert_eq!(pooled.median(), median(&expanded), "case {case}");
        let finite = expanded.iter().filter(|t| t.is_finite()).count();
        assert_eq!(pooled.finite() as usize, finite, "case {case}");
        if !expanded.is_empty() {
            expanded.sort_by(f64::total_cmp);
            for p in [0.0, 0.1, 0.37, 0.9, 1.0] {
                assert_eq!(
                    pooled.percentile(p),
                    Some(percentile(&expanded, p)),
                    "case {case}"
                );
            }
        }
    }
}

/// A run's earlier files are checked before any goes: an input kept in the output folder under
/// a name a run writes (the scenario as `run.json`, a POD map as `final_pod.npy`) is refused,
/// and so is a directory under such a name, with the earlier run intact.
#[test]
fn a_fresh_run_checks_the_earlier_runs_files_before_removing_any() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small(dir.path());
    let out = dir.path().join("o");
    ok(&run_cpu(&sc, &out));
    // the scenario under the manifest's name
    std::fs::copy(&sc, out.join("run.json")).unwrap();
    // a scenario whose POD map is the earlier run's final map
    let next = dir.path().join("next.toml");
    let text = SMALL.replace(
        "gaussians = [{ x = 8.0, y = 8.0, sigma = 2.0, weight = 1.0 }]\nfloor = 0.01",
        "file = \"o/final_pod.npy\"",
    );
    assert!(
        text.contains("final_pod.npy"),
        "SMALL has the gaussian line"
    );
    std::fs::write(&next, &text).unwrap();
    let before = snapshot(dir.path());
    for scenario in [out.join("run.json"), next] {
        let o = run_cpu(&scenario, &out);
        let e = fails(&o);
        assert!(e.contains("is an input of this command"), "{e}");
        assert_eq!(snapshot(dir.path()), before, "{}", scenario.display());
    }
    // a link under a run file's name that leads to an input
    std::fs::rename(out.join("final_pod.npy"), dir.path().join("pod.npy")).unwrap();
    std::os::unix::fs::symlink("../pod.npy", out.join("final_pod.npy")).unwrap();
    let linked = dir.path().join("linked.toml");
    std::fs::write(&linked, text.replace("o/final_pod.npy", "pod.npy")).unwrap();
    let before = snapshot(dir.path());
    let e = fails(&run_cpu(&linked, &out));
    assert!(e.contains("is an input of this command"), "{e}");
    assert_eq!(snapshot(dir.path()), before, "a link to an input");
    // a directory under a run file's name
    std::fs::copy(&sc, out.join("run.json")).unwrap();
    ok(&run_cpu(&sc, &out));
    std::fs::remove_file(out.join("metrics.json")).unwrap();
    std::fs::create_dir(out.join("metrics.json")).unwrap();
    let before = snapshot(dir.path());
    let o = run_cpu(&sc, &out);
    let e = fails(&o);
    assert!(e.contains("exists and is a directory"), "{e}");
    assert_eq!(snapshot(dir.path()), before);
}

/// An atomic write's temporary file is created new: a file already there under the name an
/// older version used (`NAME.partial.EXT`) is left as it was, and nothing else stays behind.
#[test]
fn atomic_writes_leave_files_beside_the_output_alone() {
    let dir = tempfile::tempdir().unwrap();
    let mine = dir.path().join("g.partial.toml");
    std::fs::write(&mine, "mine").unwrap();
    let g = dir.path().join("g.toml");
    ok(&bin()
        .args(["generate", "--size", "10", "--robots", "1", "--out", s(&g)])
        .output()
        .unwrap());
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "mine");
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    assert!(std::fs::read_to_string(&g).unwrap().contains("[grid]"));
}

/// A map file's size is admitted from its header, before its pixels are decoded or a grid
/// or map of that size is allocated: a small PNG of 12000 x 12000 pixels under an address
/// space of 1 GB is a clean error naming the image, not an abort.
#[test]
fn a_map_image_too_large_for_memory_is_refused_from_its_header() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("big.png");
    image::GrayImage::from_pixel(12000, 12000, image::Luma([254]))
        .save(&png)
        .unwrap();
    std::fs::write(
        dir.path().join("big.yaml"),
        "image: big.png\nmode: trinary\nresolution: 0.05\norigin: [0.0, 0.0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
    )
    .unwrap();
    let sc = dir.path().join("big.toml");
    std::fs::write(
        &sc,
        "name = \"big\"\n[grid]\nmap = \"big.yaml\"\n[pod]\ngaussians = [{ x = 10.0, y = 10.0, sigma = 5.0, weight = 1.0 }]\n[robots]\nrandom = 1\n[search]\nbeta = 0.2\nsensing_radius = 1.0\nu_max = 1.0\nsamples = 20\niterations = 1\nseed = 3\n",
    )
    .unwrap();
    let o = run_with_address_limit(&sc, &dir.path().join("o"), 1_000_000_000);
    let e = fails(&o);
    assert!(
        e.contains("big.png") && e.contains("needs about") && e.contains("available"),
        "{e}"
    );
}
