//! Hostile input: the readers refuse what would hang, exhaust memory or be misread, with an
//! error that names the file, the field and the value.

use podsearch::grid::Grid;
use podsearch::scenario::maps::{self, read_movingai, read_ros};
use podsearch::scenario::rasterize_polygon;
use podsearch::Scenario;
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

const GOOD: &str = r#"
[grid]
width = 20
height = 10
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

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Runs `f` on another thread; a regression that hangs fails here instead of hanging.
fn within<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(30))
        .unwrap_or_else(|_| panic!("{what}: no answer within 30 s (hung?)"))
}

fn mkfifo(p: &Path) {
    let st = std::process::Command::new("mkfifo")
        .arg(p)
        .status()
        .unwrap();
    assert!(st.success(), "mkfifo failed");
}

fn assert_has(e: &str, must: &[&str]) {
    for m in must {
        assert!(e.contains(m), "error `{e}` lacks `{m}`");
    }
}

fn load_err(p: &Path) -> String {
    let p = p.to_path_buf();
    within("Scenario::load", move || Scenario::load(&p))
        .expect_err("must fail")
        .to_string()
}

/// A scenario whose grid is the map file `map` and (optionally) the POD file `pod`.
fn scenario_with(dir: &Path, map: Option<&str>, pod: Option<&str>) -> PathBuf {
    let mut t = GOOD.to_string();
    if let Some(m) = map {
        t = t.replace("width = 20\nheight = 10", &format!("map = \"{m}\""));
    }
    if let Some(p) = pod {
        t = t.replace(
            "gaussians = [{ x = 10.0, y = 5.0, sigma = 3.0, weight = 1.0 }]",
            &format!("file = \"{p}\""),
        );
    }
    write(dir, "s.toml", t)
}

fn npy_bytes(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    npy_bytes_in(descr, shape, data, false)
}

/// An `.npy` file of `data` (already in the order `fortran` says).
fn npy_bytes_in(descr: &str, shape: &str, data: &[u8], fortran: bool) -> Vec<u8> {
    let order = if fortran { "True" } else { "False" };
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': ({shape}), }}");
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(h.len() as u16).to_le_bytes());
    b.extend_from_slice(h.as_bytes());
    b.extend_from_slice(data);
    b
}

const MOVINGAI: &str = "type octile\nheight 10\nwidth 20\nmap\n";

fn movingai_text() -> String {
    let mut t = MOVINGAI.to_string();
    for r in 0..10 {
        let row: String = (0..20)
            .map(|c| if (r * 7 + c * 3) % 5 == 0 { '@' } else { '.' })
            .collect();
        t += &row;
        t += "\n";
    }
    t
}

fn pgm(w: usize, h: usize, px: &[u8]) -> Vec<u8> {
    let mut b = format!("P5\n{w} {h}\n255\n").into_bytes();
    b.extend_from_slice(px);
    b
}

const YAML: &str = "image: m.pgm\nresolution: 0.05\norigin: [1.0, -2.0, 0.0]\nnegate: 0\n\
                    occupied_thresh: 0.65\nfree_thresh: 0.196\n";

// ---------------------------------------------------------------- not regular files

#[test]
fn fifo_as_scenario_map_npy_yaml_and_image_is_refused_without_hanging() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fifo = d.join("s.toml");
    mkfifo(&fifo);
    assert_has(&load_err(&fifo), &["s.toml", "FIFO"]);
    std::fs::remove_file(&fifo).unwrap();

    mkfifo(&d.join("m.map"));
    let s = scenario_with(d, Some("m.map"), None);
    assert_has(&load_err(&s), &["m.map", "FIFO"]);
    let m = d.join("m.map");
    let e = within("read_movingai", move || read_movingai(&m)).unwrap_err();
    assert_has(&e.to_string(), &["m.map", "FIFO"]);

    mkfifo(&d.join("pod.npy"));
    let s = scenario_with(d, None, Some("pod.npy"));
    assert_has(&load_err(&s), &["pod.npy", "FIFO"]);

    // a motion field
    mkfifo(&d.join("current.npy"));
    let s = write(
        d,
        "s.toml",
        format!("{GOOD}[pod.motion]\nfield = \"current.npy\"\n"),
    );
    assert_has(&load_err(&s), &["current.npy", "FIFO"]);
    std::fs::remove_file(d.join("s.toml")).unwrap();

    mkfifo(&d.join("r.yaml"));
    let y = d.join("r.yaml");
    let e = within("read_ros", move || read_ros(&y, false)).unwrap_err();
    assert_has(&e.to_string(), &["r.yaml", "FIFO"]);

    // the yaml is fine, its image is a FIFO
    write(d, "ok.yaml", YAML);
    mkfifo(&d.join("m.pgm"));
    let y = d.join("ok.yaml");
    let e = within("read_ros image", move || read_ros(&y, false)).unwrap_err();
    assert_has(&e.to_string(), &["m.pgm", "FIFO"]);
}

#[test]
fn symlink_to_dev_zero_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for name in ["z.toml", "z.map", "z.npy", "z.yaml"] {
        std::os::unix::fs::symlink("/dev/zero", d.join(name)).unwrap();
    }
    assert_has(
        &load_err(&d.join("z.toml")),
        &["z.toml", "character device"],
    );
    let s = scenario_with(d, Some("z.map"), None);
    assert_has(&load_err(&s), &["z.map", "character device"]);
    let s = scenario_with(d, None, Some("z.npy"));
    assert_has(&load_err(&s), &["z.npy", "character device"]);
    let y = d.join("z.yaml");
    let e = within("read_ros", move || read_ros(&y, false)).unwrap_err();
    assert_has(&e.to_string(), &["z.yaml", "character device"]);
}

#[test]
fn socket_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sock.toml");
    let _l = std::os::unix::net::UnixListener::bind(&p).unwrap();
    assert_has(&load_err(&p), &["sock.toml", "socket"]);
    let e = read_movingai(&p).unwrap_err().to_string();
    assert_has(&e, &["sock.toml", "socket"]);
}

#[test]
fn directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for name in ["d.toml", "d.map", "d.npy"] {
        std::fs::create_dir(d.join(name)).unwrap();
    }
    assert_has(&load_err(&d.join("d.toml")), &["d.toml", "directory"]);
    let s = scenario_with(d, Some("d.map"), None);
    assert_has(&load_err(&s), &["d.map", "directory"]);
    let s = scenario_with(d, None, Some("d.npy"));
    assert_has(&load_err(&s), &["d.npy", "directory"]);
}

// ---------------------------------------------------------------- header vs file size

#[test]
fn npy_header_claiming_more_data_than_the_file_has_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 2^40 doubles (8 TiB): allocating before checking would abort the test
    write(
        d,
        "pod.npy",
        npy_bytes("<f8", "1048576, 1048576", &[0u8; 64]),
    );
    let s = scenario_with(d, None, Some("pod.npy"));
    assert_has(&load_err(&s), &["pod.npy", "1048576", "claims"]);
    // a little short: 10 x 20 floats need 1600 bytes
    write(d, "pod.npy", npy_bytes("<f8", "10, 20", &[0u8; 1592]));
    assert_has(&load_err(&s), &["pod.npy", "1600", "1592"]);
    // shape product overflowing u64
    write(
        d,
        "pod.npy",
        npy_bytes("<f4", "18446744073709551615, 3", &[0u8; 8]),
    );
    assert_has(&load_err(&s), &["pod.npy", "18446744073709551615"]);
    // the exact size loads
    let vals: Vec<u8> = (0..200).flat_map(|_| 0.5f64.to_le_bytes()).collect();
    write(d, "pod.npy", npy_bytes("<f8", "10, 20", &vals));
    let sc = Scenario::load(&s).unwrap();
    assert_eq!(sc.pod[0], 0.5);

    // a motion field whose 3-D header claims 2^60 floats
    let s = write(
        d,
        "m.toml",
        format!("{GOOD}[pod.motion]\nfield = \"f.npy\"\n"),
    );
    write(
        d,
        "f.npy",
        npy_bytes("<f4", "1073741824, 1073741824, 2", &[0u8; 64]),
    );
    assert_has(&load_err(&s), &["f.npy", "1073741824", "claims"]);
    let vals: Vec<u8> = (0..400).flat_map(|_| 0.5f32.to_le_bytes()).collect();
    write(d, "f.npy", npy_bytes("<f4", "10, 20, 2", &vals));
    let sc = Scenario::load(&s).unwrap();
    assert_eq!(sc.motion.unwrap().field.unwrap()[7], [0.5, 0.5]);
}

#[test]
fn map_and_pgm_headers_claiming_more_than_the_file_has_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let m = write(
        d,
        "big.map",
        "type octile\nheight 60000\nwidth 60000\nmap\n....\n",
    );
    let e = read_movingai(&m).unwrap_err().to_string();
    assert_has(&e, &["big.map", "60000 x 60000"]);
    write(d, "m.pgm", pgm(60000, 60000, &[0u8; 100]));
    let y = write(d, "r.yaml", YAML);
    let e = read_ros(&y, false).unwrap_err().to_string();
    assert_has(&e, &["m.pgm", "60000 x 60000", "100 bytes"]);
    // over MAX_SIDE per side still errors
    let m = write(
        d,
        "wide.map",
        "type octile\nheight 1\nwidth 70000\nmap\n.\n",
    );
    assert_has(
        &read_movingai(&m).unwrap_err().to_string(),
        &["wide.map", "70000"],
    );
    // a size given twice is refused, not the last one taken
    for twice in ["height 2\nheight 3\nwidth 2", "height 2\nwidth 2\nwidth 2"] {
        let m = write(
            d,
            "twice.map",
            format!("type octile\n{twice}\nmap\n..\n..\n"),
        );
        assert_has(
            &read_movingai(&m).unwrap_err().to_string(),
            &["twice.map", "given twice"],
        );
    }
}

// ---------------------------------------------------------------- ROS yaml

fn ros_dir(yaml: &str, px: &[u8], w: usize) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "m.pgm", pgm(w, px.len() / w, px));
    let y = write(dir.path(), "r.yaml", yaml);
    (dir, y)
}

#[test]
fn yaml_anchors_and_aliases_are_refused_before_expansion() {
    // billion laughs, about 1 KB
    let mut y = String::from(
        "a: &a [\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\"]\n",
    );
    let names = ["a", "b", "c", "d", "e", "f", "g", "h", "i"];
    for k in 1..names.len() {
        let p = names[k - 1];
        y += &format!(
            "{}: &{} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n",
            names[k], names[k]
        );
    }
    y += YAML;
    assert!(y.len() < 1500);
    let (_d, p) = ros_dir(&y, &[0, 255], 2);
    let e = within("billion laughs", move || read_ros(&p, false))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["r.yaml", "anchors", "&"]);
    // an alias alone
    let (_d, p) = ros_dir(
        &YAML.replace("free_thresh: 0.196", "free_thresh: *x"),
        &[0, 255],
        2,
    );
    assert_has(
        &read_ros(&p, false).unwrap_err().to_string(),
        &["r.yaml", "*"],
    );
    // but `&` or `*` inside a quoted image name is a file name
    let (d, p) = ros_dir(
        &YAML.replace("image: m.pgm", "image: \"m&*.pgm\""),
        &[0, 255],
        2,
    );
    std::fs::rename(d.path().join("m.pgm"), d.path().join("m&*.pgm")).unwrap();
    read_ros(&p, false).unwrap();
}

#[test]
fn negate_true_inverts_the_image() {
    // black, white, black, white... (occupancy 1 and 0: no unknown cells either way)
    let px: Vec<u8> = (0..24).map(|i| if i % 3 == 0 { 0 } else { 255 }).collect();
    let (_d0, p0) = ros_dir(YAML, &px, 6);
    let (g0, info) = read_ros(&p0, false).unwrap();
    assert_eq!(info.origin, [1.0, -2.0, 0.0]);
    for (i, &v) in px.iter().enumerate() {
        assert_eq!(g0.blocked[i], v == 0, "negate 0: black is occupied");
    }
    for t in ["negate: true", "negate: 1", "negate: 'true'"] {
        let (_d, p) = ros_dir(&YAML.replace("negate: 0", t), &px, 6);
        let (g, _) = read_ros(&p, false).unwrap();
        assert!(
            g.blocked.iter().zip(&g0.blocked).all(|(a, b)| a != b),
            "`{t}` must invert the grid"
        );
    }
    for t in ["negate: false", "negate: 0"] {
        let (_d, p) = ros_dir(&YAML.replace("negate: 0", t), &px, 6);
        assert_eq!(read_ros(&p, false).unwrap().0, g0, "{t}");
    }
    let (_d, p) = ros_dir(&YAML.replace("negate: 0", "negate: yes"), &px, 6);
    assert_has(
        &read_ros(&p, false).unwrap_err().to_string(),
        &["r.yaml", "negate", "yes", "0, 1, true, false"],
    );
}

/// Occupancy as map_server computes it for trinary/scale: `(255 - v) / 255`.
fn expect_thresholded(p: f64, unknown_free: bool) -> bool {
    if p > 0.65 {
        true
    } else if p < 0.196 {
        false
    } else {
        !unknown_free
    }
}

#[test]
fn each_mode_is_honoured() {
    let px: Vec<u8> = vec![0, 30, 50, 70, 100, 101, 128, 200, 250, 255];
    for uf in [false, true] {
        for mode in ["", "mode: trinary\n", "mode: scale\n"] {
            let (_d, p) = ros_dir(&format!("{YAML}{mode}"), &px, px.len());
            let (g, _) = read_ros(&p, uf).unwrap();
            for (i, &v) in px.iter().enumerate() {
                let want = expect_thresholded((255.0 - v as f64) / 255.0, uf);
                assert_eq!(g.blocked[i], want, "{mode} v {v} unknown_free {uf}");
            }
        }
        // raw: the value is the occupancy in percent; > 100 unknown; negate ignored
        for neg in ["negate: 0", "negate: 1"] {
            let (_d, p) = ros_dir(
                &format!("{}mode: raw\n", YAML.replace("negate: 0", neg)),
                &px,
                px.len(),
            );
            let (g, _) = read_ros(&p, uf).unwrap();
            for (i, &v) in px.iter().enumerate() {
                let want = if v > 100 {
                    !uf
                } else {
                    expect_thresholded(v as f64 / 100.0, uf)
                };
                assert_eq!(g.blocked[i], want, "raw {neg} v {v} unknown_free {uf}");
            }
        }
    }
    // scale: a pixel with alpha < 255 is unknown
    let dir = tempfile::tempdir().unwrap();
    let img = image::RgbaImage::from_fn(3, 1, |x, _| match x {
        0 => image::Rgba([255, 255, 255, 255]),
        1 => image::Rgba([255, 255, 255, 100]),
        _ => image::Rgba([0, 0, 0, 255]),
    });
    img.save(dir.path().join("m.png")).unwrap();
    for (mode, want) in [
        ("scale", [false, true, true]),
        ("trinary", [false, false, true]),
    ] {
        let y = write(
            dir.path(),
            "r.yaml",
            format!("{}mode: {mode}\n", YAML.replace("m.pgm", "m.png")),
        );
        let (g, _) = read_ros(&y, false).unwrap();
        assert_eq!(g.blocked, want, "{mode}");
    }
    let (_d, p) = ros_dir(&format!("{YAML}mode: binary\n"), &px, px.len());
    assert_has(
        &read_ros(&p, false).unwrap_err().to_string(),
        &["r.yaml", "mode", "binary", "trinary, scale, raw"],
    );
}

#[test]
fn thresholds_resolution_and_keys_are_checked() {
    let px = [0u8, 255];
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "free_thresh: 0.196",
            "free_thresh: 0.7",
            &["free_thresh", "0.7", "occupied_thresh"],
        ),
        (
            "free_thresh: 0.196",
            "free_thresh: 0.65",
            &["free_thresh", "0.65"],
        ),
        (
            "occupied_thresh: 0.65",
            "occupied_thresh: 1.5",
            &["occupied_thresh", "1.5", "[0, 1]"],
        ),
        (
            "free_thresh: 0.196",
            "free_thresh: -0.1",
            &["free_thresh", "-0.1"],
        ),
        (
            "resolution: 0.05",
            "resolution: 0",
            &["resolution", "0", "> 0"],
        ),
        (
            "resolution: 0.05",
            "resolution: .nan",
            &["resolution", ".nan"],
        ),
        (
            "resolution: 0.05",
            "resolution: inf",
            &["resolution", "inf"],
        ),
        (
            "origin: [1.0, -2.0, 0.0]",
            "origin: [1.0, -2.0]",
            &["origin", "[1.0, -2.0]", "[x, y, yaw]"],
        ),
        (
            "negate: 0",
            "negate: 0\ncolour: red",
            &["colour", "unknown key", "occupied_thresh"],
        ),
        ("negate: 0", "negate: 0\nnegate: 1", &["negate", "twice"]),
        ("image: m.pgm\n", "", &["image", "missing"]),
        (
            "origin: [1.0, -2.0, 0.0]",
            "origin:\n  - 1.0\n  - 2.0\n  - 0.0",
            &["origin", "flat"],
        ),
        (
            "resolution: 0.05",
            "resolution: !!float 0.05",
            &["resolution", "!!float", "tags"],
        ),
    ];
    for (from, to, must) in cases {
        let (_d, p) = ros_dir(&YAML.replace(from, to), &px, 2);
        let e = read_ros(&p, false).expect_err(to).to_string();
        assert_has(&e, &["r.yaml"]);
        assert_has(&e, must);
    }
    // comments, `---`, quotes and an explicit default mode are fine
    let y = format!(
        "---\n# a map\n{}mode: \"trinary\" # default\n",
        YAML.replace("m.pgm", "'m.pgm'")
            .replace("resolution: ", "resolution:\t")
    );
    let (_d, p) = ros_dir(&y, &px, 2);
    let (g, _) = read_ros(&p, false).unwrap();
    assert_eq!(g.blocked, [true, false]);
}

// ---------------------------------------------------------------- BOM, long input

#[test]
fn bom_prefixed_toml_map_and_yaml_load_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bom = |s: &str| [b"\xEF\xBB\xBF".as_slice(), s.as_bytes()].concat();
    let a = Scenario::load(write(d, "a.toml", GOOD)).unwrap();
    let b = Scenario::load(write(d, "b.toml", bom(GOOD))).unwrap();
    assert_eq!((a.grid, a.pod, a.robots), (b.grid, b.pod, b.robots));
    let a = read_movingai(&write(d, "a.map", movingai_text())).unwrap();
    let b = read_movingai(&write(d, "b.map", bom(&movingai_text()))).unwrap();
    assert_eq!(a, b);
    assert!(a.blocked.iter().any(|&x| x) && a.blocked.iter().any(|&x| !x));
    write(d, "m.pgm", pgm(3, 2, &[0, 128, 255, 255, 0, 10]));
    let a = read_ros(&write(d, "a.yaml", YAML), false).unwrap();
    let b = read_ros(&write(d, "b.yaml", bom(YAML)), false).unwrap();
    assert_eq!(a, b);
}

#[test]
fn messages_quote_at_most_about_100_characters_of_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let junk = "x".repeat(5000);
    let e = load_err(&write(d, "s.toml", format!("{GOOD}\n{junk} = = 1\n")));
    assert_has(&e, &["s.toml", "…"]);
    assert!(e.len() < 1500, "{} characters: {e}", e.len());
    let s = scenario_with(d, Some(&format!("{junk}.map")), None);
    let e = load_err(&s);
    assert_has(&e, &["s.toml", "grid.map", "not found", "…"]);
    assert!(e.len() < 400, "{e}");
    let s = scenario_with(d, Some(&format!("{junk}.bmp")), None);
    let e = load_err(&s);
    assert_has(&e, &["s.toml", "grid.map", "…"]);
    assert!(e.len() < 400, "{e}");
    let m = write(d, "m.map", format!("type octile\n{junk}\n"));
    let e = read_movingai(&m).unwrap_err().to_string();
    assert_has(&e, &["m.map", "…"]);
    assert!(e.len() < 400, "{e}");
    write(d, "m.pgm", pgm(2, 1, &[0, 255]));
    let y = write(d, "r.yaml", YAML.replace("m.pgm", &junk[..3000]));
    let e = read_ros(&y, false).unwrap_err().to_string();
    assert_has(&e, &["r.yaml", "image", "not found", "…"]);
    assert!(e.len() < 400, "{e}");
    let y = write(d, "r.yaml", YAML.replace("m.pgm", &junk));
    let e = read_ros(&y, false).unwrap_err().to_string();
    assert_has(&e, &["r.yaml", "image", "…"]);
    assert!(e.len() < 400, "{e}");
    let y = write(d, "r.yaml", format!("{YAML}mode: {junk}\n"));
    let e = read_ros(&y, false).unwrap_err().to_string();
    assert_has(&e, &["r.yaml", "mode", "…"]);
    assert!(e.len() < 400, "{e}");
}

// ---------------------------------------------------------------- polygons

fn with_obstacles(w: usize, h: usize, polys: &[Vec<[f64; 2]>]) -> String {
    use std::fmt::Write;
    let mut t = GOOD
        .replace("width = 20", &format!("width = {w}"))
        .replace("height = 10", &format!("height = {h}"))
        .replace("[[10.5, 5.5], [15.5, 2.5]]", "[[0.5, 0.5]]");
    for p in polys {
        t += "[[obstacles]]\npoints = [";
        for (i, q) in p.iter().enumerate() {
            let _ = write!(
                t,
                "{}[{:?}, {:?}]",
                if i > 0 { ", " } else { "" },
                q[0],
                q[1]
            );
        }
        t += "]\n";
    }
    t
}

/// Even-odd point-in-polygon by brute force (half-open in y, as parry2d's `point_in_poly2d`).
fn inside(q: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut odd = false;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        if (a[1] <= q[1]) != (b[1] <= q[1]) {
            let x = a[0] + (q[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if x > q[0] {
                odd = !odd;
            }
        }
    }
    odd
}

/// A star-shaped (so simple), non-convex polygon of `n` vertices around `(cx, cy)`.
fn star(n: usize, cx: f64, cy: f64, r: f64, seed: u64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = i as f64 / n as f64 * std::f64::consts::TAU;
            let k = (i as u64)
                .wrapping_mul(6364136223846793005)
                .wrapping_add(seed);
            let rr = r * (0.55 + 0.45 * ((k >> 33) % 1000) as f64 / 1000.0);
            [cx + rr * t.cos(), cy + rr * t.sin()]
        })
        .collect()
}

#[test]
fn a_200000_vertex_polygon_rasterises_and_agrees_with_brute_force() {
    // a flower with seven petals and a saw-tooth outline (0.8 cells deep)
    let n = 200_000;
    let poly: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let t = i as f64 / n as f64 * std::f64::consts::TAU;
            let r = 900.0 * (0.7 + 0.3 * (7.0 * t).sin()) + (i % 2) as f64 * 0.8;
            [1000.0 + r * t.cos(), 1000.0 + r * t.sin()]
        })
        .collect();
    let t = with_obstacles(2000, 2000, std::slice::from_ref(&poly));
    let sc = Scenario::parse(&t, Path::new("big.toml")).unwrap();
    let mut blocked = 0;
    for k in 0..4000usize {
        let (r, c) = ((k * 7919) % 2000, (k * 104729 + k / 3) % 2000);
        let want = inside([c as f64 + 0.5, r as f64 + 0.5], &poly);
        assert_eq!(sc.grid.blocked[r * 2000 + c], want, "cell ({r}, {c})");
        blocked += want as usize;
    }
    assert!(blocked > 1000, "the subset must hit the polygon");
}

#[test]
fn twenty_thousand_small_polygons_rasterise_and_agree_with_brute_force() {
    let polys: Vec<Vec<[f64; 2]>> = (0..20_000u64)
        .map(|k| {
            let (x, y) = ((k % 200) as f64 * 5.0 + 1.3, (k / 200) as f64 * 5.0 + 1.7);
            if k % 2 == 0 {
                star(7, x + 1.5, y + 1.5, 1.8, k)
            } else {
                vec![[x, y], [x + 3.2, y + 0.4], [x + 0.6, y + 2.9]]
            }
        })
        .collect();
    let t = with_obstacles(1000, 500, &polys);
    let sc = Scenario::parse(&t, Path::new("many.toml")).unwrap();
    for k in 0..20_000usize {
        let (r, c) = ((k * 31) % 500, (k * 977 + k / 7) % 1000);
        let q = [c as f64 + 0.5, r as f64 + 0.5];
        let want = polys.iter().any(|p| inside(q, p));
        assert_eq!(sc.grid.blocked[r * 1000 + c], want, "cell ({r}, {c})");
    }
}

#[test]
fn bad_coordinates_are_refused_naming_the_point() {
    let sq = "[[2.0, 2.0], [6.0, 2.0], [6.0, 6.0], [2.0, 6.0]]";
    let base = format!("{GOOD}[[obstacles]]\npoints = [[1.0, 1.0], [3.0, 1.0], [3.0, 3.0]]\n[[obstacles]]\npoints = {sq}\n");
    for (bad, shown) in [
        ("1e39", "1e39"),
        ("nan", "NaN"),
        ("inf", "inf"),
        ("-inf", "-inf"),
        ("2e7", "20000000"),
    ] {
        let t = base.replace("[6.0, 6.0]", &format!("[6.0, {bad}]"));
        let e = Scenario::parse(&t, Path::new("c.toml"))
            .expect_err(bad)
            .to_string();
        assert_has(&e, &["c.toml", "obstacles[1].points[2]", shown]);
    }
    // within range loads
    Scenario::parse(&base, Path::new("c.toml")).unwrap();
}

#[test]
fn invalid_polygons_are_refused_by_name() {
    let one = |pts: &str| {
        let t = format!("{GOOD}[[obstacles]]\npoints = [[1.0, 1.0], [3.0, 1.0], [3.0, 3.0]]\n[[obstacles]]\npoints = {pts}\n");
        Scenario::parse(&t, Path::new("p.toml"))
            .expect_err(pts)
            .to_string()
    };
    // bow tie
    let e = one("[[2.0, 2.0], [6.0, 6.0], [6.0, 2.0], [2.0, 7.0]]");
    assert_has(&e, &["p.toml", "obstacles[1].points", "simple", "meets"]);
    // touching itself at a vertex (figure eight)
    let e = one("[[2.0, 2.0], [4.0, 4.0], [6.0, 2.0], [6.0, 6.0], [4.0, 4.0], [2.0, 6.0]]");
    assert_has(&e, &["obstacles[1].points", "simple"]);
    // zero area, too few points, repeated point, fold-back spike
    assert_has(
        &one("[[2.0, 2.0], [4.0, 4.0], [6.0, 6.0]]"),
        &["obstacles[1].points", "area"],
    );
    assert_has(
        &one("[[2.0, 2.0], [4.0, 4.0]]"),
        &["obstacles[1].points", "three", "2"],
    );
    assert_has(
        &one("[[2.0, 2.0], [4.0, 2.0], [4.0, 2.0], [4.0, 4.0]]"),
        &["obstacles[1].points", "points[1]", "points[2]", "same"],
    );
    assert_has(
        &one("[[2.0, 2.0], [6.0, 2.0], [4.0, 2.0], [4.0, 5.0]]"),
        &["obstacles[1].points", "overlap"],
    );
    // a large self-intersecting polygon goes through the BVH path
    let mut big = star(1000, 10.0, 5.0, 4.0, 3);
    big.swap(100, 600);
    let t = with_obstacles(20, 10, &[big]);
    let e = Scenario::parse(&t, Path::new("p.toml"))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["obstacles[0].points", "simple"]);
}

#[test]
fn vertex_and_work_caps() {
    // more than 1,000,000 vertices in total
    let tri = "[[obstacles]]\npoints = [[1,1],[2,1],[1,2]]\n";
    let t = format!("{GOOD}{}", tri.repeat(333_334));
    let e = Scenario::parse(&t, Path::new("v.toml"))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["v.toml", "obstacles", "1000002", "1000000"]);
    // a comb of 2000 sub-cell teeth, each 65536 rows tall: 2.6e8 row crossings
    let mut comb = vec![[0.0, 65536.0]];
    for k in 0..2000 {
        let x = k as f64 * 0.008;
        comb.push([x, 0.0]);
        comb.push([x + 0.004, 0.0]);
        comb.push([x + 0.004, 65535.0]);
        comb.push([x + 0.008, 65535.0]);
    }
    comb.push([16.0, 65536.0]);
    let t = with_obstacles(16, 65536, &[comb]);
    let e = Scenario::parse(&t, Path::new("comb.toml"))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["comb.toml", "obstacles[0].points", "rows"]);
}

/// The pre-scanline rasteriser: parry2d's `point_in_poly2d` in `f32` on every cell centre of
/// the polygon's bounding box.
fn old_rasterize(grid: &mut Grid, points: &[[f64; 2]]) {
    use parry2d::math::Point;
    let poly: Vec<Point<f32>> = points
        .iter()
        .map(|p| Point::new(p[0] as f32, p[1] as f32))
        .collect();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in points {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    let c0 = (x0.floor().max(0.0)) as usize;
    let r0 = (y0.floor().max(0.0)) as usize;
    let c1 = (x1.ceil().max(0.0) as usize).min(grid.width);
    let r1 = (y1.ceil().max(0.0) as usize).min(grid.height);
    for r in r0..r1 {
        for c in c0..c1 {
            let q = Point::new(c as f32 + 0.5, r as f32 + 0.5);
            if parry2d::utils::point_in_poly2d(&q, &poly) {
                grid.blocked[r * grid.width + c] = true;
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Star-shaped (simple, non-convex) polygons on a half-cell lattice, so vertices sit on
    /// cell centres and edges run through them: the tie rule must match parry2d's.
    #[test]
    fn scanline_matches_parry_on_simple_polygons(
        radii in prop::collection::vec(1u32..24, 3..40),
        cx in 0u32..50, cy in 0u32..50,
    ) {
        let n = radii.len();
        let pts: Vec<[f64; 2]> = radii.iter().enumerate().map(|(i, &r)| {
            let t = i as f64 / n as f64 * std::f64::consts::TAU;
            let x = cx as f64 * 0.5 + r as f64 * 0.5 * t.cos();
            let y = cy as f64 * 0.5 + r as f64 * 0.5 * t.sin();
            [(x * 2.0).round() / 2.0, (y * 2.0).round() / 2.0]
        }).collect();
        let (mut a, mut b) = (Grid::new(30, 28), Grid::new(30, 28));
        rasterize_polygon(&mut a, &pts);
        old_rasterize(&mut b, &pts);
        prop_assert_eq!(a.blocked, b.blocked, "{:?}", pts);
    }

    /// Any polygon (self-intersecting too) on a quarter-cell lattice: the even-odd sets agree.
    #[test]
    fn scanline_matches_parry_on_any_polygon(
        pts in prop::collection::vec((-8i32..130, -8i32..130), 3..30),
    ) {
        let pts: Vec<[f64; 2]> = pts.iter().map(|&(x, y)| [x as f64 * 0.25, y as f64 * 0.25]).collect();
        let (mut a, mut b) = (Grid::new(30, 28), Grid::new(30, 28));
        rasterize_polygon(&mut a, &pts);
        old_rasterize(&mut b, &pts);
        prop_assert_eq!(a.blocked, b.blocked, "{:?}", pts);
    }
}

#[test]
fn shipped_maps_still_load() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios");
    for f in std::fs::read_dir(root.join("maps")).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_some_and(|e| e == "map") {
            read_movingai(&p).unwrap();
        }
    }
    for y in ["depot.yaml", "warehouse.yaml"] {
        let (g, _) = read_ros(&root.join("maps/ros").join(y), false).unwrap();
        assert!(g.blocked.iter().any(|&b| b) && g.blocked.iter().any(|&b| !b));
    }
    for s in [
        "paper-30x30.toml",
        "room-64.toml",
        "warehouse-ros.toml",
        "synthetic-1000-64.toml",
    ] {
        Scenario::load(root.join(s)).unwrap();
    }
    let _ = maps::RosMode::Trinary;
}

#[test]
fn shipped_polygons_rasterise_as_before() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios");
    let mut polys = 0;
    for f in std::fs::read_dir(&root).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let v: toml::Value = std::fs::read_to_string(&p).unwrap().parse().unwrap();
        let Some(obs) = v.get("obstacles").and_then(|o| o.as_array()) else {
            continue;
        };
        for o in obs {
            let pts: Vec<[f64; 2]> = o["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|q| {
                    let q = q.as_array().unwrap();
                    let f = |x: &toml::Value| x.as_float().or(x.as_integer().map(|i| i as f64));
                    [f(&q[0]).unwrap(), f(&q[1]).unwrap()]
                })
                .collect();
            let (mut a, mut b) = (Grid::new(4000, 4000), Grid::new(4000, 4000));
            rasterize_polygon(&mut a, &pts);
            old_rasterize(&mut b, &pts);
            assert!(a.blocked == b.blocked, "{}: {pts:?}", p.display());
            polys += 1;
        }
    }
    assert!(polys > 0);
}

#[test]
fn generated_scenarios_have_simple_polygons() {
    for size in [40, 64, 100, 250] {
        for seed in 1..25 {
            let t = podsearch::scenario::synthetic_toml(size, 4, seed, 5);
            Scenario::parse(&t, Path::new("gen.toml"))
                .unwrap_or_else(|e| panic!("size {size} seed {seed}: {e}"));
        }
    }
}

// ---------------------------------------------------------------- regressions found by fuzzing

/// fuzz/npy: npyz's header parser took exponential time on nested braces (a 186-byte file
/// ran past libFuzzer's 10 s timeout); the strict header parser refuses it at once.
#[test]
fn fuzz_npy_nested_braces_in_the_header() {
    let artifact: &[u8] = b"\x93NUMPY\x01\x00v\x00{'desc\x00\x00\x00\x00\x00\x00\x00\x11\x00': '<f4', 'fortrr': {{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{False, 'shape': \x22\x22\x22(2,03)!,eR, 'shape': \x22\x22\x22(2,03)!,rd }                 \x01\x00\x00\x0a    tro\x00\x00\x00\x00\x00\x00\x00\xa0@\x01\x00\x00\x0a";
    let e = within("npy artifact", move || {
        podsearch::scenario::npy::f64_2d_from_bytes(artifact, Path::new("fz.npy"))
    })
    .unwrap_err()
    .to_string();
    assert_has(&e, &["fz.npy", "header"]);
    // deeper still, in an otherwise well-formed file
    let deep = format!("{}{}", "{".repeat(3000), "}".repeat(3000));
    let b = npy_bytes("<f8", &format!("2, 3), 'x': {deep}, 'y': (1"), &[0u8; 48]);
    let e = within("deep npy", move || {
        podsearch::scenario::npy::f64_2d_from_bytes(&b, Path::new("deep.npy"))
    })
    .unwrap_err()
    .to_string();
    assert_has(&e, &["deep.npy", "header"]);
    // and a good header in another key order, with a trailing comma in the shape, loads
    let mut h = "{'shape': (2, 3,), 'fortran_order': False, 'descr': '<f4'}".to_string();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(h.len() as u16).to_le_bytes());
    b.extend_from_slice(h.as_bytes());
    for v in 0..6 {
        b.extend_from_slice(&(v as f32 * 0.5).to_le_bytes());
    }
    let (shape, vals) =
        podsearch::scenario::npy::f64_2d_from_bytes(&b, Path::new("ok.npy")).unwrap();
    assert_eq!(shape, [2, 3]);
    assert_eq!(vals, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]);
}

#[test]
fn files_over_their_size_cap_are_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sparse = |name: &str, len: u64| {
        let p = d.join(name);
        std::fs::File::create(&p).unwrap().set_len(len).unwrap();
        p
    };
    let cap = podsearch::scenario::input::InputKind::Toml.cap();
    assert_eq!(cap, 16 << 20);
    let p = sparse("huge.toml", cap + 1);
    assert_has(
        &load_err(&p),
        &["huge.toml", &(cap + 1).to_string(), &cap.to_string()],
    );
    let y = sparse("huge.yaml", (1 << 20) + 1);
    let e = read_ros(&y, false).unwrap_err().to_string();
    assert_has(&e, &["huge.yaml", "1048577", "1048576"]);
    // under the cap it is read (and fails as TOML: NUL bytes), naming the file
    let p = sparse("zeros.toml", 4096);
    let e = load_err(&p);
    assert_has(&e, &["zeros.toml"]);
}

#[test]
fn deeply_nested_toml_is_an_error_not_a_stack_overflow() {
    for (open, close) in [("[", "]"), ("{a=", "}")] {
        let t = format!(
            "x = {}1{}\n{GOOD}",
            open.repeat(100_000),
            close.repeat(100_000)
        );
        let e = Scenario::parse(&t, Path::new("deep.toml"))
            .unwrap_err()
            .to_string();
        assert_has(&e, &["deep.toml"]);
        assert!(e.len() < 2000, "{e}");
    }
}

/// Brute force over all edge pairs: no two edges meet except consecutive ones at their shared
/// vertex (and those do not fold back onto each other).
fn simple_brute_force(p: &[[f64; 2]]) -> bool {
    let n = p.len();
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let within = |a: [f64; 2], b: [f64; 2], q: [f64; 2]| {
        q[0] >= a[0].min(b[0])
            && q[0] <= a[0].max(b[0])
            && q[1] >= a[1].min(b[1])
            && q[1] <= a[1].max(b[1])
    };
    for i in 0..n {
        for j in i + 1..n {
            let (a, b, c, d) = (p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]);
            if j == i + 1 || (i == 0 && j == n - 1) {
                // share one vertex s; the others are u (on edge i) and v (on edge j)
                let (s, u, v) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                let dot = (u[0] - s[0]) * (v[0] - s[0]) + (u[1] - s[1]) * (v[1] - s[1]);
                if cross(s, u, v) == 0.0 && dot > 0.0 {
                    return false;
                }
                continue;
            }
            let (d1, d2) = (cross(c, d, a), cross(c, d, b));
            let (d3, d4) = (cross(a, b, c), cross(a, b, d));
            if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
                && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
            {
                return false;
            }
            if (d1 == 0.0 && within(c, d, a))
                || (d2 == 0.0 && within(c, d, b))
                || (d3 == 0.0 && within(a, b, c))
                || (d4 == 0.0 && within(a, b, d))
            {
                return false;
            }
        }
    }
    true
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The simplicity check (brute force up to 32 vertices, parry2d's Qbvh above) agrees with
    /// an all-pairs test, on star polygons with a few vertices swapped or moved (simple and
    /// not), snapped to a half-cell lattice so that touching and collinear cases occur.
    #[test]
    fn simplicity_check_matches_brute_force(
        radii in prop::collection::vec(2u32..30, 3..120),
        swaps in prop::collection::vec((0usize..120, 0usize..120), 0..3),
        moves in prop::collection::vec((0usize..120, -6i32..6, -6i32..6), 0..3),
    ) {
        use podsearch::scenario::polygon::{check_polygon, PolygonError};
        let n = radii.len();
        let mut pts: Vec<[f64; 2]> = radii.iter().enumerate().map(|(i, &r)| {
            let t = i as f64 / n as f64 * std::f64::consts::TAU;
            let (x, y) = (40.0 + r as f64 * t.cos(), 40.0 + r as f64 * t.sin());
            [(x * 2.0).round() / 2.0, (y * 2.0).round() / 2.0]
        }).collect();
        for &(a, b) in &swaps {
            pts.swap(a % n, b % n);
        }
        for &(k, dx, dy) in &moves {
            pts[k % n][0] += dx as f64 * 0.5;
            pts[k % n][1] += dy as f64 * 0.5;
        }
        let repeated = (0..n).any(|i| pts[i] == pts[(i + 1) % n]);
        let o = pts[0];
        let area: f64 = (1..n - 1)
            .map(|i| (pts[i][0] - o[0]) * (pts[i + 1][1] - o[1]) - (pts[i][1] - o[1]) * (pts[i + 1][0] - o[0]))
            .sum();
        let got = check_polygon(&pts);
        if repeated || area == 0.0 {
            prop_assert!(matches!(got, Err(PolygonError::Shape(_))), "{:?}", pts);
        } else {
            prop_assert_eq!(got.is_ok(), simple_brute_force(&pts), "{:?} {:?}", got, pts);
        }
    }
}

// ---------------------------------------------------------------- messages and silent quirks

/// The longest run of decimal digits in `s`.
fn longest_digits(s: &str) -> usize {
    s.split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0)
}

/// The CLI's `run` on scenario `p`: fails with one line on stderr, no panic; the stderr.
fn cli_fails(p: &Path) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_podsearch"))
        .args(["run", p.to_str().unwrap(), "--backend", "cpu", "--out"])
        .arg(p.with_extension("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

#[test]
fn a_missing_field_is_named_with_its_table() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (text, first) in [
        (
            GOOD.replace("u_max = 1.0\n", ""),
            "field `search.u_max`: missing",
        ),
        (
            GOOD.replace("sensing_radius = 1.0\n", ""),
            "field `search.sensing_radius`: missing",
        ),
        (
            GOOD.replace("iterations = 3\n", ""),
            "field `search.iterations`: missing",
        ),
        (
            GOOD[..GOOD.find("[search]").unwrap()].to_string(),
            "field `search`: missing",
        ),
        (
            GOOD.replace("sigma = 3.0, ", ""),
            "field `pod.gaussians[0].sigma`: missing",
        ),
        (
            format!("{GOOD}[[failures]]\nrobot = 0\niteration = 1\n[[failures]]\nrobot = 1\n"),
            "field `failures[1].iteration`: missing",
        ),
        (
            format!("{GOOD}[[obstacles]]\n"),
            "field `obstacles[0].points`: missing",
        ),
    ] {
        let p = write(d, "s.toml", &text);
        let e = load_err(&p);
        assert_eq!(e.lines().count(), 1, "{e}");
        assert_has(&e, &["s.toml", first]);
        assert!(!e.contains("field `robots"), "{e}");
    }
    // the same table written as dotted keys or as an inline table
    let head = &GOOD[..GOOD.find("[search]").unwrap()];
    for search in [
        "search.beta = 0.2\nsearch.sensing_radius = 1.0\nsearch.samples = 50\nsearch.iterations = 3\n",
        "search = { beta = 0.2, sensing_radius = 1.0, samples = 50, iterations = 3 }\n",
    ] {
        let e = load_err(&write(d, "s.toml", format!("{search}{head}")));
        assert_has(&e, &["field `search.u_max`: missing"]);
    }
    let e = load_err(&write(d, "s.toml", format!("search.betta = 0.2\n{head}")));
    assert_has(&e, &["field `search.betta`", "did you mean `beta`?"]);
    let p = write(d, "s.toml", GOOD.replace("u_max = 1.0\n", ""));
    assert_has(&cli_fails(&p), &["field `search.u_max`: missing"]);
}

#[test]
fn numbers_in_messages_have_bounded_width() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (from, to, must) in [
        (
            "[10.5, 5.5]",
            "[-1e-300, 5.5]",
            &["robots.positions[0]", "(-1e-300, 5.5) is outside"][..],
        ),
        (
            "[10.5, 5.5]",
            "[1e308, 5.5]",
            &["robots.positions[0]", "(1e308, 5.5)"],
        ),
        (
            "iterations = 3",
            "iterations = 1e308",
            &["search.iterations", "`1e308`"],
        ),
        (
            "sigma = 3.0",
            "sigma = -1e-300",
            &["pod.gaussians[0].sigma", "-1e-300"],
        ),
        (
            "weight = 1.0",
            "weight = -1e308",
            &["pod.gaussians[0].weight", "-1e308"],
        ),
        ("x = 10.0", "x = inf", &["pod.gaussians[0].x", "inf"]),
        ("[pod]", "[pod]\nfloor = -1e-300", &["pod.floor", "-1e-300"]),
        ("beta = 0.2", "beta = 1e308", &["search.beta", "1e308"]),
        (
            "seed = 1",
            "seed = 1\ngoal_tolerance = 1e308",
            &["search.goal_tolerance", "1e308"],
        ),
        (
            "seed = 1",
            "seed = 1\ndt = 1e-300",
            &["search.dt", "1e-300"],
        ),
        (
            "samples = 50",
            "alpha = 1e308\nconfidence = 0.98",
            &["search.alpha", "1e308"],
        ),
        (
            "samples = 50",
            "alpha = 0.5\nconfidence = -1e-300",
            &["search.confidence", "-1e-300"],
        ),
    ] {
        assert!(GOOD.contains(from), "{from}");
        let p = write(d, "s.toml", GOOD.replacen(from, to, 1));
        let e = load_err(&p);
        assert_has(&e, must);
        assert!(longest_digits(&e) < 20, "{e}");
        let msg = e.split_once(": ").unwrap().1;
        assert!(msg.chars().count() < 250, "{e}");
    }
    // a value of a POD array
    let mut vals = vec![0.5f64; 200];
    vals[23] = -1e-300;
    let data: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    write(d, "pod.npy", npy_bytes("<f8", "10, 20", &data));
    let e = load_err(&scenario_with(d, None, Some("pod.npy")));
    assert_has(&e, &["pod.npy", "value -1e-300 at [1, 3]"]);
    // a float32 map built in code
    let mut pod = vec![1.0f32; 200];
    pod[5] = -3e38;
    let sc = Scenario::new(
        Grid::new(20, 10),
        pod,
        vec![[10.5, 5.5]],
        Default::default(),
    );
    let e = sc.validate().unwrap_err().to_string();
    assert_has(&e, &["pod", "value -3e38 at [0, 5]"]);
    assert!(longest_digits(&e) < 20, "{e}");
    // ROS thresholds
    let y = YAML
        .replace("occupied_thresh: 0.65", "occupied_thresh: 1e-301")
        .replace("free_thresh: 0.196", "free_thresh: 1e-300");
    let e = maps::ros_yaml_from_bytes(y.as_bytes(), Path::new("r.yaml"))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["free_thresh", "`1e-300`", "`1e-301`"]);
    assert!(longest_digits(&e) < 20, "{e}");
}

#[test]
fn alpha_and_confidence_outside_what_sampling_allows_name_their_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (alpha, confidence, must) in [
        (
            "1e-300",
            "0.98",
            &["search.alpha", "1e-300", "at least about"][..],
        ),
        ("1e-7", "0.98", &["search.alpha", "1e-7", "1048576 samples"]),
        (
            "0.01",
            "1e-300",
            &["search.confidence", "1e-300", "too small"],
        ),
        ("0", "0.98", &["search.alpha", "(0, 1)", "got 0"]),
        ("0.01", "1.0", &["search.confidence", "(0, 1)"]),
    ] {
        let text = GOOD.replace(
            "samples = 50",
            &format!("alpha = {alpha}\nconfidence = {confidence}"),
        );
        let e = load_err(&write(d, "s.toml", text));
        assert_has(&e, must);
        assert!(!e.contains("search.samples"), "{e}");
    }
    let text = GOOD.replace("samples = 50", "alpha = 1e-300\nconfidence = 0.98");
    assert_has(
        &cli_fails(&write(d, "s.toml", text)),
        &["field `search.alpha`: 1e-300"],
    );
    // the paper's values still give its 390 samples
    let text = GOOD.replace("samples = 50", "alpha = 0.01\nconfidence = 0.98");
    let sc = Scenario::load(write(d, "s.toml", text)).unwrap();
    assert_eq!(sc.params.samples, 390);
}

#[test]
fn control_characters_in_quoted_input_are_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (from, to, field) in [
        (
            "width = 20\nheight = 10",
            "map = \"\\u001b[31mred\\u0000.map\"",
            "grid.map",
        ),
        (
            "gaussians = [{ x = 10.0, y = 5.0, sigma = 3.0, weight = 1.0 }]",
            "file = \"\\u001b[2J.npy\"",
            "pod.file",
        ),
        (
            "seed = 1",
            "seed = 1\nsensing = \"\\u001b[2Jswept\\u0000\"",
            "search.sensing",
        ),
        ("beta = 0.2", "\"be\\u001bta\" = 0.2", "unknown key"),
        ("beta = 0.2", "beta = \"\\u001b[31m\"", "search.beta"),
    ] {
        let p = write(d, "s.toml", GOOD.replacen(from, to, 1));
        let e = load_err(&p);
        assert_has(&e, &[field, "\\u{1b}"]);
        assert!(!e.contains('\u{1b}') && !e.contains('\0'), "{e:?}");
        let stderr = cli_fails(&p);
        assert!(
            !stderr.contains('\u{1b}') && !stderr.contains('\0'),
            "{stderr:?}"
        );
    }
    // a map's character
    let mut t = movingai_text();
    t = t.replacen('.', "\u{1b}", 1);
    let e = maps::movingai_from_bytes(t.as_bytes(), Path::new("m.map"))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["m.map", "`\\u{1b}`"]);
    assert!(!e.contains('\u{1b}'), "{e:?}");
    // a name with control characters loads as written (the reader quotes nothing of it)
    let p = write(
        d,
        "s.toml",
        format!("name = \"\\u001b[31mred\\u0000\"\n{GOOD}"),
    );
    let sc = Scenario::load(&p).unwrap();
    assert_eq!(sc.name, "\u{1b}[31mred\u{0}");
}

#[test]
fn bytes_after_npy_or_pgm_data_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pod: Vec<u8> = (0..200).flat_map(|_| 0.5f64.to_le_bytes()).collect();
    let field: Vec<u8> = (0..400).flat_map(|_| 0.25f32.to_le_bytes()).collect();
    let s = scenario_with(d, None, Some("pod.npy"));
    let m = write(
        d,
        "m.toml",
        format!("{GOOD}[pod.motion]\nfield = \"f.npy\"\n"),
    );
    write(d, "f.npy", npy_bytes("<f4", "10, 20, 2", &field));
    for extra in [1usize, 7, 100, 4096] {
        let junk = vec![0u8; extra];
        write(
            d,
            "pod.npy",
            [npy_bytes("<f8", "10, 20", &pod), junk.clone()].concat(),
        );
        let e = load_err(&s);
        assert_eq!(e.lines().count(), 1, "{e}");
        assert_has(
            &e,
            &[
                "pod.npy",
                "(1600 bytes)",
                &format!("{} bytes of data", 1600 + extra),
                &format!("{extra} bytes after the array"),
            ],
        );
        write(
            d,
            "f.npy",
            [npy_bytes("<f4", "10, 20, 2", &field), junk.clone()].concat(),
        );
        let e = load_err(&m);
        assert_has(
            &e,
            &[
                "f.npy",
                "(1600 bytes)",
                &format!("{extra} bytes after the array"),
            ],
        );
        write(d, "f.npy", npy_bytes("<f4", "10, 20, 2", &field));
        // a binary PGM with bytes after its pixels
        let px: Vec<u8> = (0..200).map(|i| if i % 7 == 0 { 0 } else { 254 }).collect();
        let (rd, y) = ros_dir(YAML, &px, 20);
        write(rd.path(), "m.pgm", [pgm(20, 10, &px), junk].concat());
        let e = read_ros(&y, false).unwrap_err().to_string();
        assert_has(
            &e,
            &[
                "m.pgm",
                "(maxval 255, 200 bytes)",
                &format!("{} bytes of pixel data: {extra} bytes after", 200 + extra),
            ],
        );
    }
    // the exact sizes load
    write(d, "pod.npy", npy_bytes("<f8", "10, 20", &pod));
    assert_eq!(Scenario::load(&s).unwrap().pod[0], 0.5);
    let sc = Scenario::load(&m).unwrap();
    assert_eq!(sc.motion.unwrap().field.unwrap()[3], [0.25, 0.25]);
}

#[test]
fn fortran_order_npy_loads_as_its_c_order_twin() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (h, w) = (10, 20);
    // a map whose every value differs: [r, c] = 1 + r * w + c
    let at = |r: usize, c: usize| (1 + r * w + c) as f64;
    for descr in ["<f8", "<f4"] {
        let enc = |v: f64| -> Vec<u8> {
            if descr == "<f8" {
                v.to_le_bytes().to_vec()
            } else {
                (v as f32).to_le_bytes().to_vec()
            }
        };
        let c_order: Vec<u8> = (0..h)
            .flat_map(|r| (0..w).map(move |c| (r, c)))
            .flat_map(|(r, c)| enc(at(r, c)))
            .collect();
        // what np.save(f, a.T) writes for a.T: the column-major bytes of a
        let f_order: Vec<u8> = (0..w)
            .flat_map(|c| (0..h).map(move |r| (r, c)))
            .flat_map(|(r, c)| enc(at(r, c)))
            .collect();
        write(d, "c.npy", npy_bytes_in(descr, "10, 20", &c_order, false));
        write(d, "f.npy", npy_bytes_in(descr, "10, 20", &f_order, true));
        let c = Scenario::load(scenario_with(d, None, Some("c.npy"))).unwrap();
        let f = Scenario::load(scenario_with(d, None, Some("f.npy"))).unwrap();
        assert_eq!(c.pod, f.pod);
        assert_eq!(c.pod[3 * w + 7], at(3, 7) as f32);
        // the shape is checked as rows, cols in either order
        write(d, "f.npy", npy_bytes_in(descr, "20, 10", &f_order, true));
        let e = load_err(&scenario_with(d, None, Some("f.npy")));
        assert_has(&e, &["f.npy", "[20, 10]", "[10, 20]"]);
    }
    // a current field (H, W, 2): [r, c, k] = r * 100 + c + k / 2
    let v = |r: usize, c: usize, k: usize| (r * 100 + c) as f32 + k as f32 * 0.5;
    let mut c_order = Vec::new();
    let mut f_order = Vec::new();
    for r in 0..h {
        for c in 0..w {
            for k in 0..2 {
                c_order.extend(v(r, c, k).to_le_bytes());
            }
        }
    }
    for k in 0..2 {
        for c in 0..w {
            for r in 0..h {
                f_order.extend(v(r, c, k).to_le_bytes());
            }
        }
    }
    // small velocities (at most MAX_DRIFT_SPEED): scale in the check only
    let scaled = |b: Vec<u8>| -> Vec<u8> {
        b.chunks_exact(4)
            .flat_map(|x| (f32::from_le_bytes(x.try_into().unwrap()) * 1e-3).to_le_bytes())
            .collect()
    };
    write(
        d,
        "cf.npy",
        npy_bytes_in("<f4", "10, 20, 2", &scaled(c_order), false),
    );
    write(
        d,
        "ff.npy",
        npy_bytes_in("<f4", "10, 20, 2", &scaled(f_order), true),
    );
    let load = |f: &str| {
        let p = write(
            d,
            "m.toml",
            format!("{GOOD}[pod.motion]\nfield = \"{f}\"\n"),
        );
        Scenario::load(p).unwrap().motion.unwrap().field.unwrap()
    };
    let (c, f) = (load("cf.npy"), load("ff.npy"));
    assert_eq!(c, f);
    assert_eq!(c[3 * w + 7], [v(3, 7, 0) * 1e-3, v(3, 7, 1) * 1e-3]);
}

#[test]
fn unknown_movingai_characters_are_refused_with_line_and_column() {
    let d = Path::new("m.map");
    // header lines 1-4; map row 2 is line 7
    for (ch, shown) in [
        ('X', "`X`"),
        ('#', "`#`"),
        ('\t', "`\\t`"),
        ('é', "`é`"),
        ('\0', "`\\u{0}`"),
    ] {
        let mut rows: Vec<String> = movingai_text().lines().map(String::from).collect();
        let mut row: Vec<char> = rows[6].chars().collect();
        row[5] = ch;
        rows[6] = row.into_iter().collect();
        let e = maps::movingai_from_bytes(rows.join("\n").as_bytes(), d)
            .unwrap_err()
            .to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        assert_has(
            &e,
            &["m.map", "line 7", "column 6", shown, "unknown terrain"],
        );
    }
    // every MovingAI terrain: ground, swamp passable; out of bounds, trees, water blocked
    let t = "type octile\nheight 1\nwidth 7\nmap\n.GS@OTW\n";
    let g = maps::movingai_from_bytes(t.as_bytes(), d).unwrap();
    assert_eq!(g.blocked, [false, false, false, true, true, true, true]);
    // a short row still names its length, with its line
    let t = "type octile\nheight 2\nwidth 3\nmap\n...\n..\n ";
    let e = maps::movingai_from_bytes(t.as_bytes(), d)
        .unwrap_err()
        .to_string();
    assert_has(&e, &["map row 1 (line 6) has 2 characters, expected 3"]);
}

#[test]
fn an_unknown_key_gets_the_nearest_key_and_the_whole_list() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let search_keys = "beta, sensing_radius, u_max, samples, alpha, confidence, iterations, \
                       seed, dt, max_control_steps, goal_tolerance, sample_attempts, candidates, \
                       sensing";
    for (from, to, must) in [
        (
            "beta = 0.2",
            "betta = 0.2",
            vec!["field `search.betta`", "did you mean `beta`?", search_keys],
        ),
        (
            "sensing_radius = 1.0",
            "sensing_raduis = 1.0",
            vec!["did you mean `sensing_radius`?", search_keys],
        ),
        ("u_max = 1.0", "umax = 1.0", vec!["did you mean `u_max`?"]),
        ("seed = 1", "Seed = 1", vec!["did you mean `seed`?"]),
        (
            "width = 20",
            "widht = 20",
            vec![
                "field `grid.widht`",
                "did you mean `width`?",
                "width, height, unknown_free",
            ],
        ),
        (
            "weight = 1.0",
            "wieght = 1.0",
            vec![
                "field `pod.gaussians[0].wieght`",
                "did you mean `weight`?",
                "x, y, sigma, weight",
            ],
        ),
        (
            "[grid]",
            "nmae = \"x\"\n[grid]",
            vec![
                "field `nmae`",
                "did you mean `name`?",
                "name, grid, obstacles, pod, robots, search, failures",
            ],
        ),
        (
            "beta = 0.2",
            "zzzzzzzz = 0.2",
            vec!["field `search.zzzzzzzz`", search_keys],
        ),
    ] {
        let p = write(d, "s.toml", GOOD.replacen(from, to, 1));
        let e = load_err(&p);
        assert_eq!(e.lines().count(), 1, "{e}");
        assert_has(&e, &must);
        assert!(!e.contains('…'), "cut: {e}");
        if to.starts_with("zzz") {
            assert!(!e.contains("did you mean"), "{e}");
        }
    }
    let p = write(d, "s.toml", GOOD.replace("beta = 0.2", "betta = 0.2"));
    assert_has(&cli_fails(&p), &["did you mean `beta`?", "sensing"]);
}

#[test]
fn a_map_with_no_mass_to_search_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    const NONE: &str = "`pod`: the map has no probability mass on free cells";
    // an all-zero mixture
    let p = write(d, "s.toml", GOOD.replace("weight = 1.0", "weight = 0.0"));
    let e = load_err(&p);
    assert_eq!(e.lines().count(), 1, "{e}");
    assert_has(&e, &["s.toml", NONE, "nothing to search"]);
    assert_has(&cli_fails(&p), &[NONE]);
    // all-zero and float64 maps whose only mass is below float32's range
    let s = scenario_with(d, None, Some("pod.npy"));
    for tiny in [0.0, 1e-300, 1e-45] {
        let mut vals = vec![0f64; 200];
        vals[123] = tiny;
        let data: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
        write(d, "pod.npy", npy_bytes("<f8", "10, 20", &data));
        assert_has(&load_err(&s), &[NONE]);
    }
    // mass on obstacle cells only (zeroed there)
    let mut grid = Grid::new(20, 10);
    grid.blocked[0] = true;
    let mut pod = vec![0f32; 200];
    pod[0] = 1.0;
    let sc = Scenario::new(grid, pod, vec![[10.5, 5.5]], Default::default());
    assert_has(&sc.validate().unwrap_err().to_string(), &[NONE]);
    assert_has(
        &podsearch::Simulation::new(&sc).err().unwrap().to_string(),
        &[NONE],
    );
    // one cell with mass is enough
    let mut pod = vec![0f32; 200];
    pod[1] = 1e-30;
    let sc = Scenario::new(
        Grid::new(20, 10),
        pod,
        vec![[10.5, 5.5]],
        Default::default(),
    );
    sc.validate().unwrap();
}

#[test]
fn every_shipped_scenario_loads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios");
    let mut n = 0;
    for f in std::fs::read_dir(&root).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 10, "{n} scenarios");
}

/// A deleted input's inode number, handed to a new file, does not make the new file an input
/// (the birth time tells them apart), while the input itself and a hard link to it still are
/// one. Without this a run's output could be refused as "an input" in a process that had read
/// and deleted a scenario before (a library caller's, or another test's, temporary file).
#[test]
fn a_new_file_on_a_deleted_inputs_inode_is_no_input() {
    use podsearch::scenario::input::{is_input, read_input, InputKind};
    use std::os::unix::fs::MetadataExt;
    let dir = tempfile::tempdir().unwrap();
    let live = write(dir.path(), "live.toml", "x = 1\n");
    read_input(&live, InputKind::Toml).unwrap();
    let link = dir.path().join("link.toml");
    std::fs::hard_link(&live, &link).unwrap();
    assert!(is_input(&live).is_some() && is_input(&link).is_some());
    let mut reused = 0;
    for k in 0..20 {
        let gone = write(dir.path(), &format!("gone{k}.toml"), "x = 1\n");
        read_input(&gone, InputKind::Toml).unwrap();
        let ino = std::fs::metadata(&gone).unwrap().ino();
        std::fs::remove_file(&gone).unwrap();
        let new = write(dir.path(), &format!("new{k}"), "y");
        if std::fs::metadata(&new).unwrap().ino() == ino {
            reused += 1;
            assert_eq!(is_input(&new), None, "new{k} took gone{k}'s inode");
        }
    }
    assert!(reused > 0, "no inode was reused: the case went untested");
}
