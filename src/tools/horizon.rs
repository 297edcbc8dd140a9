//! The long-horizon accuracy check (docs/model.md 6, revised; docs/stability.md section 4):
//! a prepared wet bed run for >= 2000 collision times at several dts, its kinetic energy
//! and bond count traced against the same bed at `t_col/100` (`REFERENCE`), with the chaos
//! spread (the reference from positions nudged by 1e-9 `d_min`) as the yardstick. Each run
//! keeps the damping ledger (`cpu::DampingLedger`: the energy the split update removed,
//! never negative in a step, and the bridges formed and ruptured). A dt is accurate
//! over the horizon when the late-time kinetic energy and the final bond count differ
//! from the reference's by no more than three times the chaos spread or the floors below.

use crate::model::laws::{Treatment, Viscous};
use crate::tools::bench::Prepared;
use std::fmt::Write as _;

/// Relative floors of the accuracy verdict: the chaos spread of short traces can be
/// small by chance, and a tenth of the energy or a twentieth of the bonds is within what
/// `wetdem bench` accepts for these beds.
pub const ENERGY_FLOOR: f64 = 0.1;
pub const BONDS_FLOOR: f64 = 0.05;

/// Steps per collision of the reference runs.
pub const REFERENCE: f64 = 100.0;

/// One run of the trace.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// kinetic + rotational energy (J) and bond count, every `every` collision times
    pub kinetic: Vec<f64>,
    pub bonds: Vec<usize>,
    pub failure: Option<String>,
    /// the run's damping ledger over the whole horizon
    pub ledger: crate::engine::cpu::DampingLedger,
    /// wall-clock seconds of the run
    pub seconds: f64,
}

impl Trace {
    /// Mean kinetic energy over the second half of the horizon (J).
    pub fn late_kinetic(&self) -> f64 {
        let h = &self.kinetic[self.kinetic.len() / 2..];
        h.iter().sum::<f64>() / h.len().max(1) as f64
    }
    pub fn peak(&self) -> f64 {
        self.kinetic.iter().cloned().fold(0.0, f64::max)
    }
    pub fn final_bonds(&self) -> usize {
        self.bonds.last().copied().unwrap_or(0)
    }
}

/// Trace `pr` at `t_col / n` for `tcols` collision times, sampling every `every`.
pub fn trace(
    pr: &Prepared,
    n: f64,
    treatment: Treatment,
    tcols: u64,
    every: u64,
    nudge: Option<u64>,
    threads: usize,
) -> Trace {
    let mut e = pr.engine_at(pr.t_col / n, treatment.viscous, pr.scene.numerics.skin, 10, nudge, threads);
    e.params.damping_sweeps = treatment.sweeps;
    e.set_ledger(true);
    let per = (n * every as f64).round() as u64;
    let mut t = Trace::default();
    let clock = std::time::Instant::now();
    for _ in 0..tcols / every {
        if let Err(i) = e.run(per) {
            t.failure = Some(i.to_string());
            break;
        }
        let en = e.energy_without_springs();
        t.kinetic.push(en.kinetic + en.rotational);
        t.bonds.push(e.bonds().len());
    }
    t.ledger = e.ledger.unwrap_or_default();
    t.seconds = clock.elapsed().as_secs_f64();
    t
}

/// One dt of the check.
#[derive(Debug, Clone)]
pub struct HorizonRow {
    pub scene: String,
    pub treatment: Treatment,
    pub steps_per_collision: f64,
    pub trace: Trace,
    /// late kinetic energy / the reference's, final bonds / the reference's
    pub energy_ratio: f64,
    pub bonds_ratio: f64,
    /// the chaos spread (largest relative difference of a nudged reference)
    pub energy_spread: f64,
    pub bonds_spread: f64,
}

impl HorizonRow {
    pub fn accurate(&self) -> bool {
        self.trace.failure.is_none()
            && (self.energy_ratio - 1.0).abs() <= (3.0 * self.energy_spread).max(ENERGY_FLOOR)
            && (self.bonds_ratio - 1.0).abs() <= (3.0 * self.bonds_spread).max(BONDS_FLOOR)
    }
}

/// The check of one bed under one viscous treatment: the reference at `t_col/100`, two
/// nudged copies, then each dt.
pub fn long_horizon(pr: &Prepared, treatment: Treatment, ns: &[f64], tcols: u64, threads: usize) -> Vec<HorizonRow> {
    let every = (tcols / 100).max(1);
    let reference = trace(pr, REFERENCE, treatment, tcols, every, None, threads);
    let (k0, b0) = (reference.late_kinetic(), reference.final_bonds().max(1) as f64);
    let copies: Vec<Trace> = (1..=2).map(|s| trace(pr, REFERENCE, treatment, tcols, every, Some(s), threads)).collect();
    let spread = |f: &dyn Fn(&Trace) -> f64, r: f64| copies.iter().map(|c| (f(c) / r - 1.0).abs()).fold(0.0, f64::max);
    let energy_spread = spread(&|t| t.late_kinetic(), k0);
    let bonds_spread = spread(&|t| t.final_bonds() as f64, b0);
    ns.iter()
        .map(|&n| {
            let t =
                if n == REFERENCE { reference.clone() } else { trace(pr, n, treatment, tcols, every, None, threads) };
            eprintln!(
                "  long horizon {} {} t_col/{n}: late kinetic {:.3e} J ({:.2}x), bonds {} ({:.2}x), {:.0} s{}",
                pr.name,
                treatment.name(),
                t.late_kinetic(),
                t.late_kinetic() / k0,
                t.final_bonds(),
                t.final_bonds() as f64 / b0,
                t.seconds,
                t.failure.as_ref().map(|f| format!(", {f}")).unwrap_or_default()
            );
            HorizonRow {
                scene: pr.name.clone(),
                treatment,
                steps_per_collision: n,
                energy_ratio: t.late_kinetic() / k0,
                bonds_ratio: t.final_bonds() as f64 / b0,
                trace: t,
                energy_spread,
                bonds_spread,
            }
        })
        .collect()
}

/// The rows as a Markdown table.
pub fn horizon_table(rows: &[HorizonRow], tcols: u64) -> String {
    let mut s = format!(
        "| scene | viscous | dt | kinetic at {} t_col (J) | at {tcols} | peak | late mean / t_col/{REFERENCE}'s | bonds at the end | / t_col/{REFERENCE}'s | chaos spread (energy, bonds) | bridges formed / ruptured | damping removed (J), least in a step | accurate |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        tcols / 10
    );
    for r in rows {
        let l = &r.trace.ledger;
        let k = &r.trace.kinetic;
        let at =
            |f: usize| k.get((k.len() * f / 10).saturating_sub(1)).map(|x| format!("{x:.2e}")).unwrap_or("-".into());
        writeln!(
            s,
            "| {} | {} | t_col/{} | {} | {} | {:.2e} | {:.2} | {} | {:.2} | {:.2}, {:.2} | {} / {} | {} | {} |",
            r.scene,
            r.treatment.name(),
            r.steps_per_collision,
            at(1),
            at(10),
            r.trace.peak(),
            r.energy_ratio,
            r.trace.final_bonds(),
            r.bonds_ratio,
            r.energy_spread,
            r.bonds_spread,
            l.bridges_formed,
            l.bridges_ruptured,
            if r.treatment.viscous == Viscous::Split {
                format!("{:.2e}, {:.1e}", l.removed, l.least_in_a_step)
            } else {
                "-".into()
            },
            match (&r.trace.failure, r.accurate()) {
                (Some(f), _) => format!("**unstable**: {f}"),
                (None, true) => "yes".into(),
                (None, false) => "**no**".into(),
            }
        )
        .unwrap();
    }
    s
}
