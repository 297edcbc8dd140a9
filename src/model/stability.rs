//! Start-up stability report and refusal (docs/model.md 6).
//!
//! The limits of an explicit update of a pair of effective mass `m`: spring
//! `dt < 2 sqrt(m/kn)`, dashpot `dt < 2 m/gamma_n`, lubrication `dt < 2 m/c_lub`.
//! Over a set of radii the smallest margin of the spring and dashpot is at the two
//! smallest particles. `m_eff / c_lub ~ Ri^2 Rj^2/(Ri^3 + Rj^3)` is not monotonic in the
//! radii, but its minimum over a box of radii lies at a corner, so the lubrication limit
//! is the minimum over the pairs of the smallest and largest wet radius (for one size
//! it is exactly docs/model.md's `2 m_eff,min / c_lub,max`).

use crate::model::laws::{self, Viscous};
use crate::model::material::{Liquid, Material};
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct Margins {
    /// s, time step in use
    pub dt: f64,
    /// s, `2 sqrt(m_eff,min / kn)`
    pub spring_limit: f64,
    /// s, `2 m_eff,min / gamma_n` (None when gamma_n = 0)
    pub dashpot_limit: Option<f64>,
    /// s, `2 m_eff / c_lub,max` over wet pairs (None without wet pairs or viscosity)
    pub lubrication_limit: Option<f64>,
    /// s, `2 m_eff / (gamma_n + c_lub,max)` over wet pairs: in contact the explicit
    /// update applies the dashpot and lubrication together (None without wet pairs or
    /// viscosity). Measured by `wetdem stress`: the separate limits let through dts that
    /// blow up (docs/stability.md).
    pub wet_contact_limit: Option<f64>,
    /// s, collision time of the smallest pair
    pub collision_time: f64,
    /// s, collision time of the smallest particle with a wall (None without a drum)
    pub wall_collision_time: Option<f64>,
    /// `collision_time / dt`
    pub steps_per_collision: f64,
    /// `wall_collision_time / dt`
    pub steps_per_wall_collision: Option<f64>,
    /// `(w dt)^2 + 2 (c/m) dt` of the smallest pair's normal spring-dashpot, with the
    /// dashpot as applied (explicit or exponential); velocity Verlet with a half-step
    /// dashpot is stable only below 4 (see `oscillator_index`); refused from
    /// `NORMAL_INDEX_LIMIT` on
    pub normal_index: f64,
    /// the same for the tangential spring-dashpot, effective mass `2/7 m_eff`; refused
    /// from `INDEX_LIMIT` on
    pub tangential_index: f64,
    pub warnings: Vec<String>,
}

/// Stability index of velocity Verlet on `m x'' = -k x - c x'` with the dashpot taking
/// the half-step velocity. One step maps (x, v_half) by [[1, h], [-h w^2, 1 - h c/m -
/// h^2 w^2]]: determinant 1 - h c/m, trace 2 - h c/m - h^2 w^2, so (Jury) it is stable iff
/// 0 < h c/m < 2 and `(w h)^2 + 2 h c/m < 4`. The spring limit (w h < 2) and the dashpot
/// limit (h c/m < 2) of docs/model.md 6 are each necessary, not sufficient: measured, the dry
/// drum at dt = 1e-7 s with the explicit tangential dashpot (index 4.2) pumps energy into
/// the particles' spins, while the exponential one (index 2.7) settles.
/// The tangential index from which a dt is refused: below the one-contact bound 4,
/// since a particle held by several contacts has stiffer modes (measured before the slip
/// clip of docs/model.md 3: beds blew up from 3.73; docs/stability.md).
pub const INDEX_LIMIT: f64 = 3.5;
/// The normal index from which a dt is refused. Re-measured with the slip clip
/// (docs/stability.md, 2026-12-15): the tangential spring no longer fails first; beds
/// blew up from a normal index of 3.1 (the wet 10 um bed at t_col/3, the 1 mm bed with
/// explicit dashpots at t_col/2.25) and every run at 2.9 or less was stable.
pub const NORMAL_INDEX_LIMIT: f64 = 3.0;

pub fn oscillator_index(k: f64, c: f64, m: f64, dt: f64, viscous: Viscous) -> f64 {
    let c = laws::effective_damping(c, m, dt, viscous);
    (k / m) * dt * dt + 2.0 * c * dt / m
}

/// What the margins depend on.
pub struct StabilityInput<'a> {
    pub radius: &'a [f64],
    pub wet: &'a [bool],
    pub density: f64,
    pub kn: f64,
    pub gamma_n: f64,
    /// N/m
    pub kt: f64,
    /// N s/m
    pub gamma_t: f64,
    pub viscosity: f64,
    /// m
    pub delta0: f64,
    pub has_drum: bool,
    pub viscous: Viscous,
}

impl<'a> StabilityInput<'a> {
    /// The input of a scene's material and liquid for particles of these radii and wet
    /// flags, smallest diameter `d_min` (m).
    pub fn new(
        m: &Material,
        l: &Liquid,
        radius: &'a [f64],
        wet: &'a [bool],
        d_min: f64,
        has_drum: bool,
        viscous: Viscous,
    ) -> StabilityInput<'a> {
        StabilityInput {
            radius,
            wet,
            density: m.density,
            kn: m.kn,
            gamma_n: m.gamma_n,
            kt: m.kt,
            gamma_t: m.gamma_t,
            viscosity: l.viscosity,
            delta0: l.asperity * d_min,
            has_drum,
            viscous,
        }
    }
}

fn min_max(it: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    it.fold(None, |acc, r| match acc {
        None => Some((r, r)),
        Some((a, b)) => Some((a.min(r), b.max(r))),
    })
}

/// The smallest collision time of the scene (s): the two smallest particles.
pub fn smallest_collision_time(s: &StabilityInput) -> f64 {
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m = laws::sphere_mass(s.density, rmin);
    if s.radius.len() >= 2 {
        laws::collision_time(0.5 * m, s.kn)
    } else {
        laws::collision_time(m, s.kn)
    }
}

pub fn margins(s: &StabilityInput, dt: f64) -> Margins {
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m_min = laws::sphere_mass(s.density, rmin);
    let meff_min = if s.radius.len() >= 2 { 0.5 * m_min } else { m_min };
    let spring_limit = 2.0 * (meff_min / s.kn).sqrt();
    let dashpot_limit = (s.gamma_n > 0.0).then(|| 2.0 * meff_min / s.gamma_n);
    let wet_radii = min_max(s.radius.iter().zip(s.wet).filter(|(_, &w)| w).map(|(&r, _)| r));
    let n_wet = s.wet.iter().filter(|&&w| w).count();
    let wet_limit = |extra: f64| match wet_radii {
        Some((a, b)) if n_wet >= 2 && s.viscosity > 0.0 => {
            let lim = |ri: f64, rj: f64| {
                let meff = laws::effective_mass(laws::sphere_mass(s.density, ri), laws::sphere_mass(s.density, rj));
                2.0 * meff / (extra + laws::lubrication_coefficient((ri * rj).sqrt(), s.viscosity, 0.0, s.delta0))
            };
            Some(lim(a, a).min(lim(a, b)).min(lim(b, b)))
        }
        _ => None,
    };
    let lubrication_limit = wet_limit(0.0);
    let wet_contact_limit = wet_limit(s.gamma_n).filter(|_| s.gamma_n > 0.0);
    let collision_time = laws::collision_time(meff_min, s.kn);
    let wall_collision_time = s.has_drum.then(|| laws::collision_time(m_min, s.kn));
    let steps_per_collision = collision_time / dt;
    let steps_per_wall_collision = wall_collision_time.map(|t| t / dt);
    let normal_index = oscillator_index(s.kn, s.gamma_n, meff_min, dt, s.viscous);
    let tangential_index = oscillator_index(s.kt, s.gamma_t, 2.0 / 7.0 * meff_min, dt, s.viscous);
    let mut warnings = Vec::new();
    // An index at or above its limit is refused (`refusal`); with allow_unstable the
    // run records that refusal's message as its warning.
    if steps_per_collision < 10.0 {
        warnings.push(format!(
            "a collision of the smallest pair spans only {steps_per_collision:.2} steps (t_col = {collision_time:.3e} s, dt = {dt:.3e} s); \
             fewer than 10 steps per collision misrepresents the contact (docs/model.md 6): dt <= {:.3e} s gives 20",
            collision_time / 20.0
        ));
    }
    if let Some(sw) = steps_per_wall_collision {
        if sw < 10.0 {
            warnings.push(format!("a wall collision spans only {sw:.2} steps"));
        }
    }
    Margins {
        dt,
        spring_limit,
        dashpot_limit,
        lubrication_limit,
        wet_contact_limit,
        collision_time,
        wall_collision_time,
        steps_per_collision,
        steps_per_wall_collision,
        normal_index,
        tangential_index,
        warnings,
    }
}

/// Refuse a dt beyond the spring limit, (explicit dashpots) a viscous limit, or with a
/// spring-dashpot index of 4 or more.
/// Returns the message naming the limit and a dt that passes.
pub fn refusal(m: &Margins, viscous: Viscous) -> Option<String> {
    let suggest = |limit: f64| {
        let pass = (0.5 * limit).min(m.collision_time / 20.0);
        format!("time.dt = {pass:.3e} (or time.dt = \"auto\") would pass")
    };
    if m.dt > m.spring_limit {
        return Some(format!(
            "time.dt = {:.3e} s exceeds the spring stability limit 2 sqrt(m_eff,min/kn) = {:.3e} s (docs/model.md 6); {}; \
             time.allow_unstable = true runs it anyway",
            m.dt,
            m.spring_limit,
            suggest(m.spring_limit)
        ));
    }
    if viscous == Viscous::Explicit {
        for (name, lim) in [
            ("dashpot limit 2 m_eff,min/gamma_n", m.dashpot_limit),
            ("lubrication limit 2 m_eff/c_lub,max", m.lubrication_limit),
            ("wet-contact limit 2 m_eff/(gamma_n + c_lub,max)", m.wet_contact_limit),
        ] {
            if let Some(lim) = lim {
                if m.dt > lim {
                    return Some(format!(
                        "time.dt = {:.3e} s exceeds the {name} = {lim:.3e} s of the explicit viscous update (docs/model.md 6): \
                         the dashpot would reverse relative velocities and pump energy in; {}, or time.viscous = \"exponential\"; \
                         time.allow_unstable = true runs it anyway",
                        m.dt,
                        suggest(lim)
                    ));
                }
            }
        }
    }
    // Measured by `wetdem stress` (docs/stability.md): the spring limit alone let t_col/2
    // through, which blew up in all three swept beds. So the indices are refused too:
    // the tangential one from 3.5, the normal one from 3.0 (`NORMAL_INDEX_LIMIT`).
    for (name, index, limit) in
        [("tangential", m.tangential_index, INDEX_LIMIT), ("normal", m.normal_index, NORMAL_INDEX_LIMIT)]
    {
        if index >= limit {
            return Some(format!(
                "time.dt = {:.3e} s makes the {name} spring-dashpot of the smallest pair unstable: (w dt)^2 + 2 c dt/m = {index:.2} >= {limit} \
                 (4 bounds one isolated contact; particles in several contacts blow up from less, docs/stability.md); {}; \
                 time.allow_unstable = true runs it anyway",
                m.dt,
                suggest(m.dt * (0.9 * limit / index).sqrt())
            ));
        }
    }
    None
}

impl Margins {
    /// Lines for the start-up report.
    pub fn report(&self) -> Vec<String> {
        let opt = |v: Option<f64>| v.map(|x| format!("{x:.3e} s")).unwrap_or_else(|| "n/a".into());
        let mut v = vec![
            format!("dt {:.3e} s", self.dt),
            format!("spring limit 2 sqrt(m_eff,min/kn) {:.3e} s", self.spring_limit),
            format!("dashpot limit 2 m_eff,min/gamma_n {}", opt(self.dashpot_limit)),
            format!("lubrication limit 2 m_eff/c_lub,max {}", opt(self.lubrication_limit)),
            format!("wet-contact limit 2 m_eff/(gamma_n + c_lub,max) {}", opt(self.wet_contact_limit)),
            format!(
                "collision time {:.3e} s = {:.1} steps (smallest pair)",
                self.collision_time, self.steps_per_collision
            ),
            format!(
                "spring-dashpot index (w dt)^2 + 2 c dt/m: normal {:.2}, tangential {:.2} (refused from {NORMAL_INDEX_LIMIT} and {INDEX_LIMIT})",
                self.normal_index, self.tangential_index
            ),
        ];
        if let (Some(t), Some(s)) = (self.wall_collision_time, self.steps_per_wall_collision) {
            v.push(format!("wall collision time {t:.3e} s = {s:.1} steps"));
        }
        v
    }
}

#[cfg(test)]
mod oscillator_tests {
    use super::*;

    /// The index's threshold of 4 against the scheme itself: velocity Verlet with the
    /// dashpot on the half-step velocity, run for 2000 steps on `x'' = -w^2 x - c x'`.
    #[test]
    fn index_four_separates_growth_from_decay() {
        let grows = |w: f64, c: f64| {
            let (h, mut x, mut v) = (1.0, 1.0, 1.0);
            let mut a = -w * w * x;
            for _ in 0..2000 {
                let vh = v + 0.5 * h * a;
                x += h * vh;
                a = -w * w * x - c * vh;
                v = vh + 0.5 * h * a;
            }
            x.abs() + v.abs() > 10.0
        };
        for (w, c) in [(1.04, 0.79), (1.04, 1.58), (1.0, 1.4), (1.0, 1.6), (1.9, 0.1), (0.5, 1.9)] {
            let index = oscillator_index(w * w, c, 1.0, 1.0, Viscous::Explicit);
            assert_eq!(grows(w, c), index >= 4.0, "w {w}, c {c}: index {index}");
        }
    }
}
