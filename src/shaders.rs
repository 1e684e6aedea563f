//! The WGSL sources, one file per kernel under `shaders/`, as the GPU backend compiles them
//! (`rng.wgsl` is prepended to the kernels that use it: WGSL has no includes). Available
//! without the `gpu` feature so that tests can validate every shader with naga on a machine
//! without a GPU.

/// `shaders/rng.wgsl`: Philox4x32-10 and the 64-bit integer helpers.
pub const RNG: &str = include_str!("../shaders/rng.wgsl");
/// `shaders/voronoi.wgsl`: stage 1.
pub const VORONOI: &str = include_str!("../shaders/voronoi.wgsl");
/// `shaders/sampling.wgsl`: stage 2.
pub const SAMPLING: &str = include_str!("../shaders/sampling.wgsl");
/// `shaders/sensing.wgsl`: stage 6.
pub const SENSING: &str = include_str!("../shaders/sensing.wgsl");

/// Every compiled module: `(name, full source, entry points)`.
pub fn modules() -> Vec<(&'static str, String, &'static [&'static str])> {
    vec![
        (
            "voronoi",
            format!("{RNG}\n{VORONOI}"),
            &["label_tile", "apply_homes"],
        ),
        (
            "sampling",
            format!("{RNG}\n{SAMPLING}"),
            &["draw_samples", "select_top"],
        ),
        (
            "sensing",
            format!("{RNG}\n{SENSING}"),
            &["scatter", "apply", "block_sums"],
        ),
    ]
}
