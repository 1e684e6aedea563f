//! Messages for TOML syntax and type errors: where in the file the parser stopped (line,
//! column and the dotted path of the table, key and array elements there, found by scanning
//! the lines before it, since the parser reports only a byte offset), a missing field named in
//! full, an unknown key with the nearest valid key ("did you mean") and the keys of its table,
//! and serde's long float values cut to a bounded width.

use super::input::{num, quote};
use crate::error::Error;
use std::path::Path;

/// One line for a TOML syntax or type error: the field (the table, key and array elements at
/// the error, [`TomlPlace`]), the parser's message and the position. A missing field is named
/// in full (`search.u_max`: missing); an unknown key gets the nearest valid key and the full
/// list of the keys of its table.
pub(super) fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> Error {
    let raw = e.message().lines().next().unwrap_or("invalid TOML");
    let place = e.span().map(|s| TomlPlace::of(text, s.start));
    let at = place
        .as_ref()
        .map(|p| format!("line {}, column {}", p.line, p.col));
    let within = place.as_ref().map_or("", |p| p.path.as_str());
    if let Some(name) = raw
        .strip_prefix("missing field `")
        .and_then(|r| r.strip_suffix('`'))
    {
        // a missing table of the top level: the error's span starts at offset 0, whatever key
        // or table stands there (a table written first, such as `[[comm_cuts]]` without its
        // `robots`, starts there too: the document itself tells them apart)
        let top_missing = || {
            text.parse::<toml::Table>()
                .is_ok_and(|t| !t.contains_key(name))
        };
        if e.span().is_some_and(|s| s.start == 0)
            && super::parse::TOP_LEVEL_TABLES.contains(&name)
            && top_missing()
        {
            return Error::invalid(path, quote(name), "missing: the scenario needs this table");
        }
        let msg = match &at {
            Some(at) if !within.is_empty() => format!("missing (in the table at {at})"),
            _ => "missing".to_string(),
        };
        return Error::invalid(path, quote(&join_key(within, name)), msg);
    }
    if let Some((key, valid)) = unknown_field(raw) {
        // the error points at the key itself: its table is the path without it
        let table = within
            .strip_suffix(key)
            .map(|t| t.strip_suffix('.').unwrap_or(t))
            .unwrap_or(within);
        let msg = unknown_key(key, &valid, table, at.as_deref());
        return Error::invalid(path, quote(&join_key(table, key)), msg);
    }
    let msg = quote(&tidy_floats(raw));
    match at {
        Some(at) if !within.is_empty() => {
            Error::invalid(path, quote(within), format!("{msg} ({at})"))
        }
        Some(at) => Error::format(path, format!("{msg} ({at})")),
        None => Error::format(path, msg),
    }
}

/// The message for an unknown `key` of `table` (`""`: the top level), whose keys are
/// `valid`: the nearest valid key when one is close ([`nearest_key`]) and the whole list.
fn unknown_key(key: &str, valid: &[&str], table: &str, at: Option<&str>) -> String {
    let mut msg = "unknown key".to_string();
    if let Some(at) = at {
        msg += &format!(" ({at})");
    }
    msg += match nearest_key(key, valid) {
        Some(best) => format!("; did you mean `{best}`? "),
        None => "; ".to_string(),
    }
    .as_str();
    let list = valid.join(", ");
    match (table.is_empty(), valid.is_empty()) {
        (_, true) => msg + &format!("`{}` takes no keys", quote(table)),
        (true, false) => msg + &format!("valid top-level keys: {list}"),
        (false, false) => msg + &format!("valid keys of `{}`: {list}", quote(table)),
    }
}

/// The key and the valid keys of serde's "unknown field `k`, expected one of `a`, `b`" (or
/// "expected `a`", "expected `a` or `b`", "there are no fields").
fn unknown_field(msg: &str) -> Option<(&str, Vec<&str>)> {
    let rest = msg.strip_prefix("unknown field `")?;
    if let Some(k) = rest.strip_suffix("`, there are no fields") {
        return Some((k, Vec::new()));
    }
    let at = rest.rfind("`, expected ")?;
    let valid = rest[at + "`, expected ".len()..]
        .split('`')
        .skip(1)
        .step_by(2)
        .collect();
    Some((&rest[..at], valid))
}

/// The valid key nearest to `key` by edit distance (case ignored), if it is close: at most
/// two edits or a third of the key, or one contains the other.
fn nearest_key<'a>(key: &str, valid: &[&'a str]) -> Option<&'a str> {
    if key.chars().count() > 64 {
        return None;
    }
    let k = key.to_lowercase();
    let (d, best) = valid
        .iter()
        .map(|v| (super::input::edit_distance(&k, &v.to_lowercase()), *v))
        .min_by_key(|(d, _)| *d)?;
    let contains = k.len() >= 3 && (best.contains(k.as_str()) || k.contains(best));
    (d <= (k.chars().count() / 3).max(2) || contains).then_some(best)
}

/// `msg` with serde's `floating point `...`` value in bounded width ([`num`]): serde
/// prints `1e308` with all its 309 digits.
fn tidy_floats(msg: &str) -> String {
    const TAG: &str = "floating point `";
    let Some(start) = msg.find(TAG).map(|i| i + TAG.len()) else {
        return msg.to_string();
    };
    let Some(len) = msg[start..].find('`') else {
        return msg.to_string();
    };
    match msg[start..start + len].parse::<f64>() {
        Ok(v) => format!("{}{}{}", &msg[..start], num(v), &msg[start + len..]),
        Err(_) => msg.to_string(),
    }
}

/// Where a byte offset of scenario TOML lies, for a message: line and column (1-based, in
/// characters) and the dotted path of the table, key and array elements it is in
/// (`search.beta`, `failures[1]`, `pod.gaussians[0].sigma`, `robots.positions[2][1]`).
struct TomlPlace {
    line: usize,
    col: usize,
    path: String,
}

impl TomlPlace {
    fn of(text: &str, offset: usize) -> TomlPlace {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        TomlPlace {
            line: before.matches('\n').count() + 1,
            col: before[line_start..].chars().count() + 1,
            path: toml_path(text, offset),
        }
    }
}

/// `table.key` (`key` at the top level, `table` for an empty key).
fn join_key(table: &str, key: &str) -> String {
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key.to_string(),
        (false, true) => table.to_string(),
        (false, false) => format!("{table}.{key}"),
    }
}

/// A TOML key as written (`a`, `"a b"`, `a . b`) in dotted form without quotes.
fn clean_key(k: &str) -> String {
    k.split('.')
        .map(|p| p.trim().trim_matches(|c| c == '"' || c == '\''))
        .collect::<Vec<_>>()
        .join(".")
}

/// The table a header line `[a.b]` or `[[a]]` (`t`, without its indentation) names, in
/// dotted form, and whether it is an array of tables; `None` when `t` is no header.
fn toml_header(t: &str) -> Option<(String, bool)> {
    let t = t.strip_prefix('[')?;
    let (inner, aot) = match t.strip_prefix('[') {
        Some(r) => (r, true),
        None => (t, false),
    };
    let close = if aot { "]]" } else { "]" };
    let end = inner.find(close)?;
    let rest = inner[end + close.len()..].trim();
    let name = inner[..end].trim();
    (!name.is_empty() && (rest.is_empty() || rest.starts_with('#'))).then(|| (clean_key(name), aot))
}

/// The end of the string that starts with the quote `b[i]` (basic or literal, one line or
/// three quotes): the index after its closing quote, the line break or the text.
fn skip_string(b: &[u8], i: usize) -> usize {
    let q = b[i];
    let triple = b[i..].starts_with(&[q, q, q]);
    let mut j = i + if triple { 3 } else { 1 };
    while j < b.len() {
        if q == b'"' && b[j] == b'\\' {
            j += 2;
            continue;
        }
        if triple && b[j..].starts_with(&[q, q, q]) {
            return j + 3;
        }
        if !triple && (b[j] == q || b[j] == b'\n') {
            return j + (b[j] == q) as usize;
        }
        j += 1;
    }
    b.len()
}

/// The first `c` of line `t` outside strings and comments.
fn find_unquoted(t: &str, c: u8) -> Option<usize> {
    let b = t.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'"' | b'\'' => {
                i = skip_string(b, i);
                continue;
            }
            b'#' => return None,
            x if x == c => return Some(i),
            _ => {}
        }
        i += 1;
    }
    None
}

/// The path of the table, key and array elements at byte `offset` of `text` (see
/// [`TomlPlace`]), from the lines before it: headers set the table (with its element index
/// for an array of tables), `key =` lines the key, and brackets, braces and commas inside a
/// value the elements ([`scan_value`]).
fn toml_path(text: &str, offset: usize) -> String {
    let mut table = String::new();
    let mut arrays: std::collections::HashMap<String, usize> = Default::default();
    let mut pos = 0;
    while pos < text.len() && pos <= offset {
        let end = text[pos..].find('\n').map_or(text.len(), |i| pos + i);
        let line = &text[pos..end];
        let t = line.trim_start();
        let lead = end - t.len();
        if let Some((name, aot)) = toml_header(t) {
            table = if aot {
                let n = arrays.entry(name.clone()).or_insert(0);
                *n += 1;
                format!("{name}[{}]", *n - 1)
            } else {
                name
            };
        } else if let Some(eq) = find_unquoted(t, b'=') {
            if offset <= lead + eq {
                // at the key: a dotted key up to the part the offset is in
                let rel = offset.saturating_sub(lead);
                let part = t[rel..eq].find('.').map_or(eq, |i| rel + i);
                return join_key(&table, &clean_key(&t[..part]));
            }
            let key = join_key(&table, &clean_key(&t[..eq]));
            match scan_value(text, lead + eq + 1, offset) {
                Ok(frames) => return with_frames(key, &frames),
                Err(next) => {
                    pos = next;
                    continue;
                }
            }
        }
        if offset <= end {
            break;
        }
        pos = end + 1;
    }
    table
}

/// One level of a value being scanned: an array (the index of its current element) or an
/// inline table (the key of its current entry, once its `=` is seen).
enum Frame {
    Array(usize),
    Table(Option<String>),
}

/// `path` with the elements and keys of `frames` (`[2]`, `.sigma`).
fn with_frames(mut path: String, frames: &[Frame]) -> String {
    for f in frames {
        match f {
            Frame::Array(i) => path += &format!("[{i}]"),
            Frame::Table(Some(k)) => path += &format!(".{k}"),
            Frame::Table(None) => {}
        }
    }
    path
}

/// Scans the value that starts at byte `from` of `text` (after a key's `=`): `Ok` with the
/// arrays and inline tables open at `offset` when the value reaches it, else `Err` with where
/// the line after the value starts.
fn scan_value(text: &str, from: usize, offset: usize) -> std::result::Result<Vec<Frame>, usize> {
    let b = text.as_bytes();
    let mut frames: Vec<Frame> = Vec::new();
    let mut key_start = from;
    let mut i = from;
    while i < b.len() && i < offset {
        match b[i] {
            b'\n' if frames.is_empty() => return Err(i + 1),
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'"' | b'\'' => {
                i = skip_string(b, i);
                continue;
            }
            b'[' => frames.push(Frame::Array(0)),
            b'{' => {
                frames.push(Frame::Table(None));
                key_start = i + 1;
            }
            b']' | b'}' => {
                frames.pop();
            }
            b',' => match frames.last_mut() {
                Some(Frame::Array(n)) => *n += 1,
                Some(Frame::Table(k)) => {
                    *k = None;
                    key_start = i + 1;
                }
                None => {}
            },
            b'=' => {
                if let Some(Frame::Table(k @ None)) = frames.last_mut() {
                    *k = Some(clean_key(&text[key_start..i]));
                }
            }
            _ => {}
        }
        i += 1;
    }
    if i >= offset {
        Ok(frames)
    } else {
        Err(b.len())
    }
}
