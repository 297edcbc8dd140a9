//! The GPU engine: the step of `shaders/step.wgsl` on a wgpu device, started from a CPU
//! engine's state (the bed is poured, settled and wetted by the same code as on the CPU).
//!
//! Data stays on the device; many steps go in one submission (the rebuild is decided on
//! the device and dispatched indirectly), and the host reads back a 56-byte control
//! block per submission, particle states only when asked.

use super::{GpuContext, GpuError};
use crate::cpu::{Engine, Instability};
use crate::drum::Drum;
use bytemuck::{Pod, Zeroable};
use glam::DVec3;
use std::collections::BTreeMap;
use wgpu::util::DeviceExt;

/// The step kernels: the laws' library followed by the phases (static text).
pub const STEP_SOURCE: &str = concat!(include_str!("../../shaders/laws.wgsl"), include_str!("../../shaders/step.wgsl"));

/// Most steps recorded in one submission.
const STEPS_PER_SUBMIT: u64 = 200;
const NO_WALL: u32 = u32::MAX;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
struct Params {
    gravity: [f32; 4],
    contact: [f32; 4],
    liquid: [f32; 4],
    misc: [f32; 4],
    drum: [f32; 4],
    drum2: [f32; 4],
    grid: [f32; 4],
    dims: [u32; 4],
    reach: [f32; 4],
}

struct Pipelines {
    kick_drift: wgpu::ComputePipeline,
    decide: wgpu::ComputePipeline,
    count_cells: wgpu::ComputePipeline,
    scan_cells: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    build: wgpu::ComputePipeline,
    commit: wgpu::ComputePipeline,
    bond_update: wgpu::ComputePipeline,
    bond_count: wgpu::ComputePipeline,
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
    /// buffers only the kernels touch, kept alive with the bind group
    _device_only: Vec<wgpu::Buffer>,
}

/// Why a GPU run stopped.
#[derive(Debug, Clone)]
pub enum GpuStop {
    /// the physics went unstable (exit code 3)
    Unstable(Instability),
    /// a list ran out of slots (a capacity limit, not physics)
    Capacity(String),
}

impl std::fmt::Display for GpuStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GpuStop::Unstable(i) => write!(f, "{i}"),
            GpuStop::Capacity(m) => f.write_str(m),
        }
    }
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
    params: Params,
    n: usize,
    k: u32,
    /// invocations a workgroup of the per-particle kernels
    wg: u32,
    wet: bool,
    /// steps done (the CPU engine's count at creation plus ours)
    pub step: u64,
    dt: f64,
    /// the drum, for its phase at a step (None without one)
    drum: Option<Drum>,
    ids: Vec<u32>,
    /// list builds on the device
    pub builds: u64,
}

fn v4(v: DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

impl GpuEngine {
    /// A device copy of `e`'s state, history included. `k` neighbour slots per particle.
    pub fn new(ctx: GpuContext, e: &Engine, k: u32) -> Result<GpuEngine, GpuError> {
        Self::specialised(ctx, e, k, false, 64)
    }

    /// `new` with `wg` invocations a workgroup in the per-particle kernels (32 to 256, a
    /// power of two): the workgroup-size knob of `wetdem bench`.
    pub fn with_workgroup_size(ctx: GpuContext, e: &Engine, k: u32, wg: u32) -> Result<GpuEngine, GpuError> {
        if !(32..=256).contains(&wg) || !wg.is_power_of_two() {
            return Err(GpuError(format!("workgroup size must be 32, 64, 128 or 256, got {wg}")));
        }
        if wg > ctx.adapter.max_workgroup_invocations {
            return Err(GpuError(format!(
                "{} allows {} invocations a workgroup, fewer than {wg}",
                ctx.adapter.name, ctx.adapter.max_workgroup_invocations
            )));
        }
        Self::specialised(ctx, e, k, false, wg)
    }

    /// `new`, with the liquid passes compiled in even for a dry bed (they then find
    /// nothing): only to measure what the WET=false specialisation saves.
    pub fn with_all_passes(ctx: GpuContext, e: &Engine, k: u32) -> Result<GpuEngine, GpuError> {
        Self::specialised(ctx, e, k, true, 64)
    }

    fn specialised(ctx: GpuContext, e: &Engine, k: u32, all_passes: bool, wg: u32) -> Result<GpuEngine, GpuError> {
        if !(8..=64).contains(&k) {
            return Err(GpuError(format!("neighbour slots per particle must be in 8..=64, got {k}")));
        }
        let dev = &ctx.device;
        let n = e.len();
        let prm = &e.params;
        let (mass, inv_mass, inv_inertia, wall_gn, wall_gt) = e.particle_constants();
        let (force, torque) = e.forces();
        let wet = all_passes || e.p.wet.iter().filter(|&&w| w).count() >= 2;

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
        let params = Params {
            gravity: v4(prm.gravity, 0.0),
            contact: [prm.kn as f32, prm.kt as f32, prm.gamma_n as f32, prm.gamma_t as f32],
            liquid: [prm.friction as f32, prm.kappa as f32, prm.theta as f32, prm.viscosity as f32],
            misc: [prm.delta0 as f32, prm.lambda_c as f32, prm.dt as f32, (0.25 * skin * skin) as f32],
            drum: drum
                .map(|d| [d.apothem as f32, d.half_chord as f32, (0.5 * d.length) as f32, d.facet_angle as f32])
                .unwrap_or_default(),
            drum2: drum
                .map(|d| {
                    [
                        d.omega as f32,
                        d.phase(e.time) as f32,
                        (d.omega * prm.dt) as f32,
                        (0.25 * d.diameter * d.diameter) as f32,
                    ]
                })
                .unwrap_or_default(),
            grid: v4(lo, cell),
            dims: [dims.x, dims.y, dims.z, n as u32],
            reach: [0.0, skin as f32, 0.0, 0.0],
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
        let pos: Vec<[f32; 4]> = (0..n).map(|i| v4(e.p.pos[i], e.p.radius[i])).collect();
        let vel: Vec<[f32; 4]> = (0..n).map(|i| v4(e.p.vel[i], inv_mass[i])).collect();
        let omg: Vec<[f32; 4]> = (0..n).map(|i| v4(e.p.omega[i], inv_inertia[i])).collect();
        let frc: Vec<[f32; 4]> = force.iter().map(|f| v4(*f, 0.0)).collect();
        let trq: Vec<[f32; 4]> = torque.iter().map(|f| v4(*f, 0.0)).collect();
        let props: Vec<[f32; 4]> =
            (0..n).map(|i| [mass[i] as f32, e.liquid[i] as f32, wall_gn[i] as f32, wall_gt[i] as f32]).collect();
        // The CPU's history as the current rows (sorted by j); the first step rebuilds
        // and carries it over.
        let mut rows: Vec<BTreeMap<u32, ([f32; 4], u32)>> = vec![BTreeMap::new(); n];
        for (i, j, xi, vb, contact, bond) in e.pair_history() {
            let fl = contact as u32 | ((bond as u32) << 1);
            rows[i as usize].insert(j, (v4(xi, vb), fl));
            rows[j as usize].insert(i, (v4(-xi, vb), fl));
        }
        let ku = k as usize;
        // The largest binding is one list's springs, 16 K bytes a particle.
        let largest = 16 * (n * ku) as u64;
        let limit = ctx.adapter.max_storage_binding_bytes.min(ctx.adapter.max_buffer_bytes);
        if largest > limit {
            return Err(GpuError(format!(
                "{n} particles x {k} slots need {} MiB in one binding (16 bytes a slot); {} allows {} MiB: \
                 lower numerics.gpu_slots to {} or run at most {} particles",
                largest >> 20,
                ctx.adapter.name,
                limit >> 20,
                (limit / (16 * n as u64)).clamp(8, 64),
                limit / (16 * ku as u64)
            )));
        }
        if n >= 1 << 30 {
            return Err(GpuError(format!("{n} particles: the GPU lists index at most 2^30")));
        }
        // The CPU's rows as the current list; a slot is j with the flags in bits 30-31.
        let mut nbr = vec![0u32; n * ku];
        let mut hist = vec![[0f32; 4]; n * ku];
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
        let mut wall = vec![[0f32, 0.0, 0.0, f32::from_bits(NO_WALL)]; 4 * n];
        for i in 0..n {
            for (q, (id, xi)) in e.wall_springs(i).into_iter().enumerate().take(4) {
                wall[4 * i + q] = [xi.x as f32, xi.y as f32, xi.z as f32, f32::from_bits(id)];
            }
        }
        let nbonds: Vec<u32> = e.nbonds.clone();
        let mut ctrl = vec![0u32; 16];
        ctrl[0] = f32::MAX.to_bits(); // rebuild at the first step
        ctrl[1] = u32::MAX;
        let b = |x: &[[f32; 4]]| bytemuck::cast_slice::<[f32; 4], u8>(x).to_vec();
        let params_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&params),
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
        let new_hist_b = zeros("new_hist", 16 * (n * ku) as u64);
        let nbonds_b = init("nbonds", bytemuck::cast_slice(&nbonds));
        let wall_b = init("wall_hist", &b(&wall));
        // Bindings 0..=17, 20, 21 (18 and 19 are free).
        let numbers: Vec<u32> = (0..18).chain([20, 21]).collect();
        let entries: Vec<wgpu::BindGroupLayoutEntry> = numbers
            .iter()
            .map(|&binding| wgpu::BindGroupLayoutEntry {
                binding,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: if binding == 0 {
                        wgpu::BufferBindingType::Uniform
                    } else {
                        wgpu::BufferBindingType::Storage { read_only: binding == 7 }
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
            &nbonds_b,
            &wall_b,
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
            size: 48,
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
            source: wgpu::ShaderSource::Wgsl(STEP_SOURCE.into()),
        });
        let constants = [
            ("WET", wet as u32 as f64),
            ("DRUM", drum.is_some() as u32 as f64),
            ("K", k as f64),
            ("WG", wg as f64),
            ("CLAMP_NORMAL", prm.clamp_normal as u32 as f64),
            ("EXPONENTIAL", (prm.viscous == crate::physics::Viscous::Exponential) as u32 as f64),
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
            build: make("build"),
            commit: make("commit"),
            bond_update: make("bond_update"),
            bond_count: make("bond_count"),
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
            _device_only: vec![
                nbr_count_b,
                nbr_b,
                new_count_b,
                new_nbr_b,
                new_hist_b,
                refp_b,
                props_b,
                cell_count,
                cell_start,
                cell_items,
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
            step: e.step,
            dt: prm.dt,
            drum: drum.cloned(),
            ids: e.p.id.clone(),
            builds: 0,
        })
    }

    /// Run `n` steps, in submissions of up to 200; stops at the end of the submission in
    /// which a particle went unstable.
    pub fn run(&mut self, steps: u64) -> Result<(), GpuStop> {
        let mut done = 0;
        while done < steps {
            let m = (steps - done).min(STEPS_PER_SUBMIT);
            // Phase at the submission's first step, exact from the step count (f64).
            self.upload_params();
            self.ctx.queue.write_buffer(&self.bufs.ctrl, 12, bytemuck::bytes_of(&0u32));
            let mut enc =
                self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") });
            let groups = (self.n as u32).div_ceil(self.wg);
            {
                let mut pass = enc
                    .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("steps"), timestamp_writes: None });
                pass.set_bind_group(0, &self.bind, &[]);
                pass.set_bind_group(1, &self.args_bind, &[]);
                let kernels = self.step_kernels();
                for _ in 0..m {
                    for (_, pipe, d) in &kernels {
                        pass.set_pipeline(pipe);
                        match *d {
                            Dispatch::Groups(g) => pass.dispatch_workgroups(g, 1, 1),
                            Dispatch::Indirect(offset) => pass.dispatch_workgroups_indirect(&self.bufs.args, offset),
                        }
                    }
                }
                // The last step's second half kick (the others are fused into the next
                // step's kick_drift), so that states read back are at whole steps.
                pass.set_pipeline(&self.pipes.kick);
                pass.dispatch_workgroups(groups, 1, 1);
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
                return Err(GpuStop::Capacity(format!(
                    "{} particles had more neighbours than the {} slots of the GPU lists near step {}: raise numerics.gpu_slots (at most 64)",
                    ctrl[2],
                    self.k,
                    self.step + m
                )));
            }
            self.builds = ctrl[13] as u64;
            if ctrl[1] != u32::MAX {
                let i = (ctrl[1] >> 2) as usize;
                let reason = match ctrl[1] & 3 {
                    1 => "has a non-finite position or spin (NaN or infinity)".to_string(),
                    2 => "moved more than its radius in one step".to_string(),
                    _ => "left the drum".to_string(),
                };
                // The submission ran to its end; the step is that of its last.
                self.step += m;
                return Err(GpuStop::Unstable(Instability {
                    step: self.step,
                    time: self.step as f64 * self.dt,
                    particle: self.ids[i],
                    reason,
                }));
            }
            self.step += m;
            done += m;
        }
        Ok(())
    }

    /// The parameters with the drum's phase at the coming submission's first step (the
    /// drum's own `phase`, exact from the step count in f64, its starting angle included).
    fn upload_params(&mut self) {
        if let Some(d) = &self.drum {
            self.params.drum2[1] = d.phase(self.step as f64 * self.dt) as f32;
        }
        self.ctx.queue.write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.params));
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
            ("build", &p.build, Dispatch::Indirect(0)),
            ("commit", &p.commit, Dispatch::Indirect(0)),
        ];
        if self.wet {
            v.push(("bond_update", &p.bond_update, g));
            v.push(("bond_count", &p.bond_count, g));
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
            self.upload_params();
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("profile") });
            let kernels = self.step_kernels();
            let mut q = 0u32;
            for _ in 0..m {
                for (name, pipe, d) in &kernels {
                    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some(name),
                        timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                            query_set: &set,
                            beginning_of_pass_write_index: Some(q),
                            end_of_pass_write_index: Some(q + 1),
                        }),
                    });
                    q += 2;
                    pass.set_bind_group(0, &self.bind, &[]);
                    pass.set_bind_group(1, &self.args_bind, &[]);
                    pass.set_pipeline(pipe);
                    match *d {
                        Dispatch::Groups(g) => pass.dispatch_workgroups(g, 1, 1),
                        Dispatch::Indirect(offset) => pass.dispatch_workgroups_indirect(&self.bufs.args, offset),
                    }
                }
            }
            {
                let mut pass = enc
                    .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("kick"), timestamp_writes: None });
                pass.set_bind_group(0, &self.bind, &[]);
                pass.set_bind_group(1, &self.args_bind, &[]);
                pass.set_pipeline(&self.pipes.kick);
                pass.dispatch_workgroups((self.n as u32).div_ceil(self.wg), 1, 1);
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
    pub fn download(&self, e: &mut Engine) {
        let sz = 16 * self.n as u64;
        let p: Vec<[f32; 4]> = self.read(&self.bufs.pos, 0, sz);
        let v: Vec<[f32; 4]> = self.read(&self.bufs.vel, 0, sz);
        let w: Vec<[f32; 4]> = self.read(&self.bufs.omg, 0, sz);
        let d = |a: [f32; 4]| DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
        for i in 0..self.n {
            e.p.pos[i] = d(p[i]);
            e.p.vel[i] = d(v[i]);
            e.p.omega[i] = d(w[i]);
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
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("bonds"), timestamp_writes: None });
            pass.set_bind_group(0, &self.bind, &[]);
            pass.set_bind_group(1, &self.args_bind, &[]);
            pass.set_pipeline(&self.pipes.compact_bonds);
            pass.dispatch_workgroups((self.n as u32).div_ceil(self.wg), 1, 1);
        }
        self.ctx.queue.submit([enc.finish()]);
        let count = self.read::<u32>(&self.bufs.ctrl, 16, 4)[0] as u64;
        let pairs: Vec<u32> = if count > 0 { self.read(&self.bufs.bond_out, 0, 8 * count) } else { Vec::new() };
        let mut out: Vec<(u32, u32)> = pairs
            .chunks(2)
            .map(|p| {
                let (a, b) = (self.ids[p[0] as usize], self.ids[p[1] as usize]);
                (a.min(b), a.max(b))
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Forces and torques of the last force pass (engine order), for tests.
    pub fn forces(&self) -> (Vec<DVec3>, Vec<DVec3>) {
        let sz = 16 * self.n as u64;
        let d = |a: &[f32; 4]| DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
        let f: Vec<[f32; 4]> = self.read(&self.bufs.frc, 0, sz);
        let t: Vec<[f32; 4]> = self.read(&self.bufs.trq, 0, sz);
        (f.iter().map(d).collect(), t.iter().map(d).collect())
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}
