//! The `wetdem` command line (docs/scene.md): `run` (and `run --resume`), `check`,
//! `study`, `info`, `bench`, `stress`; no subcommand runs the built-in quick scene.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;
use wetdem::experiment::run::{execute, RunError, RunOptions};
use wetdem::experiment::scene;
use wetdem::model::laws::{Treatment, Viscous};

#[derive(Parser)]
#[command(name = "wetdem", version, about = "DEM of wet granular media in a rotating drum")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
enum Backend {
    /// a hardware GPU when one is found, else the CPU engine
    #[default]
    Auto,
    Cpu,
    Gpu,
}

/// Options `bench` and `stress` share.
#[derive(Args)]
struct SweepArgs {
    /// output directory (default: runs/bench or runs/stress, numbered when it holds results)
    #[arg(long)]
    out: Option<PathBuf>,
    /// replace the results already in the output directory
    #[arg(long)]
    force: bool,
    /// worker threads of the CPU engine (0 = all cores)
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

impl SweepArgs {
    /// (output directory, threads) with the defaults resolved.
    fn resolve(&self, default_dir: &str) -> (PathBuf, usize) {
        let threads = match self.threads {
            0 => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            t => t,
        };
        (
            self.out
                .clone()
                .unwrap_or_else(|| wetdem::experiment::output::fresh_dir(std::path::Path::new(default_dir))),
            threads,
        )
    }
}

/// `wetdem run`'s arguments.
#[derive(Args, Default)]
struct RunArgs {
    /// scene file (TOML) or a built-in preset: quick, paper-mm, paper-table1, hertz-drum, bench/dry-5k, ... (a name that is neither lists them all)
    scene: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "auto")]
    backend: Backend,
    /// output directory (overrides output.dir)
    #[arg(long)]
    out: Option<PathBuf>,
    /// override a scene key, e.g. --set time.dt=5e-8 (repeatable)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// replace the results already in the output directory
    #[arg(long)]
    force: bool,
    /// worker threads of the CPU engine (overrides numerics.threads; 0 = all cores)
    #[arg(long)]
    threads: Option<usize>,
    /// GPU adapter whose name contains this (implies --backend gpu; or WGPU_ADAPTER_NAME)
    #[arg(long)]
    adapter: Option<String>,
    /// no progress output
    #[arg(long, short)]
    quiet: bool,
    /// continue the run in DIR from its checkpoint (its scene.toml; no SCENE or --out; --set
    /// only for a longer horizon, time.rotations or time.steps, of a run finished or not)
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "out", "force"])]
    resume: Option<PathBuf>,
}

/// `wetdem study`'s arguments.
#[derive(Args)]
struct StudyArgs {
    /// study file (TOML), or a built-in one: study/quick, study/paper-mm, study/paper-table1
    study: PathBuf,
    /// output directory (default: runs/study-<name>)
    #[arg(long)]
    out: Option<PathBuf>,
    /// print the runs (index, folder, state, overrides) and exit
    #[arg(long)]
    list: bool,
    /// run only the K-th run (as --list numbers them), then aggregate what has finished
    #[arg(long, value_name = "K")]
    only: Option<usize>,
    /// aggregate what has finished, run nothing
    #[arg(long)]
    report: bool,
    /// aggregate every run so far, finished or not, each cut at the least horizon an
    /// unfinished run has reached, into OUT/interim/; run nothing (safe while the study runs)
    #[arg(long, conflicts_with_all = ["list", "only", "report"])]
    interim: bool,
    /// aggregate the study's records in CSV (a study.csv it wrote, such as those kept in
    /// docs/studies/) into --out, as --report does from the run folders; run nothing
    #[arg(long, value_name = "CSV", requires = "out", conflicts_with_all = ["list", "only", "report", "interim"])]
    records: Option<PathBuf>,
    /// runs at once (default: study.jobs, else the cores / --threads)
    #[arg(long)]
    jobs: Option<usize>,
    /// CPU threads of each run
    #[arg(long, default_value_t = 1)]
    threads: usize,
    #[arg(long, value_enum, default_value = "auto")]
    backend: Backend,
    /// no progress output
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene file or a built-in preset (without one: the quick scene, configs/quick.toml)
    Run(RunArgs),
    /// Run a study (docs/study.md): every combination of the swept scene keys times the
    /// replicas, each an ordinary run in its own folder; then the aggregate (study.csv,
    /// study.md, fig4.png, fig5.png). Run it again on the same --out to continue it.
    Study(StudyArgs),
    /// Check a scene without running it: validate, build the bed, print the start-up
    /// report (exit 0), or the error (exit 2)
    Check {
        /// scene file (TOML) or a built-in preset (as `wetdem run` takes it); without one,
        /// the quick scene
        scene: Option<PathBuf>,
        /// override a scene key, e.g. --set bed.count=20000 (repeatable), as `wetdem run` takes it
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// gpu: also say what a GPU run needs (device memory and the largest binding, in
        /// each precision) against the adapter's limits (exit 2 without an adapter)
        #[arg(long, value_enum, default_value = "cpu")]
        backend: CheckBackend,
        /// the GPU adapter to check against (a substring of its name, as `wetdem info` lists)
        #[arg(long)]
        adapter: Option<String>,
    },
    /// Show the compute devices found and the one a run would use
    Info,
    /// Numerical stability, measured: a dt sweep against the start-up limits, extreme
    /// scenes, a soak and the long-horizon accuracy check; writes sweep.csv/png,
    /// extremes.csv, soak.csv, horizon.csv and stress.md
    Stress {
        /// the short version (fewer dts, shorter runs, a 1e5-step soak)
        #[arg(long)]
        quick: bool,
        /// only the long-horizon accuracy check (kinetic energy and bonds over 2000 t_col)
        #[arg(long)]
        horizon: bool,
        /// only the dt sweep (each bed at dt = t_col/n against the start-up refusal)
        #[arg(long = "sweep", conflicts_with = "horizon")]
        sweep_only: bool,
        /// the long-horizon check's viscous treatments (exponential, explicit, split,
        /// split:N for N damping sweeps; comma-separated; default exponential and split,
        /// side by side)
        #[arg(long, value_delimiter = ',', value_parser = Treatment::parse)]
        viscous: Vec<Treatment>,
        /// the long-horizon check's beds by name (wet-10um-1k, paper-mm-1k; default both)
        #[arg(long = "bed", value_delimiter = ',')]
        beds: Vec<String>,
        #[command(flatten)]
        sweep: SweepArgs,
    },
    /// Run time against error: sweep backends, dt, viscous treatment, skin and re-sort
    /// interval over the benchmark scenes; writes bench.csv, bench.md and bench.png
    Bench {
        /// scene files or presets (default: the built-in configs/bench/*.toml)
        scenes: Vec<PathBuf>,
        /// the short sweep (a shorter horizon, fewer variants; under 10 minutes on 2 cores)
        #[arg(long)]
        quick: bool,
        #[command(flatten)]
        sweep: SweepArgs,
        /// leave out the GPU rows
        #[arg(long)]
        no_gpu: bool,
        /// GPU adapter whose name contains this
        #[arg(long)]
        adapter: Option<String>,
    },
}

fn main() -> ExitCode {
    quiet_mesa_loader();
    let cli = Cli::parse();
    match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(a) => cmd_run(a),
        Command::Study(a) => cmd_study(a),
        Command::Check { scene, sets, backend, adapter } => cmd_check(&scene, &sets, backend, adapter),
        Command::Info => cmd_info(),
        Command::Stress { quick, horizon, sweep_only, viscous, beds, sweep } => {
            cmd_stress(StressParts { quick, horizon, sweep: sweep_only }, viscous, beds, &sweep)
        }
        Command::Bench { scenes, quick, sweep, no_gpu, adapter } => cmd_bench(scenes, quick, &sweep, no_gpu, adapter),
    }
}

/// `wetdem run`: a scene (or `--resume DIR`) to its results; exit 2 for bad input, 3
/// for an instability, 130 when interrupted.
fn cmd_run(a: RunArgs) -> ExitCode {
    let RunArgs { scene, backend, out, sets, force, threads, adapter, quiet, resume } = a;
    let backend = match backend {
        Backend::Auto if adapter.is_none() => wetdem::experiment::run::BackendChoice::Auto,
        Backend::Cpu => wetdem::experiment::run::BackendChoice::Cpu,
        Backend::Auto | Backend::Gpu => wetdem::experiment::run::BackendChoice::Gpu { adapter },
    };
    let (scene, out) = match &resume {
        Some(dir) => (Some(dir.join("scene.toml")), Some(dir.clone())),
        None => (scene, out),
    };
    if let (Some(dir), Some(bad)) = (&resume, sets.iter().find(|s| !is_horizon(s))) {
        eprintln!(
            "error: --resume {} --set {bad}: a resumed run takes its scene from its scene.toml; only its horizon ({}) may be set",
            dir.display(),
            wetdem::experiment::scene::HORIZON_KEYS.join(" or ")
        );
        return ExitCode::from(2);
    }
    let (sc, src) = match load(&scene, &sets) {
        Ok(v) => v,
        Err(code) => return code,
    };
    let stop = match stop_on_signals() {
        Ok(f) => f,
        Err(code) => return code,
    };
    let opts = RunOptions {
        out,
        force,
        quiet,
        threads,
        backend,
        resume: resume.is_some(),
        stop: Some(stop),
        ..Default::default()
    };
    match execute(&sc, &src, &opts) {
        Ok(r) => {
            println!("results in {}", r.dir.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// Whether a `--set KEY=VALUE` sets a run's horizon (read as `load` reads it; a malformed
/// one does not).
fn is_horizon(set: &str) -> bool {
    use wetdem::experiment::scene::{parse_override, HORIZON_KEYS};
    parse_override(set).is_ok_and(|(key, _)| HORIZON_KEYS.contains(&key.as_str()))
}

/// What `wetdem check` checks a scene for.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum CheckBackend {
    /// the CPU engine (the start-up report)
    Cpu,
    /// and a GPU run's needs against the adapter's limits
    Gpu,
}

/// `wetdem check --backend gpu`: a GPU run's memory and largest binding in each precision
/// against the adapter's limits; an error (exit 2) without an adapter.
fn check_gpu(sc: &scene::Scene, st: &wetdem::experiment::run::Setup, adapter: Option<String>) -> Result<(), String> {
    use wetdem::engine::gpu::engine::{memory_needed, Precision};
    let choice = wetdem::engine::gpu::AdapterChoice { name: adapter, allow_software: true };
    let a = wetdem::engine::gpu::context::choose_adapter(&choice).map_err(|e| format!("--backend gpu: {e}"))?;
    let a = wetdem::engine::gpu::AdapterSummary::of(&a);
    let limit = a.max_storage_binding_bytes.min(a.max_buffer_bytes);
    let k = scene::gpu_slots_for(sc);
    let (radii, skin) = (&st.engine.p.radius, st.engine.skin());
    println!("  GPU ({}; largest binding allowed {} MiB):", a.name, limit >> 20);
    for p in [Precision::F32, Precision::Mixed, Precision::F64] {
        if p != Precision::F32 && !a.shader_f64 {
            println!("    {}: needs SHADER_F64, which this adapter lacks", p.name());
            continue;
        }
        let mesh = st.engine.drum.as_ref().and_then(|d| d.mesh.as_deref());
        let (total, largest) = memory_needed(radii, skin, k, p, mesh);
        // The bed's own rows scaled down (not the smallest particle's k for every one).
        let verdict = if largest <= limit {
            "fits".to_string()
        } else {
            format!("does not fit: about {} particles like these would", radii.len() as u64 * limit / largest)
        };
        println!(
            "    {}: {:.1} MiB of device memory, largest binding {:.1} MiB ({verdict})",
            p.name(),
            total as f64 / 1048576.0,
            largest as f64 / 1048576.0
        );
    }
    Ok(())
}

/// `wetdem check`: validate, build the bed, print the start-up report.
fn cmd_check(scene: &Option<PathBuf>, sets: &[String], backend: CheckBackend, adapter: Option<String>) -> ExitCode {
    let (sc, src) = match load(scene, sets) {
        Ok(v) => v,
        Err(code) => return code,
    };
    // The cost first (no pour): a bed that cannot fit is refused before it is poured.
    let estimate = wetdem::experiment::run::estimate::estimate(&sc, &src);
    match wetdem::experiment::run::setup(&sc, &src) {
        Ok(st) => {
            println!("{}: ok", src.name);
            for l in wetdem::experiment::run::startup_report(
                &st,
                "cpu",
                std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            ) {
                println!("{l}");
            }
            if let Ok(e) = estimate {
                println!("  {}", e.line());
            }
            if backend == CheckBackend::Gpu {
                if let Err(m) = check_gpu(&sc, &st, adapter) {
                    eprintln!("error: {m}");
                    return ExitCode::from(2);
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// `wetdem info`: the devices found and the one a run would use.
fn cmd_info() -> ExitCode {
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    println!("CPU engine: {threads} threads (f64)");
    let adapters = wetdem::engine::gpu::context::list_adapters();
    if adapters.is_empty() {
        println!("GPU adapters: none. {}", wetdem::engine::gpu::context::INSTALL_HINT);
    } else {
        println!("GPU adapters:");
        for a in &adapters {
            for l in a.lines() {
                println!("  {l}");
            }
        }
    }
    let gpu = wetdem::engine::gpu::AdapterChoice { allow_software: true, ..Default::default() };
    match wetdem::engine::gpu::context::choose_adapter(&gpu) {
        Ok(a) => println!("--backend gpu would use: {}", a.get_info().name),
        Err(e) => println!("--backend gpu: {e}"),
    }
    match wetdem::engine::gpu::context::choose_adapter(&Default::default()) {
        Ok(a) => println!("--backend auto would use the GPU engine on {}", a.get_info().name),
        Err(_) => {
            println!("--backend auto would use the CPU engine (no hardware GPU; it beats a software adapter)")
        }
    }
    ExitCode::SUCCESS
}

/// `wetdem stress`.
/// Which parts of `wetdem stress` run, and how long.
struct StressParts {
    quick: bool,
    horizon: bool,
    sweep: bool,
}

fn cmd_stress(parts: StressParts, viscous: Vec<Treatment>, beds: Vec<String>, sweep: &SweepArgs) -> ExitCode {
    let (out, threads) = sweep.resolve("runs/stress");
    let opts = wetdem::tools::stress::StressOptions {
        quick: parts.quick,
        horizon_only: parts.horizon,
        sweep_only: parts.sweep,
        out: out.clone(),
        force: sweep.force,
        threads,
        horizon_viscous: if viscous.is_empty() {
            vec![Treatment::of(Viscous::Exponential), Treatment::of(Viscous::Split)]
        } else {
            viscous
        },
        horizon_scenes: beds,
    };
    finish(wetdem::tools::stress::stress(&opts).map(|md| println!("{md}")), &out)
}

/// `wetdem bench`: the given scenes, or the built-in benchmark scenes.
fn cmd_bench(scenes: Vec<PathBuf>, quick: bool, sweep: &SweepArgs, no_gpu: bool, adapter: Option<String>) -> ExitCode {
    let scenes = if scenes.is_empty() {
        // The benchmark scenes built into the binary (configs/bench/*.toml).
        wetdem::experiment::presets::PRESETS
            .iter()
            .filter_map(|(k, _)| k.strip_prefix("bench/").map(|n| PathBuf::from(format!("configs/bench/{n}.toml"))))
            .collect()
    } else {
        scenes
    };
    let (out, threads) = sweep.resolve("runs/bench");
    let opts = wetdem::tools::bench::BenchOptions {
        quick,
        scenes,
        out: out.clone(),
        force: sweep.force,
        threads,
        gpu: (!no_gpu).then_some(adapter),
    };
    finish(wetdem::tools::bench::bench(&opts).map(|_| ()), &out)
}

/// `wetdem study`: load and check the study (exit 2 naming the key), then list, report
/// or run it.
fn cmd_study(a: StudyArgs) -> ExitCode {
    let StudyArgs { study: path, out, list, only, report, interim, records, jobs, threads, backend, quiet } = a;
    let study = match wetdem::experiment::study::load_study(&path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let out = out.unwrap_or_else(|| wetdem::experiment::study::default_out(&study));
    if list {
        let (lines, total) = wetdem::experiment::study::list(&study, &out);
        print!("{lines}");
        let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let d = wetdem::experiment::run::estimate::duration;
        eprintln!(
            "expected: {} of one core left in all; {} with {cores} runs at once on this machine's {cores} cores \
             (the rates of BENCHMARKS.md's 2-core machine, {}; each run prints its own)",
            d(total),
            d(total / cores as f64),
            wetdem::experiment::run::estimate::RATES_OF
        );
        return ExitCode::SUCCESS;
    }
    if let Some(csv) = records {
        return finish(
            wetdem::experiment::study::report::write_records(&study, &csv, &out).map(|md| println!("{md}")),
            &out,
        );
    }
    if report {
        return finish(wetdem::experiment::study::report::write(&study, &out).map(|md| println!("{md}")), &out);
    }
    if interim {
        let dir = out.join(wetdem::experiment::study::report::INTERIM);
        return finish(wetdem::experiment::study::report::write_interim(&study, &out).map(|md| println!("{md}")), &dir);
    }
    let stop = match stop_on_signals() {
        Ok(f) => f,
        Err(code) => return code,
    };
    let backend = match backend {
        Backend::Auto => wetdem::experiment::run::BackendChoice::Auto,
        Backend::Cpu => wetdem::experiment::run::BackendChoice::Cpu,
        Backend::Gpu => wetdem::experiment::run::BackendChoice::Gpu { adapter: None },
    };
    let opts = wetdem::experiment::study::StudyOptions {
        out: out.clone(),
        jobs,
        only,
        threads,
        backend,
        quiet,
        stop: Some(stop),
    };
    finish(wetdem::experiment::study::study(&study, &opts).map(|md| println!("{md}")), &out)
}

/// SIGINT and SIGTERM raise a flag instead of ending the process: a run finishes its
/// chunk of steps, writes its checkpoint and exits with 130.
fn stop_on_signals() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>, ExitCode> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, flag.clone()) {
            eprintln!("error: cannot install the signal handler: {e}");
            return Err(ExitCode::from(1));
        }
    }
    Ok(flag)
}

/// The end of `bench` and `stress`: where the results are, or the error and its exit code.
fn finish(result: Result<(), RunError>, out: &std::path::Path) -> ExitCode {
    match result {
        Ok(()) => {
            println!("results in {}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// Load a scene file, or the built-in quick scene; a bad one is reported (exit 2).
fn load(scene: &Option<PathBuf>, sets: &[String]) -> Result<(scene::Scene, scene::Source), ExitCode> {
    let parsed = match scene {
        Some(p) => scene::load_scene_or_preset(p, sets),
        None => scene::parse_scene("quick", scene::QUICK_SCENE, sets),
    };
    parsed.map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}

/// Mesa's Vulkan loader prints "XDG_RUNTIME_DIR is invalid or not set" on every adapter
/// probe of a headless machine (here, `--backend auto` probes for a GPU); give it a
/// private runtime directory when there is none. Done first, before any thread exists.
fn quiet_mesa_loader() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("wetdem-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}
