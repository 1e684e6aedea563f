//! The geodesic partition and region distances on the GPU: `shaders/geodesic.wgsl` (entry
//! points `init_partition`, `seed_partition`, `relax_partition`, `partition_boxes`,
//! `init_region`, `seed_region`, `relax_region`). CPU reference: [`crate::geodesic`]
//! (`geodesic_labels`, `region_distances`).
//!
//! Two buffer pairs, A = (dist A, the resident labels) and B = (dist B, scratch labels); the
//! relax passes alternate A -> B and B -> A. The host records passes in batches (4, 8, ...
//! up to [`MAX_BATCH`]), clears the `changed` word before the last pass of a batch and reads
//! it back after: 0 means that pass changed nothing, so both pairs hold the fixed point (the
//! labels already in the resident buffer, the distances in dist A and dist B alike).

use super::program::{pass, struct_layout, Binding, Program, Staging, StructLayout};
use super::{GpuContext, Resident};
use crate::error::{Error, Result};
use crate::shaders::ROBOT_GROUP;
use crate::voronoi::{CellBox, LabelField, TILE};
use bytemuck::{Pod, Zeroable};

/// The most relax passes recorded between two read-backs of the `changed` word.
pub const MAX_BATCH: u32 = 64;

/// The uniform of `shaders/geodesic.wgsl` (`struct Params`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GeodesicParams {
    /// Grid columns.
    pub width: u32,
    /// Grid rows.
    pub height: u32,
    /// Robots (home cells).
    pub n_homes: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
}

/// The bindings of `shaders/geodesic.wgsl`.
pub const BINDINGS: &[Binding] = &[
    Binding::uniform(0, "params"),
    Binding::read(1, "blocked"),
    Binding::read(2, "homes"),
    Binding::read(3, "src_dist"),
    Binding::read(4, "src_label"),
    Binding::write(5, "dst_dist"),
    Binding::write(6, "dst_label"),
    Binding::write(7, "changed"),
    Binding::write(8, "boxes"),
];

/// The structs shared with `shaders/geodesic.wgsl`.
pub fn layouts() -> Vec<StructLayout> {
    vec![struct_layout!(
        "geodesic",
        "Params",
        GeodesicParams {
            width,
            height,
            n_homes,
            _pad
        }
    )]
}

/// The buffers, made on first use (a scenario that never asks pays nothing).
struct Buffers {
    homes: wgpu::Buffer,
    dist: [wgpu::Buffer; 2],
    changed: wgpu::Buffer,
    /// Partition passes: `[A -> B, B -> A]`.
    partition: [wgpu::BindGroup; 2],
    /// Region passes (labels: the resident ones, read only): `[A -> B, B -> A]`.
    region: [wgpu::BindGroup; 2],
}

/// Which relaxation a run does.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    Partition,
    Region,
}

/// The geodesic partition and the region distances.
pub struct GeodesicKernel {
    init_partition: wgpu::ComputePipeline,
    seed_partition: wgpu::ComputePipeline,
    relax_partition: wgpu::ComputePipeline,
    partition_boxes: wgpu::ComputePipeline,
    init_region: wgpu::ComputePipeline,
    seed_region: wgpu::ComputePipeline,
    relax_region: wgpu::ComputePipeline,
    program: Program,
    params: wgpu::Buffer,
    buffers: Option<Buffers>,
    /// True when dist A holds the distances of the last run.
    resident: bool,
}

impl GeodesicKernel {
    /// Compiles the module.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let program = Program::new(&ctx.device, crate::shaders::geodesic(), BINDINGS)?;
        Ok(GeodesicKernel {
            init_partition: program.pipeline("init_partition"),
            seed_partition: program.pipeline("seed_partition"),
            relax_partition: program.pipeline("relax_partition"),
            partition_boxes: program.pipeline("partition_boxes"),
            init_region: program.pipeline("init_region"),
            seed_region: program.pipeline("seed_region"),
            relax_region: program.pipeline("relax_region"),
            program,
            params: ctx.uniform::<GeodesicParams>("geodesic params")?,
            buffers: None,
            resident: false,
        })
    }

    /// Forgets the buffers of the last scenario (after [`crate::backend::Backend::prepare`]).
    pub fn reset(&mut self) {
        self.buffers = None;
        self.resident = false;
    }

    /// The distances of the last run (dist A), if there was one since the last reset.
    pub fn dist(&self) -> Option<&wgpu::Buffer> {
        self.buffers
            .as_ref()
            .filter(|_| self.resident)
            .map(|b| &b.dist[0])
    }

    /// Makes the buffers and bind groups for `res` on first use.
    fn ensure(&mut self, ctx: &GpuContext, res: &Resident) -> Result<&Buffers> {
        if self.buffers.is_none() {
            let cells = (res.width * res.height) as u64;
            let homes = ctx.storage("geodesic homes", res.max_robots as u64 * 4)?;
            let dist = [
                ctx.storage("geodesic dist A", cells * 4)?,
                ctx.storage("geodesic dist B", cells * 4)?,
            ];
            let scratch = ctx.storage("geodesic labels B", cells * 4)?;
            let changed = ctx.storage("geodesic changed", 4)?;
            let bind = |src: usize, src_label: &wgpu::Buffer, dst_label: &wgpu::Buffer| {
                self.program.bind(
                    &ctx.device,
                    &[
                        (0, &self.params),
                        (1, &res.blocked),
                        (2, &homes),
                        (3, &dist[src]),
                        (4, src_label),
                        (5, &dist[1 - src]),
                        (6, dst_label),
                        (7, &changed),
                        (8, &res.boxes),
                    ],
                )
            };
            let partition = [
                bind(0, &res.labels, &scratch),
                bind(1, &scratch, &res.labels),
            ];
            let region = [
                bind(0, &res.labels, &scratch),
                bind(1, &res.labels, &scratch),
            ];
            self.buffers = Some(Buffers {
                homes,
                dist,
                changed,
                partition,
                region,
            });
        }
        Ok(self.buffers.as_ref().expect("made above"))
    }

    /// Records the start of a run: every cell reset, the homes seeded (into pair A).
    fn dispatch_start(
        &self,
        enc: &mut wgpu::CommandEncoder,
        b: &Buffers,
        mode: Mode,
        p: &GeodesicParams,
    ) {
        let tiles = tile_groups(p);
        let homes = (p.n_homes.div_ceil(ROBOT_GROUP).max(1), 1);
        let (bind, init, seed) = match mode {
            Mode::Partition => (&b.partition[1], &self.init_partition, &self.seed_partition),
            Mode::Region => (&b.region[1], &self.init_region, &self.seed_region),
        };
        pass(enc, "geodesic start", bind, &[(init, tiles), (seed, homes)]);
    }

    /// Records relax passes `first..first + count` (pass `k` reads pair `k % 2`), clearing the
    /// `changed` word before the last.
    fn dispatch_relax(
        &self,
        enc: &mut wgpu::CommandEncoder,
        b: &Buffers,
        mode: Mode,
        p: &GeodesicParams,
        first: u32,
        count: u32,
    ) {
        let tiles = tile_groups(p);
        let (binds, relax) = match mode {
            Mode::Partition => (&b.partition, &self.relax_partition),
            Mode::Region => (&b.region, &self.relax_region),
        };
        for k in first..first + count {
            if k + 1 == first + count {
                enc.clear_buffer(&b.changed, 0, None);
            }
            pass(
                enc,
                "geodesic relax",
                &binds[(k % 2) as usize],
                &[(relax, tiles)],
            );
        }
    }

    /// Uploads the homes, relaxes to the fixed point and records the read-backs in the
    /// encoder it returns (with the boxes pass for a partition).
    fn converge(
        &mut self,
        ctx: &GpuContext,
        res: &Resident,
        staging: &mut Staging,
        homes: &[u32],
        mode: Mode,
    ) -> Result<wgpu::CommandEncoder> {
        let p = GeodesicParams {
            width: res.width as u32,
            height: res.height as u32,
            n_homes: homes.len() as u32,
            _pad: 0,
        };
        self.resident = false;
        self.ensure(ctx, res)?;
        let b = self.buffers.as_ref().expect("ensured");
        ctx.queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        if !homes.is_empty() {
            ctx.queue
                .write_buffer(&b.homes, 0, bytemuck::cast_slice(homes));
        }
        let mut enc = ctx.encoder();
        self.dispatch_start(&mut enc, b, mode, &p);
        // every non-final pass fixes at least one more cell for good
        let limit = (res.width * res.height) as u64 + 2;
        let (mut done, mut batch) = (0u32, 4u32);
        loop {
            self.dispatch_relax(&mut enc, b, mode, &p, done, batch);
            done += batch;
            let flag = staging.submit_and_read(ctx, enc, &[(&b.changed, 0, 4)])?;
            enc = ctx.encoder();
            if bytemuck::pod_read_unaligned::<u32>(&flag[0][..4]) == 0 {
                break;
            }
            if done as u64 > limit {
                return Err(Error::Gpu(format!(
                    "geodesic relaxation did not converge in {done} passes"
                )));
            }
            batch = (batch * 2).min(MAX_BATCH);
        }
        if mode == Mode::Partition {
            ctx.queue.write_buffer(
                &res.boxes,
                0,
                bytemuck::cast_slice(&vec![CellBox::EMPTY; homes.len()]),
            );
            pass(
                &mut enc,
                "geodesic boxes",
                &b.partition[0],
                &[(&self.partition_boxes, tile_groups(&p))],
            );
        }
        self.resident = true;
        Ok(enc)
    }

    /// The geodesic partition of the free cells among robots at `homes` (distinct free
    /// cells): labels (resident) and boxes into `out`, the owner's steps into `dist`.
    pub fn partition(
        &mut self,
        ctx: &GpuContext,
        res: &Resident,
        staging: &mut Staging,
        homes: &[u32],
        out: &mut LabelField,
        dist: &mut Vec<u32>,
    ) -> Result<()> {
        let enc = self.converge(ctx, res, staging, homes, Mode::Partition)?;
        let cells = (res.width * res.height * 4) as u64;
        let b = self.buffers.as_ref().expect("converged");
        let data = staging.submit_and_read(
            ctx,
            enc,
            &[
                (&res.labels, 0, cells),
                (&b.dist[0], 0, cells),
                (&res.boxes, 0, (homes.len() * 16) as u64),
            ],
        )?;
        out.width = res.width;
        out.height = res.height;
        out.label.clear();
        out.label
            .extend(bytemuck::pod_collect_to_vec::<u8, i32>(&data[0]));
        dist.clear();
        dist.extend(bytemuck::pod_collect_to_vec::<u8, u32>(&data[1]));
        out.boxes.clear();
        out.boxes
            .extend(bytemuck::pod_collect_to_vec::<u8, CellBox>(&data[2]));
        Ok(())
    }

    /// Steps from each robot's home through its own region of the resident labels, into
    /// `dist` (and resident in dist A).
    pub fn region(
        &mut self,
        ctx: &GpuContext,
        res: &Resident,
        staging: &mut Staging,
        homes: &[u32],
        dist: &mut Vec<u32>,
    ) -> Result<()> {
        let enc = self.converge(ctx, res, staging, homes, Mode::Region)?;
        let cells = (res.width * res.height * 4) as u64;
        let b = self.buffers.as_ref().expect("converged");
        let data = staging.submit_and_read(ctx, enc, &[(&b.dist[0], 0, cells)])?;
        dist.clear();
        dist.extend(bytemuck::pod_collect_to_vec::<u8, u32>(&data[0]));
        Ok(())
    }
}

/// One `TILE x TILE` workgroup per tile of the grid of `p`.
fn tile_groups(p: &GeodesicParams) -> (u32, u32) {
    let t = TILE as u32;
    (p.width.div_ceil(t), p.height.div_ceil(t))
}
