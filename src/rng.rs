//! Counter-based random numbers: Philox4x32-10 (Salmon et al., SC'11, "Parallel random
//! numbers: as easy as 1, 2, 3").
//!
//! A counter-based generator has no state: the numbers for sample `s` of robot `i` in
//! iteration `t` are a pure function of `(seed, t, i, s, attempt)`, so the CPU and
//! `shaders/rng.wgsl` produce the same bits in any order and on any number of threads.
//! The WGSL side has no 64-bit integers; it builds the 32x32 -> 64 bit product from 16-bit
//! halves, which is exact, so both sides agree bit for bit (tested against the published
//! Random123 known-answer vectors and against the shader).

const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// High and low 32 bits of `a * b`.
#[inline(always)]
pub(crate) fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = a as u64 * b as u64;
    ((p >> 32) as u32, p as u32)
}

/// Philox4x32 with 10 rounds: four 32-bit random words for a 128-bit counter and a 64-bit key.
#[inline]
pub fn philox4x32_10(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = ctr;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(W0);
            k[1] = k[1].wrapping_add(W1);
        }
        let (hi0, lo0) = mulhilo(M0, c[0]);
        let (hi1, lo1) = mulhilo(M1, c[2]);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// [`philox4x32_10`] for eight counters at once: `ctr[w][lane]` is word `w` of lane `lane`, and
/// is replaced by the output word. With AVX2 the eight lanes run in parallel (32x32 -> 64-bit
/// products four at a time); without it, lane by lane. Same bits either way.
#[inline]
pub fn philox4x32_10_x8(ctr: &mut [[u32; 8]; 4], key: [u32; 2]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is available (checked above).
        unsafe { avx2::philox_x8(ctr, key) };
        return;
    }
    let lanes: [[u32; 4]; 8] =
        std::array::from_fn(|l| philox4x32_10([ctr[0][l], ctr[1][l], ctr[2][l], ctr[3][l]], key));
    for (w, word) in ctr.iter_mut().enumerate() {
        for (l, v) in word.iter_mut().enumerate() {
            *v = lanes[l][w];
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    /// (hi, lo) of the eight products `a[l] * m`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn mulhilo8(a: __m256i, m: __m256i) -> (__m256i, __m256i) {
        let even = _mm256_mul_epu32(a, m);
        let odd = _mm256_mul_epu32(_mm256_srli_epi64(a, 32), m);
        let lo = _mm256_blend_epi32(even, _mm256_slli_epi64(odd, 32), 0b1010_1010);
        let hi = _mm256_blend_epi32(_mm256_srli_epi64(even, 32), odd, 0b1010_1010);
        (hi, lo)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn philox_x8(ctr: &mut [[u32; 8]; 4], key: [u32; 2]) {
        let ld = |w: &[u32; 8]| _mm256_loadu_si256(w.as_ptr() as *const __m256i);
        let (mut c0, mut c1, mut c2, mut c3) = (ld(&ctr[0]), ld(&ctr[1]), ld(&ctr[2]), ld(&ctr[3]));
        let m0 = _mm256_set1_epi32(super::M0 as i32);
        let m1 = _mm256_set1_epi32(super::M1 as i32);
        let mut k = key;
        for round in 0..10 {
            if round > 0 {
                k[0] = k[0].wrapping_add(super::W0);
                k[1] = k[1].wrapping_add(super::W1);
            }
            let (hi0, lo0) = mulhilo8(c0, m0);
            let (hi1, lo1) = mulhilo8(c2, m1);
            let k0 = _mm256_set1_epi32(k[0] as i32);
            let k1 = _mm256_set1_epi32(k[1] as i32);
            let n0 = _mm256_xor_si256(_mm256_xor_si256(hi1, c1), k0);
            let n2 = _mm256_xor_si256(_mm256_xor_si256(hi0, c3), k1);
            c0 = n0;
            c1 = lo1;
            c2 = n2;
            c3 = lo0;
        }
        let st =
            |w: &mut [u32; 8], v: __m256i| _mm256_storeu_si256(w.as_mut_ptr() as *mut __m256i, v);
        let [w0, w1, w2, w3] = ctr;
        st(w0, c0);
        st(w1, c1);
        st(w2, c2);
        st(w3, c3);
    }
}

/// The key for a 64-bit seed.
#[inline]
pub fn seed_key(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// Maps a uniform 32-bit word to `0..n` by the multiply-shift method (`floor(r * n / 2^32)`).
/// Every value has probability within `n / 2^32` of `1/n`.
#[inline(always)]
pub fn below(r: u32, n: u32) -> u32 {
    mulhilo(r, n).0
}

/// Stream tags: the fourth counter word of draws that are not Monte Carlo samples, so that
/// they never reuse a sample's numbers.
pub mod stream {
    /// Random robot placement (`robots.random`) and generated scenarios.
    pub const PLACEMENT: u32 = 0xFFFF_0001;
    /// [`super::PhiloxRng`] made with `rand::SeedableRng` (planners, baselines).
    pub const GENERIC: u32 = 0xFFFF_0002;
    /// Hidden target cells drawn from the prior ([`crate::targets::draw`]).
    pub const TARGETS: u32 = 0xFFFF_0003;
    /// Whether a sensing of a hidden target detects it ([`crate::targets::detects`]).
    pub const DETECTION: u32 = 0xFFFF_0004;
    /// The goals of the `random` strategy ([`crate::strategy`]).
    pub const RANDOM_GOAL: u32 = 0xFFFF_0005;
    /// The moves of hidden targets under a motion model.
    pub const TARGET_MOTION: u32 = 0xFFFF_0006;
}

/// The counter-based stream behind the `rand` traits: the draws that are not Monte Carlo
/// samples (random robot placement, generated scenarios, and planners or baselines that want
/// an [`rand::RngCore`]) come from here, reproducibly from the seed and a stream tag.
///
/// Word `j` of the stream is word 0 of `philox4x32_10([j, lane, 0, stream], seed_key(seed))`
/// (one word per counter, so that draw `j` is addressable without generating the ones before
/// it). `next_u64` is two consecutive words, low first.
///
/// ```
/// use rand::{Rng, RngCore, SeedableRng};
/// let mut a = podsearch::rng::PhiloxRng::new(7, podsearch::rng::stream::PLACEMENT, 0);
/// let w = podsearch::rng::philox4x32_10([0, 0, 0, podsearch::rng::stream::PLACEMENT], [7, 0])[0];
/// assert_eq!(a.next_u32(), w);
/// let x: f64 = podsearch::rng::PhiloxRng::seed_from_u64(3).random();
/// assert!((0.0..1.0).contains(&x));
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PhiloxRng {
    key: [u32; 2],
    lane: u32,
    stream: u32,
    counter: u32,
}

impl PhiloxRng {
    /// The stream `stream` (a [`stream`] tag), sub-stream `lane`, of `seed`.
    pub fn new(seed: u64, stream: u32, lane: u32) -> Self {
        PhiloxRng {
            key: seed_key(seed),
            lane,
            stream,
            counter: 0,
        }
    }

    /// Words drawn so far (the next counter).
    pub fn position(&self) -> u32 {
        self.counter
    }
}

impl rand::RngCore for PhiloxRng {
    fn next_u32(&mut self) -> u32 {
        let r = philox4x32_10([self.counter, self.lane, 0, self.stream], self.key);
        self.counter = self.counter.wrapping_add(1);
        r[0]
    }

    fn next_u64(&mut self) -> u64 {
        let lo = self.next_u32() as u64;
        let hi = self.next_u32() as u64;
        lo | (hi << 32)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(4) {
            let w = self.next_u32().to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
    }
}

impl rand::SeedableRng for PhiloxRng {
    type Seed = [u8; 8];

    /// The [`stream::GENERIC`] stream of the little-endian seed.
    fn from_seed(seed: [u8; 8]) -> Self {
        PhiloxRng::new(u64::from_le_bytes(seed), stream::GENERIC, 0)
    }
}
