//! The GPU engine (docs/gpu.md): WGSL kernels through wgpu. `context` (adapter choice,
//! device, `wetdem info`), `layout` (the kernels' interface: source, bindings by name,
//! control slots), `build` (the engine made from a CPU engine's state), `engine` (the
//! step's submissions and read-backs, held to the CPU engine by the tests) and `probe`
//! (kernels that evaluate shaders/laws.wgsl and drum.wgsl for the equality tests against
//! `model::laws` and `model::drum`).

mod build;
pub mod context;
pub mod engine;
pub mod layout;
pub mod probe;
pub mod rows;

pub use context::{AdapterChoice, AdapterSummary, GpuContext, GpuError};
