//! The `--fail ROBOT@ITERATION` flag: its parsing, and errors about the failures it adds to
//! the scenario's that name the flag instead of the scenario file.

use crate::error::{Error, Result};
use crate::scenario::Failure;

/// Parses `--fail ROBOT@ITERATION`.
pub fn parse_failure(text: &str) -> Result<Failure> {
    let parsed = text
        .split_once('@')
        .and_then(|(r, i)| Some((r.trim().parse().ok()?, i.trim().parse().ok()?)));
    match parsed {
        Some((robot, iteration)) => Ok(Failure { robot, iteration }),
        None => Err(Error::Usage(format!(
            "--fail `{text}`: expected ROBOT@ITERATION (two non-negative integers, e.g. 2@30)"
        ))),
    }
}

/// A validation error about a failure that came from `--fail` (index `from_file` on in the
/// scenario's failures, or all of them together) names the flag, not the scenario file.
pub(super) fn fail_flag_error(e: Error, from_file: usize, flags: &[Failure]) -> Error {
    let Error::Invalid { field, message, .. } = &e else {
        return e;
    };
    let index = field
        .strip_prefix("failures[")
        .and_then(|r| r.split(']').next())
        .and_then(|k| k.parse::<usize>().ok());
    match index {
        Some(k) if k >= from_file => match flags.get(k - from_file) {
            Some(f) => Error::Usage(format!("--fail {}@{}: {message}", f.robot, f.iteration)),
            None => e,
        },
        None if field == "failures" && !flags.is_empty() => {
            let with = if from_file > 0 {
                " (with the scenario's [[failures]])"
            } else {
                ""
            };
            Error::Usage(format!("--fail{with}: {message}"))
        }
        _ => e,
    }
}
