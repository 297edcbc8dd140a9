//! Building the GPU engine from one CPU engine's state, or an ensemble from several
//! (their particles one after another), in the order a reader follows it: check the
//! options against the adapter, each member's uniform block, the initial rows (the CPU's
//! history as the current list), the buffers, the bind groups (by name, from `layout`),
//! the pipelines.

use super::engine::{
    max_particles, pack, GpuEngine, GpuOptions, Member, MemberShape, Precision, JMASK, MAX_SLOTS, NO_WALL, TURN_FACETS,
};
use super::layout::{self, Access, GROUP0, GROUP1};
use super::rows;
use super::{GpuContext, GpuError};
use crate::engine::cpu::CpuEngine;
use crate::model::drum::Drum;
use glam::DVec3;
use std::collections::BTreeMap;
use wgpu::util::DeviceExt;

/// A member's block of bindings.wgsl's `PM` (`Uniforms`), its reals in f64 here and in
/// the positions' precision (`preal`) on the device (`bytes`).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Uniforms {
    pub gravity: [f64; 4],
    pub law: layout::LawUniform<f64>,
    /// dt, half the skin squared, unused, unused
    pub step: [f64; 4],
    pub drum: [f64; 4],
    pub drum2: [f64; 4],
    pub grid: [f64; 4],
    pub reach: [f64; 4],
    pub dims: [u32; 4],
    /// the member's first particle, first cell, first row of `turn`, index
    pub ens: [u32; 4],
}

impl Uniforms {
    /// The WGSL layout: a vec4<preal>, the `LawUniform` (16 preal), five vec4<preal>,
    /// then two vec4<u32>, the struct rounded up to its alignment (32 bytes in f64): an
    /// element of `PM`.
    pub fn bytes(&self, f64: bool) -> Vec<u8> {
        let mut b = pack(&[self.gravity], f64);
        b.extend(self.law.bytes(f64));
        b.extend(pack(&[self.step, self.drum, self.drum2, self.grid, self.reach], f64));
        b.extend_from_slice(bytemuck::cast_slice(&self.dims));
        b.extend_from_slice(bytemuck::cast_slice(&self.ens));
        b.resize(b.len().next_multiple_of(if f64 { 32 } else { 16 }), 0);
        b
    }
}

pub(super) struct Pipelines {
    pub kick_drift: wgpu::ComputePipeline,
    pub decide: wgpu::ComputePipeline,
    /// `decide` for the steps that re-sort (RESORT = true)
    pub decide_resort: wgpu::ComputePipeline,
    pub count_cells: wgpu::ComputePipeline,
    pub scan_cells: wgpu::ComputePipeline,
    pub scatter: wgpu::ComputePipeline,
    pub sort_cells: wgpu::ComputePipeline,
    pub permute: wgpu::ComputePipeline,
    pub permute_commit: wgpu::ComputePipeline,
    pub build: wgpu::ComputePipeline,
    pub commit: wgpu::ComputePipeline,
    pub bond_update: wgpu::ComputePipeline,
    pub forces: wgpu::ComputePipeline,
    /// the split treatment's damping update: its first sweep, the sweeps from the first
    /// half of `damp_dv` and from the second (DAMP_FROM 0, 1, 2)
    pub damp: [wgpu::ComputePipeline; 3],
    pub kick: wgpu::ComputePipeline,
    pub compact_bonds: wgpu::ComputePipeline,
}

/// The device buffers by their WGSL names (`layout::GROUP0`, `GROUP1`), and the staging
/// buffer the control block comes back through.
pub(super) struct Buffers {
    pub named: BTreeMap<&'static str, wgpu::Buffer>,
    pub ctrl_staging: wgpu::Buffer,
}

impl Buffers {
    pub fn get(&self, name: &str) -> &wgpu::Buffer {
        self.named.get(name).unwrap_or_else(|| panic!("no buffer {name}"))
    }
}

/// The CPU engine's neighbour history as the device's current list, a member's rows one
/// after another (`rows::row_starts`): a slot is j with the CONTACT and BOND flags in bits
/// 30-31, its spring and bond liquid in `hist`.
struct Rows {
    count: Vec<u32>,
    nbr: Vec<u32>,
    hist: Vec<[f64; 4]>,
    /// the rolling torques, each seen from its row's particle
    roll: Vec<[f64; 4]>,
}

pub(super) fn v4(v: DVec3, w: f64) -> [f64; 4] {
    [v.x, v.y, v.z, w]
}

/// The options against what the engine supports and the adapter allows.
fn check_options(ctx: &GpuContext, opt: &GpuOptions) -> Result<(), GpuError> {
    let (k, wg) = (opt.slots, opt.workgroup);
    if !(8..=MAX_SLOTS).contains(&k) {
        return Err(GpuError(format!("a smallest particle's neighbour slots must be in 8..={MAX_SLOTS}, got {k}")));
    }
    if !(32..=256).contains(&wg) || !wg.is_power_of_two() {
        return Err(GpuError(format!("workgroup size must be 32, 64, 128 or 256, got {wg}")));
    }
    let a = &ctx.adapter;
    if wg > a.max_workgroup_invocations {
        return Err(GpuError(format!(
            "{} allows {} invocations a workgroup, fewer than {wg}",
            a.name, a.max_workgroup_invocations
        )));
    }
    // Group 0's storage bindings and group 1's, in decide's and compact_bonds' layouts.
    let storage = GROUP0.iter().chain(&GROUP1).filter(|b| b.1 != Access::Uniform).count() as u32;
    if a.max_storage_buffers_per_stage < storage {
        return Err(GpuError(format!(
            "the GPU engine binds {storage} storage buffers in a compute stage; {} allows {}: use the CPU engine (--backend cpu)",
            a.name, a.max_storage_buffers_per_stage
        )));
    }
    if opt.precision.positions_f64() && !ctx.device.features().contains(wgpu::Features::SHADER_F64) {
        return Err(GpuError(format!(
            "the {} kernels need SHADER_F64: {} {} (use the f32 kernels, or create the context with f64 = true)",
            opt.precision.name(),
            a.name,
            if a.shader_f64 { "has it but the device was created without it" } else { "has none" }
        )));
    }
    Ok(())
}

/// Whether the members' drum mesh fits the adapter's largest binding, in `turn` (its rows
/// after the members' turn rows) and in `member_of` (its bins after the n particles').
fn check_mesh(ctx: &GpuContext, members: &[Member], n: usize, p: Precision) -> Result<(), GpuError> {
    let Some(m) = members[0].drum.as_ref().and_then(|d| d.mesh.as_ref()) else { return Ok(()) };
    let limit = ctx.adapter.max_storage_binding_bytes.min(ctx.adapter.max_buffer_bytes);
    let (rows, bins) = super::engine::mesh_bytes(m, p);
    let need = (rows + (TURN_FACETS * members.len()) as u64 * 2 * p.sizes().1).max(4 * n as u64 + bins);
    if need <= limit {
        return Ok(());
    }
    Err(GpuError(format!(
        "the drum mesh {} ({} triangles, {} bin entries) needs {} MiB in one binding; {} allows {} MiB: \
         use a coarser mesh, or the CPU engine (--backend cpu)",
        m.source,
        m.tris.len(),
        m.bins.items.len(),
        need >> 20,
        ctx.adapter.name,
        limit >> 20
    )))
}

/// Whether `n` particles with `slots` list slots in all fit the adapter's largest binding
/// (the springs: 4 reals a slot; or the re-sort's room, 10 vec4s of positions a particle).
fn check_capacity(ctx: &GpuContext, n: usize, slots: u64, k: u32, p: Precision) -> Result<(), GpuError> {
    let limit = ctx.adapter.max_storage_binding_bytes.min(ctx.adapter.max_buffer_bytes);
    let (rs, ps) = p.sizes();
    let need = (4 * rs * slots).max(40 * ps * n as u64);
    if need <= limit {
        return Ok(());
    }
    let mean = slots as f64 / n as f64;
    let fits = max_particles(limit, mean.ceil() as u32, p);
    let fewer = (8..k).rev().find(|&s| need as f64 * s as f64 / k as f64 <= limit as f64);
    Err(GpuError(format!(
        "{n} particles with {mean:.1} list slots each on average need {} MiB in one binding; {} allows {} MiB: {}run at most {fits} particles{}",
        need >> 20,
        ctx.adapter.name,
        limit >> 20,
        fewer.map(|s| format!("lower numerics.gpu_slots to {s} or ")).unwrap_or_default(),
        if p == Precision::F64 { " (f64 kernels: f32 and mixed hold twice as many)" } else { "" }
    )))
}

/// The uniform block: the laws, the drum at the engine's time, the cell grid over the
/// drum's bounding box (or the particles' with a margin), cells of the contact range
/// plus the skin.
fn uniforms(e: &CpuEngine) -> Uniforms {
    let prm = &e.params;
    let rmax = e.p.radius.iter().cloned().fold(0.0, f64::max);
    let skin = e.skin();
    let cell = 2.0 * rmax + skin;
    let (lo, hi) = match &e.drum {
        Some(d) => {
            // The box the centres may not leave (a mesh's may be off centre in y).
            let (r2, h) = d.escape_limits();
            let half = DVec3::new(r2.sqrt(), h, r2.sqrt());
            (-half, half)
        }
        None => {
            let lo = e.p.pos.iter().fold(DVec3::splat(f64::INFINITY), |a, p| a.min(*p));
            let hi = e.p.pos.iter().fold(DVec3::splat(f64::NEG_INFINITY), |a, p| a.max(*p));
            (lo - DVec3::splat(4.0 * cell), hi + DVec3::splat(4.0 * cell))
        }
    };
    let dims = ((hi - lo) / cell).ceil().max(DVec3::ONE).as_uvec3();
    let drum = e.drum.as_ref();
    Uniforms {
        gravity: v4(prm.gravity, 0.0),
        law: layout::LawUniform::of(prm),
        step: [prm.dt, (0.25 * skin * skin), 0.0, 0.0],
        drum: drum.map(|d| [d.apothem, d.half_chord, d.escape_limits().1, d.facet_angle]).unwrap_or_default(),
        drum2: drum.map(|d| [d.omega, d.phase(e.time), (d.omega * prm.dt), d.escape_limits().0]).unwrap_or_default(),
        grid: v4(lo, cell),
        dims: [dims.x, dims.y, dims.z, e.len() as u32],
        reach: [0.0, skin, 0.0, 0.0],
        ens: [0; 4],
    }
}

/// Cells of a member's grid.
fn cells(u: &Uniforms) -> u32 {
    u.dims[0] * u.dims[1] * u.dims[2]
}

/// One member's rows in the layout of `starts` (its rows' first slots relative to the
/// member's, and the end), its partners `first` on.
fn member_rows(e: &CpuEngine, starts: &[u32], first: u32) -> Result<Rows, GpuError> {
    let n = e.len();
    // Per particle, by partner: its spring and bond liquid, its rolling torque, its flags.
    type Slot = ([f64; 4], [f64; 4], u32);
    let mut rows: Vec<BTreeMap<u32, Slot>> = vec![BTreeMap::new(); n];
    for ((i, j, xi, vb, contact, bond), m) in e.pair_history().into_iter().zip(e.pair_rolls()) {
        let fl = contact as u32 | ((bond as u32) << 1);
        rows[i as usize].insert(j, (v4(xi, vb), v4(m, 0.0), fl));
        rows[j as usize].insert(i, (v4(-xi, vb), v4(-m, 0.0), fl));
    }
    let slots = starts[n] as usize;
    let mut out =
        Rows { count: vec![0; n], nbr: vec![0; slots], hist: vec![[0.0; 4]; slots], roll: vec![[0.0; 4]; slots] };
    for (i, row) in rows.iter().enumerate() {
        let (base, width) = (starts[i] as usize, (starts[i + 1] - starts[i]) as usize);
        if row.len() > width {
            let id = e.p.id[i];
            return Err(GpuError(format!(
                "particle {id} has {} interacting neighbours, more than its row's {width} slots (raise numerics.gpu_slots)",
                row.len()
            )));
        }
        for (q, (&j, &(h, m, f))) in row.iter().enumerate() {
            debug_assert!(first + j <= JMASK);
            out.nbr[base + q] = (first + j) | (f << 30);
            out.hist[base + q] = h;
            out.roll[base + q] = m;
        }
        out.count[i] = row.len() as u32;
    }
    Ok(out)
}

/// The drums' turn table, `stride` rows a member: the phases are written at each
/// submission, the facets' own angles (docs/model.md: facet k's centre at (k + 1/2)
/// times the facet angle) once, from row TURN_FACETS of the member's.
fn turn_table(drums: &[Option<&Drum>], stride: usize) -> Vec<[f64; 2]> {
    let mut turn = vec![[0.0f64; 2]; stride * drums.len()];
    for (m, drum) in drums.iter().enumerate() {
        if let Some(d) = drum {
            let rows = &mut turn[m * stride + TURN_FACETS..][..d.facets as usize];
            for (k, t) in rows.iter_mut().enumerate() {
                let a = (k as f64 + 0.5) * d.facet_angle;
                *t = [a.cos(), a.sin()];
            }
        }
    }
    turn
}

/// The members' mesh (one for all: `check_members`) as shaders/mesh.wgsl reads it: two
/// header rows (the bins' corner and cell; their dims and where the items start in
/// `mesh_bins`), then four a triangle (corner and patch, two edges, normal and span); none without
/// a mesh.
fn mesh_rows(members: &[Member]) -> Vec<[f64; 4]> {
    let Some(m) = members[0].drum.as_ref().and_then(|d| d.mesh.as_ref()) else { return Vec::new() };
    let b = &m.bins;
    let mut rows = vec![v4(b.lo, b.cell), [b.dims[0] as f64, b.dims[1] as f64, b.dims[2] as f64, b.start.len() as f64]];
    for (t, p) in m.tris.iter().zip(&m.patch) {
        rows.extend([v4(t.a, *p as f64), v4(t.e1, 0.0), v4(t.e2, 0.0), v4(t.n, t.span)]);
    }
    rows
}

/// The mesh's bins: each cell's first item, then the items.
fn mesh_bins(members: &[Member]) -> Vec<u32> {
    let Some(m) = members[0].drum.as_ref().and_then(|d| d.mesh.as_ref()) else { return Vec::new() };
    [m.bins.start.as_slice(), m.bins.items.as_slice()].concat()
}

/// Rows of `turn` a member: the steps of a submission, then the facets of the drum with
/// the most.
/// The re-sort's vec4s a particle (bindings.wgsl's PERMUTED).
fn permuted(rolls: bool) -> usize {
    if rolls {
        14
    } else {
        10
    }
}

fn turn_stride(members: &[Member]) -> usize {
    TURN_FACETS + members.iter().filter_map(|m| m.drum.as_ref()).map(|d| d.facets as usize).max().unwrap_or(0)
}

/// Every buffer of the bind groups, by its WGSL name, sized for `members` (their
/// particles one after another) and zeroed but for what the members' shapes fix: their
/// parameters, `member_of`, the facets' rows of the turn table, the control block. Each
/// member's state then comes from `GpuEngine::set_member`. Longer than the rest: it is
/// the one table of the device's buffers, kept whole to be read as one.
fn create_buffers(ctx: &GpuContext, members: &[Member], p: Precision, turn_stride: usize) -> Buffers {
    let dev = &ctx.device;
    let n: usize = members.iter().map(|m| m.n).sum();
    let rolls = members[0].models[4] != 0;
    let pf64 = p.positions_f64();
    let ((rs, ps), slots) = (p.sizes(), members.iter().map(|m| m.slots() as u64).sum::<u64>());
    let ncell: u64 = members.iter().map(|m| cells(&m.params) as u64).sum();
    let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
    let init = |label: &str, contents: &[u8]| {
        dev.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage: storage })
    };
    let zeros = |label: &str, size: u64| {
        let size = size.max(16);
        dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: storage,
            mapped_at_creation: false,
        })
    };
    let member_of: Vec<u32> = members.iter().enumerate().flat_map(|(m, mb)| vec![m as u32; mb.n]).collect();
    let mut ctrl = vec![0u32; layout::ctrl::WORDS];
    ctrl[layout::ctrl::UNSTABLE] = u32::MAX;
    let uniform = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
    let uniform_init = |label: &str, contents: &[u8]| {
        dev.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage: uniform })
    };
    let drums: Vec<Option<&Drum>> = members.iter().map(|m| m.drum.as_ref()).collect();
    let mut turn = turn_table(&drums, turn_stride);
    // A drum's mesh after the members' turn rows (two vec2s a vec4 row), its bins after
    // the particles' members.
    let ensemble = [n as u32, ncell as u32, members.len() as u32, turn.len() as u32];
    turn.extend(mesh_rows(members).iter().flat_map(|r| [[r[0], r[1]], [r[2], r[3]]]));
    let member_of: Vec<u32> = [member_of, mesh_bins(members)].concat();
    let stride = members[0].params.bytes(pf64).len();
    let clock_bytes = 4 * (layout::CLOCK_DUE + 2 * (TURN_FACETS + 1)) as u64;
    let vec4s = |label: &str, count: usize, size: u64| zeros(label, 4 * size * count as u64);
    let named: BTreeMap<&'static str, wgpu::Buffer> = [
        ("PM", uniform_init("PM", &vec![0u8; stride * layout::MEMBERS_MAX])),
        ("E", uniform_init("E", bytemuck::cast_slice(&ensemble))),
        ("member_of", init("member_of", bytemuck::cast_slice(&member_of))),
        ("pos", vec4s("pos", n, ps)),
        ("vel", vec4s("vel", n, rs)),
        ("omg", vec4s("omg", n, rs)),
        ("frc", vec4s("frc", n, rs)),
        ("trq", vec4s("trq", n, rs)),
        ("refp", vec4s("refp", n, ps)),
        ("props", vec4s("props", n, rs)),
        ("ctrl", init("ctrl", bytemuck::cast_slice(&ctrl))),
        ("cell_count", zeros("cell_count", 4 * (ncell + 1))),
        ("cell_start", zeros("cell_start", 4 * (ncell + 1))),
        ("cell_items", zeros("cell_items", 4 * n as u64)),
        ("nbr_count", zeros("nbr_count", 4 * n as u64)),
        ("nbr", zeros("nbr", 4 * slots)),
        ("hist", zeros("hist", 4 * rs * slots)),
        // The rolling torques' room only under a rolling law (a vec4 to bind otherwise).
        ("roll", zeros("roll", 4 * rs * if rolls { slots } else { 1 })),
        ("new_roll", zeros("new_roll", 4 * rs * if rolls { slots } else { 1 })),
        ("wall_roll", vec4s("wall_roll", if rolls { 4 * n } else { 1 }, rs)),
        ("new_count", zeros("new_count", 4 * n as u64)),
        ("new_nbr", zeros("new_nbr", 4 * slots)),
        ("new_hist", zeros("new_hist", 4 * rs * slots)),
        ("turn", init("turn", &pack(&turn, pf64))),
        // The re-sort's room: 10 vec4s a particle (bindings.wgsl's PERMUTED; 14 under a
        // rolling law), two u32s,
        // and each particle's index at creation.
        ("moved", vec4s("moved", permuted(rolls) * n, ps)),
        ("nbonds", zeros("nbonds", 4 * n as u64)),
        ("wall_hist", vec4s("wall_hist", 4 * n, rs)),
        ("moved_u", zeros("moved_u", 8 * n as u64)),
        ("orig", zeros("orig", 4 * n as u64)),
        ("clock", zeros("clock", clock_bytes)),
        ("args", {
            let usage = wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::STORAGE;
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("args"),
                size: layout::args::BYTES,
                usage,
                mapped_at_creation: false,
            })
        }),
        ("bond_out", zeros("bond_out", 4 * slots)),
        ("damp_dv", vec4s("damp_dv", 4 * n, rs)),
        ("row_start", zeros("row_start", 4 * (n as u64 + 1))),
    ]
    .into_iter()
    .collect();
    let ctrl_staging = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("ctrl_staging"),
        size: layout::ctrl::BYTES,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    Buffers { named, ctrl_staging }
}

/// A bind group layout and its bind group over `table`'s buffers, binding numbers in
/// table order.
fn bind_group(
    dev: &wgpu::Device,
    label: &str,
    table: &[(&str, Access)],
    bufs: &Buffers,
) -> (wgpu::BindGroupLayout, wgpu::BindGroup) {
    let entries: Vec<wgpu::BindGroupLayoutEntry> = table
        .iter()
        .enumerate()
        .map(|(b, (_, access))| wgpu::BindGroupLayoutEntry {
            binding: b as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match access {
                    Access::Uniform => wgpu::BufferBindingType::Uniform,
                    a => wgpu::BufferBindingType::Storage { read_only: *a == Access::ReadOnly },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect();
    let layout =
        dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries: &entries });
    let entries: Vec<wgpu::BindGroupEntry> = table
        .iter()
        .enumerate()
        .map(|(b, (name, _))| wgpu::BindGroupEntry { binding: b as u32, resource: bufs.get(name).as_entire_binding() })
        .collect();
    let bind =
        dev.create_bind_group(&wgpu::BindGroupDescriptor { label: Some(label), layout: &layout, entries: &entries });
    (layout, bind)
}

/// Every phase's pipeline, specialised by the override constants; `decide` and
/// `compact_bonds` also see group 1.
fn pipelines(
    ctx: &GpuContext,
    e: &Member,
    opt: &GpuOptions,
    wet: bool,
    step: &wgpu::BindGroupLayout,
    args: &wgpu::BindGroupLayout,
) -> Pipelines {
    let dev = &ctx.device;
    let pl = |groups: &[Option<&wgpu::BindGroupLayout>]| {
        dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("step"),
            bind_group_layouts: groups,
            immediate_size: 0,
        })
    };
    let (one, two) = (pl(&[Some(step)]), pl(&[Some(step), Some(args)]));
    let source = match opt.precision {
        Precision::F32 => layout::STEP_SOURCE_F32,
        Precision::Mixed => layout::STEP_SOURCE_MIXED,
        Precision::F64 => layout::STEP_SOURCE_F64,
    };
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("step"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let sweeps = if e.viscous == crate::model::laws::Viscous::Split { e.damping_sweeps.max(1) } else { 1 };
    let constants = |resort: bool, from: u32| {
        [
            ("WET", wet as u32 as f64),
            ("DRUM", e.drum.is_some() as u32 as f64),
            ("MESH", e.drum.as_ref().is_some_and(|d| d.mesh.is_some()) as u32 as f64),
            ("WG", opt.workgroup as f64),
            ("CLAMP_NORMAL", e.clamp_normal as u32 as f64),
            ("VISCOUS", layout::viscous_tag(e.viscous) as f64),
            ("NORMAL", e.models[0] as f64),
            ("DAMPING", e.models[1] as f64),
            ("TANGENTIAL", e.models[2] as f64),
            ("CAPILLARY", e.models[3] as f64),
            ("ROLLING", e.models[4] as f64),
            ("PERMUTED", permuted(e.models[4] != 0) as f64),
            ("RESORT", resort as u32 as f64),
            ("SWEEPS", sweeps as f64),
            ("DAMP_FROM", from as f64),
        ]
    };
    // RESORT is read by `decide` alone (its re-sort steps' variant), DAMP_FROM by `damp`.
    let specialised_with = |entry: &str, layout: &wgpu::PipelineLayout, resort: bool, from: u32| {
        dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(layout),
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants(resort, from),
                ..Default::default()
            },
            cache: None,
        })
    };
    let specialised =
        |entry: &str, layout: &wgpu::PipelineLayout, resort: bool| specialised_with(entry, layout, resort, 0);
    let make_with = |entry: &str, layout: &wgpu::PipelineLayout| specialised(entry, layout, false);
    let make = |entry: &str| make_with(entry, &one);
    Pipelines {
        kick_drift: make("kick_drift"),
        decide: make_with("decide", &two),
        decide_resort: specialised("decide", &two, true),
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
        damp: [0, 1, 2].map(|from| specialised_with("damp", &one, false, from)),
        kick: make("kick"),
        compact_bonds: make_with("compact_bonds", &two),
    }
}

impl GpuEngine {
    /// A device copy of `e`'s state, history included, in f32 with `k` neighbour slots
    /// per particle.
    pub fn new(ctx: GpuContext, e: &CpuEngine, k: u32) -> Result<GpuEngine, GpuError> {
        Self::with_options(ctx, e, &GpuOptions { slots: k, ..Default::default() })
    }

    /// `new` with every knob: slots, workgroup size, precision, the liquid passes. The
    /// device re-sorts the particles every `reorder_steps` steps of `e`'s configuration
    /// (0 = never), with a build, as the CPU engine.
    pub fn with_options(ctx: GpuContext, e: &CpuEngine, opt: &GpuOptions) -> Result<GpuEngine, GpuError> {
        Self::ensemble(ctx, &[e], opt)
    }

    /// An ensemble: the independent scenes `members` in one engine, stepped together
    /// (each kernel dispatched once a step over all of them), each as it would step alone
    /// (its own parameters, drum, cells, list decisions and re-sort schedule). They must
    /// agree in what the kernels are specialised for (a drum or none, the viscous
    /// treatment, the normal clamp); the liquid passes run if any member is wet.
    pub fn ensemble(ctx: GpuContext, members: &[&CpuEngine], opt: &GpuOptions) -> Result<GpuEngine, GpuError> {
        let wet = members.iter().any(|e| e.p.wet.iter().filter(|&&w| w).count() >= 2);
        let opt = GpuOptions { all_passes: opt.all_passes || wet, ..*opt };
        let mut g = Self::allocate(ctx, members.iter().map(|e| Self::shape(e)).collect(), &opt)?;
        for (k, e) in members.iter().enumerate() {
            g.set_member(k, e)?;
        }
        Ok(g)
    }

    /// What an ensemble's buffers are sized by for the scene of `e` (its particles, its
    /// grid, its drum), for `allocate`; its state comes with `set_member`.
    pub fn shape(e: &CpuEngine) -> MemberShape {
        MemberShape(Member {
            first: 0,
            n: e.len(),
            params: uniforms(e),
            reorder_steps: e.config().reorder_steps,
            step: e.step,
            dt: e.params.dt,
            drum: e.drum.clone(),
            ids: e.p.id.clone(),
            radii: e.p.radius.clone(),
            row_starts: Vec::new(),
            builds: 0,
            resorts: 0,
            viscous: e.params.viscous,
            damping_sweeps: e.params.damping_sweeps,
            clamp_normal: e.params.clamp_normal,
            models: layout::model_tags(&e.params),
            active: true,
        })
    }

    /// An ensemble's engine for these members' shapes, its particle states zeroed until
    /// `set_member` gives each its own. The liquid passes are compiled in when
    /// `opt.all_passes` says so (members wetted later need them).
    pub fn allocate(ctx: GpuContext, shapes: Vec<MemberShape>, opt: &GpuOptions) -> Result<GpuEngine, GpuError> {
        check_options(&ctx, opt)?;
        let mut members: Vec<Member> = shapes.into_iter().map(|s| s.0).collect();
        check_members(&members)?;
        let n: usize = members.iter().map(|m| m.n).sum();
        let stride = turn_stride(&members);
        let (mut first, mut first_cell, mut first_slot) = (0, 0, 0u64);
        for (m, mb) in members.iter_mut().enumerate() {
            mb.first = first;
            mb.params.ens = [first as u32, first_cell, (m * stride) as u32, m as u32];
            // Its rows' region: the sum of its widths, whatever order its particles take.
            let widths = rows::row_widths(&mb.radii, mb.params.reach[1], opt.slots);
            mb.row_starts = rows::row_starts(&widths, first_slot as u32);
            first += mb.n;
            first_cell += cells(&mb.params);
            first_slot += widths.iter().map(|&w| w as u64).sum::<u64>();
            if first_slot > JMASK as u64 {
                return Err(GpuError(format!("{first_slot} list slots are more than the lists can index")));
            }
        }
        check_capacity(&ctx, n, first_slot, opt.slots, opt.precision)?;
        check_mesh(&ctx, &members, n, opt.precision)?;
        let bufs = create_buffers(&ctx, &members, opt.precision, stride);
        let (step_layout, bind) = bind_group(&ctx.device, "step", &GROUP0, &bufs);
        let (args_layout, args_bind) = bind_group(&ctx.device, "args", &GROUP1, &bufs);
        let pipes = pipelines(&ctx, &members[0], opt, opt.all_passes, &step_layout, &args_layout);
        let m0 = &members[0];
        let damping_sweeps =
            if m0.viscous == crate::model::laws::Viscous::Split { m0.damping_sweeps.max(1) } else { 0 };
        Ok(GpuEngine {
            ctx,
            pipes,
            bufs,
            bind,
            args_bind,
            members,
            turn_stride: stride,
            n,
            k: opt.slots,
            wg: opt.workgroup,
            wet: opt.all_passes,
            damping_sweeps,
            precision: opt.precision,
            unstable_member: None,
        })
    }

    /// Member `k`'s state from its CPU engine `e` (the scene it was shaped from, or the
    /// same scene later: after wetting): particles, springs, bonds and lists, its step;
    /// its cell grid and place stay. It rebuilds its lists at the next step.
    pub fn set_member(&mut self, k: usize, e: &CpuEngine) -> Result<(), GpuError> {
        let mb = &self.members[k];
        if e.len() != mb.n {
            return Err(GpuError(format!("member {k} holds {} particles, the engine given {}", mb.n, e.len())));
        }
        let (first, n) = (mb.first, mb.n);
        let (f64, pf64) = (self.precision.reals_f64(), self.precision.positions_f64());
        let (mass, inv_mass, inv_inertia, wall) = e.particle_constants();
        let (force, torque) = e.forces();
        let pos: Vec<[f64; 4]> = (0..n).map(|i| v4(e.p.pos[i], e.p.radius[i])).collect();
        let vel: Vec<[f64; 4]> = (0..n).map(|i| v4(e.p.vel[i], inv_mass[i])).collect();
        let omg: Vec<[f64; 4]> = (0..n).map(|i| v4(e.p.omega[i], inv_inertia[i])).collect();
        let props: Vec<[f64; 4]> = (0..n).map(|i| [mass[i], e.liquid[i], wall[i].gn, wall[i].gt]).collect();
        let mut wall = vec![[0.0, 0.0, 0.0, NO_WALL]; 4 * n];
        for i in 0..n {
            for (q, (id, xi)) in e.wall_springs(i).into_iter().enumerate().take(4) {
                wall[4 * i + q] = [xi.x, xi.y, xi.z, id as f64];
            }
        }
        // The rows by this engine's order of the particles (their indices at creation on the
        // device); the member's region stays (the same radii sum to the same widths).
        let region = self.members[k].row_starts[0];
        let widths = rows::row_widths(&e.p.radius, self.members[k].params.reach[1], self.k);
        let starts = rows::row_starts(&widths, 0);
        if starts[n] != self.members[k].slots() {
            return Err(GpuError(format!("member {k}'s particles are not those it was shaped from (other radii)")));
        }
        let rows = member_rows(e, &starts, first as u32)?;
        let absolute: Vec<u32> = starts.iter().map(|s| s + region).collect();
        self.ctx.queue.write_buffer(self.bufs.get("row_start"), 4 * first as u64, bytemuck::cast_slice(&absolute));
        self.members[k].row_starts = absolute;
        let v4s = |v: &[DVec3]| v.iter().map(|f| v4(*f, 0.0)).collect::<Vec<_>>();
        let identity: Vec<u32> = (first as u32..(first + n) as u32).collect();
        if self.rolls() {
            let mut wall_roll = vec![[0.0; 4]; 4 * n];
            for i in 0..n {
                for (q, m) in e.wall_rolls(i).into_iter().enumerate().take(4) {
                    wall_roll[4 * i + q] = v4(m, 0.0);
                }
            }
            self.put_state(k, "roll", &pack(&rows.roll, f64))?;
            self.put_state(k, "wall_roll", &pack(&wall_roll, f64))?;
        }
        for (name, bytes) in [
            ("pos", pack(&pos, pf64)),
            ("refp", pack(&pos, pf64)),
            ("vel", pack(&vel, f64)),
            ("omg", pack(&omg, f64)),
            ("frc", pack(&v4s(force), f64)),
            ("trq", pack(&v4s(torque), f64)),
            ("props", pack(&props, f64)),
            ("wall_hist", pack(&wall, f64)),
            ("nbr_count", bytemuck::cast_slice(&rows.count).to_vec()),
            ("nbr", bytemuck::cast_slice(&rows.nbr).to_vec()),
            ("hist", pack(&rows.hist, f64)),
            ("nbonds", bytemuck::cast_slice(&e.nbonds).to_vec()),
            ("orig", bytemuck::cast_slice(&identity).to_vec()),
        ] {
            self.put_state(k, name, &bytes)?;
        }
        // Rebuild at the next step; its counts start again.
        let words = layout::ctrl::offset(layout::ctrl::member(k));
        self.ctx.queue.write_buffer(self.bufs.get("ctrl"), words, bytemuck::cast_slice(&[1u32, 0, 0, 0]));
        let mut shape = Self::shape(e).0;
        let mb = &mut self.members[k];
        // The grid, the place and the rows stay (the buffers are laid out by them).
        (shape.first, shape.params.grid, shape.params.dims, shape.params.ens) =
            (mb.first, mb.params.grid, mb.params.dims, mb.params.ens);
        shape.row_starts = std::mem::take(&mut mb.row_starts);
        // Its counts start again, as a new engine's would (`Simulation::restart_gpu`).
        *mb = shape;
        Ok(())
    }

    /// Member `k` takes no more steps (its run is over): the kernels skip its particles.
    pub fn retire(&mut self, k: usize) {
        self.members[k].active = false;
    }
}

/// Members of one ensemble: at least one, at most MEMBERS_MAX, agreeing in what the
/// kernels are specialised for.
fn check_members(members: &[Member]) -> Result<(), GpuError> {
    let Some(a) = members.first() else { return Err(GpuError("an ensemble needs at least one member".into())) };
    if members.len() > layout::MEMBERS_MAX {
        return Err(GpuError(format!(
            "an ensemble holds at most {} members, asked for {}",
            layout::MEMBERS_MAX,
            members.len()
        )));
    }
    for (m, e) in members.iter().enumerate().skip(1) {
        let differ = |what: &str| {
            Err(GpuError(format!("ensemble member {m} differs from member 0 in {what}: they need separate engines")))
        };
        if e.drum.is_some() != a.drum.is_some() {
            return differ("having a drum");
        }
        let mesh = |m: &Member| m.drum.as_ref().and_then(|d| d.mesh.clone());
        match (mesh(e), mesh(a)) {
            (None, None) => {}
            (Some(x), Some(y)) if std::sync::Arc::ptr_eq(&x, &y) || (x.tris == y.tris && x.reach == y.reach) => {}
            _ => return differ("the drum's mesh (drum.mesh: one mesh for an ensemble)"),
        }
        if e.viscous != a.viscous {
            return differ("the viscous treatment (time.viscous)");
        }
        if e.viscous == crate::model::laws::Viscous::Split && e.damping_sweeps != a.damping_sweeps {
            return differ("the damping sweeps (time.damping_sweeps)");
        }
        if e.clamp_normal != a.clamp_normal {
            return differ("the normal force clamp");
        }
        if e.models != a.models {
            return differ("the contact laws (material.normal, tangential, rolling, liquid.capillary)");
        }
    }
    Ok(())
}
