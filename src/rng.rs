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
pub fn mulhilo(a: u32, b: u32) -> (u32, u32) {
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
    /// Random robot placement (`robots.random`).
    pub const PLACEMENT: u32 = 0xFFFF_0001;
}
