//! A strategy written outside the crate, through the public [`Strategy`] trait only, runs
//! through `compare` exactly like a built-in one: a re-implementation of `voronoi-argmax`
//! (the exact maximum of the map over the robot's Voronoi cell, ties by lowest index) gives
//! that strategy's rows bit for bit, under its own name.

use podsearch::backend::{Backend, CpuBackend};
use podsearch::cli::compare::{compare as run_compare, read_rows, CompareOptions};
use podsearch::cli::sweep::{self, Shard, ShardManifest, Sweep};
use podsearch::strategy::{Choice, PlanContext, Registry, Strategy};
use podsearch::{Result, Scenario};
use std::borrow::Cow;
use std::path::Path;
use std::sync::Arc;

/// `voronoi-argmax`, from its definition: the cells of the robot's own region sorted by map
/// value descending, ties by cell index ascending; the first reachable one is the goal.
struct MyArgmax;

impl Strategy for MyArgmax {
    fn name(&self) -> &str {
        "my-argmax"
    }

    fn plan(&mut self, ctx: &mut PlanContext<'_>) -> Result<Vec<Option<Choice>>> {
        ctx.map()?;
        let partition = ctx.partition;
        Ok(ctx.first_reachable(
            |i| (partition, i),
            |_, labels, me, map| {
                let mut cells: Vec<u32> = (0..labels.label.len() as u32)
                    .filter(|&c| labels.label[c as usize] == me as i32)
                    .collect();
                cells.sort_by(|&a, &b| map[b as usize].total_cmp(&map[a as usize]).then(a.cmp(&b)));
                Cow::Owned(cells)
            },
        ))
    }
}

#[test]
fn an_outside_strategy_runs_through_compare_like_a_built_in_one() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("large-scenarios/paper-30x30.toml");
    let (sc, digest) = Scenario::load_with_digest(&path).unwrap();
    let sweep = Sweep {
        scenario_name: sc.name.clone(),
        scenario_sha256: digest,
        strategies: vec!["voronoi-argmax".into(), "my-argmax".into()],
        base_seed: sc.params.seed,
        seeds: 3,
        targets: 20,
        time_budget: sweep::time_budget(&sc.params, Some(80.0)).unwrap(),
        overrides: Vec::new(),
    };
    let manifest = ShardManifest::new(path.clone(), sweep, "cpu".into(), Shard::ALL);
    let dir = tempfile::tempdir().unwrap();
    let mut opts = CompareOptions::new(dir.path().join("c"));
    opts.registry = Arc::new(
        Registry::builtin()
            .with("my-argmax", "voronoi-argmax written outside", || {
                Box::new(MyArgmax)
            })
            .unwrap(),
    );
    let backends = || -> Result<Box<dyn Backend>> { Ok(Box::new(CpuBackend::new())) };
    let report = run_compare(&sc, &manifest, &backends, &opts).unwrap();
    let summaries = report.summaries.expect("a whole sweep");
    assert_eq!(summaries.len(), 2);
    assert_eq!(summaries[1].strategy, "my-argmax");
    let rows = read_rows(&dir.path().join("c/compare.csv")).unwrap();
    let (builtin, mine): (Vec<_>, Vec<_>) = rows
        .into_iter()
        .partition(|r| r.strategy == "voronoi-argmax");
    assert_eq!(builtin.len(), mine.len());
    assert!(builtin.len() > 3 * 5, "several iterations per seed");
    for (a, b) in builtin.iter().zip(&mine) {
        assert_eq!(b.strategy, "my-argmax");
        assert_eq!(
            (
                a.seed,
                a.iteration,
                a.time.to_bits(),
                a.detected_fraction.to_bits()
            ),
            (
                b.seed,
                b.iteration,
                b.time.to_bits(),
                b.detected_fraction.to_bits()
            )
        );
        assert_eq!(
            (
                a.distance.to_bits(),
                a.min_separation.to_bits(),
                a.targets_found
            ),
            (
                b.distance.to_bits(),
                b.min_separation.to_bits(),
                b.targets_found
            )
        );
    }
    // the summary statistics agree too, name aside
    let mut a = summaries[0].clone();
    a.strategy = "my-argmax".into();
    assert_eq!(a, summaries[1]);
}

#[test]
fn registry_names_are_checked() {
    let r = Registry::builtin();
    assert!(r.with("../escape", "", || Box::new(MyArgmax)).is_err());
    let r = Registry::builtin();
    assert!(
        r.with("greedy", "", || Box::new(MyArgmax)).is_err(),
        "taken"
    );
    let r = Registry::builtin();
    assert!(
        r.with("other", "", || Box::new(MyArgmax)).is_err(),
        "factory name differs"
    );
    let e = Registry::builtin().make("gredy").err().unwrap().to_string();
    assert!(e.contains("did you mean `greedy`?"), "{e}");
}
