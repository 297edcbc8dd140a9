//! The run itself: choose the engine (`backend.rs`), settle the dry bed, wet it, step to
//! the horizon with granule samples, state files and checkpoints, and write the summary
//! (the outputs: `outputs.rs`). A run resumed from its checkpoint (`RunOptions::resume`)
//! takes up the same loop where the checkpoint left it, so the steps it takes are those
//! the uninterrupted run takes.

use super::checkpoint::{self, Checkpoint, RunBook};
use super::progress::Progress;
use super::{
    default_out_dir, f32_resolution_note, log, setup, startup_report, wet_bed, BackendChoice, BedPlan, RunError,
    RunOptions, RunReport, Setup, Status,
};
use crate::engine::cpu::{liquid_in_bonds_and_films, CpuEngine, Energy, PhaseTimes};
use crate::engine::ensemble::Seat;
use crate::engine::gpu::context::choose_adapter;
use crate::engine::gpu::engine::{GpuOptions, Precision};
use crate::engine::gpu::{AdapterChoice, AdapterSummary, GpuContext};
use crate::engine::{Simulation, Stop};
use crate::experiment::granule::{label_components, GranuleTracker};
use crate::experiment::output::analytics::{self, CsvLog, GRANULES_HEADER, THERMO_HEADER};
use crate::experiment::output::{self, GranuleLog};
use crate::experiment::scene::{gpu_slots_for, GpuPrecision, Scene, Source};
use crate::model::stability::Margins;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

mod backend;
mod outputs;

use backend::{choose_backend, join_ensemble, EngineLabel, EnsembleEntry, Pick};
use outputs::{to_json, UnstableSummary};

/// The output directory: made ready for a new run (refusing results unless --force),
/// or, to resume, one that holds a checkpoint.
fn output_dir(scene: &Scene, src: &Source, opts: &RunOptions) -> Result<PathBuf, RunError> {
    let dir = match (&opts.out, &scene.output.dir) {
        (Some(d), _) => d.clone(),
        (None, Some(d)) => PathBuf::from(d),
        (None, None) => default_out_dir(&src.name),
    };
    if opts.resume {
        if !dir.join(checkpoint::FILE).is_file() {
            let finished = dir.join("summary.json").is_file();
            return Err(RunError::BadInput(format!(
                "error: --resume {}: no {} there{}",
                dir.display(),
                checkpoint::FILE,
                if finished { " (the run there has finished: its results are complete)" } else { "" }
            )));
        }
    } else {
        output::prepare_dir(&dir, opts.force).map_err(RunError::BadInput)?;
    }
    Ok(dir)
}

/// `scene.toml`: the scene as run, with where it came from.
fn record_scene(dir: &Path, src: &Source, scene_text: &str, dt: f64) -> Result<(), RunError> {
    let header = format!(
        "# The scene wetdem ran (file {} with overrides [{}]), resolved dt = {dt:e} s\n",
        src.name,
        src.overridden.join(", "),
    );
    output::write_atomic(&dir.join("scene.toml"), format!("{header}{scene_text}").as_bytes())
        .map_err(|e| RunError::Other(format!("writing to {}: {e}", dir.display())))
}

/// A run continued to another horizon (its checkpoint's scene with only `time.rotations`
/// or `time.steps` changed): the scene is recorded with the new one, and the results of a
/// finished run are kept under the step they were written at (`state_<done>.csv`, as the
/// periodic state files, `bonds_<done>.csv`, `summary_<done>.json`), so that the folder
/// reads as one run again (unfinished until it reaches the new horizon).
fn extend(dir: &Path, scene_text: &str, done: u64, quiet: bool) -> Result<(), RunError> {
    // The first run's header (its file and overrides), then where the horizon changed.
    let old = std::fs::read_to_string(dir.join("scene.toml")).unwrap_or_default();
    let mut header: String = old.lines().take_while(|l| l.starts_with('#')).map(|l| format!("{l}\n")).collect();
    // Continued again before its next checkpoint (which records the new scene): said once.
    let line = format!("# continued from its checkpoint at measured step {done} to the horizon below\n");
    if !header.ends_with(&line) {
        header.push_str(&line);
    }
    output::write_atomic(&dir.join("scene.toml"), format!("{header}{scene_text}").as_bytes())
        .map_err(|e| RunError::Other(format!("writing to {}: {e}", dir.display())))?;
    let mut kept = Vec::new();
    for (from, to) in [
        ("state_final.csv", format!("state_{done}.csv")),
        ("bonds_final.csv", format!("bonds_{done}.csv")),
        ("summary.json", format!("summary_{done}.json")),
    ] {
        if dir.join(from).is_file() {
            std::fs::rename(dir.join(from), dir.join(&to))
                .map_err(|e| RunError::Other(format!("error: keeping {from} of {} as {to}: {e}", dir.display())))?;
            kept.push(to);
        }
    }
    let kept = if kept.is_empty() { String::new() } else { format!("; its results there kept as {}", kept.join(", ")) };
    log(quiet, format!("  continuing to the new horizon from measured step {done}{kept}"));
    Ok(())
}

/// Run a scene: settle, wet, step, sample, write; or continue one from its checkpoint.
/// Errors carry their exit code.
pub fn execute(scene: &Scene, src: &Source, opts: &RunOptions) -> Result<RunReport, RunError> {
    let threads = match opts.threads.unwrap_or(scene.numerics.threads) {
        0 => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        t => t,
    };
    // A study's ensemble seat first: whatever stops this run before it joins lets the
    // others go on without it.
    let mut seat = opts.ensemble.as_ref().map(|(hub, k)| hub.seat(*k));
    let mut st = setup(scene, src)?;
    st.engine.set_threads(threads);
    let (Pick { ctx, precision, reason, warning }, slots) = match &mut seat {
        Some(s) => join_ensemble(scene, &st.engine, s)?,
        None => {
            let slots = gpu_slots_for(scene);
            (choose_backend(scene, &st.engine, opts)?, slots)
        }
    };
    let on_gpu = ctx.is_some() || seat.is_some();
    let dir = output_dir(scene, src, opts)?;
    let scene_text = toml::to_string(scene).map_err(|e| RunError::Other(format!("cannot record the scene: {e}")))?;
    let (book, gpu_state) = if opts.resume {
        let ck = checkpoint::load(&dir, &scene_text, st.dt).map_err(|m| RunError::BadInput(format!("error: {m}")))?;
        if ck.gpu.is_some() != on_gpu {
            let (wrote, flag) = if on_gpu { ("CPU", "cpu") } else { ("GPU", "gpu") };
            return Err(RunError::BadInput(format!(
                "error: --resume {}: the checkpoint was written by the {wrote} engine; resume it there (--backend {flag}) to go on with its own bits",
                dir.display()
            )));
        }
        if ck.book.wetted && ck.book.done >= st.steps {
            return Err(RunError::BadInput(format!(
                "error: --resume {}: the run has done {} of its {} measured steps: it has finished there; to continue it, give a longer horizon (--set time.rotations=R or --set time.steps=N)",
                dir.display(),
                ck.book.done,
                st.steps
            )));
        }
        let extended = ck.scene != scene_text;
        st.engine.restore(ck.engine).map_err(|m| RunError::BadInput(format!("error: {}: {m}", dir.display())))?;
        // Only once the checkpoint is taken up: a refused one leaves the folder as it was.
        if extended {
            extend(&dir, &scene_text, ck.book.done, opts.quiet)?;
        }
        (ck.book, ck.gpu)
    } else {
        record_scene(&dir, src, &scene_text, st.dt)?;
        (RunBook::default(), None)
    };
    let label = EngineLabel {
        backend: if on_gpu { "gpu" } else { "cpu" },
        precision: precision.name(),
        adapter: ctx.as_ref().map(|c| c.adapter.name.clone()).or(opts.ensemble.as_ref().map(|(h, _)| h.adapter())),
        threads,
        gpu_slots: on_gpu.then_some(slots),
        ensemble: seat.as_ref().map(|s| s.place()).map(|(members, index)| EnsembleEntry { members, index }),
    };
    report_start(src, &mut st, &dir, &label, (reason, warning), opts);
    let gpu_options = GpuOptions { slots, precision, ..Default::default() };
    let Setup { mut engine, margins, dt, steps, steps_per_rotation, sample_every, bed, .. } = st;
    let checkpoint_every = match (scene.output.checkpoint_every, steps_per_rotation) {
        (Some(0), _) => u64::MAX,
        (Some(n), _) => n,
        (None, Some(spr)) => spr.ceil() as u64,
        (None, None) => 100_000,
    };
    let log_of = |name: &'static str, header: &str| {
        if opts.resume {
            CsvLog::resume(name, header, &dir, book.done)
        } else {
            CsvLog::new(name, header)
        }
    };
    let mut r = Runner {
        sim: match seat {
            Some(s) => Simulation::seated(&mut engine, s),
            None => {
                Simulation::new(&mut engine, ctx, gpu_options).map_err(|e| RunError::BadInput(format!("error: {e}")))?
            }
        },
        plan: bed,
        steps,
        steps_per_rotation,
        sample_every: sample_every.unwrap_or(u64::MAX),
        state_every: if scene.output.state_every == 0 { u64::MAX } else { scene.output.state_every },
        checkpoint_every,
        vtk: scene.output.vtk,
        thermo_every: scene.output.thermo_every.unwrap_or((steps / 100).max(1)).max(1),
        thermo: log_of("thermo.csv", THERMO_HEADER),
        granules: log_of("granules.csv", GRANULES_HEADER),
        bonds_at: None,
        started: Instant::now(),
        done_at_start: book.done,
        dir,
        opts,
        scene_text,
        dt,
        margins,
        book,
        label,
        axial0: None,
    };
    if let Some(st) = &gpu_state {
        r.sim.load_gpu(st).map_err(|e| RunError::BadInput(format!("error: --resume {}: {e}", r.dir.display())))?;
    }
    r.settle()?;
    r.wet()?;
    r.measure()?;
    r.finish()
}

/// The start-up report (and the f32 note as a warning where the GPU runs in f32).
fn report_start(
    src: &Source,
    st: &mut Setup,
    dir: &Path,
    label: &EngineLabel,
    (reason, warning): (Option<String>, Option<String>),
    opts: &RunOptions,
) {
    let quiet = opts.quiet;
    let verb = if opts.resume { "resuming" } else { "" };
    log(quiet, format!("wetdem: {verb}{}{} -> {}", if verb.is_empty() { "" } else { " " }, src.name, dir.display()));
    for line in startup_report(st, label.backend, label.threads) {
        log(quiet, line);
    }
    if let Some(a) = &label.adapter {
        log(
            quiet,
            format!(
                "  GPU engine on {a} ({}; {} neighbour slots a particle)",
                label.precision,
                label.gpu_slots.unwrap_or_default()
            ),
        );
    }
    if let Some(why) = reason {
        log(quiet, format!("  {}: {why}", if label.adapter.is_some() { "precision auto" } else { "backend auto" }));
    }
    if let Some(note) = warning {
        st.margins.warnings.push(format!("GPU engine (f32): {note}"));
        log(quiet, format!("  warning: GPU engine (f32): {note}"));
    }
}

/// One run in progress: the engine, its plan, and what it has done (`RunBook`, which a
/// checkpoint holds).
struct Runner<'a> {
    sim: Simulation<'a>,
    plan: Option<BedPlan>,
    steps: u64,
    steps_per_rotation: Option<f64>,
    sample_every: u64,
    state_every: u64,
    checkpoint_every: u64,
    /// ParaView frames at the state outputs (`output.vtk`)
    vtk: bool,
    thermo_every: u64,
    thermo: CsvLog,
    granules: CsvLog,
    /// the bonds of `bonds()` and the (steps done, wetted) they belong to
    bonds_at: Option<(BondsKey, Vec<(u32, u32)>)>,
    /// this session's start, and the measured steps done then (for the rate)
    started: Instant,
    done_at_start: u64,
    dir: PathBuf,
    opts: &'a RunOptions,
    scene_text: String,
    dt: f64,
    margins: Margins,
    book: RunBook,
    label: EngineLabel,
    /// each particle's axial coordinate at wetting, by id (`AXIAL_REFERENCE`): None until
    /// the first sample reads or writes it, Some(None) for a run resumed from before it
    axial0: Option<Option<Vec<f64>>>,
}

/// When a bond list was read: (steps done in all, wetted).
type BondsKey = (u64, bool);

/// The first multiple of `every` after `done`.
fn next_multiple(done: u64, every: u64) -> u64 {
    (done / every + 1).saturating_mul(every)
}

impl Runner<'_> {
    fn settle_steps(&self) -> u64 {
        self.plan.as_ref().map(|p| p.settle_steps).unwrap_or(0)
    }

    fn io_err(&self, e: std::io::Error) -> RunError {
        RunError::Other(format!("writing to {}: {e}", self.dir.display()))
    }

    /// The bonds now (particle ids), read once per point of the run: a sample, a thermo
    /// line and a state output at the same step share one readback on the GPU.
    fn bonds(&mut self) -> Vec<(u32, u32)> {
        let at = (self.total_done(), self.book.wetted);
        match &self.bonds_at {
            Some((k, b)) if *k == at => b.clone(),
            _ => {
                let b = self.sim.bonds();
                self.bonds_at = Some((at, b.clone()));
                b
            }
        }
    }

    /// Steps done in all, settling included.
    fn total_done(&self) -> u64 {
        self.book.settled + self.book.done
    }

    /// Where a test's `stop_after` falls, as a bound on the next chunk's end (in the
    /// counter `done` of the current stage, whose stage began at `base` total steps).
    fn stop_bound(&self, done: u64, base: u64) -> u64 {
        match self.opts.stop_after {
            Some(s) if s > base + done => s - base,
            _ => u64::MAX,
        }
    }

    /// Whether to stop now: SIGINT/SIGTERM, or a test's stop point reached.
    fn stop_due(&self) -> bool {
        self.opts.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
            || self.opts.stop_after.is_some_and(|s| self.total_done() >= s)
    }

    fn checkpoint(&mut self) -> Result<(), RunError> {
        self.flush_logs()?;
        // A GPU run: the device's state, over the CPU engine's synced copy.
        self.sim.sync();
        let ck = Checkpoint {
            scene: self.scene_text.clone(),
            dt: self.dt,
            book: self.book.clone(),
            engine: self.sim.cpu.snapshot(),
            gpu: self.sim.save_gpu(),
        };
        checkpoint::save(&self.dir, &ck).map_err(|m| RunError::Other(format!("error: {m}")))
    }

    /// thermo.csv and granules.csv with every row so far (`CsvLog::push` writes at most
    /// once a second): at a checkpoint (a resumed run continues them from the files), at
    /// a stop, at the end.
    fn flush_logs(&mut self) -> Result<(), RunError> {
        let dir = &self.dir;
        let err = |e: std::io::Error| RunError::Other(format!("writing to {}: {e}", dir.display()));
        self.thermo.flush(dir).map_err(err)?;
        self.granules.flush(dir).map_err(err)
    }

    /// Stop on request: write the checkpoint and say how to continue (exit 130).
    fn interrupt(&mut self) -> RunError {
        match self.checkpoint() {
            Ok(()) => RunError::Interrupted(format!(
                "interrupted at step {}: checkpoint written; continue with `wetdem run --resume {}{}`",
                self.total_done(),
                self.dir.display(),
                if self.sim.is_gpu() { " --backend gpu" } else { "" }
            )),
            Err(e) => e,
        }
    }

    fn status(&self, n_g: Option<usize>) {
        if let Some(obs) = &self.opts.observer {
            let total = (self.settle_steps() + self.steps).max(1);
            let rotations = self.steps_per_rotation.map(|s| self.book.done as f64 / s).unwrap_or(0.0);
            obs(Status { fraction: self.total_done() as f64 / total as f64, rotations, n_g });
        }
    }

    /// Settle the dry bed (docs/model.md 9), from where a checkpoint left it.
    fn settle(&mut self) -> Result<(), RunError> {
        let total = self.settle_steps();
        if self.book.wetted || self.book.settled >= total {
            return Ok(());
        }
        let quiet = self.opts.quiet;
        log(quiet, format!("  settling the dry bed: {total} steps"));
        let mut prog = Progress::new("settling", total, quiet);
        let chunk = (total / 200).max(1);
        while self.book.settled < total {
            let done = self.book.settled;
            let next = [total, done + chunk, next_multiple(done, self.checkpoint_every), self.stop_bound(done, 0)]
                .into_iter()
                .min()
                .unwrap();
            let t = Instant::now();
            let r = self.sim.run(next - done);
            self.book.settle_seconds += t.elapsed().as_secs_f64();
            if let Err(stop) = r {
                prog.finish();
                return Err(self.unstable(&stop));
            }
            self.book.settled = next;
            prog.update(next, "");
            self.status(None);
            if self.stop_due() {
                prog.finish();
                return Err(self.interrupt());
            }
            if next.is_multiple_of(self.checkpoint_every) && next < total {
                self.checkpoint()?;
            }
        }
        prog.finish();
        self.sim.sync();
        Ok(())
    }

    /// Wet the settled bed and take the first sample (once; a resumed run past it skips).
    fn wet(&mut self) -> Result<(), RunError> {
        if self.book.wetted {
            return Ok(());
        }
        let n = self.sim.cpu.len();
        if let Some(plan) = self.plan.clone() {
            // The GPU restarts from the CPU's lists and forces (springs of the settled bed
            // start again at zero).
            if let Some((seed, point)) = wet_bed(self.sim.cpu, &plan) {
                self.book.tracker = Some(GranuleTracker::new(n, &seed));
                self.book.glog = Some(GranuleLog::new());
                self.book.seed_point = Some(point.to_array());
                let bonds = self.sim.cpu.bonds().len();
                log(
                    self.opts.quiet,
                    format!("  wetted {} seed + {} free particles; {bonds} bonds", seed.len(), plan.free_wet),
                );
            }
            self.sim.restart_gpu().map_err(|e| RunError::BadInput(format!("error: {e}")))?;
        }
        let e = &*self.sim.cpu;
        self.book.step0 = e.step;
        self.book.t0 = e.time;
        self.book.liquid_total = e.liquid_total();
        self.book.wetted = true;
        self.sample(self.book.step0)?;
        if self.vtk {
            // The bed as wetted, the first frame of the series.
            self.state_output(0, "state_0.csv")?;
        }
        Ok(())
    }

    /// Step to the horizon, stopping at each event: sample, state file, progress tick,
    /// checkpoint, stop point.
    fn measure(&mut self) -> Result<(), RunError> {
        let steps = self.steps;
        (self.started, self.done_at_start) = (Instant::now(), self.book.done);
        let mut prog = Progress::new("running", steps, self.opts.quiet);
        let progress_every = (steps / 200).max(1);
        let base = self.book.settled;
        while self.book.done < steps {
            let done = self.book.done;
            let next = [
                steps,
                next_multiple(done, self.sample_every),
                next_multiple(done, self.state_every),
                next_multiple(done, progress_every),
                next_multiple(done, self.checkpoint_every),
                next_multiple(done, self.thermo_every),
                self.stop_bound(done, base),
            ]
            .into_iter()
            .min()
            .unwrap();
            let t = Instant::now();
            let r = self.sim.run(next - done);
            self.book.wall += t.elapsed().as_secs_f64();
            if let Err(stop) = r {
                prog.finish();
                return Err(self.unstable(&stop));
            }
            self.book.done = next;
            self.after_chunk(next, &mut prog)?;
            if self.stop_due() && next < steps {
                prog.finish();
                return Err(self.interrupt());
            }
        }
        prog.finish();
        Ok(())
    }

    /// The events at `done` measured steps.
    fn after_chunk(&mut self, done: u64, prog: &mut Progress) -> Result<(), RunError> {
        if done.is_multiple_of(self.sample_every) || done == self.steps {
            self.sample(self.book.step0 + done)?;
        }
        if done.is_multiple_of(self.state_every) && done != self.steps {
            self.state_output(done, &format!("state_{done}.csv"))?;
        }
        if done.is_multiple_of(self.thermo_every) || done == self.steps {
            self.thermo_line(done)?;
        }
        if done.is_multiple_of(self.checkpoint_every) && done != self.steps {
            self.checkpoint()?;
        }
        let extra = self
            .book
            .glog
            .as_ref()
            .and_then(|g| g.rows.last())
            .map(|(_, _, rot, s)| {
                format!(
                    "rotations {rot:.2}, N_g {} (+{} -{}), bonds {}, free wet {}",
                    s.n_g, s.accreted, s.eroded, s.bonds, s.free_wet
                )
            })
            .unwrap_or_default();
        prog.update(done, &extra);
        self.status(self.last_n_g());
        Ok(())
    }

    /// An unstable stop (exit 3): the state there, granule.csv and a summary saying
    /// where and when; the last periodic checkpoint is kept as it was.
    fn unstable(&mut self, stop: &Stop) -> RunError {
        let inst = match stop {
            Stop::Unstable(i) => i.clone(),
            Stop::Capacity(m) => return RunError::Other(format!("error: {m}")),
        };
        self.sim.sync();
        let _ = self.flush_logs();
        let labels = label_components(self.sim.cpu.len(), &self.sim.bonds());
        let main_step = inst.step.saturating_sub(self.book.step0);
        let dir = &self.dir;
        let _ = output::write_atomic(
            &dir.join(format!("state_{main_step}.csv")),
            output::state_csv(self.sim.cpu, &labels).as_bytes(),
        );
        if let Some(g) = &self.book.glog {
            let _ = g.write(dir);
        }
        let summary = UnstableSummary { engine: self.label.clone(), exit: "unstable", unstable: &inst };
        let _ = output::write_atomic(&dir.join("summary.json"), to_json(&summary).as_bytes());
        let kept = if dir.join(checkpoint::FILE).is_file() {
            format!("; its last checkpoint is kept (`wetdem run --resume {}`)", dir.display())
        } else {
            String::new()
        };
        RunError::Unstable(format!(
            "error: {inst}\n  (what was written so far is kept in {}{kept}; a smaller time.dt may help)",
            dir.display()
        ))
    }
}
