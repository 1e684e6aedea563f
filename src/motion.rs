//! Moving targets: drift and diffusion of the POD map (the scenario's `[pod.motion]`).
//!
//! A castaway drifts with the current, a lost hiker walks, a plume spreads: after the sensing
//! of each iteration the map is advanced by the iteration's elapsed (physical) time
//! ([`crate::sim::IterationRecord::time`]) with a conservative finite-volume scheme, and so is
//! every hidden target ([`move_targets`]).
//!
//! # The model
//! Every free cell has, per face `d` in the order **E, W, S, N** (`+x`, `-x`, `+y`, `-y`;
//! `x` is the column, `y` the row, row 0 at the top; [`E`], [`W`], [`S`], [`N`]), an outward rate in `f32`:
//!
//! ```text
//! rate[c][d] = max(u_d, 0) + D     (cells per time unit)
//! ```
//!
//! where `u_d` is the face velocity along the face's outward normal (upwind advection: mass
//! leaves through a face only when the flow goes out of it) and `D` the diffusion coefficient
//! (cells^2 per time unit; on a unit grid the diffusive flux `D (m_c - m_n)` is a rate `D` each
//! way). `u_d` is the constant `drift` (`+vx` east, `-vx` west, `+vy` south, `-vy` north), or
//! for a `field` the average of the two cells' velocities. The rate is zero where the
//! neighbour is an obstacle or outside the grid, and zero for obstacle cells. Rates are
//! computed once in `f64` and rounded to `f32` once ([`MotionRates::new`]).
//!
//! An iteration of length `t` is `n` equal sub-steps `dt = f32(t / n)`, the smallest `n` with
//! `dt * max_c sum_d rate[c][d] <= CFL_LIMIT` ([`MotionRates::substeps`], in `f64`, at most
//! [`MAX_SUBSTEPS`]), so no cell sends more than it has. A sub-step moves the fraction
//! `a[c][d] = flush(rate[c][d] * dt)` of each cell's mass `m[c]` through face `d`
//! ([`fraction`]):
//!
//! ```text
//! f[c][d] = flush(m[c] * a[c][d])                                   (flux)
//! sent    = ((f[c][E] + f[c][W]) + f[c][S]) + f[c][N]
//! kept    = flush(m[c] - sent)
//! m'[c]   = (((kept + f[e][W]) + f[w][E]) + f[s][N]) + f[n][S]    (transport)
//! ```
//!
//! with `e, w, s, n` the cell's east, west, south and north neighbours (a missing neighbour
//! sends nothing). Every unit of mass that leaves a cell arrives in its neighbour, so the
//! scheme is conservative up to `f32` rounding; mass never enters an obstacle and never
//! crosses the grid's border. It is the expectation of a random walk: in each sub-step a unit
//! of mass in `c` steps through face `d` with probability `a[c][d]` — which is exactly how the
//! hidden targets move ([`move_targets`]), so the probability that a target is still
//! undetected stays `mass(t) / mass(0)`. Under pure drift `v` the centroid of a pulse moves
//! `v t`; under pure diffusion its variance grows `2 D t` per axis (a sub-step adds
//! `2 D dt`), away from walls (`tests/motion.rs`).
//!
//! # Exactly the same bits on every backend
//! Vulkan requires `OpFAdd`, `OpFSub` and `OpFMul` to be correctly rounded (round to nearest
//! even); the only freedom a shader compiler has with them is *contraction*: fusing a product
//! that feeds an addition into one `fma`, which rounds once instead of twice. The GPU kernel
//! (`shaders/motion.wgsl`) therefore runs each sub-step as **two dispatches**: `flux` computes
//! the products only (`rate * dt`, then `m * a`) and stores them to a flux buffer; `transport`
//! (one workgroup per `MOTION_TILE x MOTION_TILE` tile, the tile's and its one-cell halo's
//! fluxes in workgroup memory) adds and subtracts loaded values only, in the one association
//! order above. No kernel has a product feeding an addition, so nothing can be contracted and
//! every operation is a single correctly rounded one. Rust never contracts `f32` operations,
//! so the CPU reference may compute the same products and sums in one pass ([`flux`] and
//! [`transport`] mirror the kernels; the CPU backend fuses them, band by band of rows in
//! parallel: [`advance_uniform`], [`advance_field`]). No division, no reassociation, no
//! transcendental is involved.
//!
//! Subnormals: GPUs may flush subnormal inputs and results to zero, so both sides flush every
//! rate, sub-step length, fraction, flux and kept mass below [`FLUSH_BELOW`] (`2^-125`, twice
//! the smallest normal: a product whose exact value lies just below `2^-126` but rounds up to
//! it is flushed on both sides whatever the hardware's tininess rule). Every value stored or
//! passed on is then zero or at least `2^-125` (sums of such non-negative values are too), so
//! whether an adapter keeps or flushes a subnormal intermediate changes no result. The flush
//! loses less than `2^-125` of mass per cell and sub-step. (The CPU computes its products with
//! [`flushed_product`], which gives the same bits without ever making a subnormal, the slow
//! path of x86 floating point.)
//!
//! Negative values cannot arise: with `dt * sum_d rate <= CFL_LIMIT = 1 - 2^-12`, the rounded
//! `sent` is below `m (1 - 2^-12) (1 + 2^-21)` (each of the four fractions, products and three
//! sums rounds by at most `2^-24` relatively), so `m - sent > 0` exactly and its rounding is
//! non-negative. (`flush` would also turn a negative value into zero, at the cost of creating
//! that much mass; the margin makes that impossible.)

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::rng::{philox4x32_10, seed_key, stream};
use crate::targets::HiddenTarget;
use rayon::prelude::*;

// The faces of a cell, in the order every kernel uses: east, west, south, north (the WGSL
// gets them as FACE_E .. FACE_N from `crate::shaders::constants`).
/// East face (`+x`, the next column).
pub const E: usize = 0;
/// West face (`-x`).
pub const W: usize = 1;
/// South face (`+y`, the next row; rows grow downwards).
pub const S: usize = 2;
/// North face (`-y`).
pub const N: usize = 3;
/// The face of the neighbour across face `d` that faces back (`E <-> W`, `S <-> N`).
pub const OPPOSITE: [usize; 4] = [W, E, N, S];

/// Most sub-steps one iteration may take; an iteration that needs more is an error naming the
/// rates and the iteration's length (a bounded cost instead of an unbounded one).
pub const MAX_SUBSTEPS: u32 = 4096;
/// The CFL bound of a sub-step: `dt * max_c sum_d rate[c][d] <= CFL_LIMIT` (a margin below 1
/// so that rounding never lets a cell send more than it has; see the module docs).
pub const CFL_LIMIT: f64 = 1.0 - 1.0 / 4096.0;
/// Fractions, fluxes and kept masses below this (`2^-125`) are flushed to zero on every
/// backend (see the module docs).
pub const FLUSH_BELOW: f32 = f32::from_bits(0x0100_0000);

/// `x`, or zero below [`FLUSH_BELOW`] (negative values included).
#[inline(always)]
pub fn flush(x: f32) -> f32 {
    if x < FLUSH_BELOW {
        0.0
    } else {
        x
    }
}

/// The fraction of a cell's mass a face with rate `rate` passes in a sub-step of `dt`.
#[inline(always)]
pub fn fraction(rate: f32, dt: f32) -> f32 {
    flush(rate * dt)
}

/// `flush(x * y)` for finite non-negative `x`, `y`, computed without ever making a subnormal
/// `f32` (a subnormal product takes a slow microcode path on x86, and the tails of a diffusing
/// or drifting map are full of them). With `x = 2^ex fx`, `y = 2^ey fy` (`fx, fy` in `[1, 2)`),
/// the product is below `2^(ex + ey + 2)`: when `ex + ey <= -127` it is below `2^-125` and
/// flushed anyway, so `x` is replaced by zero before multiplying; otherwise it is at least
/// `2^-126`, a normal number, computed as usual. The same bits as `flush(x * y)`, with integer
/// exponent tests that vectorise (`tests/motion.rs` checks the equality).
#[inline(always)]
pub fn flushed_product(x: f32, y: f32) -> f32 {
    // biased exponents: ex + ey <= -127 is (bx - 127) + (by - 127) <= -127
    let (bx, by) = ((x.to_bits() >> 23) as i32, (y.to_bits() >> 23) as i32);
    let x = if bx + by <= 127 { 0.0 } else { x };
    flush(x * y)
}

/// A cell's new mass from its mass `m`, its four out-fluxes (face order) and the four
/// in-fluxes (`inflow[d]` = what the neighbour across face `d` sends back through it), in the
/// one association order every backend uses.
#[inline(always)]
pub fn cell_update(m: f32, out: [f32; 4], inflow: [f32; 4]) -> f32 {
    let sent = ((out[E] + out[W]) + out[S]) + out[N];
    let kept = flush(m - sent);
    (((kept + inflow[E]) + inflow[W]) + inflow[S]) + inflow[N]
}

/// The motion model of a scenario (`[pod.motion]`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MotionModel {
    /// Uniform drift velocity `[vx, vy]` in cells per time unit (zero with a `field`).
    pub drift: [f64; 2],
    /// Diffusion coefficient `D` in cells^2 per time unit.
    pub diffusion: f64,
    /// A drift velocity per cell, row-major, `[vx, vy]` (the `field` array), instead of the
    /// uniform drift. Values in obstacle cells are not used.
    #[serde(skip)]
    pub field: Option<Vec<[f32; 2]>>,
    /// The file the field came from (for `metrics.json`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_file: Option<std::path::PathBuf>,
}

impl MotionModel {
    /// Uniform drift and diffusion.
    pub fn uniform(drift: [f64; 2], diffusion: f64) -> Self {
        MotionModel {
            drift,
            diffusion,
            ..Self::default()
        }
    }

    /// A velocity field (one `[vx, vy]` per cell, row-major) and diffusion.
    pub fn field(field: Vec<[f32; 2]>, diffusion: f64) -> Self {
        MotionModel {
            diffusion,
            field: Some(field),
            ..Self::default()
        }
    }
}

/// One iteration's motion: `substeps` sub-steps of `dt` ([`MotionRates::substeps`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionStep {
    /// Number of sub-steps.
    pub substeps: u32,
    /// Length of each, in time units.
    pub dt: f32,
}

/// How the rates are stored.
#[derive(Clone, Debug, PartialEq)]
pub enum RateLayout {
    /// Uniform drift and diffusion: the four rates, and per cell a mask of its open faces
    /// (bit `d` set when face `d` leads to a free cell). One byte a cell instead of sixteen:
    /// the CPU sub-step is memory bound.
    Uniform {
        /// The rate of each face where it is open.
        rates: [f32; 4],
        /// Per cell, bit `d` set when face `d` is open.
        open: Vec<u8>,
    },
    /// A velocity field: four rates per cell (zero on closed faces), one plane per face (so
    /// that the CPU sub-step vectorises across cells).
    Field {
        /// `rates[d][cell]`: the rate of face `d` of each cell, row-major.
        rates: [Vec<f32>; 4],
    },
}

/// The outward rates of every cell, computed once from a [`MotionModel`] and a grid.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionRates {
    /// Grid columns.
    pub width: usize,
    /// Grid rows.
    pub height: usize,
    /// The rates.
    pub layout: RateLayout,
    /// The largest sum of a cell's four rates (in `f64`, of the `f32` rates).
    pub max_out: f64,
}

/// The row-major index of the neighbour of `cell` across face `d`, if it is on the grid.
#[inline]
pub fn neighbour(cell: usize, d: usize, width: usize, height: usize) -> Option<usize> {
    let (r, c) = (cell / width, cell % width);
    match d {
        E => (c + 1 < width).then_some(cell + 1),
        W => (c > 0).then(|| cell - 1),
        S => (r + 1 < height).then_some(cell + width),
        _ => (r > 0).then(|| cell - width),
    }
}

/// The open faces of every cell of `grid` (bit `d`: the neighbour across face `d` exists and
/// both cells are free).
pub fn open_faces(grid: &Grid) -> Vec<u8> {
    let (w, h) = (grid.width, grid.height);
    (0..grid.cells())
        .map(|i| {
            if grid.blocked[i] {
                return 0;
            }
            (0..4).fold(0u8, |m, d| match neighbour(i, d, w, h) {
                Some(j) if !grid.blocked[j] => m | 1 << d,
                _ => m,
            })
        })
        .collect()
}

impl MotionRates {
    /// The rates of `model` on `grid` (a field must hold one velocity per cell).
    ///
    /// # Panics
    /// When `model.field` does not hold one velocity per cell of `grid` (a scenario checks
    /// this when it is validated, [`crate::Scenario::validate`]).
    pub fn new(grid: &Grid, model: &MotionModel) -> Self {
        let (w, h) = (grid.width, grid.height);
        let open = open_faces(grid);
        let d = model.diffusion;
        // (a rate below FLUSH_BELOW is zero: no subnormal reaches a kernel)
        let rate = |u: f64| flush((u.max(0.0) + d) as f32);
        let sum = |r: [f32; 4]| r.iter().map(|&x| x as f64).sum::<f64>();
        match &model.field {
            None => {
                let [vx, vy] = model.drift;
                let rates = [rate(vx), rate(-vx), rate(vy), rate(-vy)];
                let max_out = open
                    .iter()
                    .map(|&k| sum(std::array::from_fn(|f| mask(k, f, rates[f]))))
                    .fold(0.0, f64::max);
                MotionRates {
                    width: w,
                    height: h,
                    layout: RateLayout::Uniform { rates, open },
                    max_out,
                }
            }
            Some(v) => {
                assert_eq!(v.len(), grid.cells(), "one velocity per cell");
                let rates: [Vec<f32>; 4] = std::array::from_fn(|f| {
                    (0..grid.cells())
                        .map(|i| {
                            if open[i] & (1 << f) == 0 {
                                return 0.0;
                            }
                            let j = neighbour(i, f, w, h).expect("open face");
                            let axis = if f == E || f == W { 0 } else { 1 };
                            let u = 0.5 * (v[i][axis] as f64 + v[j][axis] as f64);
                            rate(if f == E || f == S { u } else { -u })
                        })
                        .collect()
                });
                let max_out = (0..grid.cells())
                    .map(|i| sum(std::array::from_fn(|f| rates[f][i])))
                    .fold(0.0, f64::max);
                MotionRates {
                    width: w,
                    height: h,
                    layout: RateLayout::Field { rates },
                    max_out,
                }
            }
        }
    }

    /// The four rates of `cell` (zero on closed faces).
    #[inline]
    pub fn rates(&self, cell: usize) -> [f32; 4] {
        match &self.layout {
            RateLayout::Uniform { rates, open } => {
                std::array::from_fn(|f| mask(open[cell], f, rates[f]))
            }
            RateLayout::Field { rates } => std::array::from_fn(|f| rates[f][cell]),
        }
    }

    /// Every cell's four rates, row-major (the GPU's resident layout).
    pub fn per_cell(&self) -> Vec<[f32; 4]> {
        (0..self.width * self.height)
            .map(|i| self.rates(i))
            .collect()
    }

    /// The fractions of `cell`'s mass that leave through each face in a sub-step of `dt`.
    #[inline]
    pub fn fractions(&self, cell: usize, dt: f32) -> [f32; 4] {
        self.rates(cell).map(|r| fraction(r, dt))
    }

    /// The sub-steps of an iteration lasting `elapsed` time units: the smallest `n` with
    /// `f32(elapsed / n) * max_out <= CFL_LIMIT` (in `f64`); `None` when nothing moves
    /// (no elapsed time or all rates zero). An error when that takes more than
    /// [`MAX_SUBSTEPS`] or `elapsed` is not finite.
    pub fn substeps(&self, elapsed: f64) -> Result<Option<MotionStep>> {
        if !(elapsed.is_finite() && elapsed >= 0.0) {
            return Err(Error::Usage(format!(
                "motion: an iteration of {elapsed} time units cannot be advanced"
            )));
        }
        if elapsed == 0.0 || self.max_out == 0.0 {
            return Ok(None);
        }
        let need = (elapsed * self.max_out / CFL_LIMIT).ceil();
        if need > MAX_SUBSTEPS as f64 {
            return Err(too_many(elapsed, self.max_out, need));
        }
        let mut n = (need as u32).max(1);
        loop {
            let dt = (elapsed / n as f64) as f32;
            if dt < FLUSH_BELOW {
                return Ok(None); // a sub-step shorter than 2^-125 time units moves nothing
            }
            if dt as f64 * self.max_out <= CFL_LIMIT {
                return Ok(Some(MotionStep { substeps: n, dt }));
            }
            n += 1;
            if n > MAX_SUBSTEPS {
                return Err(too_many(elapsed, self.max_out, n as f64));
            }
        }
    }
}

fn too_many(elapsed: f64, max_out: f64, need: f64) -> Error {
    Error::Usage(format!(
        "motion: an iteration of {elapsed} time units at the fastest cell's out-rate of \
         {max_out} per time unit needs {need} sub-steps, more than the {MAX_SUBSTEPS} allowed; \
         lower pod.motion's drift, field or diffusion, or shorten the iterations \
         (search.max_control_steps, search.dt)"
    ))
}

#[inline(always)]
fn mask(open: u8, face: usize, rate: f32) -> f32 {
    if open & (1 << face) != 0 {
        rate
    } else {
        0.0
    }
}

/// CPU mirror of the `flux` kernel: every cell's four out-fluxes `flush(m * a)` for a
/// sub-step of `dt`.
pub fn flux(pod: &[f32], rates: &[[f32; 4]], dt: f32, out: &mut [[f32; 4]]) {
    for ((o, &m), r) in out.iter_mut().zip(pod).zip(rates) {
        *o = r.map(|r| flush(m * fraction(r, dt)));
    }
}

/// CPU mirror of the `transport` kernel: every cell's new mass from its mass and the fluxes
/// of [`flux`] ([`cell_update`]).
pub fn transport(width: usize, height: usize, pod: &mut [f32], fluxes: &[[f32; 4]]) {
    for (i, m) in pod.iter_mut().enumerate() {
        let inflow = std::array::from_fn(|d| {
            neighbour(i, d, width, height).map_or(0.0, |j| fluxes[j][OPPOSITE[d]])
        });
        *m = cell_update(*m, fluxes[i], inflow);
    }
}

/// Rows per parallel task of the CPU sub-step.
const ROWS_PER_TASK: usize = 32;

/// One row's out-fluxes, one plane per face.
type FluxRow = [Vec<f32>; 4];

/// One sub-step on the CPU, `src` to `dst`: the same products as [`flux`] and the same sums as
/// [`transport`] (so the same bits), in bands of rows in parallel. Each band keeps the fluxes
/// of three rows (the one above, its own, the one below) and computes each row's once:
/// `fluxes(r, out)` fills row `r`'s four planes.
fn advance_rows(
    width: usize,
    src: &[f32],
    dst: &mut [f32],
    fluxes: &(impl Fn(usize, &mut FluxRow) + Sync),
) {
    let w = width;
    let h = src.len() / w;
    let rows = || -> FluxRow { std::array::from_fn(|_| vec![0.0f32; w]) };
    dst.par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each_init(
            || (rows(), rows(), rows()),
            |(up, here, down), (t, band)| {
                let r0 = t * ROWS_PER_TASK;
                // a missing row sends nothing (its faces are closed)
                let fill = |r: Option<usize>, out: &mut FluxRow| match r {
                    Some(r) if r < h => fluxes(r, out),
                    _ => out.iter_mut().for_each(|p| p.fill(0.0)),
                };
                fill(r0.checked_sub(1), up);
                fill(Some(r0), here);
                for (k, out) in band.chunks_mut(w).enumerate() {
                    let r = r0 + k;
                    fill(Some(r + 1), down);
                    transport_row(&src[r * w..(r + 1) * w], up, here, down, out);
                    std::mem::swap(up, here);
                    std::mem::swap(here, down);
                }
            },
        );
}

/// [`cell_update`] along one row from the fluxes of the row above, its own and the row below.
#[inline(always)]
fn transport_row(m: &[f32], up: &FluxRow, here: &FluxRow, down: &FluxRow, out: &mut [f32]) {
    let w = m.len();
    let cell = |c: usize| {
        let east = if c + 1 < w { here[W][c + 1] } else { 0.0 };
        let west = if c > 0 { here[E][c - 1] } else { 0.0 };
        cell_update(
            m[c],
            [here[E][c], here[W][c], here[S][c], here[N][c]],
            [east, west, down[N][c], up[S][c]],
        )
    };
    out[0] = cell(0);
    if w > 1 {
        out[w - 1] = cell(w - 1);
    }
    if w > 2 {
        // the interior, every slice cut to one length so that the loop vectorises
        let n = w - 2;
        let i = 1..w - 1;
        let (o, m) = (&mut out[i.clone()], &m[i.clone()]);
        let (fe, fw, fs, fnn) = (
            &here[E][i.clone()],
            &here[W][i.clone()],
            &here[S][i.clone()],
            &here[N][i.clone()],
        );
        let (from_e, from_w) = (&here[W][2..], &here[E][..n]);
        let (from_s, from_n) = (&down[N][i.clone()], &up[S][i]);
        for c in 0..n {
            o[c] = cell_update(
                m[c],
                [fe[c], fw[c], fs[c], fnn[c]],
                [from_e[c], from_w[c], from_s[c], from_n[c]],
            );
        }
    }
}

/// One sub-step of uniform rates on the CPU, `src` to `dst`, in bands of rows in parallel (the
/// products of [`flux`], the sums of [`transport`], so the same bits): a face's
/// flux is `flush(m * a)` where the cell's open-face mask has it, else zero.
pub fn advance_uniform(
    width: usize,
    rates: [f32; 4],
    open: &[u8],
    dt: f32,
    src: &[f32],
    dst: &mut [f32],
) {
    let a = rates.map(|r| flushed_product(r, dt));
    let w = width;
    advance_rows(w, src, dst, &|r, out: &mut FluxRow| {
        let (m, k) = (&src[r * w..(r + 1) * w], &open[r * w..(r + 1) * w]);
        for (d, plane) in out.iter_mut().enumerate() {
            for ((o, &m), &k) in plane.iter_mut().zip(m).zip(k) {
                let m = if k & (1 << d) != 0 { m } else { 0.0 };
                *o = flushed_product(m, a[d]);
            }
        }
    });
}

/// One sub-step of per-cell rates on the CPU, `src` to `dst`, in bands of rows in parallel (the
/// products of [`flux`], the sums of [`transport`], so the same bits): a face's
/// flux is `flush(m * flush(rate * dt))`.
pub fn advance_field(width: usize, rates: &[Vec<f32>; 4], dt: f32, src: &[f32], dst: &mut [f32]) {
    let w = width;
    advance_rows(w, src, dst, &|r, out: &mut FluxRow| {
        let m = &src[r * w..(r + 1) * w];
        for (d, plane) in out.iter_mut().enumerate() {
            let rate = &rates[d][r * w..(r + 1) * w];
            for ((o, &m), &rt) in plane.iter_mut().zip(m).zip(rate) {
                *o = flushed_product(m, flushed_product(rt, dt));
            }
        }
    });
}

/// Moves every hidden target not yet detected by `step` under `rates`: in sub-step `s` of
/// iteration `iteration`, target `t` draws `u = philox4x32_10([t, iteration, s,
/// TARGET_MOTION], seed_key(seed))[0] / 2^32` and steps through face `d` when `u` falls in
/// `d`'s slice of the cumulative fractions (face order E, W, S, N), else stays. Each step has
/// the probability the map moves that share of the mass with, so a target's distribution
/// follows the map. Detected targets stay where they were found.
pub fn move_targets(
    rates: &MotionRates,
    step: MotionStep,
    targets: &mut [HiddenTarget],
    iteration: u32,
    seed: u64,
) {
    let key = seed_key(seed);
    let (w, h) = (rates.width, rates.height);
    targets
        .par_iter_mut()
        .enumerate()
        .filter(|(_, t)| t.iteration.is_none())
        .for_each(|(k, t)| {
            let mut cell = t.cell as usize;
            for s in 0..step.substeps {
                let word = philox4x32_10([k as u32, iteration, s, stream::TARGET_MOTION], key)[0];
                let u = word as f64 / 4_294_967_296.0;
                let a = rates.fractions(cell, step.dt);
                let mut cum = 0.0f64;
                for (d, &ad) in a.iter().enumerate() {
                    cum += ad as f64;
                    if u < cum {
                        cell = neighbour(cell, d, w, h).expect("an open face has a neighbour");
                        break;
                    }
                }
            }
            t.cell = cell as u32;
        });
}
