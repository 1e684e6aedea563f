//! The look shared by every figure: the colour maps (viridis for values, a palette for
//! regions, hatched grey for obstacles), the axis units (cells, or metres on ROS maps), tick
//! labels, the part of the grid a figure shows and its pixel size, and the POD colour scale
//! (linear or logarithmic, chosen from the maps).

use crate::grid::Grid;
use crate::scenario::maps::RosMapInfo;
use plotters::prelude::*;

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

/// `c` blended with `with` by `t` (0: `c`, 1: `with`).
pub(super) fn mix(c: [u8; 3], with: [u8; 3], t: f64) -> [u8; 3] {
    let mut o = [0u8; 3];
    for k in 0..3 {
        o[k] = (c[k] as f64 * (1.0 - t) + with[k] as f64 * t).round() as u8;
    }
    o
}

/// `c` as a plotters colour.
pub(super) fn rgb(c: [u8; 3]) -> RGBColor {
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
    /// Whether the axes count cells.
    pub(super) fn is_cells(&self) -> bool {
        matches!(self, Units::Cells)
    }
    /// The axis descriptions `(x, y)`.
    pub(super) fn descs(&self) -> (&'static str, &'static str) {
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
    /// Width in cells.
    pub(super) fn w(&self) -> f64 {
        self.x1 - self.x0
    }
    /// Height in cells.
    pub(super) fn h(&self) -> f64 {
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
