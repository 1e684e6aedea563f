//! The keyword arguments of `Scenario(...)` and `Scenario.replace(...)`: the `[search]` table
//! (names, kinds and bounds from the library's one table, [`ps::params::SEARCH_PARAMS`], set
//! through the one override function the TOML reader and the CLI use), per-robot values,
//! failures and the name. Messages quote a caller's value cut to 100 characters, control
//! characters escaped, and numbers with bounded width.

use crate::boundary::{invalid, shown};
use podsearch_rs as ps;
use ps::params::{Failure, SearchParams, Value};
use ps::scenario::input::quote;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt};

/// The keyword arguments a scenario takes besides the `[search]` parameters
/// ([`ps::params::SEARCH_PARAMS`], the one table of names and bounds).
const OTHER_NAMES: &[&str] = &["alpha", "confidence", "failures", "name"];

/// Every keyword argument a scenario takes.
fn param_names() -> Vec<&'static str> {
    let search = ps::params::SEARCH_PARAMS.iter().map(|p| p.name);
    search.chain(OTHER_NAMES.iter().copied()).collect()
}

/// A `**params` value in the library's terms ([`Value`]), for [`ps::Scenario::set`], which
/// checks it against the parameter's bounds and kind. `text` and `list` hold what the value
/// borrows.
fn value<'a>(
    v: &Bound<'_, PyAny>,
    per_robot: bool,
    text: &'a mut String,
    list: &'a mut Vec<f64>,
) -> Value<'a> {
    if v.is_instance_of::<PyBool>() {
        // True is an int in Python, never a parameter value here
        *text = shown(v);
        return Value::Other(text);
    }
    if v.is_instance_of::<PyInt>() {
        if let Ok(i) = v.extract::<i64>() {
            return Value::Int(i);
        }
        if let Ok(u) = v.extract::<u64>() {
            return Value::UInt(u);
        }
        *text = shown(v);
        return Value::BigInt(text);
    }
    if v.is_instance_of::<PyFloat>() {
        if let Ok(f) = v.extract::<f64>() {
            return Value::Float(f);
        }
    }
    if let Ok(s) = v.extract::<String>() {
        *text = s;
        return Value::Text(text);
    }
    // numpy scalars: integers through __index__, others through __float__
    if let Ok(i) = v.extract::<i64>() {
        return Value::Int(i);
    }
    if v.hasattr("__float__").unwrap_or(false) {
        if let Ok(f) = v.extract::<f64>() {
            return Value::Float(f);
        }
    }
    if per_robot {
        if let Ok(l) = v.extract::<Vec<f64>>() {
            *list = l;
            return Value::PerRobot(list);
        }
    }
    *text = shown(v);
    Value::Other(text)
}

fn float_param(v: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    v.extract()
        .map_err(|_| invalid(field, format!("must be a number, got {}", shown(v))))
}

/// Applies `**params` to `sc`: the `[search]` parameters through [`ps::Scenario::set`] (a new
/// `seed` redraws random robot placements, a list gives one value per robot), `alpha` and
/// `confidence` through [`ps::params::samples_from`], `failures` added to the scenario's (as
/// the CLI's `--fail` does), and the name.
pub fn apply_params(
    sc: &mut ps::Scenario,
    params: Option<&Bound<'_, PyDict>>,
    who: &str,
) -> PyResult<()> {
    let Some(params) = params else {
        return Ok(());
    };
    let (mut alpha, mut confidence) = (None, None);
    for (k, v) in params.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "alpha" => alpha = Some(float_param(&v, "search.alpha")?),
            "confidence" => confidence = Some(float_param(&v, "search.confidence")?),
            _ => apply_one(sc, &key, &v, who)?,
        }
    }
    samples_from(sc, alpha, confidence, params.contains("samples")?)
}

/// Applies the keyword `key` (any but `alpha` and `confidence`).
fn apply_one(sc: &mut ps::Scenario, key: &str, v: &Bound<'_, PyAny>, who: &str) -> PyResult<()> {
    if let Some(p) = ps::params::param(key) {
        let (mut text, mut list) = (String::new(), Vec::new());
        let value = value(v, p.per_robot, &mut text, &mut list);
        return sc.set(key, value).map_err(|e| invalid(&e.field, e.message));
    }
    match key {
        "failures" => {
            let f: Vec<(u32, u32)> = v.extract().map_err(|_| {
                invalid(
                    "failures",
                    format!(
                        "expected a list of (robot, iteration) pairs of integers in 0..2^32, got {}",
                        shown(v)
                    ),
                )
            })?;
            sc.failures.extend(
                f.into_iter()
                    .map(|(robot, iteration)| Failure { robot, iteration }),
            );
        }
        "name" => {
            sc.name = v
                .extract()
                .map_err(|_| invalid("name", format!("must be a string, got {}", shown(v))))?
        }
        _ => {
            return Err(PyTypeError::new_err(format!(
                "{who} got an unexpected keyword argument '{}' (allowed: {})",
                quote(key),
                param_names().join(", ")
            )))
        }
    }
    Ok(())
}

/// `search.samples` from `alpha` and `confidence` (both or neither, and not with `samples`).
fn samples_from(
    sc: &mut ps::Scenario,
    alpha: Option<f64>,
    confidence: Option<f64>,
    has_samples: bool,
) -> PyResult<()> {
    let (a, c) = match (alpha, confidence) {
        (None, None) => return Ok(()),
        (Some(a), Some(c)) if !has_samples => (a, c),
        _ => {
            return Err(invalid(
                "search.samples",
                "give either `samples` or both `alpha` and `confidence`".into(),
            ))
        }
    };
    sc.params.samples = ps::params::samples_from(a, c).map_err(|e| invalid(&e.field, e.message))?;
    Ok(())
}

/// The `[search]` values as a dict.
pub fn params_dict<'py>(py: Python<'py>, p: &SearchParams) -> PyResult<Bound<'py, PyDict>> {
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
    d.set_item("execution", p.execution.name())?;
    d.set_item("partition", p.partition.name())?;
    Ok(d)
}
