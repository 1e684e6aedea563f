//! Stage 2 on the GPU: `shaders/sampling.wgsl` (entry points `draw_samples`, `top_k`).
//! CPU reference: [`crate::sampling`] (`draw_samples`, `top_k`): the same names.

use super::program::{pass, struct_layout, Binding, Program, Staging, StructLayout};
use super::{GpuContext, Resident};
use crate::error::{Error, Result};
use crate::sampling::{Candidates, Sample, SampleParams};
use crate::shaders::ROBOT_GROUP;
use bytemuck::{Pod, Zeroable};

/// The uniform of `shaders/sampling.wgsl` (`struct Params`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct SamplingParams {
    /// Grid columns.
    pub width: u32,
    /// Robots.
    pub n_robots: u32,
    /// Samples per robot.
    pub samples: u32,
    /// Rejection tries per sample.
    pub attempts: u32,
    /// Iteration (first counter word).
    pub iteration: u32,
    /// Seed, low word.
    pub seed_lo: u32,
    /// Seed, high word.
    pub seed_hi: u32,
    /// Candidates kept per robot.
    pub k: u32,
}

/// The bindings of `shaders/sampling.wgsl`.
pub const BINDINGS: &[Binding] = &[
    Binding::uniform(0, "params"),
    Binding::read(1, "labels"),
    Binding::read(2, "boxes"),
    Binding::read(3, "ids"),
    Binding::read(4, "pod"),
    Binding::write(5, "samples"),
    Binding::write(6, "top"),
];

/// The structs shared with `shaders/sampling.wgsl`.
pub fn layouts() -> Vec<StructLayout> {
    vec![struct_layout!(
        "sampling",
        "Params",
        SamplingParams {
            width,
            n_robots,
            samples,
            attempts,
            iteration,
            seed_lo,
            seed_hi,
            k
        }
    )]
}

/// Stage 2: `N` samples per robot and the best `k`.
pub struct SamplingKernel {
    draw_samples: wgpu::ComputePipeline,
    top_k: wgpu::ComputePipeline,
    program: Program,
    params: wgpu::Buffer,
    ids: Option<wgpu::Buffer>,
    samples: Option<wgpu::Buffer>,
    top: Option<wgpu::Buffer>,
    top_cap: usize,
    samples_per_robot: usize,
    width: usize,
    max_robots: usize,
    /// The resident labels, boxes and map it reads (kept for re-binding).
    resident: Option<[wgpu::Buffer; 3]>,
    /// What the samples in the buffer were drawn for (the last `run`).
    last: Option<(Vec<u32>, SampleParams)>,
    bind: Option<wgpu::BindGroup>,
}

impl SamplingKernel {
    /// Compiles the module.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let program = Program::new(&ctx.device, crate::shaders::sampling(), BINDINGS)?;
        Ok(SamplingKernel {
            draw_samples: program.pipeline("draw_samples"),
            top_k: program.pipeline("top_k"),
            program,
            params: ctx.uniform::<SamplingParams>("sampling params")?,
            ids: None,
            samples: None,
            top: None,
            top_cap: 0,
            samples_per_robot: 0,
            width: 0,
            max_robots: 0,
            resident: None,
            last: None,
            bind: None,
        })
    }

    /// Allocates the per-robot buffers for `samples` samples and `k` candidates per robot, and
    /// binds the resident ones.
    pub fn prepare(
        &mut self,
        ctx: &GpuContext,
        res: &Resident,
        samples: usize,
        k: usize,
    ) -> Result<()> {
        let n = res.max_robots as u64;
        self.ids = Some(ctx.storage("ids", n * 4)?);
        self.samples = Some(ctx.storage("samples", n * samples as u64 * 8)?);
        self.samples_per_robot = samples;
        self.width = res.width;
        self.max_robots = res.max_robots;
        self.resident = Some([res.labels.clone(), res.boxes.clone(), res.pod.clone()]);
        self.resize_top(ctx, k)
    }

    fn resize_top(&mut self, ctx: &GpuContext, k: usize) -> Result<()> {
        let top = ctx.storage("top", (self.max_robots * k * 8) as u64)?;
        let [labels, boxes, pod] = self.resident.as_ref().expect("prepared");
        self.bind = Some(self.program.bind(
            &ctx.device,
            &[
                (0, &self.params),
                (1, labels),
                (2, boxes),
                (3, self.ids.as_ref().expect("prepared")),
                (4, pod),
                (5, self.samples.as_ref().expect("prepared")),
                (6, &top),
            ],
        ));
        self.top = Some(top);
        self.top_cap = k;
        Ok(())
    }

    /// Records the sample and selection passes for `n` robots, `samples` each.
    pub fn dispatch(&self, enc: &mut wgpu::CommandEncoder, n: usize, samples: usize) {
        pass(
            enc,
            "sampling",
            self.bind.as_ref().expect("prepared"),
            &[
                (
                    &self.draw_samples,
                    ((samples as u32).div_ceil(ROBOT_GROUP), n as u32),
                ),
                (&self.top_k, (1, n as u32)),
            ],
        );
    }

    /// Uploads the ids and parameters, runs both passes and reads the best `k` per robot.
    pub fn run(
        &mut self,
        ctx: &GpuContext,
        staging: &mut Staging,
        ids: &[u32],
        params: &SampleParams,
        k: usize,
        out: &mut Candidates,
    ) -> Result<()> {
        let n = ids.len();
        if k > self.top_cap {
            self.resize_top(ctx, k)?;
        }
        if params.samples as usize != self.samples_per_robot {
            return Err(Error::Usage(format!(
                "{} samples but the GPU backend was prepared for {}",
                params.samples, self.samples_per_robot
            )));
        }
        let q = &ctx.queue;
        q.write_buffer(
            self.ids.as_ref().expect("prepared"),
            0,
            bytemuck::cast_slice(ids),
        );
        let sp = SamplingParams {
            width: self.width as u32,
            n_robots: n as u32,
            samples: params.samples,
            attempts: params.attempts,
            iteration: params.iteration,
            seed_lo: params.seed as u32,
            seed_hi: (params.seed >> 32) as u32,
            k: k as u32,
        };
        q.write_buffer(&self.params, 0, bytemuck::bytes_of(&sp));
        let mut enc = ctx.encoder();
        self.dispatch(&mut enc, n, params.samples as usize);
        self.last = Some((ids.to_vec(), *params));
        let top = self.top.as_ref().expect("prepared");
        let data = staging.submit_and_read(ctx, enc, &[(top, 0, (n * k * 8) as u64)])?;
        let pairs: Vec<[u32; 2]> = bytemuck::pod_collect_to_vec(&data[0]);
        out.start(ids, params, k);
        out.cells.clear();
        out.values.clear();
        for p in &pairs {
            out.cells.push(p[0]);
            out.values.push(if p[0] == u32::MAX {
                f32::NAN
            } else {
                f32::from_bits(p[1] - 1)
            });
        }
        Ok(())
    }

    /// All samples of robot `robot` behind `cands`, in sample order: they are in the buffer
    /// only when `cands` came from the last [`SamplingKernel::run`] (else an error).
    pub fn read_samples(
        &self,
        ctx: &GpuContext,
        staging: &mut Staging,
        cands: &Candidates,
        robot: usize,
        out: &mut Vec<Sample>,
    ) -> Result<()> {
        let fresh = self
            .last
            .as_ref()
            .is_some_and(|(ids, p)| *ids == cands.ids && *p == cands.params);
        if !fresh || robot >= cands.ids.len() {
            return Err(Error::Usage(format!(
                "all_samples of robot {robot}: the GPU holds the samples of the last candidates() call only, for its {} robots",
                self.last.as_ref().map_or(0, |l| l.0.len())
            )));
        }
        let ns = self.samples_per_robot as u64;
        let sb = self.samples.as_ref().expect("prepared");
        let data =
            staging.submit_and_read(ctx, ctx.encoder(), &[(sb, robot as u64 * ns * 8, ns * 8)])?;
        out.clear();
        out.extend(bytemuck::pod_collect_to_vec::<u8, Sample>(&data[0]));
        Ok(())
    }
}
