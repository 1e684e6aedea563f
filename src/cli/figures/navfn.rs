//! Paper Figs. 3-6: one robot's navigation function, coloured, with exact contour lines
//! (marching triangles over the field's linear pieces) labelled along one ray from the goal,
//! the robot's path, a colour bar and the legend; cropped to the robot's region on large maps.

use super::{
    cell_at, colour_bar, draw_paths, draw_title, err, font, map_panel, marker_size, nice_step,
    obstacle_pixel, panel_size, path_legend, plot_size, tick, viridis, Chart, PathMark, Scale,
    Units, View, BAR_W, MARGIN, Y_AREA,
};
use crate::error::Result;
use crate::grid::Grid;
use crate::navfn::{triangles, NavField, UNREACHED};
use plotters::prelude::*;
use std::path::Path;

/// One segment of a contour line, in grid coordinates (cells).
pub type Segment = [[f64; 2]; 2];

/// The level set `f = level` of a piecewise-linear function, triangle by triangle: each
/// triangle is `(vertices, values)` and contributes the straight segment where its linear
/// interpolant equals `level` (marching triangles: exact for this kind of field). A vertex
/// exactly on the level counts as above it, so an edge on the level is drawn once.
pub fn contour_segments<'a>(
    tris: impl IntoIterator<Item = ([[f64; 2]; 3], [f64; 3])> + 'a,
    level: f64,
) -> Vec<Segment> {
    let mut out = Vec::new();
    for (p, f) in tris {
        let above = f.map(|v| v >= level);
        let mut pts = Vec::with_capacity(2);
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            if above[a] != above[b] {
                let t = (level - f[a]) / (f[b] - f[a]);
                pts.push([
                    p[a][0] + t * (p[b][0] - p[a][0]),
                    p[a][1] + t * (p[b][1] - p[a][1]),
                ]);
            }
        }
        if pts.len() == 2 && pts[0] != pts[1] {
            out.push([pts[0], pts[1]]);
        }
    }
    out
}

/// The triangles of a navigation field in grid coordinates, with their corner values.
pub fn field_triangles(field: &NavField) -> Vec<([[f64; 2]; 3], [f64; 3])> {
    let mut out = Vec::new();
    let (dx, dy) = (field.c0 as f64, field.r0 as f64);
    for i in 0..field.rows as isize {
        for j in 0..field.cols as isize {
            let Some(f) = field.corners(i, j) else {
                continue;
            };
            for t in triangles(i, j, &f) {
                let p = t.p.map(|q| [q[0] + dx, q[1] + dy]);
                let v = p
                    .map(|q| t.value + t.grad[0] * (q[0] - p[0][0]) + t.grad[1] * (q[1] - p[0][1]));
                out.push((p, v));
            }
        }
    }
    out
}

/// The view of a navigation-function figure: the whole grid on maps up to 40 cells a side or
/// where the robot's field spans 40 % of the map, else the bounding box of the cells where the
/// field is known (the goal's part of the region) with a
/// margin (8 % of its larger side, at least 3 cells).
pub fn region_view(grid: &Grid, field: &NavField) -> View {
    let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0, usize::MAX, 0);
    for i in 0..field.rows {
        for j in 0..field.cols {
            if field.corners(i as isize, j as isize).is_some() {
                i0 = i0.min(i);
                i1 = i1.max(i + 1);
                j0 = j0.min(j);
                j1 = j1.max(j + 1);
            }
        }
    }
    if i0 == usize::MAX {
        return View::full(grid);
    }
    let (rows, cols) = (i1 - i0, j1 - j0);
    if grid.width.max(grid.height) <= 40
        || (rows * cols) as f64 >= 0.4 * (grid.width * grid.height) as f64
    {
        return View::full(grid);
    }
    let m = ((rows.max(cols) as f64) * 0.08).max(3.0).round();
    let (c0, r0) = ((field.c0 + j0) as f64, (field.r0 + i0) as f64);
    View {
        x0: (c0 - m).max(0.0),
        y0: (r0 - m).max(0.0),
        x1: (c0 + cols as f64 + m).min(grid.width as f64),
        y1: (r0 + rows as f64 + m).min(grid.height as f64),
    }
}

/// Paper Figs. 3-6: one robot's navigation function over its region `D_i` (colour and
/// labelled contour lines, exact per triangle), other robots' cells pale, obstacles hatched,
/// its trajectory, start, goal and end; a colour bar; cropped to the region on large maps.
pub fn navigation_function(
    path: &Path,
    grid: &Grid,
    units: &Units,
    field: &NavField,
    mark: &PathMark,
    title: &str,
) -> Result<()> {
    font();
    let view = region_view(grid, field);
    let (pw, ph) = plot_size(&view, 760);
    let (w1, h1) = panel_size(pw, ph);
    let legend_h = 30;
    let root = BitMapBackend::new(path, ((w1 + BAR_W).max(440), h1 + legend_h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (top, legend) = root.split_vertically(h1);
    let (main, bar) = top.split_horizontally(w1);
    let fmax = field
        .dist
        .iter()
        .filter(|&&d| d != UNREACHED)
        .max()
        .copied()
        .unwrap_or(1)
        .max(1) as f64;
    let scale = Scale {
        lo: 0.0,
        hi: fmax,
        log: false,
    };
    let step = nice_step(fmax / 15.0).max(1.0).round();
    let px = |x: f64, y: f64, qx: u32, qy: u32| {
        let i = cell_at(grid, x, y);
        if grid.blocked[i] {
            return obstacle_pixel(qx, qy);
        }
        match field.interpolate(x, y) {
            Some(f) => viridis(scale.t(f)),
            None => [238, 238, 238],
        }
    };
    let contours = Contours::new(field, mark, fmax, step);
    let marker = marker_size(pw, &view);
    draw_title(&root, path, &format!("{title}{}", units.note(grid)))?;
    map_panel(&main, path, "", units, &view, &px, &mut |chart| {
        contours.draw_lines(chart, path, units)?;
        draw_paths(
            chart,
            path,
            units,
            std::slice::from_ref(mark),
            marker,
            false,
        )?;
        contours.draw_labels(chart, path, units)
    })?;
    colour_bar(&bar, path, &scale, &field_unit(ph, step), ph)?;
    path_legend(&legend, path, mark.colour, (MARGIN + Y_AREA) as i32, 12)?;
    root.present().map_err(|e| err(path, e))
}

/// The colour bar's description of a navigation-function figure whose plot is `ph` pixels
/// high, with contours every `step`: shorter on smaller figures.
fn field_unit(ph: u32, step: f64) -> String {
    if ph >= 360 {
        format!(
            "f: path length to the goal (cells); contours every {}",
            tick(step)
        )
    } else if ph >= 220 {
        format!("f (cells); contours every {}", tick(step))
    } else {
        "f (cells)".to_string()
    }
}

/// The contour lines of a navigation-function figure and where their labels go.
struct Contours {
    /// Each level (every `step` below the field's maximum) and its segments.
    lines: Vec<(f64, Vec<Segment>)>,
    /// The goal the levels are labelled from.
    goal: [f64; 2],
    /// The direction from the goal along which they are labelled.
    dir: [f64; 2],
    /// Label every this many levels.
    label_every: usize,
}

impl Contours {
    /// The levels `step, 2 step, ...` below `fmax` of `field`, and the labels' ray: of eight
    /// directions from the goal the one that crosses the most levels, away from `mark`'s path.
    fn new(field: &NavField, mark: &PathMark, fmax: f64, step: f64) -> Contours {
        let tris = field_triangles(field);
        let mut levels = Vec::new();
        let mut l = step;
        while l < fmax {
            levels.push(l);
            l += step;
        }
        let lines: Vec<(f64, Vec<Segment>)> = levels
            .iter()
            .map(|&l| (l, contour_segments(tris.iter().copied(), l)))
            .collect();
        let goal = mark
            .goal
            .unwrap_or([field.goal.0 as f64, field.goal.1 as f64]);
        // label the levels along one ray from the goal: of eight directions the one that crosses
        // the most levels, away from the robot's path
        let start = mark.points.first().copied().unwrap_or(goal);
        let to_start = {
            let d = [start[0] - goal[0], start[1] - goal[1]];
            let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
            if n > 0.0 {
                [d[0] / n, d[1] / n]
            } else {
                [0.0, 0.0]
            }
        };
        let dir = (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_4 + 0.3;
                [a.cos(), a.sin()]
            })
            .max_by_key(|d| {
                let hits = lines
                    .iter()
                    .filter(|(_, s)| on_ray(goal, *d, s).is_some())
                    .count() as i64;
                let near_path = (d[0] * to_start[0] + d[1] * to_start[1]) > 0.6;
                hits * 2 - if near_path { 1000 } else { 0 }
            })
            .unwrap_or([1.0, 0.0]);
        Contours {
            label_every: if levels.len() > 10 { 2 } else { 1 },
            lines,
            goal,
            dir,
        }
    }

    /// The contour lines, dark and thin.
    fn draw_lines<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<DB>,
        path: &Path,
        units: &Units,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let e = |e| err(path, e);
        for (_, segs) in &self.lines {
            chart
                .draw_series(segs.iter().map(|s| {
                    PathElement::new(
                        vec![units.pt(s[0][0], s[0][1]), units.pt(s[1][0], s[1][1])],
                        RGBColor(25, 25, 25).stroke_width(1),
                    )
                }))
                .map_err(e)?;
        }
        Ok(())
    }

    /// Each labelled level's value, on a pale box where its line meets the ray.
    fn draw_labels<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<DB>,
        path: &Path,
        units: &Units,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let e = |e| err(path, e);
        for (k, (l, segs)) in self.lines.iter().enumerate() {
            if (k + 1) % self.label_every != 0 {
                continue;
            }
            let best = on_ray(self.goal, self.dir, segs);
            if let Some(m) = best {
                let q = units.pt(m[0], m[1]);
                let s = tick(*l);
                let wpx = 7 * s.len() as i32 + 4;
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at(q)
                            + Rectangle::new(
                                [(-wpx / 2, -8), (wpx / 2, 8)],
                                WHITE.mix(0.85).filled(),
                            )
                            + Text::new(
                                s,
                                (-wpx / 2 + 2, -7),
                                ("sans-serif", 12).into_font().color(&BLACK),
                            ),
                    ))
                    .map_err(e)?;
            }
        }
        Ok(())
    }
}

/// The midpoint of the segment of `segs` nearest the ray from `goal` along `dir` (ahead of
/// the goal, less than a cell off the ray), if any.
fn on_ray(goal: [f64; 2], dir: [f64; 2], segs: &[Segment]) -> Option<[f64; 2]> {
    segs.iter()
        .map(|s| [(s[0][0] + s[1][0]) / 2.0, (s[0][1] + s[1][1]) / 2.0])
        .filter(|m| (m[0] - goal[0]) * dir[0] + (m[1] - goal[1]) * dir[1] > 0.0)
        .map(|m| {
            let off = ((m[0] - goal[0]) * dir[1] - (m[1] - goal[1]) * dir[0]).abs();
            (off, m)
        })
        .filter(|(off, _)| *off < 1.0)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, m)| m)
}

/// Why `--goal` is not valid for `robot`, and which goals are: the region's extent, its
/// number of corner vertices and the ones nearest the given vertex.
pub fn goal_hint(
    labels: &crate::voronoi::LabelField,
    robot: usize,
    goal: (usize, usize),
) -> String {
    let (w, h) = (labels.width, labels.height);
    let mut valid = Vec::new();
    for r in 0..=h {
        for c in 0..=w {
            if crate::navfn::is_region_corner(labels, robot, (c, r)) {
                valid.push((c, r));
            }
        }
    }
    let mut msg = format!(
        "--goal {},{}: not a corner of any cell of robot {robot}'s region D_{robot}",
        goal.0, goal.1
    );
    if valid.is_empty() {
        msg.push_str(&format!(" (robot {robot} owns no cells)"));
        return msg;
    }
    let (c0, c1) = (
        valid.iter().map(|v| v.0).min().unwrap_or(0),
        valid.iter().map(|v| v.0).max().unwrap_or(0),
    );
    let (r0, r1) = (
        valid.iter().map(|v| v.1).min().unwrap_or(0),
        valid.iter().map(|v| v.1).max().unwrap_or(0),
    );
    let d = |v: &(usize, usize)| {
        (v.0 as i64 - goal.0 as i64).pow(2) + (v.1 as i64 - goal.1 as i64).pow(2)
    };
    valid.sort_by_key(|v| (d(v), v.1, v.0));
    let near: Vec<String> = valid
        .iter()
        .take(4)
        .map(|v| format!("{},{}", v.0, v.1))
        .collect();
    msg.push_str(&format!(
        "; its {} corner vertices lie in columns {c0}..={c1}, rows {r0}..={r1}; the nearest: {}",
        valid.len(),
        near.join(" ")
    ));
    msg
}
