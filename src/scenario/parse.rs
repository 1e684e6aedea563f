//! The TOML reader: the file schema (`FileScenario` and its tables, as serde reads them) and
//! one function per table that turns it into the parts of a [`Scenario`] ([`Scenario::parse`]
//! calls them in file order: grid, obstacles, POD map, motion, search, robots). Values are
//! checked here where the file form carries a rule the built scenario cannot (integer ranges
//! before the casts, `samples` or `alpha` + `confidence`, a two-number `drift`, files that
//! exist); everything else is left to [`Scenario::validate`] ([`super::validate`]), which
//! checks scenarios built in code the same way.

use super::input::{num, quote};
use super::toml_error::toml_error;
use super::validate::{check_diffusion, check_drift, check_field};
use super::{
    gaussian_pod, maps, npy, polygon, random_positions, rasterize_polygon, Failure, Gaussian,
    Scenario, SearchParams, TeamParams, MAX_ROBOTS,
};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::motion::MotionModel;
use serde::Deserialize;
use std::path::Path;

/// [`Scenario::parse`]: the file's tables in order, then [`Scenario::validate`].
pub(super) fn scenario(text: &str, path: &Path) -> Result<Scenario> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let f: FileScenario = toml::from_str(text).map_err(|e| toml_error(path, text, &e))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let (mut grid, ros) = parse_grid(&f.grid, path, dir)?;
    parse_obstacles(&f.obstacles, path, &mut grid)?;
    let pod = parse_pod(&f.pod, path, dir, &grid)?;
    let motion = match &f.pod.motion {
        Some(m) => Some(parse_motion(m, path, dir, &grid)?),
        None => None,
    };
    let params = parse_search(&f.search, path)?;
    let random = f.robots.random.is_some();
    let (robots, team) = parse_robots(f.robots, path, &grid, params.seed)?;
    let n = robots.len();
    let mut sc = Scenario::new(grid, pod, robots, params);
    sc.random_robots = random.then_some(n);
    sc.team = team;
    sc.failures = f.failures;
    sc.comm_cuts = f.comm_cuts;
    sc.name = f.name.unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    sc.source = Some(path.to_path_buf());
    sc.ros = ros;
    sc.motion = motion;
    sc.validate()?;
    Ok(sc)
}

/// The tables every scenario file has: the required fields of its top level, which a message
/// names alone when one is missing.
pub(super) const TOP_LEVEL_TABLES: [&str; 4] = ["grid", "pod", "robots", "search"];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileScenario {
    name: Option<String>,
    grid: FileGrid,
    #[serde(default)]
    obstacles: Vec<FilePolygon>,
    pod: FilePod,
    robots: FileRobots,
    search: FileSearch,
    #[serde(default)]
    failures: Vec<Failure>,
    #[serde(default)]
    comm_cuts: Vec<crate::params::CommCut>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileGrid {
    map: Option<String>,
    width: Option<i64>,
    height: Option<i64>,
    #[serde(default)]
    unknown_free: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePolygon {
    points: Vec<Pair>,
}

/// A point `[x, y]` in a scenario file: exactly two numbers (serde's `[f64; 2]` would ignore a
/// third).
#[derive(Clone, Copy)]
struct Pair([f64; 2]);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v: Vec<f64> = Vec::deserialize(d)?;
        match v[..] {
            [x, y] => Ok(Pair([x, y])),
            _ => Err(serde::de::Error::custom(format!(
                "a point is [x, y]: two numbers, got {}",
                v.len()
            ))),
        }
    }
}

fn pairs(v: &[Pair]) -> Vec<[f64; 2]> {
    v.iter().map(|p| p.0).collect()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePod {
    file: Option<String>,
    gaussians: Option<Vec<Gaussian>>,
    #[serde(default)]
    floor: f64,
    motion: Option<FileMotion>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileMotion {
    drift: Option<Vec<f64>>,
    diffusion: Option<f64>,
    field: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRobots {
    positions: Option<Vec<Pair>>,
    random: Option<i64>,
    sensing_radius: Option<OneOrMany>,
    u_max: Option<OneOrMany>,
    beta: Option<OneOrMany>,
}

/// A per-robot value in the file: one for all, or an array.
#[derive(Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(f64),
    Many(Vec<f64>),
}

impl OneOrMany {
    fn expand(self, n: usize) -> Vec<f64> {
        match self {
            OneOrMany::One(v) => vec![v; n],
            OneOrMany::Many(v) => v,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSearch {
    beta: f64,
    sensing_radius: f64,
    u_max: f64,
    samples: Option<i64>,
    alpha: Option<f64>,
    confidence: Option<f64>,
    iterations: i64,
    #[serde(default)]
    seed: u64,
    dt: Option<f64>,
    max_control_steps: Option<i64>,
    goal_tolerance: Option<f64>,
    sample_attempts: Option<i64>,
    candidates: Option<i64>,
    sensing: Option<String>,
    execution: Option<String>,
    partition: Option<String>,
    coordination: Option<String>,
    comm_model: Option<String>,
    comm_range: Option<f64>,
    comm_latency: Option<f64>,
    comm_loss: Option<f64>,
    comm_timeout: Option<f64>,
}
fn int_field(file: &Path, field: &str, v: i64, lo: i64, hi: i64) -> Result<i64> {
    if v < lo || v > hi {
        return Err(Error::invalid(
            file,
            field,
            format!("must be in {lo}..={hi}, got {v}"),
        ));
    }
    Ok(v)
}

/// The `[grid]` table: a map file (MovingAI or ROS) or `width` x `height`.
fn parse_grid(g: &FileGrid, path: &Path, dir: &Path) -> Result<(Grid, Option<maps::RosMapInfo>)> {
    let mut ros = None;
    let grid = match (&g.map, g.width, g.height) {
        (Some(m), None, None) => {
            let mp = dir.join(m);
            if !mp.exists() {
                return Err(Error::invalid(
                    path,
                    "grid.map",
                    format!("file `{}` not found", quote(&mp.to_string_lossy())),
                ));
            }
            match mp.extension().and_then(|e| e.to_str()) {
                Some("map") => maps::read_movingai(&mp)?,
                Some("yaml") | Some("yml") => {
                    let (g, info) = maps::read_ros(&mp, g.unknown_free)?;
                    ros = Some(info);
                    g
                }
                _ => {
                    return Err(Error::invalid(
                        path,
                        "grid.map",
                        format!("`{}`: expected a MovingAI .map or a ROS .yaml", quote(m)),
                    ))
                }
            }
        }
        (None, Some(w), Some(h)) => {
            let w = int_field(path, "grid.width", w, 1, crate::grid::MAX_SIDE as i64)?;
            let h = int_field(path, "grid.height", h, 1, crate::grid::MAX_SIDE as i64)?;
            let cells = (w * h) as u64;
            crate::admission::check_grid(path, cells)?;
            Grid::new(w as usize, h as usize)
        }
        _ => {
            return Err(Error::invalid(
                path,
                "grid",
                "give either `map` or both `width` and `height`",
            ))
        }
    };
    Ok((grid, ros))
}

/// The `[[obstacles]]` tables: each polygon checked, then rasterised into `grid`.
fn parse_obstacles(obstacles: &[FilePolygon], path: &Path, grid: &mut Grid) -> Result<()> {
    let vertices: usize = obstacles.iter().map(|p| p.points.len()).sum();
    if vertices > polygon::MAX_POLYGON_VERTICES {
        return Err(Error::invalid(
            path,
            "obstacles",
            format!(
                "{vertices} polygon vertices in total; at most {} are accepted",
                polygon::MAX_POLYGON_VERTICES
            ),
        ));
    }
    let mut crossings = 0u64;
    for (k, poly) in obstacles.iter().enumerate() {
        polygon::check_polygon(&pairs(&poly.points)).map_err(|e| match e {
            polygon::PolygonError::Point(i, m) => {
                Error::invalid(path, format!("obstacles[{k}].points[{i}]"), m)
            }
            polygon::PolygonError::Shape(m) => {
                Error::invalid(path, format!("obstacles[{k}].points"), m)
            }
        })?;
        crossings += polygon::row_crossings(&pairs(&poly.points), grid.height);
        if crossings > polygon::MAX_ROW_CROSSINGS {
            return Err(Error::invalid(
                path,
                format!("obstacles[{k}].points"),
                format!(
                    "the polygons up to this one cross {crossings} cell-centre rows in total \
                     (edges x rows spanned); at most {} are rasterised: simplify them",
                    polygon::MAX_ROW_CROSSINGS
                ),
            ));
        }
    }
    for poly in obstacles {
        rasterize_polygon(grid, &pairs(&poly.points));
    }
    Ok(())
}

/// The `[pod]` table: an `.npy` file or a Gaussian mixture, plus the floor.
fn parse_pod(p: &FilePod, path: &Path, dir: &Path, grid: &Grid) -> Result<Vec<f32>> {
    let pod: Vec<f32> = match (&p.file, &p.gaussians) {
        (Some(file), None) => pod_from_npy(&dir.join(file), path, grid, p.floor)?,
        (None, Some(gs)) => {
            check_gaussians(gs, path)?;
            gaussian_pod(grid, gs, p.floor)
        }
        _ => {
            return Err(Error::invalid(
                path,
                "pod",
                "give either `file` or `gaussians`",
            ))
        }
    };
    if !(p.floor >= 0.0 && p.floor.is_finite()) {
        return Err(Error::invalid(
            path,
            "pod.floor",
            format!("must be finite and >= 0, got {}", num(p.floor)),
        ));
    }
    Ok(pod)
}

/// `pod.file`: the `.npy` map at `pp` (named by the scenario `path`), of the grid's shape,
/// finite and non-negative, plus `floor`.
fn pod_from_npy(pp: &Path, path: &Path, grid: &Grid, floor: f64) -> Result<Vec<f32>> {
    let (w, h) = (grid.width, grid.height);
    if !pp.exists() {
        return Err(Error::invalid(
            path,
            "pod.file",
            format!("file `{}` not found", quote(&pp.to_string_lossy())),
        ));
    }
    let (shape, vals) = npy::read_f64_2d(pp)?;
    if shape != [h, w] {
        return Err(Error::invalid(
            pp,
            "pod.file",
            format!("shape {shape:?} does not match the grid [{h}, {w}] (rows, cols)"),
        ));
    }
    if let Some((i, v)) = vals
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err(Error::invalid(
            pp,
            "pod.file",
            format!(
                "value {} at [{}, {}] is negative or not finite",
                num(*v),
                i / w,
                i % w
            ),
        ));
    }
    Ok(vals.iter().map(|&v| (v + floor) as f32).collect())
}

/// `pod.gaussians`: finite centres, finite `sigma > 0`, finite `weight >= 0`.
fn check_gaussians(gs: &[Gaussian], path: &Path) -> Result<()> {
    for (k, g) in gs.iter().enumerate() {
        let bad = |field: &str, v: f64| {
            Error::invalid(
                path,
                format!("pod.gaussians[{k}].{field}"),
                format!("must be finite and > 0, got {}", num(v)),
            )
        };
        if !(g.sigma > 0.0 && g.sigma.is_finite()) {
            return Err(bad("sigma", g.sigma));
        }
        if !(g.weight >= 0.0 && g.weight.is_finite()) {
            return Err(Error::invalid(
                path,
                format!("pod.gaussians[{k}].weight"),
                format!("must be finite and >= 0, got {}", num(g.weight)),
            ));
        }
        if let Some((field, v)) = [("x", g.x), ("y", g.y)]
            .into_iter()
            .find(|v| !v.1.is_finite())
        {
            return Err(Error::invalid(
                path,
                format!("pod.gaussians[{k}].{field}"),
                format!("must be finite, got {}", num(v)),
            ));
        }
    }
    Ok(())
}

/// The `[pod.motion]` table: `drift` or `field` (exclusive), and `diffusion`.
fn parse_motion(m: &FileMotion, path: &Path, dir: &Path, grid: &Grid) -> Result<MotionModel> {
    if m.drift.is_none() && m.field.is_none() && m.diffusion.is_none() {
        return Err(Error::invalid(
            path,
            "pod.motion",
            "give `drift` or `field`, and/or `diffusion`",
        ));
    }
    if m.drift.is_some() && m.field.is_some() {
        return Err(Error::invalid(
            path,
            "pod.motion",
            "give either `drift` (uniform) or `field` (per cell), not both",
        ));
    }
    let diffusion = m.diffusion.unwrap_or(0.0);
    check_diffusion(path, diffusion)?;
    let mut model = MotionModel::uniform([0.0, 0.0], diffusion);
    if let Some(d) = &m.drift {
        let [vx, vy] = d[..] else {
            return Err(Error::invalid(
                path,
                "pod.motion.drift",
                format!("is [vx, vy]: two numbers, got {}", d.len()),
            ));
        };
        model.drift = [vx, vy];
        check_drift(path, model.drift)?;
    }
    if let Some(file) = &m.field {
        let pp = dir.join(file);
        if !pp.exists() {
            return Err(Error::invalid(
                path,
                "pod.motion.field",
                format!("file `{}` not found", quote(&pp.to_string_lossy())),
            ));
        }
        let (shape, vals) = npy::read_f32_nd(&pp)?;
        let (w, h) = (grid.width, grid.height);
        if shape != [h, w, 2] {
            return Err(Error::invalid(
                &pp,
                "pod.motion.field",
                format!(
                    "shape {shape:?} does not match the grid: expected [{h}, {w}, 2] (rows, cols, [vx, vy])"
                ),
            ));
        }
        let field: Vec<[f32; 2]> = vals.chunks_exact(2).map(|v| [v[0], v[1]]).collect();
        check_field(&pp, &field, w)?;
        model.field = Some(field);
        model.field_file = Some(pp);
    }
    Ok(model)
}

/// The `[search]` table: every key through [`crate::params::set`] (the bounds of
/// [`crate::params::SEARCH_PARAMS`]), `samples` or `alpha` + `confidence`.
fn parse_search(s: &FileSearch, path: &Path) -> Result<SearchParams> {
    use crate::params::Value::{Float, Int, Text, UInt};
    let (mut p, mut team) = (SearchParams::default(), TeamParams::default());
    let mut set = |name: &str, v: crate::params::Value| {
        crate::params::set(&mut p, &mut team, name, v).map_err(|e| e.in_file(path))
    };
    set("beta", Float(s.beta))?;
    set("sensing_radius", Float(s.sensing_radius))?;
    set("u_max", Float(s.u_max))?;
    set("iterations", Int(s.iterations))?;
    set("seed", UInt(s.seed))?;
    for (name, v) in [
        ("dt", s.dt),
        ("goal_tolerance", s.goal_tolerance),
        ("comm_range", s.comm_range),
        ("comm_latency", s.comm_latency),
        ("comm_loss", s.comm_loss),
        ("comm_timeout", s.comm_timeout),
    ] {
        if let Some(v) = v {
            set(name, Float(v))?;
        }
    }
    for (name, v) in [
        ("samples", s.samples),
        ("max_control_steps", s.max_control_steps),
        ("sample_attempts", s.sample_attempts),
        ("candidates", s.candidates),
    ] {
        if let Some(v) = v {
            set(name, Int(v))?;
        }
    }
    for (name, v) in [
        ("sensing", &s.sensing),
        ("execution", &s.execution),
        ("partition", &s.partition),
        ("coordination", &s.coordination),
        ("comm_model", &s.comm_model),
    ] {
        if let Some(m) = v {
            set(name, Text(m))?;
        }
    }
    match (s.samples, s.alpha, s.confidence) {
        (Some(_), None, None) => {}
        (None, Some(a), Some(c)) => {
            p.samples = crate::params::samples_from(a, c).map_err(|e| e.in_file(path))?
        }
        _ => {
            return Err(Error::invalid(
                path,
                "search.samples",
                "give either `samples` or both `alpha` and `confidence`",
            ))
        }
    }
    Ok(p)
}

/// The `[robots]` table: positions (or random ones, seeded) and the per-robot values.
fn parse_robots(
    r: FileRobots,
    path: &Path,
    grid: &Grid,
    seed: u64,
) -> Result<(Vec<[f64; 2]>, TeamParams)> {
    let robots = match (&r.positions, r.random) {
        (Some(p), None) => pairs(p),
        (None, Some(n)) => {
            let n = int_field(path, "robots.random", n, 1, MAX_ROBOTS as i64)? as usize;
            random_positions(grid, n, seed).ok_or_else(|| {
                Error::invalid(
                    path,
                    "robots.random",
                    format!("{n} robots but only {} free cells", grid.free_cells()),
                )
            })?
        }
        _ => {
            return Err(Error::invalid(
                path,
                "robots",
                "give either `positions` or `random`",
            ))
        }
    };
    let n = robots.len();
    let team = TeamParams {
        sensing_radius: r.sensing_radius.map(|v| v.expand(n)),
        u_max: r.u_max.map(|v| v.expand(n)),
        beta: r.beta.map(|v| v.expand(n)),
    };
    Ok((robots, team))
}

#[cfg(test)]
mod reference_tests {
    //! The scenario reference ([`super::super::reference`]) names exactly the keys this reader
    //! accepts: the field lists serde derives for the file's tables, read back by a
    //! deserializer that only records them.
    use super::*;
    use crate::scenario::reference::FILE_KEYS;
    use serde::de::{self, Visitor};

    /// A deserializer that records the fields of the struct asked for, then fails.
    struct Fields<'a>(&'a mut Vec<&'static str>);

    impl<'de> serde::Deserializer<'de> for Fields<'_> {
        type Error = de::value::Error;
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _name: &'static str,
            fields: &'static [&'static str],
            _visitor: V,
        ) -> std::result::Result<V::Value, Self::Error> {
            self.0.extend_from_slice(fields);
            Err(de::Error::custom("fields recorded"))
        }
        fn deserialize_any<V: Visitor<'de>>(
            self,
            _: V,
        ) -> std::result::Result<V::Value, Self::Error> {
            Err(de::Error::custom("not a struct"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
            option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
            ignored_any
        }
    }

    fn fields<T: for<'de> Deserialize<'de>>() -> Vec<&'static str> {
        let mut v = Vec::new();
        let _ = T::deserialize(Fields(&mut v));
        v
    }

    /// The keys of the reference under `prefix` (`grid.`), one level deep.
    fn documented(prefix: &str) -> Vec<String> {
        let mut v: Vec<String> = FILE_KEYS
            .iter()
            .filter_map(|k| k.key.strip_prefix(prefix))
            .map(|rest| rest.split('.').next().unwrap().to_string())
            .collect();
        if prefix == "search." {
            v.extend(
                crate::params::SEARCH_PARAMS
                    .iter()
                    .map(|p| p.name.to_string()),
            );
        }
        v.sort();
        v.dedup();
        v
    }

    fn sorted(v: Vec<&'static str>) -> Vec<String> {
        let mut v: Vec<String> = v.into_iter().map(String::from).collect();
        v.sort();
        v
    }

    #[test]
    fn the_reference_names_every_key_the_reader_accepts() {
        assert_eq!(sorted(fields::<FileGrid>()), documented("grid."));
        assert_eq!(sorted(fields::<FilePod>()), documented("pod."));
        assert_eq!(sorted(fields::<FileMotion>()), documented("pod.motion."));
        assert_eq!(sorted(fields::<FileRobots>()), documented("robots."));
        assert_eq!(sorted(fields::<FileSearch>()), documented("search."));
        assert_eq!(sorted(fields::<FilePolygon>()), documented("obstacles[k]."));
        assert_eq!(sorted(fields::<Failure>()), documented("failures[k]."));
        assert_eq!(
            sorted(fields::<crate::params::CommCut>()),
            documented("comm_cuts[k].")
        );
        let mut top: Vec<String> = FILE_KEYS
            .iter()
            .map(|k| k.key.split(['.', '[']).next().unwrap().to_string())
            .collect();
        top.push("search".into());
        top.sort();
        top.dedup();
        assert_eq!(sorted(fields::<FileScenario>()), top);
        let g = FILE_KEYS.iter().find(|k| k.key == "pod.gaussians").unwrap();
        for f in fields::<Gaussian>() {
            assert!(g.kind.contains(f), "pod.gaussians: field {f} documented");
        }
    }

    #[test]
    fn every_default_of_a_choice_is_one_of_its_values() {
        for p in crate::params::SEARCH_PARAMS {
            if let crate::params::Bounds::Choice(names) = p.bounds {
                let d = crate::scenario::reference::search_default(p.name);
                assert!(
                    names.iter().any(|n| d == format!("\"{n}\"")),
                    "{}: {d}",
                    p.name
                );
            }
        }
    }
}
