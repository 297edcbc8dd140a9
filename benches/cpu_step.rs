//! CPU engine throughput: particle-steps per second on the benchmark scenes, with 1 and
//! 2 threads on the same settled bed (`cargo bench --bench cpu_step`). Figures go to
//! BENCHMARKS.md with the machine and date.
//!
//! Each scene is set up as `wetdem run` would (bed poured, settled dry, wetted when the
//! scene has wet particles), then timed for `steps` steps per thread count. Per phase
//! (ns per particle-step): drift = half kick + drift + checks (integration), lists =
//! displacement check + binning + list build, bonds, pairs = pair forces, gather = walls
//! + gather + gravity + second half kick; and the granule labelling of one sample.
//!
//! Arguments: the scenes to run (dry-5k, all-wet, quick, paper-mm; default all four), `--steps N` (timed steps per
//! thread count), `--threads T` (only that count), `--skin F` (the Verlet skin as a
//! fraction of the smallest diameter, set on the settled bed: the same bed for every skin). The settled, wetted bed is kept in
//! `target/cpu_step-beds/` (postcard of the engine's state) and reused while the scene
//! file is unchanged, so that a profiler (`valgrind --tool=callgrind`) sees the timed
//! steps only; delete the folder to settle afresh.

mod common;

use common::settled;
use std::time::Instant;
use wetdem::experiment::granule::label_components;

struct Args {
    only: Vec<String>,
    steps: Option<u64>,
    threads: Vec<usize>,
    skin: Option<f64>,
}

fn args() -> Args {
    let mut a = Args { only: vec![], steps: None, threads: vec![1, 2], skin: None };
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        let mut value = |name: &str| {
            it.next().and_then(|v| v.parse::<u64>().ok()).unwrap_or_else(|| panic!("{name} needs a whole number"))
        };
        match x.as_str() {
            "--steps" => a.steps = Some(value("--steps")),
            "--threads" => a.threads = vec![value("--threads") as usize],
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
    let cases: [(&str, &str, &str, &[&str], u64); 4] = [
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
    ];
    println!("| scene | particles | threads | particle-steps/s | list builds per 100 steps | drift | lists | bonds | pairs | gather (walls) | labelling (ms a sample) |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for (key, name, path, sets, steps) in cases {
        if !only.is_empty() && !only.iter().any(|o| o == key) {
            continue;
        }
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let mut engine = settled(path, &sets);
        let e = &mut engine;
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
                "| {name} | {} | {} | {rate:.3e} | {builds:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {label_ms:.2} |",
                e.len(),
                e.config().threads,
                ns(p.drift, p0.drift),
                ns(p.neighbor, p0.neighbor),
                ns(p.bonds, p0.bonds),
                ns(p.pairs, p0.pairs),
                ns(p.gather, p0.gather)
            );
        }
    }
}
