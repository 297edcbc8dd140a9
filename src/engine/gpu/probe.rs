//! Evaluate the WGSL force laws on a table of inputs (`shaders/laws_probe.wgsl`), so that
//! tests can hold them equal to `model::laws`.

use super::engine::{pack, unpack};
use super::{GpuContext, GpuError};
use wgpu::util::DeviceExt;

/// The f32 prelude, the laws' library and the probe kernel (static text: no templating).
pub const PROBE_SOURCE_F32: &str = concat!(
    include_str!("../../../shaders/position_f32.wgsl"),
    include_str!("../../../shaders/real_f32.wgsl"),
    crate::laws_source!(),
    include_str!("../../../shaders/drum.wgsl"),
    include_str!("../../../shaders/laws_probe.wgsl")
);
/// The same in f64.
pub const PROBE_SOURCE_F64: &str = concat!(
    include_str!("../../../shaders/position_f64.wgsl"),
    include_str!("../../../shaders/real_f64.wgsl"),
    crate::laws_source!(),
    include_str!("../../../shaders/drum.wgsl"),
    include_str!("../../../shaders/laws_probe.wgsl")
);

/// One set of inputs; layout of `Case` in laws_probe.wgsl (in the kernels' precision on
/// the device: round the inputs first to compare in f32).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ProbeCase {
    pub ri: [f64; 4],
    pub rj: [f64; 4],
    pub vi: [f64; 4],
    pub vj: [f64; 4],
    pub wi: [f64; 4],
    pub wj: [f64; 4],
    pub xi: [f64; 4],
    /// radius_i, radius_j, mass_i, mass_j
    pub a: [f64; 4],
    /// kn, kt, gamma_n, gamma_t
    pub b: [f64; 4],
    /// mu, dt, kappa, theta
    pub c: [f64; 4],
    /// vb, lambda_c, viscosity, delta0
    pub d: [f64; 4],
    /// the combined law's switches: bonded (1 or 0), the treatment (laws.wgsl's
    /// `VISCOUS_*`: 0 exponential, 1 explicit, 2 split), clamp_normal (1 or 0), the split
    /// update's counts `n_i + 8 n_j`
    pub flags: [f64; 4],
}

/// The laws' outputs; layout of `Result` in laws_probe.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ProbeResult {
    /// n, delta
    pub n: [f64; 4],
    /// ut, vn
    pub ut: [f64; 4],
    /// tangential force, normal contact force
    pub ft: [f64; 4],
    /// new spring, capillary force
    pub xi: [f64; 4],
    /// damping explicit, exponential, rupture distance, lambda
    pub e: [f64; 4],
    /// lubrication coefficient, bond volume (1 bond each end), (2 bonds each end), m_eff
    pub f: [f64; 4],
    /// `pair_force`: tangential force, normal force
    pub g: [f64; 4],
    /// `pair_force`: new spring, contact (1 or 0)
    pub h: [f64; 4],
    /// `pair_damping` (at half the case's dt, `split_mass` of its counts, its spring's
    /// force): tangential impulse, normal impulse
    pub i: [f64; 4],
    /// `split_mass`, unused
    pub j: [f64; 4],
}

/// A sphere in a drum for the facet search; layout of `DrumCase` in laws_probe.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct DrumCase {
    /// centre, radius
    pub x: [f64; 4],
    /// apothem, half chord, half length, facet angle
    pub shape: [f64; 4],
    /// the drum's phase, its cos and sin, unused
    pub phase: [f64; 4],
}

/// The walls found; layout of `DrumResult` in laws_probe.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct DrumResult {
    /// the walls' indices (-1: none)
    pub wall: [f64; 4],
    /// per wall: normal, gap
    pub n: [[f64; 4]; 4],
}

/// Run the probe kernel on `cases`, in f64 (the device needs SHADER_F64) or f32.
pub fn probe(ctx: &GpuContext, cases: &[ProbeCase], f64: bool) -> Result<Vec<ProbeResult>, GpuError> {
    let input = pack::<4>(bytemuck::cast_slice(cases), f64);
    let out = run_probe(ctx, f64, "probe", &[(0, input)], 1, cases.len(), std::mem::size_of::<ProbeResult>())?;
    Ok(bytemuck::pod_collect_to_vec(bytemuck::cast_slice::<[f64; 4], u8>(&out)))
}

/// Run the facet search of shaders/drum.wgsl on `cases`, all in a drum of `facets`
/// facets (the turn table's facet angles, as the engine writes them).
pub fn probe_drum(ctx: &GpuContext, cases: &[DrumCase], facets: u32, f64: bool) -> Result<Vec<DrumResult>, GpuError> {
    let angle = 2.0 * std::f64::consts::PI / facets as f64;
    let mut turn = vec![[0.0f64; 2]; super::engine::TURN_FACETS + facets as usize];
    for (k, t) in turn[super::engine::TURN_FACETS..].iter_mut().enumerate() {
        let a = (k as f64 + 0.5) * angle;
        *t = [a.cos(), a.sin()];
    }
    let inputs = [(2, pack(&turn, f64)), (3, pack::<4>(bytemuck::cast_slice(cases), f64))];
    let out = run_probe(ctx, f64, "probe_drum", &inputs, 4, cases.len(), std::mem::size_of::<DrumResult>())?;
    Ok(bytemuck::pod_collect_to_vec(bytemuck::cast_slice::<[f64; 4], u8>(&out)))
}

/// One dispatch of a probe entry point over `inputs` (binding, bytes), one invocation per
/// item, `item_bytes` of output an item in f64; returns the output binding's vec4s.
fn run_probe(
    ctx: &GpuContext,
    f64: bool,
    entry: &str,
    inputs: &[(u32, Vec<u8>)],
    output_binding: u32,
    items: usize,
    item_bytes: usize,
) -> Result<Vec<[f64; 4]>, GpuError> {
    let f64_bytes = items * item_bytes;
    let dev = &ctx.device;
    if f64 && !dev.features().contains(wgpu::Features::SHADER_F64) {
        return Err(GpuError(format!("the f64 laws need SHADER_F64, which this device of {} lacks", ctx.adapter.name)));
    }
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("laws_probe"),
        source: wgpu::ShaderSource::Wgsl(if f64 { PROBE_SOURCE_F64 } else { PROBE_SOURCE_F32 }.into()),
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    // Every field a vec4 of reals: the struct layouts are the same at either precision.
    let buffers: Vec<(u32, wgpu::Buffer)> = inputs
        .iter()
        .map(|(b, bytes)| {
            let usage = wgpu::BufferUsages::STORAGE;
            (
                *b,
                dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(entry),
                    contents: bytes,
                    usage,
                }),
            )
        })
        .collect();
    let size = (f64_bytes / if f64 { 1 } else { 2 }) as u64;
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
    let mut entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .map(|(b, buf)| wgpu::BindGroupEntry { binding: *b, resource: buf.as_entire_binding() })
        .collect();
    entries.push(wgpu::BindGroupEntry { binding: output_binding, resource: output.as_entire_binding() });
    let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(entry),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &entries,
    });
    let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(entry) });
    {
        let mut pass =
            enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(entry), timestamp_writes: None });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups((items as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    let slice = staging.slice(..);
    slice.map_async(wgpu::MapMode::Read, |r| r.expect("map results"));
    dev.poll(wgpu::PollType::wait_indefinitely()).expect("poll");
    let data = slice.get_mapped_range().expect("mapped results");
    Ok(unpack(&data, f64))
}
