//! The split treatment's damping update (docs/model.md 6, split): the law on small systems
//! (`laws::pair_damping` with `laws::split_mass`), then the engine on a free cluster.
mod common;

use common::*;
use glam::DVec3;
use wetdem::model::laws::{self, Viscous};

/// A particle's state for the small systems: mass, moment of inertia, velocity, spin.
#[derive(Clone, Copy)]
struct Body {
    m: f64,
    i: f64,
    v: DVec3,
    w: DVec3,
}

impl Body {
    fn energy(&self) -> f64 {
        0.5 * (self.m * self.v.length_squared() + self.i * self.w.length_squared())
    }
}

/// A star of overdamped 10 um contacts (Table 1: zeta 2.6 normal, `gamma_t dt / m_t` up to
/// 20 at `t_col/5`) around particle 0, every pair's impulse computed from the same
/// velocities and all added at once, with each pair's effective mass from `mass`. Returns
/// the kinetic energy before and after.
fn star(rng: &mut Rng, arms: usize, mass: &dyn Fn(u32, f64, u32, f64) -> f64) -> (f64, f64) {
    let r = 5e-6;
    let mut prm = params(3e-8);
    prm.gamma_n = 5e-5;
    prm.gamma_t = 5e-5;
    prm.friction = 1e3; // stuck contacts: the bound out of the way
    let mut b: Vec<Body> = (0..=arms)
        .map(|_| {
            let radius = r * rng.range(1.0, 3.0);
            let m = laws::sphere_mass(DENSITY, radius);
            Body { m, i: 0.4 * m * radius * radius, v: rng.vec(0.01), w: rng.vec(0.01 / radius) }
        })
        .collect();
    let radius = |b: &Body| (b.i / (0.4 * b.m)).sqrt();
    let before: f64 = b.iter().map(Body::energy).sum();
    let count = |k: usize| if k == 0 { arms as u32 } else { 1 };
    let mut dv = vec![(DVec3::ZERO, DVec3::ZERO); b.len()];
    for k in 1..=arms {
        let n = rng.vec(1.0).normalize();
        let (ri, rj) = (radius(&b[0]), radius(&b[k]));
        let delta = -1e-3 * r;
        let u = (b[0].v + b[0].w.cross(ri * n)) - (b[k].v + b[k].w.cross(-rj * n));
        let vn = u.dot(n);
        let kin = laws::PairKinematics { n, delta, vn, ut: u - vn * n };
        let m = mass(count(0), 1.0 / b[0].m, count(k), 1.0 / b[k].m);
        let c = laws::pair_constants(&prm, (b[0].m, b[k].m), (ri, rj));
        let imp =
            laws::pair_damping(&prm, prm.dt, &kin, m, laws::damping_coefficients(&prm, &c, &kin, true), DVec3::ZERO);
        let f = -imp.jn * n + imp.jt;
        let t = n.cross(imp.jt);
        dv[0].0 += f / b[0].m;
        dv[0].1 += ri * t / b[0].i;
        dv[k].0 -= f / b[k].m;
        dv[k].1 += rj * t / b[k].i;
    }
    for (x, d) in b.iter_mut().zip(&dv) {
        x.v += d.0;
        x.w += d.1;
    }
    (before, b.iter().map(Body::energy).sum())
}

/// The split mass is what makes the pairs' updates, added together from the same
/// velocities, dissipative: a particle's velocity change is then the mean of what its
/// pairs would give its shares alone, and a mean holds no more kinetic energy than its
/// parts. 20 000 random stars of 2-12 overdamped contacts: never more energy after the
/// update (to the rounding of the sums, 1e-12 relative), while each pair's exact factor
/// with the plain effective mass (what applying per-pair exact factors together amounts to,
/// docs/model.md 6's over-correction) adds energy in some of them (777 measured).
#[test]
fn the_split_mass_makes_the_summed_updates_dissipative() {
    let mut rng = Rng(3);
    let (mut added_plain, mut removed) = (0, 0.0);
    for k in 0..20_000 {
        let arms = 2 + k % 11;
        let mut copy = Rng(rng.0);
        let (e0, e1) = star(&mut rng, arms, &laws::split_mass);
        assert!(e1 <= e0 * (1.0 + 1e-12), "a star of {arms} gained energy: {e0:e} -> {e1:e}");
        removed += (e0 - e1) / e0;
        let plain = |_: u32, a: f64, _: u32, b: f64| 1.0 / (a + b);
        let (p0, p1) = star(&mut copy, arms, &plain);
        added_plain += (p1 > p0 * (1.0 + 1e-12)) as usize;
    }
    println!(
        "plain effective masses added energy in {added_plain} of 20000 stars; split ones removed {:.2} on average",
        removed / 20_000.0
    );
    assert!(added_plain > 200, "the plain masses should over-correct: {added_plain}");
    assert!(removed / 20_000.0 > 0.1, "the update must take energy out");
}

/// One isolated overdamped pair: the update is exact for it, `v_n -> v_n exp(-c dt/m_eff)`
/// and `u_t -> u_t exp(-gamma_t dt/m_t)`, `m_t = 2/7 m_eff` (solid spheres, the spins
/// included), with the counts 1 and 1; to f64 rounding (1e-14 relative).
#[test]
fn an_isolated_pair_is_damped_exactly() {
    let mut prm = params(1e-7);
    prm.gamma_n = 5e-5;
    prm.gamma_t = 2e-5;
    prm.friction = 1e3;
    let (ri, rj) = (5e-6, 8e-6);
    let (mi, mj) = (laws::sphere_mass(DENSITY, ri), laws::sphere_mass(DENSITY, rj));
    let (ii, ij) = (0.4 * mi * ri * ri, 0.4 * mj * rj * rj);
    let n = DVec3::new(0.6, 0.0, 0.8);
    let (vi, vj, wi, wj) =
        (DVec3::new(0.01, 0.02, -0.01), DVec3::new(-0.01, 0.0, 0.0), DVec3::new(0.0, 300.0, 0.0), DVec3::ZERO);
    let kin0 = laws::pair_kinematics(DVec3::ZERO, (ri + rj - 1e-9) * n, vi, vj, wi, wj, ri, rj);
    let m = laws::split_mass(1, 1.0 / mi, 1, 1.0 / mj);
    let c = laws::damping_coefficients(&prm, &laws::pair_constants(&prm, (mi, mj), (ri, rj)), &kin0, false);
    let imp = laws::pair_damping(&prm, prm.dt, &kin0, m, c, DVec3::ZERO);
    let f = -imp.jn * n + imp.jt;
    let t = n.cross(imp.jt);
    let kin1 = laws::pair_kinematics(
        DVec3::ZERO,
        (ri + rj - 1e-9) * n,
        vi + f / mi,
        vj - f / mj,
        wi + ri * t / ii,
        wj + rj * t / ij,
        ri,
        rj,
    );
    let meff = laws::effective_mass(mi, mj);
    let want_n = kin0.vn * (-prm.gamma_n * prm.dt / meff).exp();
    let want_t = kin0.ut * (-prm.gamma_t * prm.dt / (2.0 / 7.0 * meff)).exp();
    println!(
        "vn {:e} -> {:e} (exact {want_n:e}); |ut| {:e} -> {:e}",
        kin0.vn,
        kin1.vn,
        kin0.ut.length(),
        kin1.ut.length()
    );
    assert!((kin1.vn - want_n).abs() <= 1e-14 * kin0.vn.abs(), "normal: {} vs {want_n}", kin1.vn);
    assert!((kin1.ut - want_t).length() <= 1e-14 * kin0.ut.length(), "tangential: {} vs {want_t}", kin1.ut);
}

/// The engine's update on a free, overdamped, wet and dry cluster at 5 steps a collision,
/// no walls and no gravity: every impulse is applied as an exact opposite pair, so the
/// momentum is conserved as by the force pass (1e-13 of `sum m |v|`), and the ledger's
/// least energy removed in a step is never below the rounding of the step's sum
/// (`1e-13` of the largest kinetic energy: f64's eps times the ~100 terms).
#[test]
fn the_engine_update_conserves_momentum_and_never_adds_energy() {
    let p = cluster(60, 5e-6, 2.0, 2, 11);
    let meff = 0.5 * laws::sphere_mass(DENSITY, 5e-6);
    let mut prm = params(laws::collision_time(meff, 100.0) / 5.0);
    prm.viscous = Viscous::Split;
    prm.gamma_n = 5e-5;
    prm.gamma_t = 5e-5;
    prm.delta0 = 5e-9;
    let mut e =
        wetdem::engine::cpu::CpuEngine::new(p, prm, None, &wetdem::engine::EngineConfig::new(DENSITY, 0.09, 1e-6));
    for v in &mut e.p.vel {
        *v *= 30.0; // 0.3 m/s: the cluster closes in about 3000 steps
    }
    e.set_ledger(true);
    let (p0, scale) = (e.momentum(), momentum_scale(&e));
    let (mut peak, mut contacts) = (0.0f64, 0);
    for _ in 0..40 {
        e.run(250).unwrap();
        peak = peak.max(e.energy_without_springs().kinetic + e.energy_without_springs().rotational);
        contacts = contacts.max(e.contacts());
        let err = (e.momentum() - p0).length() / scale;
        assert!(err < 1e-13, "momentum drift {err:e}");
    }
    let l = e.ledger.unwrap();
    println!(
        "{} steps: removed {:.3e} J, least in a step {:.3e} J (peak kinetic {peak:.3e} J), {} bridges formed, {} ruptured, {contacts} contacts",
        l.steps, l.removed, l.least_in_a_step, l.bridges_formed, l.bridges_ruptured
    );
    assert_eq!(l.steps, 10_000);
    assert!(contacts > 10 && l.bridges_formed > 0, "the cluster must collide and bond");
    assert!(l.least_in_a_step >= -1e-13 * peak, "a step added {:e} J", -l.least_in_a_step);
    assert!(l.removed > 0.0);
}
