//! The CPU engine's four-lane dry contacts (`model::lanes`, which run `laws::contact` over
//! the lane types) against the scalar law (`laws::pair_force` over f64), bit for bit, for
//! every contact model: the linear law (sticking, slipping, slipping with the spring
//! clipped, a zero spring, the normal clamp) under each viscous treatment, Hertz-Mindlin
//! with the restitution's damping, and each with the rolling torque. The same operations
//! in the same order must give the same IEEE results lane by lane in every branch, so no
//! tolerance is allowed. Both lane types: SSE2 (`wide::f64x4`) and, where this processor
//! has AVX, `Avx`.

mod common;

use common::{params, Rng};
use glam::DVec3;
use wetdem::model::lanes::{avx_detected, dry_contact, dry_contact_in_avx, lane, Lane, LaneIn, LaneOut, LanePair};
use wetdem::model::laws::{self, LawParams, NormalModel, RollingModel, TangentialModel, Viscous};

fn unit(g: &mut Rng) -> DVec3 {
    loop {
        let d = DVec3::new(g.range(-1.0, 1.0), g.range(-1.0, 1.0), g.range(-1.0, 1.0));
        if d.length_squared() > 0.01 && d.length_squared() <= 1.0 {
            return d.normalize();
        }
    }
}

/// A contact model to test: its parameters, and its normal force scale per unit overlap
/// at this size (to size the springs).
fn model(viscous: Viscous, clamp: bool, hertz: bool, rolling: bool) -> LawParams {
    let mut prm = params(1e-7);
    (prm.kn, prm.kt, prm.friction, prm.viscous, prm.clamp_normal) = (100.0, 80.0, 0.5, viscous, clamp);
    if hertz {
        // A stiff powder's E and nu at 10 um: kn = 4/3 E* sqrt(R* ov) ~ 1e2-1e3 N/m here.
        (prm.normal, prm.tangential, prm.damping) =
            (NormalModel::Hertz, TangentialModel::Mindlin, laws::DampingModel::Restitution);
        prm.e_star = laws::normal::effective_modulus(5e6, 0.3);
        prm.g_star = laws::tangential::effective_shear_modulus(5e6, 0.3);
        prm.beta = laws::damping::restitution_factor(0.4);
    }
    if rolling {
        (prm.rolling, prm.rolling_friction) = (RollingModel::Epsd, 0.3);
    }
    prm
}

/// Case `kind`: 0 sticking, 1 slipping (spring ten times what the limit holds), 2 a
/// dashpot-dominated slip (the clip), 3 a zero spring without tangential motion.
fn pair(g: &mut Rng, prm: &LawParams, kind: u32) -> LanePair {
    let r = [g.range(5e-6, 1.5e-5), g.range(5e-6, 1.5e-5)];
    let n = unit(g);
    let overlap = g.range(1e-4, 2e-2) * r[0].min(r[1]);
    let p0 = DVec3::new(g.range(-1e-3, 1e-3), g.range(-1e-3, 1e-3), g.range(-1e-3, 1e-3));
    let p1 = p0 + n * (r[0] + r[1] - overlap);
    let speed = g.range(0.0, 0.5);
    let (mut v, mut w) = ([unit(g) * speed, unit(g) * g.range(0.0, 0.5)], [unit(g) * 1e3, unit(g) * 2e3]);
    let mass = |r: f64| laws::sphere_mass(3500.0, r);
    let mut c = laws::pair_constants(prm, (mass(r[0]), mass(r[1])), (r[0], r[1]));
    let fn_scale = 100.0 * overlap; // kn (Table 1: 100 N/m) times the overlap
    let mut xi = unit(g) * g.range(0.0, 0.05) * 0.5 * fn_scale / 80.0;
    let mut roll = unit(g) * g.range(0.0, 2.0) * 0.3 * fn_scale * r[0];
    if prm.normal == NormalModel::Linear {
        (c.gn, c.gt) = (g.range(0.0, 5e-5), g.range(0.0, 5e-5));
    }
    match kind {
        1 => xi = unit(g) * 10.0 * fn_scale / 80.0,
        2 => {
            c.gt = 1e-2;
            v[0] += unit(g) * 5.0;
        }
        3 => {
            (xi, roll) = (DVec3::ZERO, DVec3::ZERO);
            v = [DVec3::ZERO; 2];
            w = [DVec3::ZERO; 2];
            c.gn = 0.0;
        }
        _ => {}
    }
    LanePair { p: [p0, p1], v, w, r, xi, roll, c }
}

#[test]
fn four_lanes_give_the_scalar_law_bit_for_bit() {
    let mut g = Rng(7);
    let mut variants = Vec::new();
    for rolling in [false, true] {
        for (viscous, clamp) in [(Viscous::Exponential, false), (Viscous::Split, false), (Viscous::Exponential, true)] {
            variants.push(model(viscous, clamp, false, rolling));
        }
        for viscous in [Viscous::Exponential, Viscous::Explicit, Viscous::Split] {
            variants.push(model(viscous, false, true, rolling));
        }
    }
    for prm in &variants {
        let (mut slips, mut clipped, mut clamped, mut rolled, mut cases) = (0, 0, 0, 0, 0);
        let what = format!(
            "{:?}/{:?}/{:?} {:?} clamp {}",
            prm.normal, prm.tangential, prm.rolling, prm.viscous, prm.clamp_normal
        );
        for batch in 0..2000 {
            let ps: [LanePair; 4] = std::array::from_fn(|l| pair(&mut g, prm, ((batch + l) % 4) as u32));
            let mut outs = vec![lanes_of(dry_contact::<wide::f64x4>(prm, &LaneIn::of(prm, ps)))];
            outs.extend(dry_contact_in_avx(prm, ps).map(lanes_of));
            for o in &outs {
                check_lanes(prm, &ps, o, &format!("{what}, batch {batch}"));
            }
            for p in ps.iter() {
                let (kin, pf) = scalar(prm, p);
                // Which branch the scalar law took: at the Coulomb limit, and clipped below
                // the slip reset's length.
                let limit = prm.friction * pf.f_normal.max(0.0);
                if (pf.ft.length() - limit).abs() <= 1e-9 * limit {
                    slips += 1;
                    let kt = laws::tangential::stiffness(prm, &p.c, (-kin.delta).sqrt());
                    let gt = laws::tangential::applied_damping(prm, &p.c, (-kin.delta).sqrt());
                    if (kt * pf.xi.length() - limit).abs() <= 1e-9 * limit
                        && (pf.ft + gt * kin.ut).length() > limit * (1.0 + 1e-9)
                    {
                        clipped += 1;
                    }
                }
                // The clamp's branch: a dashpot pull that the clamp cancels.
                let kn = laws::normal::stiffness(prm, &p.c, (-kin.delta).sqrt());
                clamped +=
                    (prm.clamp_normal && laws::normal_contact_force(kn, p.c.gn, kin.delta, kin.vn, false) < 0.0) as u32;
                // The rolling torque at its cap.
                rolled += (prm.rolls()
                    && (pf.roll.length() - prm.rolling_friction * p.c.reff * pf.f_normal.max(0.0)).abs()
                        <= 1e-9 * pf.roll.length()) as u32;
                cases += 1;
            }
        }
        // Every branch was exercised (a test that never slipped would prove nothing about it).
        println!("{what}: {slips} slips, {clipped} clipped, {clamped} clamped, {rolled} rolling at the cap of {cases}");
        assert!(slips > cases / 4, "{what}: {slips} slips of {cases}");
        if prm.normal == NormalModel::Linear && prm.viscous != Viscous::Split {
            assert!(clipped > cases / 8, "{what}: {clipped} clipped of {cases}");
        }
        if prm.clamp_normal {
            assert!(clamped > 100, "{what}: {clamped} clamped normal forces of {cases}");
        }
        if prm.rolls() {
            assert!(rolled > cases / 8 && rolled < cases, "{what}: {rolled} rolling torques at the cap of {cases}");
        }
    }
    println!("lane types checked: SSE2{}", if avx_detected() { " and AVX" } else { " (this processor has no AVX)" });
}

/// A lane law's output as plain vectors: per lane the normal, gap, force, torque, spring,
/// rolling torque.
type Lanes = [(DVec3, f64, DVec3, DVec3, DVec3, DVec3); 4];

fn lanes_of<F: Lane>(o: LaneOut<F>) -> Lanes {
    std::array::from_fn(|l| {
        (lane(&o.n, l), o.delta.to_array()[l], lane(&o.f, l), lane(&o.tq, l), lane(&o.xi, l), lane(&o.roll, l))
    })
}

/// `laws`' kinematics and combined force for one dry pair.
fn scalar(prm: &LawParams, p: &LanePair) -> (laws::PairKinematics, laws::PairForce) {
    let kin = laws::pair_kinematics(p.p[0], p.p[1], p.v[0], p.v[1], p.w[0], p.w[1], p.r[0], p.r[1]);
    let h = laws::History { xi: p.xi, roll: p.roll };
    (kin, laws::pair_force(prm, &kin, &p.c, None, h, p.w[0] - p.w[1]))
}

/// Every lane of `o` against the scalar law, bit for bit.
fn check_lanes(prm: &LawParams, ps: &[LanePair; 4], o: &Lanes, what: &str) {
    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
    for (l, p) in ps.iter().enumerate() {
        let (kin, pf) = scalar(prm, p);
        assert!(pf.contact && kin.delta < 0.0);
        let (n, delta, f, tq, xi, roll) = o[l];
        let what = format!("{what} lane {l}");
        assert_eq!(bits(n), bits(kin.n), "n: {what}");
        assert_eq!(delta.to_bits(), kin.delta.to_bits(), "delta: {what}");
        assert_eq!(bits(f), bits(-pf.f_normal * kin.n + pf.ft), "force: {what}");
        assert_eq!(bits(tq), bits(kin.n.cross(pf.ft)), "torque: {what}");
        assert_eq!(bits(xi), bits(pf.xi), "spring: {what}");
        assert_eq!(bits(roll), bits(pf.roll), "rolling torque: {what}");
    }
}
