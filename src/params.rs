//! Parameters: the core parameter types (the `[search]` values, a team's per-robot values,
//! failures), the bounds of every parameter, defined once in [`SEARCH_PARAMS`], and the one
//! function that sets a parameter by name, [`set`], which the scenario reader (its
//! `[search]` table), the command line's flags (`--seed`, `--iterations`, `--sensing`) and
//! Python's keywords all call. [`check`] and [`check_team`] hold a built [`SearchParams`] and
//! [`TeamParams`] to the same bounds ([`crate::Scenario::validate`] runs them, so a scenario
//! built in code passes the same rules as one read from a file).
//!
//! Errors are [`ParamError`]s that name the field in the scenario file's dotted form
//! (`search.beta`, `robots.u_max[3]`) and the value; the caller adds where it came from (the
//! file, the flag, the keyword).

use crate::error::Error;
use crate::scenario::input::num;
pub use crate::sensing::SensingMode;
use crate::sensing::MAX_RADIUS;
use std::path::Path;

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
/// Most hidden targets a run may draw.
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
    /// When the robots replan: together, once the slowest arrives (the paper), or each the
    /// moment it arrives ([`Execution`]).
    pub execution: Execution,
    /// The regions the robots search in ([`Partition`]).
    pub partition: Partition,
    /// Who plans: one planner for the team, or each robot on board from what it has heard
    /// ([`Coordination`], [`crate::agent`]).
    pub coordination: Coordination,
    /// Decentralized: the range of a radio link, cells (`inf`: every robot hears every robot).
    pub comm_range: f64,
    /// Decentralized: whether walls block links ([`CommModel`]).
    pub comm_model: CommModel,
    /// Decentralized: the time a message takes to arrive, time units.
    pub comm_latency: f64,
    /// Decentralized: the probability that one message on one link is lost.
    pub comm_loss: f64,
    /// Decentralized: a robot not heard of for this long is taken for failed (time units;
    /// `inf`: never).
    pub comm_timeout: f64,
}

/// Who plans the robots' goals (`search.coordination`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Coordination {
    /// One planner sees every robot and the one map (the simulation's own view).
    #[default]
    Central,
    /// Each robot is an [`crate::agent::Agent`]: it plans from its own map and the positions
    /// it has heard over the links (`comm_*`), and shares its sensing as messages.
    Decentralized,
}

/// Which robots can hear each other (`search.comm_model`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CommModel {
    /// Every pair within `comm_range` of each other.
    #[default]
    Disc,
    /// Every pair within `comm_range` whose straight line crosses no obstacle cell.
    Sight,
}

/// When robots replan (`search.execution`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Execution {
    /// The paper's iteration: every robot plans, drives and senses; the iteration lasts as
    /// long as its slowest robot, the others wait at their goals.
    #[default]
    Sync,
    /// Each robot replans the moment it reaches its goal (or runs out of control steps); an
    /// iteration ends at the next such event ([`crate::sim`], "Asynchronous execution").
    Async,
}

/// The partition the robots' regions come from (`search.partition`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Partition {
    /// The paper's: every cell to the robot nearest in straight-line distance
    /// ([`crate::voronoi`]); a region may hold pockets behind walls the robot cannot reach.
    #[default]
    Euclidean,
    /// Every free cell to the robot fewest 4-connected steps away over free cells
    /// ([`crate::geodesic`]): every cell of a region is reachable by its robot.
    Geodesic,
}

crate::error::named_choice!(Execution, "execution", [Sync => "sync", Async => "async"]);
crate::error::named_choice!(Partition, "partition", [Euclidean => "euclidean", Geodesic => "geodesic"]);
crate::error::named_choice!(Coordination, "coordination", [Central => "central", Decentralized => "decentralized"]);
crate::error::named_choice!(CommModel, "comm model", [Disc => "disc", Sight => "sight"]);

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
            execution: Execution::Sync,
            partition: Partition::Euclidean,
            coordination: Coordination::Central,
            comm_range: f64::INFINITY,
            comm_model: CommModel::Disc,
            comm_latency: 0.0,
            comm_loss: 0.0,
            comm_timeout: 30.0,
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Failure {
    /// Robot index (0-based, scenario order).
    pub robot: u32,
    /// The first iteration (0-based) it misses.
    pub iteration: u32,
}

/// A scheduled radio partition of a decentralized run (`[[comm_cuts]]`): from search time
/// `start` until `end`, no message crosses between the robots `robots` and the others (they
/// still hear each other within each side).
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CommCut {
    /// When the cut begins (search time).
    pub start: f64,
    /// When it heals (search time; `inf`: never).
    pub end: f64,
    /// The robots on one side (ids).
    pub robots: Vec<u32>,
}

/// How a parameter's values are bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bounds {
    /// An integer in `lo..=hi`.
    Int {
        /// Smallest value.
        lo: i64,
        /// Largest value.
        hi: i64,
    },
    /// Any unsigned 64-bit integer (the seed).
    Seed,
    /// A number between `lo` and `hi`; an open end excludes its bound.
    Float {
        /// Lower bound.
        lo: f64,
        /// True when `lo` itself is not allowed.
        lo_open: bool,
        /// Upper bound.
        hi: f64,
        /// True when `hi` itself is not allowed.
        hi_open: bool,
        /// Why the range is what it is (empty, or a parenthesis the message adds).
        why: &'static str,
    },
    /// One of these names.
    Choice(&'static [&'static str]),
}

/// One parameter of the `[search]` table: its name (the TOML key and the Python keyword),
/// its bounds and whether a team may give it per robot (`[robots]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Param {
    /// The key.
    pub name: &'static str,
    /// The values it takes.
    pub bounds: Bounds,
    /// True when `[robots]` (or a list in Python) may give one value per robot.
    pub per_robot: bool,
    /// One line on what it is.
    pub doc: &'static str,
}

const fn float(lo: f64, lo_open: bool, hi: f64, hi_open: bool) -> Bounds {
    Bounds::Float {
        lo,
        lo_open,
        hi,
        hi_open,
        why: "",
    }
}

const fn int(lo: i64, hi: u64) -> Bounds {
    Bounds::Int { lo, hi: hi as i64 }
}

/// Every `[search]` parameter with its bounds: the one definition the scenario reader, the
/// CLI, Python and [`check`] use.
pub const SEARCH_PARAMS: &[Param] = &[
    Param {
        name: "beta",
        bounds: float(0.0, true, 1.0, false),
        per_robot: true,
        doc: "decay factor: a cell keeps beta of its mass each time it is sensed",
    },
    Param {
        name: "sensing_radius",
        bounds: float(0.0, true, MAX_RADIUS, false),
        per_robot: true,
        doc: "sensing radius R, cells",
    },
    Param {
        name: "u_max",
        bounds: float(0.0, true, MAX_SPEED, false),
        per_robot: true,
        doc: "speed limit, cells per time unit",
    },
    Param {
        name: "samples",
        bounds: int(1, MAX_SAMPLES),
        per_robot: false,
        doc: "Monte Carlo samples per robot and iteration (or alpha and confidence)",
    },
    Param {
        name: "iterations",
        bounds: int(0, MAX_ITERATIONS),
        per_robot: false,
        doc: "iterations of the search",
    },
    Param {
        name: "seed",
        bounds: Bounds::Seed,
        per_robot: false,
        doc: "seed of every random number (and of random robot placements)",
    },
    Param {
        name: "dt",
        bounds: float(MIN_DT, false, MAX_DT, false),
        per_robot: false,
        doc: "control step, time units",
    },
    Param {
        name: "max_control_steps",
        bounds: int(0, MAX_CONTROL_STEPS),
        per_robot: false,
        doc: "most control steps per iteration (0: until every robot reaches its goal)",
    },
    Param {
        name: "goal_tolerance",
        bounds: Bounds::Float {
            lo: 0.0,
            lo_open: false,
            hi: 1.0,
            hi_open: true,
            why: " (the final leg to the goal cell starts within one cell of its corner)",
        },
        per_robot: false,
        doc: "arrival distance, cells",
    },
    Param {
        name: "sample_attempts",
        bounds: int(1, MAX_SAMPLE_ATTEMPTS),
        per_robot: false,
        doc: "rejection-sampling tries per sample",
    },
    Param {
        name: "candidates",
        bounds: int(1, MAX_CANDIDATES),
        per_robot: false,
        doc: "candidates a backend returns per robot before the full list is needed",
    },
    Param {
        name: "sensing",
        bounds: Bounds::Choice(SensingMode::NAMES),
        per_robot: false,
        doc: "what the robots sense from: their whole path or where they stopped",
    },
    Param {
        name: "execution",
        bounds: Bounds::Choice(Execution::NAMES),
        per_robot: false,
        doc: "when robots replan: together (sync, the paper) or each on arrival (async)",
    },
    Param {
        name: "partition",
        bounds: Bounds::Choice(Partition::NAMES),
        per_robot: false,
        doc: "the regions' partition: straight-line (euclidean) or along free cells (geodesic)",
    },
    Param {
        name: "coordination",
        bounds: Bounds::Choice(Coordination::NAMES),
        per_robot: false,
        doc: "who plans: one planner (central) or each robot from what it heard (decentralized)",
    },
    Param {
        name: "comm_range",
        bounds: float(0.0, false, f64::INFINITY, false),
        per_robot: false,
        doc: "decentralized: radio range, cells (inf: unlimited)",
    },
    Param {
        name: "comm_model",
        bounds: Bounds::Choice(CommModel::NAMES),
        per_robot: false,
        doc: "decentralized: links within range (disc) or within range and line of sight (sight)",
    },
    Param {
        name: "comm_latency",
        bounds: float(0.0, false, MAX_DT, false),
        per_robot: false,
        doc: "decentralized: time a message takes to arrive, time units",
    },
    Param {
        name: "comm_loss",
        bounds: float(0.0, false, 1.0, true),
        per_robot: false,
        doc: "decentralized: probability that a message on one link is lost",
    },
    Param {
        name: "comm_timeout",
        bounds: float(0.0, true, f64::INFINITY, false),
        per_robot: false,
        doc: "decentralized: a robot not heard of for this long is taken for failed, time units (inf: never)",
    },
];

/// The parameter called `name`.
pub fn param(name: &str) -> Option<&'static Param> {
    SEARCH_PARAMS.iter().find(|p| p.name == name)
}

/// A parameter value as a source hands it over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value<'a> {
    /// A signed integer.
    Int(i64),
    /// An unsigned integer above `i64::MAX`.
    UInt(u64),
    /// An integer too large for 64 bits, as its decimal text.
    BigInt(&'a str),
    /// A number.
    Float(f64),
    /// A word (`sensing`).
    Text(&'a str),
    /// One number per robot.
    PerRobot(&'a [f64]),
    /// Something else, as the message should show it (a Python object's `str`).
    Other(&'a str),
}

/// A parameter value out of its bounds, or of the wrong kind.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("field `{field}`: {message}")]
pub struct ParamError {
    /// The field in dotted form (`search.beta`, `robots.u_max[3]`).
    pub field: String,
    /// What is wrong, with the value.
    pub message: String,
}

impl ParamError {
    fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        ParamError {
            field: field.into(),
            message: message.into(),
        }
    }

    /// This error as an [`Error::Invalid`] of the file (or pseudo-file) `file`.
    pub fn in_file(self, file: impl AsRef<Path>) -> Error {
        Error::invalid(file.as_ref(), self.field, self.message)
    }
}

/// A bound as messages show it (`1e-4`, `100`, `1e6`).
fn bound(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Param {
    /// The range as messages show it (`(0, 1]`, `1..=1048576`, `"swept" or "at_goal"`).
    pub fn range(&self) -> String {
        match self.bounds {
            Bounds::Int { lo, hi } => format!("{lo}..={hi}"),
            Bounds::Seed => format!("0..={}", u64::MAX),
            Bounds::Float {
                lo,
                lo_open,
                hi,
                hi_open,
                ..
            } => format!(
                "{}{}, {}{}",
                if lo_open { "(" } else { "[" },
                bound(lo),
                bound(hi),
                if hi_open { ")" } else { "]" }
            ),
            Bounds::Choice(names) => names
                .iter()
                .map(|n| format!("\"{n}\""))
                .collect::<Vec<_>>()
                .join(" or "),
        }
    }

    /// Checks the number `v` against a float parameter's bounds; `field` is how the message
    /// names it (`search.beta`, `robots.beta[2]`).
    pub fn check_float(&self, field: &str, v: f64) -> Result<f64, ParamError> {
        if let Bounds::Float {
            lo,
            lo_open,
            hi,
            hi_open,
            why,
        } = self.bounds
        {
            let above = if lo_open { v > lo } else { v >= lo };
            let below = if hi_open { v < hi } else { v <= hi };
            if !(above && below) {
                return Err(ParamError::new(
                    field,
                    format!("must be in {}{why}, got {}", self.range(), num(v)),
                ));
            }
        }
        Ok(v)
    }

    /// Checks the integer `v` against an integer parameter's bounds.
    pub fn check_int(&self, field: &str, v: i128) -> Result<i128, ParamError> {
        let (lo, hi) = match self.bounds {
            Bounds::Int { lo, hi } => (lo as i128, hi as i128),
            Bounds::Seed => (0, u64::MAX as i128),
            _ => return Ok(v),
        };
        if v < lo || v > hi {
            return Err(ParamError::new(
                field,
                format!("must be in {}, got {v}", self.range()),
            ));
        }
        Ok(v)
    }

    fn field(&self) -> String {
        format!("search.{}", self.name)
    }

    /// `value` as this parameter's number, checked (an integer for integer parameters).
    fn number(&self, value: Value) -> Result<f64, ParamError> {
        let field = self.field();
        let wrong = |what: &str, shown: String| {
            ParamError::new(&field, format!("must be {what}, got {shown}"))
        };
        match (self.bounds, value) {
            (Bounds::Float { .. }, Value::Float(v)) => self.check_float(&field, v),
            (Bounds::Float { .. }, Value::Int(v)) => self.check_float(&field, v as f64),
            (Bounds::Float { .. }, Value::UInt(v)) => self.check_float(&field, v as f64),
            (Bounds::Int { .. } | Bounds::Seed, Value::Int(v)) => {
                self.check_int(&field, v as i128).map(|v| v as f64)
            }
            (Bounds::Int { .. } | Bounds::Seed, Value::UInt(v)) => {
                self.check_int(&field, v as i128).map(|v| v as f64)
            }
            (Bounds::Int { .. } | Bounds::Seed, Value::BigInt(t)) => Err(ParamError::new(
                &field,
                format!("must be in {}, got {t}", self.range()),
            )),
            (Bounds::Float { .. }, v) => Err(wrong("a number", shown(v))),
            (_, v) => Err(wrong("an integer", shown(v))),
        }
    }

    fn integer(&self, value: Value) -> Result<u64, ParamError> {
        match (self.bounds, value) {
            (Bounds::Int { .. } | Bounds::Seed, Value::UInt(v)) => {
                self.check_int(&self.field(), v as i128).map(|v| v as u64)
            }
            (Bounds::Int { .. } | Bounds::Seed, Value::Int(v)) => {
                self.check_int(&self.field(), v as i128).map(|v| v as u64)
            }
            (_, v) => self.number(v).map(|v| v as u64),
        }
    }
}

/// A value as messages show it.
fn shown(v: Value) -> String {
    match v {
        Value::Int(i) => i.to_string(),
        Value::UInt(u) => u.to_string(),
        Value::Float(f) => num(f),
        Value::BigInt(t) | Value::Text(t) | Value::Other(t) => {
            format!("`{}`", crate::scenario::input::quote(t))
        }
        Value::PerRobot(list) => format!("a list of {} numbers", list.len()),
    }
}

/// Sets the `[search]` parameter `name` of `params` to `value`, within its bounds; for a
/// per-robot parameter ([`Param::per_robot`]) a [`Value::PerRobot`] list goes to `team`
/// instead (each value checked; the count is [`check_team`]'s, which knows the robots).
/// The one override path: the scenario reader, the CLI flags and Python's keywords call it.
/// (A seed that should also redraw random robot placements goes through
/// [`crate::Scenario::set`].)
pub fn set(
    params: &mut SearchParams,
    team: &mut TeamParams,
    name: &str,
    value: Value,
) -> Result<(), ParamError> {
    let Some(p) = param(name) else {
        let names: Vec<&str> = SEARCH_PARAMS.iter().map(|p| p.name).collect();
        return Err(ParamError::new(
            "search",
            format!(
                "no parameter `{}` (parameters: {})",
                crate::scenario::input::quote(name),
                names.join(", ")
            ),
        ));
    };
    if let Value::PerRobot(list) = value {
        if !p.per_robot {
            return Err(ParamError::new(
                p.field(),
                format!("takes one value, not {}", shown(value)),
            ));
        }
        for (i, &x) in list.iter().enumerate() {
            p.check_float(&format!("robots.{name}[{i}]"), x)?;
        }
        let slot = match name {
            "beta" => &mut team.beta,
            "sensing_radius" => &mut team.sensing_radius,
            "u_max" => &mut team.u_max,
            other => unreachable!("a per-robot parameter without a team field: {other}"),
        };
        *slot = Some(list.to_vec());
        return Ok(());
    }
    match name {
        "beta" => params.beta = p.number(value)?,
        "sensing_radius" => params.sensing_radius = p.number(value)?,
        "u_max" => params.u_max = p.number(value)?,
        "dt" => params.dt = p.number(value)?,
        "goal_tolerance" => params.goal_tolerance = p.number(value)?,
        "comm_range" => params.comm_range = p.number(value)?,
        "comm_latency" => params.comm_latency = p.number(value)?,
        "comm_loss" => params.comm_loss = p.number(value)?,
        "comm_timeout" => params.comm_timeout = p.number(value)?,
        "samples" => params.samples = p.integer(value)? as usize,
        "iterations" => params.iterations = p.integer(value)? as usize,
        "seed" => params.seed = p.integer(value)?,
        "max_control_steps" => params.max_control_steps = p.integer(value)? as u32,
        "sample_attempts" => params.sample_attempts = p.integer(value)? as u32,
        "candidates" => params.candidates = p.integer(value)? as usize,
        _ => {
            // the choices
            let wrong = || {
                ParamError::new(
                    p.field(),
                    format!("{}: expected {}", shown(value), p.range()),
                )
            };
            let Value::Text(t) = value else {
                return Err(wrong());
            };
            match name {
                "sensing" => params.sensing = t.parse().map_err(|_| wrong())?,
                "execution" => params.execution = t.parse().map_err(|_| wrong())?,
                "partition" => params.partition = t.parse().map_err(|_| wrong())?,
                "coordination" => params.coordination = t.parse().map_err(|_| wrong())?,
                "comm_model" => params.comm_model = t.parse().map_err(|_| wrong())?,
                other => unreachable!("a parameter without a field: {other}"),
            }
        }
    }
    Ok(())
}

/// Checks every value of `params` against [`SEARCH_PARAMS`] (a `SearchParams` built in code
/// may hold anything).
pub fn check(params: &SearchParams) -> Result<(), ParamError> {
    let p = params;
    for (name, v) in [
        ("beta", p.beta),
        ("sensing_radius", p.sensing_radius),
        ("u_max", p.u_max),
        ("dt", p.dt),
        ("goal_tolerance", p.goal_tolerance),
        ("comm_range", p.comm_range),
        ("comm_latency", p.comm_latency),
        ("comm_loss", p.comm_loss),
        ("comm_timeout", p.comm_timeout),
    ] {
        let spec = param(name).expect("a float parameter");
        spec.check_float(&spec.field(), v)?;
    }
    for (name, v) in [
        ("samples", p.samples as u64),
        ("iterations", p.iterations as u64),
        ("max_control_steps", p.max_control_steps as u64),
        ("sample_attempts", p.sample_attempts as u64),
        ("candidates", p.candidates as u64),
    ] {
        let spec = param(name).expect("an integer parameter");
        spec.check_int(&spec.field(), v as i128)?;
    }
    Ok(())
}

/// Checks a team's per-robot values: one per robot (of `robots`), each in its parameter's
/// bounds.
pub fn check_team(team: &TeamParams, robots: usize) -> Result<(), ParamError> {
    for (name, values) in [
        ("beta", &team.beta),
        ("sensing_radius", &team.sensing_radius),
        ("u_max", &team.u_max),
    ] {
        let Some(v) = values else { continue };
        if v.len() != robots {
            return Err(ParamError::new(
                format!("robots.{name}"),
                format!(
                    "{} values for {robots} robots: give one per robot, or one for all",
                    v.len()
                ),
            ));
        }
        let spec = param(name).expect("a per-robot parameter");
        for (i, &x) in v.iter().enumerate() {
            spec.check_float(&format!("robots.{name}[{i}]"), x)?;
        }
    }
    Ok(())
}

/// The sample count `N = ceil(ln(1 - confidence) / ln(1 - alpha))` of
/// [`crate::sampling::sample_count`], when `alpha` and `confidence` are in `(0, 1)` and give
/// `1..=MAX_SAMPLES` samples; errors name the field to change (`search.alpha`,
/// `search.confidence`), its value and the rule.
pub fn samples_from(a: f64, c: f64) -> Result<usize, ParamError> {
    for (v, field) in [(a, "search.alpha"), (c, "search.confidence")] {
        if !(v > 0.0 && v < 1.0) {
            return Err(ParamError::new(
                field,
                format!("must be in (0, 1), got {}", num(v)),
            ));
        }
    }
    // the same expression as sample_count, before its cast (which saturates)
    let n = ((1.0 - c).ln() / (1.0 - a).ln()).ceil();
    if n > MAX_SAMPLES as f64 || (1.0 - a).ln() == 0.0 {
        // the smallest alpha that needs at most MAX_SAMPLES samples at this confidence
        let least = -((1.0 - c).ln() / MAX_SAMPLES as f64).exp_m1();
        return Err(ParamError::new(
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
        return Err(ParamError::new(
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every parameter `set` accepts is in the table, and the defaults pass `check`.
    #[test]
    fn the_table_and_set_agree() {
        let (mut p, mut t) = (SearchParams::default(), TeamParams::default());
        check(&p).unwrap();
        for spec in SEARCH_PARAMS {
            let v = match spec.bounds {
                Bounds::Int { lo, .. } => Value::Int(lo),
                Bounds::Seed => Value::UInt(u64::MAX),
                Bounds::Float { lo, hi, .. } => Value::Float((lo + hi) / 2.0),
                Bounds::Choice(names) => Value::Text(names[names.len() - 1]),
            };
            set(&mut p, &mut t, spec.name, v).unwrap();
            let out = match spec.bounds {
                Bounds::Int { hi, .. } => Value::Int(hi + 1),
                Bounds::Seed => Value::Int(-1),
                // an unbounded one (`inf` allowed): not a number
                Bounds::Float { hi, .. } if hi.is_infinite() => Value::Float(f64::NAN),
                Bounds::Float { hi, .. } => Value::Float(hi * 2.0 + 1.0),
                Bounds::Choice(_) => Value::Text("nonsense"),
            };
            let e = set(&mut p, &mut t, spec.name, out).unwrap_err();
            assert_eq!(e.field, format!("search.{}", spec.name));
        }
        assert_eq!(p.seed, u64::MAX);
        assert_eq!(p.sensing, SensingMode::AtGoal);
        assert!(set(&mut p, &mut t, "betta", Value::Float(0.5)).is_err());
    }
}
