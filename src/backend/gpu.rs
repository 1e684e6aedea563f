//! The `wgpu` backend: WGSL compute kernels for labels, samples and sensing, in exact parity
//! with the CPU kernels.
//!
//! Each kernel is a small struct that owns its pipelines and bind group and has a `dispatch`
//! method ([`VoronoiKernel`], [`SamplingKernel`], [`SensingKernel`]); the CPU reference of each
//! sits in the stage's module (`crate::voronoi`, `crate::sampling`, `crate::sensing`). The
//! obstacle mask and the POD map are uploaded once ([`Backend::prepare`]) and stay resident;
//! an iteration uploads the robot sites (and the sensing positions) and reads back the labels,
//! the boxes and the best `k` candidates per robot. Buffers, pipelines and bind groups are
//! created once per scenario size.

use super::{Backend, BackendInfo};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::sampling::{Candidates, Sample, SampleParams};
use crate::sensing::{SweepList, MASS_BLOCK};
use crate::voronoi::{CellBox, LabelField, TILE};
use bytemuck::{Pod, Zeroable};
use std::sync::mpsc;

/// A device and queue, made here or handed over by the caller.
#[derive(Clone)]
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter it came from.
    pub info: wgpu::AdapterInfo,
}

fn gpu_err(e: impl std::fmt::Display) -> Error {
    Error::Gpu(e.to_string())
}

impl GpuContext {
    /// Creates a device on the adapter chosen by `WGPU_ADAPTER_NAME` (a substring of the
    /// adapter name, case-insensitive) or else the default adapter, among the backends that
    /// `WGPU_BACKEND` allows. Requests the adapter's own limits.
    pub fn new() -> Result<Self> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(pick_adapter(&instance))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("podsearch"),
            required_features: wgpu::Features::empty(),
            required_limits: adapter.limits(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| Error::Gpu(format!("requesting a device on {}: {e}", info.name)))?;
        Ok(GpuContext {
            device,
            queue,
            info,
        })
    }

    /// Wraps a device and queue that the caller already has.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, info: wgpu::AdapterInfo) -> Self {
        GpuContext {
            device,
            queue,
            info,
        }
    }

    /// "name (backend, driver)".
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }
}

async fn pick_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter> {
    if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
        let adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
        let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        return adapters
            .into_iter()
            .find(|a| {
                a.get_info()
                    .name
                    .to_lowercase()
                    .contains(&want.to_lowercase())
            })
            .ok_or_else(|| {
                Error::Gpu(format!(
                    "WGPU_ADAPTER_NAME={want:?} matches no adapter (found {names:?})"
                ))
            });
    }
    instance
        .request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::from_env()
                .unwrap_or(wgpu::PowerPreference::HighPerformance),
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        })
        .await
        .map_err(|e| Error::Gpu(format!("no GPU adapter: {e}")))
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A uniform at binding 0, then one storage buffer per entry of `read_only`.
fn layout(read_only: &[bool]) -> Vec<wgpu::BindGroupLayoutEntry> {
    std::iter::once(uniform_entry(0))
        .chain(
            read_only
                .iter()
                .enumerate()
                .map(|(i, &ro)| storage_entry(i as u32 + 1, ro)),
        )
        .collect()
}

/// A compiled module with its layout and one pipeline per entry point.
struct Program {
    layout: wgpu::BindGroupLayout,
    pipelines: Vec<wgpu::ComputePipeline>,
}

impl Program {
    fn new(
        device: &wgpu::Device,
        name: &str,
        source: &str,
        entries: &[&str],
        layout: &[wgpu::BindGroupLayoutEntry],
    ) -> Result<Self> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(name),
            entries: layout,
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let pipelines = entries
            .iter()
            .map(|e| {
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(e),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some(e),
                    compilation_options: Default::default(),
                    cache: None,
                })
            })
            .collect();
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!("compiling shaders/{name}.wgsl: {e}")));
        }
        Ok(Program {
            layout: bgl,
            pipelines,
        })
    }

    fn bind(&self, device: &wgpu::Device, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.layout,
            entries: &entries,
        })
    }
}

/// Splits `groups` workgroups into a 2-D dispatch within the per-dimension limit.
fn grid2d(groups: u32, max: u32) -> (u32, u32) {
    let x = groups.clamp(1, max);
    (x, groups.div_ceil(x).max(1))
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct VoronoiParams {
    width: u32,
    height: u32,
    n_sites: u32,
    _pad: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct SamplingParams {
    width: u32,
    n_robots: u32,
    samples: u32,
    attempts: u32,
    iteration: u32,
    seed_lo: u32,
    seed_hi: u32,
    k: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct SensingParams {
    width: u32,
    height: u32,
    n_sweeps: u32,
    beta: f32,
    groups_x: u32,
    tiles_x: u32,
    _pad0: u32,
    _pad1: u32,
}

/// Stage 1 on the GPU (`shaders/voronoi.wgsl`).
pub struct VoronoiKernel {
    program: Program,
    bind: Option<wgpu::BindGroup>,
}

impl VoronoiKernel {
    fn new(device: &wgpu::Device) -> Result<Self> {
        let src = crate::shaders::modules().remove(0).1;
        // params, sites, blocked, labels, boxes, homes
        let layout = layout(&[true, true, false, false, true]);
        Ok(VoronoiKernel {
            program: Program::new(
                device,
                "voronoi",
                &src,
                &["label_tile", "apply_homes"],
                &layout,
            )?,
            bind: None,
        })
    }

    /// Records the label and home passes for a `width x height` grid and `n` robots.
    pub fn dispatch(&self, enc: &mut wgpu::CommandEncoder, width: usize, height: usize, n: usize) {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("voronoi"),
            timestamp_writes: None,
        });
        pass.set_bind_group(0, self.bind.as_ref().expect("prepared"), &[]);
        pass.set_pipeline(&self.program.pipelines[0]);
        pass.dispatch_workgroups(width.div_ceil(TILE) as u32, height.div_ceil(TILE) as u32, 1);
        pass.set_pipeline(&self.program.pipelines[1]);
        pass.dispatch_workgroups((n as u32).div_ceil(64), 1, 1);
    }
}

/// Stage 2 on the GPU (`shaders/sampling.wgsl`).
pub struct SamplingKernel {
    program: Program,
    bind: Option<wgpu::BindGroup>,
}

impl SamplingKernel {
    fn new(device: &wgpu::Device) -> Result<Self> {
        let src = crate::shaders::modules().remove(1).1;
        // params, labels, boxes, ids, pod, samples, top
        let layout = layout(&[true, true, true, true, false, false]);
        Ok(SamplingKernel {
            program: Program::new(
                device,
                "sampling",
                &src,
                &["draw_samples", "select_top"],
                &layout,
            )?,
            bind: None,
        })
    }

    /// Records the sample and selection passes for `n` robots, `samples` each.
    pub fn dispatch(&self, enc: &mut wgpu::CommandEncoder, n: usize, samples: usize) {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("sampling"),
            timestamp_writes: None,
        });
        pass.set_bind_group(0, self.bind.as_ref().expect("prepared"), &[]);
        pass.set_pipeline(&self.program.pipelines[0]);
        pass.dispatch_workgroups((samples as u32).div_ceil(64), n as u32, 1);
        pass.set_pipeline(&self.program.pipelines[1]);
        pass.dispatch_workgroups(1, n as u32, 1);
    }
}

/// Stage 6 and the mass reduction on the GPU (`shaders/sensing.wgsl`).
pub struct SensingKernel {
    program: Program,
    bind: Option<wgpu::BindGroup>,
}

impl SensingKernel {
    fn new(device: &wgpu::Device) -> Result<Self> {
        let src = crate::shaders::modules().remove(2).1;
        // params, sweeps, points, counts, pod, blocks
        let layout = layout(&[true, true, false, false, false]);
        Ok(SensingKernel {
            program: Program::new(
                device,
                "sensing",
                &src,
                &["scatter", "apply", "block_sums"],
                &layout,
            )?,
            bind: None,
        })
    }

    /// Records scatter and apply: `sweep_groups` is `(tiles per sweep, sweeps)`, `cell_groups`
    /// the 2-D dispatch over the cells.
    pub fn dispatch_sense(
        &self,
        enc: &mut wgpu::CommandEncoder,
        sweep_groups: (u32, u32),
        cell_groups: (u32, u32),
    ) {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("sensing"),
            timestamp_writes: None,
        });
        pass.set_bind_group(0, self.bind.as_ref().expect("prepared"), &[]);
        pass.set_pipeline(&self.program.pipelines[0]);
        pass.dispatch_workgroups(sweep_groups.0, sweep_groups.1, 1);
        pass.set_pipeline(&self.program.pipelines[1]);
        pass.dispatch_workgroups(cell_groups.0, cell_groups.1, 1);
    }

    /// Records the block sums.
    pub fn dispatch_mass(&self, enc: &mut wgpu::CommandEncoder, block_groups: (u32, u32)) {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("mass"),
            timestamp_writes: None,
        });
        pass.set_bind_group(0, self.bind.as_ref().expect("prepared"), &[]);
        pass.set_pipeline(&self.program.pipelines[2]);
        pass.dispatch_workgroups(block_groups.0, block_groups.1, 1);
    }
}

/// The resident buffers of one scenario size.
struct Buffers {
    width: usize,
    height: usize,
    max_robots: usize,
    samples: usize,
    blocked: wgpu::Buffer,
    labels: wgpu::Buffer,
    boxes: wgpu::Buffer,
    sites: wgpu::Buffer,
    homes: wgpu::Buffer,
    ids: wgpu::Buffer,
    pod: wgpu::Buffer,
    samples_buf: wgpu::Buffer,
    top: wgpu::Buffer,
    top_k: usize,
    sweeps: wgpu::Buffer,
    points: wgpu::Buffer,
    points_cap: usize,
    counts: wgpu::Buffer,
    blocks: wgpu::Buffer,
    voronoi_params: wgpu::Buffer,
    sampling_params: wgpu::Buffer,
    sensing_params: wgpu::Buffer,
    staging: wgpu::Buffer,
}

/// The GPU backend.
pub struct GpuBackend {
    ctx: GpuContext,
    voronoi: VoronoiKernel,
    sampling: SamplingKernel,
    sensing: SensingKernel,
    bufs: Option<Buffers>,
}

const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_DST)
    .union(wgpu::BufferUsages::COPY_SRC);

impl GpuBackend {
    /// A backend on a device of its own ([`GpuContext::new`]).
    pub fn new() -> Result<Self> {
        Self::with_context(GpuContext::new()?)
    }

    /// A backend on the caller's device and queue.
    pub fn with_context(ctx: GpuContext) -> Result<Self> {
        let d = &ctx.device;
        Ok(GpuBackend {
            voronoi: VoronoiKernel::new(d)?,
            sampling: SamplingKernel::new(d)?,
            sensing: SensingKernel::new(d)?,
            bufs: None,
            ctx,
        })
    }

    /// The device and queue in use.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> Result<wgpu::Buffer> {
        let l = self.ctx.device.limits();
        let size = size.max(16).next_multiple_of(4);
        if usage.contains(wgpu::BufferUsages::STORAGE) && size > l.max_storage_buffer_binding_size {
            return Err(Error::Gpu(format!(
                "the `{label}` buffer needs {size} bytes but the adapter's max_storage_buffer_binding_size is {} bytes; use a smaller grid (or fewer robots/samples) or the CPU backend",
                l.max_storage_buffer_binding_size
            )));
        }
        if size > l.max_buffer_size {
            return Err(Error::Gpu(format!(
                "the `{label}` buffer needs {size} bytes but the adapter's max_buffer_size is {} bytes",
                l.max_buffer_size
            )));
        }
        Ok(self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        }))
    }

    fn bufs(&self) -> &Buffers {
        self.bufs.as_ref().expect("prepare() first")
    }

    fn rebind(&mut self) {
        let b = self.bufs.as_ref().expect("prepared");
        let d = &self.ctx.device;
        self.voronoi.bind = Some(self.voronoi.program.bind(
            d,
            &[
                &b.voronoi_params,
                &b.sites,
                &b.blocked,
                &b.labels,
                &b.boxes,
                &b.homes,
            ],
        ));
        self.sampling.bind = Some(self.sampling.program.bind(
            d,
            &[
                &b.sampling_params,
                &b.labels,
                &b.boxes,
                &b.ids,
                &b.pod,
                &b.samples_buf,
                &b.top,
            ],
        ));
        self.sensing.bind = Some(self.sensing.program.bind(
            d,
            &[
                &b.sensing_params,
                &b.sweeps,
                &b.points,
                &b.counts,
                &b.pod,
                &b.blocks,
            ],
        ));
    }

    /// Submits `enc` after copying each `(buffer, offset, bytes)` into the staging buffer, waits,
    /// and returns the bytes of each.
    fn submit_and_read(
        &mut self,
        mut enc: wgpu::CommandEncoder,
        parts: &[(&wgpu::Buffer, u64, u64)],
    ) -> Result<Vec<Vec<u8>>> {
        let mut offs = Vec::new();
        let mut total = 0u64;
        for &(_, _, n) in parts {
            offs.push(total);
            total = (total + n).next_multiple_of(256);
        }
        if total > self.bufs().staging.size() {
            let s = self.buffer(
                "staging",
                total,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            )?;
            self.bufs.as_mut().expect("prepared").staging = s;
        }
        let staging = &self.bufs().staging;
        for (&(src, off, n), &dst) in parts.iter().zip(&offs) {
            if n > 0 {
                enc.copy_buffer_to_buffer(src, off, staging, dst, n);
            }
        }
        self.ctx.queue.submit(Some(enc.finish()));
        if total == 0 {
            return Ok(vec![Vec::new(); parts.len()]);
        }
        let slice = staging.slice(..total);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(gpu_err)?;
        rx.recv().map_err(gpu_err)?.map_err(gpu_err)?;
        let out = {
            let view = slice.get_mapped_range().map_err(gpu_err)?;
            parts
                .iter()
                .zip(&offs)
                .map(|(&(_, _, n), &o)| view[o as usize..(o + n) as usize].to_vec())
                .collect()
        };
        staging.unmap();
        Ok(out)
    }

    fn encoder(&self) -> wgpu::CommandEncoder {
        self.ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("podsearch"),
            })
    }

    fn check_robots(&self, n: usize) -> Result<()> {
        let b = self.bufs();
        if n > b.max_robots {
            return Err(Error::Usage(format!(
                "{n} robots but the GPU backend was prepared for {}",
                b.max_robots
            )));
        }
        Ok(())
    }
}

impl Backend for GpuBackend {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            kind: "gpu".into(),
            device: self.ctx.describe(),
        }
    }

    fn prepare(
        &mut self,
        grid: &Grid,
        pod: &[f32],
        max_robots: usize,
        max_points: usize,
        samples: usize,
    ) -> Result<()> {
        let lim = self.ctx.device.limits();
        let max_groups = lim.max_compute_workgroups_per_dimension as usize;
        if max_robots > max_groups {
            return Err(Error::Gpu(format!(
                "{max_robots} robots exceed the adapter's max_compute_workgroups_per_dimension ({max_groups})"
            )));
        }
        if samples.div_ceil(64) > max_groups {
            return Err(Error::Gpu(format!(
                "{samples} samples exceed 64 x max_compute_workgroups_per_dimension ({max_groups})"
            )));
        }
        let cells = grid.cells();
        let n = max_robots.max(1);
        let mut bits = vec![0u32; cells.div_ceil(32)];
        for (i, &b) in grid.blocked.iter().enumerate() {
            if b {
                bits[i >> 5] |= 1 << (i & 31);
            }
        }
        let u = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
        let k0 = samples.clamp(1, 16);
        let bufs = Buffers {
            width: grid.width,
            height: grid.height,
            max_robots: n,
            samples,
            blocked: self.buffer("blocked", (bits.len() * 4) as u64, STORAGE)?,
            labels: self.buffer("labels", (cells * 4) as u64, STORAGE)?,
            boxes: self.buffer("boxes", (n * 16) as u64, STORAGE)?,
            sites: self.buffer("sites", (n * 8) as u64, STORAGE)?,
            homes: self.buffer("homes", (n * 4) as u64, STORAGE)?,
            ids: self.buffer("ids", (n * 4) as u64, STORAGE)?,
            pod: self.buffer("pod", (cells * 4) as u64, STORAGE)?,
            samples_buf: self.buffer("samples", (n * samples * 8) as u64, STORAGE)?,
            top: self.buffer("top", (n * k0 * 8) as u64, STORAGE)?,
            top_k: k0,
            sweeps: self.buffer("sweeps", (n * 32) as u64, STORAGE)?,
            points: self.buffer("points", (max_points.max(1) * 8) as u64, STORAGE)?,
            points_cap: max_points.max(1),
            counts: self.buffer("counts", (cells * 4) as u64, STORAGE)?,
            blocks: self.buffer("blocks", (cells.div_ceil(MASS_BLOCK) * 4) as u64, STORAGE)?,
            voronoi_params: self.buffer("voronoi params", 16, u)?,
            sampling_params: self.buffer("sampling params", 32, u)?,
            sensing_params: self.buffer("sensing params", 32, u)?,
            staging: self.buffer(
                "staging",
                (cells * 4) as u64,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            )?,
        };
        let q = &self.ctx.queue;
        q.write_buffer(&bufs.blocked, 0, bytemuck::cast_slice(&bits));
        q.write_buffer(&bufs.pod, 0, bytemuck::cast_slice(pod));
        q.write_buffer(&bufs.counts, 0, &vec![0u8; cells * 4]);
        self.bufs = Some(bufs);
        self.rebind();
        Ok(())
    }

    fn labels(&mut self, sites: &[[i32; 2]], homes: &[u32], out: &mut LabelField) -> Result<()> {
        let n = sites.len();
        self.check_robots(n)?;
        let b = self.bufs();
        let (w, h) = (b.width, b.height);
        let q = &self.ctx.queue;
        q.write_buffer(&b.sites, 0, bytemuck::cast_slice(sites));
        q.write_buffer(&b.homes, 0, bytemuck::cast_slice(homes));
        q.write_buffer(&b.boxes, 0, bytemuck::cast_slice(&vec![CellBox::EMPTY; n]));
        q.write_buffer(
            &b.voronoi_params,
            0,
            bytemuck::bytes_of(&VoronoiParams {
                width: w as u32,
                height: h as u32,
                n_sites: n as u32,
                _pad: 0,
            }),
        );
        let mut enc = self.encoder();
        self.voronoi.dispatch(&mut enc, w, h, n);
        let (lb, bb) = (b.labels.clone(), b.boxes.clone());
        let data = self.submit_and_read(
            enc,
            &[(&lb, 0, (w * h * 4) as u64), (&bb, 0, (n * 16) as u64)],
        )?;
        out.width = w;
        out.height = h;
        out.label.clear();
        out.label.extend_from_slice(bytemuck::cast_slice(&data[0]));
        out.boxes.clear();
        out.boxes.extend_from_slice(bytemuck::cast_slice(&data[1]));
        Ok(())
    }

    fn candidates(
        &mut self,
        _labels: &LabelField,
        ids: &[u32],
        params: &SampleParams,
        k: usize,
        out: &mut Candidates,
    ) -> Result<()> {
        let n = ids.len();
        self.check_robots(n)?;
        if k > self.bufs().top_k {
            let top = self.buffer("top", (self.bufs().max_robots * k * 8) as u64, STORAGE)?;
            let b = self.bufs.as_mut().expect("prepared");
            b.top = top;
            b.top_k = k;
            self.rebind();
        }
        let b = self.bufs();
        if params.samples as usize != b.samples {
            return Err(Error::Usage(format!(
                "{} samples but the GPU backend was prepared for {}",
                params.samples, b.samples
            )));
        }
        let q = &self.ctx.queue;
        q.write_buffer(&b.ids, 0, bytemuck::cast_slice(ids));
        let sp = SamplingParams {
            width: b.width as u32,
            n_robots: n as u32,
            samples: params.samples,
            attempts: params.attempts,
            iteration: params.iteration,
            seed_lo: params.seed as u32,
            seed_hi: (params.seed >> 32) as u32,
            k: k as u32,
        };
        q.write_buffer(&b.sampling_params, 0, bytemuck::bytes_of(&sp));
        let mut enc = self.encoder();
        self.sampling.dispatch(&mut enc, n, params.samples as usize);
        let top = b.top.clone();
        let data = self.submit_and_read(enc, &[(&top, 0, (n * k * 8) as u64)])?;
        let pairs: &[[u32; 2]] = bytemuck::cast_slice(&data[0]);
        out.k = k;
        out.cells.clear();
        out.values.clear();
        for p in pairs {
            out.cells.push(p[0]);
            out.values.push(if p[0] == u32::MAX {
                f32::NAN
            } else {
                f32::from_bits(p[1] - 1)
            });
        }
        Ok(())
    }

    fn all_samples(
        &mut self,
        _labels: &LabelField,
        robot: usize,
        _id: u32,
        params: &SampleParams,
        out: &mut Vec<Sample>,
    ) -> Result<()> {
        let ns = params.samples as u64;
        let sb = self.bufs().samples_buf.clone();
        let enc = self.encoder();
        let data = self.submit_and_read(enc, &[(&sb, robot as u64 * ns * 8, ns * 8)])?;
        out.clear();
        out.extend_from_slice(bytemuck::cast_slice(&data[0]));
        Ok(())
    }

    fn sense(&mut self, list: &SweepList, beta: f32) -> Result<()> {
        let (sweeps, points) = (&list.sweeps, &list.points);
        self.check_robots(sweeps.len())?;
        if points.len() > self.bufs().points_cap {
            let cap = points.len().next_power_of_two();
            let pb = self.buffer("points", (cap * 8) as u64, STORAGE)?;
            let b = self.bufs.as_mut().expect("prepared");
            b.points = pb;
            b.points_cap = cap;
            self.rebind();
        }
        if sweeps.is_empty() {
            return Ok(());
        }
        // 2-D dispatches: workgroup (x, y) is number y * groups_x + x, groups_x = the limit.
        let gx = self
            .ctx
            .device
            .limits()
            .max_compute_workgroups_per_dimension;
        let b = self.bufs();
        let cells = (b.width * b.height) as u32;
        let largest = sweeps
            .iter()
            .map(|s| (s.c1 - s.c0 + 1).max(0) as u64 * (s.r1 - s.r0 + 1).max(0) as u64)
            .max()
            .unwrap_or(0);
        let tiles_x = (largest.div_ceil(64) as u32).clamp(1, 1024);
        let cg = grid2d(cells.div_ceil(256), gx);
        let q = &self.ctx.queue;
        q.write_buffer(&b.sweeps, 0, bytemuck::cast_slice(sweeps));
        q.write_buffer(&b.points, 0, bytemuck::cast_slice(points));
        let sp = SensingParams {
            width: b.width as u32,
            height: b.height as u32,
            n_sweeps: sweeps.len() as u32,
            beta,
            groups_x: gx,
            tiles_x,
            _pad0: 0,
            _pad1: 0,
        };
        q.write_buffer(&b.sensing_params, 0, bytemuck::bytes_of(&sp));
        let mut enc = self.encoder();
        self.sensing
            .dispatch_sense(&mut enc, (tiles_x, sweeps.len() as u32), cg);
        q.submit(Some(enc.finish()));
        Ok(())
    }

    fn mass_blocks(&mut self, out: &mut Vec<f32>) -> Result<()> {
        let gx = self
            .ctx
            .device
            .limits()
            .max_compute_workgroups_per_dimension;
        let b = self.bufs();
        let cells = b.width * b.height;
        let nb = cells.div_ceil(MASS_BLOCK) as u32;
        let groups = grid2d(nb, gx);
        let sp = SensingParams {
            width: b.width as u32,
            height: b.height as u32,
            n_sweeps: 0,
            beta: 1.0,
            groups_x: gx,
            tiles_x: 1,
            _pad0: 0,
            _pad1: 0,
        };
        self.ctx
            .queue
            .write_buffer(&b.sensing_params, 0, bytemuck::bytes_of(&sp));
        let mut enc = self.encoder();
        self.sensing.dispatch_mass(&mut enc, groups);
        let bl = b.blocks.clone();
        let data = self.submit_and_read(enc, &[(&bl, 0, nb as u64 * 4)])?;
        out.clear();
        out.extend_from_slice(bytemuck::cast_slice(&data[0]));
        Ok(())
    }

    fn read_pod(&mut self, out: &mut Vec<f32>) -> Result<()> {
        let b = self.bufs();
        let pb = b.pod.clone();
        let bytes = (b.width * b.height * 4) as u64;
        let enc = self.encoder();
        let data = self.submit_and_read(enc, &[(&pb, 0, bytes)])?;
        out.clear();
        out.extend_from_slice(bytemuck::cast_slice(&data[0]));
        Ok(())
    }
}
