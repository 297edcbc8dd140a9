//! The force laws of `docs/model.md`, as pure functions.
//!
//! Every engine (the CPU reference here, the WGSL kernels later) and every closed-form
//! test calls these and nothing else, so the law lives in one place per language.
//! Sign convention (docs/model.md 2): a scalar normal force `F > 0` is repulsive; the force on
//! particle i is `-F n`, on j `+F n`, with `n` pointing from i to j.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How the normal dashpot, lubrication and tangential dashpot are integrated (docs/model.md 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Viscous {
    /// `c_eff = (m/dt)(1 - exp(-c dt/m))`: cannot reverse a relative velocity (default).
    Exponential,
    /// The literal law `c`; stable only for `c dt/m < 2`.
    Explicit,
    /// The dissipative terms split from the force pass and applied after it as an exact,
    /// momentum-conserving update of each pair's relative velocity on full-step velocities
    /// (`pair_damping`; docs/model.md 6, "split").
    Split,
}

/// A viscous treatment with its damping sweeps (1 but for the split treatment), as the
/// tools compare them; written `split:2` (`name`, `parse`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Treatment {
    pub viscous: Viscous,
    pub sweeps: u32,
}

impl Treatment {
    pub fn of(viscous: Viscous) -> Treatment {
        Treatment { viscous, sweeps: 1 }
    }

    /// `exponential`, `explicit`, `split` (one sweep) or `split:N`.
    pub fn name(&self) -> String {
        match (self.viscous, self.sweeps) {
            (Viscous::Split, s) if s > 1 => format!("split:{s}"),
            (v, _) => v.name().to_string(),
        }
    }

    pub fn parse(s: &str) -> Result<Treatment, String> {
        let (name, sweeps) = s.split_once(':').unwrap_or((s, "1"));
        let viscous = [Viscous::Exponential, Viscous::Explicit, Viscous::Split]
            .into_iter()
            .find(|v| v.name() == name)
            .ok_or_else(|| format!("unknown viscous treatment '{s}': exponential, explicit, split or split:N"))?;
        let sweeps: u32 = sweeps.parse().map_err(|_| format!("'{s}': the sweeps after ':' must be a whole number"))?;
        if sweeps == 0 || (sweeps > 1 && viscous != Viscous::Split) {
            return Err(format!("'{s}': sweeps (1 or more) belong to the split treatment alone"));
        }
        Ok(Treatment { viscous, sweeps })
    }
}

impl Viscous {
    /// The scene's name of the treatment (`time.viscous`).
    pub fn name(self) -> &'static str {
        match self {
            Viscous::Exponential => "exponential",
            Viscous::Explicit => "explicit",
            Viscous::Split => "split",
        }
    }
}

/// Everything the laws need, in SI units (docs/model.md): the engines' copy of a scene's
/// material, liquid, time step and gravity (`LawParams::new` in `experiment::scene`).
#[derive(Debug, Clone)]
pub struct LawParams {
    pub kn: f64,
    pub kt: f64,
    pub gamma_n: f64,
    pub gamma_t: f64,
    pub friction: f64,
    pub clamp_normal: bool,
    /// `2 pi gamma_s cos(theta)` (N/m)
    pub kappa: f64,
    /// contact angle (rad)
    pub theta: f64,
    /// Pa s
    pub viscosity: f64,
    /// asperity cut-off length `delta_0` (m)
    pub delta0: f64,
    pub lambda_c: f64,
    pub dt: f64,
    pub viscous: Viscous,
    /// the split treatment's damping update in this many sweeps of `dt / damping_sweeps`
    /// each (docs/model.md 6, split; 1 otherwise)
    pub damping_sweeps: u32,
    pub gravity: DVec3,
}

/// Geometry and kinematics of a pair (docs/model.md 2).
#[derive(Debug, Clone, Copy)]
pub struct PairKinematics {
    /// Unit vector from i to j.
    pub n: DVec3,
    /// Gap `|d| - R_i - R_j` (m); negative = overlap.
    pub delta: f64,
    /// Normal approach speed `u . n` (m/s), > 0 while the gap closes.
    pub vn: f64,
    /// Tangential relative velocity of the contact point (m/s).
    pub ut: DVec3,
}

/// docs/model.md 2: pair kinematics from the states of i and j. Symmetric by construction:
/// swapping i and j negates `n`, `ut` exactly (IEEE negation is exact), which keeps
/// the action-reaction pair exact when each side is computed separately.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn pair_kinematics(
    ri: DVec3,
    rj: DVec3,
    vi: DVec3,
    vj: DVec3,
    wi: DVec3,
    wj: DVec3,
    radius_i: f64,
    radius_j: f64,
) -> PairKinematics {
    let (n, delta) = pair_geometry(ri, rj, radius_i, radius_j);
    pair_motion((n, delta), (vi, vj), (wi, wj), (radius_i, radius_j))
}

/// `pair_kinematics`'s part from the positions: the unit vector from i to j and the gap
/// (an engine may keep them while the positions do not change, as between the force pass
/// and the split update's sweeps).
#[inline(always)]
pub fn pair_geometry(ri: DVec3, rj: DVec3, radius_i: f64, radius_j: f64) -> (DVec3, f64) {
    let d = rj - ri;
    let dist = d.length();
    (d / dist, dist - radius_i - radius_j)
}

/// `pair_kinematics` from the pair's geometry and its members' velocities, spins and radii.
#[inline(always)]
pub fn pair_motion(
    (n, delta): (DVec3, f64),
    (vi, vj): (DVec3, DVec3),
    (wi, wj): (DVec3, DVec3),
    (radius_i, radius_j): (f64, f64),
) -> PairKinematics {
    let u = (vi + wi.cross(radius_i * n)) - (vj + wj.cross(-radius_j * n));
    let vn = u.dot(n);
    let ut = u - vn * n;
    PairKinematics { n, delta, vn, ut }
}

/// docs/model.md 2: effective mass `m_i m_j / (m_i + m_j)` (kg); symmetric in i, j.
#[inline(always)]
pub fn effective_mass(mi: f64, mj: f64) -> f64 {
    mi * mj / (mi + mj)
}

/// docs/model.md 6: the damping coefficient actually applied (N s/m) for a physical
/// coefficient `c` on a pair of effective mass `m` with time step `dt`.
/// Exponential: `(m/dt)(1 - exp(-c dt/m))`, equal to `c` to first order in `c dt/m`.
/// Split: 0, as the force pass applies no dashpot (`pair_damping` does, after it).
#[inline(always)]
pub fn effective_damping(c: f64, m: f64, dt: f64, viscous: Viscous) -> f64 {
    match viscous {
        Viscous::Explicit => c,
        Viscous::Split => 0.0,
        Viscous::Exponential => {
            if c <= 0.0 {
                0.0
            } else {
                // -expm1 keeps full precision when c dt/m is tiny.
                -(m / dt) * (-c * dt / m).exp_m1()
            }
        }
    }
}

/// Paper eq. (2), docs/model.md 3: normal contact force (N, > 0 repulsive) for overlap
/// `-delta` and approach speed `vn`: `kn (-delta) + gamma_n vn`. `clamp` (the
/// `clamp_normal` option) forbids an attractive dashpot pull at separation.
#[inline(always)]
pub fn normal_contact_force(kn: f64, gamma_n: f64, delta: f64, vn: f64, clamp: bool) -> f64 {
    let f = kn * (-delta) + gamma_n * vn;
    if clamp {
        f.max(0.0)
    } else {
        f
    }
}

/// Paper eq. (3), docs/model.md 3: the tangential spring-dashpot with Coulomb limit.
/// `xi` is the spring of the previous step; returns `(Ft, xi_new)` where `Ft` is the
/// force on i (on j: `-Ft`). `fn_contact` is the section-3 normal force only. After a
/// slip the spring never holds more than the limit: `kt |xi_new| <= mu max(F_n, 0)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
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
    // Increment, then rotate into the current tangent plane keeping the length.
    let mut s = xi + ut * dt;
    let len = s.length();
    s -= s.dot(n) * n;
    let len_new = s.length();
    if len_new > 0.0 {
        s *= len / len_new;
    }
    let trial = -kt * s - gamma_t * ut;
    let limit = mu * fn_contact.max(0.0);
    let t2 = trial.length_squared();
    if t2 > limit * limit {
        let ft = trial * (limit / t2.sqrt());
        if kt <= 0.0 {
            return (ft, DVec3::ZERO);
        }
        // The slip reset, then the clip: where the dashpot dominates the trial force the
        // reset alone can stretch the spring past what the Coulomb limit lets it hold,
        // creating elastic energy no force did work for (docs/model.md 3, revised).
        let mut s_slip = -(ft + gamma_t * ut) / kt;
        let cap = limit / kt;
        let l2 = s_slip.length_squared();
        if l2 > cap * cap {
            s_slip *= cap / l2.sqrt();
        }
        (ft, s_slip)
    } else {
        (trial, s)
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

/// The work (J) a bond does against separation from contact to rupture: the integral of
/// paper eq. (5) over `0..d_rupt`, `kappa Rg lambda (1 - exp(-d_rupt/lambda))`.
pub fn capillary_work(kappa: f64, rg: f64, lambda: f64, d_rupt: f64) -> f64 {
    kappa * rg * lambda * (-(-d_rupt / lambda).exp_m1())
}

/// Paper eqs. (8)-(10), docs/model.md 5: the lubrication coefficient `c_lub = F_v / v_n`
/// (N s/m) at gap `delta`, with the asperity cut-off `delta0`.
#[inline(always)]
pub fn lubrication_coefficient(rg: f64, viscosity: f64, delta: f64, delta0: f64) -> f64 {
    1.5 * PI * rg * rg * viscosity / (delta.max(0.0) + delta0)
}

/// docs/model.md 4: the liquid of a bond, `L_i/n_i + L_j/n_j` (m^3).
#[inline(always)]
pub fn bond_volume(li: f64, ni: u32, lj: f64, nj: u32) -> f64 {
    liquid_share(li, ni) + liquid_share(lj, nj)
}

/// docs/model.md 4: what each of a particle's `n` bonds takes of its liquid `L`, `L/n`
/// (m^3; the CPU engine keeps it per particle, so a bond's volume is the sum of its
/// ends' shares, the bits of `bond_volume`).
#[inline(always)]
pub fn liquid_share(l: f64, n: u32) -> f64 {
    l / n as f64
}

/// Static radii of a pair (docs/model.md 2): geometric mean, harmonic mean and ratio >= 1.
#[derive(Debug, Clone, Copy)]
pub struct PairRadii {
    pub rg: f64,
    pub rh: f64,
    pub ratio: f64,
}

#[inline(always)]
pub fn pair_radii(radius_i: f64, radius_j: f64) -> PairRadii {
    let (a, b) = if radius_i <= radius_j { (radius_i, radius_j) } else { (radius_j, radius_i) };
    PairRadii { rg: (a * b).sqrt(), rh: 2.0 * a * b / (a + b), ratio: b / a }
}

/// Coefficient of restitution of the linear spring-dashpot for damping ratio `zeta`
/// (the closed form the head-on test checks).
pub fn restitution(zeta: f64) -> f64 {
    (-zeta * PI / (1.0 - zeta * zeta).sqrt()).exp()
}

/// Undamped collision time `pi sqrt(m_eff / kn)` (s), docs/model.md 6.
pub fn collision_time(m_eff: f64, kn: f64) -> f64 {
    PI * (m_eff / kn).sqrt()
}

/// Mass of a sphere (kg).
pub fn sphere_mass(density: f64, radius: f64) -> f64 {
    density * sphere_volume(radius)
}

/// Volume of a sphere (m^3).
pub fn sphere_volume(radius: f64) -> f64 {
    4.0 / 3.0 * PI * radius * radius * radius
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_damping_tends_to_explicit_for_small_steps() {
        // c dt/m = 1e-6: the first-order term dominates, relative difference ~ x/2 = 5e-7.
        let c = effective_damping(1.0, 1.0, 1e-6, Viscous::Exponential);
        assert!((c - 1.0).abs() < 1e-6, "{c}");
        // Large c dt/m: the exponential form saturates at m/dt (never reverses velocity).
        let c = effective_damping(1e3, 1.0, 1.0, Viscous::Exponential);
        assert!((c - 1.0).abs() < 1e-12);
    }

    #[test]
    fn pair_kinematics_is_antisymmetric() {
        let ri = DVec3::new(0.1, 0.2, -0.3);
        let rj = DVec3::new(0.1 + 1.9e-3, 0.2 + 3e-4, -0.3 - 1e-4);
        let (vi, vj) = (DVec3::new(0.3, -0.1, 0.2), DVec3::new(-0.2, 0.05, 0.01));
        let (wi, wj) = (DVec3::new(10.0, 3.0, -2.0), DVec3::new(-5.0, 1.0, 8.0));
        let a = pair_kinematics(ri, rj, vi, vj, wi, wj, 1e-3, 0.9e-3);
        let b = pair_kinematics(rj, ri, vj, vi, wj, wi, 0.9e-3, 1e-3);
        assert_eq!(a.n, -b.n);
        assert_eq!(a.ut, -b.ut);
        assert_eq!(a.vn, b.vn);
        assert_eq!(a.delta, b.delta);
    }

    #[test]
    fn coulomb_limit_caps_the_tangential_force() {
        let n = DVec3::Z;
        let (ft, xi) = tangential_force(DVec3::ZERO, DVec3::X, n, 1.0, 10.0, 0.0, 0.5, 2.0);
        assert!((ft.length() - 1.0).abs() < 1e-15);
        // Slip: the spring is reset to what reproduces the capped force.
        assert!((-10.0 * xi - ft).length() < 1e-15);
    }

    #[test]
    fn capillary_force_is_continuous_at_contact() {
        let f0 = capillary_force(1.0, 1.0, -1e-300, 0.1, 1.0);
        let f1 = capillary_force(1.0, 1.0, 0.0, 0.1, 1.0);
        assert_eq!(f0, f1);
        assert_eq!(capillary_force(1.0, 1.0, 1.0000001, 0.1, 1.0), 0.0);
    }
}

/// A listed pair's constants, fixed while it is listed: the effective mass, the applied
/// normal and tangential dashpots of its contact (docs/model.md 6: `effective_damping` of
/// `gamma_n` at `m_eff` and of `gamma_t` at `2/7 m_eff`) and `sqrt(R_i R_j)`.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct PairConstants {
    pub meff: f64,
    pub gn: f64,
    pub gt: f64,
    pub rg: f64,
}

/// A bond's bridge at its current volume (docs/model.md 5): `lambda` and the rupture
/// distance.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Bridge {
    pub d_rupt: f64,
    pub lambda: f64,
}

/// A contact's forces (docs/model.md 3): the normal force, the tangential force on i and
/// the new spring.
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    pub fnc: f64,
    pub ft: DVec3,
    pub xi: DVec3,
}

/// docs/model.md 3 for one contact, between two particles or a particle and a wall: the
/// normal spring-dashpot with the applied dashpot `gn`, and the tangential one with `gt`
/// and the Coulomb limit from that normal force. `xi` is the previous step's spring.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn contact_force(
    prm: &LawParams,
    n: DVec3,
    delta: f64,
    ut: DVec3,
    vn: f64,
    gn: f64,
    gt: f64,
    xi: DVec3,
) -> Contact {
    let fnc = normal_contact_force(prm.kn, gn, delta, vn, prm.clamp_normal);
    let (ft, xi) = tangential_force(xi, ut, n, prm.dt, prm.kt, gt, prm.friction, fnc);
    Contact { fnc, ft, xi }
}

/// What the combined law gives a pair: the scalar normal force (`> 0` repulsive: on i
/// `-f_normal n + ft`), the tangential force on i, the new spring, and whether the pair
/// is in contact.
#[derive(Debug, Clone, Copy)]
pub struct PairForce {
    pub f_normal: f64,
    pub ft: DVec3,
    pub xi: DVec3,
    pub contact: bool,
}

/// docs/model.md 3-6 combined for a listed pair, the one place both engines' pair loops
/// call (`pair_force` in shaders/laws.wgsl is its twin): the contact of section 3 while
/// the spheres overlap; with a bridge, the capillary force of section 5 and the
/// lubrication of section 4. Dashpot and lubrication act on the same normal speed, so
/// under the exponential treatment (section 6) the saturation applies to their sum and
/// is shared in proportion. Apart, the spring is deleted. Under the split treatment the
/// dashpots and the lubrication are left out here (`PairConstants` holds no dashpot; the
/// spring slips against `kn (-delta)`) and applied by `pair_damping` after the step's
/// forces.
#[inline(always)]
pub fn pair_force(
    prm: &LawParams,
    kin: &PairKinematics,
    c: &PairConstants,
    bridge: Option<Bridge>,
    xi: DVec3,
) -> PairForce {
    let c_lub = match bridge {
        Some(_) if prm.viscosity > 0.0 && prm.viscous != Viscous::Split => {
            lubrication_coefficient(c.rg, prm.viscosity, kin.delta, prm.delta0)
        }
        _ => 0.0,
    };
    let mut c_lub_eff = 0.0;
    let mut out = PairForce { f_normal: 0.0, ft: DVec3::ZERO, xi: DVec3::ZERO, contact: false };
    if kin.delta < 0.0 {
        let gn = if c_lub > 0.0 && prm.viscous == Viscous::Exponential {
            let sum = prm.gamma_n + c_lub;
            let ce = effective_damping(sum, c.meff, prm.dt, prm.viscous);
            c_lub_eff = ce * c_lub / sum;
            ce * prm.gamma_n / sum
        } else {
            c_lub_eff = c_lub;
            c.gn
        };
        let k = contact_force(prm, kin.n, kin.delta, kin.ut, kin.vn, gn, c.gt, xi);
        out.ft = k.ft;
        out.xi = k.xi;
        out.contact = true;
        out.f_normal += k.fnc;
    } else if c_lub > 0.0 {
        c_lub_eff = effective_damping(c_lub, c.meff, prm.dt, prm.viscous);
    }
    if let Some(b) = bridge {
        out.f_normal += capillary_force(prm.kappa, c.rg, kin.delta, b.lambda, b.d_rupt);
        out.f_normal += c_lub_eff * kin.vn;
    }
    out
}

/// What the split treatment's damping update gives one pair over a step (docs/model.md 6,
/// split): the normal impulse `jn` (N s, `> 0` repulsive: on i `-jn n`, on j `+jn n`) and
/// the tangential impulse on i `jt` (on j `-jt`; the torque impulse on a member is its
/// radius times `n x jt`).
#[derive(Debug, Clone, Copy, Default)]
pub struct DampingImpulse {
    pub jn: f64,
    pub jt: DVec3,
}

/// docs/model.md 6, split: the dissipative terms of one pair or wall contact over a step,
/// applied as an exact update of its relative velocity. `kin` is taken at the full-step
/// velocities; `m` the pair's effective mass (each member lending `m_i/n_i` of its mass, `n_i`
/// its damped pairs, so that the updates of all pairs added together never add kinetic
/// energy); `bonded` whether a bridge's lubrication acts; `rg` is `sqrt(R_i R_j)`; `spring`
/// the tangential spring force on i of the force pass, `-kt xi` (N).
///
/// Normal: the dashpot (in contact) and the lubrication at the current gap together,
/// `v_n -> v_n exp(-c dt/m)`. Tangential (in contact): `u_t -> u_t exp(-gamma_t dt/m_t)`,
/// `m_t = 2/7 m` (solid spheres, rotation included), scaled down (never reversed, so never
/// adding energy) just so far that spring and dashpot together stay within `mu` times the
/// contact's normal impulse (its spring's `kn (-delta) dt` plus the dashpot's share of
/// `jn`; section 3's Coulomb limit on the total over a step). With `clamp_normal` the
/// contact's normal impulse is not attractive.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn pair_damping(
    prm: &LawParams,
    dt: f64,
    kin: &PairKinematics,
    m: f64,
    bonded: bool,
    rg: f64,
    spring: DVec3,
) -> DampingImpulse {
    let c = damping_coefficients(prm, kin, bonded, rg);
    let f = damping_factors(prm, dt, m, c, kin.delta < 0.0);
    pair_damping_from(prm, dt, kin, m, c, f, spring)
}

/// `pair_damping`'s coefficients: the contact's dashpot `gamma_n` (0 apart) and the sum
/// of it and the bridge's lubrication at the current gap (N s/m).
#[inline(always)]
pub fn damping_coefficients(prm: &LawParams, kin: &PairKinematics, bonded: bool, rg: f64) -> (f64, f64) {
    let c_dash = if kin.delta < 0.0 { prm.gamma_n } else { 0.0 };
    let c_lub = if bonded && prm.viscosity > 0.0 {
        lubrication_coefficient(rg, prm.viscosity, kin.delta, prm.delta0)
    } else {
        0.0
    };
    (c_dash, c_dash + c_lub)
}

/// `pair_damping`'s decays over `dt`, `exp(-x) - 1` of the normal update (`x = c dt/m`)
/// and, in `contact`, of the tangential one (`x = gamma_t dt/m_t`); 0 where nothing
/// damps. Functions of the pair's mass and coefficients alone, so an engine may keep them
/// while those stay the same.
#[inline(always)]
pub fn damping_factors(prm: &LawParams, dt: f64, m: f64, (_, c): (f64, f64), contact: bool) -> (f64, f64) {
    // -expm1 keeps full precision when the exponent is tiny.
    let en = if c > 0.0 { (-c * dt / m).exp_m1() } else { 0.0 };
    let et = if contact && prm.gamma_t > 0.0 {
        let mt = 2.0 / 7.0 * m;
        (-prm.gamma_t * dt / mt).exp_m1()
    } else {
        0.0
    };
    (en, et)
}

/// `pair_damping` from its coefficients `(c_dash, c)` and decays `(en, et)`.
#[inline(always)]
pub fn pair_damping_from(
    prm: &LawParams,
    dt: f64,
    kin: &PairKinematics,
    m: f64,
    (c_dash, c): (f64, f64),
    (en, et): (f64, f64),
    spring: DVec3,
) -> DampingImpulse {
    let contact = kin.delta < 0.0;
    let mut out = DampingImpulse::default();
    if c > 0.0 {
        // m v_n (1 - exp(-c dt/m))
        out.jn = -(m * kin.vn) * en;
    }
    if !contact {
        return out;
    }
    let fel = prm.kn * (-kin.delta) * dt;
    let mut jn_dash = if c > 0.0 { out.jn * (c_dash / c) } else { 0.0 };
    if prm.clamp_normal && fel + jn_dash < 0.0 {
        out.jn -= fel + jn_dash;
        jn_dash = -fel;
    }
    if prm.gamma_t > 0.0 {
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
