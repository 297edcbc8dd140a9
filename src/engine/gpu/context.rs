//! GPU context: adapter choice, device creation, and the facts `wetdem info` prints.
//!
//! The device is created here or injected (`GpuContext::from_parts`), so tests and
//! embedders can pass their own, as in wgpu's `hello_compute` example.

use std::fmt;

/// How to choose an adapter.
#[derive(Debug, Clone, Default)]
pub struct AdapterChoice {
    /// substring of the adapter name (`--adapter`, or `WGPU_ADAPTER_NAME`)
    pub name: Option<String>,
    /// allow a software adapter (lavapipe, llvmpipe) when no hardware one exists
    pub allow_software: bool,
}

/// Why no device could be had.
#[derive(Debug, Clone)]
pub struct GpuError(pub String);

impl fmt::Display for GpuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for GpuError {}

/// What to tell a user who has no adapter.
pub const INSTALL_HINT: &str = "no GPU adapter was found: on a machine without a GPU install Mesa's software \
     Vulkan driver (Debian/Ubuntu: apt-get install mesa-vulkan-drivers), or run with --backend cpu";

/// The facts of an adapter that matter to wetdem.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    /// software rasteriser (lavapipe/llvmpipe/WARP)
    pub software: bool,
    pub shader_f64: bool,
    pub subgroups: bool,
    pub timestamps: bool,
    pub max_storage_binding_bytes: u64,
    pub max_buffer_bytes: u64,
    pub max_workgroup_invocations: u32,
    pub max_storage_buffers_per_stage: u32,
    pub subgroup_size: (u32, u32),
}

impl AdapterSummary {
    pub fn of(adapter: &wgpu::Adapter) -> AdapterSummary {
        let info = adapter.get_info();
        let f = adapter.features();
        let l = adapter.limits();
        AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info).trim().to_string(),
            software: info.device_type == wgpu::DeviceType::Cpu,
            shader_f64: f.contains(wgpu::Features::SHADER_F64),
            subgroups: f.contains(wgpu::Features::SUBGROUP),
            timestamps: f.contains(wgpu::Features::TIMESTAMP_QUERY),
            max_storage_binding_bytes: l.max_storage_buffer_binding_size,
            max_buffer_bytes: l.max_buffer_size,
            max_workgroup_invocations: l.max_compute_invocations_per_workgroup,
            max_storage_buffers_per_stage: l.max_storage_buffers_per_shader_stage,
            subgroup_size: (info.subgroup_min_size, info.subgroup_max_size),
        }
    }

    /// Lines for `wetdem info`.
    pub fn lines(&self) -> Vec<String> {
        vec![
            format!(
                "{} ({}, {}{})",
                self.name,
                self.backend,
                self.device_type,
                if self.software { ", software" } else { "" }
            ),
            format!("  driver: {}", self.driver),
            format!(
                "  SHADER_F64 {}, SUBGROUP {} (size {}-{}), TIMESTAMP_QUERY {}",
                yes(self.shader_f64),
                yes(self.subgroups),
                self.subgroup_size.0,
                self.subgroup_size.1,
                yes(self.timestamps)
            ),
            format!(
                "  storage binding {} MiB, buffer {} MiB, {} invocations per workgroup, {} storage buffers per stage",
                self.max_storage_binding_bytes >> 20,
                self.max_buffer_bytes >> 20,
                self.max_workgroup_invocations,
                self.max_storage_buffers_per_stage
            ),
            {
                let limit = self.max_storage_binding_bytes.min(self.max_buffer_bytes);
                use super::engine::Precision;
                let fit = |k, p| super::engine::max_particles(limit, k, p);
                format!(
                    "  the GPU engine's bindings hold up to {} particles at 32 slots, {} at 16 (f32){}; {} bytes a particle at 32 slots",
                    fit(32, Precision::F32),
                    fit(16, Precision::F32),
                    if self.shader_f64 {
                        format!(", {} (mixed) and {} (f64) at 32 slots", fit(32, Precision::Mixed), fit(32, Precision::F64))
                    } else {
                        String::new()
                    },
                    super::engine::bytes_per_particle(32, Precision::F32)
                )
            },
        ]
    }
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// A device and its queue, with the adapter's facts.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
}

fn instance() -> wgpu::Instance {
    // Honours WGPU_BACKEND and the WGPU_* instance flags.
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = backends();
    // wgpu checks every indirect dispatch's arguments with an extra compute pass of its
    // own; ours come from `decide`, bounded by the particle and cell counts checked at
    // start-up, and the check tripled the cost of a step on lavapipe. WGPU_VALIDATION_*
    // variables still override.
    if std::env::var_os("WGPU_VALIDATION_INDIRECT_CALL").is_none() {
        desc.flags.remove(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL);
    }
    wgpu::Instance::new(desc)
}

/// Vulkan, Metal and DX12 unless `WGPU_BACKEND` says otherwise (GL adapters lack the
/// storage-buffer counts and f64 the kernels use).
fn backends() -> wgpu::Backends {
    wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY)
}

/// Every adapter wgpu finds on those backends.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let inst = instance();
    pollster::block_on(inst.enumerate_adapters(backends())).iter().map(AdapterSummary::of).collect()
}

/// Pick an adapter: the named one, else the first hardware adapter, else (when allowed)
/// a software one. Vulkan is preferred among equals.
pub fn choose_adapter(choice: &AdapterChoice) -> Result<wgpu::Adapter, GpuError> {
    let inst = instance();
    let adapters = pollster::block_on(inst.enumerate_adapters(backends()));
    if adapters.is_empty() {
        return Err(GpuError(INSTALL_HINT.into()));
    }
    let name = choice.name.clone().or_else(|| std::env::var("WGPU_ADAPTER_NAME").ok());
    if let Some(n) = name {
        let lower = n.to_lowercase();
        return adapters.into_iter().find(|a| a.get_info().name.to_lowercase().contains(&lower)).ok_or_else(|| {
            GpuError(format!(
                "no adapter's name contains \"{n}\"; found: {}",
                list_adapters().iter().map(|a| a.name.clone()).collect::<Vec<_>>().join(", ")
            ))
        });
    }
    let rank = |a: &wgpu::Adapter| {
        let i = a.get_info();
        let kind = match i.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu | wgpu::DeviceType::Other => 2,
            wgpu::DeviceType::Cpu => 3,
        };
        (kind, (i.backend != wgpu::Backend::Vulkan) as u8)
    };
    let best = adapters.into_iter().min_by_key(rank).expect("non-empty");
    if best.get_info().device_type == wgpu::DeviceType::Cpu && !choice.allow_software {
        return Err(GpuError(format!(
            "only a software adapter was found ({}); it runs the GPU engine but more slowly than the CPU engine",
            best.get_info().name
        )));
    }
    Ok(best)
}

impl GpuContext {
    /// Create a device on the chosen adapter with the features and limits a run needs.
    /// `f64` asks for SHADER_F64.
    pub fn new(choice: &AdapterChoice, f64: bool) -> Result<GpuContext, GpuError> {
        Self::open(choose_adapter(choice)?, f64)
    }

    /// `new` on an adapter already chosen (`choose_adapter`, whose `AdapterSummary::of`
    /// says what it has).
    pub fn open(adapter: wgpu::Adapter, f64: bool) -> Result<GpuContext, GpuError> {
        let summary = AdapterSummary::of(&adapter);
        let mut features = wgpu::Features::empty();
        if f64 {
            if !summary.shader_f64 {
                return Err(GpuError(format!("{} has no SHADER_F64; use the f32 kernels", summary.name)));
            }
            features |= wgpu::Features::SHADER_F64;
        }
        if summary.timestamps {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        // The adapter's own limits: large beds need its full storage-binding size.
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("wetdem"),
            required_features: features,
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| GpuError(format!("cannot open a device on {}: {e}", summary.name)))?;
        Ok(GpuContext { device, queue, adapter: summary })
    }

    /// Use a device the caller made.
    pub fn from_parts(device: wgpu::Device, queue: wgpu::Queue, adapter: AdapterSummary) -> GpuContext {
        GpuContext { device, queue, adapter }
    }
}
