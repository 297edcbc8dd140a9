//! Closed-form checks of the contact laws (docs/model.md 3, paper eqs. 2-3).
mod common;

use common::*;
use glam::DVec3;
use wetdem::engine::cpu::Particles;

use wetdem::model::laws::Viscous;

/// Head-on collision of two equal spheres with a linear spring-dashpot: the pair is a
/// damped oscillator `m_eff x'' + gamma_n x' + kn x = 0` while in contact, so the
/// relative velocity after the overlap returns to zero is `e = exp(-zeta pi/sqrt(1-zeta^2))`
/// times the approach velocity, with `zeta = gamma_n / (2 sqrt(m_eff kn))`.
/// At dt = t_col/1000 velocity Verlet's error is O((pi/1000)^2) ~ 1e-5; the dashpot sees
/// the half-step velocity and the contact ends on the step grid, an impulse error of
/// O(zeta w0 dt) relative to the approach momentum, i.e. O(zeta w0 dt / e) in e: measured
/// 4e-5 at zeta 0.05 and 1.6e-3 at zeta 0.5, so 0.5 % holds up to zeta = 0.5 (at 0.8,
/// where e = 0.015, it would be 1.3 %).
#[test]
fn restitution_matches_the_damped_oscillator() {
    for viscous in [Viscous::Explicit, Viscous::Exponential, Viscous::Split] {
        for zeta in [0.05, 0.1, 0.2, 0.35, 0.5] {
            let (mut e, steps, expected) = head_on(zeta, viscous);
            e.run(steps).unwrap();
            let measured = rebound(&e);
            let err = (measured - expected).abs() / expected;
            println!("{viscous:?} zeta {zeta}: e = {measured:.6}, closed form {expected:.6}, error {:.2e}", err);
            assert!(err < 5e-3, "zeta {zeta}: e {measured} vs {expected}");
        }
    }
}

/// A sphere sliding without spin on a plane (a drum facet, the drum at rest) ends rolling
/// at 5/7 of its initial speed: friction acts at the contact point, so the angular
/// momentum about the contact line, `m v R + I w`, is conserved whatever the tangential
/// law; rolling (`v = w R`) then gives `v = m v0 R / (m R + I/R) = 5/7 v0`.
/// The lever arm uses R rather than R - overlap (docs/model.md 3), a relative error of
/// overlap/R ~ 1e-4 here; 0.2 % bounds it with the spring's residual oscillation.
#[test]
fn sliding_sphere_ends_rolling_at_five_sevenths() {
    let (mut e, steps, v0, o) = sliding_sphere();
    e.run(steps).unwrap();
    let v = e.p.vel[0].y;
    let rolling = (e.p.omega[0].cross(R * o)).y; // contact point velocity from the spin
    println!("v/v0 = {:.6}, spin part {:.6}", v / v0, rolling / v0);
    assert!((v / v0 - 5.0 / 7.0).abs() < 2e-3 * 5.0 / 7.0, "v/v0 = {}", v / v0);
    // Rolling without slip: the contact point is at rest.
    assert!((v + rolling).abs() < 2e-3 * v0, "slip velocity {}", v + rolling);
}

/// A contact that outlives many list rebuilds keeps its tangential spring: the same
/// sliding run with a skin that forces a rebuild every few steps gives bit-identical
/// trajectories to one that never rebuilds (extra listed pairs add exact zeros).
#[test]
fn rebuilds_do_not_change_a_sliding_contact() {
    let r = 5e-4;
    let run = |skin: f64| {
        let mut p = Particles::default();
        p.push(DVec3::ZERO, DVec3::new(0.0, 0.02, 0.0), DVec3::ZERO, r, false);
        p.push(DVec3::new(2.0 * r - 2e-6, 0.0, 0.0), DVec3::new(0.0, -0.02, 0.0), DVec3::new(0.0, 0.0, 30.0), r, false);
        let mut prm = params(1e-6);
        prm.gamma_n = 0.0;
        let mut e =
            wetdem::engine::cpu::CpuEngine::new(p, prm, None, &wetdem::engine::EngineConfig::new(DENSITY, 0.09, skin));
        e.run(2000).unwrap();
        (e.p.pos.clone(), e.p.vel.clone(), e.p.omega.clone(), e.list.builds)
    };
    let (a, b) = (run(2e-7), run(1e-2));
    assert!(a.3 > 50, "the small skin must force many rebuilds, got {}", a.3);
    assert_eq!(b.3, 1);
    assert_eq!((a.0, a.1, a.2), (b.0, b.1, b.2));
}

/// docs/model.md 3 (revised): after a slip the spring stores at most the Coulomb limit,
/// `kt |xi| <= mu F_n`, so its elastic energy never exceeds `(mu F_n)^2 / (2 kt)`.
/// Sliding contacts whose dashpot dominates the trial force (`gamma_t |u_t|` up to 50x
/// `mu F_n`, as Table 1's `gamma_t dt/m_t ~ 1` gives at 10 um) are stepped 200 times with
/// a tangential velocity that turns and changes size; the old reset
/// `xi = -(Ft + gamma_t u_t)/kt` stretches the spring past the cap in most of these steps
/// (counted here, so the test would fail without the clip). The bound holds to the
/// rounding of one rescale: 1e-12 relative.
#[test]
fn slip_never_stores_more_than_the_coulomb_limit() {
    use wetdem::model::laws::tangential_force;
    let mut rng = Rng(7);
    let (mut slips, mut stretched) = (0, 0);
    for _ in 0..200 {
        let n = rng.vec(1.0).normalize();
        let (kt, mu, dt) = (80.0, 0.5, 1e-7);
        let fn_contact = rng.range(1e-6, 1e-4);
        let gamma_t = rng.range(0.0, 50.0) * mu * fn_contact / 1e-2;
        let mut xi = DVec3::ZERO;
        let mut u = rng.vec(1e-2);
        for _ in 0..200 {
            u = (u + rng.vec(3e-3)).clamp_length_max(2e-2);
            let ut = u - u.dot(n) * n;
            let (ft, next) = tangential_force(xi, ut, n, dt, kt, gamma_t, mu, fn_contact);
            let cap = mu * fn_contact;
            if (ft.length() - cap).abs() <= 1e-12 * cap && ft.length() > 0.0 {
                slips += 1;
                if (-(ft + gamma_t * ut) / kt).length() > cap / kt * (1.0 + 1e-12) {
                    stretched += 1;
                }
            }
            let stored = 0.5 * kt * next.length_squared();
            let bound = cap * cap / (2.0 * kt);
            assert!(stored <= bound * (1.0 + 1e-12), "spring energy {stored:e} over the Coulomb bound {bound:e}");
            xi = next;
        }
    }
    println!("{slips} slip steps, {stretched} of them stretched by the old reset");
    assert!(
        slips > 10_000 && stretched > slips / 4,
        "the cases must exercise the clip: {slips} slips, {stretched} stretched"
    );
}
