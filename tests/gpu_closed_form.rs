//! The CPU engine's closed-form checks, on the GPU engine (f32).
mod common;

use common::*;
use glam::DVec3;
use wetdem::gpu::engine::GpuEngine;
use wetdem::physics::{self, Viscous};

/// Run `steps` on the GPU from the CPU engine `e`'s state and bring the state back.
fn on_gpu(e: &mut wetdem::cpu::Engine, steps: u64) -> GpuEngine {
    let mut g = GpuEngine::new(gpu_context(), e, 16).unwrap();
    g.run(steps).unwrap();
    g.download(e);
    g
}

/// Head-on restitution against `exp(-zeta pi/sqrt(1-zeta^2))` (see tests/contact_laws.rs):
/// 0.5 % at 1000 steps per collision. f32 adds a relative 1e-6 per step to the relative
/// velocity (velocities ~1e-2 m/s, eps 6e-8), about 1e-3 over 1000 steps of a random walk:
/// still inside 0.5 %.
#[test]
fn gpu_restitution_matches_the_damped_oscillator() {
    let r = 5e-4;
    let meff = 0.5 * physics::sphere_mass(DENSITY, r);
    let kn = 100.0;
    let dt = physics::collision_time(meff, kn) / 1000.0;
    for zeta in [0.1, 0.3, 0.5] {
        let mut prm = params(dt);
        prm.gamma_n = 2.0 * zeta * (meff * kn).sqrt();
        prm.friction = 0.0;
        prm.viscous = Viscous::Exponential;
        let v0 = 0.01;
        let mut e = engine(pair(r, 1e-7, v0, false), prm, None);
        on_gpu(&mut e, (1e-7 / (2.0 * v0) / dt) as u64 + 3000);
        let measured = (e.p.vel[1].x - e.p.vel[0].x) / (2.0 * v0);
        let expected = physics::restitution(zeta);
        println!("GPU zeta {zeta}: e = {measured:.6}, closed form {expected:.6}");
        assert!((measured - expected).abs() < 5e-3 * expected, "zeta {zeta}: {measured} vs {expected}");
    }
}

/// A bonded pair pulled apart: the bond breaks past d_rupt(V_b) on the GPU too, and the
/// kinetic energy lost is the bond's work (f32: the exponential force integrated over
/// ~6600 steps; 1e-3 relative).
#[test]
fn gpu_bond_work_and_rupture() {
    let r = 5e-4;
    let mut prm = params(1.5e-7);
    prm.gamma_n = 0.0;
    prm.viscosity = 0.0;
    let v = 0.3;
    let mut e = engine(pair(r, 0.0, -v, true), prm.clone(), None);
    assert_eq!(e.bonds().len(), 1);
    let vb = 2.0 * 0.09 * physics::sphere_volume(r);
    let d_rupt = physics::rupture_distance(prm.theta, vb);
    let pr = physics::pair_radii(r, r);
    let lambda = physics::capillary_lambda(prm.lambda_c, pr.ratio, vb, pr.rh);
    let work = physics::capillary_work(prm.kappa, pr.rg, lambda, d_rupt);
    let ke0 = e.energy().kinetic;
    // 9000 steps take the pair past d_rupt = 0.57 mm (it slows from 0.6 to 0.48 m/s).
    let g = on_gpu(&mut e, 9000);
    let gap = (e.p.pos[1] - e.p.pos[0]).length() - 2.0 * r;
    assert!(g.bonds().is_empty(), "the bond must have broken (gap {gap:e}, d_rupt {d_rupt:e}, v {:?})", e.p.vel);
    let lost = ke0 - e.energy().kinetic;
    println!("GPU: work lost {lost:.6e} J, closed form {work:.6e} J");
    assert!((lost - work).abs() < 1e-3 * work);
}

/// Momentum of a free colliding wet and dry cluster: each pair force is computed on both
/// sides with sign-symmetric arithmetic, so they cancel up to f32 rounding of the sums:
/// relative 1e-5 of sum m|v| after 2000 steps.
#[test]
fn gpu_momentum_is_conserved_in_a_free_cluster() {
    let p = cluster(60, 5e-4, 2.0, 2, 11);
    let mut prm = params(physics::collision_time(0.5 * physics::sphere_mass(DENSITY, 5e-4), 100.0) / 30.0);
    prm.viscous = Viscous::Exponential;
    let mut e = engine(p, prm, None);
    let p0 = e.momentum();
    let scale: f64 = e.p.vel.iter().zip(&e.mass).map(|(v, m)| m * v.length()).sum();
    on_gpu(&mut e, 2000);
    let err = (e.momentum() - p0).length() / scale;
    println!("GPU momentum drift {err:.2e}");
    assert!(err < 1e-5, "momentum drift {err:e}");
    assert!(e.p.vel.iter().all(|v| v.is_finite()) && DVec3::ZERO.is_finite());
}

/// Lubrication alone slows a separating bonded pair by `(C/m_eff) ln((d_rupt+delta0)/delta0)`
/// (tests/liquid_bridges.rs). In f32 the step matters: far from contact a step changes the
/// velocity (0.05 m/s, ulp 3.7e-9) by only ~4e-8 m/s at dt = 3e-7 s, so each increment is
/// rounded to a few per cent; at the CPU test's dt = 3e-8 s the increments are at the ulp
/// and the slowdown came out 0.8 % high. At dt = 3e-7 s (explicit error O(c dt/m) = 1e-3
/// near contact) the slowdown holds to 0.5 %.
#[test]
fn gpu_lubrication_slowdown() {
    let r = 5e-4;
    let mut prm = params(3e-7);
    prm.kappa = 0.0;
    prm.gamma_n = 0.0;
    let v = 0.05;
    let mut e = engine(pair(r, 0.0, -v, true), prm.clone(), None);
    let d_rupt = physics::rupture_distance(prm.theta, 2.0 * 0.09 * physics::sphere_volume(r));
    // The pair separates at about 0.09 m/s: 6.4e-3 s to pass d_rupt = 0.57 mm.
    let g = on_gpu(&mut e, 22_000);
    assert!(g.bonds().is_empty());
    let meff = 0.5 * physics::sphere_mass(DENSITY, r);
    let c = 1.5 * std::f64::consts::PI * r * r * prm.viscosity;
    let expected = c / meff * ((d_rupt + prm.delta0) / prm.delta0).ln();
    let drop = 2.0 * v - (e.p.vel[1].x - e.p.vel[0].x);
    println!("GPU lubrication slowdown {drop:.6e}, closed form {expected:.6e}");
    assert!((drop - expected).abs() < 5e-3 * expected);
}

/// A sphere sliding on a facet ends rolling at 5/7 of its speed (tests/contact_laws.rs).
#[test]
fn gpu_sliding_sphere_ends_rolling_at_five_sevenths() {
    let r = 5e-4;
    let drum = wetdem::drum::Drum::new(0.1, 0.2, 4, 0.0);
    let a = 0.5 * drum.facet_angle;
    let o = DVec3::new(a.cos(), 0.0, -a.sin());
    let m = physics::sphere_mass(DENSITY, r);
    let mut prm = params(physics::collision_time(m, 100.0) / 50.0);
    prm.gravity = 9.81 * o;
    prm.friction = 0.3;
    prm.gamma_t = 0.5 * 2.0 * (2.0 / 7.0 * m * prm.kt).sqrt();
    prm.gamma_n = 0.3 * 2.0 * (m * prm.kn).sqrt();
    let mut p = wetdem::cpu::Particles::default();
    let v0 = 0.1;
    p.push(o * (drum.apothem - r + m * 9.81 / prm.kn), DVec3::new(0.0, v0, 0.0), DVec3::ZERO, r, false);
    let mut e = engine(p, prm.clone(), Some(drum));
    on_gpu(&mut e, (0.03 / prm.dt) as u64);
    let v = e.p.vel[0].y;
    println!("GPU v/v0 = {:.6}", v / v0);
    assert!((v / v0 - 5.0 / 7.0).abs() < 2e-3 * 5.0 / 7.0);
}
