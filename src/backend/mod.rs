//! The backend interface: the per-cell stages of an iteration (labels, Monte Carlo samples,
//! sensing decay, the remaining-mass reduction) behind one trait, with a CPU implementation
//! ([`CpuBackend`]) and a `wgpu` one (`GpuBackend`, feature `gpu`). The POD map lives inside
//! the backend (on the GPU: resident in device memory) from [`Backend::prepare`] on.
//!
//! The navigation function and the control law are not here: they run on the CPU for every
//! backend ([`crate::navfn`], [`crate::control`]).

mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;

pub use cpu::CpuBackend;
#[cfg(feature = "gpu")]
pub use gpu::{GpuBackend, GpuContext};

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::motion::{MotionRates, MotionStep};
use crate::rate::RateRobots;
use crate::sampling::{Candidates, Sample, SampleParams};
use crate::sensing::SweepList;
use crate::voronoi::LabelField;

/// What a backend is, for logs and `metrics.json`.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct BackendInfo {
    /// `"cpu"` or `"gpu"`.
    pub kind: String,
    /// The adapter (GPU name and driver), or the CPU thread count.
    pub device: String,
}

/// The per-cell stages of one iteration.
pub trait Backend: Send {
    /// Describes the backend.
    fn info(&self) -> BackendInfo;

    /// Allocates everything for `grid` and at most `max_robots` robots, room for about
    /// `max_points` sensing-path vertices per call (more grow the buffer), and takes the
    /// initial POD map (row-major, zero on obstacles). Buffers are reused by every later call.
    fn prepare(
        &mut self,
        grid: &Grid,
        pod: &[f32],
        max_robots: usize,
        max_points: usize,
        samples: usize,
    ) -> Result<()>;

    /// Stage 1: labels for robots at fixed-point `sites` with home cells `homes`
    /// ([`crate::voronoi`]). Fills `out` (the CPU needs the labels for the navigation function).
    fn labels(&mut self, sites: &[[i32; 2]], homes: &[u32], out: &mut LabelField) -> Result<()>;

    /// Geodesic partition ([`crate::geodesic`]): every free cell to the robot whose home cell
    /// (`homes[i]`, distinct free cells) is fewest 4-connected steps away over free cells,
    /// ties to the lowest robot index; free cells no robot reaches get
    /// [`crate::voronoi::NOBODY`], obstacles [`crate::voronoi::OBSTACLE`]. Fills `out` exactly
    /// like [`Backend::labels`] does (label per cell, `boxes[i]` = bounding box of robot `i`'s
    /// cells, which include its home) and `dist` (steps from the owner's home per cell;
    /// `u32::MAX` for obstacles and unowned cells). The labels stay resident like
    /// [`Backend::labels`]' (the sampling kernel reads them next), and so do the distances
    /// (for [`Backend::rate_goals`]).
    fn geodesic_labels(
        &mut self,
        homes: &[u32],
        out: &mut LabelField,
        dist: &mut Vec<u32>,
    ) -> Result<()>;

    /// Uploads `labels` (and its boxes) as the resident partition (the caller changed some
    /// labels, e.g. to [`crate::voronoi::NOBODY`]), so that later kernels (sampling,
    /// [`Backend::region_distances`], [`Backend::rate_goals`]) read these.
    fn set_labels(&mut self, labels: &LabelField) -> Result<()>;

    /// Steps from each robot's home to every cell of its own region, 4-connected through cells
    /// of the same label only (`u32::MAX` elsewhere and where not reachable; a robot whose
    /// home is not labelled with its index reaches nothing), from the resident labels (those
    /// of the last [`Backend::labels`], [`Backend::geodesic_labels`] or [`Backend::set_labels`]
    /// call, passed again as `labels` for backends that do not keep them)
    /// ([`crate::geodesic::region_distances`]). Keeps the result resident for
    /// [`Backend::rate_goals`]; fills `dist`.
    fn region_distances(
        &mut self,
        labels: &LabelField,
        homes: &[u32],
        dist: &mut Vec<u32>,
    ) -> Result<()>;

    /// The best cell of every robot's region by gain / (travel + overhead) ([`crate::rate`]),
    /// from the resident labels (passed again as `labels`, as for
    /// [`Backend::region_distances`]), the map and the distances of the last
    /// [`Backend::region_distances`] / [`Backend::geodesic_labels`] call. `out[i]` is `None`
    /// when robot `i`'s region has no cell with a finite distance.
    fn rate_goals(
        &mut self,
        labels: &LabelField,
        robots: &RateRobots,
        out: &mut Vec<Option<u32>>,
    ) -> Result<()>;

    /// Stage 2: the best `k` candidates of every robot ([`crate::sampling`]), from the labels
    /// of the last [`Backend::labels`] call (passed again as `labels` for backends that do not
    /// keep them) and the current map. `ids` are the robots' stable ids (counter words).
    fn candidates(
        &mut self,
        labels: &LabelField,
        ids: &[u32],
        params: &SampleParams,
        k: usize,
        out: &mut Candidates,
    ) -> Result<()>;

    /// All `N` samples of robot `robot` behind `cands` (the result of the last
    /// [`Backend::candidates`] call, with the same `labels`), in sample order: for a robot whose
    /// best `k` were all unreachable.
    fn all_samples(
        &mut self,
        labels: &LabelField,
        cands: &Candidates,
        robot: usize,
        out: &mut Vec<Sample>,
    ) -> Result<()>;

    /// Stage 6: multiplies every cell by `beta^k`, `k` = the number of sweeps in `list` (one
    /// per robot, at most `max_robots`) that came within their radius of the cell's centre
    /// ([`crate::sensing`]).
    fn sense(&mut self, list: &SweepList, beta: f32) -> Result<()>;

    /// [`Backend::sense`] when the caller has listed each sweep's cells already: `cells[j]`
    /// must be sweep `j`'s cells, each once, as [`crate::sensing::sweep_lists`] gives them;
    /// then the result is [`Backend::sense`]'s. A backend may use the lists instead of finding
    /// the cells again (the CPU does, and decays what it is given; the default ignores them).
    /// A number of lists other than the number of sweeps is an error on every backend, as is
    /// (on the CPU) a cell outside the grid; nothing changes then.
    fn sense_listed(&mut self, list: &SweepList, cells: &[Vec<u32>], beta: f32) -> Result<()> {
        check_cell_lists(list, cells)?;
        self.sense(list, beta)
    }

    /// Takes the motion model's rates ([`crate::motion`]), once after [`Backend::prepare`];
    /// on the GPU they stay resident.
    fn prepare_motion(&mut self, rates: &MotionRates) -> Result<()>;

    /// Advances the map by `step.substeps` sub-steps of `step.dt` under the rates of
    /// [`Backend::prepare_motion`] ([`crate::motion`]: the same bits on every backend).
    fn advance(&mut self, step: MotionStep) -> Result<()>;

    /// Per-block sums of the map ([`crate::sensing::block_sum`]).
    fn mass_blocks(&mut self, out: &mut Vec<f32>) -> Result<()>;

    /// Copies the current map out.
    fn read_pod(&mut self, out: &mut Vec<f32>) -> Result<()>;

    /// The device time of every kernel pass since the last call, where the backend times its
    /// kernels (a GPU backend on a [`GpuContext::with_kernel_timing`] context whose adapter
    /// offers timestamp queries); empty otherwise (the CPU backend's stages are timed by the
    /// simulation's [`crate::sim::StageSeconds`]).
    fn kernel_times(&mut self) -> Result<Vec<KernelTime>> {
        Ok(Vec::new())
    }
}

/// One timed kernel pass of a backend ([`Backend::kernel_times`]).
#[derive(Clone, Debug, PartialEq)]
pub struct KernelTime {
    /// The pass's label (the kernel: `voronoi`, `sampling`, `sense`, `mass`, ...).
    pub kernel: String,
    /// Device time between its start and end timestamps, in milliseconds.
    pub ms: f64,
}

/// Which backend to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A GPU when an adapter exists, else the CPU (says which on stderr).
    Auto,
    /// The CPU.
    Cpu,
    /// The GPU; an error when there is no adapter.
    Gpu,
}

crate::error::named_choice!(BackendChoice, "backend", [Auto => "auto", Cpu => "cpu", Gpu => "gpu"]);

/// What a backend must hold: the grid size, robots and samples per robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Workload {
    /// Grid cells.
    pub cells: usize,
    /// Robots.
    pub robots: usize,
    /// Monte Carlo samples per robot.
    pub samples: usize,
    /// True with a motion model (`[pod.motion]`: rates and fluxes, 16 bytes a cell each).
    pub motion: bool,
}

impl Workload {
    /// The workload of `scenario`.
    pub fn of(scenario: &crate::Scenario) -> Self {
        Workload {
            cells: scenario.grid.cells(),
            robots: scenario.robots.len(),
            samples: scenario.params.samples,
            motion: scenario.motion.is_some(),
        }
    }

    /// The host memory a run of this workload needs at its peak, in bytes, with a strategy
    /// that holds `strategy_bytes_per_cell` of its own ([`crate::Strategy::bytes_per_cell`]):
    /// the one estimate behind memory admission ([`crate::admission`]), the simulation's
    /// check and the number of runs a compare runs at a time. (What the GPU must hold is
    /// [`GpuBackend::fits`]'s.)
    pub fn host_bytes(&self, strategy_bytes_per_cell: u64) -> u64 {
        use crate::admission::{estimate, BYTES_PER_MOTION_CELL};
        let cells = self.cells as u64;
        let per_cell = self.motion as u64 * BYTES_PER_MOTION_CELL + strategy_bytes_per_cell;
        estimate(cells, self.robots as u64, self.samples as u64)
            .saturating_add(cells.saturating_mul(per_cell))
    }
}

/// Creates the backend for `choice`, with no workload known ([`create_for`] checks one).
pub fn create(choice: BackendChoice, log: &mut dyn FnMut(&str)) -> Result<Box<dyn Backend>> {
    create_for(choice, None, log)
}

/// Creates the backend for `choice`; `auto` reports its decision through `log`:
/// * it uses a GPU adapter when there is one that is not a software rasteriser on the CPU
///   (llvmpipe, lavapipe, WARP: usually slower than the CPU backend) — unless
///   `WGPU_ADAPTER_NAME` names that adapter;
/// * and when `workload` fits the adapter's limits ([`GpuBackend::fits`]);
/// * else it falls back to the CPU backend and says why.
///
/// `gpu` uses the adapter whatever it is, and is an error when there is none (the limits are
/// reported when buffers are made).
pub fn create_for(
    choice: BackendChoice,
    workload: Option<Workload>,
    log: &mut dyn FnMut(&str),
) -> Result<Box<dyn Backend>> {
    match choice {
        BackendChoice::Cpu => Ok(Box::new(CpuBackend::new())),
        #[cfg(feature = "gpu")]
        BackendChoice::Gpu => {
            let ctx = GpuContext::new()?;
            if ctx.is_software() {
                log(&format!(
                    "podsearch: warning: the GPU adapter is a software rasteriser on the CPU ({}), usually slower than the CPU backend",
                    ctx.describe()
                ));
            }
            let b = GpuBackend::with_context(ctx)?;
            log(&format!("podsearch: GPU backend on {}", b.info().device));
            Ok(Box::new(b))
        }
        #[cfg(not(feature = "gpu"))]
        BackendChoice::Gpu => Err(crate::Error::Gpu(
            "this build has no GPU support (built without the `gpu` feature)".into(),
        )),
        #[cfg(feature = "gpu")]
        BackendChoice::Auto => {
            let ctx = match GpuContext::new() {
                Ok(c) => c,
                Err(e) => {
                    log(&format!(
                        "podsearch: no usable GPU ({e}); falling back to the CPU backend"
                    ));
                    return Ok(Box::new(CpuBackend::new()));
                }
            };
            if ctx.is_software() && std::env::var_os("WGPU_ADAPTER_NAME").is_none() {
                log(&format!(
                    "podsearch: the only GPU adapter is a software rasteriser ({}), slower than the CPU backend; using the CPU backend (WGPU_ADAPTER_NAME=\"{}\" or the backend `gpu` uses it anyway)",
                    ctx.describe(),
                    ctx.info.name
                ));
                return Ok(Box::new(CpuBackend::new()));
            }
            if let Some(w) = workload {
                if let Err(why) = GpuBackend::fits(&ctx, w) {
                    log(&format!(
                        "podsearch: the scenario exceeds the GPU's limits ({why}); falling back to the CPU backend"
                    ));
                    return Ok(Box::new(CpuBackend::new()));
                }
            }
            let b = GpuBackend::with_context(ctx)?;
            log(&format!("podsearch: using GPU adapter {}", b.info().device));
            Ok(Box::new(b))
        }
        #[cfg(not(feature = "gpu"))]
        BackendChoice::Auto => {
            let _ = workload; // nothing to fit: the CPU takes what admission allowed
            log("podsearch: built without the `gpu` feature; using the CPU backend");
            Ok(Box::new(CpuBackend::new()))
        }
    }
}

/// The error of [`Backend::sense_listed`] for lists that cannot be the sweeps' (their number).
pub(crate) fn check_cell_lists(list: &SweepList, cells: &[Vec<u32>]) -> Result<()> {
    if cells.len() != list.sweeps.len() {
        return Err(Error::Usage(format!(
            "sense_listed: {} cell lists for {} sweeps",
            cells.len(),
            list.sweeps.len()
        )));
    }
    Ok(())
}

/// Checks that `labels` is a partition of `grid`'s size.
pub(crate) fn check_partition(grid: &Grid, labels: &LabelField) -> Result<()> {
    if (labels.width, labels.height) != (grid.width, grid.height)
        || labels.label.len() != grid.cells()
    {
        return Err(Error::Usage(format!(
            "a partition of {} x {} cells ({} labels) for the {} x {} grid",
            labels.width,
            labels.height,
            labels.label.len(),
            grid.width,
            grid.height
        )));
    }
    Ok(())
}

/// Checks that every home is a cell of `grid`.
pub(crate) fn check_homes_in_grid(grid: &Grid, homes: &[u32]) -> Result<()> {
    match homes.iter().find(|&&h| h as usize >= grid.cells()) {
        Some(h) => Err(Error::Usage(format!(
            "home cell {h} outside the {} x {} grid",
            grid.width, grid.height
        ))),
        None => Ok(()),
    }
}
