//! Closed-form checks of the capillary bond and lubrication (docs/model.md 4-5, paper eqs. 4-10).
mod common;

use common::*;
use glam::DVec3;
use wetdem::model::laws::{self, Viscous};

fn volume(r: f64) -> f64 {
    0.09 * laws::sphere_volume(r)
}

/// A bonded pair pulled apart from contact loses exactly the bond's work,
/// `W = kappa Rg lambda (1 - exp(-d_rupt/lambda))` (the integral of eq. 5 over
/// `0..d_rupt`), and the bond breaks at the first step past `d_rupt(V_b)`, `V_b = L_i + L_j`.
/// The force is conservative and smooth up to rupture, so velocity Verlet's energy error
/// is O(dt^2) ~ 1e-8 here; the force's jump at rupture adds at most one step of work,
/// `F(d_rupt) v dt / W ~ 1e-4` (dt = 1.5e-7 s, v_rel = 0.6 m/s): tolerance 5e-4.
#[test]
fn bond_work_and_rupture_distance() {
    // Centres exactly 2R apart: delta = 0, so the pair is bonded at t = 0.
    let (mut e, work, d_rupt) = bond_pull();
    assert_eq!(e.bonds().len(), 1, "a wet pair in contact is bonded at t = 0");
    let (gap, lost) = pull_apart(&mut e);
    let step_travel = (e.p.vel[1].x - e.p.vel[0].x) * e.params.dt; // the separation speed
    println!("rupture at gap {gap:.6e} m, d_rupt {d_rupt:.6e} m, one step moves {step_travel:.2e} m");
    assert!(gap > d_rupt && gap <= d_rupt + step_travel, "broke at {gap}, d_rupt {d_rupt}");
    let err = (lost - work).abs() / work;
    println!("work lost {lost:.6e} J, closed form {work:.6e} J, error {err:.2e}");
    assert!(err < 5e-4);
}

/// docs/model.md 4: a wet particle with n bonds gives L/n to each, so when a third wet particle
/// touches B of a bonded pair A-B, `V_AB` drops from `L_A + L_B` to `L_A + L_B/2` and the new
/// bond gets `L_B/2 + L_C`. Exact up to one rounding of the sums (relative 1e-15).
#[test]
fn bond_liquid_is_redistributed_when_a_third_particle_joins() {
    let r = 5e-4;
    let mut prm = params(1e-7);
    prm.gamma_n = 1e-2; // soak up the impact
    let mut p = pair(r, -1e-6, 0.0, true);
    p.vel = vec![DVec3::ZERO; 2];
    // C at rest 10 um from B along x... approaching at 0.1 m/s.
    let xb = p.pos[1].x;
    p.push(DVec3::new(xb + 2.0 * r + 1e-5, 0.0, 0.0), DVec3::new(-0.1, 0.0, 0.0), DVec3::ZERO, r, true);
    let mut e = engine(p, prm, None);
    e.step().unwrap();
    let l = volume(r);
    let vb = e.bond_volumes();
    assert_eq!(vb.len(), 1);
    assert!((vb[0].1 - 2.0 * l).abs() < 1e-15 * l);
    for _ in 0..2000 {
        e.step().unwrap();
        if e.bonds().len() == 2 {
            break;
        }
    }
    e.step().unwrap();
    let vb = e.bond_volumes();
    assert_eq!(vb.len(), 2, "C must bond with B");
    for ((i, j), v) in vb {
        // V_b = L/1 + L/2 for both bonds of the chain (B holds two, its partners one).
        let want = 1.5 * l;
        assert!((v - want).abs() < 1e-15 * l, "bond {i}-{j}: {v} vs {want}");
    }
    assert!((e.liquid_held() - e.liquid_total()).abs() < 1e-15 * e.liquid_total());
}

/// Lubrication alone (surface tension 0): `m_eff ds/dt = -C s/(delta + delta_0)` with
/// `s = d(delta)/dt` and `C = 3/2 pi Rg^2 eta` integrates to
/// `s_end = s_0 - (C/m_eff) ln((d_rupt + delta_0)/delta_0)` once the bond breaks.
/// The explicit dashpot uses the half-step velocity, an O(c dt/m_eff) = 1e-4 relative
/// error in the slowdown; the step in delta near contact is 3 % of delta_0, whose
/// quadrature error in the logarithm is O(1e-4): tolerance 0.5 % of the slowdown.
#[test]
fn lubrication_slows_a_separating_pair_by_the_closed_form() {
    for viscous in [Viscous::Explicit, Viscous::Split] {
        let (mut e, s0, expected_drop) = lubricated_pair(3e-8, viscous);
        assert_eq!(e.bonds().len(), 1);
        while !e.bonds().is_empty() {
            e.step().unwrap();
            assert!(e.step < 1_000_000);
        }
        let drop = s0 - (e.p.vel[1].x - e.p.vel[0].x);
        let err = (drop - expected_drop).abs() / expected_drop;
        println!("{viscous:?}: slowdown {drop:.6e} m/s, closed form {expected_drop:.6e} m/s, error {err:.2e}");
        assert!(err < 5e-3);
    }
}

/// A bonded pair separating slowly across many neighbour-list rebuilds keeps its bond
/// until d_rupt (the bond is history the rebuild must carry over).
#[test]
fn a_bond_survives_rebuilds_until_rupture() {
    let r = 5e-4;
    let mut prm = params(1e-6);
    prm.kappa = 0.0; // no attraction: the pair drifts apart at constant speed
    prm.viscosity = 0.0;
    prm.gamma_n = 0.0;
    let v = 0.005;
    let p = pair(r, 0.0, -v, true);
    // Skin of 2 um: a rebuild every ~200 steps over the ~58000 steps to rupture.
    let mut e = wetdem::engine::cpu::CpuEngine::new(
        p,
        prm.clone(),
        None,
        &wetdem::engine::EngineConfig::new(DENSITY, 0.09, 2e-6),
    );
    let d_rupt = laws::rupture_distance(prm.theta, 2.0 * volume(r));
    let mut gap = 0.0;
    while !e.bonds().is_empty() {
        e.step().unwrap();
        gap = (e.p.pos[1] - e.p.pos[0]).length() - 2.0 * r;
        assert!(gap <= d_rupt + 2.0 * v * prm.dt + 1e-12, "bond outlived d_rupt");
    }
    println!("bond broke at gap {gap:.6e} (d_rupt {d_rupt:.6e}) after {} list builds", e.list.builds);
    assert!(gap > d_rupt, "bond lost early at gap {gap} < d_rupt {d_rupt}");
    assert!(e.list.builds > 100);
    assert_eq!(e.lost_history, 0);
}
