//! Which engine a run steps on (docs/gpu.md, "Which backend and precision"): the CPU
//! engine, a GPU context with its kernels' precision, or a seat in a study's GPU ensemble;
//! and how the summary names it.

use super::*;

/// How the summary names the engine that ran.
#[derive(Debug, Clone, Serialize)]
pub(super) struct EngineLabel {
    pub(super) backend: &'static str,
    /// the arithmetic of the step (the CPU engine is f64)
    pub(super) precision: &'static str,
    pub(super) adapter: Option<String>,
    pub(super) threads: usize,
    /// the GPU lists' neighbour slots a particle
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) gpu_slots: Option<u32>,
    /// the GPU ensemble the run stepped in (a study's runs, docs/gpu.md)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) ensemble: Option<EnsembleEntry>,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub(super) struct EnsembleEntry {
    pub(super) members: usize,
    pub(super) index: usize,
}

/// The kernels a scene asks for: auto takes f32 where f32 positions resolve its resting
/// contacts (`unresolved` false), mixed where not.
pub(super) fn wanted_precision(asked: GpuPrecision, unresolved: bool) -> Precision {
    match asked {
        GpuPrecision::Auto if unresolved => Precision::Mixed,
        GpuPrecision::Auto | GpuPrecision::F32 => Precision::F32,
        GpuPrecision::Mixed => Precision::Mixed,
        GpuPrecision::F64 => Precision::F64,
    }
}

/// A study's run in a GPU ensemble (`RunOptions::ensemble`): joined with the bed's state
/// and the kernels the scene asks for; the ensemble runs in the most its members ask for.
/// Returns the ensemble's slots too (the most any member asks for).
pub(super) fn join_ensemble(scene: &Scene, e: &CpuEngine, seat: &mut Seat) -> Result<(Pick, u32), RunError> {
    let unresolved = f32_resolution_note(e);
    let wanted = wanted_precision(scene.numerics.gpu_precision, unresolved.is_some());
    let slots = gpu_slots_for(scene);
    let (precision, slots) = seat.join(e, wanted, slots).map_err(|err| RunError::BadInput(format!("error: {err}")))?;
    let warning = (precision == Precision::F32).then_some(unresolved).flatten();
    Ok((Pick { ctx: None, precision, reason: None, warning }, slots))
}

/// What a run steps on (docs/gpu.md, "Which backend and precision"): a GPU context and
/// its kernels' arithmetic, or the CPU engine; with what the start-up report says why.
pub(super) struct Pick {
    pub(super) ctx: Option<GpuContext>,
    pub(super) precision: Precision,
    /// why auto chose as it did
    pub(super) reason: Option<String>,
    /// f32 kernels on a scene whose resting contacts f32 does not resolve (logged and
    /// kept in summary.json)
    pub(super) warning: Option<String>,
}

impl Pick {
    fn cpu(reason: Option<String>) -> Pick {
        Pick { ctx: None, precision: Precision::F64, reason, warning: None }
    }
}

/// The rule: `numerics.gpu_precision = "auto"` takes f32 kernels where f32 positions
/// resolve the resting contacts and the mixed ones (f64 positions) where they do not;
/// `--backend auto` takes a hardware GPU that runs those kernels, else the CPU engine;
/// `--backend gpu` any adapter, falling back to f32 with a warning where it lacks the
/// SHADER_F64 that mixed needs.
pub(super) fn choose_backend(scene: &Scene, e: &CpuEngine, opts: &RunOptions) -> Result<Pick, RunError> {
    let unresolved = f32_resolution_note(e);
    let asked = scene.numerics.gpu_precision;
    let wanted = wanted_precision(asked, unresolved.is_some());
    let f32_warning = || {
        (wanted == Precision::F32)
            .then(|| unresolved.as_ref().map(|n| format!("{n} (numerics.gpu_precision = \"mixed\" resolves them)")))
            .flatten()
    };
    let mixed_reason = || {
        (asked == GpuPrecision::Auto && wanted == Precision::Mixed).then(|| {
            format!("mixed precision (f64 positions, f32 forces), since {}", unresolved.clone().unwrap_or_default())
        })
    };
    let gpu = |ctx, precision, warning| Pick { ctx: Some(ctx), precision, reason: mixed_reason(), warning };
    match &opts.backend {
        BackendChoice::Cpu => Ok(Pick::cpu(None)),
        BackendChoice::Auto => {
            let hardware = AdapterChoice { name: None, allow_software: false };
            if let Some(note) = f32_warning() {
                // f32 asked for on a scene it does not resolve: the CPU engine.
                return Ok(Pick::cpu(Some(format!("CPU engine, since {note}"))));
            }
            let Ok(adapter) = choose_adapter(&hardware) else { return Ok(Pick::cpu(None)) };
            let name = adapter.get_info().name;
            if wanted.positions_f64() && !AdapterSummary::of(&adapter).shader_f64 {
                let why = format!("the {} kernels this scene needs use SHADER_F64, which {name} lacks", wanted.name());
                return Ok(Pick::cpu(Some(format!("CPU engine, since {why}"))));
            }
            Ok(match GpuContext::open(adapter, wanted.positions_f64()) {
                Ok(ctx) => gpu(ctx, wanted, None),
                Err(_) => Pick::cpu(None),
            })
        }
        BackendChoice::Gpu { adapter } => {
            let choice = AdapterChoice { name: adapter.clone(), allow_software: true };
            match GpuContext::new(&choice, wanted.positions_f64()) {
                Ok(ctx) => Ok(gpu(ctx, wanted, f32_warning())),
                Err(err) if asked == GpuPrecision::Auto && wanted == Precision::Mixed => {
                    let ctx = GpuContext::new(&choice, false)
                        .map_err(|e| RunError::BadInput(format!("error: --backend gpu: {e}")))?;
                    let note = format!("{} ({err}: the mixed kernels cannot run)", unresolved.unwrap_or_default());
                    Ok(Pick { ctx: Some(ctx), precision: Precision::F32, reason: None, warning: Some(note) })
                }
                Err(err) => {
                    let hint = if wanted.positions_f64() {
                        format!(
                            " (numerics.gpu_precision = \"{}\" needs SHADER_F64; \"f32\" runs anywhere)",
                            wanted.name()
                        )
                    } else {
                        String::new()
                    };
                    Err(RunError::BadInput(format!("error: --backend gpu: {err}{hint}")))
                }
            }
        }
    }
}
