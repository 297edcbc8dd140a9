//! The material and the liquid of docs/model.md 1 (a scene's `[material]` and `[liquid]`
//! tables, whose defaults are the paper's Table 1), and the laws' parameters made from
//! them: which sub-model of each kind (`normal`, `tangential`, `rolling`, `capillary`)
//! and its parameters (docs/scene.md says which keys belong to which law).

use super::laws::{self, CapillaryModel, DampingModel, LawParams, NormalModel, RollingModel, TangentialModel, Viscous};
use glam::DVec3;
use serde::{Deserialize, Serialize};

fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
}

/// Contact law parameters; defaults are the paper's Table 1 (the linear law). A scene is
/// recorded (`MaterialRecord`) with the keys of the laws it chose alone, so that a scene of
/// the paper's law is recorded as before and a recorded scene reads back without a key of
/// a law it does not use.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, into = "MaterialRecord")]
pub struct Material {
    /// the normal law: linear (kn, gamma_n) or hertz (youngs_modulus, poisson_ratio,
    /// restitution)
    pub normal: NormalModel,
    /// the tangential law: linear (kt, gamma_t) or mindlin (from the hertz keys)
    pub tangential: TangentialModel,
    /// the rolling resistance: none, or epsd (rolling_friction)
    pub rolling: RollingModel,
    /// Pa (hertz)
    pub youngs_modulus: Option<f64>,
    /// (hertz, dimensionless)
    pub poisson_ratio: Option<f64>,
    /// coefficient of normal restitution in (0, 1] (hertz; 1: no damping)
    pub restitution: Option<f64>,
    /// mu_r (epsd, dimensionless)
    pub rolling_friction: Option<f64>,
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

/// `Material` as a scene records it: the unused laws' keys left out.
#[derive(Serialize)]
pub struct MaterialRecord {
    #[serde(skip_serializing_if = "is_default")]
    normal: NormalModel,
    #[serde(skip_serializing_if = "is_default")]
    tangential: TangentialModel,
    #[serde(skip_serializing_if = "is_default")]
    rolling: RollingModel,
    #[serde(skip_serializing_if = "Option::is_none")]
    youngs_modulus: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    poisson_ratio: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    restitution: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rolling_friction: Option<f64>,
    density: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    kn: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    kt: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gamma_n: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gamma_t: Option<f64>,
    friction: f64,
    clamp_normal: bool,
}

impl From<Material> for MaterialRecord {
    fn from(m: Material) -> MaterialRecord {
        let linear = m.normal == NormalModel::Linear;
        let linear_t = m.tangential == TangentialModel::Linear;
        MaterialRecord {
            normal: m.normal,
            tangential: m.tangential,
            rolling: m.rolling,
            youngs_modulus: m.youngs_modulus,
            poisson_ratio: m.poisson_ratio,
            restitution: m.restitution,
            rolling_friction: m.rolling_friction,
            density: m.density,
            kn: linear.then_some(m.kn),
            kt: linear_t.then_some(m.kt),
            gamma_n: linear.then_some(m.gamma_n),
            gamma_t: linear_t.then_some(m.gamma_t),
            friction: m.friction,
            clamp_normal: m.clamp_normal,
        }
    }
}

impl Default for Material {
    fn default() -> Self {
        Material {
            normal: NormalModel::Linear,
            tangential: TangentialModel::Linear,
            rolling: RollingModel::None,
            youngs_modulus: None,
            poisson_ratio: None,
            restitution: None,
            rolling_friction: None,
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

/// Liquid bridge parameters; defaults are the paper's Table 1 (Richefeu's bridge). Recorded
/// without `lambda_c` under Willett's bridge (`LiquidRecord`), as `Material` is.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, into = "LiquidRecord")]
pub struct Liquid {
    /// the capillary bridge's law: richefeu (the paper's, with lambda_c) or willett
    pub capillary: CapillaryModel,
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

/// `Liquid` as a scene records it.
#[derive(Serialize)]
pub struct LiquidRecord {
    #[serde(skip_serializing_if = "is_default")]
    capillary: CapillaryModel,
    surface_tension: f64,
    contact_angle_deg: f64,
    viscosity: f64,
    liquid_content: f64,
    asperity: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    lambda_c: Option<f64>,
}

impl From<Liquid> for LiquidRecord {
    fn from(l: Liquid) -> LiquidRecord {
        LiquidRecord {
            capillary: l.capillary,
            surface_tension: l.surface_tension,
            contact_angle_deg: l.contact_angle_deg,
            viscosity: l.viscosity,
            liquid_content: l.liquid_content,
            asperity: l.asperity,
            lambda_c: (l.capillary == CapillaryModel::Richefeu).then_some(l.lambda_c),
        }
    }
}

impl Default for Liquid {
    fn default() -> Self {
        Liquid {
            capillary: CapillaryModel::Richefeu,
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
        let hertz = m.normal == NormalModel::Hertz;
        let (e, nu) = (m.youngs_modulus.unwrap_or(0.0), m.poisson_ratio.unwrap_or(0.0));
        LawParams {
            normal: m.normal,
            damping: if hertz { DampingModel::Restitution } else { DampingModel::Dashpot },
            tangential: m.tangential,
            rolling: m.rolling,
            capillary: l.capillary,
            kn: m.kn,
            kt: m.kt,
            gamma_n: m.gamma_n,
            gamma_t: m.gamma_t,
            e_star: laws::normal::effective_modulus(e, nu),
            g_star: laws::tangential::effective_shear_modulus(e, nu),
            beta: laws::damping::restitution_factor(m.restitution.unwrap_or(1.0)),
            rolling_friction: m.rolling_friction.unwrap_or(0.0),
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
