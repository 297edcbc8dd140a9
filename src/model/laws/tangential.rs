//! The tangential sub-model (docs/model.md 3): a spring `xi` per contact with a dashpot,
//! capped by Coulomb's limit (paper eq. 3). `linear`: the constant stiffness `kt` and
//! dashpot `gamma_t` (`material.kt`, `gamma_t`); `mindlin`: Mindlin's no-slip stiffness
//! `k_t = 8 G* a`, `a = sqrt(R* ov)`, with the restitution's dashpot (LIGGGHTS's
//! `tangential_model_history` under `hertz`: the stored spring times the current
//! stiffness).

use super::damping::{effective_damping, DampingModel};
use super::real::{Pick, Real, V3};
use super::{LawParams, PairConstants};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// `material.tangential` (the tag is the WGSL's `TANGENTIAL_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TangentialModel {
    #[default]
    Linear = 0,
    Mindlin = 1,
}

impl TangentialModel {
    pub fn name(self) -> &'static str {
        match self {
            TangentialModel::Linear => "linear",
            TangentialModel::Mindlin => "mindlin",
        }
    }
}

/// The effective shear modulus of two spheres of one material,
/// `G* = G / (2 (2 - nu))`, `G = E / (2 (1 + nu))` (Pa).
pub fn effective_shear_modulus(youngs: f64, poisson: f64) -> f64 {
    youngs / (4.0 * (2.0 - poisson) * (1.0 + poisson))
}

/// The pair's tangential constants `(kt, gt)`: linear, `kt` and the applied `gamma_t`
/// (`effective_damping` at `m_t = 2/7 meff`); mindlin, `8 G* sqrt(R*)` and
/// `factor sqrt(8 G* sqrt(R*) meff)`, so that at overlap `ov` the stiffness is `kt sqrt(ov)`
/// and the dashpot `gt ov^(1/4)`.
pub fn constants(prm: &LawParams, meff: f64, rstar: f64) -> (f64, f64) {
    match prm.tangential {
        TangentialModel::Linear => (prm.kt, effective_damping(prm.gamma_t, 2.0 / 7.0 * meff, prm.dt, prm.viscous)),
        TangentialModel::Mindlin => {
            let st = 8.0 * prm.g_star * rstar.sqrt();
            let gt = match prm.damping {
                DampingModel::Restitution => prm.beta * (st * meff).sqrt(),
                DampingModel::Dashpot => 0.0,
            };
            (st, gt)
        }
    }
}

/// The tangential stiffness at this overlap (N/m; `sq = sqrt(ov)`).
#[inline(always)]
pub fn stiffness<F: Real>(prm: &LawParams, c: &PairConstants<F>, sq: F) -> F {
    match prm.tangential {
        TangentialModel::Linear => F::splat(prm.kt),
        TangentialModel::Mindlin => c.kt * sq,
    }
}

/// The physical tangential dashpot at this overlap (N s/m).
#[inline(always)]
pub fn physical_damping<F: Real>(prm: &LawParams, c: &PairConstants<F>, sq: F) -> F {
    match prm.tangential {
        TangentialModel::Linear => F::splat(prm.gamma_t),
        TangentialModel::Mindlin => c.gt * sq.sqrt(),
    }
}

/// The tangential dashpot as the force pass applies it: the cached one (linear) or the
/// physical one through the viscous treatment at `m_t = 2/7 meff` (mindlin).
#[inline(always)]
pub fn applied_damping<F: Real + Pick<F>>(prm: &LawParams, c: &PairConstants<F>, sq: F) -> F {
    match prm.tangential {
        TangentialModel::Linear => c.gt,
        TangentialModel::Mindlin => {
            effective_damping(physical_damping(prm, c, sq), F::splat(2.0 / 7.0) * c.meff, prm.dt, prm.viscous)
        }
    }
}

/// Paper eq. (3), docs/model.md 3: the tangential spring-dashpot with Coulomb limit.
/// `xi` is the spring of the previous step; returns `(Ft, xi_new)` where `Ft` is the
/// force on i (on j: `-Ft`), for the stiffness `kt` and applied dashpot `gamma_t` at this
/// overlap. `fn_contact` is the section-3 normal force only. After a slip the spring never
/// holds more than the limit: `kt |xi_new| <= mu max(F_n, 0)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn tangential<F: Real + Pick<F>>(
    xi: V3<F>,
    ut: V3<F>,
    n: V3<F>,
    dt: f64,
    kt: F,
    gamma_t: F,
    mu: f64,
    fn_contact: F,
) -> (V3<F>, V3<F>) {
    let zero = F::splat(0.0);
    // Increment, then rotate into the current tangent plane keeping the length.
    let s = xi + ut.times(F::splat(dt));
    let len = s.length();
    let s = s - n.scale(s.dot(n));
    let len_new = s.length();
    let s = crate::pick!(F, len_new.gt(zero), s.times(len / len_new), s);
    let gut = ut.scale(gamma_t);
    let trial = s.scale(-kt) - gut;
    let limit = F::splat(mu) * crate::pick!(F, fn_contact.lt(zero), zero, fn_contact);
    let t2 = trial.dot(trial);
    crate::pick!(
        F,
        t2.gt(limit * limit),
        {
            let ft = trial.times(limit / t2.sqrt());
            // The slip reset, then the clip: where the dashpot dominates the trial force
            // the reset alone can stretch the spring past what the Coulomb limit lets it
            // hold, creating elastic energy no force did work for (docs/model.md 3,
            // revised). Without a spring there is nothing to store.
            let spring = crate::pick!(F, kt.le(zero), V3::splat(0.0), {
                let s_slip = -(ft + gut) / kt;
                let cap = limit / kt;
                let l2 = s_slip.dot(s_slip);
                crate::pick!(F, l2.gt(cap * cap), s_slip.times(cap / l2.sqrt()), s_slip)
            });
            (ft, spring)
        },
        (trial, s)
    )
}

/// `tangential` in f64 on glam's vectors, as the tests call it.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn tangential_force(
    xi: DVec3,
    ut: DVec3,
    n: DVec3,
    dt: f64,
    kt: f64,
    gamma_t: f64,
    mu: f64,
    fn_contact: f64,
) -> (DVec3, DVec3) {
    let (ft, xi) = tangential(xi.into(), ut.into(), n.into(), dt, kt, gamma_t, mu, fn_contact);
    (ft.into(), xi.into())
}
