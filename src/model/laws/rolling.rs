//! The rolling sub-model (docs/model.md 3, "Rolling resistance"): `none`, or `epsd`, the
//! elastic-plastic spring-dashpot torque of LIGGGHTS's `rolling_friction epsd2` (Ai et
//! al. 2011, model C without its viscous part): a torque `M` per contact, incremented by
//! `k_r w_r dt` from the relative spin's part in the tangent plane, `w_r`, and capped at
//! `mu_r R_eff max(F_n, 0)`; the torque on i is `-M`, on j `+M`. Its stiffness comes from
//! the normal one, `k_r = 2.25 k_n mu_r^2 R_eff^2` (Ai et al., after Iwashita and Oda),
//! with `R_eff = R_i R_j / (R_i + R_j)` (`R_i` on a wall). Like LIGGGHTS, the torque is kept in the
//! lab frame, not rotated with the contact. A sphere rolling on a plane under it slows at
//! `(5/7) mu_r g` once the torque sits at its cap.

use super::real::{Pick, Real, V3};
use super::LawParams;
use serde::{Deserialize, Serialize};

/// `material.rolling` (the tag is the WGSL's `ROLLING_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RollingModel {
    #[default]
    None = 0,
    Epsd = 1,
}

impl RollingModel {
    pub fn name(self) -> &'static str {
        match self {
            RollingModel::None => "none",
            RollingModel::Epsd => "epsd",
        }
    }
}

/// The rolling radius of a pair, `R_i R_j / (R_i + R_j)` (m); `None` for `j`: a wall, `R_i`.
pub fn rolling_radius(ri: f64, rj: Option<f64>) -> f64 {
    match rj {
        Some(rj) => ri * rj / (ri + rj),
        None => ri,
    }
}

/// The new rolling torque `M` of a contact (on i `-M`, on j `+M`; N m) from the last one,
/// with normal stiffness `kn` and force `fnc` at this overlap, rolling radius `reff`,
/// relative spin `wr = w_i - w_j` and normal `n`.
#[inline(always)]
pub fn rolling_torque<F: Real + Pick<F>>(
    prm: &LawParams,
    (kn, fnc): (F, F),
    reff: F,
    wr: V3<F>,
    n: V3<F>,
    old: V3<F>,
) -> V3<F> {
    let zero = F::splat(0.0);
    let mu_r = F::splat(prm.rolling_friction);
    let kr = F::splat(2.25) * kn * (mu_r * mu_r) * (reff * reff);
    let wt = wr - n.scale(wr.dot(n));
    let m = old + wt.scale(kr * F::splat(prm.dt));
    let cap = mu_r * reff * crate::pick!(F, fnc.lt(zero), zero, fnc);
    let m2 = m.dot(m);
    crate::pick!(F, m2.gt(cap * cap), m.times(cap / m2.sqrt()), m)
}
