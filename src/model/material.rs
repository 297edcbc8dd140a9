//! The material and the liquid of docs/model.md 1 (a scene's `[material]` and `[liquid]`
//! tables, whose defaults are the paper's Table 1), and the laws' parameters made from
//! them.

use super::laws::{self, LawParams, Viscous};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Contact law parameters; defaults are the paper's Table 1.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// kg/m^3
    pub density: f64,
    /// N/m, normal spring
    pub kn: f64,
    /// N/m, tangential spring
    pub kt: f64,
    /// N s/m, normal dashpot
    pub gamma_n: f64,
    /// N s/m, tangential dashpot
    pub gamma_t: f64,
    /// Coulomb coefficient (dimensionless)
    pub friction: f64,
    /// clamp the contact normal force at >= 0 (docs/model.md 3 choice)
    pub clamp_normal: bool,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            density: 3500.0,
            kn: 100.0,
            kt: 80.0,
            gamma_n: 5e-5,
            gamma_t: 5e-5,
            friction: 0.5,
            clamp_normal: false,
        }
    }
}

/// Liquid bridge parameters; defaults are the paper's Table 1.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Liquid {
    /// N/m
    pub surface_tension: f64,
    /// degrees
    pub contact_angle_deg: f64,
    /// Pa s
    pub viscosity: f64,
    /// V_liquid / V_wet_particle (dimensionless)
    pub liquid_content: f64,
    /// delta_0 / d_min (dimensionless)
    pub asperity: f64,
    /// prefactor c of the decay length (dimensionless)
    pub lambda_c: f64,
}

impl Default for Liquid {
    fn default() -> Self {
        Liquid {
            surface_tension: 0.072,
            contact_angle_deg: 30.0,
            viscosity: 1e-3,
            liquid_content: 0.09,
            asperity: 5e-4,
            lambda_c: 0.9,
        }
    }
}

impl LawParams {
    /// The laws' parameters for a material and liquid, smallest diameter `d_min` (m).
    pub fn new(m: &Material, l: &Liquid, d_min: f64, dt: f64, viscous: Viscous, gravity: DVec3) -> LawParams {
        LawParams {
            kn: m.kn,
            kt: m.kt,
            gamma_n: m.gamma_n,
            gamma_t: m.gamma_t,
            friction: m.friction,
            clamp_normal: m.clamp_normal,
            kappa: laws::capillary_kappa(l.surface_tension, l.contact_angle_deg.to_radians()),
            theta: l.contact_angle_deg.to_radians(),
            viscosity: l.viscosity,
            delta0: l.asperity * d_min,
            lambda_c: l.lambda_c,
            dt,
            viscous,
            damping_sweeps: 1,
            gravity,
        }
    }
}
