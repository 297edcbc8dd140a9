//! The study's aggregate (docs/study.md): `study.csv` (one row per run and sample),
//! `fig4.png` (N_g against N_r per swept value, the replicas' mean and spread),
//! `fig5.png` (N_g+ and N_g- at the horizon against the first swept key), and
//! `study.md`: per swept value N_g at 10, 30 and 50 rotations, the fits, where growth
//! levels off, the counts at the horizon and their slopes, and the paper's statements
//! (docs/model.md 10) marked reproduced or not with the number that decides it.

use super::fit;
use super::plan::{value_text, RunSpec, Study};
use super::plot;
use super::{run_state, RunState};
use crate::experiment::output;
use crate::experiment::run::RunError;
use std::fmt::Write as _;
use std::path::Path;

/// One granule sample of a run.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub rotations: f64,
    pub n_g: f64,
    pub accreted: f64,
    pub eroded: f64,
    pub bonds: f64,
    pub free_wet: f64,
}

/// A finished run's samples.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub spec: RunSpec,
    pub samples: Vec<Sample>,
    pub wall_seconds: f64,
    pub unstable: bool,
    /// `bed.granule` of the run's scene: what its first sample's N_g must be
    pub seed_size: Option<f64>,
}

/// The runs of a group: the same swept values, the replicas.
#[derive(Debug, Clone)]
pub struct Group {
    pub label: String,
    /// the first swept value as a number, for the x axis of fig5 and the slopes
    pub x: Option<f64>,
    pub runs: Vec<RunResult>,
}

fn read_granules(path: &Path) -> Option<Vec<Sample>> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut v = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        if f.len() >= 8 {
            v.push(Sample { rotations: f[2], n_g: f[3], accreted: f[4], eroded: f[5], bonds: f[6], free_wet: f[7] });
        }
    }
    Some(v)
}

/// The finished runs (and those stopped as unstable), from their folders.
pub fn collect(study: &Study, out: &Path) -> Vec<RunResult> {
    let mut v = Vec::new();
    for r in &study.runs {
        let dir = out.join(&r.name);
        let state = run_state(&dir);
        if !matches!(state, RunState::Finished | RunState::Unstable) {
            continue;
        }
        let Some(samples) = read_granules(&dir.join("granule.csv")) else { continue };
        let summary: serde_json::Value = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        v.push(RunResult {
            spec: r.clone(),
            samples,
            wall_seconds: summary["wall_seconds"].as_f64().unwrap_or(0.0)
                + summary["settle_seconds"].as_f64().unwrap_or(0.0),
            unstable: state == RunState::Unstable,
            seed_size: std::fs::read_to_string(dir.join("scene.toml"))
                .ok()
                .and_then(|t| toml::from_str::<toml::Table>(&t).ok())
                .and_then(|t| t.get("bed")?.get("granule")?.as_integer())
                .map(|g| g as f64),
        });
    }
    v
}

/// The runs grouped by their swept values.
pub fn groups(study: &Study, runs: &[RunResult]) -> Vec<Group> {
    let mut out: Vec<Group> = Vec::new();
    for r in runs {
        let label = study
            .sweep
            .iter()
            .zip(&r.spec.values)
            .map(|((k, _), v)| format!("{}={}", k.rsplit('.').next().unwrap_or(k), value_text(v)))
            .collect::<Vec<_>>()
            .join(", ");
        let x = r.spec.values.first().and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
        match out.iter_mut().find(|g| g.label == label) {
            Some(g) => g.runs.push(r.clone()),
            None => out.push(Group { label, x, runs: vec![r.clone()] }),
        }
    }
    out
}

/// The replicas' mean, min and max of a field at each sample (runs of a group share the
/// sample times; the shortest run bounds the curve).
pub fn mean_curve(g: &Group, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64, f64, f64)> {
    let n = g.runs.iter().map(|r| r.samples.len()).min().unwrap_or(0);
    (0..n)
        .map(|k| {
            let vals: Vec<f64> = g.runs.iter().map(|r| f(&r.samples[k])).collect();
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let (lo, hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
            (g.runs[0].samples[k].rotations, mean, lo, hi)
        })
        .collect()
}

fn csv(study: &Study, runs: &[RunResult]) -> String {
    let mut s = String::from("run,");
    for (k, _) in &study.sweep {
        write!(s, "{k},").unwrap();
    }
    s.push_str("replica,seed,rotations,n_g,accreted,eroded,bonds,free_wet\n");
    for r in runs {
        let values: String = r.spec.values.iter().map(|v| format!("{},", value_text(v).replace(',', ";"))).collect();
        for x in &r.samples {
            writeln!(
                s,
                "{},{values}{},{},{:?},{},{},{},{},{}",
                r.spec.name, r.spec.replica, r.spec.seed, x.rotations, x.n_g, x.accreted, x.eroded, x.bonds, x.free_wet
            )
            .unwrap();
        }
    }
    s
}

/// Write the aggregate of what has finished; returns study.md.
pub fn write(study: &Study, out: &Path) -> Result<String, RunError> {
    let io = |e: std::io::Error| RunError::Other(format!("writing to {}: {e}", out.display()));
    let runs = collect(study, out);
    output::write_atomic(&out.join("study.csv"), csv(study, &runs).as_bytes()).map_err(io)?;
    let gs = groups(study, &runs);
    if !runs.is_empty() {
        let plot_err = |e: String| RunError::Other(format!("error: plotting: {e}"));
        plot::fig4(&gs, &out.join("fig4.png")).map_err(plot_err)?;
        let xlabel = study.sweep.first().map(|(k, _)| k.as_str()).unwrap_or("run");
        plot::fig5(&gs, xlabel, &out.join("fig5.png")).map_err(plot_err)?;
    }
    let md = markdown(study, &runs, &gs);
    output::write_atomic(&out.join("study.md"), md.as_bytes()).map_err(io)?;
    Ok(md)
}

/// Per group: the mean curve's numbers and fits.
struct GroupStats {
    label: String,
    x: Option<f64>,
    replicas: usize,
    horizon: f64,
    at: [Option<f64>; 3],
    /// the mean N_g at the horizon
    end: f64,
    lin: (f64, f64, f64),
    exp: (f64, f64, f64),
    level: Option<f64>,
    plus: f64,
    minus: f64,
    /// per replica: does the line beat the exponential for N_g-, the exponential the line for N_g+
    erosion_linear: usize,
    accretion_exponential: usize,
    first_n_g: (f64, f64),
    /// every replica's first sample is its seed's size
    starts_at_seed: bool,
    wall: f64,
}

fn stats(g: &Group) -> GroupStats {
    let c = mean_curve(g, |s| s.n_g);
    let (x, y): (Vec<f64>, Vec<f64>) = c.iter().map(|p| (p.0, p.1)).unzip();
    let at = |r: f64| c.iter().find(|p| p.0 >= r - 1e-6).map(|p| p.1);
    let horizon = x.last().copied().unwrap_or(0.0);
    let last = |r: &RunResult| r.samples.last().copied();
    let plus = g.runs.iter().filter_map(last).map(|s| s.accreted).sum::<f64>() / g.runs.len() as f64;
    let minus = g.runs.iter().filter_map(last).map(|s| s.eroded).sum::<f64>() / g.runs.len() as f64;
    let mut erosion_linear = 0;
    let mut accretion_exponential = 0;
    for r in &g.runs {
        let rx: Vec<f64> = r.samples.iter().map(|s| s.rotations).collect();
        let acc: Vec<f64> = r.samples.iter().map(|s| s.accreted).collect();
        let ero: Vec<f64> = r.samples.iter().map(|s| s.eroded).collect();
        if ero.iter().any(|&e| e > 0.0) && fit::linear(&rx, &ero).2 <= fit::exponential(&rx, &ero, 1.0).2 {
            erosion_linear += 1;
        }
        if acc.iter().any(|&a| a > 0.0) && fit::exponential(&rx, &acc, 1.0).2 < fit::linear(&rx, &acc).2 {
            accretion_exponential += 1;
        }
    }
    let firsts: Vec<f64> = g.runs.iter().filter_map(|r| r.samples.first()).map(|s| s.n_g).collect();
    GroupStats {
        label: g.label.clone(),
        x: g.x,
        replicas: g.runs.len(),
        horizon,
        at: [at(10.0), at(30.0), at(50.0)],
        end: y.last().copied().unwrap_or(0.0),
        lin: fit::linear(&x, &y),
        exp: fit::exponential(&x, &y, 0.0),
        level: fit::levels_off(&x, &y),
        plus,
        minus,
        erosion_linear,
        accretion_exponential,
        first_n_g: firsts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v))),
        starts_at_seed: g.runs.iter().all(|r| r.samples.first().map(|x| x.n_g) == r.seed_size && r.seed_size.is_some()),
        wall: g.runs.iter().map(|r| r.wall_seconds).sum::<f64>() / g.runs.len() as f64,
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.1}")).unwrap_or_else(|| "-".into())
}

fn markdown(study: &Study, runs: &[RunResult], gs: &[Group]) -> String {
    let mut s = format!(
        "# Study {}\n\nBase scene `{}`, {} runs ({} finished), {} replicas, horizon {} rotations.\n\n",
        study.name,
        study.base_name,
        study.runs.len(),
        runs.len(),
        study.replicas,
        study.rotations
    );
    let st: Vec<GroupStats> = gs.iter().map(stats).collect();
    s.push_str("| swept | replicas | N_g at 0 | at 10 | at 30 | at 50 | at the horizon | linear fit a + b N_r (rms) | exponential A e^(k N_r) (rms) | levels off at | N_g+ | N_g- | wall s a run |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for g in &st {
        writeln!(
            s,
            "| {} | {} | {:.0}-{:.0} | {} | {} | {} | {:.1} ({:.1} rotations) | {:.1} + {:.3} N_r ({:.2}) | {:.1} e^({:.4} N_r) ({:.2}) | {} | {:.1} | {:.1} | {:.0} |",
            g.label,
            g.replicas,
            g.first_n_g.0,
            g.first_n_g.1,
            opt(g.at[0]),
            opt(g.at[1]),
            opt(g.at[2]),
            g.end,
            g.horizon,
            g.lin.0,
            g.lin.1,
            g.lin.2,
            g.exp.0,
            g.exp.1,
            g.exp.2,
            g.level.map(|r| format!("{r:.1} rotations")).unwrap_or_else(|| "not within the horizon".into()),
            g.plus,
            g.minus,
            g.wall
        )
        .unwrap();
    }
    let xs: Vec<(f64, &GroupStats)> = st.iter().filter_map(|g| g.x.map(|x| (x, g))).collect();
    if xs.len() >= 2 {
        let x: Vec<f64> = xs.iter().map(|p| p.0).collect();
        let key = study.sweep.first().map(|k| k.0.as_str()).unwrap_or("");
        for (name, f) in [("N_g+", (|g: &GroupStats| g.plus) as fn(&GroupStats) -> f64), ("N_g-", |g| g.minus)] {
            let y: Vec<f64> = xs.iter().map(|p| f(p.1)).collect();
            let (a, b, _) = fit::linear(&x, &y);
            writeln!(
                s,
                "\n{name} at the horizon against `{key}`: {a:.2} + {b:.3} x (R^2 {:.2}).",
                fit::r_squared(&x, &y)
            )
            .unwrap();
        }
    }
    s.push_str(&statements(study, &st));
    s
}

/// The statements table being written: one row per statement, its verdict.
struct Verdicts(String);

impl Verdicts {
    fn row(&mut self, what: &str, here: String, ok: Option<bool>) {
        let verdict = match ok {
            Some(true) => "yes",
            Some(false) => "**no**",
            None => "not decided",
        };
        writeln!(self.0, "| {what} | {here} | {verdict} |").unwrap();
    }
}

/// The paper's statements (docs/model.md 10) against this study, where it can decide them:
/// the start and the doubling, then (for a study that sweeps alpha first) the trends in
/// alpha, the levelling off and the shapes of accretion and erosion.
fn statements(study: &Study, st: &[GroupStats]) -> String {
    let mut t = Verdicts(String::from(
        "\n## The paper's statements (docs/model.md 10)\n\n| statement | here | reproduced |\n| --- | --- | --- |\n",
    ));
    if st.is_empty() {
        t.row("all of them", "no run has finished yet".into(), None);
        return t.0;
    }
    let first: Vec<f64> = st.iter().flat_map(|g| [g.first_n_g.0, g.first_n_g.1]).collect();
    t.row(
        "N_g starts at the seed's size (100 in the paper)",
        format!(
            "first samples {:.0} to {:.0}, each its run's bed.granule: {}",
            first.iter().cloned().fold(f64::INFINITY, f64::min),
            first.iter().cloned().fold(0.0, f64::max),
            st.iter().all(|g| g.starts_at_seed)
        ),
        Some(st.iter().all(|g| g.starts_at_seed)),
    );
    let horizon = st.iter().map(|g| g.horizon).fold(0.0, f64::max);
    let at50: Vec<f64> = st.iter().filter_map(|g| g.at[2]).collect();
    let mean50 = at50.iter().sum::<f64>() / at50.len().max(1) as f64;
    t.row(
        "about doubling after 50 rotations",
        if at50.is_empty() { format!("horizon {horizon:.1} rotations") } else { format!("mean N_g(50) = {mean50:.0}") },
        (!at50.is_empty()).then_some((150.0..=250.0).contains(&mean50)),
    );
    if study.sweep.first().is_none_or(|(k, _)| k != "bed.size_ratio") {
        t.row("trends in alpha", "the study does not sweep bed.size_ratio first".into(), None);
        return t.0;
    }
    alpha_trends(st, horizon, &mut t);
    shapes_in_time(st, horizon, &mut t);
    t.0
}

/// The statements about alpha: linear at 1, exponential above, the rate and the counts
/// rising with it.
fn alpha_trends(st: &[GroupStats], horizon: f64, t: &mut Verdicts) {
    let mut row = |what: &str, here: String, ok: Option<bool>| t.row(what, here, ok);
    let by_alpha: Vec<(f64, &GroupStats)> = st.iter().filter_map(|g| g.x.map(|x| (x, g))).collect();
    if let Some((_, g1)) = by_alpha.iter().find(|(a, _)| *a == 1.0) {
        row(
            "nearly linear for alpha = 1",
            format!("rms linear {:.2}, exponential {:.2}", g1.lin.2, g1.exp.2),
            Some(g1.lin.2 <= g1.exp.2 * 1.05),
        );
    }
    let above: Vec<&&GroupStats> = by_alpha.iter().filter(|(a, _)| *a > 1.0).map(|(_, g)| g).collect();
    if !above.is_empty() {
        let n = above.iter().filter(|g| g.exp.2 < g.lin.2).count();
        row(
            "exponential-like for alpha > 1",
            format!("the exponential fits better in {n} of {}", above.len()),
            Some(2 * n > above.len()),
        );
    }
    if by_alpha.len() >= 2 {
        let x: Vec<f64> = by_alpha.iter().map(|p| p.0).collect();
        let rate: Vec<f64> = by_alpha.iter().map(|p| p.1.lin.1).collect();
        let (_, slope, _) = fit::linear(&x, &rate);
        row(
            "growth rate increases with alpha",
            format!("N_g per rotation {}", rate.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(", ")),
            Some(slope > 0.0),
        );
        for (name, f) in [("N_g+", (|g: &GroupStats| g.plus) as fn(&GroupStats) -> f64), ("N_g-", |g| g.minus)] {
            let y: Vec<f64> = by_alpha.iter().map(|p| f(p.1)).collect();
            let (_, b, _) = fit::linear(&x, &y);
            let r2 = fit::r_squared(&x, &y);
            let what = format!("{name} after 50 rotations increases about linearly with alpha");
            if horizon < 50.0 - 1e-6 {
                row(&what, format!("horizon {horizon:.1} rotations (slope there {b:.2} per unit alpha)"), None);
            } else {
                row(&what, format!("slope {b:.2} per unit alpha, R^2 {r2:.2}"), Some(b > 0.0 && r2 >= 0.8));
            }
        }
    }
}

/// The statements about time: the levelling off, erosion linear and accretion
/// exponential in N_r.
fn shapes_in_time(st: &[GroupStats], horizon: f64, t: &mut Verdicts) {
    let mut row = |what: &str, here: String, ok: Option<bool>| t.row(what, here, ok);
    let levels: Vec<f64> = st.iter().filter_map(|g| g.level).collect();
    row(
        "growth levels off after about 30 rotations",
        if horizon < 40.0 {
            format!("horizon {horizon:.1} rotations")
        } else {
            format!(
                "levels off in {} of {} (at {})",
                levels.len(),
                st.len(),
                levels.iter().map(|l| format!("{l:.0}")).collect::<Vec<_>>().join(", ")
            )
        },
        (horizon >= 40.0).then(|| 2 * levels.iter().filter(|l| (20.0..=40.0).contains(*l)).count() > st.len()),
    );
    let runs: usize = st.iter().map(|g| g.replicas).sum();
    let eroding: usize = st.iter().map(|g| g.erosion_linear).sum();
    let accreting: usize = st.iter().map(|g| g.accretion_exponential).sum();
    let any_erosion = st.iter().any(|g| g.minus > 0.0);
    row(
        "cumulative erosion grows about linearly with N_r",
        if any_erosion {
            format!("the line fits N_g-(N_r) better in {eroding} of {runs} runs")
        } else {
            "no erosion in any run (N_g- = 0)".into()
        },
        Some(any_erosion && 2 * eroding > runs),
    );
    row(
        "cumulative accretion grows almost exponentially",
        format!("the exponential fits N_g+(N_r) better in {accreting} of {runs} runs"),
        Some(2 * accreting > runs),
    );
}
