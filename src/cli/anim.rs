//! `search.gif`: an animation of the run. Each frame shows the POD map (on the colour scale of
//! Fig. 1, chosen when the run ends), the partition's boundaries, the robots with short trails,
//! and the iteration and detected fraction in a header.
//!
//! Frames are captured during the run at a fixed pixel size (the map down- or up-sampled to
//! about 400 pixels on its long side) as 16-bit codes per pixel: the POD value on a log
//! encoding, or an overlay (obstacle, boundary, trail, robot). When the run ends the codes go
//! through one lookup table to a fixed 256-colour palette (a viridis ramp, greys and the
//! overlay colours), so encoding needs no per-frame quantisation.

use super::figures::{viridis, Scale, HATCH_RGB, OBSTACLE_RGB};
use crate::error::{Error, Result};
use crate::grid::Grid;
use plotters::prelude::*;
use std::collections::{HashMap, VecDeque};
use std::path::Path;

const RAMP: usize = 200;
const I_OBST: u8 = 200;
const I_HATCH: u8 = 201;
const I_BOUND: u8 = 202;
const I_ROBOT: u8 = 203;
const I_TRAIL: u8 = 204;
/// Transparent: the pixel is as in the previous frame (frames after the first only encode what
/// changed, which LZW then packs into long runs).
const I_SAME: u8 = 205;
const I_GREY0: u8 = 208; // 208..=255: 48 greys, black to white (text, background)

const C_OBST: u16 = u16::MAX;
const C_HATCH: u16 = u16::MAX - 1;
const C_BOUND: u16 = u16::MAX - 2;
const C_ROBOT: u16 = u16::MAX - 3;
const C_TRAIL: u16 = u16::MAX - 4;
const C_BLACK: u16 = u16::MAX - 5;
const C_POD_MAX: u16 = 65000;
/// Decades the POD codes cover below the first map's maximum.
const DECADES: f64 = 7.0;

/// Header height in pixels.
pub const HEADER: u32 = 22;

/// The iterations after which a frame is captured (0 = the initial map): every `stride`-th
/// iteration and the last, `stride` chosen so that there are at most `max_frames` frames.
pub fn frame_iterations(iterations: usize, max_frames: usize) -> Vec<usize> {
    let max_frames = max_frames.max(2);
    let stride = iterations.div_ceil(max_frames - 1).max(1);
    let mut v: Vec<usize> = (0..=iterations).step_by(stride).collect();
    if *v.last().unwrap_or(&0) != iterations {
        v.push(iterations);
    }
    v
}

/// The animation being recorded.
pub struct Animation {
    width: usize,
    height: usize,
    /// Frame size (map part).
    fw: u32,
    fh: u32,
    /// Cell per pixel of the map part.
    cell: Vec<u32>,
    hi: f64,
    frames: Vec<(Vec<u16>, String)>,
    trails: HashMap<u32, VecDeque<Vec<[f64; 2]>>>,
    trail_len: usize,
    sx: f64,
    sy: f64,
}

impl Animation {
    /// Starts an animation of `grid` whose POD values are scaled to `initial_max` (the first
    /// map's maximum); the map part is about `long_side` pixels on its long side (at least 120
    /// pixels on the short one).
    pub fn new(grid: &Grid, initial_max: f64, long_side: u32) -> Self {
        let (w, h) = (grid.width as f64, grid.height as f64);
        let s = long_side as f64 / w.max(h);
        let fw = ((w * s).round() as u32).max(120);
        let fh = ((h * s).round() as u32).max(120);
        let (sx, sy) = (w / fw as f64, h / fh as f64);
        let mut cell = Vec::with_capacity((fw * fh) as usize);
        for py in 0..fh {
            let r = (((py as f64 + 0.5) * sy) as usize).min(grid.height - 1);
            for px in 0..fw {
                let c = (((px as f64 + 0.5) * sx) as usize).min(grid.width - 1);
                cell.push((r * grid.width + c) as u32);
            }
        }
        Animation {
            width: grid.width,
            height: grid.height,
            fw,
            fh,
            cell,
            hi: initial_max.max(f64::MIN_POSITIVE),
            frames: Vec::new(),
            trails: HashMap::new(),
            trail_len: 3,
            sx,
            sy,
        }
    }

    /// The GIF's size in pixels (the map part plus the header).
    pub fn size(&self) -> (u32, u32) {
        (self.fw, self.fh + HEADER)
    }

    /// Frames captured so far.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// Adds the tracks of the iteration just run to the robots' trails (call every iteration,
    /// captured or not).
    pub fn push_tracks(&mut self, tracks: &[(u32, &[[f64; 2]])]) {
        for (id, t) in tracks {
            let q = self.trails.entry(*id).or_default();
            q.push_back(t.to_vec());
            while q.len() > self.trail_len {
                q.pop_front();
            }
        }
        let ids: Vec<u32> = tracks.iter().map(|t| t.0).collect();
        self.trails.retain(|id, _| ids.contains(id));
    }

    fn code(&self, v: f32) -> u16 {
        if v <= 0.0 {
            return 0;
        }
        let t = ((v as f64 / self.hi).ln() / (10f64.ln() * DECADES) + 1.0).clamp(0.0, 1.0);
        1 + (t * (C_POD_MAX - 1) as f64).round() as u16
    }

    fn decode(&self, c: u16) -> f64 {
        if c == 0 {
            return 0.0;
        }
        let t = (c - 1) as f64 / (C_POD_MAX - 1) as f64;
        self.hi * 10f64.powf((t - 1.0) * DECADES)
    }

    /// Captures a frame: the POD map, the partition `labels`, the robots at `robots` with
    /// their trails, and a header `text`.
    pub fn capture(
        &mut self,
        grid: &Grid,
        pod: &[f32],
        labels: &[i32],
        robots: &[[f64; 2]],
        text: String,
    ) {
        let (fw, fh) = (self.fw as usize, self.fh as usize);
        let mut px = vec![0u16; fw * fh];
        for y in 0..fh {
            for x in 0..fw {
                let k = y * fw + x;
                let i = self.cell[k] as usize;
                px[k] = if grid.blocked[i] {
                    if (x + y) % 7 < 2 {
                        C_HATCH
                    } else {
                        C_OBST
                    }
                } else {
                    let l = labels[i];
                    let right = (x + 1 < fw).then(|| labels[self.cell[k + 1] as usize]);
                    let below = (y + 1 < fh).then(|| labels[self.cell[k + fw] as usize]);
                    if [right, below].iter().flatten().any(|&m| m >= 0 && m != l) {
                        C_BOUND
                    } else {
                        self.code(pod[i])
                    }
                };
            }
        }
        let to_px = |p: [f64; 2]| (p[0] / self.sx, p[1] / self.sy);
        for q in self.trails.values() {
            for t in q {
                for s in t.windows(2) {
                    line(&mut px, fw, fh, to_px(s[0]), to_px(s[1]), C_TRAIL);
                }
            }
        }
        let r = if self.fw.max(self.fh) as usize > 2 * self.width.max(self.height) {
            4.0
        } else {
            3.0
        };
        for &p in robots {
            let (cx, cy) = to_px(p);
            disc(&mut px, fw, fh, cx, cy, r + 1.2, C_BLACK);
            disc(&mut px, fw, fh, cx, cy, r, C_ROBOT);
        }
        self.frames.push((px, text));
    }

    /// The 256-colour palette (RGB triples).
    pub fn palette() -> Vec<u8> {
        let mut p = Vec::with_capacity(768);
        for i in 0..RAMP {
            p.extend(viridis(i as f64 / (RAMP - 1) as f64));
        }
        p.extend(OBSTACLE_RGB);
        p.extend(HATCH_RGB);
        p.extend([255, 255, 255]); // boundaries
        p.extend([230, 25, 60]); // robots
        p.extend([230, 25, 60]); // trails
        for _ in I_SAME as usize..I_GREY0 as usize {
            p.extend([0, 0, 0]);
        }
        for g in 0..48 {
            let v = (g as f64 / 47.0 * 255.0).round() as u8;
            p.extend([v, v, v]);
        }
        p
    }

    /// Writes the GIF with the colour `scale` (Fig. 1's), `delay` hundredths of a second per
    /// frame and the last frame held two seconds.
    pub fn write(&self, path: &Path, scale: &Scale, delay: u16) -> Result<()> {
        let gif_err = |e: gif::EncodingError| Error::format(path, format!("writing the GIF: {e}"));
        // codes to palette indices
        let mut lut = vec![0u8; 65536];
        for (c, slot) in lut.iter_mut().enumerate().take(C_POD_MAX as usize + 1) {
            let t = scale.t(self.decode(c as u16));
            *slot = (t * (RAMP - 1) as f64).round() as u8;
        }
        lut[C_OBST as usize] = I_OBST;
        lut[C_HATCH as usize] = I_HATCH;
        lut[C_BOUND as usize] = I_BOUND;
        lut[C_ROBOT as usize] = I_ROBOT;
        lut[C_TRAIL as usize] = I_TRAIL;
        lut[C_BLACK as usize] = I_GREY0;
        let (w, h) = self.size();
        let f = super::create_file(path)?;
        let mut enc = gif::Encoder::new(
            std::io::BufWriter::new(f),
            w as u16,
            h as u16,
            &Self::palette(),
        )
        .map_err(gif_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        let n = self.frames.len();
        let mut prev: Vec<u8> = Vec::new();
        for (k, (px, text)) in self.frames.iter().enumerate() {
            let mut buf = header(path, w, text)?;
            buf.extend(px.iter().map(|&c| lut[c as usize]));
            let data = if prev.is_empty() {
                buf.clone()
            } else {
                buf.iter()
                    .zip(&prev)
                    .map(|(&a, &b)| if a == b { I_SAME } else { a })
                    .collect()
            };
            let frame = gif::Frame {
                width: w as u16,
                height: h as u16,
                buffer: std::borrow::Cow::Owned(data),
                delay: if k + 1 == n { 200 } else { delay },
                dispose: gif::DisposalMethod::Keep,
                transparent: (k > 0).then_some(I_SAME),
                ..gif::Frame::default()
            };
            enc.write_frame(&frame).map_err(gif_err)?;
            prev = buf;
        }
        Ok(())
    }

    /// Grid size this animation was made for.
    pub fn grid_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
}

/// The header rows (palette indices): `text` in black on white.
fn header(path: &Path, w: u32, text: &str) -> Result<Vec<u8>> {
    let mut rgb = vec![255u8; (w * HEADER * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, HEADER)).into_drawing_area();
        super::figures::register_font();
        let size = if w < 260 { 11 } else { 14 };
        let font = ("sans-serif", size).into_font().color(&BLACK);
        let fits = |t: &str| {
            root.estimate_text_size(t, &font)
                .map(|s| s.0 + 8 <= w)
                .unwrap_or(true)
        };
        // narrow frames drop the scenario's name (the text before the first double space)
        let text = match text.split_once("  ") {
            Some((_, rest)) if !fits(text) => rest,
            _ => text,
        };
        root.draw(&Text::new(
            text.to_string(),
            (4, 4),
            ("sans-serif", size).into_font().color(&BLACK),
        ))
        .map_err(|e| Error::format(path, format!("drawing the GIF header: {e}")))?;
        root.present()
            .map_err(|e| Error::format(path, format!("drawing the GIF header: {e}")))?;
    }
    Ok(rgb
        .chunks(3)
        .map(|c| {
            let l = (c[0] as u32 + c[1] as u32 + c[2] as u32) / 3;
            I_GREY0 + ((l * 47 + 127) / 255) as u8
        })
        .collect())
}

fn put(px: &mut [u16], w: usize, h: usize, x: i64, y: i64, c: u16) {
    if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
        px[y as usize * w + x as usize] = c;
    }
}

fn line(px: &mut [u16], w: usize, h: usize, a: (f64, f64), b: (f64, f64), c: u16) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        put(px, w, h, x.floor() as i64, y.floor() as i64, c);
    }
}

fn disc(px: &mut [u16], w: usize, h: usize, cx: f64, cy: f64, r: f64, c: u16) {
    let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
    let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
            if dx * dx + dy * dy <= r * r {
                put(px, w, h, x, y, c);
            }
        }
    }
}
