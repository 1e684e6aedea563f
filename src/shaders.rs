//! The WGSL sources, one file per kernel under `shaders/`, as the GPU backend compiles them.
//! WGSL has no includes: each module is [`constants`] (the values shared with Rust, defined
//! once on the Rust side), then `rng.wgsl` where the kernel needs it, then the kernel.
//! Available without the `gpu` feature so that tests can validate every shader with naga on a
//! machine without a GPU.

/// `shaders/rng.wgsl`: Philox4x32-10 and the 64-bit integer helpers.
pub const RNG: &str = include_str!("../shaders/rng.wgsl");
/// `shaders/voronoi.wgsl`: stage 1.
pub const VORONOI: &str = include_str!("../shaders/voronoi.wgsl");
/// `shaders/sampling.wgsl`: stage 2.
pub const SAMPLING: &str = include_str!("../shaders/sampling.wgsl");
/// `shaders/sensing.wgsl`: stage 6.
pub const SENSING: &str = include_str!("../shaders/sensing.wgsl");
/// `shaders/motion.wgsl`: the motion model's sub-steps ([`crate::motion`]).
pub const MOTION: &str = include_str!("../shaders/motion.wgsl");
/// `shaders/geodesic.wgsl`: the geodesic partition and region distances
/// ([`crate::geodesic`]).
pub const GEODESIC: &str = include_str!("../shaders/geodesic.wgsl");
/// `shaders/rate.wgsl`: the rate goals ([`crate::rate`]).
pub const RATE: &str = include_str!("../shaders/rate.wgsl");

/// Threads of the one-dimensional workgroups that loop over robots or samples
/// (`apply_homes`, `draw_samples`, `top_k`).
pub const ROBOT_GROUP: u32 = 64;
/// Threads of the `scatter` workgroup, which strides over one sweep's box of cells.
pub const SWEEP_GROUP: u32 = 64;
/// Cells per `apply` (and motion `flux`) workgroup.
pub const CELL_GROUP: u32 = 256;
/// Side of the motion `transport` tile: one `MOTION_TILE x MOTION_TILE` workgroup per tile,
/// its fluxes and a one-cell halo's in workgroup memory.
pub const MOTION_TILE: u32 = 16;
/// Most candidate robots a Voronoi tile keeps before it falls back to all robots (one slot
/// per thread of the `TILE x TILE` workgroup).
pub const CAND_MAX: u32 = (crate::voronoi::TILE * crate::voronoi::TILE) as u32;

/// One shader module: its name (the file under `shaders/`), its full source and its entry
/// points.
#[derive(Clone, Debug)]
pub struct ShaderModule {
    /// The file stem under `shaders/`.
    pub name: &'static str,
    /// The source as compiled: [`constants`], `rng.wgsl` if needed, the kernel.
    pub source: String,
    /// The entry points the backend builds pipelines for.
    pub entry_points: &'static [&'static str],
}

/// The constants shared by Rust and WGSL, as WGSL `const` declarations: every value is
/// defined once, here or in the stage module it belongs to.
pub fn constants() -> String {
    let one = crate::grid::FIXED_SCALE as i32;
    format!(
        "// Shared with Rust (src/shaders.rs).\n\
         const TILE: u32 = {tile}u;\n\
         const CAND_MAX: u32 = {cand}u;\n\
         const ROBOT_GROUP: u32 = {robot}u;\n\
         const SWEEP_GROUP: u32 = {sweep}u;\n\
         const CELL_GROUP: u32 = {cell}u;\n\
         const MASS_BLOCK: u32 = {mass}u;\n\
         const FIXED_ONE: i32 = {one};\n\
         const FIXED_HALF: i32 = {half};\n\
         const MOTION_TILE: u32 = {motion_tile}u;\n\
         const MOTION_FLUSH_BITS: u32 = {flush}u;\n\
         const FACE_E: u32 = {e}u;\n\
         const FACE_W: u32 = {w}u;\n\
         const FACE_S: u32 = {s}u;\n\
         const FACE_N: u32 = {n}u;\n\
         const OBSTACLE: i32 = {obstacle};\n\
         const NOBODY: i32 = {nobody};\n\
         const UNREACHED: u32 = {unreached}u;\n\
         const DIST_SCALE: u32 = {dist_scale}u;\n",
        tile = crate::voronoi::TILE,
        cand = CAND_MAX,
        robot = ROBOT_GROUP,
        sweep = SWEEP_GROUP,
        cell = CELL_GROUP,
        mass = crate::sensing::MASS_BLOCK,
        one = one,
        half = one / 2,
        motion_tile = MOTION_TILE,
        flush = crate::motion::FLUSH_BELOW.to_bits(),
        e = crate::motion::E,
        w = crate::motion::W,
        s = crate::motion::S,
        n = crate::motion::N,
        obstacle = crate::voronoi::OBSTACLE,
        nobody = crate::voronoi::NOBODY,
        unreached = crate::geodesic::UNREACHED,
        dist_scale = crate::rate::DIST_SCALE,
    )
}

/// Stage 1: `shaders/voronoi.wgsl`.
pub fn voronoi() -> ShaderModule {
    ShaderModule {
        name: "voronoi",
        source: format!("{}\n{RNG}\n{VORONOI}", constants()),
        entry_points: &["label_tile", "apply_homes"],
    }
}

/// Stage 2: `shaders/sampling.wgsl`.
pub fn sampling() -> ShaderModule {
    ShaderModule {
        name: "sampling",
        source: format!("{}\n{RNG}\n{SAMPLING}", constants()),
        entry_points: &["draw_samples", "top_k"],
    }
}

/// Stage 6: `shaders/sensing.wgsl`.
pub fn sensing() -> ShaderModule {
    ShaderModule {
        name: "sensing",
        source: format!("{}\n{RNG}\n{SENSING}", constants()),
        entry_points: &["scatter", "apply", "block_sum"],
    }
}

/// The motion model: `shaders/motion.wgsl`.
pub fn motion() -> ShaderModule {
    ShaderModule {
        name: "motion",
        source: format!("{}\n{MOTION}", constants()),
        entry_points: &["flux", "transport"],
    }
}

/// The geodesic partition and region distances: `shaders/geodesic.wgsl`.
pub fn geodesic() -> ShaderModule {
    ShaderModule {
        name: "geodesic",
        source: format!("{}\n{GEODESIC}", constants()),
        entry_points: &[
            "init_partition",
            "seed_partition",
            "relax_partition",
            "partition_boxes",
            "init_region",
            "seed_region",
            "relax_region",
        ],
    }
}

/// The rate goals: `shaders/rate.wgsl`.
pub fn rate() -> ShaderModule {
    ShaderModule {
        name: "rate",
        source: format!("{}\n{RATE}", constants()),
        entry_points: &["map_peak", "rate_max", "rate_argmin"],
    }
}

/// Every compiled module.
pub fn modules() -> Vec<ShaderModule> {
    vec![
        voronoi(),
        sampling(),
        sensing(),
        motion(),
        geodesic(),
        rate(),
    ]
}
