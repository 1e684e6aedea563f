//! Iteration time against robots (1000 x 1000 grid) and against cells (64 robots), CPU
//! backend, median of 10 iterations after 2 of warm-up; writes `docs/scaling-robots.png`,
//! `docs/scaling-cells.png` and prints the table used in BENCHMARKS.md.
//!
//! `cargo bench --bench scaling` (`PODSEARCH_BENCH_SMALL=1` for a seconds-long smoke run).

use podsearch::{Scenario, Simulation};
use std::path::Path;
use std::time::Instant;

fn median_ms(size: usize, robots: usize, iterations: usize) -> f64 {
    let text = podsearch::scenario::synthetic_toml(size, robots, 1, 50);
    let sc = Scenario::parse(&text, Path::new("generated.toml")).expect("scenario");
    let mut sim = Simulation::new(&sc).expect("simulation");
    for _ in 0..2 {
        sim.step().expect("step");
    }
    let mut t: Vec<f64> = (0..iterations)
        .map(|_| {
            let s = Instant::now();
            sim.step().expect("step");
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(|a, b| a.total_cmp(b));
    t[t.len() / 2]
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let small = std::env::var("PODSEARCH_BENCH_SMALL").is_ok_and(|v| v == "1");
    let (side, robots, sides, iters): (usize, Vec<usize>, Vec<usize>, usize) = if small {
        (100, vec![4, 16], vec![64, 128], 3)
    } else {
        (
            1000,
            vec![4, 16, 64, 256, 1024, 4096],
            vec![250, 500, 1000, 2000, 4000],
            10,
        )
    };
    let mut by_robots = Vec::new();
    println!("| grid | robots | median ms per iteration |\n| --- | --- | --- |");
    for &n in &robots {
        let ms = median_ms(side, n, iters);
        println!("| {side}x{side} | {n} | {ms:.2} |");
        by_robots.push((n as f64, ms));
    }
    let mut by_cells = Vec::new();
    for &s in &sides {
        let ms = median_ms(s, 64, iters);
        println!("| {s}x{s} | 64 | {ms:.2} |");
        by_cells.push(((s * s) as f64, ms));
    }
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    std::fs::create_dir_all(&docs).expect("docs/");
    let suffix = if small { "-small" } else { "" };
    let anchor = by_cells[by_cells.len() / 2];
    let linear: Vec<(f64, f64)> = by_cells
        .iter()
        .map(|&(c, _)| (c, anchor.1 * c / anchor.0))
        .collect();
    podsearch::cli::figures::loglog(
        &docs.join(format!("scaling-robots{suffix}.png")),
        &format!("iteration time vs robots, {side}x{side} grid, CPU (2 threads)"),
        "robots",
        "median ms per iteration",
        &[("podsearch CPU".into(), by_robots)],
    )
    .expect("plot");
    podsearch::cli::figures::loglog(
        &docs.join(format!("scaling-cells{suffix}.png")),
        "iteration time vs cells, 64 robots, CPU (2 threads)",
        "cells",
        "median ms per iteration",
        &[
            ("podsearch CPU".into(), by_cells),
            ("linear in cells".into(), linear),
        ],
    )
    .expect("plot");
}
