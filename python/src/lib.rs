//! Python bindings of `podsearch` (the module `podsearch`): scenarios, the simulation with its
//! plan/observe API, and the Voronoi partition and navigation function as free functions.
//!
//! Every error of the library is raised with its `Display` text, the message the CLI prints
//! after `error: ` (`ValueError` for invalid values and misuse, `OSError` for files that cannot
//! be read, `RuntimeError` for the GPU backend). Arrays go in and out as numpy arrays built
//! from the Rust vectors (no per-element Python objects); the GIL is released while Rust works.

use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use podsearch_rs as ps;
use ps::backend::{self, BackendChoice};
use ps::grid::{to_fixed, Grid};
use ps::navfn::{is_region_corner, NavField, Stop};
use ps::scenario::{Failure, SensingMode};
use ps::sim::Goal;
use ps::voronoi::{compute_labels, CellBox, LabelField, OBSTACLE};
use ps::{Error, SearchParams};
use pyo3::exceptions::{PyIndexError, PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

/// The strategies' names ([`ps::Strategy::ALL`]: the paper's first, then the baselines).
const STRATEGIES: &[&str] = &[
    "voronoi-mc",
    "voronoi-argmax",
    "lawnmower",
    "lloyd",
    "greedy",
    "random",
];

/// The file name errors of scenarios built in code carry (as in [`ps::Scenario::validate`]).
const IN_CODE: &str = "<scenario>";

/// A library error as the Python exception that fits it, with the CLI's message.
fn err(e: Error) -> PyErr {
    match e {
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
        Error::Gpu(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// `Error::Invalid` for a scenario built in code, as a `ValueError`.
fn invalid(field: &str, message: String) -> PyErr {
    err(Error::invalid(IN_CODE, field, message))
}

/// `obj` as a numpy array (`numpy.asarray`: no copy for an array), with its shape and dtype.
fn asarray<'py>(
    obj: &Bound<'py, PyAny>,
    dtype: Option<&str>,
) -> PyResult<Bound<'py, PyUntypedArray>> {
    let np = obj.py().import("numpy")?;
    let a = match dtype {
        Some(d) => np.call_method1("asarray", (obj, d))?,
        None => np.call_method1("asarray", (obj,))?,
    };
    Ok(a.cast_into::<PyUntypedArray>()?)
}

fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype().to_string()
}

/// The obstacle mask of a bool `(H, W)` array `free` (true = free cell).
fn read_free(free: &Bound<'_, PyAny>) -> PyResult<Grid> {
    let a = asarray(free, None)?;
    if a.ndim() != 2 {
        return Err(invalid(
            "grid",
            format!(
                "`free` must be a 2-D (H, W) bool array (true = free cell), got shape {:?}",
                a.shape()
            ),
        ));
    }
    if a.dtype().kind() != b'b' {
        return Err(invalid(
            "grid",
            format!(
                "`free` must be a bool array (true = free cell), got dtype {}",
                dtype_name(&a)
            ),
        ));
    }
    let (h, w) = (a.shape()[0], a.shape()[1]);
    let arr = a.cast::<PyArray2<bool>>()?.readonly();
    let blocked: Vec<bool> = arr.as_array().iter().map(|&f| !f).collect();
    Ok(Grid {
        width: w,
        height: h,
        blocked,
    })
}

/// A float32/float64 (or other float) `(H, W)` POD map, checked as the CLI checks a `pod.file` (every cell,
/// obstacles included: finite and >= 0), as float32.
fn read_pod(pod: &Bound<'_, PyAny>, grid: &Grid) -> PyResult<Vec<f32>> {
    let a = asarray(pod, None)?;
    let (h, w) = (grid.height, grid.width);
    if a.shape() != [h, w] {
        return Err(invalid(
            "pod",
            format!(
                "shape {:?} does not match the grid [{h}, {w}] (rows, cols)",
                a.shape()
            ),
        ));
    }
    let vals: Vec<f32> = if a.dtype().is_equiv_to(&numpy::dtype::<f32>(a.py())) {
        a.cast::<PyArray2<f32>>()?
            .readonly()
            .as_array()
            .iter()
            .copied()
            .collect()
    } else if a.dtype().kind() == b'f' {
        // float64, or another float layout (byte order, float16) converted to it
        let a = asarray(a.as_any(), Some("float64"))?;
        a.cast::<PyArray2<f64>>()?
            .readonly()
            .as_array()
            .iter()
            .map(|&v| v as f32)
            .collect()
    } else {
        return Err(invalid(
            "pod",
            format!(
                "must be a float32 or float64 array, got dtype {}",
                dtype_name(&a)
            ),
        ));
    };
    if let Some((i, v)) = vals
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err(invalid(
            "pod",
            format!(
                "value {v} at [{}, {}] is negative or not finite",
                i / w.max(1),
                i % w.max(1)
            ),
        ));
    }
    Ok(vals)
}

/// An `(n, 2)` array of float points `(x, y)` (lists of pairs are fine), as `Vec<[f64; 2]>`.
fn read_points(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Result<Vec<[f64; 2]>, String>> {
    let a = asarray(obj, None)?;
    let kind = a.dtype().kind();
    if !matches!(kind, b'f' | b'i' | b'u') {
        return Ok(Err(format!(
            "{what} must be a float array of (x, y) points, got dtype {}",
            dtype_name(&a)
        )));
    }
    if a.len() == 0 && a.ndim() == 1 {
        return Ok(Ok(Vec::new()));
    }
    if a.ndim() != 2 || a.shape()[1] != 2 {
        return Ok(Err(format!(
            "{what} must be an (n, 2) array of (x, y) points, got shape {:?}",
            a.shape()
        )));
    }
    let a = asarray(a.as_any(), Some("float64"))?;
    let arr = a.cast::<PyArray2<f64>>()?.readonly();
    let v = arr.as_array();
    Ok(Ok(v.rows().into_iter().map(|r| [r[0], r[1]]).collect()))
}

fn read_robots(obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 2]>> {
    read_points(obj, "`robots`")?.map_err(|m| invalid("robots.positions", m))
}

/// A Rust vector as a numpy array of `shape` (no copy).
fn array2<'py, T: numpy::Element>(
    py: Python<'py>,
    h: usize,
    w: usize,
    v: Vec<T>,
) -> Bound<'py, PyArray2<T>> {
    Array2::from_shape_vec((h, w), v)
        .expect("shape matches")
        .into_pyarray(py)
}

fn points<'py>(py: Python<'py>, p: &[[f64; 2]]) -> Bound<'py, PyArray2<f64>> {
    array2(py, p.len(), 2, p.iter().flatten().copied().collect())
}

/// The CLI's range check of an integer field (`int_field`), as a `ValueError`.
fn int_param(v: &Bound<'_, PyAny>, field: &str, lo: i64, hi: i64) -> PyResult<i64> {
    let x: i64 = v
        .extract()
        .map_err(|_| invalid(field, format!("must be an integer, got {v}")))?;
    if x < lo || x > hi {
        return Err(invalid(field, format!("must be in {lo}..={hi}, got {x}")));
    }
    Ok(x)
}

fn float_param(v: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    v.extract()
        .map_err(|_| invalid(field, format!("must be a number, got {v}")))
}

/// A scalar (every robot) or one value per robot (a heterogeneous team).
fn team_param(v: &Bound<'_, PyAny>, field: &str) -> PyResult<(Option<f64>, Option<Vec<f64>>)> {
    if let Ok(x) = v.extract::<f64>() {
        return Ok((Some(x), None));
    }
    let list: Vec<f64> = v.extract().map_err(|_| {
        invalid(
            field,
            format!("must be a number or one number per robot, got {v}"),
        )
    })?;
    Ok((None, Some(list)))
}

/// The keyword arguments a scenario takes besides its arrays.
const PARAM_NAMES: &[&str] = &[
    "beta",
    "sensing_radius",
    "u_max",
    "samples",
    "alpha",
    "confidence",
    "iterations",
    "seed",
    "dt",
    "max_control_steps",
    "goal_tolerance",
    "sample_attempts",
    "candidates",
    "sensing",
    "failures",
    "name",
];

/// Applies `**params` to `sc` (the `[search]` table, per-robot arrays, failures, name).
fn apply_params(
    sc: &mut ps::Scenario,
    params: Option<&Bound<'_, PyDict>>,
    who: &str,
) -> PyResult<()> {
    let Some(params) = params else {
        return Ok(());
    };
    let mut alpha = None;
    let mut confidence = None;
    for (k, v) in params.iter() {
        let key: String = k.extract()?;
        let p = &mut sc.params;
        match key.as_str() {
            "beta" => match team_param(&v, "search.beta")? {
                (Some(x), _) => p.beta = x,
                (_, list) => sc.team.beta = list,
            },
            "sensing_radius" => match team_param(&v, "search.sensing_radius")? {
                (Some(x), _) => p.sensing_radius = x,
                (_, list) => sc.team.sensing_radius = list,
            },
            "u_max" => match team_param(&v, "search.u_max")? {
                (Some(x), _) => p.u_max = x,
                (_, list) => sc.team.u_max = list,
            },
            "samples" => p.samples = int_param(&v, "search.samples", 1, 1 << 20)? as usize,
            "alpha" => alpha = Some(float_param(&v, "search.alpha")?),
            "confidence" => confidence = Some(float_param(&v, "search.confidence")?),
            "iterations" => p.iterations = int_param(&v, "search.iterations", 0, 1 << 24)? as usize,
            "seed" => {
                p.seed = v.extract().map_err(|_| {
                    invalid(
                        "search.seed",
                        format!("must be an integer in 0..2^64, got {v}"),
                    )
                })?
            }
            "dt" => p.dt = float_param(&v, "search.dt")?,
            "max_control_steps" => {
                p.max_control_steps = int_param(&v, "search.max_control_steps", 0, 1 << 16)? as u32
            }
            "goal_tolerance" => p.goal_tolerance = float_param(&v, "search.goal_tolerance")?,
            "sample_attempts" => {
                p.sample_attempts = int_param(&v, "search.sample_attempts", 1, 1 << 16)? as u32
            }
            "candidates" => p.candidates = int_param(&v, "search.candidates", 1, 1024)? as usize,
            "sensing" => {
                let s: String = v.extract().map_err(|_| {
                    invalid(
                        "search.sensing",
                        format!("`{v}`: expected \"swept\" or \"at_goal\""),
                    )
                })?;
                p.sensing = match s.as_str() {
                    "swept" => SensingMode::Swept,
                    "at_goal" => SensingMode::AtGoal,
                    _ => {
                        return Err(invalid(
                            "search.sensing",
                            format!("`{s}`: expected \"swept\" or \"at_goal\""),
                        ))
                    }
                }
            }
            "failures" => {
                let f: Vec<(u32, u32)> = v.extract().map_err(|_| {
                    invalid(
                        "failures",
                        format!("expected a list of (robot, iteration) pairs, got {v}"),
                    )
                })?;
                sc.failures = f
                    .into_iter()
                    .map(|(robot, iteration)| Failure { robot, iteration })
                    .collect();
            }
            "name" => sc.name = v.extract()?,
            _ => {
                return Err(PyTypeError::new_err(format!(
                    "{who} got an unexpected keyword argument '{key}' (allowed: {})",
                    PARAM_NAMES.join(", ")
                )))
            }
        }
    }
    match (alpha, confidence) {
        (None, None) => {}
        (Some(a), Some(c)) => {
            if params.contains("samples")? {
                return Err(invalid(
                    "search.samples",
                    "give either `samples` or both `alpha` and `confidence`".into(),
                ));
            }
            if !(a > 0.0 && a < 1.0) {
                return Err(invalid(
                    "search.alpha",
                    format!("must be in (0, 1), got {a}"),
                ));
            }
            if !(c > 0.0 && c < 1.0) {
                return Err(invalid(
                    "search.confidence",
                    format!("must be in (0, 1), got {c}"),
                ));
            }
            let n = ps::sampling::sample_count(a, c) as i64;
            if !(1..=1 << 20).contains(&n) {
                return Err(invalid(
                    "search.samples (from alpha, confidence)",
                    format!("must be in 1..={}, got {n}", 1 << 20),
                ));
            }
            sc.params.samples = n as usize;
        }
        _ => {
            return Err(invalid(
                "search.samples",
                "give either `samples` or both `alpha` and `confidence`".into(),
            ))
        }
    }
    Ok(())
}

/// The `[search]` values as a dict.
fn params_dict<'py>(py: Python<'py>, p: &SearchParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("beta", p.beta)?;
    d.set_item("sensing_radius", p.sensing_radius)?;
    d.set_item("u_max", p.u_max)?;
    d.set_item("samples", p.samples)?;
    d.set_item("iterations", p.iterations)?;
    d.set_item("seed", p.seed)?;
    d.set_item("dt", p.dt)?;
    d.set_item("max_control_steps", p.max_control_steps)?;
    d.set_item("goal_tolerance", p.goal_tolerance)?;
    d.set_item("sample_attempts", p.sample_attempts)?;
    d.set_item("candidates", p.candidates)?;
    d.set_item("sensing", p.sensing.name())?;
    Ok(d)
}

/// A serializable value as plain Python objects (through JSON: dicts, lists, floats, None).
fn to_py<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A search scenario: the grid with its obstacles, the initial POD map, the robots' start
/// positions and the search parameters.
///
/// `Scenario.load(path)` reads a TOML scenario file (the CLI's format); `Scenario(free, pod,
/// robots, **params)` builds one from arrays: `free` a bool (H, W) array (True = free cell;
/// row 0 is the top row), `pod` a float32/float64 (H, W) array (zeroed on obstacles), `robots`
/// an (n, 2) float array of (x, y) = (column, row) positions, and the `[search]` keywords
/// `beta`, `sensing_radius`, `u_max` (a number, or one per robot), `samples` (or `alpha` and
/// `confidence`), `iterations`, `seed`, `dt`, `max_control_steps`, `goal_tolerance`,
/// `sample_attempts`, `candidates`, `sensing` ("swept" or "at_goal"), and `failures` (a list of
/// (robot, iteration) pairs) and `name`. Invalid values raise `ValueError` with the message
/// the CLI gives (file `<scenario>`, the field, the value).
#[pyclass(module = "podsearch", name = "Scenario", frozen)]
struct PyScenario {
    inner: ps::Scenario,
}

#[pymethods]
impl PyScenario {
    #[new]
    #[pyo3(signature = (free, pod, robots, **params))]
    fn new(
        free: &Bound<'_, PyAny>,
        pod: &Bound<'_, PyAny>,
        robots: &Bound<'_, PyAny>,
        params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let grid = read_free(free)?;
        let pod = read_pod(pod, &grid)?;
        let robots = read_robots(robots)?;
        let mut sc = ps::Scenario::new(grid, pod, robots, SearchParams::default());
        apply_params(&mut sc, params, "Scenario()")?;
        sc.validate().map_err(err)?;
        Ok(PyScenario { inner: sc })
    }

    /// Loads a TOML scenario file (paths inside it are relative to its folder). Raises
    /// `ValueError` with the CLI's message for an invalid file, `OSError` when it cannot be
    /// read.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let sc = py.detach(|| ps::Scenario::load(&path)).map_err(err)?;
        Ok(PyScenario { inner: sc })
    }

    /// A copy with some `[search]` values (and `failures`, `name`) replaced: the keywords of
    /// the constructor (what the CLI's `--seed`, `--iterations`, `--sensing`, `--fail` do).
    #[pyo3(signature = (**params))]
    fn replace(&self, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut sc = self.inner.clone();
        apply_params(&mut sc, params, "Scenario.replace()")?;
        sc.validate().map_err(err)?;
        Ok(PyScenario { inner: sc })
    }

    /// The scenario's name (the file's stem for a loaded file).
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Grid width W (columns).
    #[getter]
    fn width(&self) -> usize {
        self.inner.grid.width
    }

    /// Grid height H (rows).
    #[getter]
    fn height(&self) -> usize {
        self.inner.grid.height
    }

    /// The free cells, bool (H, W) (True = free).
    #[getter]
    fn free<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let g = &self.inner.grid;
        array2(
            py,
            g.height,
            g.width,
            g.blocked.iter().map(|b| !b).collect(),
        )
    }

    /// The initial POD map, float32 (H, W), zero on obstacles.
    #[getter]
    fn pod<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let g = &self.inner.grid;
        array2(py, g.height, g.width, self.inner.pod.clone())
    }

    /// The robots' start positions, float64 (n, 2) of (x, y).
    #[getter]
    fn robots<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points(py, &self.inner.robots)
    }

    /// The `[search]` values, as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.inner.params)
    }

    /// Per-robot (beta, sensing_radius, u_max): a dict of lists (None where every robot uses
    /// the `[search]` value).
    #[getter]
    fn team<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner.team)
    }

    /// The robot failures, a list of (robot, iteration).
    #[getter]
    fn failures(&self) -> Vec<(u32, u32)> {
        self.inner
            .failures
            .iter()
            .map(|f| (f.robot, f.iteration))
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, {} x {} grid, {} robots, seed {}, {} iterations)",
            self.inner.name,
            self.inner.grid.width,
            self.inner.grid.height,
            self.inner.robots.len(),
            self.inner.params.seed,
            self.inner.params.iterations
        )
    }
}

/// A search in progress on one backend.
///
/// `Simulation(scenario, backend="auto", strategy="voronoi-mc")`: `backend` is "auto" (a GPU
/// when there is an adapter, else the CPU; the choice is logged on the `podsearch` logger),
/// "cpu" or "gpu" (`RuntimeError` without an adapter); both compute the same numbers.
/// `strategy` names the planner: "voronoi-mc" (the paper's: Voronoi partition + Monte Carlo
/// goals + navigation functions) or a baseline ("voronoi-argmax", "lawnmower", "lloyd",
/// "greedy", "random"; see the crate's `strategy` module).
///
/// `step()` runs one iteration; `plan()`, then `drive()` (the built-in control law's paths)
/// or your own controller's paths, then `observe(paths)` split it for planners that move the
/// robots themselves.
#[pyclass(module = "podsearch", name = "Simulation")]
struct PySimulation {
    inner: Mutex<ps::Simulation>,
    width: usize,
    height: usize,
    initial_iterations: usize,
}

impl PySimulation {
    /// Runs `f` on the simulation with the GIL released (the lock is only ever taken there,
    /// so a thread waiting for it never holds the GIL).
    fn with<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut ps::Simulation) -> R + Send) -> R {
        py.detach(|| {
            let mut g: MutexGuard<'_, ps::Simulation> =
                self.inner.lock().unwrap_or_else(|e| e.into_inner());
            f(&mut g)
        })
    }
}

fn goal_dict<'py>(py: Python<'py>, g: &Goal, width: usize) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("id", g.id)?;
    d.set_item("vertex", g.vertex)?;
    d.set_item("cell", (g.cell as usize / width, g.cell as usize % width))?;
    d.set_item("target", (g.target[0], g.target[1]))?;
    Ok(d)
}

/// Exact bounding boxes of the labels `0..n`.
fn label_boxes(label: &[i32], width: usize, n: usize) -> Vec<CellBox> {
    let mut boxes = vec![CellBox::EMPTY; n];
    for (i, &l) in label.iter().enumerate() {
        if l >= 0 {
            boxes[l as usize].add((i / width) as u32, (i % width) as u32);
        }
    }
    boxes
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (scenario, backend = "auto", strategy = "voronoi-mc"))]
    fn new(py: Python<'_>, scenario: &PyScenario, backend: &str, strategy: &str) -> PyResult<Self> {
        if !STRATEGIES.contains(&strategy) {
            return Err(PyValueError::new_err(format!(
                "strategy `{strategy}`: expected one of {}",
                STRATEGIES
                    .iter()
                    .map(|s| format!("\"{s}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let choice = match backend {
            "auto" => BackendChoice::Auto,
            "cpu" => BackendChoice::Cpu,
            "gpu" => BackendChoice::Gpu,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "backend `{backend}`: expected \"auto\", \"cpu\" or \"gpu\""
                )))
            }
        };
        let chosen: ps::Strategy = strategy.parse().map_err(PyValueError::new_err)?;
        let sc = scenario.inner.clone();
        sc.validate().map_err(err)?;
        let (sim, logs) = py
            .detach(|| {
                let mut logs = Vec::new();
                let b = backend::create(choice, &mut |m| logs.push(m.to_string()))?;
                let mut sim = ps::Simulation::with_backend(&sc, b)?;
                sim.set_strategy(chosen)?;
                Ok::<_, Error>((sim, logs))
            })
            .map_err(err)?;
        let logger = py
            .import("logging")?
            .call_method1("getLogger", ("podsearch",))?;
        for m in logs {
            logger.call_method1("info", (m,))?;
        }
        Ok(PySimulation {
            inner: Mutex::new(sim),
            width: sc.grid.width,
            height: sc.grid.height,
            initial_iterations: sc.params.iterations,
        })
    }

    /// Runs one iteration (plan, the built-in control law, sensing); returns its record.
    fn step<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let rec = self.with(py, |s| s.step().cloned()).map_err(err)?;
        to_py(py, &rec)
    }

    /// Runs `iterations` iterations (default: the scenario's `iterations`), calling
    /// `callback(record)` after each when given; returns their records. Ctrl-C stops it
    /// between iterations.
    #[pyo3(signature = (iterations = None, callback = None))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        iterations: Option<usize>,
        callback: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for _ in 0..iterations.unwrap_or(self.initial_iterations) {
            let rec = self.with(py, |s| s.step().cloned()).map_err(err)?;
            let rec = to_py(py, &rec)?;
            out.append(&rec)?;
            if let Some(cb) = &callback {
                cb.call1((rec,))?;
            }
            py.check_signals()?;
        }
        Ok(out)
    }

    /// Plans the current iteration (partition, Monte Carlo samples, feasibility, navigation
    /// functions; failures due now are applied first) without moving anybody. Returns one
    /// entry per active robot: None when nothing reachable was sampled, else a dict with `id`,
    /// `vertex` (the goal corner (col, row) its navigation function leads to), `cell` (the
    /// sampled cell (row, col)) and `target` (that cell's centre (x, y), where its iteration
    /// should end). Planning again before `observe` returns the same plan.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let goals = self.with(py, |s| s.plan()).map_err(err)?;
        let out = PyList::empty(py);
        for g in &goals {
            match g {
                Some(g) => out.append(goal_dict(py, g, self.width)?)?,
                None => out.append(py.None())?,
            }
        }
        Ok(out)
    }

    /// The built-in control law's paths for the planned iteration (planning it if needed):
    /// per active robot a float64 (k, 2) array of (x, y), its start then the end of every
    /// straight segment. Moves nobody: `observe(sim.drive())` is `step()`.
    fn drive<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let paths = self.with(py, |s| s.drive()).map_err(err)?;
        let out = PyList::empty(py);
        for p in &paths {
            out.append(points(py, p))?;
        }
        Ok(out)
    }

    /// Finishes the planned iteration with the paths the robots drove: one (k, 2) float array
    /// (or list of (x, y)) per active robot, in grid coordinates. Senses along them (or at
    /// their ends, with sensing "at_goal"), moves the robots to their ends and returns the
    /// iteration's record; paths that leave the robot's region or enter an obstacle are
    /// accepted and flagged there (`left_region`, `in_obstacle`). A wrong number of paths, a
    /// point off the grid or not finite raise `ValueError` and change nothing.
    fn observe<'py>(
        &self,
        py: Python<'py>,
        paths: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut rust_paths = Vec::new();
        for (i, p) in paths.try_iter()?.enumerate() {
            let p = p?;
            let pts =
                read_points(&p, &format!("observe: path {i}"))?.map_err(PyValueError::new_err)?;
            rust_paths.push(pts);
        }
        let rec = self
            .with(py, |s| s.observe(&rust_paths).cloned())
            .map_err(err)?;
        to_py(py, &rec)
    }

    /// Removes the robot with id `id` (its scenario index) from the next iteration on; the
    /// others partition its area. Not between `plan()` and `observe()`.
    fn remove_robot(&self, py: Python<'_>, id: u32) -> PyResult<()> {
        self.with(py, |s| s.remove_robot(id)).map_err(err)
    }

    /// The partition, int32 (H, W): the index (among the active robots) of the robot owning
    /// each cell, -1 on obstacles. Of the last planned iteration; before the first plan, of
    /// the start positions (what `podsearch voronoi` writes).
    #[getter]
    fn labels<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i32>> {
        let label = self.with(py, |s| {
            if s.labels().label.is_empty() {
                let sites: Vec<[i32; 2]> =
                    s.robots().iter().map(|r| to_fixed(r.position)).collect();
                let homes: Vec<u32> = s.robots().iter().map(|r| r.home).collect();
                let mut lf = LabelField::default();
                compute_labels(s.grid(), &sites, &homes, &mut lf);
                lf.label
            } else {
                s.labels().label.clone()
            }
        });
        array2(py, self.height, self.width, label)
    }

    /// The current POD map, float32 (H, W).
    #[getter]
    fn pod<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let v = self.with(py, |s| s.pod()).map_err(err)?;
        Ok(array2(py, self.height, self.width, v))
    }

    /// The active robots' positions, float64 (n, 2) of (x, y).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let p = self.with(py, |s| {
            s.robots().iter().map(|r| r.position).collect::<Vec<_>>()
        });
        points(py, &p)
    }

    /// The active robots' ids (scenario indices), in partition order.
    #[getter]
    fn ids(&self, py: Python<'_>) -> Vec<u32> {
        self.with(py, |s| s.robots().iter().map(|r| r.id).collect())
    }

    /// The goal vertices (col, row) of the last planned iteration, float64 (n, 2); NaN rows
    /// for robots without a goal (all NaN before the first plan).
    #[getter]
    fn goals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let g = self.with(py, |s| {
            let n = s.robots().len();
            let goals = s.goals();
            (0..n)
                .map(
                    |i| match goals.get(i).copied().flatten().filter(|_| goals.len() == n) {
                        Some((c, r)) => [c as f64, r as f64],
                        None => [f64::NAN; 2],
                    },
                )
                .collect::<Vec<_>>()
        });
        points(py, &g)
    }

    /// The centres (x, y) of the sampled cells of the last planned iteration (where the robots
    /// end it), float64 (n, 2); NaN rows for robots without a goal.
    #[getter]
    fn targets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let w = self.width;
        let t = self.with(py, |s| {
            let n = s.robots().len();
            let targets = s.targets();
            (0..n)
                .map(|i| {
                    match targets
                        .get(i)
                        .copied()
                        .flatten()
                        .filter(|_| targets.len() == n)
                    {
                        Some(c) => [(c as usize % w) as f64 + 0.5, (c as usize / w) as f64 + 0.5],
                        None => [f64::NAN; 2],
                    }
                })
                .collect::<Vec<_>>()
        });
        points(py, &t)
    }

    /// The whole navigation function of active robot `i` for its goal of the last planned
    /// iteration, float32 (H + 1, W + 1) over the grid's corner vertices, +inf where a vertex
    /// is not in its graph or not reachable (what `podsearch navfn` writes); None when the
    /// robot has no goal.
    fn navigation_field<'py>(
        &self,
        py: Python<'py>,
        i: usize,
    ) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        let (w, h) = (self.width, self.height);
        let r = self.with(py, |s| {
            let n = s.robots().len();
            if i >= n {
                return Err(n);
            }
            if s.goals().len() != n {
                return Ok(None);
            }
            Ok(s.full_navigation_field(i).map(|f| f.to_grid(w, h)))
        });
        match r {
            Err(n) => Err(PyIndexError::new_err(format!(
                "robot {i}: there are {n} active robots (0..{n})"
            ))),
            Ok(f) => Ok(f.map(|v| array2(py, h + 1, w + 1, v))),
        }
    }

    /// The records of every iteration so far: dicts with `iteration`, `time`,
    /// `cumulative_time`, `failed`, `mass`, `detected_fraction`, `robots` (per robot: `id`,
    /// `start`, `goal`, `target`, `reached`, `end`, `steps`, `distance`, `left_region`,
    /// `in_obstacle`) and `seconds` (per stage), as in `metrics.json`.
    #[getter]
    fn records<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let h = self.with(py, |s| s.history().to_vec());
        to_py(py, &h)
    }

    /// Iterations done so far.
    #[getter]
    fn iteration(&self, py: Python<'_>) -> u32 {
        self.with(py, |s| s.iteration())
    }

    /// Time since the start (sum of the iterations' durations).
    #[getter]
    fn time(&self, py: Python<'_>) -> f64 {
        self.with(py, |s| s.time())
    }

    /// POD mass now.
    #[getter]
    fn mass(&self, py: Python<'_>) -> f64 {
        self.with(py, |s| s.mass())
    }

    /// POD mass at the start.
    #[getter]
    fn initial_mass(&self, py: Python<'_>) -> f64 {
        self.with(py, |s| s.initial_mass())
    }

    /// `1 - mass / initial_mass` (0 for an empty map).
    #[getter]
    fn detected_fraction(&self, py: Python<'_>) -> f64 {
        self.with(py, |s| {
            if s.initial_mass() > 0.0 {
                1.0 - s.mass() / s.initial_mass()
            } else {
                0.0
            }
        })
    }

    /// The backend's kind: "cpu" or "gpu".
    #[getter]
    fn backend(&self, py: Python<'_>) -> String {
        self.with(py, |s| s.backend_info().kind)
    }

    /// The backend's device (GPU adapter and driver, or the CPU thread count).
    #[getter]
    fn device(&self, py: Python<'_>) -> String {
        self.with(py, |s| s.backend_info().device)
    }

    /// The planning strategy's name (one of `STRATEGIES`).
    #[getter]
    fn strategy(&self, py: Python<'_>) -> &'static str {
        self.with(py, |s| s.strategy().name())
    }

    /// Hides `k` targets drawn from the current map with the scenario's seed; each record's
    /// `targets_found` counts those detected so far (each sensing of a target's cell detects it
    /// with probability `1 - beta`).
    fn hide_targets(&self, py: Python<'_>, k: usize) -> PyResult<()> {
        self.with(py, |s| s.hide_targets(k)).map_err(err)
    }

    /// The hidden targets: a list of dicts `cell` (row, col), `detected` (the search time of
    /// the end of the iteration that detected it, or None) and `iteration` (or None).
    fn hidden_targets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let (t, w) = (self.with(py, |s| s.hidden_targets().to_vec()), self.width);
        let out = PyList::empty(py);
        for x in t {
            let d = PyDict::new(py);
            d.set_item("cell", (x.cell as usize / w, x.cell as usize % w))?;
            d.set_item("detected", x.detected)?;
            d.set_item("iteration", x.iteration)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The `[search]` values, as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.with(py, |s| s.params().clone());
        params_dict(py, &p)
    }

    /// Grid width W.
    #[getter]
    fn width(&self) -> usize {
        self.width
    }

    /// Grid height H.
    #[getter]
    fn height(&self) -> usize {
        self.height
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let (it, n, kind) = self.with(py, |s| {
            (s.iteration(), s.robots().len(), s.backend_info().kind)
        });
        format!(
            "Simulation({} x {} grid, {n} active robots, {it} iterations done, backend {kind:?})",
            self.width, self.height
        )
    }
}

/// The Voronoi partition of a grid for robots at `robots`: int32 (H, W), the index of the
/// robot owning each cell (nearest by exact fixed-point distance to the cell centre, ties to
/// the lowest index, each robot keeping the cell it stands in), -1 on obstacles — what
/// `podsearch voronoi` writes. `free` is a bool (H, W) array, `robots` an (n, 2) float array of
/// (x, y); robots off the grid, on obstacles or sharing a cell raise `ValueError`.
#[pyfunction]
fn voronoi_labels<'py>(
    py: Python<'py>,
    free: &Bound<'py, PyAny>,
    robots: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<i32>>> {
    let grid = read_free(free)?;
    let robots = read_robots(robots)?;
    let (w, h) = (grid.width, grid.height);
    let sc = ps::Scenario::new(grid, vec![0.0; w * h], robots, SearchParams::default());
    sc.validate().map_err(err)?;
    let label = py.detach(|| {
        let sites: Vec<[i32; 2]> = sc.robots.iter().map(|&p| to_fixed(p)).collect();
        let mut lf = LabelField::default();
        compute_labels(&sc.grid, &sites, &sc.home_cells(), &mut lf);
        lf.label
    });
    Ok(array2(py, h, w, label))
}

/// The navigation function of robot `robot` for goal vertex `goal` = (col, row) over its
/// region in `labels` (an int (H, W) partition as `voronoi_labels` returns it, -1 on the
/// obstacles of the bool (H, W) array `free`): float32 (H + 1, W + 1) over the grid's corner
/// vertices, the breadth-first distance to the goal, +inf where a vertex is not in the robot's
/// graph or not reachable — what `podsearch navfn` writes.
#[pyfunction]
fn navigation_function<'py>(
    py: Python<'py>,
    free: &Bound<'py, PyAny>,
    labels: &Bound<'py, PyAny>,
    robot: usize,
    goal: (usize, usize),
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let grid = read_free(free)?;
    let (w, h) = (grid.width, grid.height);
    let a = asarray(labels, None)?;
    if a.shape() != [h, w] {
        return Err(PyValueError::new_err(format!(
            "labels: shape {:?} does not match the grid [{h}, {w}] (rows, cols)",
            a.shape()
        )));
    }
    if !matches!(a.dtype().kind(), b'i' | b'u') {
        return Err(PyValueError::new_err(format!(
            "labels: must be an integer array (robot index, -1 on obstacles), got dtype {}",
            dtype_name(&a)
        )));
    }
    let a = asarray(a.as_any(), Some("int32"))?;
    let label: Vec<i32> = a
        .cast::<PyArray2<i32>>()?
        .readonly()
        .as_array()
        .iter()
        .copied()
        .collect();
    if let Some(i) =
        (0..w * h).find(|&i| label[i] < OBSTACLE || (grid.blocked[i] && label[i] != OBSTACLE))
    {
        return Err(PyValueError::new_err(format!(
            "labels: value {} at [{}, {}]: expected -1 on obstacles and a robot index >= 0 on free cells",
            label[i],
            i / w,
            i % w
        )));
    }
    let n = label.iter().map(|&l| l + 1).max().unwrap_or(0) as usize;
    if robot >= n || !label.contains(&(robot as i32)) {
        return Err(PyValueError::new_err(format!(
            "robot {robot}: no cell carries this label (the labels hold robots 0..{n})"
        )));
    }
    let (gc, gr) = goal;
    if gc > w || gr > h {
        return Err(PyValueError::new_err(format!(
            "goal {gc},{gr}: vertices run 0..={w}, 0..={h}"
        )));
    }
    let field = py.detach(|| {
        let boxes = label_boxes(&label, w, n);
        let lf = LabelField {
            width: w,
            height: h,
            label,
            boxes,
        };
        if !is_region_corner(&lf, robot, (gc, gr)) {
            return None;
        }
        let mut f = NavField::default();
        f.prepare(&lf, robot, lf.boxes[robot]);
        f.search((gc, gr), Stop::Never);
        Some(f.to_grid(w, h))
    });
    match field {
        Some(v) => Ok(array2(py, h + 1, w + 1, v)),
        None => Err(PyValueError::new_err(format!(
            "goal {gc},{gr}: not a corner of any cell of robot {robot}'s region D_{robot}"
        ))),
    }
}

/// Prioritized multi-robot search on occupancy grids (Voronoi partition, Monte Carlo goals,
/// Ogren-Leonard navigation functions), on the CPU or the GPU (wgpu), bit-identical on both.
#[pymodule]
fn podsearch(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(voronoi_labels, m)?)?;
    m.add_function(wrap_pyfunction!(navigation_function, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STRATEGIES", PyTuple::new(m.py(), STRATEGIES)?)?;
    // What `from podsearch import *` (and maturin's package `__init__`) re-exports.
    m.add(
        "__all__",
        [
            "Scenario",
            "Simulation",
            "voronoi_labels",
            "navigation_function",
            "STRATEGIES",
            "__version__",
        ],
    )?;
    Ok(())
}
