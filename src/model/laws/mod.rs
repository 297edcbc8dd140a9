//! The force laws of `docs/model.md`, as pure functions, cut into sub-models the way
//! LAMMPS's GRANULAR package cuts them (`gran_sub_mod_*`): `normal`, `damping`,
//! `tangential`, `rolling`, `capillary`, `lubrication`, a file each, each owning its
//! parameters (`LawParams`, host side), its pair constants (`PairConstants`, made once
//! per pair by `pair_constants`), its contact history and the collision time and stiffness
//! bound the stability rules read. This file combines them once, for pairs and for walls
//! (a wall is a sphere of infinite radius and mass: `wall_constants`), as LAMMPS's
//! `granular_model.cpp` does: `contact` (the contact of section 3, written once over the
//! number type `real::Real`, so that the CPU engine's four-lane dry contacts are this
//! function), `pair_force` (a listed pair: contact, bridge, lubrication).
//!
//! Every engine and every closed-form test calls these and nothing else, so the law lives
//! in one place per language (`shaders/laws/*.wgsl` are the twins, tests/gpu_laws.rs holds
//! them equal). Sign convention (docs/model.md 2): a scalar normal force `F > 0` is
//! repulsive; the force on particle i is `-F n`, on j `+F n`, with `n` pointing from i to j.

pub mod capillary;
pub mod damping;
pub mod lubrication;
pub mod normal;
pub mod real;
pub mod rolling;
pub mod tangential;

pub use capillary::{
    capillary_force, capillary_kappa, capillary_lambda, capillary_work, rupture_distance, willett_force, willett_work,
    CapillaryModel,
};
pub use damping::{
    coulomb_share, damping_coefficients, damping_factors, effective_damping, pair_damping, pair_damping_from,
    restitution, split_mass, DampingCoefficients, DampingImpulse, DampingModel,
};
pub use lubrication::lubrication_coefficient;
pub use normal::{normal_contact_force, spring_collision_time as collision_time, NormalModel};
pub use rolling::RollingModel;
pub use tangential::{tangential_force, TangentialModel};

use glam::DVec3;
use real::{Pick, Real, V3};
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
/// material, liquid, time step and gravity (`LawParams::new` in `model::material`), with
/// the sub-models chosen and their parameters.
#[derive(Debug, Clone)]
pub struct LawParams {
    pub normal: NormalModel,
    pub damping: DampingModel,
    pub tangential: TangentialModel,
    pub rolling: RollingModel,
    pub capillary: CapillaryModel,
    /// linear: N/m
    pub kn: f64,
    pub kt: f64,
    /// dashpot: N s/m
    pub gamma_n: f64,
    pub gamma_t: f64,
    /// hertz: the effective modulus `E*` (Pa); mindlin: the effective shear modulus `G*`
    pub e_star: f64,
    pub g_star: f64,
    /// restitution: `damping::restitution_factor(e)`
    pub beta: f64,
    /// epsd: `mu_r`
    pub rolling_friction: f64,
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

impl LawParams {
    /// Whether a sub-model reads the overlap's square root (Hertz's stiffness, Mindlin's,
    /// the restitution's dashpot).
    #[inline(always)]
    pub fn needs_root(&self) -> bool {
        self.normal == NormalModel::Hertz
            || self.tangential == TangentialModel::Mindlin
            || self.damping == DampingModel::Restitution
    }

    /// Whether a contact is damped at all (a dashpot, or a restitution below 1).
    pub fn damps_contacts(&self) -> bool {
        match self.damping {
            DampingModel::Dashpot => self.gamma_n > 0.0 || self.gamma_t > 0.0,
            DampingModel::Restitution => self.beta > 0.0,
        }
    }

    /// `sqrt(-delta)` where a sub-model reads it (`needs_root`), else 0: what the
    /// sub-models' overlap-dependent stiffnesses and dashpots take as `sq`.
    #[inline(always)]
    pub fn overlap_root<F: Real>(&self, delta: F) -> F {
        if self.needs_root() {
            (-delta).sqrt()
        } else {
            F::splat(0.0)
        }
    }

    /// Whether contacts carry a rolling torque.
    #[inline(always)]
    pub fn rolls(&self) -> bool {
        self.rolling != RollingModel::None
    }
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
    let (n, delta) = geometry(ri.into(), rj.into(), radius_i, radius_j);
    (n.into(), delta)
}

/// `pair_geometry` in the laws' number type.
#[inline(always)]
pub fn geometry<F: Real>(ri: V3<F>, rj: V3<F>, radius_i: F, radius_j: F) -> (V3<F>, F) {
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
    let (vn, ut) = motion(n.into(), (vi.into(), vj.into()), (wi.into(), wj.into()), (radius_i, radius_j));
    PairKinematics { n, delta, vn, ut: ut.into() }
}

/// `pair_motion` in the laws' number type: the approach speed and tangential velocity.
#[inline(always)]
pub fn motion<F: Real>(n: V3<F>, (vi, vj): (V3<F>, V3<F>), (wi, wj): (V3<F>, V3<F>), (ri, rj): (F, F)) -> (F, V3<F>) {
    let u = (vi + wi.cross(n.scale(ri))) - (vj + wj.cross(n.scale(-rj)));
    let vn = u.dot(n);
    (vn, u - n.scale(vn))
}

/// docs/model.md 2: effective mass `m_i m_j / (m_i + m_j)` (kg); symmetric in i, j.
#[inline(always)]
pub fn effective_mass(mi: f64, mj: f64) -> f64 {
    mi * mj / (mi + mj)
}

/// A pair's constants, fixed while it is listed (made by `pair_constants`, or for a wall
/// by `wall_constants`), in the number type of the laws: the effective mass, the normal
/// and tangential stiffness and dashpot constants of its sub-models (`normal::
/// stiffness_constant`, `damping::normal_constant`, `tangential::constants`: the linear
/// law's `kn`, `kt` and applied dashpots; Hertz-Mindlin's prefactors of `sqrt(ov)` and
/// `ov^(1/4)`), `sqrt(R_i R_j)` (lubrication), the rolling radius `R_i R_j / (R_i + R_j)`
/// and the capillary law's radius.
///
/// A checkpoint holds `meff`, `gn`, `gt` and `rg` (its layout since format 4); the others
/// are made again from the radii when it is restored.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct PairConstants<F = f64> {
    pub meff: F,
    pub gn: F,
    pub gt: F,
    pub rg: F,
    #[serde(skip)]
    pub kn: F,
    #[serde(skip)]
    pub kt: F,
    #[serde(skip)]
    pub reff: F,
    #[serde(skip)]
    pub rcap: F,
}

/// The constants of a pair of masses `mi`, `mj` and radii `ri`, `rj`.
pub fn pair_constants(prm: &LawParams, (mi, mj): (f64, f64), (ri, rj): (f64, f64)) -> PairConstants {
    let meff = effective_mass(mi, mj);
    let rstar = rolling::rolling_radius(ri, Some(rj));
    let rg = pair_radii(ri, rj).rg;
    constants_of(prm, meff, rstar, (rg, capillary::bridge_radius(prm.capillary, rg, (ri, rj))))
}

/// The constants of a sphere of mass `m` and radius `r` against a wall (infinite mass and
/// radius: `m_eff = m`, `R* = R`; walls are dry, so no bridge radius).
pub fn wall_constants(prm: &LawParams, m: f64, r: f64) -> PairConstants {
    constants_of(prm, m, rolling::rolling_radius(r, None), (r, 0.0))
}

fn constants_of(prm: &LawParams, meff: f64, rstar: f64, (rg, rcap): (f64, f64)) -> PairConstants {
    let (kt, gt) = tangential::constants(prm, meff, rstar);
    PairConstants {
        meff,
        gn: damping::normal_constant(prm, meff, rstar),
        gt,
        rg,
        kn: normal::stiffness_constant(prm, rstar),
        kt,
        reff: rstar,
        rcap,
    }
}

/// A bond's bridge at its current volume (docs/model.md 4): the rupture distance and the
/// capillary law's decay length.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Bridge {
    pub d_rupt: f64,
    pub lambda: f64,
}

/// One contact's state, in the number type of the laws: its normal, gap, approach speed
/// and tangential velocity (`PairKinematics`), its spring, its constants, and with a
/// rolling sub-model the relative spin `w_i - w_j` and the last rolling torque.
#[derive(Clone, Copy)]
pub struct ContactIn<F> {
    pub n: V3<F>,
    pub delta: F,
    pub vn: F,
    pub ut: V3<F>,
    pub xi: V3<F>,
    pub c: PairConstants<F>,
    pub rolling: Option<(V3<F>, V3<F>)>,
}

impl ContactIn<f64> {
    /// One contact's state from its kinematics, constants, history and relative spin.
    #[inline(always)]
    pub fn of(prm: &LawParams, kin: &PairKinematics, c: &PairConstants, h: History, wr: DVec3) -> ContactIn<f64> {
        ContactIn {
            n: kin.n.into(),
            delta: kin.delta,
            vn: kin.vn,
            ut: kin.ut.into(),
            xi: h.xi.into(),
            c: *c,
            rolling: prm.rolls().then(|| (wr.into(), h.roll.into())),
        }
    }
}

/// A contact's forces (docs/model.md 3): the normal force, the tangential force on i, the
/// new spring, and the rolling torque `M` (on i `-M`, on j `+M`; zero without rolling).
#[derive(Clone, Copy)]
pub struct ContactOut<F> {
    pub fnc: F,
    pub ft: V3<F>,
    pub xi: V3<F>,
    pub roll: V3<F>,
}

/// docs/model.md 3 for one contact (`delta < 0`), between two particles or a particle and
/// a wall: the normal sub-model's force with the damping sub-model's dashpot (`gn`: an
/// applied normal dashpot that replaces it, as a bridge's lubrication shares it), the
/// tangential spring-dashpot with the Coulomb limit from that normal force, the rolling
/// torque. Written once over `Real`: `f64` for one contact, lanes for four.
#[inline(always)]
pub fn contact<F: Real + Pick<F>>(prm: &LawParams, a: &ContactIn<F>, gn: Option<F>) -> ContactOut<F> {
    let sq = prm.overlap_root(a.delta);
    let kn = normal::stiffness(prm, &a.c, sq);
    let gn = match gn {
        Some(g) => g,
        None => damping::normal_applied(prm, &a.c, sq),
    };
    let fnc = normal::normal_force(kn, gn, a.delta, a.vn, prm.clamp_normal);
    let kt = tangential::stiffness(prm, &a.c, sq);
    let gt = tangential::applied_damping(prm, &a.c, sq);
    let (ft, xi) = tangential::tangential(a.xi, a.ut, a.n, prm.dt, kt, gt, prm.friction, fnc);
    let roll = match a.rolling {
        Some((wr, old)) => rolling::rolling_torque(prm, (kn, fnc), a.c.reff, wr, a.n, old),
        None => V3::splat(0.0),
    };
    ContactOut { fnc, ft, xi, roll }
}

/// A contact's history between steps: the tangential spring and the rolling torque.
#[derive(Debug, Clone, Copy, Default)]
pub struct History {
    pub xi: DVec3,
    pub roll: DVec3,
}

/// What the combined law gives a pair: the scalar normal force (`> 0` repulsive: on i
/// `-f_normal n + ft`), the tangential force on i, the new history, and whether the pair
/// is in contact.
#[derive(Debug, Clone, Copy)]
pub struct PairForce {
    pub f_normal: f64,
    pub ft: DVec3,
    pub xi: DVec3,
    pub roll: DVec3,
    pub contact: bool,
}

/// docs/model.md 3-6 combined for a listed pair, the one place both engines' pair loops
/// call (`pair_force` in shaders/laws.wgsl is its twin): the contact of section 3 while
/// the spheres overlap; with a bridge, the capillary force of section 4 and the
/// lubrication of section 5. Dashpot and lubrication act on the same normal speed, so
/// under the exponential treatment (section 6) the saturation applies to their sum and
/// is shared in proportion. Apart, the history is deleted. Under the split treatment the
/// dashpots and the lubrication are left out here (the applied dashpots are 0; the spring
/// slips against the elastic force) and applied by `pair_damping` after the step's forces.
/// `wr` is the relative spin `w_i - w_j` (read by a rolling sub-model).
#[inline(always)]
pub fn pair_force(
    prm: &LawParams,
    kin: &PairKinematics,
    c: &PairConstants,
    bridge: Option<Bridge>,
    h: History,
    wr: DVec3,
) -> PairForce {
    let c_lub = match bridge {
        Some(_) if prm.viscosity > 0.0 && prm.viscous != Viscous::Split => {
            lubrication_coefficient(c.rg, prm.viscosity, kin.delta, prm.delta0)
        }
        _ => 0.0,
    };
    let mut c_lub_eff = 0.0;
    let mut out = PairForce { f_normal: 0.0, ft: DVec3::ZERO, xi: DVec3::ZERO, roll: DVec3::ZERO, contact: false };
    if kin.delta < 0.0 {
        let gn = if c_lub > 0.0 && prm.viscous == Viscous::Exponential {
            let sq = prm.overlap_root(kin.delta);
            let gamma_n = damping::normal_physical(prm, c, sq);
            let sum = gamma_n + c_lub;
            let ce = effective_damping(sum, c.meff, prm.dt, prm.viscous);
            c_lub_eff = ce * c_lub / sum;
            Some(ce * gamma_n / sum)
        } else {
            c_lub_eff = c_lub;
            None
        };
        let k = contact(prm, &ContactIn::of(prm, kin, c, h, wr), gn);
        out.ft = k.ft.into();
        out.xi = k.xi.into();
        out.roll = k.roll.into();
        out.contact = true;
        out.f_normal += k.fnc;
    } else if c_lub > 0.0 {
        c_lub_eff = effective_damping(c_lub, c.meff, prm.dt, prm.viscous);
    }
    if let Some(b) = bridge {
        out.f_normal += capillary::bridge_force(prm.capillary, prm.kappa, c.rcap, kin.delta, &b);
        out.f_normal += c_lub_eff * kin.vn;
    }
    out
}

/// A wall contact's forces (docs/model.md 8): the contact with the wall's constants, its
/// normal `n` (from the sphere to the wall), gap, approach speed and tangential velocity
/// (the wall's velocity at the contact point taken off), the sphere's spin relative to the
/// wall's `wr`, and its history.
#[inline(always)]
pub fn wall_contact(
    prm: &LawParams,
    c: &PairConstants,
    kin: &PairKinematics,
    h: History,
    wr: DVec3,
) -> ContactOut<f64> {
    contact(prm, &ContactIn::of(prm, kin, c, h, wr), None)
}

/// The elastic energy (J) of a contact of constants `c` at gap `delta < 0` with spring
/// `xi`: its normal sub-model's and `kt |xi|^2 / 2` at this overlap.
pub fn contact_energy(prm: &LawParams, c: &PairConstants, delta: f64, xi: DVec3) -> f64 {
    let ov = -delta;
    let sq = prm.overlap_root(delta);
    normal::elastic_energy(prm, c.kn, ov) + 0.5 * tangential::stiffness(prm, c, sq) * xi.length_squared()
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
