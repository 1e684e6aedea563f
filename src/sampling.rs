//! Stage 2: Monte Carlo global optimisation over `D_i` (paper, Sec. II-B).
//!
//! GPU twin: `shaders/sampling.wgsl` (with `shaders/rng.wgsl`).
//!
//! For robot `i` in iteration `t`, sample `s` (`0..N`) draws cells uniformly from the robot's
//! box ([`crate::voronoi::CellBox`]) with the counter-based generator
//! [`crate::rng::philox4x32_10`] keyed by the seed, counter `(t, robot id, s, attempt / 2)`
//! (words 0 and 1 give column and row for even attempts, words 2 and 3 for odd ones), and
//! keeps the first cell that lies in `D_i` (rejection sampling, at most `attempts` tries;
//! conditional on acceptance the cell is exactly uniform over `D_i`, and a sample whose
//! tries all miss is void). Its value is the POD map at that cell.
//!
//! The candidates are then ordered by value, best first, ties by sample index: this is a total
//! order, so every backend, and any sorting or selection method, gives the same list. The
//! ordering key is [`order_key`]. The feasibility step (in [`crate::sim`]) walks the list.

use crate::rng::{below, philox4x32_10, seed_key};
use crate::voronoi::CellBox;

/// One Monte Carlo sample: `key` is `0` for a void sample and `value.to_bits() + 1` otherwise
/// (POD values are non-negative, so a larger key is a larger value); `cell` is the row-major
/// cell index (`u32::MAX` when void).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Sample {
    /// Value key (see the type docs).
    pub key: u32,
    /// Cell index.
    pub cell: u32,
}

impl Sample {
    /// A void sample.
    pub const VOID: Sample = Sample {
        key: 0,
        cell: u32::MAX,
    };
    /// True when the sample found no cell of `D_i`.
    pub fn is_void(&self) -> bool {
        self.key == 0
    }
    /// The POD value at the sampled cell (`None` for a void sample).
    pub fn value(&self) -> Option<f32> {
        (self.key != 0).then(|| f32::from_bits(self.key - 1))
    }
}

/// Number of samples `N = ceil(ln(1 - Pr) / ln(1 - alpha1))` (paper, eq. 2): the smallest `N`
/// for which `N` uniform samples hit a region of measure fraction `alpha1` with probability at
/// least `Pr`. `alpha = 0.01`, `confidence = 0.98` give 390.
pub fn sample_count(alpha: f64, confidence: f64) -> usize {
    ((1.0 - confidence).ln() / (1.0 - alpha).ln()).ceil() as usize
}

/// The parameters every backend's sampling kernel takes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleParams {
    /// The scenario seed.
    pub seed: u64,
    /// The iteration (first counter word).
    pub iteration: u32,
    /// Samples per robot, `N`.
    pub samples: u32,
    /// Rejection tries per sample.
    pub attempts: u32,
}

impl SampleParams {
    /// The parameters of iteration `iteration` of a search with `params`.
    pub fn new(params: &crate::scenario::SearchParams, iteration: u32) -> Self {
        SampleParams {
            seed: params.seed,
            iteration,
            samples: params.samples as u32,
            attempts: params.sample_attempts,
        }
    }
}

/// Sort key of sample `index` with value key `key`: ascending order is best first.
#[inline]
pub fn order_key(key: u32, index: u32) -> u64 {
    ((!key as u64) << 32) | index as u64
}

/// CPU mirror of the `draw_samples` kernel: sample `s` of robot `robot` (active index; `id` is
/// its stable id used in the counter).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn draw_sample(
    labels: &[i32],
    width: usize,
    bx: CellBox,
    robot: u32,
    id: u32,
    s: u32,
    p: &SampleParams,
    pod: &[f32],
) -> Sample {
    if bx.is_empty() {
        return Sample::VOID;
    }
    let key = seed_key(p.seed);
    let (h, w) = (bx.r1 - bx.r0 + 1, bx.c1 - bx.c0 + 1);
    let mut r = [0u32; 4];
    for attempt in 0..p.attempts {
        // one Philox call serves two attempts: words 0-1, then words 2-3
        if attempt % 2 == 0 {
            r = philox4x32_10([p.iteration, id, s, attempt / 2], key);
        }
        let o = (attempt % 2 * 2) as usize;
        let col = bx.c0 + below(r[o], w);
        let row = bx.r0 + below(r[o + 1], h);
        let cell = row * width as u32 + col;
        if labels[cell as usize] == robot as i32 {
            return Sample {
                key: pod[cell as usize].to_bits() + 1,
                cell,
            };
        }
    }
    Sample::VOID
}

/// Hints the processor to fetch `v[i]` (the probes of a batch are random and independent).
#[inline(always)]
fn prefetch<T>(v: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if i < v.len() {
        // SAFETY: a prefetch never faults and reads nothing; the address is in bounds.
        unsafe {
            std::arch::x86_64::_mm_prefetch(
                v.as_ptr().add(i) as *const i8,
                std::arch::x86_64::_MM_HINT_T0,
            );
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (v, i);
}

/// All `N` samples of one robot, in sample order: the same result as [`draw_sample`] for each
/// `s`, computed in batches of `BATCH` samples, one attempt of every pending sample of the
/// batch at a time, so that their memory probes (labels, then the map) are independent loads
/// that the processor overlaps instead of one latency after another. An even attempt draws
/// eight Philox counters per call and keeps words 2-3 for the sample's odd attempt.
#[allow(clippy::too_many_arguments)]
pub fn draw_samples(
    labels: &[i32],
    width: usize,
    bx: CellBox,
    robot: u32,
    id: u32,
    p: &SampleParams,
    pod: &[f32],
    out: &mut Vec<Sample>,
) {
    let n = p.samples as usize;
    out.clear();
    out.resize(n, Sample::VOID);
    if bx.is_empty() {
        return;
    }
    let key = seed_key(p.seed);
    let (h, w) = (bx.r1 - bx.r0 + 1, bx.c1 - bx.c0 + 1);
    let origin = bx.r0 * width as u32 + bx.c0;
    let mut pending = [0u32; BATCH];
    let mut cells = [0u32; BATCH];
    // the (column, row) words of each pending sample's next odd attempt
    let mut spare = [[0u32; 2]; BATCH];
    for base in (0..n).step_by(BATCH) {
        let m = BATCH.min(n - base);
        for (j, q) in pending.iter_mut().enumerate().take(m) {
            *q = (base + j) as u32;
        }
        let mut np = m;
        let mut attempt = 0;
        while np > 0 && attempt < p.attempts {
            if attempt % 2 == 0 {
                // eight counters per Philox call (AVX2 where the processor has it)
                for g in (0..np).step_by(8) {
                    let mut ctr = [[p.iteration; 8], [id; 8], [0; 8], [attempt / 2; 8]];
                    let l8 = 8.min(np - g);
                    ctr[2][..l8].copy_from_slice(&pending[g..g + l8]);
                    crate::rng::philox4x32_10_x8(&mut ctr, key);
                    for (l, (cell, spare)) in cells[g..g + l8]
                        .iter_mut()
                        .zip(&mut spare[g..g + l8])
                        .enumerate()
                    {
                        *cell = origin + below(ctr[1][l], h) * width as u32 + below(ctr[0][l], w);
                        *spare = [ctr[2][l], ctr[3][l]];
                    }
                }
            } else {
                for j in 0..np {
                    let [c, r] = spare[j];
                    cells[j] = origin + below(r, h) * width as u32 + below(c, w);
                }
            }
            for &cell in &cells[..np] {
                prefetch(labels, cell as usize);
                prefetch(pod, cell as usize);
            }
            // Branch-free, so that a mispredicted acceptance does not cancel the other
            // probes in flight: every probe loads its label and map value, writes its result
            // through a mask (a void sample stays void) and stays pending unless accepted.
            let mut keep = 0;
            for j in 0..np {
                let cell = cells[j];
                let ok = labels[cell as usize] == robot as i32;
                let mask = (ok as u32).wrapping_neg();
                let value = pod[cell as usize].to_bits() + 1;
                let q = pending[j];
                out[q as usize] = Sample {
                    key: value & mask,
                    cell: cell | !mask,
                };
                pending[keep] = q;
                spare[keep] = spare[j];
                keep += !ok as usize;
            }
            np = keep;
            attempt += 1;
        }
    }
}

/// Samples per batch of [`draw_samples`].
const BATCH: usize = 128;

/// CPU mirror of the `top_k` kernel: the sample indices of the best `k` samples (void ones
/// excluded), best first. One pass that keeps the best `k` order keys sorted (insertion), so
/// the usual case costs one comparison per sample.
pub fn top_k(samples: &[Sample], k: usize, out: &mut Vec<u32>) {
    if k == 0 {
        out.clear();
        return;
    }
    if k <= SMALL_K {
        return top_k_small(samples, k, out);
    }
    let mut best: Vec<u64> = Vec::with_capacity(k.min(samples.len()) + 1);
    for (i, s) in samples.iter().enumerate() {
        if s.is_void() {
            continue;
        }
        let key = order_key(s.key, i as u32);
        if best.len() == k {
            if key >= best[k - 1] {
                continue;
            }
            best.pop();
        }
        let at = best.partition_point(|&b| b < key);
        best.insert(at, key);
    }
    out.clear();
    out.extend(best.iter().map(|&k| k as u32));
}

/// Largest `k` that [`top_k`] keeps in a fixed array.
const SMALL_K: usize = 32;

/// [`top_k`] for `k <= SMALL_K`: the best keys in a sorted array on the stack, a new one
/// shifted in from the end (no allocation, no binary search; most samples cost one
/// comparison with the k-th best).
fn top_k_small(samples: &[Sample], k: usize, out: &mut Vec<u32>) {
    let mut best = [u64::MAX; SMALL_K];
    let mut len = 0;
    for (i, s) in samples.iter().enumerate() {
        if s.is_void() {
            continue;
        }
        let key = order_key(s.key, i as u32);
        if len == k {
            if key >= best[k - 1] {
                continue;
            }
        } else {
            len += 1;
        }
        // shift the larger keys one place right (the last one drops out when full)
        let mut j = len - 1;
        while j > 0 && best[j - 1] > key {
            best[j] = best[j - 1];
            j -= 1;
        }
        best[j] = key;
    }
    out.clear();
    out.extend(best[..len].iter().map(|&k| k as u32));
}

/// The ordered candidate lists of all robots, as the feasibility step reads them.
#[derive(Clone, Debug, Default)]
pub struct Candidates {
    /// Candidates kept per robot (`k`); a robot whose `k` are all unreachable asks the backend
    /// for its whole list.
    pub k: usize,
    /// `cells[i * k + j]`: the `j`-th best cell of robot `i` (`u32::MAX` past its valid ones).
    pub cells: Vec<u32>,
    /// The matching values (`NaN` past the valid ones).
    pub values: Vec<f32>,
    /// The sample parameters they were drawn with.
    pub params: SampleParams,
    /// The robots' ids (counter words) they were drawn for.
    pub ids: Vec<u32>,
}

impl Candidates {
    /// Starts a fill for `ids` drawn with `params`, `k` per robot (the cells and values are
    /// the caller's to write).
    pub fn start(&mut self, ids: &[u32], params: &SampleParams, k: usize) {
        self.k = k;
        self.params = *params;
        self.ids.clear();
        self.ids.extend_from_slice(ids);
    }

    /// The valid candidate cells of robot `i`, best first.
    pub fn of(&self, i: usize) -> impl Iterator<Item = u32> + '_ {
        self.cells[i * self.k..(i + 1) * self.k]
            .iter()
            .copied()
            .take_while(|&c| c != u32::MAX)
    }
}
