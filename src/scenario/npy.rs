//! `.npy` arrays in: a strict reader of our own (the header dictionary is parsed by hand, see
//! [`f64_2d_from_bytes`]). Arrays are written, atomically, by [`crate::output::write_npy`].

use super::input::{quote, read_input, InputKind};
use crate::error::{Error, Result};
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

/// Longest `.npy` header accepted, in bytes (numpy's own `max_header_size` default).
const MAX_HEADER: usize = 10_000;

/// The header dictionary of an `.npy` file, parsed strictly: `{'descr': '<f8',
/// 'fortran_order': False, 'shape': (10, 20), }` with the keys in any order, each once.
struct Header {
    descr: String,
    fortran: bool,
    shape: Vec<u64>,
}

fn parse_header(h: &str, path: &Path) -> Result<Header> {
    let bad = |what: &str| {
        Error::format(
            path,
            format!(".npy header {what}: `{}`", quote(h.trim_end())),
        )
    };
    let b = h.trim_end().as_bytes();
    let mut i = 0;
    let ws = |i: &mut usize| {
        while *i < b.len() && b[*i].is_ascii_whitespace() {
            *i += 1;
        }
    };
    let string = |i: &mut usize| -> Option<String> {
        let q = *b.get(*i)?;
        if q != b'\'' && q != b'"' {
            return None;
        }
        let start = *i + 1;
        let len = b[start..].iter().position(|&c| c == q)?;
        *i = start + len + 1;
        Some(String::from_utf8_lossy(&b[start..start + len]).into_owned())
    };
    let int = |i: &mut usize| -> Option<u64> {
        let start = *i;
        let mut v: u64 = 0;
        while *i < b.len() && b[*i].is_ascii_digit() {
            v = v.checked_mul(10)?.checked_add((b[*i] - b'0') as u64)?;
            *i += 1;
        }
        if *i == start {
            return None;
        }
        if b.get(*i) == Some(&b'L') {
            *i += 1;
        }
        Some(v)
    };
    ws(&mut i);
    if b.get(i) != Some(&b'{') {
        return Err(bad("is not a dictionary"));
    }
    i += 1;
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        ws(&mut i);
        if b.get(i) == Some(&b'}') {
            i += 1;
            break;
        }
        let key = string(&mut i).ok_or_else(|| bad("has a key that is not a string"))?;
        ws(&mut i);
        if b.get(i) != Some(&b':') {
            return Err(bad("lacks a `:` after a key"));
        }
        i += 1;
        ws(&mut i);
        match key.as_str() {
            "descr" if descr.is_none() => {
                descr =
                    Some(string(&mut i).ok_or_else(|| bad("has a `descr` that is not a string"))?)
            }
            "fortran_order" if fortran.is_none() => {
                fortran = Some(if b[i..].starts_with(b"True") {
                    true
                } else if b[i..].starts_with(b"False") {
                    false
                } else {
                    return Err(bad("has a `fortran_order` that is not True or False"));
                });
                i += if fortran == Some(true) { 4 } else { 5 };
            }
            "shape" if shape.is_none() => {
                if b.get(i) != Some(&b'(') {
                    return Err(bad("has a `shape` that is not a tuple"));
                }
                i += 1;
                let mut dims = Vec::new();
                loop {
                    ws(&mut i);
                    if b.get(i) == Some(&b')') {
                        i += 1;
                        break;
                    }
                    dims.push(int(&mut i).ok_or_else(|| {
                        bad("has a `shape` entry that is not an integer below 2^64")
                    })?);
                    ws(&mut i);
                    match b.get(i) {
                        Some(b',') => i += 1,
                        Some(b')') => {}
                        _ => return Err(bad("has a malformed `shape`")),
                    }
                }
                shape = Some(dims);
            }
            _ => {
                return Err(bad(&format!(
                    "has an unexpected or repeated key `{}`",
                    quote(&key)
                )))
            }
        }
        ws(&mut i);
        match b.get(i) {
            Some(b',') => i += 1,
            Some(b'}') => {}
            _ => return Err(bad("lacks a `,` between entries")),
        }
    }
    ws(&mut i);
    if i != b.len() {
        return Err(bad("has data after the dictionary"));
    }
    match (descr, fortran, shape) {
        (Some(descr), Some(fortran), Some(shape)) => Ok(Header {
            descr,
            fortran,
            shape,
        }),
        _ => Err(bad("lacks one of `descr`, `fortran_order`, `shape`")),
    }
}

/// The header of an `.npy` file in `bytes` (strictly parsed, at most [`MAX_HEADER`] bytes)
/// and the offset of its data.
fn header_of(bytes: &[u8], path: &Path) -> Result<(Header, usize)> {
    let off = data_offset(bytes, path)?;
    let hstart = if bytes[6] == 1 { 10 } else { 12 };
    if off - hstart > MAX_HEADER {
        return Err(Error::format(
            path,
            format!(
                ".npy header is {} bytes; at most {MAX_HEADER} are accepted",
                off - hstart
            ),
        ));
    }
    let htext = std::str::from_utf8(&bytes[hstart..off])
        .map_err(|_| Error::format(path, ".npy header is not text"))?;
    Ok((parse_header(htext, path)?, off))
}

/// The number of values of `shape`, when the data after `off` holds them (`size` bytes each,
/// up to a small slack) — checked before anything is allocated.
fn checked_count(
    bytes: &[u8],
    off: usize,
    shape: &[u64],
    size: u64,
    descr: &str,
    path: &Path,
) -> Result<usize> {
    let need = shape
        .iter()
        .try_fold(size, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= usize::MAX as u64 / 2);
    let have = (bytes.len() - off) as u64;
    match need {
        Some(n) if have >= n && have - n <= TRAILING_SLACK as u64 => {
            Ok(shape.iter().product::<u64>() as usize)
        }
        _ => Err(Error::format(
            path,
            format!(
                ".npy header claims shape {shape:?} of {descr} ({} bytes) but the file has \
                 {have} bytes of data",
                need.map_or("too many".to_string(), |n| n.to_string())
            ),
        )),
    }
}

/// Reads a `float32` C-order array of any shape, returning `(shape, values)`: the strict
/// reader of [`read_f64_2d`] for arrays such as a motion field (`(H, W, 2)`). The file is
/// admitted first ([`super::input`]).
pub fn read_f32_nd(path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let bytes = read_input(path, InputKind::Npy)?;
    f32_nd_from_bytes(&bytes, path)
}

/// Parses the bytes of a little-endian `float32` C-order `.npy` array of any shape as if read
/// from `path` (the checks of [`f64_2d_from_bytes`]; other dtypes are refused).
pub fn f32_nd_from_bytes(bytes: &[u8], path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let (header, off) = header_of(bytes, path)?;
    if header.fortran {
        return Err(Error::format(
            path,
            "Fortran-order arrays are not supported; save in C order",
        ));
    }
    if header.descr != "<f4" {
        return Err(Error::format(
            path,
            format!(
                "dtype `{}` not supported here: use float32 (little-endian, `<f4`)",
                quote(&header.descr)
            ),
        ));
    }
    let count = checked_count(bytes, off, &header.shape, 4, &header.descr, path)?;
    let values = bytes[off..]
        .chunks_exact(4)
        .take(count)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    Ok((header.shape.iter().map(|&d| d as usize).collect(), values))
}

/// Parses the bytes of a 2-D `float32`/`float64` (little-endian) C-order `.npy` array as if
/// read from `path` (errors name it). The header is parsed strictly (at most 10,000 bytes, a
/// flat dictionary), and the data size it implies (shape x dtype) must agree with the bytes
/// there are (up to a small slack) before any value is allocated.
pub fn f64_2d_from_bytes(bytes: &[u8], path: &Path) -> Result<([usize; 2], Vec<f64>)> {
    let (header, off) = header_of(bytes, path)?;
    let shape = header.shape;
    if shape.len() != 2 {
        return Err(Error::format(
            path,
            quote(&format!("expected a 2-D array, got shape {shape:?}")),
        ));
    }
    if header.fortran {
        return Err(Error::format(
            path,
            "Fortran-order arrays are not supported; save in C order",
        ));
    }
    let descr = header.descr;
    let size = match descr.as_str() {
        "<f8" => 8u64,
        "<f4" => 4,
        other => {
            return Err(Error::format(
                path,
                format!(
                    "dtype `{}` not supported: use float32 or float64 (little-endian)",
                    quote(other)
                ),
            ))
        }
    };
    let count = checked_count(bytes, off, &shape, size, &descr, path)?;
    let data = &bytes[off..];
    let values: Vec<f64> = if size == 8 {
        data.chunks_exact(8)
            .take(count)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect()
    } else {
        data.chunks_exact(4)
            .take(count)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
            .collect()
    };
    Ok(([shape[0] as usize, shape[1] as usize], values))
}
