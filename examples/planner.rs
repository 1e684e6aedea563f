//! A planner's use of podsearch as a library: build a scenario in code, run a few iterations,
//! read the partition, goals and map, drop a failed robot, and plan one robot on board.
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
    println!("goals after 10 iterations: {:?}", sim.goals());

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
    println!(
        "robot 0 on board: {own} cells in D_0, goal vertex {:?}",
        plan.goal
    );
    Ok(())
}
