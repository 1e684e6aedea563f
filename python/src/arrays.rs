//! numpy arrays in and out: the grid, POD map, points and labels a caller passes, checked
//! (shape, dtype, values) before use, and memory admission before anything proportional to
//! the grid is copied; Rust vectors back as numpy arrays without a per-element copy.

use crate::boundary::{err, invalid, IN_CODE};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use podsearch_rs as ps;
use ps::grid::Grid;
use ps::scenario::input::num;
use ps::voronoi::CellBox;
use ps::Error;
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;

/// `obj` as a numpy array (`numpy.asarray`: no copy for an array), with its shape and dtype.
pub fn asarray<'py>(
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

pub fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype().to_string()
}

/// The bool `(H, W)` array `free` (true = free cell), checked but not copied.
pub fn free_array<'py>(free: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyUntypedArray>> {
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
    Ok(a)
}

/// Memory admission ([`ps::admission`]) of a grid of the shape of `free` (from
/// [`free_array`]) with `robots` robots of `samples` samples each, before anything
/// proportional to it is allocated: a `MemoryError` naming the shape and the memory needed
/// (`PODSEARCH_MEMORY_LIMIT`, in bytes, overrides the memory measured as available).
pub fn admit(free: &Bound<'_, PyUntypedArray>, robots: usize, samples: usize) -> PyResult<()> {
    let (h, w) = (free.shape()[0], free.shape()[1]);
    let cells = (h as u64).saturating_mul(w as u64);
    let need = ps::admission::estimate(cells, robots as u64, samples as u64);
    match ps::admission::check(std::path::Path::new(IN_CODE), "grid", need) {
        Ok(()) => Ok(()),
        Err(Error::Invalid { message, .. }) => {
            let team = match samples {
                0 => format!("{robots} robot(s)"),
                _ => format!("{robots} robot(s) x {samples} samples"),
            };
            Err(PyMemoryError::new_err(format!(
                "{IN_CODE}: field `grid`: a grid of shape [{h}, {w}] (rows, cols) with {team} \
                 {message}"
            )))
        }
        Err(e) => Err(err(e)),
    }
}

/// The obstacle mask of an array from [`free_array`] (one byte per cell).
pub fn read_free(a: &Bound<'_, PyUntypedArray>) -> PyResult<Grid> {
    let (h, w) = (a.shape()[0], a.shape()[1]);
    let arr = a.cast::<PyArray2<bool>>()?.readonly();
    let blocked: Vec<bool> = arr.as_array().iter().map(|&f| !f).collect();
    Ok(Grid {
        width: w,
        height: h,
        blocked,
    })
}

/// A float `(H, W)` POD map, checked as the CLI checks a `pod.file` (every cell, obstacles
/// included: finite, >= 0 and within float32's range), as float32.
pub fn read_pod(pod: &Bound<'_, PyAny>, grid: &Grid) -> PyResult<Vec<f32>> {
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
    let bad = |i: usize, v: f64, what: &str| {
        invalid(
            "pod",
            format!("value {} at [{}, {}] {what}", num(v), i / w, i % w),
        )
    };
    let mut vals = Vec::with_capacity(h * w);
    if a.dtype().is_equiv_to(&numpy::dtype::<f32>(a.py())) {
        for (i, &v) in a
            .cast::<PyArray2<f32>>()?
            .readonly()
            .as_array()
            .iter()
            .enumerate()
        {
            if !(v.is_finite() && v >= 0.0) {
                // through its shortest decimal form: -0.1, not -0.10000000149011612
                return Err(bad(
                    i,
                    v.to_string().parse().unwrap_or(v as f64),
                    "is negative or not finite",
                ));
            }
            vals.push(v);
        }
    } else if a.dtype().kind() == b'f' {
        // float64, or another float layout (byte order, float16) converted to it
        let a = asarray(a.as_any(), Some("float64"))?;
        for (i, &v) in a
            .cast::<PyArray2<f64>>()?
            .readonly()
            .as_array()
            .iter()
            .enumerate()
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(i, v, "is negative or not finite"));
            }
            if v > f32::MAX as f64 {
                return Err(bad(i, v, "does not fit in float32 (at most 3.4028235e38)"));
            }
            vals.push(v as f32);
        }
    } else {
        return Err(invalid(
            "pod",
            format!(
                "must be a float32 or float64 array, got dtype {}",
                dtype_name(&a)
            ),
        ));
    }
    Ok(vals)
}

/// How many points an `(n, 2)` array (or list of pairs) holds, without reading them (0 for
/// anything else: [`read_points`] says what is wrong with it).
pub fn point_count(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    let a = asarray(obj, None)?;
    Ok(if a.ndim() == 2 { a.shape()[0] } else { 0 })
}

/// An `(n, 2)` array of float points `(x, y)` (lists of pairs are fine), as `Vec<[f64; 2]>`.
pub fn read_points(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Result<Vec<[f64; 2]>, String>> {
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

pub fn read_robots(obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 2]>> {
    read_points(obj, "`robots`")?.map_err(|m| invalid("robots.positions", m))
}

/// An integer `(H, W)` partition `labels` for `grid` (-1 on its obstacles, a robot index on
/// its free cells), read as 64-bit integers (signed or unsigned, as given) and checked before
/// the narrowing to int32, so nothing wraps (an int64 `2**32` is refused, not read as robot
/// 0): a value on a free cell must lie in `0..=max`, `max` one less than the number of free
/// cells (every robot's region holds at least one), at most `i32::MAX`; the message names the
/// value and its `[row, col]`. Returns the labels and the robot count (largest label + 1).
pub fn read_labels(labels: &Bound<'_, PyAny>, grid: &Grid) -> PyResult<(Vec<i32>, usize)> {
    let (w, h) = (grid.width, grid.height);
    let a = asarray(labels, None)?;
    if a.shape() != [h, w] {
        return Err(PyValueError::new_err(format!(
            "labels: shape {:?} does not match the grid [{h}, {w}] (rows, cols)",
            a.shape()
        )));
    }
    let kind = a.dtype().kind();
    if !matches!(kind, b'i' | b'u') {
        return Err(PyValueError::new_err(format!(
            "labels: must be an integer array (robot index, -1 on obstacles), got dtype {}",
            dtype_name(&a)
        )));
    }
    let label = if kind == b'u' {
        let a = asarray(a.as_any(), Some("uint64"))?;
        let a = a.cast::<PyArray2<u64>>()?.readonly();
        check_labels(a.as_array().iter().map(|&v| v as i128), grid)?
    } else {
        let a = asarray(a.as_any(), Some("int64"))?;
        let a = a.cast::<PyArray2<i64>>()?.readonly();
        check_labels(a.as_array().iter().map(|&v| v as i128), grid)?
    };
    let n = label.iter().map(|&l| l as i64 + 1).max().unwrap_or(0) as usize;
    Ok((label, n))
}

/// The labels `vals` (row-major) checked against `grid` (see [`read_labels`]), as int32.
fn check_labels(vals: impl Iterator<Item = i128>, grid: &Grid) -> PyResult<Vec<i32>> {
    let free = grid.blocked.iter().filter(|b| !**b).count();
    let max = (free as i128 - 1).min(i32::MAX as i128);
    let mut out = Vec::with_capacity(grid.blocked.len());
    for (i, (v, &blocked)) in vals.zip(&grid.blocked).enumerate() {
        let wrong = if blocked {
            (v != -1).then(|| "the cell is an obstacle (false in `free`), which needs -1".into())
        } else if v < 0 {
            Some("a free cell needs a robot index >= 0 (-1 is for obstacles)".into())
        } else if v > max {
            Some(format!(
                "robot indices run 0..={max} (every robot owns at least one of the {free} free cells)"
            ))
        } else {
            None
        };
        if let Some(m) = wrong {
            let w = grid.width;
            return Err(PyValueError::new_err(format!(
                "labels: value {v} at [{}, {}]: {m}",
                i / w,
                i % w
            )));
        }
        out.push(v as i32);
    }
    Ok(out)
}

/// Exact bounding boxes of the labels `0..n` (labels from [`read_labels`]: all below `n`).
pub fn label_boxes(label: &[i32], width: usize, n: usize) -> Vec<CellBox> {
    let mut boxes = vec![CellBox::EMPTY; n];
    for (i, &l) in label.iter().enumerate() {
        if l >= 0 {
            boxes[l as usize].add((i / width) as u32, (i % width) as u32);
        }
    }
    boxes
}

/// A Rust vector as a numpy array of `shape` (no copy).
pub fn array2<'py, T: numpy::Element>(
    py: Python<'py>,
    h: usize,
    w: usize,
    v: Vec<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let a = Array2::from_shape_vec((h, w), v)
        .map_err(|e| crate::boundary::internal(&format!("array of {h} x {w}: {e}")))?;
    Ok(a.into_pyarray(py))
}

pub fn points<'py>(py: Python<'py>, p: &[[f64; 2]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    array2(py, p.len(), 2, p.iter().flatten().copied().collect())
}
