//! wetdem: DEM of wet granular media in a rotating drum.
//!
//! The physics contract is `docs/model.md`; the scene and output interface `docs/scene.md`.
//! Four layers, each a folder (docs/architecture.md):
//!
//! - [`model`]: the force laws as pure functions, the drum, the stability rules;
//! - [`engine`]: the CPU reference engine and the GPU engine behind one interface;
//! - [`experiment`]: the scene, the bed and its granules, the run, the study, the outputs;
//! - [`tools`]: the benchmark and the stress test.

pub mod engine;
pub mod experiment;
pub mod model;
pub mod tools;
