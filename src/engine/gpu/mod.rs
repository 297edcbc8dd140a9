//! The GPU engine (docs/gpu.md): WGSL kernels through wgpu. `context` (adapter choice,
//! device, `wetdem info`), `engine` (the step's kernels, held to the CPU engine by the
//! tests) and `probe` (the probe kernel that evaluates shaders/laws.wgsl for the equality
//! test against `model::laws`).

pub mod context;
pub mod engine;
pub mod probe;

pub use context::{AdapterChoice, AdapterSummary, GpuContext, GpuError};
