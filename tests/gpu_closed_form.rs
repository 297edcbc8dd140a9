//! The CPU engine's closed-form checks (tests/contact_laws.rs, liquid_bridges.rs,
//! conservation.rs), on the GPU engine (f32, and f64 against the CPU), from the same
//! scenarios (tests/common).
mod common;

use common::*;
use wetdem::engine::cpu::CpuEngine;
use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};
use wetdem::engine::gpu::GpuContext;
use wetdem::model::laws::Viscous;

/// Run `steps` on the GPU from the CPU engine `e`'s state and bring the state back.
fn on_gpu(e: &mut CpuEngine, steps: u64) -> GpuEngine {
    let mut g = GpuEngine::new(gpu_context(), e, 16).unwrap();
    g.run(steps).unwrap();
    g.download(e);
    g
}

/// Head-on restitution against `exp(-zeta pi/sqrt(1-zeta^2))`: 0.5 % at 1000 steps per
/// collision. f32 adds a relative 1e-6 per step to the relative velocity (velocities
/// ~1e-2 m/s, eps 6e-8), about 1e-3 over 1000 steps of a random walk: inside 0.5 %.
#[test]
fn gpu_restitution_matches_the_damped_oscillator() {
    for zeta in [0.1, 0.3, 0.5] {
        let (mut e, steps, expected) = head_on(zeta, Viscous::Exponential);
        on_gpu(&mut e, steps);
        let measured = rebound(&e);
        println!("GPU zeta {zeta}: e = {measured:.6}, closed form {expected:.6}");
        assert!((measured - expected).abs() < 5e-3 * expected, "zeta {zeta}: {measured} vs {expected}");
    }
}

/// A bonded pair pulled apart: the bond breaks past d_rupt(V_b) on the GPU too, and the
/// kinetic energy lost is the bond's work (f32: the exponential force integrated over
/// ~8000 steps; 1e-3 relative).
#[test]
fn gpu_bond_work_and_rupture() {
    let (mut e, work, d_rupt) = bond_pull();
    assert_eq!(e.bonds().len(), 1);
    let ke0 = e.energy().kinetic;
    // 9000 steps take the pair past d_rupt = 0.57 mm (it slows from 0.6 to 0.48 m/s).
    let g = on_gpu(&mut e, 9000);
    let gap = (e.p.pos[1] - e.p.pos[0]).length() - 2.0 * R;
    assert!(g.bonds().is_empty(), "the bond must have broken (gap {gap:e}, d_rupt {d_rupt:e})");
    let lost = ke0 - e.energy().kinetic;
    println!("GPU: work lost {lost:.6e} J, closed form {work:.6e} J");
    assert!((lost - work).abs() < 1e-3 * work);
}

/// Momentum of a free colliding wet and dry cluster: each pair force is computed on both
/// sides with sign-symmetric arithmetic, so they cancel up to f32 rounding of the sums:
/// relative 1e-5 of sum m|v| after 2000 steps.
#[test]
fn gpu_momentum_is_conserved_in_a_free_cluster() {
    let mut e = colliding_cluster();
    let (p0, scale) = (e.momentum(), momentum_scale(&e));
    on_gpu(&mut e, 2000);
    let err = (e.momentum() - p0).length() / scale;
    println!("GPU momentum drift {err:.2e}");
    assert!(err < 1e-5, "momentum drift {err:e}");
}

/// Lubrication alone slows a separating bonded pair by `(C/m_eff) ln((d_rupt+delta0)/delta0)`.
/// In f32 the step matters: far from contact a step changes the velocity (0.05 m/s, ulp
/// 3.7e-9) by only ~4e-8 m/s at dt = 3e-7 s, so each increment is rounded to a few per
/// cent; at the CPU test's dt = 3e-8 s the increments are at the ulp and the slowdown came
/// out 0.8 % high. At dt = 3e-7 s (explicit error O(c dt/m) = 1e-3 near contact) it holds
/// to 0.5 %.
#[test]
fn gpu_lubrication_slowdown() {
    let (mut e, s0, expected) = lubricated_pair(3e-7, Viscous::Explicit);
    // The pair separates at about 0.09 m/s: 6.4e-3 s to pass d_rupt = 0.57 mm.
    let g = on_gpu(&mut e, 22_000);
    assert!(g.bonds().is_empty());
    let drop = s0 - (e.p.vel[1].x - e.p.vel[0].x);
    println!("GPU lubrication slowdown {drop:.6e}, closed form {expected:.6e}");
    assert!((drop - expected).abs() < 5e-3 * expected);
}

/// A sphere sliding on a facet ends rolling at 5/7 of its speed.
#[test]
fn gpu_sliding_sphere_ends_rolling_at_five_sevenths() {
    let (mut e, steps, v0, _) = sliding_sphere();
    on_gpu(&mut e, steps);
    let v = e.p.vel[0].y;
    println!("GPU v/v0 = {:.6}", v / v0);
    assert!((v / v0 - 5.0 / 7.0).abs() < 2e-3 * 5.0 / 7.0);
}

/// The same scenarios on the f64 kernels against the CPU engine stepping the same state.
/// Two or a few bodies are not chaotic, so the two f64 runs differ only by rounding
/// (a few eps a step, 1.1e-16) accumulated over the steps: at most ~1e-16 x 2e4 steps x a
/// few, 1e-11 of the motion; held to that, of the largest velocity (and of the
/// displacement), which also holds the lubrication pair at the CPU test's own dt = 3e-8 s,
/// where f32 rounds each increment away (above).
#[test]
fn gpu_f64_closed_forms_follow_the_cpu() {
    let scenarios: Vec<(&str, CpuEngine, u64)> = vec![
        ("restitution", head_on(0.3, Viscous::Exponential).0, head_on(0.3, Viscous::Exponential).1),
        ("bond work", bond_pull().0, 9000),
        ("momentum", colliding_cluster(), 2000),
        ("lubrication at dt 3e-8 s", lubricated_pair(3e-8, Viscous::Explicit).0, 20_000),
        ("rolling", sliding_sphere().0, sliding_sphere().1),
        ("hertz head-on", hertz_head_on(0.1, 0.5).0, hertz_head_on(0.1, 0.5).1),
        ("mindlin on a plane", sphere_on_a_plane(0.5, 0.5, None, 1e-3, 0.0).0, 3000),
        ("willett bond work", willett_pull().0, 9000),
        ("epsd rolling on a plane", sphere_on_a_plane(0.5, 0.5, Some(0.1), 0.05, -0.05 / R).0, 20_000),
    ];
    let mut ctx = Some(gpu_context_f64());
    for (name, mut cpu, steps) in scenarios {
        let start_pos = cpu.p.pos.clone();
        let opt = GpuOptions { slots: 16, precision: Precision::F64, ..Default::default() };
        let mut g = GpuEngine::with_options(ctx.take().unwrap(), &cpu, &opt).unwrap();
        g.run(steps).unwrap();
        cpu.run(steps).unwrap();
        let (pos, vel, bonds) = (cpu.p.pos.clone(), cpu.p.vel.clone(), cpu.bonds());
        g.download(&mut cpu);
        let n = pos.len();
        let vmax = vel.iter().map(|v| v.length()).fold(0.0, f64::max);
        let moved = (0..n).map(|i| (pos[i] - start_pos[i]).length()).fold(0.0, f64::max);
        let dv = (0..n).map(|i| (cpu.p.vel[i] - vel[i]).length()).fold(0.0, f64::max) / vmax;
        let dx = (0..n).map(|i| (cpu.p.pos[i] - pos[i]).length()).fold(0.0, f64::max) / moved;
        println!("f64 GPU vs CPU, {name} ({steps} steps): velocity {dv:.2e}, position {dx:.2e}");
        assert!(dv < 1e-11 && dx < 1e-11, "{name}: velocity {dv:e}, position {dx:e} relative");
        assert_eq!(g.bonds(), bonds, "{name}: bonds");
        ctx = Some(g.ctx);
    }
}

/// Run `steps` of `e` on the GPU in `precision` (16 slots) and bring the state back into
/// `e`; the context comes back for the next engine.
fn on_gpu_in(ctx: GpuContext, e: &mut CpuEngine, precision: Precision, steps: u64) -> GpuContext {
    let opt = GpuOptions { slots: 16, precision, ..Default::default() };
    let mut g = GpuEngine::with_options(ctx, e, &opt).unwrap();
    g.run(steps).unwrap();
    g.download(e);
    g.ctx
}

/// The paper's 10 um scale (docs/gpu.md, Precision): two 10 um spheres meeting head-on at
/// the drum's radius (2.1e-4 m from the origin) at dt = t_col/1000, where a step moves a
/// sphere 3e-12 m, a fraction of an f32 ulp (2.7e-11 m) of its position. The mixed
/// kernels (f64 positions, f32 forces) give the closed-form restitution within 1 %, as
/// the CPU engine does (its explicit-step error: 0.35 % at zeta 0.5); the f32 kernels are
/// printed beside them (measured: the spheres never move, rebound -1).
#[test]
fn gpu_mixed_resolves_a_10um_collision() {
    let mut ctx = gpu_context_f64();
    let head_on = |zeta| head_on_at(5e-6, 2.1e-4, zeta, Viscous::Exponential);
    for zeta in [0.1, 0.5] {
        let (mut cpu, steps, expected) = head_on(zeta);
        cpu.run(steps).unwrap();
        let on_cpu = rebound(&cpu);
        let mut got = Vec::new();
        for precision in [Precision::F32, Precision::Mixed] {
            let mut e = head_on(zeta).0;
            ctx = on_gpu_in(ctx, &mut e, precision, steps);
            got.push(rebound(&e));
        }
        println!(
            "10 um, zeta {zeta}: closed form {expected:.5}, CPU {on_cpu:.8}, GPU f32 {:.5}, mixed {:.8}",
            got[0], got[1]
        );
        assert!((on_cpu - expected).abs() < 1e-2 * expected, "CPU: {on_cpu} vs {expected}");
        assert!((got[1] - expected).abs() < 1e-2 * expected, "mixed: {} vs {expected}", got[1]);
        // And mixed follows the CPU itself: only its f32 forces round (6e-8 relative a
        // step, a random walk over the collision's ~1000 steps: ~2e-6); measured 8e-7.
        assert!((got[1] / on_cpu - 1.0).abs() < 1e-5, "mixed {} vs CPU {on_cpu}", got[1]);
    }
}

/// `numerics.gpu_precision = "auto"` (docs/gpu.md, Precision) decides from the displacement
/// a step must resolve as well as the resting overlap: two 10 um spheres closing at
/// 0.01 m/s near the origin at t_col/1000 move 3e-12 m a step, ten f32 roundings of
/// their 5e-6 m coordinates, where the f32 kernels' restitution comes out wrong (2.9 % at
/// zeta 0.5 here, 8.6 % in the case). Auto takes the mixed kernels there, whose
/// restitution is the closed form's within 1 % (measured 0.35 %); the presets keep theirs (f32 for the 1 mm drums, whose steps move
/// particles 4e-6 m against 1e-9 m of rounding; mixed for the 10 um ones, by their
/// resting overlap).
#[test]
fn auto_precision_resolves_the_steps_of_a_10um_pair() {
    use wetdem::experiment::run::f32_resolution_note;
    let (mut e, steps, expected) = head_on_at(5e-6, 0.0, 0.5, Viscous::Exponential);
    let note = f32_resolution_note(&e).expect("auto must not take f32 for this pair");
    assert!(note.contains("steps are not resolved"), "{note}");
    let ctx = on_gpu_in(gpu_context_f64(), &mut e, Precision::Mixed, steps);
    let mixed = rebound(&e);
    let mut f = head_on_at(5e-6, 0.0, 0.5, Viscous::Exponential).0;
    on_gpu_in(ctx, &mut f, Precision::F32, steps);
    println!("10 um pair at the origin: closed form {expected:.5}, mixed {mixed:.5}, f32 {:.5}", rebound(&f));
    assert!((mixed - expected).abs() < 1e-2 * expected, "mixed: {mixed} vs {expected}");
    for (preset, f32) in [("quick", true), ("paper-mm", true), ("paper-table1", false), ("bench/wet-10um-5k", false)] {
        let (scene, src) = wetdem::experiment::scene::load_scene_or_preset(std::path::Path::new(preset), &[]).unwrap();
        let st = wetdem::experiment::run::setup(&scene, &src).unwrap();
        let note = f32_resolution_note(&st.engine);
        assert_eq!(note.is_none(), f32, "{preset}: {note:?}");
    }
}

/// A 10 um sphere settling on a facet of the paper's 0.42 mm drum: the overlap under its
/// weight, m g / kn = 1.8e-13 m, is below f32's resolution of its position (1.3e-11 m).
/// In the mixed kernels the gap is taken in f64 and the damped spring settles at that
/// overlap after 40 damped oscillations (the remaining ringing exp(-40 pi zeta) is
/// nothing): what is left is f32's rounding of the spring force, the weight and the
/// tiny residual velocity, a few 1e-7 relative; measured 1.2e-6 (the CPU 1.8e-7). Both
/// held to 1e-5; f32 is printed beside them.
#[test]
fn gpu_mixed_resolves_the_resting_overlap() {
    let steps = 50 * 40;
    let (mut cpu, o, expected) = resting_sphere(5e-6, 4.2e-4);
    let overlap = |e: &CpuEngine| e.p.pos[0].dot(o) + e.p.radius[0] - e.drum.as_ref().unwrap().apothem;
    cpu.run(steps).unwrap();
    let mut ctx = gpu_context_f64();
    let mut got = Vec::new();
    for precision in [Precision::F32, Precision::Mixed] {
        let mut e = resting_sphere(5e-6, 4.2e-4).0;
        ctx = on_gpu_in(ctx, &mut e, precision, steps);
        got.push(overlap(&e));
    }
    let c = overlap(&cpu);
    println!("resting overlap: m g/kn {expected:.8e} m, CPU {c:.8e}, GPU f32 {:.4e}, mixed {:.8e}", got[0], got[1]);
    assert!((c / expected - 1.0).abs() < 1e-5, "CPU: {c:e} vs {expected:e}");
    assert!((got[1] / expected - 1.0).abs() < 1e-5, "mixed: {:e} vs {expected:e}", got[1]);
}

/// tests/contact_models.rs's restitution on the f32 kernels: the Hertz impact with the
/// restitution's damping rebounds at the set e = 0.5 at 0.01, 0.1 and 1 m/s with one dt.
/// Measured 8e-4 off at 0.01 m/s and 2e-5 at 0.1 (f32 rounds the velocities and forces of
/// each of the slowest contact's 5000 steps, the dashpot's share of the force largest
/// there); held to the CPU test's bound on the spread, 1 %.
#[test]
fn gpu_hertz_restitution_is_the_same_at_every_impact_speed() {
    let dt = hertz_head_on(1.0, 1.0).2 / 2000.0;
    let es: Vec<f64> = [0.01, 0.1, 1.0]
        .iter()
        .map(|&v| {
            let (mut e, steps, _, _) = hertz_head_on_at(v, 0.5, Some(dt));
            on_gpu(&mut e, steps);
            (e.p.vel[1].x - e.p.vel[0].x) / (2.0 * v)
        })
        .collect();
    println!("GPU f32 restitution at 0.01, 0.1, 1 m/s: {es:.6?} (set 0.5)");
    for x in &es {
        assert!((x / 0.5 - 1.0).abs() < 0.01, "restitution {x} against the set 0.5");
    }
}

/// tests/contact_models.rs's rolling resistance on the f32 kernels: the epsd torque at its
/// cap slows a sphere rolling on a plane at (5/7) mu_r g. Measured between 10 and 50 ms
/// of the roll as on the CPU. f32 positions 5 cm from the drum's centre resolve 3e-9 m,
/// 1.3 % of the 2.3e-7 m overlap whose force sets the torque's cap; averaged over the roll
/// that measured 0.26 % off: held to 0.5 %.
#[test]
fn gpu_rolling_resistance_slows_a_rolling_sphere_at_five_sevenths_mu_r_g() {
    let (mu_r, v0) = (0.1, 0.05);
    let (mut e, _, _, _) = sphere_on_a_plane(0.5, 0.5, Some(mu_r), v0, -v0 / R);
    let dt = e.params.dt;
    let mut g = GpuEngine::new(gpu_context(), &e, 16).unwrap();
    let mut at = |t: f64, done: &mut u64| {
        let steps = (t / dt).round() as u64 - *done;
        g.run(steps).unwrap();
        *done += steps;
        g.download(&mut e);
        (*done as f64 * dt, e.p.vel[0].y)
    };
    let mut done = 0;
    let (t1, v1) = at(0.01, &mut done);
    let (t2, v2) = at(0.05, &mut done);
    let decel = (v1 - v2) / (t2 - t1);
    let expected = 5.0 / 7.0 * mu_r * 9.81;
    println!("GPU f32 deceleration {decel:.6} m/s^2, closed form {expected:.6}");
    assert!((decel / expected - 1.0).abs() < 5e-3, "deceleration {decel} vs {expected}");
}
