//! `.npy` arrays in: a strict reader of our own (the header dictionary is parsed by hand, see
//! [`f64_2d_from_bytes`]). Arrays are written, atomically, by [`crate::cli::write_npy`].

use super::input::{quote, read_input, InputKind};
use crate::error::{Error, Result};
use std::path::Path;

/// Reads a 2-D `float32` or `float64` array (C or Fortran order), returning `(shape, values
/// as f64)` in C order.
/// The file is admitted first ([`super::input`]); see [`f64_2d_from_bytes`].
pub fn read_f64_2d(path: &Path) -> Result<([usize; 2], Vec<f64>)> {
    let bytes = read_input(path, InputKind::Npy)?;
    f64_2d_from_bytes(&bytes, path)
}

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

/// A position in the header text, for [`parse_header`].
struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }
    fn ws(&mut self) {
        while self.peek().is_some_and(|c| c.is_ascii_whitespace()) {
            self.i += 1;
        }
    }
    /// Steps over `c` when it comes next (after whitespace).
    fn eat(&mut self, c: u8) -> bool {
        self.ws();
        let there = self.peek() == Some(c);
        self.i += there as usize;
        there
    }
    /// A quoted string (single or double quotes, no escapes).
    fn string(&mut self) -> Option<String> {
        self.ws();
        let q = self.peek().filter(|&q| q == b'\'' || q == b'"')?;
        let start = self.i + 1;
        let len = self.b[start..].iter().position(|&c| c == q)?;
        self.i = start + len + 1;
        Some(String::from_utf8_lossy(&self.b[start..start + len]).into_owned())
    }
    /// A non-negative integer below 2^64 (a Python 2 `L` suffix allowed).
    fn int(&mut self) -> Option<u64> {
        self.ws();
        let start = self.i;
        let mut v: u64 = 0;
        while let Some(d) = self.peek().filter(u8::is_ascii_digit) {
            v = v.checked_mul(10)?.checked_add((d - b'0') as u64)?;
            self.i += 1;
        }
        if self.i == start {
            return None;
        }
        self.i += (self.peek() == Some(b'L')) as usize;
        Some(v)
    }
    /// `True` or `False`.
    fn boolean(&mut self) -> Option<bool> {
        self.ws();
        for (word, v) in [(&b"True"[..], true), (&b"False"[..], false)] {
            if self.b[self.i..].starts_with(word) {
                self.i += word.len();
                return Some(v);
            }
        }
        None
    }
    /// A tuple of integers: `()`, `(10,)`, `(10, 20)`.
    fn shape(&mut self) -> std::result::Result<Vec<u64>, &'static str> {
        if !self.eat(b'(') {
            return Err("has a `shape` that is not a tuple");
        }
        let mut dims = Vec::new();
        while !self.eat(b')') {
            dims.push(
                self.int()
                    .ok_or("has a `shape` entry that is not an integer below 2^64")?,
            );
            self.ws();
            match self.peek() {
                Some(b',') => self.i += 1,
                Some(b')') => {}
                _ => return Err("has a malformed `shape`"),
            }
        }
        Ok(dims)
    }
}

fn parse_header(h: &str, path: &Path) -> Result<Header> {
    let bad = |what: &str| {
        Error::format(
            path,
            format!(".npy header {what}: `{}`", quote(h.trim_end())),
        )
    };
    let mut cur = Cursor {
        b: h.trim_end().as_bytes(),
        i: 0,
    };
    if !cur.eat(b'{') {
        return Err(bad("is not a dictionary"));
    }
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    while !cur.eat(b'}') {
        let key = cur
            .string()
            .ok_or_else(|| bad("has a key that is not a string"))?;
        if !cur.eat(b':') {
            return Err(bad("lacks a `:` after a key"));
        }
        match key.as_str() {
            "descr" if descr.is_none() => {
                descr = Some(
                    cur.string()
                        .ok_or_else(|| bad("has a `descr` that is not a string"))?,
                )
            }
            "fortran_order" if fortran.is_none() => {
                fortran = Some(
                    cur.boolean()
                        .ok_or_else(|| bad("has a `fortran_order` that is not True or False"))?,
                )
            }
            "shape" if shape.is_none() => shape = Some(cur.shape().map_err(bad)?),
            _ => {
                return Err(bad(&format!(
                    "has an unexpected or repeated key `{}`",
                    quote(&key)
                )))
            }
        }
        cur.ws();
        match cur.peek() {
            Some(b',') => cur.i += 1,
            Some(b'}') => {}
            _ => return Err(bad("lacks a `,` between entries")),
        }
    }
    cur.ws();
    if cur.i != cur.b.len() {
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

/// The number of values of `shape`, when the data after `off` holds exactly them (`size`
/// bytes each) — checked before anything is allocated; trailing bytes are refused.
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
        Some(n) if have == n => Ok(shape.iter().product::<u64>() as usize),
        Some(n) if have > n => Err(Error::format(
            path,
            format!(
                ".npy header claims shape {shape:?} of {descr} ({n} bytes) but the file has \
                 {have} bytes of data: {} bytes after the array (a damaged or concatenated file?)",
                have - n
            ),
        )),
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

/// The `count` values after `off` in C (row-major) order, `size` bytes each decoded by
/// `decode`: in file order, or for a Fortran-order array (`fortran`, column-major, as
/// `np.save(f, a.T)` writes) read in transposed order, so that index `[i, j, ...]` of `shape`
/// is at `i * shape[1] * ... + j * ... + ...` either way.
fn values<T>(
    bytes: &[u8],
    off: usize,
    shape: &[u64],
    fortran: bool,
    size: usize,
    decode: impl Fn(&[u8]) -> T,
) -> Vec<T> {
    let data = &bytes[off..];
    let count = shape.iter().product::<u64>() as usize;
    if !fortran || shape.len() < 2 {
        return data.chunks_exact(size).take(count).map(decode).collect();
    }
    // strides of the file (Fortran order): the first index moves fastest
    let dims: Vec<usize> = shape.iter().map(|&d| d as usize).collect();
    let mut strides = vec![1usize; dims.len()];
    for k in 1..dims.len() {
        strides[k] = strides[k - 1] * dims[k - 1];
    }
    let mut idx = vec![0usize; dims.len()];
    let mut at = 0usize;
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        out.push(decode(&data[at * size..(at + 1) * size]));
        // the next index in C order: the last index moves fastest
        for k in (0..dims.len()).rev() {
            idx[k] += 1;
            at += strides[k];
            if idx[k] < dims[k] {
                break;
            }
            at -= strides[k] * dims[k];
            idx[k] = 0;
        }
    }
    out
}

/// Reads a `float32` array of any shape (C or Fortran order), returning `(shape, values)` in
/// C order: the strict reader of [`read_f64_2d`] for arrays such as a motion field
/// (`(H, W, 2)`). The file is admitted first ([`super::input`]).
pub fn read_f32_nd(path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let bytes = read_input(path, InputKind::Npy)?;
    f32_nd_from_bytes(&bytes, path)
}

/// Parses the bytes of a little-endian `float32` `.npy` array of any shape (C or Fortran
/// order; values returned in C order) as if read from `path` (the checks of
/// [`f64_2d_from_bytes`]; other dtypes are refused).
pub fn f32_nd_from_bytes(bytes: &[u8], path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let (header, off) = header_of(bytes, path)?;
    if header.descr != "<f4" {
        return Err(Error::format(
            path,
            format!(
                "dtype `{}` not supported here: use float32 (little-endian, `<f4`)",
                quote(&header.descr)
            ),
        ));
    }
    checked_count(bytes, off, &header.shape, 4, &header.descr, path)?;
    let vals = values(bytes, off, &header.shape, header.fortran, 4, |c| {
        f32::from_le_bytes(c.try_into().expect("4 bytes"))
    });
    Ok((header.shape.iter().map(|&d| d as usize).collect(), vals))
}

/// Parses the bytes of a 2-D `float32`/`float64` (little-endian) `.npy` array, C or Fortran
/// order (values returned in C order, `[row, col]` at `row * cols + col`), as if read from
/// `path` (errors name it). The header is parsed strictly (at most 10,000 bytes, a flat
/// dictionary), and the data size it implies (shape x dtype) must be exactly the bytes there
/// are before any value is allocated.
pub fn f64_2d_from_bytes(bytes: &[u8], path: &Path) -> Result<([usize; 2], Vec<f64>)> {
    let (header, off) = header_of(bytes, path)?;
    let shape = header.shape;
    if shape.len() != 2 {
        return Err(Error::format(
            path,
            quote(&format!("expected a 2-D array, got shape {shape:?}")),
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
    checked_count(bytes, off, &shape, size, &descr, path)?;
    let vals = if size == 8 {
        values(bytes, off, &shape, header.fortran, 8, |c| {
            f64::from_le_bytes(c.try_into().expect("8 bytes"))
        })
    } else {
        values(bytes, off, &shape, header.fortran, 4, |c| {
            f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64
        })
    };
    Ok(([shape[0] as usize, shape[1] as usize], vals))
}
