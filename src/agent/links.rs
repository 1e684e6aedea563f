//! The link model of decentralized runs in one process: which robots hear each other, when a
//! message arrives and which are lost, all from the scenario's `comm_*` parameters and seed.
//!
//! * **Range**: a link is up when the two robots are at most `comm_range` cells apart when
//!   the message is sent; with `comm_model = "sight"` also only when the straight line
//!   between them crosses no obstacle cell (every cell the segment passes through, corners
//!   included, is free).
//! * **Latency**: a message sent at time `t` arrives at `t + comm_latency`; the receiver reads
//!   it when its next iteration starts at or after that.
//! * **Cuts** (`[[comm_cuts]]`): from `start` until `end` no message crosses between the
//!   robots a cut names and the others (judged at the time it is sent).
//! * **Loss**: each message on each link is lost with probability `comm_loss`, drawn from the
//!   counter-based generator with the counter (iteration, sender, receiver, stream), so a run
//!   loses the same messages every time, whatever the order of the sends.

use crate::grid::Grid;
use crate::params::{CommModel, SearchParams};
use crate::rng;

/// The random stream of message losses.
const LOSS_STREAM: u32 = 0xFFFF_0010;

/// The link model of one run.
#[derive(Clone, Debug)]
pub(crate) struct Links {
    range: f64,
    sight: bool,
    pub(crate) latency: f64,
    loss: f64,
    key: [u32; 2],
    cuts: Vec<crate::params::CommCut>,
}

impl Links {
    /// The links of `params` with the scheduled `cuts`.
    pub(crate) fn of(params: &SearchParams, cuts: &[crate::params::CommCut]) -> Self {
        Links {
            range: params.comm_range,
            sight: params.comm_model == CommModel::Sight,
            latency: params.comm_latency,
            loss: params.comm_loss,
            key: rng::seed_key(params.seed),
            cuts: cuts.to_vec(),
        }
    }

    /// Whether a scheduled cut separates robots `a` and `b` at search time `now`.
    pub(crate) fn cut(&self, now: f64, a: u32, b: u32) -> bool {
        self.cuts.iter().any(|c| {
            c.start <= now && now < c.end && c.robots.contains(&a) != c.robots.contains(&b)
        })
    }

    /// Whether robots at `a` and `b` can hear each other.
    pub(crate) fn up(&self, grid: &Grid, a: [f64; 2], b: [f64; 2]) -> bool {
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        d <= self.range && (!self.sight || clear_line(grid, a, b))
    }

    /// Whether the message of `iteration` from `from` to `to` is lost.
    pub(crate) fn lost(&self, iteration: u32, from: u32, to: u32) -> bool {
        if self.loss <= 0.0 {
            return false;
        }
        let r = rng::philox4x32_10([iteration, from, to, LOSS_STREAM], self.key);
        (r[0] as f64 / 4_294_967_296.0) < self.loss
    }
}

/// True when the segment `a`-`b` passes through free cells only (every cell its closed
/// segment touches, found by walking the grid lines it crosses).
pub(crate) fn clear_line(grid: &Grid, a: [f64; 2], b: [f64; 2]) -> bool {
    let cell = |v: f64, side: usize| (v.floor().max(0.0) as usize).min(side - 1);
    let (w, h) = (grid.width, grid.height);
    let free = |c: usize, r: usize| grid.is_free(r, c);
    let (mut c, mut r) = (cell(a[0], w), cell(a[1], h));
    let (c1, r1) = (cell(b[0], w), cell(b[1], h));
    if !free(c, r) {
        return false;
    }
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let step_c: i64 = if dx > 0.0 { 1 } else { -1 };
    let step_r: i64 = if dy > 0.0 { 1 } else { -1 };
    // parameter t along the segment at the next vertical / horizontal grid line
    let next = |p: f64, d: f64, i: usize| {
        if d == 0.0 {
            f64::INFINITY
        } else {
            let line = if d > 0.0 { i as f64 + 1.0 } else { i as f64 };
            (line - p) / d
        }
    };
    let (mut tc, mut tr) = (next(a[0], dx, c), next(a[1], dy, r));
    let (dtc, dtr) = (
        if dx == 0.0 {
            f64::INFINITY
        } else {
            1.0 / dx.abs()
        },
        if dy == 0.0 {
            f64::INFINITY
        } else {
            1.0 / dy.abs()
        },
    );
    let mut guard = w + h + 4;
    while (c, r) != (c1, r1) && guard > 0 {
        guard -= 1;
        if (tc - tr).abs() < 1e-12 {
            // through a corner: both side cells count
            let (nc, nr) = (c as i64 + step_c, r as i64 + step_r);
            let inside = |v: i64, side: usize| v >= 0 && (v as usize) < side;
            if inside(nc, w) && !free(nc as usize, r) {
                return false;
            }
            if inside(nr, h) && !free(c, nr as usize) {
                return false;
            }
            if !(inside(nc, w) && inside(nr, h)) {
                break;
            }
            (c, r) = (nc as usize, nr as usize);
            tc += dtc;
            tr += dtr;
        } else if tc < tr {
            let nc = c as i64 + step_c;
            if nc < 0 || nc as usize >= w {
                break;
            }
            c = nc as usize;
            tc += dtc;
        } else {
            let nr = r as i64 + step_r;
            if nr < 0 || nr as usize >= h {
                break;
            }
            r = nr as usize;
            tr += dtr;
        }
        if !free(c, r) {
            return false;
        }
    }
    true
}
