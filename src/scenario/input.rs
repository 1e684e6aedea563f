//! Admission of input files: every reader (scenario TOML, MovingAI `.map`, ROS `.yaml` and its
//! image, `.npy`) goes through [`read_input`] before it parses a byte.
//!
//! * The path must name a regular file after following symlinks. FIFOs, character and block
//!   devices (`/dev/zero`), directories and sockets are refused from their metadata, before
//!   the file is opened (opening a FIFO for reading blocks until a writer appears). On Unix
//!   the file is then opened with `O_NONBLOCK` and checked again on the open handle, so a file
//!   swapped for a FIFO between the two steps cannot hang the reader either.
//! * Its size must not exceed the cap of its [`InputKind`]; the read itself stops one byte
//!   past the cap, so a file that grows while it is read is refused too. Readers with a
//!   header (npy shape x dtype, PGM and MovingAI width x height) also check that the size the
//!   header implies agrees with the bytes there are before they allocate anything.
//! * Text inputs may start with a UTF-8 byte-order mark, which is dropped ([`text`]).
//! * Error messages quote at most [`QUOTE_CHARS`] characters of input, control characters
//!   escaped ([`quote`]), and print numbers with bounded width ([`num`]).
//! * Every input read (all kinds but [`InputKind::RunState`], a run's or a compare's own state,
//!   which the command reads to update it) is remembered by its device and inode
//!   ([`is_input`]): the one writer of output files ([`crate::cli::write_atomic`]) refuses
//!   to replace a file this process read as input.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// The most characters of input an error message quotes; longer input is cut with `…`.
pub const QUOTE_CHARS: usize = 100;

/// What a file is read as; fixes its size cap ([`InputKind::cap`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputKind {
    /// A scenario TOML file: at most 16 MiB.
    Toml,
    /// A ROS `map_server` `.yaml`: at most 1 MiB.
    Yaml,
    /// A MovingAI `.map`: at most 1 GiB (and the size its header implies, checked by the
    /// reader).
    MovingAi,
    /// A map image (`.pgm`, `.png`): at most 1 GiB on disk (a binary PGM must also hold the
    /// pixels its header claims); decoding is limited to [`crate::grid::MAX_SIDE`] per side,
    /// [`super::maps::MAX_IMAGE_PIXELS`] pixels and 1 GiB of decoder memory.
    Image,
    /// A `.npy` array: at most 4 GiB (and the size its header implies, checked by the reader).
    Npy,
    /// A run's `checkpoint.bin` or `run.json`: at most 8 GiB (the reader checks the size the
    /// scenario implies).
    RunState,
}

impl InputKind {
    /// The largest file of this kind that is read, in bytes.
    pub fn cap(self) -> u64 {
        match self {
            InputKind::Toml => 16 << 20,
            InputKind::Yaml => 1 << 20,
            InputKind::MovingAi | InputKind::Image => 1 << 30,
            InputKind::Npy => 4 << 30,
            InputKind::RunState => 8 << 30,
        }
    }
    fn name(self) -> &'static str {
        match self {
            InputKind::Toml => "scenario file",
            InputKind::Yaml => "ROS map yaml",
            InputKind::MovingAi => "MovingAI map",
            InputKind::Image => "map image",
            InputKind::Npy => ".npy array",
            InputKind::RunState => "run's state file",
        }
    }
}

/// What a non-regular file is, in words (`a FIFO (named pipe)`, `a symbolic link`, ...).
pub fn describe(ft: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_symlink() {
        "a symbolic link"
    } else if ft.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

fn not_regular(path: &Path, kind: InputKind, ft: &std::fs::FileType) -> Error {
    Error::format(
        path,
        format!(
            "is {}, not a regular file; a {} must be a regular file",
            describe(ft),
            kind.name()
        ),
    )
}

fn too_big(path: &Path, kind: InputKind, len: u64) -> Error {
    Error::format(
        path,
        format!(
            "is {len} bytes; a {} may be at most {} bytes",
            kind.name(),
            kind.cap()
        ),
    )
}

/// Checks that `path` is a regular file (after symlinks) no larger than `kind`'s cap, without
/// opening it, and returns its size.
pub fn admit(path: &Path, kind: InputKind) -> Result<u64> {
    let md = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !md.is_file() {
        return Err(not_regular(path, kind, &md.file_type()));
    }
    if md.len() > kind.cap() {
        return Err(too_big(path, kind, md.len()));
    }
    Ok(md.len())
}

/// Admits `path` ([`admit`]) and reads it whole, never more than `kind`'s cap.
pub fn read_input(path: &Path, kind: InputKind) -> Result<Vec<u8>> {
    let len = admit(path, kind)?;
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NONBLOCK);
    }
    let f = opts.open(path).map_err(|e| Error::io(path, e))?;
    let md = f.metadata().map_err(|e| Error::io(path, e))?;
    if !md.is_file() {
        return Err(not_regular(path, kind, &md.file_type()));
    }
    if kind != InputKind::RunState {
        // a run's own state is read to be updated; everything else is an input
        remember(path, &md);
    }
    let cap = kind.cap();
    let mut bytes = Vec::with_capacity(len.min(cap) as usize);
    f.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > cap {
        return Err(too_big(path, kind, bytes.len() as u64));
    }
    Ok(bytes)
}

/// `bytes` as UTF-8 text without a leading byte-order mark; errors name `path` and the byte
/// offset of the first invalid sequence.
pub fn text<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a str> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    std::str::from_utf8(bytes).map_err(|e| {
        Error::format(
            path,
            format!(
                "is not UTF-8 text (invalid byte at offset {})",
                e.valid_up_to()
            ),
        )
    })
}

/// `s` cut to at most [`QUOTE_CHARS`] characters (with `…` when cut), control characters
/// (ANSI escapes, NUL, newlines...) written as `\u{..}` escapes, for error messages.
pub fn quote(s: &str) -> String {
    escaped(s, QUOTE_CHARS)
}

/// `s` cut to at most `most` characters (with `…` when cut), control characters written as
/// escapes so that no input can drive the terminal.
pub fn escaped(s: &str, most: usize) -> String {
    let mut out = String::with_capacity(s.len().min(most.saturating_mul(4)));
    for (k, c) in s.chars().enumerate() {
        if k == most {
            out.push('…');
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// `s` whole, control characters written as escapes: a path or name from the user in a
/// message that must show all of it (where it wrote, on success).
pub fn shown(s: impl std::fmt::Display) -> String {
    escaped(&s.to_string(), usize::MAX)
}

/// The Levenshtein distance of `a` and `b` in characters (for "did you mean").
pub fn edit_distance(a: &str, b: &str) -> usize {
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

/// `v` for a message or a table, with bounded width (at most 24 characters): Rust's shortest
/// form that reads back to the same bits, in exponent form when `|v| >= 1e6` or `|v| < 1e-3`
/// (`1e308`, `-1e-300`, `inf`, `NaN`).
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e6 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A file this process read, by device and inode, and its birth time where the file system
/// keeps one: an input deleted since (a library caller's temporary scenario) can hand its
/// inode number to a new file, which is born later and is no input. A rename or another hard
/// link keeps the birth time.
#[derive(Clone, Debug, PartialEq, Eq)]
struct InputId {
    dev: u64,
    ino: u64,
    born: Option<std::time::SystemTime>,
    path: std::path::PathBuf,
}

impl InputId {
    /// Whether `md` is this file's metadata (a birth time missing on either side matches).
    fn is(&self, md: &std::fs::Metadata) -> bool {
        file_id(md) == Some((self.dev, self.ino))
            && match (self.born, md.created().ok()) {
                (Some(a), Some(b)) => a == b,
                _ => true,
            }
    }
}

static INPUTS: std::sync::Mutex<Vec<InputId>> = std::sync::Mutex::new(Vec::new());

#[cfg(unix)]
fn file_id(md: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((md.dev(), md.ino()))
}

#[cfg(not(unix))]
fn file_id(_: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}

/// Remembers `path` (with metadata `md`) as an input of this process.
fn remember(path: &Path, md: &std::fs::Metadata) {
    let Some((dev, ino)) = file_id(md) else {
        return;
    };
    let mut inputs = INPUTS.lock().unwrap_or_else(|e| e.into_inner());
    if !inputs.iter().any(|i| i.is(md)) {
        inputs.push(InputId {
            dev,
            ino,
            born: md.created().ok(),
            path: path.to_path_buf(),
        });
    }
}

/// The path this process read the file at `path` as (the same device, inode and birth time,
/// through any name or link), if it read it as input ([`read_input`]).
pub fn is_input(path: &Path) -> Option<std::path::PathBuf> {
    let md = std::fs::metadata(path).ok()?;
    let inputs = INPUTS.lock().unwrap_or_else(|e| e.into_inner());
    inputs.iter().find(|i| i.is(&md)).map(|i| i.path.clone())
}
