//! `wetdem stress`: numerical stability, measured (docs/stability.md).
//!
//! Three parts. A dt sweep runs prepared beds at dt = t_col / n for each viscous
//! treatment, past the start-up refusal (the engine is built directly), and records
//! where each actually goes unstable against what docs/model.md 6 predicts and the refusal
//! allows. Extremes run whole scenes through `wetdem run`'s own path and classify the
//! result: ran (finite, inside the drum), refused (exit 2) or stopped as unstable
//! (exit 3), never NaN with exit 0. A soak runs a small wet drum for many steps and
//! watches the liquid, the energy and the memory.

use crate::engine::cpu::CpuEngine;
use crate::experiment::output;
use crate::experiment::run::{execute, BackendChoice, RunError, RunOptions};
use crate::experiment::scene::parse_scene;
use crate::model::laws::Viscous;
use crate::model::stability;
use crate::tools::bench::{prepare_overridden, Prepared};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One dt of the sweep.
#[derive(Debug, Clone)]
pub struct SweepRow {
    pub scene: String,
    pub viscous: Viscous,
    /// t_col / dt
    pub steps_per_collision: f64,
    pub dt: f64,
    /// `(w dt)^2 + 2 c dt/m`, smallest pair, normal and tangential (stable below 4)
    pub normal_index: f64,
    pub tangential_index: f64,
    /// the start-up refusal's message, if it would refuse this dt
    pub refused: Option<String>,
    /// None: ran the horizon; Some: why it stopped or blew up
    pub failure: Option<String>,
    /// largest kinetic + rotational energy over the horizon / the same of the reference
    pub energy_ratio: f64,
    pub steps: u64,
}

impl SweepRow {
    pub fn stable(&self) -> bool {
        self.failure.is_none()
    }
}

/// Largest kinetic + rotational energy reached over a run of `tcols` collision times at
/// `t_col / n`, sampled every collision time; or the instability that stopped it.
fn energy_peak(pr: &Prepared, n: f64, viscous: Viscous, tcols: u64, threads: usize) -> (f64, u64, Option<String>) {
    let dt = pr.t_col / n;
    let mut e = pr.engine_at(dt, viscous, 0.2, 10, None, threads);
    let per = n.ceil() as u64;
    let mut peak = kinetic(&e);
    let mut steps = 0;
    for _ in 0..tcols {
        if let Err(i) = e.run(per) {
            return (peak, steps, Some(i.to_string()));
        }
        steps += per;
        let k = kinetic(&e);
        if !k.is_finite() {
            return (peak, steps, Some("non-finite energy".into()));
        }
        peak = peak.max(k);
    }
    (peak, steps, None)
}

fn kinetic(e: &CpuEngine) -> f64 {
    let en = e.energy_without_springs();
    en.kinetic + en.rotational
}

/// A run counts as blown up when its peak energy exceeds the reference's by this factor
/// (a stable run at coarse dt differs from the fine one by percents, docs/model.md 6's table;
/// an unstable mode grows without bound).
pub const BLOW_UP: f64 = 10.0;

/// The dt sweep of one prepared bed and viscous treatment. The reference is the same
/// bed at `t_col / 50`.
pub fn dt_sweep(pr: &Prepared, viscous: Viscous, ns: &[f64], tcols: u64, threads: usize) -> Vec<SweepRow> {
    let (ref_peak, _, ref_fail) = energy_peak(pr, 50.0, viscous, tcols, threads);
    let mut rows = Vec::new();
    for &n in ns {
        let dt = pr.t_col / n;
        let (peak, steps, mut failure) = energy_peak(pr, n, viscous, tcols, threads);
        let ratio = peak / ref_peak;
        if failure.is_none() && ratio > BLOW_UP {
            failure = Some(format!("energy blow-up: peak {ratio:.1}x the reference's"));
        }
        if let Some(f) = &ref_fail {
            failure = Some(format!("reference at t_col/50 failed too: {f}"));
        }
        let m = pr.margins(dt, viscous);
        rows.push(SweepRow {
            scene: pr.name.clone(),
            viscous,
            steps_per_collision: n,
            dt,
            normal_index: m.normal_index,
            tangential_index: m.tangential_index,
            refused: stability::refusal(&m, viscous),
            failure,
            energy_ratio: ratio,
            steps,
        });
    }
    rows
}

/// Rows where the start-up check lets a dt through that then failed: the refusal is
/// on the unsafe side of the measured boundary there.
pub fn unsafe_rows(rows: &[SweepRow]) -> Vec<&SweepRow> {
    rows.iter().filter(|r| r.refused.is_none() && !r.stable()).collect()
}

/// How an extreme scene ended.
#[derive(Debug, Clone)]
pub struct ExtremeRow {
    pub name: String,
    pub what: String,
    /// "ran", "refused" (exit 2) or "unstable" (exit 3), or "FAILED: ..." (NaN output
    /// with exit 0, or anything else)
    pub outcome: String,
    pub message: String,
    pub seconds: f64,
}

/// The extreme scenes: (name, what it tests, scene text, `--set` overrides). Sizes are small so that the
/// whole list runs in about a minute; `scale` multiplies the particle counts.
pub fn extreme_scenes(scale: f64) -> Vec<(String, String, String, Vec<String>)> {
    let count = ((600.0 * scale).round() as usize).max(20);
    // One drum bed; each extreme changes it through the `--set` overrides a user has.
    let bed = format!(
        "[material]\ngamma_n = 4e-3\ngamma_t = 4e-3\n[time]\ndt = \"auto\"\nrotations = 0.2\n\
         [drum]\nfacets = 48\nfroude = 0.5\n[bed]\ncount = {count}\nd_min = 1e-3\nsize_ratio = 2.0\nclasses = 2\n\
         fill = 0.2\nsettle_rotations = 0.2\ngranule = {}\nfree_wet = {}\n",
        (count / 10).max(2),
        (count / 5).max(2),
    );
    let sets = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let all_wet = format!("bed.free_wet={}", count - (count / 10).max(2));
    let mut v = vec![
        ("size-ratio-10", "polydisperse bed, d_max / d_min = 10", sets(&["bed.size_ratio=10.0", "bed.classes=3"])),
        (
            "froude-1e-3",
            "a drum turning at Fr = 1e-3 (slumping)",
            sets(&["drum.froude=1e-3", "time.rotations=0.05", "bed.settle_rotations=0.01"]),
        ),
        ("froude-2", "a drum turning at Fr = 2 (centrifuging)", sets(&["drum.froude=2.0", "time.rotations=1.0"])),
        ("all-wet", "every particle wet (seed + free wet = count)", vec![all_wet]),
        ("packed-drum", "the largest fill the scene allows (bed.fill = 0.5)", sets(&["bed.fill=0.5"])),
    ]
    .into_iter()
    .map(|(name, what, s)| (name.to_string(), what.to_string(), bed.clone(), s))
    .collect::<Vec<_>>();
    // Heavy initial overlaps: 8 spheres of 1 mm, 40 % of a diameter into each other, in
    // a drum at rest; and a wet pair approaching at 0.1 m/s from a gap of 1e-12 m (the
    // lubrication force near zero gap, regularised by the asperity length).
    let mut overlap = String::from(
        "[material]\ngamma_n = 4e-3\ngamma_t = 4e-3\n[time]\ndt = \"auto\"\nsteps = 20000\n\
         [drum]\ndiameter = 0.02\nlength = 0.02\nfacets = 48\nomega = 0.0\n[output]\ngranule_every = 1000\n",
    );
    for k in 0..8 {
        let x = -0.0021 + 0.0006 * k as f64;
        writeln!(overlap, "[[particle]]\npos = [{x:.6}, 0.0, 0.0]\nradius = 5e-4\nwet = {}", k % 2 == 0).unwrap();
    }
    v.push(("heavy-overlap".into(), "8 spheres overlapping by 40 % of a diameter".into(), overlap, Vec::new()));
    let gap = "gravity = [0.0, 0.0, 0.0]\n[material]\ngamma_n = 4e-3\ngamma_t = 4e-3\n[time]\ndt = \"auto\"\nsteps = 20000\n\
               [output]\ngranule_every = 1000\n\
               [[particle]]\npos = [-5.0000000000005e-4, 0.0, 0.0]\nvel = [0.05, 0.0, 0.0]\nradius = 5e-4\nwet = true\n\
               [[particle]]\npos = [5.0000000000005e-4, 0.0, 0.0]\nvel = [-0.05, 0.0, 0.0]\nradius = 5e-4\nwet = true\n";
    v.push((
        "near-zero-gap".into(),
        "wet pair at 1e-12 m gap approaching at 0.1 m/s".into(),
        gap.to_string(),
        Vec::new(),
    ));
    v
}

/// Run one extreme scene the way `wetdem run` does and classify the end.
pub fn run_extreme(name: &str, what: &str, text: &str, sets: &[String], dir: &Path, threads: usize) -> ExtremeRow {
    let t = Instant::now();
    let row = |outcome: &str, message: String| ExtremeRow {
        name: name.into(),
        what: what.into(),
        outcome: outcome.into(),
        message,
        seconds: t.elapsed().as_secs_f64(),
    };
    let (scene, src) = match parse_scene(name, text, sets) {
        Ok(v) => v,
        Err(e) => return row("refused", e.to_string()),
    };
    let opts = RunOptions {
        out: Some(dir.join(name)),
        force: true,
        quiet: true,
        threads: Some(threads),
        backend: BackendChoice::Cpu,
        ..Default::default()
    };
    match execute(&scene, &src, &opts) {
        Ok(r) => {
            // Exit 0 must mean a finite state inside the drum.
            let state = std::fs::read_to_string(r.dir.join("state_final.csv")).unwrap_or_default();
            let finite = state.lines().skip(1).all(|l| {
                l.split(',').take(11).skip(1).all(|x| x.parse::<f64>().map(|v| v.is_finite()).unwrap_or(false))
            });
            let rows = state.lines().count().saturating_sub(1);
            if !finite || rows == 0 {
                return row("FAILED", format!("exit 0 but state_final.csv has non-finite values ({rows} rows)"));
            }
            let s = &r.summary;
            row(
                "ran",
                format!(
                    "{} steps, {:.3e} particle-steps/s, liquid drift {:.1e}{}",
                    s["steps"],
                    s["particle_steps_per_second"].as_f64().unwrap_or(0.0),
                    s["liquid"]["max_relative_drift"].as_f64().unwrap_or(0.0),
                    s["granule"]["n_g"].as_u64().map(|g| format!(", N_g {g}")).unwrap_or_default()
                ),
            )
        }
        Err(RunError::BadInput(m)) => row("refused", m.lines().next().unwrap_or("").to_string()),
        Err(RunError::Unstable(m)) => row("unstable", m.lines().next().unwrap_or("").to_string()),
        Err(RunError::Other(m) | RunError::Interrupted(m)) => row("FAILED", m),
    }
}

/// One sample of the soak.
#[derive(Debug, Clone, Copy)]
pub struct SoakSample {
    pub step: u64,
    /// |liquid in bonds and films - total| / total
    pub liquid_drift: f64,
    pub kinetic: f64,
    pub bonds: usize,
    /// resident memory (bytes), 0 where /proc is missing
    pub rss: u64,
}

fn rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|x| x.parse::<u64>().ok()))
        .map(|pages| pages * 4096)
        .unwrap_or(0)
}

/// Run a prepared wet drum for `steps`, sampling `samples` times.
pub fn soak(pr: &Prepared, steps: u64, samples: u64, threads: usize) -> Result<Vec<SoakSample>, String> {
    let mut e = pr.engine_at(pr.dt, pr.treatment.viscous, pr.scene.numerics.skin, 10, None, threads);
    let total = e.liquid_total();
    let every = (steps / samples).max(1);
    let mut out = Vec::new();
    let mut done = 0;
    while done < steps {
        let k = every.min(steps - done);
        e.run(k).map_err(|i| i.to_string())?;
        done += k;
        let bonds = e.bonds();
        let held = crate::engine::cpu::liquid_in_bonds_and_films(&e, &bonds);
        out.push(SoakSample {
            step: done,
            liquid_drift: if total > 0.0 { (held - total).abs() / total } else { 0.0 },
            kinetic: kinetic(&e),
            bonds: bonds.len(),
            rss: rss_bytes(),
        });
    }
    Ok(out)
}

/// What `wetdem stress` was asked to do.
pub struct StressOptions {
    pub quick: bool,
    /// only part 4, the long-horizon check
    pub horizon_only: bool,
    /// only part 1, the dt sweep
    pub sweep_only: bool,
    pub out: PathBuf,
    pub force: bool,
    pub threads: usize,
    /// the viscous treatments of the long-horizon check, side by side
    pub horizon_viscous: Vec<crate::model::laws::Treatment>,
    /// the long-horizon check's beds by name (empty: all of `horizon_scenes`)
    pub horizon_scenes: Vec<String>,
}

/// The sweep's scenes: (name, scene file, overrides).
pub fn sweep_scenes() -> Vec<(&'static str, &'static str, Vec<String>)> {
    vec![
        (
            "dry-10um-1k",
            "configs/bench/dry-5k.toml",
            vec![
                "bed.count=1000".into(),
                // the 5000-particle drum scaled by (1/5)^(1/3): the same 20 % fill
                "drum.diameter=2.5543e-4".into(),
                "drum.length=8.5143e-5".into(),
                "bed.settle_rotations=0.15".into(),
            ],
        ),
        (
            "wet-10um-1k",
            "configs/bench/wet-10um-5k.toml",
            vec!["bed.count=1000".into(), "bed.granule=50".into(), "bed.free_wet=100".into()],
        ),
        ("quick-1k", "configs/quick.toml", vec!["bed.count=1000".into(), "bed.settle_rotations=0.3".into()]),
    ]
}

fn viscous_name(v: Viscous) -> &'static str {
    v.name()
}

/// Run the four parts (or the long horizon alone); write `sweep.csv`, `extremes.csv`,
/// `soak.csv`, `stress.md` and the plots into `opts.out`. Returns the Markdown report.
pub fn stress(opts: &StressOptions) -> Result<String, RunError> {
    output::prepare_dir(&opts.out, opts.force).map_err(RunError::BadInput)?;
    let started = Instant::now();
    let mut md = String::new();
    if opts.horizon_only {
        md.push_str(&horizon_part(opts)?);
        write(opts, "stress.md", &md)?;
        return Ok(md);
    }
    if opts.sweep_only {
        sweep_part(opts, &mut md)?;
        write(opts, "stress.md", &md)?;
        return Ok(md);
    }
    sweep_part(opts, &mut md)?;
    let extremes_failed = extremes_part(opts, &mut md)?;
    let soak_failed = soak_part(opts, &mut md)?;
    md.push_str(&horizon_part(opts)?);
    writeln!(
        md,
        "(`wetdem stress{}` in {:.0} s)",
        if opts.quick { " --quick" } else { "" },
        started.elapsed().as_secs_f64()
    )
    .unwrap();
    write(opts, "stress.md", &md)?;
    if extremes_failed || soak_failed {
        return Err(RunError::Other(format!(
            "error: a stress case failed (see {})",
            opts.out.join("stress.md").display()
        )));
    }
    Ok(md)
}

/// A result file of the stress run, written whole.
fn write(opts: &StressOptions, name: &str, text: &str) -> Result<(), RunError> {
    output::write_atomic(&opts.out.join(name), text.as_bytes())
        .map_err(|e| RunError::Other(format!("writing to {}: {e}", opts.out.display())))
}

/// Part 1, the dt sweep: every sweep scene under the three viscous treatments over the
/// steps-per-collision list; `sweep.csv`, `sweep.png` and its section of the report.
fn sweep_part(opts: &StressOptions, md: &mut String) -> Result<(), RunError> {
    let ns: Vec<f64> = if opts.quick {
        vec![1.2, 1.6, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0]
    } else {
        vec![1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.25, 2.5, 2.75, 3.0, 3.5, 4.0, 5.0, 6.0, 8.0, 10.0, 20.0]
    };
    let tcols = if opts.quick { 300 } else { 2000 };
    let mut sweep = Vec::new();
    for (name, file, sets) in sweep_scenes() {
        let mut pr = prepare_overridden(Path::new(file), &sets, opts.threads)?;
        pr.name = name.into();
        eprintln!("stress: dt sweep of {name} ({} particles) prepared in {:.1} s", pr.p.len(), pr.prepare_seconds);
        for viscous in [Viscous::Explicit, Viscous::Exponential, Viscous::Split] {
            let rows = dt_sweep(&pr, viscous, &ns, tcols, opts.threads);
            for r in &rows {
                eprintln!(
                    "  {name} {:<11} t_col/{:<5} index n {:5.2} t {:5.2}  {:<8} {}",
                    viscous_name(viscous),
                    r.steps_per_collision,
                    r.normal_index,
                    r.tangential_index,
                    if r.refused.is_some() { "refused" } else { "allowed" },
                    r.failure.clone().unwrap_or_else(|| format!("stable (energy peak {:.2}x)", r.energy_ratio))
                );
            }
            sweep.extend(rows);
        }
    }
    let mut csv = String::from(
        "scene,viscous,steps_per_collision,dt,normal_index,tangential_index,refused,stable,energy_ratio,steps,failure\n",
    );
    for r in &sweep {
        writeln!(
            csv,
            "{},{},{},{:e},{:.4},{:.4},{},{},{:.4e},{},\"{}\"",
            r.scene,
            viscous_name(r.viscous),
            r.steps_per_collision,
            r.dt,
            r.normal_index,
            r.tangential_index,
            r.refused.is_some(),
            r.stable(),
            r.energy_ratio,
            r.steps,
            r.failure.clone().unwrap_or_default().replace('"', "'")
        )
        .unwrap();
    }
    write(opts, "sweep.csv", &csv)?;
    writeln!(md, "## dt sweep ({tcols} t_col per run; blow-up = energy peak > {BLOW_UP}x the t_col/50 run's)\n")
        .unwrap();
    md.push_str(&sweep_table(&sweep));
    let bad = unsafe_rows(&sweep);
    if bad.is_empty() {
        md.push_str("\nEvery dt the start-up check allows ran stably: the refusal is on the safe side.\n\n");
    } else {
        writeln!(md, "\n**{} allowed dt went unstable** (the refusal is on the unsafe side there):\n", bad.len())
            .unwrap();
        for r in bad {
            writeln!(
                md,
                "- {} {} t_col/{}: {}",
                r.scene,
                viscous_name(r.viscous),
                r.steps_per_collision,
                r.failure.as_deref().unwrap_or("")
            )
            .unwrap();
        }
        md.push('\n');
    }
    plot_sweep(&sweep, &opts.out.join("sweep.png")).map_err(|e| RunError::Other(format!("error: plotting: {e}")))?;

    Ok(())
}

/// Part 2, the extremes: each through `wetdem run`'s own path; `extremes.csv` and its
/// section. Returns whether one failed.
fn extremes_part(opts: &StressOptions, md: &mut String) -> Result<bool, RunError> {
    let mut ext = Vec::new();
    let scratch = opts.out.join("extremes");
    for (name, what, text, sets) in extreme_scenes(if opts.quick { 1.0 } else { 3.0 }) {
        let r = run_extreme(&name, &what, &text, &sets, &scratch, opts.threads);
        eprintln!("stress: {name}: {} ({}) {:.1} s", r.outcome, r.message, r.seconds);
        ext.push(r);
    }
    let mut csv = String::from("name,what,outcome,seconds,message\n");
    md.push_str("## Extremes (each through `wetdem run`'s own path, CPU engine)\n\n| scene | what | outcome | message |\n| --- | --- | --- | --- |\n");
    for r in &ext {
        writeln!(csv, "{},\"{}\",{},{:.2},\"{}\"", r.name, r.what, r.outcome, r.seconds, r.message.replace('"', "'"))
            .unwrap();
        writeln!(md, "| {} | {} | {} | {} |", r.name, r.what, r.outcome, r.message.replace('|', "/")).unwrap();
    }
    write(opts, "extremes.csv", &csv)?;

    Ok(ext.iter().any(|r| r.outcome == "FAILED"))
}

/// Part 3, the soak: a long run of a small wet drum, its liquid drift, energy and
/// memory; `soak.csv` and its section. Returns whether it failed.
fn soak_part(opts: &StressOptions, md: &mut String) -> Result<bool, RunError> {
    let steps = if opts.quick { 100_000 } else { 1_000_000 };
    let mut pr = prepare_overridden(
        Path::new("configs/quick.toml"),
        &[
            "bed.count=500".into(),
            "bed.granule=50".into(),
            "bed.free_wet=100".into(),
            "bed.settle_rotations=0.3".into(),
        ],
        opts.threads,
    )?;
    pr.name = "soak-500".into();
    let t = Instant::now();
    let samples = soak(&pr, steps, 100, opts.threads);
    let mut csv = String::from("step,liquid_drift,kinetic,bonds,rss_bytes\n");
    writeln!(md, "\n## Soak: {steps} steps of a 500-particle wet drum (configs/quick.toml, 50 seed + 100 free wet)\n")
        .unwrap();
    match &samples {
        Ok(s) => {
            for x in s {
                writeln!(csv, "{},{:e},{:e},{},{}", x.step, x.liquid_drift, x.kinetic, x.bonds, x.rss).unwrap();
            }
            let drift = s.iter().map(|x| x.liquid_drift).fold(0.0, f64::max);
            let kmax = s.iter().map(|x| x.kinetic).fold(0.0, f64::max);
            let kmean = s.iter().map(|x| x.kinetic).sum::<f64>() / s.len().max(1) as f64;
            let rss0 = s.get(s.len() / 10).map(|x| x.rss).unwrap_or(0);
            let rss1 = s.last().map(|x| x.rss).unwrap_or(0);
            writeln!(
                md,
                "{} s: no instability; largest liquid drift {drift:.2e}; kinetic energy peak {:.2}x its mean; \
                 resident memory {:.1} MiB at 10 % and {:.1} MiB at the end; bonds {} -> {}.\n",
                t.elapsed().as_secs() as f64,
                kmax / kmean,
                rss0 as f64 / 1048576.0,
                rss1 as f64 / 1048576.0,
                s.first().map(|x| x.bonds).unwrap_or(0),
                s.last().map(|x| x.bonds).unwrap_or(0),
            )
            .unwrap();
        }
        Err(m) => writeln!(md, "FAILED: {m}\n").unwrap(),
    }
    write(opts, "soak.csv", &csv)?;

    Ok(samples.is_err())
}

/// The sweep as a Markdown table: one row per scene and viscous treatment, one column
/// per dt.
pub fn sweep_table(rows: &[SweepRow]) -> String {
    let mut ns: Vec<f64> = rows.iter().map(|r| r.steps_per_collision).collect();
    ns.sort_by(|a, b| a.total_cmp(b));
    ns.dedup();
    let mut s = String::from("| scene | viscous |");
    for n in &ns {
        write!(s, " t_col/{n} |").unwrap();
    }
    s.push_str("\n| --- | --- |");
    for _ in &ns {
        s.push_str(" --- |");
    }
    s.push('\n');
    let mut keys: Vec<(String, &'static str)> =
        rows.iter().map(|r| (r.scene.clone(), viscous_name(r.viscous))).collect();
    keys.dedup();
    for (scene, vis) in keys {
        write!(s, "| {scene} | {vis} |").unwrap();
        for n in &ns {
            let cell = rows
                .iter()
                .find(|r| r.scene == scene && viscous_name(r.viscous) == vis && r.steps_per_collision == *n)
                .map(|r| {
                    let what = if r.stable() { "ok" } else { "**unstable**" };
                    let gate = if r.refused.is_some() { " (refused)" } else { "" };
                    format!("{what}{gate} {:.1}/{:.1}", r.normal_index, r.tangential_index)
                })
                .unwrap_or_default();
            write!(s, " {cell} |").unwrap();
        }
        s.push('\n');
    }
    s.push_str("\nEach cell: outcome, whether the start-up check refuses that dt, and the normal/tangential index `(w dt)^2 + 2 c dt/m` of the smallest pair.\n");
    s
}

/// Energy peak ratio against steps per collision, one line per scene and treatment,
/// unstable runs marked with crosses.
pub fn plot_sweep(rows: &[SweepRow], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    use plotters::style::{register_font, FontStyle};
    let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (1000, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let ymax = rows.iter().map(|r| r.energy_ratio).filter(|x| x.is_finite()).fold(10.0, f64::max) * 3.0;
        let ymin = rows.iter().map(|r| r.energy_ratio).filter(|x| *x > 0.0).fold(1.0, f64::min) / 3.0;
        let mut chart = ChartBuilder::on(&root)
            .caption("dt sweep: peak kinetic energy / that at t_col/50 (crosses: unstable)", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((0.9f64..25.0).log_scale(), (ymin..ymax).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("steps per collision (t_col / dt)")
            .x_label_formatter(&|x| format!("{x:.1}"))
            .y_desc("energy peak ratio")
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .draw()
            .map_err(|e| e.to_string())?;
        let mut keys: Vec<(String, Viscous)> = rows.iter().map(|r| (r.scene.clone(), r.viscous)).collect();
        keys.dedup();
        for (k, (scene, vis)) in keys.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| &r.scene == scene && r.viscous == *vis)
                .map(|r| (r.steps_per_collision, r.energy_ratio.clamp(ymin, ymax)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(format!("{scene} {}", viscous_name(*vis)))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            for r in rows.iter().filter(|r| &r.scene == scene && r.viscous == *vis) {
                let p = (r.steps_per_collision, r.energy_ratio.clamp(ymin, ymax));
                if r.stable() {
                    chart.draw_series(std::iter::once(Circle::new(p, 4, color.filled()))).map_err(|e| e.to_string())?;
                } else {
                    chart
                        .draw_series(std::iter::once(Cross::new(p, 7, color.stroke_width(2))))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    std::fs::rename(&tmp, path).map_err(|e| e.to_string())
}

/// The beds of the long-horizon check: Table 1's physics at 10 um and at 1 mm (the two
/// study presets), 1000 particles, 50 seed + 100 free wet.
pub fn horizon_scenes() -> Vec<(&'static str, &'static str, Vec<String>)> {
    let wet = |extra: &[&str]| {
        let mut v: Vec<String> = ["bed.count=1000", "bed.granule=50", "bed.free_wet=100"].map(String::from).to_vec();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    vec![
        ("wet-10um-1k", "configs/bench/wet-10um-5k.toml", wet(&[])),
        ("paper-mm-1k", "configs/paper-mm.toml", wet(&["bed.settle_rotations=0.3"])),
    ]
}

/// Part 4: the long-horizon check of each bed under each of `opts.horizon_viscous`, side
/// by side; writes horizon.csv and returns its section of stress.md.
fn horizon_part(opts: &StressOptions) -> Result<String, RunError> {
    let (tcols, ns): (u64, Vec<f64>) = if opts.quick {
        (300, vec![5.0, 10.0, 20.0, 100.0])
    } else {
        (2000, vec![3.0, 5.0, 8.0, 10.0, 15.0, 20.0, 50.0, 100.0])
    };
    let mut rows = Vec::new();
    for (name, file, sets) in horizon_scenes() {
        if !opts.horizon_scenes.is_empty() && !opts.horizon_scenes.iter().any(|s| s == name) {
            continue;
        }
        let mut pr = prepare_overridden(Path::new(file), &sets, opts.threads)?;
        pr.name = name.into();
        eprintln!("stress: long horizon of {name} prepared in {:.1} s", pr.prepare_seconds);
        for &viscous in &opts.horizon_viscous {
            rows.extend(crate::tools::horizon::long_horizon(&pr, viscous, &ns, tcols, opts.threads));
        }
    }
    let mut csv = String::from("scene,viscous,steps_per_collision,sample,kinetic,bonds\n");
    for r in &rows {
        for (k, (e, b)) in r.trace.kinetic.iter().zip(&r.trace.bonds).enumerate() {
            writeln!(csv, "{},{},{},{k},{e:e},{b}", r.scene, r.treatment.name(), r.steps_per_collision).unwrap();
        }
    }
    output::write_atomic(&opts.out.join("horizon.csv"), csv.as_bytes())
        .map_err(|e| RunError::Other(format!("writing horizon.csv: {e}")))?;
    let names: Vec<String> = opts.horizon_viscous.iter().map(|v| v.name()).collect();
    Ok(format!(
        "\n## Long horizon: {tcols} t_col of each wet bed against t_col/{} ({})\n\n{}",
        crate::tools::horizon::REFERENCE,
        names.join(", "),
        crate::tools::horizon::horizon_table(&rows, tcols)
    ))
}
