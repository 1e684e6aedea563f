//! Stage 6: sensing. Each robot multiplies the POD map by its `beta` on every cell whose centre
//! its sensor (radius `R`) saw during the iteration — **once per robot and iteration**, however
//! many control steps it took there:
//!
//! ```text
//! M(c) <- M(c) * beta^k(c),   k(c) = #{ robots i : dist(centre(c), P_i) <= R_i }
//! ```
//!
//! where `P_i` is what robot `i` sensed from ([`SensingMode`], the scenario's `search.sensing`):
//! * [`SensingMode::Swept`] (default): its whole trajectory in the iteration, the exact
//!   piecewise-linear path the control law produced (start, every straight segment's end —
//!   not positions sampled every `dt`). `dt` only refines the integration; it never changes
//!   how often a cell is sensed.
//! * [`SensingMode::AtGoal`]: the single point where its actuation ended (the paper's step 6
//!   read literally).
//!
//! Robots with different `beta` ([`crate::scenario::TeamParams`]) are sensed in groups of equal
//! `beta`, in increasing order of `beta`, one [`crate::backend::Backend::sense_listed`] call
//! each (the simulation lists each sweep's cells once, [`sweep_lists`], for the looks, the
//! detection shares and the CPU backend), so the floating-point products happen in the same
//! order on every backend.
//!
//! # Exact distances
//! A path is handed to the backends as a [`Sweep`]: a polyline of fixed-point vertices
//! ([`crate::grid::to_fixed`], 1/256 cell) and the fixed-point squared radius
//! ([`radius2_fixed`]). A cell centre `C = (256 c + 128, 256 r + 128)` is within `R` of the
//! segment `AB` when ([`near_segment`]), with `d = B - A`, `w = C - A`:
//! * `w.d <= 0`: `|w|^2 <= R2` (A is the closest point);
//! * `w.d >= |d|^2`: `|C - B|^2 <= R2` (B is the closest point);
//! * else: `(w x d)^2 <= R2 |d|^2` (the perpendicular foot is inside the segment).
//!
//! All in integers, so the test is exact and no shader compiler can change it. To keep every
//! product within the 32-bit halves the GPU works with, segments are at most
//! [`MAX_SEGMENT`] fixed-point units long per axis ([`SweepList::push`] splits longer ones at
//! exact integer points; control-law segments never come near that: each stays inside one
//! cell) and a segment is only tested against the cells within its box widened by the radius.
//!
//! GPU twin: `shaders/sensing.wgsl`. Both sides find, for every cell, the number `k` of sweeps
//! that saw it, then multiply the cell by `beta`, `k` times in a row ([`decay`]); results below
//! `f32::MIN_POSITIVE` are flushed to zero on both sides (GPUs may flush subnormals; this makes
//! them all agree).
//! * The GPU works in two passes: **scatter** tests every cell of each sweep's box against the
//!   sweep's segments and adds one to the cell's hit count ([`scatter`] is that loop), then
//!   **apply** decays each hit cell and clears its count ([`apply`]).
//! * The CPU backend takes each sweep's cells from [`sweep_cells`] (it visits each segment's
//!   nearby rows and columns: the same set by the exact test), groups them by mass block and
//!   counts `k` per block, then decays and re-sums each block on one thread.

use bytemuck::{Pod, Zeroable};

/// Largest sensing radius accepted, in cells (keeps the integer tests in 32-bit halves).
pub const MAX_RADIUS: f64 = 100.0;

/// Longest segment of a [`Sweep`] per axis, in fixed-point units (16 cells).
pub const MAX_SEGMENT: i32 = 16 * 256;

/// What a robot senses from in one iteration (the scenario's `search.sensing`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensingMode {
    /// Every point of its exact trajectory: a cell is sensed once if the path came within `R`.
    #[default]
    Swept,
    /// The point where its actuation ended, once per iteration (the paper's step 6).
    AtGoal,
}

crate::error::named_choice!(SensingMode, "sensing mode", [Swept => "swept", AtGoal => "at_goal"]);

/// The fixed-point squared radius: a cell centre at squared fixed-point distance `d2` is seen
/// when `d2 <= radius2_fixed(R)`.
pub fn radius2_fixed(r: f64) -> u32 {
    let rf = r * crate::grid::FIXED_SCALE;
    (rf * rf).floor() as u32
}

/// A margin larger than the radius, in fixed-point units: every point within the radius of a
/// segment lies within `margin` of it on each axis.
pub fn margin_fixed(radius2: u32) -> i32 {
    (radius2 as u64).isqrt() as i32 + 1
}

/// One robot's sensing in one iteration: the polyline `points[first..first + count]`
/// (fixed-point vertices; one point senses a disc), the sensor's fixed-point squared radius,
/// and the box of cells `[c0, c1] x [r0, r1]` (inclusive, clipped to the grid; empty when
/// `c1 < c0` or `r1 < r0`) whose centres can be within the radius.
///
/// The layout is shared with `struct Sweep` in `shaders/sensing.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct Sweep {
    /// Index of the first vertex in the point list.
    pub first: u32,
    /// Number of vertices (at least one).
    pub count: u32,
    /// Fixed-point squared radius ([`radius2_fixed`]).
    pub radius2: u32,
    /// [`margin_fixed`] of `radius2`.
    pub margin: i32,
    /// First column of the box.
    pub c0: i32,
    /// First row of the box.
    pub r0: i32,
    /// Last column of the box.
    pub c1: i32,
    /// Last row of the box.
    pub r1: i32,
}

impl Sweep {
    /// The number of segments the kernels loop over: `count - 1`, or one (a point) when the
    /// polyline has a single vertex.
    pub fn segments(&self) -> usize {
        (self.count as usize).saturating_sub(1).max(1)
    }

    /// True when the fixed-point point `q` (a cell centre) is within the radius of one of the
    /// sweep's segments: each segment's widened box first ([`in_segment_box`]), then the exact
    /// test ([`near_segment`]). The test every backend and the hidden targets apply.
    #[inline]
    pub fn sees(&self, points: &[[i32; 2]], q: [i32; 2]) -> bool {
        (0..self.segments()).any(|j| {
            let (a, b) = self.segment(points, j);
            in_segment_box(a, b, q, self.margin) && near_segment(a, b, q, self.radius2)
        })
    }

    /// Segment `j` of the sweep in `points`: its two fixed-point end points (equal for a point).
    #[inline]
    pub fn segment(&self, points: &[[i32; 2]], j: usize) -> ([i32; 2], [i32; 2]) {
        let f = self.first as usize;
        let last = f + self.count as usize - 1;
        (points[f + j], points[(f + j + 1).min(last)])
    }
}

/// The sweeps of one [`crate::backend::Backend::sense`] call and the points they index.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweepList {
    /// One per robot.
    pub sweeps: Vec<Sweep>,
    /// Every sweep's vertices, back to back.
    pub points: Vec<[i32; 2]>,
}

impl SweepList {
    /// Empties the list (keeps the memory).
    pub fn clear(&mut self) {
        self.sweeps.clear();
        self.points.clear();
    }

    /// True when no sweep was pushed.
    pub fn is_empty(&self) -> bool {
        self.sweeps.is_empty()
    }

    /// Adds a robot's path (grid coordinates, at least one point) with the sensor's fixed-point
    /// squared radius, on a `width x height` grid. Points are rounded to fixed point and
    /// repeated points dropped; consecutive segments that are exactly collinear and point the
    /// same way are merged while the result stays within [`MAX_SEGMENT`] (their union is the
    /// same set of points, so the cells seen do not change); segments longer than
    /// [`MAX_SEGMENT`] are split at exact integer points (within one fixed-point unit of the
    /// straight line).
    pub fn push(
        &mut self,
        path: impl IntoIterator<Item = [f64; 2]>,
        radius2: u32,
        width: usize,
        height: usize,
    ) {
        let first = self.points.len();
        for p in path {
            let q = crate::grid::to_fixed(p);
            self.push_point(first, q);
        }
        let pts = &self.points[first..];
        assert!(!pts.is_empty(), "a sweep needs at least one point");
        let margin = margin_fixed(radius2) as i64;
        let (mut x0, mut y0, mut x1, mut y1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
        for q in pts {
            x0 = x0.min(q[0] as i64);
            y0 = y0.min(q[1] as i64);
            x1 = x1.max(q[0] as i64);
            y1 = y1.max(q[1] as i64);
        }
        let (c0, c1) = centre_range(x0 - margin, x1 + margin, width);
        let (r0, r1) = centre_range(y0 - margin, y1 + margin, height);
        self.sweeps.push(Sweep {
            first: first as u32,
            count: pts.len() as u32,
            radius2,
            margin: margin as i32,
            c0,
            r0,
            c1,
            r1,
        });
    }

    /// Appends the sweeps of `other` (their vertices after this list's): pushing paths into
    /// lists of their own, in parallel, then appending them in order gives the list that
    /// pushing them here one by one gives.
    pub fn append(&mut self, other: &SweepList) {
        let shift = self.points.len() as u32;
        self.points.extend_from_slice(&other.points);
        self.sweeps.extend(other.sweeps.iter().map(|s| Sweep {
            first: s.first + shift,
            ..*s
        }));
    }

    fn push_point(&mut self, first: usize, q: [i32; 2]) {
        let n = self.points.len() - first;
        if n > 0 && self.points[first + n - 1] == q {
            return;
        }
        if n > 0 {
            let a = self.points[first + n - 1];
            let (dx, dy) = ((q[0] - a[0]) as i64, (q[1] - a[1]) as i64);
            let steps = (dx.abs().max(dy.abs()) + MAX_SEGMENT as i64 - 1) / MAX_SEGMENT as i64;
            if steps > 1 {
                for k in 1..steps {
                    let m = [
                        a[0] + (dx * k).div_euclid(steps) as i32,
                        a[1] + (dy * k).div_euclid(steps) as i32,
                    ];
                    self.points.push(m);
                }
                self.points.push(q);
                return;
            }
        }
        if n > 1 {
            // merge B into A..q when A, B, q are collinear, B between them, and A..q is short
            let (a, b) = (self.points[first + n - 2], self.points[first + n - 1]);
            let (ux, uy) = ((b[0] - a[0]) as i64, (b[1] - a[1]) as i64);
            let (vx, vy) = ((q[0] - b[0]) as i64, (q[1] - b[1]) as i64);
            let (tx, ty) = ((q[0] - a[0]) as i64, (q[1] - a[1]) as i64);
            if ux * vy - uy * vx == 0
                && ux * vx + uy * vy > 0
                && tx.abs() <= MAX_SEGMENT as i64
                && ty.abs() <= MAX_SEGMENT as i64
            {
                self.points[first + n - 1] = q;
                return;
            }
        }
        self.points.push(q);
    }
}

/// The cells `[lo, hi]` (clipped to `0..n`) whose fixed-point centres `256 i + 128` lie in
/// `[a, b]`.
fn centre_range(a: i64, b: i64, n: usize) -> (i32, i32) {
    let lo = (a - 128 + 255).div_euclid(256).max(0);
    let hi = (b - 128).div_euclid(256).min(n as i64 - 1);
    (lo as i32, hi as i32)
}

/// The exact test: is the fixed-point point `c` within `sqrt(radius2)` of the segment `a b`
/// (a point when `a == b`)? See the module docs for the three cases. The CPU computes in
/// 64-bit integers; `near_segment` in `shaders/sensing.wgsl` builds the same products from
/// 32-bit halves (exact within the bounds the callers keep: see [`MAX_SEGMENT`]).
#[inline]
pub fn near_segment(a: [i32; 2], b: [i32; 2], c: [i32; 2], radius2: u32) -> bool {
    let (dx, dy) = ((b[0] - a[0]) as i64, (b[1] - a[1]) as i64);
    let (wx, wy) = ((c[0] - a[0]) as i64, (c[1] - a[1]) as i64);
    let dot = wx * dx + wy * dy;
    if dot <= 0 {
        return wx * wx + wy * wy <= radius2 as i64;
    }
    let len2 = dx * dx + dy * dy;
    if dot >= len2 {
        let (ux, uy) = ((c[0] - b[0]) as i64, (c[1] - b[1]) as i64);
        return ux * ux + uy * uy <= radius2 as i64;
    }
    let cross = wx * dy - wy * dx;
    (cross * cross) as u64 <= radius2 as u64 * len2 as u64
}

/// True when cell centre `c` is inside the box of segment `a b` widened by `margin` (the
/// prefilter both backends apply before [`near_segment`]).
#[inline]
pub fn in_segment_box(a: [i32; 2], b: [i32; 2], c: [i32; 2], margin: i32) -> bool {
    c[0] >= a[0].min(b[0]) - margin
        && c[0] <= a[0].max(b[0]) + margin
        && c[1] >= a[1].min(b[1]) - margin
        && c[1] <= a[1].max(b[1]) + margin
}

/// The fixed-point centre of cell `(row r, col c)`.
#[inline]
pub fn centre(r: i32, c: i32) -> [i32; 2] {
    [c * 256 + 128, r * 256 + 128]
}

/// The cells (row-major indices on a grid `width` wide) that sweep `s` saw, each once, into
/// `out` (any order). `seen` is scratch memory. Visits, for each segment, only the rows and
/// columns its widened box allows and tests each cell not yet seen with [`near_segment`].
pub fn sweep_cells(
    width: usize,
    s: &Sweep,
    points: &[[i32; 2]],
    seen: &mut Vec<bool>,
    out: &mut Vec<u32>,
) {
    out.clear();
    if s.c1 < s.c0 || s.r1 < s.r0 {
        return;
    }
    let bw = (s.c1 - s.c0 + 1) as usize;
    let bh = (s.r1 - s.r0 + 1) as usize;
    seen.clear();
    seen.resize(bw * bh, false);
    let m = s.margin as i64;
    for j in 0..s.segments() {
        let (a, b) = s.segment(points, j);
        let (ay, by) = (a[1] as i64, b[1] as i64);
        let (ry0, ry1) = centre_range(ay.min(by) - m, ay.max(by) + m, usize::MAX >> 2);
        let (r_lo, r_hi) = (ry0.max(s.r0), ry1.min(s.r1));
        let inv_dy = 1.0 / (by - ay) as f64;
        let dx = (b[0] - a[0]) as f64;
        for r in r_lo..=r_hi {
            let yc = r as i64 * 256 + 128;
            // the part of the segment within `m` of this row, on the x axis, widened to whole
            // units: truncation minus one is below and truncation plus two above any x, of
            // either sign, by far more than the rounding of these products (the cells in the
            // range are tested exactly, so only a range that missed one could matter)
            let (xa, xb) = if a[1] == b[1] {
                (a[0].min(b[0]) as i64, a[0].max(b[0]) as i64)
            } else {
                let t0 = ((yc - m - ay) as f64 * inv_dy).clamp(0.0, 1.0);
                let t1 = ((yc + m - ay) as f64 * inv_dy).clamp(0.0, 1.0);
                let (xa, xb) = (a[0] as f64 + dx * t0, a[0] as f64 + dx * t1);
                (xa.min(xb) as i64 - 1, xa.max(xb) as i64 + 2)
            };
            let (cx0, cx1) = centre_range(xa - m, xb + m, usize::MAX >> 2);
            let (c_lo, c_hi) = (cx0.max(s.c0), cx1.min(s.c1));
            let row = (r - s.r0) as usize * bw;
            for c in c_lo..=c_hi {
                let k = row + (c - s.c0) as usize;
                if !seen[k] && near_segment(a, b, centre(r, c), s.radius2) {
                    seen[k] = true;
                    out.push((r as usize * width + c as usize) as u32);
                }
            }
        }
    }
}

/// Sweeps per parallel task of the sensing stage's passes over sweeps ([`sweep_lists`], the
/// simulation's building of the sweeps and counting of the looks; fewer run on one thread).
pub(crate) const SWEEPS_PER_TASK: usize = 16;

/// The cells of every sweep of `list` ([`sweep_cells`]) into `out[j]` for sweep `j`, the sweeps
/// in parallel (all CPU threads): the one place the CPU lists what each sweep saw, for the CPU
/// backend's sensing, the looks and the detection shares.
pub fn sweep_lists(width: usize, list: &SweepList, out: &mut Vec<Vec<u32>>) {
    use rayon::prelude::*;
    out.resize_with(list.sweeps.len(), Vec::new);
    list.sweeps
        .par_iter()
        .zip(out.par_iter_mut())
        .with_min_len(SWEEPS_PER_TASK)
        .for_each_init(Vec::new, |seen, (s, cells)| {
            sweep_cells(width, s, &list.points, seen, cells)
        });
}

/// CPU mirror of the `scatter` kernel: for every sweep, every cell of its box, is any of its
/// segments (box-prefiltered) within the radius? Adds one to the count of each such cell;
/// cells hit for the first time are appended to `touched`. (The CPU backend gets the same
/// cells faster from [`sweep_cells`].)
pub fn scatter(
    width: usize,
    sweeps: &[Sweep],
    points: &[[i32; 2]],
    counts: &mut [u32],
    touched: &mut Vec<u32>,
) {
    for s in sweeps {
        for r in s.r0..=s.r1 {
            for c in s.c0..=s.c1 {
                if s.sees(points, centre(r, c)) {
                    let i = r as usize * width + c as usize;
                    if counts[i] == 0 {
                        touched.push(i as u32);
                    }
                    counts[i] += 1;
                }
            }
        }
    }
}

/// `v * beta`, `k` times, each product below the smallest normal flushed to zero.
#[inline]
pub fn decay(mut v: f32, beta: f32, k: u32) -> f32 {
    for _ in 0..k {
        v *= beta;
        if v < f32::MIN_POSITIVE {
            return 0.0;
        }
    }
    v
}

/// CPU mirror of the `apply` kernel: decays the hit cells and clears their counts.
/// The indices in `touched` stay; clear it before the next [`scatter`].
pub fn apply(pod: &mut [f32], counts: &mut [u32], touched: &mut [u32], beta: f32) {
    for &i in touched.iter() {
        let i = i as usize;
        pod[i] = decay(pod[i], beta, counts[i]);
        counts[i] = 0;
    }
}

/// Cells per block of the remaining-mass reduction (the GPU workgroup size).
pub const MASS_BLOCK: usize = 256;

/// CPU mirror of the `block_sum` kernel: the sum of one block of `MASS_BLOCK` cells as a
/// pairwise tree in `f32` (stride 128, 64, ..., 1), the order the GPU's workgroup uses.
pub fn block_sum(values: &[f32]) -> f32 {
    let mut s = [0.0f32; MASS_BLOCK];
    s[..values.len()].copy_from_slice(values);
    let mut stride = MASS_BLOCK / 2;
    while stride > 0 {
        for l in 0..stride {
            s[l] += s[l + stride];
        }
        stride /= 2;
    }
    s[0]
}

/// The remaining POD mass from the per-block sums (added in `f64`, in block order).
pub fn total_mass(blocks: &[f32]) -> f64 {
    blocks.iter().map(|&b| b as f64).sum()
}
