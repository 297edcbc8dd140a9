//! The capillary sub-model (docs/model.md 4): the attraction of a bond's liquid bridge of
//! volume `V_b`, `kappa = 2 pi gamma_s cos(theta)`, to the rupture distance
//! `d_rupt = (1 + theta/2) V_b^(1/3)` (Lian et al. 1993; paper eq. 7) for either law.
//! `richefeu`: the paper's `F = -kappa Rg exp(-delta/lambda)`,
//! `lambda = c r^(-1/2) sqrt(V_b/Rh)` (eqs. 4-6); `willett`: Willett et al. 2000's closed
//! form for equal spheres, `F = -kappa R / (1 + 1.05 S^ + 2.5 S^^2)`, `S^ = delta
//! sqrt(R/V_b)`, for unequal ones with the Derjaguin radius `R = 2 R_i R_j / (R_i + R_j)`
//! in its place, as Willett et al. do for spheres of different sizes. Each law's decay length is kept per bond as `Bridge::lambda`
//! (Willett's: `sqrt(V_b/R)`, so that `S^ = delta / lambda`).

use super::{Bridge, PairRadii};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// `liquid.capillary` (the tag is the WGSL's `CAPILLARY_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CapillaryModel {
    #[default]
    Richefeu = 0,
    Willett = 1,
}

impl CapillaryModel {
    pub fn name(self) -> &'static str {
        match self {
            CapillaryModel::Richefeu => "richefeu",
            CapillaryModel::Willett => "willett",
        }
    }
}

/// docs/model.md 4: `kappa = 2 pi gamma_s cos(theta)` (N/m).
#[inline]
pub fn capillary_kappa(surface_tension: f64, contact_angle: f64) -> f64 {
    2.0 * PI * surface_tension * contact_angle.cos()
}

/// Paper eq. (7), docs/model.md 4: rupture distance `(1 + theta/2) V_b^(1/3)` (m),
/// theta in radians.
#[inline(always)]
pub fn rupture_distance(contact_angle: f64, vb: f64) -> f64 {
    (1.0 + 0.5 * contact_angle) * vb.cbrt()
}

/// Paper eq. (6), docs/model.md 4: decay length `lambda = c r^(-1/2) sqrt(V_b / Rh)` (m),
/// `r = max(R_i/R_j, R_j/R_i)`, `Rh` the harmonic radius.
#[inline(always)]
pub fn capillary_lambda(lambda_c: f64, ratio: f64, vb: f64, rh: f64) -> f64 {
    lambda_c * (vb / (ratio * rh)).sqrt()
}

/// A bond's bridge at volume `vb` under `model`: its rupture distance and decay length.
#[inline(always)]
pub fn bridge(model: CapillaryModel, (theta, lambda_c): (f64, f64), pr: &PairRadii, vb: f64) -> Bridge {
    let d_rupt = rupture_distance(theta, vb);
    let lambda = match model {
        CapillaryModel::Richefeu => capillary_lambda(lambda_c, pr.ratio, vb, pr.rh),
        CapillaryModel::Willett => (vb / pr.rh).sqrt(),
    };
    Bridge { d_rupt, lambda }
}

/// The radius the law scales with: Richefeu's `Rg = sqrt(R_i R_j)`, Willett's `Rh`
/// (`rg` given, the pair's constant; `rh` from the radii where Willett's needs it).
#[inline(always)]
pub fn bridge_radius(model: CapillaryModel, rg: f64, (ri, rj): (f64, f64)) -> f64 {
    match model {
        CapillaryModel::Richefeu => rg,
        CapillaryModel::Willett => 2.0 * ri * rj / (ri + rj),
    }
}

/// The bond's capillary normal force (N, negative = attractive) at gap `delta`: in
/// contact `-kappa R`, then the law's decay to `d_rupt`, 0 beyond.
#[inline(always)]
pub fn bridge_force(model: CapillaryModel, kappa: f64, radius: f64, delta: f64, b: &Bridge) -> f64 {
    match model {
        CapillaryModel::Richefeu => capillary_force(kappa, radius, delta, b.lambda, b.d_rupt),
        CapillaryModel::Willett => willett_force(kappa, radius, delta, b.lambda, b.d_rupt),
    }
}

/// Paper eqs. (4)-(5), docs/model.md 4: capillary normal force (N, negative = attractive)
/// at gap `delta` for a bond with decay length `lambda` and rupture distance `d_rupt`.
#[inline(always)]
pub fn capillary_force(kappa: f64, rg: f64, delta: f64, lambda: f64, d_rupt: f64) -> f64 {
    if delta < 0.0 {
        -kappa * rg
    } else if delta <= d_rupt {
        -kappa * rg * (-delta / lambda).exp()
    } else {
        0.0
    }
}

/// Willett et al. 2000's closed form for a bridge between spheres (N, negative =
/// attractive): `-kappa R / (1 + 1.05 s + 2.5 s^2)` with `s = delta / lambda`,
/// `lambda = sqrt(V_b/R)`; in contact `-kappa R`.
#[inline(always)]
pub fn willett_force(kappa: f64, r: f64, delta: f64, lambda: f64, d_rupt: f64) -> f64 {
    if delta < 0.0 {
        -kappa * r
    } else if delta <= d_rupt {
        let s = delta / lambda;
        -kappa * r / (1.0 + 1.05 * s + 2.5 * s * s)
    } else {
        0.0
    }
}

/// The work (J) a bond does against separation from contact to rupture: the integral of
/// paper eq. (5) over `0..d_rupt`, `kappa Rg lambda (1 - exp(-d_rupt/lambda))`.
pub fn capillary_work(kappa: f64, rg: f64, lambda: f64, d_rupt: f64) -> f64 {
    kappa * rg * lambda * (-(-d_rupt / lambda).exp_m1())
}

/// Willett's work of separation (J), the integral of `willett_force` over `0..d_rupt`:
/// `kappa R lambda int_0^(d/lambda) ds / (1 + 1.05 s + 2.5 s^2)`; the quadratic has no
/// real root (`1.05^2 < 10`), so with `q = sqrt(10 - 1.05^2)` the integral is
/// `(2/q) (atan((5 s + 1.05)/q) - atan(1.05/q))`.
pub fn willett_work(kappa: f64, r: f64, lambda: f64, d_rupt: f64) -> f64 {
    let q = (10.0 - 1.05 * 1.05_f64).sqrt();
    let s = d_rupt / lambda;
    kappa * r * lambda * (2.0 / q) * (((5.0 * s + 1.05) / q).atan() - (1.05 / q).atan())
}
