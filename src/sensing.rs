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
    for p in positions {
        let (pc, pr) = (p[0] >> 8, p[1] >> 8);
        let c_lo = (pc - reach).max(0);
        let c_hi = (pc + reach).min(width as i32 - 1);
        let r_lo = (pr - reach).max(0);
        let r_hi = (pr + reach).min(height as i32 - 1);
        for r in r_lo..=r_hi {
            let dy = r * 256 + 128 - p[1];
            for c in c_lo..=c_hi {
                let dx = c * 256 + 128 - p[0];
                let d2 = (dx * dx) as u32 + (dy * dy) as u32;
                if d2 <= radius2 {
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

/// CPU mirror of the `apply` kernel: decays the hit cells and clears their counts.
pub fn apply(pod: &mut [f32], counts: &mut [u32], touched: &mut Vec<u32>, beta: f32) {
    for &i in touched.iter() {
        let i = i as usize;
        pod[i] = decay(pod[i], beta, counts[i]);
        counts[i] = 0;
    }
    touched.clear();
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
