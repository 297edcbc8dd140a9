//! A benchmark scene prepared once (poured, settled, wetted) and one variant run from it.

use super::*;
use crate::model::laws::Treatment;

/// A scene poured, settled and wetted: the common start of every variant.
pub struct Prepared {
    pub name: String,
    pub scene: Scene,
    pub p: Particles,
    pub drum: Option<Drum>,
    pub seed: Option<Vec<u32>>,
    pub d_min: f64,
    pub t_col: f64,
    /// the scene's time step and viscous treatment as its run would use them
    pub dt: f64,
    pub treatment: Treatment,
    pub prepare_seconds: f64,
    /// m/s, the impact speed of the stability check (`run::impact_speed`)
    pub impact_speed: f64,
}

/// Pour, settle and wet a scene on the CPU engine, then hand its state over (the drum
/// keeps turning from where it was).
pub fn prepare(path: &Path, threads: usize) -> Result<Prepared, RunError> {
    prepare_overridden(path, &[], threads)
}

/// `prepare` with `--set`-style overrides of the scene's keys.
pub fn prepare_overridden(path: &Path, sets: &[String], threads: usize) -> Result<Prepared, RunError> {
    let (scene, src) = load_scene_or_preset(path, sets)?;
    let t = Instant::now();
    let mut st = setup(&scene, &src)?;
    st.engine.set_threads(threads);
    let mut seed = None;
    if let Some(plan) = st.bed.clone() {
        st.engine
            .run(plan.settle_steps)
            .map_err(|i| RunError::Unstable(format!("error: settling {}: {i}", src.name)))?;
        seed = wet_bed(&mut st.engine, &plan).map(|s| s.0);
    }
    let e = &st.engine;
    let impact_speed = crate::experiment::run::impact_speed(&scene, &src, &e.p, e.drum.as_ref())?;
    let mut drum = e.drum.clone();
    if let Some(d) = &mut drum {
        d.phase0 = d.phase(e.time);
    }
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
    Ok(Prepared {
        name,
        p: e.p.clone(),
        drum,
        seed,
        d_min: st.d_min,
        t_col: 0.0,
        dt: st.dt,
        treatment: Treatment { viscous: e.params.viscous, sweeps: e.params.damping_sweeps },
        scene,
        prepare_seconds: t.elapsed().as_secs_f64(),
        impact_speed,
    }
    .with_collision_time())
}

impl Prepared {
    /// Set `t_col`, the collision time of the smallest pair (docs/model.md 6).
    fn with_collision_time(mut self) -> Prepared {
        self.t_col = self.margins(1.0, self.treatment.viscous).collision_time;
        self
    }

    /// A CPU engine at the variant's numerics, in the prepared state (time 0).
    pub fn engine(&self, v: &Variant, threads: usize) -> CpuEngine {
        let dt = self.t_col / v.steps_per_collision as f64;
        self.engine_at(dt, v.viscous, v.skin, v.reorder_steps, v.nudge, threads)
    }

    /// A CPU engine in the prepared state (time 0) at `dt` (s), skin in `d_min`, with
    /// positions nudged by 1e-9 `d_min` from `nudge`'s seed when given; under the split
    /// treatment with the scene's damping sweeps.
    pub fn engine_at(
        &self,
        dt: f64,
        viscous: Viscous,
        skin: f64,
        reorder_steps: u64,
        nudge: Option<u64>,
        threads: usize,
    ) -> CpuEngine {
        let s = &self.scene;
        let mut params = LawParams::new(&s.material, &s.liquid, self.d_min, dt, viscous, DVec3::from_array(s.gravity));
        if viscous == Viscous::Split {
            params.damping_sweeps = self.treatment.sweeps;
        }
        let mut p = self.p.clone();
        if let Some(seed) = nudge {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            for x in &mut p.pos {
                *x += (DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0 - DVec3::ONE) * (1e-9 * self.d_min);
            }
        }
        let config = EngineConfig {
            density: s.material.density,
            liquid_content: s.liquid.liquid_content,
            skin: skin * self.d_min,
            threads,
            reorder_steps,
        };
        let mut e = CpuEngine::new(p, params, self.drum.clone(), &config);
        if self.seed.is_some() {
            // The prepared state is the wetted bed: its bridges again (the same rule on
            // the same positions gives the same set).
            e.bond_wetted();
        }
        e
    }

    /// docs/model.md 6's margins of this bed at `dt` (all particles counted wet when any is,
    /// as the start-up check does for a bed that will be wetted).
    pub fn margins(&self, dt: f64, viscous: Viscous) -> stability::Margins {
        let all_wet = vec![true; self.p.len()];
        let wet = if self.p.wet.iter().any(|&w| w) { &all_wet } else { &self.p.wet };
        let s = &self.scene;
        let (radius, has_drum) = (&self.p.radius, self.drum.is_some());
        let v = self.impact_speed;
        let input = StabilityInput::new(&s.material, &s.liquid, radius, wet, self.d_min, has_drum, viscous, v);
        stability::margins(&input, dt)
    }

    /// Whether docs/model.md 6's start-up check would refuse the variant's dt, and why.
    fn refusal(&self, v: &Variant) -> Option<String> {
        let margins = self.margins(self.t_col / v.steps_per_collision as f64, v.viscous);
        stability::refusal(&margins, v.viscous)
    }
}

/// Kinetic + rotational and gravitational energy (J) of the particle states.
pub(super) fn energies(e: &CpuEngine) -> (f64, f64) {
    let en = e.energy_without_springs();
    (en.kinetic + en.rotational, en.gravitational)
}

/// Run one variant over the horizon. `ctx` is taken for GPU variants and given back.
pub fn run_variant(
    pr: &Prepared,
    v: &Variant,
    h: Horizon,
    threads: usize,
    ctx: &mut Option<GpuContext>,
) -> Result<Outcome, String> {
    let mut e = pr.engine(v, threads);
    let n = e.len();
    let mut out = Outcome { particles: n, refused: pr.refusal(v), ..Default::default() };
    let gpu_ctx = match v.backend {
        Backend::CpuF64 => None,
        Backend::GpuF32 | Backend::GpuMixed | Backend::GpuF64 => Some(ctx.take().ok_or("no GPU adapter")?),
    };
    let opt = GpuOptions {
        slots: v.slots,
        workgroup: v.workgroup,
        precision: v.backend.precision().unwrap_or_default(),
        ..Default::default()
    };
    let mut tracker = pr.seed.as_ref().map(|s| GranuleTracker::new(n, s));
    let wet = e.wet_by_id();
    let mut sim = Simulation::new(&mut e, gpu_ctx, opt).map_err(|e| e.to_string())?;
    let spc = v.steps_per_collision;
    let mut done_tc = 0;
    let (k0, g0) = energies(sim.cpu);
    out.kinetic.push(k0);
    out.mech.0 = k0 + g0;
    while done_tc < h.long {
        // To the next sample (and the short horizon on the way).
        let next = if done_tc < h.short { h.short.min(h.every) } else { (done_tc / h.every + 1) * h.every };
        let next = next.min(h.long);
        let t = Instant::now();
        let r = sim.run((next - done_tc) * spc);
        out.wall_seconds += t.elapsed().as_secs_f64();
        match r {
            Err(Stop::Unstable(i)) => {
                out.unstable = Some(i.to_string());
                break;
            }
            Err(Stop::Capacity(m)) => {
                out.capacity = Some(m);
                break;
            }
            Ok(()) => {}
        }
        out.steps += (next - done_tc) * spc;
        done_tc = next;
        sim.sync();
        if done_tc == h.short {
            let idx = sim.cpu.index_of_id();
            out.pos_short = idx.iter().map(|&i| sim.cpu.p.pos[i]).collect();
        }
        if done_tc % h.every == 0 || done_tc == h.long {
            let (k, g) = energies(sim.cpu);
            out.kinetic.push(k);
            out.mech.1 = k + g;
            let bonds = sim.bonds();
            out.bonds = bonds.len();
            if let Some(t) = &mut tracker {
                out.n_g = Some(t.sample(&label_components(n, &bonds), &wet, bonds.len()).n_g);
            }
        }
    }
    out.builds = sim.builds();
    if let Some(c) = sim.into_context() {
        *ctx = Some(c);
    }
    Ok(out)
}
