//! The number type the contact laws are written over, as rapier writes its solver once over
//! simba's `SimdReal`: `f64` for one contact, and the CPU engine's four-lane types
//! (`model::lanes`: `wide::f64x4`, and `Avx` where the processor has it) for four dry
//! contacts at once. A law is one function for all of them, so the lanes give the scalar's
//! bits by construction: the same IEEE operations in the same order (addition,
//! multiplication, division and square root are correctly rounded in SIMD registers as in
//! scalar ones; no fused multiply-add is enabled), and the special functions lane by lane
//! through the scalar's own (`lanewise`).
//!
//! A test is a mask; `pick!` takes one branch for `f64` (so a scalar contact computes only
//! the branch it takes) and both, selected per lane, for lanes. It is a macro, not a
//! method taking closures: a closure the compiler does not inline is a function of its
//! own, outside the AVX lanes' `target_feature` (measured: the tangential law's slip branch
//! was one, 51e6 instructions over 300 steps of the dry drum, its intrinsics called).

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A number the laws compute in: one f64, or four in lanes.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// The outcome of a comparison, lane by lane.
    type Mask: Copy;
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    /// The test's outcome where it is one for every lane (`f64`), else None (lanes):
    /// what `pick!` branches on.
    fn decided(m: Self::Mask) -> Option<bool>;
    /// `f` of each lane (the scalar's `exp_m1`, `exp`, `cbrt`: the same bits in every lane).
    fn lanewise(self, f: fn(f64) -> f64) -> Self;
}

/// `a` where the mask `m` holds, else `b`, for the number type `F`: for `f64` only the
/// branch taken is evaluated (`Real::decided` is always known there, and the other arm is
/// dead code), for lanes both, selected per lane (`Pick::select`).
#[macro_export]
macro_rules! pick {
    ($F:ty, $m:expr, $a:expr, $b:expr) => {{
        let m = $m;
        match <$F as $crate::model::laws::real::Real>::decided(m) {
            Some(true) => $a,
            Some(false) => $b,
            None => $crate::model::laws::real::Pick::<$F>::select(m, $a, $b),
        }
    }};
}

/// What `pick!` can choose between: numbers, vectors of them and pairs.
pub trait Pick<F: Real>: Sized {
    fn select(m: F::Mask, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn lt(self, o: f64) -> bool {
        self < o
    }
    #[inline(always)]
    fn gt(self, o: f64) -> bool {
        self > o
    }
    #[inline(always)]
    fn le(self, o: f64) -> bool {
        self <= o
    }
    #[inline(always)]
    fn decided(m: bool) -> Option<bool> {
        Some(m)
    }
    #[inline(always)]
    fn lanewise(self, f: fn(f64) -> f64) -> f64 {
        f(self)
    }
}

impl Pick<f64> for f64 {
    #[inline(always)]
    fn select(m: bool, a: f64, b: f64) -> f64 {
        if m {
            a
        } else {
            b
        }
    }
}

impl<F: Real, A: Pick<F>, B: Pick<F>> Pick<F> for (A, B) {
    #[inline(always)]
    fn select(m: F::Mask, a: Self, b: Self) -> Self {
        (A::select(m, a.0, b.0), B::select(m, a.1, b.1))
    }
}

/// A vector of `Real`s: glam's `DVec3` operations written out in its order (its `dot` is
/// `(x x') + (y y') + (z z')`, its `cross` `y z' - y' z, ...`), so that `V3<f64>` gives
/// `DVec3`'s bits.
#[derive(Clone, Copy, Debug)]
pub struct V3<F> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F: Real> V3<F> {
    #[inline(always)]
    pub fn splat(x: f64) -> V3<F> {
        V3 { x: F::splat(x), y: F::splat(x), z: F::splat(x) }
    }
    /// `s * self`, as glam's `f64 * DVec3`.
    #[inline(always)]
    pub fn scale(self, s: F) -> V3<F> {
        V3 { x: s * self.x, y: s * self.y, z: s * self.z }
    }
    /// `self * s`, as glam's `DVec3 * f64` (the same bits: IEEE multiplication commutes).
    #[inline(always)]
    pub fn times(self, s: F) -> V3<F> {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    #[inline(always)]
    pub fn dot(self, o: V3<F>) -> F {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    #[inline(always)]
    pub fn length(self) -> F {
        self.dot(self).sqrt()
    }
    #[inline(always)]
    pub fn cross(self, r: V3<F>) -> V3<F> {
        V3 { x: self.y * r.z - r.y * self.z, y: self.z * r.x - r.z * self.x, z: self.x * r.y - r.x * self.y }
    }
}

impl<F: Real> Add for V3<F> {
    type Output = V3<F>;
    #[inline(always)]
    fn add(self, o: V3<F>) -> V3<F> {
        V3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
}

impl<F: Real> Sub for V3<F> {
    type Output = V3<F>;
    #[inline(always)]
    fn sub(self, o: V3<F>) -> V3<F> {
        V3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
}

impl<F: Real> Neg for V3<F> {
    type Output = V3<F>;
    #[inline(always)]
    fn neg(self) -> V3<F> {
        V3 { x: -self.x, y: -self.y, z: -self.z }
    }
}

/// Each component divided by `s`.
impl<F: Real> Div<F> for V3<F> {
    type Output = V3<F>;
    #[inline(always)]
    fn div(self, s: F) -> V3<F> {
        V3 { x: self.x / s, y: self.y / s, z: self.z / s }
    }
}

impl<F: Real + Pick<F>> Pick<F> for V3<F> {
    #[inline(always)]
    fn select(m: F::Mask, a: V3<F>, b: V3<F>) -> V3<F> {
        V3 { x: F::select(m, a.x, b.x), y: F::select(m, a.y, b.y), z: F::select(m, a.z, b.z) }
    }
}

impl From<DVec3> for V3<f64> {
    #[inline(always)]
    fn from(v: DVec3) -> V3<f64> {
        V3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<V3<f64>> for DVec3 {
    #[inline(always)]
    fn from(v: V3<f64>) -> DVec3 {
        DVec3::new(v.x, v.y, v.z)
    }
}
