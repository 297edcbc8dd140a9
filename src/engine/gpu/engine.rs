//! The GPU engine: the step of `shaders/step.wgsl` on a wgpu device, started from a CPU
//! engine's state (the bed is poured, settled and wetted by the same code as on the CPU).
//!
//! Data stays on the device; many steps go in one submission (the rebuild is decided on
//! the device and dispatched indirectly), and the host reads back a 64-byte control (16 u32)
//! block per submission, particle states only when asked.

use super::{GpuContext, GpuError};
use crate::engine::cpu::{CpuEngine, Instability};
use crate::engine::Stop;
use crate::model::drum::Drum;
use bytemuck::Pod;
use glam::DVec3;
use std::collections::BTreeMap;
use wgpu::util::DeviceExt;

/// The step kernels in f32: the prelude that makes `real` f32, the laws' library, the
/// phases (static text, no templating).
pub const STEP_SOURCE_F32: &str = concat!(
    include_str!("../../../shaders/real_f32.wgsl"),
    include_str!("../../../shaders/laws.wgsl"),
    include_str!("../../../shaders/drum.wgsl"),
    include_str!("../../../shaders/step.wgsl")
);
/// The same kernels in f64 (adapters with SHADER_F64).
pub const STEP_SOURCE_F64: &str = concat!(
    include_str!("../../../shaders/real_f64.wgsl"),
    include_str!("../../../shaders/laws.wgsl"),
    include_str!("../../../shaders/drum.wgsl"),
    include_str!("../../../shaders/step.wgsl")
);

/// Most steps recorded in one submission.
const STEPS_PER_SUBMIT: u64 = 200;
/// A wall spring's w when the entry is free (`NO_WALL` in step.wgsl).
const NO_WALL: f64 = -1.0;
/// A list slot's partner index, below its two flag bits (`JMASK` in step.wgsl).
const JMASK: u32 = 0x3fff_ffff;
/// Where the facets' angles start in the `turn` table (`TURN_FACETS` in drum.wgsl).
pub(super) const TURN_FACETS: usize = 256;

/// Device bytes a particle with `k` neighbour slots: 21 vec4s of reals (state, wall
/// springs, the re-sort's room), 7 u32s, and per slot two list entries, two springs
/// and a compacted bond (docs/gpu.md, Memory per particle).
pub fn bytes_per_particle(k: u32, f64: bool) -> u64 {
    let rs: u64 = if f64 { 8 } else { 4 };
    21 * 4 * rs + 28 + k as u64 * (12 + 8 * rs)
}

/// The largest binding's bytes a particle: one list's springs, or the re-sort's room
/// (10 vec4s) at few slots.
pub fn binding_bytes_per_particle(k: u32, f64: bool) -> u64 {
    let rs: u64 = if f64 { 8 } else { 4 };
    (4 * rs * k as u64).max(40 * rs)
}

/// The most particles an adapter's binding and buffer limits allow at `k` slots.
pub fn max_particles(limit_bytes: u64, k: u32, f64: bool) -> u64 {
    (limit_bytes / binding_bytes_per_particle(k, f64)).min(1 << 30)
}

/// How the engine is built: the knobs of the benchmark and the precision.
#[derive(Debug, Clone, Copy)]
pub struct GpuOptions {
    /// neighbour slots per particle (8 to 64)
    pub slots: u32,
    /// invocations a workgroup of the per-particle kernels (32 to 256, a power of two)
    pub workgroup: u32,
    /// the f64 kernels (the adapter needs SHADER_F64, requested by `GpuContext::new`)
    pub f64: bool,
    /// the liquid passes compiled in even for a dry bed (they then find nothing): only to
    /// measure what the WET = false specialisation saves
    pub all_passes: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions { slots: 32, workgroup: 64, f64: false, all_passes: false }
    }
}

/// The uniform block of step.wgsl, its reals in f64 here and in the kernels' precision
/// on the device (`bytes`).
#[derive(Clone, Copy, Debug, Default)]
struct Uniforms {
    gravity: [f64; 4],
    contact: [f64; 4],
    liquid: [f64; 4],
    misc: [f64; 4],
    drum: [f64; 4],
    drum2: [f64; 4],
    grid: [f64; 4],
    reach: [f64; 4],
    dims: [u32; 4],
}

impl Uniforms {
    /// The WGSL layout: eight vec4<real>, then vec4<u32>, the struct rounded up to its
    /// alignment (32 bytes in f64).
    fn bytes(&self, f64: bool) -> Vec<u8> {
        let reals = [self.gravity, self.contact, self.liquid, self.misc, self.drum, self.drum2, self.grid, self.reach];
        let mut b = pack(&reals, f64);
        b.extend_from_slice(bytemuck::cast_slice(&self.dims));
        b.resize(b.len().next_multiple_of(if f64 { 32 } else { 16 }), 0);
        b
    }
}

/// vec2s or vec4s as the kernels' reals: f64 as they are, or rounded to f32.
pub(super) fn pack<const N: usize>(v: &[[f64; N]], f64: bool) -> Vec<u8>
where
    [f64; N]: Pod,
    [f32; N]: Pod,
{
    if f64 {
        bytemuck::cast_slice(v).to_vec()
    } else {
        let f: Vec<[f32; N]> = v.iter().map(|a| a.map(|x| x as f32)).collect();
        bytemuck::cast_slice(&f).to_vec()
    }
}

/// The inverse of `pack`.
pub(super) fn unpack(bytes: &[u8], f64: bool) -> Vec<[f64; 4]> {
    if f64 {
        bytemuck::pod_collect_to_vec(bytes)
    } else {
        bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(bytes).iter().map(|a| a.map(|x| x as f64)).collect()
    }
}

struct Pipelines {
    kick_drift: wgpu::ComputePipeline,
    decide: wgpu::ComputePipeline,
    count_cells: wgpu::ComputePipeline,
    scan_cells: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    sort_cells: wgpu::ComputePipeline,
    permute: wgpu::ComputePipeline,
    permute_commit: wgpu::ComputePipeline,
    build: wgpu::ComputePipeline,
    commit: wgpu::ComputePipeline,
    bond_update: wgpu::ComputePipeline,
    forces: wgpu::ComputePipeline,
    kick: wgpu::ComputePipeline,
    compact_bonds: wgpu::ComputePipeline,
}

/// Buffers the host reads or writes after creation.
struct Buffers {
    params: wgpu::Buffer,
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    omg: wgpu::Buffer,
    ctrl: wgpu::Buffer,
    /// indirect dispatch sizes of the rebuild, written by `decide`
    args: wgpu::Buffer,
    /// where the control block is read back after each submission
    ctrl_staging: wgpu::Buffer,
    frc: wgpu::Buffer,
    trq: wgpu::Buffer,
    /// the bonds `compact_bonds` writes for the host
    bond_out: wgpu::Buffer,
    /// the drum's turn table (phases per submission, facet angles)
    turn: wgpu::Buffer,
    /// each particle's engine index at creation (the device re-sorts them)
    orig: wgpu::Buffer,
    /// steps of the current submission done (step.wgsl's `clock`)
    clock: wgpu::Buffer,
    /// the lists and the binning, read back by tests only
    nbr_count: wgpu::Buffer,
    nbr: wgpu::Buffer,
    cell_start: wgpu::Buffer,
    cell_items: wgpu::Buffer,
    /// buffers only the kernels touch, kept alive with the bind group
    _device_only: Vec<wgpu::Buffer>,
}

/// How a kernel's workgroups are counted: fixed, or from the indirect arguments.
#[derive(Debug, Clone, Copy)]
enum Dispatch {
    Groups(u32),
    Indirect(u64),
}

pub struct GpuEngine {
    pub ctx: GpuContext,
    pipes: Pipelines,
    bufs: Buffers,
    bind: wgpu::BindGroup,
    args_bind: wgpu::BindGroup,
    params: Uniforms,
    n: usize,
    k: u32,
    /// invocations a workgroup of the per-particle kernels
    wg: u32,
    wet: bool,
    /// the kernels' reals are f64
    f64: bool,
    /// the particles are re-sorted on the device (`reorder_every` > 0)
    reorder: bool,
    /// steps done (the CPU engine's count at creation plus ours)
    pub step: u64,
    dt: f64,
    /// the drum, for its phase at a step (None without one)
    drum: Option<Drum>,
    ids: Vec<u32>,
    /// list builds on the device
    pub builds: u64,
    /// re-sorts of the particles by cell on the device (every `reorder_every` builds)
    pub resorts: u64,
}

fn v4(v: DVec3, w: f64) -> [f64; 4] {
    [v.x, v.y, v.z, w]
}

fn xyz(a: [f64; 4]) -> DVec3 {
    DVec3::new(a[0], a[1], a[2])
}

impl GpuEngine {
    /// A device copy of `e`'s state, history included, in f32 with `k` neighbour slots
    /// per particle.
    pub fn new(ctx: GpuContext, e: &CpuEngine, k: u32) -> Result<GpuEngine, GpuError> {
        Self::with_options(ctx, e, &GpuOptions { slots: k, ..Default::default() })
    }

    /// `new` with every knob: slots, workgroup size, precision, the liquid passes. The
    /// device re-sorts the particles every `e.reorder_every` list builds (0 = never).
    pub fn with_options(ctx: GpuContext, e: &CpuEngine, opt: &GpuOptions) -> Result<GpuEngine, GpuError> {
        let (k, wg, f64) = (opt.slots, opt.workgroup, opt.f64);
        if !(8..=64).contains(&k) {
            return Err(GpuError(format!("neighbour slots per particle must be in 8..=64, got {k}")));
        }
        if !(32..=256).contains(&wg) || !wg.is_power_of_two() {
            return Err(GpuError(format!("workgroup size must be 32, 64, 128 or 256, got {wg}")));
        }
        if wg > ctx.adapter.max_workgroup_invocations {
            return Err(GpuError(format!(
                "{} allows {} invocations a workgroup, fewer than {wg}",
                ctx.adapter.name, ctx.adapter.max_workgroup_invocations
            )));
        }
        // Group 0's storage bindings (1-24) and group 1's two, in decide's and
        // compact_bonds' layouts.
        const STORAGE_BUFFERS: u32 = 26;
        if ctx.adapter.max_storage_buffers_per_stage < STORAGE_BUFFERS {
            return Err(GpuError(format!(
                "the GPU engine binds {STORAGE_BUFFERS} storage buffers in a compute stage; {} allows {}: \
                 use the CPU engine (--backend cpu)",
                ctx.adapter.name, ctx.adapter.max_storage_buffers_per_stage
            )));
        }
        if f64 && !ctx.device.features().contains(wgpu::Features::SHADER_F64) {
            return Err(GpuError(format!(
                "the f64 kernels need SHADER_F64: {} {} (use the f32 kernels, or create the context with f64 = true)",
                ctx.adapter.name,
                if ctx.adapter.shader_f64 { "has it but the device was created without it" } else { "has none" }
            )));
        }
        let dev = &ctx.device;
        let n = e.len();
        let prm = &e.params;
        let (mass, inv_mass, inv_inertia, wall_gn, wall_gt) = e.particle_constants();
        let (force, torque) = e.forces();
        let wet = opt.all_passes || e.p.wet.iter().filter(|&&w| w).count() >= 2;

        let drum = e.drum.as_ref();
        // The grid: the drum's bounding box (or the particles' with a margin).
        let rmax = e.p.radius.iter().cloned().fold(0.0, f64::max);
        let skin = e.skin();
        // Contact range plus skin (bonds beyond it are kept from the old rows).
        let cell = 2.0 * rmax + skin;
        let (lo, hi) = match drum {
            Some(d) => (
                DVec3::new(-0.5 * d.diameter, -0.5 * d.length, -0.5 * d.diameter),
                DVec3::new(0.5 * d.diameter, 0.5 * d.length, 0.5 * d.diameter),
            ),
            None => {
                let mut lo = DVec3::splat(f64::INFINITY);
                let mut hi = DVec3::splat(f64::NEG_INFINITY);
                for p in &e.p.pos {
                    lo = lo.min(*p);
                    hi = hi.max(*p);
                }
                (lo - DVec3::splat(4.0 * cell), hi + DVec3::splat(4.0 * cell))
            }
        };
        let dims = ((hi - lo) / cell).ceil().max(DVec3::ONE).as_uvec3();
        let ncell = dims.x * dims.y * dims.z;
        let params = Uniforms {
            gravity: v4(prm.gravity, 0.0),
            contact: [prm.kn, prm.kt, prm.gamma_n, prm.gamma_t],
            liquid: [prm.friction, prm.kappa, prm.theta, prm.viscosity],
            misc: [prm.delta0, prm.lambda_c, prm.dt, (0.25 * skin * skin)],
            drum: drum.map(|d| [d.apothem, d.half_chord, (0.5 * d.length), d.facet_angle]).unwrap_or_default(),
            drum2: drum
                .map(|d| [d.omega, d.phase(e.time), (d.omega * prm.dt), (0.25 * d.diameter * d.diameter)])
                .unwrap_or_default(),
            grid: v4(lo, cell),
            dims: [dims.x, dims.y, dims.z, n as u32],
            reach: [0.0, skin, 0.0, 0.0],
        };
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let init = |label: &str, bytes: &[u8]| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytes,
                usage: storage,
            })
        };
        let zeros = |label: &str, size: u64| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(16),
                usage: storage,
                mapped_at_creation: false,
            })
        };
        let pos: Vec<[f64; 4]> = (0..n).map(|i| v4(e.p.pos[i], e.p.radius[i])).collect();
        let vel: Vec<[f64; 4]> = (0..n).map(|i| v4(e.p.vel[i], inv_mass[i])).collect();
        let omg: Vec<[f64; 4]> = (0..n).map(|i| v4(e.p.omega[i], inv_inertia[i])).collect();
        let frc: Vec<[f64; 4]> = force.iter().map(|f| v4(*f, 0.0)).collect();
        let trq: Vec<[f64; 4]> = torque.iter().map(|f| v4(*f, 0.0)).collect();
        let props: Vec<[f64; 4]> = (0..n).map(|i| [mass[i], e.liquid[i], wall_gn[i], wall_gt[i]]).collect();
        // The CPU's history as the current rows (sorted by j); the first step rebuilds
        // and carries it over.
        let mut rows: Vec<BTreeMap<u32, ([f64; 4], u32)>> = vec![BTreeMap::new(); n];
        for (i, j, xi, vb, contact, bond) in e.pair_history() {
            let fl = contact as u32 | ((bond as u32) << 1);
            rows[i as usize].insert(j, (v4(xi, vb), fl));
            rows[j as usize].insert(i, (v4(-xi, vb), fl));
        }
        let ku = k as usize;
        let rs: u64 = if f64 { 8 } else { 4 };
        let limit = ctx.adapter.max_storage_binding_bytes.min(ctx.adapter.max_buffer_bytes);
        let fits = max_particles(limit, k, f64);
        if n as u64 > fits {
            let fewer = (8..k).rev().find(|&s| max_particles(limit, s, f64) >= n as u64);
            return Err(GpuError(format!(
                "{n} particles x {k} slots need {} MiB in one binding; {} allows {} MiB: {}run at most {fits} particles{}",
                (binding_bytes_per_particle(k, f64) * n as u64) >> 20,
                ctx.adapter.name,
                limit >> 20,
                fewer.map(|s| format!("lower numerics.gpu_slots to {s} or ")).unwrap_or_default(),
                if f64 { " (f64 kernels: f32 holds twice as many)" } else { "" }
            )));
        }
        // The CPU's rows as the current list; a slot is j with the flags in bits 30-31.
        let mut nbr = vec![0u32; n * ku];
        let mut hist = vec![[0f64; 4]; n * ku];
        let mut count = vec![0u32; n];
        for (i, row) in rows.iter().enumerate() {
            if row.len() > ku {
                return Err(GpuError(format!(
                    "particle {} has {} interacting neighbours, more than {k} slots",
                    e.p.id[i],
                    row.len()
                )));
            }
            for (q, (&j, &(h, f))) in row.iter().enumerate() {
                nbr[i * ku + q] = j | (f << 30);
                hist[i * ku + q] = h;
            }
            count[i] = row.len() as u32;
        }
        let mut wall = vec![[0.0, 0.0, 0.0, NO_WALL]; 4 * n];
        for i in 0..n {
            for (q, (id, xi)) in e.wall_springs(i).into_iter().enumerate().take(4) {
                wall[4 * i + q] = [xi.x, xi.y, xi.z, id as f64];
            }
        }
        let nbonds: Vec<u32> = e.nbonds.clone();
        let mut ctrl = vec![0u32; 16];
        ctrl[0] = 1; // rebuild at the first step
        ctrl[1] = u32::MAX;
        let b = |x: &[[f64; 4]]| pack(x, f64);
        let params_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: &params.bytes(f64),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let pos_b = init("pos", &b(&pos));
        let vel_b = init("vel", &b(&vel));
        let omg_b = init("omg", &b(&omg));
        let frc_b = init("frc", &b(&frc));
        let trq_b = init("trq", &b(&trq));
        let refp_b = init("refp", &b(&pos));
        let props_b = init("props", &b(&props));
        let ctrl_b = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ctrl"),
            contents: bytemuck::cast_slice(&ctrl),
            usage: storage,
        });
        let cell_count = zeros("cell_count", 4 * (ncell as u64 + 1));
        let cell_start = zeros("cell_start", 4 * (ncell as u64 + 1));
        let cell_items = zeros("cell_items", 4 * n as u64);
        let nbr_count_b = init("nbr_count", bytemuck::cast_slice(&count));
        let nbr_b = init("nbr", bytemuck::cast_slice(&nbr));
        let hist_b = init("hist", &b(&hist));
        let new_count_b = zeros("new_count", 4 * n as u64);
        let new_nbr_b = zeros("new_nbr", 4 * (n * ku) as u64);
        let new_hist_b = zeros("new_hist", 4 * rs * (n * ku) as u64);
        // The drum's turn table: the phases are written at each submission, the facets'
        // own angles (docs/model.md: facet k's centre at (k + 1/2) times the facet angle) once.
        let nf = drum.map(|d| d.facets as usize).unwrap_or(0);
        let mut turn = vec![[0.0f64; 2]; TURN_FACETS + nf];
        if let Some(d) = drum {
            for (k, t) in turn[TURN_FACETS..].iter_mut().enumerate() {
                let a = (k as f64 + 0.5) * d.facet_angle;
                *t = [a.cos(), a.sin()];
            }
        }
        let turn_b = init("turn", &pack(&turn, f64));
        let nbonds_b = init("nbonds", bytemuck::cast_slice(&nbonds));
        let wall_b = init("wall_hist", &b(&wall));
        // The re-sort's room: 10 vec4s a particle (step.wgsl's PERMUTED), two u32s, and
        // each particle's index at creation.
        let moved_b = zeros("moved", 10 * 4 * rs * n as u64);
        let moved_u_b = zeros("moved_u", 8 * n as u64);
        let identity: Vec<u32> = (0..n as u32).collect();
        let orig_b = init("orig", bytemuck::cast_slice(&identity));
        let clock_b = zeros("clock", 16);
        // Bindings 0..=24.
        let numbers: Vec<u32> = (0..25).collect();
        let entries: Vec<wgpu::BindGroupLayoutEntry> = numbers
            .iter()
            .map(|&binding| wgpu::BindGroupLayoutEntry {
                binding,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: if binding == 0 {
                        wgpu::BufferBindingType::Uniform
                    } else {
                        wgpu::BufferBindingType::Storage { read_only: binding == 18 }
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout =
            dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("step"), entries: &entries });
        let all = [
            &params_buf,
            &pos_b,
            &vel_b,
            &omg_b,
            &frc_b,
            &trq_b,
            &refp_b,
            &props_b,
            &ctrl_b,
            &cell_count,
            &cell_start,
            &cell_items,
            &nbr_count_b,
            &nbr_b,
            &hist_b,
            &new_count_b,
            &new_nbr_b,
            &new_hist_b,
            &turn_b,
            &moved_b,
            &nbonds_b,
            &wall_b,
            &moved_u_b,
            &orig_b,
            &clock_b,
        ];
        let bind_entries: Vec<wgpu::BindGroupEntry> = all
            .iter()
            .enumerate()
            .map(|(i, buf)| wgpu::BindGroupEntry { binding: numbers[i], resource: buf.as_entire_binding() })
            .collect();
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("step"),
            layout: &layout,
            entries: &bind_entries,
        });
        let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("step"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        // The indirect arguments, as storage for `decide` alone, and the compacted bonds
        // (group 1).
        let storage_entry = |binding: u32| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: false },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let args_layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("args"),
            entries: &[storage_entry(0), storage_entry(1)],
        });
        let bond_out = zeros("bond_out", 4 * (n * k as usize) as u64);
        let args = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("args"),
            size: 64,
            usage: wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        let args_bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("args"),
            layout: &args_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: args.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: bond_out.as_entire_binding() },
            ],
        });
        let decide_pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("decide"),
            bind_group_layouts: &[Some(&layout), Some(&args_layout)],
            immediate_size: 0,
        });
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("step"),
            source: wgpu::ShaderSource::Wgsl(if f64 { STEP_SOURCE_F64 } else { STEP_SOURCE_F32 }.into()),
        });
        let constants = [
            ("WET", wet as u32 as f64),
            ("DRUM", drum.is_some() as u32 as f64),
            ("K", k as f64),
            ("WG", wg as f64),
            ("CLAMP_NORMAL", prm.clamp_normal as u32 as f64),
            ("EXPONENTIAL", (prm.viscous == crate::model::laws::Viscous::Exponential) as u32 as f64),
            ("REORDER_EVERY", e.reorder_every.min(u32::MAX as u64) as f64),
        ];
        let make_with = |entry: &str, layout: &wgpu::PipelineLayout| {
            dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions { constants: &constants, ..Default::default() },
                cache: None,
            })
        };
        let make = |entry: &str| make_with(entry, &pl);
        let pipes = Pipelines {
            kick_drift: make("kick_drift"),
            decide: make_with("decide", &decide_pl),
            count_cells: make("count_cells"),
            scan_cells: make("scan_cells"),
            scatter: make("scatter"),
            sort_cells: make("sort_cells"),
            permute: make("permute"),
            permute_commit: make("permute_commit"),
            build: make("build"),
            commit: make("commit"),
            bond_update: make("bond_update"),
            forces: make("forces"),
            kick: make("kick"),
            compact_bonds: make_with("compact_bonds", &decide_pl),
        };
        let bufs = Buffers {
            params: params_buf,
            pos: pos_b,
            vel: vel_b,
            omg: omg_b,
            ctrl: ctrl_b,
            args,
            ctrl_staging: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ctrl_staging"),
                size: 64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            frc: frc_b,
            trq: trq_b,
            bond_out,
            turn: turn_b,
            orig: orig_b,
            clock: clock_b,
            nbr_count: nbr_count_b,
            nbr: nbr_b,
            cell_start,
            cell_items,
            _device_only: vec![
                moved_b,
                moved_u_b,
                new_count_b,
                new_nbr_b,
                new_hist_b,
                refp_b,
                props_b,
                cell_count,
                hist_b,
                nbonds_b,
                wall_b,
            ],
        };
        Ok(GpuEngine {
            ctx,
            pipes,
            bufs,
            bind,
            args_bind,
            params,
            n,
            k,
            wg,
            wet,
            f64,
            reorder: e.reorder_every > 0,
            step: e.step,
            dt: prm.dt,
            drum: drum.cloned(),
            ids: e.p.id.clone(),
            builds: 0,
            resorts: 0,
        })
    }

    /// Run `n` steps, in submissions of up to 200; stops at the end of the submission in
    /// which a particle went unstable.
    pub fn run(&mut self, steps: u64) -> Result<(), Stop> {
        let mut done = 0;
        while done < steps {
            let m = (steps - done).min(STEPS_PER_SUBMIT);
            // Phase at the submission's first step, exact from the step count (f64).
            self.upload_params(m);
            let mut enc =
                self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") });
            let groups = (self.n as u32).div_ceil(self.wg);
            {
                let mut pass = self.pass(&mut enc, "steps", None);
                let kernels = self.step_kernels();
                for _ in 0..m {
                    for &(_, pipe, d) in &kernels {
                        self.dispatch(&mut pass, pipe, d);
                    }
                }
                // The last step's second half kick (the others are fused into the next
                // step's kick_drift), so that states read back are at whole steps.
                self.dispatch(&mut pass, &self.pipes.kick, Dispatch::Groups(groups));
            }
            // The control block comes back in the same submission, into a staging buffer
            // kept for the purpose (no allocation or extra submit per 200 steps).
            enc.copy_buffer_to_buffer(&self.bufs.ctrl, 0, &self.bufs.ctrl_staging, 0, 64);
            self.ctx.queue.submit([enc.finish()]);
            let ctrl: Vec<u32> = {
                let slice = self.bufs.ctrl_staging.slice(..);
                slice.map_async(wgpu::MapMode::Read, |r| r.expect("map the control block"));
                self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("poll");
                let v = bytemuck::cast_slice(&slice.get_mapped_range().expect("mapped")).to_vec();
                self.bufs.ctrl_staging.unmap();
                v
            };
            if ctrl[2] != 0 {
                return Err(Stop::Capacity(format!(
                    "{} particles had more neighbours than the {} slots of the GPU lists near step {}: raise numerics.gpu_slots (at most 64)",
                    ctrl[2],
                    self.k,
                    self.step + m
                )));
            }
            self.builds = ctrl[13] as u64;
            self.resorts = ctrl[6] as u64;
            if ctrl[1] != u32::MAX {
                let i = (ctrl[1] >> 2) as usize;
                let reason = match ctrl[1] & 3 {
                    1 => "has a non-finite position or spin (NaN or infinity)".to_string(),
                    2 => "moved more than its radius in one step".to_string(),
                    _ => "left the drum".to_string(),
                };
                // The submission ran to its end; the step is that of its last.
                self.step += m;
                return Err(Stop::Unstable(Instability {
                    step: self.step,
                    time: self.step as f64 * self.dt,
                    particle: self.ids[self.order()[i] as usize],
                    reason,
                }));
            }
            self.step += m;
            done += m;
        }
        Ok(())
    }

    /// Before a submission of `m` steps: its step count zeroed, the parameters with the
    /// drum's phase at its first step (the drum's own `phase`, exact from the step count
    /// in f64, its starting angle included) and the turn table's (cos, sin) of the phase
    /// at each of its steps (step.wgsl's `turn`).
    fn upload_params(&mut self, m: u64) {
        self.upload_params_from(self.step as i64, m);
    }

    /// `upload_params` with the clock's zero at step `first` (not the current step).
    fn upload_params_from(&mut self, first: i64, m: u64) {
        if let Some(d) = &self.drum {
            self.params.drum2[1] = d.phase(first as f64 * self.dt);
            let turn: Vec<[f64; 2]> = (0..=m)
                .map(|s| {
                    let a = d.phase((first + s as i64) as f64 * self.dt);
                    [a.cos(), a.sin()]
                })
                .collect();
            self.ctx.queue.write_buffer(&self.bufs.turn, 0, &pack(&turn, self.f64));
        }
        self.ctx.queue.write_buffer(&self.bufs.params, 0, &self.params.bytes(self.f64));
        // The submission's step count starts at zero (step.wgsl's `clock`).
        self.ctx.queue.write_buffer(&self.bufs.clock, 0, bytemuck::bytes_of(&0u32));
    }

    /// A compute pass on `enc` with the engine's two bind groups set.
    fn pass<'e>(
        &self,
        enc: &'e mut wgpu::CommandEncoder,
        label: &str,
        timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
    ) -> wgpu::ComputePass<'e> {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes });
        pass.set_bind_group(0, &self.bind, &[]);
        pass.set_bind_group(1, &self.args_bind, &[]);
        pass
    }

    /// One kernel into `pass`, sized fixed or from the indirect arguments.
    fn dispatch(&self, pass: &mut wgpu::ComputePass, pipe: &wgpu::ComputePipeline, d: Dispatch) {
        pass.set_pipeline(pipe);
        match d {
            Dispatch::Groups(g) => pass.dispatch_workgroups(g, 1, 1),
            Dispatch::Indirect(offset) => pass.dispatch_workgroups_indirect(&self.bufs.args, offset),
        }
    }

    /// One step's kernels in order, with their dispatch sizes (the rebuild's decided on
    /// the device: zero workgroups unless `decide` said so). The second half kick is
    /// fused into the next step's `kick_drift`.
    fn step_kernels(&self) -> Vec<(&'static str, &wgpu::ComputePipeline, Dispatch)> {
        let g = Dispatch::Groups((self.n as u32).div_ceil(self.wg));
        let p = &self.pipes;
        let mut v = vec![
            ("kick_drift", &p.kick_drift, g),
            ("decide", &p.decide, Dispatch::Groups(1)),
            ("count_cells", &p.count_cells, Dispatch::Indirect(0)),
            ("scan_cells", &p.scan_cells, Dispatch::Indirect(24)),
            ("scatter", &p.scatter, Dispatch::Indirect(0)),
        ];
        if self.reorder {
            // Zero workgroups except at every REORDER_EVERY-th build.
            v.push(("sort_cells", &p.sort_cells, Dispatch::Indirect(48)));
            v.push(("permute", &p.permute, Dispatch::Indirect(36)));
            v.push(("permute_commit", &p.permute_commit, Dispatch::Indirect(36)));
        }
        v.push(("build", &p.build, Dispatch::Indirect(0)));
        v.push(("commit", &p.commit, Dispatch::Indirect(0)));
        if self.wet {
            v.push(("bond_update", &p.bond_update, g));
        }
        v.push(("forces", &p.forces, g));
        v
    }

    /// Run `steps` steps with every kernel in a compute pass of its own, timed by
    /// timestamp queries; returns the GPU seconds per kernel, summed over the steps, in
    /// step order. Separate passes cost more than `run`'s single one: the per-kernel
    /// split is what this is for, not the total. The state advances as in `run` (no
    /// stability checks are read back).
    pub fn profile(&mut self, steps: u64) -> Result<Vec<(&'static str, f64)>, GpuError> {
        if !self.ctx.device.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
            return Err(GpuError(format!("{} has no TIMESTAMP_QUERY", self.ctx.adapter.name)));
        }
        let dev = self.ctx.device.clone();
        let names: Vec<&'static str> = self.step_kernels().iter().map(|k| k.0).collect();
        let mut total = vec![0.0f64; names.len()];
        let per_batch = (2048 / (2 * names.len() as u64)).max(1);
        let queries = (2 * names.len() as u64 * per_batch) as u32;
        let set = dev.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("kernel times"),
            ty: wgpu::QueryType::Timestamp,
            count: queries,
        });
        let bytes = 8 * queries as u64;
        let resolve = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: bytes,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let period = self.ctx.queue.get_timestamp_period() as f64 * 1e-9;
        let mut done = 0;
        while done < steps {
            let m = (steps - done).min(per_batch);
            self.upload_params(m);
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("profile") });
            let kernels = self.step_kernels();
            let mut q = 0u32;
            for _ in 0..m {
                for &(name, pipe, d) in &kernels {
                    let stamps = wgpu::ComputePassTimestampWrites {
                        query_set: &set,
                        beginning_of_pass_write_index: Some(q),
                        end_of_pass_write_index: Some(q + 1),
                    };
                    q += 2;
                    let mut pass = self.pass(&mut enc, name, Some(stamps));
                    self.dispatch(&mut pass, pipe, d);
                }
            }
            {
                let mut pass = self.pass(&mut enc, "kick", None);
                self.dispatch(&mut pass, &self.pipes.kick, Dispatch::Groups((self.n as u32).div_ceil(self.wg)));
            }
            enc.resolve_query_set(&set, 0..q, &resolve, 0);
            self.ctx.queue.submit([enc.finish()]);
            let t: Vec<u64> = self.read(&resolve, 0, 8 * q as u64);
            for (k, pair) in t.chunks(2).enumerate() {
                total[k % names.len()] += pair[1].saturating_sub(pair[0]) as f64 * period;
            }
            self.step += m;
            done += m;
        }
        Ok(names.into_iter().zip(total).collect())
    }

    fn read<T: Pod>(&self, buf: &wgpu::Buffer, offset: u64, size: u64) -> Vec<T> {
        let dev = &self.ctx.device;
        let staging = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        enc.copy_buffer_to_buffer(buf, offset, &staging, 0, size);
        self.ctx.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        slice.map_async(wgpu::MapMode::Read, |r| r.expect("map readback"));
        dev.poll(wgpu::PollType::wait_indefinitely()).expect("poll");
        let data = slice.get_mapped_range().expect("mapped");
        bytemuck::cast_slice(&data).to_vec()
    }

    /// Positions, velocities and spins into `e`'s particle arrays (same order), and its
    /// step and time.
    pub fn download(&self, e: &mut CpuEngine) {
        let (p, v, w) =
            (self.read_vec4(&self.bufs.pos), self.read_vec4(&self.bufs.vel), self.read_vec4(&self.bufs.omg));
        for (i, &o) in self.order().iter().enumerate() {
            let o = o as usize;
            e.p.pos[o] = xyz(p[i]);
            e.p.vel[o] = xyz(v[i]);
            e.p.omega[o] = xyz(w[i]);
        }
        e.step = self.step;
        e.time = self.step as f64 * self.dt;
    }

    /// Bonds as pairs of particle ids (smaller first), sorted: read from the rows (each
    /// bond is held by both its ends; the smaller index reports it).
    pub fn bonds(&self) -> Vec<(u32, u32)> {
        // Compacted on the device: the host reads 8 bytes a bond, not the rows.
        self.ctx.queue.write_buffer(&self.bufs.ctrl, 16, bytemuck::bytes_of(&0u32));
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("bonds") });
        {
            let mut pass = self.pass(&mut enc, "bonds", None);
            self.dispatch(&mut pass, &self.pipes.compact_bonds, Dispatch::Groups((self.n as u32).div_ceil(self.wg)));
        }
        self.ctx.queue.submit([enc.finish()]);
        let count = self.read::<u32>(&self.bufs.ctrl, 16, 4)[0] as u64;
        let pairs: Vec<u32> = if count > 0 { self.read(&self.bufs.bond_out, 0, 8 * count) } else { Vec::new() };
        let order = self.order();
        let mut out: Vec<(u32, u32)> = pairs
            .chunks(2)
            .map(|p| {
                let (a, b) = (self.ids[order[p[0] as usize] as usize], self.ids[order[p[1] as usize] as usize]);
                (a.min(b), a.max(b))
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Forces and torques of the last force pass (engine order), for tests.
    pub fn forces(&self) -> (Vec<DVec3>, Vec<DVec3>) {
        let (f, t) = (self.read_vec4(&self.bufs.frc), self.read_vec4(&self.bufs.trq));
        let (mut fo, mut to) = (vec![DVec3::ZERO; self.n], vec![DVec3::ZERO; self.n]);
        for (i, &o) in self.order().iter().enumerate() {
            fo[o as usize] = xyz(f[i]);
            to[o as usize] = xyz(t[i]);
        }
        (fo, to)
    }

    /// For each device index, the engine index the particle had at creation (the
    /// device re-sorts the particles by cell every `reorder_every` list builds).
    fn order(&self) -> Vec<u32> {
        self.read(&self.bufs.orig, 0, 4 * self.n as u64)
    }

    /// The forces of the current state (for tests): a list build, the bond passes and the
    /// force pass, without a step (positions and velocities stay), so that they can be
    /// held to the CPU engine's forces of the same state (`CpuEngine::recompute_forces`).
    /// The tangential springs advance as in a step. Panics if a row overflowed.
    pub fn forces_now(&mut self) -> (Vec<DVec3>, Vec<DVec3>) {
        // `decide` counts the clock to 1 before the force pass: its phase is the current one.
        self.upload_params_from(self.step as i64 - 1, 1);
        self.ctx.queue.write_buffer(&self.bufs.ctrl, 0, bytemuck::bytes_of(&1u32));
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("forces") });
        {
            let mut pass = self.pass(&mut enc, "forces", None);
            // Every kernel of a step but the first, kick_drift.
            for (_, pipe, d) in self.step_kernels().into_iter().skip(1) {
                self.dispatch(&mut pass, pipe, d);
            }
        }
        self.ctx.queue.submit([enc.finish()]);
        self.builds += 1;
        let overflowed = self.read::<u32>(&self.bufs.ctrl, 8, 4)[0];
        assert_eq!(overflowed, 0, "{overflowed} rows overflowed the {} GPU slots", self.k);
        self.forces()
    }

    /// Every listed pair as particle ids (smaller first), sorted, with the number of rows
    /// that hold it (2: both ends; tests check the rows are symmetric).
    pub fn pairs(&self) -> Vec<((u32, u32), u32)> {
        let order = self.order();
        let count: Vec<u32> = self.read(&self.bufs.nbr_count, 0, 4 * self.n as u64);
        let rows: Vec<u32> = self.read(&self.bufs.nbr, 0, 4 * (self.n * self.k as usize) as u64);
        let id = |i: u32| self.ids[order[i as usize] as usize];
        let mut seen: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        for i in 0..self.n {
            for q in 0..count[i] as usize {
                let j = rows[i * self.k as usize + q] & JMASK;
                let (a, b) = (id(i as u32), id(j));
                *seen.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        seen.into_iter().collect()
    }

    /// The last build's binning (for tests): the cell grid's origin, cell size and
    /// dimensions, each cell's first item (one more entry: the end), and the items (the
    /// particles' device indices, by cell).
    pub fn cells(&self) -> (DVec3, f64, [u32; 3], Vec<u32>, Vec<u32>) {
        let d = self.params.dims;
        let ncell = (d[0] * d[1] * d[2]) as u64;
        let start: Vec<u32> = self.read(&self.bufs.cell_start, 0, 4 * (ncell + 1));
        let items: Vec<u32> = self.read(&self.bufs.cell_items, 0, 4 * self.n as u64);
        let g = self.params.grid;
        (DVec3::new(g[0], g[1], g[2]), g[3], [d[0], d[1], d[2]], start, items)
    }

    /// A per-particle vec4 array of reals, in f64 whatever the kernels' precision.
    fn read_vec4(&self, buf: &wgpu::Buffer) -> Vec<[f64; 4]> {
        let rs = if self.f64 { 8 } else { 4 };
        unpack(&self.read::<u8>(buf, 0, 4 * rs * self.n as u64), self.f64)
    }

    /// Whether the kernels run in f64.
    pub fn is_f64(&self) -> bool {
        self.f64
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figures docs/gpu.md gives (Memory per particle).
    #[test]
    fn memory_per_particle_is_what_the_docs_say() {
        assert_eq!(bytes_per_particle(32, false), 364 + 44 * 32);
        assert_eq!(bytes_per_particle(32, true), 700 + 76 * 32);
        // lavapipe's 128 MiB binding: 262 144 particles at 32 slots, 524 288 at 16,
        // 131 072 in f64 at 32.
        assert_eq!(max_particles(128 << 20, 32, false), 262_144);
        assert_eq!(max_particles(128 << 20, 16, false), 524_288);
        assert_eq!(max_particles(128 << 20, 32, true), 131_072);
        // At 8 slots the re-sort's room (160 B a particle) is the larger binding.
        assert_eq!(binding_bytes_per_particle(8, false), 160);
    }
}
