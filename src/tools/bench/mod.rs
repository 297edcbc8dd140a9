//! `wetdem bench`: run time against error (BENCHMARKS.md, docs/bench-full.md).
//!
//! Each benchmark scene is poured, settled and wetted once (as `wetdem run` does); every
//! variant (backend, dt, viscous treatment, skin, re-sort interval) then starts from that
//! same state and runs the same physical horizon, measured in collision times `t_col`
//! of the smallest pair. The reference is the CPU engine (f64) at the smallest dt;
//! copies of it started from positions nudged by 1e-9 `d_min` give the chaos floor: an
//! error below the floor cannot be told apart from the bed's own sensitivity.

mod errors;
mod prepare;
mod report;
mod skips;

pub use errors::*;
pub use prepare::*;
pub use report::*;
pub use skips::*;

use crate::engine::cpu::{CpuEngine, Particles};
use crate::engine::gpu::engine::{GpuOptions, Precision};
use crate::engine::gpu::{AdapterChoice, GpuContext};
use crate::engine::EngineConfig;
use crate::engine::{Simulation, Stop};
use crate::experiment::granule::{label_components, GranuleTracker};
use crate::experiment::output;
use crate::experiment::run::{setup, wet_bed, RunError};
use crate::experiment::scene::{gpu_slots_for, load_scene_or_preset, Scene};
use crate::model::drum::Drum;
use crate::model::laws::LawParams;
use crate::model::laws::{self, Viscous};
use crate::model::stability::{self, StabilityInput};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `wetdem bench` was asked to do.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// the short sweep (under 10 minutes on 2 cores) instead of the full one
    pub quick: bool,
    pub scenes: Vec<PathBuf>,
    pub out: PathBuf,
    pub force: bool,
    pub threads: usize,
    /// GPU rows: Some(adapter name filter) to include them
    pub gpu: Option<Option<String>>,
}

/// Which engine and arithmetic a variant runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    CpuF64,
    GpuF32,
    /// f64 positions and f32 forces (adapters with SHADER_F64)
    GpuMixed,
    /// the f64 kernels (adapters with SHADER_F64)
    GpuF64,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::CpuF64 => "cpu-f64",
            Backend::GpuF32 => "gpu-f32",
            Backend::GpuMixed => "gpu-mixed",
            Backend::GpuF64 => "gpu-f64",
        }
    }

    pub fn is_gpu(self) -> bool {
        self != Backend::CpuF64
    }

    /// The GPU kernels' arithmetic (None: the CPU engine).
    pub fn precision(self) -> Option<Precision> {
        match self {
            Backend::CpuF64 => None,
            Backend::GpuF32 => Some(Precision::F32),
            Backend::GpuMixed => Some(Precision::Mixed),
            Backend::GpuF64 => Some(Precision::F64),
        }
    }
}

/// One point of the sweep.
#[derive(Debug, Clone)]
pub struct Variant {
    pub label: String,
    pub backend: Backend,
    /// `t_col / dt` (an integer, so that every horizon is a whole number of steps)
    pub steps_per_collision: u64,
    pub viscous: Viscous,
    /// Verlet skin, fraction of `d_min`
    pub skin: f64,
    /// list builds between spatial re-sorts (CPU; 0 = never)
    pub reorder_steps: u64,
    /// GPU neighbour slots per particle
    pub slots: u32,
    /// GPU invocations a workgroup
    pub workgroup: u32,
    /// positions nudged by this fraction of `d_min` (chaos floor), with this seed
    pub nudge: Option<u64>,
}

/// What a variant measured.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    pub wall_seconds: f64,
    pub steps: u64,
    pub particles: usize,
    /// positions by id at the short horizon
    pub pos_short: Vec<DVec3>,
    /// kinetic + rotational energy at each sample (J)
    pub kinetic: Vec<f64>,
    /// kinetic + rotational + gravitational at the first and last sample (J)
    pub mech: (f64, f64),
    pub bonds: usize,
    pub n_g: Option<usize>,
    pub builds: u64,
    /// the run stopped as unstable: why
    pub unstable: Option<String>,
    /// the GPU lists overflowed (a capacity limit, not an instability)
    pub capacity: Option<String>,
    /// the start-up check would refuse this dt: why
    pub refused: Option<String>,
}

/// Horizons in collision times.
#[derive(Debug, Clone, Copy)]
pub struct Horizon {
    /// position error is taken here (before trajectories diverge)
    pub short: u64,
    /// energy, bonds and N_g over this
    pub long: u64,
    /// energy samples every this many t_col
    pub every: u64,
}

impl Variant {
    /// The row's label: the backend, dt, viscous treatment and skin, then what differs
    /// from the defaults.
    fn name(&self) -> String {
        let b = self.backend.name();
        let vis = match self.viscous {
            Viscous::Exponential => "exp",
            Viscous::Explicit => "expl",
            Viscous::Split => "split",
        };
        let mut s = format!("{b} t/{} {vis} skin {}", self.steps_per_collision, self.skin);
        if self.backend == Backend::CpuF64 && self.reorder_steps != 500 {
            write!(s, " reorder {}", self.reorder_steps).unwrap();
        }
        if self.backend.is_gpu() && self.slots != 32 {
            write!(s, " K {}", self.slots).unwrap();
        }
        if self.backend.is_gpu() && self.workgroup != 64 {
            write!(s, " wg {}", self.workgroup).unwrap();
        }
        if let Some(k) = self.nudge {
            write!(s, " nudged #{k}").unwrap();
        }
        s
    }
}

/// The variants of one scene. The reference comes first, then the chaos-floor copies.
/// `gpu`: GPU rows; `gpu_f64`: the mixed and f64 kernels' rows too.
pub fn variants(quick: bool, scene_viscous: Viscous, gpu: bool, gpu_f64: bool, big: bool) -> Vec<Variant> {
    let base = Variant {
        label: String::new(),
        backend: Backend::CpuF64,
        steps_per_collision: 20,
        viscous: scene_viscous,
        skin: 0.2,
        reorder_steps: 500,
        slots: 32,
        workgroup: 64,
        nudge: None,
    };
    let mut out = Vec::new();
    let mut push = |mut v: Variant| {
        v.label = v.name();
        out.push(v);
    };
    let finest = 100;
    push(Variant { steps_per_collision: finest, ..base.clone() });
    for k in 1..=if quick { 2 } else { 3 } {
        push(Variant { steps_per_collision: finest, nudge: Some(k), ..base.clone() });
    }
    let spcs: &[u64] = match (quick, big) {
        (_, true) => &[10, 20],
        (true, false) => &[5, 10, 20, 50],
        (false, false) => &[5, 8, 10, 15, 20, 30, 50],
    };
    for &spc in spcs {
        for viscous in [Viscous::Exponential, Viscous::Explicit] {
            push(Variant { steps_per_collision: spc, viscous, ..base.clone() });
        }
    }
    if !big {
        let skins: &[f64] = if quick { &[0.05, 0.5, 1.0] } else { &[0.05, 0.1, 0.5, 1.0] };
        for &skin in skins {
            push(Variant { skin, ..base.clone() });
        }
        let reorders: &[u64] = if quick { &[0, 50] } else { &[0, 50, 5000] };
        for &reorder_steps in reorders {
            push(Variant { reorder_steps, ..base.clone() });
        }
    }
    if gpu {
        let g = Variant { backend: Backend::GpuF32, ..base.clone() };
        push(g.clone());
        if !big {
            push(Variant { skin: 0.5, ..g.clone() });
            push(Variant { steps_per_collision: 10, ..g.clone() });
            let sizes: &[u32] = if quick { &[] } else { &[32, 128, 256] };
            for &workgroup in sizes {
                push(Variant { workgroup, ..g.clone() });
            }
            if !quick {
                push(Variant { skin: 1.0, ..g.clone() });
            }
        }
        if gpu_f64 {
            // The precision knob of the runtime-versus-error study: mixed (f64 positions)
            // and f64 kernels at the default dt; the full sweep adds them and f32 at
            // t_col/50 (on a software adapter those three rows were a third of the quick
            // look's time).
            let fine = !big && !quick;
            for backend in [Backend::GpuMixed, Backend::GpuF64] {
                let g = Variant { backend, ..base.clone() };
                push(g.clone());
                if fine {
                    push(Variant { steps_per_collision: 50, ..g.clone() });
                }
            }
            if fine {
                push(Variant { steps_per_collision: 50, backend: Backend::GpuF32, ..base.clone() });
            }
        }
    }
    out
}

/// Run the sweep, write `bench.csv`, `bench.md` and `bench.png` into `opts.out`.
pub fn bench(opts: &BenchOptions) -> Result<Vec<Row>, RunError> {
    output::prepare_dir(&opts.out, opts.force).map_err(RunError::BadInput)?;
    let mut ctx = bench_context(opts);
    let h = if opts.quick {
        Horizon { short: 5, long: 100, every: 10 }
    } else {
        Horizon { short: 5, long: 300, every: 20 }
    };
    let mut rows: Vec<Row> = Vec::new();
    let mut skips: Vec<SkipRow> = Vec::new();
    let started = Instant::now();
    for path in &opts.scenes {
        let pr = prepare(path, opts.threads)?;
        let big = pr.p.len() > 20_000;
        eprintln!(
            "bench: {} ({} particles, t_col {:.3e} s) prepared in {:.1} s",
            pr.name,
            pr.p.len(),
            pr.t_col,
            pr.prepare_seconds
        );
        rows.extend(scene_rows(&pr, opts, h, big, &mut ctx)?);
        // Skips on the 5000-particle beds (a rebuild every step of 50 000 particles on
        // the software adapter alone would take minutes).
        let steps = if opts.quick { 1000 } else { 5000 };
        let sk = if big { Vec::new() } else { skip_rows(&pr, steps, opts.threads, &mut ctx, opts.quick) };
        for r in &sk {
            eprintln!(
                "  skip: {:<62} {:7.3} s vs {:7.3} s  difference {:.1e} d_min",
                r.skip, r.seconds_with, r.seconds_without, r.max_difference
            );
        }
        skips.extend(sk);
        // Written after every scene, whole: a long sweep keeps what it measured.
        let io = |e: std::io::Error| RunError::Other(format!("writing to {}: {e}", opts.out.display()));
        output::write_atomic(&opts.out.join("bench.csv"), csv(&rows).as_bytes()).map_err(io)?;
        output::write_atomic(&opts.out.join("bench.md"), markdown(&rows).as_bytes()).map_err(io)?;
        output::write_atomic(&opts.out.join("skips.md"), skip_markdown(&skips, steps).as_bytes()).map_err(io)?;
    }
    plot(&rows, &opts.out.join("bench.png")).map_err(|e| RunError::Other(format!("error: plotting: {e}")))?;
    eprintln!("bench: {} variants in {:.0} s", rows.len(), started.elapsed().as_secs_f64());
    Ok(rows)
}

/// The GPU of the GPU rows: with SHADER_F64 where the adapter has it (the f64 kernels'
/// rows), else without; none (and a note) when no adapter is found.
fn bench_context(opts: &BenchOptions) -> Option<GpuContext> {
    let name = opts.gpu.as_ref()?;
    let choice = AdapterChoice { name: name.clone(), allow_software: true };
    match GpuContext::new(&choice, true).or_else(|_| GpuContext::new(&choice, false)) {
        Ok(c) => {
            eprintln!("bench: GPU rows on {}", c.adapter.name);
            Some(c)
        }
        Err(e) => {
            eprintln!("bench: no GPU rows ({e})");
            None
        }
    }
}

/// Every variant of one prepared scene, its errors against the first (the reference:
/// CPU f64 at t_col/100).
fn scene_rows(
    pr: &Prepared,
    opts: &BenchOptions,
    h: Horizon,
    big: bool,
    ctx: &mut Option<GpuContext>,
) -> Result<Vec<Row>, RunError> {
    let f64 = ctx.as_ref().is_some_and(|c| c.device.features().contains(wgpu::Features::SHADER_F64));
    let mut vs = variants(opts.quick, pr.treatment.viscous, ctx.is_some(), f64, big);
    for v in vs.iter_mut().filter(|v| v.slots == 32) {
        v.slots = gpu_slots_for(&pr.scene);
    }
    let mut rows = Vec::new();
    let mut reference: Option<Outcome> = None;
    for v in vs {
        let o = run_variant(pr, &v, h, opts.threads, ctx).map_err(|e| RunError::Other(format!("error: {e}")))?;
        let is_reference = v.steps_per_collision == 100 && v.backend == Backend::CpuF64 && v.skin == 0.2 && {
            v.reorder_steps == 500 && v.viscous == pr.treatment.viscous
        };
        let mut errors = match &reference {
            Some(r) => errors(&o, r, pr.d_min),
            None => Errors::default(),
        };
        errors.restitution = restitution_error(pr, &v);
        eprintln!(
            "  {:<40} {:>9.3e} particle-steps/s  {:6.2} s  pos {:<10} KE {:<10}{}",
            v.label,
            if o.wall_seconds > 0.0 { o.particles as f64 * o.steps as f64 / o.wall_seconds } else { 0.0 },
            o.wall_seconds,
            opt(errors.pos),
            opt(errors.kinetic),
            o.unstable
                .as_ref()
                .map(|u| format!("  UNSTABLE: {u}"))
                .or(o.capacity.as_ref().map(|c| format!("  STOPPED: {c}")))
                .unwrap_or_default()
        );
        if reference.is_none() {
            reference = Some(o.clone());
        }
        rows.push(Row { scene: pr.name.clone(), variant: v, outcome: o, errors, is_reference });
    }
    Ok(rows)
}
