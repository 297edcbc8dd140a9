//! `wetdem run`: from a validated scene to the outputs. `setup` turns a scene into an
//! engine (drum, bed, dt, stability checks); `execute` settles the bed, wets it, steps,
//! samples granules and writes the files.

use crate::bed;
use crate::cpu::{liquid_in_bonds_and_films, Engine, Params, Particles};
use crate::drum::Drum;
use crate::gpu::engine::{GpuEngine, GpuOptions, GpuStop};
use crate::gpu::{AdapterChoice, GpuContext};
use crate::granule::{label_components, GranuleTracker};
use crate::output::{self, GranuleLog};
use crate::scene::{Dt, GpuPrecision, Scene, SceneError, Source};
use crate::stability::{self, Margins, StabilityInput};
use glam::DVec3;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How a run failed, with its exit code (docs/scene.md).
#[derive(Debug)]
pub enum RunError {
    /// exit 2
    BadInput(String),
    /// exit 3
    Unstable(String),
    /// exit 1
    Other(String),
}

impl RunError {
    pub fn exit_code(&self) -> i32 {
        match self {
            RunError::BadInput(_) => 2,
            RunError::Unstable(_) => 3,
            RunError::Other(_) => 1,
        }
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::BadInput(m) | RunError::Unstable(m) | RunError::Other(m) => f.write_str(m),
        }
    }
}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::BadInput(format!("error: {e}"))
    }
}

/// The bed part of a setup: what to do before the measured run.
#[derive(Debug, Clone)]
pub struct BedPlan {
    pub settle_steps: u64,
    pub granule: usize,
    pub free_wet: usize,
    pub seed: u64,
    pub d_min: f64,
    pub size_ratio: f64,
    pub class_diameters: Vec<f64>,
    pub class_counts: Vec<usize>,
}

/// A scene made concrete.
pub struct Setup {
    pub engine: Engine,
    pub margins: Margins,
    pub dt: f64,
    pub steps: u64,
    pub steps_per_rotation: Option<f64>,
    pub sample_every: Option<u64>,
    pub bed: Option<BedPlan>,
    /// smallest diameter (m)
    pub d_min: f64,
}

/// Build the engine for a scene; every error names the key at fault.
pub fn setup(s: &Scene, src: &Source) -> Result<Setup, SceneError> {
    let g = DVec3::from_array(s.gravity);
    let mut particles = Particles::default();
    let mut drum = None;
    let mut bed_plan = None;
    if let Some(ds) = &s.drum {
        // Drum size: given, or from the bed's fill.
        let (diameter, length) = match (&s.bed, ds.diameter) {
            (Some(b), d) => {
                let dia = bed::class_diameters(b.d_min, b.size_ratio, b.classes);
                if b.classes == 1 && b.size_ratio != 1.0 {
                    return Err(
                        src.error("bed.classes", "one size class needs bed.size_ratio = 1 (or give 2 or more classes)")
                    );
                }
                let counts = bed::class_counts(b.count, &dia);
                let solid = bed::solid_volume(&dia, &counts);
                let dd = match (d, b.fill) {
                    (Some(d), Some(f)) => {
                        let want = bed::diameter_for_fill(solid, f, ds.length);
                        if (d / want - 1.0).abs() > 0.05 {
                            return Err(src.error(
                                "drum.diameter",
                                format!("{d:.4e} m disagrees with bed.fill = {f} (which needs {want:.4e} m for bed.count = {}); give only one of them", b.count),
                            ));
                        }
                        d
                    }
                    (Some(d), None) => d,
                    (None, Some(f)) => bed::diameter_for_fill(solid, f, ds.length),
                    (None, None) => unreachable!("validated"),
                };
                bed_plan = Some(BedPlan {
                    settle_steps: 0,
                    granule: b.granule,
                    free_wet: b.free_wet,
                    seed: b.seed,
                    d_min: b.d_min,
                    size_ratio: b.size_ratio,
                    class_diameters: dia,
                    class_counts: counts,
                });
                (dd, ds.length.unwrap_or(dd))
            }
            (None, Some(d)) => (d, ds.length.unwrap_or(d)),
            (None, None) => unreachable!("validated"),
        };
        let omega = match (ds.omega, ds.froude) {
            (Some(w), _) => w,
            (None, fr) => {
                let fr = fr.unwrap_or(0.5);
                if g.length() == 0.0 && fr > 0.0 {
                    return Err(
                        src.error("drum.froude", "a Froude number needs gravity; give drum.omega (rad/s) instead")
                    );
                }
                Drum::omega_from_froude(fr, g.length(), diameter)
            }
        };
        drum = Some(Drum::new(diameter, length, ds.facets, omega));
    }
    if let (Some(plan), Some(d)) = (&bed_plan, &drum) {
        let (pos, rad) =
            bed::pour(d, &plan.class_diameters, &plan.class_counts, plan.seed).map_err(|m| src.error("bed.fill", m))?;
        for (p, r) in pos.into_iter().zip(rad) {
            particles.push(p, DVec3::ZERO, DVec3::ZERO, r, false);
        }
    }
    if let Some(c) = &s.cluster {
        cluster_particles(c, &mut particles).map_err(|m| src.error("cluster.packing", m))?;
    }
    for p in &s.particles {
        particles.push(DVec3::from_array(p.pos), DVec3::from_array(p.vel), DVec3::from_array(p.omega), p.radius, p.wet);
    }
    let rmax = particles.radius.iter().cloned().fold(0.0, f64::max);
    let rmin = particles.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    if let Some(d) = &drum {
        if 2.0 * d.apothem <= 2.0 * rmax || d.length <= 2.0 * rmax {
            return Err(src.error(
                "drum.diameter",
                format!(
                    "the drum ({:.3e} m across its facets, {:.3e} m long) is too small for the largest particle (diameter {:.3e} m)",
                    2.0 * d.apothem,
                    d.length,
                    2.0 * rmax
                ),
            ));
        }
        for (i, _) in s.particles.iter().enumerate() {
            let k = particles.len() - s.particles.len() + i;
            if !d.contains(particles.pos[k], 0.0) {
                return Err(src.error(
                    &format!("particle[{i}].pos"),
                    format!(
                        "{:?} is outside the drum (facets {:.3e} m from the axis, end planes at y = +-{:.3e} m)",
                        s.particles[i].pos,
                        d.apothem,
                        0.5 * d.length
                    ),
                ));
            }
        }
    }
    let m = &s.material;
    let l = &s.liquid;
    let d_min = 2.0 * rmin;
    let stab_input =
        StabilityInput::new(m, l, &particles.radius, &particles.wet, d_min, drum.is_some(), s.time.viscous);
    let dt = match s.time.dt {
        Dt::Seconds(v) => v,
        Dt::Auto => stability::smallest_collision_time(&stab_input) / s.time.steps_per_collision,
    };
    // A bed is dry while it is checked here but will be wet: check as if all were wet.
    let all_wet;
    let stab_input = if bed_plan.as_ref().is_some_and(|b| b.granule + b.free_wet >= 2) {
        all_wet = vec![true; particles.len()];
        StabilityInput { wet: &all_wet, ..stab_input }
    } else {
        stab_input
    };
    let mut margins = stability::margins(&stab_input, dt);
    if let Some(msg) = stability::refusal(&margins, s.time.viscous) {
        if s.time.allow_unstable {
            margins.warnings.push(format!("allow_unstable: {msg}"));
        } else {
            return Err(src.error("time.dt", msg));
        }
    }
    let period = drum.as_ref().filter(|d| d.omega != 0.0).map(|d| d.period());
    let steps_per_rotation = period.map(|p| p / dt);
    let steps = match (s.time.steps, s.time.rotations) {
        (Some(n), _) => n,
        (None, Some(r)) => match steps_per_rotation {
            Some(spr) => (r * spr).ceil() as u64,
            None => return Err(src.error("time.rotations", "the drum does not turn (omega = 0); use time.steps")),
        },
        _ => unreachable!("validated"),
    };
    if let (Some(plan), Some(b)) = (&mut bed_plan, &s.bed) {
        plan.settle_steps = match steps_per_rotation {
            Some(spr) => (b.settle_rotations * spr).ceil() as u64,
            None if b.settle_rotations == 0.0 => 0,
            None => {
                return Err(src.error(
                    "bed.settle_rotations",
                    "the drum does not turn (omega = 0): set bed.settle_rotations = 0 or give the drum a speed",
                ))
            }
        };
    }
    let sample_every = match (s.output.granule_every, steps_per_rotation) {
        (Some(n), _) => Some(n),
        (None, Some(spr)) => Some(((spr / s.output.samples_per_rotation as f64).floor() as u64).max(1)),
        (None, None) => None,
    };
    if bed_plan.is_some() && sample_every.is_none() {
        return Err(
            src.error("output.granule_every", "missing: the drum does not turn, so give granule samples in steps")
        );
    }
    let params = Params::new(m, l, d_min, dt, s.time.viscous, g);
    let skin = s.numerics.skin * d_min;
    let engine = Engine::new(particles, params, drum, m.density, l.liquid_content, skin);
    Ok(Setup { engine, margins, dt, steps, steps_per_rotation, sample_every, bed: bed_plan, d_min })
}

/// The start-up report: particles, drum, Omega, steps per rotation, stability margins
/// and warnings (MODEL.md 6).
pub fn startup_report(st: &Setup, threads: usize) -> Vec<String> {
    let e = &st.engine;
    let mut v = vec![format!(
        "  backend cpu, {threads} threads, {} particles ({} wet), d_min {:.3e} m, {} steps{}",
        e.len(),
        e.p.wet.iter().filter(|&&w| w).count(),
        st.d_min,
        st.steps,
        st.bed.as_ref().map(|b| format!(" after {} settling steps", b.settle_steps)).unwrap_or_default()
    )];
    if let Some(b) = &st.bed {
        v.push(format!(
            "  bed: classes {:?} m x {:?} particles; {} seed + {} free wet particles at wetting",
            b.class_diameters, b.class_counts, b.granule, b.free_wet
        ));
    }
    if let Some(d) = &e.drum {
        v.push(format!(
            "  drum D {:.4e} m, L {:.4e} m, {} facets, omega {:.4} rad/s{}",
            d.diameter,
            d.length,
            d.facets,
            d.omega,
            st.steps_per_rotation.map(|s| format!(", {s:.0} steps per rotation")).unwrap_or_default()
        ));
    }
    for line in st.margins.report() {
        v.push(format!("  {line}"));
    }
    for w in &st.margins.warnings {
        v.push(format!("  warning: {w}"));
    }
    v
}

/// Options of `wetdem run` beyond the scene.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out: Option<PathBuf>,
    pub force: bool,
    /// no progress output
    pub quiet: bool,
    /// overrides numerics.threads when set
    pub threads: Option<usize>,
    pub backend: BackendChoice,
}

/// Which engine steps the run (docs/scene.md).
#[derive(Debug, Clone, Default, PartialEq)]
pub enum BackendChoice {
    /// a hardware GPU when wgpu finds one, else the CPU engine
    #[default]
    Auto,
    Cpu,
    /// the GPU engine; a software adapter when there is no hardware one
    Gpu {
        adapter: Option<String>,
    },
}

/// The engine that steps: the CPU engine itself, or the GPU engine started from it
/// (the CPU engine then holds the particles' constants and, after `sync`, the state).
struct Sim<'a> {
    e: &'a mut Engine,
    gpu: Option<GpuEngine>,
    /// how the GPU engine is built (again after wetting)
    gpu_options: GpuOptions,
}

impl Sim<'_> {
    fn run(&mut self, n: u64) -> Result<(), GpuStop> {
        match &mut self.gpu {
            Some(g) => g.run(n),
            None => self.e.run(n).map_err(GpuStop::Unstable),
        }
    }

    /// Bring the particle state (positions, velocities, spins, step) to the CPU side.
    fn sync(&mut self) {
        if let Some(g) = &self.gpu {
            g.download(self.e);
        }
    }

    fn bonds(&self) -> Vec<(u32, u32)> {
        match &self.gpu {
            Some(g) => g.bonds(),
            None => self.e.bonds(),
        }
    }

    /// Restart the GPU engine from the CPU engine's state (after wetting on the CPU).
    fn restart_gpu(&mut self) -> Result<(), RunError> {
        if let Some(g) = self.gpu.take() {
            let ctx = g.ctx;
            self.gpu = Some(
                GpuEngine::with_options(ctx, self.e, &self.gpu_options)
                    .map_err(|e| RunError::BadInput(format!("error: {e}")))?,
            );
        }
        Ok(())
    }
}

/// Why f32 positions (the GPU engine) would not resolve this scene's contacts, if they
/// would not: the position rounding (half an ulp at the largest distance from the drum
/// centre) must be below a tenth of the overlap a particle's own weight makes
/// (docs/gpu.md, "Precision").
pub fn f32_resolution_note(e: &Engine) -> Option<String> {
    let extent = match &e.drum {
        Some(d) => 0.5 * d.diameter.max(d.length),
        None => e.p.pos.iter().map(|p| p.abs().max_element()).fold(0.0, f64::max),
    };
    let resolution = extent * f32::EPSILON as f64 * 0.5;
    let g = e.params.gravity.length();
    let m_min = e.mass.iter().cloned().fold(f64::INFINITY, f64::min);
    let overlap = m_min * g / e.params.kn;
    (g > 0.0 && resolution > 0.1 * overlap).then(|| {
        format!(
            "f32 positions resolve {resolution:.1e} m here, more than a tenth of the overlap under a particle's weight ({overlap:.1e} m): \
             resting contacts are not resolved (use the CPU engine)"
        )
    })
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub dir: PathBuf,
    pub summary: serde_json::Value,
}

struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    next_line: u64,
    label: String,
    quiet: bool,
}

impl Progress {
    fn new(label: &str, total: u64, quiet: bool) -> Progress {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} steps, {per_sec}, eta {eta}")
                    .unwrap()
                    .progress_chars("=> "),
            );
            b.set_message(label.to_string());
            b
        });
        Progress { bar, total, next_line: 0, label: label.into(), quiet }
    }

    fn update(&mut self, done: u64, extra: &str) {
        if let Some(b) = &self.bar {
            b.set_position(done);
        } else if !self.quiet && done >= self.next_line {
            eprintln!(
                "{}: step {done}/{} ({:.0} %) {extra}",
                self.label,
                self.total,
                100.0 * done as f64 / self.total.max(1) as f64
            );
            self.next_line = done + (self.total / 10).max(1);
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn log(quiet: bool, s: impl AsRef<str>) {
    if !quiet {
        eprintln!("{}", s.as_ref());
    }
}

/// Wet a settled bed (MODEL.md 9): the seed granule and the free wet particles; returns
/// the seed's particle ids and the centre-top point, or None for a dry bed. The lists,
/// bonds and forces are rebuilt either way.
pub fn wet_bed(e: &mut Engine, plan: &BedPlan) -> Option<(Vec<u32>, DVec3)> {
    let wetted = (plan.granule > 0).then(|| {
        let (seed, free, point) = bed::choose_wet(&e.p.pos, &e.p.radius, plan.granule, plan.free_wet, plan.seed);
        for &i in seed.iter().chain(&free) {
            e.p.wet[i as usize] = true;
        }
        // The tracker works on ids (the engine may reorder particles).
        (seed.iter().map(|&i| e.p.id[i as usize]).collect(), point)
    });
    e.refresh_wet();
    wetted
}

/// The default output directory: `runs/<scene name>`, numbered when it holds results.
pub fn default_out_dir(scene_name: &str) -> PathBuf {
    let stem = Path::new(scene_name).file_stem().and_then(|s| s.to_str()).unwrap_or("run").to_string();
    output::fresh_dir(&Path::new("runs").join(stem))
}

/// Run a scene: settle, wet, step, sample, write. Errors carry their exit code.
pub fn execute(scene: &Scene, src: &Source, opts: &RunOptions) -> Result<RunReport, RunError> {
    let threads = match opts.threads.unwrap_or(scene.numerics.threads) {
        0 => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        t => t,
    };
    execute_threads(scene, src, opts, threads)
}

fn execute_threads(scene: &Scene, src: &Source, opts: &RunOptions, threads: usize) -> Result<RunReport, RunError> {
    let quiet = opts.quiet;
    let mut st = setup(scene, src)?;
    st.engine.threads = threads;
    st.engine.reorder_every = scene.numerics.reorder_every;
    let f64 = scene.numerics.gpu_precision == GpuPrecision::F64;
    let f32_note = if f64 { None } else { f32_resolution_note(&st.engine) };
    let ctx = match &opts.backend {
        BackendChoice::Cpu => None,
        // With f32 kernels auto takes the GPU only where f32 resolves the contacts.
        BackendChoice::Auto if f32_note.is_some() => None,
        BackendChoice::Auto => GpuContext::new(&AdapterChoice { name: None, allow_software: false }, f64).ok(),
        BackendChoice::Gpu { adapter } => {
            Some(GpuContext::new(&AdapterChoice { name: adapter.clone(), allow_software: true }, f64).map_err(|e| {
                let hint = if f64 {
                    " (numerics.gpu_precision = \"f64\" needs SHADER_F64; \"f32\" runs anywhere)"
                } else {
                    ""
                };
                RunError::BadInput(format!("error: --backend gpu: {e}{hint}"))
            })?)
        }
    };

    let dir = match (&opts.out, &scene.output.dir) {
        (Some(d), _) => d.clone(),
        (None, Some(d)) => PathBuf::from(d),
        (None, None) => default_out_dir(&src.name),
    };
    output::prepare_dir(&dir, opts.force).map_err(RunError::BadInput)?;
    let io_err = |e: std::io::Error| RunError::Other(format!("writing to {}: {e}", dir.display()));
    let header = format!(
        "# The scene wetdem ran (file {} with overrides [{}]), resolved dt = {:e} s\n",
        src.name,
        src.overridden.join(", "),
        st.dt
    );
    let merged = toml::to_string(scene).map_err(|e| RunError::Other(format!("cannot record the scene: {e}")))?;
    output::write_atomic(&dir.join("scene.toml"), format!("{header}{merged}").as_bytes()).map_err(io_err)?;

    log(quiet, format!("wetdem: {} -> {}", src.name, dir.display()));
    for line in startup_report(&st, threads) {
        log(quiet, line);
    }
    let adapter = ctx.as_ref().map(|c| c.adapter.name.clone());
    if let Some(a) = &adapter {
        log(
            quiet,
            format!(
                "  GPU engine on {a} ({}; {} neighbour slots a particle)",
                if f64 { "f64" } else { "f32" },
                scene.numerics.gpu_slots
            ),
        );
    }
    let backend = if ctx.is_some() { "gpu" } else { "cpu" };
    // The arithmetic of the step (the CPU engine is f64).
    let precision = if ctx.is_some() && !f64 { "f32" } else { "f64" };
    if let Some(note) = &f32_note {
        if ctx.is_some() {
            st.margins.warnings.push(format!("GPU engine (f32): {note}"));
            log(quiet, format!("  warning: GPU engine (f32): {note}"));
        } else if opts.backend == BackendChoice::Auto {
            log(quiet, format!("  backend auto: CPU engine, since {note}"));
        }
    }
    let gpu_options = GpuOptions { slots: scene.numerics.gpu_slots, f64, ..Default::default() };
    let gpu = match ctx {
        Some(c) => Some(
            GpuEngine::with_options(c, &st.engine, &gpu_options)
                .map_err(|e| RunError::BadInput(format!("error: {e}")))?,
        ),
        None => None,
    };
    let mut sim = Sim { e: &mut st.engine, gpu, gpu_options };
    let n = sim.e.len();

    let unstable = |sim: &mut Sim, dir: &Path, stop: &GpuStop, glog: Option<&GranuleLog>, step0: u64| -> RunError {
        let inst = match stop {
            GpuStop::Unstable(i) => i,
            GpuStop::Capacity(m) => return RunError::Other(format!("error: {m}")),
        };
        sim.sync();
        let labels = label_components(sim.e.len(), &sim.bonds());
        let e = &*sim.e;
        let main_step = inst.step.saturating_sub(step0);
        let _ =
            output::write_atomic(&dir.join(format!("state_{main_step}.csv")), output::state_csv(e, &labels).as_bytes());
        if let Some(g) = glog {
            let _ = g.write(dir);
        }
        let summary = serde_json::json!({
            "backend": backend, "precision": precision, "adapter": adapter, "exit": "unstable",
            "unstable": { "step": inst.step, "time": inst.time, "particle": inst.particle, "reason": inst.reason },
        });
        let _ =
            output::write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap().as_bytes());
        RunError::Unstable(format!(
            "error: {inst}\n  (what was written so far is kept in {}; a smaller time.dt may help)",
            dir.display()
        ))
    };

    // Settle the dry bed, then wet it (MODEL.md 9).
    let mut settle_seconds = 0.0;
    let mut tracker = None;
    let mut seed_point = None;
    if let Some(plan) = &st.bed {
        if plan.settle_steps > 0 {
            log(quiet, format!("  settling the dry bed: {} steps", plan.settle_steps));
            let mut prog = Progress::new("settling", plan.settle_steps, quiet);
            let t = Instant::now();
            let chunk = (plan.settle_steps / 200).max(1);
            let mut done = 0;
            while done < plan.settle_steps {
                let k = chunk.min(plan.settle_steps - done);
                if let Err(inst) = sim.run(k) {
                    prog.finish();
                    return Err(unstable(&mut sim, &dir, &inst, None, 0));
                }
                done += k;
                prog.update(done, "");
            }
            prog.finish();
            settle_seconds = t.elapsed().as_secs_f64();
            sim.sync();
        }
        let e = &mut *sim.e;
        // The GPU restarts from the CPU's lists and forces (springs of the settled bed
        // start again at zero).
        if let Some((seed, point)) = wet_bed(e, plan) {
            tracker = Some(GranuleTracker::new(n, &seed));
            seed_point = Some(point);
            log(
                quiet,
                format!("  wetted {} seed + {} free particles; {} bonds", seed.len(), plan.free_wet, e.bonds().len()),
            );
        }
        sim.restart_gpu()?;
    }

    let step0 = sim.e.step;
    let t0 = sim.e.time;
    let liquid_total = sim.e.liquid_total();
    let mut liquid_drift_max: f64 = 0.0;
    let mut glog = tracker.as_ref().map(|_| GranuleLog::new());
    let omega = sim.e.drum.as_ref().map(|d| d.omega).unwrap_or(0.0);
    let wet_by_id = sim.e.wet_by_id();
    let mut sample = |sim: &Sim,
                      step: u64,
                      tracker: &mut Option<GranuleTracker>,
                      glog: &mut Option<GranuleLog>|
     -> Result<(), RunError> {
        let bonds = sim.bonds();
        let drift = if liquid_total > 0.0 {
            (liquid_in_bonds_and_films(sim.e, &bonds) - liquid_total).abs() / liquid_total
        } else {
            0.0
        };
        liquid_drift_max = liquid_drift_max.max(drift);
        if let (Some(t), Some(g)) = (tracker.as_mut(), glog.as_mut()) {
            let labels = label_components(sim.e.len(), &bonds);
            let s = t.sample(&labels, &wet_by_id, bonds.len());
            let time = step as f64 * sim.e.params.dt - t0;
            g.push(step - step0, time, omega * time / std::f64::consts::TAU, s);
            g.write(&dir).map_err(io_err)?;
        }
        Ok(())
    };
    sample(&sim, step0, &mut tracker, &mut glog)?;

    let mut prog = Progress::new("running", st.steps, quiet);
    let mut wall = 0.0;
    let mut done = 0u64;
    let sample_every = st.sample_every.unwrap_or(u64::MAX);
    let state_every = if scene.output.state_every == 0 { u64::MAX } else { scene.output.state_every };
    let progress_every = (st.steps / 200).max(1);
    while done < st.steps {
        // Step up to the next event (sample, state file, progress tick).
        let next = [
            st.steps,
            (done / sample_every + 1).saturating_mul(sample_every),
            (done / state_every + 1).saturating_mul(state_every),
            (done / progress_every + 1) * progress_every,
        ]
        .into_iter()
        .min()
        .unwrap();
        let t = Instant::now();
        let r = sim.run(next - done);
        wall += t.elapsed().as_secs_f64();
        if let Err(inst) = r {
            prog.finish();
            return Err(unstable(&mut sim, &dir, &inst, glog.as_ref(), step0));
        }
        done = next;
        if done.is_multiple_of(sample_every) || done == st.steps {
            sample(&sim, step0 + done, &mut tracker, &mut glog)?;
        }
        if done.is_multiple_of(state_every) && done != st.steps {
            sim.sync();
            let labels = label_components(n, &sim.bonds());
            output::write_atomic(&dir.join(format!("state_{done}.csv")), output::state_csv(sim.e, &labels).as_bytes())
                .map_err(io_err)?;
        }
        let extra = glog
            .as_ref()
            .and_then(|g| g.rows.last())
            .map(|(_, _, rot, s)| format!("rotations {rot:.2}, N_g {}", s.n_g))
            .unwrap_or_default();
        prog.update(done, &extra);
    }
    prog.finish();
    sim.sync();
    let bonds = sim.bonds();
    let labels = label_components(n, &bonds);
    let liquid_final = liquid_in_bonds_and_films(sim.e, &bonds);
    let gpu_builds = sim.gpu.as_ref().map(|g| g.builds);
    let e = &mut *sim.e;
    output::write_atomic(&dir.join("state_final.csv"), output::state_csv(e, &labels).as_bytes()).map_err(io_err)?;
    if gpu_builds.is_some() {
        // The CPU side's lists are stale after a GPU run: rebuild them for the energy
        // (the tangential springs, on the GPU, are not counted then).
        e.refresh_wet();
    }
    let energy = e.energy();
    let last = glog.as_ref().and_then(|g| g.rows.last()).map(|r| r.3);
    let summary = serde_json::json!({
        "backend": backend,
        "precision": precision,
        "adapter": adapter,
        "threads": threads,
        "particles": n,
        "wet": e.p.wet.iter().filter(|&&w| w).count(),
        "dt": st.dt,
        "steps": st.steps,
        "settle_steps": st.bed.as_ref().map(|b| b.settle_steps).unwrap_or(0),
        "wall_seconds": wall,
        "settle_seconds": settle_seconds,
        "particle_steps_per_second": if wall > 0.0 { (n as f64 * st.steps as f64) / wall } else { 0.0 },
        "neighbor_builds": gpu_builds.unwrap_or(e.list.builds),
        "list_pairs": e.list_len(),
        "contacts": e.contacts(),

        "phase_seconds": e.timings,

        "drum": e.drum.as_ref().map(|d| serde_json::json!({
            "diameter": d.diameter, "length": d.length, "facets": d.facets, "omega": d.omega,
            "steps_per_rotation": st.steps_per_rotation,
        })),
        "rotations": st.steps_per_rotation.map(|s| st.steps as f64 / s),
        "stability": st.margins,
        "energy": energy,
        "liquid": {
            "total": liquid_total,
            "in_bonds_and_films": liquid_final,
            "max_relative_drift": liquid_drift_max,
        },
        "granule": last.map(|s| serde_json::json!({
            "n_g": s.n_g, "accreted": s.accreted, "eroded": s.eroded, "bonds": s.bonds, "free_wet": s.free_wet,
            "seed_point": seed_point.map(|p| p.to_array()),
        })),
        "exit": "ok",
    });
    output::write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap().as_bytes())
        .map_err(io_err)?;
    log(
        quiet,
        format!(
            "  done: {} steps in {:.2} s ({:.3e} particle-steps/s){}",
            st.steps,
            wall,
            summary["particle_steps_per_second"].as_f64().unwrap_or(0.0),
            last.map(|s| format!(", N_g {} (+{} -{})", s.n_g, s.accreted, s.eroded)).unwrap_or_default()
        ),
    );
    Ok(RunReport { dir, summary })
}

/// The particles of a `[cluster]`: placed at random in a ball, the wet ones a random
/// subset, velocities uniform per component with the given root-mean-square speed and
/// no net momentum.
fn cluster_particles(c: &crate::scene::ClusterSpec, particles: &mut Particles) -> Result<(), String> {
    use rand::{seq::SliceRandom, Rng, SeedableRng};
    let dia = bed::class_diameters(c.d_min, c.size_ratio, c.classes);
    let counts = bed::class_counts(c.count, &dia);
    let (pos, rad) = bed::pour_ball(&dia, &counts, c.packing, c.seed)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(c.seed.wrapping_add(0x5eed));
    let mut order: Vec<usize> = (0..pos.len()).collect();
    order.shuffle(&mut rng);
    let mut wet = vec![false; pos.len()];
    for &i in &order[..(c.wet_fraction * pos.len() as f64).round() as usize] {
        wet[i] = true;
    }
    let mut vel: Vec<DVec3> =
        (0..pos.len()).map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0 - DVec3::ONE).collect();
    let mass: Vec<f64> = rad.iter().map(|r| r * r * r).collect();
    let mean = vel.iter().zip(&mass).map(|(v, m)| *v * *m).sum::<DVec3>() / mass.iter().sum::<f64>();
    let rms = (vel.iter().map(|v| (*v - mean).length_squared()).sum::<f64>() / pos.len() as f64).sqrt();
    for v in &mut vel {
        *v = if rms > 0.0 { (*v - mean) * (c.speed / rms) } else { DVec3::ZERO };
    }
    for i in 0..pos.len() {
        particles.push(pos[i], vel[i], DVec3::ZERO, rad[i], wet[i]);
    }
    Ok(())
}
