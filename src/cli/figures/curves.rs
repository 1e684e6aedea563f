//! Line charts: the detected fraction over search time (with T50 and T90 and the robots'
//! failures marked) and the log-log benchmark chart.

use super::{err, font, tick, Chart};
use crate::error::Result;
use plotters::prelude::*;
use std::path::Path;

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
        .y_desc("POS: detected fraction of the probability of containment")
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| format!("{:.0}%", v * 100.0))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(e)?;
    draw_fraction(&mut chart, path, points)?;
    mark_levels(&mut chart, path, points, t_end)?;
    mark_failures(&mut chart, path, failures)?;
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

/// The curve from `(0, 0)` through `points`, with a dot at the end of each iteration (about
/// 100 dots at most).
fn draw_fraction<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    path: &Path,
    points: &[FractionPoint],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e| err(path, e);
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
    Ok(())
}

/// T50 and T90: dashed lines to the point where the curve reaches each and its value; the
/// levels not reached said so in the top left corner (the chart's time axis ends at `t_end`).
fn mark_levels<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    path: &Path,
    points: &[FractionPoint],
    t_end: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e| err(path, e);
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
                            // above and left of the point near the right edge (not cut off)
                            if t > 0.8 * t_end { (-84, -18) } else { (6, 4) },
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
    Ok(())
}

/// A red dashed vertical line at each failure `(time, robot)`, labelled, and one legend entry.
fn mark_failures<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    path: &Path,
    failures: &[(f64, u32)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e| err(path, e);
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
    Ok(())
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
