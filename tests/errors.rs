//! Bad input gets a clear error that names the file, the field and the value; the CLI exits
//! non-zero without a panic.

use podsearch::Scenario;
use std::path::{Path, PathBuf};
use std::process::Command;

const GOOD: &str = r#"
[grid]
width = 20
height = 10
[[obstacles]]
points = [[2.0, 2.0], [6.0, 2.0], [6.0, 6.0], [2.0, 6.0]]
[pod]
gaussians = [{ x = 10.0, y = 5.0, sigma = 3.0, weight = 1.0 }]
[robots]
positions = [[10.5, 5.5], [15.5, 2.5]]
[search]
beta = 0.2
sensing_radius = 1.0
u_max = 1.0
samples = 50
iterations = 3
seed = 1
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn npy_f64(path: &Path, h: usize, w: usize, vals: &[f64]) {
    use npyz::WriterBuilder;
    let f = std::fs::File::create(path).unwrap();
    let mut wr = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[h as u64, w as u64])
        .writer(f)
        .begin_nd()
        .unwrap();
    wr.extend(vals.iter().copied()).unwrap();
    wr.finish().unwrap();
}

/// Loads `text` and checks the error names the file, the field and the given fragments.
fn expect_error(text: &str, must: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "s.toml", text);
    let e = Scenario::load(&p).expect_err("must fail").to_string();
    for m in must {
        assert!(e.contains(m), "error `{e}` lacks `{m}`");
    }
    // the CLI: non-zero, message on stderr, no panic
    let out = Command::new(env!("CARGO_BIN_EXE_podsearch"))
        .args([
            "run",
            p.to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
            "--backend",
            "cpu",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(must[0]), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "stderr: {stderr}");
}

#[test]
fn good_scenario_loads() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "s.toml", GOOD);
    let sc = Scenario::load(&p).unwrap();
    assert_eq!(sc.robots.len(), 2);
    // the square obstacle blocks the cells whose centres are inside it
    assert!(!sc.grid.is_free(3, 3) && sc.grid.is_free(1, 1) && sc.grid.is_free(6, 6));
}

#[test]
fn beta_outside_range() {
    expect_error(
        &GOOD.replace("beta = 0.2", "beta = 1.5"),
        &["s.toml", "search.beta", "1.5"],
    );
    expect_error(
        &GOOD.replace("beta = 0.2", "beta = 0.0"),
        &["s.toml", "search.beta", "0"],
    );
}

#[test]
fn robot_inside_an_obstacle_or_outside_the_grid() {
    expect_error(
        &GOOD.replace("[10.5, 5.5]", "[3.5, 3.5]"),
        &["s.toml", "robots.positions[0]", "3.5", "obstacle"],
    );
    expect_error(
        &GOOD.replace("[15.5, 2.5]", "[25.0, 2.5]"),
        &["s.toml", "robots.positions[1]", "25", "outside"],
    );
    expect_error(
        &GOOD.replace("[15.5, 2.5]", "[10.7, 5.2]"),
        &["s.toml", "robots.positions[1]", "shares cell"],
    );
}

#[test]
fn malformed_toml() {
    expect_error(
        &GOOD.replace("beta = 0.2", "beta = = 0.2"),
        &["s.toml", "line"],
    );
    expect_error(
        &GOOD.replace("beta = 0.2", "betta = 0.2"),
        &["s.toml", "betta"],
    );
}

#[test]
fn missing_files() {
    expect_error(
        &GOOD.replace("width = 20\nheight = 10", "map = \"nope.map\""),
        &["s.toml", "grid.map", "nope.map", "not found"],
    );
    expect_error(
        &GOOD.replace(
            "gaussians = [{ x = 10.0, y = 5.0, sigma = 3.0, weight = 1.0 }]",
            "file = \"missing.npy\"",
        ),
        &["s.toml", "pod.file", "missing.npy"],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_podsearch"))
        .args([
            "run",
            dir.path().join("absent.toml").to_str().unwrap(),
            "--backend",
            "cpu",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("absent.toml"));
}

#[test]
fn bad_pod_arrays() {
    let dir = tempfile::tempdir().unwrap();
    let text = GOOD.replace(
        "gaussians = [{ x = 10.0, y = 5.0, sigma = 3.0, weight = 1.0 }]",
        "file = \"pod.npy\"",
    );
    let p = write(dir.path(), "s.toml", &text);
    // negative
    let mut v = vec![0.5; 200];
    v[23] = -1.0;
    npy_f64(&dir.path().join("pod.npy"), 10, 20, &v);
    let e = Scenario::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("pod.npy") && e.contains("pod.file") && e.contains("-1") && e.contains("[1, 3]"),
        "{e}"
    );
    // NaN
    v[23] = f64::NAN;
    npy_f64(&dir.path().join("pod.npy"), 10, 20, &v);
    let e = Scenario::load(&p).unwrap_err().to_string();
    assert!(e.contains("NaN"), "{e}");
    // size mismatch
    npy_f64(&dir.path().join("pod.npy"), 20, 10, &vec![0.5; 200]);
    let e = Scenario::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("pod.npy") && e.contains("[20, 10]") && e.contains("[10, 20]"),
        "{e}"
    );
    // a good one loads and keeps the values (zero on the obstacle)
    npy_f64(&dir.path().join("pod.npy"), 10, 20, &vec![0.5; 200]);
    let sc = Scenario::load(&p).unwrap();
    assert_eq!(sc.pod[0], 0.5);
    assert_eq!(sc.pod[3 * 20 + 3], 0.0);
}

#[test]
fn cli_navfn_and_voronoi_reject_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "s.toml", GOOD);
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_podsearch"))
            .args(args)
            .output()
            .unwrap()
    };
    let nav = dir.path().join("nav.npy");
    let o = run(&[
        "navfn",
        p.to_str().unwrap(),
        "--robot",
        "5",
        "--goal",
        "1,1",
        "--out",
        nav.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--robot 5"));
    let o = run(&[
        "navfn",
        p.to_str().unwrap(),
        "--robot",
        "0",
        "--goal",
        "x",
        "--out",
        nav.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("COL,ROW"));
    let o = run(&[
        "navfn",
        p.to_str().unwrap(),
        "--robot",
        "0",
        "--goal",
        "19,0",
        "--out",
        nav.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("not a corner"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_scenario_that_does_not_fit_in_memory_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "huge.toml",
        "[grid]\nwidth = 30000\nheight = 30000\n[pod]\ngaussians = [{ x = 5.0, y = 5.0, sigma = 2.0 }]\n[robots]\npositions = [[1.5, 1.5]]\n[search]\nbeta = 0.2\nsensing_radius = 1.0\nu_max = 1.0\nsamples = 10\niterations = 1\n",
    );
    let t0 = std::time::Instant::now();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
        .env("PODSEARCH_MEMORY_LIMIT", (4u64 << 30).to_string())
        .args([
            "run",
            p.to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    // 9e8 cells x 48 B = 40.2 GiB against the 4 GiB allowed
    assert!(
        err.contains("huge.toml")
            && err.contains("`grid`")
            && err.contains("40.2 GiB")
            && err.contains("4.0 GiB"),
        "{err}"
    );
    assert!(
        t0.elapsed().as_secs() < 20,
        "refused quickly, not after allocating"
    );
    // `generate` writes a scenario too big to run here (the TOML is small), and says so
    let out = dir.path().join("gen.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
        .env("PODSEARCH_MEMORY_LIMIT", (1u64 << 30).to_string())
        .args([
            "generate",
            "--size",
            "65536",
            "--robots",
            "4",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.exists());
    assert!(err.contains("needs about") && err.contains("GiB"), "{err}");
    // the estimate itself: linear in cells, samples and robots
    use podsearch::admission::{estimate, BYTES_PER_CELL, BYTES_PER_ROBOT, BYTES_PER_SAMPLE};
    assert_eq!(
        estimate(1000, 3, 7),
        1000 * BYTES_PER_CELL + 21 * BYTES_PER_SAMPLE + 3 * BYTES_PER_ROBOT
    );
}

#[test]
fn pod_totals_that_would_overflow_and_command_line_caps_are_refused() {
    use podsearch::scenario::{gaussian_pod, Gaussian, MAX_ITERATIONS};
    let grid = podsearch::grid::Grid::new(40, 40);
    let mut pod = gaussian_pod(
        &grid,
        &[Gaussian {
            x: 5.0,
            y: 5.0,
            sigma: 3.0,
            weight: 1.0,
        }],
        0.1,
    );
    let params = podsearch::SearchParams::default();
    // values near f32::MAX: each is finite, their sum is not
    for v in pod.iter_mut() {
        *v *= 3.0e38;
        *v = v.min(f32::MAX);
    }
    let sc = podsearch::Scenario::new(
        grid.clone(),
        pod.clone(),
        vec![[20.5, 20.5]],
        params.clone(),
    );
    let e = sc.validate().unwrap_err().to_string();
    assert!(
        e.contains("`pod`") && e.contains("scale the map down"),
        "{e}"
    );
    // scaled down it runs, and the detected fraction is a number
    for v in pod.iter_mut() {
        *v /= 3.0e38;
    }
    let sc = podsearch::Scenario::new(grid.clone(), pod, vec![[20.5, 20.5]], params.clone());
    let mut sim = podsearch::Simulation::new(&sc).unwrap();
    assert!(sim.step().unwrap().detected_fraction.is_finite());
    // --iterations beyond the scenario file's cap is refused by name
    let dir = tempfile::tempdir().unwrap();
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
        .args([
            "run",
            paper.to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ])
        .args([
            "--iterations",
            &(MAX_ITERATIONS + 1).to_string(),
            "--no-figures",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("search.iterations") && err.contains(&(MAX_ITERATIONS + 1).to_string()),
        "{err}"
    );
}

#[test]
fn toml_type_errors_are_one_line_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"),
    )
    .unwrap();
    for (from, to, field) in [
        ("beta = 0.2", "beta = \"x\"", "search.beta"),
        ("width = 30", "width = \"30\"", "grid.width"),
        ("iterations = 75", "iterations = 7.5", "search.iterations"),
    ] {
        let p = write(dir.path(), "t.toml", &good.replace(from, to));
        let e = podsearch::Scenario::load(&p).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(
            e.contains("t.toml") && e.contains(field) && e.contains("line"),
            "{e}"
        );
    }
    for (v, field) in [("dt = 1e308", "search.dt"), ("dt = 1e-320", "search.dt")] {
        let p = write(
            dir.path(),
            "d.toml",
            &good.replace("seed = 1\n", &format!("seed = 1\n{v}\n")),
        );
        let e = podsearch::Scenario::load(&p).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
    let p = write(
        dir.path(),
        "u.toml",
        &good.replace("u_max = 1.0", "u_max = 1e308"),
    );
    let e = podsearch::Scenario::load(&p).unwrap_err().to_string();
    assert!(e.contains("search.u_max") && e.contains("1e308"), "{e}");
}

#[test]
fn a_point_is_exactly_two_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"),
    )
    .unwrap();
    for (from, to, field) in [
        (
            "[13.6, 14.2], [16.3, 13.8]",
            "[13.6, 14.2, 1.0], [16.3, 13.8]",
            "robots.positions",
        ),
        (
            "[4.0, 18.0], [12.0, 18.0]",
            "[4.0, 18.0, 5.0], [12.0, 18.0]",
            "obstacles[0].points",
        ),
        (
            "[13.6, 14.2], [16.3, 13.8]",
            "[13.6], [16.3, 13.8]",
            "robots.positions",
        ),
    ] {
        assert!(good.contains(from));
        let p = write(dir.path(), "p.toml", &good.replace(from, to));
        let e = podsearch::Scenario::load(&p).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("two numbers"), "{e}");
    }
}

/// A float32 `.npy` array of any shape.
fn npy_f32(path: &Path, shape: &[u64], vals: &[f32]) {
    use npyz::WriterBuilder;
    let f = std::fs::File::create(path).unwrap();
    let mut wr = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(f)
        .begin_nd()
        .unwrap();
    wr.extend(vals.iter().copied()).unwrap();
    wr.finish().unwrap();
}

#[test]
fn bad_motion_tables() {
    let with = |motion: &str| format!("{GOOD}[pod.motion]\n{motion}\n");
    expect_error(
        &with("drift = [0.1, 0.2, 0.3]"),
        &["s.toml", "pod.motion.drift", "[vx, vy]", "got 3"],
    );
    expect_error(
        &with("drift = [0.1]"),
        &["s.toml", "pod.motion.drift", "got 1"],
    );
    expect_error(
        &with("drift = [0.1, nan]"),
        &["s.toml", "pod.motion.drift", "NaN"],
    );
    expect_error(
        &with("drift = [5000.0, 0.0]"),
        &["s.toml", "pod.motion.drift", "5000"],
    );
    expect_error(
        &with("diffusion = -0.5"),
        &["s.toml", "pod.motion.diffusion", "-0.5"],
    );
    expect_error(
        &with("diffusion = nan"),
        &["s.toml", "pod.motion.diffusion", "NaN"],
    );
    expect_error(
        &with("drift = [0.1, 0.0]\nfield = \"current.npy\""),
        &["s.toml", "pod.motion", "not both"],
    );
    expect_error(&with(""), &["s.toml", "pod.motion", "drift"]);
    expect_error(&with("drift = [0.1, 0.0]\nspeed = 3"), &["s.toml", "speed"]);
    expect_error(
        &with("field = \"missing.npy\""),
        &["s.toml", "pod.motion.field", "missing.npy", "not found"],
    );
    // 40 control steps of 0.5 at the largest diffusion: 80,000 sub-steps an iteration
    expect_error(
        &with("diffusion = 1000.0"),
        &["s.toml", "pod.motion", "sub-steps", "4096"],
    );
}

#[test]
fn bad_motion_fields() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{GOOD}[pod.motion]\nfield = \"current.npy\"\ndiffusion = 0.01\n");
    let p = write(dir.path(), "s.toml", &text);
    let f = dir.path().join("current.npy");
    let load = || Scenario::load(&p).unwrap_err().to_string();
    // wrong shapes: 2-D, transposed, three components
    npy_f32(&f, &[10, 20], &[0.0; 200]);
    let e = load();
    assert!(
        e.contains("current.npy") && e.contains("pod.motion.field") && e.contains("[10, 20]"),
        "{e}"
    );
    assert!(e.contains("[10, 20, 2]"), "{e}");
    npy_f32(&f, &[20, 10, 2], &[0.0; 400]);
    assert!(load().contains("[20, 10, 2]"));
    npy_f32(&f, &[10, 20, 3], &[0.0; 600]);
    assert!(load().contains("[10, 20, 3]"));
    // not float32
    npy_f64(&f, 10, 40, &[0.0; 400]);
    let e = load();
    assert!(e.contains("current.npy") && e.contains("float32"), "{e}");
    // a non-finite value, named by its index
    let mut v = vec![0.1f32; 400];
    v[2 * 40 + 2 * 3 + 1] = f32::INFINITY;
    npy_f32(&f, &[10, 20, 2], &v);
    let e = load();
    assert!(
        e.contains("pod.motion.field") && e.contains("inf") && e.contains("[2, 3, 1]"),
        "{e}"
    );
    // a good one loads: row 2, col 3 holds [vx, vy]
    v[2 * 40 + 2 * 3] = 0.25;
    v[2 * 40 + 2 * 3 + 1] = -0.5;
    npy_f32(&f, &[10, 20, 2], &v);
    let sc = Scenario::load(&p).unwrap();
    let m = sc.motion.unwrap();
    assert_eq!(m.field.as_ref().unwrap()[2 * 20 + 3], [0.25, -0.5]);
    assert_eq!(m.diffusion, 0.01);
    assert_eq!(m.drift, [0.0, 0.0]);
}

#[test]
fn motion_and_baseline_strategies_count_in_the_memory_estimate() {
    // drift-castaway (200 x 200): a limit that holds the static run but not the motion
    // model's rates, and one that holds the run but not a baseline's copies of the map
    use podsearch::admission::{estimate, BYTES_PER_MOTION_CELL, BYTES_PER_STRATEGY_CELL};
    let dir = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios");
    let sc = podsearch::Scenario::load(root.join("drift-castaway.toml")).unwrap();
    let cells = sc.grid.cells() as u64;
    let base = estimate(cells, sc.robots.len() as u64, sc.params.samples as u64);
    let run = |limit: u64, extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
            .env("PODSEARCH_MEMORY_LIMIT", limit.to_string())
            .args(["run", root.join("drift-castaway.toml").to_str().unwrap()])
            .args(["--out", dir.path().join("o").to_str().unwrap()])
            .args(["--iterations", "1", "--no-figures", "--backend", "cpu"])
            .args(extra)
            .output()
            .unwrap()
    };
    let with_motion = base + cells * BYTES_PER_MOTION_CELL;
    let o = run(with_motion - 1, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("drift-castaway.toml") && err.contains("memory"),
        "{err}"
    );
    let o = run(with_motion, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the baseline adds its own per-cell bytes on top of the static estimate
    let o = run(with_motion, &["--strategy", "greedy"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("strategy greedy") && err.contains("memory"),
        "{err}"
    );
    assert!(run(
        with_motion.max(base + cells * BYTES_PER_STRATEGY_CELL),
        &["--strategy", "voronoi-mc"]
    )
    .status
    .success());
}

#[test]
fn missing_unknown_and_unsearchable_inputs_get_one_clear_line() {
    // the table and the field that are missing (not the table before it)
    expect_error(
        &GOOD.replace("u_max = 1.0\n", ""),
        &["field `search.u_max`: missing", "s.toml"],
    );
    expect_error(
        &GOOD.replace("sensing_radius = 1.0\n", ""),
        &["field `search.sensing_radius`: missing"],
    );
    // a missing table of the top level is named alone (not after the key or table that
    // happens to stand at the start of the file), whether or not the file starts with a table
    for table in ["grid", "pod", "robots", "search"] {
        let start = GOOD.find(&format!("[{table}]\n")).unwrap();
        let end = GOOD[start + 1..]
            .find("\n[")
            .map_or(GOOD.len(), |i| start + 1 + i + 1);
        let without = format!("{}{}", &GOOD[..start], &GOOD[end..]);
        let field = format!("field `{table}`: missing");
        expect_error(&without, &[&field, "s.toml"]);
        expect_error(&format!("name = \"x\"\n{without}"), &[&field]);
        expect_error(without.trim_start(), &[&field]);
    }
    // a table written first that lacks a key named like a top-level table is that table's
    expect_error(
        &format!("[[comm_cuts]]\nstart = 0.0\nend = 1.0\n{GOOD}"),
        &["field `comm_cuts", "robots`: missing"],
    );
    // an unknown key: the nearest key and every key of the table
    expect_error(
        &GOOD.replace("iterations = 3", "iteration = 3"),
        &[
            "did you mean `iterations`?",
            "field `search.iteration`",
            "sample_attempts, candidates, sensing",
        ],
    );
    // the field the user wrote, its value and the rule
    expect_error(
        &GOOD.replace("samples = 50", "alpha = 1e-300\nconfidence = 0.98"),
        &["field `search.alpha`: 1e-300", "1048576 samples"],
    );
    // nothing to search
    expect_error(
        &GOOD.replace("weight = 1.0", "weight = 0.0"),
        &[
            "`pod`: the map has no probability mass on free cells",
            "nothing to search",
        ],
    );
    expect_error(
        &GOOD.replace("[10.5, 5.5]", "[-1e-300, 5.5]"),
        &["(-1e-300, 5.5) is outside the 20 x 10 grid"],
    );
}
