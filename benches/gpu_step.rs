//! GPU engine against the CPU engine on the same state and machine, in the same run
//! (`cargo bench --bench gpu_step [-- 5000 50000 200000]`): particle-steps per second of
//! the whole step on both.
//!
//! The bed (`configs/bench/dry-5k.toml` scaled to N particles, drum from the fill) is
//! poured, settled on the CPU for `settle` steps, then each backend runs `steps` steps
//! from that same state (the f64 and the mixed kernels too, where the adapter has
//! SHADER_F64; in f64 a binding holds half as many particles; and the f32 kernels
//! re-sorting the particles by cell every 50 steps). `CPU_REORDER` (steps, default 500) is the re-sort interval of
//! the CPU settling and run, and of the main GPU column; 0 leaves the pour order.
//! `SKIN` (fraction of d_min, default 0.2) and `SLOTS` (GPU

//! neighbour slots, default 16) set the two list knobs. After the table, the GPU time
//! of each kernel from timestamp queries (one pass a kernel, `GpuEngine::profile`) over
//! the same number of steps, per size.

use std::time::Instant;
use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};
use wetdem::engine::gpu::{AdapterChoice, GpuContext};
use wetdem::experiment::scene;

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if args.is_empty() { vec![5000, 50000, 200000] } else { args };
    println!(
        "| particles | settle steps | timed steps | CPU 2 threads | GPU f32 ({}) | GPU / CPU | GPU list builds | GPU f32 re-sorted every 50 steps | GPU f64 | GPU mixed |",
        adapter_name()
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    // Re-sort interval (steps) of the CPU settling and run, and of the GPU column:
    // CPU_REORDER=0 leaves the bed in its pour order.
    let reorder: u64 = std::env::var("CPU_REORDER").ok().and_then(|s| s.parse().ok()).unwrap_or(500);

    let mut profiles = Vec::new();
    for n in sizes {
        let (settle, steps) = match n {
            0..=10_000 => (60_000, 2000),
            10_001..=60_000 => (8000, 500),
            _ => (2000, 200),
        };
        let sets = vec![
            format!("bed.count={n}"),
            "bed.settle_rotations=0".to_string(),
            format!("numerics.skin={}", std::env::var("SKIN").unwrap_or("0.2".into())),
            "drum.diameter=".to_string(), // placeholder removed below
        ];
        let sets: Vec<String> = sets.into_iter().filter(|s| !s.ends_with('=')).collect();
        let text = std::fs::read_to_string("configs/bench/dry-5k.toml").unwrap();
        // The drum follows the fill at every size (drop the 5000-particle diameter).
        let text = text
            .replace("diameter = 4.368e-4\nlength = 1.456e-4", "")
            .replace("classes = 1", "classes = 1\nfill = 0.2");
        let (sc, src) = scene::parse_scene("bench", &text, &sets).expect("scene");
        let mut st = wetdem::experiment::run::setup(&sc, &src).expect("setup");
        let e = &mut st.engine;
        e.set_threads(2);
        e.set_reorder_steps(reorder);
        e.run(settle).expect("settle");
        // 16 slots hold a dry monodisperse bed (at most 12 neighbours within contact
        // range plus skin) and keep 200 000 particles inside lavapipe's 128 MiB binding.
        let slots = std::env::var("SLOTS").ok().and_then(|s| s.parse().ok()).unwrap_or(16);
        let choice = AdapterChoice { allow_software: true, ..Default::default() };
        let timed = |g: &mut GpuEngine| {
            g.run(20).expect("gpu warm-up");
            let t = Instant::now();
            g.run(steps).expect("gpu run");
            n as f64 * steps as f64 / t.elapsed().as_secs_f64()
        };
        // The f64 and mixed kernels on the same state, where the adapter has SHADER_F64.
        let on = |precision| {
            GpuContext::new(&choice, true)
                .ok()
                .and_then(|c| {
                    GpuEngine::with_options(c, e, &GpuOptions { slots, precision, ..Default::default() }).ok()
                })
                .map(|mut g| timed(&mut g))
        };
        let (g64, gmixed) = (on(Precision::F64), on(Precision::Mixed));
        // The same state re-sorted by cell on the device every 50 steps (the GPU's
        // re-sort interval is the engine's `reorder_steps`).
        e.set_reorder_steps(50);
        let sorted = match GpuEngine::new(GpuContext::new(&choice, false).expect("adapter"), e, slots) {
            Ok(mut g) => timed(&mut g),
            Err(err) => {
                // Too large for the adapter's bindings: say so and go on with the next size.
                println!("| {n} | {settle} | {steps} | | {err} | | | | | |");
                continue;
            }
        };
        e.set_reorder_steps(reorder);
        let mut gpu = GpuEngine::new(GpuContext::new(&choice, false).expect("adapter"), e, slots).expect("gpu engine");
        let g = timed(&mut gpu);

        let t = Instant::now();
        e.run(steps).expect("cpu run");
        let c = n as f64 * steps as f64 / t.elapsed().as_secs_f64();
        let cell = |x: Option<f64>| x.map(|x| format!("{x:.3e}")).unwrap_or("(no SHADER_F64)".into());
        let (f64_cell, mixed_cell) = (cell(g64), cell(gmixed));
        println!(
            "| {n} | {settle} | {steps} | {c:.3e} | {g:.3e} | {:.2} | {} | {sorted:.3e} | {f64_cell} | {mixed_cell} |",
            g / c,
            gpu.builds()
        );
        let b0 = gpu.builds();
        match gpu.profile(steps) {
            Ok(times) => profiles.push((n, steps, times, b0)),
            Err(e) => println!("(no kernel timings: {e})"),
        }
    }
    for (n, steps, times, builds) in profiles {
        let total: f64 = times.iter().map(|t| t.1).sum();
        println!(
            "\nGPU kernel times, {n} particles, {steps} steps (timestamp queries; list builds so far {builds}):\n"
        );
        println!("| kernel | us a step | ns a particle-step | share |");
        println!("| --- | --- | --- | --- |");
        for (name, t) in &times {
            println!(
                "| {name} | {:.1} | {:.1} | {:.0} % |",
                t * 1e6 / steps as f64,
                t * 1e9 / (steps as f64 * n as f64),
                100.0 * t / total
            );
        }
        println!(
            "| all kernels | {:.1} | {:.1} | |",
            total * 1e6 / steps as f64,
            total * 1e9 / (steps as f64 * n as f64)
        );
    }
}

fn adapter_name() -> String {
    wetdem::engine::gpu::context::choose_adapter(&AdapterChoice { allow_software: true, ..Default::default() })
        .map(|a| a.get_info().name)
        .unwrap_or_else(|e| e.to_string())
}
