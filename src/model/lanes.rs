//! `laws::pair_kinematics` and `laws::pair_force` for four dry pairs at once
//! (`wide::f64x4`: two SSE2 or one AVX register a quantity), for the CPU engine's
//! contacts. A contact's law is one serial chain of square roots and divisions (the
//! ceiling, BENCHMARKS.md); four chains side by side fill the pipeline that one leaves
//! idle. The operations are `laws`'s, in the same order, and both branches of each
//! test are computed and selected per lane, so every lane gives `laws`'s bits
//! (tests/lanes_law.rs holds them equal); IEEE addition, multiplication, division and
//! square root are correctly rounded in SIMD registers as in scalar ones.

use crate::model::laws::LawParams;
use glam::DVec3;
use wide::f64x4;

#[derive(Clone, Copy)]
pub struct V4 {
    pub x: f64x4,
    pub y: f64x4,
    pub z: f64x4,
}

impl V4 {
    #[inline(always)]
    /// Lane l from `f(l)`.
    pub fn gather(f: impl Fn(usize) -> DVec3) -> V4 {
        let (a, b, c, d) = (f(0), f(1), f(2), f(3));
        V4 {
            x: f64x4::from_array([a.x, b.x, c.x, d.x]),
            y: f64x4::from_array([a.y, b.y, c.y, d.y]),
            z: f64x4::from_array([a.z, b.z, c.z, d.z]),
        }
    }
    #[inline(always)]
    /// Lane l.
    pub fn lane(&self, l: usize) -> DVec3 {
        DVec3::new(self.x.to_array()[l], self.y.to_array()[l], self.z.to_array()[l])
    }
    #[inline(always)]
    fn add(self, o: V4) -> V4 {
        V4 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    #[inline(always)]
    fn sub(self, o: V4) -> V4 {
        V4 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    #[inline(always)]
    fn scale(self, s: f64x4) -> V4 {
        V4 { x: s * self.x, y: s * self.y, z: s * self.z }
    }
    #[inline(always)]
    fn div(self, s: f64x4) -> V4 {
        V4 { x: self.x / s, y: self.y / s, z: self.z / s }
    }
    #[inline(always)]
    fn dot(self, o: V4) -> f64x4 {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    #[inline(always)]
    fn cross(self, r: V4) -> V4 {
        V4 { x: self.y * r.z - r.y * self.z, y: self.z * r.x - r.z * self.x, z: self.x * r.y - r.x * self.y }
    }
    #[inline(always)]
    fn select(m: f64x4, a: V4, b: V4) -> V4 {
        V4 { x: m.select(a.x, b.x), y: m.select(a.y, b.y), z: m.select(a.z, b.z) }
    }
}

/// One pair a lane: positions, velocities, spins, radii of i and j, the spring, the
/// applied dashpots (`PairConstants::gn`, `gt`).
pub struct LaneIn {
    pub pi: V4,
    pub pj: V4,
    pub vi: V4,
    pub vj: V4,
    pub wi: V4,
    pub wj: V4,
    pub ri: f64x4,
    pub rj: f64x4,
    pub xi: V4,
    pub gn: f64x4,
    pub gt: f64x4,
}

/// One dry pair's inputs, as `laws::pair_kinematics` and `laws::pair_force` take them:
/// positions, velocities, spins and radii of i and j, the spring, the applied dashpots.
#[derive(Debug, Clone, Copy)]
pub struct LanePair {
    pub p: [DVec3; 2],
    pub v: [DVec3; 2],
    pub w: [DVec3; 2],
    pub r: [f64; 2],
    pub xi: DVec3,
    pub gn: f64,
    pub gt: f64,
}

impl LaneIn {
    /// Four pairs, one a lane.
    #[inline(always)]
    pub fn of(ps: [LanePair; 4]) -> LaneIn {
        #[inline(always)]
        fn s(ps: &[LanePair; 4], f: impl Fn(&LanePair) -> f64) -> f64x4 {
            f64x4::from_array([f(&ps[0]), f(&ps[1]), f(&ps[2]), f(&ps[3])])
        }
        LaneIn {
            pi: V4::gather(|l| ps[l].p[0]),
            pj: V4::gather(|l| ps[l].p[1]),
            vi: V4::gather(|l| ps[l].v[0]),
            vj: V4::gather(|l| ps[l].v[1]),
            wi: V4::gather(|l| ps[l].w[0]),
            wj: V4::gather(|l| ps[l].w[1]),
            ri: s(&ps, |p| p.r[0]),
            rj: s(&ps, |p| p.r[1]),
            xi: V4::gather(|l| ps[l].xi),
            gn: s(&ps, |p| p.gn),
            gt: s(&ps, |p| p.gt),
        }
    }
}

/// Per lane: the unit normal and gap (`laws::pair_geometry`), the force on i and
/// `n x Ft` (the engine's slot output), the new spring.
pub struct LaneOut {
    pub n: V4,
    pub delta: f64x4,
    pub f: V4,
    pub tq: V4,
    pub xi: V4,
}

/// The law of four overlapping dry pairs (`delta < 0` in every lane: a lane that is not
/// must be taken by `laws`, which returns no contact there) with `prm.kt > 0` (the
/// slip's spring divides by it).
#[inline(always)]
pub fn dry_contact(prm: &LawParams, a: &LaneIn) -> LaneOut {
    let (kn, kt, mu, dt, clamp) = (prm.kn, prm.kt, prm.friction, prm.dt, prm.clamp_normal);
    let zero = f64x4::splat(0.0);
    // pair_geometry
    let d = a.pj.sub(a.pi);
    let dist = d.dot(d).sqrt();
    let n = d.div(dist);
    let delta = (dist - a.ri) - a.rj;
    // pair_motion
    let rin = n.scale(a.ri);
    let rjn = n.scale(-a.rj);
    let u = a.vi.add(a.wi.cross(rin)).sub(a.vj.add(a.wj.cross(rjn)));
    let vn = u.dot(n);
    let ut = u.sub(n.scale(vn));
    // normal_contact_force
    let mut fnc = f64x4::splat(kn) * (-delta) + a.gn * vn;
    if clamp {
        fnc = fnc.simd_lt(zero).select(zero, fnc);
    }
    // tangential_force
    let mut s = a.xi.add(ut.scale(f64x4::splat(dt)));
    let len = s.dot(s).sqrt();
    s = s.sub(n.scale(s.dot(n)));
    let len_new = s.dot(s).sqrt();
    s = V4::select(len_new.simd_gt(zero), s.scale(len / len_new), s);
    let gut = ut.scale(a.gt);
    let trial = s.scale(f64x4::splat(-kt)).sub(gut);
    let limit = f64x4::splat(mu) * fnc.simd_lt(zero).select(zero, fnc);
    let t2 = trial.dot(trial);
    let slip = t2.simd_gt(limit * limit);
    let ft_slip = trial.scale(limit / t2.sqrt());
    let mut s_slip = ft_slip.add(gut);
    s_slip = V4 { x: -s_slip.x, y: -s_slip.y, z: -s_slip.z }.div(f64x4::splat(kt));
    let cap = limit / f64x4::splat(kt);
    let l2 = s_slip.dot(s_slip);
    s_slip = V4::select(l2.simd_gt(cap * cap), s_slip.scale(cap / l2.sqrt()), s_slip);
    let ft = V4::select(slip, ft_slip, trial);
    let xi = V4::select(slip, s_slip, s);
    // pair_force (no bridge) and the slot's output
    let f_normal = zero + fnc;
    let f = n.scale(-f_normal).add(ft);
    let tq = n.cross(ft);
    LaneOut { n, delta, f, tq, xi }
}
