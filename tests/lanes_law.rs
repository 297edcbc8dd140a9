//! The CPU engine's four-lane dry contact law (`model::lanes`) against `model::laws`, bit
//! for bit: the same operations in the same order must give the same IEEE results, lane
//! by lane, in every branch (sticking, slipping, slipping with the spring clipped, a
//! zero spring, the normal clamp), so no tolerance is allowed. Both lane types: SSE2
//! (`wide::f64x4`) and, where this processor has AVX, `Avx`.

mod common;

use common::{params, Rng};
use glam::DVec3;
use wetdem::model::lanes::{avx_detected, dry_contact, dry_contact_in_avx, Lane, LaneIn, LaneOut, LanePair};
use wetdem::model::laws::{self, PairConstants, Viscous};

fn unit(g: &mut Rng) -> DVec3 {
    loop {
        let d = DVec3::new(g.range(-1.0, 1.0), g.range(-1.0, 1.0), g.range(-1.0, 1.0));
        if d.length_squared() > 0.01 && d.length_squared() <= 1.0 {
            return d.normalize();
        }
    }
}

/// Case `kind`: 0 sticking, 1 slipping (spring ten times what the limit holds), 2 a
/// dashpot-dominated slip (the clip), 3 a zero spring without tangential motion.
fn pair(g: &mut Rng, kind: u32) -> LanePair {
    let r = [g.range(5e-6, 1.5e-5), g.range(5e-6, 1.5e-5)];
    let n = unit(g);
    let overlap = g.range(1e-4, 2e-2) * r[0].min(r[1]);
    let p0 = DVec3::new(g.range(-1e-3, 1e-3), g.range(-1e-3, 1e-3), g.range(-1e-3, 1e-3));
    let p1 = p0 + n * (r[0] + r[1] - overlap);
    let speed = g.range(0.0, 0.5);
    let (mut v, mut w) = ([unit(g) * speed, unit(g) * g.range(0.0, 0.5)], [unit(g) * 1e3, unit(g) * 2e3]);
    let fn_scale = 100.0 * overlap; // kn (Table 1: 100 N/m) times the overlap
    let mut xi = unit(g) * g.range(0.0, 0.05) * 0.5 * fn_scale / 80.0;
    let (mut gn, mut gt) = (g.range(0.0, 5e-5), g.range(0.0, 5e-5));
    match kind {
        1 => xi = unit(g) * 10.0 * fn_scale / 80.0,
        2 => {
            gt = 1e-2;
            v[0] += unit(g) * 5.0;
        }
        3 => {
            xi = DVec3::ZERO;
            v = [DVec3::ZERO; 2];
            w = [DVec3::ZERO; 2];
            gn = 0.0;
        }
        _ => {}
    }
    LanePair { p: [p0, p1], v, w, r, xi, gn, gt }
}

#[test]
fn four_lanes_give_the_scalar_law_bit_for_bit() {
    let mut g = Rng(7);
    let (mut slips, mut clipped, mut clamped, mut cases) = (0, 0, 0, 0);
    for (viscous, clamp) in [(Viscous::Exponential, false), (Viscous::Split, false), (Viscous::Exponential, true)] {
        let mut prm = params(1e-7);
        prm.kn = 100.0;
        prm.kt = 80.0;
        prm.friction = 0.5;
        prm.viscous = viscous;
        prm.clamp_normal = clamp;
        for batch in 0..2000 {
            let ps: [LanePair; 4] = std::array::from_fn(|l| pair(&mut g, ((batch + l) % 4) as u32));
            let mut outs = vec![lanes_of(dry_contact::<wide::f64x4>(&prm, &LaneIn::of(ps)))];
            outs.extend(dry_contact_in_avx(&prm, ps).map(lanes_of));
            for o in &outs {
                check_lanes(&prm, &ps, o, &format!("{viscous:?} clamp {clamp}, batch {batch}"));
            }
            for p in ps.iter() {
                let (kin, pf) = scalar(&prm, p);
                // Which branch the scalar law took: at the Coulomb limit, and clipped below
                // the slip reset's length.
                let limit = prm.friction * pf.f_normal.max(0.0);
                if (pf.ft.length() - limit).abs() <= 1e-9 * limit {
                    slips += 1;
                    if (prm.kt * pf.xi.length() - limit).abs() <= 1e-9 * limit
                        && (pf.ft + p.gt * kin.ut).length() > limit * (1.0 + 1e-9)
                    {
                        clipped += 1;
                    }
                }
                // The clamp's branch: a dashpot pull that the clamp cancels.
                clamped += (clamp && laws::normal_contact_force(prm.kn, p.gn, kin.delta, kin.vn, false) < 0.0) as u32;
                cases += 1;
            }
        }
    }
    // Every branch was exercised (a test that never slipped would prove nothing about it).
    assert!(slips > cases / 4 && clipped > cases / 8, "{slips} slips, {clipped} clipped of {cases}");
    assert!(clamped > 100, "{clamped} clamped normal forces of {cases}");
    println!("lane types checked: SSE2{}", if avx_detected() { " and AVX" } else { " (this processor has no AVX)" });
}

/// A lane law's output as plain vectors: per lane the normal, gap, force, torque, spring.
type Lanes = [(DVec3, f64, DVec3, DVec3, DVec3); 4];

fn lanes_of<F: Lane>(o: LaneOut<F>) -> Lanes {
    std::array::from_fn(|l| (o.n.lane(l), o.delta.to_array()[l], o.f.lane(l), o.tq.lane(l), o.xi.lane(l)))
}

/// `laws`' kinematics and combined force for one dry pair.
fn scalar(prm: &laws::LawParams, p: &LanePair) -> (laws::PairKinematics, laws::PairForce) {
    let kin = laws::pair_kinematics(p.p[0], p.p[1], p.v[0], p.v[1], p.w[0], p.w[1], p.r[0], p.r[1]);
    let c = PairConstants { meff: 1.0, gn: p.gn, gt: p.gt, rg: 1.0 };
    (kin, laws::pair_force(prm, &kin, &c, None, p.xi))
}

/// Every lane of `o` against the scalar law, bit for bit.
fn check_lanes(prm: &laws::LawParams, ps: &[LanePair; 4], o: &Lanes, what: &str) {
    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
    for (l, p) in ps.iter().enumerate() {
        let (kin, pf) = scalar(prm, p);
        assert!(pf.contact && kin.delta < 0.0);
        let (n, delta, f, tq, xi) = o[l];
        let what = format!("{what} lane {l}");
        assert_eq!(bits(n), bits(kin.n), "n: {what}");
        assert_eq!(delta.to_bits(), kin.delta.to_bits(), "delta: {what}");
        assert_eq!(bits(f), bits(-pf.f_normal * kin.n + pf.ft), "force: {what}");
        assert_eq!(bits(tq), bits(kin.n.cross(pf.ft)), "torque: {what}");
        assert_eq!(bits(xi), bits(pf.xi), "spring: {what}");
    }
}
