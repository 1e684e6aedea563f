//! The command line end to end: `voronoi` and `navfn` write what the brute-force references
//! compute, `run` writes every output, and backend selection behaves as documented.

mod common;
use common::*;
use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_podsearch"))
}

fn read_npy<T: npyz::Deserialize>(p: &Path) -> (Vec<u64>, Vec<T>) {
    let bytes = std::fs::read(p).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = npy.shape().to_vec();
    (shape, npy.into_vec::<T>().unwrap())
}

fn paper() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml")
}

#[test]
fn voronoi_and_navfn_write_the_reference_arrays() {
    let dir = tempfile::tempdir().unwrap();
    let sc = podsearch::Scenario::load(paper()).unwrap();
    let (w, h) = (sc.grid.width, sc.grid.height);
    let labels_path = dir.path().join("labels.npy");
    let o = bin()
        .args([
            "voronoi",
            paper().to_str().unwrap(),
            "--out",
            labels_path.to_str().unwrap(),
            "--backend",
            "cpu",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (shape, labels) = read_npy::<i32>(&labels_path);
    assert_eq!(shape, vec![h as u64, w as u64]);
    let mut expect = brute_force_labels(&sc.grid, &sc.robots);
    for (i, p) in sc.robots.iter().enumerate() {
        expect[p[1] as usize * w + p[0] as usize] = i as i32;
    }
    assert_eq!(labels, expect);
    // robot 1's navigation function to a corner of one of its cells
    let cell = labels.iter().position(|&l| l == 1).unwrap();
    let goal = (cell % w, cell / w);
    let nav_path = dir.path().join("nav.npy");
    let o = bin()
        .args([
            "navfn",
            paper().to_str().unwrap(),
            "--robot",
            "1",
            "--goal",
            &format!("{},{}", goal.0, goal.1),
            "--out",
            nav_path.to_str().unwrap(),
            "--backend",
            "cpu",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (shape, nav) = read_npy::<f32>(&nav_path);
    assert_eq!(shape, vec![h as u64 + 1, w as u64 + 1]);
    assert_eq!(nav, brute_force_bfs(&labels, w, h, 1, goal));
}

#[test]
fn run_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = bin()
        .args([
            "run",
            paper().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--iterations",
            "6",
            "--seed",
            "3",
            "--backend",
            "cpu",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "metrics.json",
        "trajectories.csv",
        "final_pod.npy",
        "fig1_pod.png",
        "fig2_partition.png",
        "fig3_navfn_robot0.png",
        "fig3_navfn_robot3.png",
        "detected_fraction.png",
        "metrics.jsonl",
        "run.json",
        // a small map: animated without --animate
        "search.gif",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // the summary: detected fraction, time and where the files are
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("POS")
            && stdout.contains("% (the detected fraction of the probability of containment) in"),
        "{stdout}"
    );
    let wrote = stdout
        .lines()
        .find(|l| l.starts_with("wrote into "))
        .unwrap_or_else(|| panic!("no file list: {stdout}"));
    assert!(wrote.contains(out.to_str().unwrap()), "{wrote}");
    for f in ["metrics.json", "fig1_pod.png", "search.gif"] {
        assert!(wrote.contains(f), "{wrote}");
    }
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    let its: Vec<serde_json::Value> = std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(its.len(), 6);
    assert_eq!(m["iterations_done"], 6);
    assert_eq!(m["interrupted"], false);
    assert!(!out.join("podsearch.lock").exists(), "the lock is released");
    assert_eq!(m["params"]["seed"], 3);
    assert_eq!(m["backend"]["kind"], "cpu");
    for key in ["labels", "sampling", "navfn", "control", "sensing", "total"] {
        assert!(m["stage_median_seconds"][key].as_f64().unwrap() >= 0.0);
    }
    // detected fraction = 1 - mass / initial mass, as recorded
    let m0 = m["initial_mass"].as_f64().unwrap();
    for it in &its {
        let f = 1.0 - it["mass"].as_f64().unwrap() / m0;
        assert!((f - it["detected_fraction"].as_f64().unwrap()).abs() < 1e-12);
    }
    // trajectories: one row per robot per step plus the starts; the last rows end where the
    // metrics say the robots ended
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let steps: u64 = its
        .iter()
        .flat_map(|it| {
            it["robots"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r["steps"].as_u64().unwrap() + 1)
        })
        .sum();
    assert_eq!(rows.len() as u64, steps);
    let last = its.last().unwrap()["robots"].as_array().unwrap();
    for r in last {
        let id = r["id"].as_f64().unwrap();
        let end = rows
            .iter()
            .rev()
            .find(|row| row[0] == 5.0 && row[2] == id)
            .unwrap();
        assert_eq!(
            [end[3], end[4]],
            [r["end"][0].as_f64().unwrap(), r["end"][1].as_f64().unwrap()]
        );
    }
    // the final map is the initial map decayed: never larger anywhere
    let (_, fin) = read_npy::<f32>(&out.join("final_pod.npy"));
    let sc = podsearch::Scenario::load(paper()).unwrap();
    assert!(fin.iter().zip(&sc.pod).all(|(a, b)| a <= b));
    assert!(fin.iter().zip(&sc.pod).any(|(a, b)| a < b));
}

#[test]
fn backend_selection_without_an_adapter() {
    // no adapter matches this name: `gpu` is an error, `auto` falls back and says why
    let dir = tempfile::tempdir().unwrap();
    let run = |backend: &str| {
        bin()
            .env("WGPU_ADAPTER_NAME", "no-such-adapter-xyz")
            .args([
                "run",
                paper().to_str().unwrap(),
                "--out",
                dir.path().to_str().unwrap(),
                "--iterations",
                "1",
                "--no-figures",
            ])
            .args(["--backend", backend])
            .output()
            .unwrap()
    };
    let o = run("gpu");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("GPU") && !err.contains("panicked"), "{err}");
    let o = run("auto");
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("falling back to the CPU") || err.contains("CPU backend"),
        "{err}"
    );
}

#[cfg(feature = "gpu")]
#[test]
fn auto_skips_a_software_adapter_unless_it_is_named() {
    // CI's only adapter is lavapipe (a CPU rasteriser): `auto` must not pick it by itself
    let Ok(g) = podsearch::backend::GpuBackend::new() else {
        return; // no adapter at all: covered by backend_selection_without_an_adapter
    };
    let ctx = g.context().clone();
    let dir = tempfile::tempdir().unwrap();
    let run = |name: Option<&str>| {
        let mut c = bin();
        c.env_remove("WGPU_ADAPTER_NAME");
        if let Some(n) = name {
            c.env("WGPU_ADAPTER_NAME", n);
        }
        let o = c
            .args([
                "run",
                paper().to_str().unwrap(),
                "--out",
                dir.path().to_str().unwrap(),
            ])
            .args(["--iterations", "1", "--no-figures", "--backend", "auto"])
            .output()
            .unwrap();
        assert!(o.status.success());
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("metrics.json")).unwrap())
                .unwrap();
        (
            m["backend"]["kind"].as_str().unwrap().to_string(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (kind, err) = run(None);
    if ctx.is_software() {
        assert_eq!(kind, "cpu", "{err}");
        assert!(err.contains("software rasteriser"), "{err}");
        let (kind, err) = run(Some(&ctx.info.name));
        assert_eq!(kind, "gpu", "named: {err}");
    } else {
        assert_eq!(kind, "gpu", "{err}");
    }
}

#[cfg(feature = "gpu")]
#[test]
fn fits_names_the_limit_a_workload_exceeds() {
    let Ok(g) = podsearch::backend::GpuBackend::new() else {
        return;
    };
    use podsearch::backend::{GpuBackend, Workload};
    let ctx = g.context();
    let l = ctx.device.limits();
    let ok = Workload {
        cells: 1000,
        robots: 4,
        samples: 390,
        motion: false,
    };
    assert!(GpuBackend::fits(ctx, ok).is_ok());
    let big = Workload {
        cells: (l.max_storage_buffer_binding_size / 4 + 1) as usize,
        ..ok
    };
    assert!(GpuBackend::fits(ctx, big)
        .unwrap_err()
        .contains("map buffer"));
    // a moving map also needs its rates (16 bytes a cell)
    let moving = Workload {
        cells: (l.max_storage_buffer_binding_size / 16 + 1) as usize,
        motion: true,
        ..ok
    };
    assert!(GpuBackend::fits(ctx, moving)
        .unwrap_err()
        .contains("motion rates buffer"));
    let many = Workload {
        robots: l.max_compute_workgroups_per_dimension as usize + 1,
        samples: 1,
        ..ok
    };
    assert!(GpuBackend::fits(ctx, many).unwrap_err().contains("robots"));
}

#[test]
fn cli_messages_say_what_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let p = paper();
    let p = p.to_str().unwrap();
    // a mistyped subcommand, even a short one, gets a suggestion
    let o = bin().args(["rn", p]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("similar subcommand exists: 'run'"), "{err}");
    // --robot out of range names the valid ones
    let nav = |robot: &str, goal: &str, out: &Path| {
        bin()
            .args(["navfn", p, "--robot", robot, "--goal", goal, "--out"])
            .arg(out)
            .args(["--backend", "cpu"])
            .output()
            .unwrap()
    };
    let o = nav("7", "1,1", &dir.path().join("x.npy"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("4 robots, numbered 0 to 3"), "{err}");
    // a goal off the region: where the valid ones are, and the nearest
    let o = nav("1", "1,1", &dir.path().join("x.npy"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("corner vertices lie in columns"), "{err}");
    let nearest = err.split("the nearest: ").nth(1).unwrap().trim();
    let first = nearest.split(' ').next().unwrap();
    // ... and the suggested goal works, into a folder that does not exist yet
    let out = dir.path().join("new/folder/nav.npy");
    let o = nav("1", first, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.is_file());
    let out = dir.path().join("other/labels.npy");
    let o = bin()
        .args(["voronoi", p, "--out"])
        .arg(&out)
        .args(["--backend", "cpu"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.is_file());
}
