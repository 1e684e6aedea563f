//! Occupancy-grid readers: MovingAI `.map` files and ROS `map_server` `.yaml` + image pairs.

use super::input::{num as fmt_num, quote, read_input, text, InputKind};
use crate::error::{Error, Result};
use crate::grid::{Grid, MAX_SIDE};
use std::path::{Path, PathBuf};

/// Where a ROS map's cells are in the world.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RosMapInfo {
    /// Metres per cell.
    pub resolution: f64,
    /// World pose `(x, y, yaw)` of the lower-left corner of the image.
    pub origin: [f64; 3],
}

impl RosMapInfo {
    /// World coordinates `(x, y)` in metres of grid point `(gx, gy)` (cells, y down) on a grid
    /// `height` rows high: `x = origin.x + gx * res`, `y = origin.y + (height - gy) * res`
    /// (the image's first row is the top of the map; `yaw` is taken as zero, as map_server
    /// does for the occupancy grid).
    pub fn to_world(&self, height: usize, gx: f64, gy: f64) -> [f64; 2] {
        [
            self.origin[0] + gx * self.resolution,
            self.origin[1] + (height as f64 - gy) * self.resolution,
        ]
    }
    /// The inverse of [`RosMapInfo::to_world`].
    pub fn to_grid(&self, height: usize, x: f64, y: f64) -> [f64; 2] {
        [
            (x - self.origin[0]) / self.resolution,
            height as f64 - (y - self.origin[1]) / self.resolution,
        ]
    }
}

fn check_size(path: &Path, w: usize, h: usize) -> Result<()> {
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(Error::format(
            path,
            format!("grid size {w} x {h} is outside 1..={MAX_SIDE} per side"),
        ));
    }
    Ok(())
}

/// Reads a MovingAI map (`type`, `height H`, `width W`, `map`, then H lines of W characters;
/// `.`, `G`, `S` are free, `@`, `O`, `T`, `W` blocked, any other character refused with its
/// line and column). The file is admitted first ([`super::input`]); see
/// [`movingai_from_bytes`].
pub fn read_movingai(path: &Path) -> Result<Grid> {
    let bytes = read_input(path, InputKind::MovingAi)?;
    movingai_from_bytes(&bytes, path)
}

/// The header of a MovingAI map (`type`, `height H`, `width W`, `map`): the width, the
/// height, the number of header lines and the text after the `map` line. Each size must be
/// given once.
fn movingai_header<'t>(text: &'t str, path: &Path) -> Result<(usize, usize, usize, &'t str)> {
    let mut rest = text;
    let (mut w, mut h) = (None, None);
    let dim = |v: Option<&str>, line: &str| -> Result<Option<usize>> {
        match v.map(str::parse::<usize>) {
            Some(Ok(n)) => Ok(Some(n)),
            _ => Err(Error::format(
                path,
                format!(
                    "header line `{}`: expected a non-negative integer",
                    quote(line)
                ),
            )),
        }
    };
    let mut saw_map = false;
    let mut header_lines = 0;
    while !rest.is_empty() {
        let (line, tail) = rest.split_once('\n').unwrap_or((rest, ""));
        rest = tail;
        header_lines += 1;
        let line = line.trim_end_matches('\r');
        let mut it = line.split_whitespace();
        match (it.next(), it.next(), it.next()) {
            (Some("map"), None, _) => {
                saw_map = true;
                break;
            }
            (Some(key @ ("height" | "width")), v, None) => {
                let slot = if key == "height" { &mut h } else { &mut w };
                if slot.is_some() {
                    return Err(Error::format(
                        path,
                        format!("header line `{}`: `{key}` given twice", quote(line)),
                    ));
                }
                *slot = dim(v, line)?;
            }
            (Some("type"), _, _) | (None, _, _) => {}
            _ => {
                return Err(Error::format(
                    path,
                    format!("unexpected header line `{}`", quote(line)),
                ))
            }
        }
    }
    let (Some(w), Some(h)) = (w, h) else {
        return Err(Error::format(path, "header lacks `width` or `height`"));
    };
    if !saw_map {
        return Err(Error::format(path, "header lacks the `map` line"));
    }
    Ok((w, h, header_lines, rest))
}

/// Parses the bytes of a MovingAI map as if read from `path` (errors name it). A leading
/// byte-order mark is ignored; the body must hold at least the `W x H` cells the header
/// claims before the grid is allocated, and nothing but blank lines may follow the rows.
pub fn movingai_from_bytes(bytes: &[u8], path: &Path) -> Result<Grid> {
    let text = text(path, bytes)?;
    let (w, h, header_lines, rest) = movingai_header(text, path)?;
    check_size(path, w, h)?;
    // Each row is W bytes plus a line break (none needed after the last).
    let need = w * h + (h - 1);
    if rest.len() < need {
        return Err(Error::format(
            path,
            format!(
                "header says {w} x {h} cells ({need} bytes with line breaks) but only {} bytes \
                 follow the `map` line",
                rest.len()
            ),
        ));
    }
    // against the memory available before the grid is allocated (the run's own admission,
    // with the robots and samples, comes later)
    crate::admission::check_grid(path, (w * h) as u64)?;
    let mut grid = Grid::new(w, h);
    let mut lines = rest.split('\n');
    for r in 0..h {
        let line = lines.next().unwrap_or("").trim_end_matches('\r');
        let line_no = header_lines + r + 1;
        movingai_row(line, &mut grid.blocked[r * w..(r + 1) * w]).map_err(|e| {
            Error::format(
                path,
                match e {
                    RowError::Unknown(c, ch) => format!(
                        "map row {r} (line {line_no}), column {}: unknown terrain character \
                         `{}`; a MovingAI map uses `.` `G` `S` (passable) and `@` `O` `T` `W` \
                         (blocked)",
                        c + 1,
                        quote(&ch.to_string())
                    ),
                    RowError::Length(n) => {
                        format!("map row {r} (line {line_no}) has {n} characters, expected {w}")
                    }
                },
            )
        })?;
    }
    for extra in lines {
        if !extra.trim().is_empty() {
            return Err(Error::format(
                path,
                format!(
                    "map has more than the {h} rows its header says: `{}`",
                    quote(extra.trim_end_matches('\r'))
                ),
            ));
        }
    }
    Ok(grid)
}

/// Why a MovingAI map row is refused.
enum RowError {
    /// A character that is no MovingAI terrain, at this (0-based) column.
    Unknown(usize, char),
    /// The row has this many characters, not the map's width.
    Length(usize),
}

/// Reads one MovingAI map row into `blocked` (its cells): `.` and `G` (ground) and `S`
/// (swamp) are passable; `@` and `O` (out of bounds), `T` (trees) and `W` (water, which ground
/// robots cannot cross) are blocked; any other character is refused.
fn movingai_row(line: &str, blocked: &mut [bool]) -> std::result::Result<(), RowError> {
    let mut n = 0;
    for (c, ch) in line.chars().enumerate() {
        let b = match ch {
            '.' | 'G' | 'S' => false,
            '@' | 'O' | 'T' | 'W' => true,
            other => return Err(RowError::Unknown(c, other)),
        };
        if let Some(cell) = blocked.get_mut(c) {
            *cell = b;
        }
        n += 1;
    }
    if n != blocked.len() {
        return Err(RowError::Length(n));
    }
    Ok(())
}

/// How a ROS map image's pixels become cells (`mode:` in the yaml, as ROS `map_server`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum RosMode {
    /// `trinary` (the default): occupancy `p` above `occupied_thresh` is an obstacle, below
    /// `free_thresh` free, in between unknown.
    Trinary,
    /// `scale`: map_server gives cells between the thresholds a graded cost; on a binary grid
    /// they are unknown, as in trinary. Pixels with alpha below 255 are unknown too.
    Scale,
    /// `raw`: the pixel value `v` itself is the occupancy in percent (`negate` is ignored, as
    /// map_server does): `p = v / 100` for `v <= 100`, thresholded as in trinary; `v > 100`
    /// (255 is ROS's -1) is unknown.
    Raw,
}

/// The parsed `.yaml` of a ROS `map_server` map.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RosMapYaml {
    /// The image file, relative to the yaml's folder (or absolute).
    pub image: String,
    /// Metres per cell (finite, `> 0`).
    pub resolution: f64,
    /// World pose `(x, y, yaw)` of the lower-left corner of the image.
    pub origin: [f64; 3],
    /// Whether white is occupied instead of free.
    pub negate: bool,
    /// Occupancy above which a cell is an obstacle.
    pub occupied_thresh: f64,
    /// Occupancy below which a cell is free (`0 <= free_thresh < occupied_thresh <= 1`).
    pub free_thresh: f64,
    /// How pixels become cells.
    pub mode: RosMode,
}

/// The keys a map_server yaml may have.
const ROS_KEYS: [&str; 7] = [
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

/// Removes a `#` comment (outside quotes, at the start or after whitespace).
fn strip_comment(line: &str) -> &str {
    let (mut quote, mut prev_space) = (None, true);
    for (i, ch) in line.char_indices() {
        match quote {
            Some(q) if ch == q => quote = None,
            Some(_) => {}
            None if ch == '"' || ch == '\'' => quote = Some(ch),
            None if ch == '#' && prev_space => return &line[..i],
            None => {}
        }
        prev_space = ch == ' ' || ch == '\t';
    }
    line
}

/// The first character of `line` outside quotes that is one of `set`.
fn unquoted(line: &str, set: &[char]) -> Option<char> {
    let mut quote = None;
    for ch in line.chars() {
        match quote {
            Some(q) if ch == q => quote = None,
            Some(_) => {}
            None if ch == '"' || ch == '\'' => quote = Some(ch),
            None if set.contains(&ch) => return Some(ch),
            None => {}
        }
    }
    None
}

fn unquote(v: &str) -> Option<String> {
    let b = v.as_bytes();
    if b.len() >= 2 && b[0] == b'\'' && b[b.len() - 1] == b'\'' {
        let inner = &v[1..v.len() - 1];
        // '' is the only escape in single quotes
        if inner.replace("''", "").contains('\'') {
            return None;
        }
        return Some(inner.replace("''", "'"));
    }
    if b.len() >= 2 && b[0] == b'"' && b[b.len() - 1] == b'"' {
        let inner = &v[1..v.len() - 1];
        let mut out = String::new();
        let mut it = inner.chars();
        while let Some(c) = it.next() {
            match c {
                '\\' => match it.next() {
                    Some('\\') => out.push('\\'),
                    Some('"') => out.push('"'),
                    _ => return None,
                },
                '"' => return None,
                c => out.push(c),
            }
        }
        return Some(out);
    }
    if v.starts_with(['"', '\'']) {
        return None;
    }
    Some(v.to_string())
}

/// Parses the yaml of a ROS `map_server` map (the flat `key: value` form map_server writes)
/// as if read from `path`. Strict: only the keys `image`, `resolution`, `origin`, `negate`,
/// `occupied_thresh`, `free_thresh` and `mode` (optional, default `trinary`), each once;
/// `negate` is `0`, `1`, `true` or `false` (default `0`); anchors, aliases, tags, nested or
/// multi-line values are refused before anything is expanded. A leading byte-order mark and
/// `#` comments are allowed. Every error names `path`, the key, the value and what is allowed.
pub fn ros_yaml_from_bytes(bytes: &[u8], path: &Path) -> Result<RosMapYaml> {
    let text = text(path, bytes)?;
    let y = YamlEntries {
        vals: yaml_entries(text, path)?,
        path,
    };
    let image = y.image()?;
    let resolution = y.number("resolution", "metres per cell", "a finite number > 0")?;
    if resolution <= 0.0 {
        return Err(Error::invalid(
            path,
            "resolution",
            format!("`{}`: must be a finite number > 0", fmt_num(resolution)),
        ));
    }
    let origin = y.origin()?;
    let negate = match y.get("negate").map(|v| unquote(v).unwrap_or_default()) {
        None => false,
        Some(v) => match v.as_str() {
            "0" | "false" => false,
            "1" | "true" => true,
            _ => {
                return Err(Error::invalid(
                    path,
                    "negate",
                    format!("`{}`: allowed values are 0, 1, true, false", quote(&v)),
                ))
            }
        },
    };
    let occupied_thresh = y.thresh("occupied_thresh")?;
    let free_thresh = y.thresh("free_thresh")?;
    if free_thresh >= occupied_thresh {
        return Err(Error::invalid(
            path,
            "free_thresh",
            format!(
                "`{}` must be below occupied_thresh `{}` \
                 (0 <= free_thresh < occupied_thresh <= 1)",
                fmt_num(free_thresh),
                fmt_num(occupied_thresh)
            ),
        ));
    }
    let mode = match y.get("mode").map(|v| unquote(v).unwrap_or_default()) {
        None => RosMode::Trinary,
        Some(v) => match v.as_str() {
            "trinary" => RosMode::Trinary,
            "scale" => RosMode::Scale,
            "raw" => RosMode::Raw,
            _ => {
                return Err(Error::invalid(
                    path,
                    "mode",
                    format!("`{}`: allowed values are trinary, scale, raw", quote(&v)),
                ))
            }
        },
    };
    Ok(RosMapYaml {
        image,
        resolution,
        origin,
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// The `key: value` entries of a map_server yaml (`text`, read from `path`), in file order,
/// each key known and given once; see [`ros_yaml_from_bytes`] for what is refused.
fn yaml_entries(text: &str, path: &Path) -> Result<Vec<(&'static str, String)>> {
    let mut vals: Vec<(&'static str, String)> = Vec::new();
    let mut started = false;
    for (ln, raw) in text.lines().enumerate() {
        let ln = ln + 1;
        let line = strip_comment(raw).trim_end();
        if line.trim().is_empty() {
            continue;
        }
        if !started && line == "---" {
            started = true;
            continue;
        }
        started = true;
        if line == "..." {
            break;
        }
        if let Some(c) = unquoted(line, &['&', '*']) {
            return Err(Error::format(
                path,
                format!(
                    "line {ln}: YAML anchors (&) and aliases (*) are not accepted in a map_server \
                     yaml, found `{c}` in `{}`",
                    quote(line)
                ),
            ));
        }
        if line.starts_with([' ', '\t', '-']) {
            let after = vals
                .last()
                .map(|(k, _)| format!(" (after key `{k}`)"))
                .unwrap_or_default();
            return Err(Error::format(
                path,
                format!(
                    "line {ln}{after}: `{}`: expected a flat `key: value` line (no indentation, \
                     lists or nesting)",
                    quote(line)
                ),
            ));
        }
        let entry = yaml_entry(line, ln, &vals, path)?;
        vals.push(entry);
    }
    Ok(vals)
}

/// One flat `key: value` line (number `ln`) of a map_server yaml: a known key not among the
/// entries `before`, and its value (no tag, block scalar or mapping).
fn yaml_entry(
    line: &str,
    ln: usize,
    before: &[(&'static str, String)],
    path: &Path,
) -> Result<(&'static str, String)> {
    // `key:` then a space, a tab or the end of the line
    let colon = line.char_indices().find(|&(i, c)| {
        c == ':' && matches!(line[i + 1..].chars().next(), None | Some(' ' | '\t'))
    });
    let Some((key, value)) = colon.map(|(i, _)| (&line[..i], &line[i + 1..])) else {
        return Err(Error::format(
            path,
            format!("line {ln}: `{}`: expected `key: value`", quote(line)),
        ));
    };
    let key = key.trim();
    let Some(&known) = ROS_KEYS.iter().find(|k| **k == key) else {
        return Err(Error::invalid(
            path,
            quote(key),
            format!(
                "unknown key on line {ln}; allowed keys: {}",
                ROS_KEYS.join(", ")
            ),
        ));
    };
    if before.iter().any(|(k, _)| *k == known) {
        return Err(Error::invalid(
            path,
            known,
            format!("given twice (line {ln})"),
        ));
    }
    let value = value.trim();
    if let Some(c) = value.chars().next().filter(|c| "!|>{%@`".contains(*c)) {
        return Err(Error::invalid(
            path,
            known,
            format!(
                "`{}`: YAML tags, block scalars and mappings (`{c}`) are not accepted",
                quote(value)
            ),
        ));
    }
    Ok((known, value.to_string()))
}

/// The entries of a map_server yaml, with the readers of its values.
struct YamlEntries<'a> {
    vals: Vec<(&'static str, String)>,
    path: &'a Path,
}

impl YamlEntries<'_> {
    fn get(&self, k: &str) -> Option<&str> {
        self.vals
            .iter()
            .find(|(kk, _)| *kk == k)
            .map(|(_, v)| v.as_str())
    }
    /// The value of required key `k` (`what` says what it holds).
    fn need(&self, k: &'static str, what: &str) -> Result<&str> {
        self.get(k)
            .ok_or_else(|| Error::invalid(self.path, k, format!("missing; expected {what}")))
    }
    /// `v` (of key `k`, maybe quoted) as a finite number; `what` for the error.
    fn finite(&self, k: &'static str, v: &str, what: &str) -> Result<f64> {
        let s = unquote(v).unwrap_or_default();
        match s.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(Error::invalid(
                self.path,
                k,
                format!("`{}` is not {what}", quote(v)),
            )),
        }
    }
    /// Required key `k` as a finite number.
    fn number(&self, k: &'static str, holds: &str, what: &str) -> Result<f64> {
        self.finite(k, self.need(k, holds)?, what)
    }
    fn image(&self) -> Result<String> {
        let image_v = self.need("image", "the image file name")?;
        match unquote(image_v) {
            Some(s) if !s.trim().is_empty() && s.len() <= 4096 => Ok(s),
            _ => Err(Error::invalid(
                self.path,
                "image",
                format!(
                    "`{}`: expected a file name (at most 4096 bytes)",
                    quote(image_v)
                ),
            )),
        }
    }
    fn origin(&self) -> Result<[f64; 3]> {
        let origin_v = self.need("origin", "[x, y, yaw]")?;
        let bad = || {
            Error::invalid(
                self.path,
                "origin",
                format!(
                    "`{}`: expected [x, y, yaw], three finite numbers",
                    quote(origin_v)
                ),
            )
        };
        let inner = origin_v
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(bad)?;
        let parts: Vec<&str> = inner.split(',').collect();
        if parts.len() != 3 {
            return Err(bad());
        }
        let mut o = [0.0; 3];
        for (k, p) in parts.iter().enumerate() {
            o[k] = self
                .finite("origin", p, "a finite number")
                .map_err(|_| bad())?;
        }
        Ok(o)
    }
    /// Required threshold `k` in `[0, 1]`.
    fn thresh(&self, k: &'static str) -> Result<f64> {
        let x = self.number(k, "a number in [0, 1]", "a number in [0, 1]")?;
        if !(0.0..=1.0).contains(&x) {
            return Err(Error::invalid(
                self.path,
                k,
                format!("`{}`: must be in [0, 1]", fmt_num(x)),
            ));
        }
        Ok(x)
    }
}

/// Decoded image memory the decoder may allocate for a map image, in bytes.
const MAX_IMAGE_ALLOC: u64 = 1 << 30;

/// Most pixels a map image may have (`16384 x 16384`), checked from its header: with the
/// decoded image and the grid this bounds a map image's memory at about 1.5 GiB.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;

/// For a binary PGM (`P5`), checks that the file holds exactly the `W x H` samples its header
/// claims (nothing after them).
fn check_pgm_size(bytes: &[u8], path: &Path) -> Result<()> {
    if !bytes.starts_with(b"P5") {
        return Ok(());
    }
    // header: P5 <ws> W <ws> H <ws> MAXVAL <one ws> data, with # comments to end of line
    let mut i = 2;
    let mut fields = [0u64; 3];
    for f in fields.iter_mut() {
        loop {
            match bytes.get(i) {
                Some(b'#') => {
                    while i < bytes.len() && bytes[i] != b'\n' {
                        i += 1;
                    }
                }
                Some(c) if c.is_ascii_whitespace() => i += 1,
                _ => break,
            }
        }
        let start = i;
        while i < bytes.len() && bytes[i].is_ascii_digit() && i - start < 12 {
            *f = *f * 10 + (bytes[i] - b'0') as u64;
            i += 1;
        }
        if i == start {
            return Err(Error::format(
                path,
                "PGM header: expected width, height and maxval",
            ));
        }
    }
    let [w, h, maxval] = fields;
    if w == 0 || h == 0 || w > MAX_SIDE as u64 || h > MAX_SIDE as u64 {
        return Err(Error::format(
            path,
            format!("PGM header: image size {w} x {h} is outside 1..={MAX_SIDE} per side"),
        ));
    }
    let need = w * h * if maxval > 255 { 2 } else { 1 };
    let have = bytes.len().saturating_sub(i + 1) as u64;
    if have != need {
        let extra = if have > need {
            format!(": {} bytes after the pixels", have - need)
        } else {
            String::new()
        };
        return Err(Error::format(
            path,
            format!(
                "PGM header says {w} x {h} pixels (maxval {maxval}, {need} bytes) but the file \
                 has {have} bytes of pixel data{extra}"
            ),
        ));
    }
    Ok(())
}

/// Turns a parsed map yaml and the bytes of its image (read from `image_path`, which errors
/// name) into a grid: a pixel's occupancy is `p = (255 - v) / 255` (`v / 255` with `negate`;
/// colour images are converted to luminance first), and `mode` decides as documented on
/// [`RosMode`]; unknown cells are blocked unless `unknown_free`. The image's size is checked
/// against [`MAX_SIDE`] from its header, and a binary PGM's size against its data, before
/// any pixel is decoded.
pub fn ros_from_bytes(
    yaml: &RosMapYaml,
    image_bytes: &[u8],
    image_path: &Path,
    unknown_free: bool,
) -> Result<(Grid, RosMapInfo)> {
    use std::io::Cursor;
    check_pgm_size(image_bytes, image_path)?;
    let reader = || -> Result<image::io::Reader<Cursor<&[u8]>>> {
        let mut r = image::io::Reader::new(Cursor::new(image_bytes))
            .with_guessed_format()
            .map_err(|e| Error::io(image_path, e))?;
        let mut limits = image::io::Limits::default();
        limits.max_image_width = Some(MAX_SIDE as u32);
        limits.max_image_height = Some(MAX_SIDE as u32);
        limits.max_alloc = Some(MAX_IMAGE_ALLOC);
        r.limits(limits);
        Ok(r)
    };
    let img_err = |e: image::ImageError| Error::format(image_path, quote(&e.to_string()));
    let (w, h) = reader()?.into_dimensions().map_err(img_err)?;
    let (w, h) = (w as usize, h as usize);
    check_size(image_path, w, h)?;
    if (w * h) as u64 > MAX_IMAGE_PIXELS {
        return Err(Error::format(
            image_path,
            format!("image of {w} x {h} pixels is over the limit of {MAX_IMAGE_PIXELS} pixels"),
        ));
    }
    // against the memory available before a pixel is decoded
    crate::admission::check_grid(image_path, (w * h) as u64)?;
    let img = reader()?.decode().map_err(img_err)?;
    if (img.width() as usize, img.height() as usize) != (w, h) {
        return Err(Error::format(
            image_path,
            "image size changed while decoding",
        ));
    }
    let alpha = yaml.mode == RosMode::Scale && img.color().has_alpha();
    let mut grid = Grid::new(w, h);
    let (occupied, free) = (yaml.occupied_thresh, yaml.free_thresh);
    let cell = |v: u8, a: u8| -> bool {
        let occ = match yaml.mode {
            RosMode::Raw if v > 100 => None,
            RosMode::Raw => Some(v as f64 / 100.0),
            _ if alpha && a < 255 => None,
            _ if yaml.negate => Some(v as f64 / 255.0),
            _ => Some((255.0 - v as f64) / 255.0),
        };
        match occ {
            Some(p) if p > occupied => true,
            Some(p) if p < free => false,
            _ => !unknown_free,
        }
    };
    if let Some(l8) = img.as_luma8() {
        for (b, px) in grid.blocked.iter_mut().zip(l8.pixels()) {
            *b = cell(px.0[0], 255);
        }
    } else {
        let la = img.to_luma_alpha8();
        drop(img);
        for (b, px) in grid.blocked.iter_mut().zip(la.pixels()) {
            *b = cell(px.0[0], px.0[1]);
        }
    }
    Ok((
        grid,
        RosMapInfo {
            resolution: yaml.resolution,
            origin: yaml.origin,
        },
    ))
}

/// Reads a ROS `map_server` map: the `.yaml` ([`ros_yaml_from_bytes`]) and its image
/// ([`ros_from_bytes`]), both admitted first ([`super::input`]). Unknown cells are blocked
/// unless `unknown_free`.
pub fn read_ros(path: &Path, unknown_free: bool) -> Result<(Grid, RosMapInfo)> {
    let bytes = read_input(path, InputKind::Yaml)?;
    let yaml = ros_yaml_from_bytes(&bytes, path)?;
    let img_path: PathBuf = path.parent().unwrap_or(Path::new(".")).join(&yaml.image);
    if !img_path.exists() {
        return Err(Error::invalid(
            path,
            "image",
            format!("file `{}` not found", quote(&img_path.to_string_lossy())),
        ));
    }
    let image_bytes = read_input(&img_path, InputKind::Image)?;
    ros_from_bytes(&yaml, &image_bytes, &img_path, unknown_free)
}
