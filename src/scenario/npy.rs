//! `.npy` arrays in and out (via `npyz`).

use super::input::{quote, read_input, InputKind};
use crate::error::{Error, Result};
use npyz::WriterBuilder;
use std::path::Path;

/// Reads a 2-D `float32` or `float64` C-order array, returning `(shape, values as f64)`.
/// The file is admitted first ([`super::input`]); see [`f64_2d_from_bytes`].
pub fn read_f64_2d(path: &Path) -> Result<([usize; 2], Vec<f64>)> {
    let bytes = read_input(path, InputKind::Npy)?;
    f64_2d_from_bytes(&bytes, path)
}

/// Slack allowed after the data an `.npy` header implies, in bytes.
const TRAILING_SLACK: usize = 4096;

/// The offset of the data in an `.npy` file: after the magic, version and header length.
fn data_offset(bytes: &[u8], path: &Path) -> Result<usize> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(Error::format(path, "not an .npy file (bad magic)"));
    }
    let off = match bytes[6] {
        1 => 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize,
        2 | 3 if bytes.len() >= 12 => {
            12 + u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize
        }
        v => {
            return Err(Error::format(
                path,
                format!(".npy format version {v} is not supported (1, 2 or 3)"),
            ))
        }
    };
    if off > bytes.len() {
        return Err(Error::format(
            path,
            format!(
                ".npy header claims {off} bytes but the file has {}",
                bytes.len()
            ),
        ));
    }
    Ok(off)
}

/// Parses the bytes of a 2-D `float32`/`float64` C-order `.npy` array as if read from `path`
/// (errors name it). The data size the header implies (shape x dtype) must agree with the
/// bytes there are (up to a small slack) before any value is allocated.
pub fn f64_2d_from_bytes(bytes: &[u8], path: &Path) -> Result<([usize; 2], Vec<f64>)> {
    let off = data_offset(bytes, path)?;
    let npy = npyz::NpyFile::new(bytes).map_err(|e| Error::format(path, quote(&e.to_string())))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 {
        return Err(Error::format(
            path,
            quote(&format!("expected a 2-D array, got shape {shape:?}")),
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
    let size = match descr.as_str() {
        "<f8" => 8u64,
        "<f4" => 4,
        other => {
            return Err(Error::format(
                path,
                format!(
                    "dtype `{}` not supported: use float32 or float64",
                    quote(other)
                ),
            ))
        }
    };
    let need = shape[0]
        .checked_mul(shape[1])
        .and_then(|n| n.checked_mul(size))
        .filter(|&n| n <= usize::MAX as u64 / 2);
    let have = (bytes.len() - off) as u64;
    match need {
        Some(n) if have >= n && have - n <= TRAILING_SLACK as u64 => {}
        _ => {
            return Err(Error::format(
                path,
                format!(
                    ".npy header claims shape [{}, {}] of {descr} ({} bytes) but the file has \
                     {have} bytes of data",
                    shape[0],
                    shape[1],
                    need.map_or("too many".to_string(), |n| n.to_string())
                ),
            ))
        }
    }
    let values: Vec<f64> = match size {
        8 => npy.into_vec::<f64>(),
        _ => npy
            .into_vec::<f32>()
            .map(|v| v.into_iter().map(|x| x as f64).collect()),
    }
    .map_err(|e| Error::format(path, quote(&e.to_string())))?;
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
