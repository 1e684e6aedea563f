//! The rate goals on the GPU: `shaders/rate.wgsl` (entry points `map_peak`, `rate_max`,
//! `rate_argmin`). CPU reference: [`crate::rate`] (`map_peak`, `Quantiser`, `denominator`,
//! `rate_goals`), which holds the exact definition.
//!
//! Reads the resident map and labels and the distances the geodesic kernel left in its
//! dist A buffer ([`super::GeodesicKernel::dist`]); uploads `(radius2 >> 16, overhead)` per
//! robot and reads back two words per robot: `key + 1` (0: no cell) and the cell.

use super::program::{grid2d, pass, struct_layout, Binding, Program, Staging, StructLayout};
use super::{GpuContext, Resident};
use crate::error::Result;
use crate::rate::{disk_bits, disk_k2, RateRobots};
use crate::shaders::CELL_GROUP;
use bytemuck::{Pod, Zeroable};

/// The uniform of `shaders/rate.wgsl` (`struct Params`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct RateParams {
    /// Grid columns.
    pub width: u32,
    /// Grid rows.
    pub height: u32,
    /// Robots.
    pub n_robots: u32,
    /// `b = ceil(log2 D)` ([`crate::rate::disk_bits`]).
    pub bits: u32,
}

/// The bindings of `shaders/rate.wgsl`.
pub const BINDINGS: &[Binding] = &[
    Binding::uniform(0, "params"),
    Binding::read(1, "pod"),
    Binding::read(2, "labels"),
    Binding::read(3, "dist"),
    Binding::read(4, "robots"),
    Binding::write(5, "peak"),
    Binding::write(6, "best"),
    Binding::write(7, "keys"),
];

/// The structs shared with `shaders/rate.wgsl`.
pub fn layouts() -> Vec<StructLayout> {
    vec![struct_layout!(
        "rate",
        "Params",
        RateParams {
            width,
            height,
            n_robots,
            bits
        }
    )]
}

/// The buffers, made on first use.
struct Buffers {
    robots: wgpu::Buffer,
    peak: wgpu::Buffer,
    best: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

/// The rate goals.
pub struct RateKernel {
    map_peak: wgpu::ComputePipeline,
    rate_max: wgpu::ComputePipeline,
    rate_argmin: wgpu::ComputePipeline,
    program: Program,
    params: wgpu::Buffer,
    buffers: Option<Buffers>,
}

impl RateKernel {
    /// Compiles the module.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let program = Program::new(&ctx.device, crate::shaders::rate(), BINDINGS)?;
        Ok(RateKernel {
            map_peak: program.pipeline("map_peak"),
            rate_max: program.pipeline("rate_max"),
            rate_argmin: program.pipeline("rate_argmin"),
            program,
            params: ctx.uniform::<RateParams>("rate params")?,
            buffers: None,
        })
    }

    /// Forgets the buffers of the last scenario (after [`crate::backend::Backend::prepare`]).
    pub fn reset(&mut self) {
        self.buffers = None;
    }

    /// Makes the buffers and the bind group on first use; `dist` is the geodesic kernel's
    /// dist A (the same buffer until the next reset).
    fn ensure(&mut self, ctx: &GpuContext, res: &Resident, dist: &wgpu::Buffer) -> Result<()> {
        if self.buffers.is_none() {
            let n = res.max_robots as u64;
            let robots = ctx.storage("rate robots", n * 8)?;
            let peak = ctx.storage("rate peak", 4)?;
            let best = ctx.storage("rate best", n * 8)?;
            let keys = ctx.storage("rate keys", (res.width * res.height * 4) as u64)?;
            let bind = self.program.bind(
                &ctx.device,
                &[
                    (0, &self.params),
                    (1, &res.pod),
                    (2, &res.labels),
                    (3, dist),
                    (4, &robots),
                    (5, &peak),
                    (6, &best),
                    (7, &keys),
                ],
            );
            self.buffers = Some(Buffers {
                robots,
                peak,
                best,
                bind,
            });
        }
        Ok(())
    }

    /// Records the three passes over a grid of `cells` cells.
    pub fn dispatch(&self, enc: &mut wgpu::CommandEncoder, ctx: &GpuContext, cells: usize) {
        let b = self.buffers.as_ref().expect("ensured");
        let groups = grid2d((cells as u32).div_ceil(CELL_GROUP), ctx.max_groups());
        pass(
            enc,
            "rate",
            &b.bind,
            &[
                (&self.map_peak, groups),
                (&self.rate_max, groups),
                (&self.rate_argmin, groups),
            ],
        );
    }

    /// The best cell of each robot's region into `out` (see [`crate::rate`]).
    pub fn run(
        &mut self,
        ctx: &GpuContext,
        res: &Resident,
        staging: &mut Staging,
        dist: &wgpu::Buffer,
        robots: &RateRobots,
        out: &mut Vec<Option<u32>>,
    ) -> Result<()> {
        let n = robots.count()?;
        self.ensure(ctx, res, dist)?;
        let b = self.buffers.as_ref().expect("ensured");
        let q = &ctx.queue;
        let p = RateParams {
            width: res.width as u32,
            height: res.height as u32,
            n_robots: n as u32,
            bits: disk_bits(&robots.radius2),
        };
        q.write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        if n > 0 {
            let per: Vec<[u32; 2]> = robots
                .radius2
                .iter()
                .zip(&robots.overhead)
                .map(|(&r2, &o)| [disk_k2(r2), o])
                .collect();
            q.write_buffer(&b.robots, 0, bytemuck::cast_slice(&per));
            q.write_buffer(&b.best, 0, bytemuck::cast_slice(&vec![[0u32, u32::MAX]; n]));
        }
        q.write_buffer(&b.peak, 0, bytemuck::bytes_of(&0u32));
        let mut enc = ctx.encoder();
        self.dispatch(&mut enc, ctx, res.width * res.height);
        let data = staging.submit_and_read(ctx, enc, &[(&b.best, 0, (n * 8) as u64)])?;
        let words = bytemuck::pod_collect_to_vec::<u8, [u32; 2]>(&data[0]);
        out.clear();
        out.extend(words.iter().map(|&[kp1, cell]| (kp1 > 0).then_some(cell)));
        Ok(())
    }
}
