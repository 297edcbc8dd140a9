//! The study's aggregate (docs/study.md): `study.csv` (one row per run and sample),
//! `fig4.png` (N_g against N_r per swept value, the replicas' mean and spread),
//! `fig5.png` (N_g+ and N_g- at the horizon against the first swept key), and
//! `study.md`: per swept value N_g at 10, 30 and 50 rotations, the fits, where growth
//! levels off, the counts at the horizon and their slopes, and the paper's statements
//! (docs/model.md 10) marked reproduced or not with the number that decides it. The same
//! of every run sampled so far, cut at a common horizon, into `interim/` (`--interim`).

use super::fit;
use super::plan::{value_text, RunSpec, Study};
use super::plot;
use super::shapes::{self, RunFits, Shape, SHAPES};
use super::{state_in, RunState};
use crate::experiment::output;
use crate::experiment::run::lock::{self, Lock};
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
    /// distinct particles ever accreted / eroded (NaN in a granule.csv written before
    /// they were recorded)
    pub accreted_distinct: f64,
    pub eroded_distinct: f64,
    /// wet particles bonded in clusters apart from the granule, and the largest of those
    /// clusters (1: only unbonded wet particles left; 0: none), from granules.csv's row of
    /// the same step (NaN without one)
    pub clustered_elsewhere: f64,
    pub largest_other: f64,
    /// along the drum's axis (m): the granule's centroid and that of the largest wet
    /// cluster apart from it, and the particles' mean squared displacement since wetting
    /// (m^2), granule.csv's axial columns (NaN in one written before them)
    pub granule_y: f64,
    pub other_y: f64,
    pub axial_msd: f64,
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

/// granule.csv's samples with their steps; the clusters apart from the granule are NaN
/// until `add_clusters`.
fn read_granules(path: &Path) -> Option<Vec<(u64, Sample)>> {
    let text = std::fs::read_to_string(path).ok()?;
    let header: Vec<&str> = text.lines().next().unwrap_or("").split(',').collect();
    let named = |n: &str| header.iter().position(|h| *h == n).unwrap_or(usize::MAX);
    let (gy, oy, msd) = (named("granule_y"), named("other_y"), named("axial_msd"));
    let mut v = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        if f.len() >= 8 {
            let at = |k: usize| f.get(k).copied().unwrap_or(f64::NAN);
            let sample = Sample {
                rotations: f[2],
                n_g: f[3],
                accreted: f[4],
                eroded: f[5],
                bonds: f[6],
                free_wet: f[7],
                accreted_distinct: at(8),
                eroded_distinct: at(9),
                clustered_elsewhere: f64::NAN,
                largest_other: f64::NAN,
                granule_y: at(gy),
                other_y: at(oy),
                axial_msd: at(msd),
            };
            v.push((f[0] as u64, sample));
        }
    }
    Some(v)
}

/// Fill each sample's clusters apart from the granule from granules.csv's row of the same
/// step (left NaN without the file or the row).
fn add_clusters(samples: &mut [(u64, Sample)], granules_csv: &Path) {
    let text = std::fs::read_to_string(granules_csv).unwrap_or_default();
    let sizes: std::collections::HashMap<u64, &str> = text
        .lines()
        .skip(1)
        .filter_map(|l| Some((l.split(',').next()?.parse().ok()?, l.rsplit(',').next()?)))
        .collect();
    for (step, s) in samples {
        if let Some((c, l)) = sizes.get(step).and_then(|z| others(z, s.n_g as usize)) {
            (s.clustered_elsewhere, s.largest_other) = (c, l);
        }
    }
}

/// The wet clusters apart from the tracked granule of `n_g` in a `sizes` field
/// (`size:count` pairs): (wet particles bonded in them, the largest; 1 where only
/// unbonded wet particles are left, 0 where none). None where no cluster has the
/// granule's size (not the same sample) or the field does not parse.
fn others(sizes: &str, n_g: usize) -> Option<(f64, f64)> {
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for p in sizes.split_whitespace() {
        let (size, count) = p.split_once(':')?;
        pairs.push((size.parse().ok()?, count.parse().ok()?));
    }
    let granule = pairs.iter_mut().find(|(s, c)| *s == n_g && *c > 0)?;
    granule.1 -= 1;
    let clustered: usize = pairs.iter().filter(|(s, _)| *s > 1).map(|(s, c)| s * c).sum();
    let largest = pairs.iter().filter(|(_, c)| *c > 0).map(|(s, _)| *s).max().unwrap_or(0);
    Some((clustered as f64, largest as f64))
}

/// The rotations of a granule.csv's last sample (None: no file or no sample yet).
pub fn last_rotations(path: &Path) -> Option<f64> {
    read_granules(path)?.last().map(|(_, s)| s.rotations).filter(|r| r.is_finite())
}

/// The finished runs (and those stopped as unstable), from their folders.
pub fn collect(study: &Study, out: &Path) -> Vec<RunResult> {
    // a run finished at a shorter horizon (Shorter) waits to be continued
    study
        .runs
        .iter()
        .map(|r| (r, state_in(study, r, out)))
        .filter(|&(_, state)| state.ended())
        .filter_map(|(r, state)| load_run(r, out, state))
        .collect()
}

/// A run's samples and what its folder says of it, in `state` (`state_in`); None without
/// a granule.csv.
fn load_run(r: &RunSpec, out: &Path, state: RunState) -> Option<RunResult> {
    let dir = out.join(&r.name);
    let mut steps = read_granules(&dir.join("granule.csv"))?;
    add_clusters(&mut steps, &dir.join("granules.csv"));
    let samples = steps.into_iter().map(|(_, s)| s).collect();
    let summary: Option<serde_json::Value> =
        std::fs::read_to_string(dir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
    // a run under way has not measured its wall time yet (a Shorter one only its first horizon's)
    let wall = match (&summary, state) {
        (Some(v), RunState::Finished | RunState::Unstable) => {
            v["wall_seconds"].as_f64().unwrap_or(0.0) + v["settle_seconds"].as_f64().unwrap_or(0.0)
        }
        _ => f64::NAN,
    };
    Some(RunResult {
        spec: r.clone(),
        samples,
        wall_seconds: wall,
        unstable: state == RunState::Unstable,
        seed_size: std::fs::read_to_string(dir.join("scene.toml"))
            .ok()
            .and_then(|t| toml::from_str::<toml::Table>(&t).ok())
            .and_then(|t| t.get("bed")?.get("granule")?.as_integer())
            .map(|g| g as f64),
    })
}

/// The runs of `study` from a study.csv it wrote (the records committed in
/// docs/studies/): every run the file has rows of, with its samples; the seed's size
/// from the run's scene; no wall time (the records do not keep it).
pub fn collect_records(study: &Study, csv: &Path) -> Result<Vec<RunResult>, RunError> {
    let bad = |m: String| RunError::BadInput(format!("error: --records {}: {m}", csv.display()));
    let text = std::fs::read_to_string(csv).map_err(|e| bad(format!("cannot read it ({e})")))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or_else(|| bad("empty".into()))?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let need = |name: &str| col(name).ok_or_else(|| bad(format!("no column `{name}` in its header")));
    let (c_run, c_rot, c_ng, c_acc, c_ero, c_bonds, c_free) = (
        need("run")?,
        need("rotations")?,
        need("n_g")?,
        need("accreted")?,
        need("eroded")?,
        need("bonds")?,
        need("free_wet")?,
    );
    let mut runs: Vec<RunResult> = Vec::new();
    for (no, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let num = |c: Option<usize>| c.and_then(|c| f.get(c)).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
        let name = *f.get(c_run).ok_or_else(|| bad(format!("line {}: no run name", no + 2)))?;
        let sample = Sample {
            rotations: num(Some(c_rot)),
            n_g: num(Some(c_ng)),
            accreted: num(Some(c_acc)),
            eroded: num(Some(c_ero)),
            bonds: num(Some(c_bonds)),
            free_wet: num(Some(c_free)),
            accreted_distinct: num(col("accreted_distinct")),
            eroded_distinct: num(col("eroded_distinct")),
            clustered_elsewhere: num(col("clustered_elsewhere")),
            largest_other: num(col("largest_other")),
            granule_y: num(col("granule_y")),
            other_y: num(col("other_y")),
            axial_msd: num(col("axial_msd")),
        };
        if !sample.rotations.is_finite() || !sample.n_g.is_finite() {
            return Err(bad(format!("line {}: rotations and n_g must be numbers", no + 2)));
        }
        if let Some(r) = runs.iter_mut().find(|r| r.spec.name == name) {
            r.samples.push(sample);
            continue;
        }
        let spec = study
            .runs
            .iter()
            .find(|r| r.name == name)
            .ok_or_else(|| bad(format!("line {}: run `{name}` is not one of the study's (see --list)", no + 2)))?;
        let seed_size = crate::experiment::scene::parse_scene(&study.base_name, &study.base_text, &spec.overrides)
            .ok()
            .and_then(|(scene, _)| scene.bed.map(|b| b.granule as f64));
        runs.push(RunResult {
            spec: spec.clone(),
            samples: vec![sample],
            wall_seconds: f64::NAN,
            unstable: false,
            seed_size,
        });
    }
    Ok(runs)
}

/// Write the aggregate of a study's records (`collect_records`) into `out`: study.md,
/// study.csv and the figures, as `--report` makes them from the run folders.
pub fn write_records(study: &Study, csv: &Path, out: &Path) -> Result<String, RunError> {
    let runs = collect_records(study, csv)?;
    std::fs::create_dir_all(out).map_err(|e| RunError::Other(format!("cannot create {}: {e}", out.display())))?;
    // Records of runs short of the study's horizon are an interim aggregate's (cut at the
    // least of them already, as --interim wrote them).
    let last = |r: &RunResult| r.samples.last().map_or(0.0, |s| s.rotations);
    let short = runs.iter().filter(|r| last(r) < study.rotations - 0.05).count();
    let interim = (short > 0).then(|| Interim {
        horizon: runs.iter().map(last).fold(f64::INFINITY, f64::min),
        finished: runs.len() - short,
        under_way: short,
        without_samples: study.runs.len() - runs.len(),
    });
    write_into(study, out, &runs, interim)
}

/// What an interim aggregate (`wetdem study --interim`) holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interim {
    /// the rotations every run is cut at: the least an unfinished run has reached (the
    /// study's horizon when every run has finished)
    pub horizon: f64,
    pub finished: usize,
    pub under_way: usize,
    /// runs with no granule sample yet (not started, or settling): left out
    pub without_samples: usize,
}

/// Every run with samples, finished or not, each cut at the least horizon an unfinished
/// run has reached, so that all of them cover the same rotations (a run stopped as
/// unstable keeps what it has).
pub fn collect_interim(study: &Study, out: &Path) -> (Vec<RunResult>, Interim) {
    let mut runs = Vec::new();
    let (mut finished, mut without_samples) = (0, 0);
    // the unfinished run that has reached least: its last sample's rotations and its
    // samples' spacing
    let mut least: Option<(f64, f64)> = None;
    for r in &study.runs {
        let state = state_in(study, r, out);
        match load_run(r, out, state).filter(|run| !run.samples.is_empty()) {
            None => without_samples += 1,
            Some(run) => {
                if state.ended() {
                    finished += 1;
                } else {
                    let s = &run.samples;
                    let last = s[s.len() - 1].rotations;
                    // the first spacing (wetting to the first regular sample): the last may
                    // end at a shorter horizon's own sample, off the grid
                    let gap = if s.len() > 1 { s[1].rotations - s[0].rotations } else { 0.0 };
                    if least.is_none_or(|(l, _)| last < l) {
                        least = Some((last, gap));
                    }
                }
                runs.push(run);
            }
        }
    }
    let under_way = runs.len() - finished;
    // Runs of other swept values sample on their own step grids: keep what lies within
    // half a sample spacing of the cut. With every run finished, nothing is cut.
    if let Some((cut, gap)) = least {
        for run in runs.iter_mut().filter(|r| !r.unstable) {
            run.samples.retain(|s| s.rotations <= cut + 0.5 * gap.max(0.0) + 1e-9);
        }
    }
    let horizon = least.map_or(study.rotations, |(h, _)| h);
    (runs, Interim { horizon, finished, under_way, without_samples })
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

/// The replicas' mean of a field at each sample and the band of one standard error about
/// it (the mean alone for one replica; runs of a group share the sample times; the
/// shortest run bounds the curve): (N_r, mean, mean - SE, mean + SE).
pub fn mean_curve(g: &Group, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64, f64, f64)> {
    let n = g.runs.iter().map(|r| r.samples.len()).min().unwrap_or(0);
    (0..n)
        .map(|k| {
            let vals: Vec<f64> = g.runs.iter().map(|r| f(&r.samples[k])).collect();
            let (mean, se) = fit::mean_se(&vals);
            let se = if se.is_finite() { se } else { 0.0 };
            (g.runs[0].samples[k].rotations, mean, mean - se, mean + se)
        })
        .collect()
}

fn csv(study: &Study, runs: &[RunResult]) -> String {
    let mut s = String::from("run,");
    for (k, _) in &study.sweep {
        write!(s, "{k},").unwrap();
    }
    s.push_str("replica,seed,rotations,n_g,accreted,eroded,bonds,free_wet,accreted_distinct,eroded_distinct,clustered_elsewhere,largest_other,granule_y,other_y,axial_msd\n");
    for r in runs {
        let values: String = r.spec.values.iter().map(|v| format!("{},", value_text(v).replace(',', ";"))).collect();
        for x in &r.samples {
            writeln!(
                s,
                "{},{values}{},{},{:?},{},{},{},{},{},{},{},{},{},{:?},{:?},{:?}",
                r.spec.name,
                r.spec.replica,
                r.spec.seed,
                x.rotations,
                x.n_g,
                x.accreted,
                x.eroded,
                x.bonds,
                x.free_wet,
                x.accreted_distinct,
                x.eroded_distinct,
                x.clustered_elsewhere,
                x.largest_other,
                x.granule_y,
                x.other_y,
                x.axial_msd
            )
            .unwrap();
        }
    }
    s
}

/// The lock a study's aggregate is written under (docs/study.md, "Many processes on one
/// study").
pub const AGGREGATE_LOCK: &str = "aggregate.lock";

/// Hold the study's aggregate lock, waiting while another process writes the aggregate:
/// each writer collects and writes under it, so the last to write has collected after
/// every other's run finished, and the aggregate left holds every finished run.
fn aggregate_lock(out: &Path) -> Result<Lock, RunError> {
    let path = out.join(AGGREGATE_LOCK);
    lock::acquire(&path, out, std::time::Duration::from_secs(600)).map_err(|(_, m)| RunError::Other(m))
}

/// Write the aggregate of what has finished; returns study.md.
pub fn write(study: &Study, out: &Path) -> Result<String, RunError> {
    let _held = aggregate_lock(out)?;
    write_into(study, out, &collect(study, out), None)
}

/// The folder below the study's output that `write_interim` writes into.
pub const INTERIM: &str = "interim";

/// Write the interim aggregate (`collect_interim`) into `out/interim/`, beside the
/// study's own report, which it leaves alone; returns its study.md.
pub fn write_interim(study: &Study, out: &Path) -> Result<String, RunError> {
    if !out.is_dir() {
        return Err(RunError::BadInput(format!(
            "error: --interim: {} is not a study's output folder (give the --out the study runs in)",
            out.display()
        )));
    }
    let dir = out.join(INTERIM);
    std::fs::create_dir_all(&dir).map_err(|e| RunError::Other(format!("cannot create {}: {e}", dir.display())))?;
    let _held = aggregate_lock(out)?;
    let (runs, interim) = collect_interim(study, out);
    write_into(study, &dir, &runs, Some(interim))
}

fn write_into(study: &Study, dir: &Path, runs: &[RunResult], interim: Option<Interim>) -> Result<String, RunError> {
    let io = |e: std::io::Error| RunError::Other(format!("writing to {}: {e}", dir.display()));
    output::write_atomic(&dir.join("study.csv"), csv(study, runs).as_bytes()).map_err(io)?;
    let gs = groups(study, runs);
    if !runs.is_empty() {
        let plot_err = |e: String| RunError::Other(format!("error: plotting: {e}"));
        plot::fig4(&gs, &dir.join("fig4.png")).map_err(plot_err)?;
        let xlabel = study.sweep.first().map(|(k, _)| k.as_str()).unwrap_or("run");
        plot::fig5(&gs, xlabel, &dir.join("fig5.png")).map_err(plot_err)?;
    }
    let md = markdown(study, runs, &gs, interim);
    output::write_atomic(&dir.join("study.md"), md.as_bytes()).map_err(io)?;
    Ok(md)
}

/// The rotations over which the rates are fitted: from wetting to 30 rotations (where the
/// paper's growth levels off), or the whole run where it is shorter.
pub const RATE_WINDOW: f64 = 30.0;

/// One run's numbers: at the horizon, its rates (a line over `RATE_WINDOW`, and over its
/// own growth phase) and the shapes fitted to its curves (`shapes`).
#[derive(Debug, Clone)]
struct RunStats {
    end: f64,
    plus: f64,
    minus: f64,
    plus_distinct: f64,
    minus_distinct: f64,
    /// at the horizon: unbonded wet particles, those bonded apart from the granule, the
    /// largest cluster apart from it
    free_wet: f64,
    elsewhere: f64,
    largest_other: f64,
    /// at the horizon: the granule's and the largest other cluster's distance along the
    /// axis (m), and the particles' mean squared axial displacement since wetting (m^2)
    apart: f64,
    axial_msd: f64,
    /// N_g, N_g+ and N_g- per rotation over the paper's window
    growth: f64,
    accretion: f64,
    erosion: f64,
    /// N_g per rotation over the growth phase: from wetting to where the run's best shape
    /// levels off (the horizon where its best shape does not level off), and that end
    growth_phase: f64,
    phase_end: f64,
    /// the five shapes fitted to N_g, N_g+ and N_g- against N_r
    n_g: RunFits,
    acc: RunFits,
    ero: RunFits,
}

/// The noise variances of a group's N_g, N_g+ and N_g- curves from its replicas.
type Noise = [Option<f64>; 3];

fn run_stats(r: &RunResult, noise: Noise) -> RunStats {
    let col = |f: fn(&Sample) -> f64| r.samples.iter().map(f).collect::<Vec<f64>>();
    let (x, n_g, acc, ero) = (col(|s| s.rotations), col(|s| s.n_g), col(|s| s.accreted), col(|s| s.eroded));
    let w = x.iter().take_while(|&&t| t <= RATE_WINDOW + 1e-6).count().max(2).min(x.len());
    let rate = |y: &[f64]| fit::linear(&x[..w], &y[..w]).1;
    let last = r.samples.last().copied();
    let at_end = |f: fn(&Sample) -> f64| last.map(|s| f(&s)).unwrap_or(f64::NAN);
    let fits = RunFits::new(&x, &n_g, noise[0]);
    let x0 = x.first().copied().unwrap_or(0.0);
    let best = fits.get(fits.best());
    // a shape that levels off downwards ends no growth phase: the phase is the whole run
    let level = best.levels_at().filter(|_| best.rises());
    let phase_end = level.map_or(x.last().copied().unwrap_or(0.0), |l| x0 + l);
    let p = x.iter().take_while(|&&t| t <= phase_end + 1e-6).count().max(2).min(x.len());
    RunStats {
        end: at_end(|s| s.n_g),
        plus: at_end(|s| s.accreted),
        minus: at_end(|s| s.eroded),
        plus_distinct: at_end(|s| s.accreted_distinct),
        minus_distinct: at_end(|s| s.eroded_distinct),
        free_wet: at_end(|s| s.free_wet),
        elsewhere: at_end(|s| s.clustered_elsewhere),
        largest_other: at_end(|s| s.largest_other),
        apart: at_end(|s| (s.granule_y - s.other_y).abs()),
        axial_msd: at_end(|s| s.axial_msd),
        growth: rate(&n_g),
        accretion: rate(&acc),
        erosion: rate(&ero),
        growth_phase: fit::linear(&x[..p], &n_g[..p]).1,
        phase_end,
        n_g: fits,
        acc: RunFits::new(&x, &acc, noise[1]),
        ero: RunFits::new(&x, &ero, noise[2]),
    }
}

/// Where a run's best shape levels off, if it is a rising one that does (rotations since
/// wetting).
fn rising_level(f: &RunFits) -> Option<f64> {
    let best = f.get(f.best());
    best.levels_at().filter(|_| best.rises())
}

/// Per group: the mean curve's numbers and line, and each run's.
struct GroupStats {
    label: String,
    x: Option<f64>,
    replicas: usize,
    horizon: f64,
    at: [Option<f64>; 3],
    lin: (f64, f64, f64),
    runs: Vec<RunStats>,
    first_n_g: (f64, f64),
    /// every replica's first sample is its seed's size
    starts_at_seed: bool,
    wall: f64,
}

impl GroupStats {
    /// Mean and standard error over the replicas of a run's number.
    fn mean_se(&self, f: fn(&RunStats) -> f64) -> (f64, f64) {
        fit::mean_se(&self.runs.iter().map(f).collect::<Vec<f64>>())
    }

    /// How many replicas' N_g each shape fits best, as "line 2, flat 1".
    fn preferred(&self) -> String {
        let mut counts: Vec<(Shape, usize)> =
            SHAPES.iter().map(|&s| (s, self.runs.iter().filter(|r| r.n_g.best() == s).count())).collect();
        counts.retain(|c| c.1 > 0);
        counts.sort_by_key(|c| std::cmp::Reverse(c.1));
        counts.iter().map(|(s, n)| format!("{} {n}", s.name())).collect::<Vec<_>>().join(", ")
    }

    /// The mean rotations at which the runs whose best N_g shape rises and levels off do
    /// so, and how many of them there are.
    fn levelling(&self) -> (Option<f64>, usize) {
        let at: Vec<f64> = self.runs.iter().filter_map(|r| rising_level(&r.n_g)).collect();
        ((!at.is_empty()).then(|| at.iter().sum::<f64>() / at.len() as f64), at.len())
    }
}

fn stats(g: &Group) -> GroupStats {
    let c = mean_curve(g, |s| s.n_g);
    let (x, y): (Vec<f64>, Vec<f64>) = c.iter().map(|p| (p.0, p.1)).unzip();
    let at = |r: f64| c.iter().find(|p| p.0 >= r - 1e-6).map(|p| p.1);
    let firsts: Vec<f64> = g.runs.iter().filter_map(|r| r.samples.first()).map(|s| s.n_g).collect();
    let curves =
        |f: fn(&Sample) -> f64| -> Vec<Vec<f64>> { g.runs.iter().map(|r| r.samples.iter().map(f).collect()).collect() };
    let noise = [
        shapes::replica_noise(&curves(|s| s.n_g)),
        shapes::replica_noise(&curves(|s| s.accreted)),
        shapes::replica_noise(&curves(|s| s.eroded)),
    ];
    GroupStats {
        label: g.label.clone(),
        x: g.x,
        replicas: g.runs.len(),
        horizon: x.last().copied().unwrap_or(0.0),
        at: [at(10.0), at(30.0), at(50.0)],
        lin: fit::linear(&x, &y),
        runs: g.runs.iter().map(|r| run_stats(r, noise)).collect(),
        first_n_g: firsts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v))),
        starts_at_seed: g.runs.iter().all(|r| r.samples.first().map(|x| x.n_g) == r.seed_size && r.seed_size.is_some()),
        wall: g.runs.iter().map(|r| r.wall_seconds).sum::<f64>() / g.runs.len() as f64,
    }
}

/// `mean +- SE` (the mean alone for one replica).
fn pm((m, se): (f64, f64), digits: usize) -> String {
    if m.is_nan() {
        // not recorded (a run written before the column), or no such cluster
        "-".into()
    } else if se.is_finite() {
        format!("{m:.digits$} ± {se:.digits$}")
    } else {
        format!("{m:.digits$}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.1}")).unwrap_or_else(|| "-".into())
}

fn markdown(study: &Study, runs: &[RunResult], gs: &[Group], interim: Option<Interim>) -> String {
    let mut s = match interim {
        None => format!(
            "# Study {}\n\nBase scene `{}`, {} runs ({} finished), {} replicas, horizon {} rotations.\n\n",
            study.name,
            study.base_name,
            study.runs.len(),
            runs.len(),
            study.replicas,
            study.rotations
        ),
        Some(i) => format!(
            "# Study {}: interim, at {:.2} of {} rotations\n\nBase scene `{}`, {} runs: {} finished, {} under way, {} with no granule sample yet (left out); {} replicas. \
             Every run is cut at {:.2} rotations, the least an unfinished run has reached, so that all cover the same rotations \
             (`wetdem study --interim`; the study's own report, `--report`, holds finished runs only). \
             A statement that needs a longer horizon says so.\n\n",
            study.name,
            i.horizon,
            study.rotations,
            study.base_name,
            study.runs.len(),
            i.finished,
            i.under_way,
            i.without_samples,
            study.replicas,
            i.horizon
        ),
    };
    let st: Vec<GroupStats> = gs.iter().map(stats).collect();
    s.push_str(
        "Means over the replicas ± one standard error (docs/study.md, Statistics). The mean curve and its fits:\n\n",
    );
    s.push_str("| swept | replicas | N_g at 0 | at 10 | at 30 | at 50 | at the horizon | linear fit a + b N_r (rms) | best shape of N_g(N_r) (replicas, BIC) | levels off at (replicas) | wall s a run |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for g in &st {
        let (level, levelling) = g.levelling();
        writeln!(
            s,
            "| {} | {} | {:.0}-{:.0} | {} | {} | {} | {} ({:.1} rotations) | {:.1} + {:.3} N_r ({:.2}) | {} | {} | {} |",
            g.label,
            g.replicas,
            g.first_n_g.0,
            g.first_n_g.1,
            opt(g.at[0]),
            opt(g.at[1]),
            opt(g.at[2]),
            pm(g.mean_se(|r| r.end), 1),
            g.horizon,
            g.lin.0,
            g.lin.1,
            g.lin.2,
            g.preferred(),
            level.map(|r| format!("{r:.1} rotations ({levelling} of {})", g.replicas)).unwrap_or_else(|| "not within the horizon".into()),
            if g.wall.is_finite() { format!("{:.0}", g.wall) } else { "-".into() }
        )
        .unwrap();
    }
    writeln!(
        s,
        "\nRates per rotation (each run's line over its first {RATE_WINDOW} rotations, or the whole run; the growth also over each run's growth phase, from wetting to where its best shape levels off, or to the horizon) and the counts at the horizon: N_g+ and N_g- book every crossing of the granule's border between samples, the distinct counts each particle once; the wet particles bonded in clusters apart from the granule, and the largest of those, say whether what the granule could still take is left free; how far apart the granule and the largest other cluster are along the drum's axis, and the particles' mean squared axial displacement since wetting (docs/study.md; - where not recorded, or where a run has no other cluster):\n"
    )
    .unwrap();
    s.push_str("| swept | growth dN_g/dN_r | growth over its growth phase (to) | accretion dN_g+/dN_r | erosion dN_g-/dN_r | N_g+ | N_g- | distinct accreted | distinct eroded | free wet | wet in other clusters | largest other cluster | apart along the axis (mm) | axial msd (mm^2) |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for g in &st {
        writeln!(
            s,
            "| {} | {} | {} ({}) | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            g.label,
            pm(g.mean_se(|r| r.growth), 2),
            pm(g.mean_se(|r| r.growth_phase), 2),
            pm(g.mean_se(|r| r.phase_end), 1),
            pm(g.mean_se(|r| r.accretion), 2),
            pm(g.mean_se(|r| r.erosion), 2),
            pm(g.mean_se(|r| r.plus), 1),
            pm(g.mean_se(|r| r.minus), 1),
            pm(g.mean_se(|r| r.plus_distinct), 1),
            pm(g.mean_se(|r| r.minus_distinct), 1),
            pm(g.mean_se(|r| r.free_wet), 1),
            pm(g.mean_se(|r| r.elsewhere), 1),
            pm(g.mean_se(|r| r.largest_other), 1),
            pm(g.mean_se(|r| 1e3 * r.apart), 1),
            pm(g.mean_se(|r| 1e6 * r.axial_msd), 1)
        )
        .unwrap();
    }
    let key = study.sweep.first().map(|k| k.0.as_str()).unwrap_or("");
    for (name, f) in [
        ("N_g+ at the horizon", (|r: &RunStats| r.plus) as fn(&RunStats) -> f64),
        ("N_g- at the horizon", |r| r.minus),
        ("the growth rate over the first 30 rotations", |r| r.growth),
        ("the growth rate over the growth phase", |r| r.growth_phase),
    ] {
        if let Some(sl) = slope_over_runs(&st, f) {
            // Two runs fit any line exactly: no spread to give an interval from.
            let interval = if sl.se.is_finite() {
                format!("95 % interval [{:.3}, {:.3}]", sl.lo, sl.hi)
            } else {
                "no interval (a line through two runs has no residual to measure)".to_string()
            };
            writeln!(s, "\n{name} against `{key}`: slope {:.3} per unit, {interval} ({} runs).", sl.b, sl.n).unwrap();
        }
    }
    s.push_str(&statements(study, &st));
    s
}

/// The slope of a run's number against the first swept value over every run of the groups
/// that have one (each replica a point), with its 95 % interval; None with fewer than
/// two values swept.
fn slope_over_runs(st: &[GroupStats], f: fn(&RunStats) -> f64) -> Option<fit::Slope> {
    let pts: Vec<(f64, f64)> = st
        .iter()
        .filter_map(|g| g.x.map(|x| (x, g)))
        .flat_map(|(x, g)| g.runs.iter().map(move |r| (x, f(r))))
        .collect();
    slope_of_points(pts)
}

/// The slope through `(x, y)` points, None unless x takes two values or more (groups that
/// differ in another swept key only share one x: no slope against it).
fn slope_of_points(pts: Vec<(f64, f64)>) -> Option<fit::Slope> {
    let varies = pts.iter().any(|p| p.0 != pts[0].0);
    varies.then(|| {
        let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
        fit::slope_interval(&x, &y)
    })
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
    t.0.push_str("\n## Beyond the paper's statements\n\n| finding | here | holds |\n| --- | --- | --- |\n");
    findings(st, &mut t);
    t.0
}

/// A trend's row text and verdict: the slope over every run with its 95 % interval
/// (None as the verdict where two runs leave no residual for an interval); `sign` +1 for
/// "rises", -1 for "falls".
fn trend(sl: Option<fit::Slope>, unit: &str, sign: f64) -> Option<(String, Option<bool>)> {
    sl.map(|s| {
        if !s.se.is_finite() {
            let here = format!("slope {:.3} {unit} through {} runs: no interval without a third", s.b, s.n);
            return (here, None);
        }
        let verdict = if s.decides(1.0) {
            "excludes 0: rises"
        } else if s.decides(-1.0) {
            "excludes 0: falls"
        } else {
            "includes 0: no trend resolved"
        };
        let here = format!(
            "slope {:.3} ± {:.3} {unit}, 95 % interval [{:.3}, {:.3}] over {} runs ({verdict})",
            s.b, s.se, s.lo, s.hi, s.n
        );
        (here, Some(s.decides(sign)))
    })
}

/// The runs' fits of one curve (N_g, N_g+ or N_g-) over the groups `gs`.
fn fits_of<'a>(gs: impl IntoIterator<Item = &'a GroupStats>, f: fn(&RunStats) -> &RunFits) -> Vec<RunFits> {
    gs.into_iter().flat_map(|g| g.runs.iter().map(move |r| f(r).clone())).collect()
}

/// The statements about alpha: the shapes by model comparison over the runs they are
/// about (`shapes::judge`), the trends by whether the 95 % interval of the slope over
/// every run excludes zero with the paper's sign.
fn alpha_trends(st: &[GroupStats], horizon: f64, t: &mut Verdicts) {
    let mut row = |what: &str, here: String, ok: Option<bool>| t.row(what, here, ok);
    let by_alpha: Vec<(f64, &GroupStats)> = st.iter().filter_map(|g| g.x.map(|x| (x, g))).collect();
    let ones: Vec<&GroupStats> = by_alpha.iter().filter(|(a, _)| *a == 1.0).map(|(_, g)| *g).collect();
    if !ones.is_empty() {
        let j = shapes::judge(&[Shape::Line], true, &fits_of(ones, |r| &r.n_g));
        row("nearly linear for alpha = 1", j.text, j.verdict.as_option());
    }
    let above: Vec<&GroupStats> = by_alpha.iter().filter(|(a, _)| *a > 1.0).map(|(_, g)| *g).collect();
    if !above.is_empty() {
        let j = shapes::judge(&[Shape::Exponential], true, &fits_of(above, |r| &r.n_g));
        row("exponential-like for alpha > 1", j.text, j.verdict.as_option());
    }
    let per_rotation = "per rotation per unit alpha";
    if let Some((here, rises)) = trend(slope_over_runs(st, |r| r.growth_phase), per_rotation, 1.0) {
        row("growth rate increases with alpha (over each run's growth phase)", here, rises);
    }
    if let Some((here, rises)) = trend(slope_over_runs(st, |r| r.growth), per_rotation, 1.0) {
        row("growth rate increases with alpha (over the first 30 rotations)", here, rises);
    }
    for (name, f) in [("N_g+", (|r: &RunStats| r.plus) as fn(&RunStats) -> f64), ("N_g-", |r| r.minus)] {
        let what = format!("{name} after 50 rotations increases about linearly with alpha");
        let Some((here, rises)) = trend(slope_over_runs(st, f), "per unit alpha", 1.0) else { continue };
        if horizon < 50.0 - 1e-6 {
            row(&what, format!("horizon {horizon:.1} rotations; there {here}"), None);
        } else {
            row(&what, here, rises);
        }
    }
}

/// The statements about time: the levelling off, erosion linear and accretion
/// exponential in N_r, each over every run of every group.
fn shapes_in_time(st: &[GroupStats], horizon: f64, t: &mut Verdicts) {
    let mut row = |what: &str, here: String, ok: Option<bool>| t.row(what, here, ok);
    let n_g = fits_of(st, |r| &r.n_g);
    let j = shapes::judge(&[Shape::Saturating, Shape::Logistic], true, &n_g);
    let levels: Vec<f64> = n_g.iter().filter_map(rising_level).collect();
    let mean_level = levels.iter().sum::<f64>() / levels.len().max(1) as f64;
    // Yes: a levelling shape wins and levels off at 20-40 rotations, seen to 40 or more.
    // No: another shape wins, seen to 40; or a levelling shape wins and levels off before
    // 20, seen for half as long again after it.
    let levelling = j.verdict == shapes::Verdict::Yes;
    let ok = if levelling && mean_level < 20.0 && horizon >= 1.5 * mean_level {
        Some(false)
    } else if horizon < 40.0 {
        None
    } else if levelling {
        Some((20.0..=40.0).contains(&mean_level))
    } else {
        j.verdict.as_option()
    };
    let here = match (horizon < 40.0 && ok.is_none(), levels.is_empty()) {
        (true, _) => format!("horizon {horizon:.1} rotations"),
        (false, true) => j.text,
        (false, false) => {
            format!("{}; levels off at {mean_level:.1} rotations (mean of {} runs)", j.text, levels.len())
        }
    };
    row("growth levels off after about 30 rotations", here, ok);
    for (what, stated, f) in [
        (
            "cumulative erosion grows about linearly with N_r",
            Shape::Line,
            (|r: &RunStats| &r.ero) as fn(&RunStats) -> &RunFits,
        ),
        ("cumulative accretion grows almost exponentially", Shape::Exponential, |r| &r.acc),
    ] {
        let j = shapes::judge(&[stated], true, &fits_of(st, f));
        row(what, j.text, j.verdict.as_option());
    }
}

/// What the data hold that the paper's statements do not say: the growth rate and the
/// final N_g falling with alpha, and a step in N_g between the two smallest alphas
/// (Welch's difference of the means against its standard error, Student's t).
fn findings(st: &[GroupStats], t: &mut Verdicts) {
    let mut row = |what: &str, here: String, ok: Option<bool>| t.row(what, here, ok);
    let per_rotation = "per rotation per unit alpha";
    if let Some((here, falls)) = trend(slope_over_runs(st, |r| r.growth_phase), per_rotation, -1.0) {
        row("growth rate (growth phase) falls with alpha", here, falls);
    }
    if let Some((here, falls)) = trend(slope_over_runs(st, |r| r.end), "per unit alpha", -1.0) {
        row("N_g at the horizon falls with alpha", here, falls);
    }
    let mut by_alpha: Vec<(f64, &GroupStats)> = st.iter().filter_map(|g| g.x.map(|x| (x, g))).collect();
    by_alpha.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Only where each alpha is one group (a study that sweeps another key beside it has
    // groups of one alpha that are different experiments).
    let distinct = by_alpha.windows(2).all(|w| w[0].0 != w[1].0);
    if let (true, [(a1, g1), (a2, g2), ..]) = (distinct, &by_alpha[..]) {
        let ((m1, s1), (m2, s2)) = (g1.mean_se(|r| r.end), g2.mean_se(|r| r.end));
        let what = format!("a step in N_g at the horizon between alpha {a1} and {a2}");
        if s1.is_finite() && s2.is_finite() {
            let se = (s1 * s1 + s2 * s2).sqrt();
            let half = fit::t975(g1.replicas + g2.replicas - 2) * se;
            let here = format!("{:+.1} ± {se:.1} (95 % half-width {half:.1})", m2 - m1);
            row(&what, here, Some((m2 - m1).abs() > half));
        } else {
            row(&what, format!("{:+.1}, one replica: no spread to judge it by", m2 - m1), None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three groups at one alpha (another key swept) give no slope against alpha; two
    /// alphas do.
    #[test]
    fn a_slope_needs_two_values_of_its_key() {
        let one: Vec<(f64, f64)> = (0..9).map(|k| (1.0, k as f64)).collect();
        assert!(slope_of_points(one).is_none());
        let two = vec![(1.0, 0.0), (1.0, 1.0), (5.0, 4.0), (5.0, 5.0)];
        let s = slope_of_points(two).expect("two values of x");
        assert!((s.b - 1.0).abs() < 1e-12 && s.se.is_finite(), "{}", s.b);
    }

    /// The clusters apart from the granule, from granules.csv's `sizes` (a 10 um run at
    /// 27 rotations: a second granule of 106 beside the tracked 187).
    #[test]
    fn the_clusters_apart_from_the_granule() {
        assert_eq!(others("3:1 4:1 106:1 187:1", 187), Some((113.0, 106.0)));
        // the granule is one of two of the same size; the only cluster left
        assert_eq!(others("1:2 187:2", 187), Some((187.0, 187.0)));
        assert_eq!(others("1:5 100:1", 100), Some((0.0, 1.0)));
        assert_eq!(others("100:1", 100), Some((0.0, 0.0)));
        // not the same sample: no cluster of the granule's size
        assert_eq!(others("1:5 99:1", 100), None);
        assert_eq!(others("1:5 x:1", 100), None);
    }
}
