//! The GPU engine held to the CPU reference: the same state stepped on both.
mod common;

use common::*;
use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};
use wetdem::model::laws::Viscous;

/// Largest position difference between two engines' states (m).
fn worst(a: &wetdem::engine::cpu::CpuEngine, b: &wetdem::engine::cpu::CpuEngine) -> f64 {
    (0..a.len()).map(|i| (a.p.pos[i] - b.p.pos[i]).length()).fold(0.0, f64::max)
}

/// The GPU (f32) against the CPU (f64) from the same state of a dense, wet, turning bed.
///
/// f32 positions relative to the drum centre round to 6e-8 x 8 mm = 5e-10 m a step.
/// Over 20 steps that is at most 1e-8 m = 1e-5 d_min (asserted). Over 200 steps the bed's
/// chaos amplifies any difference: a single 3e-10 m perturbation of the CPU run alone grew
/// to 1.7e-5 or 1.0e-4 d_min depending on the CPU build's own rounding (printed as the
/// chaos reference), and the GPU, rounding at every step, measured 9.5e-4 d_min with
/// both. It is held to 5e-3 d_min: a real fault, a race on neighbour velocities, gave
/// 3.6e-2. Bonds are decided by the sign of the gap and by d_rupt, far from rounding: the
/// bond sets must be identical.
#[test]
fn the_gpu_follows_the_cpu_from_the_same_state() {
    let d_min = 1e-3;
    let start = wet_drum(400);
    assert!(start.bonds().len() > 10, "the bed must have bonds ({})", start.bonds().len());
    let mut gpu = GpuEngine::new(gpu_context(), &start, 32).unwrap();
    let mut cpu = wet_drum(400);
    let mut g = wet_drum(400);
    cpu.run(20).unwrap();
    gpu.run(20).unwrap();
    gpu.download(&mut g);
    let w20 = worst(&cpu, &g);
    cpu.run(180).unwrap();
    gpu.run(180).unwrap();
    gpu.download(&mut g);
    let w200 = worst(&cpu, &g);
    // The chaos reference: the CPU against itself with one f32-sized nudge.
    let mut nudged = wet_drum(400);
    let mut rng = Rng(5);
    for p in &mut nudged.p.pos {
        *p += rng.vec(3e-10);
    }
    nudged.run(200).unwrap();
    let chaos = worst(&cpu, &nudged);
    println!(
        "GPU vs CPU: {:.2e} d_min after 20 steps, {:.2e} after 200; CPU vs nudged CPU after 200: {:.2e}; {} bonds; {} GPU list builds",
        w20 / d_min,
        w200 / d_min,
        chaos / d_min,
        cpu.bonds().len(),
        gpu.builds()
    );
    assert!(w20 < 1e-5 * d_min, "after 20 steps positions differ by {:e} d_min", w20 / d_min);
    assert!(w200 < 5e-3 * d_min, "after 200 steps {:e} d_min, chaos reference {:e}", w200 / d_min, chaos / d_min);
    assert_eq!(gpu.bonds(), cpu.bonds());
    assert!(gpu.builds() > 2, "the run must rebuild the GPU lists");
}

/// The mixed kernels (f64 positions, f32 forces) on the same dense wet bed: positions no
/// longer round (1e-18 m a step), only the forces do (relative 6e-8, as in f32).
/// Measured 4.4e-8 d_min after 20 steps and 4.1e-6 after 200 (the f32 kernels: 5e-6 and
/// 9.5e-4); held to 1e-6 and 1e-4 d_min (the 200-step criterion), bounds the f32
/// kernels' position rounding breaks. Bonds identical to the CPU's; two runs bit-identical
/// (positions and velocities).
#[test]
fn the_mixed_gpu_follows_the_cpu_and_repeats_itself() {
    let d_min = 1e-3;
    let opt = GpuOptions { precision: Precision::Mixed, ..Default::default() };
    let mut ctx = Some(gpu_context_f64());
    let mut cpu = wet_drum(400);
    cpu.run(20).unwrap();
    let mut runs = Vec::new();
    for _ in 0..2 {
        let mut gpu = GpuEngine::with_options(ctx.take().unwrap(), &wet_drum(400), &opt).unwrap();
        let mut g = wet_drum(400);
        gpu.run(200).unwrap();
        gpu.download(&mut g);
        runs.push((g, gpu.bonds()));
        ctx = Some(gpu.ctx);
    }
    let mut gpu = GpuEngine::with_options(ctx.take().unwrap(), &wet_drum(400), &opt).unwrap();
    let mut g = wet_drum(400);
    gpu.run(20).unwrap();
    gpu.download(&mut g);
    let w20 = worst(&cpu, &g) / d_min;
    cpu.run(180).unwrap();
    let w200 = worst(&cpu, &runs[0].0) / d_min;
    println!("mixed GPU vs CPU: {w20:.2e} d_min after 20 steps, {w200:.2e} after 200; {} bonds", cpu.bonds().len());
    assert!(w20 < 1e-6, "after 20 steps positions differ by {w20:e} d_min");
    assert!(w200 < 1e-4, "after 200 steps {w200:e} d_min");
    assert_eq!(runs[0].1, cpu.bonds());
    assert!(runs[0].0.p.pos == runs[1].0.p.pos && runs[0].0.p.vel == runs[1].0.p.vel, "two mixed runs differ");
}

/// The f64 kernels (shaders/real_f64.wgsl) against the CPU from the same state of the same
/// bed. Both now round at f64's 1.1e-16; they differ only in summation order and in
/// their own exp, cube root and facet frames, each within a few eps. Chaos amplifies a
/// difference over 200 steps by the factor the f32 test shows (its rounding, 5e-7 d_min a
/// step, became 9.5e-4 d_min: about 2e3, accumulation included), so a rounding of ~1e-18
/// m (1.1e-16 of the 8 mm positions, 1e-15 d_min) stays near 2e-12 d_min; held to 1e-11
/// d_min (the f32 kernels: 5e-3). Bonds identical.
#[test]
fn the_f64_gpu_follows_the_cpu_closely() {
    let (w200, gpu, bonds) = f64_against_cpu(0);
    println!("f64 GPU vs CPU: {w200:.2e} d_min after 200 steps; {bonds} bonds");
    assert!(w200 < 1e-11, "after 200 steps positions differ by {w200:e} d_min");
    assert!(gpu.builds() > 2, "the run must rebuild the GPU lists");
}

/// The split treatment's damping update (`damp`, shaders/step/damping.wgsl) on the f64
/// kernels against the CPU's (`damp_pairs`, `damp_gather`) from the same state of the wet
/// drum, dashpots and lubrication strong enough that the update takes out most of a
/// contact's relative velocity each step (`gamma_n dt/m_eff` ~ 0.3 for the 1 mm pairs).
/// The two differ in summation order only (the GPU sums each particle's full row, the CPU
/// its half row and the reverse sides), so the f64 bound of 1e-11 d_min holds as for the
/// force pass (above); a wrong split mass, a missed wall or a race on the neighbours'
/// full-step velocities moves positions by 1e-6 d_min or more (a missing sweep 1e-1).
/// Bonds identical; the run repeats itself bit for bit. In one sweep and in three (the
/// GPU's sweeps alternate between two halves of their buffer, the last one read by
/// `kick`).
#[test]
fn the_split_damping_on_the_gpu_follows_the_cpu() {
    for sweeps in [1, 3] {
        split_gpu_against_cpu(sweeps);
    }
}

fn split_gpu_against_cpu(sweeps: u32) {
    let d_min = 1e-3;
    let bed = || {
        let mut e = wet_drum_treated(400, 15.0, 3000, 4e-2, Viscous::Split);
        e.params.damping_sweeps = sweeps;
        e
    };
    let start = bed();
    assert!(start.split() && start.bonds().len() > 10);
    let opt = GpuOptions { precision: Precision::F64, ..Default::default() };
    let mut ctx = Some(gpu_context_f64());
    let mut runs = Vec::new();
    for _ in 0..2 {
        let mut gpu = GpuEngine::with_options(ctx.take().unwrap(), &start, &opt).unwrap();
        let mut g = bed();
        gpu.run(200).unwrap();
        gpu.download(&mut g);
        runs.push((g, gpu.bonds(), gpu.builds()));
        ctx = Some(gpu.ctx);
    }
    let mut cpu = bed();
    let before = cpu.energy_without_springs();
    cpu.run(200).unwrap();
    let w200 = worst(&cpu, &runs[0].0) / d_min;
    let moved = worst(&cpu, &start) / d_min;
    println!(
        "split ({sweeps} sweeps) f64 GPU vs CPU: {w200:.2e} d_min after 200 steps (moved up to {moved:.2e} d_min); {} bonds; kinetic {:.3e} -> {:.3e} J",
        cpu.bonds().len(),
        before.kinetic,
        cpu.energy_without_springs().kinetic
    );
    assert!(moved > 1e-2, "the bed must move");
    assert!(w200 < 1e-11, "after 200 steps positions differ by {w200:e} d_min");
    assert_eq!(runs[0].1, cpu.bonds());
    assert!(runs[0].2 > 2, "the run must rebuild the GPU lists");
    assert!(runs[0].0.p.pos == runs[1].0.p.pos && runs[0].0.p.vel == runs[1].0.p.vel, "two GPU runs differ");
}

/// A bed of size ratio 10, the stress tool's `size-ratio-10` extreme (600 wet and dry
/// spheres of 1-10 mm in three classes, settled and wetted as `wetdem run` does): the
/// GPU's rows are sized by the radii (a 10 mm sphere's holds 687 slots at 29 for the
/// smallest, `rows`), where the fixed 64 slots overflowed. The f32 kernels run the
/// scene's whole horizon without a capacity stop; the f64 kernels follow the CPU over
/// 200 steps within 1e-11 d_min and with its bonds (the f64 bound of
/// `the_f64_gpu_follows_the_cpu_closely`).
#[test]
fn the_gpu_runs_a_bed_of_size_ratio_ten() {
    let (_, _, base, sets) =
        wetdem::tools::stress::extreme_scenes(1.0).into_iter().find(|x| x.0 == "size-ratio-10").unwrap();
    let (scene, src) = wetdem::experiment::scene::parse_scene("size-ratio-10", &base, &sets).unwrap();
    let mut st = wetdem::experiment::run::setup(&scene, &src).unwrap();
    let plan = st.bed.clone().unwrap();
    st.engine.set_threads(2);
    st.engine.run(plan.settle_steps).unwrap();
    wetdem::experiment::run::wet_bed(&mut st.engine, &plan);
    let e = &st.engine;
    let (lo, hi) = e.p.radius.iter().fold((f64::INFINITY, 0.0f64), |a, &r| (a.0.min(r), a.1.max(r)));
    assert!(hi / lo > 9.99 && e.bonds().len() > 10, "ratio {}, {} bonds", hi / lo, e.bonds().len());
    let slots = wetdem::experiment::scene::gpu_slots_for(&scene);
    let opt = GpuOptions { slots, precision: Precision::F32, ..Default::default() };
    let mut gpu = GpuEngine::with_options(gpu_context(), e, &opt).unwrap();
    let largest = wetdem::engine::gpu::rows::row_widths(&[lo, hi], e.skin(), slots)[1];
    gpu.run(st.steps).unwrap();
    println!(
        "size ratio 10: {} steps on the f32 kernels, rows of {slots} to {largest} slots ({} in all, {:.1} a particle)",
        st.steps,
        gpu.total_slots(),
        gpu.total_slots() as f64 / e.len() as f64
    );
    assert!(largest > 600);
    let opt = GpuOptions { slots, precision: Precision::F64, ..Default::default() };
    let mut gpu = GpuEngine::with_options(gpu_context_f64(), e, &opt).unwrap();
    // The downloaded state in the order the GPU engine was made from.
    let mut g = wetdem::experiment::run::setup(&scene, &src).unwrap().engine;
    g.restore(st.engine.snapshot()).unwrap();
    let mut cpu = st.engine;
    cpu.run(200).unwrap();
    gpu.run(200).unwrap();
    gpu.download(&mut g);
    // By id: the CPU engine may re-sort within the 200 steps.
    let (a, b) = (cpu.index_of_id(), g.index_of_id());
    let w200 = a.iter().zip(&b).map(|(&i, &j)| (cpu.p.pos[i] - g.p.pos[j]).length()).fold(0.0, f64::max)
        / scene.bed.as_ref().unwrap().d_min;
    println!("size ratio 10: f64 GPU vs CPU {w200:.2e} d_min after 200 steps, {} bonds", cpu.bonds().len());
    assert!(w200 < 1e-11, "after 200 steps positions differ by {w200:e} d_min");
    assert_eq!(gpu.bonds(), cpu.bonds());
}

/// The criterion, 200 steps within 1e-4 d_min, on a calmer small wet drum: the same
/// 400 spheres turning at 5 rad/s instead of 15, settled 10 000 steps into a rolling bed
/// with dashpots 2e-2 (the dense bed above is 15 rad/s and 3000 steps in: flowing, more
/// chaotic). f32 rounding (5e-10 m a step, 5e-7 d_min) amplified by this bed's weaker
/// chaos: measured 1.3e-5 d_min, held to the 1e-4; bonds identical.
#[test]
fn the_gpu_follows_the_cpu_on_a_calm_drum() {
    let bed = || wet_drum_with(400, 5.0, 10_000, 2e-2);
    let start = bed();
    let mut gpu = GpuEngine::new(gpu_context(), &start, 32).unwrap();
    let (mut cpu, mut g) = (bed(), bed());
    cpu.run(200).unwrap();
    gpu.run(200).unwrap();
    gpu.download(&mut g);
    let w200 = worst(&cpu, &g) / 1e-3;
    println!(
        "calm drum: GPU (f32) vs CPU {w200:.2e} d_min after 200 steps; {} bonds; {} builds",
        cpu.bonds().len(),
        gpu.builds()
    );
    assert!(w200 < 1e-4, "after 200 steps positions differ by {w200:e} d_min");
    assert_eq!(gpu.bonds(), cpu.bonds());
    assert!(cpu.bonds().len() > 100 && gpu.builds() > 2, "the bed must be wet and the lists rebuilt");
}

/// 200 steps of the wet drum on the f64 kernels (re-sorting every `reorder` builds) and
/// on the CPU from the same state: the largest position difference in d_min, the GPU
/// engine, and the bond count (the bond sets asserted equal).
fn f64_against_cpu(reorder: u64) -> (f64, GpuEngine, usize) {
    let d_min = 1e-3;
    let mut start = wet_drum(400);
    start.set_reorder_steps(reorder);
    let opt = GpuOptions { precision: Precision::F64, ..Default::default() };
    let mut gpu = GpuEngine::with_options(gpu_context_f64(), &start, &opt).unwrap();
    assert_eq!(gpu.precision(), Precision::F64);
    let mut cpu = wet_drum(400);
    let mut g = wet_drum(400);
    cpu.run(200).unwrap();
    gpu.run(200).unwrap();
    gpu.download(&mut g);
    assert_eq!(gpu.bonds(), cpu.bonds());
    (worst(&cpu, &g) / d_min, gpu, cpu.bonds().len())
}

/// The device's re-sort by cell (every list build here) renumbers the particles and moves
/// every row, spring and bond with them; the outputs come back in the engine's order. On
/// the f64 kernels it may change only the summation order, so the run must stay within
/// the f64 bound above of the CPU (which does not re-sort), with identical bonds.
#[test]
fn the_gpu_resort_keeps_the_physics() {
    let (w200, gpu, bonds) = f64_against_cpu(1);
    println!(
        "f64 GPU re-sorting at each of {} builds vs CPU: {w200:.2e} d_min after 200 steps; {bonds} bonds",
        gpu.builds()
    );
    assert!(
        gpu.resorts() > 2 && gpu.resorts() == gpu.builds(),
        "{} re-sorts in {} builds",
        gpu.resorts(),
        gpu.builds()
    );
    assert!(w200 < 1e-11, "after 200 steps positions differ by {w200:e} d_min");
}

/// Re-sorts every 50 steps: the host records the re-sort's kernels only at those steps
/// and `decide` sizes them there, so 200 steps re-sort exactly 4 times (whatever step the
/// run starts at), each with a build, and the f64 run stays within the f64 bound of the
/// CPU (which re-sorts at the same steps in its own order).
#[test]
fn the_gpu_resorts_on_fixed_steps() {
    let (w200, gpu, _) = f64_against_cpu(50);
    println!(
        "f64 GPU re-sorting every 50 steps: {} re-sorts, {} builds, {w200:.2e} d_min",
        gpu.resorts(),
        gpu.builds()
    );
    assert_eq!(gpu.resorts(), 4);
    assert!(gpu.builds() >= 4, "{} builds", gpu.builds());
    assert!(w200 < 1e-11, "after 200 steps positions differ by {w200:e} d_min");
}

/// Same state, same adapter: bit-identical results (no float atomics; lists sorted by
/// index whatever order the cells were filled in).
#[test]
fn the_gpu_is_deterministic() {
    let mut start = wet_drum(300);
    // Re-sorting at every list build: the new order must not depend on the atomics.
    start.set_reorder_steps(1);
    let run = || {
        let mut gpu = GpuEngine::new(gpu_context(), &start, 32).unwrap();
        gpu.run(300).unwrap();
        assert!(gpu.resorts() > 2, "the run must re-sort ({} re-sorts)", gpu.resorts());
        let mut e = wet_drum(300);
        gpu.download(&mut e);
        (e.p.pos, e.p.vel, e.p.omega, gpu.bonds())
    };
    let (a, b) = (run(), run());
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    assert_eq!(a.3, b.3);
}

/// Three different scenes as one ensemble (different drums, facet counts, sizes, speeds,
/// step counts and re-sort intervals, so that they re-sort at different steps of a
/// submission): each member ends bit-identical to the same scene run alone on the GPU
/// (positions, velocities, spins, bonds, list builds), after 300 steps (two
/// submissions); then with the third retired (its run over) the other two go on equal to
/// their solo runs for 100 more steps and the retired one stays as it was. Nothing is
/// shared between members but the dispatches: the kernels read each particle's member's
/// parameters, cells, turn table and list decisions.
#[test]
fn ensemble_members_equal_solo_runs() {
    let scenes = || {
        let small = {
            let drum = wetdem::model::drum::Drum::new(0.012, 0.006, 32, 8.0);
            let p = in_drum(&drum, 200, 4e-4, 2.0, 2, 3, 0.05);
            let mut prm = params(1.2e-5);
            prm.gravity = glam::DVec3::new(0.0, 0.0, -9.81);
            prm.viscous = Viscous::Exponential;
            let mut e = engine(p, prm, Some(drum));
            e.run(1300).unwrap();
            e
        };
        let mut v = vec![wet_drum(400), wet_drum_with(300, 5.0, 2000, 2e-2), small];
        for (e, every) in v.iter_mut().zip([50, 70, 30]) {
            e.set_reorder_steps(every);
        }
        v
    };
    type State = (Vec<glam::DVec3>, Vec<glam::DVec3>, Vec<glam::DVec3>, Vec<(u32, u32)>, u64, u64);
    let state = |e: &wetdem::engine::cpu::CpuEngine, g: &GpuEngine, k: usize| -> State {
        (e.p.pos.clone(), e.p.vel.clone(), e.p.omega.clone(), g.bonds_of(k), g.builds_of(k), e.step)
    };
    let mut ctx = Some(gpu_context());
    // Each scene alone: its state after 300 and after 400 steps.
    let mut solo: Vec<[State; 2]> = Vec::new();
    for mut e in scenes() {
        let mut g = GpuEngine::new(ctx.take().unwrap(), &e, 32).unwrap();
        g.run(300).unwrap();
        g.download(&mut e);
        let at300 = state(&e, &g, 0);
        assert!(g.resorts() >= 4, "the scene must re-sort ({})", g.resorts());
        g.run(100).unwrap();
        g.download(&mut e);
        solo.push([at300, state(&e, &g, 0)]);
        ctx = Some(g.ctx);
    }
    let mut members = scenes();
    let refs: Vec<&wetdem::engine::cpu::CpuEngine> = members.iter().collect();
    let mut ens = GpuEngine::ensemble(ctx.take().unwrap(), &refs, &GpuOptions::default()).unwrap();
    assert_eq!(ens.members(), 3);
    ens.run(300).unwrap();
    for (k, e) in members.iter_mut().enumerate() {
        ens.download_member(k, e);
        println!(
            "member {k}: {} particles, {} bonds, {} builds, step {}",
            e.len(),
            solo[k][0].3.len(),
            solo[k][0].4,
            e.step
        );
        assert!(state(e, &ens, k) == solo[k][0], "member {k}: after 300 steps it differs from its solo run");
    }
    ens.retire(2);
    ens.run(100).unwrap();
    for (k, e) in members.iter_mut().enumerate() {
        ens.download_member(k, e);
        let want = &solo[k][if k == 2 { 0 } else { 1 }];
        assert!(state(e, &ens, k) == *want, "member {k}: after 100 more steps (member 2 retired) it differs");
    }
}

/// Granular flow is chaotic, so over a longer run the GPU (f32) cannot follow the CPU
/// trajectory; it must give the same statistics. A small wet drum (configs/quick.toml at
/// 400 particles, 40 seed + 80 free wet) runs 1000 collision times (about 0.04 rotation)
/// on the CPU from eight copies of the state nudged by 1e-9 d_min, and on the GPU from
/// the state itself. The time means (10 samples) of the bond count, N_g and the kinetic
/// energy must lie within the CPU copies' range of the same means widened by that range
/// on each side (N_g grows by whole clusters joining, so single samples jump by 10 or
/// more: the means are the statistic, not the samples).
#[test]
fn the_gpu_agrees_with_the_cpu_statistically() {
    use wetdem::experiment::granule::{label_components, GranuleTracker};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let sets = ["bed.count=400", "bed.granule=40", "bed.free_wet=80", "bed.settle_rotations=0.2"].map(String::from);
    let pr = wetdem::tools::bench::prepare_overridden(&root.join("configs/quick.toml"), &sets, 2).unwrap();
    let dt = pr.t_col / 20.0;
    let (samples, every) = (10u64, 2000u64);
    let observe = |e: &wetdem::engine::cpu::CpuEngine, bonds: &[(u32, u32)], t: &mut GranuleTracker| {
        let en = e.energy_without_springs();
        let ke = en.kinetic + en.rotational;
        let n_g = t.sample(&label_components(e.len(), bonds), &e.wet_by_id(), bonds.len()).n_g;
        [bonds.len() as f64, n_g as f64, ke]
    };
    let mean = |obs: &[[f64; 3]], q: usize| obs.iter().map(|o| o[q]).sum::<f64>() / obs.len() as f64;
    let mut cpu: Vec<[f64; 3]> = Vec::new();
    for k in 1..=8 {
        let mut e = pr.engine_at(dt, Viscous::Exponential, 0.2, 10, Some(k), 2);
        let mut t = GranuleTracker::new(e.len(), pr.seed.as_ref().unwrap());
        let mut obs = Vec::new();
        for _ in 0..samples {
            e.run(every).unwrap();
            obs.push(observe(&e, &e.bonds(), &mut t));
        }
        cpu.push([mean(&obs, 0), mean(&obs, 1), mean(&obs, 2)]);
    }
    let mut e = pr.engine_at(dt, Viscous::Exponential, 0.2, 10, None, 2);
    let mut g = GpuEngine::new(gpu_context(), &e, 32).unwrap();
    let mut t = GranuleTracker::new(e.len(), pr.seed.as_ref().unwrap());
    let mut obs = Vec::new();
    for _ in 0..samples {
        g.run(every).unwrap();
        g.download(&mut e);
        obs.push(observe(&e, &g.bonds(), &mut t));
    }
    for (q, name) in ["bonds", "N_g", "kinetic energy"].iter().enumerate() {
        let m = mean(&obs, q);
        let lo = cpu.iter().map(|c| c[q]).fold(f64::INFINITY, f64::min);
        let hi = cpu.iter().map(|c| c[q]).fold(f64::NEG_INFINITY, f64::max);
        println!("mean {name}: GPU {m:.4e}, CPU {lo:.4e} .. {hi:.4e}");
        assert!(hi > lo, "the CPU copies must differ ({name})");
        assert!(m >= lo - (hi - lo) && m <= hi + (hi - lo), "GPU mean {name} {m} outside CPU {lo} .. {hi}");
    }
}

/// Every particle's forces are gathered by one invocation in a fixed order, and the only
/// cross-invocation results (cell counts, the displacement maximum) do not depend on how
/// invocations are grouped: 32, 64 and 256 invocations a workgroup give the same bits.
#[test]
fn the_workgroup_size_does_not_change_a_bit() {
    let start = wet_drum(400);
    let run = |wg: u32| {
        let mut e = wet_drum(400);
        let mut g =
            GpuEngine::with_options(gpu_context(), &e, &GpuOptions { workgroup: wg, ..Default::default() }).unwrap();
        g.run(300).unwrap();
        g.download(&mut e);
        assert!(worst(&start, &e) > 0.0, "the bed must move");
        (e.p.pos.clone(), e.p.vel.clone(), g.bonds())
    };
    let a = run(64);
    for wg in [32, 256] {
        let b = run(wg);
        assert_eq!(a.0, b.0, "positions, workgroup size {wg}");
        assert_eq!(a.1, b.1, "velocities, workgroup size {wg}");
        assert_eq!(a.2, b.2, "bonds, workgroup size {wg}");
    }
}
