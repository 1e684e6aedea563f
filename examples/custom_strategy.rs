//! A strategy of your own, compared with the built-in ones: `nearest-best` sends each robot to
//! the cell of its Voronoi region with the best map value per cell of straight-line distance
//! (`M(c) / (1 + |c - p|)`), a travel-aware goal, and runs through the same `compare` harness
//! as the built-in strategies (same seeds, budget, hidden targets and statistics).
//!
//! `cargo run --release --example custom_strategy`

use podsearch::backend::{Backend, CpuBackend};
use podsearch::cli::compare::{compare as run_compare, summary_table, CompareOptions};
use podsearch::cli::sweep::{self, Shard, ShardManifest, Sweep};
use podsearch::strategy::{Choice, PlanContext, Registry, Strategy};
use podsearch::{Result, Scenario};
use std::borrow::Cow;
use std::path::Path;
use std::sync::Arc;

/// Best map value per unit of distance, in the robot's own Voronoi cell.
struct NearestBest;

impl Strategy for NearestBest {
    fn name(&self) -> &str {
        "nearest-best"
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        ctx.map()?;
        let (partition, robots, w) = (ctx.partition, ctx.robots, ctx.grid.width);
        Ok(ctx.first_reachable(
            |i| (partition, i),
            |i, labels, me, map| {
                let p = robots[i].position;
                let score = |c: u32| {
                    let (x, y) = ((c as usize % w) as f64 + 0.5, (c as usize / w) as f64 + 0.5);
                    map[c as usize] as f64 / (1.0 + (x - p[0]).hypot(y - p[1]))
                };
                let mut cells: Vec<u32> = (0..labels.label.len() as u32)
                    .filter(|&c| labels.label[c as usize] == me as i32)
                    .collect();
                cells.sort_by(|&a, &b| score(b).total_cmp(&score(a)).then(a.cmp(&b)));
                Cow::Owned(cells)
            },
        ))
    }
}

fn main() -> Result<()> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let (sc, digest) = Scenario::load_with_digest(&path)?;
    let registry = Registry::builtin().with(
        "nearest-best",
        "the best map value per cell of distance in the robot's Voronoi cell",
        || Box::new(NearestBest),
    )?;
    let sweep = Sweep {
        scenario_name: sc.name.clone(),
        scenario_sha256: digest,
        strategies: vec![
            "voronoi-mc".into(),
            "voronoi-argmax".into(),
            "nearest-best".into(),
        ],
        base_seed: sc.params.seed,
        seeds: 4,
        targets: 50,
        time_budget: sweep::time_budget(&sc.params, Some(375.0))?,
        overrides: Vec::new(),
    };
    let manifest = ShardManifest::new(path, sweep, "cpu".into(), Shard::ALL);
    let out = std::env::temp_dir().join("podsearch-custom-strategy");
    let _ = std::fs::remove_dir_all(&out);
    let mut opts = CompareOptions::new(&out);
    opts.registry = Arc::new(registry);
    opts.jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let backends = || -> Result<Box<dyn Backend>> { Ok(Box::new(CpuBackend::new())) };
    let report = run_compare(&sc, &manifest, &backends, &opts)?;
    let table = summary_table(
        &manifest.sweep,
        report.summaries.as_deref().unwrap_or(&[]),
        report.bound.as_ref(),
    );
    println!("{table}");
    println!("files in {}", out.display());
    Ok(())
}
