//! Helpers shared by the integration tests: random scenarios and brute-force references.
#![allow(dead_code)]

use podsearch::grid::{to_fixed, Grid};
use podsearch::scenario::{gaussian_pod, Gaussian, Scenario, SearchParams};
use rand::{Rng, SeedableRng};

/// Makes a fresh backend.
pub type Factory = Box<dyn Fn() -> Box<dyn podsearch::backend::Backend>>;

/// The backends every suite runs on (cubecl-style: written once, run on each): the CPU (the
/// reference, first) and, with the `gpu` feature and an adapter, the GPU. Without an adapter the
/// GPU cases are skipped with a note naming `suite`, unless `PODSEARCH_REQUIRE_GPU=1` (set by
/// `.ci/run`), which makes it a failure.
#[cfg_attr(not(feature = "gpu"), allow(unused_mut, unused_variables))]
pub fn backends(suite: &str) -> Vec<(&'static str, Factory)> {
    let mut v: Vec<(&'static str, Factory)> = vec![(
        "cpu",
        Box::new(|| Box::new(podsearch::backend::CpuBackend::new())),
    )];
    #[cfg(feature = "gpu")]
    match podsearch::backend::GpuBackend::new() {
        Ok(b) => {
            eprintln!(
                "{suite}: GPU adapter {}",
                podsearch::backend::Backend::info(&b).device
            );
            drop(b);
            v.push((
                "gpu",
                Box::new(|| {
                    Box::new(podsearch::backend::GpuBackend::new().expect("adapter seen before"))
                }),
            ));
        }
        Err(e) => {
            if std::env::var("PODSEARCH_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("PODSEARCH_REQUIRE_GPU=1 but no GPU backend: {e}");
            }
            eprintln!("{suite}: GPU cases skipped, no adapter: {e}");
        }
    }
    v
}

/// A random grid with rectangular and polygonal obstacles, a random POD mixture and `n`
/// robots in distinct free cells.
pub fn random_scenario(seed: u64, w: usize, h: usize, n: usize, density: f64) -> Scenario {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut grid = Grid::new(w, h);
    let blocks = ((w * h) as f64 * density / 20.0) as usize;
    for _ in 0..blocks {
        let (bw, bh) = (rng.random_range(1..6), rng.random_range(1..6));
        let (c0, r0) = (rng.random_range(0..w), rng.random_range(0..h));
        for r in r0..(r0 + bh).min(h) {
            for c in c0..(c0 + bw).min(w) {
                grid.blocked[r * w + c] = true;
            }
        }
    }
    if w >= 12 && h >= 12 {
        // one non-convex polygon
        let (x, y) = (
            rng.random_range(1.0..w as f64 - 10.0),
            rng.random_range(1.0..h as f64 - 10.0),
        );
        podsearch::scenario::rasterize_polygon(
            &mut grid,
            &[
                [x, y],
                [x + 8.0, y],
                [x + 8.0, y + 2.0],
                [x + 2.5, y + 2.0],
                [x + 2.5, y + 8.0],
                [x, y + 8.0],
            ],
        );
    }
    let gs: Vec<Gaussian> = (0..4)
        .map(|_| Gaussian {
            x: rng.random_range(0.0..w as f64),
            y: rng.random_range(0.0..h as f64),
            sigma: rng.random_range(1.0..(w.min(h) as f64 / 3.0).max(1.5)),
            weight: rng.random_range(0.2..1.0),
        })
        .collect();
    let pod = gaussian_pod(&grid, &gs, 0.01);
    let mut robots = Vec::new();
    let mut used = std::collections::HashSet::new();
    while robots.len() < n {
        let (c, r) = (rng.random_range(0..w), rng.random_range(0..h));
        if grid.is_free(r, c) && used.insert((r, c)) {
            robots.push([
                c as f64 + rng.random_range(0.0..1.0),
                r as f64 + rng.random_range(0.0..1.0),
            ]);
        }
    }
    let params = SearchParams {
        iterations: 10,
        seed,
        ..SearchParams::default()
    };
    Scenario::new(grid, pod, robots, params)
}

/// Brute force: nearest robot to every free cell centre by exact squared distance in f64 (the
/// fixed-point sites are multiples of 1/256, so f64 is exact here), ties to the lowest index.
pub fn brute_force_labels(grid: &Grid, positions: &[[f64; 2]]) -> Vec<i32> {
    let sites: Vec<[f64; 2]> = positions
        .iter()
        .map(|&p| {
            let q = to_fixed(p);
            [q[0] as f64 / 256.0, q[1] as f64 / 256.0]
        })
        .collect();
    let mut out = vec![-1; grid.cells()];
    for r in 0..grid.height {
        for c in 0..grid.width {
            if grid.blocked[r * grid.width + c] {
                continue;
            }
            let (x, y) = (c as f64 + 0.5, r as f64 + 0.5);
            let mut best = (f64::INFINITY, -1);
            for (i, s) in sites.iter().enumerate() {
                let d = (x - s[0]).powi(2) + (y - s[1]).powi(2);
                if d < best.0 {
                    best = (d, i as i32);
                }
            }
            out[r * grid.width + c] = best.1;
        }
    }
    out
}

/// Plain BFS on the corner graph of the cells labelled `robot`, over the whole grid:
/// `(H+1) x (W+1)` values, `+inf` where not reached.
pub fn brute_force_bfs(
    labels: &[i32],
    w: usize,
    h: usize,
    robot: i32,
    goal: (usize, usize),
) -> Vec<f32> {
    let own = |r: isize, c: isize| {
        r >= 0
            && c >= 0
            && (r as usize) < h
            && (c as usize) < w
            && labels[r as usize * w + c as usize] == robot
    };
    let vw = w + 1;
    let mut dist = vec![f32::INFINITY; (w + 1) * (h + 1)];
    let mut q = std::collections::VecDeque::new();
    dist[goal.1 * vw + goal.0] = 0.0;
    q.push_back(goal);
    while let Some((c, r)) = q.pop_front() {
        let d = dist[r * vw + c];
        let (ci, ri) = (c as isize, r as isize);
        let mut nbs = Vec::new();
        if c > 0 && (own(ri - 1, ci - 1) || own(ri, ci - 1)) {
            nbs.push((c - 1, r));
        }
        if c < w && (own(ri - 1, ci) || own(ri, ci)) {
            nbs.push((c + 1, r));
        }
        if r > 0 && (own(ri - 1, ci - 1) || own(ri - 1, ci)) {
            nbs.push((c, r - 1));
        }
        if r < h && (own(ri, ci - 1) || own(ri, ci)) {
            nbs.push((c, r + 1));
        }
        for (nc, nr) in nbs {
            if dist[nr * vw + nc].is_infinite() {
                dist[nr * vw + nc] = d + 1.0;
                q.push_back((nc, nr));
            }
        }
    }
    dist
}

/// True when `p` lies in the closed square of some cell labelled `robot`.
pub fn in_closed_region(labels: &[i32], w: usize, h: usize, robot: i32, p: [f64; 2]) -> bool {
    let eps = 1e-9;
    let xs = [(p[0] - eps).floor(), (p[0] + eps).floor()];
    let ys = [(p[1] - eps).floor(), (p[1] + eps).floor()];
    for y in ys {
        for x in xs {
            if x >= 0.0
                && y >= 0.0
                && (x as usize) < w
                && (y as usize) < h
                && labels[y as usize * w + x as usize] == robot
            {
                return true;
            }
        }
    }
    false
}

/// Exact reference for "is `c` within `sqrt(r2)` of segment `a b`" (fixed-point integers): the
/// squared distance to the closest point `a + t (b - a)`, `t = clamp(w.d / |d|^2, 0, 1)`, as a
/// fraction in `i128` (`|w|^2 |d|^2 - (w.d)^2` over `|d|^2` in the interior).
pub fn segment_within(a: [i32; 2], b: [i32; 2], c: [i32; 2], r2: u32) -> bool {
    let d = [(b[0] - a[0]) as i128, (b[1] - a[1]) as i128];
    let w = [(c[0] - a[0]) as i128, (c[1] - a[1]) as i128];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let dot = w[0] * d[0] + w[1] * d[1];
    let r2 = r2 as i128;
    if len2 == 0 || dot <= 0 {
        return w[0] * w[0] + w[1] * w[1] <= r2;
    }
    if dot >= len2 {
        let u = [(c[0] - b[0]) as i128, (c[1] - b[1]) as i128];
        return u[0] * u[0] + u[1] * u[1] <= r2;
    }
    let ww = w[0] * w[0] + w[1] * w[1];
    ww * len2 - dot * dot <= r2 * len2
}

/// Brute force over every cell centre of a `w x h` grid and every segment of the fixed-point
/// polyline `pts` (one point: a disc): `true` where some segment is within the radius.
pub fn brute_force_swept(w: usize, h: usize, pts: &[[i32; 2]], r2: u32) -> Vec<bool> {
    let mut out = vec![false; w * h];
    for r in 0..h {
        for c in 0..w {
            let q = [c as i32 * 256 + 128, r as i32 * 256 + 128];
            out[r * w + c] = if pts.len() == 1 {
                segment_within(pts[0], pts[0], q, r2)
            } else {
                pts.windows(2).any(|s| segment_within(s[0], s[1], q, r2))
            };
        }
    }
    out
}

/// The map after one sensing pass, by brute force: robots `(fixed-point polyline, radius2,
/// beta)` grouped by `beta` in increasing order; in each group a cell is multiplied by `beta`
/// once per robot whose polyline came within its radius (flushing below the smallest normal).
pub fn brute_force_sensing(
    w: usize,
    h: usize,
    pod: &[f32],
    robots: &[(Vec<[i32; 2]>, u32, f32)],
) -> Vec<f32> {
    let mut betas: Vec<f32> = robots.iter().map(|r| r.2).collect();
    betas.sort_by(f32::total_cmp);
    betas.dedup();
    let mut out = pod.to_vec();
    for beta in betas {
        let mut k = vec![0u32; w * h];
        for (pts, r2, _) in robots.iter().filter(|r| r.2 == beta) {
            for (i, hit) in brute_force_swept(w, h, pts, *r2).into_iter().enumerate() {
                k[i] += hit as u32;
            }
        }
        for (v, &k) in out.iter_mut().zip(&k) {
            for _ in 0..k {
                *v *= beta;
                if *v < f32::MIN_POSITIVE {
                    *v = 0.0;
                }
            }
        }
    }
    out
}

/// A random polyline on a `w x h` grid: `n` vertices, steps of up to `max_step` cells, every
/// third step repeated (exactly collinear, to exercise the merging), some axis-aligned and
/// diagonal, all inside the grid.
pub fn random_polyline(
    rng: &mut impl Rng,
    w: usize,
    h: usize,
    n: usize,
    max_step: f64,
) -> Vec<[f64; 2]> {
    let clampx = |v: f64| v.clamp(0.0, w as f64);
    let clampy = |v: f64| v.clamp(0.0, h as f64);
    let mut p = [
        rng.random_range(0.0..w as f64),
        rng.random_range(0.0..h as f64),
    ];
    let mut out = vec![p];
    let mut last = [0.0, 0.0];
    for k in 1..n {
        let step = match k % 5 {
            0 => last,
            1 => [rng.random_range(-max_step..max_step), 0.0],
            2 => {
                let s = rng.random_range(-max_step..max_step);
                [s, s]
            }
            _ => [
                rng.random_range(-max_step..max_step),
                rng.random_range(-max_step..max_step),
            ],
        };
        last = step;
        p = [clampx(p[0] + step[0]), clampy(p[1] + step[1])];
        out.push(p);
    }
    out
}

/// A motion field: a smooth swirl about the grid's centre, `strength` cells per time unit at
/// the border, plus uniform noise in `(-noise, noise)`, one velocity `[vx, vy]` per cell.
pub fn swirl(w: usize, h: usize, seed: u64, strength: f64, noise: f64) -> Vec<[f32; 2]> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..w * h)
        .map(|i| {
            let (x, y) = (
                (i % w) as f64 / w as f64 - 0.5,
                (i / w) as f64 / h as f64 - 0.5,
            );
            [
                (-y * strength + rng.random_range(-noise..noise)) as f32,
                (x * strength + rng.random_range(-noise..noise)) as f32,
            ]
        })
        .collect()
}

/// The cells (row-major) of a `w x h` grid whose closed squares hold `p` (one to four).
pub fn squares(w: usize, h: usize, p: [f64; 2]) -> Vec<usize> {
    let eps = 1e-9;
    let mut out = Vec::new();
    for y in [(p[1] - eps).floor(), (p[1] + eps).floor()] {
        for x in [(p[0] - eps).floor(), (p[0] + eps).floor()] {
            if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
                let c = y as usize * w + x as usize;
                if !out.contains(&c) {
                    out.push(c);
                }
            }
        }
    }
    out
}
