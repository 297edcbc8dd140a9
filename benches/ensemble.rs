//! GPU ensembles (issue 13 part 1): M copies of the settled, wetted 5000-particle
//! paper-mm drum as one ensemble, against the same M runs one after another on the GPU
//! and on the CPU engine, in the same run (`cargo bench --bench ensemble [-- 1 2 5 10]`).
//! Prints particle-steps per second of each and the per-step cost of the ensemble, and
//! from the M series the fixed cost a step (the intercept of time a step against the
//! particles it steps: what a dispatch costs whatever it holds). `STEPS` (default 400)
//! timed steps; `PRECISION` f32 (default), mixed or f64 for the GPU kernels.

mod common;

use std::time::Instant;
use wetdem::engine::cpu::CpuEngine;
use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};
use wetdem::engine::gpu::{AdapterChoice, GpuContext};

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() { vec![1, 2, 5, 10] } else { sizes };
    let steps: u64 = std::env::var("STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(400);
    let precision = match std::env::var("PRECISION").as_deref() {
        Ok("mixed") => Precision::Mixed,
        Ok("f64") => Precision::F64,
        _ => Precision::F32,
    };
    let sets = vec!["bed.settle_rotations=0.3".to_string()];
    let bed = || common::settled("configs/paper-mm.toml", &sets);
    let n = bed().len();
    let choice = AdapterChoice { allow_software: true, ..Default::default() };
    let mut ctx = Some(GpuContext::new(&choice, precision.positions_f64()).expect("a GPU adapter"));
    // The scene's default rows (29 slots a smallest particle, the larger in proportion).
    let opt = GpuOptions { precision, slots: wetdem::engine::gpu::rows::smallest_row(0.2), ..Default::default() };
    let timed = |g: &mut GpuEngine| {
        g.run(20).expect("warm-up");
        let t = Instant::now();
        g.run(steps).expect("gpu run");
        t.elapsed().as_secs_f64()
    };
    // One member alone: the time of a solo run, M of them one after another take M times it.
    let solo = {
        let e = bed();
        let mut g = GpuEngine::with_options(ctx.take().unwrap(), &e, &opt).expect("gpu engine");
        let t = timed(&mut g);
        ctx = Some(g.ctx);
        t
    };
    let cpu = {
        let mut e: CpuEngine = bed();
        let t = Instant::now();
        e.run(steps).expect("cpu run");
        t.elapsed().as_secs_f64()
    };
    println!(
        "paper-mm drum, {n} particles a member, {steps} timed steps, GPU {} kernels on {}; CPU engine on 2 threads\n",
        precision.name(),
        ctx.as_ref().unwrap().adapter.name
    );
    println!("| members | particles | ensemble: particle-steps/s | us a step | solo GPU runs one after another | CPU runs one after another | ensemble / solo GPU | ensemble / CPU |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let mut points = Vec::new();
    // The members' engines, made once for the largest ensemble (each is the scene set up
    // and the cached bed restored).
    let t = Instant::now();
    let engines: Vec<CpuEngine> = (0..sizes.iter().copied().max().unwrap_or(1)).map(|_| bed()).collect();
    let made = t.elapsed().as_secs_f64();
    for &m in &sizes {
        let refs: Vec<&CpuEngine> = engines[..m].iter().collect();
        let mut g = match GpuEngine::ensemble(ctx.take().unwrap(), &refs, &opt) {
            Ok(g) => g,
            Err(e) => {
                println!("| {m} | {} | {e} | | | | | |", m * n);
                ctx = Some(GpuContext::new(&choice, precision.positions_f64()).expect("a GPU adapter"));
                continue;
            }
        };
        let t = timed(&mut g);
        ctx = Some(g.ctx);
        let ps = (m * n) as f64 * steps as f64;
        let (seq, cpu_seq) = (m as f64 * solo, m as f64 * cpu);
        println!(
            "| {m} | {} | {:.3e} | {:.0} | {:.3e} | {:.3e} | {:.2} | {:.2} |",
            m * n,
            ps / t,
            t / steps as f64 * 1e6,
            ps / seq,
            ps / cpu_seq,
            seq / t,
            cpu_seq / t
        );
        points.push(((m * n) as f64, t / steps as f64));
    }
    println!("\n({} members' engines made in {made:.1} s)", engines.len());
    if points.len() >= 2 {
        // Least squares: time a step = fixed + per particle x particles.
        let k = points.len() as f64;
        let (sx, sy) = points.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        let sxx: f64 = points.iter().map(|p| p.0 * p.0).sum();
        let sxy: f64 = points.iter().map(|p| p.0 * p.1).sum();
        let slope = (k * sxy - sx * sy) / (k * sxx - sx * sx);
        let fixed = (sy - slope * sx) / k;
        println!(
            "\nfit over the ensembles: {:.0} us a step fixed + {:.1} ns a particle-step",
            fixed * 1e6,
            slope * 1e9
        );
    }
}
