//! The model of docs/model.md: the force laws (pure functions, mirrored one for one by
//! `shaders/laws.wgsl`), the faceted drum, and the stability rules that choose and
//! refuse time steps.

pub mod drum;
pub mod laws;
pub mod material;
pub mod stability;
