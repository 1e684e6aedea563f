//! `.npy` arrays in and out (via `npyz`).

use crate::error::{Error, Result};
use npyz::WriterBuilder;
use std::path::Path;

/// Reads a 2-D `float32` or `float64` C-order array, returning `(shape, values as f64)`.
pub fn read_f64_2d(path: &Path) -> Result<([usize; 2], Vec<f64>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| Error::format(path, e.to_string()))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 {
        return Err(Error::format(
            path,
            format!("expected a 2-D array, got shape {shape:?}"),
        ));
    }
    if npy.order() != npyz::Order::C {
        return Err(Error::format(
            path,
            "Fortran-order arrays are not supported; save in C order",
        ));
    }
    let descr = npy
        .dtype()
        .descr()
        .trim_matches(|c| c == '\'' || c == '"')
        .to_string();
    let values: Vec<f64> = match descr.as_str() {
        "<f8" => npy.into_vec::<f64>(),
        "<f4" => npy
            .into_vec::<f32>()
            .map(|v| v.into_iter().map(|x| x as f64).collect()),
        other => {
            return Err(Error::format(
                path,
                format!("dtype `{other}` not supported: use float32 or float64"),
            ))
        }
    }
    .map_err(|e| Error::format(path, e.to_string()))?;
    Ok(([shape[0] as usize, shape[1] as usize], values))
}

/// Writes a C-order array of `f32` with `shape`.
pub fn write_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<()> {
    write(path, shape, data)
}

/// Writes a C-order array of `i32` with `shape`.
pub fn write_i32(path: &Path, shape: &[usize], data: &[i32]) -> Result<()> {
    write(path, shape, data)
}

fn write<T: npyz::AutoSerialize + Copy>(path: &Path, shape: &[usize], data: &[T]) -> Result<()> {
    let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let shape: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&shape)
        .writer(std::io::BufWriter::new(f))
        .begin_nd()
        .map_err(|e| Error::io(path, e))?;
    w.extend(data.iter().copied())
        .map_err(|e| Error::io(path, e))?;
    w.finish().map_err(|e| Error::io(path, e))
}
