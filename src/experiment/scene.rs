//! Scene files (`docs/scene.md`): TOML, parsed with serde, validated with errors that name
//! the key, its line and what would be valid. `--set key.path=value` overrides apply to
//! the parsed tree before it is typed, so they are checked exactly like the file.

use crate::model::laws::Viscous;
use crate::model::laws::{CapillaryModel, NormalModel, RollingModel, TangentialModel};
pub use crate::model::material::{Liquid, Material};
use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::path::{Path, PathBuf};

/// A bad scene: what is wrong, which key, where.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub key: Option<String>,
    pub line: Option<usize>,
    pub message: String,
    /// The file (or "--set") the error comes from.
    pub source: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.source)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(k) = &self.key {
            write!(f, ": `{k}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for SceneError {}

/// `time.dt`: seconds, or `"auto"` (smallest collision time / `steps_per_collision`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dt {
    Seconds(f64),
    Auto,
}

impl Serialize for Dt {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Dt::Seconds(v) => s.serialize_f64(*v),
            Dt::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Dt {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Dt;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a time step in seconds (e.g. 1e-7) or \"auto\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Dt, E> {
                Ok(Dt::Seconds(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Dt, E> {
                Ok(Dt::Seconds(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Dt, E> {
                if v == "auto" {
                    Ok(Dt::Auto)
                } else {
                    Err(E::custom(format!("expected a time step in seconds or \"auto\", found \"{v}\"")))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// The scene keys of a run's horizon: the only ones a checkpoint may be resumed with
/// changed (docs/scene.md, "Checkpoints and resuming").
pub const HORIZON_KEYS: [&str; 2] = ["time.rotations", "time.steps"];

impl Scene {
    /// Whether `other` is this scene with at most its horizon (`HORIZON_KEYS`) changed.
    pub fn same_but_horizon(&self, other: &Scene) -> bool {
        let mut a = self.clone();
        a.time.steps = other.time.steps;
        a.time.rotations = other.time.rotations;
        matches!((toml::to_string(&a), toml::to_string(other)), (Ok(x), Ok(y)) if x == y)
    }
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// A whole scene file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// m/s^2
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    #[serde(default)]
    pub material: Material,
    #[serde(default)]
    pub liquid: Liquid,
    pub time: Time,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drum: Option<DrumSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bed: Option<BedSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cluster: Option<ClusterSpec>,
    #[serde(default)]
    pub numerics: Numerics,
    #[serde(default)]
    pub output: Output,
    #[serde(default, rename = "particle", skip_serializing_if = "Vec::is_empty")]
    pub particles: Vec<ParticleSpec>,
}

/// `time.viscous`: a treatment of docs/model.md 6, or `"auto"` (the default): the cheapest
/// one the long-horizon check finds accurate for the scene's contacts at its dt
/// (`stability::choose_treatment`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ViscousChoice {
    #[default]
    Auto,
    Exponential,
    Explicit,
    Split,
}

impl ViscousChoice {
    pub fn name(self) -> &'static str {
        self.fixed().map_or("auto", Viscous::name)
    }

    /// The treatment asked for, or None for auto.
    pub fn fixed(self) -> Option<Viscous> {
        match self {
            ViscousChoice::Auto => None,
            ViscousChoice::Exponential => Some(Viscous::Exponential),
            ViscousChoice::Explicit => Some(Viscous::Explicit),
            ViscousChoice::Split => Some(Viscous::Split),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// s, or "auto"
    pub dt: Dt,
    /// number of steps after the bed is wetted (or from t = 0 without a bed)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// drum rotations instead of steps (needs [drum])
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotations: Option<f64>,
    /// "auto", "exponential", "explicit" or "split"
    #[serde(default)]
    pub viscous: ViscousChoice,
    /// the split treatment's damping sweeps a step, where it is used (default: the fewest
    /// the long-horizon check finds accurate at the scene's dt, `stability::choose_treatment`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_sweeps: Option<u32>,
    /// run even when dt exceeds a stability limit
    #[serde(default)]
    pub allow_unstable: bool,
    /// steps per smallest collision time for dt = "auto" (default:
    /// `stability::auto_steps_per_collision`, 20, or 5 where the contacts are overdamped)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps_per_collision: Option<f64>,
    /// m/s, the impact speed at which a nonlinear (hertz) contact's collision time is
    /// taken for the stability check and `dt = "auto"` (default: `sqrt(2 g D)` in a drum,
    /// a fall across its diameter; else twice the fastest initial particle)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_speed: Option<f64>,
}

fn default_facets() -> u32 {
    48
}

fn is_default_facets(f: &u32) -> bool {
    *f == default_facets()
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrumSpec {
    /// m (optional with bed.fill)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter: Option<f64>,
    /// m (optional; default = diameter, or `aspect` times it)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    /// length / diameter, instead of `length` (with bed.fill the diameter follows from the
    /// bed at this aspect)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aspect: Option<f64>,
    /// number of planar facets (not written when it is the default, so that the recorded
    /// scene of a drum from a mesh, which refuses the key, reads back)
    #[serde(default = "default_facets", skip_serializing_if = "is_default_facets")]
    pub facets: u32,
    /// Froude number Omega^2 D / (2 g) (default 0.5 when omega is not given)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub froude: Option<f64>,
    /// rad/s, instead of froude
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega: Option<f64>,
    /// an STL file (ASCII or binary) whose triangles replace the facets and end planes,
    /// relative to the scene file (made absolute when the scene is read, so that the run's
    /// recorded scene.toml finds it too)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
    /// metres per unit of the mesh file (default 1)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh_scale: Option<f64>,
}

fn one() -> f64 {
    1.0
}
fn three() -> u32 {
    3
}
fn hundred() -> usize {
    100
}
fn two_hundred() -> usize {
    200
}
fn seed_one() -> u64 {
    1
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BedSpec {
    /// number of particles
    pub count: usize,
    /// m, smallest diameter
    pub d_min: f64,
    /// alpha = d_max / d_min
    pub size_ratio: f64,
    /// number of size classes (equal volume each)
    #[serde(default = "three")]
    pub classes: u32,
    /// bed volume (solid / 0.6) / drum volume
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fill: Option<f64>,
    /// dry rotations before wetting
    #[serde(default = "one")]
    pub settle_rotations: f64,
    /// seed granule size (particles); 0 with free_wet = 0: a dry bed, no granule tracking
    #[serde(default = "hundred")]
    pub granule: usize,
    /// free wet particles
    #[serde(default = "two_hundred")]
    pub free_wet: usize,
    /// random seed
    #[serde(default = "seed_one")]
    pub seed: u64,
}

/// A free cluster (no drum): a ball of randomly placed spheres, optionally wet and with
/// random velocities, e.g. to watch capillary attraction pull it together.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterSpec {
    /// number of particles
    pub count: usize,
    /// m, smallest diameter
    pub d_min: f64,
    /// d_max / d_min
    #[serde(default = "one")]
    pub size_ratio: f64,
    /// number of size classes (equal volume each)
    #[serde(default = "one_class")]
    pub classes: u32,
    /// solid volume / ball volume
    #[serde(default = "default_packing")]
    pub packing: f64,
    /// fraction of the particles that are wet (the first ones in a random order)
    #[serde(default = "one")]
    pub wet_fraction: f64,
    /// m/s, root-mean-square speed of the random initial velocities
    #[serde(default)]
    pub speed: f64,
    /// random seed
    #[serde(default = "seed_one")]
    pub seed: u64,
}

fn one_class() -> u32 {
    1
}

fn default_packing() -> f64 {
    0.35
}

fn default_skin() -> f64 {
    0.2
}

/// Numerical knobs that do not change the model.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Verlet skin as a fraction of the smallest diameter
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// worker threads of the CPU engine (0 = all cores)
    #[serde(default)]
    pub threads: usize,
    /// steps between spatial re-sorts of the particles (0 = never)
    #[serde(default = "default_reorder")]
    pub reorder_steps: u64,
    /// the former key (list builds between re-sorts): refused with a pointer to
    /// `reorder_steps`, never used
    #[serde(default, skip_serializing)]
    pub reorder_every: Option<toml::Value>,
    /// neighbour slots of a smallest particle's row of the GPU engine's lists (8 to 1024;
    /// larger particles' rows in proportion; default `gpu_slots_for`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gpu_slots: Option<u32>,
    /// the GPU kernels' arithmetic: auto (f32 where it resolves the scene's contacts,
    /// else mixed), f32 (every adapter), mixed or f64 (adapters with SHADER_F64)
    #[serde(default)]
    pub gpu_precision: GpuPrecision,
}

/// The GPU kernels' arithmetic asked for (docs/gpu.md, Precision).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GpuPrecision {
    /// f32 where f32 positions resolve the resting contacts, else mixed
    #[default]
    Auto,
    F32,
    /// f64 positions, f32 forces
    Mixed,
    F64,
}

/// The slots of a smallest particle's row of the GPU lists where the scene does not say
/// (`numerics.gpu_slots`): the packing bound of its reach at the scene's skin, 29 at the
/// default 0.2; every larger particle's row scales by its own bound
/// (`engine::gpu::rows`).
pub fn gpu_slots_for(s: &Scene) -> u32 {
    s.numerics.gpu_slots.unwrap_or_else(|| crate::engine::gpu::rows::smallest_row(s.numerics.skin))
}

fn default_reorder() -> u64 {
    500
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            skin: default_skin(),
            threads: 0,
            reorder_steps: default_reorder(),
            reorder_every: None,
            gpu_slots: None,
            gpu_precision: GpuPrecision::Auto,
        }
    }
}

fn ten() -> u32 {
    10
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// directory (default: runs/<scene name>, numbered when it already holds results)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    /// steps between particle-state files (0 = only the final state)
    #[serde(default)]
    pub state_every: u64,
    /// granule samples per drum rotation
    #[serde(default = "ten")]
    pub samples_per_rotation: u32,
    /// steps between granule samples without a drum
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub granule_every: Option<u64>,
    /// steps between checkpoints (default: one drum rotation, or 100 000 steps without a
    /// turning drum; 0 = none but on SIGINT/SIGTERM)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<u64>,
    /// ParaView output (VTK XML PolyData) at every state output
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub vtk: bool,
    /// steps between thermo.csv lines (default: a hundredth of the measured steps)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermo_every: Option<u64>,
}

impl Default for Output {
    fn default() -> Self {
        Output {
            dir: None,
            state_every: 0,
            samples_per_rotation: 10,
            granule_every: None,
            checkpoint_every: None,
            vtk: false,
            thermo_every: None,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    /// m
    pub pos: [f64; 3],
    /// m/s
    #[serde(default)]
    pub vel: [f64; 3],
    /// rad/s
    #[serde(default)]
    pub omega: [f64; 3],
    /// m
    pub radius: f64,
    #[serde(default)]
    pub wet: bool,
}

/// The scene text as loaded, for locating keys in error messages.
#[derive(Debug, Clone)]
pub struct Source {
    pub name: String,
    pub text: String,
    /// keys set on the command line (dotted paths)
    pub overridden: Vec<String>,
}

impl Source {
    /// Whether the scene sets the dotted `key` itself (in the file or with --set), rather
    /// than leaving it to its default.
    pub fn has_key(&self, key: &str) -> bool {
        if self.overridden.iter().any(|k| k == key) {
            return true;
        }
        let Ok(root) = toml::from_str::<toml::Table>(&self.text) else { return false };
        let mut parts = key.split('.').peekable();
        let mut table = &root;
        while let Some(p) = parts.next() {
            match (table.get(p), parts.peek()) {
                (Some(_), None) => return true,
                (Some(toml::Value::Table(t)), Some(_)) => table = t,
                _ => return false,
            }
        }
        false
    }

    /// The error for `key`, with its line in the file (or naming --set).
    pub fn error(&self, key: &str, message: impl Into<String>) -> SceneError {
        if self.overridden.iter().any(|k| k == key) {
            return SceneError { key: Some(key.into()), line: None, message: message.into(), source: "--set".into() };
        }
        SceneError {
            key: Some(key.into()),
            line: locate_key(&self.text, key),
            message: message.into(),
            source: self.name.clone(),
        }
    }
}

/// Line (1-based) of a dotted key such as `drum.diameter` or `particle[2].radius`.
/// A table with no such key gives the line of its header.
pub fn locate_key(text: &str, key: &str) -> Option<usize> {
    let (table, leaf) = match key.rfind('.') {
        Some(p) => (&key[..p], &key[p + 1..]),
        None => ("", key),
    };
    let (table_name, index) = match table.find('[') {
        Some(p) => (&table[..p], table[p + 1..table.len() - 1].parse::<usize>().ok()),
        None => (table, None),
    };
    let mut current = String::new();
    let mut array_count: std::collections::HashMap<String, usize> = Default::default();
    let mut current_index: Option<usize> = None;
    let mut header_line = None;
    for (no, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(rest) = line.strip_prefix("[[") {
            let name = rest.split("]]").next().unwrap_or("").trim().to_string();
            let c = array_count.entry(name.clone()).or_insert(0);
            current_index = Some(*c);
            *c += 1;
            current = name;
        } else if let Some(rest) = line.strip_prefix('[') {
            current = rest.split(']').next().unwrap_or("").trim().to_string();
            current_index = None;
        } else if current == table_name && current_index == index {
            let k = line.split('=').next().unwrap_or("").trim();
            if line.contains('=') && k == leaf {
                return Some(no + 1);
            }
            continue;
        } else {
            continue;
        }
        if current == table_name && current_index == index {
            header_line = Some(no + 1);
        }
    }
    if table_name.is_empty() {
        None
    } else {
        header_line
    }
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// Parse a `key.path=value` override. The value is read as TOML (numbers, booleans,
/// strings in quotes, arrays); anything that is not valid TOML is taken as a string.
pub fn parse_override(s: &str) -> Result<(String, toml::Value), SceneError> {
    let bad = |m: String| SceneError { key: None, line: None, message: m, source: "--set".into() };
    let (k, v) =
        s.split_once('=').ok_or_else(|| bad(format!("`{s}` is not of the form key.path=value (e.g. time.dt=5e-8)")))?;
    let k = k.trim();
    if k.is_empty() {
        return Err(bad(format!("`{s}` has no key before '='")));
    }
    let v = v.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {v}")) {
        Ok(mut t) => t.remove("v").expect("parsed v"),
        Err(_) => toml::Value::String(v.to_string()),
    };
    Ok((k.to_string(), value))
}

fn apply_override(root: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), SceneError> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = root;
    for p in &parts[..parts.len() - 1] {
        let entry = table.entry(p.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
        table = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(SceneError {
                    key: Some(key.into()),
                    line: None,
                    message: format!("`{p}` is not a table, so `{key}` cannot be set"),
                    source: "--set".into(),
                })
            }
        };
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Parse a scene from text, apply overrides, and validate it.
pub fn parse_scene(name: &str, text: &str, overrides: &[String]) -> Result<(Scene, Source), SceneError> {
    let file_error = |e: toml::de::Error| SceneError {
        key: None,
        line: e.span().map(|s| line_of_offset(text, s.start)),
        message: e.message().trim().to_string(),
        source: name.to_string(),
    };
    // First the file alone, so that its own errors carry its line numbers.
    let mut scene: Scene = toml::from_str(text).map_err(file_error)?;
    let mut overridden = Vec::new();
    if !overrides.is_empty() {
        let mut table: toml::Table = toml::from_str(text).map_err(file_error)?;
        for o in overrides {
            let (k, v) = parse_override(o)?;
            apply_override(&mut table, &k, v)?;
            overridden.push(k);
        }
        scene = Scene::deserialize(toml::Value::Table(table)).map_err(|e| SceneError {
            key: None,
            line: None,
            message: format!("{} (after applying {})", e.message().trim(), overridden.join(", ")),
            source: "--set".into(),
        })?;
    }
    let source = Source { name: name.to_string(), text: text.to_string(), overridden };
    if let Some(m) = scene.drum.as_mut().and_then(|d| d.mesh.as_mut()) {
        *m = mesh_path(name, m).display().to_string();
    }
    validate(&scene, &source)?;
    Ok((scene, source))
}

/// A mesh file named in the scene `scene_name`: absolute as given, else relative to the
/// scene file's folder; a built-in preset's (no such folder here) from the configs/ of the
/// checkout this wetdem was built from.
fn mesh_path(scene_name: &str, mesh: &str) -> PathBuf {
    let m = Path::new(mesh);
    if m.is_absolute() {
        return m.to_path_buf();
    }
    let dir = Path::new(scene_name).parent().unwrap_or(Path::new(""));
    let here = dir.join(m);
    let here = std::path::absolute(&here).unwrap_or(here);
    if here.exists() || crate::experiment::presets::preset(scene_name).is_none() {
        return here;
    }
    let n = scene_name.strip_prefix("configs/").unwrap_or(scene_name);
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(n);
    built.parent().unwrap_or(Path::new("")).join(m)
}

/// Load a scene file.
pub fn load_scene(path: &Path, overrides: &[String]) -> Result<(Scene, Source), SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError {
        key: None,
        line: None,
        message: format!("cannot read the scene file: {e}"),
        source: path.display().to_string(),
    })?;
    parse_scene(&path.display().to_string(), &text, overrides)
}

/// A scene file; where no such file exists, the built-in preset of that name
/// (`configs/bench/dry-5k.toml` or `bench/dry-5k`), so that an installed binary runs its
/// presets from any directory.
pub fn load_scene_or_preset(path: &Path, overrides: &[String]) -> Result<(Scene, Source), SceneError> {
    if !path.exists() {
        if let Some(text) = crate::experiment::presets::preset(&path.to_string_lossy()) {
            return parse_scene(&path.display().to_string(), text, overrides);
        }
        // Neither a file nor a preset: say both, with the presets' names.
        return load_scene(path, overrides).map_err(|mut e| {
            e.message = format!("{} (nor is it a built-in preset: {})", e.message, crate::experiment::presets::names());
            e
        });
    }
    load_scene(path, overrides)
}

/// The built-in default scene (`configs/quick.toml`).
pub const QUICK_SCENE: &str = include_str!("../../configs/quick.toml");

fn check(cond: bool, src: &Source, key: &str, msg: impl FnOnce() -> String) -> Result<(), SceneError> {
    if cond {
        Ok(())
    } else {
        Err(src.error(key, msg()))
    }
}

fn positive(v: f64, src: &Source, key: &str, unit: &str) -> Result<(), SceneError> {
    check(v.is_finite() && v > 0.0, src, key, || format!("must be a positive number of {unit}, got {v}"))
}

fn non_negative(v: f64, src: &Source, key: &str, unit: &str) -> Result<(), SceneError> {
    check(v.is_finite() && v >= 0.0, src, key, || format!("must be >= 0 {unit}, got {v}"))
}

/// Range checks that do not need the generated geometry (those live in `setup`), one
/// table of the scene at a time.
pub fn validate(s: &Scene, src: &Source) -> Result<(), SceneError> {
    check(s.gravity.iter().all(|g| g.is_finite()), src, "gravity", || {
        format!("must be three finite numbers (m/s^2), got {:?}", s.gravity)
    })?;
    validate_material(s, src)?;
    validate_liquid(s, src)?;
    validate_time(s, src)?;
    validate_drum(s, src)?;
    validate_bed(s, src)?;
    validate_cluster(s, src)?;
    validate_particles(s, src)?;
    validate_numerics_and_output(s, src)
}

/// `[material]`: the keys of the laws it chooses, and none of another law's.
fn validate_material(s: &Scene, src: &Source) -> Result<(), SceneError> {
    let m = &s.material;
    positive(m.density, src, "material.density", "kg/m^3")?;
    non_negative(m.friction, src, "material.friction", "")?;
    let normal = m.normal.name();
    check(
        m.tangential != TangentialModel::Mindlin || m.normal == NormalModel::Hertz,
        src,
        "material.tangential",
        || {
            format!("mindlin's stiffness 8 G* a needs the Hertz contact radius and modulus: set material.normal = \"hertz\" (it is \"{normal}\")")
        },
    )?;
    match m.normal {
        NormalModel::Linear => {
            refuse_keys(
                src,
                &["youngs_modulus", "poisson_ratio", "restitution"],
                "the hertz normal law (material.normal = \"hertz\")",
                "the linear law takes kn and gamma_n",
            )?;
            positive(m.kn, src, "material.kn", "N/m")?;
            non_negative(m.gamma_n, src, "material.gamma_n", "N s/m")?;
        }
        NormalModel::Hertz => {
            refuse_keys(
                src,
                &["kn", "gamma_n"],
                "the linear normal law",
                "hertz takes youngs_modulus, poisson_ratio and restitution",
            )?;
            let e = required(m.youngs_modulus, src, "material.youngs_modulus", "the hertz normal law needs it (Pa)")?;
            positive(e, src, "material.youngs_modulus", "Pa")?;
            let nu = required(m.poisson_ratio, src, "material.poisson_ratio", "the hertz normal law needs it")?;
            check(nu.is_finite() && (0.0..0.5).contains(&nu), src, "material.poisson_ratio", || {
                format!("must be in [0, 0.5) (an elastic solid), got {nu}")
            })?;
            let e = required(
                m.restitution,
                src,
                "material.restitution",
                "the hertz normal law takes its damping from it: in (0, 1], 1 for none",
            )?;
            check(e.is_finite() && e > 0.0 && e <= 1.0, src, "material.restitution", || {
                format!("must be in (0, 1] (1: no damping), got {e}")
            })?;
        }
    }
    match m.tangential {
        TangentialModel::Linear => {
            non_negative(m.kt, src, "material.kt", "N/m")?;
            non_negative(m.gamma_t, src, "material.gamma_t", "N s/m")?;
            check(m.kt > 0.0 || m.friction == 0.0, src, "material.kt", || {
                "must be > 0 when material.friction > 0 (the tangential spring carries the friction)".into()
            })?;
        }
        TangentialModel::Mindlin => {
            refuse_keys(
                src,
                &["kt", "gamma_t"],
                "the linear tangential law",
                "mindlin's stiffness and damping come from youngs_modulus, poisson_ratio and restitution",
            )?;
        }
    }
    match m.rolling {
        RollingModel::None => refuse_keys(
            src,
            &["rolling_friction"],
            "the epsd rolling law (material.rolling = \"epsd\")",
            "without it contacts carry no rolling torque",
        )?,
        RollingModel::Epsd => {
            let mu_r = required(
                m.rolling_friction,
                src,
                "material.rolling_friction",
                "the epsd rolling law needs it (mu_r, dimensionless)",
            )?;
            non_negative(mu_r, src, "material.rolling_friction", "")?;
        }
    }
    Ok(())
}

/// The error for the first of `keys` (of `[material]`) the scene sets although they belong
/// to `law`, saying what the chosen law takes instead.
fn refuse_keys(src: &Source, keys: &[&str], law: &str, instead: &str) -> Result<(), SceneError> {
    for k in keys {
        let key = format!("material.{k}");
        if src.has_key(&key) {
            return Err(src.error(&key, format!("belongs to {law}; {instead}")));
        }
    }
    Ok(())
}

/// A key a chosen law needs: its value, or the error saying so.
fn required(v: Option<f64>, src: &Source, key: &str, why: &str) -> Result<f64, SceneError> {
    v.ok_or_else(|| src.error(key, format!("missing: {why}")))
}

/// `[liquid]`.
fn validate_liquid(s: &Scene, src: &Source) -> Result<(), SceneError> {
    let l = &s.liquid;
    non_negative(l.surface_tension, src, "liquid.surface_tension", "N/m")?;
    check(
        l.contact_angle_deg.is_finite() && (0.0..90.0).contains(&l.contact_angle_deg),
        src,
        "liquid.contact_angle_deg",
        || format!("must be in [0, 90) degrees (a wetting liquid), got {}", l.contact_angle_deg),
    )?;
    non_negative(l.viscosity, src, "liquid.viscosity", "Pa s")?;
    check(
        l.liquid_content.is_finite() && l.liquid_content > 0.0 && l.liquid_content < 1.0,
        src,
        "liquid.liquid_content",
        || format!("must be in (0, 1) (liquid volume / particle volume), got {}", l.liquid_content),
    )?;
    positive(l.asperity, src, "liquid.asperity", "d_min (it keeps lubrication finite at contact)")?;
    positive(l.lambda_c, src, "liquid.lambda_c", "(dimensionless)")?;
    if l.capillary == CapillaryModel::Willett && src.has_key("liquid.lambda_c") {
        return Err(src.error(
            "liquid.lambda_c",
            "belongs to the richefeu capillary law (the paper's decay length); willett's bridge decays over sqrt(V_b/R)",
        ));
    }
    Ok(())
}

/// `[time]`: a step, and either steps or rotations.
fn validate_time(s: &Scene, src: &Source) -> Result<(), SceneError> {
    let t = &s.time;
    if let Dt::Seconds(dt) = t.dt {
        positive(dt, src, "time.dt", "seconds (or \"auto\")")?;
    }
    if let Some(spc) = t.steps_per_collision {
        positive(spc, src, "time.steps_per_collision", "steps")?;
    }
    if let Some(n) = t.damping_sweeps {
        check((1..=8).contains(&n), src, "time.damping_sweeps", || {
            format!("must be in 1..=8 (sweeps of the split damping update a step), got {n}")
        })?;
    }
    match (t.steps, t.rotations) {
        (Some(_), Some(_)) => {
            return Err(src.error("time.rotations", "give either time.steps or time.rotations, not both"))
        }
        (None, None) => {
            return Err(src.error("time.steps", "missing: give time.steps (a count) or time.rotations (needs [drum])"))
        }
        (Some(n), None) => check(n > 0, src, "time.steps", || "must be at least 1".into())?,
        (None, Some(r)) => {
            positive(r, src, "time.rotations", "rotations")?;
            check(s.drum.is_some(), src, "time.rotations", || {
                "needs a [drum] (rotations are drum turns); use time.steps instead".into()
            })?;
        }
    }
    Ok(())
}

/// `[drum]`: its size, facets and speed.
fn validate_drum(s: &Scene, src: &Source) -> Result<(), SceneError> {
    let Some(d) = &s.drum else { return Ok(()) };
    if let Some(v) = d.diameter {
        positive(v, src, "drum.diameter", "m")?;
    }
    if let Some(v) = d.length {
        positive(v, src, "drum.length", "m")?;
    }
    if let Some(v) = d.aspect {
        positive(v, src, "drum.aspect", "(length / diameter)")?;
        check(d.length.is_none(), src, "drum.aspect", || {
            "give either drum.length (m) or drum.aspect (length / diameter), not both".into()
        })?;
    }
    check(d.facets >= 3, src, "drum.facets", || format!("must be at least 3, got {}", d.facets))?;
    check(!(d.froude.is_some() && d.omega.is_some()), src, "drum.omega", || {
        "give either drum.froude or drum.omega, not both".into()
    })?;
    if let Some(f) = d.froude {
        non_negative(f, src, "drum.froude", "(dimensionless)")?;
    }
    if let Some(w) = d.omega {
        check(w.is_finite(), src, "drum.omega", || format!("must be a finite number of rad/s, got {w}"))?;
    }
    if d.mesh.is_some() {
        return validate_mesh_keys(d, src);
    }
    check(d.diameter.is_some() || s.bed.as_ref().is_some_and(|b| b.fill.is_some()), src, "drum.diameter", || {
        "missing: give drum.diameter (m), or bed.fill so that the diameter follows from the bed".into()
    })?;
    check(d.mesh_scale.is_none(), src, "drum.mesh_scale", || {
        "is the unit of a drum.mesh; give drum.mesh too, or leave it out".into()
    })?;
    Ok(())
}

/// A drum from a mesh: its size comes from the mesh (checked against it in `setup`), the
/// facets and the aspect are the built-in drum's.
fn validate_mesh_keys(d: &DrumSpec, src: &Source) -> Result<(), SceneError> {
    if let Some(v) = d.mesh_scale {
        positive(v, src, "drum.mesh_scale", "metres per unit of the mesh file")?;
    }
    check(!src.has_key("drum.facets"), src, "drum.facets", || {
        "is the built-in drum's; a drum.mesh brings its own walls: leave drum.facets out".into()
    })?;
    check(d.aspect.is_none(), src, "drum.aspect", || {
        "is the built-in drum's; a drum.mesh has its own length: leave drum.aspect out".into()
    })?;
    Ok(())
}

/// The count and sizes a `[bed]` or `[cluster]` (`table`) generates particles from.
fn sizes(src: &Source, table: &str, count: usize, d_min: f64, size_ratio: f64) -> Result<(), SceneError> {
    check(count > 0, src, &format!("{table}.count"), || "must be at least 1".into())?;
    positive(d_min, src, &format!("{table}.d_min"), "m")?;
    check(size_ratio.is_finite() && size_ratio >= 1.0, src, &format!("{table}.size_ratio"), || {
        format!("must be >= 1 (d_max / d_min), got {size_ratio}")
    })
}

/// `[bed]`: counts, sizes, fill and the wet particles.
fn validate_bed(s: &Scene, src: &Source) -> Result<(), SceneError> {
    let Some(b) = &s.bed else { return Ok(()) };
    check(s.drum.is_some(), src, "bed", || "a [bed] needs a [drum] to be poured into".into())?;
    check(s.particles.is_empty(), src, "bed", || {
        "a [bed] cannot be combined with [[particle]] entries; use one or the other".into()
    })?;
    sizes(src, "bed", b.count, b.d_min, b.size_ratio)?;
    check(b.classes >= 1, src, "bed.classes", || "must be at least 1".into())?;
    if let Some(f) = b.fill {
        check(f.is_finite() && f > 0.0 && f <= 0.5, src, "bed.fill", || {
            format!("must be in (0, 0.5] (bed volume / drum volume; more cannot be poured), got {f}")
        })?;
    }
    non_negative(b.settle_rotations, src, "bed.settle_rotations", "rotations")?;
    check(b.granule >= 1 || b.free_wet == 0, src, "bed.granule", || {
        "must be at least 1 when bed.free_wet > 0 (bed.granule = 0 with bed.free_wet = 0 is a dry bed)".into()
    })?;
    check(b.granule + b.free_wet <= b.count, src, "bed.free_wet", || {
        format!("bed.granule + bed.free_wet = {} exceeds bed.count = {}", b.granule + b.free_wet, b.count)
    })?;
    Ok(())
}

/// `[cluster]`: a free ball of particles.
fn validate_cluster(s: &Scene, src: &Source) -> Result<(), SceneError> {
    let Some(c) = &s.cluster else { return Ok(()) };
    check(s.drum.is_none() && s.bed.is_none(), src, "cluster", || {
        "a [cluster] is a free ball of particles: it cannot be combined with [drum] or [bed]".into()
    })?;
    check(s.particles.is_empty(), src, "cluster", || {
        "a [cluster] cannot be combined with [[particle]] entries; use one or the other".into()
    })?;
    sizes(src, "cluster", c.count, c.d_min, c.size_ratio)?;
    check(c.classes >= 1 && (c.classes > 1 || c.size_ratio == 1.0), src, "cluster.classes", || {
        "must be at least 1, and one class needs cluster.size_ratio = 1".into()
    })?;
    check(c.packing.is_finite() && c.packing > 0.0 && c.packing <= 0.4, src, "cluster.packing", || {
        format!("must be in (0, 0.4] (solid / ball volume; more cannot be placed at random), got {}", c.packing)
    })?;
    check((0.0..=1.0).contains(&c.wet_fraction), src, "cluster.wet_fraction", || {
        format!("must be in [0, 1], got {}", c.wet_fraction)
    })?;
    non_negative(c.speed, src, "cluster.speed", "m/s")?;
    Ok(())
}

/// Some particles, and each `[[particle]]` finite.
fn validate_particles(s: &Scene, src: &Source) -> Result<(), SceneError> {
    if s.bed.is_none() && s.cluster.is_none() && s.particles.is_empty() {
        return Err(src.error(
            "particle",
            "the scene has no particles: add a [bed] (in a [drum]), a [cluster] or [[particle]] entries",
        ));
    }

    for (i, p) in s.particles.iter().enumerate() {
        let key = |k: &str| format!("particle[{i}].{k}");
        positive(p.radius, src, &key("radius"), "m")?;
        for (name, v) in [("pos", p.pos), ("vel", p.vel), ("omega", p.omega)] {
            check(v.iter().all(|x| x.is_finite()), src, &key(name), || format!("must be finite, got {v:?}"))?;
        }
    }
    Ok(())
}

/// `[numerics]` and `[output]`.
fn validate_numerics_and_output(s: &Scene, src: &Source) -> Result<(), SceneError> {
    check(s.numerics.reorder_every.is_none(), src, "numerics.reorder_every", || {
        "was replaced by numerics.reorder_steps: steps (not list builds) between re-sorts, so that the skin does not change results; 500 is the default".to_string()
    })?;
    check(s.numerics.skin.is_finite() && s.numerics.skin > 0.0, src, "numerics.skin", || {
        format!("must be > 0 (fraction of the smallest diameter; 0.2 is typical), got {}", s.numerics.skin)
    })?;
    let slots = gpu_slots_for(s);
    let most = crate::engine::gpu::engine::MAX_SLOTS;
    check((8..=most).contains(&slots), src, "numerics.gpu_slots", || {
        format!(
            "must be in 8..={most} (neighbour slots of a smallest particle's row on the GPU; {} at this skin by default), got {slots}",
            crate::engine::gpu::rows::smallest_row(s.numerics.skin)
        )
    })?;
    check(s.output.samples_per_rotation >= 1, src, "output.samples_per_rotation", || {
        "must be at least 1 (docs/model.md 9 asks for 10 or more)".into()
    })?;
    if let Some(g) = s.output.granule_every {
        check(g >= 1, src, "output.granule_every", || "must be at least 1 step".into())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_keys_in_tables_and_arrays() {
        let text = "gravity = [0,0,-1]\n[drum]\ndiameter = 1\n[[particle]]\nradius = 1\n[[particle]]\nradius = 2\n";
        assert_eq!(locate_key(text, "drum.diameter"), Some(3));
        assert_eq!(locate_key(text, "particle[1].radius"), Some(7));
        assert_eq!(locate_key(text, "gravity"), Some(1));
        assert_eq!(locate_key(text, "drum.facets"), Some(2));
    }

    #[test]
    fn override_values_are_typed() {
        assert_eq!(parse_override("time.dt=5e-8").unwrap().1, toml::Value::Float(5e-8));
        assert_eq!(parse_override("time.dt=auto").unwrap().1, toml::Value::String("auto".into()));
        assert!(parse_override("nonsense").is_err());
    }
}
