//! The normal sub-model (docs/model.md 3, "Contact models"): the elastic repulsion of an
//! overlap and the stiffness it has there. `linear` is the paper's spring `kn (-delta)`
//! (eq. 2); `hertz` is Hertz's `4/3 E* sqrt(R* ov) ov` for two elastic spheres (and a
//! sphere on a plane, `R* = R`), as LIGGGHTS's `normal_model_hertz` and LAMMPS's
//! `gran_sub_mod_normal` write it. The damping that goes with each is `damping.rs`'s.

use super::real::Real;
use super::{LawParams, PairConstants};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// `material.normal` (the tag is the WGSL's `NORMAL_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalModel {
    /// `F = kn (-delta)`, kn in N/m (`material.kn`)
    #[default]
    Linear = 0,
    /// `F = 4/3 E* sqrt(R* ov) ov`, from `material.youngs_modulus` and `poisson_ratio`
    Hertz = 1,
}

impl NormalModel {
    pub fn name(self) -> &'static str {
        match self {
            NormalModel::Linear => "linear",
            NormalModel::Hertz => "hertz",
        }
    }
}

/// The effective modulus of two spheres of one material, `E* = E / (2 (1 - nu^2))` (Pa;
/// `1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j`). A wall is of the particles' material.
pub fn effective_modulus(youngs: f64, poisson: f64) -> f64 {
    youngs / (2.0 * (1.0 - poisson * poisson))
}

/// The pair's constant of the stiffness (`PairConstants::kn`): linear, `kn`; hertz,
/// `4/3 E* sqrt(R*)`, so that the stiffness at overlap `ov` is `kn sqrt(ov)`.
pub fn stiffness_constant(prm: &LawParams, rstar: f64) -> f64 {
    match prm.normal {
        NormalModel::Linear => prm.kn,
        NormalModel::Hertz => 4.0 / 3.0 * prm.e_star * rstar.sqrt(),
    }
}

/// The normal stiffness at overlap `ov = -delta > 0` (N/m), `F_el = k ov`: `sq` is
/// `sqrt(ov)` where the model needs it (`needs_root`), else unused.
#[inline(always)]
pub fn stiffness<F: Real>(prm: &LawParams, c: &PairConstants<F>, sq: F) -> F {
    match prm.normal {
        // The linear law's is the scene's (the pair's constant is the same number): the
        // lanes then need not gather it.
        NormalModel::Linear => F::splat(prm.kn),
        NormalModel::Hertz => c.kn * sq,
    }
}

/// Paper eq. (2), docs/model.md 3, with the stiffness `k` at this overlap: the normal
/// contact force (N, > 0 repulsive) `k (-delta) + gamma_n vn`, with the applied dashpot
/// `gamma_n`. `clamp` (the `clamp_normal` option) forbids an attractive dashpot pull at
/// separation.
#[inline(always)]
pub fn normal_force<F: Real + super::real::Pick<F>>(k: F, gamma_n: F, delta: F, vn: F, clamp: bool) -> F {
    let f = k * (-delta) + gamma_n * vn;
    if clamp {
        let zero = F::splat(0.0);
        crate::pick!(F, f.lt(zero), zero, f)
    } else {
        f
    }
}

/// `normal_force` in f64, as the tests and the split update call it.
#[inline(always)]
pub fn normal_contact_force(kn: f64, gamma_n: f64, delta: f64, vn: f64, clamp: bool) -> f64 {
    normal_force(kn, gamma_n, delta, vn, clamp)
}

/// The elastic energy stored at overlap `ov` (J): linear `kn ov^2 / 2`; hertz
/// `8/15 E* sqrt(R*) ov^(5/2)` (the integral of its force).
pub fn elastic_energy(prm: &LawParams, kn_const: f64, ov: f64) -> f64 {
    match prm.normal {
        NormalModel::Linear => 0.5 * kn_const * ov * ov,
        NormalModel::Hertz => 0.4 * kn_const * ov.sqrt() * ov * ov,
    }
}

/// The undamped collision time (s) of a pair of effective mass `meff` and radius `rstar`
/// meeting at `speed`: linear `pi sqrt(meff/kn)` (any speed); hertz
/// `2.87 (meff^2 / (R* E*^2 v))^(1/5)` (Johnson, *Contact Mechanics*, 11.1: 2.868).
pub fn collision_time(prm: &LawParams, meff: f64, rstar: f64, speed: f64) -> f64 {
    match prm.normal {
        NormalModel::Linear => spring_collision_time(meff, prm.kn),
        NormalModel::Hertz => hertz_time_factor() * (meff * meff / (rstar * prm.e_star * prm.e_star * speed)).powf(0.2),
    }
}

/// The linear spring's undamped collision time `pi sqrt(m_eff / kn)` (s), docs/model.md 6.
pub fn spring_collision_time(m_eff: f64, kn: f64) -> f64 {
    PI * (m_eff / kn).sqrt()
}

/// Johnson's factor of the Hertz contact time: the impact lasts `2 (delta_max / v) I`,
/// `I = int_0^1 dx / sqrt(1 - x^(5/2)) = (2/5) B(2/5, 1/2) = 1.4716376`, which with
/// `peak_overlap` is `2.8683 (m^2/(R E^2 v))^(1/5)`.
fn hertz_time_factor() -> f64 {
    2.0 * 1.471_637_592_162_352 * (15.0_f64 / 16.0).powf(0.4)
}

/// The peak overlap (m) of an undamped impact at `speed`: linear `v sqrt(meff/kn)`; hertz
/// `(15 meff v^2 / (16 E* sqrt(R*)))^(2/5)`.
pub fn peak_overlap(prm: &LawParams, meff: f64, rstar: f64, speed: f64) -> f64 {
    match prm.normal {
        NormalModel::Linear => speed * (meff / prm.kn).sqrt(),
        NormalModel::Hertz => (15.0 * meff * speed * speed / (16.0 * prm.e_star * rstar.sqrt())).powf(0.4),
    }
}

/// The stiffest the contact gets in an impact at `speed` (N/m), for the stability bound:
/// linear `kn`; hertz the tangent stiffness `2 E* sqrt(R* ov)` at the peak overlap.
pub fn stiffness_bound(prm: &LawParams, meff: f64, rstar: f64, speed: f64) -> f64 {
    match prm.normal {
        NormalModel::Linear => prm.kn,
        NormalModel::Hertz => 2.0 * prm.e_star * (rstar * peak_overlap(prm, meff, rstar, speed)).sqrt(),
    }
}
