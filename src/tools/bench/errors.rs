//! A variant's errors against the reference, and the row of the tables.

use super::*;

/// Errors of an outcome against the reference (None where not defined).
#[derive(Debug, Clone, Copy, Default)]
pub struct Errors {
    /// RMS position difference at the short horizon / d_min
    pub pos: Option<f64>,
    /// relative error of the time-mean kinetic (+ rotational) energy
    pub kinetic: Option<f64>,
    /// error of the change of mechanical energy over the horizon, relative to the
    /// larger of the reference's change and its mean kinetic energy
    pub energy_change: Option<f64>,
    /// relative error of the bond count at the end
    pub bonds: Option<f64>,
    /// relative error of N_g at the end
    pub n_g: Option<f64>,
    /// |e - e_exact| of a head-on collision of two d_min spheres at this dt
    pub restitution: Option<f64>,
}

pub(super) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

pub fn errors(o: &Outcome, r: &Outcome, d_min: f64) -> Errors {
    if o.unstable.is_some() || o.capacity.is_some() {
        return Errors::default();
    }
    let pos = (o.pos_short.len() == r.pos_short.len() && !r.pos_short.is_empty()).then(|| {
        let s: f64 = o.pos_short.iter().zip(&r.pos_short).map(|(a, b)| (*a - *b).length_squared()).sum();
        (s / o.pos_short.len() as f64).sqrt() / d_min
    });
    let (km, kr) = (mean(&o.kinetic), mean(&r.kinetic));
    let kinetic = (kr > 0.0).then(|| (km - kr).abs() / kr);
    let (dv, dr) = (o.mech.1 - o.mech.0, r.mech.1 - r.mech.0);
    let scale = dr.abs().max(kr);
    let energy_change = (scale > 0.0).then(|| (dv - dr).abs() / scale);
    let bonds = (r.bonds > 0).then(|| (o.bonds as f64 - r.bonds as f64).abs() / r.bonds as f64);
    let n_g = match (o.n_g, r.n_g) {
        (Some(a), Some(b)) if b > 0 => Some((a as f64 - b as f64).abs() / b as f64),
        _ => None,
    };
    Errors { pos, kinetic, energy_change, bonds, n_g, restitution: None }
}

/// Restitution error of a head-on collision of two spheres of the scene's smallest
/// diameter at this variant's dt and viscous treatment (CPU engine), against
/// `exp(-zeta pi / sqrt(1 - zeta^2))` (0 when overdamped).
pub fn restitution_error(pr: &Prepared, v: &Variant) -> Option<f64> {
    let s = &pr.scene;
    let m = &s.material;
    let r = 0.5 * pr.d_min;
    let mass = laws::sphere_mass(m.density, r);
    let meff = 0.5 * mass;
    let w0 = (m.kn / meff).sqrt();
    let zeta = m.gamma_n / (2.0 * (m.kn * meff).sqrt());
    let exact = if zeta < 1.0 { (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp() } else { 0.0 };
    let t_col = std::f64::consts::PI / w0;
    let dt = t_col / v.steps_per_collision as f64;
    let mut prm = LawParams::new(m, &s.liquid, pr.d_min, dt, v.viscous, DVec3::ZERO);
    prm.friction = 0.0;
    let mut p = Particles::default();
    let v0 = 1e-3 * w0 * r; // a small approach speed: overlap 1e-3 r
    p.push(DVec3::new(-r - 0.1 * v0 * t_col, 0.0, 0.0), DVec3::new(0.5 * v0, 0.0, 0.0), DVec3::ZERO, r, false);
    p.push(DVec3::new(r + 0.1 * v0 * t_col, 0.0, 0.0), DVec3::new(-0.5 * v0, 0.0, 0.0), DVec3::ZERO, r, false);
    let mut e = CpuEngine::new(p, prm, None, &EngineConfig::new(m.density, s.liquid.liquid_content, 0.2 * pr.d_min));
    let limit = (20.0 * t_col / dt) as u64;
    for _ in 0..limit {
        if e.step().is_err() {
            return None;
        }
        let gap = (e.p.pos[1] - e.p.pos[0]).length() - 2.0 * r;
        if gap > 0.0 && e.p.pos[1].x > 0.0 && (e.p.vel[1].x - e.p.vel[0].x) > 0.0 {
            break;
        }
    }
    let sep = (e.p.vel[1].x - e.p.vel[0].x).max(0.0);
    Some((sep / v0 - exact).abs())
}

/// One row of the result table.
pub struct Row {
    pub scene: String,
    pub variant: Variant,
    pub outcome: Outcome,
    pub errors: Errors,
    /// the row is the reference or a chaos-floor copy
    pub is_reference: bool,
}

impl Row {
    pub fn seconds_per_step(&self) -> f64 {
        self.outcome.wall_seconds / self.outcome.steps.max(1) as f64
    }
    pub fn particle_steps_per_second(&self) -> f64 {
        if self.outcome.wall_seconds > 0.0 {
            self.outcome.particles as f64 * self.outcome.steps as f64 / self.outcome.wall_seconds
        } else {
            0.0
        }
    }
}

pub(super) fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3e}")).unwrap_or_default()
}

impl Errors {
    /// The error columns in table order (empty where undefined), for the CSV and the
    /// Markdown table alike.
    pub(super) fn cells(&self) -> [String; 6] {
        [self.pos, self.kinetic, self.energy_change, self.bonds, self.n_g, self.restitution].map(opt)
    }
}

pub const CSV_HEADER: &str =
    "scene,variant,backend,steps_per_collision,viscous,skin,reorder_steps,slots,workgroup,nudged,\
particles,steps,wall_seconds,seconds_per_step,particle_steps_per_second,list_builds,status,refused,\
pos_err_dmin,kinetic_err,energy_change_err,bonds_err,n_g_err,restitution_err,bonds,n_g";
