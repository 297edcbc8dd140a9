//! Checkpoints (docs/scene.md, "Checkpoints and resuming"): everything the next step of a
//! run needs, written whole (temp file + rename) to `checkpoint.bin` in the run's
//! directory: the CPU engine's state (positions, velocities, spins, forces, the
//! neighbour list with its contact and wall springs, bonds and their liquid, the step
//! count that times the re-sorts), the run's books (stage, steps done, the granule
//! tracker and its samples, the liquid's drift) and the scene it belongs to; for a GPU
//! run also the device's state of it (`MemberState`: positions, springs, lists, bonds,
//! the order it re-sorted them into), over the CPU engine's synced copy. No random
//! state is needed: the bed's generator is used only before settling. From it
//! `wetdem run --resume DIR` continues bit for bit, on the engine that wrote it. A
//! finished run keeps its last checkpoint, so that it can be continued to a longer
//! horizon (`--resume DIR --set time.rotations=R`).
//!
//! The file is an 8-byte magic, the format version (u32, little end) and the rest in
//! postcard (serde): the version is read first so that a checkpoint of another layout is
//! refused with a message rather than misread. Under a rolling law a second postcard
//! section follows the first, the contacts' rolling torques (`EngineState::rolling`):
//! a file without it (every earlier one) is a run without rolling torques, so format 4
//! still reads.

use crate::engine::cpu::EngineState;
use crate::experiment::granule::GranuleTracker;
use crate::experiment::output::{self, GranuleLog};
use crate::experiment::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file name in a run's directory.
pub const FILE: &str = "checkpoint.bin";
/// Raised whenever `Checkpoint`, `RunBook` or `EngineState` change layout or meaning
/// (2: re-sorts every `reorder_steps` steps instead of every so many builds, so a
/// format-1 run would not continue with its own bits; 3: the GPU engine's state; 4: the
/// split damping update's phase time).
pub const FORMAT: u32 = 4;
const MAGIC: &[u8; 8] = b"WETDEMCK";

/// What a run has done so far, besides the engine's state.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RunBook {
    /// settling steps done
    pub settled: u64,
    /// the bed is wetted and the measured part has begun
    pub wetted: bool,
    /// measured steps done
    pub done: u64,
    /// the engine's step and time when the measured part began
    pub step0: u64,
    pub t0: f64,
    pub tracker: Option<GranuleTracker>,
    pub glog: Option<GranuleLog>,
    pub seed_point: Option<[f64; 3]>,
    pub liquid_total: f64,
    pub liquid_drift_max: f64,
    /// wall-clock seconds of the measured steps and of settling, over all sessions
    pub wall: f64,
    pub settle_seconds: f64,
}

#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    /// the scene as the run recorded it (`toml::to_string` of the parsed scene)
    pub scene: String,
    /// the dt it resolved (s)
    pub dt: f64,
    pub book: RunBook,
    pub engine: EngineState,
    /// a GPU run's device state (None: written by the CPU engine)
    pub gpu: Option<crate::engine::gpu::engine::MemberState>,
}

/// Write `ck` to `dir/checkpoint.bin`, whole.
pub fn save(dir: &Path, ck: &Checkpoint) -> Result<(), String> {
    let mut bytes = MAGIC.to_vec();
    bytes.extend_from_slice(&FORMAT.to_le_bytes());
    let body = postcard::to_stdvec(ck).map_err(|e| format!("cannot encode the checkpoint: {e}"))?;
    bytes.extend_from_slice(&body);
    if !ck.engine.rolling.is_empty() {
        let rolling = (&ck.engine.rolling, &ck.engine.wall_rolling);
        bytes.extend(postcard::to_stdvec(&rolling).map_err(|e| format!("cannot encode the rolling torques: {e}"))?);
    }
    output::write_atomic(&dir.join(FILE), &bytes).map_err(|e| format!("writing {}: {e}", dir.join(FILE).display()))
}

/// Read `dir/checkpoint.bin` and check that it belongs to `scene` at `dt`.
pub fn load(dir: &Path, scene: &str, dt: f64) -> Result<Checkpoint, String> {
    let path = dir.join(FILE);
    let bytes = std::fs::read(&path).map_err(|e| {
        format!("{} has no checkpoint to resume from ({}: {e}); run the scene afresh with --out", dir.display(), FILE)
    })?;
    if bytes.len() < 12 || &bytes[..8] != MAGIC {
        return Err(format!("{} is not a wetdem checkpoint", path.display()));
    }
    let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(format!(
            "{} has checkpoint format {format}; this wetdem reads format {FORMAT}: run the scene afresh (or resume it with the wetdem that wrote it)",
            path.display()
        ));
    }
    let damaged = |e: postcard::Error| format!("{} is damaged: {e}", path.display());
    let (mut ck, rest): (Checkpoint, &[u8]) = postcard::take_from_bytes(&bytes[12..]).map_err(damaged)?;
    if !rest.is_empty() {
        (ck.engine.rolling, ck.engine.wall_rolling) = postcard::from_bytes(rest).map_err(damaged)?;
    }
    if ck.dt != dt || (ck.scene != scene && !horizon_only(&ck.scene, scene)) {
        let key = first_difference(&ck.scene, scene);
        return Err(format!(
            "{} belongs to another scene (first difference: {key}); a checkpoint is resumed only with the scene.toml it was written with, its horizon (time.rotations or time.steps) aside",
            path.display()
        ));
    }
    Ok(ck)
}

/// Whether two recorded scenes differ at most in their horizon (a run continued to a
/// longer one: nothing else of the scene decides its steps).
fn horizon_only(a: &str, b: &str) -> bool {
    match (toml::from_str::<Scene>(a), toml::from_str::<Scene>(b)) {
        (Ok(x), Ok(y)) => x.same_but_horizon(&y),
        _ => false,
    }
}

/// The first line where two scene texts differ, for the refusal's message.
fn first_difference(a: &str, b: &str) -> String {
    let (mut la, mut lb) = (a.lines(), b.lines());
    loop {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => continue,
            (x, y) => return format!("checkpoint `{}`, scene `{}`", x.unwrap_or("(end)"), y.unwrap_or("(end)")),
        }
    }
}
