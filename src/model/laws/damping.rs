//! The damping sub-model (docs/model.md 3 and 6): the normal dashpot of a contact, as a
//! coefficient `gamma_n` of its approach speed, and how a viscous treatment applies a
//! coefficient over a step. `dashpot` is the paper's constant `gamma_n`, `gamma_t`
//! (`material.gamma_n`, `gamma_t`; the linear law's); `restitution` is LIGGGHTS's
//! `hertz/history` damping, `gamma = 2 sqrt(5/6) beta sqrt(S m*)` with `S = 2 E* a` (normal)
//! or `8 G* a` (Mindlin's tangential), `a = sqrt(R* ov)`, `beta = -ln e / sqrt(ln^2 e + pi^2)`:
//! it grows as `ov^(1/4)`, which keeps the Hertz equation of motion free of a velocity
//! scale, so the restitution is the same at every impact speed.
//!
//! Also here: the split treatment's damping update of a pair (`pair_damping`), which is
//! this sub-model's, applied after the forces.

use super::real::{Pick, Real};
use super::{LawParams, PairConstants, PairKinematics, Viscous};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How a contact is damped (the tag is the WGSL's `DAMPING_*`); set by the normal law:
/// linear, `Dashpot`; hertz, `Restitution`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DampingModel {
    #[default]
    Dashpot = 0,
    Restitution = 1,
}

/// LIGGGHTS's factor `2 sqrt(5/6) beta`, `beta = -ln e / sqrt(ln^2 e + pi^2)` (0 at e = 1),
/// of the restitution's damping: `gamma = factor sqrt(S m*)`.
pub fn restitution_factor(e: f64) -> f64 {
    let l = e.ln();
    2.0 * (5.0_f64 / 6.0).sqrt() * (-l / (l * l + PI * PI).sqrt())
}

/// The pair's constant of its normal dashpot (`PairConstants::gn`): dashpot, the applied
/// `gamma_n` (`effective_damping` at `meff`); restitution, `factor sqrt(2 E* sqrt(R*) meff)`,
/// so that `gamma_n = gn ov^(1/4)`.
pub fn normal_constant(prm: &LawParams, meff: f64, rstar: f64) -> f64 {
    match prm.damping {
        DampingModel::Dashpot => effective_damping(prm.gamma_n, meff, prm.dt, prm.viscous),
        DampingModel::Restitution => prm.beta * (2.0 * prm.e_star * rstar.sqrt() * meff).sqrt(),
    }
}

/// The physical normal dashpot at this overlap (N s/m; `sq = sqrt(ov)`).
#[inline(always)]
pub fn normal_physical<F: Real>(prm: &LawParams, c: &PairConstants<F>, sq: F) -> F {
    match prm.damping {
        DampingModel::Dashpot => F::splat(prm.gamma_n),
        DampingModel::Restitution => c.gn * sq.sqrt(),
    }
}

/// The normal dashpot as the force pass applies it at this overlap: the pair's cached one
/// (dashpot) or the physical one through the viscous treatment (restitution).
#[inline(always)]
pub fn normal_applied<F: Real + Pick<F>>(prm: &LawParams, c: &PairConstants<F>, sq: F) -> F {
    match prm.damping {
        DampingModel::Dashpot => c.gn,
        DampingModel::Restitution => effective_damping(normal_physical(prm, c, sq), c.meff, prm.dt, prm.viscous),
    }
}

/// docs/model.md 6: the damping coefficient actually applied (N s/m) for a physical
/// coefficient `c` on a pair of effective mass `m` with time step `dt`.
/// Exponential: `(m/dt)(1 - exp(-c dt/m))`, equal to `c` to first order in `c dt/m`.
/// Split: 0, as the force pass applies no dashpot (`pair_damping` does, after it).
#[inline(always)]
pub fn effective_damping<F: Real + Pick<F>>(c: F, m: F, dt: f64, viscous: Viscous) -> F {
    let zero = F::splat(0.0);
    match viscous {
        Viscous::Explicit => c,
        Viscous::Split => zero,
        Viscous::Exponential => {
            let dt = F::splat(dt);
            // -expm1 keeps full precision when c dt/m is tiny.
            crate::pick!(F, c.le(zero), zero, -(m / dt) * (-c * dt / m).lanewise(f64::exp_m1))
        }
    }
}

/// Coefficient of restitution of the linear spring-dashpot for damping ratio `zeta`
/// (the closed form the head-on test checks).
pub fn restitution(zeta: f64) -> f64 {
    (-zeta * PI / (1.0 - zeta * zeta).sqrt()).exp()
}

// ---- the split treatment's damping update (docs/model.md 6, split) ----

/// What the split treatment's damping update gives one pair over a step (docs/model.md 6,
/// split): the normal impulse `jn` (N s, `> 0` repulsive: on i `-jn n`, on j `+jn n`) and
/// the tangential impulse on i `jt` (on j `-jt`; the torque impulse on a member is its
/// radius times `n x jt`).
#[derive(Debug, Clone, Copy, Default)]
pub struct DampingImpulse {
    pub jn: f64,
    pub jt: DVec3,
}

/// A pair's damping at its current gap for the split update: the contact's dashpot
/// (`dash`, 0 apart), it plus the bridge's lubrication (`total`), the tangential dashpot
/// (`tangential`), and the contact's elastic normal force and tangential stiffness there
/// (`elastic`, N; `kt`, N/m), which bound its tangential impulse.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DampingCoefficients {
    pub dash: f64,
    pub total: f64,
    pub tangential: f64,
    pub elastic: f64,
    pub kt: f64,
}

/// `pair_damping`'s coefficients for a pair of constants `c` (`bonded`: a bridge's
/// lubrication acts), from the normal, tangential and lubrication sub-models at its gap.
#[inline(always)]
pub fn damping_coefficients(
    prm: &LawParams,
    c: &PairConstants<f64>,
    kin: &PairKinematics,
    bonded: bool,
) -> DampingCoefficients {
    let contact = kin.delta < 0.0;
    let ov = -kin.delta;
    let sq = if contact { prm.overlap_root(kin.delta) } else { 0.0 };
    let dash = if contact { normal_physical(prm, c, sq) } else { 0.0 };
    let lub = if bonded && prm.viscosity > 0.0 {
        super::lubrication::lubrication_coefficient(c.rg, prm.viscosity, kin.delta, prm.delta0)
    } else {
        0.0
    };
    let (elastic, kt, tangential) = if contact {
        let k = super::normal::stiffness(prm, c, sq);
        (k * ov, super::tangential::stiffness(prm, c, sq), super::tangential::physical_damping(prm, c, sq))
    } else {
        (0.0, 0.0, 0.0)
    };
    DampingCoefficients { dash, total: dash + lub, tangential, elastic, kt }
}

/// docs/model.md 6, split: the dissipative terms of one pair or wall contact over a step,
/// applied as an exact update of its relative velocity. `kin` is taken at the full-step
/// velocities; `m` the pair's effective mass (each member lending `m_i/n_i` of its mass,
/// `n_i` its damped pairs, so that the updates of all pairs added together never add
/// kinetic energy); `spring` the tangential spring force on i of the force pass, `-kt xi`.
///
/// Normal: the dashpot (in contact) and the lubrication at the current gap together,
/// `v_n -> v_n exp(-c dt/m)`. Tangential (in contact): `u_t -> u_t exp(-gamma_t dt/m_t)`,
/// `m_t = 2/7 m` (solid spheres, rotation included), scaled down (never reversed, so never
/// adding energy) just so far that spring and dashpot together stay within `mu` times the
/// contact's normal impulse (its elastic force's `F_el dt` plus the dashpot's share of
/// `jn`; section 3's Coulomb limit on the total over a step). With `clamp_normal` the
/// contact's normal impulse is not attractive.
pub fn pair_damping(
    prm: &LawParams,
    dt: f64,
    kin: &PairKinematics,
    m: f64,
    c: DampingCoefficients,
    spring: DVec3,
) -> DampingImpulse {
    let f = damping_factors(dt, m, c, kin.delta < 0.0);
    pair_damping_from(prm, dt, kin, m, c, f, spring)
}

/// `pair_damping`'s decays over `dt`, `exp(-x) - 1` of the normal update (`x = c dt/m`)
/// and, in `contact`, of the tangential one (`x = gamma_t dt/m_t`); 0 where nothing
/// damps. Functions of the pair's mass and coefficients alone, so an engine may keep them
/// while those stay the same.
#[inline(always)]
pub fn damping_factors(dt: f64, m: f64, c: DampingCoefficients, contact: bool) -> (f64, f64) {
    // -expm1 keeps full precision when the exponent is tiny.
    let en = if c.total > 0.0 { (-c.total * dt / m).exp_m1() } else { 0.0 };
    let et = if contact && c.tangential > 0.0 {
        let mt = 2.0 / 7.0 * m;
        (-c.tangential * dt / mt).exp_m1()
    } else {
        0.0
    };
    (en, et)
}

/// `pair_damping` from its coefficients and decays `(en, et)`.
#[inline(always)]
pub fn pair_damping_from(
    prm: &LawParams,
    dt: f64,
    kin: &PairKinematics,
    m: f64,
    c: DampingCoefficients,
    (en, et): (f64, f64),
    spring: DVec3,
) -> DampingImpulse {
    let contact = kin.delta < 0.0;
    let mut out = DampingImpulse::default();
    if c.total > 0.0 {
        // m v_n (1 - exp(-c dt/m))
        out.jn = -(m * kin.vn) * en;
    }
    if !contact {
        return out;
    }
    let fel = c.elastic * dt;
    let mut jn_dash = if c.total > 0.0 { out.jn * (c.dash / c.total) } else { 0.0 };
    if prm.clamp_normal && fel + jn_dash < 0.0 {
        out.jn -= fel + jn_dash;
        jn_dash = -fel;
    }
    if c.tangential > 0.0 {
        let mt = 2.0 / 7.0 * m;
        let jt = (mt * et) * kin.ut;
        let limit = prm.friction * (fel + jn_dash).max(0.0);
        out.jt = jt * coulomb_share(spring * dt, jt, limit);
    }
    out
}

/// The largest `s` in [0, 1] with `|a + s b| <= max(limit, |a|)`: how much of the
/// dashpot's impulse `b` the Coulomb limit leaves to a spring's `a` (a spring already over
/// the limit keeps the part of `b` that brings the total back towards it; continuous in all
/// three).
#[inline(always)]
pub fn coulomb_share(a: DVec3, b: DVec3, limit: f64) -> f64 {
    // In units of the largest term: impulses of 1e-14 N s square below f32's range.
    let r = a.abs().max_element().max(b.abs().max_element()).max(limit);
    if r <= 0.0 {
        return 1.0;
    }
    let (a, b, limit) = (a / r, b / r, limit / r);
    let l2 = (limit * limit).max(a.length_squared());
    if (a + b).length_squared() <= l2 {
        return 1.0;
    }
    let (bb, ab, aa) = (b.length_squared(), a.dot(b), (a.length_squared() - l2).min(0.0));
    // The root s >= 0 of bb s^2 + 2 ab s + aa = 0 (aa <= 0), in the form without
    // cancellation for either sign of ab.
    let disc = (ab * ab - bb * aa).sqrt();
    let s = if ab <= 0.0 { (disc - ab) / bb } else { -aa / (ab + disc) };
    s.clamp(0.0, 1.0)
}

/// The split effective mass of a pair (kg): each member lends `1/n` of its mass to each of
/// its `n` damped pairs (`1 / (n_i/m_i + n_j/m_j)`, from inverse masses; symmetric in i and
/// j). A particle's velocity then changes by the mean of what its pairs would give its
/// shares alone, and a mean never holds more kinetic energy than its parts (Jensen), so the
/// pairs' updates added together never add kinetic energy (docs/model.md 6, split).
#[inline(always)]
pub fn split_mass(ni: u32, inv_mi: f64, nj: u32, inv_mj: f64) -> f64 {
    1.0 / (ni as f64 * inv_mi + nj as f64 * inv_mj)
}
