//! # podsearch — prioritized multi-robot search
//!
//! A team of robots with short-range sensors visits the places most likely to hold what it
//! looks for first (Voronoi partition + Monte Carlo global optimisation + the Ogren–Leonard
//! navigation function, after "Prioritized Sensor Detection via Dynamic Voronoi-Based
//! Navigation"). The per-cell stages run on the CPU or as WGSL compute shaders through `wgpu`;
//! both compute the same numbers.
//!
//! ## The loop, one stage per module
//! Every iteration, for every robot `i` ([`Simulation::step`]):
//! 1. [`voronoi`] — Voronoi labels of the cells; `D_i` = robot `i`'s free cells.
//!    (`shaders/voronoi.wgsl`)
//! 2. [`sampling`] — `N` counter-based ([`rng`]) uniform samples of `D_i`, ordered by POD value;
//!    `N = ceil(ln(1-Pr) / ln(1-alpha1))` ([`sampling::sample_count`]).
//!    (`shaders/sampling.wgsl`, `shaders/rng.wgsl`)
//! 3. feasibility — the best candidate whose goal vertex is reachable inside `D_i`
//!    ([`sim`]), else the next.
//! 4. [`navfn`] — navigation function: breadth-first shortest paths on the corner graph of
//!    `D_i`, triangles split through the highest corner, linear interpolation. (CPU, shared)
//! 5. [`control`] — `u = -k grad f`, `k = |p - g|`, saturated at `u_max`, integrated exactly per
//!    triangle, never leaving `D_i`. (CPU, shared)
//! 6. [`sensing`] — `M = beta^k M`, `k` = the robots whose exact path in the iteration
//!    ([`sensing::SensingMode::Swept`]) or final position ([`sensing::SensingMode::AtGoal`])
//!    came within `R` of the cell centre; all robots decay the one global map (step 7 of the
//!    paper). (`shaders/sensing.wgsl`)
//! 7. [`motion`] — optional (`[pod.motion]`): the targets drift and diffuse; the map is advanced
//!    by the iteration's time with a conservative finite-volume scheme, and so are the hidden
//!    targets. (`shaders/motion.wgsl`)
//!
//! Time is physical: an iteration lasts `max_i steps_i * dt`
//! ([`sim::IterationRecord::time`]). Robots may fail mid-run ([`scenario::Failure`]) and a
//! team may mix sensors and speeds ([`scenario::TeamParams`]).
//!
//! ## Strategies and hidden targets
//! [`strategy`] has the paper's algorithm ([`Strategy::VoronoiMc`]) and the baselines it is
//! compared against: [`Strategy::VoronoiArgmax`] (exact maximum over `D_i`),
//! [`Strategy::Lawnmower`] (boustrophedon sweep), [`Strategy::Lloyd`] (weighted-centroid
//! coverage), [`Strategy::Greedy`] and [`Strategy::Random`] (no partition); chosen with
//! [`Simulation::set_strategy`], all share the control law, navigation function and sensing. [`targets`] hides targets drawn
//! from the prior and detects each sensing of one with probability `1 - beta`
//! ([`Simulation::hide_targets`]). [`compare`] runs a scenario with several [`Strategy`]s over
//! several seeds for one time budget and computes the statistics that compare them (`podsearch
//! compare`, sharded across machines and combined again by `podsearch merge`).
//!
//! The stages that touch every cell sit behind [`backend::Backend`]: [`backend::CpuBackend`]
//! and, with the default `gpu` feature, `backend::GpuBackend` (device and queue made by it or
//! handed in by the caller). Output (JSON, CSV, npy, PNG figures) is in [`output`], kept out of
//! the core.
//!
//! ## Quick start
//! ```
//! use podsearch::{Scenario, SearchParams, Simulation, grid::Grid};
//! let grid = Grid::new(20, 20);
//! let pod = podsearch::scenario::gaussian_pod(
//!     &grid, &[podsearch::scenario::Gaussian { x: 4.0, y: 4.0, sigma: 2.0, weight: 1.0 }], 0.0);
//! let params = SearchParams { iterations: 5, ..SearchParams::default() };
//! let scenario = Scenario::new(grid, pod, vec![[10.5, 10.5], [12.5, 9.5]], params);
//! let mut sim = Simulation::new(&scenario)?;
//! sim.run(5, |_| {})?;
//! assert!(sim.history().last().unwrap().detected_fraction > 0.0);
//! # Ok::<(), podsearch::Error>(())
//! ```
#![deny(missing_docs)]

pub mod admission;
pub mod backend;
#[cfg(feature = "cli")]
pub mod cli;
pub mod control;
pub mod error;
pub mod grid;
pub mod motion;
pub mod navfn;
pub mod rng;
pub mod sampling;
pub mod scenario;
pub mod sensing;
pub mod shaders;
pub mod sim;
pub mod strategy;
pub mod targets;
pub mod voronoi;

pub use error::{Error, Result};
pub use scenario::{Scenario, SearchParams};
pub use sim::{plan_robot, Simulation};
pub use strategy::Strategy;

/// The geometry types of the API (positions and polygons that planners hand in).
pub use nalgebra::{Point2, Vector2};
/// The `wgpu` this crate is built against, so that a planner's device and queue are of the
/// same version ([`backend::GpuContext::from_device`]).
#[cfg(feature = "gpu")]
pub use wgpu;
