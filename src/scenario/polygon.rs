//! Obstacle polygons: validity checks and bounded-cost scanline rasterisation.
//!
//! # Which cells a polygon blocks
//! A cell is blocked when its centre `(c + 0.5, r + 0.5)` is inside the polygon by the
//! even-odd rule, evaluated exactly as parry2d's `point_in_poly2d` does (but in `f64`): an
//! edge counts for a centre when `min(y_a, y_b) <= y < max(y_a, y_b)` (half-open in `y`, so
//! horizontal edges never count) and the edge passes strictly to the right of the centre.
//! Ties are therefore deterministic: a centre exactly on a *left* boundary is inside, one on a
//! *right* boundary is outside; a centre exactly on a vertex is decided by the same half-open
//! rule (the vertex belongs to the edge that goes up from it, not the one that ends there).
//!
//! # Cost
//! [`rasterize_polygon`] builds an edge table sorted by first row and walks the cell-centre
//! rows with an active-edge list: for each row it sorts the crossings of the active edges with
//! `y = r + 0.5` and blocks the cells between the 1st and 2nd, 3rd and 4th, ... crossing. Its
//! cost is `O(E log E + X log X + cells blocked)` for `E` edges and `X` row crossings
//! ([`row_crossings`]); [`crate::Scenario::parse`] caps `X` at [`MAX_ROW_CROSSINGS`] and the
//! vertex count at [`MAX_POLYGON_VERTICES`].
//!
//! # Validity ([`check_polygon`])
//! Finite coordinates with `|v| <= `[`MAX_COORD`], at least three points, no repeated
//! consecutive point, non-zero area, and simple: no two edges meet except consecutive edges at
//! their shared vertex. Candidate edge pairs come from a parry2d bounding-volume hierarchy
//! (`Qbvh`) over the edges' boxes; each candidate is then tested exactly in `f64`. The number
//! of candidate pairs is capped ([`MAX_EDGE_PAIRS`]) so the check stays bounded too.

use crate::grid::Grid;
use nalgebra::Point2;

/// Largest accepted magnitude of a polygon coordinate (`2^24` cells).
pub const MAX_COORD: f64 = 16_777_216.0;

/// Most polygon vertices a scenario may have, over all its obstacles.
pub const MAX_POLYGON_VERTICES: usize = 1_000_000;

/// Most edge/cell-centre-row crossings a scenario's polygons may have in total (the scanline
/// work), about two seconds of rasterisation.
pub const MAX_ROW_CROSSINGS: u64 = 1 << 27;

/// Most candidate edge pairs (overlapping edge boxes) the simplicity check of one polygon
/// looks at, besides a linear allowance of 64 per edge.
pub const MAX_EDGE_PAIRS: u64 = 1 << 24;

/// Why a polygon is refused.
#[derive(Clone, Debug, PartialEq)]
pub enum PolygonError {
    /// Point `index` is bad (non-finite or out of range); the message has the value.
    Point(usize, String),
    /// The polygon as a whole is bad (too few points, zero area, self-intersecting, ...).
    Shape(String),
}

/// Twice the signed area of the triangle `a b c`: the perp product of `b - a` and `c - a`
/// (positive when `c` is to the left of `a -> b` in `(x, y)` with `y` up).
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let a = Point2::from(a);
    (Point2::from(b) - a).perp(&(Point2::from(c) - a))
}

fn sign(v: f64) -> i8 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

/// `q`, known collinear with `a`-`b`, lies on the closed segment `a`-`b`.
fn on_segment(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> bool {
    q[0] >= a[0].min(b[0])
        && q[0] <= a[0].max(b[0])
        && q[1] >= a[1].min(b[1])
        && q[1] <= a[1].max(b[1])
}

/// The closed segments `p1`-`p2` and `p3`-`p4` share at least one point.
fn segments_touch(p1: [f64; 2], p2: [f64; 2], p3: [f64; 2], p4: [f64; 2]) -> bool {
    let d1 = sign(orient(p3, p4, p1));
    let d2 = sign(orient(p3, p4, p2));
    let d3 = sign(orient(p1, p2, p3));
    let d4 = sign(orient(p1, p2, p4));
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return true;
    }
    (d1 == 0 && on_segment(p3, p4, p1))
        || (d2 == 0 && on_segment(p3, p4, p2))
        || (d3 == 0 && on_segment(p1, p2, p3))
        || (d4 == 0 && on_segment(p1, p2, p4))
}

fn fmt_pt(p: [f64; 2]) -> String {
    format!("({:?}, {:?})", p[0], p[1])
}

/// Checks that `points` is a valid obstacle polygon (see the module docs).
pub fn check_polygon(points: &[[f64; 2]]) -> Result<(), PolygonError> {
    for (i, p) in points.iter().enumerate() {
        for v in p {
            if !v.is_finite() || v.abs() > MAX_COORD {
                return Err(PolygonError::Point(
                    i,
                    format!(
                        "coordinate {v:?} in {} must be finite with magnitude at most {MAX_COORD} (2^24)",
                        fmt_pt(*p)
                    ),
                ));
            }
        }
    }
    let n = points.len();
    if n < 3 {
        return Err(PolygonError::Shape(format!(
            "a polygon needs at least three points, got {n}"
        )));
    }
    for i in 0..n {
        let j = (i + 1) % n;
        if points[i] == points[j] {
            return Err(PolygonError::Shape(format!(
                "points[{i}] and points[{j}] are the same point {}; consecutive points must differ",
                fmt_pt(points[i])
            )));
        }
    }
    let o = points[0];
    let area2: f64 = (1..n - 1)
        .map(|i| orient(o, points[i], points[i + 1]))
        .sum();
    if area2 == 0.0 || !area2.is_finite() {
        return Err(PolygonError::Shape(format!(
            "the polygon is degenerate (area {}); it needs a non-zero area",
            super::input::num(area2 / 2.0)
        )));
    }
    check_simple(points)
}

/// Whether edges `i < j` of the closed polygon `points` meet where they must not: `Some`
/// with what is wrong. Consecutive edges share one vertex and must not fold back onto each
/// other; other edges must not touch at all.
fn edge_conflict(points: &[[f64; 2]], i: usize, j: usize) -> Option<String> {
    let n = points.len();
    let edge = |i: usize| (points[i], points[(i + 1) % n]);
    let (a, b) = edge(i);
    let (c, d) = edge(j);
    if j == i + 1 || (i == 0 && j == n - 1) {
        let (p, shared, q) = if j == i + 1 { (a, b, d) } else { (c, a, b) };
        let shared_p = Point2::from(shared);
        let (u, v) = (Point2::from(p) - shared_p, Point2::from(q) - shared_p);
        if orient(p, shared, q) == 0.0 && u.dot(&v) > 0.0 {
            return Some(format!(
                "edges {i} and {j} overlap (the outline folds back at {})",
                fmt_pt(shared)
            ));
        }
        None
    } else if segments_touch(a, b, c, d) {
        Some(format!(
            "edge {i} {} -> {} meets edge {j} {} -> {}",
            fmt_pt(a),
            fmt_pt(b),
            fmt_pt(c),
            fmt_pt(d)
        ))
    } else {
        None
    }
}

/// Checks that the polygon `points` (at least three points) is simple: every pair of edges
/// for small polygons, else the pairs whose boxes overlap in a bounding-volume hierarchy
/// (at most [`MAX_EDGE_PAIRS`] plus 64 per edge of them).
fn check_simple(points: &[[f64; 2]]) -> Result<(), PolygonError> {
    let n = points.len();
    let shape_err = |m: String| {
        PolygonError::Shape(format!(
            "{m}; an obstacle must be a simple (non-self-intersecting) polygon"
        ))
    };
    if n <= 32 {
        for i in 0..n {
            for j in i + 1..n {
                if let Some(m) = edge_conflict(points, i, j) {
                    return Err(shape_err(m));
                }
            }
        }
        return Ok(());
    }
    use parry2d::bounding_volume::Aabb;
    use parry2d::math::Point;
    use parry2d::partitioning::Qbvh;
    // Boxes in f32, widened so that they contain the f64 edges despite rounding.
    let aabb = |i: usize| {
        let (a, b) = (points[i], points[(i + 1) % n]);
        let m = a[0].abs().max(a[1].abs()).max(b[0].abs()).max(b[1].abs());
        let eps = (m * 1e-6 + 1e-6) as f32;
        Aabb::new(
            Point::new(a[0].min(b[0]) as f32 - eps, a[1].min(b[1]) as f32 - eps),
            Point::new(a[0].max(b[0]) as f32 + eps, a[1].max(b[1]) as f32 + eps),
        )
    };
    let mut qbvh = Qbvh::new();
    qbvh.clear_and_rebuild((0..n).map(|i| (i as u32, aabb(i))), 0.0);
    let budget = MAX_EDGE_PAIRS + 64 * n as u64;
    let mut seen = 0u64;
    let mut found = Vec::new();
    for i in 0..n {
        found.clear();
        qbvh.intersect_aabb(&aabb(i), &mut found);
        seen += found.len() as u64;
        if seen > budget {
            return Err(PolygonError::Shape(format!(
                "its {n} edges have more than {budget} pairs of overlapping bounding boxes, too \
                 many to check that the polygon is simple; split it into simpler polygons"
            )));
        }
        for &j in &found {
            let j = j as usize;
            if j > i {
                if let Some(m) = edge_conflict(points, i, j) {
                    return Err(shape_err(m));
                }
            }
        }
    }
    Ok(())
}

/// The rows `r0..r1` (clipped to `0..height`) whose centre `y = r + 0.5` satisfies
/// `lo <= y < hi`.
fn centre_rows(lo: f64, hi: f64, height: usize) -> (usize, usize) {
    let first = |y: f64| -> usize {
        // smallest r >= 0 with r + 0.5 >= y
        let h = height as f64;
        let mut r = (y - 0.5).ceil().clamp(0.0, h) as usize;
        while r > 0 && (r - 1) as f64 + 0.5 >= y {
            r -= 1;
        }
        while r < height && (r as f64 + 0.5) < y {
            r += 1;
        }
        r
    };
    let r0 = first(lo);
    let r1 = first(hi).max(r0);
    (r0, r1)
}

/// The number of (edge, cell-centre row) crossings rasterising `points` on a grid `height`
/// rows high costs: the scanline work of [`rasterize_polygon`].
pub fn row_crossings(points: &[[f64; 2]], height: usize) -> u64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            let (r0, r1) = centre_rows(a[1].min(b[1]), a[1].max(b[1]), height);
            (r1 - r0) as u64
        })
        .sum()
}

/// Blocks every cell whose centre lies inside the polygon `points` (even-odd rule, ties as in
/// the module docs), by scanline: `O(E log E + X log X + cells)` (see [`row_crossings`]).
/// Points that are not finite make the polygon block nothing.
pub fn rasterize_polygon(grid: &mut Grid, points: &[[f64; 2]]) {
    let n = points.len();
    if n < 3 || grid.width == 0 || grid.height == 0 {
        return;
    }
    if points.iter().flatten().any(|v| !v.is_finite()) {
        return;
    }
    // Edge table: (first row, end row, a, b) with a.y < b.y; horizontal edges never count.
    let mut edges: Vec<(usize, usize, [f64; 2], [f64; 2])> = Vec::with_capacity(n);
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        if a[1] == b[1] {
            continue;
        }
        let (lo, hi) = if a[1] < b[1] { (a, b) } else { (b, a) };
        let (r0, r1) = centre_rows(lo[1], hi[1], grid.height);
        if r0 < r1 {
            edges.push((r0, r1, lo, hi));
        }
    }
    if edges.is_empty() {
        return;
    }
    edges.sort_unstable_by_key(|e| e.0);
    let (w, wf) = (grid.width, grid.width as f64);
    let last = edges.iter().map(|e| e.1).max().unwrap_or(0);
    let mut next = 0;
    let mut active: Vec<(usize, usize, [f64; 2], [f64; 2])> = Vec::new();
    let mut xs: Vec<f64> = Vec::new();
    let mut r = edges[0].0;
    while r < last {
        if active.is_empty() && next < edges.len() && edges[next].0 > r {
            r = edges[next].0; // skip empty rows
        }
        while next < edges.len() && edges[next].0 == r {
            active.push(edges[next]);
            next += 1;
        }
        active.retain(|e| e.1 > r);
        let y = r as f64 + 0.5;
        xs.clear();
        xs.extend(
            active
                .iter()
                .map(|&(_, _, a, b)| a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])),
        );
        xs.sort_unstable_by(f64::total_cmp);
        let row = r * w;
        for pair in xs.chunks_exact(2) {
            // cells with x0 <= c + 0.5 < x1
            let c0 = (pair[0] - 0.5).ceil().clamp(0.0, wf) as usize;
            let c1 = (pair[1] - 0.5).ceil().clamp(0.0, wf) as usize;
            if c0 < c1 {
                grid.blocked[row + c0..row + c1].fill(true);
            }
        }
        r += 1;
    }
}
