//! The GPU engine: the step of `shaders/step/` on a wgpu device, started from a CPU
//! engine's state (the bed is poured, settled and wetted by the same code as on the CPU).
//!
//! Data stays on the device; many steps go in one submission (the rebuild is decided on
//! the device and dispatched indirectly), and the host reads back the control block (16
//! u32s and 4 a member, 1 KB) per submission, particle states only when asked.

use super::build::{Buffers, Pipelines, Uniforms};
use super::layout::{self, args, ctrl};
use super::{GpuContext, GpuError};
use crate::engine::cpu::{CpuEngine, Instability};
use crate::engine::Stop;
use crate::model::drum::Drum;
use crate::model::mesh::Mesh;
use bytemuck::Pod;
use glam::DVec3;
use std::collections::BTreeMap;

/// Most steps recorded in one submission.
const STEPS_PER_SUBMIT: u64 = 200;
/// A wall spring's w when the entry is free (`NO_WALL` in step/bindings.wgsl).
pub(super) const NO_WALL: f64 = -1.0;
/// A list slot's partner index, below its two flag bits (`JMASK` in step/bindings.wgsl).
pub(super) const JMASK: u32 = 0x3fff_ffff;
/// Where the facets' angles start in the `turn` table (`TURN_FACETS` in drum.wgsl).
pub(super) const TURN_FACETS: usize = 256;

/// The kernels' arithmetic (docs/gpu.md, Precision): `real` for forces, velocities and
/// springs, `preal` for positions and what is taken from them (distances, wall gaps, the
/// drift) with the uniform block and the drum's turn. Ordered F32 < Mixed < F64 (an
/// ensemble runs in the most any member asks for).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, serde::Serialize, serde::Deserialize)]
pub enum Precision {
    /// f32 everywhere (every adapter)
    #[default]
    F32,
    /// f64 positions, f32 forces (SHADER_F64): resolves the paper's 10 um contacts
    Mixed,
    /// f64 everywhere (SHADER_F64)
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Mixed => "mixed",
            Precision::F64 => "f64",
        }
    }

    /// `real` is f64
    pub fn reals_f64(self) -> bool {
        self == Precision::F64
    }

    /// `preal` is f64 (the adapter needs SHADER_F64)
    pub fn positions_f64(self) -> bool {
        self != Precision::F32
    }

    /// Bytes of a `real` and of a `preal`.
    pub(super) fn sizes(self) -> (u64, u64) {
        (if self.reals_f64() { 8 } else { 4 }, if self.positions_f64() { 8 } else { 4 })
    }
}

/// Device bytes a particle with `k` neighbour slots: 21 vec4s (positions, reference
/// positions and the re-sort's room of 10 in `preal`; velocities, spins, forces,
/// torques, properties and 4 wall springs in `real`), 7 u32s, and per slot two list
/// entries, two springs and a compacted bond (docs/gpu.md, Memory per particle).
pub fn bytes_per_particle(k: u32, p: Precision) -> u64 {
    device_bytes(1, k as u64, p)
}

/// Device bytes of `n` particles with `slots` neighbour slots in all (`bytes_per_particle`).
fn device_bytes(n: u64, slots: u64, p: Precision) -> u64 {
    let (rs, ps) = p.sizes();
    n * (12 * 4 * ps + 9 * 4 * rs + 28) + slots * (12 + 8 * rs)
}

/// The largest binding's bytes of `n` particles with `slots` slots in all: one list's
/// springs, or the re-sort's room (10 vec4s a particle) at few slots.
fn binding_bytes(n: u64, slots: u64, p: Precision) -> u64 {
    let (rs, ps) = p.sizes();
    (4 * rs * slots).max(40 * ps * n)
}

/// The largest binding's bytes a particle at `k` slots.
pub fn binding_bytes_per_particle(k: u32, p: Precision) -> u64 {
    binding_bytes(1, k as u64, p)
}

/// What a GPU run of particles of `radii` needs (`wetdem check --backend gpu`): device
/// bytes in all and in the largest binding, in precision `p`, for rows of `k` slots for the
/// smallest particle and the others sized as `rows::row_widths` sizes them (`skin` m).
pub fn memory_needed(radii: &[f64], skin: f64, k: u32, p: Precision, mesh: Option<&Mesh>) -> (u64, u64) {
    let n = radii.len() as u64;
    let slots: u64 = super::rows::row_widths(radii, skin, k).iter().map(|&w| w as u64).sum();
    let (total, largest) = (device_bytes(n, slots, p), binding_bytes(n, slots, p));
    let Some(m) = mesh else { return (total, largest) };
    let (rows, bins) = mesh_bytes(m, p);
    (total + rows + bins, largest.max(rows).max(4 * n + bins))
}

/// A drum mesh's bytes on the device: its rows in `turn` (four rows of four positions'
/// reals a triangle, after two header rows) and its bins in `member_of` (after the
/// particles' words), as build.rs lays them out.
pub(super) fn mesh_bytes(m: &Mesh, p: Precision) -> (u64, u64) {
    ((2 + 4 * m.tris.len() as u64) * 4 * p.sizes().1, 4 * (m.bins.start.len() + m.bins.items.len()) as u64)
}

/// The most particles an adapter's binding and buffer limits allow at `k` slots.
pub fn max_particles(limit_bytes: u64, k: u32, p: Precision) -> u64 {
    (limit_bytes / binding_bytes_per_particle(k, p)).min(1 << 30)
}

/// The most slots a smallest particle's row may be given (`numerics.gpu_slots`).
pub const MAX_SLOTS: u32 = 1024;

/// How the engine is built: the knobs of the benchmark and the precision.
#[derive(Debug, Clone, Copy)]
pub struct GpuOptions {
    /// neighbour slots of a smallest particle's row (8 to `MAX_SLOTS`; larger particles'
    /// rows in proportion to their packing bound, `rows`)
    pub slots: u32,
    /// invocations a workgroup of the per-particle kernels (32 to 256, a power of two)
    pub workgroup: u32,
    /// the kernels' arithmetic (Mixed and F64 need SHADER_F64, requested by
    /// `GpuContext::new`)
    pub precision: Precision,
    /// the liquid passes compiled in even for a dry bed (they then find nothing): for an
    /// ensemble whose members are wetted later, and to measure what the WET = false
    /// specialisation saves
    pub all_passes: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions { slots: 32, workgroup: 64, precision: Precision::F32, all_passes: false }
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

/// How a kernel's workgroups are counted: fixed, or from the indirect arguments.
#[derive(Debug, Clone, Copy)]
enum Dispatch {
    Groups(u32),
    Indirect(u64),
}

/// One scene of the engine: a run alone, or a member of an ensemble (the members'
/// particles one after another on the device, each with its own parameters, cells, list
/// decisions and re-sort schedule).
pub(super) struct Member {
    /// its first device index (a re-sort moves its particles within its range)
    pub first: usize,
    pub n: usize,
    /// its parameters (`PM[m]` in bindings.wgsl)
    pub params: Uniforms,
    /// steps between its re-sorts (its CPU engine's configuration; 0 = never)
    pub reorder_steps: u64,
    /// steps done (its CPU engine's count at creation plus ours)
    pub step: u64,
    pub dt: f64,
    /// the drum, for its phase at a step (None without one)
    pub drum: Option<Drum>,
    pub ids: Vec<u32>,
    /// its particles' radii in the order of its indices at creation on the device
    pub radii: Vec<f64>,
    /// its rows' first slots by index at creation, and the end (absolute: the member's
    /// region of the lists, `rows::row_starts`)
    pub row_starts: Vec<u32>,
    /// list builds and re-sorts on the device
    pub builds: u64,
    pub resorts: u64,
    /// what the kernels are specialised for (members must agree)
    pub viscous: crate::model::laws::Viscous,
    pub damping_sweeps: u32,
    pub clamp_normal: bool,
    /// the sub-models' tags: normal, damping, tangential, capillary, rolling (the
    /// kernels' `NORMAL`, `DAMPING`, `TANGENTIAL`, `CAPILLARY`, `ROLLING`)
    pub models: [u32; 5],
    /// still stepping (a retired member's particles are skipped)
    pub active: bool,
}

impl Member {
    /// Slots of its rows.
    pub fn slots(&self) -> u32 {
        self.row_starts.last().map_or(0, |&end| end - self.row_starts[0])
    }
}

/// A member's device state for a checkpoint (`GpuEngine::save_member`): its ranges of
/// the state buffers, partners and creation indices relative to its first particle (so
/// that it loads into another ensemble's place too), and its control words (its builds
/// and re-sorts among them), in the kernels' precision and slots, which a resume must
/// use again.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct MemberState {
    pub precision: Precision,
    pub slots: u32,
    pub step: u64,
    pub ctrl: [u32; 4],
    pub buffers: Vec<(String, Vec<u8>)>,
}

/// A member's state on the device: the buffers `set_member` fills and a checkpoint
/// holds, with their bytes a particle (a vec4 of `preal`, n vec4s of `real`, one u32) or a
/// slot of the member's rows (a u32, a spring).
const STATE_BUFFERS: [(&str, Weight); 16] = [
    ("pos", Weight::Positions),
    ("refp", Weight::Positions),
    ("vel", Weight::Reals(1)),
    ("omg", Weight::Reals(1)),
    ("frc", Weight::Reals(1)),
    ("trq", Weight::Reals(1)),
    ("props", Weight::Reals(1)),
    ("wall_hist", Weight::Reals(4)),
    ("nbr_count", Weight::Word),
    ("nbonds", Weight::Word),
    ("orig", Weight::Word),
    ("row_start", Weight::Starts),
    ("nbr", Weight::Row),
    ("hist", Weight::RowOfReals),
    // Under a rolling law alone (`state_buffers`): the contacts' rolling torques.
    ("roll", Weight::RowOfReals),
    ("wall_roll", Weight::Reals(4)),
];

/// `STATE_BUFFERS` of an engine that runs a rolling law (`rolls`) or not: without one the
/// rolling torques' buffers hold a word each and are not state (a checkpoint without
/// them, as every one before them, is a run without rolling torques).
fn state_buffers(rolls: bool) -> impl Iterator<Item = &'static (&'static str, Weight)> {
    STATE_BUFFERS.iter().filter(move |(name, _)| rolls || !matches!(*name, "roll" | "wall_roll"))
}

#[derive(Clone, Copy)]
enum Weight {
    Positions,
    Reals(u64),
    Word,
    /// a u32 a particle and one more (`row_start`)
    Starts,
    /// a u32 a slot of the member's rows
    Row,
    RowOfReals,
}

/// A state buffer's particle indices (the partners in `nbr`, below the flag bits, and
/// `orig`) moved by `by` (mod 2^32; slots past a row's count hold stale values, which the
/// wrapping keeps as they are), and `row_start`'s slots by `slots`; other buffers as they
/// are.
fn shift_indices(name: &str, bytes: Vec<u8>, by: u32, slots: u32) -> Vec<u8> {
    if name == "row_start" {
        let v: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
        return bytemuck::cast_slice(&v.iter().map(|x| x.wrapping_add(slots)).collect::<Vec<u32>>()).to_vec();
    }
    if name != "nbr" && name != "orig" {
        return bytes;
    }
    let mut v: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
    for x in &mut v {
        *x = if name == "nbr" { ((*x & JMASK).wrapping_add(by) & JMASK) | (*x & !JMASK) } else { x.wrapping_add(by) };
    }
    bytemuck::cast_slice(&v).to_vec()
}

/// What `GpuEngine::allocate` sizes an ensemble's member by (`GpuEngine::shape`).
pub struct MemberShape(pub(super) Member);

pub struct GpuEngine {
    pub ctx: GpuContext,
    pub(super) pipes: Pipelines,
    pub(super) bufs: Buffers,
    pub(super) bind: wgpu::BindGroup,
    pub(super) args_bind: wgpu::BindGroup,
    pub(super) members: Vec<Member>,
    /// rows of the turn table a member
    pub(super) turn_stride: usize,
    /// particles of all members
    pub(super) n: usize,
    pub(super) k: u32,
    /// invocations a workgroup of the per-particle kernels
    pub(super) wg: u32,
    pub(super) wet: bool,
    /// the sweeps of the split treatment's damping update a step ends with (`damp`; 0:
    /// another treatment)
    pub(super) damping_sweeps: u32,
    /// the kernels' arithmetic
    pub(super) precision: Precision,
    /// the member of the last instability `run` reported
    pub(super) unstable_member: Option<usize>,
}

fn xyz(a: [f64; 4]) -> DVec3 {
    DVec3::new(a[0], a[1], a[2])
}

impl GpuEngine {
    /// Run `n` steps of every member, in submissions of up to 200; stops at the end of
    /// the submission in which a particle went unstable (`unstable_member` says whose).
    pub fn run(&mut self, steps: u64) -> Result<(), Stop> {
        let mut done = 0;
        while done < steps {
            let m = (steps - done).min(STEPS_PER_SUBMIT);
            // Phase at the submission's first step, exact from the step count (f64).
            let due = self.upload_params(m);
            let mut enc =
                self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") });
            let groups = (self.n as u32).div_ceil(self.wg);
            {
                let mut pass = self.pass(&mut enc, "steps", None);
                let (plain, resorting) = (self.step_kernels(false), self.step_kernels(true));
                for s in 1..=m {
                    for &(_, pipe, d) in if due[s as usize] { &resorting } else { &plain } {
                        self.dispatch(&mut pass, pipe, d);
                    }
                }
                // The last step's second half kick (the others are fused into the next
                // step's kick_drift), so that states read back are at whole steps.
                self.dispatch(&mut pass, &self.pipes.kick, Dispatch::Groups(groups));
            }
            // The control block comes back in the same submission, into a staging buffer
            // kept for the purpose (no allocation or extra submit per 200 steps).
            enc.copy_buffer_to_buffer(self.bufs.get("ctrl"), 0, &self.bufs.ctrl_staging, 0, ctrl::BYTES);
            self.ctx.queue.submit([enc.finish()]);
            let block: Vec<u32> = {
                let slice = self.bufs.ctrl_staging.slice(..);
                slice.map_async(wgpu::MapMode::Read, |r| r.expect("map the control block"));
                self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("poll");
                let v = bytemuck::cast_slice(&slice.get_mapped_range().expect("mapped")).to_vec();
                self.bufs.ctrl_staging.unmap();
                v
            };
            if block[ctrl::OVERFLOW] != 0 {
                // The fullest row wanted `need` thousandths of its width: the smallest rows
                // that would hold it, with a tenth to spare.
                let need = block[ctrl::NEED] as f64 / 1000.0;
                let fits = ((self.k as f64 * need * 1.1).ceil() as u32).max(self.k + 1);
                return Err(Stop::Capacity(format!(
                    "{} particles had more neighbours than their rows of the GPU lists hold near step {} (the fullest wanted {need:.2} times its slots): \
                     set numerics.gpu_slots = {fits} (a smallest particle's row; now {}, larger ones in proportion, docs/gpu.md)",
                    block[ctrl::OVERFLOW],
                    self.step() + m,
                    self.k
                )));
            }
            for (k, mb) in self.members.iter_mut().enumerate() {
                mb.builds = block[ctrl::member(k) + ctrl::M_BUILDS] as u64;
                mb.resorts = block[ctrl::member(k) + ctrl::M_RESORTS] as u64;
                // The submission ran to its end.
                mb.step += if mb.active { m } else { 0 };
            }
            let unstable = block[ctrl::UNSTABLE];
            if unstable != u32::MAX {
                return Err(Stop::Unstable(self.instability(unstable)));
            }
            done += m;
        }
        Ok(())
    }

    /// The instability the control block reports (`index << 2 | code`): the particle's
    /// state at the submission's end, its member's step and its id there.
    fn instability(&mut self, code: u32) -> Instability {
        let i = (code >> 2) as usize;
        let (pf64, f64) = (self.precision.positions_f64(), self.precision.reals_f64());
        let p = self.read_range(self.bufs.get("pos"), pf64, i..i + 1)[0];
        let v = self.read_range(self.bufs.get("vel"), f64, i..i + 1)[0];
        let reason = crate::engine::unstable_reason(code as u64, p[3], xyz(p), xyz(v));
        let k = self.member_at(i);
        self.unstable_member = Some(k);
        let orig = self.read::<u32>(self.bufs.get("orig"), 4 * i as u64, 4)[0] as usize;
        let mb = &self.members[k];
        Instability { step: mb.step, time: mb.step as f64 * mb.dt, particle: mb.ids[orig - mb.first], reason }
    }

    /// The member whose range holds device index `i`.
    fn member_at(&self, i: usize) -> usize {
        self.members.iter().rposition(|mb| mb.first <= i).expect("member 0 starts at 0")
    }

    /// Before a submission of `m` steps: its step count zeroed, each member's parameters
    /// with its drum's phase at its first step (the drum's own `phase`, exact from the
    /// step count in f64, its starting angle included), its rows of the turn table
    /// ((cos, sin) of the phase at each of the submission's steps, drum.wgsl's `turn`),
    /// and for each step the members due to re-sort (`engine::resort_due` at the member's
    /// step, the CPU engine's schedule). Returns for each step s (1..=m; 0 unused)
    /// whether some member re-sorts there: those steps record `decide`'s RESORT variant
    /// and the re-sort's kernels.
    fn upload_params(&mut self, m: u64) -> Vec<bool> {
        self.upload_params_from(0, m)
    }

    /// `upload_params` with the clock's zero `back` steps before each member's current step.
    fn upload_params_from(&mut self, back: i64, m: u64) -> Vec<bool> {
        let pf64 = self.precision.positions_f64();
        let mut pm = Vec::new();
        for (k, mb) in self.members.iter_mut().enumerate() {
            let first = mb.step as i64 - back;
            if let Some(d) = &mb.drum {
                mb.params.drum2[1] = d.phase(first as f64 * mb.dt);
                let turn: Vec<[f64; 2]> = (0..=m)
                    .map(|s| {
                        let a = d.phase((first + s as i64) as f64 * mb.dt);
                        [a.cos(), a.sin()]
                    })
                    .collect();
                let at = k as u64 * self.turn_stride as u64 * 2 * self.precision.sizes().1;
                self.ctx.queue.write_buffer(self.bufs.get("turn"), at, &pack(&turn, pf64));
            }
            // A retired member's block says it has no particles: the kernels skip them.
            let mut u = mb.params;
            u.dims[3] = if mb.active { u.dims[3] } else { 0 };
            pm.extend(u.bytes(pf64));
        }
        self.ctx.queue.write_buffer(self.bufs.get("PM"), 0, &pm);
        // The submission's step count starts at zero (bindings.wgsl's `clock`), then
        // each step's members due to re-sort.
        let mut clock = vec![0u32; layout::CLOCK_DUE + 2 * (m as usize + 1)];
        let mut due = vec![false; m as usize + 1];
        for s in 1..=m {
            for (k, mb) in self.members.iter().enumerate() {
                let step = (mb.step as i64 - back) as u64 + s;
                if mb.active && crate::engine::resort_due(mb.reorder_steps, step) {
                    clock[layout::CLOCK_DUE + 2 * s as usize + k / 32] |= 1 << (k % 32);
                    due[s as usize] = true;
                }
            }
        }
        self.ctx.queue.write_buffer(self.bufs.get("clock"), 0, bytemuck::cast_slice(&clock));
        due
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
            Dispatch::Indirect(offset) => pass.dispatch_workgroups_indirect(self.bufs.get("args"), offset),
        }
    }

    /// One step's kernels in order, with their dispatch sizes (the rebuild's decided on
    /// the device: zero workgroups unless `decide` said so). With `resort` (the steps
    /// `upload_params` marks), `decide`'s RESORT variant and the re-sort's three kernels; the other
    /// steps do not pay for three empty dispatches. The second half kick is fused into
    /// the next step's `kick_drift`.
    fn step_kernels(&self, resort: bool) -> Vec<(&'static str, &wgpu::ComputePipeline, Dispatch)> {
        let g = Dispatch::Groups((self.n as u32).div_ceil(self.wg));
        let p = &self.pipes;
        let mut v = vec![
            ("kick_drift", &p.kick_drift, g),
            ("decide", if resort { &p.decide_resort } else { &p.decide }, Dispatch::Groups(1)),
            ("count_cells", &p.count_cells, Dispatch::Indirect(args::offset(args::PARTICLES))),
            ("scan_cells", &p.scan_cells, Dispatch::Indirect(args::offset(args::ONE))),
            ("scatter", &p.scatter, Dispatch::Indirect(args::offset(args::PARTICLES))),
        ];
        if resort {
            v.push(("sort_cells", &p.sort_cells, Dispatch::Indirect(args::offset(args::SORT_CELLS))));
            v.push(("permute", &p.permute, Dispatch::Indirect(args::offset(args::SORT_PARTICLES))));
            v.push(("permute_commit", &p.permute_commit, Dispatch::Indirect(args::offset(args::SORT_PARTICLES))));
        }
        v.push(("build", &p.build, Dispatch::Indirect(args::offset(args::PARTICLES))));
        v.push(("commit", &p.commit, Dispatch::Indirect(args::offset(args::PARTICLES))));
        if self.wet {
            v.push(("bond_update", &p.bond_update, g));
        }
        v.push(("forces", &p.forces, g));
        // The sweeps alternate between the two halves of `damp_dv` (shaders/step/damping.wgsl).
        for sweep in 0..self.damping_sweeps {
            let (name, pipe) = match sweep {
                0 => ("damp", &p.damp[0]),
                s if s % 2 == 1 => ("damp sweep", &p.damp[1]),
                _ => ("damp sweep", &p.damp[2]),
            };
            v.push((name, pipe, g));
        }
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
        // A row for every kernel; the re-sort's are timed at the steps that re-sort.
        let names: Vec<&'static str> = self.step_kernels(true).iter().map(|k| k.0).collect();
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
            let due = self.upload_params(m);
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("profile") });
            let (plain, resorting) = (self.step_kernels(false), self.step_kernels(true));
            let mut q = 0u32;
            // The name's row of each timed pass, in order.
            let mut rows = Vec::new();
            for s in 1..=m {
                let kernels = if due[s as usize] { &resorting } else { &plain };
                for &(name, pipe, d) in kernels {
                    rows.push(names.iter().position(|&x| x == name).expect("a named kernel"));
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
            for (&row, pair) in rows.iter().zip(t.chunks(2)) {
                total[row] += pair[1].saturating_sub(pair[0]) as f64 * period;
            }
            for mb in self.members.iter_mut().filter(|mb| mb.active) {
                mb.step += m;
            }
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
    /// step and time: of the engine's first (a single scene's only) member.
    pub fn download(&self, e: &mut CpuEngine) {
        self.download_member(0, e);
    }

    /// `download` of member `k` into its CPU engine `e` (its range of the arrays alone).
    pub fn download_member(&self, k: usize, e: &mut CpuEngine) {
        let mb = &self.members[k];
        let range = mb.first..mb.first + mb.n;
        let (pf64, f64) = (self.precision.positions_f64(), self.precision.reals_f64());
        let (p, v, w) = (
            self.read_range(self.bufs.get("pos"), pf64, range.clone()),
            self.read_range(self.bufs.get("vel"), f64, range.clone()),
            self.read_range(self.bufs.get("omg"), f64, range.clone()),
        );
        let order: Vec<u32> = self.read(self.bufs.get("orig"), 4 * range.start as u64, 4 * mb.n as u64);
        for (i, &o) in order.iter().enumerate() {
            let o = o as usize - mb.first;
            e.p.pos[o] = xyz(p[i]);
            e.p.vel[o] = xyz(v[i]);
            e.p.omega[o] = xyz(w[i]);
        }
        e.step = mb.step;
        e.time = mb.step as f64 * mb.dt;
    }

    /// The first (a single scene's only) member's bonds (`bonds_of`).
    pub fn bonds(&self) -> Vec<(u32, u32)> {
        self.bonds_of(0)
    }

    /// Member `k`'s bonds as pairs of particle ids (smaller first), sorted: read from the
    /// rows (each bond is held by both its ends; the smaller index reports it).
    pub fn bonds_of(&self, k: usize) -> Vec<(u32, u32)> {
        // Compacted on the device: the host reads 8 bytes a bond, not the rows.
        self.ctx.queue.write_buffer(self.bufs.get("ctrl"), ctrl::offset(ctrl::BONDS), bytemuck::bytes_of(&0u32));
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("bonds") });
        {
            let mut pass = self.pass(&mut enc, "bonds", None);
            self.dispatch(&mut pass, &self.pipes.compact_bonds, Dispatch::Groups((self.n as u32).div_ceil(self.wg)));
        }
        self.ctx.queue.submit([enc.finish()]);
        let count = self.read::<u32>(self.bufs.get("ctrl"), ctrl::offset(ctrl::BONDS), 4)[0] as u64;
        let pairs: Vec<u32> = if count > 0 { self.read(self.bufs.get("bond_out"), 0, 8 * count) } else { Vec::new() };
        let mb = &self.members[k];
        // Its range of the creation indices alone (a bond's ends are of one member).
        let order: Vec<u32> = self.read(self.bufs.get("orig"), 4 * mb.first as u64, 4 * mb.n as u64);
        let id = |i: u32| mb.ids[order[i as usize - mb.first] as usize - mb.first];
        let mine = |i: u32| (mb.first..mb.first + mb.n).contains(&(i as usize));
        let mut out: Vec<(u32, u32)> = pairs
            .chunks(2)
            .filter(|p| mine(p[0]))
            .map(|p| {
                let (a, b) = (id(p[0]), id(p[1]));
                (a.min(b), a.max(b))
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Forces and torques of the last force pass (engine order), for tests of a single
    /// scene's engine (as `forces_now`, `pairs` and `cells`).
    pub fn forces(&self) -> (Vec<DVec3>, Vec<DVec3>) {
        let (f, t) = (self.read_vec4(self.bufs.get("frc")), self.read_vec4(self.bufs.get("trq")));
        let (mut fo, mut to) = (vec![DVec3::ZERO; self.n], vec![DVec3::ZERO; self.n]);
        for (i, &o) in self.order().iter().enumerate() {
            fo[o as usize] = xyz(f[i]);
            to[o as usize] = xyz(t[i]);
        }
        (fo, to)
    }

    /// For each device index, the engine index the particle had at creation (the
    /// device re-sorts the particles by cell every `reorder_steps` steps).
    fn order(&self) -> Vec<u32> {
        self.read(self.bufs.get("orig"), 0, 4 * self.n as u64)
    }

    /// The forces of the current state (for tests): a list build, the bond passes and the
    /// force pass, without a step (positions and velocities stay), so that they can be
    /// held to the CPU engine's forces of the same state (`CpuEngine::recompute_forces`).
    /// The tangential springs advance as in a step. Panics if a row overflowed.
    pub fn forces_now(&mut self) -> (Vec<DVec3>, Vec<DVec3>) {
        // `decide` counts the clock to 1 before the force pass: its phase is the current one.
        self.upload_params_from(1, 1);
        for k in 0..self.members.len() {
            let at = ctrl::offset(ctrl::member(k) + ctrl::M_MOVED);
            self.ctx.queue.write_buffer(self.bufs.get("ctrl"), at, bytemuck::bytes_of(&1u32));
        }
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("forces") });
        {
            let mut pass = self.pass(&mut enc, "forces", None);
            // Every kernel of a step but the first, kick_drift.
            for (_, pipe, d) in self.step_kernels(false).into_iter().skip(1) {
                self.dispatch(&mut pass, pipe, d);
            }
        }
        self.ctx.queue.submit([enc.finish()]);
        for mb in &mut self.members {
            mb.builds += 1;
        }
        let overflowed = self.read::<u32>(self.bufs.get("ctrl"), ctrl::offset(ctrl::OVERFLOW), 4)[0];
        assert_eq!(overflowed, 0, "{overflowed} rows overflowed (smallest rows of {} slots)", self.k);
        self.forces()
    }

    /// Every listed pair as particle ids (smaller first), sorted, with the number of rows
    /// that hold it (2: both ends; tests check the rows are symmetric).
    pub fn pairs(&self) -> Vec<((u32, u32), u32)> {
        let order = self.order();
        let count: Vec<u32> = self.read(self.bufs.get("nbr_count"), 0, 4 * self.n as u64);
        let starts = &self.members[0].row_starts;
        let rows: Vec<u32> = self.read(self.bufs.get("nbr"), 0, 4 * starts[self.n] as u64);
        let id = |i: u32| self.members[0].ids[order[i as usize] as usize];
        let mut seen: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        for i in 0..self.n {
            // A row is found through the particle's index at creation.
            let base = starts[order[i] as usize] as usize;
            for q in 0..count[i] as usize {
                let j = rows[base + q] & JMASK;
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
        let d = self.members[0].params.dims;
        let ncell = (d[0] * d[1] * d[2]) as u64;
        let start: Vec<u32> = self.read(self.bufs.get("cell_start"), 0, 4 * (ncell + 1));
        let items: Vec<u32> = self.read(self.bufs.get("cell_items"), 0, 4 * self.n as u64);
        let g = self.members[0].params.grid;
        (DVec3::new(g[0], g[1], g[2]), g[3], [d[0], d[1], d[2]], start, items)
    }

    /// A per-particle vec4 array of `real`s, in f64 whatever the kernels' precision.
    fn read_vec4(&self, buf: &wgpu::Buffer) -> Vec<[f64; 4]> {
        self.read_range(buf, self.precision.reals_f64(), 0..self.n)
    }

    /// Particles `range`'s vec4s of reals (f64 or f32 on the device) in f64.
    fn read_range(&self, buf: &wgpu::Buffer, f64: bool, range: std::ops::Range<usize>) -> Vec<[f64; 4]> {
        let rs = if f64 { 8 } else { 4 };
        unpack(&self.read::<u8>(buf, 4 * rs * range.start as u64, 4 * rs * range.len() as u64), f64)
    }

    /// The kernels' arithmetic.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Neighbour slots of a smallest particle's row (larger ones have more, `rows`).
    pub fn slots(&self) -> u32 {
        self.k
    }

    /// Slots of all rows of the lists (every member's).
    pub fn total_slots(&self) -> u64 {
        self.members.iter().map(|m| m.slots() as u64).sum()
    }

    /// Members (independent scenes) the engine steps together; 1 for a single scene.
    pub fn members(&self) -> usize {
        self.members.len()
    }

    /// Steps done by the first (a single scene's only) member, its CPU engine's count at
    /// creation included.
    pub fn step(&self) -> u64 {
        self.members[0].step
    }

    /// Whether the kernels run a rolling law (the members agree on it).
    pub fn rolls(&self) -> bool {
        self.members[0].models[4] != crate::model::laws::RollingModel::None as u32
    }

    /// Member `k`'s range of state buffer `name` (`STATE_BUFFERS`): its first byte and
    /// its bytes, by its particles or by the slots of its rows.
    fn state_range(&self, k: usize, name: &str) -> Result<(u64, u64), GpuError> {
        let (rs, ps) = self.precision.sizes();
        let Some(&(_, w)) = state_buffers(self.rolls()).find(|b| b.0 == name) else {
            return Err(GpuError(format!("{name} is not a state buffer")));
        };
        let mb = &self.members[k];
        let (first, n) = (mb.first as u64, mb.n as u64);
        let (slot, slots) = (mb.row_starts[0] as u64, mb.slots() as u64);
        Ok(match w {
            Weight::Positions => (4 * ps * first, 4 * ps * n),
            Weight::Reals(v) => (4 * rs * v * first, 4 * rs * v * n),
            Weight::Word => (4 * first, 4 * n),
            Weight::Starts => (4 * first, 4 * (n + 1)),
            Weight::Row => (4 * slot, 4 * slots),
            Weight::RowOfReals => (4 * rs * slot, 4 * rs * slots),
        })
    }

    /// Member `k`'s range of state buffer `name` written from `bytes` (partners, creation
    /// indices and row starts already at the member's place).
    pub(super) fn put_state(&self, k: usize, name: &str, bytes: &[u8]) -> Result<(), GpuError> {
        let (at, len) = self.state_range(k, name)?;
        if bytes.len() as u64 != len {
            return Err(GpuError(format!(
                "{} bytes of {name} do not fit member {k} ({} particles, {} list slots)",
                bytes.len(),
                self.members[k].n,
                self.members[k].slots()
            )));
        }
        self.ctx.queue.write_buffer(self.bufs.get(name), at, bytes);
        Ok(())
    }

    /// Member `k`'s device state, for a checkpoint.
    pub fn save_member(&self, k: usize) -> MemberState {
        let mb = &self.members[k];
        let (first, slot) = (mb.first as u32, mb.row_starts[0]);
        let buffers = state_buffers(self.rolls())
            .map(|&(name, _)| {
                let (at, len) = self.state_range(k, name).expect("a state buffer");
                let bytes: Vec<u8> = self.read(self.bufs.get(name), at, len);
                // Partners, creation indices and rows relative to the member's place.
                (name.to_string(), shift_indices(name, bytes, first.wrapping_neg(), slot.wrapping_neg()))
            })
            .collect();
        let words: Vec<u32> = self.read(self.bufs.get("ctrl"), ctrl::offset(ctrl::member(k)), 16);
        MemberState {
            precision: self.precision,
            slots: self.k,
            step: mb.step,
            ctrl: [words[0], words[1], words[2], words[3]],
            buffers,
        }
    }

    /// Member `k`'s device state from a checkpoint (`save_member`, of the same scene: its
    /// particles, in the same precision and slots), so that it goes on bit for bit.
    pub fn load_member(&mut self, k: usize, st: &MemberState) -> Result<(), GpuError> {
        if st.precision != self.precision || st.slots != self.k {
            return Err(GpuError(format!(
                "the checkpoint was written by the {} kernels with {} slots, this engine runs {} with {}: resume with numerics.gpu_precision = \"{}\" and numerics.gpu_slots = {}",
                st.precision.name(),
                st.slots,
                self.precision.name(),
                self.k,
                st.precision.name(),
                st.slots
            )));
        }
        let (first, slot) = (self.members[k].first as u32, self.members[k].row_starts[0]);
        for (name, bytes) in &st.buffers {
            self.put_state(k, name, &shift_indices(name, bytes.clone(), first, slot))
                .map_err(|e| GpuError(format!("the checkpoint: {e}")))?;
            if name == "row_start" {
                let starts: Vec<u32> = bytemuck::pod_collect_to_vec(bytes);
                self.members[k].row_starts = starts.iter().map(|s| s + slot).collect();
            }
        }
        let at = ctrl::offset(ctrl::member(k));
        self.ctx.queue.write_buffer(self.bufs.get("ctrl"), at, bytemuck::cast_slice(&st.ctrl));
        let mb = &mut self.members[k];
        mb.step = st.step;
        (mb.builds, mb.resorts) = (st.ctrl[ctrl::M_BUILDS] as u64, st.ctrl[ctrl::M_RESORTS] as u64);
        Ok(())
    }

    /// Member `k`'s steps done.
    pub fn step_of(&self, k: usize) -> u64 {
        self.members[k].step
    }

    /// After an instability that retired its member, the others may go on: the report
    /// cleared.
    pub fn clear_unstable(&mut self) {
        self.unstable_member = None;
        let at = ctrl::offset(ctrl::UNSTABLE);
        self.ctx.queue.write_buffer(self.bufs.get("ctrl"), at, bytemuck::bytes_of(&u32::MAX));
    }

    /// Member `k`'s list builds on the device so far.
    pub fn builds_of(&self, k: usize) -> u64 {
        self.members[k].builds
    }

    /// The first member's list builds (`builds_of`).
    pub fn builds(&self) -> u64 {
        self.builds_of(0)
    }

    /// The first member's re-sorts by cell on the device (every `reorder_steps` steps).
    pub fn resorts(&self) -> u64 {
        self.members[0].resorts
    }

    /// The member of the instability the last `run` stopped at.
    pub fn unstable_member(&self) -> Option<usize> {
        self.unstable_member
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
        use Precision::*;
        assert_eq!(bytes_per_particle(32, F32), 364 + 44 * 32);
        assert_eq!(bytes_per_particle(32, F64), 700 + 76 * 32);
        assert_eq!(bytes_per_particle(32, Mixed), 556 + 44 * 32);
        // lavapipe's 128 MiB binding: 262 144 particles at 32 slots, 524 288 at 16,
        // 131 072 in f64 at 32; mixed as f32 at 32 (the springs are f32).
        assert_eq!(max_particles(128 << 20, 32, F32), 262_144);
        assert_eq!(max_particles(128 << 20, 16, F32), 524_288);
        assert_eq!(max_particles(128 << 20, 32, F64), 131_072);
        assert_eq!(max_particles(128 << 20, 32, Mixed), 262_144);
        // At 8 slots the re-sort's room (160 B a particle, 320 B mixed) is the larger.
        assert_eq!(binding_bytes_per_particle(8, F32), 160);
        assert_eq!(binding_bytes_per_particle(8, Mixed), 320);
    }
}
