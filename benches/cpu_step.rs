//! CPU engine throughput: particle-steps per second on the benchmark scenes, with 1 and
//! 2 threads on the same settled bed (`cargo bench --bench cpu_step`). Figures go to
//! BENCHMARKS.md with the machine and date.
//!
//! Each scene is set up as `wetdem run` would (bed poured, settled dry, wetted when the
//! scene has wet particles), then timed for `steps` steps per thread count. Per phase
//! (ns per particle-step): drift = half kick + drift + checks (integration), lists =
//! displacement check + binning + list build, bonds, pairs = pair forces, gather = the
//! walls, gather, gravity and second half kick, damping = the split treatment's damping
//! update; and the granule labelling of one sample.
//!
//! Arguments: the scenes to run (dry-5k, all-wet, quick, paper-mm, wet-10um; default all
//! five), `--steps N` (timed steps per thread count), `--threads T` (only that count),
//! `--viscous V` (exponential, split, split:N: step the settled bed under that treatment;
//! default the scene's), `--spc N` (at `t_col / N` instead of the scene's dt), `--gpu`
//! (then the same steps on the GPU engine, any adapter, in the precision auto picks; a
//! row with threads "gpu"), `--no-avx` (the dry contacts' lanes in SSE2 registers even
//! where the processor has AVX; the scene's name says so), `--skin F`
//! (the Verlet skin as a
//! fraction of the smallest diameter, set on the settled bed: the same bed for every skin). The settled, wetted bed is kept in
//! `target/cpu_step-beds/` (postcard of the engine's state) and reused while the scene
//! file is unchanged, so that a profiler (`valgrind --tool=callgrind`) sees the timed
//! steps only; delete the folder to settle afresh.

mod common;

use common::settled;
use std::time::Instant;
use wetdem::experiment::granule::label_components;
use wetdem::model::laws::{self, Treatment};

struct Args {
    only: Vec<String>,
    steps: Option<u64>,
    threads: Vec<usize>,
    skin: Option<f64>,
    viscous: Option<Treatment>,
    spc: Option<f64>,
    gpu: bool,
    no_avx: bool,
}

fn args() -> Args {
    let mut a = Args {
        only: vec![],
        steps: None,
        threads: vec![1, 2],
        skin: None,
        viscous: None,
        spc: None,
        gpu: false,
        no_avx: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        let mut value = |name: &str| {
            it.next().and_then(|v| v.parse::<u64>().ok()).unwrap_or_else(|| panic!("{name} needs a whole number"))
        };
        match x.as_str() {
            "--steps" => a.steps = Some(value("--steps")),
            "--threads" => a.threads = vec![value("--threads") as usize],
            "--viscous" => {
                let v = it.next().unwrap_or_default();
                a.viscous = Some(Treatment::parse(&v).unwrap_or_else(|e| panic!("--viscous: {e}")));
            }
            "--gpu" => a.gpu = true,
            "--no-avx" => a.no_avx = true,
            "--spc" => {
                a.spc = Some(it.next().and_then(|v| v.parse().ok()).expect("--spc needs a number (steps a collision)"))
            }
            "--skin" => {
                a.skin =
                    Some(it.next().and_then(|v| v.parse().ok()).expect("--skin needs a number (fraction of d_min)"))
            }
            _ if x.starts_with('-') => {} // cargo bench's own flags (--bench)
            _ => a.only.push(x),
        }
    }
    a
}

fn main() {
    let a = args();
    let only = a.only;
    // (key for the command line, name, scene, settings, default timed steps)
    let cases: [(&str, &str, &str, &[&str], u64); 5] = [
        ("dry-5k", "dry drum 5000 (LIGGGHTS's)", "configs/bench/dry-5k.toml", &["bed.settle_rotations=0.3"], 5000),
        (
            "all-wet",
            "all-wet drum 5000 (the peer script's --wet)",
            "configs/bench/dry-5k.toml",
            &["bed.settle_rotations=0.3", "bed.granule=100", "bed.free_wet=4900"],
            2000,
        ),
        ("quick", "quick (wet, 3000)", "configs/quick.toml", &[], 4000),
        ("paper-mm", "paper-mm (wet, 5000, alpha 3)", "configs/paper-mm.toml", &["bed.settle_rotations=0.3"], 3000),
        ("wet-10um", "wet 10 um drum (5000, alpha 3)", "configs/bench/wet-10um-5k.toml", &[], 2000),
    ];
    println!("| scene | viscous | t_col/dt | particles | threads | particle-steps/s | list builds per 100 steps | drift | lists | bonds | pairs | gather (walls) | damping | labelling (ms a sample) |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for (key, name, path, sets, steps) in cases {
        if !only.is_empty() && !only.iter().any(|o| o == key) {
            continue;
        }
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let mut engine = settled(path, &sets);
        let e = &mut engine;
        e.set_avx(!a.no_avx);
        let name = if a.no_avx { format!("{name} [no AVX]") } else { name.to_string() };
        let rmin = e.p.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        let t_col = laws::collision_time(0.5 * laws::sphere_mass(e.config().density, rmin), e.params.kn);
        if a.viscous.is_some() || a.spc.is_some() {
            let t = a.viscous.unwrap_or(Treatment { viscous: e.params.viscous, sweeps: e.params.damping_sweeps });
            let dt = a.spc.map_or(e.params.dt, |n| t_col / n);
            e.set_numerics(dt, t.viscous);
            e.params.damping_sweeps = t.sweeps;
        }
        if let Some(f) = a.skin {
            let d_min = 2.0 * e.p.radius.iter().cloned().fold(f64::INFINITY, f64::min);
            e.set_skin(f * d_min);
        }
        let steps = a.steps.unwrap_or(steps);
        for &threads in &a.threads {
            e.set_threads(threads);
            let b0 = e.list.builds;
            let p0 = e.timings;
            let t = Instant::now();
            e.run(steps).expect("run");
            let s = t.elapsed().as_secs_f64();
            let rate = e.len() as f64 * steps as f64 / s;
            let builds = (e.list.builds - b0) as f64 * 100.0 / steps as f64;
            let ns = |a: f64, b: f64| (a - b) * 1e9 / (e.len() as f64 * steps as f64);
            let p = e.timings;
            let t = Instant::now();
            let labels = label_components(e.len(), &e.bonds());
            let label_ms = t.elapsed().as_secs_f64() * 1e3;
            assert_eq!(labels.len(), e.len());
            println!(
                "| {name} | {} | {:.0} | {} | {} | {rate:.3e} | {builds:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {label_ms:.2} |",
                Treatment { viscous: e.params.viscous, sweeps: e.params.damping_sweeps }.name(),
                t_col / e.params.dt,
                e.len(),
                e.config().threads,
                ns(p.drift, p0.drift),
                ns(p.neighbor, p0.neighbor),
                ns(p.bonds, p0.bonds),
                ns(p.pairs, p0.pairs),
                ns(p.gather, p0.gather),
                ns(p.damping, p0.damping)
            );
        }
        if a.gpu {
            gpu_row(&name, e, t_col, steps);
        }
    }
}

/// The GPU engine (any adapter: lavapipe here) from the same state, in the precision
/// `numerics.gpu_precision = "auto"` takes for it: its particle-steps per second.
fn gpu_row(name: &str, e: &wetdem::engine::cpu::CpuEngine, t_col: f64, steps: u64) {
    use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};
    use wetdem::engine::gpu::{AdapterChoice, GpuContext};
    let mixed = wetdem::experiment::run::f32_resolution_note(e).is_some();
    let precision = if mixed { Precision::Mixed } else { Precision::F32 };
    let choice = AdapterChoice { name: None, allow_software: true };
    let ctx = GpuContext::new(&choice, mixed).expect("an adapter (mesa-vulkan-drivers for lavapipe)");
    let adapter = ctx.adapter.name.clone();
    let slots = wetdem::engine::gpu::rows::smallest_row(0.2);
    let mut g =
        GpuEngine::with_options(ctx, e, &GpuOptions { slots, precision, ..Default::default() }).expect("gpu engine");
    g.run(200).expect("warm-up");
    let t = Instant::now();
    g.run(steps).expect("run");
    let rate = e.len() as f64 * steps as f64 / t.elapsed().as_secs_f64();
    println!(
        "| {name} | {} | {:.0} | {} | gpu {} ({adapter}) | {rate:.3e} | | | | | | | | |",
        Treatment { viscous: e.params.viscous, sweeps: e.params.damping_sweeps }.name(),
        t_col / e.params.dt,
        e.len(),
        precision.name()
    );
}
