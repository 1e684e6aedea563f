//! [`Ergodic`]: multi-robot spectral multiscale coverage (Mathew and Mezic, "Metrics for
//! ergodicity and design of ergodic dynamics for multi-agent systems", Physica D 240, 2011),
//! implemented from the paper: the team's trajectories should spend time in each part of the
//! map in proportion to its mass.
//!
//! On the grid `[0, W] x [0, H]` with the cosine basis `f_k(x, y) = cos(k1 pi x / W) cos(k2 pi
//! y / H) / h_k` (`k1, k2 = 0..K-1`, `K =` [`ERGODIC_MODES`], `h_k` making each `f_k` of unit
//! norm), the map's coefficients `mu_k = sum_c M_c f_k(centre_c) / sum_c M_c` and the team's
//! `s_k = sum over robots j and iterations so far of f_k(x_j)` (each robot's position at the
//! start of every iteration: the time average of the paper, sampled once per iteration and not
//! weighted by the iteration's length; the hops are short and nearly equal) give
//! `S_k = s_k - n mu_k` (`n`: the samples so far) and, with `Lambda_k = (1 + |k|^2)^(-3/2)`
//! of the integer mode indices `k` (the paper writes the weights of the wavenumbers `k_i pi /
//! L_i`; on a map measured in cells those weigh every mode up to `K` nearly alike, on the unit
//! square they fall off faster; the indices are in between, and the feedback is the paper's
//! otherwise), the feedback direction `B_j = sum_k Lambda_k S_k grad f_k(x_j)`; the paper's control is
//! `u_j = -u_max B_j / |B_j|`.
//!
//! Here the control law, navigation function and sensing are the project's: each iteration
//! robot `j` is sent towards the point `x_j - l B_j / |B_j|`, `l = u_max dt min(max(1,
//! max_control_steps),` [`ERGODIC_HOP_STEPS`]`)` (a short hop, so that the feedback is
//! recomputed often and the sampled positions follow the trajectory), to the reachable free
//! cell nearest it (the cells within `l + 2` of it, by distance,
//! ties by index); the navigation function over the free space keeps the paths out of the
//! obstacles (the robots share the free space, as in the paper: no partition). The map's
//! coefficients are recomputed from the current map every iteration, so the coverage follows
//! the mass still undetected rather than the prior (a search, not a deployment); `B_j = 0`
//! (nothing to correct) sends the robot to the free cell of highest mass near it.

use super::cells::FreeSpace;
use super::{Choice, PlanContext, Strategy};
use crate::error::Result;
use crate::sim::Robot;
use crate::voronoi::LabelField;
use std::f64::consts::PI;

/// Fourier modes per axis (`K`): `K^2` coefficients.
pub const ERGODIC_MODES: usize = 10;

/// Control steps of travel per goal (at most): the feedback is recomputed after each short hop,
/// as the paper's continuous feedback would be, and the positions the time average samples
/// lie close together along the trajectory.
pub const ERGODIC_HOP_STEPS: u32 = 4;

/// Spectral multiscale coverage over the current map (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct Ergodic {
    /// The free space as one region and its cells, made on first use.
    free: FreeSpace,
    /// `s_k`, row-major in `(k2, k1)`.
    visits: Vec<f64>,
    /// Samples in `visits` (robots x iterations).
    samples: u64,
}

/// The basis on a `w x h` grid.
struct Basis {
    w: f64,
    h: f64,
}

impl Basis {
    fn norm(&self, k1: usize, k2: usize) -> f64 {
        let f = |k: usize| if k == 0 { 1.0 } else { 0.5 };
        (self.w * self.h * f(k1) * f(k2)).sqrt()
    }

    /// `f_k` and its gradient at `p`, for every `k` (row-major `(k2, k1)`).
    fn eval(&self, p: [f64; 2], out: &mut Vec<(f64, [f64; 2])>) {
        out.clear();
        let (ax, ay) = (PI / self.w, PI / self.h);
        for k2 in 0..ERGODIC_MODES {
            let (cy, sy) = ((k2 as f64 * ay * p[1]).cos(), (k2 as f64 * ay * p[1]).sin());
            for k1 in 0..ERGODIC_MODES {
                let (cx, sx) = ((k1 as f64 * ax * p[0]).cos(), (k1 as f64 * ax * p[0]).sin());
                let n = self.norm(k1, k2);
                out.push((
                    cx * cy / n,
                    [
                        -(k1 as f64) * ax * sx * cy / n,
                        -(k2 as f64) * ay * cx * sy / n,
                    ],
                ));
            }
        }
    }
}

/// `Lambda_k = (1 + |k|^2)^(-3/2)`.
fn weight(k1: usize, k2: usize) -> f64 {
    (1.0 + (k1 * k1 + k2 * k2) as f64).powf(-1.5)
}

impl Ergodic {
    /// The map's coefficients `mu_k` (normalised to unit mass; zero without mass), by
    /// separation: per row the sums `sum_col M cos(k1 pi x / W)`, then over the rows with
    /// `cos(k2 pi y / H)` (`O(cells K + H K^2)`).
    fn map_coefficients(basis: &Basis, w: usize, map: &[f32], free: &[u32]) -> Vec<f64> {
        let k = ERGODIC_MODES;
        let h = map.len() / w.max(1);
        let total: f64 = free.iter().map(|&c| map[c as usize].max(0.0) as f64).sum();
        let mut mu = vec![0.0; k * k];
        if total <= 0.0 {
            return mu;
        }
        let (ax, ay) = (PI / basis.w, PI / basis.h);
        let cos_x: Vec<f64> = (0..w)
            .flat_map(|col| (0..k).map(move |k1| (k1 as f64 * ax * (col as f64 + 0.5)).cos()))
            .collect();
        let mut row_sums = vec![0.0f64; k];
        for row in 0..h {
            row_sums.iter_mut().for_each(|v| *v = 0.0);
            let mut any = false;
            for col in 0..w {
                let m = map[row * w + col].max(0.0) as f64;
                if m == 0.0 {
                    continue;
                }
                any = true;
                for (k1, v) in row_sums.iter_mut().enumerate() {
                    *v += m * cos_x[col * k + k1];
                }
            }
            if !any {
                continue;
            }
            for k2 in 0..k {
                let cy = (k2 as f64 * ay * (row as f64 + 0.5)).cos();
                for k1 in 0..k {
                    mu[k2 * k + k1] += cy * row_sums[k1] / (total * basis.norm(k1, k2));
                }
            }
        }
        mu
    }
}

impl Strategy for Ergodic {
    fn name(&self) -> &str {
        super::BuiltIn::Ergodic.name()
    }

    fn is_partitioned(&self) -> bool {
        false
    }

    fn region<'a>(
        &'a self,
        partition: &'a LabelField,
        _: &Robot,
        i: usize,
    ) -> (&'a LabelField, usize) {
        self.free.region(partition, i)
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        let grid = ctx.grid;
        let (w, h) = (grid.width, grid.height);
        let basis = Basis {
            w: w as f64,
            h: h as f64,
        };
        let kk = ERGODIC_MODES * ERGODIC_MODES;
        self.visits.resize(kk, 0.0);
        let (labels, cells) = self.free.get(grid);
        let map = ctx.map()?.to_vec();
        let mu = Ergodic::map_coefficients(&basis, w, &map, cells);
        // the basis at each robot, once: its values join the time average, its gradients
        // give the feedback
        let at: Vec<Vec<(f64, [f64; 2])>> = ctx
            .robots
            .iter()
            .map(|r| {
                let mut f = Vec::with_capacity(kk);
                basis.eval(r.position, &mut f);
                f
            })
            .collect();
        for f in &at {
            for (v, (fk, _)) in self.visits.iter_mut().zip(f) {
                *v += fk;
            }
            self.samples += 1;
        }
        let n = self.samples as f64;
        let s: Vec<f64> = (0..kk).map(|k| self.visits[k] - n * mu[k]).collect();
        let p = ctx.params;
        let steps = p.max_control_steps.clamp(1, ERGODIC_HOP_STEPS);
        let goals: Vec<Vec<u32>> = ctx
            .robots
            .iter()
            .zip(&at)
            .map(|(r, f)| {
                let mut b = [0.0f64; 2];
                for (k, (_, g)) in f.iter().enumerate() {
                    let c = weight(k % ERGODIC_MODES, k / ERGODIC_MODES) * s[k];
                    b[0] += c * g[0];
                    b[1] += c * g[1];
                }
                let u = ctx.team[r.id as usize].u_max;
                let reach = u * p.dt * steps as f64;
                let len = (b[0] * b[0] + b[1] * b[1]).sqrt();
                let target = if len > 0.0 && len.is_finite() {
                    [
                        r.position[0] - reach * b[0] / len,
                        r.position[1] - reach * b[1] / len,
                    ]
                } else {
                    r.position
                };
                candidates(
                    grid,
                    &map,
                    target,
                    reach + 2.0,
                    len > 0.0 && len.is_finite(),
                )
            })
            .collect();
        Ok(ctx.first_reachable(|_| (labels, 0), |i, _, _, _| (&goals[i][..]).into()))
    }

    fn progress(&self) -> Vec<u32> {
        let mut out = vec![self.samples as u32, (self.samples >> 32) as u32];
        for v in &self.visits {
            let b = v.to_bits();
            out.extend([b as u32, (b >> 32) as u32]);
        }
        out
    }

    fn restore(&mut self, progress: &[u32]) {
        if progress.len() < 2 {
            return;
        }
        self.samples = progress[0] as u64 | (progress[1] as u64) << 32;
        self.visits = progress[2..]
            .chunks_exact(2)
            .map(|p| f64::from_bits(p[0] as u64 | (p[1] as u64) << 32))
            .collect();
    }
}

/// The free cells within `radius` of `target` (clamped to the grid), nearest first (ties by
/// index); with no direction (`directed` false) the cells of most mass first.
fn candidates(
    grid: &crate::grid::Grid,
    map: &[f32],
    target: [f64; 2],
    radius: f64,
    directed: bool,
) -> Vec<u32> {
    let (w, h) = (grid.width, grid.height);
    let t = [
        target[0].clamp(0.5, w as f64 - 0.5),
        target[1].clamp(0.5, h as f64 - 0.5),
    ];
    let r = radius.max(1.0);
    let (c0, c1) = (
        (t[0] - r).floor().max(0.0) as usize,
        ((t[0] + r).ceil() as usize).min(w - 1),
    );
    let (r0, r1) = (
        (t[1] - r).floor().max(0.0) as usize,
        ((t[1] + r).ceil() as usize).min(h - 1),
    );
    let mut out: Vec<(f64, u32)> = Vec::new();
    for row in r0..=r1 {
        for col in c0..=c1 {
            let c = row * w + col;
            if grid.blocked[c] {
                continue;
            }
            let d2 = (col as f64 + 0.5 - t[0]).powi(2) + (row as f64 + 0.5 - t[1]).powi(2);
            if d2 <= r * r {
                let key = if directed { d2 } else { -(map[c] as f64) };
                out.push((key, c as u32));
            }
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    out.into_iter().map(|(_, c)| c).collect()
}
