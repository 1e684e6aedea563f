//! Helpers shared by the integration tests: random scenarios and brute-force references.
#![allow(dead_code)]

use podsearch::grid::{to_fixed, Grid};
use podsearch::scenario::{gaussian_pod, Gaussian, Scenario, SearchParams};
use rand::{Rng, SeedableRng};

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
