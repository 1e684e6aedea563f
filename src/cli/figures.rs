//! PNG figures (plotters, bitmap backend, the DejaVu Sans font shipped in `assets/`):
//! the POD map at several moments (paper Fig. 1), the partition with trajectories and goals
//! (Fig. 2), a navigation function with exact contour lines per robot (Figs. 3-6), and the
//! detected fraction over time with T50 and T90.
//!
//! Every map figure has a colour bar with values and units (categorical maps: a legend),
//! obstacles hatched in a neutral grey that is not in the colour map, integer ticks on grids,
//! metres on ROS maps (cells in the caption), and a size from the map's aspect ratio with a
//! readable minimum.

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::navfn::{triangles, NavField, UNREACHED};
use crate::scenario::maps::RosMapInfo;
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
            include_bytes!("../../assets/DejaVuSans.ttf"),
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

/// The viridis colour map (plotters' `ViridisRGB`) at `t` in `[0, 1]` (non-finite: 0).
pub fn viridis(t: f64) -> [u8; 3] {
    use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let c: RGBColor = ViridisRGB.get_color(t as f32);
    [c.0, c.1, c.2]
}

/// Nine well-separated colours (Tableau 10 without its grey, which obstacles use).
pub const PALETTE: [[u8; 3]; 9] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
    [23, 190, 207],
];

/// A colour per robot label (the palette in turn; [`partition_colours`] gives neighbours
/// distinct ones).
pub fn label_colour(i: usize) -> [u8; 3] {
    PALETTE[i % PALETTE.len()]
}

/// A palette index per label `0..n` such that regions that touch (8-neighbourhood) differ
/// where the palette allows: greedy colouring of the partition's adjacency graph, largest
/// degree first.
pub fn partition_colours(labels: &[i32], width: usize, n: usize) -> Vec<usize> {
    let height = labels.len().checked_div(width).unwrap_or(0);
    let mut adj = vec![std::collections::BTreeSet::new(); n];
    for r in 0..height {
        for c in 0..width {
            let a = labels[r * width + c];
            if a < 0 || a as usize >= n {
                continue;
            }
            for (dr, dc) in [(0, 1), (1, -1), (1, 0), (1, 1)] {
                let (rr, cc) = (r as isize + dr, c as isize + dc);
                if rr >= height as isize || cc < 0 || cc >= width as isize {
                    continue;
                }
                let b = labels[rr as usize * width + cc as usize];
                if b >= 0 && b != a && (b as usize) < n {
                    adj[a as usize].insert(b as usize);
                    adj[b as usize].insert(a as usize);
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(adj[i].len()), i));
    let mut colour = vec![usize::MAX; n];
    let mut uses = vec![0usize; PALETTE.len()];
    for &i in &order {
        let mut used = vec![0usize; PALETTE.len()];
        for &j in &adj[i] {
            if colour[j] != usize::MAX {
                used[colour[j]] += 1;
            }
        }
        // of the colours no neighbour has, the one used least so far (so up to nine robots
        // all differ); else the one fewest neighbours use
        colour[i] = (0..PALETTE.len())
            .filter(|&k| used[k] == 0)
            .min_by_key(|&k| (uses[k], k))
            .unwrap_or_else(|| (0..PALETTE.len()).min_by_key(|&k| used[k]).unwrap_or(0));
        uses[colour[i]] += 1;
    }
    colour
}

fn mix(c: [u8; 3], with: [u8; 3], t: f64) -> [u8; 3] {
    let mut o = [0u8; 3];
    for k in 0..3 {
        o[k] = (c[k] as f64 * (1.0 - t) + with[k] as f64 * t).round() as u8;
    }
    o
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Obstacle colours: a neutral light grey, hatched with a darker grey (neither is in viridis).
pub const OBSTACLE_RGB: [u8; 3] = [200, 200, 200];
/// The hatching of obstacles.
pub const HATCH_RGB: [u8; 3] = [140, 140, 140];

/// The obstacle colour at figure pixel `(px, py)` (diagonal hatching).
pub fn obstacle_pixel(px: u32, py: u32) -> [u8; 3] {
    if (px + py) % 7 < 2 {
        HATCH_RGB
    } else {
        OBSTACLE_RGB
    }
}

/// How map figures label their axes.
#[derive(Clone, Debug)]
pub enum Units {
    /// Grid cells: x = column, y = row, row 0 at the top.
    Cells,
    /// Metres of a ROS map (y up), on a grid this many rows high.
    Metres(RosMapInfo, usize),
}

impl Units {
    /// Metres for a scenario with a ROS map, else cells.
    pub fn for_scenario(sc: &crate::Scenario) -> Self {
        match &sc.ros {
            Some(r) => Units::Metres(r.clone(), sc.grid.height),
            None => Units::Cells,
        }
    }
    /// Plot coordinates of grid point `(x, y)` (cells).
    pub fn pt(&self, x: f64, y: f64) -> (f64, f64) {
        match self {
            Units::Cells => (x, y),
            Units::Metres(r, h) => {
                let w = r.to_world(*h, x, y);
                (w[0], w[1])
            }
        }
    }
    fn is_cells(&self) -> bool {
        matches!(self, Units::Cells)
    }
    fn descs(&self) -> (&'static str, &'static str) {
        match self {
            Units::Cells => ("x (column)", "y (row)"),
            Units::Metres(..) => ("x (m)", "y (m)"),
        }
    }
    /// A caption suffix: the cell size for ROS maps.
    pub fn note(&self, grid: &Grid) -> String {
        match self {
            Units::Cells => String::new(),
            Units::Metres(r, _) => format!(
                " ({} x {} cells of {} m)",
                grid.width,
                grid.height,
                tick(r.resolution)
            ),
        }
    }
}

/// A tick label: integers without a decimal point, others with at most three decimals.
pub fn tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 * v.abs().max(1.0) {
        format!("{:.0}", v.round() + 0.0)
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// `v` rounded to `digits` significant digits, written without trailing zeros (`0.99`,
/// `2.5e-5`).
fn significant(v: f64, digits: i32) -> String {
    if v <= 0.0 || !v.is_finite() {
        return tick(v);
    }
    let e = v.log10().floor() as i32;
    if !(-3..4).contains(&e) {
        let m = v / 10f64.powi(e);
        let m = format!("{:.*}", (digits - 1).max(0) as usize, m);
        return format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'));
    }
    let d = (digits - 1 - e).max(0) as usize;
    let s = format!("{v:.d$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The part of the grid a map figure shows (cells).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Left column.
    pub x0: f64,
    /// Top row.
    pub y0: f64,
    /// Right column (exclusive edge).
    pub x1: f64,
    /// Bottom row (exclusive edge).
    pub y1: f64,
}

impl View {
    /// The whole grid.
    pub fn full(grid: &Grid) -> Self {
        View {
            x0: 0.0,
            y0: 0.0,
            x1: grid.width as f64,
            y1: grid.height as f64,
        }
    }
    fn w(&self) -> f64 {
        self.x1 - self.x0
    }
    fn h(&self) -> f64 {
        self.y1 - self.y0
    }
}

/// Plotting-area size in pixels for a view: the long side between 420 and `max` pixels (about
/// 12 pixels a cell on small maps), the short side at least 160 pixels.
pub fn plot_size(view: &View, max: u32) -> (u32, u32) {
    let (w, h) = (view.w().max(1.0), view.h().max(1.0));
    let long = w.max(h);
    let side = (long * 12.0).clamp(420.0, max.max(420) as f64);
    let s = side / long;
    (
        ((w * s).round() as u32).max(160),
        ((h * s).round() as u32).max(160),
    )
}

/// A colour scale: values `lo..hi`, linear or logarithmic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Value at the bottom of the colour map.
    pub lo: f64,
    /// Value at the top.
    pub hi: f64,
    /// Logarithmic (`lo > 0`).
    pub log: bool,
}

/// How to choose the POD maps' colour scale.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScaleMode {
    /// Logarithmic when the panels span more than a decade, else linear.
    #[default]
    Auto,
    /// Linear from 0 to the initial maximum.
    Linear,
    /// Logarithmic.
    Log,
}

impl Scale {
    /// Position of `v` on the colour map, `0..=1`.
    pub fn t(&self, v: f64) -> f64 {
        let t = if self.log {
            (v.max(self.lo).ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
    /// The value at position `t` of the colour map.
    pub fn value(&self, t: f64) -> f64 {
        if self.log {
            (self.lo.ln() + t * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + t * (self.hi - self.lo)
        }
    }
    /// Tick values with labels.
    pub fn ticks(&self) -> Vec<(f64, String)> {
        if self.log {
            let (a, b) = (
                (self.lo.log10() - 1e-9).ceil() as i32,
                (self.hi.log10() + 1e-9).floor() as i32,
            );
            let mut out: Vec<(f64, String)> =
                (a..=b).map(|k| (10f64.powi(k), format!("1e{k}"))).collect();
            if out.len() < 3 {
                for k in a - 1..=b {
                    for m in [2.0, 5.0] {
                        let v = m * 10f64.powi(k);
                        if v >= self.lo && v <= self.hi {
                            out.push((v, format!("{m}e{k}")));
                        }
                    }
                }
            }
            out.sort_by(|x, y| x.0.total_cmp(&y.0));
            // plain decimals where they are short
            for (v, s) in out.iter_mut() {
                if *v >= 1e-3 && *v < 1e4 {
                    *s = tick(*v);
                }
            }
            // the bottom of the bar: lower values take its colour too
            out.retain(|(v, _)| self.t(*v) > 0.06);
            let d = (1 - self.lo.log10().floor() as i32).max(0) as usize;
            let low = format!("{:.*}", d, self.lo);
            let low = if low.contains('.') {
                low.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                low
            };
            out.insert(0, (self.lo, format!("<= {low}")));
            // the top of the bar, when no tick is near it: the map's largest value
            if out.last().is_some_and(|(v, _)| self.t(*v) < 0.94) {
                out.push((self.hi, significant(self.hi, 2)));
            }
            out
        } else {
            let step = nice_step((self.hi - self.lo) / 5.0);
            let mut out = Vec::new();
            let mut v = (self.lo / step).ceil() * step;
            while v <= self.hi + step * 1e-9 {
                out.push((v, tick((v / step).round() * step)));
                v += step;
            }
            out
        }
    }
}

/// The smallest of 1, 2, 2.5, 5 times a power of ten that is at least `raw` (2.5 only below
/// one, so steps of at least one are integers).
pub fn nice_step(raw: f64) -> f64 {
    if raw.is_nan() || raw <= 0.0 || !raw.is_finite() {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 2.5, 5.0, 10.0] {
        if m == 2.5 && mag >= 1.0 {
            continue;
        }
        if m * mag >= raw * (1.0 - 1e-9) {
            return m * mag;
        }
    }
    10.0 * mag
}

/// The POD maps' scale: top = the first map's maximum; logarithmic (`mode` Log, or Auto when
/// the last map's median free cell is below a tenth of it) down to the smallest positive value
/// shown, at most three decades below the top (lower values take the darkest colour).
pub fn pod_scale(maps: &[&[f32]], blocked: &[bool], mode: ScaleMode) -> Scale {
    let free = |m: &&[f32]| {
        m.iter()
            .zip(blocked)
            .filter(|(_, &b)| !b)
            .map(|(&v, _)| v as f64)
            .collect::<Vec<f64>>()
    };
    let hi = maps
        .first()
        .map(|m| free(m).into_iter().fold(0.0, f64::max))
        .unwrap_or(0.0)
        .max(f64::MIN_POSITIVE);
    // the last map's median free cell: a map that is mostly searched reads as uniformly dark
    // on a linear scale
    let last_median = maps
        .last()
        .map(|m| {
            let mut v = free(m);
            v.sort_by(|a, b| a.total_cmp(b));
            v.get(v.len() / 2).copied().unwrap_or(hi)
        })
        .unwrap_or(hi);
    let log = match mode {
        ScaleMode::Linear => false,
        ScaleMode::Log => true,
        ScaleMode::Auto => last_median < hi / 10.0,
    };
    if !log {
        return Scale {
            lo: 0.0,
            hi,
            log: false,
        };
    }
    let min_pos = maps
        .iter()
        .flat_map(free)
        .filter(|&v| v > 0.0)
        .fold(f64::INFINITY, f64::min);
    let lo = if min_pos.is_finite() {
        min_pos.max(hi * 1e-3)
    } else {
        hi * 1e-3
    };
    Scale {
        lo: lo.min(hi * 0.5),
        hi,
        log: true,
    }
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
    let tris = field_triangles(field);
    let mut levels = Vec::new();
    let mut l = step;
    while l < fmax {
        levels.push(l);
        l += step;
    }
    let contours: Vec<(f64, Vec<Segment>)> = levels
        .iter()
        .map(|&l| (l, contour_segments(tris.iter().copied(), l)))
        .collect();
    let marker = marker_size(pw, &view);
    draw_title(&root, path, &format!("{title}{}", units.note(grid)))?;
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
    let on_ray = |dir: [f64; 2], segs: &[Segment]| -> Option<[f64; 2]> {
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
    };
    let dir = (0..8)
        .map(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4 + 0.3;
            [a.cos(), a.sin()]
        })
        .max_by_key(|d| {
            let hits = contours
                .iter()
                .filter(|(_, s)| on_ray(*d, s).is_some())
                .count() as i64;
            let near_path = (d[0] * to_start[0] + d[1] * to_start[1]) > 0.6;
            hits * 2 - if near_path { 1000 } else { 0 }
        })
        .unwrap_or([1.0, 0.0]);
    let label_every = if levels.len() > 10 { 2 } else { 1 };
    map_panel(&main, path, "", units, &view, &px, &mut |chart| {
        let e = |e| err(path, e);
        for (_, segs) in &contours {
            chart
                .draw_series(segs.iter().map(|s| {
                    PathElement::new(
                        vec![units.pt(s[0][0], s[0][1]), units.pt(s[1][0], s[1][1])],
                        RGBColor(25, 25, 25).stroke_width(1),
                    )
                }))
                .map_err(e)?;
        }
        draw_paths(
            chart,
            path,
            units,
            std::slice::from_ref(mark),
            marker,
            false,
        )?;
        for (k, (l, segs)) in contours.iter().enumerate() {
            if (k + 1) % label_every != 0 {
                continue;
            }
            let best = on_ray(dir, segs);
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
    })?;
    colour_bar(
        &bar,
        path,
        &scale,
        &if ph >= 360 {
            format!(
                "f: path length to the goal (cells); contours every {}",
                tick(step)
            )
        } else if ph >= 220 {
            format!("f (cells); contours every {}", tick(step))
        } else {
            "f (cells)".to_string()
        },
        ph,
    )?;
    path_legend(&legend, path, mark.colour, (MARGIN + Y_AREA) as i32, 12)?;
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

/// The first time the curve (starting at `(0, 0)`, linear between points) reaches `level`.
pub fn time_to(points: &[FractionPoint], level: f64) -> Option<f64> {
    let mut prev = FractionPoint {
        time: 0.0,
        fraction: 0.0,
    };
    for &p in points {
        if p.fraction >= level {
            if p.fraction == prev.fraction {
                return Some(p.time);
            }
            let t = (level - prev.fraction) / (p.fraction - prev.fraction);
            return Some(prev.time + t.clamp(0.0, 1.0) * (p.time - prev.time));
        }
        prev = p;
    }
    None
}

/// The detected fraction `1 - mass / initial mass` against physical time (the sum of the
/// iterations' durations), a dot at the end of each iteration (every iteration up to 100,
/// else about 100 of them), T50 and T90 marked, and a dashed vertical line, labelled, where a
/// robot failed.
pub fn detected_fraction(
    path: &Path,
    points: &[FractionPoint],
    failures: &[(f64, u32)],
    title: &str,
) -> Result<()> {
    font();
    let root = BitMapBackend::new(path, (780, 470)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let e = |e| err(path, e);
    let t_end = points.last().map(|p| p.time).unwrap_or(0.0).max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 17))
        .margin(14)
        .margin_right(24)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(0f64..t_end * 1.02, 0f64..1.02f64)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("search time (cells / u_max); dots = ends of iterations")
        .y_desc("detected fraction of the POD mass")
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| format!("{:.0}%", v * 100.0))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(e)?;
    let blue = RGBColor(31, 119, 180);
    let curve = std::iter::once((0.0, 0.0)).chain(points.iter().map(|p| (p.time, p.fraction)));
    chart
        .draw_series(LineSeries::new(curve, blue.stroke_width(2)))
        .map_err(e)?
        .label("detected fraction")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(2)));
    let every = points.len().div_ceil(100).max(1);
    chart
        .draw_series(
            points
                .iter()
                .enumerate()
                .filter(|(k, _)| (k + 1) % every == 0)
                .map(|(_, p)| Circle::new((p.time, p.fraction), 2, blue.filled())),
        )
        .map_err(e)?;
    let grey = RGBColor(90, 90, 90).stroke_width(1);
    let mut missing = Vec::new();
    for (level, name) in [(0.5, "T50"), (0.9, "T90")] {
        if time_to(points, level).is_none() {
            missing.push(format!("{name} not reached"));
        }
        if let Some(t) = time_to(points, level) {
            chart
                .draw_series(dashed((0.0, level), (t, level), 24, grey))
                .map_err(e)?;
            chart
                .draw_series(dashed((t, 0.0), (t, level), 24, grey))
                .map_err(e)?;
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((t, level))
                        + Circle::new((0, 0), 4, BLACK.filled())
                        + Text::new(
                            format!("{name} = {}", tick((t * 10.0).round() / 10.0)),
                            (6, 4),
                            ("sans-serif", 13).into_font().color(&BLACK),
                        ),
                ))
                .map_err(e)?;
        }
    }
    if !missing.is_empty() {
        chart
            .draw_series(std::iter::once(Text::new(
                format!(
                    "{} ({:.1}% at the end)",
                    missing.join(", "),
                    points.last().map(|p| p.fraction * 100.0).unwrap_or(0.0)
                ),
                (t_end * 0.02, 0.97),
                ("sans-serif", 13).into_font().color(&BLACK),
            )))
            .map_err(e)?;
    }
    let red = RGBColor(200, 30, 30);
    for (k, &(t, robot)) in failures.iter().enumerate() {
        let s = chart
            .draw_series(dashed((t, 0.0), (t, 1.02), 20, red.stroke_width(2)))
            .map_err(e)?;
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
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

/// `n` dashes from `a` to `b`.
fn dashed(
    a: (f64, f64),
    b: (f64, f64),
    n: usize,
    style: ShapeStyle,
) -> impl Iterator<Item = PathElement<(f64, f64)>> {
    (0..n).map(move |d| {
        let s0 = d as f64 / n as f64;
        let s1 = s0 + 0.5 / n as f64;
        PathElement::new(
            vec![
                (a.0 + (b.0 - a.0) * s0, a.1 + (b.1 - a.1) * s0),
                (a.0 + (b.0 - a.0) * s1, a.1 + (b.1 - a.1) * s1),
            ],
            style,
        )
    })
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
            // whole decades, so that every decade is labelled
            (10f64.powf((y0 * 0.9).log10().floor())..10f64.powf((y1 * 1.1).log10().ceil()))
                .log_scale(),
        )
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(xdesc)
        .y_desc(ydesc)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .x_labels(10)
        .y_labels(10)
        .light_line_style(WHITE)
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
        // each point's value beside it, so that it reads without the grid
        chart
            .draw_series(s.iter().map(|&(x, y)| {
                let label = if y >= 10.0 {
                    format!("{y:.0}")
                } else {
                    format!("{y:.1}")
                };
                Text::new(
                    label,
                    (x * 1.1, y * 0.97),
                    ("sans-serif", 11).into_font().color(&c),
                )
            }))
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
