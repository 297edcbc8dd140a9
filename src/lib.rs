//! wetdem: DEM of wet granular media in a rotating drum.
//!
//! The physics contract is `docs/model.md`; the scene and output interface `docs/scene.md`.

pub mod analytics;
pub mod bed;
pub mod bench;

pub mod cpu;
pub mod drum;
pub mod engine;
pub mod gpu;
pub mod granule;
pub mod horizon;
pub mod neighbor;
pub mod output;
pub mod physics;
pub mod presets;
pub mod run;
pub mod scene;
pub mod stability;
pub mod stress;
pub mod study;

pub mod team;
pub mod vtk;
