//! A planner's use of podsearch as a library: build a scenario in code, run a few iterations,
//! read the partition, goals and map, drop a failed robot, plan one robot on board, and (with
//! the default `gpu` feature) run the same search on a wgpu device handed over by the caller.
//!
//! `cargo run --release --example planner`

use podsearch::grid::Grid;
use podsearch::scenario::{gaussian_pod, rasterize_polygon, Gaussian};
use podsearch::sim::RobotView;
use podsearch::{plan_robot, Scenario, SearchParams, Simulation};

fn main() -> podsearch::Result<()> {
    // A 60 x 40 grid with one non-convex obstacle and two hot spots.
    let mut grid = Grid::new(60, 40);
    rasterize_polygon(
        &mut grid,
        &[
            [20.0, 5.0],
            [40.0, 5.0],
            [40.0, 9.0],
            [24.0, 9.0],
            [24.0, 30.0],
            [20.0, 30.0],
        ],
    );
    let pod = gaussian_pod(
        &grid,
        &[
            Gaussian {
                x: 10.0,
                y: 30.0,
                sigma: 5.0,
                weight: 1.0,
            },
            Gaussian {
                x: 50.0,
                y: 10.0,
                sigma: 6.0,
                weight: 0.8,
            },
        ],
        0.01,
    );
    let params = SearchParams {
        iterations: 30,
        seed: 42,
        ..SearchParams::default()
    };
    let robots = vec![[30.5, 20.5], [32.5, 22.5], [28.5, 24.5], [34.5, 18.5]];
    let scenario = Scenario::new(grid.clone(), pod, robots, params.clone());

    let mut sim = Simulation::new(&scenario)?;
    for _ in 0..10 {
        let rec = sim.step()?;
        println!(
            "iteration {:2}: detected {:5.1}%",
            rec.iteration,
            rec.detected_fraction * 100.0
        );
    }
    println!("goals after 10 iterations (corner vertex column, row):");
    for (robot, goal) in sim.robots().iter().zip(sim.goals()) {
        match goal {
            Some((c, r)) => println!("  robot {}: ({c}, {r})", robot.id),
            None => println!(
                "  robot {}: none (nothing left to search in its region)",
                robot.id
            ),
        }
    }

    // Robot 2 fails: the others take over its area from the next iteration on.
    sim.remove_robot(2)?;
    sim.run(5, |rec| {
        println!(
            "iteration {:2}: detected {:5.1}% ({} robots)",
            rec.iteration,
            rec.detected_fraction * 100.0,
            rec.robots.len()
        )
    })?;

    // On board: robot 0 plans the next iteration from its own view and its neighbours'.
    let views: Vec<RobotView> = sim.robots().iter().map(RobotView::from).collect();
    let pod_now = sim.pod()?;
    let plan = plan_robot(
        &grid,
        &pod_now,
        &params,
        sim.iteration(),
        views[0],
        &views[1..],
    )?;
    let own = plan.own_cells.iter().filter(|&&b| b).count();
    match plan.goal {
        Some((c, r)) => println!("robot 0 on board: {own} cells in D_0, goal vertex ({c}, {r})"),
        None => println!("robot 0 on board: {own} cells in D_0, no goal"),
    }

    #[cfg(feature = "gpu")]
    on_the_planners_gpu(&scenario)?;
    Ok(())
}

/// The same search on a GPU device the planner already owns: a planner that renders or runs
/// other compute work hands its `wgpu` device and queue over with `GpuContext::from_device`
/// (here the device comes from `GpuContext::new`, as a planner's own would from its adapter).
#[cfg(feature = "gpu")]
fn on_the_planners_gpu(scenario: &Scenario) -> podsearch::Result<()> {
    use podsearch::backend::{GpuBackend, GpuContext};
    let own = match GpuContext::new() {
        Ok(ctx) => ctx,
        Err(e) => {
            println!("GPU: none ({e}); the CPU results above stand");
            return Ok(());
        }
    };
    let shared = GpuContext::from_device(own.device.clone(), own.queue.clone(), own.info.clone());
    println!("GPU: {}", shared.describe());
    let backend = GpuBackend::with_context(shared)?;
    let mut sim = Simulation::with_backend(scenario, Box::new(backend))?;
    sim.run(10, |_| {})?;
    println!(
        "on the GPU: detected {:.1}% after 10 iterations (as the CPU at iteration 9 above)",
        sim.history()
            .last()
            .map(|r| r.detected_fraction * 100.0)
            .unwrap_or(0.0)
    );
    Ok(())
}
