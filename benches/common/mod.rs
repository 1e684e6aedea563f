//! What the criterion benchmarks share: the backends to measure and the small-size switch.
#![allow(dead_code)]

use podsearch::backend::{Backend, CpuBackend};

/// True under `PODSEARCH_BENCH_SMALL=1` (CI's smoke run at small sizes).
pub fn small() -> bool {
    std::env::var("PODSEARCH_BENCH_SMALL").is_ok_and(|v| v == "1")
}

/// Makes a fresh backend.
pub type Factory = Box<dyn Fn() -> Box<dyn Backend>>;

/// The backends to measure: `PODSEARCH_BENCH_BACKEND=cpu` or `gpu` picks one (default both).
pub fn backends() -> Vec<(&'static str, Factory)> {
    let want = std::env::var("PODSEARCH_BENCH_BACKEND").unwrap_or_default();
    let mut v: Vec<(&'static str, Factory)> = Vec::new();
    if want != "gpu" {
        v.push(("cpu", Box::new(|| Box::new(CpuBackend::new()))));
    }
    if want == "cpu" {
        return v;
    }
    #[cfg(feature = "gpu")]
    match podsearch::backend::GpuBackend::new() {
        Ok(b) => {
            eprintln!("benchmarks: GPU adapter {}", b.info().device);
            v.push((
                "gpu",
                Box::new(|| Box::new(podsearch::backend::GpuBackend::new().expect("adapter"))),
            ));
        }
        Err(e) => {
            if std::env::var("PODSEARCH_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("PODSEARCH_REQUIRE_GPU=1 but no GPU backend: {e}");
            }
            eprintln!("benchmarks: no GPU backend ({e}); CPU only")
        }
    }
    v
}
