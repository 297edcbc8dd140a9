//! Start-up stability report and refusal (MODEL.md 6).
//!
//! The limits of an explicit update of a pair of effective mass `m`: spring
//! `dt < 2 sqrt(m/kn)`, dashpot `dt < 2 m/gamma_n`, lubrication `dt < 2 m/c_lub`.
//! Over a set of radii the smallest margin of the spring and dashpot is at the two
//! smallest particles. `m_eff / c_lub ~ Ri^2 Rj^2/(Ri^3 + Rj^3)` is not monotonic in the
//! radii, but its minimum over a box of radii lies at a corner, so the lubrication limit
//! is the minimum over the pairs of the smallest and largest wet radius (for one size
//! it is exactly MODEL.md's `2 m_eff,min / c_lub,max`).

use crate::physics::{self, Viscous};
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
    /// s, collision time of the smallest pair
    pub collision_time: f64,
    /// s, collision time of the smallest particle with a wall (None without a drum)
    pub wall_collision_time: Option<f64>,
    /// `collision_time / dt`
    pub steps_per_collision: f64,
    /// `wall_collision_time / dt`
    pub steps_per_wall_collision: Option<f64>,
    pub warnings: Vec<String>,
}

/// What the margins depend on.
pub struct StabilityInput<'a> {
    pub radius: &'a [f64],
    pub wet: &'a [bool],
    pub density: f64,
    pub kn: f64,
    pub gamma_n: f64,
    pub viscosity: f64,
    /// m
    pub delta0: f64,
    pub has_drum: bool,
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
    let m = physics::sphere_mass(s.density, rmin);
    if s.radius.len() >= 2 {
        physics::collision_time(0.5 * m, s.kn)
    } else {
        physics::collision_time(m, s.kn)
    }
}

pub fn margins(s: &StabilityInput, dt: f64) -> Margins {
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m_min = physics::sphere_mass(s.density, rmin);
    let meff_min = if s.radius.len() >= 2 { 0.5 * m_min } else { m_min };
    let spring_limit = 2.0 * (meff_min / s.kn).sqrt();
    let dashpot_limit = (s.gamma_n > 0.0).then(|| 2.0 * meff_min / s.gamma_n);
    let wet_radii = min_max(s.radius.iter().zip(s.wet).filter(|(_, &w)| w).map(|(&r, _)| r));
    let n_wet = s.wet.iter().filter(|&&w| w).count();
    let lubrication_limit = match wet_radii {
        Some((a, b)) if n_wet >= 2 && s.viscosity > 0.0 => {
            let lim = |ri: f64, rj: f64| {
                let meff =
                    physics::effective_mass(physics::sphere_mass(s.density, ri), physics::sphere_mass(s.density, rj));
                2.0 * meff / physics::lubrication_coefficient((ri * rj).sqrt(), s.viscosity, 0.0, s.delta0)
            };
            Some(lim(a, a).min(lim(a, b)).min(lim(b, b)))
        }
        _ => None,
    };
    let collision_time = physics::collision_time(meff_min, s.kn);
    let wall_collision_time = s.has_drum.then(|| physics::collision_time(m_min, s.kn));
    let steps_per_collision = collision_time / dt;
    let steps_per_wall_collision = wall_collision_time.map(|t| t / dt);
    let mut warnings = Vec::new();
    if steps_per_collision < 10.0 {
        warnings.push(format!(
            "a collision of the smallest pair spans only {steps_per_collision:.2} steps (t_col = {collision_time:.3e} s, dt = {dt:.3e} s); \
             fewer than 10 steps per collision misrepresents the contact (MODEL.md 6): dt <= {:.3e} s gives 20",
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
        collision_time,
        wall_collision_time,
        steps_per_collision,
        steps_per_wall_collision,
        warnings,
    }
}

/// Refuse a dt beyond the spring limit, or (explicit dashpots) a viscous limit.
/// Returns the message naming the limit and a dt that passes.
pub fn refusal(m: &Margins, viscous: Viscous) -> Option<String> {
    let suggest = |limit: f64| {
        let pass = (0.5 * limit).min(m.collision_time / 20.0);
        format!("time.dt = {pass:.3e} (or time.dt = \"auto\") would pass")
    };
    if m.dt > m.spring_limit {
        return Some(format!(
            "time.dt = {:.3e} s exceeds the spring stability limit 2 sqrt(m_eff,min/kn) = {:.3e} s (MODEL.md 6); {}; \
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
        ] {
            if let Some(lim) = lim {
                if m.dt > lim {
                    return Some(format!(
                        "time.dt = {:.3e} s exceeds the {name} = {lim:.3e} s of the explicit viscous update (MODEL.md 6): \
                         the dashpot would reverse relative velocities and pump energy in; {}, or time.viscous = \"exponential\"; \
                         time.allow_unstable = true runs it anyway",
                        m.dt,
                        suggest(lim)
                    ));
                }
            }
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
            format!(
                "collision time {:.3e} s = {:.1} steps (smallest pair)",
                self.collision_time, self.steps_per_collision
            ),
        ];
        if let (Some(t), Some(s)) = (self.wall_collision_time, self.steps_per_wall_collision) {
            v.push(format!("wall collision time {t:.3e} s = {s:.1} steps"));
        }
        v
    }
}
