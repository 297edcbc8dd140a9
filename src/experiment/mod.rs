//! The experiment: a scene file, the bed it pours and wets, the granules found in it,
//! one run of the engine over the drum's rotations, a study of many runs, and what they
//! write.

pub mod bed;
pub mod granule;
pub mod output;
pub mod presets;
pub mod run;
pub mod scene;
pub mod study;
