//! `wetdem run`: from a validated scene to the outputs. `setup` turns a scene into an
//! engine (drum, bed, dt, stability checks); `execute` settles the bed, wets it, steps,
//! samples granules, writes the files and checkpoints (`checkpoint`), and continues a run
//! from its checkpoint.

pub mod checkpoint;
pub mod estimate;
mod execute;
pub mod lock;
mod progress;
pub mod results;
mod setup;

pub use execute::execute;
pub use setup::*;

use crate::experiment::scene::SceneError;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// How a run failed, with its exit code (docs/scene.md); each carries its whole message.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// exit 2
    #[error("{0}")]
    BadInput(String),
    /// exit 3
    #[error("{0}")]
    Unstable(String),
    /// exit 1
    #[error("{0}")]
    Other(String),
    /// exit 130: stopped by SIGINT/SIGTERM (or a test's stop) after writing a checkpoint
    #[error("{0}")]
    Interrupted(String),
}

impl RunError {
    pub fn exit_code(&self) -> i32 {
        match self {
            RunError::BadInput(_) => 2,
            RunError::Unstable(_) => 3,
            RunError::Other(_) => 1,
            RunError::Interrupted(_) => 130,
        }
    }
}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::BadInput(format!("error: {e}"))
    }
}

/// What a run tells a study's display as it goes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Status {
    /// steps done / steps to do, settling included
    pub fraction: f64,
    /// measured rotations so far, and the last sample's N_g (after wetting)
    pub rotations: f64,
    pub n_g: Option<usize>,
}

/// Called with each progress update.
pub type Observer = Arc<dyn Fn(Status) + Send + Sync>;

/// Options of `wetdem run` beyond the scene.
#[derive(Clone, Default)]
pub struct RunOptions {
    pub out: Option<PathBuf>,
    pub force: bool,
    /// no progress output
    pub quiet: bool,
    /// overrides numerics.threads when set
    pub threads: Option<usize>,
    pub backend: BackendChoice,
    /// continue the run in `out` from its checkpoint (`wetdem run --resume DIR`)
    pub resume: bool,
    /// raised by SIGINT/SIGTERM: the run finishes its chunk of steps, writes a
    /// checkpoint and stops with exit 130
    pub stop: Option<Arc<AtomicBool>>,
    /// for tests: stop as if interrupted once this many steps (settling included) are done
    pub stop_after: Option<u64>,
    /// a study's display
    pub observer: Option<Observer>,
    /// a study's GPU ensemble and this run's seat number in it (docs/gpu.md, Ensembles)
    pub ensemble: Option<(Arc<crate::engine::ensemble::Hub>, usize)>,
}

/// Which engine steps the run (docs/scene.md).
#[derive(Debug, Clone, Default, PartialEq)]
pub enum BackendChoice {
    /// a hardware GPU when wgpu finds one, else the CPU engine
    #[default]
    Auto,
    Cpu,
    /// the GPU engine; a software adapter when there is no hardware one
    Gpu {
        adapter: Option<String>,
    },
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub dir: PathBuf,
    pub summary: serde_json::Value,
}

fn log(quiet: bool, s: impl AsRef<str>) {
    if !quiet {
        eprintln!("{}", s.as_ref());
    }
}
