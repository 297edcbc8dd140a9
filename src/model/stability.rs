//! Start-up stability report and refusal (docs/model.md 6).
//!
//! The limits of an explicit update of a pair of effective mass `m`: spring
//! `dt < 2 sqrt(m/kn)`, dashpot `dt < 2 m/gamma_n`, lubrication `dt < 2 m/c_lub`.
//! Over a set of radii the smallest margin of the spring and dashpot is at the two
//! smallest particles. `m_eff / c_lub ~ Ri^2 Rj^2/(Ri^3 + Rj^3)` is not monotonic in the
//! radii, but its minimum over a box of radii lies at a corner, so the lubrication limit
//! is the minimum over the pairs of the smallest and largest wet radius (for one size
//! it is exactly docs/model.md's `2 m_eff,min / c_lub,max`).

use crate::model::laws::{self, LawParams, Treatment, Viscous};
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
    /// m/s, the impact speed a nonlinear law's collision time and stiffness bound are
    /// taken at (None for the linear spring, whose do not depend on it)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub impact_speed: Option<f64>,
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
    /// the viscous treatment and damping sweeps the run uses (`choose_treatment`)
    pub treatment: String,
    /// the damping number of the most damped contact at dt, as the accuracy rule judges it
    /// (`accuracy_damping`: 0 for a dry bed)
    pub damping_number: f64,
    /// the largest damping number at which the long-horizon check found an overdamped
    /// bed accurate under this treatment (`accurate_damping_number`)
    pub accurate_damping_number: f64,
    /// s, the coarsest dt the long-horizon check finds accurate for these contacts under
    /// this treatment, where dt is coarser (None: dt is within it)
    pub accurate_dt: Option<f64>,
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
    pub damping_sweeps: u32,
    /// the contact law's own collision times of the smallest pair and of the smallest
    /// particle with a wall at the impact speed, where it is not the linear spring (whose
    /// `kn` gives them); `kn`, `gamma_n`, `kt`, `gamma_t` are then the law's stiffness and
    /// dashpots at the peak overlap of that impact (`contact_at_impact`)
    pub collision_times: Option<(f64, f64)>,
    /// m/s, the impact speed a nonlinear law's collision time is taken at
    pub impact_speed: f64,
}

impl<'a> StabilityInput<'a> {
    /// The input of a scene's material and liquid for particles of these radii and wet
    /// flags, smallest diameter `d_min` (m), with contacts at `impact_speed` (m/s; read by
    /// the Hertz law, whose collision time depends on it).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        m: &Material,
        l: &Liquid,
        radius: &'a [f64],
        wet: &'a [bool],
        d_min: f64,
        has_drum: bool,
        viscous: Viscous,
        impact_speed: f64,
    ) -> StabilityInput<'a> {
        let s = StabilityInput {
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
            damping_sweeps: 1,
            collision_times: None,
            impact_speed,
        };
        match m.normal {
            laws::NormalModel::Linear => s,
            _ => contact_at_impact(s, &LawParams::new(m, l, d_min, 1.0, Viscous::Explicit, glam::DVec3::ZERO)),
        }
    }
}

/// A nonlinear contact law's stability input: its collision times at `s.impact_speed`
/// (pair: the two smallest particles; wall: the smallest, `R* = R`, `m* = m`), and in
/// `kn`, `gamma_n`, `kt`, `gamma_t` its stiffest stiffness (the tangent at the peak
/// overlap) and its dashpots there, of the smallest pair: what the linear rules of this
/// file then bound, as they bound the linear spring's.
fn contact_at_impact<'a>(s: StabilityInput<'a>, prm: &LawParams) -> StabilityInput<'a> {
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m = laws::sphere_mass(s.density, rmin);
    let v = s.impact_speed;
    let (meff, rstar) = if s.radius.len() >= 2 { (0.5 * m, 0.5 * rmin) } else { (m, rmin) };
    let c = laws::pair_constants(prm, (m, m), (rmin, rmin));
    let sq = laws::normal::peak_overlap(prm, meff, rstar, v).sqrt();
    StabilityInput {
        kn: laws::normal::stiffness_bound(prm, meff, rstar, v),
        gamma_n: laws::damping::normal_physical(prm, &c, sq),
        kt: laws::tangential::stiffness(prm, &c, sq),
        gamma_t: laws::tangential::physical_damping(prm, &c, sq),
        collision_times: Some((
            laws::normal::collision_time(prm, meff, rstar, v),
            laws::normal::collision_time(prm, m, rmin, v),
        )),
        ..s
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
    if let Some((pair, _)) = s.collision_times {
        return pair;
    }
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m = laws::sphere_mass(s.density, rmin);
    if s.radius.len() >= 2 {
        laws::collision_time(0.5 * m, s.kn)
    } else {
        laws::collision_time(m, s.kn)
    }
}

/// The damping number of the scene's most damped contact at `dt`: the larger of
/// `gamma_t dt / m_t` (`m_t = 2/7 m_eff`) and `c dt / m_eff` (`c = gamma_n`, plus the
/// lubrication at contact between wet particles) of the smallest pair, or of the wet pair
/// with the most lubrication for its mass. It is what a damping update must resolve in one
/// step: 0.04 for the 1 mm presets at t_col/20 (their lubrication at contact), 57/N for
/// Table 1's 10 um contacts at t_col/N (the tangential one; zeta 2.6 normal, 5.5
/// tangential).
pub fn damping_number(s: &StabilityInput, dt: f64) -> f64 {
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m_min = laws::sphere_mass(s.density, rmin);
    let meff_min = if s.radius.len() >= 2 { 0.5 * m_min } else { m_min };
    let tangential = s.gamma_t * dt / (2.0 / 7.0 * meff_min);
    let normal = s.gamma_n * dt / meff_min;
    let wet = wet_contact_limit(s, s.gamma_n).map_or(0.0, |lim| 2.0 * dt / lim);
    tangential.max(normal).max(wet)
}

/// The damping number the accuracy rule judges (`ACCURATE_DAMPING`): `damping_number`'s
/// for a bed with wet particles, 0 for a dry one. The excess the rule guards against lives
/// in the capillary-loaded contacts, which stick: the same 10 um bed without wet particles
/// was exact at t_col/10 under the exponential treatment (1.00x the converged kinetic
/// energy, docs/stability.md 4).
pub fn accuracy_damping(s: &StabilityInput, dt: f64) -> f64 {
    if s.wet.iter().filter(|&&w| w).count() >= 2 {
        damping_number(s, dt)
    } else {
        0.0
    }
}

/// Whether the smallest pair's normal contact is overdamped (damping ratio
/// `gamma_n / (2 sqrt(m_eff kn))` of 1 or more: Table 1 at 10 um, 2.6).
pub fn overdamped(s: &StabilityInput) -> bool {
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m_min = laws::sphere_mass(s.density, rmin);
    let meff_min = if s.radius.len() >= 2 { 0.5 * m_min } else { m_min };
    s.gamma_n >= 2.0 * (meff_min * s.kn).sqrt()
}

/// `dt = "auto"`'s steps per collision where the scene does not say
/// (`time.steps_per_collision`): 20, the cheapest dt within `wetdem bench`'s short-horizon
/// error for the 1 mm beds (BENCHMARKS.md); where the contacts are overdamped, whose beds
/// are not chaotic, the long-horizon check decides: 5 for a wet bed (it finds Table 1's
/// 10 um bed accurate at t_col/5 with the split treatment in two sweeps, docs/stability.md
/// 4, which `choose_treatment` then picks), 10 for a dry one (the same bed without wet
/// particles, exact at t_col/10 under the exponential treatment; coarser not measured).
pub fn auto_steps_per_collision(s: &StabilityInput) -> f64 {
    match (overdamped(s), accuracy_damping(s, 1.0) > 0.0) {
        (true, true) => 5.0,
        (true, false) => 10.0,
        (false, _) => 20.0,
    }
}

/// The largest damping number (`damping_number`) at which the long-horizon check
/// (docs/stability.md 4: 2000 t_col of Table 1's overdamped 10 um bed against t_col/100)
/// found the bed accurate under each treatment; beyond it the measured dts were not.
/// Exponential (and explicit, which is refused long before): t_col/200, revised 2026-12-18
/// (the long-horizon bed was accurate from t_col/50, but in the alpha 1 drum of
/// `paper-table1` t_col/50 gave 27 % more bonds after 0.2 rotations than t_col/200 and
/// the split treatment at t_col/5 and /50, which agree with /200: the stuck tangential
/// dashpot, `gamma_t dt/m_t` 1.15 at /50, is damped by only 0.6 of itself); split in one
/// sweep: t_col/8; in two or more: t_col/5. The bed's damping numbers there are 0.287,
/// 7.179 and 11.49, rounded up here. Four sweeps at t_col/3 (Table 1's dt, 19.14) passed
/// the long-horizon check but not the drum, revised 2026-12-19: over one rotation of
/// `paper-table1-small` (3 replicas, alpha 1, 3, 5) N_g stayed within the replicas' spread
/// of split:2 at t_col/5 but the bed held 26-33 % more bonds (docs/stability.md 4).
pub const ACCURATE_DAMPING: [(Viscous, u32, f64); 3] =
    [(Viscous::Exponential, 1, 0.29), (Viscous::Split, 1, 7.2), (Viscous::Split, 2, 11.5)];

/// `ACCURATE_DAMPING`'s limit of a treatment.
pub fn accurate_damping_number(t: Treatment) -> f64 {
    let (viscous, sweeps) = match t.viscous {
        Viscous::Split => (Viscous::Split, t.sweeps),
        _ => (Viscous::Exponential, 1),
    };
    ACCURATE_DAMPING.iter().filter(|r| r.0 == viscous && r.1 <= sweeps).map(|r| r.2).fold(0.0, f64::max)
}

/// The treatment a run uses: the one asked for, or for `auto` (`asked` None) the cheapest
/// the long-horizon check finds accurate at the scene's damping number: exponential
/// while it is, else split. The split treatment takes `sweeps`, or the fewest found
/// accurate at `damping` (four where none is: the run then says it is outside what was
/// found accurate); the others have no damping update and leave `sweeps` unused.
pub fn choose_treatment(asked: Option<Viscous>, sweeps: Option<u32>, damping: f64) -> Treatment {
    let split = |sweeps: Option<u32>| {
        let fewest = ACCURATE_DAMPING.iter().filter(|r| r.0 == Viscous::Split && r.2 >= damping).map(|r| r.1).min();
        Treatment { viscous: Viscous::Split, sweeps: sweeps.unwrap_or(fewest.unwrap_or(4)) }
    };
    match asked {
        Some(Viscous::Split) => split(sweeps),
        Some(v) => Treatment::of(v),
        None if damping <= accurate_damping_number(Treatment::of(Viscous::Exponential)) => {
            Treatment::of(Viscous::Exponential)
        }
        None => split(None),
    }
}

/// `2 m_eff / (c_extra + c_lub,max)` over the wet pairs (None without wet pairs or
/// viscosity): the minimum over the pairs of the smallest and largest wet radius.
fn wet_contact_limit(s: &StabilityInput, extra: f64) -> Option<f64> {
    let wet_radii = min_max(s.radius.iter().zip(s.wet).filter(|(_, &w)| w).map(|(&r, _)| r));
    let n_wet = s.wet.iter().filter(|&&w| w).count();
    match wet_radii {
        Some((a, b)) if n_wet >= 2 && s.viscosity > 0.0 => {
            let lim = |ri: f64, rj: f64| {
                let meff = laws::effective_mass(laws::sphere_mass(s.density, ri), laws::sphere_mass(s.density, rj));
                2.0 * meff / (extra + laws::lubrication_coefficient((ri * rj).sqrt(), s.viscosity, 0.0, s.delta0))
            };
            Some(lim(a, a).min(lim(a, b)).min(lim(b, b)))
        }
        _ => None,
    }
}

pub fn margins(s: &StabilityInput, dt: f64) -> Margins {
    let (rmin, _) = min_max(s.radius.iter().cloned()).expect("at least one particle");
    let m_min = laws::sphere_mass(s.density, rmin);
    let meff_min = if s.radius.len() >= 2 { 0.5 * m_min } else { m_min };
    let spring_limit = 2.0 * (meff_min / s.kn).sqrt();
    let dashpot_limit = (s.gamma_n > 0.0).then(|| 2.0 * meff_min / s.gamma_n);
    let lubrication_limit = wet_contact_limit(s, 0.0);
    let wet_contact_limit = wet_contact_limit(s, s.gamma_n).filter(|_| s.gamma_n > 0.0);
    let (collision_time, wall_collision_time) = match s.collision_times {
        Some((pair, wall)) => (pair, s.has_drum.then_some(wall)),
        None => (laws::collision_time(meff_min, s.kn), s.has_drum.then(|| laws::collision_time(m_min, s.kn))),
    };
    let steps_per_collision = collision_time / dt;
    let steps_per_wall_collision = wall_collision_time.map(|t| t / dt);
    let normal_index = oscillator_index(s.kn, s.gamma_n, meff_min, dt, s.viscous);
    let tangential_index = oscillator_index(s.kt, s.gamma_t, 2.0 / 7.0 * meff_min, dt, s.viscous);
    let mut warnings = Vec::new();
    let treatment = Treatment { viscous: s.viscous, sweeps: s.damping_sweeps };
    let damping = accuracy_damping(s, dt);
    let accurate = accurate_damping_number(treatment);
    let accurate_dt = (damping > accurate).then(|| dt * accurate / damping);
    // An index at or above its limit is refused (`refusal`); with allow_unstable the
    // run records that refusal's message as its warning.
    if steps_per_collision < 10.0 {
        // Overdamped contacts stick within a step or two of touching; what was measured
        // for them over long runs is said beside the warning.
        let measured = if treatment.viscous == Viscous::Split && accurate_dt.is_none() && overdamped(s) {
            "; these contacts are overdamped, and the long-horizon check finds such a bed accurate at this dt under this \
             treatment (docs/stability.md 4), though one collision is resolved coarsely"
        } else {
            ""
        };
        warnings.push(format!(
            "a collision of the smallest pair spans only {steps_per_collision:.2} steps (t_col = {collision_time:.3e} s, dt = {dt:.3e} s); \
             fewer than 10 steps per collision misrepresents the contact (docs/model.md 6): dt <= {:.3e} s gives 20{measured}",
            collision_time / 20.0
        ));
    }
    if let Some(sw) = steps_per_wall_collision {
        if sw < 10.0 {
            warnings.push(format!("a wall collision spans only {sw:.2} steps"));
        }
    }
    if let Some(acc) = accurate_dt {
        warnings.push(inaccurate_warning(treatment, damping, dt, acc));
    }
    Margins {
        dt,
        spring_limit,
        dashpot_limit,
        lubrication_limit,
        wet_contact_limit,
        collision_time,
        impact_speed: s.collision_times.map(|_| s.impact_speed),
        wall_collision_time,
        steps_per_collision,
        steps_per_wall_collision,
        normal_index,
        tangential_index,
        treatment: treatment.name(),
        damping_number: damping,
        accurate_damping_number: accurate,
        accurate_dt,
        warnings,
    }
}

/// The warning of a run whose contacts are more damped than its treatment was found
/// accurate for: the accurate dt, and the split treatment's where it would be coarser.
fn inaccurate_warning(t: Treatment, damping: f64, dt: f64, accurate_dt: f64) -> String {
    let best = ACCURATE_DAMPING.last().expect("a row");
    let alternative = if t.viscous != Viscous::Split || t.sweeps < best.1 {
        let split = choose_treatment(Some(Viscous::Split), None, damping);
        let lim = accurate_damping_number(split);
        if lim >= damping {
            format!(", or time.viscous = \"split\" with time.damping_sweeps = {} at this dt", split.sweeps)
        } else {
            format!(
                ", or time.viscous = \"split\" with time.damping_sweeps = {} up to dt = {:.3e} s",
                best.1,
                dt * best.2 / damping
            )
        }
    } else {
        String::new()
    };
    format!(
        "the contacts are heavily damped (damping number {damping:.2} at dt = {dt:.3e} s, docs/stability.md 4): the long-horizon check and the drum find \
         such beds accurate under the {} treatment only up to {:.2}, that is dt <= {accurate_dt:.3e} s{alternative}; this run's kinetic \
         energy and bond count may be off by more than 10 % and 5 %",
        t.name(),
        accurate_damping_number(t)
    )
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
            match self.impact_speed {
                None => format!("spring limit 2 sqrt(m_eff,min/kn) {:.3e} s", self.spring_limit),
                Some(v) => format!(
                    "spring limit 2 sqrt(m_eff,min/k) {:.3e} s (k the Hertz stiffness at the peak overlap of an impact at {v:.3} m/s)",
                    self.spring_limit
                ),
            },
            format!("dashpot limit 2 m_eff,min/gamma_n {}", opt(self.dashpot_limit)),
            format!("lubrication limit 2 m_eff/c_lub,max {}", opt(self.lubrication_limit)),
            format!("wet-contact limit 2 m_eff/(gamma_n + c_lub,max) {}", opt(self.wet_contact_limit)),
            format!(
                "collision time {:.3e} s = {:.1} steps (smallest pair{})",
                self.collision_time,
                self.steps_per_collision,
                self.impact_speed
                    .map(|v| format!(
                        "; Hertz's 2.87 (m*^2/(R* E*^2 v))^(1/5) at the impact speed v = {v:.3} m/s, time.impact_speed"
                    ))
                    .unwrap_or_default()
            ),
            format!(
                "spring-dashpot index (w dt)^2 + 2 c dt/m: normal {:.2}, tangential {:.2} (refused from {NORMAL_INDEX_LIMIT} and {INDEX_LIMIT})",
                self.normal_index, self.tangential_index
            ),
            format!(
                "viscous treatment {}: damping number {:.3} (found accurate up to {:.2}{})",
                self.treatment,
                self.damping_number,
                self.accurate_damping_number,
                self.accurate_dt.map(|d| format!("; dt <= {d:.3e} s would be")).unwrap_or_default()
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

#[cfg(test)]
mod accuracy_tests {
    use super::*;
    use crate::model::material::{Liquid, Material};

    /// Table 1's material, liquid and dashpots at d_min (two spheres of d_min, wet).
    fn table1(d_min: f64) -> (Material, Liquid, [f64; 2], [bool; 2]) {
        let m = Material { gamma_n: 5e-5, gamma_t: 5e-5, ..Material::default() };
        (m, Liquid::default(), [0.5 * d_min; 2], [true; 2])
    }

    /// The damping number of Table 1's 10 um pair at t_col/N is its tangential one,
    /// `gamma_t t_col / (N 2/7 m_eff)` = 57.4/N (m_eff 9.16e-13 kg, t_col 3.007e-7 s), and the
    /// choice follows `ACCURATE_DAMPING`: exponential at t_col/200, split in 1 and 2 sweeps
    /// at t_col/8 (and /10, /20) and /5, and at /3, where none was found accurate, in four
    /// (the run says so); at 10 um the contacts are overdamped (dt auto:
    /// t_col/5), at 1 mm not (t_col/20, damping number 0.04: the lubrication at contact of
    /// two 1 mm spheres, 47 times gamma_n; exponential).
    #[test]
    fn table1_at_10um_chooses_the_split_treatment_by_its_damping_number() {
        let (m, l, r, w) = table1(1e-5);
        let s = StabilityInput::new(&m, &l, &r, &w, 1e-5, true, Viscous::Exponential, 0.0);
        let t_col = smallest_collision_time(&s);
        assert!((t_col / 3.007e-7 - 1.0).abs() < 1e-3, "{t_col}");
        assert!(overdamped(&s) && auto_steps_per_collision(&s) == 5.0);
        let dry = StabilityInput { wet: &[false; 2], ..s };
        assert!(accuracy_damping(&dry, t_col / 10.0) == 0.0 && auto_steps_per_collision(&dry) == 10.0);
        for (n, want) in [
            (200.0, "exponential"),
            (50.0, "split"),
            (20.0, "split"),
            (10.0, "split"),
            (8.0, "split"),
            (5.0, "split:2"),
            (3.0, "split:4"),
        ] {
            let d = damping_number(&s, t_col / n);
            // The tangential number, to the rounding of the constants above (0.1 %).
            assert!((d * n / 57.4 - 1.0).abs() < 2e-3, "t_col/{n}: damping number {d}");
            assert_eq!(choose_treatment(None, None, d).name(), want, "t_col/{n}");
        }
        // Asked for: split keeps the sweeps given, or takes the fewest accurate.
        assert_eq!(choose_treatment(Some(Viscous::Split), Some(3), 1.0).name(), "split:3");
        assert_eq!(choose_treatment(Some(Viscous::Exponential), None, 50.0).name(), "exponential");
        let (m, l, r, w) = table1(1e-3);
        let s = StabilityInput::new(&m, &l, &r, &w, 1e-3, true, Viscous::Exponential, 0.0);
        let d = damping_number(&s, smallest_collision_time(&s) / 20.0);
        assert!(!overdamped(&s) && auto_steps_per_collision(&s) == 20.0);
        assert!((d / 0.0395 - 1.0).abs() < 0.01, "{d}");
        assert!(choose_treatment(None, None, d) == Treatment::of(Viscous::Exponential));
    }

    /// A stable dt coarser than its treatment was found accurate for is reported with the
    /// accurate dt (the damping number is proportional to dt).
    #[test]
    fn an_inaccurate_dt_is_reported_with_the_accurate_one() {
        let (m, l, r, w) = table1(1e-5);
        let s = StabilityInput::new(&m, &l, &r, &w, 1e-5, true, Viscous::Exponential, 0.0);
        let dt = smallest_collision_time(&s) / 10.0;
        let mg = margins(&s, dt);
        let acc = mg.accurate_dt.expect("t_col/10 is coarser than the exponential treatment's t_col/200");
        assert!((damping_number(&s, acc) / 0.29 - 1.0).abs() < 1e-9);
        assert!(mg
            .warnings
            .iter()
            .any(|w| w.contains("heavily damped") && w.contains("time.damping_sweeps = 1 at this dt")));
        let split = StabilityInput { viscous: Viscous::Split, damping_sweeps: 2, ..s };
        assert!(margins(&split, dt).accurate_dt.is_none());
    }
}
