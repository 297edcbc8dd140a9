//! `wetdem bench`: run time against error (BENCHMARKS.md, docs/bench-full.md).
//!
//! Each benchmark scene is poured, settled and wetted once (as `wetdem run` does); every
//! variant (backend, dt, viscous treatment, skin, re-sort interval) then starts from that
//! same state and runs the same physical horizon, measured in collision times `t_col`
//! of the smallest pair. The reference is the CPU engine (f64) at the smallest dt;
//! copies of it started from positions nudged by 1e-9 `d_min` give the chaos floor: an
//! error below the floor cannot be told apart from the bed's own sensitivity.

use crate::engine::cpu::{CpuEngine, Particles};
use crate::engine::gpu::engine::GpuOptions;
use crate::engine::gpu::{AdapterChoice, GpuContext};
use crate::engine::EngineConfig;
use crate::engine::{Simulation, Stop};
use crate::experiment::granule::{label_components, GranuleTracker};
use crate::experiment::output;
use crate::experiment::run::{setup, wet_bed, RunError};
use crate::experiment::scene::{load_scene_or_preset, Scene};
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
    /// the f64 kernels (adapters with SHADER_F64)
    GpuF64,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::CpuF64 => "cpu-f64",
            Backend::GpuF32 => "gpu-f32",
            Backend::GpuF64 => "gpu-f64",
        }
    }

    pub fn is_gpu(self) -> bool {
        self != Backend::CpuF64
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
    pub reorder_every: u64,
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

/// A scene poured, settled and wetted: the common start of every variant.
pub struct Prepared {
    pub name: String,
    pub scene: Scene,
    pub p: Particles,
    pub drum: Option<Drum>,
    pub seed: Option<Vec<u32>>,
    pub d_min: f64,
    pub t_col: f64,
    pub prepare_seconds: f64,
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

/// Pour, settle and wet a scene on the CPU engine, then hand its state over (the drum
/// keeps turning from where it was).
pub fn prepare(path: &Path, threads: usize) -> Result<Prepared, RunError> {
    prepare_overridden(path, &[], threads)
}

/// `prepare` with `--set`-style overrides of the scene's keys.
pub fn prepare_overridden(path: &Path, sets: &[String], threads: usize) -> Result<Prepared, RunError> {
    let (scene, src) = load_scene_or_preset(path, sets)?;
    let t = Instant::now();
    let mut st = setup(&scene, &src)?;
    st.engine.set_threads(threads);
    let mut seed = None;
    if let Some(plan) = st.bed.clone() {
        st.engine
            .run(plan.settle_steps)
            .map_err(|i| RunError::Unstable(format!("error: settling {}: {i}", src.name)))?;
        seed = wet_bed(&mut st.engine, &plan).map(|s| s.0);
    }
    let e = &st.engine;
    let mut drum = e.drum.clone();
    if let Some(d) = &mut drum {
        d.phase0 = d.phase(e.time);
    }
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
    Ok(Prepared {
        name,
        p: e.p.clone(),
        drum,
        seed,
        d_min: st.d_min,
        t_col: 0.0,
        scene,
        prepare_seconds: t.elapsed().as_secs_f64(),
    }
    .with_collision_time())
}

impl Prepared {
    /// Set `t_col`, the collision time of the smallest pair (docs/model.md 6).
    fn with_collision_time(mut self) -> Prepared {
        self.t_col = self.margins(1.0, self.scene.time.viscous).collision_time;
        self
    }

    /// A CPU engine at the variant's numerics, in the prepared state (time 0).
    pub fn engine(&self, v: &Variant, threads: usize) -> CpuEngine {
        let dt = self.t_col / v.steps_per_collision as f64;
        self.engine_at(dt, v.viscous, v.skin, v.reorder_every, v.nudge, threads)
    }

    /// A CPU engine in the prepared state (time 0) at `dt` (s), skin in `d_min`, with
    /// positions nudged by 1e-9 `d_min` from `nudge`'s seed when given.
    pub fn engine_at(
        &self,
        dt: f64,
        viscous: Viscous,
        skin: f64,
        reorder_every: u64,
        nudge: Option<u64>,
        threads: usize,
    ) -> CpuEngine {
        let s = &self.scene;
        let params = LawParams::new(&s.material, &s.liquid, self.d_min, dt, viscous, DVec3::from_array(s.gravity));
        let mut p = self.p.clone();
        if let Some(seed) = nudge {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            for x in &mut p.pos {
                *x += (DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0 - DVec3::ONE) * (1e-9 * self.d_min);
            }
        }
        let config = EngineConfig {
            density: s.material.density,
            liquid_content: s.liquid.liquid_content,
            skin: skin * self.d_min,
            threads,
            reorder_every,
        };
        let mut e = CpuEngine::new(p, params, self.drum.clone(), &config);
        if self.seed.is_some() {
            // The prepared state is the wetted bed: its bridges again (the same rule on
            // the same positions gives the same set).
            e.bond_wetted();
        }
        e
    }

    /// docs/model.md 6's margins of this bed at `dt` (all particles counted wet when any is,
    /// as the start-up check does for a bed that will be wetted).
    pub fn margins(&self, dt: f64, viscous: Viscous) -> stability::Margins {
        let all_wet = vec![true; self.p.len()];
        let wet = if self.p.wet.iter().any(|&w| w) { &all_wet } else { &self.p.wet };
        let s = &self.scene;
        let input =
            StabilityInput::new(&s.material, &s.liquid, &self.p.radius, wet, self.d_min, self.drum.is_some(), viscous);
        stability::margins(&input, dt)
    }

    /// Whether docs/model.md 6's start-up check would refuse the variant's dt, and why.
    fn refusal(&self, v: &Variant) -> Option<String> {
        let margins = self.margins(self.t_col / v.steps_per_collision as f64, v.viscous);
        stability::refusal(&margins, v.viscous)
    }
}

/// Kinetic + rotational and gravitational energy (J) of the particle states.
fn energies(e: &CpuEngine) -> (f64, f64) {
    let en = e.energy_without_springs();
    (en.kinetic + en.rotational, en.gravitational)
}

/// Run one variant over the horizon. `ctx` is taken for GPU variants and given back.
pub fn run_variant(
    pr: &Prepared,
    v: &Variant,
    h: Horizon,
    threads: usize,
    ctx: &mut Option<GpuContext>,
) -> Result<Outcome, String> {
    let mut e = pr.engine(v, threads);
    let n = e.len();
    let mut out = Outcome { particles: n, refused: pr.refusal(v), ..Default::default() };
    let gpu_ctx = match v.backend {
        Backend::CpuF64 => None,
        Backend::GpuF32 | Backend::GpuF64 => Some(ctx.take().ok_or("no GPU adapter")?),
    };
    let opt =
        GpuOptions { slots: v.slots, workgroup: v.workgroup, f64: v.backend == Backend::GpuF64, ..Default::default() };
    let mut tracker = pr.seed.as_ref().map(|s| GranuleTracker::new(n, s));
    let wet = e.wet_by_id();
    let mut sim = Simulation::new(&mut e, gpu_ctx, opt).map_err(|e| e.to_string())?;
    let spc = v.steps_per_collision;
    let mut done_tc = 0;
    let (k0, g0) = energies(sim.cpu);
    out.kinetic.push(k0);
    out.mech.0 = k0 + g0;
    while done_tc < h.long {
        // To the next sample (and the short horizon on the way).
        let next = if done_tc < h.short { h.short.min(h.every) } else { (done_tc / h.every + 1) * h.every };
        let next = next.min(h.long);
        let t = Instant::now();
        let r = sim.run((next - done_tc) * spc);
        out.wall_seconds += t.elapsed().as_secs_f64();
        match r {
            Err(Stop::Unstable(i)) => {
                out.unstable = Some(i.to_string());
                break;
            }
            Err(Stop::Capacity(m)) => {
                out.capacity = Some(m);
                break;
            }
            Ok(()) => {}
        }
        out.steps += (next - done_tc) * spc;
        done_tc = next;
        sim.sync();
        if done_tc == h.short {
            let idx = sim.cpu.index_of_id();
            out.pos_short = idx.iter().map(|&i| sim.cpu.p.pos[i]).collect();
        }
        if done_tc % h.every == 0 || done_tc == h.long {
            let (k, g) = energies(sim.cpu);
            out.kinetic.push(k);
            out.mech.1 = k + g;
            let bonds = sim.bonds();
            out.bonds = bonds.len();
            if let Some(t) = &mut tracker {
                out.n_g = Some(t.sample(&label_components(n, &bonds), &wet, bonds.len()).n_g);
            }
        }
    }
    out.builds = sim.builds();
    if let Some(c) = sim.into_context() {
        *ctx = Some(c);
    }
    Ok(out)
}

impl Variant {
    /// The row's label: the backend, dt, viscous treatment and skin, then what differs
    /// from the defaults.
    fn name(&self) -> String {
        let b = self.backend.name();
        let vis = match self.viscous {
            Viscous::Exponential => "exp",
            Viscous::Explicit => "expl",
        };
        let mut s = format!("{b} t/{} {vis} skin {}", self.steps_per_collision, self.skin);
        if self.backend == Backend::CpuF64 && self.reorder_every != 10 {
            write!(s, " reorder {}", self.reorder_every).unwrap();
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
/// `gpu`: GPU rows; `gpu_f64`: the f64 kernels' rows too.
pub fn variants(quick: bool, scene_viscous: Viscous, gpu: bool, gpu_f64: bool, big: bool) -> Vec<Variant> {
    let base = Variant {
        label: String::new(),
        backend: Backend::CpuF64,
        steps_per_collision: 20,
        viscous: scene_viscous,
        skin: 0.2,
        reorder_every: 10,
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
        let reorders: &[u64] = if quick { &[0, 1] } else { &[0, 1, 100] };
        for &reorder_every in reorders {
            push(Variant { reorder_every, ..base.clone() });
        }
    }
    if gpu {
        let g = Variant { backend: Backend::GpuF32, ..base.clone() };
        push(g.clone());
        if !big {
            push(Variant { skin: 0.5, ..g.clone() });
            push(Variant { steps_per_collision: 10, ..g.clone() });
            let sizes: &[u32] = if quick { &[256] } else { &[32, 128, 256] };
            for &workgroup in sizes {
                push(Variant { workgroup, ..g.clone() });
            }
            if !quick {
                push(Variant { skin: 1.0, ..g.clone() });
            }
        }
        if gpu_f64 {
            // The precision knob of the runtime-versus-error study: f64 kernels at the
            // default dt and at the finest dt of the f32 rows' comparison.
            let g = Variant { backend: Backend::GpuF64, ..base.clone() };
            push(g.clone());
            if !big {
                push(Variant { steps_per_collision: 50, ..g.clone() });
                push(Variant { steps_per_collision: 50, backend: Backend::GpuF32, ..base.clone() });
            }
        }
    }
    out
}

/// Errors of an outcome against the reference (None where not defined).
#[derive(Debug, Clone, Copy, Default)]
pub struct Errors {
    /// RMS position difference at the short horizon / d_min
    pub pos: Option<f64>,
    /// relative error of the time-mean kinetic (+ rotational) energy
    pub kinetic: Option<f64>,
    /// error of the change of mechanical energy over the horizon, relative to the
    /// larger of the reference's change and its mean kinetic energy
    pub energy_change: Option<f64>,
    /// relative error of the bond count at the end
    pub bonds: Option<f64>,
    /// relative error of N_g at the end
    pub n_g: Option<f64>,
    /// |e - e_exact| of a head-on collision of two d_min spheres at this dt
    pub restitution: Option<f64>,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

pub fn errors(o: &Outcome, r: &Outcome, d_min: f64) -> Errors {
    if o.unstable.is_some() || o.capacity.is_some() {
        return Errors::default();
    }
    let pos = (o.pos_short.len() == r.pos_short.len() && !r.pos_short.is_empty()).then(|| {
        let s: f64 = o.pos_short.iter().zip(&r.pos_short).map(|(a, b)| (*a - *b).length_squared()).sum();
        (s / o.pos_short.len() as f64).sqrt() / d_min
    });
    let (km, kr) = (mean(&o.kinetic), mean(&r.kinetic));
    let kinetic = (kr > 0.0).then(|| (km - kr).abs() / kr);
    let (dv, dr) = (o.mech.1 - o.mech.0, r.mech.1 - r.mech.0);
    let scale = dr.abs().max(kr);
    let energy_change = (scale > 0.0).then(|| (dv - dr).abs() / scale);
    let bonds = (r.bonds > 0).then(|| (o.bonds as f64 - r.bonds as f64).abs() / r.bonds as f64);
    let n_g = match (o.n_g, r.n_g) {
        (Some(a), Some(b)) if b > 0 => Some((a as f64 - b as f64).abs() / b as f64),
        _ => None,
    };
    Errors { pos, kinetic, energy_change, bonds, n_g, restitution: None }
}

/// Restitution error of a head-on collision of two spheres of the scene's smallest
/// diameter at this variant's dt and viscous treatment (CPU engine), against
/// `exp(-zeta pi / sqrt(1 - zeta^2))` (0 when overdamped).
pub fn restitution_error(pr: &Prepared, v: &Variant) -> Option<f64> {
    let s = &pr.scene;
    let m = &s.material;
    let r = 0.5 * pr.d_min;
    let mass = laws::sphere_mass(m.density, r);
    let meff = 0.5 * mass;
    let w0 = (m.kn / meff).sqrt();
    let zeta = m.gamma_n / (2.0 * (m.kn * meff).sqrt());
    let exact = if zeta < 1.0 { (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp() } else { 0.0 };
    let t_col = std::f64::consts::PI / w0;
    let dt = t_col / v.steps_per_collision as f64;
    let mut prm = LawParams::new(m, &s.liquid, pr.d_min, dt, v.viscous, DVec3::ZERO);
    prm.friction = 0.0;
    let mut p = Particles::default();
    let v0 = 1e-3 * w0 * r; // a small approach speed: overlap 1e-3 r
    p.push(DVec3::new(-r - 0.1 * v0 * t_col, 0.0, 0.0), DVec3::new(0.5 * v0, 0.0, 0.0), DVec3::ZERO, r, false);
    p.push(DVec3::new(r + 0.1 * v0 * t_col, 0.0, 0.0), DVec3::new(-0.5 * v0, 0.0, 0.0), DVec3::ZERO, r, false);
    let mut e = CpuEngine::new(p, prm, None, &EngineConfig::new(m.density, s.liquid.liquid_content, 0.2 * pr.d_min));
    let limit = (20.0 * t_col / dt) as u64;
    for _ in 0..limit {
        if e.step().is_err() {
            return None;
        }
        let gap = (e.p.pos[1] - e.p.pos[0]).length() - 2.0 * r;
        if gap > 0.0 && e.p.pos[1].x > 0.0 && (e.p.vel[1].x - e.p.vel[0].x) > 0.0 {
            break;
        }
    }
    let sep = (e.p.vel[1].x - e.p.vel[0].x).max(0.0);
    Some((sep / v0 - exact).abs())
}

/// One row of the result table.
pub struct Row {
    pub scene: String,
    pub variant: Variant,
    pub outcome: Outcome,
    pub errors: Errors,
    /// the row is the reference or a chaos-floor copy
    pub is_reference: bool,
}

impl Row {
    pub fn seconds_per_step(&self) -> f64 {
        self.outcome.wall_seconds / self.outcome.steps.max(1) as f64
    }
    pub fn particle_steps_per_second(&self) -> f64 {
        if self.outcome.wall_seconds > 0.0 {
            self.outcome.particles as f64 * self.outcome.steps as f64 / self.outcome.wall_seconds
        } else {
            0.0
        }
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3e}")).unwrap_or_default()
}

impl Errors {
    /// The error columns in table order (empty where undefined), for the CSV and the
    /// Markdown table alike.
    fn cells(&self) -> [String; 6] {
        [self.pos, self.kinetic, self.energy_change, self.bonds, self.n_g, self.restitution].map(opt)
    }
}

pub const CSV_HEADER: &str =
    "scene,variant,backend,steps_per_collision,viscous,skin,reorder_every,slots,workgroup,nudged,\
particles,steps,wall_seconds,seconds_per_step,particle_steps_per_second,list_builds,status,refused,\
pos_err_dmin,kinetic_err,energy_change_err,bonds_err,n_g_err,restitution_err,bonds,n_g";

pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for r in rows {
        let v = &r.variant;
        let o = &r.outcome;
        let e = &r.errors;
        writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.4},{:.4e},{:.4e},{},{},{},{},{},{}",
            r.scene,
            v.label,
            v.backend.name(),
            v.steps_per_collision,
            match v.viscous {
                Viscous::Exponential => "exponential",
                Viscous::Explicit => "explicit",
            },
            v.skin,
            v.reorder_every,
            v.slots,
            v.workgroup,
            v.nudge.is_some(),
            o.particles,
            o.steps,
            o.wall_seconds,
            r.seconds_per_step(),
            r.particle_steps_per_second(),
            o.builds,
            if o.unstable.is_some() {
                "unstable"
            } else if o.capacity.is_some() {
                "gpu-lists-full"
            } else {
                "ok"
            },
            o.refused.is_some(),
            e.cells().join(","),
            o.bonds,
            o.n_g.map(|x| x.to_string()).unwrap_or_default(),
        )
        .unwrap();
    }
    s
}

/// The Markdown table for BENCHMARKS.md.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| scene | variant | particle-steps/s | wall s (horizon) | builds | pos err / d_min | KE err | dE err | bonds err | N_g err | restitution err | note |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in rows {
        let e = &r.errors;
        let note = match (&r.outcome.unstable, &r.outcome.refused, r.is_reference && r.variant.nudge.is_none()) {
            _ if r.outcome.capacity.is_some() => "GPU lists full (raise numerics.gpu_slots)",
            (Some(_), Some(_), _) => "unstable (refused at start-up)",
            (Some(_), None, _) => "unstable (NOT refused)",
            (None, Some(_), _) => "refused at start-up, ran",
            (None, None, true) => "reference",
            (None, None, false) if r.variant.nudge.is_some() => "chaos floor",
            _ => "",
        };
        writeln!(
            s,
            "| {} | {} | {:.3e} | {:.2} | {} | {} | {} |",
            r.scene,
            r.variant.label,
            r.particle_steps_per_second(),
            r.outcome.wall_seconds,
            r.outcome.builds,
            e.cells().join(" | "),
            note
        )
        .unwrap();
    }
    s
}

/// Indices of the rows on the Pareto front of (cost, error): no other row is both
/// cheaper and more accurate.
pub fn pareto(points: &[(usize, f64, f64)]) -> Vec<usize> {
    let mut front = Vec::new();
    for &(i, c, e) in points {
        let dominated = points.iter().any(|&(j, c2, e2)| j != i && c2 <= c && e2 <= e && (c2 < c || e2 < e));
        if !dominated {
            front.push(i);
        }
    }
    front
}

/// The run-time-against-error plot: one panel per scene and error, wall seconds for the
/// horizon against the error, the Pareto front joined, the chaos floor dashed.
pub fn plot(rows: &[Row], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    use plotters::style::{register_font, FontStyle};
    let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    type Panel = (&'static str, fn(&Errors) -> Option<f64>);
    let panels: [Panel; 2] =
        [("position error / d_min (short horizon)", |e| e.pos), ("kinetic energy error (relative)", |e| e.kinetic)];
    let (w, h) = (1400u32, 360 * scenes.len() as u32);
    // Written whole: to a temporary name with the encoder's extension, then renamed.
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((scenes.len(), 2));
        for (si, scene) in scenes.iter().enumerate() {
            for (pi, (title, f)) in panels.iter().enumerate() {
                draw_panel(&areas[si * 2 + pi], rows, scene, title, *f)?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    std::fs::rename(&tmp, path).map_err(|e| e.to_string())
}

/// One panel of `plot`: one scene's rows, error against wall seconds, the Pareto front
/// and the chaos floor (the nudged copies' spread).
fn draw_panel(
    area: &plotters::drawing::DrawingArea<plotters::prelude::BitMapBackend, plotters::coord::Shift>,
    rows: &[Row],
    scene: &str,
    title: &str,
    f: fn(&Errors) -> Option<f64>,
) -> Result<(), String> {
    use plotters::prelude::*;
    let pts: Vec<(usize, f64, f64)> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.scene == scene && !r.is_reference)
        .filter_map(|(i, r)| f(&r.errors).filter(|e| *e > 0.0).map(|e| (i, r.outcome.wall_seconds, e)))
        .collect();
    let floor: Vec<f64> =
        rows.iter().filter(|r| r.scene == scene && r.variant.nudge.is_some()).filter_map(|r| f(&r.errors)).collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, 0.0f64, f64::MAX, 0.0f64);
    for &(_, x, y) in &pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    for &y in &floor {
        if y > 0.0 {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{scene}: {title}"), ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), (y0 / 3.0..y1 * 3.0).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("wall seconds for the horizon")
        .x_label_formatter(&|x| format!("{x:.2}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(|e| e.to_string())?;
    let front = pareto(&pts);
    let mut fp: Vec<(f64, f64)> = pts.iter().filter(|p| front.contains(&p.0)).map(|&(_, x, y)| (x, y)).collect();
    fp.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart.draw_series(LineSeries::new(fp, RED.stroke_width(2))).map_err(|e| e.to_string())?;
    if let Some(fl) = floor.iter().cloned().filter(|y| *y > 0.0).reduce(f64::max) {
        chart
            .draw_series(DashedLineSeries::new(vec![(x0 / 1.5, fl), (x1 * 1.5, fl)], 6, 4, BLACK.into()))
            .map_err(|e| e.to_string())?;
    }
    for &(i, x, y) in &pts {
        let r = &rows[i];
        let color = match (r.variant.backend, r.variant.viscous) {
            (Backend::GpuF32, _) => GREEN.to_rgba(),
            (Backend::GpuF64, _) => CYAN.to_rgba(),
            (_, Viscous::Explicit) => MAGENTA.to_rgba(),
            _ => BLUE.to_rgba(),
        };
        chart.draw_series(std::iter::once(Circle::new((x, y), 4, color.filled()))).map_err(|e| e.to_string())?;
        let short = r.variant.label.replace("cpu-f64 ", "").replace("gpu-f32 ", "gpu ");
        chart.draw_series(std::iter::once(Text::new(short, (x, y), ("sans-serif", 10)))).map_err(|e| e.to_string())?;
    }
    Ok(())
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
        let sk = if big { Vec::new() } else { skip_rows(&pr, steps, opts.threads, &mut ctx) };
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
    let mut vs = variants(opts.quick, pr.scene.time.viscous, ctx.is_some(), f64, big);
    for v in vs.iter_mut().filter(|v| v.slots == 32) {
        v.slots = pr.scene.numerics.gpu_slots;
    }
    let mut rows = Vec::new();
    let mut reference: Option<Outcome> = None;
    for v in vs {
        let o = run_variant(pr, &v, h, opts.threads, ctx).map_err(|e| RunError::Other(format!("error: {e}")))?;
        let is_reference = v.steps_per_collision == 100 && v.backend == Backend::CpuF64 && v.skin == 0.2 && {
            v.reorder_every == 10 && v.viscous == pr.scene.time.viscous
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

/// One skip measured: the same bed and steps with and without it.
pub struct SkipRow {
    pub scene: String,
    pub skip: String,
    pub seconds_with: f64,
    pub seconds_without: f64,
    /// largest position difference between the two runs / d_min
    pub max_difference: f64,
}

/// A timed run: its seconds, and the positions by id where it stayed stable.
type Timed = (f64, Option<Vec<DVec3>>);

/// The skips of a dry bed, each timed against the same run without it over `steps`
/// steps at t_col/20: the bond passes (CPU) and the WET specialisation (GPU), and list
/// rebuilds only past half the skin against a rebuild every step (both engines).
pub fn skip_rows(pr: &Prepared, steps: u64, threads: usize, ctx: &mut Option<GpuContext>) -> Vec<SkipRow> {
    let dt = pr.t_col / 20.0;
    let viscous = pr.scene.time.viscous;
    let (dry, gpu) = (!pr.p.wet.iter().any(|&w| w), ctx.is_some());
    // One timed run on the CPU engine, or on the GPU engine with the context (given back
    // after): the skin, and `all` the liquid passes kept in a dry bed.
    let mut run = |gpu: bool, skin: f64, all: bool| -> Timed {
        let mut e = pr.engine_at(dt, viscous, skin, 10, None, threads);
        if all {
            e.run_all_passes();
        }
        let c = match gpu {
            true => match ctx.take() {
                Some(c) => Some(c),
                None => return (f64::NAN, None),
            },
            false => None,
        };
        let opt = GpuOptions { slots: pr.scene.numerics.gpu_slots, all_passes: all, ..Default::default() };
        let Ok(mut sim) = Simulation::new(&mut e, c, opt) else { return (f64::NAN, None) };
        let t = Instant::now();
        let ok = sim.run(steps).is_ok();
        let s = t.elapsed().as_secs_f64();
        sim.sync();
        if gpu {
            *ctx = sim.into_context();
        }
        (s, ok.then(|| by_id(&e)))
    };
    let mut measured: Vec<(&str, Timed, Timed)> = Vec::new();
    if dry {
        measured.push(("CPU: no bond passes in a dry bed", run(false, 0.2, false), run(false, 0.2, true)));
    }
    // A skin of 1e-9 d_min: every step moves some particle past half of it.
    measured.push((
        "CPU: rebuild only past half the skin (0.2 d_min) vs every step",
        run(false, 0.2, false),
        run(false, 1e-9, false),
    ));
    if gpu {
        if dry {
            let (a, b) = (run(true, 0.2, false), run(true, 0.2, true));
            measured.push(("GPU: WET = false (no bond/count passes, no liquid branch)", a, b));
        }
        let (a, b) = (run(true, 0.2, false), run(true, 1e-9, false));
        measured.push(("GPU: rebuild only past half the skin (0.2 d_min) vs every step", a, b));
    }
    measured
        .into_iter()
        .map(|(skip, with, without)| SkipRow {
            scene: pr.name.clone(),
            skip: skip.into(),
            seconds_with: with.0,
            seconds_without: without.0,
            max_difference: match (&with.1, &without.1) {
                (Some(a), Some(b)) => a.iter().zip(b).map(|(x, y)| (*x - *y).length()).fold(0.0, f64::max) / pr.d_min,
                _ => f64::NAN,
            },
        })
        .collect()
}

fn by_id(e: &CpuEngine) -> Vec<DVec3> {
    e.index_of_id().iter().map(|&i| e.p.pos[i]).collect()
}

/// The skips as a Markdown table.
pub fn skip_markdown(rows: &[SkipRow], steps: u64) -> String {
    let mut s = format!(
        "| scene | skip ({steps} steps at t_col/20) | s with | s without | saved | max position difference / d_min |\n| --- | --- | --- | --- | --- | --- |\n"
    );
    for r in rows {
        writeln!(
            s,
            "| {} | {} | {:.3} | {:.3} | {:.2}x | {:.1e} |",
            r.scene,
            r.skip,
            r.seconds_with,
            r.seconds_without,
            r.seconds_without / r.seconds_with,
            r.max_difference
        )
        .unwrap();
    }
    s
}
