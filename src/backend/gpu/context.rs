//! The device and queue: made here from the environment, or handed over by a planner that
//! already has them.

use crate::error::{Error, Result};

/// A device and queue, made here or handed over by the caller.
#[derive(Clone)]
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter it came from.
    pub info: wgpu::AdapterInfo,
    /// Per-kernel timestamps ([`GpuContext::with_kernel_timing`]).
    pub(crate) timer: Option<std::sync::Arc<super::timing::KernelTimer>>,
}

/// The backends podsearch asks for: those of `WGPU_BACKEND` when it is set, else every one but
/// OpenGL. Through GL the WGSL kernels are translated to GLSL and compiled by the GL driver,
/// which is not held to the exactness the kernels are written for: on Mesa's llvmpipe GL
/// adapter the motion kernel's results differed from the CPU's in the last bit (the parity
/// suite, `motion_is_bit_identical_on_every_backend`), where Vulkan's lavapipe agrees bit for
/// bit. `WGPU_BACKEND=gl` still selects it, at the caller's own risk.
pub fn exact_backends(from_env: wgpu::Backends) -> wgpu::Backends {
    if std::env::var_os("WGPU_BACKEND").is_some() {
        from_env
    } else {
        from_env - wgpu::Backends::GL
    }
}

pub(super) fn gpu_err(e: impl std::fmt::Display) -> Error {
    Error::Gpu(e.to_string())
}

impl GpuContext {
    /// Creates a device on the adapter chosen by `WGPU_ADAPTER_NAME` (a substring of the
    /// adapter name, case-insensitive) or else the default adapter, among the backends that
    /// `WGPU_BACKEND` allows — by default Vulkan, Metal and DX12 only (`exact_backends`).
    /// Requests the adapter's own limits.
    pub fn new() -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = exact_backends(desc.backends);
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(pick_adapter(&instance))?;
        Self::on_adapter(&adapter)
    }

    /// Creates a device on `adapter`, with the adapter's own limits.
    pub fn on_adapter(adapter: &wgpu::Adapter) -> Result<Self> {
        Self::on_adapter_timed(adapter, false)
    }

    /// [`GpuContext::new`], timing every kernel with GPU timestamp queries when the adapter
    /// offers them (`Features::TIMESTAMP_QUERY`; else it times nothing:
    /// [`GpuContext::times_kernels`]); read the times with [`GpuContext::kernel_times`]. For
    /// benchmarks: the timestamps cost a little device time.
    pub fn with_kernel_timing() -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = exact_backends(desc.backends);
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(pick_adapter(&instance))?;
        Self::on_adapter_timed(&adapter, true)
    }

    /// True when this context times its kernels.
    pub fn times_kernels(&self) -> bool {
        self.timer.is_some()
    }

    /// The device time of every pass since the last call (all of them submitted: call it
    /// after a read-back, e.g. after an iteration), in order; empty when this context does not
    /// time its kernels.
    pub fn kernel_times(&self) -> Result<Vec<super::timing::KernelTime>> {
        match &self.timer {
            Some(t) => t.drain(self),
            None => Ok(Vec::new()),
        }
    }

    fn on_adapter_timed(adapter: &wgpu::Adapter, timed: bool) -> Result<Self> {
        let info = adapter.get_info();
        let timed = timed && adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let features = if timed {
            wgpu::Features::TIMESTAMP_QUERY
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("podsearch"),
            required_features: features,
            required_limits: adapter.limits(),
            // unlabelled, as wgpu 30 left it
            default_queue: wgpu::QueueDescriptor::default(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| Error::Gpu(format!("requesting a device on {}: {e}", info.name)))?;
        let timer =
            timed.then(|| std::sync::Arc::new(super::timing::KernelTimer::new(&device, &queue)));
        Ok(GpuContext {
            device,
            queue,
            info,
            timer,
        })
    }

    /// Wraps a device and queue that the caller already has.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, info: wgpu::AdapterInfo) -> Self {
        GpuContext {
            device,
            queue,
            info,
            timer: None,
        }
    }

    /// "name (backend, device type, driver)".
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }

    /// True when the adapter is a software rasteriser on the CPU (llvmpipe, lavapipe, WARP).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// A command encoder on the device (its passes are timed when this context times its
    /// kernels).
    pub fn encoder(&self) -> wgpu::CommandEncoder {
        super::timing::KernelTimer::make_current(self.timer.as_ref());
        self.device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("podsearch"),
            })
    }

    /// The largest workgroup count per dimension.
    pub fn max_groups(&self) -> u32 {
        self.device.limits().max_compute_workgroups_per_dimension
    }

    /// A buffer of `size` bytes (at least 16, a multiple of 4), or an error naming the buffer and
    /// the adapter limit it exceeds.
    pub fn buffer(
        &self,
        label: &str,
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer> {
        let l = self.device.limits();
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
        Ok(self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        }))
    }

    /// A storage buffer (also a copy source and destination).
    pub fn storage(&self, label: &str, size: u64) -> Result<wgpu::Buffer> {
        self.buffer(label, size, STORAGE)
    }

    /// A uniform buffer holding one `T`.
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str) -> Result<wgpu::Buffer> {
        self.buffer(
            label,
            std::mem::size_of::<T>() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        )
    }
}

/// Storage, copy source and copy destination.
pub const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_DST)
    .union(wgpu::BufferUsages::COPY_SRC);

async fn pick_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter> {
    if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
        let adapters = instance
            .enumerate_adapters(exact_backends(wgpu::Backends::all()))
            .await;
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
        .map_err(|e| {
            Error::Gpu(format!(
                "no GPU adapter ({e}); use the CPU backend (backend `cpu`: the same numbers), or install a Vulkan driver (the software one, lavapipe: Debian/Ubuntu package mesa-vulkan-drivers)"
            ))
        })
}
