//! From a validated scene to an engine: the drum and the bed, the particles, the time
//! plan and the stability checks (`setup`); the start-up report; wetting the settled
//! bed (docs/model.md 9).

use crate::engine::cpu::{CpuEngine, Particles};
use crate::engine::EngineConfig;
use crate::experiment::bed;
use crate::experiment::output;
use crate::experiment::scene::{BedSpec, DrumSpec, Dt, Scene, SceneError, Source};
use crate::model::drum::Drum;
use crate::model::laws;
use crate::model::laws::{LawParams, Treatment};
use crate::model::mesh::Mesh;
use crate::model::stability::{self, Margins, StabilityInput};
use glam::DVec3;
use std::path::{Path, PathBuf};

/// The bed part of a setup: what to do before the measured run.
#[derive(Debug, Clone)]
pub struct BedPlan {
    pub settle_steps: u64,
    pub granule: usize,
    pub free_wet: usize,
    pub seed: u64,
    pub d_min: f64,
    pub size_ratio: f64,
    pub class_diameters: Vec<f64>,
    pub class_counts: Vec<usize>,
}

/// A scene made concrete.
pub struct Setup {
    pub engine: CpuEngine,
    pub margins: Margins,
    pub dt: f64,
    pub steps: u64,
    pub steps_per_rotation: Option<f64>,
    pub sample_every: Option<u64>,
    pub bed: Option<BedPlan>,
    /// smallest diameter (m)
    pub d_min: f64,
}

/// Build the engine for a scene; every error names the key at fault.
pub fn setup(s: &Scene, src: &Source) -> Result<Setup, SceneError> {
    let g = DVec3::from_array(s.gravity);
    let (drum, mut bed_plan) = drum_and_bed(s, src, g)?;
    // Before the pour, which takes minutes for a bed that would not fit anyway.
    let count = bed_plan.as_ref().map_or(0, |b| b.class_counts.iter().sum())
        + s.cluster.as_ref().map_or(0, |c| c.count)
        + s.particles.len();
    let key = if s.bed.is_some() {
        "bed.count"
    } else if s.cluster.is_some() {
        "cluster.count"
    } else {
        "particle"
    };
    super::estimate::check_memory(src, key, count)?;
    let particles = particles(s, src, drum.as_ref(), bed_plan.as_ref())?;
    let d_min = 2.0 * particles.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    let (dt, treatment, margins) = time_step(s, src, &particles, d_min, drum.as_ref(), bed_plan.as_ref())?;
    let plan = time_plan(s, src, dt, drum.as_ref(), bed_plan.as_mut())?;
    let (m, l) = (&s.material, &s.liquid);
    let mut params = LawParams::new(m, l, d_min, dt, treatment.viscous, g);
    params.damping_sweeps = treatment.sweeps;
    let config = EngineConfig {
        density: m.density,
        liquid_content: l.liquid_content,
        skin: s.numerics.skin * d_min,
        threads: 1,
        reorder_steps: s.numerics.reorder_steps,
    };
    let engine = CpuEngine::new(particles, params, drum, &config);
    let (steps, steps_per_rotation, sample_every) = plan;
    Ok(Setup { engine, margins, dt, steps, steps_per_rotation, sample_every, bed: bed_plan, d_min })
}

/// The drum (its size given, or from the bed's fill; its speed from omega or the Froude
/// number) and the bed's plan (settling steps are filled in by `time_plan`).
pub(super) fn drum_and_bed(s: &Scene, src: &Source, g: DVec3) -> Result<(Option<Drum>, Option<BedPlan>), SceneError> {
    let Some(ds) = &s.drum else { return Ok((None, None)) };
    if let Some(file) = &ds.mesh {
        let (mesh, plan) = mesh_and_bed(s, src, file)?;
        let omega = drum_omega(ds, src, g, mesh.diameter)?;
        return Ok((Some(Drum { omega, ..mesh }), plan));
    }
    // the length given, or the aspect (or 1) times the diameter
    let length_of = |d: f64| ds.length.unwrap_or(ds.aspect.unwrap_or(1.0) * d);
    let (diameter, length, bed_plan) = match (&s.bed, ds.diameter) {
        (Some(b), d) => {
            let (dd, plan) = drum_for_bed(b, d, ds.length, ds.aspect, src)?;
            (dd, length_of(dd), Some(plan))
        }
        (None, Some(d)) => (d, length_of(d), None),
        (None, None) => unreachable!("validated"),
    };
    let omega = drum_omega(ds, src, g, diameter)?;
    Ok((Some(Drum::new(diameter, length, ds.facets, omega)), bed_plan))
}

/// The drum's speed: drum.omega, or from the Froude number (default 0.5) at its diameter.
fn drum_omega(ds: &DrumSpec, src: &Source, g: DVec3, diameter: f64) -> Result<f64, SceneError> {
    match (ds.omega, ds.froude) {
        (Some(w), _) => Ok(w),
        (None, fr) => {
            let fr = fr.unwrap_or(0.5);
            if g.length() == 0.0 && fr > 0.0 {
                return Err(src.error("drum.froude", "a Froude number needs gravity; give drum.omega (rad/s) instead"));
            }
            Ok(Drum::omega_from_froude(fr, g.length(), diameter))
        }
    }
}

/// A drum from drum.mesh (at rest: `drum_and_bed` sets its speed), binned for the largest
/// particle the scene holds, its diameter and length from the mesh (and checked against
/// drum.diameter and drum.length where given), and the bed's plan (bed.fill, where given,
/// checked against the mesh's volume).
fn mesh_and_bed(s: &Scene, src: &Source, file: &str) -> Result<(Drum, Option<BedPlan>), SceneError> {
    let ds = s.drum.as_ref().expect("a drum");
    let dia = s.bed.as_ref().map(|b| bed::class_diameters(b.d_min, b.size_ratio, b.classes)).unwrap_or_default();
    let rmax = dia.iter().map(|d| 0.5 * d).chain(s.particles.iter().map(|p| p.radius)).fold(0.0, f64::max);
    // 10 % past the largest radius: the pour keeps 5 % clear of the walls.
    let mesh = Mesh::from_stl(Path::new(file), ds.mesh_scale.unwrap_or(1.0), 1.1 * rmax)
        .map_err(|m| src.error("drum.mesh", m))?;
    let (diameter, length) = (2.0 * mesh.radius, mesh.y_range.1 - mesh.y_range.0);
    for (key, given, have, what) in [
        ("drum.diameter", ds.diameter, diameter, "across the axis (twice its farthest vertex from the y axis)"),
        ("drum.length", ds.length, length, "along the axis (its vertices' extent in y)"),
    ] {
        if let Some(v) = given.filter(|v| (v / have - 1.0).abs() > 0.01) {
            return Err(src.error(
                key,
                format!("{v:.4e} m disagrees with the mesh, which is {have:.4e} m {what}: leave {key} out, or check drum.mesh_scale"),
            ));
        }
    }
    let drum = Drum::from_mesh(std::sync::Arc::new(mesh), diameter, length, 0.0);
    let Some(b) = &s.bed else { return Ok((drum, None)) };
    let counts = bed::class_counts(b.count, &dia);
    let fill = bed::solid_volume(&dia, &counts) / bed::BED_SOLID_FRACTION / drum.volume();
    if let Some(f) = b.fill.filter(|f| (fill / f - 1.0).abs() > 0.05) {
        return Err(src.error(
            "bed.fill",
            format!(
                "{f} disagrees with bed.count = {} in this mesh (volume {:.4e} m^3), which is a fill of {fill:.3}: give only bed.count                  (a mesh's volume is fixed), or about {:.0} particles for this fill",
                b.count,
                drum.volume(),
                b.count as f64 * f / fill
            ),
        ));
    }
    Ok((drum, Some(bed_plan(b, dia, counts))))
}

/// A bed's size classes and the drum diameter: given (and then consistent with the
/// fill within 5 %), or from the fill (at the drum's length, or its aspect L/D).
fn drum_for_bed(
    b: &BedSpec,
    d: Option<f64>,
    length: Option<f64>,
    aspect: Option<f64>,
    src: &Source,
) -> Result<(f64, BedPlan), SceneError> {
    let for_fill = |solid: f64, f: f64| match (length, aspect) {
        (None, Some(a)) => bed::diameter_for_fill_aspect(solid, f, a),
        _ => bed::diameter_for_fill(solid, f, length),
    };
    let dia = bed::class_diameters(b.d_min, b.size_ratio, b.classes);
    if b.classes == 1 && b.size_ratio != 1.0 {
        return Err(src.error("bed.classes", "one size class needs bed.size_ratio = 1 (or give 2 or more classes)"));
    }
    let counts = bed::class_counts(b.count, &dia);
    let solid = bed::solid_volume(&dia, &counts);
    let dd = match (d, b.fill) {
        (Some(d), Some(f)) => {
            let want = for_fill(solid, f);
            if (d / want - 1.0).abs() > 0.05 {
                return Err(src.error(
                    "drum.diameter",
                    format!("{d:.4e} m disagrees with bed.fill = {f} (which needs {want:.4e} m for bed.count = {}); give only one of them", b.count),
                ));
            }
            d
        }
        (Some(d), None) => d,
        (None, Some(f)) => for_fill(solid, f),
        (None, None) => unreachable!("validated"),
    };
    Ok((dd, bed_plan(b, dia, counts)))
}

/// The bed's plan from its spec and classes (settling steps filled in by `time_plan`).
fn bed_plan(b: &BedSpec, dia: Vec<f64>, counts: Vec<usize>) -> BedPlan {
    BedPlan {
        settle_steps: 0,
        granule: b.granule,
        free_wet: b.free_wet,
        seed: b.seed,
        d_min: b.d_min,
        size_ratio: b.size_ratio,
        class_diameters: dia,
        class_counts: counts,
    }
}

/// The particles: the poured bed, the cluster, the explicit ones (checked inside the
/// drum, which must hold the largest).
fn particles(s: &Scene, src: &Source, drum: Option<&Drum>, plan: Option<&BedPlan>) -> Result<Particles, SceneError> {
    let mut particles = Particles::default();
    if let (Some(plan), Some(d)) = (plan, drum) {
        bed::check_fits(d, &plan.class_diameters, &plan.class_counts).map_err(|m| src.error("bed.count", m))?;
        let (pos, rad) =
            bed::pour(d, &plan.class_diameters, &plan.class_counts, plan.seed).map_err(|m| src.error("bed.fill", m))?;
        for (p, r) in pos.into_iter().zip(rad) {
            particles.push(p, DVec3::ZERO, DVec3::ZERO, r, false);
        }
    }
    if let Some(c) = &s.cluster {
        cluster_particles(c, &mut particles).map_err(|m| src.error("cluster.packing", m))?;
    }
    for p in &s.particles {
        particles.push(DVec3::from_array(p.pos), DVec3::from_array(p.vel), DVec3::from_array(p.omega), p.radius, p.wet);
    }
    if let Some(d) = drum {
        check_inside(s, src, d, &particles)?;
    }
    Ok(particles)
}

/// The drum holds the largest particle, and every explicit particle starts inside it.
fn check_inside(s: &Scene, src: &Source, d: &Drum, particles: &Particles) -> Result<(), SceneError> {
    let rmax = particles.radius.iter().cloned().fold(0.0, f64::max);
    if let Some(m) = &d.mesh {
        return check_inside_mesh(s, src, m, particles);
    }
    if 2.0 * d.apothem <= 2.0 * rmax || d.length <= 2.0 * rmax {
        return Err(src.error(
            "drum.diameter",
            format!(
                "the drum ({:.3e} m across its facets, {:.3e} m long) is too small for the largest particle (diameter {:.3e} m)",
                2.0 * d.apothem,
                d.length,
                2.0 * rmax
            ),
        ));
    }
    let first = particles.len() - s.particles.len();
    for (i, sp) in s.particles.iter().enumerate() {
        if !d.contains(particles.pos[first + i], 0.0) {
            return Err(src.error(
                &format!("particle[{i}].pos"),
                format!(
                    "{:?} is outside the drum (facets {:.3e} m from the axis, end planes at y = +-{:.3e} m)",
                    sp.pos,
                    d.apothem,
                    0.5 * d.length
                ),
            ));
        }
    }
    Ok(())
}

/// Every explicit particle starts inside the mesh and clear of its walls.
fn check_inside_mesh(s: &Scene, src: &Source, m: &Mesh, particles: &Particles) -> Result<(), SceneError> {
    let first = particles.len() - s.particles.len();
    for (i, sp) in s.particles.iter().enumerate() {
        let (p, r) = (particles.pos[first + i], particles.radius[first + i]);
        if !m.inside(p) {
            return Err(
                src.error(&format!("particle[{i}].pos"), format!("{:?} is outside the mesh {}", sp.pos, m.source))
            );
        }
        let mut out = [crate::model::drum::WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
        if m.contacts(p, r, &mut out) > 0 {
            return Err(src.error(
                &format!("particle[{i}].pos"),
                format!(
                    "{:?} (radius {r:.3e} m) overlaps the mesh's wall by {:.3e} m: start it clear of the walls",
                    sp.pos, -out[0].delta
                ),
            ));
        }
    }
    Ok(())
}

/// The impact speed a nonlinear contact law's collision time is taken at (m/s):
/// `time.impact_speed`, or in a drum `sqrt(2 g D)` (a particle falling across the whole
/// diameter: the hardest impact a drum's cascade gives without its wall throwing harder,
/// and a larger speed only shortens the Hertz time, as `v^(-1/5)`), or twice the fastest
/// initial particle (a head-on meeting). The linear law's does not depend on it.
pub fn impact_speed(s: &Scene, src: &Source, particles: &Particles, drum: Option<&Drum>) -> Result<f64, SceneError> {
    if let Some(v) = s.time.impact_speed {
        return if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(src.error("time.impact_speed", format!("must be a positive speed (m/s), got {v}")))
        };
    }
    let g = DVec3::from_array(s.gravity).length();
    let v = match drum {
        Some(d) => (2.0 * g * d.diameter).sqrt(),
        None => 2.0 * particles.vel.iter().map(|v| v.length()).fold(0.0, f64::max),
    };
    if v > 0.0 || s.material.normal == laws::NormalModel::Linear {
        Ok(v)
    } else {
        Err(src.error(
            "time.impact_speed",
            "missing: the hertz law's collision time depends on the impact speed, and this scene has no drum and no moving particle to take it from; give time.impact_speed (m/s)",
        ))
    }
}

/// The time step (given, or `auto`: the shortest collision time over
/// `time.steps_per_collision`, or `stability::auto_steps_per_collision`), the viscous
/// treatment (`time.viscous`, `time.damping_sweeps`; `auto`: `stability::choose_treatment`)
/// and the stability margins; a step the rules refuse is an error unless
/// `time.allow_unstable`.
pub(super) fn time_step(
    s: &Scene,
    src: &Source,
    particles: &Particles,
    d_min: f64,
    drum: Option<&Drum>,
    plan: Option<&BedPlan>,
) -> Result<(f64, Treatment, Margins), SceneError> {
    let (m, l) = (&s.material, &s.liquid);
    let v = impact_speed(s, src, particles, drum)?;
    let (radius, wet) = (&particles.radius, &particles.wet);
    let stab_input = StabilityInput::new(m, l, radius, wet, d_min, drum.is_some(), laws::Viscous::Exponential, v);
    // A bed is dry while it is checked here but will be wet: check as if all were wet.
    let all_wet;
    let stab_input = if plan.is_some_and(|b| b.granule + b.free_wet >= 2) {
        all_wet = vec![true; particles.len()];
        StabilityInput { wet: &all_wet, ..stab_input }
    } else {
        stab_input
    };
    let dt = match s.time.dt {
        Dt::Seconds(v) => v,
        Dt::Auto => {
            let spc = s.time.steps_per_collision.unwrap_or_else(|| stability::auto_steps_per_collision(&stab_input));
            stability::smallest_collision_time(&stab_input) / spc
        }
    };
    let damping = stability::accuracy_damping(&stab_input, dt);
    let treatment = stability::choose_treatment(s.time.viscous.fixed(), s.time.damping_sweeps, damping);
    let stab_input = StabilityInput { viscous: treatment.viscous, damping_sweeps: treatment.sweeps, ..stab_input };
    let mut margins = stability::margins(&stab_input, dt);
    if let (Some(n), false) = (s.time.damping_sweeps, treatment.viscous == laws::Viscous::Split) {
        margins.warnings.push(format!(
            "time.damping_sweeps = {n} is not used: the {} treatment damps in the force pass (the sweeps are the split treatment's)",
            treatment.name()
        ));
    }
    if let Some(msg) = stability::refusal(&margins, treatment.viscous) {
        if s.time.allow_unstable {
            margins.warnings.push(format!("allow_unstable: {msg}"));
        } else {
            return Err(src.error("time.dt", msg));
        }
    }
    Ok((dt, treatment, margins))
}

/// Steps of the run, steps a rotation, the granule sampling interval, and the bed's
/// settling steps.
pub(super) fn time_plan(
    s: &Scene,
    src: &Source,
    dt: f64,
    drum: Option<&Drum>,
    plan: Option<&mut BedPlan>,
) -> Result<(u64, Option<f64>, Option<u64>), SceneError> {
    let steps_per_rotation = drum.filter(|d| d.omega != 0.0).map(|d| d.period() / dt);
    let steps = match (s.time.steps, s.time.rotations) {
        (Some(n), _) => n,
        (None, Some(r)) => match steps_per_rotation {
            Some(spr) => (r * spr).ceil() as u64,
            None => return Err(src.error("time.rotations", "the drum does not turn (omega = 0); use time.steps")),
        },
        _ => unreachable!("validated"),
    };
    let has_bed = plan.is_some();
    if let (Some(plan), Some(b)) = (plan, &s.bed) {
        plan.settle_steps = match steps_per_rotation {
            Some(spr) => (b.settle_rotations * spr).ceil() as u64,
            None if b.settle_rotations == 0.0 => 0,
            None => {
                return Err(src.error(
                    "bed.settle_rotations",
                    "the drum does not turn (omega = 0): set bed.settle_rotations = 0 or give the drum a speed",
                ))
            }
        };
    }
    let sample_every = match (s.output.granule_every, steps_per_rotation) {
        (Some(n), _) => Some(n),
        (None, Some(spr)) => Some(((spr / s.output.samples_per_rotation as f64).floor() as u64).max(1)),
        (None, None) => None,
    };
    if has_bed && sample_every.is_none() {
        return Err(
            src.error("output.granule_every", "missing: the drum does not turn, so give granule samples in steps")
        );
    }
    Ok((steps, steps_per_rotation, sample_every))
}

/// The start-up report: particles, drum, Omega, steps per rotation, stability margins
/// and warnings (docs/model.md 6).
pub fn startup_report(st: &Setup, backend: &str, threads: usize) -> Vec<String> {
    let e = &st.engine;
    // which lanes the dry contacts run in (the same bits either way; a slower build or
    // processor shows here)
    let lanes = match (backend, e.avx()) {
        ("cpu", true) => " (AVX lanes)",
        ("cpu", false) => " (wide::f64x4 lanes: SSE2 on x86-64)",
        _ => "",
    };
    let mut v = vec![format!(
        "  backend {backend}{lanes}, {threads} threads, {} particles ({} wet), d_min {:.3e} m, {} steps{}",
        e.len(),
        e.p.wet.iter().filter(|&&w| w).count(),
        st.d_min,
        st.steps,
        st.bed.as_ref().map(|b| format!(" after {} settling steps", b.settle_steps)).unwrap_or_default()
    )];
    if let Some(b) = &st.bed {
        // Diameters to four digits: 3.0000000000000004e-5 is 3.000e-5 to a reader.
        let dia: Vec<String> = b.class_diameters.iter().map(|d| format!("{d:.3e}")).collect();
        v.push(format!(
            "  bed: class diameters [{}] m x {:?} particles; {} seed + {} free wet particles at wetting",
            dia.join(", "),
            b.class_counts,
            b.granule,
            b.free_wet
        ));
    }
    if let Some(d) = &e.drum {
        let walls = match &d.mesh {
            Some(m) => format!(
                "mesh {} ({} triangles in {} patches, {:.4e} m^3, {} bins of {:.2e} m)",
                m.source,
                m.tris.len(),
                m.patches,
                m.volume,
                m.bins.start.len() - 1,
                m.bins.cell
            ),
            None => format!("{} facets", d.facets),
        };
        v.push(format!(
            "  drum D {:.4e} m, L {:.4e} m, {walls}, omega {:.4} rad/s{}",
            d.diameter,
            d.length,
            d.omega,
            st.steps_per_rotation.map(|s| format!(", {s:.0} steps per rotation")).unwrap_or_default()
        ));
    }
    for line in st.margins.report() {
        v.push(format!("  {line}"));
    }
    for w in &st.margins.warnings {
        v.push(format!("  warning: {w}"));
    }
    v
}

/// The least ratio of a step's displacement to the f32 position rounding for the f32
/// kernels (docs/gpu.md, "Precision"): a displacement of ten roundings a step made the
/// restitution of a 10 um head-on collision 3-9 % wrong in f32 (0.35 % mixed,
/// `tests/gpu_closed_form.rs`); the velocity error of a step goes as the rounding over the
/// displacement, so a thousand holds it near 1e-3.
pub const F32_STEPS_RESOLVED: f64 = 1000.0;

/// Why f32 positions (the GPU engine) would not resolve this scene's contacts, if they
/// would not: the position rounding (half an ulp at the largest distance from the drum
/// centre) must be below a tenth of the overlap a particle's own weight makes, and below
/// `1/F32_STEPS_RESOLVED` of the displacement a step makes at the scene's speed scale (the
/// fastest particle, or the drum's rim, whichever is faster) (docs/gpu.md, "Precision").
pub fn f32_resolution_note(e: &CpuEngine) -> Option<String> {
    let extent = match &e.drum {
        Some(d) => 0.5 * d.diameter.max(d.length),
        None => e.p.pos.iter().map(|p| p.abs().max_element()).fold(0.0, f64::max),
    };
    let resolution = extent * f32::EPSILON as f64 * 0.5;
    let g = e.params.gravity.length();
    let m_min = e.mass.iter().cloned().fold(f64::INFINITY, f64::min);
    let overlap = m_min * g / e.params.kn;
    if g > 0.0 && resolution > 0.1 * overlap {
        return Some(format!(
            "f32 positions resolve {resolution:.1e} m here, more than a tenth of the overlap under a particle's weight ({overlap:.1e} m): \
             resting contacts are not resolved in f32"
        ));
    }
    let rim = e.drum.as_ref().map_or(0.0, |d| (d.omega * 0.5 * d.diameter).abs());
    let speed = e.p.vel.iter().map(|v| v.length()).fold(rim, f64::max);
    let step = speed * e.params.dt;
    (speed > 0.0 && step < F32_STEPS_RESOLVED * resolution).then(|| {
        format!(
            "f32 positions resolve {resolution:.1e} m here, while a step moves a particle {step:.1e} m at {speed:.2e} m/s \
             (fewer than {F32_STEPS_RESOLVED} roundings): the steps are not resolved in f32"
        )
    })
}

/// Wet a settled bed (docs/model.md 9): the seed granule and the free wet particles; returns
/// the seed's particle ids and the centre-top point, or None for a dry bed. The lists,
/// bonds and forces are rebuilt either way.
pub fn wet_bed(e: &mut CpuEngine, plan: &BedPlan) -> Option<(Vec<u32>, DVec3)> {
    let wetted = (plan.granule > 0).then(|| {
        let w = e.config().liquid_content;
        let liquid: Vec<f64> = e.p.radius.iter().map(|&r| w * laws::sphere_volume(r)).collect();
        let wetting = bed::Wetting { liquid: &liquid, theta: e.params.theta };
        let (seed, free, point) =
            bed::choose_wet(&e.p.pos, &e.p.radius, plan.granule, plan.free_wet, plan.seed, &wetting);
        for &i in seed.iter().chain(&free) {
            e.p.wet[i as usize] = true;
        }
        // The tracker works on ids (the engine may reorder particles).
        (seed.iter().map(|&i| e.p.id[i as usize]).collect(), point)
    });
    e.refresh_wet();
    if wetted.is_some() {
        e.bond_wetted();
    }
    wetted
}

/// The default output directory: `runs/<scene name>`, numbered when it holds results.
pub fn default_out_dir(scene_name: &str) -> PathBuf {
    let stem = Path::new(scene_name).file_stem().and_then(|s| s.to_str()).unwrap_or("run").to_string();
    output::fresh_dir(&Path::new("runs").join(stem))
}

/// The particles of a `[cluster]`: placed at random in a ball, the wet ones a random
/// subset, velocities uniform per component with the given root-mean-square speed and
/// no net momentum.
fn cluster_particles(c: &crate::experiment::scene::ClusterSpec, particles: &mut Particles) -> Result<(), String> {
    use rand::{seq::SliceRandom, Rng, SeedableRng};
    let dia = bed::class_diameters(c.d_min, c.size_ratio, c.classes);
    let counts = bed::class_counts(c.count, &dia);
    let (pos, rad) = bed::pour_ball(&dia, &counts, c.packing, c.seed)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(c.seed.wrapping_add(0x5eed));
    let mut order: Vec<usize> = (0..pos.len()).collect();
    order.shuffle(&mut rng);
    let mut wet = vec![false; pos.len()];
    for &i in &order[..(c.wet_fraction * pos.len() as f64).round() as usize] {
        wet[i] = true;
    }
    let mut vel: Vec<DVec3> =
        (0..pos.len()).map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0 - DVec3::ONE).collect();
    let mass: Vec<f64> = rad.iter().map(|r| r * r * r).collect();
    let mean = vel.iter().zip(&mass).map(|(v, m)| *v * *m).sum::<DVec3>() / mass.iter().sum::<f64>();
    let rms = (vel.iter().map(|v| (*v - mean).length_squared()).sum::<f64>() / pos.len() as f64).sqrt();
    for v in &mut vel {
        *v = if rms > 0.0 { (*v - mean) * (c.speed / rms) } else { DVec3::ZERO };
    }
    for i in 0..pos.len() {
        particles.push(pos[i], vel[i], DVec3::ZERO, rad[i], wet[i]);
    }
    Ok(())
}
