//! The run directory itself: the lock that keeps a second run out, the clean-up before a fresh
//! run (an earlier run's files go, anything else is refused), and the two files streamed one
//! iteration at a time (`metrics.jsonl`, `trajectories.csv`), cut back to a checkpoint's
//! lengths when a run resumes.

use super::{CHECKPOINT, JSONL, LOCK, MANIFEST, TRAJECTORIES};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Holds `podsearch.lock` in a run directory; removes it when dropped.
pub(crate) struct Lock(PathBuf);

impl Lock {
    /// Takes `dir`'s lock, or the lock of a run whose process is gone; refuses a live one. The
    /// lock holds the process id and its start time (`/proc/PID/stat`), so a process id that
    /// a later process reuses (after a reboot or a container restart) is not taken for the run.
    pub(crate) fn take(dir: &Path) -> Result<Lock> {
        let p = dir.join(LOCK);
        let me = std::process::id();
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&p)
            {
                Ok(mut f) => {
                    let line = match start_time(me) {
                        Some(t) => format!("{me} {t}"),
                        None => format!("{me}"),
                    };
                    writeln!(f, "{line}").map_err(|e| Error::io(&p, e))?;
                    return Ok(Lock(p));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&p).unwrap_or_default();
                    let mut words = text.split_whitespace();
                    let pid: Option<u32> = words.next().and_then(|w| w.parse().ok());
                    let started: Option<u64> = words.next().and_then(|w| w.parse().ok());
                    let alive = pid.is_some_and(|pid| {
                        pid != me
                            && Path::new(&format!("/proc/{pid}")).exists()
                            && started.is_none_or(|t| start_time(pid) == Some(t))
                    });
                    if alive {
                        return Err(Error::Usage(format!(
                            "{}: another podsearch run (pid {}) is writing this directory; wait for it or choose another --out",
                            dir.display(),
                            pid.unwrap_or(0)
                        )));
                    }
                    // stale: its process is gone
                    let _ = std::fs::remove_file(&p);
                }
                Err(e) => return Err(Error::io(&p, e)),
            }
        }
        Err(Error::Usage(format!(
            "{}: could not take {LOCK}",
            dir.display()
        )))
    }
}

/// When process `pid` started (field 22 of `/proc/PID/stat`, clock ticks since boot), where
/// the system says.
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // the command name (field 2) is in parentheses and may hold spaces: count after it
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(19)?.parse().ok()
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// True for the names a podsearch run writes.
fn is_run_file(name: &str) -> bool {
    matches!(
        name,
        "metrics.json"
            | JSONL
            | TRAJECTORIES
            | "final_pod.npy"
            | CHECKPOINT
            | MANIFEST
            | "search.gif"
    ) || name.contains(".partial")
        || (name.ends_with(".png")
            && (name.starts_with("fig") || name.starts_with("detected_fraction")))
}

/// Makes `dir` ready for a fresh run: created, or emptied of an earlier run's files; refuses a
/// non-empty directory that is not a podsearch run. Every earlier file is checked before any
/// goes: one that is a directory or another special file, or that this run reads as input (a
/// scenario or map kept under a name a run writes), is refused with the earlier run intact
/// ([`crate::cli::check_target`]); a link is removed, never followed, unless it leads to an
/// input.
pub(super) fn clean_dir(dir: &Path) -> Result<()> {
    let entries: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != LOCK)
        .collect();
    let is_run = entries.iter().any(|n| n == MANIFEST || n == "metrics.json");
    if !entries.is_empty() && !is_run {
        return Err(Error::Usage(format!(
            "{}: not empty and not a podsearch run directory (no {MANIFEST}); choose a new or empty --out",
            dir.display()
        )));
    }
    let earlier: Vec<PathBuf> = entries
        .iter()
        .filter(|n| is_run_file(n))
        .map(|n| dir.join(n))
        .collect();
    for p in &earlier {
        let md = std::fs::symlink_metadata(p).map_err(|e| Error::io(p, e))?;
        if md.file_type().is_symlink() {
            // removed, never followed; but one that leads to an input would hand the input's
            // name to this run's output: refused like the input itself
            crate::cli::refuse_input(p)?;
        } else {
            crate::cli::check_target(p)?;
        }
    }
    for p in &earlier {
        std::fs::remove_file(p).map_err(|e| Error::io(p, e))?;
    }
    Ok(())
}

/// A file appended to and flushed after every iteration.
pub(super) struct Stream {
    /// Where it is.
    pub(super) path: PathBuf,
    w: BufWriter<File>,
    /// Bytes written so far.
    pub(super) len: u64,
}

impl Stream {
    /// Creates `path` (through the output guard) holding `header`.
    pub(super) fn create(path: PathBuf, header: &str) -> Result<Self> {
        let f = crate::cli::create_file(&path)?;
        let mut s = Stream {
            w: BufWriter::new(f),
            path,
            len: 0,
        };
        s.write(header.as_bytes())?;
        s.flush()?;
        Ok(s)
    }

    /// Opens `path` for appending after cutting it to `len` bytes (a resumed run).
    pub(super) fn reopen(path: PathBuf, len: u64) -> Result<Self> {
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        let have = f.metadata().map_err(|e| Error::io(&path, e))?.len();
        if have < len {
            return Err(Error::format(
                &path,
                format!("{have} bytes, but the checkpoint was taken at {len}: the run directory is damaged"),
            ));
        }
        f.set_len(len).map_err(|e| Error::io(&path, e))?;
        let mut f = f;
        use std::io::Seek;
        f.seek(std::io::SeekFrom::End(0))
            .map_err(|e| Error::io(&path, e))?;
        Ok(Stream {
            w: BufWriter::new(f),
            path,
            len,
        })
    }

    /// Appends `b`.
    pub(super) fn write(&mut self, b: &[u8]) -> Result<()> {
        self.w.write_all(b).map_err(|e| Error::io(&self.path, e))?;
        self.len += b.len() as u64;
        Ok(())
    }

    /// Flushes what was appended.
    pub(super) fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}
