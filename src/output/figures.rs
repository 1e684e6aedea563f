//! PNG figures (plotters, bitmap backend, the DejaVu Sans font shipped in `assets/`):
//! the POD map before and after (paper Fig. 1), the partition with trajectories and goals
//! (Fig. 2), a navigation function with contour lines per robot (Figs. 3-6), and the detected
//! fraction over the iterations.

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::navfn::NavField;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../assets/DejaVuSans.ttf"),
        );
    });
}

fn err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::format(path, format!("drawing the figure failed: {e}"))
}

/// Viridis-like colour for `t` in `[0, 1]`.
pub fn viridis(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 6] = [
        [68.0, 1.0, 84.0],
        [65.0, 68.0, 135.0],
        [42.0, 120.0, 142.0],
        [34.0, 168.0, 132.0],
        [122.0, 209.0, 81.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let mut out = [0u8; 3];
    for k in 0..3 {
        out[k] = (STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f).round() as u8;
    }
    out
}

/// A distinct colour per robot label.
pub fn label_colour(i: usize) -> [u8; 3] {
    let h = (i as f64 * 0.618_033_988_75).fract();
    let hsl = HSLColor(h, 0.55, 0.72);
    let c = hsl.to_rgba();
    [c.0, c.1, c.2]
}

const OBSTACLE_RGB: [u8; 3] = [40, 40, 40];

/// Draws one panel: a grid image coloured by `pixel(row, col)` with axes, then `overlay`.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    w: usize,
    h: usize,
    pixel: &dyn Fn(f64, f64) -> [u8; 3],
    overlay: &mut dyn FnMut(
        &mut ChartContext<
            DB,
            Cartesian2d<
                plotters::coord::types::RangedCoordf64,
                plotters::coord::types::RangedCoordf64,
            >,
        >,
    ) -> Result<()>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(0f64..w as f64, h as f64..0f64)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (column)")
        .y_desc("y (row)")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| err(path, e))?;
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let mut buf = vec![0u8; (pw * ph * 3) as usize];
    for py in 0..ph {
        for px in 0..pw {
            let x = (px as f64 + 0.5) / pw as f64 * w as f64;
            let y = (py as f64 + 0.5) / ph as f64 * h as f64;
            let c = pixel(x, y);
            let o = ((py * pw + px) * 3) as usize;
            buf[o..o + 3].copy_from_slice(&c);
        }
    }
    if let Some(bm) = BitMapElement::with_owned_buffer((0.0, 0.0), (pw, ph), buf) {
        chart
            .draw_series(std::iter::once(bm))
            .map_err(|e| err(path, e))?;
    }
    overlay(&mut chart)
}

fn size_for(w: usize, h: usize, target: u32) -> (u32, u32) {
    let s = target as f64 / w.max(h) as f64;
    (
        ((w as f64 * s) as u32 + 60).max(200),
        ((h as f64 * s) as u32 + 60).max(200),
    )
}

fn cell_at(grid: &Grid, x: f64, y: f64) -> usize {
    let c = (x as usize).min(grid.width - 1);
    let r = (y as usize).min(grid.height - 1);
    r * grid.width + c
}

/// Paper Fig. 1: the POD map at several moments (initial first), side by side on one colour
/// scale (the initial map's maximum).
pub fn pod_panels(path: &Path, grid: &Grid, panels: &[(&[f32], String)]) -> Result<()> {
    font();
    let (pw, ph) = size_for(grid.width, grid.height, 520);
    let n = panels.len().max(1);
    let root = BitMapBackend::new(path, (pw * n as u32, ph)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let max = panels
        .first()
        .map(|p| p.0.iter().cloned().fold(0f32, f32::max))
        .unwrap_or(0.0)
        .max(f32::MIN_POSITIVE) as f64;
    let areas = root.split_evenly((1, n));
    for (area, (data, title)) in areas.iter().zip(panels) {
        let px = |x: f64, y: f64| {
            let i = cell_at(grid, x, y);
            if grid.blocked[i] {
                OBSTACLE_RGB
            } else {
                viridis(data[i] as f64 / max)
            }
        };
        panel(area, path, title, grid.width, grid.height, &px, &mut |_| {
            Ok(())
        })?;
    }
    root.present().map_err(|e| err(path, e))
}

/// One robot's path for a figure.
pub struct PathMark<'a> {
    /// Robot id.
    pub id: u32,
    /// Positions, start first.
    pub points: &'a [[f64; 2]],
    /// Goal vertex, if any.
    pub goal: Option<[f64; 2]>,
}

fn draw_paths<DB: DrawingBackend>(
    chart: &mut ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    path: &Path,
    paths: &[PathMark],
    marker: u32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for p in paths {
        chart
            .draw_series(LineSeries::new(
                p.points.iter().map(|q| (q[0], q[1])),
                ShapeStyle::from(&BLUE).stroke_width(2),
            ))
            .map_err(|e| err(path, e))?;
        if let Some(s) = p.points.first() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (s[0], s[1]),
                    marker,
                    ShapeStyle::from(&GREEN).filled(),
                )))
                .map_err(|e| err(path, e))?;
        }
        if let Some(g) = p.goal {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (g[0], g[1]),
                    marker + 1,
                    ShapeStyle::from(&RED).stroke_width(2),
                )))
                .map_err(|e| err(path, e))?;
        }
    }
    Ok(())
}

/// Paper Fig. 2: the Voronoi partition (one colour per robot, obstacles dark, cell boundaries
/// black), each robot's trajectory in one iteration (blue), start (green) and goal (red cross).
pub fn partition(
    path: &Path,
    grid: &Grid,
    labels: &[i32],
    paths: &[PathMark],
    title: &str,
) -> Result<()> {
    font();
    let (pw, ph) = size_for(grid.width, grid.height, 760);
    let root = BitMapBackend::new(path, (pw, ph)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let px_per_cell = (pw as f64 / grid.width as f64).max(1e-9);
    let edge = (1.0 / px_per_cell).max(0.02);
    let px = |x: f64, y: f64| {
        let i = cell_at(grid, x, y);
        let l = labels[i];
        if l < 0 {
            return OBSTACLE_RGB;
        }
        // boundary: a neighbouring cell (within one pixel) with another label
        let j = cell_at(grid, (x + edge).min(grid.width as f64 - 1e-9), y);
        let k = cell_at(grid, x, (y + edge).min(grid.height as f64 - 1e-9));
        if (labels[j] >= 0 && labels[j] != l) || (labels[k] >= 0 && labels[k] != l) {
            [0, 0, 0]
        } else {
            label_colour(l as usize)
        }
    };
    let marker = (px_per_cell * 0.4).clamp(3.0, 6.0) as u32;
    panel(
        &root,
        path,
        title,
        grid.width,
        grid.height,
        &px,
        &mut |chart| draw_paths(chart, path, paths, marker),
    )?;
    root.present().map_err(|e| err(path, e))
}

/// Paper Figs. 3-6: one robot's navigation function over its `D_i` (colour, with contour lines
/// every `step` units), other cells pale, obstacles dark, its trajectory, start and goal.
pub fn navigation_function(
    path: &Path,
    grid: &Grid,
    field: &NavField,
    mark: &PathMark,
    title: &str,
) -> Result<()> {
    font();
    let (pw, ph) = size_for(grid.width, grid.height, 640);
    let root = BitMapBackend::new(path, (pw, ph)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let fmax = field
        .dist
        .iter()
        .filter(|&&d| d != crate::navfn::UNREACHED)
        .max()
        .copied()
        .unwrap_or(1)
        .max(1) as f64;
    let step = (fmax / 15.0).ceil().max(1.0);
    let px_per_cell = pw as f64 / grid.width as f64;
    let d = (0.8 / px_per_cell).max(0.01);
    let px = |x: f64, y: f64| {
        let i = cell_at(grid, x, y);
        if grid.blocked[i] {
            return OBSTACLE_RGB;
        }
        match field.interpolate(x, y) {
            Some(f) => {
                let band = (f / step).floor();
                let bx = field.interpolate(x + d, y).map(|g| (g / step).floor());
                let by = field.interpolate(x, y + d).map(|g| (g / step).floor());
                if bx.is_some_and(|b| b != band) || by.is_some_and(|b| b != band) {
                    [20, 20, 20]
                } else {
                    viridis(f / fmax)
                }
            }
            None => [235, 235, 235],
        }
    };
    let marker = (px_per_cell * 0.4).clamp(3.0, 6.0) as u32;
    panel(
        &root,
        path,
        title,
        grid.width,
        grid.height,
        &px,
        &mut |chart| draw_paths(chart, path, std::slice::from_ref(mark), marker),
    )?;
    root.present().map_err(|e| err(path, e))
}

/// One point of the detected-fraction curve: the time at the end of an iteration and the
/// fraction detected by then.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FractionPoint {
    /// Cumulative search time at the end of the iteration.
    pub time: f64,
    /// `1 - mass / initial mass` after the iteration.
    pub fraction: f64,
}

/// The detected fraction `1 - mass / initial mass` against physical time (the sum of the
/// iterations' durations), a dot at the end of each iteration (every iteration up to 100,
/// else about 100 of them), and a dashed vertical line, labelled, where a robot failed.
pub fn detected_fraction(
    path: &Path,
    points: &[FractionPoint],
    failures: &[(f64, u32)],
    title: &str,
) -> Result<()> {
    font();
    let root = BitMapBackend::new(path, (760, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let t_end = points.last().map(|p| p.time).unwrap_or(0.0).max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..t_end * 1.02, 0f64..1.02f64)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("time (control-law time units: cells / u_max); dots = iterations")
        .y_desc("detected fraction of POD mass")
        .y_label_formatter(&|v| format!("{:.0}%", v * 100.0))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| err(path, e))?;
    let curve = std::iter::once((0.0, 0.0)).chain(points.iter().map(|p| (p.time, p.fraction)));
    chart
        .draw_series(LineSeries::new(
            curve,
            ShapeStyle::from(&BLUE).stroke_width(2),
        ))
        .map_err(|e| err(path, e))?
        .label("detected fraction")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE.stroke_width(2)));
    let every = points.len().div_ceil(100).max(1);
    chart
        .draw_series(
            points
                .iter()
                .enumerate()
                .filter(|(k, _)| (k + 1) % every == 0)
                .map(|(_, p)| Circle::new((p.time, p.fraction), 2, BLUE.filled())),
        )
        .map_err(|e| err(path, e))?;
    let red = RGBColor(200, 30, 30);
    for (k, &(t, robot)) in failures.iter().enumerate() {
        let dashes = (0..20).map(|d| {
            let y0 = d as f64 / 20.0 * 1.02;
            PathElement::new(vec![(t, y0), (t, y0 + 0.025)], red.stroke_width(2))
        });
        let s = chart.draw_series(dashes).map_err(|e| err(path, e))?;
        if k == 0 {
            s.label("robot failure")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], red));
        }
        chart
            .draw_series(std::iter::once(Text::new(
                format!("robot {robot} fails"),
                (t, 0.06 + 0.05 * (k % 4) as f64),
                ("sans-serif", 12).into_font().color(&red),
            )))
            .map_err(|e| err(path, e))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

/// A simple line chart of several named series `(x, y)` with log-log axes, for benchmarks.
pub fn loglog(
    path: &Path,
    title: &str,
    xdesc: &str,
    ydesc: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    font();
    let root = BitMapBackend::new(path, (720, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let pts = series.iter().flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return Ok(());
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (x0 * 0.8..x1 * 1.25).log_scale(),
            (y0 * 0.7..y1 * 1.4).log_scale(),
        )
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(xdesc)
        .y_desc(ydesc)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| err(path, e))?;
    for (k, (name, s)) in series.iter().enumerate() {
        let c = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(
                s.iter().copied(),
                ShapeStyle::from(&c).stroke_width(2),
            ))
            .map_err(|e| err(path, e))?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
        chart
            .draw_series(
                s.iter()
                    .map(|&p| Circle::new(p, 3, ShapeStyle::from(&c).filled())),
            )
            .map_err(|e| err(path, e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}
