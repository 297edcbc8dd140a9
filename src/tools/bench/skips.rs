//! What skipping unneeded work saves: the same run with and without each skip.

use super::*;
use crate::experiment::scene::gpu_slots_for;

/// One skip measured: the same bed and steps with and without it.
pub struct SkipRow {
    pub scene: String,
    pub skip: String,
    pub seconds_with: f64,
    pub seconds_without: f64,
    /// largest position difference between the two runs / d_min
    pub max_difference: f64,
}

/// A timed run: its seconds, and the positions by id where it stayed stable.
type Timed = (f64, Option<Vec<DVec3>>);

/// The skips of a dry bed, each timed against the same run without it over `steps`
/// steps at t_col/20: the bond passes (CPU) and the WET specialisation (GPU), and list
/// rebuilds only past half the skin against a rebuild every step (both engines; the
/// GPU's only outside `quick`).
pub fn skip_rows(pr: &Prepared, steps: u64, threads: usize, ctx: &mut Option<GpuContext>, quick: bool) -> Vec<SkipRow> {
    let dt = pr.t_col / 20.0;
    let viscous = pr.treatment.viscous;
    // The GPU's skips only in the full sweep: on a software adapter its rebuild-every-step
    // rows were a fifth of the quick look's time.
    let (dry, gpu) = (!pr.p.wet.iter().any(|&w| w), ctx.is_some() && !quick);
    // One timed run on the CPU engine, or on the GPU engine with the context (given back
    // after): the skin, and `all` the liquid passes kept in a dry bed.
    let mut run = |gpu: bool, skin: f64, all: bool| -> Timed {
        let mut e = pr.engine_at(dt, viscous, skin, 10, None, threads);
        if all {
            e.run_all_passes();
        }
        let c = match gpu {
            true => match ctx.take() {
                Some(c) => Some(c),
                None => return (f64::NAN, None),
            },
            false => None,
        };
        let slots = gpu_slots_for(&pr.scene);
        let opt = GpuOptions { slots, all_passes: all, ..Default::default() };
        let Ok(mut sim) = Simulation::new(&mut e, c, opt) else { return (f64::NAN, None) };
        let t = Instant::now();
        let ok = sim.run(steps).is_ok();
        let s = t.elapsed().as_secs_f64();
        sim.sync();
        if gpu {
            *ctx = sim.into_context();
        }
        (s, ok.then(|| by_id(&e)))
    };
    let mut measured: Vec<(&str, Timed, Timed)> = Vec::new();
    if dry {
        measured.push(("CPU: no bond passes in a dry bed", run(false, 0.2, false), run(false, 0.2, true)));
    }
    // A skin of 1e-9 d_min: every step moves some particle past half of it.
    measured.push((
        "CPU: rebuild only past half the skin (0.2 d_min) vs every step",
        run(false, 0.2, false),
        run(false, 1e-9, false),
    ));
    if gpu {
        if dry {
            let (a, b) = (run(true, 0.2, false), run(true, 0.2, true));
            measured.push(("GPU: WET = false (no bond/count passes, no liquid branch)", a, b));
        }
        let (a, b) = (run(true, 0.2, false), run(true, 1e-9, false));
        measured.push(("GPU: rebuild only past half the skin (0.2 d_min) vs every step", a, b));
    }
    measured
        .into_iter()
        .map(|(skip, with, without)| SkipRow {
            scene: pr.name.clone(),
            skip: skip.into(),
            seconds_with: with.0,
            seconds_without: without.0,
            max_difference: match (&with.1, &without.1) {
                (Some(a), Some(b)) => a.iter().zip(b).map(|(x, y)| (*x - *y).length()).fold(0.0, f64::max) / pr.d_min,
                _ => f64::NAN,
            },
        })
        .collect()
}

pub(super) fn by_id(e: &CpuEngine) -> Vec<DVec3> {
    e.index_of_id().iter().map(|&i| e.p.pos[i]).collect()
}

/// The skips as a Markdown table.
pub fn skip_markdown(rows: &[SkipRow], steps: u64) -> String {
    let mut s = format!(
        "| scene | skip ({steps} steps at t_col/20) | s with | s without | saved | max position difference / d_min |\n| --- | --- | --- | --- | --- | --- |\n"
    );
    for r in rows {
        writeln!(
            s,
            "| {} | {} | {:.3} | {:.3} | {:.2}x | {:.1e} |",
            r.scene,
            r.skip,
            r.seconds_with,
            r.seconds_without,
            r.seconds_without / r.seconds_with,
            r.max_difference
        )
        .unwrap();
    }
    s
}
