//! Criterion benchmarks of the rate goals ([`podsearch::rate`]) and the region distances
//! ([`podsearch::geodesic`]) on the CPU and (when an adapter exists) the GPU backend, at a
//! 1000 x 1000 grid with 64 and 1024 robots: a uniform random map, random distinct robot
//! homes, the Euclidean labels of [`Backend::labels`], radii 2 to 3 cells.
//!
//! `cargo bench --bench rate -- cpu` measures the CPU entries only (criterion's filter);
//! `PODSEARCH_BENCH_BACKEND=cpu` (or `gpu`) builds one backend only.
//! `PODSEARCH_BENCH_SMALL=1` runs a 128 x 128 grid with 16 and 64 robots so that CI can
//! smoke-run it in seconds (`cargo bench --bench rate -- --test`). Without a GPU adapter the
//! GPU entries are skipped with a note, except under `PODSEARCH_REQUIRE_GPU=1` (CI), where
//! that is a failure.

mod common;

use common::{backends, small};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use podsearch::grid::Grid;
use podsearch::rate::RateRobots;
use podsearch::voronoi::LabelField;
use rand::{Rng, SeedableRng};
use std::time::Duration;

/// A `size x size` free grid, a uniform random map, `n` distinct random homes (robots at
/// their centres) and the robots' radii (2 to 3 cells) and overheads.
fn setup(size: usize, n: usize) -> (Grid, Vec<f32>, Vec<u32>, RateRobots) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let grid = Grid::new(size, size);
    let map: Vec<f32> = (0..size * size).map(|_| rng.random::<f32>()).collect();
    let mut homes = std::collections::BTreeSet::new();
    while homes.len() < n {
        homes.insert(rng.random_range(0..(size * size) as u32));
    }
    let mut homes: Vec<u32> = homes.into_iter().collect();
    for i in (1..homes.len()).rev() {
        homes.swap(i, rng.random_range(0..=i));
    }
    let robots = RateRobots {
        radius2: (0..n)
            .map(|_| podsearch::sensing::radius2_fixed(rng.random_range(2.0..3.0)))
            .collect(),
        overhead: (0..n).map(|_| rng.random_range(1..64)).collect(),
    };
    (grid, map, homes, robots)
}

fn rate(c: &mut Criterion) {
    let (size, counts) = if small() {
        (128, [16, 64])
    } else {
        (1000, [64, 1024])
    };
    for (name, make) in backends() {
        for n in counts {
            let (grid, map, homes, robots) = setup(size, n);
            let mut b = make();
            b.prepare(&grid, &map, n, 16, 8).expect("prepare");
            let sites: Vec<[i32; 2]> = homes
                .iter()
                .map(|&h| {
                    let (r, col) = (h as usize / size, h as usize % size);
                    podsearch::grid::to_fixed([col as f64 + 0.5, r as f64 + 0.5])
                })
                .collect();
            let mut labels = LabelField::default();
            b.labels(&sites, &homes, &mut labels).expect("labels");
            let mut dist = Vec::new();
            b.region_distances(&labels, &homes, &mut dist)
                .expect("region distances");
            let mut g = c.benchmark_group(format!("{name}/{size}x{size}/{n}"));
            g.throughput(Throughput::Elements((size * size) as u64));
            g.sample_size(10)
                .warm_up_time(Duration::from_millis(200))
                .measurement_time(Duration::from_secs(if small() { 1 } else { 2 }));
            let mut goals = Vec::new();
            g.bench_function("rate_goals", |bch| {
                bch.iter(|| {
                    b.rate_goals(&labels, &robots, &mut goals)
                        .expect("rate goals")
                })
            });
            g.bench_function("region_distances", |bch| {
                bch.iter(|| {
                    b.region_distances(&labels, &homes, &mut dist)
                        .expect("distances")
                })
            });
            g.finish();
        }
    }
}

criterion_group!(benches, rate);
criterion_main!(benches);
