//! Admission: refuse, before allocating, what would not fit in memory.
//!
//! A run needs memory in proportion to its cells, robots, samples and output rows
//! ([`estimate`]); the memory available is the smallest of the cgroup limit (`memory.max`,
//! cgroup v2, or `memory.limit_in_bytes`, v1) less what the cgroup already uses,
//! `MemAvailable` of `/proc/meminfo`, and the process's own limits: `RLIMIT_AS` (`ulimit -v`)
//! less its address space now (`VmSize`), and `RLIMIT_DATA` less its data now (`VmData`)
//! ([`available`]). A scenario whose estimate exceeds it is
//! an error that names both numbers, instead of an out-of-memory kill minutes later.

use crate::error::{Error, Result};

/// Bytes per grid cell a run holds at its peak: the obstacle mask, the POD map in the scenario,
/// the backend and the figures (initial, halfway, final), labels, hit counts, the `f64` map of
/// a `.npy` being read, with slack (measured: about 38 B/cell on a 4000 x 4000 run).
pub const BYTES_PER_CELL: u64 = 48;

/// Bytes per cell a motion model (`[pod.motion]`) adds: four `f32` rates (16), the per-cell
/// upload of a field's rates for the GPU (16), the `[vx, vy]` field (8), scratch (4), slack.
pub const BYTES_PER_MOTION_CELL: u64 = 48;
/// Bytes per cell a baseline strategy ([`crate::Strategy`] other than `voronoi-mc`) adds: the
/// map read back (4), its own label fields (8) and candidate order (4).
pub const BYTES_PER_STRATEGY_CELL: u64 = 16;
/// Bytes per Monte Carlo sample kept per robot (sample, order, candidate).
pub const BYTES_PER_SAMPLE: u64 = 24;

/// Bytes per robot besides its samples (navigation field box, paths, records).
pub const BYTES_PER_ROBOT: u64 = 64 * 1024;

/// The estimated peak memory of a run on `cells` cells with `robots` robots and `samples`
/// samples each.
pub fn estimate(cells: u64, robots: u64, samples: u64) -> u64 {
    cells
        .saturating_mul(BYTES_PER_CELL)
        .saturating_add(
            robots
                .saturating_mul(samples)
                .saturating_mul(BYTES_PER_SAMPLE),
        )
        .saturating_add(robots.saturating_mul(BYTES_PER_ROBOT))
}

fn read_u64(path: &str) -> Option<u64> {
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// The memory this process may still take, in bytes, or `None` when it cannot be told.
pub fn available() -> Option<u64> {
    let mut best: Option<u64> = None;
    let mut take = |v: u64| best = Some(best.map_or(v, |b| b.min(v)));
    if let Ok(text) = std::fs::read_to_string("/proc/meminfo") {
        if let Some(kb) = text
            .lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        {
            take(kb * 1024);
        }
    }
    for (limit, used) in process_limits() {
        take(limit.saturating_sub(used));
    }
    // cgroup v2, then v1 (a huge v1 number means "no limit")
    if let Some(max) = read_u64("/sys/fs/cgroup/memory.max") {
        let used = read_u64("/sys/fs/cgroup/memory.current").unwrap_or(0);
        take(max.saturating_sub(used));
    } else if let Some(max) = read_u64("/sys/fs/cgroup/memory/memory.limit_in_bytes") {
        if max < 1 << 60 {
            let used = read_u64("/sys/fs/cgroup/memory/memory.usage_in_bytes").unwrap_or(0);
            take(max.saturating_sub(used));
        }
    }
    best
}

/// The process's finite `RLIMIT_AS` and `RLIMIT_DATA` (soft limits), each with what the
/// process already uses against it (`VmSize`, `VmData` of `/proc/self/status`).
#[cfg(unix)]
#[allow(clippy::unnecessary_cast)] // rlim_t is not u64 on every platform
fn process_limits() -> Vec<(u64, u64)> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = |key: &str| -> u64 {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .map_or(0, |k| k * 1024)
    };
    let mut out = Vec::new();
    for (resource, key) in [(libc::RLIMIT_AS, "VmSize:"), (libc::RLIMIT_DATA, "VmData:")] {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit writes one rlimit struct, which `lim` is.
        let ok = unsafe { libc::getrlimit(resource, &mut lim) } == 0;
        if ok && lim.rlim_cur != libc::RLIM_INFINITY {
            out.push((lim.rlim_cur as u64, kb(key)));
        }
    }
    out
}

#[cfg(not(unix))]
fn process_limits() -> Vec<(u64, u64)> {
    Vec::new()
}

/// The memory limit in force: `PODSEARCH_MEMORY_LIMIT` (bytes) when set, else
/// [`available`].
pub fn limit() -> Option<u64> {
    std::env::var("PODSEARCH_MEMORY_LIMIT")
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .or_else(available)
}

/// An error naming `file` and `what` when `need` bytes (for `doing`, in words) do not fit in
/// the memory available ([`limit`]).
pub fn check_bytes(file: &std::path::Path, what: &str, need: u64, doing: &str) -> Result<()> {
    match limit() {
        Some(have) if need > have => Err(Error::invalid(
            file,
            what,
            format!(
                "{doing} needs about {} of memory but {} is available; free memory or raise the limit",
                human(need),
                human(have)
            ),
        )),
        _ => Ok(()),
    }
}

/// `bytes` in GiB / MiB for messages.
pub fn human(bytes: u64) -> String {
    if bytes >= 1 << 30 {
        format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
    } else {
        format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
    }
}

/// [`check`] for a grid of `cells` cells alone, before its robots and samples are known (a
/// scenario's `width x height`, a map file's header): field `grid` of `file`.
pub fn check_grid(file: &std::path::Path, cells: u64) -> Result<()> {
    check(file, "grid", estimate(cells, 0, 0))
}

/// An error when a run of `what` needing about `need` bytes does not fit in the memory
/// available (`PODSEARCH_MEMORY_LIMIT`, in bytes, overrides the measured value: for tests and
/// for leaving room to other programs).
pub fn check(file: &std::path::Path, what: &str, need: u64) -> Result<()> {
    check_need(file, what, need)
}

/// Admits a run of `scenario` with `strategy` against the memory available: the one estimate
/// ([`crate::backend::Workload::host_bytes`], with the strategy's own
/// [`crate::Strategy::bytes_per_cell`]) against [`limit`]. The application calls it before
/// building a [`crate::Simulation`] (the CLI's runs and compares, Python's `Simulation`); the
/// simulation itself reads nothing from the host. Errors name the scenario file (or
/// `<scenario>`) and field `scenario` (or `strategy NAME` when the strategy's copy is what
/// does not fit).
pub fn admit(scenario: &crate::Scenario, strategy: &dyn crate::Strategy) -> Result<()> {
    let work = crate::backend::Workload::of(scenario);
    let source = scenario
        .source
        .clone()
        .unwrap_or_else(|| "<scenario>".into());
    check_need(&source, "scenario", work.host_bytes(0))?;
    let per_cell = strategy.bytes_per_cell();
    if per_cell > 0 {
        let what = format!("strategy {}", strategy.name());
        check_need(&source, &what, work.host_bytes(per_cell))?;
    }
    Ok(())
}

fn check_need(file: &std::path::Path, what: &str, need: u64) -> Result<()> {
    match limit() {
        Some(have) if need > have => Err(Error::invalid(
            file,
            what,
            format!(
                "needs about {} of memory ({} B/cell, plus samples and robots) but {} is available; use a smaller grid, fewer robots or samples, or a machine with more memory",
                human(need),
                BYTES_PER_CELL,
                human(have)
            ),
        )),
        _ => Ok(()),
    }
}
