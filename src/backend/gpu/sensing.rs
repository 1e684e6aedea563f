//! Stage 6 on the GPU: `shaders/sensing.wgsl` (entry points `scatter`, `apply`,
//! `block_sum`). CPU reference: [`crate::sensing`] (`scatter`, `apply`, `block_sum`).

use super::program::{grid2d, pass, struct_layout, Binding, Program, Staging, StructLayout};
use super::{GpuContext, Resident};
use crate::error::Result;
use crate::sensing::{Sweep, SweepList, MASS_BLOCK};
use crate::shaders::{CELL_GROUP, SWEEP_GROUP};
use bytemuck::{Pod, Zeroable};

/// The uniform of the `scatter` and `apply` passes (`struct Params`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct SensingParams {
    /// Grid columns.
    pub width: u32,
    /// Grid rows.
    pub height: u32,
    /// Sweeps in this call.
    pub n_sweeps: u32,
    /// Decay factor of this call.
    pub beta: f32,
    /// Workgroups per row of the 2-D `apply` dispatch.
    pub groups_x: u32,
    /// Workgroups per sweep of `scatter`.
    pub tiles_x: u32,
    /// Padding to 32 bytes.
    pub _pad0: u32,
    /// Padding to 32 bytes.
    pub _pad1: u32,
}

/// The uniform of the `block_sum` pass (`struct MassParams`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct MassParams {
    /// Cells of the grid.
    pub cells: u32,
    /// Workgroups per row of the 2-D dispatch.
    pub groups_x: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding to 16 bytes.
    pub _pad1: u32,
}

/// The bindings of `shaders/sensing.wgsl`.
pub const BINDINGS: &[Binding] = &[
    Binding::uniform(0, "params"),
    Binding::read(1, "sweeps"),
    Binding::read(2, "points"),
    Binding::write(3, "counts"),
    Binding::write(4, "pod"),
    Binding::write(5, "blocks"),
    Binding::uniform(6, "mass"),
];

/// The structs shared with `shaders/sensing.wgsl`.
pub fn layouts() -> Vec<StructLayout> {
    vec![
        struct_layout!(
            "sensing",
            "Params",
            SensingParams {
                width,
                height,
                n_sweeps,
                beta,
                groups_x,
                tiles_x,
                _pad0,
                _pad1
            }
        ),
        struct_layout!(
            "sensing",
            "MassParams",
            MassParams {
                cells,
                groups_x,
                _pad0,
                _pad1
            }
        ),
        struct_layout!(
            "sensing",
            "Sweep",
            Sweep {
                first,
                count,
                radius2,
                margin,
                c0,
                r0,
                c1,
                r1
            }
        ),
    ]
}

/// Stage 6 and the remaining-mass reduction.
pub struct SensingKernel {
    scatter: wgpu::ComputePipeline,
    apply: wgpu::ComputePipeline,
    block_sum: wgpu::ComputePipeline,
    program: Program,
    params: wgpu::Buffer,
    mass: wgpu::Buffer,
    sweeps: Option<wgpu::Buffer>,
    points: Option<wgpu::Buffer>,
    points_cap: usize,
    counts: Option<wgpu::Buffer>,
    blocks: Option<wgpu::Buffer>,
    bind: Option<wgpu::BindGroup>,
}

impl SensingKernel {
    /// Compiles the module.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let program = Program::new(&ctx.device, crate::shaders::sensing(), BINDINGS)?;
        Ok(SensingKernel {
            scatter: program.pipeline("scatter"),
            apply: program.pipeline("apply"),
            block_sum: program.pipeline("block_sum"),
            program,
            params: ctx.uniform::<SensingParams>("sensing params")?,
            mass: ctx.uniform::<MassParams>("mass params")?,
            sweeps: None,
            points: None,
            points_cap: 0,
            counts: None,
            blocks: None,
            bind: None,
        })
    }

    /// Allocates the sweep, count and block buffers (room for `max_points` path vertices; more
    /// grow it) and binds the resident map.
    pub fn prepare(&mut self, ctx: &GpuContext, res: &Resident, max_points: usize) -> Result<()> {
        let cells = res.width * res.height;
        self.sweeps = Some(ctx.storage(
            "sweeps",
            (res.max_robots * std::mem::size_of::<Sweep>()) as u64,
        )?);
        let counts = ctx.storage("counts", (cells * 4) as u64)?;
        ctx.queue.write_buffer(&counts, 0, &vec![0u8; cells * 4]);
        self.counts = Some(counts);
        self.blocks = Some(ctx.storage("blocks", (cells.div_ceil(MASS_BLOCK) * 4) as u64)?);
        self.resize_points(ctx, res, max_points.max(1))
    }

    fn resize_points(&mut self, ctx: &GpuContext, res: &Resident, cap: usize) -> Result<()> {
        let points = ctx.storage("points", (cap * 8) as u64)?;
        self.bind = Some(self.program.bind(
            &ctx.device,
            &[
                (0, &self.params),
                (1, self.sweeps.as_ref().expect("prepared")),
                (2, &points),
                (3, self.counts.as_ref().expect("prepared")),
                (4, &res.pod),
                (5, self.blocks.as_ref().expect("prepared")),
                (6, &self.mass),
            ],
        ));
        self.points = Some(points);
        self.points_cap = cap;
        Ok(())
    }

    /// Records scatter and apply: `sweep_groups` is `(tiles per sweep, sweeps)`, `cell_groups`
    /// the 2-D dispatch over the cells.
    pub fn dispatch_sense(
        &self,
        enc: &mut wgpu::CommandEncoder,
        sweep_groups: (u32, u32),
        cell_groups: (u32, u32),
    ) {
        pass(
            enc,
            "sensing",
            self.bind.as_ref().expect("prepared"),
            &[(&self.scatter, sweep_groups), (&self.apply, cell_groups)],
        );
    }

    /// Records the block sums.
    pub fn dispatch_mass(&self, enc: &mut wgpu::CommandEncoder, block_groups: (u32, u32)) {
        pass(
            enc,
            "mass",
            self.bind.as_ref().expect("prepared"),
            &[(&self.block_sum, block_groups)],
        );
    }

    /// Uploads the sweeps and decays the map (no read-back).
    pub fn sense(
        &mut self,
        ctx: &GpuContext,
        res: &Resident,
        list: &SweepList,
        beta: f32,
    ) -> Result<()> {
        let (sweeps, points) = (&list.sweeps, &list.points);
        if points.len() > self.points_cap {
            self.resize_points(ctx, res, points.len().next_power_of_two())?;
        }
        if sweeps.is_empty() {
            return Ok(());
        }
        let gx = ctx.max_groups();
        let cells = (res.width * res.height) as u32;
        let largest = sweeps
            .iter()
            .map(|s| (s.c1 - s.c0 + 1).max(0) as u64 * (s.r1 - s.r0 + 1).max(0) as u64)
            .max()
            .unwrap_or(0);
        let tiles_x = (largest.div_ceil(SWEEP_GROUP as u64) as u32).clamp(1, 1024);
        let q = &ctx.queue;
        q.write_buffer(
            self.sweeps.as_ref().expect("prepared"),
            0,
            bytemuck::cast_slice(sweeps),
        );
        q.write_buffer(
            self.points.as_ref().expect("prepared"),
            0,
            bytemuck::cast_slice(points),
        );
        let sp = SensingParams {
            width: res.width as u32,
            height: res.height as u32,
            n_sweeps: sweeps.len() as u32,
            beta,
            groups_x: gx,
            tiles_x,
            _pad0: 0,
            _pad1: 0,
        };
        q.write_buffer(&self.params, 0, bytemuck::bytes_of(&sp));
        let mut enc = ctx.encoder();
        self.dispatch_sense(
            &mut enc,
            (tiles_x, sweeps.len() as u32),
            grid2d(cells.div_ceil(CELL_GROUP), gx),
        );
        q.submit(Some(enc.finish()));
        Ok(())
    }

    /// Sums each block of [`MASS_BLOCK`] cells and reads the sums back.
    pub fn mass_blocks(
        &self,
        ctx: &GpuContext,
        res: &Resident,
        staging: &mut Staging,
        out: &mut Vec<f32>,
    ) -> Result<()> {
        let gx = ctx.max_groups();
        let cells = res.width * res.height;
        let nb = cells.div_ceil(MASS_BLOCK) as u32;
        let mp = MassParams {
            cells: cells as u32,
            groups_x: gx,
            _pad0: 0,
            _pad1: 0,
        };
        ctx.queue
            .write_buffer(&self.mass, 0, bytemuck::bytes_of(&mp));
        let mut enc = ctx.encoder();
        self.dispatch_mass(&mut enc, grid2d(nb, gx));
        let blocks = self.blocks.as_ref().expect("prepared");
        let data = staging.submit_and_read(ctx, enc, &[(blocks, 0, nb as u64 * 4)])?;
        out.clear();
        out.extend(bytemuck::pod_collect_to_vec::<u8, f32>(&data[0]));
        Ok(())
    }
}
