//! The WGSL force laws (shaders/laws.wgsl, in f32 and in f64) against `model::laws` (f64) on
//! random inputs: contacts, bonds at all gap ranges, both viscous treatments. Runs on any
//! adapter (lavapipe in CI); without one it fails saying how to install one.
mod common;

use common::{gpu_context, gpu_context_f64, Rng};
use glam::DVec3;
use wetdem::engine::gpu::probe::{probe, probe_drum, DrumCase, ProbeCase, ProbeResult};
use wetdem::engine::gpu::GpuContext;
use wetdem::model::drum::Drum;
use wetdem::model::laws::{self, Bridge, LawParams, PairConstants, Viscous};

fn back(v: [f64; 4]) -> DVec3 {
    DVec3::new(v[0], v[1], v[2])
}

/// f32 carries 24 bits (eps 6e-8). Each output is a handful of operations deep, and the
/// cancellations are bounded by the scale each is compared at (the gap against the
/// centre distance, forces against the largest force of the case): 1e-5 of that scale
/// leaves a factor of ~100 over the rounding of ~10 chained operations.
#[test]
fn wgsl_laws_equal_the_rust_laws() {
    laws_agree(&gpu_context(), false, 1e-5);
}

/// The f64 kernels' laws, with their own exp and cube root (shaders/real_f64.wgsl): f64's
/// eps is 1.1e-16, so the same factor of ~100 over ~10 chained roundings gives 1e-13; the
/// series and polynomials there are accurate to below 1e-16.
#[test]
fn wgsl_f64_laws_equal_the_rust_laws() {
    laws_agree(&gpu_context_f64(), true, 1e-13);
}

fn laws_agree(ctx: &GpuContext, f64: bool, tol: f64) {
    let eps = if f64 { f64::EPSILON } else { f32::EPSILON as f64 };
    // The inputs as the device holds them.
    let r = |x: f64| if f64 { x } else { x as f32 as f64 };
    let v4 = |v: DVec3| [r(v.x), r(v.y), r(v.z), 0.0];
    let mut rng = Rng(42);
    let mut cases = Vec::new();
    for k in 0..4096 {
        // Sizes from 10 um to 1 mm, size ratio up to 5; gaps from overlap to past rupture.
        let scale = if k % 2 == 0 { 1e-5 } else { 1e-3 };
        let ri_ = scale * rng.range(0.5, 2.5);
        let rj_ = scale * rng.range(0.5, 2.5);
        let vb = 0.09 * laws::sphere_volume(ri_) + 0.09 * laws::sphere_volume(rj_);
        let dr = laws::rupture_distance(std::f64::consts::FRAC_PI_6, vb);
        let gap = if k % 3 == 0 { rng.range(-0.05 * scale, 0.0) } else { rng.range(-0.05 * scale, 1.3 * dr) };

        let dir = rng.vec(1.0).normalize();
        let ri = rng.vec(10.0 * scale);
        let rj = ri + dir * (ri_ + rj_ + gap);
        let m = |r: f64| laws::sphere_mass(3500.0, r);
        cases.push(ProbeCase {
            ri: v4(ri),
            rj: v4(rj),
            vi: v4(rng.vec(0.1)),
            vj: v4(rng.vec(0.1)),
            wi: v4(rng.vec(0.1 / scale)),
            wj: v4(rng.vec(0.1 / scale)),
            xi: v4(rng.vec(1e-3 * scale)),
            a: [r(ri_), r(rj_), r(m(ri_)), r(m(rj_))],
            b: [100.0, 80.0, r(5e-5 * rng.range(0.0, 100.0)), r(5e-5)],
            c: [0.5, r(1e-7 * scale / 1e-5), r(0.392), r(std::f64::consts::FRAC_PI_6)],
            d: [r(vb), r(0.9), r(1e-3), r(5e-4 * 2.0 * scale)],
            // bonded 2 in 3; explicit 1 in 5, exponential 2 in 5, split 2 in 5 (laws.wgsl's
            // VISCOUS_*); clamped 1 in 4; the split update's counts 1..7 each end
            flags: [
                (k % 3 != 1) as u8 as f64,
                [1.0, 0.0, 0.0, 2.0, 2.0][k % 5],
                (k % 4 == 3) as u8 as f64,
                (1 + k % 7 + 8 * (1 + (k / 7) % 7)) as f64,
            ],
        });
    }
    let out = probe(ctx, &cases, f64).unwrap();
    assert_eq!(out.len(), cases.len());
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    let mut clipped = 0;
    let mut pairs_compared = 0;
    let (mut pair_tangential, mut pair_slipping, mut damping_bounded) = (0, 0, 0);
    for (c, g) in cases.iter().zip(&out) {
        // The CPU laws on exactly the inputs the GPU saw.
        let f = |x: f64| x;
        let (ri, rj) = (back(c.ri), back(c.rj));
        let (radius_i, radius_j, mi, mj) = (f(c.a[0]), f(c.a[1]), f(c.a[2]), f(c.a[3]));
        let (kn, kt, gamma_n, gamma_t) = (f(c.b[0]), f(c.b[1]), f(c.b[2]), f(c.b[3]));
        let (mu, dt, kappa, theta) = (f(c.c[0]), f(c.c[1]), f(c.c[2]), f(c.c[3]));
        let (vb, lambda_c, eta, delta0) = (f(c.d[0]), f(c.d[1]), f(c.d[2]), f(c.d[3]));
        let kin = laws::pair_kinematics(ri, rj, back(c.vi), back(c.vj), back(c.wi), back(c.wj), radius_i, radius_j);
        let meff = laws::effective_mass(mi, mj);
        let gn = laws::effective_damping(gamma_n, meff, dt, Viscous::Exponential);
        let fnc = laws::normal_contact_force(kn, gn, kin.delta, kin.vn, false);
        let gt = laws::effective_damping(gamma_t, 2.0 / 7.0 * meff, dt, Viscous::Exponential);
        let (ft, xi) = laws::tangential_force(back(c.xi), kin.ut, kin.n, dt, kt, gt, mu, fnc);
        let pr = laws::pair_radii(radius_i, radius_j);
        let d_rupt = laws::rupture_distance(theta, vb);
        let lambda = laws::capillary_lambda(lambda_c, pr.ratio, vb, pr.rh);
        let fc = laws::capillary_force(kappa, pr.rg, kin.delta, lambda, d_rupt);
        let lub = laws::lubrication_coefficient(pr.rg, eta, kin.delta, delta0);
        let dist = (rj - ri).length();
        let mut check = |name: &str, gpu: f64, cpu: f64, scale: f64| {
            let e = (gpu - cpu).abs() / scale;
            worst = worst.max(e);
            assert!(e <= tol, "{name}: gpu {gpu:e} cpu {cpu:e} (relative to {scale:e}: {e:e})");
        };
        check("delta", f(g.n[3]), kin.delta, dist);
        check("n", (back(g.n) - kin.n).length(), 0.0, 1.0);
        let uscale = back(c.vi).length()
            + back(c.vj).length()
            + (back(c.wi).length() + back(c.wj).length()) * (radius_i + radius_j);
        check("vn", f(g.ut[3]), kin.vn, uscale);
        check("ut", (back(g.ut) - kin.ut).length(), 0.0, uscale);
        check("m_eff", f(g.f[3]), meff, meff);
        check("damping (explicit)", f(g.e[0]), gamma_n, gamma_n.max(1e-30));
        check("damping (exponential)", f(g.e[1]), gn, gamma_n.max(1e-30));
        check("d_rupt", f(g.e[2]), d_rupt, d_rupt);
        check("lambda", f(g.e[3]), lambda, lambda);
        check("bond volume (1, 1)", f(g.f[1]), laws::bond_volume(vb / 2.0, 1, vb / 2.0, 1), vb);
        check("bond volume (2, 2)", f(g.f[2]), laws::bond_volume(vb, 2, vb, 2), vb);
        // c_lub ~ 1/(delta + delta0): the gap's rounding (a few eps of the centre
        // distance) is amplified by dist/(delta + delta0) near contact.
        let amplification = 4.0 * eps * dist / (kin.delta.max(0.0) + delta0);
        check("lubrication", f(g.f[0]), lub, lub * (1.0 + amplification / tol));

        // Forces relative to the largest force of the case, and never finer than what the
        // gap can resolve: a spring force is known to kn * (a few eps of the centre
        // distance), so the bound is tol of the largest force or that.
        let gap_force = kn * 4.0 * eps * dist / tol;
        let fscale = fnc.abs().max(kappa * pr.rg).max(ft.length()).max(gap_force);

        // Skip the capillary force within rounding of rupture (branch may differ).
        if (kin.delta - d_rupt).abs() > tol * dist {
            check("capillary", f(g.xi[3]), fc, fscale);
        }
        check("normal contact", f(g.ft[3]), fnc, fscale);
        // The tangential law switches branch at the Coulomb limit: skip cases within
        // rounding of the switch, where either answer is right.
        let trial = (-kt * xi - gt * kin.ut).length();
        let limit = mu * fnc.max(0.0);
        // The slip clip (docs/model.md 3): cases where the reset alone would stretch the spring
        // past the Coulomb limit, so the probe holds the WGSL clip to the Rust one.
        let s = back(c.xi) + kin.ut * dt;
        let trial_now = -kt * (s - s.dot(kin.n) * kin.n).normalize_or_zero() * s.length() - gt * kin.ut;
        let clips = trial_now.length() > limit && (ft + gt * kin.ut).length() > limit * (1.0 + 1e-3);
        if kin.delta < 0.0 && (trial - limit).abs() > 10.0 * tol * limit.max(1e-30) {
            clipped += clips as usize;
            check("tangential force", (back(g.ft) - ft).length(), 0.0, fscale);
            check(
                "tangential spring",
                (back(g.xi) - xi).length(),
                0.0,
                back(c.xi).length() + kin.ut.length() * dt + fscale / kt,
            );
            compared += 1;
        }
        pairs_compared += pair_law_agrees(
            c,
            g,
            &kin,
            tol,
            eps,
            &mut worst,
            &mut pair_tangential,
            &mut pair_slipping,
            &mut damping_bounded,
        ) as usize;
    }
    println!(
        "combined pair law (pair_force) compared in {pairs_compared} of {} cases, its tangential force in {pair_tangential} ({pair_slipping} slipping)",
        cases.len()
    );
    assert!(pairs_compared > 2000, "only {pairs_compared} cases compare the combined law");
    println!("split damping update: its tangential impulse held at the Coulomb bound in {damping_bounded}");
    // The bound binds where spring and dashpot together pass the limit: about 2 % of the
    // random cases; 50 of 4096 still tries every branch of `coulomb_share`.
    assert!(damping_bounded > 50, "only {damping_bounded} cases exercise the damping's Coulomb bound");
    assert!(
        pair_tangential > 1000 && pair_slipping > 200,
        "too few tangential cases ({pair_tangential}, {pair_slipping} slipping)"
    );
    println!(
        "{} cases on {} ({}): worst relative difference {worst:.2e} (bound {tol:e}); tangential compared in {compared}, the slip clip acting in {clipped} of those",
        cases.len(),
        ctx.adapter.name,
        if f64 { "f64" } else { "f32" }
    );
    assert!(compared > 500);
    assert!(clipped > 100, "only {clipped} cases exercise the slip clip");
}

/// The combined law (`laws::pair_force` against laws.wgsl's `pair_force`) on one case:
/// dashpot and lubrication under either treatment, the capillary force, the Coulomb
/// limit. Returns whether the case was compared: cases within rounding of a branch (the
/// contact at delta = 0, rupture, the Coulomb switch) are skipped, as either side is right.
#[allow(clippy::too_many_arguments)]
fn pair_law_agrees(
    c: &ProbeCase,
    g: &ProbeResult,
    kin: &laws::PairKinematics,
    tol: f64,
    eps: f64,
    worst: &mut f64,
    tangential: &mut usize,
    slipping: &mut usize,
    bounded: &mut usize,
) -> bool {
    let viscous = [Viscous::Exponential, Viscous::Explicit, Viscous::Split][c.flags[1] as usize];
    let bonded = c.flags[0] != 0.0;
    let (kn, kt, gamma_n, gamma_t) = (c.b[0], c.b[1], c.b[2], c.b[3]);
    let (dt, eta, delta0) = (c.c[1], c.d[2], c.d[3]);
    let law = LawParams {
        kn,
        kt,
        gamma_n,
        gamma_t,
        friction: c.c[0],
        clamp_normal: c.flags[2] != 0.0,
        kappa: c.c[2],
        theta: c.c[3],
        viscosity: eta,
        delta0,
        lambda_c: c.d[1],
        dt,
        viscous,
        damping_sweeps: 1,
        gravity: DVec3::ZERO,
        ..LawParams::new(&Default::default(), &Default::default(), 1.0, dt, viscous, DVec3::ZERO)
    };
    let pr = laws::pair_radii(c.a[0], c.a[1]);
    let pc = laws::pair_constants(&law, (c.a[2], c.a[3]), (c.a[0], c.a[1]));
    let vb = c.d[0];
    let bridge = Bridge {
        d_rupt: laws::rupture_distance(law.theta, vb),
        lambda: laws::capillary_lambda(law.lambda_c, pr.ratio, vb, pr.rh),
    };
    let pf = laws::pair_force(&law, kin, &pc, bonded.then_some(bridge), history(back(c.xi)), DVec3::ZERO);
    let dist = (back(c.rj) - back(c.ri)).length();
    if kin.delta.abs() <= 10.0 * tol * dist || (bonded && (kin.delta - bridge.d_rupt).abs() <= 10.0 * tol * dist) {
        return false;
    }
    let c_lub = if bonded { laws::lubrication_coefficient(pr.rg, eta, kin.delta, delta0) } else { 0.0 };
    let lub_scale = 4.0 * eps * dist / (kin.delta.max(0.0) + delta0) / tol;
    let gap_force = kn * 4.0 * eps * dist / tol;
    let fscale = pf.f_normal.abs().max(law.kappa * pr.rg).max(pf.ft.length()).max(gap_force)
        + c_lub * kin.vn.abs() * (1.0 + lub_scale);
    let mut check = |name: &str, gpu: f64, cpu: f64, scale: f64| {
        let e = (gpu - cpu).abs() / scale;
        *worst = worst.max(e);
        assert!(e <= tol, "pair_force {name}: gpu {gpu:e} cpu {cpu:e} (relative to {scale:e}: {e:e}) in {c:?}");
    };
    check("contact", g.h[3], pf.contact as u8 as f64, 1.0);
    check("normal force", g.g[3], pf.f_normal, fscale);
    if pf.contact && !coulomb_switch_near(&law, kin, &pc, bonded.then_some(bridge), back(c.xi), tol) {
        check("tangential force", (back(g.g) - pf.ft).length(), 0.0, fscale);
        check("spring", (back(g.h) - pf.xi).length(), 0.0, back(c.xi).length() + kin.ut.length() * dt + fscale / kt);
        *tangential += 1;
        *slipping += (pf.xi != stuck_spring(&law, kin, &pc, back(c.xi))) as usize;
    }
    *bounded += damping_agrees(c, g, &law, kin, tol, 4.0 * eps * dist, &mut check) as usize;
    true
}

/// The split update (`laws::pair_damping` with `laws::split_mass` against laws.wgsl's) on
/// one case: the case's counts, its spring's force, half its dt. Impulses relative to the
/// largest momentum the update can take out of the pair, `m |u|`, or to the Coulomb
/// bound's terms (`mu (kn |delta| dt + |jn|)`, `kt |xi| dt`, the dashpot's impulse), whose
/// rounding the bound carries, and never finer than the gap resolves (`mu kn dt` times a
/// few eps of the centre distance, as for the forces); cases within rounding of the bound's
/// switches (spring and dashpot together at the limit, or the spring alone) are skipped,
/// as either side is right.
fn damping_agrees(
    c: &ProbeCase,
    g: &ProbeResult,
    law: &LawParams,
    kin: &laws::PairKinematics,
    tol: f64,
    gap: f64,
    check: &mut dyn FnMut(&str, f64, f64, f64),
) -> bool {
    let counts = c.flags[3] as u32;
    let m = laws::split_mass(counts % 8, 1.0 / c.a[2], counts / 8, 1.0 / c.a[3]);
    check("split mass", g.j[0], m, m);
    let (dt, spring) = (0.5 * law.dt, -law.kt * back(c.xi));
    let rg = laws::pair_radii(c.a[0], c.a[1]).rg;
    let pc = laws::pair_constants(law, (c.a[2], c.a[3]), (c.a[0], c.a[1]));
    let coefficients = laws::damping_coefficients(law, &pc, kin, c.flags[0] != 0.0);
    let imp = laws::pair_damping(law, dt, kin, m, coefficients, spring);
    let pscale = m * (kin.vn.abs() + kin.ut.length()) + law.kn * kin.delta.abs() * dt;
    check("damping normal impulse", g.i[3], imp.jn, pscale);
    let fel = law.kn * (-kin.delta) * dt;
    let c_lub =
        if c.flags[0] != 0.0 { laws::lubrication_coefficient(rg, law.viscosity, kin.delta, law.delta0) } else { 0.0 };
    let jn_dash = imp.jn * law.gamma_n / (law.gamma_n + c_lub);
    let unbounded = 2.0 / 7.0 * m * (-law.gamma_t * dt / (2.0 / 7.0 * m)).exp_m1() * kin.ut;
    let terms =
        law.friction * (fel.abs() + imp.jn.abs() + law.kn * gap * dt / tol) + spring.length() * dt + unbounded.length();
    let limit = law.friction * (fel + jn_dash).max(0.0);
    let near = |a: f64, b: f64| (a - b).abs() <= 10.0 * tol * terms;
    // Near a tangent of the Coulomb circle the share moves by far more than the limit: skip
    // where moving the limit by its rounding (10 tol of the terms) moves the impulse by more
    // than tol of the scale.
    let moved = |dl: f64| unbounded * laws::coulomb_share(spring * dt, unbounded, (limit + dl).max(0.0));
    let steep = (moved(10.0 * tol * terms) - moved(-10.0 * tol * terms)).length() > tol * pscale.max(terms);
    let compared = kin.delta < 0.0
        && !steep
        && !near((spring * dt + unbounded).length(), limit)
        && !near((spring * dt).length(), limit);
    if compared {
        check("damping tangential impulse", (back(g.i) - imp.jt).length(), 0.0, pscale.max(terms));
    }
    compared && imp.jt.length() < unbounded.length()
}

/// The spring of the combined law's contact if it sticks (no Coulomb limit: an unbounded
/// friction coefficient), the same arithmetic as `tangential_force`'s.
fn stuck_spring(law: &LawParams, kin: &laws::PairKinematics, pc: &PairConstants, xi: DVec3) -> DVec3 {
    laws::tangential_force(xi, kin.ut, kin.n, law.dt, law.kt, pc.gt, f64::MAX, 1.0).1
}

/// Whether the contact is within rounding of the Coulomb switch, where the GPU may take the
/// other branch and either answer is right: the branch (slipping when the new spring is not
/// the stuck one) changes when the friction coefficient moves by 10 tol, ten times the
/// relative rounding the f32 kernels put on the limit and the trial force.
fn coulomb_switch_near(
    law: &LawParams,
    kin: &laws::PairKinematics,
    pc: &PairConstants,
    bridge: Option<Bridge>,
    xi: DVec3,
    tol: f64,
) -> bool {
    let stuck = stuck_spring(law, kin, pc, xi);
    let slips = |scale: f64| {
        let law = LawParams { friction: law.friction * scale, ..law.clone() };
        laws::pair_force(&law, kin, pc, bridge, history(xi), DVec3::ZERO).xi != stuck
    };
    let nominal = slips(1.0);
    slips(1.0 - 10.0 * tol) != nominal || slips(1.0 + 10.0 * tol) != nominal
}

/// The facet search (drum.wgsl's `near_mantle`, `nearest_facet`, `facet_gap`, walked as
/// the kernel walks them, against `Drum::contacts`): spheres near
/// the mantle, its edges and the end planes of a 48-facet drum at random phases, in f32
/// and f64. The gaps and normals agree to the rounding of the coordinates (a few eps of
/// the drum's radius: tolerance 1e-5 in f32, 1e-13 in f64 as for the laws); cases with a
/// gap within that rounding of 0 are skipped, as the wall may or may not count.
#[test]
fn wgsl_facet_search_equals_drum_contacts() {
    for (ctx, f64, tol) in [(gpu_context(), false, 1e-5), (gpu_context_f64(), true, 1e-13)] {
        let r = |x: f64| if f64 { x } else { x as f32 as f64 };
        let drum = Drum::new(r(0.05), r(0.01), 48, 1.0);
        let mut rng = Rng(7);
        let cases: Vec<DrumCase> = (0..4096)
            .map(|_| {
                let radius = r(rng.range(0.5e-3, 2e-3));
                let rho = rng.range(drum.apothem - 2.0 * radius, drum.apothem);
                let psi = rng.range(0.0, 2.0 * std::f64::consts::PI);
                let y = rng.range(-0.5 * drum.length, 0.5 * drum.length);
                let phase = r(rng.range(0.0, 2.0 * std::f64::consts::PI));
                DrumCase {
                    x: [r(rho * psi.cos()), r(y), r(-rho * psi.sin()), radius],
                    shape: [r(drum.apothem), r(drum.half_chord), r(0.5 * drum.length), r(drum.facet_angle)],
                    phase: [phase, r(phase.cos()), r(phase.sin()), 0.0],
                }
            })
            .collect();
        let out = probe_drum(&ctx, &cases, 48, f64).unwrap();
        let scale = 0.5 * drum.diameter;
        let (mut compared, mut walls) = (0, 0);
        for (c, g) in cases.iter().zip(&out) {
            let pose = drum.pose(c.phase[0]);
            let mut w = [wetdem::model::drum::WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
            let m = drum.contacts(back(c.x), c.x[3], &pose, &mut w);
            if w[..m].iter().any(|w| w.delta.abs() < 10.0 * tol * scale) {
                continue;
            }
            let found = g.wall.iter().filter(|&&x| x >= 0.0).count();
            assert_eq!(found, m, "walls found: gpu {:?}, cpu {:?} at {c:?}", g.wall, &w[..m]);
            for (q, w) in w[..m].iter().enumerate() {
                assert_eq!(g.wall[q], w.wall as f64, "wall {q} at {c:?}");
                let e = (g.n[q][3] - w.delta).abs() / scale;
                assert!(e <= tol, "gap of wall {}: gpu {:e} cpu {:e} ({e:e})", w.wall, g.n[q][3], w.delta);
                assert!((back(g.n[q]) - w.n).length() <= tol * 10.0, "normal of wall {}", w.wall);
            }
            compared += 1;
            walls += m;
        }
        println!(
            "facet search ({}): {compared} of {} cases compared, {walls} walls",
            if f64 { "f64" } else { "f32" },
            cases.len()
        );
        assert!(compared > 3500 && walls > 3000, "too few cases compared ({compared}, {walls} walls)");
    }
}

/// A contact history of spring `xi` and no rolling torque.
fn history(xi: DVec3) -> laws::History {
    laws::History { xi, roll: DVec3::ZERO }
}
