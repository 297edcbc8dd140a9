//! Closed forms of the contact models beyond the paper's (docs/model.md 3, "Contact
//! models"): the Hertz contact's duration and peak overlap, the restitution's independence
//! of the impact speed, Mindlin's tangential stiffness, the rolling resistance's
//! deceleration, Willett's work of separation. Each on the CPU engine; tests/gpu_closed_form.rs
//! runs the same scenarios on the GPU.
mod common;

use common::*;
use glam::DVec3;
use wetdem::engine::cpu::CpuEngine;

/// Steps `e` until the pair (particles 0 and 1) has separated after touching: returns the
/// contact's duration (steps with an overlap, times dt), its peak overlap and the relative
/// speed after it.
pub fn contact_of(e: &mut CpuEngine, steps: u64) -> (f64, f64, f64) {
    let (mut touching, mut peak) = (0u64, 0.0f64);
    for _ in 0..steps {
        e.run(1).unwrap();
        let delta = (e.p.pos[1] - e.p.pos[0]).length() - e.p.radius[0] - e.p.radius[1];
        if delta < 0.0 {
            touching += 1;
            peak = peak.max(-delta);
        } else if touching > 0 {
            break;
        }
    }
    (touching as f64 * e.params.dt, peak, e.p.vel[1].x - e.p.vel[0].x)
}

/// Hertz's impact of two equal elastic spheres (restitution 1): it lasts
/// `2.868 (m*^2 / (R* E*^2 v))^(1/5)` and peaks at `(15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`
/// (Johnson, Contact Mechanics 11.1; v the approach speed). At 2000 steps a contact the
/// duration counts whole steps (1/2000 = 5e-4 of it, at each end) and velocity Verlet's
/// error on this smooth force is O((pi/2000)^2) ~ 2.5e-6, so 1e-3 bounds both; the peak is
/// sampled where the overlap is stationary (its error ~ (w dt)^2/8, 3e-7), so 1e-4.
/// Without damping the rebound speed is the approach speed to the same O(dt^2).
#[test]
fn hertz_contact_time_and_peak_overlap() {
    for v in [0.01, 0.1] {
        let (mut e, steps, t_c, peak) = hertz_head_on(v, 1.0);
        let (t, p, after) = contact_of(&mut e, steps);
        println!(
            "v {v}: contact {t:.6e} s (closed form {t_c:.6e}), peak {p:.6e} m ({peak:.6e}), rebound {:.6}",
            after / (2.0 * v)
        );
        assert!((t / t_c - 1.0).abs() < 1e-3, "contact time {t} vs {t_c}");
        assert!((p / peak - 1.0).abs() < 1e-4, "peak overlap {p} vs {peak}");
        assert!((after / (2.0 * v) - 1.0).abs() < 1e-4, "undamped rebound {}", after / (2.0 * v));
    }
}

/// The restitution's damping (LIGGGHTS's `hertz/history`, `gamma_n ~ ov^(1/4)`) makes the
/// damped Hertz equation free of a velocity scale: with `x = ov / ov_max(v)` and time in
/// units of the contact time it is the same equation at every speed, so the coefficient of
/// restitution is the same. Measured at impact speeds a decade apart (0.01, 0.1, 1 m/s)
/// with one dt, 2000 steps of the fastest contact (5000 of the slowest: velocity Verlet's
/// error O((pi/2000)^2) ~ 2.5e-6, the dashpot on the half-step velocity and the contact's
/// end on the step grid O(dt/t_c) ~ 5e-4 of e), they agree within 1 % (the issue's
/// bound; measured 2e-4) and match the set `e` within 2e-3 (its `beta` from `ln e` with
/// the `sqrt(5/6)` factor, Tsuji et al.'s fit of the Hertz case, measured 4e-4 off at
/// worst over e = 0.3-0.9, on top of the step grid's 5e-4: printed).
#[test]
fn restitution_is_the_same_at_every_impact_speed() {
    let dt = hertz_head_on(1.0, 1.0).2 / 2000.0;
    for e_set in [0.3, 0.5, 0.9] {
        let es: Vec<f64> = [0.01, 0.1, 1.0]
            .iter()
            .map(|&v| {
                let (mut e, steps, _, _) = hertz_head_on_at(v, e_set, Some(dt));
                let (_, _, after) = contact_of(&mut e, steps);
                after / (2.0 * v)
            })
            .collect();
        let (lo, hi) = es.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        println!("set e {e_set}: measured {es:.6?} at 0.01, 0.1, 1 m/s (spread {:.2e})", hi / lo - 1.0);
        assert!(hi / lo - 1.0 < 0.01, "restitution varies with speed: {es:?}");
        for x in &es {
            assert!((x / e_set - 1.0).abs() < 2e-3, "restitution {x} far from the set {e_set}");
        }
    }
}

/// Mindlin's tangential stiffness `k_t = 8 G* a`, `a = sqrt(R ov)`: a sphere resting on a
/// plane at the Hertz overlap of its weight, nudged along the plane and held by friction
/// (mu = 1e3: it never slips), rocks about the contact point with the period
/// `2 pi sqrt(m_t / k_t)`, `m_t = 2/7 m` (translation and rotation together, lever `R`).
/// Undamped (restitution 1), at 1000 steps a period: velocity Verlet's phase error is
/// `(w dt)^2 / 24` ~ 2e-6 a period, and the crossings are interpolated linearly between
/// steps (an error of O(dt^2) of a half period), so 1e-3 over five periods bounds it.
#[test]
fn mindlin_tangential_stiffness() {
    let (mut e, o, _, period) = sphere_on_a_plane(1.0, 1e3, None, 1e-4, 0.0);
    let slip = |e: &CpuEngine| (e.p.vel[0] + e.p.omega[0].cross(R * o)).y;
    let (mut crossings, mut last) = (Vec::new(), slip(&e));
    let dt = e.params.dt;
    for k in 1..=6000 {
        e.run(1).unwrap();
        let s = slip(&e);
        if (s > 0.0) != (last > 0.0) {
            crossings.push((k as f64 - 1.0 + last / (last - s)) * dt);
        }
        last = s;
    }
    assert!(crossings.len() >= 11, "{} crossings", crossings.len());
    let measured = 2.0 * (crossings[10] - crossings[0]) / 10.0;
    println!("tangential period {measured:.6e} s, closed form {period:.6e} s");
    assert!((measured / period - 1.0).abs() < 1e-3, "period {measured} vs {period}");
}

/// The epsd rolling torque at its cap, `mu_r R F_n` with `F_n = m g`, slows a sphere
/// rolling on a plane at `(5/7) mu_r g`: `m dv/dt = F`, `I dw/dt = -F R - M` with rolling
/// (`v = -w R`) give `(m + I/R^2) dv/dt = -M/R`. Measured as the slope of v over 10-50 ms of
/// a roll that stops at 71 ms (the torque reaches its cap in 2e-5 s; the contact's normal
/// and rolling springs ring down in the first ms); the rest of the error is the normal
/// force's residual oscillation, below 1e-4 of m g, so 1e-3 (measured 1e-6).
#[test]
fn rolling_resistance_slows_a_rolling_sphere_at_five_sevenths_mu_r_g() {
    let (mu_r, v0) = (0.1, 0.05);
    let (mut e, _, _, _) = sphere_on_a_plane(0.5, 0.5, Some(mu_r), v0, -v0 / R);
    let dt = e.params.dt;
    let at = |e: &mut CpuEngine, t: f64| {
        let steps = ((t - e.time) / dt).round() as u64;
        e.run(steps).unwrap();
        (e.time, e.p.vel[0].y)
    };
    let (t1, v1) = at(&mut e, 0.01);
    let (t2, v2) = at(&mut e, 0.05);
    let decel = (v1 - v2) / (t2 - t1);
    let expected = 5.0 / 7.0 * mu_r * 9.81;
    println!("deceleration {decel:.6} m/s^2, closed form {expected:.6} (v {v1:.5} -> {v2:.5} m/s)");
    assert!((decel / expected - 1.0).abs() < 1e-3, "deceleration {decel} vs {expected}");
    // Rolling without slip all along: the contact point at rest.
    let slip = (e.p.vel[0] + e.p.omega[0].cross(R * DVec3::new(1.0, 0.0, 0.0))).y;
    assert!(slip.abs() < 1e-3 * v0, "slip velocity {slip}");
}

/// Willett's bridge: a bonded pair pulled apart loses, by rupture, the bridge's work of
/// separation `kappa R lambda int_0^(d/lambda) ds / (1 + 1.05 s + 2.5 s^2)` (closed form,
/// `laws::willett_work`). The error is the step's: the force is integrated by velocity
/// Verlet over the 6400 steps to rupture (O(1e-7)) and the bond breaks within one step
/// past `d_rupt` (5.7e-4 m), where the force is 15 % of the contact's: over one step's 9e-8
/// m that is at most 6e-5 of the work, so 1e-4 (measured 3e-6).
#[test]
fn willett_work_of_separation() {
    let (mut e, work, d_rupt) = willett_pull();
    assert_eq!(e.bonds().len(), 1, "a wet pair in contact is bonded at t = 0");
    let (gap, lost) = pull_apart(&mut e);
    let err = (lost - work).abs() / work;
    println!("rupture at {gap:.4e} m (d_rupt {d_rupt:.4e}), work lost {lost:.6e} J, closed form {work:.6e} J, error {err:.2e}");
    assert!(err < 1e-4);
}

/// A key of another law is refused naming the law that uses it, and a chosen law's
/// missing or out-of-range key is named with what would be right (exit 2 at the command
/// line: `SceneError`).
#[test]
fn keys_of_another_law_are_refused_naming_it() {
    use wetdem::experiment::scene::parse_scene;
    let text = wetdem::experiment::presets::preset("hertz-drum").unwrap();
    let err = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        match parse_scene("hertz-drum", text, &sets) {
            Ok(_) => panic!("{sets:?} was accepted"),
            Err(e) => (e.key.clone().unwrap_or_default(), e.to_string()),
        }
    };
    let cases: [(&[&str], &str, &str); 9] = [
        (&["material.kn=100"], "material.kn", "linear normal law"),
        (&["material.gamma_n=1e-3"], "material.gamma_n", "linear normal law"),
        (&["material.kt=80"], "material.kt", "linear tangential law"),
        (&["material.normal=\"linear\""], "material.tangential", "set material.normal = \"hertz\""),
        (&["material.restitution=0"], "material.restitution", "(0, 1]"),
        (&["material.poisson_ratio=0.5"], "material.poisson_ratio", "[0, 0.5)"),
        (&["material.rolling=\"none\""], "material.rolling_friction", "epsd rolling law"),
        (&["liquid.lambda_c=0.9"], "liquid.lambda_c", "richefeu"),
        (
            &["material.normal=\"linear\"", "material.tangential=\"linear\""],
            "material.youngs_modulus",
            "hertz normal law",
        ),
    ];
    for (sets, key, says) in cases {
        let (k, msg) = err(sets);
        println!("{sets:?}: {msg}");
        assert_eq!(k, key, "{sets:?}: {msg}");
        assert!(msg.contains(says), "{sets:?}: {msg}");
    }
    // Leaving a chosen law's key out names it.
    let linear = wetdem::experiment::scene::QUICK_SCENE;
    let e = parse_scene("quick", linear, &["material.normal=\"hertz\"".into(), "material.kn=100".into()]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("material.kn"), "{e}");
}
