//! Shards of a sweep: what a shard directory's `shard.json` records ([`ShardManifest`]),
//! the bounds of `--shard I/N`, and [`merge`], which puts the shards of one sweep back
//! together into the rows the unsharded compare writes, refusing shards of another sweep, a
//! missing or doubled shard, and a table changed after its shard wrote it.

use super::{check_run, sort_rows, Pair, Row, Shard, Sweep};
use crate::error::{Error, Result};

/// What a shard directory's `shard.json` holds: the sweep, where its scenario was, the backend
/// that ran it, which slice it is and its pairs.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShardManifest {
    /// Always [`SHARD_FORMAT`].
    pub format: String,
    /// The scenario file (absolute path, on the machine that ran the shard).
    pub scenario: std::path::PathBuf,
    /// The sweep.
    #[serde(flatten)]
    pub sweep: Sweep,
    /// The backend kind that ran it (`cpu`, `gpu`): every backend computes the same numbers,
    /// so shards of one sweep may differ in it.
    pub backend: String,
    /// Which slice.
    pub shard: Shard,
    /// Its pairs, in canonical order.
    pub pairs: Vec<Pair>,
    /// SHA-256 (hex, [`sha256_hex`]) of the shard's `compare.csv`, recorded once it is
    /// written (absent while the shard runs): `merge` refuses a table that does not match.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows_sha256: Option<String>,
}

/// The `format` of a `shard.json` (version 2: with [`ShardManifest::rows_sha256`]).
pub const SHARD_FORMAT: &str = "podsearch-compare-shard/4";

/// SHA-256 (hex) of `bytes`: the digest a shard's manifest records of its `compare.csv`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl ShardManifest {
    /// The manifest of slice `shard` of `sweep`.
    pub fn new(scenario: std::path::PathBuf, sweep: Sweep, backend: String, shard: Shard) -> Self {
        let pairs = shard.select(&sweep.pairs());
        ShardManifest {
            format: SHARD_FORMAT.into(),
            scenario,
            sweep,
            backend,
            shard,
            pairs,
            rows_sha256: None,
        }
    }

    /// Checks what a manifest read from disk claims before anything is allocated for it:
    /// its format, the sweep's counts and budget against the command line's bounds
    /// ([`Sweep::validate`]), the shard (`N` in `1..=` the sweep's pairs, so that every shard
    /// holds at least one pair; `I < N`) and that its pairs are those of its slice.
    pub fn validate(&self) -> Result<()> {
        if self.format != SHARD_FORMAT {
            return Err(Error::Usage(format!(
                "format `{}`, expected `{SHARD_FORMAT}` (a shard of another podsearch version: run it again)",
                crate::scenario::input::quote(&self.format)
            )));
        }
        self.sweep.validate()?;
        let pairs = self.sweep.strategies.len() as u64 * self.sweep.seeds as u64;
        check_shard(self.shard, pairs)?;
        if self.pairs != self.shard.select(&self.sweep.pairs()) {
            return Err(Error::Usage(format!(
                "its pairs are not those of shard {} of the sweep",
                self.shard
            )));
        }
        Ok(())
    }
}

/// Checks that `shard` is a slice of a sweep of `pairs` pairs: `N` in `1..=pairs` (each shard
/// holds at least one pair) and `I < N`.
pub fn check_shard(shard: Shard, pairs: u64) -> Result<()> {
    if shard.count == 0 || shard.index >= shard.count {
        return Err(Error::Usage(format!(
            "shard {shard}: I must be in 0..N and N at least 1"
        )));
    }
    if shard.count as u64 > pairs {
        return Err(Error::Usage(format!(
            "shard {shard}: the sweep has {pairs} (strategy x seed) pair{}, so N may be at most {pairs}",
            if pairs == 1 { "" } else { "s" }
        )));
    }
    Ok(())
}

/// One shard as `merge` reads it: where it came from, its manifest and its rows.
#[derive(Clone, Debug)]
pub struct ShardInput {
    /// Its directory (for messages).
    pub dir: std::path::PathBuf,
    /// Its `shard.json`.
    pub manifest: ShardManifest,
    /// Its `compare.csv`.
    pub rows: Vec<Row>,
    /// SHA-256 (hex) of its `compare.csv` as read.
    pub rows_sha256: String,
}

/// Up to five of the shards `missing` of `n` as `I/N`, with `...` when there are more.
fn few(missing: &[u32], n: u32) -> String {
    let mut s: Vec<String> = missing.iter().take(5).map(|i| format!("{i}/{n}")).collect();
    if missing.len() > 5 {
        s.push("...".into());
    }
    s.join(", ")
}

/// Combines the shards of one sweep into the rows of the whole sweep, in canonical order.
/// Refuses shards of different sweeps (the field that differs is named), of different `N`, a
/// shard given twice, a missing one, and a shard whose rows are not exactly its pairs' whole
/// runs.
pub fn merge(shards: &[ShardInput]) -> Result<(Sweep, Vec<Row>)> {
    let first = shards
        .first()
        .ok_or_else(|| Error::Usage("merge: no shard directories given".into()))?;
    for s in shards {
        s.manifest
            .validate()
            .map_err(|e| Error::format(manifest_path(s), e.to_string()))?;
    }
    let sweep = &first.manifest.sweep;
    check_slices(first, shards)?;
    let mut rows = Vec::new();
    for s in shards {
        rows.extend(shard_rows(sweep, s)?);
    }
    sort_rows(sweep, &mut rows);
    Ok((sweep.clone(), rows))
}

/// Where shard `s`'s manifest is.
fn manifest_path(s: &ShardInput) -> std::path::PathBuf {
    s.dir.join("shard.json")
}

/// Checks that `shards` (validated manifests) are the slices `0..N` of `first`'s sweep, each
/// once: the same sweep and `N`, no slice twice or missing, each with its slice's pairs.
fn check_slices(first: &ShardInput, shards: &[ShardInput]) -> Result<()> {
    let at = manifest_path;
    let sweep = &first.manifest.sweep;
    let n = first.manifest.shard.count;
    let mut seen: Vec<Option<&ShardInput>> = vec![None; n as usize];
    for s in shards {
        let m = &s.manifest;
        if let Some((field, a, b)) = sweep.difference(&m.sweep) {
            return Err(Error::Usage(format!(
                "merge: {} is of another sweep than {}: {field} is {b} there, {a} here (shards of one sweep share scenario file, strategies, seeds, targets and time budget)",
                s.dir.display(),
                first.dir.display()
            )));
        }
        if m.shard.count != n {
            return Err(Error::Usage(format!(
                "merge: {} is shard {} but {} is shard {}: shards of one sweep share N",
                s.dir.display(),
                m.shard,
                first.dir.display(),
                first.manifest.shard
            )));
        }
        if m.shard.index >= n {
            return Err(Error::format(
                at(s),
                format!("shard {} is not in 0..{n}", m.shard),
            ));
        }
        if let Some(other) = seen[m.shard.index as usize] {
            return Err(Error::Usage(format!(
                "merge: shard {} is given twice: {} and {}",
                m.shard,
                other.dir.display(),
                s.dir.display()
            )));
        }
        seen[m.shard.index as usize] = Some(s);
        if m.pairs != m.shard.select(&sweep.pairs()) {
            return Err(Error::format(
                at(s),
                format!("its pairs are not those of shard {} of the sweep", m.shard),
            ));
        }
    }
    let missing: Vec<u32> = (0..n).filter(|&i| seen[i as usize].is_none()).collect();
    if !missing.is_empty() {
        return Err(Error::Usage(format!(
            "merge: {} of the sweep's {n} shards {} missing ({}); every shard 0..{} of the sweep is needed",
            missing.len(),
            if missing.len() == 1 { "is" } else { "are" },
            few(&missing, n),
            n - 1
        )));
    }
    Ok(())
}

/// Shard `s`'s rows of `sweep`, its pairs' whole runs in canonical order: its `compare.csv`
/// as its manifest records it (digest), rows of its own pairs only, each run complete
/// ([`check_run`]).
fn shard_rows(sweep: &Sweep, s: &ShardInput) -> Result<Vec<Row>> {
    let at = manifest_path;
    let csv = s.dir.join("compare.csv");
    match &s.manifest.rows_sha256 {
        Some(d) if *d == s.rows_sha256 => {}
        Some(_) => {
            return Err(Error::format(
                &csv,
                format!(
                    "its SHA-256 is not the one {} records: the table was changed after shard {} wrote it",
                    at(s).display(),
                    s.manifest.shard
                ),
            ))
        }
        None => {
            return Err(Error::format(
                at(s),
                format!(
                    "records no digest of compare.csv: shard {} has not finished (run its compare again)",
                    s.manifest.shard
                ),
            ))
        }
    }
    let mut runs: std::collections::BTreeMap<usize, Vec<Row>> = Default::default();
    for r in &s.rows {
        let p = sweep
            .position(&r.pair())
            // the shard's pairs are those at positions I modulo N (checked with its manifest)
            .filter(|&p| {
                let shard = s.manifest.shard;
                p as u64 % shard.count as u64 == shard.index as u64
            })
            .ok_or_else(|| {
                Error::format(
                    &csv,
                    format!(
                        "holds rows of {}, which is not a pair of shard {}",
                        r.pair().stem(),
                        s.manifest.shard
                    ),
                )
            })?;
        runs.entry(p).or_default().push(r.clone());
    }
    let mut rows = Vec::new();
    for pair in &s.manifest.pairs {
        let p = sweep.position(pair).expect("a pair of the sweep");
        let mut run = runs.remove(&p).unwrap_or_default();
        run.sort_by_key(|r| r.iteration);
        check_run(pair, &run, sweep.time_budget, sweep.targets)
            .map_err(|e| Error::format(&csv, e))?;
        rows.extend(run);
    }
    Ok(rows)
}
