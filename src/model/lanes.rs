//! `laws::pair_kinematics` and `laws::pair_force` for four dry pairs at once, for the
//! CPU engine's contacts. A contact's law is one serial chain of square roots and
//! divisions (the ceiling, BENCHMARKS.md); four chains side by side fill the pipeline
//! that one leaves idle. The operations are `laws`'s, in the same order, and both
//! branches of each test are computed and selected per lane, so every lane gives
//! `laws`'s bits (tests/lanes_law.rs holds them equal); IEEE addition, multiplication,
//! division and square root are correctly rounded in SIMD registers as in scalar ones.
//!
//! The law is written once over `Lane`, four f64s: `wide::f64x4` (two SSE2 registers on
//! the baseline x86-64 build) and, on x86-64 processors with AVX, `Avx` (one 256-bit
//! register), compiled where the caller enables AVX (the engine's `pair_lanes_avx`,
//! `dry_contact_in_avx`); the engine picks it at run time (`avx_detected`). No fused
//! multiply-add is enabled, so both give the same bits.

use crate::model::laws::LawParams;
use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};
use wide::f64x4;

/// Four f64 lanes; a comparison gives a mask (all bits set where true) that `select` reads.
pub trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    fn splat(x: f64) -> Self;
    fn from_array(a: [f64; 4]) -> Self;
    fn to_array(self) -> [f64; 4];
    fn sqrt(self) -> Self;
    fn lt(self, o: Self) -> Self;
    fn gt(self, o: Self) -> Self;
    /// `a` where `m` is set, else `b`.
    fn select(m: Self, a: Self, b: Self) -> Self;
}

impl Lane for f64x4 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        f64x4::splat(x)
    }
    #[inline(always)]
    fn from_array(a: [f64; 4]) -> Self {
        f64x4::from_array(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        f64x4::to_array(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64x4::sqrt(self)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        self.simd_lt(o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        self.simd_gt(o)
    }
    #[inline(always)]
    fn select(m: Self, a: Self, b: Self) -> Self {
        m.select(a, b)
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::Avx;
#[cfg(target_arch = "x86_64")]
pub use avx::{avx_detected, dry_contact_in_avx};

#[cfg(not(target_arch = "x86_64"))]
/// Never on this architecture.
pub fn avx_detected() -> bool {
    false
}

#[cfg(not(target_arch = "x86_64"))]
/// No AVX on this architecture.
pub fn dry_contact_in_avx(_: &LawParams, _: [LanePair; 4]) -> Option<LaneOut<f64x4>> {
    None
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::*;
    use std::arch::x86_64::*;

    /// Four lanes in one AVX register. Its operations are AVX intrinsics, inlined where
    /// the caller enables AVX (`dry_contact_in_avx`, the engine's `pair_lanes_avx`); the
    /// crate makes one only where `avx_detected()` (so the type is not public).
    #[derive(Clone, Copy)]
    pub struct Avx(__m256d);

    /// Whether this processor has AVX (checked once; `std` caches it).
    pub fn avx_detected() -> bool {
        std::is_x86_feature_detected!("avx")
    }

    macro_rules! binary {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx {
                type Output = Avx;
                #[inline(always)]
                fn $f(self, o: Avx) -> Avx {
                    // SAFETY: an `Avx` exists only where AVX was detected.
                    unsafe { Avx($intr(self.0, o.0)) }
                }
            }
        };
    }
    binary!(Add, add, _mm256_add_pd);
    binary!(Sub, sub, _mm256_sub_pd);
    binary!(Mul, mul, _mm256_mul_pd);
    binary!(Div, div, _mm256_div_pd);

    impl Neg for Avx {
        type Output = Avx;
        #[inline(always)]
        fn neg(self) -> Avx {
            // The sign bit flipped, as scalar negation does (not 0 - x).
            unsafe { Avx(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
    }

    impl Lane for Avx {
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { Avx(_mm256_set1_pd(x)) }
        }
        #[inline(always)]
        fn from_array(a: [f64; 4]) -> Self {
            unsafe { Avx(_mm256_loadu_pd(a.as_ptr())) }
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { Avx(_mm256_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            unsafe { Avx(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self {
            unsafe { Avx(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn select(m: Self, a: Self, b: Self) -> Self {
            unsafe { Avx(_mm256_blendv_pd(b.0, a.0, m.0)) }
        }
    }

    /// `dry_contact` of four pairs run in AVX registers where this processor has AVX (None
    /// elsewhere), handed back in `wide`'s lanes: to compare the two lane types.
    pub fn dry_contact_in_avx(prm: &LawParams, ps: [LanePair; 4]) -> Option<LaneOut<f64x4>> {
        #[target_feature(enable = "avx")]
        unsafe fn run(prm: &LawParams, ps: [LanePair; 4]) -> LaneOut<f64x4> {
            let o = dry_contact(prm, &LaneIn::<Avx>::of(ps));
            let w = |x: Avx| f64x4::from_array(x.to_array());
            let v = |v: V4<Avx>| V4 { x: w(v.x), y: w(v.y), z: w(v.z) };
            LaneOut { n: v(o.n), delta: w(o.delta), f: v(o.f), tq: v(o.tq), xi: v(o.xi) }
        }
        // SAFETY: AVX is there.
        avx_detected().then(|| unsafe { run(prm, ps) })
    }
}

#[derive(Clone, Copy)]
pub struct V4<F> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F: Lane> V4<F> {
    #[inline(always)]
    /// Lane l from `f(l)`.
    pub fn gather(f: impl Fn(usize) -> DVec3) -> V4<F> {
        let (a, b, c, d) = (f(0), f(1), f(2), f(3));
        V4 {
            x: F::from_array([a.x, b.x, c.x, d.x]),
            y: F::from_array([a.y, b.y, c.y, d.y]),
            z: F::from_array([a.z, b.z, c.z, d.z]),
        }
    }
    #[inline(always)]
    /// Lane l.
    pub fn lane(&self, l: usize) -> DVec3 {
        DVec3::new(self.x.to_array()[l], self.y.to_array()[l], self.z.to_array()[l])
    }
    #[inline(always)]
    fn add(self, o: V4<F>) -> V4<F> {
        V4 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    #[inline(always)]
    fn sub(self, o: V4<F>) -> V4<F> {
        V4 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    #[inline(always)]
    fn scale(self, s: F) -> V4<F> {
        V4 { x: s * self.x, y: s * self.y, z: s * self.z }
    }
    #[inline(always)]
    fn div(self, s: F) -> V4<F> {
        V4 { x: self.x / s, y: self.y / s, z: self.z / s }
    }
    #[inline(always)]
    fn dot(self, o: V4<F>) -> F {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    #[inline(always)]
    fn cross(self, r: V4<F>) -> V4<F> {
        V4 { x: self.y * r.z - r.y * self.z, y: self.z * r.x - r.z * self.x, z: self.x * r.y - r.x * self.y }
    }
    #[inline(always)]
    fn select(m: F, a: V4<F>, b: V4<F>) -> V4<F> {
        V4 { x: F::select(m, a.x, b.x), y: F::select(m, a.y, b.y), z: F::select(m, a.z, b.z) }
    }
}

/// One pair a lane: positions, velocities, spins, radii of i and j, the spring, the
/// applied dashpots (`PairConstants::gn`, `gt`).
pub struct LaneIn<F> {
    pub pi: V4<F>,
    pub pj: V4<F>,
    pub vi: V4<F>,
    pub vj: V4<F>,
    pub wi: V4<F>,
    pub wj: V4<F>,
    pub ri: F,
    pub rj: F,
    pub xi: V4<F>,
    pub gn: F,
    pub gt: F,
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

impl<F: Lane> LaneIn<F> {
    /// Four pairs, one a lane.
    #[inline(always)]
    pub fn of(ps: [LanePair; 4]) -> LaneIn<F> {
        #[inline(always)]
        fn s<F: Lane>(ps: &[LanePair; 4], f: impl Fn(&LanePair) -> f64) -> F {
            F::from_array([f(&ps[0]), f(&ps[1]), f(&ps[2]), f(&ps[3])])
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
pub struct LaneOut<F> {
    pub n: V4<F>,
    pub delta: F,
    pub f: V4<F>,
    pub tq: V4<F>,
    pub xi: V4<F>,
}

/// The law of four overlapping dry pairs (`delta < 0` in every lane: a lane that is not
/// must be taken by `laws`, which returns no contact there) with `prm.kt > 0` (the
/// slip's spring divides by it).
#[inline(always)]
pub fn dry_contact<F: Lane>(prm: &LawParams, a: &LaneIn<F>) -> LaneOut<F> {
    let (kn, kt, mu, dt, clamp) = (prm.kn, prm.kt, prm.friction, prm.dt, prm.clamp_normal);
    let zero = F::splat(0.0);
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
    let mut fnc = F::splat(kn) * (-delta) + a.gn * vn;
    if clamp {
        fnc = F::select(fnc.lt(zero), zero, fnc);
    }
    // tangential_force
    let mut s = a.xi.add(ut.scale(F::splat(dt)));
    let len = s.dot(s).sqrt();
    s = s.sub(n.scale(s.dot(n)));
    let len_new = s.dot(s).sqrt();
    s = V4::select(len_new.gt(zero), s.scale(len / len_new), s);
    let gut = ut.scale(a.gt);
    let trial = s.scale(F::splat(-kt)).sub(gut);
    let limit = F::splat(mu) * F::select(fnc.lt(zero), zero, fnc);
    let t2 = trial.dot(trial);
    let slip = t2.gt(limit * limit);
    let ft_slip = trial.scale(limit / t2.sqrt());
    let mut s_slip = ft_slip.add(gut);
    s_slip = V4 { x: -s_slip.x, y: -s_slip.y, z: -s_slip.z }.div(F::splat(kt));
    let cap = limit / F::splat(kt);
    let l2 = s_slip.dot(s_slip);
    s_slip = V4::select(l2.gt(cap * cap), s_slip.scale(cap / l2.sqrt()), s_slip);
    let ft = V4::select(slip, ft_slip, trial);
    let xi = V4::select(slip, s_slip, s);
    // pair_force (no bridge) and the slot's output
    let f_normal = zero + fnc;
    let f = n.scale(-f_normal).add(ft);
    let tq = n.cross(ft);
    LaneOut { n, delta, f, tq, xi }
}
