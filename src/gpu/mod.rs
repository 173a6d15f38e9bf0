//! Device and adapter selection, the shader registry and read-back helpers. Owns the one
//! wgpu device that both the simulation passes and (later) the renderer use; knows nothing
//! of scenes or physics.

pub mod readback;
pub mod shaders;

use crate::error::{Error, Result};

/// The one wgpu device of a run.
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

/// How strongly an adapter is preferred: a real GPU, then Vulkan on the CPU (lavapipe),
/// then GL on the CPU, then anything else.
fn preference(info: &wgpu::AdapterInfo) -> u32 {
    use wgpu::{Backend, DeviceType};
    let kind = match info.device_type {
        DeviceType::DiscreteGpu => 50,
        DeviceType::IntegratedGpu => 40,
        DeviceType::VirtualGpu => 30,
        DeviceType::Cpu => 10,
        DeviceType::Other => 5,
    };
    let backend = match info.backend {
        Backend::Vulkan | Backend::Metal | Backend::Dx12 => 3,
        Backend::Gl => 1,
        _ => 0,
    };
    kind + backend
}

/// A one-line description of an adapter, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)`.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// Every adapter the instance can see, best first; `WGPU_ADAPTER_NAME` (a case-insensitive
/// substring) filters them.
pub fn list_adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    let mut adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
        let want = want.to_lowercase();
        adapters.retain(|a| a.get_info().name.to_lowercase().contains(&want));
    }
    adapters.sort_by_key(|a| std::cmp::Reverse(preference(&a.get_info())));
    adapters
}

/// The adapter-choosing variables that are set, for the no-adapter error
/// (e.g. ` with WGPU_ADAPTER_NAME=foo`).
pub fn env_detail() -> String {
    let mut detail = String::new();
    if let Ok(b) = std::env::var("WGPU_BACKEND") {
        detail += &format!(" with WGPU_BACKEND={b}");
    }
    if let Ok(n) = std::env::var("WGPU_ADAPTER_NAME") {
        detail += &format!(" with WGPU_ADAPTER_NAME={n}");
    }
    detail
}

pub fn new_instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

impl GpuContext {
    /// Opens the preferred adapter (see [`preference`]); `WGPU_BACKEND` and
    /// `WGPU_ADAPTER_NAME` narrow the choice. Fails with install instructions if none exists.
    pub fn new() -> Result<Self> {
        let instance = new_instance();
        let adapters = list_adapters(&instance);
        let Some(adapter) = adapters.into_iter().next() else {
            return Err(Error::NoAdapter { detail: env_detail() });
        };
        Self::from_adapter(instance, adapter)
    }

    pub fn from_adapter(instance: wgpu::Instance, adapter: wgpu::Adapter) -> Result<Self> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        // Optional features the passes can use; none is required.
        let wanted = wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::SHADER_F64;
        let desc = wgpu::DeviceDescriptor {
            label: Some("crater"),
            required_features: adapter.features() & wanted,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| Error::Device { adapter: describe(&info), reason: e.to_string() })?;
        Ok(Self { instance, adapter, device, queue, info, limits })
    }

    /// Whether shaders may use 64-bit floats (the f64 integrator).
    pub fn has_f64(&self) -> bool {
        self.device.features().contains(wgpu::Features::SHADER_F64)
    }

    /// Whether GPU timestamps are available (for the per-pass benchmark).
    pub fn has_timestamps(&self) -> bool {
        self.device.features().contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    pub fn adapter_name(&self) -> String {
        describe(&self.info)
    }

    /// Waits for all submitted work.
    pub fn wait(&self) -> Result<()> {
        self.device.poll(wgpu::PollType::wait_indefinitely()).map(|_| ()).map_err(|e| Error::Gpu(e.to_string()))
    }
}
