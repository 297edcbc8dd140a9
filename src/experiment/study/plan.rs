//! A study file (docs/study.md) and the runs it names: every combination of the swept
//! values times the replicas, each an ordinary scene (the base with `--set`-style
//! overrides), validated before anything runs.

use crate::experiment::presets;
use crate::experiment::scene::{parse_scene, SceneError};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    study: Head,
    #[serde(default)]
    set: toml::Table,
    #[serde(default)]
    sweep: toml::Table,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Head {
    base: String,
    #[serde(default = "one")]
    replicas: u32,
    rotations: f64,
    #[serde(default)]
    jobs: Option<usize>,
}

fn one() -> u32 {
    1
}

/// A loaded study.
#[derive(Debug, Clone)]
pub struct Study {
    /// the study file, for messages
    pub name: String,
    /// the base scene's name and text
    pub base_name: String,
    pub base_text: String,
    pub replicas: u32,
    pub rotations: f64,
    /// runs at once (default: the cores)
    pub jobs: Option<usize>,
    /// the swept keys, in the file's order, with their values
    pub sweep: Vec<(String, Vec<toml::Value>)>,
    pub runs: Vec<RunSpec>,
}

/// One run of a study.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub index: usize,
    /// its folder below the study's directory
    pub name: String,
    /// the swept values of this run, in the order of `Study::sweep`
    pub values: Vec<toml::Value>,
    pub replica: u32,
    pub seed: u64,
    /// `key=value` overrides of the base scene
    pub overrides: Vec<String>,
}

/// The line of `key` in `table` of the study text (quoted or bare).
fn line_of(text: &str, table: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (no, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(rest) = line.strip_prefix('[') {
            current = rest.split(']').next().unwrap_or("").trim().to_string();
            continue;
        }
        let k = line.split('=').next().unwrap_or("").trim().trim_matches('"');
        if current == table && line.contains('=') && k == key {
            return Some(no + 1);
        }
    }
    None
}

/// Nested tables (`bed.count = 1` unquoted is `bed = { count = 1 }` in TOML) as dotted keys.
fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(inner) => flatten(&key, inner, out),
            _ => out.push((key, v.clone())),
        }
    }
}

/// A value as `--set` reads it back.
pub fn value_text(v: &toml::Value) -> String {
    v.to_string()
}

/// A value for a folder name: numbers and strings as written, without quotes.
fn value_label(v: &toml::Value) -> String {
    match v {
        // A path (drum.mesh) by its file's stem: a run folder's name holds no '/'.
        toml::Value::String(s) if s.contains('/') => {
            Path::new(s).file_stem().map_or_else(|| s.replace('/', "_"), |f| f.to_string_lossy().into_owned())
        }
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        other => other.to_string(),
    }
}

/// The base scene: a built-in preset or a file (relative to the study file).
fn base_scene(base: &str, study_path: &Path) -> Option<(String, String)> {
    let file = study_path.parent().map(|d| d.join(base)).unwrap_or_else(|| PathBuf::from(base));
    if let Ok(text) = std::fs::read_to_string(&file) {
        return Some((file.display().to_string(), text));
    }
    if let Ok(text) = std::fs::read_to_string(base) {
        return Some((base.to_string(), text));
    }
    presets::preset(base).map(|t| (base.to_string(), t.to_string()))
}

/// Read and check a study file: the file's own errors, then every run's scene (as
/// `wetdem check` would), each naming the study key and its line.
pub fn load_study(path: &Path) -> Result<Study, SceneError> {
    let name = path.display().to_string();
    let err = |line: Option<usize>, key: Option<&str>, msg: String| study_error(&name, line, key, msg);
    let text = std::fs::read_to_string(path)
        .or_else(|e| presets::preset(&name).map(String::from).ok_or(e))
        .map_err(|e| err(None, None, format!("cannot read the study file: {e}")))?;
    let file: StudyFile = toml::from_str(&text).map_err(|e| {
        let line = e.span().map(|s| text[..s.start.min(text.len())].lines().count().max(1));
        err(line, None, e.message().trim().to_string())
    })?;
    let h = &file.study;
    let (base_name, base_text) = base_scene(&h.base, path).ok_or_else(|| {
        err(
            line_of(&text, "study", "base"),
            Some("study.base"),
            format!(
                "`{}` is neither a scene file (relative to the study file) nor a preset ({})",
                h.base,
                presets::names()
            ),
        )
    })?;
    check_header(h, &text, &err)?;
    let mut set = Vec::new();
    flatten("", &file.set, &mut set);
    let sweep = sweep_lists(&file, &text, &err)?;
    let base_seed = toml::from_str::<toml::Table>(&base_text)
        .ok()
        .and_then(|t| t.get("bed")?.get("seed")?.as_integer())
        .unwrap_or(1) as u64;
    let study = Study {
        name: name.clone(),
        base_name,
        base_text,
        replicas: h.replicas,
        rotations: h.rotations,
        jobs: h.jobs,
        runs: Vec::new(),
        sweep,
    };
    let runs = expand(&study, &set, base_seed);
    check_runs(&study, &runs, &text, &err)?;
    Ok(Study { runs, ..study })
}

/// Makes a study file's error from its line, key and message.
type StudyErr<'a> = dyn Fn(Option<usize>, Option<&str>, String) -> SceneError + 'a;

/// A bad study file's error: the file, the line and key where known.
fn study_error(name: &str, line: Option<usize>, key: Option<&str>, message: String) -> SceneError {
    SceneError { key: key.map(String::from), line, message, source: name.to_string() }
}

/// `[study]`'s numbers.
fn check_header(h: &Head, text: &str, err: &StudyErr) -> Result<(), SceneError> {
    if !(h.rotations.is_finite() && h.rotations > 0.0) {
        return Err(err(
            line_of(text, "study", "rotations"),
            Some("study.rotations"),
            format!("must be > 0 rotations, got {}", h.rotations),
        ));
    }
    if h.replicas == 0 {
        return Err(err(line_of(text, "study", "replicas"), Some("study.replicas"), "must be at least 1".into()));
    }
    if h.jobs == Some(0) {
        return Err(err(
            line_of(text, "study", "jobs"),
            Some("study.jobs"),
            "must be at least 1 (or left out: the cores)".into(),
        ));
    }
    Ok(())
}

/// `[sweep]`'s keys, each with its non-empty list of values.
fn sweep_lists(file: &StudyFile, text: &str, err: &StudyErr) -> Result<Vec<(String, Vec<toml::Value>)>, SceneError> {
    let mut flat = Vec::new();
    flatten("", &file.sweep, &mut flat);
    let mut sweep = Vec::new();
    for (k, v) in flat {
        match v {
            toml::Value::Array(a) if !a.is_empty() => sweep.push((k, a)),
            _ => {
                return Err(err(
                    line_of(text, "sweep", &k),
                    Some(&format!("sweep.{k}")),
                    "must be a list of values, e.g. [1.0, 3.0, 5.0]".into(),
                ))
            }
        }
    }
    Ok(sweep)
}

/// Every run's scene parses and validates; an error names the `[set]` or `[sweep]` key
/// (and its line) that made it bad.
fn check_runs(study: &Study, runs: &[RunSpec], text: &str, err: &StudyErr) -> Result<(), SceneError> {
    for r in runs {
        if let Err(e) = parse_scene(&study.base_name, &study.base_text, &r.overrides) {
            let key = e.key.clone();
            let (table, leaf) = match &key {
                Some(k) if study.sweep.iter().any(|(s, _)| s == k) => ("sweep", k.clone()),
                Some(k) => ("set", k.clone()),
                None => ("", String::new()),
            };
            let line = line_of(text, table, &leaf);
            return Err(err(
                line,
                key.as_deref().map(|k| format!("{table}.{k}")).as_deref(),
                format!("run {} ({}): {}", r.index, r.name, e.message),
            ));
        }
    }
    Ok(())
}

/// Every combination of the swept values (the first key slowest), times the replicas.
fn expand(study: &Study, set: &[(String, toml::Value)], base_seed: u64) -> Vec<RunSpec> {
    let mut combos: Vec<Vec<toml::Value>> = vec![Vec::new()];
    for (_, values) in &study.sweep {
        combos =
            combos.iter().flat_map(|c| values.iter().map(move |v| [c.clone(), vec![v.clone()]].concat())).collect();
    }
    let mut runs = Vec::new();
    for values in combos {
        for replica in 0..study.replicas {
            let index = runs.len();
            let seed = base_seed + replica as u64;
            let mut overrides: Vec<String> = set.iter().map(|(k, v)| format!("{k}={}", value_text(v))).collect();
            let mut label = format!("{index:03}");
            for ((k, _), v) in study.sweep.iter().zip(&values) {
                overrides.push(format!("{k}={}", value_text(v)));
                let leaf = k.rsplit('.').next().unwrap_or(k);
                label.push_str(&format!("_{leaf}={}", value_label(v)));
            }
            overrides.push(format!("bed.seed={seed}"));
            overrides.push(format!("time.rotations={}", study.rotations));
            label.push_str(&format!("_r{replica}"));
            runs.push(RunSpec { index, name: label, values: values.clone(), replica, seed, overrides });
        }
    }
    runs
}
