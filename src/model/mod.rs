//! The model of docs/model.md: the force laws (pure functions, mirrored one for one by
//! `shaders/laws.wgsl`), the dry contact law in four lanes for the CPU engine (`lanes`,
//! held bit-equal to `laws` by tests/lanes_law.rs), the faceted drum and drums from meshes, and the stability
//! rules that choose and refuse time steps.

pub mod drum;
pub mod lanes;
pub mod laws;
pub mod material;
pub mod mesh;
pub mod stability;
