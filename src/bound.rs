//! The optimal-search bound: how much any strategy could have detected by time `t`.
//!
//! # Looks and their best allocation (Koopman, Stone)
//! The map the robots search is the probability of containment `p_c` of each cell times what
//! is still undetected. A *look* is one robot sensing one cell in one iteration; a cell looked
//! at `k` times keeps `beta^k` of its mass ([`crate::sensing`]). The `j`-th look at cell `c`
//! detects `p_c (1 - beta) beta^(j-1)`: the marginal gains of a cell fall, so the best
//! allocation of `L` looks over the whole map takes the `L` largest gains of all cells
//! ([`optimal_detected`], "water-filling": a threshold `lambda` such that every gain above it
//! is taken, found by bisection in `log lambda`, the remaining looks to the largest gains just
//! below it). No strategy that makes `L` looks detects more, wherever the robots are.
//!
//! # How many looks a team can make by time `t` ([`LookBound`])
//! The execution rules: an iteration lasts `max_i steps_i * dt` and at least one control step
//! `dt` (sensing takes time), so at most `floor(t / dt)` iterations end by `t`; a robot moves
//! at most `u_max * dt` per step, so its path in an iteration of length `tau` is at most
//! `u_max tau` long. With `F(r)` the most cell centres a disc of radius `r` can hold
//! ([`disc_capacity`]), robot `i` with radius `R_i` makes per iteration
//! * at-goal sensing ([`SensingMode::AtGoal`]): at most `F(R_i)` looks (the centres within
//!   `R_i` of where it stopped), so `F(R_i) floor(t / dt)` by `t`;
//! * swept sensing ([`SensingMode::Swept`]): each cell within `R_i` of its path once; cut the
//!   path (length `d`) into `max(1, ceil(d / s))` pieces of length at most `s`: a piece lies
//!   within `s / 2` of its middle point, so its cells lie within `R_i + s / 2` of that point,
//!   at most `F(R_i + s/2)` of them; summed over the iterations ending by `t`,
//!   `F(R_i + s/2) (u_max t / s + floor(t / dt))`, for any `s > 0` (the bound takes the best of
//!   a few, [`LookBound::of`]).
//!
//! Summed over the robots (failures only remove looks, so they are ignored), this is
//! `looks(t)`. The looks also fall on few distinct cells: every place a robot sensed from lies
//! on its path, a curve of length at most `u_i t`, so by the same cut into pieces it looks at
//! no more than `F(R_i + s/2) max(1, ceil(u_i t / s))` distinct cells by `t`, whatever the
//! sensing mode ([`LookBound::distinct`]). The best allocation of `L` looks over at most `D`
//! cells takes the `D` cells of most mass (moving looks to a larger unused cell never detects
//! less) and water-fills them ([`Allocation::detected_within`]):
//! `detected_bound(t)` is that, with `L = looks(t)` and `D = distinct(t)`, over the initial map. With a
//! heterogeneous team the smallest `beta` of the team is used (every look of a robot with a
//! larger `beta` detects less, so the bound stays valid). With a motion model
//! (`[pod.motion]`) the mass moves between looks and this bound does not hold: there is none
//! ([`SearchBound::of`] returns `None`). Paths a planner hands in
//! ([`crate::Simulation::observe`]) are bounded by the same rules only when they keep to
//! `u_max`.
//!
//! Positions are sensed at fixed point, rounded to 1/256 of a cell: the radius is taken
//! `2/256` larger to allow for it. `F(r)` is computed, not estimated: the most centres within `r + h / sqrt 2` of the points
//! of a grid of spacing `h = 1/64` over a cell (every point is within `h / sqrt 2` of one),
//! or, for `r > 8`, the lattice-point bound of a convex set, area + half the perimeter + 1
//! (`pi r^2 + pi r + 1`).

use crate::sensing::SensingMode;
use crate::Scenario;

/// The detected fraction of the best allocation of `looks` looks over `pod` (the probability
/// of containment of each cell; any non-negative masses) when a look keeps `beta` of a cell's
/// mass: the sum of the `looks` largest marginal gains `p_c (1 - beta) beta^(j-1)`, divided by
/// the total. `0` for `beta = 1`, no looks or no mass. ([`Allocation`] answers many `looks`
/// for one map.)
pub fn optimal_detected(pod: &[f32], beta: f64, looks: u64) -> f64 {
    Allocation::new(pod, beta).detected(looks)
}

/// The best allocations of looks over one map ([`optimal_detected`] for many look counts):
/// the first gains `p_c (1 - beta)`, sorted, and their logarithms.
#[derive(Clone, Debug, PartialEq)]
pub struct Allocation {
    /// First gains, descending (positive only).
    first: Vec<f64>,
    /// Their natural logarithms.
    log_first: Vec<f64>,
    beta: f64,
    total: f64,
}

impl Allocation {
    /// The allocations over `pod` with decay `beta`.
    pub fn new(pod: &[f32], beta: f64) -> Allocation {
        let total: f64 = pod.iter().map(|&v| v.max(0.0) as f64).sum();
        let beta = beta.clamp(0.0, 1.0);
        let mut first: Vec<f64> = pod
            .iter()
            .map(|&v| v.max(0.0) as f64 * (1.0 - beta))
            .filter(|&g| g > 0.0)
            .collect();
        first.sort_by(|a, b| b.total_cmp(a));
        let log_first = first.iter().map(|g| g.ln()).collect();
        Allocation {
            first,
            log_first,
            beta,
            total,
        }
    }

    /// Looks with gain `>= e^x` among the `cells` largest cells: cell `c` has
    /// `floor((ln g_c - x) / -ln beta) + 1` of them.
    fn count(&self, x: f64, cells: usize) -> u64 {
        let lb = self.beta.ln();
        let n = self.log_first[..cells].partition_point(|&l| l >= x);
        let part = |ls: &[f64]| -> u64 {
            ls.iter()
                .map(|&l| (((l - x) / -lb).floor() as u64).saturating_add(1))
                .fold(0u64, u64::saturating_add)
        };
        use rayon::prelude::*;
        if n > 1 << 16 {
            self.log_first[..n]
                .par_chunks(1 << 14)
                .map(part)
                .reduce(|| 0, u64::saturating_add)
        } else {
            part(&self.log_first[..n])
        }
    }

    /// The detected fraction of the best allocation of `looks` looks.
    pub fn detected(&self, looks: u64) -> f64 {
        self.detected_within(looks, usize::MAX)
    }

    /// The detected fraction of the best allocation of `looks` looks over at most `cells`
    /// distinct cells: the best such allocation looks only at the `cells` cells of most mass
    /// (moving a cell's looks to a larger unused one never detects less), so this is the
    /// water-filling over those.
    pub fn detected_within(&self, looks: u64, cells: usize) -> f64 {
        let cells = cells.min(self.first.len());
        if looks == 0 || cells == 0 || self.total <= 0.0 || self.beta >= 1.0 {
            return 0.0;
        }
        if self.beta == 0.0 {
            // one look takes a cell's whole mass: the `looks` largest cells
            let k = (looks as usize).min(cells);
            return (self.first[..k].iter().sum::<f64>() / self.total).min(1.0);
        }
        let top = self.log_first[0];
        // bracket: count(hi) <= looks < count(lo)
        let (mut lo, mut hi) = (top - 1.0, top + 1e-9);
        while self.count(lo, cells) <= looks {
            if lo < -745.0 {
                // every gain above the smallest f64 is taken: as good as everything
                return self.mass(lo, 0, cells);
            }
            hi = lo;
            lo = top - 2.0 * (top - lo);
        }
        // once the bracket is narrower than one look's factor (ln(1/beta)), it holds at most
        // one gain of each cell: the `looks - count(hi)` largest next gains are in it, and
        // `mass` takes exactly those
        let step = -self.beta.ln();
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi || hi - lo < 0.5 * step {
                break;
            }
            if self.count(mid, cells) <= looks {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        self.mass(hi, looks - self.count(hi, cells), cells)
    }

    /// The fraction detected by taking every gain `>= e^x` of the `cells` largest cells and
    /// the `extra` largest of their next ones.
    fn mass(&self, x: f64, extra: u64, cells: usize) -> f64 {
        let (beta, lb) = (self.beta, self.beta.ln());
        let mut detected = 0.0;
        let mut next = Vec::new();
        for (&g, &l) in self.first[..cells].iter().zip(&self.log_first[..cells]) {
            let n = if l < x {
                0.0
            } else {
                ((l - x) / -lb).floor() + 1.0
            };
            // the n first gains sum to (g / (1 - beta)) (1 - beta^n)
            let kept = (n * lb).exp();
            detected += g / (1.0 - beta) * (1.0 - kept);
            if extra > 0 {
                next.push(g * kept);
            }
        }
        if extra > 0 {
            let k = (extra as usize).min(next.len());
            next.select_nth_unstable_by(k.saturating_sub(1), |a, b| b.total_cmp(a));
            detected += next[..k].iter().sum::<f64>();
        }
        (detected / self.total).min(1.0)
    }
}

/// The most cell centres `(c + 1/2, r + 1/2)` within distance `r` of one point, or an upper
/// bound on it (see the module docs).
pub fn disc_capacity(r: f64) -> u64 {
    let formula = (std::f64::consts::PI * r * r + std::f64::consts::PI * r + 1.0).floor() as u64;
    if r.is_nan() || r > 8.0 {
        return formula;
    }
    const STEPS: usize = 32; // points over half a cell: spacing 1/64
    let h = 0.5 / STEPS as f64;
    let reach = r + h * std::f64::consts::FRAC_1_SQRT_2;
    let reach2 = reach * reach;
    let span = reach.ceil() as i64 + 1;
    let mut best = 0u64;
    // by symmetry the point can be taken in [0, 1/2]^2 of one cell
    for a in 0..=STEPS {
        for b in 0..=a {
            let (px, py) = (a as f64 * h, b as f64 * h);
            let mut n = 0u64;
            for i in -span..=span {
                let dx = i as f64 + 0.5 - px;
                for j in -span..=span {
                    let dy = j as f64 + 0.5 - py;
                    if dx * dx + dy * dy <= reach2 {
                        n += 1;
                    }
                }
            }
            best = best.max(n);
        }
    }
    best.min(formula)
}

/// The most looks a team can make by time `t`: `per_time * t + per_iteration * floor(t / dt)`,
/// and the most distinct cells it can look at (see the module docs for the derivation).
#[derive(Clone, Debug, PartialEq)]
pub struct LookBound {
    /// Looks per time unit from moving (swept sensing).
    pub per_time: f64,
    /// Looks per iteration.
    pub per_iteration: f64,
    /// The control step: the shortest iteration.
    pub dt: f64,
    /// Per robot: its radius (with the rounding allowance) and speed limit.
    pub(crate) reach: Vec<(f64, f64)>,
    /// Per robot: `(s, F(R + s/2))` for the piece lengths [`LookBound::distinct`] tries.
    pieces: Vec<Vec<(f64, f64)>>,
    /// Free cells of the grid (no team looks at more).
    free: u64,
}

impl LookBound {
    /// The bound of `scenario`'s team, sensing mode, radii, speed limits and `dt`.
    pub fn of(scenario: &Scenario) -> LookBound {
        let dt = scenario.params.dt;
        let (mut per_time, mut per_iteration) = (0.0, 0.0);
        let mut reach = Vec::new();
        for i in 0..scenario.robots.len() {
            let mut p = scenario.robot_params(i);
            // positions are sensed at fixed point (1/256 of a cell): allow for the rounding
            p.sensing_radius += 2.0 / crate::grid::FIXED_SCALE;
            reach.push((p.sensing_radius, p.u_max));
            match scenario.params.sensing {
                SensingMode::AtGoal => per_iteration += disc_capacity(p.sensing_radius) as f64,
                SensingMode::Swept => {
                    // the piece length s with the smallest rate F(R + s/2) (u / s + 1 / dt)
                    let step = p.u_max * dt;
                    let best = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0]
                        .iter()
                        .map(|&k| {
                            let s = k * step;
                            let f = disc_capacity(p.sensing_radius + s / 2.0) as f64;
                            (f * (p.u_max / s + 1.0 / dt), f, s)
                        })
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                        .expect("candidates");
                    per_time += best.1 * p.u_max / best.2;
                    per_iteration += best.1;
                }
            }
        }
        let pieces = reach
            .iter()
            .map(|&(r, _)| {
                [0.5, 1.0, 2.0, 4.0, 8.0, 16.0]
                    .iter()
                    .map(|&k| {
                        let s = k * r.max(0.25);
                        (s, disc_capacity(r + s / 2.0) as f64)
                    })
                    .collect()
            })
            .collect();
        LookBound {
            per_time,
            per_iteration,
            dt,
            reach,
            pieces,
            free: scenario.grid.free_cells() as u64,
        }
    }

    /// The most distinct cells the team can have looked at by time `t`: robot `i` moves at
    /// most `u_i t`, and every place it sensed from lies on that path, so its cells lie within
    /// `R_i` of a curve of length `u_i t`: at most `F(R_i + s/2) max(1, ceil(u_i t / s))` for
    /// any `s > 0` (the best of a few), summed over the robots, at most the free cells.
    pub fn distinct(&self, t: f64) -> u64 {
        let mut total = 0u64;
        for (&(_, u), pieces) in self.reach.iter().zip(&self.pieces) {
            let length = u * t.max(0.0);
            let best = pieces
                .iter()
                .map(|&(s, f)| f * (length / s).ceil().max(1.0))
                .fold(f64::INFINITY, f64::min);
            total = total.saturating_add(best as u64);
        }
        total.min(self.free)
    }

    /// The most looks by time `t`.
    pub fn at(&self, t: f64) -> u64 {
        let iterations = (t / self.dt + 1e-9).floor().max(0.0);
        (self.per_time * t + self.per_iteration * iterations).floor() as u64
    }
}

/// Times on the bound curve that `compare` writes (`bound.csv`) and integrates (its EDT).
pub const CURVE_POINTS: usize = 400;

/// The optimal-search bound of a scenario: looks and detected fraction against time.
#[derive(Clone, Debug)]
pub struct SearchBound {
    /// The looks bound.
    pub looks: LookBound,
    /// The `beta` used (the team's smallest).
    pub beta: f64,
    /// Every cell with mass: the earliest time a robot could sense it, and its mass, by time.
    reach: Vec<(f64, f32)>,
    /// The map's total mass.
    total: f64,
    /// The allocation over every cell (once all are within reach).
    allocation: Allocation,
}

impl SearchBound {
    /// The bound for `scenario`, or `None` with a motion model (the mass moves: no bound).
    pub fn of(scenario: &Scenario) -> Option<SearchBound> {
        if scenario.motion.is_some() {
            return None;
        }
        let beta = (0..scenario.robots.len())
            .map(|i| scenario.robot_params(i).beta)
            .fold(scenario.params.beta, f64::min);
        let looks = LookBound::of(scenario);
        let w = scenario.grid.width;
        // robots the file places at random start anywhere (each seed elsewhere): no reach limit
        let starts: Vec<([f64; 2], (f64, f64))> = if scenario.random_robots.is_some() {
            Vec::new()
        } else {
            scenario
                .robots
                .iter()
                .copied()
                .zip(looks.reach.iter().copied())
                .collect()
        };
        let mut reach: Vec<(f64, f32)> = scenario
            .pod
            .iter()
            .enumerate()
            .filter(|(_, &m)| m > 0.0)
            .map(|(i, &m)| {
                let c = [(i % w) as f64 + 0.5, (i / w) as f64 + 0.5];
                let tau = starts
                    .iter()
                    .map(|(p, (r, u))| {
                        let d = ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2)).sqrt();
                        ((d - r) / u).max(0.0)
                    })
                    .fold(
                        if starts.is_empty() {
                            0.0
                        } else {
                            f64::INFINITY
                        },
                        f64::min,
                    );
                (tau, m)
            })
            .collect();
        reach.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total = scenario.pod.iter().map(|&v| v.max(0.0) as f64).sum();
        Some(SearchBound {
            looks,
            beta,
            reach,
            total,
            allocation: Allocation::new(&scenario.pod, beta),
        })
    }

    /// The allocation over the cells some robot could have sensed by `t`.
    fn within_reach(&self, t: f64) -> std::borrow::Cow<'_, Allocation> {
        let n = self.reach.partition_point(|&(tau, _)| tau <= t);
        if n == self.reach.len() {
            return std::borrow::Cow::Borrowed(&self.allocation);
        }
        let masses: Vec<f32> = self.reach[..n].iter().map(|&(_, m)| m).collect();
        let mut a = Allocation::new(&masses, self.beta);
        a.total = self.total;
        std::borrow::Cow::Owned(a)
    }

    /// `(looks(t), detected_bound(t))`: the best allocation of `looks(t)` looks over at most
    /// [`LookBound::distinct`]`(t)` of the cells within reach by `t` (a cell is within reach
    /// when its centre is within `R_i + u_i t` of robot `i`'s start, for some `i`; robots
    /// placed at random reach everywhere).
    pub fn at(&self, t: f64) -> (u64, f64) {
        let l = self.looks.at(t);
        let cells = self.looks.distinct(t);
        (l, self.within_reach(t).detected_within(l, cells as usize))
    }

    /// The best detected fraction of `looks` looks over the initial map.
    pub fn detected(&self, looks: u64) -> f64 {
        self.allocation.detected(looks)
    }

    /// The curve at the times `k * dt` up to `budget` (thinned to at most `points` times,
    /// always including 0 and `budget`): `(time, looks, detected_bound)`.
    pub fn curve(&self, budget: f64, points: usize) -> Vec<(f64, u64, f64)> {
        let steps = (budget / self.looks.dt).ceil().max(1.0) as u64;
        // large maps within reach only gradually: fewer points (each one sorts what is in reach)
        let points = if self.reach.len() > 1 << 18 {
            points.min(100)
        } else {
            points
        };
        let stride = steps.div_ceil(points.max(2) as u64 - 1).max(1);
        let mut out = Vec::new();
        let mut k = 0;
        while k < steps {
            let t = k as f64 * self.looks.dt;
            let (l, d) = self.at(t);
            out.push((t, l, d));
            k += stride;
        }
        let (l, d) = self.at(budget);
        out.push((budget, l, d));
        out
    }

    /// The expected detection time of the bound up to `budget`: `integral (1 - P(t)) dt` with
    /// `P` taken at the end of each step of the curve (so no strategy's EDT is below it).
    pub fn edt(&self, budget: f64) -> f64 {
        curve_edt(&self.curve(budget, CURVE_POINTS))
    }
}

/// The EDT of a bound curve ([`SearchBound::curve`]): `sum (1 - P(t_{k+1})) (t_{k+1} - t_k)`.
pub fn curve_edt(curve: &[(f64, u64, f64)]) -> f64 {
    curve
        .windows(2)
        .map(|w| (1.0 - w[1].2) * (w[1].0 - w[0].0))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The water-filling equals the brute force: take the largest marginal gain, `looks` times.
    #[test]
    fn water_filling_is_the_greedy_over_all_marginal_gains() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for case in 0..200 {
            let n = rng.random_range(1..12);
            let pod: Vec<f32> = (0..n)
                .map(|_| {
                    if rng.random_bool(0.2) {
                        0.0
                    } else {
                        rng.random_range(0.0..1.0f32)
                    }
                })
                .collect();
            let beta = [0.0, 0.05, 0.2, 0.5, 0.8, 0.97][case % 6];
            let looks = rng.random_range(0..40u64);
            let total: f64 = pod.iter().map(|&v| v as f64).sum();
            let mut left: Vec<f64> = pod.iter().map(|&v| v as f64).collect();
            for _ in 0..looks {
                let (i, _) = left
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .unwrap();
                left[i] *= beta;
            }
            let brute = if total > 0.0 {
                1.0 - left.iter().sum::<f64>() / total
            } else {
                0.0
            };
            let fast = optimal_detected(&pod, beta, looks);
            assert!(
                (fast - brute).abs() < 1e-9,
                "case {case}: {fast} vs {brute} ({pod:?}, beta {beta}, {looks} looks)"
            );
        }
    }

    /// The best allocation over at most `d` cells equals the brute force: every set of at most
    /// `d` cells, water-filled by the greedy.
    #[test]
    fn a_cap_on_distinct_cells_is_the_best_subset() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        for case in 0..100 {
            let n = rng.random_range(1..8usize);
            let pod: Vec<f32> = (0..n).map(|_| rng.random_range(0.0..1.0f32)).collect();
            let beta = [0.1, 0.4, 0.8][case % 3];
            let (looks, d) = (rng.random_range(0..20u64), rng.random_range(0..n + 1));
            let total: f64 = pod.iter().map(|&v| v as f64).sum();
            let mut best = 0.0f64;
            for mask in 0u32..(1 << n) {
                if mask.count_ones() as usize > d {
                    continue;
                }
                let mut left: Vec<f64> = (0..n)
                    .map(|i| {
                        if mask >> i & 1 == 1 {
                            pod[i] as f64
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let mut got = 0.0;
                for _ in 0..looks {
                    let (i, _) = left
                        .iter()
                        .enumerate()
                        .max_by(|a, b| a.1.total_cmp(b.1))
                        .unwrap();
                    got += left[i] * (1.0 - beta);
                    left[i] *= beta;
                }
                best = best.max(got / total);
            }
            let fast = Allocation::new(&pod, beta).detected_within(looks, d);
            assert!((fast - best).abs() < 1e-9, "case {case}: {fast} vs {best}");
        }
    }

    /// The capacity of a disc is at least what any sampled point sees, and exact for small
    /// radii (a point at a cell corner with r = 1/sqrt 2 sees the four centres around it).
    #[test]
    fn disc_capacity_bounds_every_point() {
        assert_eq!(disc_capacity(0.1), 1);
        assert!(disc_capacity(0.5f64.sqrt()) >= 4);
        for &r in &[0.5, 1.0, 1.5, 2.5, 4.0] {
            let cap = disc_capacity(r);
            for a in 0..10 {
                for b in 0..10 {
                    let (px, py) = (a as f64 / 10.0, b as f64 / 10.0);
                    let n = (-6i32..=6)
                        .flat_map(|i| (-6i32..=6).map(move |j| (i, j)))
                        .filter(|&(i, j)| {
                            let (dx, dy) = (i as f64 + 0.5 - px, j as f64 + 0.5 - py);
                            dx * dx + dy * dy <= r * r
                        })
                        .count() as u64;
                    assert!(n <= cap, "r {r}: {n} > {cap}");
                }
            }
            assert!(cap as f64 <= std::f64::consts::PI * r * r + std::f64::consts::PI * r + 1.0);
        }
    }
}
