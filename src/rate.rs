//! Rate goals, for the strategy `voronoi-rate`: the cell of each robot's region with the best
//! expected detection per unit of travel time, `gain / (travel + overhead)`, in exact integers
//! so that every backend picks the same cell.
//!
//! # The definition (both backends compute exactly this)
//! * **Disk** of robot `i`: the integer offsets `(dx, dy)` with
//!   `(256 dx)^2 + (256 dy)^2 <= radius2[i]` (the cells whose centres a sensor at a cell centre
//!   sees, the convention of [`crate::sensing`]; `radius2` is
//!   [`crate::sensing::radius2_fixed`] of the radius). In integers that is
//!   `dx^2 + dy^2 <= radius2[i] >> 16` ([`disk_k2`]). `D` = the largest disk size over the
//!   robots, `b = ceil(log2 D)` (0 when `D = 1`; [`disk_bits`]).
//! * **Quantisation** from the map's maximum: `m` = the largest f32 bit pattern of the map
//!   without the sign bit (values are finite and `>= 0`, so bit order is value order, and a
//!   `-0.0` counts as 0; [`map_peak`]). If `m == 0`
//!   every gain is 0. Else `e = (m >> 23) - 127`, `s = clamp(31 - b - (e + 1), -126, 127)`,
//!   and `q(x) = 0` when `bits(x) < 0x0080_0000` (zero or subnormal: a GPU may flush them),
//!   else `floor(x * 2^s)` as `u32`, with `2^s = f32::from_bits((s + 127) << 23)`
//!   ([`Quantiser`]). A product by a power of two is exact (or below 1, where the floor is 0
//!   however it rounds), so every backend gets the same integers, each below `2^(31 - b)`,
//!   and every disk sum fits below `2^31`.
//! * **gain(c)** of a cell `c` of robot `i`'s region: the sum of `q(map[c + offset])` over
//!   the disk offsets of robot `i` that stay inside the grid (`u32`; integer sums do not
//!   depend on their order).
//! * **key(c)** `= gain(c) / den(c)` (integer division) for the cells labelled `i` with a
//!   finite distance, `den(c) = dist(c) * DIST_SCALE + max(overhead[i], 1)`, saturated at
//!   `u32::MAX` ([`denominator`]).
//! * **best** of robot `i`: the cell of largest key, ties to the lowest cell index; `None`
//!   when no cell labelled `i` has a finite distance. Labels outside `0..n` own nothing.
//!
//! The CPU computes the gains from row prefix sums of the quantised map (wrapping `u32`
//! prefix sums: their differences are exact, the sums being below `2^31`), rows in parallel,
//! a per-region argmax per band of rows merged by the same rule. GPU twin: `shaders/rate.wgsl`
//! (`map_peak`, then `rate_max`: every cell's key by a plain loop over its disk and an
//! `atomicMax` per region, then `rate_argmin`: an `atomicMin` of the cell index among the
//! cells whose key is the maximum).

use crate::error::{Error, Result};
use rayon::prelude::*;

/// Distance units per step in the key's denominator (the overhead is in these units).
pub const DIST_SCALE: u32 = 16;

/// Per active robot, what its rate goal depends on besides the map and its region.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RateRobots {
    /// [`crate::sensing::radius2_fixed`] of the robot's sensing radius.
    pub radius2: Vec<u32>,
    /// The fixed cost of going anywhere, `>= 1` (0 counts as 1), in `1 / DIST_SCALE` steps.
    pub overhead: Vec<u32>,
}

impl RateRobots {
    /// The number of robots, or an error when the two lists differ in length.
    pub fn count(&self) -> Result<usize> {
        if self.radius2.len() != self.overhead.len() {
            return Err(Error::Usage(format!(
                "rate robots: {} radii but {} overheads",
                self.radius2.len(),
                self.overhead.len()
            )));
        }
        Ok(self.radius2.len())
    }
}

/// The disk bound `k2 = radius2 >> 16`: offset `(dx, dy)` is in the disk iff
/// `dx^2 + dy^2 <= k2` (the same as `(256 dx)^2 + (256 dy)^2 <= radius2`).
pub fn disk_k2(radius2: u32) -> u32 {
    radius2 >> 16
}

/// The half-widths of the disk of `radius2`, one per row `dy = -R..=R`: row `dy` holds the
/// offsets `|dx| <= half[dy + R]`.
pub fn disk_rows(radius2: u32) -> Vec<u32> {
    let k2 = disk_k2(radius2);
    let r = k2.isqrt() as i64;
    (-r..=r)
        .map(|dy| (k2 as i64 - dy * dy).max(0).isqrt() as u32)
        .collect()
}

/// The number of offsets in the disk of `radius2`.
pub fn disk_size(radius2: u32) -> u64 {
    disk_rows(radius2).iter().map(|&h| 2 * h as u64 + 1).sum()
}

/// `b = ceil(log2 D)`, `D` the largest disk size over `radius2` (0 for no robot or `D = 1`).
pub fn disk_bits(radius2: &[u32]) -> u32 {
    let mut seen: Vec<u32> = radius2.iter().map(|&r| disk_k2(r)).collect();
    seen.sort_unstable();
    seen.dedup();
    let d = seen
        .iter()
        .map(|&k2| disk_size(k2 << 16))
        .max()
        .unwrap_or(1);
    d.next_power_of_two().trailing_zeros()
}

/// The largest f32 bit pattern of `map` without its sign bit (a `-0.0` counts as `0`; 0 for an
/// empty map).
pub fn map_peak(map: &[f32]) -> u32 {
    map.par_chunks(1 << 14)
        .map(|c| {
            c.iter()
                .map(|v| v.to_bits() & 0x7fff_ffff)
                .max()
                .unwrap_or(0)
        })
        .max()
        .unwrap_or(0)
}

/// The quantisation `q` of a map whose peak bit pattern is `peak`, for disks of `b` bits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantiser {
    /// `2^s`; 0 when the peak is 0 (every `q` is 0).
    pub scale: f32,
}

impl Quantiser {
    /// The quantiser of the module docs.
    pub fn new(peak: u32, b: u32) -> Self {
        if peak == 0 {
            return Quantiser { scale: 0.0 };
        }
        let e = (peak >> 23) as i32 - 127;
        let s = (31 - b as i32 - (e + 1)).clamp(-126, 127);
        Quantiser {
            scale: f32::from_bits(((s + 127) as u32) << 23),
        }
    }

    /// `q(x)`.
    #[inline(always)]
    pub fn q(self, x: f32) -> u32 {
        // the product is >= 0 and below 2^31: truncation is the floor (no libm call, and a
        // signed conversion, which x86 has in one instruction); branch-free, so rows vectorise
        let v = (x * self.scale) as i32 as u32;
        if x.to_bits() < 0x0080_0000 {
            0
        } else {
            v
        }
    }
}

/// `dist * DIST_SCALE + max(overhead, 1)`, saturated at `u32::MAX`.
#[inline(always)]
pub fn denominator(dist: u32, overhead: u32) -> u32 {
    dist.saturating_mul(DIST_SCALE)
        .saturating_add(overhead.max(1))
}

/// Buffers [`rate_goals`] reuses between calls.
#[derive(Default)]
pub struct RateScratch {
    prefix: Vec<u32>,
}

/// The per-robot disks: distinct half-width lists and each robot's index into them.
fn robot_disks(radius2: &[u32]) -> (Vec<Vec<u32>>, Vec<u32>) {
    let mut keys: Vec<u32> = radius2.iter().map(|&r| disk_k2(r)).collect();
    keys.sort_unstable();
    keys.dedup();
    let disks = keys.iter().map(|&k2| disk_rows(k2 << 16)).collect();
    let of = radius2
        .iter()
        .map(|&r| keys.binary_search(&disk_k2(r)).expect("listed") as u32)
        .collect();
    (disks, of)
}

/// The row prefix sums of the quantised map, each row padded by `pad` entries on both sides
/// (zeros before, the row's total after) so that a disk row's sum needs no clamping:
/// `stride = w + 1 + 2 pad` wrapping sums per row, entry `pad + c` = the sum of columns `< c`.
fn fill_prefix(map: &[f32], w: usize, pad: usize, quant: Quantiser, prefix: &mut Vec<u32>) {
    let h = map.len() / w.max(1);
    let stride = w + 1 + 2 * pad;
    prefix.resize(h * stride, 0);
    prefix
        .par_chunks_mut(stride)
        .zip(map.par_chunks(w.max(1)))
        .for_each(|(p, row)| {
            p[..=pad].fill(0);
            let sums = &mut p[pad + 1..pad + 1 + w];
            for (o, &x) in sums.iter_mut().zip(row) {
                *o = quant.q(x);
            }
            let mut acc = 0u32;
            for o in sums.iter_mut() {
                acc = acc.wrapping_add(*o);
                *o = acc;
            }
            p[pad + 1 + w..].fill(acc);
        });
}

/// A region's best so far: `key + 1` (0: none yet) and the cell.
type Best = (u32, u32);

/// Whether `(kp1, cell)` beats `best` (larger key, then lower cell).
#[inline(always)]
fn beats(kp1: u32, cell: u32, best: Best) -> bool {
    kp1 > best.0 || (kp1 == best.0 && cell < best.1)
}

/// The inputs of one [`rate_goals`] call.
pub struct RateInput<'a> {
    /// Grid columns.
    pub width: usize,
    /// The map, row-major.
    pub map: &'a [f32],
    /// Labels per cell.
    pub labels: &'a [i32],
    /// Distances per cell (`u32::MAX`: not reached).
    pub dist: &'a [u32],
    /// The robots.
    pub robots: &'a RateRobots,
}

/// The best cell of every robot's region (see the module docs) into `out`.
pub fn rate_goals(
    input: &RateInput,
    scratch: &mut RateScratch,
    out: &mut Vec<Option<u32>>,
) -> Result<()> {
    let RateInput {
        width: w,
        map,
        labels,
        dist,
        robots,
    } = *input;
    let n = robots.count()?;
    if labels.len() != map.len() || dist.len() != map.len() || w == 0 {
        return Err(Error::Usage(format!(
            "rate goals: {} labels and {} distances for a map of {} cells",
            labels.len(),
            dist.len(),
            map.len()
        )));
    }
    let h = map.len() / w;
    let quant = Quantiser::new(map_peak(map), disk_bits(&robots.radius2));
    let (disks, disk_of) = robot_disks(&robots.radius2);
    let pad = disks.iter().map(|d| d.len() / 2).max().unwrap_or(0);
    fill_prefix(map, w, pad, quant, &mut scratch.prefix);
    let band = Band {
        w,
        h,
        pad,
        prefix: &scratch.prefix,
        disks: &disks,
        disk_of: &disk_of,
        overhead: &robots.overhead,
    };
    let rows_per = h.div_ceil(rayon::current_num_threads() * 4).max(1);
    let parts: Vec<Vec<(u32, Best)>> = labels
        .par_chunks(rows_per * w)
        .enumerate()
        .map_init(
            || (vec![(0u32, u32::MAX); n], vec![0u32; w]),
            |(best, gains), (k, chunk)| band.argmax(k * rows_per, chunk, dist, best, gains),
        )
        .collect();
    let mut best = vec![(0u32, u32::MAX); n];
    for (l, b) in parts.into_iter().flatten() {
        if beats(b.0, b.1, best[l as usize]) {
            best[l as usize] = b;
        }
    }
    out.clear();
    out.extend(best.iter().map(|&(kp1, c)| (kp1 > 0).then_some(c)));
    Ok(())
}

/// What [`rate_goals`] reads for a band of rows.
struct Band<'a> {
    w: usize,
    h: usize,
    /// The padding of the prefix rows (the largest disk reach).
    pad: usize,
    prefix: &'a [u32],
    disks: &'a [Vec<u32>],
    disk_of: &'a [u32],
    overhead: &'a [u32],
}

impl Band<'_> {
    /// Into `gains[c0..c1]`: the disk sums of `disk` around the cells `(r, c0..c1)`, one disk
    /// row at a time over the whole run (the padded prefix rows need no clamping).
    fn gains(&self, r: usize, c0: usize, c1: usize, disk: &[u32], gains: &mut [u32]) {
        let reach = disk.len() / 2;
        let stride = self.w + 1 + 2 * self.pad;
        let g = &mut gains[c0..c1];
        g.fill(0);
        for rr in r.saturating_sub(reach)..=(r + reach).min(self.h - 1) {
            let hw = disk[rr + reach - r] as usize;
            let row = &self.prefix[rr * stride..(rr + 1) * stride];
            let lo = &row[self.pad + c0 - hw..self.pad + c1 - hw];
            let hi = &row[self.pad + c0 + hw + 1..self.pad + c1 + hw + 1];
            for ((g, &a), &b) in g.iter_mut().zip(lo).zip(hi) {
                *g = g.wrapping_add(b.wrapping_sub(a));
            }
        }
    }

    /// The best `(key + 1, cell)` of every region met in `labels` (the cells of the rows
    /// from `r0` on), using and then resetting `best` (all `(0, MAX)` on entry and exit);
    /// `gains` is a row of scratch.
    fn argmax(
        &self,
        r0: usize,
        labels: &[i32],
        dist: &[u32],
        best: &mut [Best],
        gains: &mut [u32],
    ) -> Vec<(u32, Best)> {
        let (n, w) = (best.len(), self.w);
        let mut touched: Vec<u32> = Vec::new();
        for (j, row) in labels.chunks(w).enumerate() {
            let r = r0 + j;
            let mut c1 = 0;
            while c1 < w {
                // one run of a label along the row
                let (c0, l) = (c1, row[c1]);
                while c1 < w && row[c1] == l {
                    c1 += 1;
                }
                if l < 0 || l as usize >= n {
                    continue;
                }
                let li = l as usize;
                self.gains(r, c0, c1, &self.disks[self.disk_of[li] as usize], gains);
                let overhead = self.overhead[li];
                let mut b = best[li];
                if b.0 == 0 {
                    touched.push(l as u32);
                }
                let base = r * w;
                let run = dist[base + c0..base + c1].iter().zip(&gains[c0..c1]);
                for (k, (&d, &gain)) in run.enumerate() {
                    if d == u32::MAX {
                        continue;
                    }
                    let den = denominator(d, overhead);
                    // key < best key: cells come in increasing order, ties lose
                    if b.0 == 0 || gain as u64 >= b.0 as u64 * den as u64 {
                        b = (gain / den + 1, (base + c0 + k) as u32);
                    }
                }
                best[li] = b;
            }
        }
        touched
            .into_iter()
            .map(|l| {
                let b = std::mem::replace(&mut best[l as usize], (0, u32::MAX));
                (l, b)
            })
            .collect()
    }
}
