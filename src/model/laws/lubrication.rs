//! The lubrication sub-model (docs/model.md 5, paper eqs. 8-10): the viscous force of a
//! bond's liquid on the pair's normal approach, `F_v = c_lub v_n`, with the asperity
//! cut-off `delta_0` inside contact. How a viscous treatment applies it is the damping
//! sub-model's (`damping::effective_damping`, together with the contact's dashpot).

use std::f64::consts::PI;

/// Paper eqs. (8)-(10), docs/model.md 5: the lubrication coefficient `c_lub = F_v / v_n`
/// (N s/m) at gap `delta`, with the asperity cut-off `delta0`.
#[inline(always)]
pub fn lubrication_coefficient(rg: f64, viscosity: f64, delta: f64, delta0: f64) -> f64 {
    1.5 * PI * rg * rg * viscosity / (delta.max(0.0) + delta0)
}
