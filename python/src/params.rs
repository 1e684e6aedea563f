//! The keyword arguments of `Scenario(...)` and `Scenario.replace(...)`: the `[search]` table,
//! per-robot values, failures and the name, checked as the CLI checks the TOML fields (the
//! ranges here, the rest by `Scenario::validate`). Messages quote a caller's value cut to 100
//! characters, control characters escaped, and numbers with bounded width.

use crate::boundary::{invalid, shown};
use podsearch_rs as ps;
use ps::scenario::input::{num, quote};
use ps::scenario::{Failure, SensingMode};
use ps::SearchParams;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt};

/// The most samples per robot (`search.samples`).
const MAX_SAMPLES: i64 = 1 << 20;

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

/// The CLI's range check of an integer field (`int_field`), as a `ValueError`.
fn int_param(v: &Bound<'_, PyAny>, field: &str, lo: i64, hi: i64) -> PyResult<i64> {
    let x: i64 = v.extract().map_err(|_| {
        if v.is_instance_of::<PyInt>() {
            invalid(field, format!("must be in {lo}..={hi}, got {}", shown(v)))
        } else {
            invalid(field, format!("must be an integer, got {}", shown(v)))
        }
    })?;
    if x < lo || x > hi {
        return Err(invalid(field, format!("must be in {lo}..={hi}, got {x}")));
    }
    Ok(x)
}

fn float_param(v: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    v.extract()
        .map_err(|_| invalid(field, format!("must be a number, got {}", shown(v))))
}

/// A scalar (every robot) or one value per robot (a heterogeneous team).
fn team_param(v: &Bound<'_, PyAny>, field: &str) -> PyResult<(Option<f64>, Option<Vec<f64>>)> {
    if let Ok(x) = v.extract::<f64>() {
        return Ok((Some(x), None));
    }
    let list: Vec<f64> = v.extract().map_err(|_| {
        invalid(
            field,
            format!("must be a number or one number per robot, got {}", shown(v)),
        )
    })?;
    Ok((None, Some(list)))
}

fn sensing(v: &Bound<'_, PyAny>) -> PyResult<SensingMode> {
    let wrong = || {
        invalid(
            "search.sensing",
            format!("`{}`: expected \"swept\" or \"at_goal\"", shown(v)),
        )
    };
    match v.extract::<String>().map_err(|_| wrong())?.as_str() {
        "swept" => Ok(SensingMode::Swept),
        "at_goal" => Ok(SensingMode::AtGoal),
        _ => Err(wrong()),
    }
}

/// Applies `**params` to `sc` (the `[search]` table, per-robot arrays, failures, name).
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
    let p = &mut sc.params;
    match key {
        "beta" => match team_param(v, "search.beta")? {
            (Some(x), _) => p.beta = x,
            (_, list) => sc.team.beta = list,
        },
        "sensing_radius" => match team_param(v, "search.sensing_radius")? {
            (Some(x), _) => p.sensing_radius = x,
            (_, list) => sc.team.sensing_radius = list,
        },
        "u_max" => match team_param(v, "search.u_max")? {
            (Some(x), _) => p.u_max = x,
            (_, list) => sc.team.u_max = list,
        },
        "samples" => p.samples = int_param(v, "search.samples", 1, MAX_SAMPLES)? as usize,
        "iterations" => p.iterations = int_param(v, "search.iterations", 0, 1 << 24)? as usize,
        "seed" => {
            p.seed = v.extract().map_err(|_| {
                invalid(
                    "search.seed",
                    format!("must be an integer in 0..2^64, got {}", shown(v)),
                )
            })?
        }
        "dt" => p.dt = float_param(v, "search.dt")?,
        "max_control_steps" => {
            p.max_control_steps = int_param(v, "search.max_control_steps", 0, 1 << 16)? as u32
        }
        "goal_tolerance" => p.goal_tolerance = float_param(v, "search.goal_tolerance")?,
        "sample_attempts" => {
            p.sample_attempts = int_param(v, "search.sample_attempts", 1, 1 << 16)? as u32
        }
        "candidates" => p.candidates = int_param(v, "search.candidates", 1, 1024)? as usize,
        "sensing" => p.sensing = sensing(v)?,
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
            sc.failures = f
                .into_iter()
                .map(|(robot, iteration)| Failure { robot, iteration })
                .collect();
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
                PARAM_NAMES.join(", ")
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
    let either = || {
        invalid(
            "search.samples",
            "give either `samples` or both `alpha` and `confidence`".into(),
        )
    };
    let (a, c) = match (alpha, confidence) {
        (None, None) => return Ok(()),
        (Some(a), Some(c)) if !has_samples => (a, c),
        _ => return Err(either()),
    };
    for (v, field) in [(a, "search.alpha"), (c, "search.confidence")] {
        if !(v > 0.0 && v < 1.0) {
            return Err(invalid(field, format!("must be in (0, 1), got {}", num(v))));
        }
    }
    // 0 when the count overflows (alpha so small that 1 - alpha rounds to 1)
    let n = ps::sampling::sample_count(a, c) as u64;
    if n == 0 || n > MAX_SAMPLES as u64 {
        let need = match n {
            0 => "more samples than can be counted".to_string(),
            _ => format!("{n} samples"),
        };
        return Err(invalid(
            "search.samples (from alpha, confidence)",
            format!(
                "alpha {} with confidence {} needs {need} per robot; at most {MAX_SAMPLES} are allowed (raise alpha or lower confidence)",
                num(a),
                num(c)
            ),
        ));
    }
    sc.params.samples = n as usize;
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
    Ok(d)
}
