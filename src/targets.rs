//! Hidden targets: `K` target cells drawn from the initial POD map (the prior), each detected
//! by a sensing of its cell with probability `1 - beta` (`beta` = the probability of missing a
//! target that is sensed, the sensing robot's). Detection draws come from the counter RNG
//! ([`crate::rng`]), so a run is deterministic per seed and does not depend on the backend.
//!
//! Because the map update multiplies a cell by `beta` for each sensing, the probability that a
//! target drawn from the prior is still undetected after time `t` is `mass(t) / mass(0)`: the
//! empirical detection-time distribution of many targets must follow `1 - mass(t)/mass(0)`
//! (`tests/strategies.rs` checks this with a binomial band).

use crate::rng::{philox4x32_10, seed_key, stream, PhiloxRng};
use crate::sensing::{centre, Sweep};
use rand::Rng;

/// One hidden target.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HiddenTarget {
    /// The cell it is in now (row-major index).
    pub cell: u32,
    /// Search time at the end of the iteration that detected it, if any.
    pub detected: Option<f64>,
    /// The iteration that detected it, if any.
    pub iteration: Option<u32>,
}

/// `Err` (why) when `k` hidden targets are more than a run may hide
/// ([`crate::scenario::MAX_TARGETS`]); the callers put their option's name in front.
pub fn check_count(k: usize) -> Result<(), String> {
    if k > crate::scenario::MAX_TARGETS {
        return Err(format!(
            "at most {} hidden targets are allowed",
            crate::scenario::MAX_TARGETS
        ));
    }
    Ok(())
}

/// `k` target cells drawn independently from `pod` (probability proportional to the value;
/// `pod` must hold a positive finite mass), from the seed's [`stream::TARGETS`] stream.
pub fn draw(pod: &[f32], k: usize, seed: u64) -> Vec<HiddenTarget> {
    let mut cum = Vec::with_capacity(pod.len());
    let mut total = 0.0f64;
    for &v in pod {
        total += v.max(0.0) as f64;
        cum.push(total);
    }
    let mut rng = PhiloxRng::new(seed, stream::TARGETS, 0);
    (0..k)
        .map(|_| {
            let u: f64 = rng.random::<f64>() * total;
            // the first cell whose cumulative mass exceeds u (cells of zero mass never)
            let c = cum.partition_point(|&x| x <= u).min(pod.len() - 1);
            HiddenTarget {
                cell: c as u32,
                detected: None,
                iteration: None,
            }
        })
        .collect()
}

/// True when sweep `s` (over `points`) senses the cell in row `r`, column `c`: inside its box
/// and seen by it ([`Sweep::sees`], the test of the sensing kernels).
pub fn sweep_covers(s: &Sweep, points: &[[i32; 2]], r: i32, c: i32) -> bool {
    c >= s.c0 && c <= s.c1 && r >= s.r0 && r <= s.r1 && s.sees(points, centre(r, c))
}

/// True when the sensing of target `target` by robot `robot` in iteration `iteration` detects
/// it (probability `1 - beta`): word 0 of `philox([target, iteration, robot, DETECTION])` as a
/// uniform `u` in `[0, 1)`, detected when `u >= beta`.
pub fn detects(seed: u64, target: u32, iteration: u32, robot: u32, beta: f32) -> bool {
    let w = philox4x32_10(
        [target, iteration, robot, stream::DETECTION],
        seed_key(seed),
    )[0];
    (w as f64) / 4_294_967_296.0 >= beta as f64
}
