//! Stage 1 on the GPU: `shaders/voronoi.wgsl` (entry points `label_tile`, `apply_homes`).
//! CPU reference: [`crate::voronoi`].

use super::program::{grid2d, pass, struct_layout, Binding, Program, Staging, StructLayout};
use super::{GpuContext, Resident};
use crate::error::Result;
use crate::shaders::ROBOT_GROUP;
use crate::voronoi::{CellBox, LabelField, TILE};
use bytemuck::{Pod, Zeroable};

/// The uniform of `shaders/voronoi.wgsl` (`struct Params`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct VoronoiParams {
    /// Grid columns.
    pub width: u32,
    /// Grid rows.
    pub height: u32,
    /// Robots.
    pub n_sites: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
}

/// The bindings of `shaders/voronoi.wgsl`.
pub const BINDINGS: &[Binding] = &[
    Binding::uniform(0, "params"),
    Binding::read(1, "sites"),
    Binding::read(2, "blocked"),
    Binding::write(3, "labels"),
    Binding::write(4, "boxes"),
    Binding::read(5, "homes"),
];

/// The structs shared with `shaders/voronoi.wgsl`.
pub fn layouts() -> Vec<StructLayout> {
    vec![struct_layout!(
        "voronoi",
        "Params",
        VoronoiParams {
            width,
            height,
            n_sites,
            _pad
        }
    )]
}

/// Stage 1: labels and per-robot boxes for robots at fixed-point sites.
pub struct VoronoiKernel {
    label_tile: wgpu::ComputePipeline,
    apply_homes: wgpu::ComputePipeline,
    program: Program,
    params: wgpu::Buffer,
    sites: Option<wgpu::Buffer>,
    homes: Option<wgpu::Buffer>,
    bind: Option<wgpu::BindGroup>,
}

impl VoronoiKernel {
    /// Compiles the module.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let program = Program::new(&ctx.device, crate::shaders::voronoi(), BINDINGS)?;
        Ok(VoronoiKernel {
            label_tile: program.pipeline("label_tile"),
            apply_homes: program.pipeline("apply_homes"),
            program,
            params: ctx.uniform::<VoronoiParams>("voronoi params")?,
            sites: None,
            homes: None,
            bind: None,
        })
    }

    /// Allocates the per-robot buffers and binds the resident ones.
    pub fn prepare(&mut self, ctx: &GpuContext, res: &Resident) -> Result<()> {
        let n = res.max_robots as u64;
        let sites = ctx.storage("sites", n * 8)?;
        let homes = ctx.storage("homes", n * 4)?;
        self.bind = Some(self.program.bind(
            &ctx.device,
            &[
                (0, &self.params),
                (1, &sites),
                (2, &res.blocked),
                (3, &res.labels),
                (4, &res.boxes),
                (5, &homes),
            ],
        ));
        self.sites = Some(sites);
        self.homes = Some(homes);
        Ok(())
    }

    /// Records the label and home passes for a `width x height` grid and `n` robots.
    pub fn dispatch(&self, enc: &mut wgpu::CommandEncoder, width: usize, height: usize, n: usize) {
        let tiles = (width.div_ceil(TILE) as u32, height.div_ceil(TILE) as u32);
        let homes = grid2d((n as u32).div_ceil(ROBOT_GROUP), u32::MAX);
        pass(
            enc,
            "voronoi",
            self.bind.as_ref().expect("prepared"),
            &[(&self.label_tile, tiles), (&self.apply_homes, homes)],
        );
    }

    /// Uploads the sites and homes, runs both passes, reads the labels and boxes into `out`.
    pub fn run(
        &self,
        ctx: &GpuContext,
        res: &Resident,
        staging: &mut Staging,
        sites: &[[i32; 2]],
        homes: &[u32],
        out: &mut LabelField,
    ) -> Result<()> {
        let n = sites.len();
        let (w, h) = (res.width, res.height);
        let q = &ctx.queue;
        q.write_buffer(
            self.sites.as_ref().expect("prepared"),
            0,
            bytemuck::cast_slice(sites),
        );
        q.write_buffer(
            self.homes.as_ref().expect("prepared"),
            0,
            bytemuck::cast_slice(homes),
        );
        q.write_buffer(
            &res.boxes,
            0,
            bytemuck::cast_slice(&vec![CellBox::EMPTY; n]),
        );
        let p = VoronoiParams {
            width: w as u32,
            height: h as u32,
            n_sites: n as u32,
            _pad: 0,
        };
        q.write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        let mut enc = ctx.encoder();
        self.dispatch(&mut enc, w, h, n);
        let data = staging.submit_and_read(
            ctx,
            enc,
            &[
                (&res.labels, 0, (w * h * 4) as u64),
                (&res.boxes, 0, (n * 16) as u64),
            ],
        )?;
        out.width = w;
        out.height = h;
        out.label.clear();
        out.label
            .extend(bytemuck::pod_collect_to_vec::<u8, i32>(&data[0]));
        out.boxes.clear();
        out.boxes
            .extend(bytemuck::pod_collect_to_vec::<u8, CellBox>(&data[1]));
        Ok(())
    }
}
