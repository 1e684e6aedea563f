//! The paired Wilcoxon signed-rank test (two-sided), as `scipy.stats.wilcoxon` computes it by
//! default: zero differences dropped (Wilcoxon's method), ranks of `|d|` with ties averaged,
//! the statistic `W = min(W+, W-)`; the p-value exact (the distribution of `W+` over all
//! `2^n` sign patterns, counted by dynamic programming) when `n <= 50` and no `|d|` are tied
//! and no difference is zero (scipy's `method="exact"`; scipy too leaves the exact test when
//! there are zeros), else the normal approximation with the tie-corrected variance and no
//! continuity correction (scipy's `method="approx"`; scipy's default would still count tied
//! ranks exactly for `n <= 50`, which is not exact with ties). Ties are equal `f64`
//! differences.

/// The two-sided p-value of the paired differences `x[i] - y[i]` (equal lengths; `inf`
/// values allowed where both are equal or one is finite: an infinite difference ranks
/// highest). `None` when no difference is non-zero (every pair equal: nothing to test).
pub fn signed_rank_p(x: &[f64], y: &[f64]) -> Option<f64> {
    let zeros = x.iter().zip(y).any(|(a, b)| a == b);
    let mut d: Vec<f64> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a != b)
        .map(|(a, b)| {
            if a.is_infinite() || b.is_infinite() {
                if a > b {
                    f64::INFINITY
                } else {
                    f64::NEG_INFINITY
                }
            } else {
                a - b
            }
        })
        .filter(|v| *v != 0.0 && !v.is_nan())
        .collect();
    let n = d.len();
    if n == 0 {
        return None;
    }
    d.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    // ranks of |d|, ties averaged
    let mut ranks = vec![0.0; n];
    let mut ties = Vec::new();
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && d[j + 1].abs() == d[i].abs() {
            j += 1;
        }
        let r = (i + j) as f64 / 2.0 + 1.0;
        ranks[i..=j].iter_mut().for_each(|x| *x = r);
        if j > i {
            ties.push((j - i + 1) as f64);
        }
        i = j + 1;
    }
    let w_plus: f64 = d
        .iter()
        .zip(&ranks)
        .filter(|(v, _)| **v > 0.0)
        .map(|(_, r)| r)
        .sum();
    let total = (n * (n + 1)) as f64 / 2.0;
    if n <= 50 && ties.is_empty() && !zeros {
        return Some(exact(n, w_plus.round() as usize));
    }
    let w = w_plus.min(total - w_plus);
    let mean = total / 2.0;
    let tie_term: f64 = ties.iter().map(|t| t * t * t - t).sum::<f64>() / 48.0;
    let var = (n * (n + 1) * (2 * n + 1)) as f64 / 24.0 - tie_term;
    if var <= 0.0 {
        return Some(1.0);
    }
    let z = (w - mean) / var.sqrt();
    Some((2.0 * normal_cdf(z)).min(1.0))
}

/// The exact two-sided p-value of `W+ = w` with `n` untied ranks: `2 min(P(W+ <= w), P(W+ >=
/// w))`, at most 1.
fn exact(n: usize, w: usize) -> f64 {
    let total = n * (n + 1) / 2;
    // counts[s] = sign patterns with W+ = s (as f64: 2^50 is exact)
    let mut counts = vec![0.0f64; total + 1];
    counts[0] = 1.0;
    for k in 1..=n {
        for s in (k..=total).rev() {
            counts[s] += counts[s - k];
        }
    }
    let all = 2f64.powi(n as i32);
    let below: f64 = counts[..=w.min(total)].iter().sum();
    let above: f64 = counts[w.min(total)..].iter().sum();
    (2.0 * below.min(above) / all).min(1.0)
}

/// The standard normal distribution function, `Phi(z) = erfc(-z / sqrt 2) / 2`.
fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// The complementary error function (W. J. Cody's rational Chebyshev approximations as in
/// Numerical Recipes' `erfcc`, relative error below 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values from SciPy 1.17.1's `scipy.stats.wilcoxon(x, y)` (two-sided,
    /// zero_method "wilcox"; `method="approx"` where `|d|` are tied, the method this
    /// implementation uses there), for the data below.
    #[test]
    #[allow(clippy::approx_constant)] // data, not constants
    fn matches_scipy_on_fixed_data() {
        let close = |p: f64, want: f64, tol: f64| assert!((p - want).abs() <= tol, "{p} vs {want}");
        // exact: n = 10, no ties
        let x = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30, 1.01];
        let y = [
            0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29, 1.04,
        ];
        close(signed_rank_p(&x, &y).unwrap(), 0.064453125, 1e-12);
        // all positive, n = 6: 2 / 64
        close(
            signed_rank_p(&[2.0, 3.0, 4.0, 5.0, 6.0, 7.5], &[1.0; 6]).unwrap(),
            0.03125,
            1e-12,
        );
        // ties in |d|: the normal approximation, tie-corrected
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
        let y = [2.0, 1.0, 1.0, 2.0, 3.0, 3.0, 4.0, 4.0];
        close(signed_rank_p(&x, &y).unwrap(), 0.019931199293565356, 1e-6);
        let x = [
            3.0, 5.0, 1.0, 7.0, 8.0, 2.0, 9.0, 4.0, 6.0, 10.0, 12.0, 11.0,
        ];
        let y = [1.0, 2.0, 2.0, 1.0, 3.0, 3.0, 2.0, 1.0, 1.0, 2.0, 4.0, 3.0];
        close(signed_rank_p(&x, &y).unwrap(), 0.004630033174184397, 1e-6);
        // n = 60 > 50: the normal approximation (scipy's default there)
        let a = [
            -0.802, -1.324, -0.248, 0.42, 1.136, 0.11, -0.553, -0.785, 0.749, 1.635, 0.273, -1.233,
            -0.958, 1.6, 0.203, -1.732, -0.084, -1.163, -0.629, -0.488, -0.713, 0.553, -0.063,
            -0.589, 0.41, 0.83, -1.643, -0.257, -0.981, -0.173, -1.289, 0.021, -0.038, -0.304,
            -1.048, -0.396, -1.091, -1.355, 0.225, -1.109, 1.17, 0.717, -1.998, 0.272, -1.102,
            0.033, 0.044, -1.988, -0.233, -0.256, 0.962, -1.181, 0.738, -1.099, -0.331, -0.84,
            1.449, 0.568, 2.432, 0.642,
        ];
        let b = [
            0.343, -0.184, -0.555, 0.65, 2.786, 0.013, -0.064, -0.506, 1.658, 1.57, 0.42, -0.691,
            -0.555, 1.035, 1.399, -2.731, -0.985, -2.146, 0.638, -0.549, -1.384, -0.283, 0.658,
            -1.344, -0.562, 1.744, -2.54, -0.279, -0.688, -0.318, -1.044, 1.659, -0.255, -1.264,
            -2.585, -0.301, -1.144, -0.79, 0.061, -1.288, 0.749, 0.497, -1.538, 0.192, -0.701,
            2.234, 0.823, -3.265, 1.8, 0.392, 0.321, 0.026, 1.056, -1.414, -0.665, -1.534, 1.797,
            1.937, 2.407, 1.363,
        ];
        close(signed_rank_p(&a, &b).unwrap(), 0.2663092893402954, 1e-6);
        // the sign of the differences does not matter for a two-sided test
        close(signed_rank_p(&b, &a).unwrap(), 0.2663092893402954, 1e-6);
        assert_eq!(signed_rank_p(&[1.0, 2.0], &[1.0, 2.0]), None);
    }
}
