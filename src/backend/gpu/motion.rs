//! The motion model on the GPU: `shaders/motion.wgsl` (entry points `flux`, `transport`).
//! CPU reference: [`crate::motion`] (`flux`, `transport`). The rates are uploaded once
//! ([`MotionKernel::prepare`]) and the map is the resident one the sensing kernels use: a
//! sub-step is two dispatches on device memory, and an iteration's sub-steps are one submission
//! with nothing read back.

use super::program::{grid2d, pass, struct_layout, Binding, Program, StructLayout};
use super::{GpuContext, Resident};
use crate::error::{Error, Result};
use crate::motion::{MotionRates, MotionStep};
use crate::shaders::{CELL_GROUP, MOTION_TILE};
use bytemuck::{Pod, Zeroable};

/// The uniform of both passes (`struct Params`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct MotionParams {
    /// Grid columns.
    pub width: u32,
    /// Grid rows.
    pub height: u32,
    /// Length of a sub-step.
    pub dt: f32,
    /// Workgroups per row of the 2-D `flux` dispatch.
    pub groups_x: u32,
}

/// The bindings of `shaders/motion.wgsl`.
pub const BINDINGS: &[Binding] = &[
    Binding::uniform(0, "params"),
    Binding::read(1, "rates"),
    Binding::write(2, "pod"),
    Binding::write(3, "fluxes"),
];

/// The structs shared with `shaders/motion.wgsl`.
pub fn layouts() -> Vec<StructLayout> {
    vec![struct_layout!(
        "motion",
        "Params",
        MotionParams {
            width,
            height,
            dt,
            groups_x
        }
    )]
}

/// The motion sub-steps.
pub struct MotionKernel {
    flux: wgpu::ComputePipeline,
    transport: wgpu::ComputePipeline,
    program: Program,
    params: wgpu::Buffer,
    rates: Option<wgpu::Buffer>,
    fluxes: Option<wgpu::Buffer>,
    bind: Option<wgpu::BindGroup>,
    size: (usize, usize),
}

impl MotionKernel {
    /// Compiles the module.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let program = Program::new(&ctx.device, crate::shaders::motion(), BINDINGS)?;
        Ok(MotionKernel {
            flux: program.pipeline("flux"),
            transport: program.pipeline("transport"),
            program,
            params: ctx.uniform::<MotionParams>("motion params")?,
            rates: None,
            fluxes: None,
            bind: None,
            size: (0, 0),
        })
    }

    /// Uploads the rates (sixteen bytes a cell, once) and allocates the flux buffer.
    pub fn prepare(&mut self, ctx: &GpuContext, res: &Resident, rates: &MotionRates) -> Result<()> {
        if (rates.width, rates.height) != (res.width, res.height) {
            return Err(Error::Usage(format!(
                "motion rates for a {} x {} grid, but the backend holds {} x {}",
                rates.width, rates.height, res.width, res.height
            )));
        }
        let cells = res.width * res.height;
        let r = ctx.storage("motion rates", (cells * 16) as u64)?;
        ctx.queue
            .write_buffer(&r, 0, bytemuck::cast_slice(&rates.per_cell()));
        let f = ctx.storage("motion fluxes", (cells * 16) as u64)?;
        self.bind = Some(self.program.bind(
            &ctx.device,
            &[(0, &self.params), (1, &r), (2, &res.pod), (3, &f)],
        ));
        self.rates = Some(r);
        self.fluxes = Some(f);
        self.size = (res.width, res.height);
        Ok(())
    }

    /// Forgets the rates (the backend was prepared for a new map).
    pub fn reset(&mut self) {
        self.rates = None;
        self.fluxes = None;
        self.bind = None;
    }

    /// Records `substeps` sub-steps: `flux` over `cell_groups`, `transport` over `tiles`.
    pub fn dispatch(
        &self,
        enc: &mut wgpu::CommandEncoder,
        substeps: u32,
        cell_groups: (u32, u32),
        tiles: (u32, u32),
    ) {
        let one = [(&self.flux, cell_groups), (&self.transport, tiles)];
        let steps: Vec<(&wgpu::ComputePipeline, (u32, u32))> =
            (0..substeps).flat_map(|_| one.iter().copied()).collect();
        pass(enc, "motion", self.bind.as_ref().expect("prepared"), &steps);
    }

    /// Advances the resident map by `step` (one submission, no read-back).
    pub fn advance(&self, ctx: &GpuContext, step: MotionStep) -> Result<()> {
        if self.bind.is_none() {
            return Err(Error::Usage("advance before prepare_motion".into()));
        }
        if step.substeps == 0 {
            return Ok(());
        }
        let (w, h) = self.size;
        let gx = ctx.max_groups();
        let p = MotionParams {
            width: w as u32,
            height: h as u32,
            dt: step.dt,
            groups_x: gx,
        };
        ctx.queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        let mut enc = ctx.encoder();
        let t = MOTION_TILE as usize;
        self.dispatch(
            &mut enc,
            step.substeps,
            grid2d(((w * h) as u32).div_ceil(CELL_GROUP), gx),
            (w.div_ceil(t) as u32, h.div_ceil(t) as u32),
        );
        ctx.queue.submit(Some(enc.finish()));
        Ok(())
    }
}
