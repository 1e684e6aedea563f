//! Stage 5: the control law `u = -k grad f`, `k = |p - g|`, saturated at `u_max` (paper, eq. 3),
//! integrated so that the robot never leaves `D_i`.
//!
//! # Integration
//! One iteration is a sequence of control steps of length `dt` (the scenario's
//! `search.dt`, default 0.5); the robot stops when it is within `goal_tolerance` of the goal or
//! after `max_control_steps` steps, and takes at least one step (it senses after each).
//!
//! Inside a step the field's gradient is constant per triangle, so the motion is integrated
//! *exactly per triangle*: the robot moves in a straight line with the triangle's velocity
//! (evaluated at the start of the segment) until the step's time runs out or it reaches the
//! triangle's boundary; then the velocity is evaluated afresh. At a point on the boundary of
//! several triangles the first triangle (cells in row, column order) into which the velocity
//! points is used. Where the velocity points out of every triangle — the boundary of `D_i`, or a
//! valley along a cell edge where two triangles push against each other — the robot slides
//! along the edge towards its lower end at speed `min(k, u_max)` (the gradient along an edge is
//! exactly one, see [`crate::navfn`]), which is the projection of the control onto the edge.
//! Every move is thus inside a closed triangle of a cell of `D_i`: a robot never enters an
//! obstacle nor another robot's cell.

use crate::grid::floor;
use crate::navfn::{cells_at, triangles, NavField, Triangle};

/// Control and integration parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlParams {
    /// Speed limit `u_max` (cells per unit time).
    pub u_max: f64,
    /// Control step `dt`.
    pub dt: f64,
    /// Most control steps per iteration.
    pub max_steps: u32,
    /// Distance to the goal at which the robot counts as arrived.
    pub goal_tolerance: f64,
}

const EPS: f64 = 1e-9;
const MAX_SEGMENTS: usize = 64;

/// `-k grad`, saturated at `u_max`.
#[inline]
pub fn control_law(k: f64, grad: [f64; 2], u_max: f64) -> [f64; 2] {
    let u = [-k * grad[0], -k * grad[1]];
    let n = (u[0] * u[0] + u[1] * u[1]).sqrt();
    if n < u_max {
        u
    } else {
        [u[0] / n * u_max, u[1] / n * u_max]
    }
}

fn snap(x: f64) -> f64 {
    let r = crate::grid::round(x);
    if (x - r).abs() < EPS {
        r
    } else {
        x
    }
}

/// If moving from `p` with velocity `v` stays inside `t`, the time to its boundary.
fn exit_time(t: &Triangle, p: [f64; 2], v: [f64; 2]) -> Option<f64> {
    let mut t_exit = f64::INFINITY;
    for e in 0..3 {
        let (a, b, c) = (t.p[e], t.p[(e + 1) % 3], t.p[(e + 2) % 3]);
        let mut n = [-(b[1] - a[1]), b[0] - a[0]];
        if n[0] * (c[0] - a[0]) + n[1] * (c[1] - a[1]) < 0.0 {
            n = [-n[0], -n[1]];
        }
        let h = n[0] * (p[0] - a[0]) + n[1] * (p[1] - a[1]);
        let vn = n[0] * v[0] + n[1] * v[1];
        if h < -EPS {
            return None; // p is not in this triangle
        }
        if vn < -1e-12 {
            if h <= EPS {
                return None; // on this edge, heading out
            }
            t_exit = t_exit.min(h / -vn);
        }
    }
    (t_exit > 1e-12).then_some(t_exit)
}

/// The position after one control step from `p` (local field coordinates) towards `goal`.
/// Returns the new position; the end of every straight segment of the step is appended to
/// `track` (local coordinates), so `track` holds the exact trajectory.
pub fn step(
    field: &NavField,
    mut p: [f64; 2],
    goal: [f64; 2],
    params: &ControlParams,
    track: &mut Vec<[f64; 2]>,
) -> [f64; 2] {
    let mut tau = params.dt;
    for _ in 0..MAX_SEGMENTS {
        if tau <= 1e-12 {
            break;
        }
        let k = ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2)).sqrt();
        if k <= 1e-12 {
            break;
        }
        match segment(field, p, k, params.u_max) {
            Some((v, t_max, end)) => {
                let t = t_max.min(tau);
                if t >= t_max {
                    if let Some(e) = end {
                        p = e;
                    } else {
                        p = [p[0] + v[0] * t, p[1] + v[1] * t];
                    }
                } else {
                    p = [p[0] + v[0] * t, p[1] + v[1] * t];
                }
                p = [snap(p[0]), snap(p[1])];
                track.push(p);
                tau -= t;
            }
            None => break,
        }
    }
    p
}

/// The next straight segment from `p`: velocity, its duration bound, and (for slides) the
/// exact end point.
fn segment(
    field: &NavField,
    p: [f64; 2],
    k: f64,
    u_max: f64,
) -> Option<([f64; 2], f64, Option<[f64; 2]>)> {
    // 0. Fast path: in one cell, not at a corner (the common case).
    for i in cells_at(p[1], field.rows) {
        for j in cells_at(p[0], field.cols) {
            if let Some(seg) = cell_segment(field, i, j, p, k, u_max) {
                return Some(seg);
            }
        }
    }
    // 1. A triangle the control law points into.
    for i in cells_at(p[1], field.rows) {
        for j in cells_at(p[0], field.cols) {
            let Some(f) = field.corners(i, j) else {
                continue;
            };
            for t in triangles(i, j, &f) {
                let v = control_law(k, t.grad, u_max);
                if let Some(te) = exit_time(&t, p, v) {
                    return Some((v, te, None));
                }
            }
        }
    }
    // 2. Slide along an edge of a cell of D_i towards its lower end.
    let speed = k.min(u_max);
    let value_at = |x: usize, y: usize| field.dist[y * field.vertex_cols() + x];
    let mut best: Option<(u32, [f64; 2], [f64; 2])> = None;
    let mut consider = |target: [usize; 2], other: [usize; 2], cells: [(isize, isize); 2]| {
        if !cells.iter().any(|&(i, j)| field.corners(i, j).is_some()) {
            return;
        }
        let (ft, fo) = (value_at(target[0], target[1]), value_at(other[0], other[1]));
        if ft < fo && best.is_none_or(|b| ft < b.0) {
            let tp = [target[0] as f64, target[1] as f64];
            let d = ((tp[0] - p[0]).powi(2) + (tp[1] - p[1]).powi(2)).sqrt();
            if d > 1e-12 {
                let dir = [(tp[0] - p[0]) / d, (tp[1] - p[1]) / d];
                best = Some((ft, [dir[0] * speed, dir[1] * speed], tp));
            }
        }
    };
    let on_row = p[1] == floor(p[1]);
    let on_col = p[0] == floor(p[0]);
    if on_row {
        let a = p[1] as usize;
        if a <= field.rows {
            // edges along the row line: columns b..b+1
            let bl = if on_col {
                p[0] as isize - 1
            } else {
                floor(p[0]) as isize
            };
            let br = floor(p[0]) as isize;
            for (b, left) in [(bl, true), (br, false)] {
                if b < 0 || b >= field.cols as isize {
                    continue;
                }
                let bu = b as usize;
                let (t, o) = if left { (bu, bu + 1) } else { (bu + 1, bu) };
                let ai = a as isize;
                consider([t, a], [o, a], [(ai - 1, b), (ai, b)]);
            }
        }
    }
    if on_col {
        let b = p[0] as usize;
        if b <= field.cols {
            let au = if on_row {
                p[1] as isize - 1
            } else {
                floor(p[1]) as isize
            };
            let ad = floor(p[1]) as isize;
            for (a, up) in [(au, true), (ad, false)] {
                if a < 0 || a >= field.rows as isize {
                    continue;
                }
                let aa = a as usize;
                let (t, o) = if up { (aa, aa + 1) } else { (aa + 1, aa) };
                let bi = b as isize;
                consider([b, t], [b, o], [(a, bi - 1), (a, bi)]);
            }
        }
    }
    best.map(|(_, v, tp)| {
        let d = ((tp[0] - p[0]).powi(2) + (tp[1] - p[1]).powi(2)).sqrt();
        (v, d / speed, Some(tp))
    })
}

/// The segment from `p` in the closed square of local cell `(i, j)` (not at one of its
/// corners), if the control law of the triangle holding `p` moves into that triangle: the
/// gradient in closed form (see [`crate::navfn::triangles`] for the split) and the time to the
/// triangle's boundary. On the diagonal the triangle the velocity points into is taken. This is
/// the common case (a point inside a cell, or just across an edge into the next cell).
fn cell_segment(
    field: &NavField,
    i: isize,
    j: isize,
    p: [f64; 2],
    k: f64,
    u_max: f64,
) -> Option<([f64; 2], f64, Option<[f64; 2]>)> {
    let f = field.corners(i, j)?;
    let (u, v) = (p[0] - j as f64, p[1] - i as f64);
    let on_u = u <= EPS || u >= 1.0 - EPS;
    let on_v = v <= EPS || v >= 1.0 - EPS;
    if on_u && on_v {
        return None; // a corner: the general path decides
    }
    let main = crate::navfn::split_main_diagonal(&f);
    // the triangles of the split: (gradient, "upper" = u >= v resp. u + v <= 1)
    let (g_upper, g_lower) = if main {
        ([f[1] - f[0], f[3] - f[1]], [f[3] - f[2], f[2] - f[0]])
    } else {
        ([f[1] - f[0], f[2] - f[0]], [f[3] - f[2], f[3] - f[1]])
    };
    let d = if main { u - v } else { 1.0 - u - v }; // > 0 inside the upper triangle
    let mut choice = None;
    for (upper, grad) in [(true, g_upper), (false, g_lower)] {
        if (upper && d < -EPS) || (!upper && d > EPS) {
            continue; // p is not in this triangle
        }
        let vel = control_law(k, grad, u_max);
        let rate = if main {
            vel[0] - vel[1]
        } else {
            -vel[0] - vel[1]
        }; // d(d)/dt
        if d.abs() <= EPS && ((upper && rate < 0.0) || (!upper && rate > 0.0)) {
            continue; // on the diagonal, heading into the other triangle
        }
        choice = Some((upper, vel, rate));
        break;
    }
    let (upper, vel, rate) = choice?;
    let (vx, vy) = (vel[0], vel[1]);
    // the cell edge p lies on must not be crossed outwards
    if (u <= EPS && vx < 0.0)
        || (u >= 1.0 - EPS && vx > 0.0)
        || (v <= EPS && vy < 0.0)
        || (v >= 1.0 - EPS && vy > 0.0)
    {
        return None;
    }
    // the two cell sides of the triangle
    let (side_x, side_y) = match (main, upper) {
        (true, true) => (1.0, 0.0),   // u >= v: right side u = 1, top side v = 0
        (true, false) => (0.0, 1.0),  // v >= u: left side u = 0, bottom side v = 1
        (false, true) => (0.0, 0.0),  // u + v <= 1: left and top
        (false, false) => (1.0, 1.0), // u + v >= 1: right and bottom
    };
    let mut t = f64::INFINITY;
    if side_x == 1.0 && vx > 0.0 {
        t = t.min((1.0 - u) / vx);
    }
    if side_x == 0.0 && vx < 0.0 {
        t = t.min(u / -vx);
    }
    if side_y == 1.0 && vy > 0.0 {
        t = t.min((1.0 - v) / vy);
    }
    if side_y == 0.0 && vy < 0.0 {
        t = t.min(v / -vy);
    }
    // the diagonal
    if upper && rate < 0.0 {
        t = t.min(d / -rate);
    }
    if !upper && rate > 0.0 {
        t = t.min(-d / rate);
    }
    (t > 1e-12 && (vx != 0.0 || vy != 0.0)).then_some((vel, t, None))
}

/// The grid cell (row-major, grid of `width` columns) of `D_i` whose closed square holds the
/// grid point `p` ([`cell_holding`] in grid coordinates): where a robot at `p` stands.
pub fn home_cell(field: &NavField, p: [f64; 2], width: usize) -> Option<u32> {
    let local = [p[0] - field.c0 as f64, p[1] - field.r0 as f64];
    cell_holding(field, local).map(|(i, j)| ((i + field.r0) * width + j + field.c0) as u32)
}

/// A local cell of `D_i` (known field) whose closed square holds `p` (local coordinates).
pub fn cell_holding(field: &NavField, p: [f64; 2]) -> Option<(usize, usize)> {
    for i in cells_at(p[1], field.rows) {
        for j in cells_at(p[0], field.cols) {
            if field.corners(i, j).is_some() {
                return Some((i as usize, j as usize));
            }
        }
    }
    None
}

/// Most control steps of an iteration when `max_control_steps = 0` ("until every robot
/// reaches its goal"), whatever [`until_goal_steps`] says.
pub const UNTIL_GOAL_STEP_CAP: u32 = 1 << 20;

/// The safety bound on the steps of an iteration in "until the goal" mode, for a robot whose
/// navigation function is `f0` at its start. Along the control law `f` falls at least at rate
/// `min(k, u_max)` (`-k grad f` with `|grad f| = sqrt 2` inside a triangle, or a slide with
/// slope one along an edge) and `k = |p - g| > goal_tolerance` until arrival, so arrival takes
/// at most `f0 / min(goal_tolerance, u_max)` time; then the final leg (at most
/// `goal_tolerance + sqrt(2)/2` long) at `u_max`. Two steps of slack, capped at
/// [`UNTIL_GOAL_STEP_CAP`].
pub fn until_goal_steps(f0: f64, params: &ControlParams) -> u32 {
    let rate = params.goal_tolerance.max(1e-6).min(params.u_max);
    let approach = (f0.max(0.0) + 1.0) / (rate * params.dt);
    let leg = (params.goal_tolerance + 1.0) / (params.u_max * params.dt);
    let n = approach.ceil() + leg.ceil() + 2.0;
    if n.is_finite() && n < UNTIL_GOAL_STEP_CAP as f64 {
        n as u32
    } else {
        UNTIL_GOAL_STEP_CAP
    }
}

/// What one iteration of control did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveOutcome {
    /// Control steps taken.
    pub steps: u32,
    /// True when the robot reached the target (the sampled cell's centre) at the end of its
    /// final leg.
    pub reached: bool,
}

/// Runs the control steps of one iteration from `start` (grid coordinates) to the goal
/// vertex of `field`, then along the **final leg**: straight to the goal vertex and on to
/// `target` (the centre of the sampled cell, which has the goal vertex as a corner) at speed
/// `u_max`, so that a sensor of any radius sees the sampled cell. The leg stays inside the cell
/// holding the robot and then inside the sampled cell (both in `D_i`; the arrival tolerance is
/// below one cell), which keeps Proposition 1.
///
/// Appends the position after each step to `steps` (at least one) and every vertex of the exact
/// trajectory after `start` to `track`. At most `params.max_steps` steps, or with `max_steps =
/// 0` until the target is reached within [`until_goal_steps`].
pub fn drive(
    field: &NavField,
    start: [f64; 2],
    target: [f64; 2],
    params: &ControlParams,
    steps: &mut Vec<[f64; 2]>,
    track: &mut Vec<[f64; 2]>,
) -> DriveOutcome {
    drive_marked(field, start, target, params, steps, track, None)
}

/// [`drive`], also appending to `marks` the length of `track` after each control step (so
/// that `track[..marks[k]]` is the trajectory up to the end of step `k`, the step's end
/// being `track[marks[k] - 1]`): for asynchronous execution, which stops a hop between steps.
pub fn drive_marked(
    field: &NavField,
    start: [f64; 2],
    target: [f64; 2],
    params: &ControlParams,
    steps: &mut Vec<[f64; 2]>,
    track: &mut Vec<[f64; 2]>,
    mut marks: Option<&mut Vec<u32>>,
) -> DriveOutcome {
    let (ox, oy) = (field.c0 as f64, field.r0 as f64);
    let goal = [field.goal.0 as f64 - ox, field.goal.1 as f64 - oy];
    let target = [target[0] - ox, target[1] - oy];
    let mut p = [start[0] - ox, start[1] - oy];
    let max = if params.max_steps == 0 {
        let f0 = field.interpolate(start[0], start[1]).unwrap_or(0.0);
        until_goal_steps(f0, params)
    } else {
        params.max_steps
    };
    let t0 = track.len();
    let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    // the final leg's remaining way points, last first
    let mut leg: Vec<[f64; 2]> = Vec::new();
    let mut on_leg = false;
    let mut reached = false;
    let mut taken = 0;
    while taken < max {
        if !on_leg && dist(p, goal) <= params.goal_tolerance {
            on_leg = true;
            leg.push(target);
            let (tc, tr) = (target[0].floor(), target[1].floor());
            let in_target_cell = p[0] >= tc && p[0] <= tc + 1.0 && p[1] >= tr && p[1] <= tr + 1.0;
            if !in_target_cell {
                leg.push(goal);
            }
        }
        taken += 1;
        if on_leg {
            let mut budget = params.u_max * params.dt;
            while let Some(&q) = leg.last() {
                let d = dist(p, q);
                if d <= budget {
                    p = q;
                    budget -= d;
                    leg.pop();
                } else {
                    let f = budget / d;
                    p = [p[0] + (q[0] - p[0]) * f, p[1] + (q[1] - p[1]) * f];
                    budget = 0.0;
                }
                if track.last() != Some(&p) {
                    track.push(p);
                }
                if budget <= 0.0 {
                    break;
                }
            }
            steps.push([p[0] + ox, p[1] + oy]);
            if let Some(m) = marks.as_deref_mut() {
                m.push(track.len() as u32);
            }
            if leg.is_empty() {
                reached = true;
                break;
            }
        } else {
            p = step(field, p, goal, params, track);
            steps.push([p[0] + ox, p[1] + oy]);
            if let Some(m) = marks.as_deref_mut() {
                m.push(track.len() as u32);
            }
        }
    }
    for v in &mut track[t0..] {
        *v = [v[0] + ox, v[1] + oy];
    }
    DriveOutcome {
        steps: taken,
        reached,
    }
}
