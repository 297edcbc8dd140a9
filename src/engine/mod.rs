//! One interface over the two engines. `Simulation` steps the CPU engine itself, or the
//! GPU engine started from it (the CPU engine then holds the particles' constants and,
//! after `sync`, the state), and reports why a run of steps stopped with one neutral
//! `Stop`. The run and the bench drive it and never branch on the backend.

use crate::engine::cpu::{CpuEngine, Instability};
use crate::engine::ensemble::Seat;
use crate::engine::gpu::engine::{GpuEngine, GpuOptions, MemberState};
use crate::engine::gpu::{GpuContext, GpuError};

/// How an engine is set up beside the laws and the drum (as rapier's
/// `IntegrationParameters`): what it derives masses and liquid from, and its numerics.
#[derive(Debug, Clone, PartialEq)]
pub struct EngineConfig {
    /// particle density (kg/m^3)
    pub density: f64,
    /// `w` of docs/model.md 1: liquid volume / wet particle volume
    pub liquid_content: f64,
    /// the Verlet skin (m): lists hold pairs within contact range plus this
    pub skin: f64,
    /// worker threads of the CPU engine (1 = the calling thread only)
    pub threads: usize,
    /// re-sort the particles in space every this many steps, with a list build (0 = never)
    pub reorder_steps: u64,
}

/// Whether step `step` (the first step of a run from t = 0 is 1) re-sorts the particles,
/// with a list build: every `reorder_steps` steps, never at step 0. Both engines follow
/// it, so that re-sorts (and the CPU's summation orders) fall on fixed steps whatever the
/// skin makes the lists do.
pub fn resort_due(reorder_steps: u64, step: u64) -> bool {
    reorder_steps > 0 && step > 0 && step.is_multiple_of(reorder_steps)
}

impl EngineConfig {
    /// One thread, no re-sort.
    pub fn new(density: f64, liquid_content: f64, skin: f64) -> EngineConfig {
        EngineConfig { density, liquid_content, skin, threads: 1, reorder_steps: 0 }
    }
}

/// What an unstable particle did, from the stability check's code (both engines'
/// `kick_drift` report `index << 2 | code`: 1 non-finite, 2 moved more than its radius,
/// 3 left the drum), with the particle's radius, position and velocity at the stop.
pub fn unstable_reason(code: u64, radius: f64, pos: glam::DVec3, vel: glam::DVec3) -> String {
    match code & 3 {
        1 => "has a non-finite position or spin (NaN or infinity)".to_string(),
        2 => format!("moved more than its radius ({radius:.3e} m) in one step (speed {:.3e} m/s)", vel.length()),
        _ => format!("left the drum (centre at {:?} m)", pos.to_array()),
    }
}

/// Why a run of steps stopped, on either engine.
#[derive(Debug, Clone)]
pub enum Stop {
    /// the physics went unstable (exit code 3)
    Unstable(Instability),
    /// a GPU list ran out of slots (a capacity limit, not physics)
    Capacity(String),
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Unstable(i) => write!(f, "{i}"),
            Stop::Capacity(m) => f.write_str(m),
        }
    }
}

/// The engine that steps a run: the CPU engine, a GPU engine of its own, or a seat in a
/// GPU ensemble shared with other runs (`ensemble::Seat`).
pub struct Simulation<'a> {
    pub cpu: &'a mut CpuEngine,
    gpu: Option<GpuEngine>,
    seat: Option<Seat>,
    /// how the run's own GPU engine is built (again after wetting; unused in a seat)
    gpu_options: GpuOptions,
}

impl<'a> Simulation<'a> {
    /// The CPU engine alone, or (with a context) the GPU engine started from its state.
    pub fn new(cpu: &'a mut CpuEngine, ctx: Option<GpuContext>, gpu_options: GpuOptions) -> Result<Self, GpuError> {
        let gpu = match ctx {
            Some(c) => Some(GpuEngine::with_options(c, cpu, &gpu_options)?),
            None => None,
        };
        Ok(Simulation { cpu, gpu, seat: None, gpu_options })
    }

    /// A member of an ensemble (joined: the engine has its state).
    pub fn seated(cpu: &'a mut CpuEngine, seat: Seat) -> Self {
        Simulation { cpu, gpu: None, seat: Some(seat), gpu_options: GpuOptions::default() }
    }

    pub fn is_gpu(&self) -> bool {
        self.gpu.is_some() || self.seat.is_some()
    }

    /// `n` steps, stopping at the first instability.
    pub fn run(&mut self, n: u64) -> Result<(), Stop> {
        match (&mut self.gpu, &self.seat) {
            (Some(g), _) => g.run(n),
            (None, Some(s)) => s.run(n),
            (None, None) => self.cpu.run(n).map_err(Stop::Unstable),
        }
    }

    /// Bring the particle state (positions, velocities, spins, step) to the CPU side.
    pub fn sync(&mut self) {
        on_gpu(&self.gpu, &self.seat, |m, g| g.download_member(m, self.cpu));
    }

    /// The bonds as particle-id pairs (smaller first), sorted.
    pub fn bonds(&self) -> Vec<(u32, u32)> {
        on_gpu(&self.gpu, &self.seat, |m, g| g.bonds_of(m)).unwrap_or_else(|| self.cpu.bonds())
    }

    /// Neighbour-list builds so far.
    pub fn builds(&self) -> u64 {
        on_gpu(&self.gpu, &self.seat, |m, g| g.builds_of(m)).unwrap_or(self.cpu.list.builds)
    }

    /// Restart the GPU engine from the CPU engine's state (after wetting on the CPU).
    pub fn restart_gpu(&mut self) -> Result<(), GpuError> {
        if let Some(g) = self.gpu.take() {
            self.gpu = Some(GpuEngine::with_options(g.ctx, self.cpu, &self.gpu_options)?);
        }
        if let Some(s) = &self.seat {
            s.with(|m, g| g.set_member(m, self.cpu))?;
        }
        Ok(())
    }

    /// The GPU engine's state of this run, for a checkpoint (None on the CPU engine).
    pub fn save_gpu(&self) -> Option<MemberState> {
        on_gpu(&self.gpu, &self.seat, |m, g| g.save_member(m))
    }

    /// This run's GPU state from a checkpoint (`save_gpu`).
    pub fn load_gpu(&mut self, st: &MemberState) -> Result<(), GpuError> {
        match (&mut self.gpu, &self.seat) {
            (Some(g), _) => g.load_member(0, st),
            (None, Some(s)) => s.with(|m, g| g.load_member(m, st)),
            (None, None) => Err(GpuError("a GPU checkpoint needs the GPU engine".into())),
        }
    }

    /// The ensemble this run steps in: its members and this run's index there.
    pub fn ensemble(&self) -> Option<(usize, usize)> {
        self.seat.as_ref().map(|s| s.place())
    }

    /// The GPU context back, for the next run (none from an ensemble's seat).
    pub fn into_context(self) -> Option<GpuContext> {
        self.gpu.map(|g| g.ctx)
    }
}

/// `f` on a run's GPU engine and the run's index there (its own engine's member 0, or
/// its seat's place in an ensemble); None on the CPU engine.
fn on_gpu<T>(gpu: &Option<GpuEngine>, seat: &Option<Seat>, f: impl FnOnce(usize, &GpuEngine) -> T) -> Option<T> {
    match (gpu, seat) {
        (Some(g), _) => Some(f(0, g)),
        (None, Some(s)) => Some(s.with(|m, g| f(m, g))),
        (None, None) => None,
    }
}

pub mod cpu;
pub mod ensemble;
pub mod gpu;
