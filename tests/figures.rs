//! The figures and the animation: contour lines lie exactly on the level sets they draw, the
//! GIF has the frames and size it should, and every figure file is written for thin (1 x N,
//! N x 1) grids and for a ROS map (metres).

use podsearch::cli::anim::{frame_iterations, Animation};
use podsearch::cli::figures::{contour_segments, field_triangles, Segment};
use podsearch::cli::run::{run, RunOptions};
use podsearch::grid::Grid;
use podsearch::navfn::{NavField, Stop};
use podsearch::scenario::{gaussian_pod, Gaussian};
use podsearch::{Scenario, SearchParams};
use std::collections::HashMap;
use std::path::Path;

fn key(p: [f64; 2]) -> (i64, i64) {
    ((p[0] * 1e6).round() as i64, (p[1] * 1e6).round() as i64)
}

/// Every endpoint of a closed contour is shared by an even number of segments (two, or four
/// where the level passes exactly through a vertex of the triangulation).
fn assert_closed(segs: &[Segment]) {
    let mut n: HashMap<(i64, i64), usize> = HashMap::new();
    for s in segs {
        *n.entry(key(s[0])).or_default() += 1;
        *n.entry(key(s[1])).or_default() += 1;
    }
    assert!(n.values().all(|&k| k % 2 == 0), "open contour: {n:?}");
}

#[test]
fn contours_of_a_navigation_cone_lie_on_its_level_sets() {
    // one robot on an empty 40 x 40 grid: its navigation function is the path length on the
    // corner graph, |x - gx| + |y - gy| (an L1 cone), piecewise linear on the triangles
    let (w, h) = (40usize, 40usize);
    let grid = Grid::new(w, h);
    let pod = vec![1.0f32; w * h];
    let sc = Scenario::new(grid, pod, vec![[20.5, 20.5]], SearchParams::default());
    let mut sim = podsearch::Simulation::new(&sc).unwrap();
    sim.plan().unwrap();
    let labels = sim.labels().clone();
    let goal = (17usize, 23usize);
    let mut field = NavField::default();
    field.prepare(&labels, 0, labels.boxes[0]);
    field.search(goal, Stop::Never);
    let tris = field_triangles(&field);
    assert_eq!(tris.len(), 2 * w * h);
    for level in [1.0, 2.5, 7.0, 12.0, 16.5] {
        let segs = contour_segments(tris.iter().copied(), level);
        assert!(!segs.is_empty());
        let mut length = 0.0;
        for s in &segs {
            for p in s {
                let f = (p[0] - goal.0 as f64).abs() + (p[1] - goal.1 as f64).abs();
                assert!((f - level).abs() < 1e-9, "level {level}: {p:?} has f = {f}");
                // and the field's own interpolation agrees
                let g = field.interpolate(p[0], p[1]).unwrap();
                assert!((g - level).abs() < 1e-9);
            }
            length += ((s[1][0] - s[0][0]).powi(2) + (s[1][1] - s[0][1]).powi(2)).sqrt();
        }
        // the whole diamond (it fits in the grid): perimeter 4 * sqrt(2) * level
        let perimeter = 4.0 * std::f64::consts::SQRT_2 * level;
        assert!((length - perimeter).abs() < 1e-6, "{length} vs {perimeter}");
        assert_closed(&segs);
    }
}

#[test]
fn contours_of_a_euclidean_cone_are_exact_for_its_interpolant() {
    // f = |q - c| sampled at the corners of a 1/4-cell triangulation: every contour point has
    // the interpolated value of the level exactly and lies within the interpolation error
    // (h^2 / (8 r) for a cone, well under h) of the true circle
    let (n, hcell) = (80usize, 0.25f64);
    let c = [10.1, 9.7];
    let f = |x: f64, y: f64| ((x - c[0]).powi(2) + (y - c[1]).powi(2)).sqrt();
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (j as f64 * hcell, i as f64 * hcell);
            let p = [
                [x, y],
                [x + hcell, y],
                [x, y + hcell],
                [x + hcell, y + hcell],
            ];
            for t in [[0, 1, 3], [0, 2, 3]] {
                let q = t.map(|k| p[k]);
                tris.push((q, q.map(|v| f(v[0], v[1]))));
            }
        }
    }
    for level in [2.0, 5.0, 8.3] {
        let segs = contour_segments(tris.iter().copied(), level);
        assert!(segs.len() > 20);
        assert_closed(&segs);
        for s in &segs {
            for p in s {
                assert!((f(p[0], p[1]) - level).abs() < hcell / 4.0);
            }
            // the segment's own triangle interpolates to the level along it: its midpoint
            // is inside the circle by at most the chord sagitta
            let m = [(s[0][0] + s[1][0]) / 2.0, (s[0][1] + s[1][1]) / 2.0];
            assert!(f(m[0], m[1]) <= level + 1e-9);
        }
    }
}

fn small_scenario(w: usize, h: usize, robots: Vec<[f64; 2]>, iterations: usize) -> Scenario {
    let grid = Grid::new(w, h);
    let pod = gaussian_pod(
        &grid,
        &[Gaussian {
            x: w as f64 * 0.3,
            y: h as f64 * 0.7,
            sigma: (w.max(h) as f64) / 5.0,
            weight: 1.0,
        }],
        0.01,
    );
    let params = SearchParams {
        iterations,
        seed: 5,
        ..SearchParams::default()
    };
    Scenario::new(grid, pod, robots, params)
}

const FIGURES: [&str; 5] = [
    "fig1_pod.png",
    "fig2_partition.png",
    "fig3_navfn_robot0.png",
    "detected_fraction.png",
    "search.gif",
];

fn run_all(sc: &Scenario, out: &Path) -> podsearch::cli::run::RunSummary {
    let opts = RunOptions {
        animate: Some(true),
        ..RunOptions::new(out)
    };
    run(
        sc,
        Box::new(podsearch::backend::CpuBackend::new()),
        &opts,
        &Default::default(),
    )
    .unwrap()
}

fn assert_png(path: &Path) -> (u32, u32) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (w, h) = (img.width(), img.height());
    assert!(w >= 300 && h >= 200, "{}: {w} x {h}", path.display());
    (w, h)
}

#[test]
fn every_figure_is_written_for_thin_grids() {
    for (w, h, robots) in [
        (1usize, 40usize, vec![[0.5, 5.5], [0.5, 30.5]]),
        (40, 1, vec![[5.5, 0.5], [30.5, 0.5]]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let sc = small_scenario(w, h, robots, 6);
        let sum = run_all(&sc, dir.path());
        for f in FIGURES.iter().chain(&["fig3_navfn_robot1.png"]) {
            let p = dir.path().join(f);
            assert!(p.is_file(), "{w} x {h}: {f} missing");
            assert!(sum.files.contains(&p), "{f} not in the summary");
            if f.ends_with(".png") {
                assert_png(&p);
            }
        }
    }
}

fn gif_frames(path: &Path) -> (u16, u16, usize) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut n = 0;
    while d.read_next_frame().unwrap().is_some() {
        n += 1;
    }
    (w, h, n)
}

#[test]
fn the_animation_has_one_frame_per_sampled_iteration() {
    let sc = Scenario::load(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml"),
    )
    .unwrap();
    let expected_size = Animation::new(&sc.grid, 1.0, 360).size();
    for (iterations, frames) in [(12usize, 13usize), (450, 0)] {
        let mut sc = sc.clone();
        sc.params.iterations = iterations;
        let dir = tempfile::tempdir().unwrap();
        let opts = RunOptions {
            animate: Some(true),
            navfn_figures: 0,
            ..RunOptions::new(dir.path())
        };
        run(
            &sc,
            Box::new(podsearch::backend::CpuBackend::new()),
            &opts,
            &Default::default(),
        )
        .unwrap();
        let (w, h, n) = gif_frames(&dir.path().join("search.gif"));
        assert_eq!((w as u32, h as u32), expected_size);
        let want = frame_iterations(iterations, 200);
        assert_eq!(n, want.len());
        if frames > 0 {
            // short runs: the initial map and every iteration
            assert_eq!(n, frames);
        } else {
            // long runs are sampled: at most 200 frames, the last iteration included
            assert!((100..=200).contains(&n), "{n}");
            assert_eq!(*want.last().unwrap(), iterations);
        }
    }
    // a map downsampled to a readable size: the long side of a 1000-cell grid is 360 pixels
    let big = Grid::new(1000, 600);
    assert_eq!(Animation::new(&big, 1.0, 360).size(), (360, 216 + 22));
}

#[test]
fn a_ros_map_gets_metres_on_its_figures_and_in_its_trajectories() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (48usize, 30usize);
    // a P5 image: free (254) with an occupied (0) wall in the middle
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    for r in 0..h {
        for c in 0..w {
            pgm.push(if c == 24 && r > 4 && r < 25 { 0 } else { 254 });
        }
    }
    std::fs::write(dir.path().join("m.pgm"), pgm).unwrap();
    std::fs::write(
        dir.path().join("m.yaml"),
        "image: m.pgm\nmode: trinary\nresolution: 0.05\norigin: [-1.0, 2.0, 0]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.25\n",
    )
    .unwrap();
    let toml = "name = \"ros-test\"\n[grid]\nmap = \"m.yaml\"\n[pod]\ngaussians = [{ x = 10.0, \
                y = 10.0, sigma = 6.0, weight = 1.0 }]\nfloor = 0.05\n[robots]\nrandom = 3\n\
                [search]\nbeta = 0.2\nsensing_radius = 1.5\nu_max = 1.0\nsamples = 200\n\
                iterations = 5\nseed = 2\n";
    let path = dir.path().join("s.toml");
    std::fs::write(&path, toml).unwrap();
    let sc = Scenario::load(&path).unwrap();
    assert!(sc.ros.is_some());
    let out = dir.path().join("out");
    run_all(&sc, &out);
    for f in FIGURES.iter().chain(&["fig3_navfn_robot2.png"]) {
        let p = out.join(f);
        assert!(p.is_file(), "{f} missing");
        if f.ends_with(".png") {
            assert_png(&p);
        }
    }
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "iteration,step,robot,x,y,time,x_m,y_m"
    );
    let ros = sc.ros.as_ref().unwrap();
    for l in lines.take(50) {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        let m = ros.to_world(h, v[3], v[4]);
        assert!((v[6] - m[0]).abs() < 1e-9 && (v[7] - m[1]).abs() < 1e-9);
        assert!((v[6] - (-1.0 + 0.05 * v[3])).abs() < 1e-9);
    }
}

#[test]
fn the_benchmark_plot_is_written_with_readable_ticks() {
    let dir = tempfile::tempdir().unwrap();
    let p = std::env::var("PODSEARCH_LOGLOG_OUT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| dir.path().join("loglog.png"));
    let pts: Vec<(f64, f64)> = [
        (4.0, 4.6),
        (16.0, 3.2),
        (64.0, 5.3),
        (256.0, 10.2),
        (1024.0, 22.4),
        (4096.0, 68.1),
    ]
    .to_vec();
    podsearch::cli::figures::loglog(
        &p,
        "iteration time vs robots",
        "robots",
        "ms",
        &[("cpu".into(), pts)],
    )
    .unwrap();
    assert!(std::fs::metadata(&p).unwrap().len() > 1000);
}

#[test]
fn a_log_colour_bar_is_labelled_at_both_ends() {
    // the bottom always says "<= lo"; the top carries the map's largest value when no decade
    // tick is near it (a map whose maximum is 0.99 would otherwise end its labels at 0.1)
    use podsearch::cli::figures::Scale;
    for (lo, hi, top) in [
        (0.00099, 0.99, Some("0.99")),
        (0.001, 1.0, None),
        (2e-6, 0.0213, Some("0.021")),
    ] {
        let s = Scale { lo, hi, log: true };
        let t = s.ticks();
        assert!(t[0].1.starts_with("<= "), "{t:?}");
        let (v, label) = t.last().unwrap();
        match top {
            Some(want) => assert_eq!((*v, label.as_str()), (hi, want), "{t:?}"),
            // a decade tick at the top already: nothing added
            None => assert!((*v - hi).abs() < 1e-12 && label == "1", "{t:?}"),
        }
        for w in t.windows(2) {
            assert!(w[0].0 < w[1].0, "ticks ascend: {t:?}");
        }
    }
}
