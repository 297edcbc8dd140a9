//! `wetdem study STUDY.toml` (docs/study.md): the runs of a study, each an ordinary run
//! in its own folder below the output directory, several at once on one thread each;
//! one progress display; resumable (finished runs are kept, interrupted ones continue
//! from their checkpoints); `--list` and `--only K` for schedulers; the aggregate
//! (`study.csv`, `fig4.png`, `fig5.png`, `study.md`) from whatever has finished, and with
//! `--interim` from every run sampled so far.

mod fit;
pub mod plan;
pub mod plot;
pub mod report;
pub mod shapes;

pub use plan::{load_study, RunSpec, Study};

use crate::engine::ensemble::Hub;
use crate::engine::gpu::context::choose_adapter;
use crate::engine::gpu::engine::{max_particles, GpuOptions, Precision};
use crate::engine::gpu::{AdapterChoice, AdapterSummary, GpuContext};
use crate::experiment::run::lock::{self, Lock};
use crate::experiment::run::{execute, BackendChoice, RunError, RunOptions, Status};
use crate::experiment::scene::{load_scene, parse_scene, Scene};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What `wetdem study` was asked to do.
#[derive(Clone)]
pub struct StudyOptions {
    pub out: PathBuf,
    /// runs at once (default: the study's `jobs`, else the cores)
    pub jobs: Option<usize>,
    /// run only this run (0-based, as `--list` numbers them)
    pub only: Option<usize>,
    /// CPU threads of each run (default 1: several 1-thread runs at once beat one
    /// 2-thread run at a time, BENCHMARKS.md "Studies")
    pub threads: usize,
    pub backend: BackendChoice,
    pub quiet: bool,
    pub stop: Option<Arc<AtomicBool>>,
}

/// How a run of the study stands in its folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// summary.json says exit ok (or unstable: it would stop again the same way)
    Finished,
    Unstable,
    /// a checkpoint to continue from
    Interrupted,
    /// finished at a shorter horizon than the study's, the same scene otherwise: continued
    /// from its final checkpoint
    Shorter,
    /// nothing (or an unfinished run without checkpoint, which starts again)
    New,
}

impl RunState {
    /// Ended: it runs no further (finished, or stopped as unstable).
    pub fn ended(self) -> bool {
        matches!(self, RunState::Finished | RunState::Unstable)
    }
}

pub fn run_state(dir: &Path) -> RunState {
    let exit = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["exit"].as_str().map(String::from));
    match exit.as_deref() {
        Some("ok") => RunState::Finished,
        Some("unstable") => RunState::Unstable,
        _ if dir.join(crate::experiment::run::checkpoint::FILE).is_file() => RunState::Interrupted,
        _ => RunState::New,
    }
}

/// How run `r` stands against the study: as its folder says (`run_state`), or `Shorter`
/// where the study's horizon has grown past a finished run's.
pub fn state_in(study: &Study, r: &RunSpec, out: &Path) -> RunState {
    let dir = out.join(&r.name);
    match parse_scene(&study.base_name, &study.base_text, &r.overrides) {
        Ok((scene, _)) => state_against(&dir, &scene),
        Err(_) => run_state(&dir),
    }
}

fn state_against(dir: &Path, scene: &Scene) -> RunState {
    let state = run_state(dir);
    let shorter = state == RunState::Finished
        && dir.join(crate::experiment::run::checkpoint::FILE).is_file()
        && load_scene(&dir.join("scene.toml"), &[]).is_ok_and(|(there, _)| longer(scene, &there));
    if shorter {
        RunState::Shorter
    } else {
        state
    }
}

/// Whether `a` is `b` with a longer horizon.
fn longer(a: &Scene, b: &Scene) -> bool {
    let (x, y) = (&a.time, &b.time);
    a.same_but_horizon(b)
        && match (x.rotations, y.rotations, x.steps, y.steps) {
            (Some(p), Some(q), _, _) => p > q,
            (_, _, Some(p), Some(q)) => p > q,
            _ => false,
        }
}

/// `--list`: one line per run (index, folder, state, overrides, and what it is expected to
/// cost on one thread: `run::estimate`, with what is left of a run under way), and the
/// study's total left (seconds on one thread).
pub fn list(study: &Study, out: &Path) -> (String, f64) {
    let duration = crate::experiment::run::estimate::duration;
    let mut s = String::new();
    let mut total = 0.0;
    for r in &study.runs {
        let dir = out.join(&r.name);
        let parsed = parse_scene(&study.base_name, &study.base_text, &r.overrides).ok();
        let state = parsed.as_ref().map_or_else(|| run_state(&dir), |(sc, _)| state_against(&dir, sc));
        let cost = parsed.and_then(|(sc, src)| crate::experiment::run::estimate::estimate(&sc, &src).ok());
        let expected = cost.as_ref().map_or("-".to_string(), |e| {
            let whole = format!("expected {} on 1 thread", duration(e.seconds.0));
            match state {
                RunState::New => {
                    total += e.seconds.0;
                    whole
                }
                RunState::Finished | RunState::Unstable => whole,
                RunState::Interrupted | RunState::Shorter => {
                    let left = e.seconds.0 * left_share(&dir, study.rotations, e);
                    total += left;
                    format!("{whole}, {} left", duration(left))
                }
            }
        });
        s.push_str(&format!("{}\t{}\t{:?}\t{}\t{expected}\n", r.index, r.name, state, r.overrides.join(" ")));
    }
    (s, total)
}

/// The share of a run's expected cost still to come: its measured rotations left (from
/// its last granule sample), or all of it before wetting (no samples yet; settling is
/// counted whole).
fn left_share(dir: &Path, horizon: f64, e: &crate::experiment::run::estimate::Estimate) -> f64 {
    let reached = report::last_rotations(&dir.join("granule.csv"));
    let steps = (e.settle_steps + e.steps).max(1) as f64;
    match reached {
        Some(rot) if horizon > 0.0 => e.steps as f64 * (1.0 - rot / horizon).clamp(0.0, 1.0) / steps,
        _ => 1.0,
    }
}

/// The shared display: per running run its status and the fraction it had when this
/// session first heard of it (resumed runs start part-way).
struct Display {
    running: Mutex<Vec<(String, Status, f64)>>,
    done: AtomicUsize,
    /// runs finished before this session
    already: usize,
    /// fractions of the runs that finished in this session, when first heard of
    finished_from: Mutex<f64>,
    total: usize,
    started: Instant,
    /// when the last progress line was printed (without a terminal)
    last_line: Mutex<Instant>,
    quiet: bool,
    bar: Option<indicatif::ProgressBar>,
}

impl Display {
    fn update(&self, name: &str, s: Status) {
        let mut running = self.running.lock().unwrap();
        match running.iter_mut().find(|(n, _, _)| n == name) {
            Some(e) => e.1 = s,
            None => running.push((name.to_string(), s, s.fraction)),
        }
        let done = self.done.load(Ordering::Relaxed);
        let progress: f64 = done as f64 + running.iter().map(|(_, s, _)| s.fraction).sum::<f64>();
        // What this session did: finished runs (less what they had done before) and the
        // running ones' progress since they started here; the time left at that rate.
        let here = (done - self.already) as f64 - *self.finished_from.lock().unwrap()
            + running.iter().map(|(_, s, f0)| s.fraction - f0).sum::<f64>();
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = self.total as f64 - progress;
        let eta = if here > 0.0 { elapsed * left / here } else { f64::NAN };
        let drums: Vec<String> = running
            .iter()
            .map(|(n, s, _)| {
                let ng = s.n_g.map(|g| format!(" N_g {g}")).unwrap_or_else(|| " settling".into());
                format!("{n} {:.0}%{ng}", 100.0 * s.fraction)
            })
            .collect();
        let line = format!("{done}/{} runs done | {} | {:.0} min left", self.total, drums.join(" | "), eta / 60.0);
        if let Some(b) = &self.bar {
            b.set_position((progress / self.total.max(1) as f64 * 1000.0) as u64);
            b.set_message(line);
        } else if !self.quiet {
            let mut last = self.last_line.lock().unwrap();
            if last.elapsed().as_secs() >= 30 {
                *last = Instant::now();
                eprintln!("study: {line}");
            }
        }
    }

    /// The run `name` stopped: `ended` (finished, or stopped as unstable), else
    /// interrupted (not done: the line must not count it).
    fn finished(&self, name: &str, ended: bool) {
        let mut running = self.running.lock().unwrap();
        if let Some(k) = running.iter().position(|(n, _, _)| n == name) {
            if ended {
                *self.finished_from.lock().unwrap() += running[k].2;
            }
            running.remove(k);
        }
        if ended {
            self.done.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A folder of the study holds the run this study would run there: a changed study file
/// (another value, another base) must not pass off an old run as its own.
fn check_same_scene(dir: &Path, scene: &Scene) -> Result<(), RunError> {
    let there = load_scene(&dir.join("scene.toml"), &[])?.0;
    let (a, b) = (toml::to_string(&there), toml::to_string(scene));
    if longer(scene, &there) {
        return Err(RunError::BadInput(format!(
            "error: {} finished at a shorter horizon than the study's and keeps no final checkpoint (a run of a wetdem before 2026-12-19): it cannot be continued; remove that folder to run it again, or use another --out",
            dir.display()
        )));
    }
    if a.is_err() || a != b {
        return Err(RunError::BadInput(format!(
            "error: {} holds a run of another scene than this study's (the study file changed?): use another --out, or remove that folder",
            dir.display()
        )));
    }
    Ok(())
}

/// Run one run of the study in `out/<name>`: afresh, or resumed from its checkpoint; in
/// `ensemble`'s seat when given (it leaves the ensemble however this returns).
fn run_one(
    study: &Study,
    r: &RunSpec,
    out: &Path,
    opts: &StudyOptions,
    display: &Arc<Display>,
    ensemble: Option<(Arc<Hub>, usize)>,
) -> Result<(), RunError> {
    let _held = match take_run(&out.join(&r.name)) {
        Ok(lock) => lock,
        Err(e) => {
            if let Some((hub, k)) = &ensemble {
                hub.leave(*k);
            }
            return Err(e);
        }
    };
    let (scene, src, resume) = match prepare_one(study, r, out) {
        Ok(Some(v)) => v,
        other => {
            // The run will not take its seat (execute's): the ensemble goes on without it.
            if let Some((hub, k)) = &ensemble {
                hub.leave(*k);
            }
            return other.map(|_| ());
        }
    };
    let name = r.name.clone();
    let d = display.clone();
    let run_opts = RunOptions {
        out: Some(out.join(&r.name)),
        // an unfinished run without a checkpoint starts again
        force: !resume,
        quiet: true,
        threads: Some(opts.threads.max(1)),
        backend: opts.backend.clone(),
        resume,
        stop: opts.stop.clone(),
        stop_after: None,
        observer: Some(Arc::new(move |s| d.update(&name, s))),
        ensemble,
    };
    let result = execute(&scene, &src, &run_opts).map(|_| ());
    display.finished(&r.name, !matches!(result, Err(RunError::Interrupted(_))));
    match result {
        Err(RunError::Unstable(m)) => {
            eprintln!("study: run {} stopped as unstable (kept; the report marks it):\n{m}", r.name);
            Ok(())
        }
        other => other,
    }
}

/// Take run folder `dir` for this process (`run::lock`), or say which process has it; a
/// stale lock (its process gone) is taken over with a line saying so.
fn take_run(dir: &Path) -> Result<Lock, RunError> {
    std::fs::create_dir_all(dir).map_err(|e| RunError::Other(format!("cannot create {}: {e}", dir.display())))?;
    let path = dir.join(lock::RUN_LOCK);
    // refused at once: a run is not waited for
    lock::acquire(&path, dir, std::time::Duration::ZERO).map_err(|(held, m)| {
        if held {
            RunError::BadInput(m)
        } else {
            RunError::Other(m)
        }
    })
}

/// A run's scene and whether it resumes, or None when it has finished already.
fn prepare_one(
    study: &Study,
    r: &RunSpec,
    out: &Path,
) -> Result<Option<(crate::experiment::scene::Scene, crate::experiment::scene::Source, bool)>, RunError> {
    let dir = out.join(&r.name);
    let (scene, src) = parse_scene(&study.base_name, &study.base_text, &r.overrides)?;
    match state_against(&dir, &scene) {
        RunState::New => Ok(Some((scene, src, false))),
        RunState::Finished | RunState::Unstable => check_same_scene(&dir, &scene).map(|()| None),
        // continued to the study's horizon (execute records it in the folder)
        RunState::Shorter => Ok(Some((scene, src, true))),
        RunState::Interrupted => {
            let there = load_scene(&dir.join("scene.toml"), &[])?;
            if there.0.same_but_horizon(&scene) {
                Ok(Some((scene, src, true)))
            } else {
                check_same_scene(&dir, &scene)?;
                Ok(Some((there.0, there.1, true)))
            }
        }
    }
}

/// Run the study (all runs, or `--only K`), then write the aggregate of what has
/// finished. Returns the report's Markdown.
pub fn study(study: &Study, opts: &StudyOptions) -> Result<String, RunError> {
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| RunError::Other(format!("cannot create {}: {e}", opts.out.display())))?;
    let picked: Vec<&RunSpec> = match opts.only {
        Some(k) => vec![study.runs.get(k).ok_or_else(|| {
            RunError::BadInput(format!(
                "error: --only {k}: the study has runs 0..{} (wetdem study --list)",
                study.runs.len() - 1
            ))
        })?],
        None => study.runs.iter().collect(),
    };
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let jobs = opts.jobs.or(study.jobs).unwrap_or((cores / opts.threads.max(1)).max(1)).clamp(1, picked.len().max(1));
    let already = picked.iter().filter(|r| state_in(study, r, &opts.out).ended()).count();
    let bar = (!opts.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(indicatif::ProgressStyle::with_template("[{bar:30}] {msg}").unwrap().progress_chars("=> "));
        b
    });
    let display = Arc::new(Display {
        running: Mutex::new(Vec::new()),
        done: AtomicUsize::new(already),
        already,
        finished_from: Mutex::new(0.0),
        total: picked.len(),
        started: Instant::now(),
        last_line: Mutex::new(Instant::now()),
        quiet: opts.quiet,
        bar,
    });
    if !opts.quiet {
        eprintln!(
            "wetdem study: {} -> {} ({} runs, {already} finished already; {jobs} at once, {} thread(s) each)",
            study.name,
            opts.out.display(),
            picked.len(),
            opts.threads.max(1)
        );
    }
    let errors: Mutex<Vec<RunError>> = Mutex::new(Vec::new());
    match gpu_context(&opts.backend)? {
        Some(ctx) => run_ensembles(study, &picked, ctx, opts, &display, &errors)?,
        None => {
            let next = AtomicUsize::new(0);
            std::thread::scope(|s| {
                for _ in 0..jobs {
                    s.spawn(|| loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(r) = picked.get(k) else { break };
                        if opts.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed)) {
                            break;
                        }
                        if let Err(e) = run_one(study, r, &opts.out, opts, &display, None) {
                            errors.lock().unwrap().push(e);
                        }
                    });
                }
            });
        }
    }
    if let Some(b) = &display.bar {
        b.finish_and_clear();
    }
    let mut errors = errors.into_inner().unwrap();
    let md = report::write(study, &opts.out)?;
    if let Some(k) = errors.iter().position(|e| !matches!(e, RunError::Interrupted(_))) {
        return Err(errors.swap_remove(k));
    }
    if !errors.is_empty() {
        return Err(RunError::Interrupted(format!(
            "study interrupted: {} runs checkpointed; run the same command again to continue them",
            errors.len()
        )));
    }
    Ok(md)
}

/// The device a GPU study runs its ensembles on: `--backend gpu` any adapter (an error
/// without one), auto a hardware one (else the CPU engine, None); with SHADER_F64 where
/// the adapter has it (members may need the mixed kernels).
fn gpu_context(backend: &BackendChoice) -> Result<Option<GpuContext>, RunError> {
    let choice = match backend {
        BackendChoice::Cpu => return Ok(None),
        BackendChoice::Auto => AdapterChoice { name: None, allow_software: false },
        BackendChoice::Gpu { adapter } => AdapterChoice { name: adapter.clone(), allow_software: true },
    };
    let opened = choose_adapter(&choice).and_then(|a| {
        let f64 = AdapterSummary::of(&a).shader_f64;
        GpuContext::open(a, f64)
    });
    match opened {
        Ok(ctx) => Ok(Some(ctx)),
        Err(_) if *backend == BackendChoice::Auto => Ok(None),
        Err(e) => Err(RunError::BadInput(format!("error: --backend gpu: {e}"))),
    }
}

/// Particles of a run's scene and the mean slots a particle of its GPU rows, for sizing
/// the ensembles: 1.2 times a smallest particle's (docs/gpu.md, Rows: the paper's beds'
/// means are 1.0-1.19 times it up to alpha 10).
fn particles_and_slots(study: &Study, r: &RunSpec) -> (usize, u32) {
    let Ok((scene, _)) = parse_scene(&study.base_name, &study.base_text, &r.overrides) else { return (1, 64) };
    let n = scene
        .bed
        .as_ref()
        .map(|b| b.count)
        .or(scene.cluster.as_ref().map(|c| c.count))
        .unwrap_or(scene.particles.len());
    (n.max(1), (1.2 * crate::experiment::scene::gpu_slots_for(&scene) as f64).ceil() as u32)
}

/// The runs that still need running, in ensembles of as many as the adapter's largest
/// binding holds (and at most 64, `layout::MEMBERS_MAX`), one ensemble after another;
/// each run on a thread of its own (the ensemble steps when all of them wait).
fn run_ensembles(
    study: &Study,
    picked: &[&RunSpec],
    ctx: GpuContext,
    opts: &StudyOptions,
    display: &Arc<Display>,
    errors: &Mutex<Vec<RunError>>,
) -> Result<(), RunError> {
    let todo: Vec<&RunSpec> = picked
        .iter()
        .copied()
        .filter(|r| matches!(state_in(study, r, &opts.out), RunState::New | RunState::Interrupted | RunState::Shorter))
        .collect();
    let limit = ctx.adapter.max_storage_binding_bytes.min(ctx.adapter.max_buffer_bytes);
    let (n, slots) = todo.first().map(|r| particles_and_slots(study, r)).unwrap_or((1, 64));
    let fit = (max_particles(limit, slots, Precision::F32) as usize / n).max(1);
    let size = fit.min(crate::engine::gpu::layout::MEMBERS_MAX);
    if !opts.quiet {
        eprintln!(
            "study: GPU ensembles of up to {size} runs on {} ({n} particles a run, {slots} slots: {fit} fit its {} MiB binding)",
            ctx.adapter.name,
            limit >> 20
        );
    }
    let mut ctx = Some(ctx);
    for batch in todo.chunks(size) {
        if opts.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed)) {
            break;
        }
        let hub = Hub::new(ctx.take().expect("the device between ensembles"), GpuOptions::default(), batch.len());
        std::thread::scope(|s| {
            for (k, r) in batch.iter().enumerate() {
                let hub = hub.clone();
                s.spawn(move || {
                    if let Err(e) = run_one(study, r, &opts.out, opts, display, Some((hub, k))) {
                        errors.lock().unwrap().push(e);
                    }
                });
            }
        });
        ctx = Some(hub.into_context().ok_or_else(|| RunError::Other("the GPU ensemble is still held".into()))?);
    }
    Ok(())
}

/// The study's default output directory: `runs/study-<file stem>`.
pub fn default_out(study: &Study) -> PathBuf {
    let stem = Path::new(&study.name).file_stem().and_then(|s| s.to_str()).unwrap_or("study").to_string();
    PathBuf::from("runs").join(format!("study-{stem}"))
}
