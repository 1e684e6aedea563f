//! Occupancy-grid readers: MovingAI `.map` files and ROS `map_server` `.yaml` + image pairs.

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
/// `.`, `G`, `S` are free, everything else blocked).
pub fn read_movingai(path: &Path) -> Result<Grid> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines();
    let (mut w, mut h) = (None, None);
    for line in lines.by_ref() {
        let mut it = line.split_whitespace();
        match (it.next(), it.next()) {
            (Some("map"), None) => break,
            (Some("height"), Some(v)) => h = v.parse::<usize>().ok(),
            (Some("width"), Some(v)) => w = v.parse::<usize>().ok(),
            (Some("type"), _) | (None, _) => {}
            _ => {
                return Err(Error::format(
                    path,
                    format!("unexpected header line `{line}`"),
                ))
            }
        }
    }
    let (Some(w), Some(h)) = (w, h) else {
        return Err(Error::format(path, "header lacks `width` or `height`"));
    };
    check_size(path, w, h)?;
    let mut grid = Grid::new(w, h);
    let mut rows = 0;
    for (r, line) in lines.take(h).enumerate() {
        let line = line.trim_end_matches('\r');
        if line.len() != w {
            return Err(Error::format(
                path,
                format!("map row {r} has {} characters, expected {w}", line.len()),
            ));
        }
        for (c, ch) in line.bytes().enumerate() {
            grid.blocked[r * w + c] = !matches!(ch, b'.' | b'G' | b'S');
        }
        rows += 1;
    }
    if rows != h {
        return Err(Error::format(
            path,
            format!("map has {rows} rows, header says {h}"),
        ));
    }
    Ok(grid)
}

/// Reads a ROS `map_server` map: the `.yaml` (image, resolution, origin, negate,
/// occupied_thresh, free_thresh, mode) and its image. A pixel's occupancy is
/// `(255 - v) / 255` (or `v / 255` with `negate: 1`); above `occupied_thresh` is an obstacle,
/// below `free_thresh` free, in between unknown — blocked unless `unknown_free`.
pub fn read_ros(path: &Path, unknown_free: bool) -> Result<(Grid, RosMapInfo)> {
    use yaml_rust2::{Yaml, YamlLoader};
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let docs = YamlLoader::load_from_str(&text).map_err(|e| Error::format(path, e.to_string()))?;
    let doc = docs
        .first()
        .ok_or_else(|| Error::format(path, "empty YAML document"))?;
    let num = |key: &str| -> Option<f64> {
        match &doc[key] {
            Yaml::Real(s) => s.parse().ok(),
            Yaml::Integer(i) => Some(*i as f64),
            _ => None,
        }
    };
    let need =
        |key: &str| num(key).ok_or_else(|| Error::invalid(path, key, "missing or not a number"));
    let image = doc["image"]
        .as_str()
        .ok_or_else(|| Error::invalid(path, "image", "missing or not a string"))?;
    let resolution = need("resolution")?;
    if resolution.is_nan() || resolution <= 0.0 {
        return Err(Error::invalid(
            path,
            "resolution",
            format!("must be > 0, got {resolution}"),
        ));
    }
    let occupied = need("occupied_thresh")?;
    let free = need("free_thresh")?;
    let negate = num("negate").unwrap_or(0.0) != 0.0;
    let origin = match &doc["origin"] {
        Yaml::Array(a) if a.len() == 3 => {
            let v: Vec<f64> = a
                .iter()
                .filter_map(|y| match y {
                    Yaml::Real(s) => s.parse().ok(),
                    Yaml::Integer(i) => Some(*i as f64),
                    _ => None,
                })
                .collect();
            if v.len() != 3 {
                return Err(Error::invalid(path, "origin", "must be three numbers"));
            }
            [v[0], v[1], v[2]]
        }
        _ => return Err(Error::invalid(path, "origin", "must be [x, y, yaw]")),
    };
    let img_path: PathBuf = path.parent().unwrap_or(Path::new(".")).join(image);
    let img = image::open(&img_path)
        .map_err(|e| Error::format(&img_path, e.to_string()))?
        .to_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    check_size(&img_path, w, h)?;
    let mut grid = Grid::new(w, h);
    for (i, px) in img.pixels().enumerate() {
        let v = px.0[0] as f64;
        let occ = if negate {
            v / 255.0
        } else {
            (255.0 - v) / 255.0
        };
        grid.blocked[i] = if occ > occupied {
            true
        } else if occ < free {
            false
        } else {
            !unknown_free
        };
    }
    Ok((grid, RosMapInfo { resolution, origin }))
}
