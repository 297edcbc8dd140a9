//! The CPU engine's lanes: four dry contacts at once, through the laws themselves
//! (`laws::contact`, written once over `laws::real::Real`). A contact's law is one serial
//! chain of square roots and divisions (the ceiling, BENCHMARKS.md); four chains side by
//! side fill the pipeline that one leaves idle. Both branches of each test are computed
//! and selected per lane, and IEEE addition, multiplication, division and square root are
//! correctly rounded in SIMD registers as in scalar ones, so every lane gives the scalar's
//! bits (tests/lanes_law.rs holds them equal, over every law).
//!
//! Two lane types implement `Real`: `wide::f64x4` (two SSE2 registers on the baseline
//! x86-64 build) and, on x86-64 processors with AVX, `Avx` (one 256-bit register),
//! compiled where the caller enables AVX (the engine's `pair_lanes_avx`,
//! `dry_contact_in_avx`); the engine picks it at run time (`avx_detected`). No fused
//! multiply-add is enabled, so both give the same bits.

use crate::model::laws::real::{Pick, Real, V3};
use crate::model::laws::{self, ContactIn, LawParams, PairConstants};
use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};
use wide::f64x4;

/// Four f64 lanes as the laws' number type: a comparison gives a mask (all bits set
/// where true) of the same type, which `select` reads.
pub trait Lane: Real<Mask = Self> + Pick<Self> {
    fn from_array(a: [f64; 4]) -> Self;
    fn to_array(self) -> [f64; 4];
    /// `a` where `m` is set, else `b`.
    fn blend(m: Self, a: Self, b: Self) -> Self;
}

/// `Real` for a lane type from its operations, each written in place (no closures: an
/// intrinsic in a closure is not inlined into the caller that enables AVX).
macro_rules! real_lanes {
    ($t:ty, splat: |$x:ident| $splat:expr, sqrt: |$q:ident| $sqrt:expr,
     cmp: |$a:ident, $b:ident| $lt:expr, $gt:expr, $le:expr) => {
        impl Real for $t {
            type Mask = $t;
            #[inline(always)]
            fn splat($x: f64) -> Self {
                $splat
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                let $q = self;
                $sqrt
            }
            #[inline(always)]
            fn lt(self, $b: Self) -> Self {
                let $a = self;
                $lt
            }
            #[inline(always)]
            fn gt(self, $b: Self) -> Self {
                let $a = self;
                $gt
            }
            #[inline(always)]
            fn le(self, $b: Self) -> Self {
                let $a = self;
                $le
            }
            #[inline(always)]
            fn decided(_: Self) -> Option<bool> {
                None
            }
            #[inline(always)]
            fn lanewise(self, f: fn(f64) -> f64) -> Self {
                <$t as Lane>::from_array(<$t as Lane>::to_array(self).map(f))
            }
        }

        impl Pick<$t> for $t {
            #[inline(always)]
            fn select(m: $t, a: $t, b: $t) -> $t {
                <$t as Lane>::blend(m, a, b)
            }
        }
    };
}

impl Lane for f64x4 {
    #[inline(always)]
    fn from_array(a: [f64; 4]) -> Self {
        f64x4::from_array(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        f64x4::to_array(self)
    }
    #[inline(always)]
    fn blend(m: Self, a: Self, b: Self) -> Self {
        m.select(a, b)
    }
}

real_lanes!(
    f64x4,
    splat: |x| f64x4::splat(x),
    sqrt: |a| f64x4::sqrt(a),
    cmp: |a, b| a.simd_lt(b), a.simd_gt(b), a.simd_le(b)
);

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
        fn blend(m: Self, a: Self, b: Self) -> Self {
            unsafe { Avx(_mm256_blendv_pd(b.0, a.0, m.0)) }
        }
    }

    // SAFETY (each intrinsic): an `Avx` exists only where AVX was detected.
    real_lanes!(
        Avx,
        splat: |x| unsafe { Avx(_mm256_set1_pd(x)) },
        sqrt: |a| unsafe { Avx(_mm256_sqrt_pd(a.0)) },
        cmp: |a, b| unsafe { Avx(_mm256_cmp_pd::<_CMP_LT_OQ>(a.0, b.0)) },
            unsafe { Avx(_mm256_cmp_pd::<_CMP_GT_OQ>(a.0, b.0)) },
            unsafe { Avx(_mm256_cmp_pd::<_CMP_LE_OQ>(a.0, b.0)) }
    );

    /// `dry_contact` of four pairs run in AVX registers where this processor has AVX (None
    /// elsewhere), handed back in `wide`'s lanes: to compare the two lane types.
    pub fn dry_contact_in_avx(prm: &LawParams, ps: [LanePair; 4]) -> Option<LaneOut<f64x4>> {
        #[target_feature(enable = "avx")]
        unsafe fn run(prm: &LawParams, ps: [LanePair; 4]) -> LaneOut<f64x4> {
            let o = dry_contact(prm, &LaneIn::<Avx>::of(prm, ps));
            let w = |x: Avx| f64x4::from_array(x.to_array());
            let v = |v: V3<Avx>| V3 { x: w(v.x), y: w(v.y), z: w(v.z) };
            LaneOut { n: v(o.n), delta: w(o.delta), f: v(o.f), tq: v(o.tq), xi: v(o.xi), roll: v(o.roll) }
        }
        // SAFETY: AVX is there.
        avx_detected().then(|| unsafe { run(prm, ps) })
    }
}

/// Lane l of `f(l)`, gathered into a vector of lanes.
#[inline(always)]
pub fn gather<F: Lane>(f: impl Fn(usize) -> DVec3) -> V3<F> {
    let (a, b, c, d) = (f(0), f(1), f(2), f(3));
    V3 {
        x: F::from_array([a.x, b.x, c.x, d.x]),
        y: F::from_array([a.y, b.y, c.y, d.y]),
        z: F::from_array([a.z, b.z, c.z, d.z]),
    }
}

/// Lane l of a vector of lanes.
#[inline(always)]
pub fn lane<F: Lane>(v: &V3<F>, l: usize) -> DVec3 {
    DVec3::new(v.x.to_array()[l], v.y.to_array()[l], v.z.to_array()[l])
}

/// Four pairs' constants, one a lane: those `prm`'s sub-models read (the dashpots always;
/// the mass and stiffness constants under Hertz, Mindlin or the restitution, the rolling
/// radius under a rolling law), the others zero (the linear law reads its stiffnesses
/// from `prm`, and a dry contact no bridge radius).
#[inline(always)]
pub fn gather_constants<F: Lane>(prm: &LawParams, c: impl Fn(usize) -> PairConstants) -> PairConstants<F> {
    let cs = [c(0), c(1), c(2), c(3)];
    let zero = F::splat(0.0);
    let (root, rolls) = (prm.needs_root(), prm.rolls());
    // Field by field in place: through a function pointer per field the calls were not
    // inlined (two thirds of the dry lanes' instructions, callgrind).
    macro_rules! lanes_of {
        ($f:ident) => {
            F::from_array([cs[0].$f, cs[1].$f, cs[2].$f, cs[3].$f])
        };
    }
    PairConstants {
        meff: if root { lanes_of!(meff) } else { zero },
        gn: lanes_of!(gn),
        gt: lanes_of!(gt),
        rg: zero,
        kn: if root { lanes_of!(kn) } else { zero },
        kt: if root { lanes_of!(kt) } else { zero },
        reff: if rolls { lanes_of!(reff) } else { zero },
        rcap: zero,
    }
}

/// One pair a lane: positions, velocities, spins, radii of i and j, the spring, the
/// pair's constants, and with a rolling law the last rolling torque.
pub struct LaneIn<F> {
    pub pi: V3<F>,
    pub pj: V3<F>,
    pub vi: V3<F>,
    pub vj: V3<F>,
    pub wi: V3<F>,
    pub wj: V3<F>,
    pub ri: F,
    pub rj: F,
    pub xi: V3<F>,
    pub c: PairConstants<F>,
    pub roll: V3<F>,
}

/// One dry pair's inputs, as `laws::pair_kinematics` and `laws::pair_force` take them:
/// positions, velocities, spins and radii of i and j, the spring, the rolling torque, the
/// pair's constants.
#[derive(Debug, Clone, Copy)]
pub struct LanePair {
    pub p: [DVec3; 2],
    pub v: [DVec3; 2],
    pub w: [DVec3; 2],
    pub r: [f64; 2],
    pub xi: DVec3,
    pub roll: DVec3,
    pub c: PairConstants,
}

impl<F: Lane> LaneIn<F> {
    /// Four pairs, one a lane.
    #[inline(always)]
    pub fn of(prm: &LawParams, ps: [LanePair; 4]) -> LaneIn<F> {
        let r = |k: usize| F::from_array([ps[0].r[k], ps[1].r[k], ps[2].r[k], ps[3].r[k]]);
        LaneIn {
            pi: gather(|l| ps[l].p[0]),
            pj: gather(|l| ps[l].p[1]),
            vi: gather(|l| ps[l].v[0]),
            vj: gather(|l| ps[l].v[1]),
            wi: gather(|l| ps[l].w[0]),
            wj: gather(|l| ps[l].w[1]),
            ri: r(0),
            rj: r(1),
            xi: gather(|l| ps[l].xi),
            c: gather_constants(prm, |l| ps[l].c),
            roll: gather(|l| ps[l].roll),
        }
    }
}

/// Per lane: the unit normal and gap (`laws::pair_geometry`), the force on i and
/// `n x Ft` (the engine's slot output), the new spring and rolling torque.
pub struct LaneOut<F> {
    pub n: V3<F>,
    pub delta: F,
    pub f: V3<F>,
    pub tq: V3<F>,
    pub xi: V3<F>,
    pub roll: V3<F>,
}

/// Four overlapping dry pairs (`delta < 0` in every lane: a lane that is not must be
/// taken by the scalar law, which returns no contact there): their kinematics and
/// `laws::contact`, as `laws::pair_force` gives one without a bridge.
#[inline(always)]
pub fn dry_contact<F: Lane>(prm: &LawParams, a: &LaneIn<F>) -> LaneOut<F> {
    let (n, delta) = laws::geometry(a.pi, a.pj, a.ri, a.rj);
    let (vn, ut) = laws::motion(n, (a.vi, a.vj), (a.wi, a.wj), (a.ri, a.rj));
    let rolling = prm.rolls().then(|| (a.wi - a.wj, a.roll));
    let k = laws::contact(prm, &ContactIn { n, delta, vn, ut, xi: a.xi, c: a.c, rolling }, None);
    // pair_force (no bridge) and the slot's output
    let f_normal = F::splat(0.0) + k.fnc;
    let f = n.scale(-f_normal) + k.ft;
    LaneOut { n, delta, f, tq: n.cross(k.ft), xi: k.xi, roll: k.roll }
}
