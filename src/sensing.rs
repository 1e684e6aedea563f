//! Stage 6: sensing. Every robot multiplies the POD map by `beta` on each cell whose centre is
//! within `R` of it, at every control step it takes; a cell seen `k` times gets `beta^k`.
//!
//! GPU twin: `shaders/sensing.wgsl`. Both sides work in two passes:
//! 1. **scatter**: for every recorded position (all robots, all control steps of the
//!    iteration) add one to the hit count of each cell in its disc. The disc test is the
//!    integer test `dx^2 + dy^2 <= R2` in fixed-point units ([`crate::grid`]), so it is exact.
//! 2. **apply**: each hit cell is multiplied by `beta`, `k` times in a row ([`decay`]), and its
//!    count is cleared.
//!
//! The control step does not read the map, so counting all of an iteration's hits and applying
//! them once gives the same floating-point operations, in the same order, as multiplying at
//! every step. Results below `f32::MIN_POSITIVE` are flushed to zero on both sides (GPUs may
//! flush subnormals; this makes them all agree).

/// Largest sensing radius accepted, in cells (keeps the integer disc test in 32 bits).
pub const MAX_RADIUS: f64 = 100.0;

/// The fixed-point squared radius: a cell centre at squared fixed-point distance `d2` is seen
/// when `d2 <= radius2_fixed(R)`.
pub fn radius2_fixed(r: f64) -> u32 {
    let rf = r * crate::grid::FIXED_SCALE;
    (rf * rf).floor() as u32
}

/// Half-width, in cells, of the box scanned around a position.
pub fn reach_cells(r: f64) -> i32 {
    r.ceil() as i32 + 1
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

/// Integer square root: the largest `m` with `m * m <= v`.
#[inline]
pub fn isqrt(v: u64) -> u64 {
    let mut m = (v as f64).sqrt() as u64;
    while m * m > v {
        m -= 1;
    }
    while (m + 1) * (m + 1) <= v {
        m += 1;
    }
    m
}

/// CPU mirror of the `scatter` kernel: counts hits of the discs around `positions`.
/// Cells hit for the first time are appended to `touched`.
pub fn scatter(
    width: usize,
    height: usize,
    positions: &[[i32; 2]],
    radius2: u32,
    reach: i32,
    counts: &mut [u32],
    touched: &mut Vec<u32>,
) {
    scatter_rows(width, 0, height, positions, radius2, reach, counts, touched);
}

/// [`scatter`] restricted to rows `row_lo..row_hi`; `counts` holds just those rows and the
/// indices in `touched` are relative to `row_lo`. The GPU tests every cell of the box around a
/// position; here each row visits only the columns with `dx^2 <= R2 - dy^2` (an exact integer
/// square root), which is the same set.
#[allow(clippy::too_many_arguments)]
pub fn scatter_rows(
    width: usize,
    row_lo: usize,
    row_hi: usize,
    positions: &[[i32; 2]],
    radius2: u32,
    reach: i32,
    counts: &mut [u32],
    touched: &mut Vec<u32>,
) {
    for p in positions {
        let pr = p[1] >> 8;
        let r_lo = (pr - reach).max(row_lo as i32);
        let r_hi = (pr + reach).min(row_hi as i32 - 1);
        for r in r_lo..=r_hi {
            let dy = (r * 256 + 128 - p[1]) as i64;
            let rem = radius2 as i64 - dy * dy;
            if rem < 0 {
                continue;
            }
            let m = isqrt(rem as u64) as i64;
            let c_lo = (p[0] as i64 - m - 128 + 255).div_euclid(256).max(0);
            let c_hi = (p[0] as i64 + m - 128)
                .div_euclid(256)
                .min(width as i64 - 1);
            let base = (r as usize - row_lo) * width;
            for c in c_lo..=c_hi {
                let i = base + c as usize;
                if counts[i] == 0 {
                    touched.push(i as u32);
                }
                counts[i] += 1;
            }
        }
    }
}

/// CPU mirror of the `apply` kernel: decays the hit cells and clears their counts.
/// The indices in `touched` stay (callers use them to find the changed blocks); clear it
/// before the next [`scatter`].
pub fn apply(pod: &mut [f32], counts: &mut [u32], touched: &mut [u32], beta: f32) {
    for &i in touched.iter() {
        let i = i as usize;
        pod[i] = decay(pod[i], beta, counts[i]);
        counts[i] = 0;
    }
}

/// Cells per block of the remaining-mass reduction (the GPU workgroup size).
pub const MASS_BLOCK: usize = 256;

/// CPU mirror of the `block_sums` kernel: the sum of one block of `MASS_BLOCK` cells as a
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
