//! Evaluate the WGSL force laws on a table of inputs (`shaders/laws_probe.wgsl`), so that
//! tests can hold them equal to `physics`.

use super::GpuContext;
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

/// The laws' library followed by the probe kernel (static text: no templating).
pub const PROBE_SOURCE: &str =
    concat!(include_str!("../../shaders/laws.wgsl"), include_str!("../../shaders/laws_probe.wgsl"));

/// One set of inputs; layout of `Case` in laws_probe.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct ProbeCase {
    pub ri: [f32; 4],
    pub rj: [f32; 4],
    pub vi: [f32; 4],
    pub vj: [f32; 4],
    pub wi: [f32; 4],
    pub wj: [f32; 4],
    pub xi: [f32; 4],
    /// radius_i, radius_j, mass_i, mass_j
    pub a: [f32; 4],
    /// kn, kt, gamma_n, gamma_t
    pub b: [f32; 4],
    /// mu, dt, kappa, theta
    pub c: [f32; 4],
    /// vb, lambda_c, viscosity, delta0
    pub d: [f32; 4],
}

/// The laws' outputs; layout of `Result` in laws_probe.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct ProbeResult {
    /// n, delta
    pub n: [f32; 4],
    /// ut, vn
    pub ut: [f32; 4],
    /// tangential force, normal contact force
    pub ft: [f32; 4],
    /// new spring, capillary force
    pub xi: [f32; 4],
    /// damping explicit, exponential, rupture distance, lambda
    pub e: [f32; 4],
    /// lubrication coefficient, bond volume (1 bond each end), (2 bonds each end), m_eff
    pub f: [f32; 4],
}

/// Run the probe kernel on `cases`.
pub fn probe(ctx: &GpuContext, cases: &[ProbeCase]) -> Vec<ProbeResult> {
    let dev = &ctx.device;
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("laws_probe"),
        source: wgpu::ShaderSource::Wgsl(PROBE_SOURCE.into()),
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("laws_probe"),
        layout: None,
        module: &module,
        entry_point: Some("probe"),
        compilation_options: Default::default(),
        cache: None,
    });
    let input = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("cases"),
        contents: bytemuck::cast_slice(cases),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (cases.len() * std::mem::size_of::<ProbeResult>()) as u64;
    let output = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("results"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("staging"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("laws_probe"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("laws_probe") });
    {
        let mut pass =
            enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("laws_probe"), timestamp_writes: None });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups((cases.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    let slice = staging.slice(..);
    slice.map_async(wgpu::MapMode::Read, |r| r.expect("map results"));
    dev.poll(wgpu::PollType::wait_indefinitely()).expect("poll");
    let data = slice.get_mapped_range().expect("mapped results");
    bytemuck::cast_slice(&data).to_vec()
}
