//! Scenarios: the TOML schema, map and POD readers, and validation.
//!
//! ```toml
//! name = "optional name"
//! [grid]
//! map = "obstacles.map"     # MovingAI .map, or a ROS map_server .yaml (+ its image)
//! # or: width = 30, height = 30
//! unknown_free = false      # ROS maps: unknown cells are blocked unless true
//! [[obstacles]]             # any number of simple polygons (non-convex allowed), grid coords
//! points = [[3.0, 4.0], [10.0, 4.0], [10.0, 12.0], [7.0, 8.0]]
//! [pod]
//! file = "pod.npy"          # H x W float32 or float64, [row, col] (C or Fortran order)
//! # or: gaussians = [{ x = 8.0, y = 20.0, sigma = 3.0, weight = 1.0 }]
//! [robots]
//! positions = [[15.2, 14.8], [15.8, 15.1]]   # or: random = 64 (distinct free cells, seeded)
//! # optional, per robot (an array, one value per robot, or one value for all); else the
//! # [search] value: sensing_radius = [1.0, 2.0], u_max = [1.0, 0.5], beta = [0.2, 0.5]
//! [search]
//! beta = 0.2
//! sensing_radius = 1.0
//! u_max = 1.0
//! samples = 390             # or: alpha = 0.01 and confidence = 0.98
//! iterations = 75
//! seed = 1
//! # optional: sensing = "swept" (or "at_goal"), dt = 0.5, max_control_steps = 40
//! #           (0: until every robot reaches its goal), goal_tolerance = 0.05,
//! #           sample_attempts = 64, candidates = 16
//! [[failures]]              # optional, any number: robot 2 stops before iteration 30
//! robot = 2
//! iteration = 30
//! [pod.motion]              # optional: the targets move (crate::motion)
//! drift = [0.3, -0.1]       # cells per time unit [vx, vy]; or: field = "current.npy"
//! diffusion = 0.05          #   (float32 (H, W, 2), [vx, vy] per cell); cells^2 per time unit
//! ```
//! Paths are relative to the scenario file; every file (the scenario, its map, image and POD
//! array) is admitted by [`input`] first (regular files only, a size cap per kind). A cell is
//! an obstacle when the map blocks it or its centre lies inside a polygon (even-odd rule, see
//! [`polygon`]). The POD map is zero on obstacles, and values below `f32::MIN_POSITIVE` become
//! zero; a map with no mass left on a free cell is refused (nothing to search). See
//! [`crate::grid`] for the coordinate convention and [`maps::RosMapInfo`] for metres.
//!
//! Errors name the file, the field in TOML dotted form (`search.u_max`, `failures[1].robot`,
//! `pod.gaussians[0].sigma`) and the value; an unknown key gets the nearest valid key and the
//! keys of its table. Quoted input is cut and escaped ([`input::quote`]), numbers printed with
//! bounded width ([`input::num`]).

pub mod input;
pub mod maps;
pub mod npy;
pub mod polygon;

pub use polygon::rasterize_polygon;

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::motion::MotionModel;
use crate::rng::{below, stream, PhiloxRng};
pub use crate::sensing::SensingMode;
use input::{num, quote};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Smallest control step `dt` (smaller ones only multiply the steps).
pub const MIN_DT: f64 = 1e-4;
/// Largest control step `dt` (time stays finite).
pub const MAX_DT: f64 = 1e4;
/// Largest speed limit `u_max` (cells per time unit).
pub const MAX_SPEED: f64 = 1e6;

/// Most iterations a scenario (or `--iterations`) may ask for.
pub const MAX_ITERATIONS: u64 = 1 << 24;
/// Most Monte Carlo samples per robot.
pub const MAX_SAMPLES: u64 = 1 << 20;
/// Most control steps per iteration.
pub const MAX_CONTROL_STEPS: u64 = 1 << 16;
/// Most rejection tries per sample.
pub const MAX_SAMPLE_ATTEMPTS: u64 = 1 << 16;
/// Most candidates a backend returns per robot.
pub const MAX_CANDIDATES: u64 = 1024;
/// Most robots.
pub const MAX_ROBOTS: u64 = 1 << 20;

/// Largest total of a POD map: every partial sum of the `f32` mass reduction stays finite.
pub const MAX_POD_MASS: f64 = 1e37;
/// Most hidden targets a run may draw (`run --targets`, `compare --targets`).
pub const MAX_TARGETS: usize = 1 << 20;
/// Largest drift speed (`pod.motion.drift` components and `field` values), cells per time unit.
pub const MAX_DRIFT_SPEED: f64 = 1e3;
/// Largest diffusion coefficient (`pod.motion.diffusion`), cells^2 per time unit.
pub const MAX_DIFFUSION: f64 = 1e3;

/// The search parameters (the `[search]` table).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SearchParams {
    /// Decay factor `beta` in `(0, 1]`.
    pub beta: f64,
    /// Sensing radius `R` in cells.
    pub sensing_radius: f64,
    /// Speed limit `u_max`.
    pub u_max: f64,
    /// Monte Carlo samples per robot and iteration, `N`.
    pub samples: usize,
    /// Iterations `T_search`.
    pub iterations: usize,
    /// Seed of every random number.
    pub seed: u64,
    /// Control step.
    pub dt: f64,
    /// Most control steps per iteration.
    pub max_control_steps: u32,
    /// Arrival distance.
    pub goal_tolerance: f64,
    /// Rejection-sampling tries per sample.
    pub sample_attempts: u32,
    /// Candidates the backend returns per robot before the full list is needed.
    pub candidates: usize,
    /// What the robots sense from: their whole path, or the point where they stopped.
    pub sensing: SensingMode,
}

impl Default for SearchParams {
    /// The paper's parameters: beta 0.2, R 1, u_max 1, N 390, 75 iterations.
    fn default() -> Self {
        SearchParams {
            beta: 0.2,
            sensing_radius: 1.0,
            u_max: 1.0,
            samples: 390,
            iterations: 75,
            seed: 1,
            dt: 0.5,
            max_control_steps: 40,
            goal_tolerance: 0.05,
            sample_attempts: 64,
            candidates: 16,
            sensing: SensingMode::Swept,
        }
    }
}

/// Per-robot values that override the `[search]` scalars (the optional `[robots]` arrays of a
/// heterogeneous team): `None` means every robot uses the `[search]` value. The partition
/// stays the Euclidean Voronoi partition of the positions, whatever the robots' sensors and
/// speeds.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct TeamParams {
    /// Sensing radius per robot.
    pub sensing_radius: Option<Vec<f64>>,
    /// Speed limit per robot.
    pub u_max: Option<Vec<f64>>,
    /// Decay factor per robot.
    pub beta: Option<Vec<f64>>,
}

/// The values one robot uses.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RobotParams {
    /// Decay factor `beta`.
    pub beta: f64,
    /// Sensing radius `R`.
    pub sensing_radius: f64,
    /// Speed limit `u_max`.
    pub u_max: f64,
}

/// A robot failure: robot `robot` (its index in the scenario) stops before iteration
/// `iteration` and takes no further part; the others partition its area from then on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Failure {
    /// Robot index (0-based, scenario order).
    pub robot: u32,
    /// The first iteration (0-based) it misses.
    pub iteration: u32,
}

/// A complete scenario: grid, POD map, robots and parameters.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// A name for figures and logs.
    pub name: String,
    /// The grid with its obstacles.
    pub grid: Grid,
    /// Initial POD map, row-major, zero on obstacles.
    pub pod: Vec<f32>,
    /// Robot start positions `(x, y)`.
    pub robots: Vec<[f64; 2]>,
    /// Search parameters.
    pub params: SearchParams,
    /// Per-robot overrides of `beta`, `sensing_radius` and `u_max`.
    pub team: TeamParams,
    /// Robots that fail during the run.
    pub failures: Vec<Failure>,
    /// The file it came from (for error messages); `None` when built in code.
    pub source: Option<PathBuf>,
    /// Where the grid lies in the world, for ROS maps.
    pub ros: Option<maps::RosMapInfo>,
    /// How the targets move (`[pod.motion]`); `None`: they stay put.
    pub motion: Option<MotionModel>,
    /// `Some(n)` when the file placed its `n` robots at random (`robots.random`): then
    /// [`Scenario::with_seed`] draws them again for the new seed.
    pub random_robots: Option<usize>,
}

/// One Gaussian of a POD mixture: `weight * exp(-|q - (x, y)|^2 / (2 sigma^2))`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Gaussian {
    /// Centre x (column).
    pub x: f64,
    /// Centre y (row).
    pub y: f64,
    /// Standard deviation in cells.
    pub sigma: f64,
    /// Peak value.
    #[serde(default = "one")]
    pub weight: f64,
}

fn one() -> f64 {
    1.0
}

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
}

/// Evaluates a Gaussian mixture (plus `floor`) at every cell centre.
pub fn gaussian_pod(grid: &Grid, gaussians: &[Gaussian], floor: f64) -> Vec<f32> {
    let mut pod = vec![0f32; grid.cells()];
    for r in 0..grid.height {
        for c in 0..grid.width {
            let (x, y) = (c as f64 + 0.5, r as f64 + 0.5);
            let v: f64 = floor
                + gaussians
                    .iter()
                    .map(|g| {
                        g.weight
                            * (-((x - g.x).powi(2) + (y - g.y).powi(2)) / (2.0 * g.sigma * g.sigma))
                                .exp()
                    })
                    .sum::<f64>();
            pod[r * grid.width + c] = v as f32;
        }
    }
    pod
}

/// `count` distinct free cells drawn with the counter-based generator (stream
/// [`stream::PLACEMENT`]); robots stand at the cell centres.
pub fn random_positions(grid: &Grid, count: usize, seed: u64) -> Option<Vec<[f64; 2]>> {
    if grid.free_cells() < count {
        return None;
    }
    use rand::RngCore;
    let mut used = std::collections::HashSet::new();
    let mut out = Vec::with_capacity(count);
    let mut rng = PhiloxRng::new(seed, stream::PLACEMENT, 0);
    while out.len() < count {
        let cell = below(rng.next_u32(), grid.cells() as u32) as usize;
        let draw = rng.position();
        if !grid.blocked[cell] && used.insert(cell) {
            out.push([
                (cell % grid.width) as f64 + 0.5,
                (cell / grid.width) as f64 + 0.5,
            ]);
        }
        if draw > 1000 * (count as u32 + 16) {
            // Nearly full grid: take free cells in order to finish.
            for (i, b) in grid.blocked.iter().enumerate() {
                if out.len() == count {
                    break;
                }
                if !*b && used.insert(i) {
                    out.push([(i % grid.width) as f64 + 0.5, (i / grid.width) as f64 + 0.5]);
                }
            }
        }
    }
    Some(out)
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

impl Scenario {
    /// Builds a scenario in code; call [`Scenario::validate`] (done by
    /// [`crate::Simulation::new`]) to check it. The POD map is zeroed on obstacles.
    pub fn new(grid: Grid, mut pod: Vec<f32>, robots: Vec<[f64; 2]>, params: SearchParams) -> Self {
        clean_pod(&grid, &mut pod);
        Scenario {
            name: "scenario".into(),
            grid,
            pod,
            robots,
            params,
            team: TeamParams::default(),
            failures: Vec::new(),
            source: None,
            ros: None,
            motion: None,
            random_robots: None,
        }
    }

    /// The SHA-256 (hex) of the scenario file at `path` and of everything it loads: the TOML
    /// bytes, then the grid (size and obstacles), the POD map and the motion model's field, as
    /// parsed. Two files that give the same digest give the same runs, so a run directory or a
    /// compare sweep is recognised by it even when a map or `.npy` file it names changed.
    pub fn file_digest(path: &Path) -> Result<String> {
        Ok(Self::load_with_digest(path)?.1)
    }

    /// [`Scenario::load`] and [`Scenario::file_digest`] from one read of the file and its maps.
    pub fn load_with_digest(path: &Path) -> Result<(Scenario, String)> {
        let bytes = input::read_input(path, input::InputKind::Toml)?;
        let sc = Self::parse(input::text(path, &bytes)?, path)?;
        let digest = sc.digest(&bytes);
        Ok((sc, digest))
    }

    /// The digest of [`Scenario::file_digest`] for this scenario loaded from a file holding
    /// `toml`: those bytes, then what they loaded (grid, POD map, motion field). Options that
    /// change only parameters or robots ([`Scenario::with_seed`], failures) leave it as it is.
    pub fn digest(&self, toml: &[u8]) -> String {
        use sha2::Digest;
        let mut h = sha2::Sha256::new();
        h.update(toml);
        h.update((self.grid.width as u64).to_le_bytes());
        h.update((self.grid.height as u64).to_le_bytes());
        h.update(
            self.grid
                .blocked
                .iter()
                .map(|&b| b as u8)
                .collect::<Vec<u8>>(),
        );
        for v in &self.pod {
            h.update(v.to_bits().to_le_bytes());
        }
        if let Some(f) = self.motion.as_ref().and_then(|m| m.field.as_ref()) {
            for v in f.iter().flatten() {
                h.update(v.to_bits().to_le_bytes());
            }
        }
        format!("{:x}", h.finalize())
    }

    /// The scenario with `search.seed = seed`; robots the file placed at random
    /// (`robots.random`) are drawn again from the new seed, so that every seed of a sweep
    /// (`run --seed`, `compare --seeds`) also starts the team somewhere else.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.params.seed = seed;
        if let Some(n) = self.random_robots {
            if let Some(p) = random_positions(&self.grid, n, seed) {
                self.robots = p;
            }
        }
        self
    }

    /// Blocks every cell whose centre lies inside the simple polygon `polygon` (grid
    /// coordinates, at least three finite points) and zeroes the POD map there.
    pub fn add_obstacle(&mut self, polygon: &[nalgebra::Point2<f64>]) -> Result<()> {
        let pts: Vec<[f64; 2]> = polygon.iter().map(|p| [p.x, p.y]).collect();
        if pts.len() < 3 || pts.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "<scenario>",
                "obstacle",
                format!(
                    "a polygon needs at least three finite points, got {} points",
                    pts.len()
                ),
            ));
        }
        rasterize_polygon(&mut self.grid, &pts);
        clean_pod(&self.grid, &mut self.pod);
        Ok(())
    }

    /// The values robot `i` (scenario index) uses: its `[robots]` entry where the team is
    /// heterogeneous, else the `[search]` value.
    pub fn robot_params(&self, i: usize) -> RobotParams {
        let pick =
            |v: &Option<Vec<f64>>, d: f64| v.as_ref().and_then(|v| v.get(i).copied()).unwrap_or(d);
        RobotParams {
            beta: pick(&self.team.beta, self.params.beta),
            sensing_radius: pick(&self.team.sensing_radius, self.params.sensing_radius),
            u_max: pick(&self.team.u_max, self.params.u_max),
        }
    }

    /// Loads a scenario file (see the module docs for the schema).
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario> {
        let path = path.as_ref();
        let bytes = input::read_input(path, input::InputKind::Toml)?;
        Self::parse(input::text(path, &bytes)?, path)
    }

    /// Parses scenario TOML `text` as if it were the file `path` (relative paths inside it
    /// are taken from `path`'s folder; errors name `path`). A leading byte-order mark is
    /// ignored. Touches the filesystem only for the map and POD files the text names.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario> {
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

    /// The cell (row-major index) each robot starts in: its first home cell
    /// ([`crate::voronoi`]). Call on a validated scenario (robots on the grid).
    pub fn home_cells(&self) -> Vec<u32> {
        self.robots
            .iter()
            .map(|p| {
                let (r, c) = self
                    .grid
                    .cell_of(p[0], p[1])
                    .expect("robot on the grid (validated)");
                self.grid.index(r, c) as u32
            })
            .collect()
    }

    /// Checks every value; errors name the file, the field and the value.
    pub fn validate(&self) -> Result<()> {
        let file = self
            .source
            .clone()
            .unwrap_or_else(|| PathBuf::from("<scenario>"));
        self.validate_grid(&file)?;
        self.validate_pod(&file)?;
        self.validate_search(&file)?;
        self.validate_team(&file)?;
        self.validate_failures(&file)?;
        self.validate_steps(&file)?;
        if let Some(m) = &self.motion {
            check_motion(&file, m, &self.grid, &self.params)?;
        }
        self.validate_positions(&file)
    }

    /// The grid: its size and obstacle mask.
    fn validate_grid(&self, file: &Path) -> Result<()> {
        let g = &self.grid;
        if g.width == 0
            || g.height == 0
            || g.width > crate::grid::MAX_SIDE
            || g.height > crate::grid::MAX_SIDE
        {
            return Err(Error::invalid(
                file,
                "grid",
                format!(
                    "size {} x {} outside 1..={}",
                    g.width,
                    g.height,
                    crate::grid::MAX_SIDE
                ),
            ));
        }
        if g.blocked.len() != g.cells() {
            return Err(Error::invalid(
                file,
                "grid",
                "obstacle mask size does not match width x height",
            ));
        }
        Ok(())
    }

    /// The POD map: its size, its values, a total the `f32` sums can hold, and some mass on
    /// a free cell to search for.
    fn validate_pod(&self, file: &Path) -> Result<()> {
        let g = &self.grid;
        let inv = |msg: String| Err(Error::invalid(file, "pod", msg));
        if self.pod.len() != g.cells() {
            return inv(format!(
                "{} values for a {} x {} grid",
                self.pod.len(),
                g.width,
                g.height
            ));
        }
        if let Some((i, v)) = self
            .pod
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
        {
            return inv(format!(
                "value {} at [{}, {}] is negative or not finite",
                num32(*v),
                i / g.width,
                i % g.width
            ));
        }
        // the remaining-mass reduction adds cells in f32 (the same tree on every backend): keep
        // every partial sum finite, so the detected fraction is never NaN
        let total: f64 = self.pod.iter().map(|&v| v as f64).sum();
        if total > MAX_POD_MASS {
            return inv(format!(
                "the map's total {total:e} exceeds {MAX_POD_MASS:e} (sums in f32 would overflow); only relative values matter: scale the map down"
            ));
        }
        let mass = self
            .pod
            .iter()
            .zip(&g.blocked)
            .any(|(&v, &b)| !b && v > 0.0);
        if !mass {
            return inv(
                "the map has no probability mass on free cells (values below about 1.2e-38, the \
                 smallest normal float32, count as 0): nothing to search"
                    .into(),
            );
        }
        Ok(())
    }

    /// The counts and scalars of `[search]`, and the number of robots.
    fn validate_search(&self, file: &Path) -> Result<()> {
        let p = &self.params;
        for (field, v, hi) in [
            ("search.iterations", p.iterations as u64, MAX_ITERATIONS),
            ("search.samples", p.samples as u64, MAX_SAMPLES),
            (
                "search.max_control_steps",
                p.max_control_steps as u64,
                MAX_CONTROL_STEPS,
            ),
            ("search.candidates", p.candidates as u64, MAX_CANDIDATES),
            (
                "search.sample_attempts",
                p.sample_attempts as u64,
                MAX_SAMPLE_ATTEMPTS,
            ),
            ("robots", self.robots.len() as u64, MAX_ROBOTS),
        ] {
            if v > hi {
                return Err(Error::invalid(
                    file,
                    field,
                    format!("{v} is more than the {hi} allowed"),
                ));
            }
        }
        check_beta(file, "search.beta", p.beta)?;
        check_radius(file, "search.sensing_radius", p.sensing_radius)?;
        check_speed(file, "search.u_max", p.u_max)
    }

    /// The per-robot values of `[robots]`: one per robot, each in its range.
    fn validate_team(&self, file: &Path) -> Result<()> {
        let n = self.robots.len();
        for (name, values, check) in [
            (
                "beta",
                &self.team.beta,
                check_beta as fn(&Path, &str, f64) -> Result<()>,
            ),
            ("sensing_radius", &self.team.sensing_radius, check_radius),
            ("u_max", &self.team.u_max, check_speed),
        ] {
            let Some(v) = values else { continue };
            if v.len() != n {
                return Err(Error::invalid(
                    file,
                    format!("robots.{name}"),
                    format!(
                        "{} values for {n} robots: give one per robot, or one for all",
                        v.len()
                    ),
                ));
            }
            for (i, &x) in v.iter().enumerate() {
                check(file, &format!("robots.{name}[{i}]"), x)?;
            }
        }
        Ok(())
    }

    /// The `[[failures]]`: existing robots, each failing once, and at least one left.
    fn validate_failures(&self, file: &Path) -> Result<()> {
        let n = self.robots.len();
        let mut failed = std::collections::HashSet::new();
        for (k, fl) in self.failures.iter().enumerate() {
            if fl.robot as usize >= n {
                return Err(Error::invalid(
                    file,
                    format!("failures[{k}].robot"),
                    format!(
                        "robot {} does not exist: the scenario has {n} robots (0..={})",
                        fl.robot,
                        n.saturating_sub(1)
                    ),
                ));
            }
            if !failed.insert(fl.robot) {
                return Err(Error::invalid(
                    file,
                    format!("failures[{k}].robot"),
                    format!("robot {} fails twice", fl.robot),
                ));
            }
        }
        if n > 0 && failed.len() == n {
            return Err(Error::invalid(
                file,
                "failures",
                format!("all {n} robots fail; at least one must keep searching"),
            ));
        }
        Ok(())
    }

    /// The control and sampling settings of `[search]`, and that there is a robot.
    fn validate_steps(&self, file: &Path) -> Result<()> {
        let p = &self.params;
        let inv = |field: &str, msg: String| Err(Error::invalid(file, field, msg));
        if !(p.dt >= MIN_DT && p.dt <= MAX_DT) {
            return inv(
                "search.dt",
                format!("must be in [{MIN_DT:e}, {MAX_DT:e}], got {}", num(p.dt)),
            );
        }
        if !(p.goal_tolerance >= 0.0 && p.goal_tolerance < 1.0) {
            return inv(
                "search.goal_tolerance",
                format!(
                    "must be in [0, 1) (the final leg to the sampled cell starts within one cell of its corner), got {}",
                    num(p.goal_tolerance)
                ),
            );
        }
        if p.samples == 0 {
            return inv("search.samples", "must be at least 1".into());
        }
        if p.sample_attempts == 0 || p.candidates == 0 {
            return inv(
                "search",
                "sample_attempts and candidates must be at least 1".into(),
            );
        }
        if self.robots.is_empty() {
            return inv("robots", "at least one robot is needed".into());
        }
        Ok(())
    }

    /// The robots' start positions: on the grid, in free cells, one robot per cell.
    fn validate_positions(&self, file: &Path) -> Result<()> {
        let g = &self.grid;
        let mut cells = std::collections::HashMap::new();
        for (i, r) in self.robots.iter().enumerate() {
            let field = format!("robots.positions[{i}]");
            let at = format!("({}, {})", num(r[0]), num(r[1]));
            let Some((row, col)) = g
                .cell_of(r[0], r[1])
                .filter(|_| r[0].is_finite() && r[1].is_finite())
            else {
                return Err(Error::invalid(
                    file,
                    field,
                    format!("{at} is outside the {} x {} grid", g.width, g.height),
                ));
            };
            if !g.is_free(row, col) {
                return Err(Error::invalid(
                    file,
                    field,
                    format!("{at} is inside an obstacle (cell row {row}, col {col})"),
                ));
            }
            if let Some(j) = cells.insert((row, col), i) {
                return Err(Error::invalid(
                    file,
                    field,
                    format!(
                        "{at} shares cell (row {row}, col {col}) with robot {j}; robots need \
                         distinct cells"
                    ),
                ));
            }
        }
        Ok(())
    }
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
            crate::admission::check(path, "grid", crate::admission::estimate(cells, 0, 0))?;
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

fn check_diffusion(file: &Path, d: f64) -> Result<()> {
    if !(0.0..=MAX_DIFFUSION).contains(&d) {
        return Err(Error::invalid(
            file,
            "pod.motion.diffusion",
            format!(
                "must be in [0, {MAX_DIFFUSION}] cells^2 per time unit, got {}",
                num(d)
            ),
        ));
    }
    Ok(())
}

fn check_drift(file: &Path, v: [f64; 2]) -> Result<()> {
    if let Some(x) = v
        .iter()
        .find(|x| !(0.0..=MAX_DRIFT_SPEED).contains(&x.abs()))
    {
        return Err(Error::invalid(
            file,
            "pod.motion.drift",
            format!(
                "components must be finite, of magnitude at most {MAX_DRIFT_SPEED} cells per time unit, got {}",
                num(*x)
            ),
        ));
    }
    Ok(())
}

fn check_field(file: &Path, field: &[[f32; 2]], w: usize) -> Result<()> {
    let bad = field.iter().enumerate().find_map(|(i, v)| {
        (0..2)
            .find(|&k| !(0.0..=MAX_DRIFT_SPEED).contains(&(v[k] as f64).abs()))
            .map(|k| (i, k, v[k]))
    });
    if let Some((i, k, v)) = bad {
        return Err(Error::invalid(
            file,
            "pod.motion.field",
            format!(
                "value {} at [{}, {}, {k}] is not finite or of magnitude above {MAX_DRIFT_SPEED} cells per time unit",
                num(v as f64),
                i / w,
                i % w
            ),
        ));
    }
    Ok(())
}

/// Checks a motion model built in code (values, the field's size) and that the longest
/// iteration the control law can take ([`SearchParams::max_control_steps`] x `dt`) needs at
/// most [`crate::motion::MAX_SUBSTEPS`] sub-steps.
fn check_motion(file: &Path, m: &MotionModel, grid: &Grid, p: &SearchParams) -> Result<()> {
    check_diffusion(file, m.diffusion)?;
    check_drift(file, m.drift)?;
    if let Some(f) = &m.field {
        let at = m.field_file.as_deref().unwrap_or(file);
        if f.len() != grid.cells() {
            return Err(Error::invalid(
                at,
                "pod.motion.field",
                format!("{} velocities for {} cells", f.len(), grid.cells()),
            ));
        }
        if m.drift != [0.0, 0.0] {
            return Err(Error::invalid(
                file,
                "pod.motion",
                "give either `drift` (uniform) or `field` (per cell), not both",
            ));
        }
        check_field(at, f, grid.width)?;
    }
    if p.max_control_steps > 0 {
        let longest = p.max_control_steps as f64 * p.dt;
        crate::motion::MotionRates::new(grid, m)
            .substeps(longest)
            .map_err(|e| Error::invalid(file, "pod.motion", e.to_string()))?;
    }
    Ok(())
}

/// The sample count `N = ceil(ln(1 - confidence) / ln(1 - alpha))` of
/// [`crate::sampling::sample_count`], when `alpha` and `confidence` are in `(0, 1)` and give
/// `1..=MAX_SAMPLES` samples; errors name the field the user wrote (`search.alpha`,
/// `search.confidence`), its value and the rule.
fn samples_from(a: f64, c: f64, path: &Path) -> Result<usize> {
    if !(a > 0.0 && a < 1.0) {
        return Err(Error::invalid(
            path,
            "search.alpha",
            format!("must be in (0, 1), got {}", num(a)),
        ));
    }
    if !(c > 0.0 && c < 1.0) {
        return Err(Error::invalid(
            path,
            "search.confidence",
            format!("must be in (0, 1), got {}", num(c)),
        ));
    }
    // the same expression as sample_count, before its cast (which saturates)
    let n = ((1.0 - c).ln() / (1.0 - a).ln()).ceil();
    if n > MAX_SAMPLES as f64 || (1.0 - a).ln() == 0.0 {
        // the smallest alpha that needs at most MAX_SAMPLES samples at this confidence
        let least = -((1.0 - c).ln() / MAX_SAMPLES as f64).exp_m1();
        return Err(Error::invalid(
            path,
            "search.alpha",
            format!(
                "{} with confidence {} needs more than {MAX_SAMPLES} samples \
                 (N = ceil(ln(1 - confidence) / ln(1 - alpha))); alpha must be at least about \
                 {least:.3e} here",
                num(a),
                num(c),
            ),
        ));
    }
    // n is not NaN: ln(1 - alpha) < 0 here, and ln(1 - confidence) is finite and <= 0
    if n < 1.0 {
        return Err(Error::invalid(
            path,
            "search.confidence",
            format!(
                "{} is too small: with alpha {} it asks for no sample \
                 (N = ceil(ln(1 - confidence) / ln(1 - alpha)) must be at least 1)",
                num(c),
                num(a)
            ),
        ));
    }
    Ok(crate::sampling::sample_count(a, c))
}

/// The `[search]` table.
fn parse_search(s: &FileSearch, path: &Path) -> Result<SearchParams> {
    let samples = match (s.samples, s.alpha, s.confidence) {
        (Some(n), None, None) => {
            int_field(path, "search.samples", n, 1, MAX_SAMPLES as i64)? as usize
        }
        (None, Some(a), Some(c)) => samples_from(a, c, path)?,
        _ => {
            return Err(Error::invalid(
                path,
                "search.samples",
                "give either `samples` or both `alpha` and `confidence`",
            ))
        }
    };
    let d = SearchParams::default();
    let params = SearchParams {
        beta: s.beta,
        sensing_radius: s.sensing_radius,
        u_max: s.u_max,
        samples,
        iterations: int_field(
            path,
            "search.iterations",
            s.iterations,
            0,
            MAX_ITERATIONS as i64,
        )? as usize,
        seed: s.seed,
        dt: s.dt.unwrap_or(d.dt),
        max_control_steps: match s.max_control_steps {
            Some(v) => int_field(
                path,
                "search.max_control_steps",
                v,
                0,
                MAX_CONTROL_STEPS as i64,
            )? as u32,
            None => d.max_control_steps,
        },
        goal_tolerance: s.goal_tolerance.unwrap_or(d.goal_tolerance),
        sample_attempts: match s.sample_attempts {
            Some(v) => int_field(
                path,
                "search.sample_attempts",
                v,
                1,
                MAX_SAMPLE_ATTEMPTS as i64,
            )? as u32,
            None => d.sample_attempts,
        },
        candidates: match s.candidates {
            Some(v) => int_field(path, "search.candidates", v, 1, MAX_CANDIDATES as i64)? as usize,
            None => d.candidates,
        },
        sensing: match s.sensing.as_deref() {
            None => d.sensing,
            Some("swept") => SensingMode::Swept,
            Some("at_goal") => SensingMode::AtGoal,
            Some(other) => {
                return Err(Error::invalid(
                    path,
                    "search.sensing",
                    format!("`{}`: expected \"swept\" or \"at_goal\"", quote(other)),
                ))
            }
        },
    };
    Ok(params)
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

fn check_beta(file: &Path, field: &str, v: f64) -> Result<()> {
    if !(v > 0.0 && v <= 1.0) {
        return Err(Error::invalid(
            file,
            field,
            format!("must be in (0, 1], got {}", num(v)),
        ));
    }
    Ok(())
}

fn check_radius(file: &Path, field: &str, v: f64) -> Result<()> {
    if !(v > 0.0 && v <= crate::sensing::MAX_RADIUS) {
        return Err(Error::invalid(
            file,
            field,
            format!(
                "must be in (0, {}], got {}",
                crate::sensing::MAX_RADIUS,
                num(v)
            ),
        ));
    }
    Ok(())
}

fn check_speed(file: &Path, field: &str, v: f64) -> Result<()> {
    if !(v > 0.0 && v <= MAX_SPEED) {
        return Err(Error::invalid(
            file,
            field,
            format!("must be in (0, {MAX_SPEED:e}], got {}", num(v)),
        ));
    }
    Ok(())
}

/// A `float32` value for a message, with bounded width: [`num`]'s rule on `f32`'s shortest
/// form (so `3.4e38`, not 39 digits, and `0.1`, not the digits of its `f64` widening).
fn num32(v: f32) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e6 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// One line for a TOML syntax or type error: the field (the table, key and array elements at
/// the error, [`TomlPlace`]), the parser's message and the position. A missing field is named
/// in full (`search.u_max`: missing); an unknown key gets the nearest valid key and the full
/// list of the keys of its table.
fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> Error {
    let raw = e.message().lines().next().unwrap_or("invalid TOML");
    let place = e.span().map(|s| TomlPlace::of(text, s.start));
    let at = place
        .as_ref()
        .map(|p| format!("line {}, column {}", p.line, p.col));
    let within = place.as_ref().map_or("", |p| p.path.as_str());
    if let Some(name) = raw
        .strip_prefix("missing field `")
        .and_then(|r| r.strip_suffix('`'))
    {
        let msg = match &at {
            Some(at) if !within.is_empty() => format!("missing (in the table at {at})"),
            _ => "missing".to_string(),
        };
        return Error::invalid(path, quote(&join_key(within, name)), msg);
    }
    if let Some((key, valid)) = unknown_field(raw) {
        // the error points at the key itself: its table is the path without it
        let table = within
            .strip_suffix(key)
            .map(|t| t.strip_suffix('.').unwrap_or(t))
            .unwrap_or(within);
        let msg = unknown_key(key, &valid, table, at.as_deref());
        return Error::invalid(path, quote(&join_key(table, key)), msg);
    }
    let msg = quote(&tidy_floats(raw));
    match at {
        Some(at) if !within.is_empty() => {
            Error::invalid(path, quote(within), format!("{msg} ({at})"))
        }
        Some(at) => Error::format(path, format!("{msg} ({at})")),
        None => Error::format(path, msg),
    }
}

/// The message for an unknown `key` of `table` (`""`: the top level), whose keys are
/// `valid`: the nearest valid key when one is close ([`nearest_key`]) and the whole list.
fn unknown_key(key: &str, valid: &[&str], table: &str, at: Option<&str>) -> String {
    let mut msg = "unknown key".to_string();
    if let Some(at) = at {
        msg += &format!(" ({at})");
    }
    msg += match nearest_key(key, valid) {
        Some(best) => format!("; did you mean `{best}`? "),
        None => "; ".to_string(),
    }
    .as_str();
    let list = valid.join(", ");
    match (table.is_empty(), valid.is_empty()) {
        (_, true) => msg + &format!("`{}` takes no keys", quote(table)),
        (true, false) => msg + &format!("valid top-level keys: {list}"),
        (false, false) => msg + &format!("valid keys of `{}`: {list}", quote(table)),
    }
}

/// The key and the valid keys of serde's "unknown field `k`, expected one of `a`, `b`" (or
/// "expected `a`", "expected `a` or `b`", "there are no fields").
fn unknown_field(msg: &str) -> Option<(&str, Vec<&str>)> {
    let rest = msg.strip_prefix("unknown field `")?;
    if let Some(k) = rest.strip_suffix("`, there are no fields") {
        return Some((k, Vec::new()));
    }
    let at = rest.rfind("`, expected ")?;
    let valid = rest[at + "`, expected ".len()..]
        .split('`')
        .skip(1)
        .step_by(2)
        .collect();
    Some((&rest[..at], valid))
}

/// The valid key nearest to `key` by edit distance (case ignored), if it is close: at most
/// two edits or a third of the key, or one contains the other.
fn nearest_key<'a>(key: &str, valid: &[&'a str]) -> Option<&'a str> {
    if key.chars().count() > 64 {
        return None;
    }
    let k = key.to_lowercase();
    let (d, best) = valid
        .iter()
        .map(|v| (edit_distance(&k, &v.to_lowercase()), *v))
        .min_by_key(|(d, _)| *d)?;
    let contains = k.len() >= 3 && (best.contains(k.as_str()) || k.contains(best));
    (d <= (k.chars().count() / 3).max(2) || contains).then_some(best)
}

/// The Levenshtein distance between `a` and `b` (insertions, deletions, substitutions).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let next = (diag + (ca != *cb) as usize)
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diag = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

/// `msg` with serde's `floating point `...`` value in bounded width ([`num`]): serde
/// prints `1e308` with all its 309 digits.
fn tidy_floats(msg: &str) -> String {
    const TAG: &str = "floating point `";
    let Some(start) = msg.find(TAG).map(|i| i + TAG.len()) else {
        return msg.to_string();
    };
    let Some(len) = msg[start..].find('`') else {
        return msg.to_string();
    };
    match msg[start..start + len].parse::<f64>() {
        Ok(v) => format!("{}{}{}", &msg[..start], num(v), &msg[start + len..]),
        Err(_) => msg.to_string(),
    }
}

/// Where a byte offset of scenario TOML lies, for a message: line and column (1-based, in
/// characters) and the dotted path of the table, key and array elements it is in
/// (`search.beta`, `failures[1]`, `pod.gaussians[0].sigma`, `robots.positions[2][1]`).
struct TomlPlace {
    line: usize,
    col: usize,
    path: String,
}

impl TomlPlace {
    fn of(text: &str, offset: usize) -> TomlPlace {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        TomlPlace {
            line: before.matches('\n').count() + 1,
            col: before[line_start..].chars().count() + 1,
            path: toml_path(text, offset),
        }
    }
}

/// `table.key` (`key` at the top level, `table` for an empty key).
fn join_key(table: &str, key: &str) -> String {
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key.to_string(),
        (false, true) => table.to_string(),
        (false, false) => format!("{table}.{key}"),
    }
}

/// A TOML key as written (`a`, `"a b"`, `a . b`) in dotted form without quotes.
fn clean_key(k: &str) -> String {
    k.split('.')
        .map(|p| p.trim().trim_matches(|c| c == '"' || c == '\''))
        .collect::<Vec<_>>()
        .join(".")
}

/// The table a header line `[a.b]` or `[[a]]` (`t`, without its indentation) names, in
/// dotted form, and whether it is an array of tables; `None` when `t` is no header.
fn toml_header(t: &str) -> Option<(String, bool)> {
    let t = t.strip_prefix('[')?;
    let (inner, aot) = match t.strip_prefix('[') {
        Some(r) => (r, true),
        None => (t, false),
    };
    let close = if aot { "]]" } else { "]" };
    let end = inner.find(close)?;
    let rest = inner[end + close.len()..].trim();
    let name = inner[..end].trim();
    (!name.is_empty() && (rest.is_empty() || rest.starts_with('#'))).then(|| (clean_key(name), aot))
}

/// The end of the string that starts with the quote `b[i]` (basic or literal, one line or
/// three quotes): the index after its closing quote, the line break or the text.
fn skip_string(b: &[u8], i: usize) -> usize {
    let q = b[i];
    let triple = b[i..].starts_with(&[q, q, q]);
    let mut j = i + if triple { 3 } else { 1 };
    while j < b.len() {
        if q == b'"' && b[j] == b'\\' {
            j += 2;
            continue;
        }
        if triple && b[j..].starts_with(&[q, q, q]) {
            return j + 3;
        }
        if !triple && (b[j] == q || b[j] == b'\n') {
            return j + (b[j] == q) as usize;
        }
        j += 1;
    }
    b.len()
}

/// The first `c` of line `t` outside strings and comments.
fn find_unquoted(t: &str, c: u8) -> Option<usize> {
    let b = t.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'"' | b'\'' => {
                i = skip_string(b, i);
                continue;
            }
            b'#' => return None,
            x if x == c => return Some(i),
            _ => {}
        }
        i += 1;
    }
    None
}

/// The path of the table, key and array elements at byte `offset` of `text` (see
/// [`TomlPlace`]), from the lines before it: headers set the table (with its element index
/// for an array of tables), `key =` lines the key, and brackets, braces and commas inside a
/// value the elements ([`scan_value`]).
fn toml_path(text: &str, offset: usize) -> String {
    let mut table = String::new();
    let mut arrays: std::collections::HashMap<String, usize> = Default::default();
    let mut pos = 0;
    while pos < text.len() && pos <= offset {
        let end = text[pos..].find('\n').map_or(text.len(), |i| pos + i);
        let line = &text[pos..end];
        let t = line.trim_start();
        let lead = end - t.len();
        if let Some((name, aot)) = toml_header(t) {
            table = if aot {
                let n = arrays.entry(name.clone()).or_insert(0);
                *n += 1;
                format!("{name}[{}]", *n - 1)
            } else {
                name
            };
        } else if let Some(eq) = find_unquoted(t, b'=') {
            if offset <= lead + eq {
                // at the key: a dotted key up to the part the offset is in
                let rel = offset.saturating_sub(lead);
                let part = t[rel..eq].find('.').map_or(eq, |i| rel + i);
                return join_key(&table, &clean_key(&t[..part]));
            }
            let key = join_key(&table, &clean_key(&t[..eq]));
            match scan_value(text, lead + eq + 1, offset) {
                Ok(frames) => return with_frames(key, &frames),
                Err(next) => {
                    pos = next;
                    continue;
                }
            }
        }
        if offset <= end {
            break;
        }
        pos = end + 1;
    }
    table
}

/// One level of a value being scanned: an array (the index of its current element) or an
/// inline table (the key of its current entry, once its `=` is seen).
enum Frame {
    Array(usize),
    Table(Option<String>),
}

/// `path` with the elements and keys of `frames` (`[2]`, `.sigma`).
fn with_frames(mut path: String, frames: &[Frame]) -> String {
    for f in frames {
        match f {
            Frame::Array(i) => path += &format!("[{i}]"),
            Frame::Table(Some(k)) => path += &format!(".{k}"),
            Frame::Table(None) => {}
        }
    }
    path
}

/// Scans the value that starts at byte `from` of `text` (after a key's `=`): `Ok` with the
/// arrays and inline tables open at `offset` when the value reaches it, else `Err` with where
/// the line after the value starts.
fn scan_value(text: &str, from: usize, offset: usize) -> std::result::Result<Vec<Frame>, usize> {
    let b = text.as_bytes();
    let mut frames: Vec<Frame> = Vec::new();
    let mut key_start = from;
    let mut i = from;
    while i < b.len() && i < offset {
        match b[i] {
            b'\n' if frames.is_empty() => return Err(i + 1),
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'"' | b'\'' => {
                i = skip_string(b, i);
                continue;
            }
            b'[' => frames.push(Frame::Array(0)),
            b'{' => {
                frames.push(Frame::Table(None));
                key_start = i + 1;
            }
            b']' | b'}' => {
                frames.pop();
            }
            b',' => match frames.last_mut() {
                Some(Frame::Array(n)) => *n += 1,
                Some(Frame::Table(k)) => {
                    *k = None;
                    key_start = i + 1;
                }
                None => {}
            },
            b'=' => {
                if let Some(Frame::Table(k @ None)) = frames.last_mut() {
                    *k = Some(clean_key(&text[key_start..i]));
                }
            }
            _ => {}
        }
        i += 1;
    }
    if i >= offset {
        Ok(frames)
    } else {
        Err(b.len())
    }
}

/// Zeroes the map on obstacles and flushes values below `f32::MIN_POSITIVE` to zero.
fn clean_pod(grid: &Grid, pod: &mut [f32]) {
    if pod.len() != grid.cells() {
        return;
    }
    for (v, &b) in pod.iter_mut().zip(&grid.blocked) {
        if b || (*v >= 0.0 && *v < f32::MIN_POSITIVE) {
            *v = 0.0;
        }
    }
}

/// The text of a synthetic scenario: a `size x size` grid with `size / 40` random non-convex
/// polygons (L shapes and arches), eight Gaussian hot spots and `robots` robots at random free
/// cells, all drawn with the counter-based generator from `seed` (`podsearch generate`).
pub fn synthetic_toml(size: usize, robots: usize, seed: u64, iterations: usize) -> String {
    use rand::RngCore;
    use std::fmt::Write;
    let mut rng = PhiloxRng::new(seed, stream::PLACEMENT, 1);
    let mut unit = || rng.next_u32() as f64 / 4294967296.0;
    let s = size as f64;
    let mut t = String::new();
    let _ = writeln!(t, "# Generated by `podsearch generate --size {size} --robots {robots} --seed {seed} --iterations {iterations}`.");
    let _ = writeln!(
        t,
        "name = \"synthetic-{size}-{robots}\"\n\n[grid]\nwidth = {size}\nheight = {size}\n"
    );
    for _ in 0..(size / 40).max(1) {
        let (x, y) = (unit() * s * 0.9, unit() * s * 0.9);
        let (a, mut b) = (
            (0.02 + unit() * 0.05) * s,
            (0.005 + unit() * 0.01) * s + 1.0,
        );
        let l_shape = unit() < 0.5;
        // Keep the outline simple (obstacles must not self-intersect): the arms of an L need
        // b < a, the legs of an arch 2 b < a; thinner arms only where they would overlap.
        if (l_shape && a < b + 0.1) || (!l_shape && a < 2.0 * b + 0.1) {
            b = a / 3.0;
        }
        let pts = if l_shape {
            // L shape
            vec![
                [x, y],
                [x + a, y],
                [x + a, y + b],
                [x + b, y + b],
                [x + b, y + a],
                [x, y + a],
            ]
        } else {
            // arch
            vec![
                [x, y],
                [x + a, y],
                [x + a, y + a],
                [x + a - b, y + a],
                [x + a - b, y + b],
                [x + b, y + b],
                [x + b, y + a],
                [x, y + a],
            ]
        };
        let list: Vec<String> = pts
            .iter()
            .map(|p| format!("[{:.2}, {:.2}]", p[0].min(s), p[1].min(s)))
            .collect();
        let _ = writeln!(t, "[[obstacles]]\npoints = [{}]\n", list.join(", "));
    }
    let _ = writeln!(t, "[pod]\nfloor = 0.01\ngaussians = [");
    for _ in 0..8 {
        let _ = writeln!(
            t,
            "  {{ x = {:.1}, y = {:.1}, sigma = {:.1}, weight = {:.2} }},",
            unit() * s,
            unit() * s,
            (0.03 + unit() * 0.08) * s,
            0.3 + unit() * 0.7
        );
    }
    let _ = writeln!(t, "]\n\n[robots]\nrandom = {robots}\n");
    let _ = writeln!(
        t,
        "[search]\nbeta = 0.2\nsensing_radius = 2.0\nu_max = 1.0\nalpha = 0.01\nconfidence = 0.98\niterations = {iterations}\nseed = {seed}"
    );
    t
}
