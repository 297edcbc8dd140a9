//! wetdem: DEM of wet granular media in a rotating drum.
//!
//! The physics contract is `docs/model.md`; the scene and output interface `docs/scene.md`.

pub mod cpu;
pub mod drum;
pub mod neighbor;
pub mod physics;
pub mod scene;
pub mod bed;
pub mod granule;
pub mod output;
pub mod run;
pub mod stability;
