//! `wetdem study STUDY.toml` (docs/study.md): the runs of a study, each an ordinary run
//! in its own folder below the output directory, several at once on one thread each;
//! one progress display; resumable (finished runs are kept, interrupted ones continue
//! from their checkpoints); `--list` and `--only K` for schedulers; the aggregate
//! (`study.csv`, `fig4.png`, `fig5.png`, `study.md`) from whatever has finished.

mod fit;
pub mod plan;
pub mod plot;
pub mod report;

pub use plan::{load_study, RunSpec, Study};

use crate::experiment::run::{execute, BackendChoice, RunError, RunOptions, Status};
use crate::experiment::scene::{load_scene, parse_scene};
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
    /// nothing (or an unfinished run without checkpoint, which starts again)
    New,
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

/// `--list`: one line per run (index, folder, state, overrides).
pub fn list(study: &Study, out: &Path) -> String {
    let mut s = String::new();
    for r in &study.runs {
        let state = run_state(&out.join(&r.name));
        s.push_str(&format!("{}\t{}\t{:?}\t{}\n", r.index, r.name, state, r.overrides.join(" ")));
    }
    s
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

    fn finished(&self, name: &str) {
        let mut running = self.running.lock().unwrap();
        if let Some(k) = running.iter().position(|(n, _, _)| n == name) {
            *self.finished_from.lock().unwrap() += running[k].2;
            running.remove(k);
        }
        self.done.fetch_add(1, Ordering::Relaxed);
    }
}

/// A folder of the study holds the run this study would run there: a changed study file
/// (another value, another base) must not pass off an old run as its own.
fn check_same_scene(dir: &Path, scene: &crate::experiment::scene::Scene) -> Result<(), RunError> {
    let there = load_scene(&dir.join("scene.toml"), &[])?.0;
    let (a, b) = (toml::to_string(&there), toml::to_string(scene));
    if a.is_err() || a != b {
        return Err(RunError::BadInput(format!(
            "error: {} holds a run of another scene than this study's (the study file changed?): use another --out, or remove that folder",
            dir.display()
        )));
    }
    Ok(())
}

/// Run one run of the study in `out/<name>`: afresh, or resumed from its checkpoint.
fn run_one(
    study: &Study,
    r: &RunSpec,
    out: &Path,
    opts: &StudyOptions,
    display: &Arc<Display>,
) -> Result<(), RunError> {
    let dir = out.join(&r.name);
    let state = run_state(&dir);
    let (scene, src) = parse_scene(&study.base_name, &study.base_text, &r.overrides)?;
    if state != RunState::New {
        check_same_scene(&dir, &scene)?;
    }
    if matches!(state, RunState::Finished | RunState::Unstable) {
        return Ok(());
    }
    let resume = state == RunState::Interrupted;
    let (scene, src) = if resume { load_scene(&dir.join("scene.toml"), &[])? } else { (scene, src) };
    let name = r.name.clone();
    let d = display.clone();
    let run_opts = RunOptions {
        out: Some(dir),
        // an unfinished run without a checkpoint starts again
        force: !resume,
        quiet: true,
        threads: Some(opts.threads.max(1)),
        backend: opts.backend.clone(),
        resume,
        stop: opts.stop.clone(),
        stop_after: None,
        observer: Some(Arc::new(move |s| d.update(&name, s))),
    };
    let result = execute(&scene, &src, &run_opts).map(|_| ());
    display.finished(&r.name);
    match result {
        Err(RunError::Unstable(m)) => {
            eprintln!("study: run {} stopped as unstable (kept; the report marks it):\n{m}", r.name);
            Ok(())
        }
        other => other,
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
    let already = picked
        .iter()
        .filter(|r| matches!(run_state(&opts.out.join(&r.name)), RunState::Finished | RunState::Unstable))
        .count();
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
    let next = AtomicUsize::new(0);
    let errors: Mutex<Vec<RunError>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(r) = picked.get(k) else { break };
                if opts.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed)) {
                    break;
                }
                if let Err(e) = run_one(study, r, &opts.out, opts, &display) {
                    errors.lock().unwrap().push(e);
                }
            });
        }
    });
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

/// The study's default output directory: `runs/study-<file stem>`.
pub fn default_out(study: &Study) -> PathBuf {
    let stem = Path::new(&study.name).file_stem().and_then(|s| s.to_str()).unwrap_or("study").to_string();
    PathBuf::from("runs").join(format!("study-{stem}"))
}
