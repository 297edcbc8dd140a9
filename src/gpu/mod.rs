//! The GPU engine (issue 3): WGSL kernels through wgpu. So far: the context (adapter
//! choice, device, `wetdem info`) and the force laws in WGSL (`shaders/laws.wgsl`) with a
//! probe kernel that evaluates them for the equality test against `physics`.

pub mod context;
pub mod engine;
pub mod laws;

pub use context::{AdapterChoice, AdapterSummary, GpuContext, GpuError};
