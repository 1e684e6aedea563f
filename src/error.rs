//! The crate's error type: every failure names what it is about (file, field, value).

use std::path::PathBuf;

/// Everything that can go wrong in podsearch, with enough context to fix it.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scenario (or a file it names) holds a value that is not allowed.
    #[error("{}: field `{field}`: {message}", shown(file))]
    Invalid {
        /// The file the value came from (the scenario, a map or a POD array).
        file: PathBuf,
        /// The field, in TOML dotted form (`search.beta`, `robots.positions[2]`).
        field: String,
        /// What is wrong, with the offending value.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", shown(path))]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A file is not in the format it should be in (TOML syntax, map header, npy header...).
    #[error("{}: {message}", shown(path))]
    Format {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// An output path that podsearch refuses to write: it exists and is not a regular file
    /// (a device, FIFO, socket, directory or symbolic link), or it is one of the files the
    /// command reads. Nothing was written.
    #[error("{}: {message}", shown(path))]
    Output {
        /// The output path.
        path: PathBuf,
        /// Why it is refused.
        message: String,
    },
    /// The GPU backend could not be created or used.
    #[error("GPU backend: {0}")]
    Gpu(String),
    /// Another error, with what was being done when it happened (a compare's pair, say).
    #[error("{context}: {source}")]
    Context {
        /// What was being done.
        context: String,
        /// The error.
        #[source]
        source: Box<Error>,
    },
    /// A name (strategy, backend, sensing mode) that is not one of those there are.
    #[error(transparent)]
    Unknown(#[from] UnknownName),
    /// A parameter out of its bounds or of the wrong kind, given in code (a flag, a keyword)
    /// rather than read from a file (which gives [`Error::Invalid`]).
    #[error(transparent)]
    Param(#[from] crate::params::ParamError),
    /// A call into the library with arguments that do not fit the simulation state.
    #[error("{0}")]
    Usage(String),
    /// A run stopped by SIGINT or SIGTERM after finishing an iteration and writing everything
    /// for what it did (with a checkpoint to resume from).
    #[error("interrupted after {done} of {total} iterations; {dir} holds everything up to there and a checkpoint to resume from")]
    Interrupted {
        /// Iterations done.
        done: u32,
        /// Iterations asked for.
        total: usize,
        /// The output directory.
        dir: String,
    },
    /// A `compare` stopped by SIGINT or SIGTERM: the runs that finished are kept in its
    /// directory, the ones in flight are lost; the same command again does the rest.
    #[error("interrupted after {done} of {total} runs; {dir}/runs holds the finished ones; run the same command again to do the other {}", .total - .done)]
    CompareInterrupted {
        /// Runs (strategy, seed pairs) finished, those of earlier invocations included.
        done: usize,
        /// Runs of the shard.
        total: usize,
        /// The output directory.
        dir: String,
    },
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(
        file: impl Into<PathBuf>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            file: file.into(),
            field: field.into(),
            message: message.into(),
        }
    }
    /// This error with `context` ([`Error::Context`]).
    pub fn context(self, context: impl Into<String>) -> Self {
        Error::Context {
            context: context.into(),
            source: Box::new(self),
        }
    }

    /// The innermost error, under any [`Error::Context`].
    pub fn root(&self) -> &Error {
        match self {
            Error::Context { source, .. } => source.root(),
            e => e,
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    /// Shorthand for [`Error::Format`].
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// A name that is not one of the known ones, with the nearest known name when one is close.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} `{given}`{hint} (one of: {})", known.join(", "))]
pub struct UnknownName {
    /// What kind of name (`strategy`, `backend`, `sensing mode`).
    pub what: &'static str,
    /// The name given (quoted, bounded).
    pub given: String,
    /// The names there are.
    pub known: Vec<String>,
    hint: String,
}

impl UnknownName {
    /// The error for `given`, a `what` that is none of `known`.
    pub fn new<'a>(what: &'static str, given: &str, known: impl Iterator<Item = &'a str>) -> Self {
        let known: Vec<String> = known.map(String::from).collect();
        let g = given.trim();
        let near = known
            .iter()
            .map(|k| (crate::scenario::input::edit_distance(g, k), k))
            .min()
            .filter(|(d, k)| *d <= 2.max(k.len() / 3));
        UnknownName {
            what,
            given: crate::scenario::input::quote(given),
            hint: near.map_or(String::new(), |(_, k)| format!(": did you mean `{k}`?")),
            known,
        }
    }

    /// The index of `given` (spaces around it ignored) in `known`, or the error.
    pub fn find(what: &'static str, given: &str, known: &[&str]) -> Result<usize, UnknownName> {
        known
            .iter()
            .position(|k| *k == given.trim())
            .ok_or_else(|| UnknownName::new(what, given, known.iter().copied()))
    }
}

/// A path as messages show it: whole (up to 4096 characters), control characters (ANSI
/// escapes, NUL, newlines) escaped so that a hostile file name cannot drive the terminal.
fn shown(path: &std::path::Path) -> String {
    crate::scenario::input::escaped(&path.to_string_lossy(), 4096)
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The spelling, the list and `FromStr` of an enum of named choices, from one name list:
/// `ALL` (the values), `NAMES` (their spellings, in the same order, the one list the scenario
/// reader, the CLI and Python accept), `name()` and `FromStr` (an [`UnknownName`] with a
/// did-you-mean otherwise). The enum's variants must be in `NAMES` order from 0.
macro_rules! named_choice {
    ($t:ident, $what:literal, [$($v:ident => $n:literal),+]) => {
        impl $t {
            /// Every value, in the order of `NAMES`.
            pub const ALL: &'static [$t] = &[$($t::$v),+];
            /// The spellings the scenario file, the CLI and Python accept.
            pub const NAMES: &'static [&'static str] = &[$($n),+];
            /// The spelling of this value.
            pub fn name(self) -> &'static str {
                Self::NAMES[self as usize]
            }
        }
        impl std::str::FromStr for $t {
            type Err = crate::error::UnknownName;
            fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
                crate::error::UnknownName::find($what, s, Self::NAMES).map(|i| Self::ALL[i])
            }
        }
    };
}
pub(crate) use named_choice;
