//! PNG figures (plotters, bitmap backend, the DejaVu Sans font shipped in `assets/`):
//! the POD map at several moments (paper Fig. 1), the partition with trajectories and goals
//! (Fig. 2), a navigation function with exact contour lines per robot (Figs. 3-6), and the
//! detected fraction over time with T50 and T90.
//!
//! Every map figure has a colour bar with values and units (categorical maps: a legend),
//! obstacles hatched in a neutral grey that is not in the colour map, integer ticks on grids,
//! metres on ROS maps (cells in the caption), and a size from the map's aspect ratio with a
//! readable minimum.
//!
//! Here: the map panel every map figure is made of (title, axes, the pixels, an overlay), the
//! colour bar, robots and paths, and Figs. 1 and 2; in `style.rs` the colours, units, ticks,
//! views and scales they share; in `navfn.rs` the navigation-function figure; in `curves.rs`
//! the detected-fraction curve and the benchmark chart.

mod curves;
mod navfn;
pub use navfn::goal_hint;
mod style;

pub use curves::{detected_fraction, loglog, time_to, FractionPoint};
pub use navfn::{contour_segments, field_triangles, navigation_function, region_view, Segment};
pub use style::{
    label_colour, nice_step, obstacle_pixel, partition_colours, plot_size, pod_scale, tick,
    viridis, Scale, ScaleMode, Units, View, HATCH_RGB, OBSTACLE_RGB, PALETTE,
};
use style::{mix, rgb};

use crate::error::{Error, Result};
use crate::grid::Grid;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../../assets/DejaVuSans.ttf"),
        );
    });
}

/// Registers the DejaVu Sans font as `sans-serif` (once).
pub(crate) fn register_font() {
    font();
}

fn err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::format(path, format!("drawing the figure failed: {e}"))
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const CAPTION: u32 = 17;
const X_AREA: u32 = 46;
const Y_AREA: u32 = 62;
const MARGIN: u32 = 10;
const BAR_W: u32 = 110;
const TOP: u32 = MARGIN + CAPTION + 14;

/// The pixel size of a map panel with a plotting area of `(pw, ph)`.
fn panel_size(pw: u32, ph: u32) -> (u32, u32) {
    (pw + Y_AREA + 2 * MARGIN + 12, ph + X_AREA + TOP + MARGIN)
}

/// Draws one map panel on `area` (sized by [`panel_size`]): the view coloured by
/// `pixel(x, y, px, py)` (cell coordinates and pixel), axes in `units`, then `overlay`.
#[allow(clippy::too_many_arguments)]
fn map_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    path: &Path,
    title: &str,
    units: &Units,
    view: &View,
    pixel: &dyn Fn(f64, f64, u32, u32) -> [u8; 3],
    overlay: &mut dyn FnMut(&mut Chart<DB>) -> Result<()>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (a, b) = (units.pt(view.x0, view.y0), units.pt(view.x1, view.y1));
    if !title.is_empty() {
        draw_title(area, path, title)?;
    }
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_top(TOP)
        .margin_right(MARGIN + 12)
        .x_label_area_size(X_AREA)
        .y_label_area_size(Y_AREA)
        .build_cartesian_2d(a.0..b.0, b.1..a.1)
        .map_err(|e| err(path, e))?;
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let cells = units.is_cells();
    // integer ticks on grids, no more than fit without overlapping
    let span_x = (b.0 - a.0).abs();
    let span_y = (b.1 - a.1).abs();
    let mut nx = (pw / 70).max(2) as usize;
    let mut ny = (ph / 45).max(2) as usize;
    if cells {
        nx = nx.min(span_x as usize + 1);
        ny = ny.min(span_y as usize + 1);
    }
    let fmt = move |v: &f64| {
        if cells && (v - v.round()).abs() > 1e-6 {
            String::new()
        } else {
            tick(*v)
        }
    };
    let (xd, yd) = units.descs();
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(nx)
        .y_labels(ny)
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .x_desc(xd)
        .y_desc(yd)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(path, e))?;
    let mut buf = vec![0u8; (pw * ph * 3) as usize];
    for py in 0..ph {
        for px in 0..pw {
            let x = view.x0 + (px as f64 + 0.5) / pw as f64 * view.w();
            let y = view.y0 + (py as f64 + 0.5) / ph as f64 * view.h();
            let c = pixel(x, y, px, py);
            let o = ((py * pw + px) * 3) as usize;
            buf[o..o + 3].copy_from_slice(&c);
        }
    }
    if let Some(bm) = BitMapElement::with_owned_buffer((a.0, a.1), (pw, ph), buf) {
        chart
            .draw_series(std::iter::once(bm))
            .map_err(|e| err(path, e))?;
    }
    overlay(&mut chart)
}

/// `text` centred at the top of `area`.
fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    path: &Path,
    text: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let font = ("sans-serif", CAPTION).into_font().color(&BLACK);
    let (w, _) = area.dim_in_pixel();
    let tw = area
        .estimate_text_size(text, &font)
        .map(|s| s.0)
        .unwrap_or(text.len() as u32 * 8);
    let x = (w.saturating_sub(tw) / 2).max(4) as i32;
    area.draw(&Text::new(text.to_string(), (x, MARGIN as i32), font))
        .map_err(|e| err(path, e))?;
    Ok(())
}

/// A vertical colour bar on `area` (its plot aligned with a panel's plotting area of height
/// `ph`): the colour map, ticks with values, and `unit` along it.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    path: &Path,
    scale: &Scale,
    unit: &str,
    ph: u32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (x0, y0, bw) = (6i32, TOP as i32, 16i32);
    let h = ph as i32;
    for k in 0..h {
        let t = 1.0 - (k as f64 + 0.5) / h as f64;
        let c = viridis(t);
        area.draw(&Rectangle::new(
            [(x0, y0 + k), (x0 + bw, y0 + k + 1)],
            rgb(c).filled(),
        ))
        .map_err(|e| err(path, e))?;
    }
    area.draw(&Rectangle::new([(x0, y0), (x0 + bw, y0 + h)], BLACK))
        .map_err(|e| err(path, e))?;
    let style = ("sans-serif", 12).into_font().color(&BLACK);
    let mut last = i32::MIN;
    for (v, label) in scale.ticks() {
        let y = y0 + ((1.0 - scale.t(v)) * h as f64).round() as i32;
        area.draw(&PathElement::new(
            vec![(x0 + bw, y), (x0 + bw + 4, y)],
            BLACK,
        ))
        .map_err(|e| err(path, e))?;
        if (y - last).abs() >= 14 {
            area.draw(&Text::new(label, (x0 + bw + 6, y - 6), style.clone()))
                .map_err(|e| err(path, e))?;
            last = y;
        }
    }
    let desc = ("sans-serif", 13)
        .into_font()
        .transform(FontTransform::Rotate90)
        .color(&BLACK);
    area.draw(&Text::new(unit.to_string(), (x0 + bw + 74, y0), desc))
        .map_err(|e| err(path, e))?;
    Ok(())
}

/// A robot drawn on a POD panel: a white-edged dot.
fn robot_dot<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    path: &Path,
    units: &Units,
    robots: &[[f64; 2]],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .draw_series(robots.iter().map(|p| {
            let q = units.pt(p[0], p[1]);
            EmptyElement::at(q)
                + Circle::new((0, 0), 5, WHITE.filled())
                + Circle::new((0, 0), 3, RGBColor(220, 20, 60).filled())
        }))
        .map_err(|e| err(path, e))?;
    Ok(())
}

/// One panel of [`pod_panels`]: the map, its title and the robots' positions then.
pub struct PodPanel<'a> {
    /// The POD map (row-major).
    pub pod: &'a [f32],
    /// Panel title.
    pub title: String,
    /// Robot positions `(x, y)` in cells.
    pub robots: Vec<[f64; 2]>,
}

/// Paper Fig. 1: the POD map at several moments (initial first), side by side on one colour
/// scale with a colour bar, robots drawn, obstacles hatched.
pub fn pod_panels(
    path: &Path,
    grid: &Grid,
    units: &Units,
    panels: &[PodPanel],
    scale: &Scale,
) -> Result<()> {
    font();
    let view = View::full(grid);
    let (pw, ph) = plot_size(&view, 560);
    let (w1, h1) = panel_size(pw, ph);
    let n = panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (w1 * n + BAR_W, h1)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (maps, bar) = root.split_horizontally(w1 * n);
    let areas = maps.split_evenly((1, n as usize));
    let title_note = units.note(grid);
    for (k, (area, p)) in areas.iter().zip(panels).enumerate() {
        let px = |x: f64, y: f64, qx: u32, qy: u32| {
            let i = cell_at(grid, x, y);
            if grid.blocked[i] {
                obstacle_pixel(qx, qy)
            } else {
                viridis(scale.t(p.pod[i] as f64))
            }
        };
        let title = if k == 0 {
            format!("{}{}", p.title, title_note)
        } else {
            p.title.clone()
        };
        map_panel(area, path, &title, units, &view, &px, &mut |chart| {
            robot_dot(chart, path, units, &p.robots)
        })?;
    }
    let unit = match (scale.log, ph >= 260) {
        (true, true) => "POD M(q) per cell (log scale)",
        (false, true) => "POD M(q) per cell",
        (true, false) => "POD (log)",
        (false, false) => "POD",
    };
    colour_bar(&bar, path, scale, unit, ph)?;
    root.present().map_err(|e| err(path, e))
}

fn cell_at(grid: &Grid, x: f64, y: f64) -> usize {
    let c = (x.max(0.0) as usize).min(grid.width - 1);
    let r = (y.max(0.0) as usize).min(grid.height - 1);
    r * grid.width + c
}

/// One robot's path for a figure.
pub struct PathMark<'a> {
    /// Robot id.
    pub id: u32,
    /// Positions, start first.
    pub points: &'a [[f64; 2]],
    /// Goal vertex, if any.
    pub goal: Option<[f64; 2]>,
    /// Colour of its path and markers.
    pub colour: [u8; 3],
}

/// Pixel offsets of a five-pointed star of outer radius `r`.
fn star(r: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|k| {
            let a = -std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::PI / 5.0;
            let rr = if k % 2 == 0 { r } else { r * 0.45 };
            ((rr * a.cos()).round() as i32, (rr * a.sin()).round() as i32)
        })
        .collect()
}

fn draw_paths<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    path: &Path,
    units: &Units,
    paths: &[PathMark],
    marker: i32,
    numbers: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e| err(path, e);
    for p in paths {
        let pts: Vec<(f64, f64)> = p.points.iter().map(|q| units.pt(q[0], q[1])).collect();
        let dark = mix(p.colour, [0, 0, 0], 0.25);
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), WHITE.stroke_width(4)))
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(
                pts.iter().copied(),
                rgb(dark).stroke_width(2),
            ))
            .map_err(e)?;
    }
    for p in paths {
        let dark = rgb(mix(p.colour, [0, 0, 0], 0.25));
        if let Some(&s) = p.points.first() {
            let q = units.pt(s[0], s[1]);
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(q)
                        + Circle::new((0, 0), marker, dark.filled())
                        + Circle::new((0, 0), marker, BLACK.stroke_width(1)),
                ))
                .map_err(e)?;
            if numbers {
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at(q)
                            + Text::new(
                                p.id.to_string(),
                                (marker + 2, -marker - 12),
                                ("sans-serif", 13).into_font().color(&BLACK),
                            ),
                    ))
                    .map_err(e)?;
            }
        }
        if let Some(&end) = p.points.last() {
            let q = units.pt(end[0], end[1]);
            let m = marker - 1;
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(q)
                        + Rectangle::new([(-m, -m), (m, m)], dark.filled())
                        + Rectangle::new([(-m, -m), (m, m)], BLACK.stroke_width(1)),
                ))
                .map_err(e)?;
        }
        if let Some(g) = p.goal {
            let q = units.pt(g[0], g[1]);
            let s = star(marker as f64 * 1.9);
            let mut outline = s.clone();
            outline.push(s[0]);
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(q)
                        + Polygon::new(s, rgb(p.colour).filled())
                        + PathElement::new(outline, BLACK.stroke_width(1)),
                ))
                .map_err(e)?;
        }
    }
    Ok(())
}

/// The legend strip of the trajectory figures: start, path, goal star, end.
fn path_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    path: &Path,
    colour: [u8; 3],
    x: i32,
    y: i32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e| err(path, e);
    let dark = rgb(mix(colour, [0, 0, 0], 0.25));
    let text = ("sans-serif", 13).into_font().color(&BLACK);
    let mut cx = x;
    area.draw(&(EmptyElement::at((cx, y)) + Circle::new((0, 0), 5, dark.filled())))
        .map_err(e)?;
    area.draw(&Text::new("start", (cx + 10, y - 7), text.clone()))
        .map_err(e)?;
    cx += 60;
    area.draw(&PathElement::new(
        vec![(cx, y), (cx + 24, y)],
        dark.stroke_width(2),
    ))
    .map_err(e)?;
    area.draw(&Text::new(
        "path (one iteration)",
        (cx + 30, y - 7),
        text.clone(),
    ))
    .map_err(e)?;
    cx += 160;
    let s = star(9.0);
    let mut outline = s.clone();
    outline.push(s[0]);
    area.draw(
        &(EmptyElement::at((cx, y))
            + Polygon::new(s, rgb(colour).filled())
            + PathElement::new(outline, BLACK.stroke_width(1))),
    )
    .map_err(e)?;
    area.draw(&Text::new("goal", (cx + 12, y - 7), text.clone()))
        .map_err(e)?;
    cx += 56;
    area.draw(&(EmptyElement::at((cx, y)) + Rectangle::new([(-4, -4), (4, 4)], dark.filled())))
        .map_err(e)?;
    area.draw(&Text::new("end", (cx + 10, y - 7), text))
        .map_err(e)?;
    Ok(())
}

fn marker_size(pw: u32, view: &View) -> i32 {
    ((pw as f64 / view.w()) * 0.35).clamp(5.0, 7.0) as i32
}

/// Paper Fig. 2: the Voronoi partition (neighbouring regions in distinct colours, obstacles
/// hatched, region boundaries dark), each robot's trajectory in one iteration, its start,
/// goal (star) and end in its region's colour, robot numbers when there are few, and a legend.
/// `colours[l]` is the palette colour of label `l` (see [`partition_colours`]).
pub fn partition(
    path: &Path,
    grid: &Grid,
    units: &Units,
    labels: &[i32],
    colours: &[[u8; 3]],
    paths: &[PathMark],
    title: &str,
) -> Result<()> {
    font();
    let view = View::full(grid);
    let big = grid.width.max(grid.height) > 200;
    let (pw, ph) = plot_size(&view, if big { 1100 } else { 760 });
    let (w1, h1) = panel_size(pw, ph);
    let legend_h = 30;
    let root = BitMapBackend::new(path, (w1.max(440), h1 + legend_h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (main, legend) = root.split_vertically(h1);
    let sx = view.w() / pw as f64;
    let sy = view.h() / ph as f64;
    let px = |x: f64, y: f64, qx: u32, qy: u32| {
        let i = cell_at(grid, x, y);
        let l = labels[i];
        if l == crate::voronoi::NOBODY {
            return [255, 255, 255];
        }
        if l < 0 {
            return obstacle_pixel(qx, qy);
        }
        // boundary: the pixel to the right or below lies in another region
        let j = cell_at(grid, (x + sx).min(grid.width as f64 - 1e-9), y);
        let k = cell_at(grid, x, (y + sy).min(grid.height as f64 - 1e-9));
        if (labels[j] >= 0 && labels[j] != l) || (labels[k] >= 0 && labels[k] != l) {
            [60, 60, 60]
        } else {
            let c = colours.get(l as usize).copied().unwrap_or([128, 128, 128]);
            mix(c, [255, 255, 255], 0.62)
        }
    };
    let marker = marker_size(pw, &view);
    let numbers = paths.len() <= 16;
    draw_title(&root, path, &format!("{title}{}", units.note(grid)))?;
    map_panel(&main, path, "", units, &view, &px, &mut |chart| {
        draw_paths(chart, path, units, paths, marker, numbers)
    })?;
    path_legend(&legend, path, PALETTE[0], (MARGIN + Y_AREA) as i32, 12)?;
    root.present().map_err(|e| err(path, e))
}
