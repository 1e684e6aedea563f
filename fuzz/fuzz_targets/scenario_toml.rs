//! `Scenario::parse` on arbitrary text. Files it names resolve under a folder that does not
//! exist, so only inline grids get past the grid stage; inputs whose inline work is
//! legitimately large (big grids, many Gaussians) are skipped, not reported.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fn int(v: &toml::Value, table: &str, key: &str) -> i64 {
    v.get(table)
        .and_then(|t| t.get(key))
        .and_then(|x| x.as_integer())
        .unwrap_or(0)
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(v) = text.parse::<toml::Value>() {
        let cells = int(&v, "grid", "width").saturating_mul(int(&v, "grid", "height"));
        let gaussians = v
            .get("pod")
            .and_then(|p| p.get("gaussians"))
            .and_then(|g| g.as_array())
            .map_or(0, |a| a.len() as i64);
        if cells > 1 << 20 || cells.saturating_mul(gaussians.max(1)) > 1 << 24 {
            return;
        }
    }
    let _ = podsearch::Scenario::parse(text, Path::new("/nonexistent-podsearch-fuzz/s.toml"));
});
