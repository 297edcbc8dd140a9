//! Helpers shared by the integration tests.
#![allow(dead_code)]

use glam::DVec3;
use wetdem::engine::cpu::{CpuEngine, Particles};
use wetdem::experiment::scene::{Liquid, Material};
use wetdem::model::drum::Drum;
use wetdem::model::laws::LawParams;
use wetdem::model::laws::Viscous;

pub const DENSITY: f64 = 3500.0;

/// Table 1 laws at the 1 mm scale, no gravity, explicit viscous terms.
pub fn params(dt: f64) -> LawParams {
    LawParams::new(&Material::default(), &Liquid::default(), 1e-3, dt, Viscous::Explicit, DVec3::ZERO)
}

/// An engine on the given particles (density 3500, w = 0.09, skin 0.1 mm).
pub fn engine(p: Particles, prm: LawParams, drum: Option<Drum>) -> CpuEngine {
    CpuEngine::new(p, prm, drum, &wetdem::engine::EngineConfig::new(DENSITY, 0.09, 1e-4))
}

/// A pair on the x axis, centres `gap + 2R` apart, each moving at `v` along x
/// (positive = approaching).
pub fn pair(radius: f64, gap: f64, v: f64, wet: bool) -> Particles {
    let mut p = Particles::default();
    let h = radius + 0.5 * gap;
    p.push(DVec3::new(-h, 0.0, 0.0), DVec3::new(v, 0.0, 0.0), DVec3::ZERO, radius, wet);
    p.push(DVec3::new(h, 0.0, 0.0), DVec3::new(-v, 0.0, 0.0), DVec3::ZERO, radius, wet);
    p
}

/// A deterministic generator for test configurations (splitmix64).
pub struct Rng(pub u64);
impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next_f64()
    }
    pub fn vec(&mut self, a: f64) -> DVec3 {
        DVec3::new(self.range(-a, a), self.range(-a, a), self.range(-a, a))
    }
}

/// A loose random cluster of `n` spheres (radii in [r, ratio r]) without overlaps in a
/// ball, every `wet_every`-th wet, velocities towards the centre plus noise.
pub fn cluster(n: usize, r: f64, ratio: f64, wet_every: usize, seed: u64) -> Particles {
    let ball = r * ratio * (n as f64).cbrt() * 2.2;
    fill(n, r, ratio, wet_every, seed, 0.01, |rng| {
        let c = rng.vec(ball);
        (c.length() <= ball).then_some(c)
    })
}

/// `n` spheres without overlap inside a drum (clear of its walls), random velocities
/// of about `speed`.
pub fn in_drum(drum: &Drum, n: usize, r: f64, ratio: f64, wet_every: usize, seed: u64, speed: f64) -> Particles {
    let rmax = r * ratio;
    let (rc, h) = (drum.apothem - rmax, 0.5 * drum.length - rmax);
    fill(n, r, ratio, wet_every, seed, speed, |rng| {
        let c = DVec3::new(rng.range(-rc, rc), rng.range(-h, h), rng.range(-rc, rc));
        (c.x * c.x + c.z * c.z <= rc * rc).then_some(c)
    })
}

fn fill(
    n: usize,
    r: f64,
    ratio: f64,
    wet_every: usize,
    seed: u64,
    speed: f64,
    mut place: impl FnMut(&mut Rng) -> Option<DVec3>,
) -> Particles {
    let mut rng = Rng(seed);
    let mut p = Particles::default();
    let mut tries = 0;
    while p.len() < n {
        tries += 1;
        assert!(tries < 1_000_000, "cannot place {n} particles");
        let Some(c) = place(&mut rng) else { continue };
        let rad = r * rng.range(1.0, ratio);
        if p.pos.iter().zip(&p.radius).any(|(q, rq)| (*q - c).length() < rq + rad) {
            continue;
        }
        let v = -5.0 * speed * c / (c.length() + r) + rng.vec(speed);
        let wet = wet_every > 0 && p.len() % wet_every == 0;
        p.push(c, v, rng.vec(10.0), rad, wet);
    }
    p
}

/// A GPU device on any adapter (lavapipe in CI); without one the test fails saying how
/// to install one.
pub fn gpu_context() -> wetdem::engine::gpu::GpuContext {
    wetdem::engine::gpu::GpuContext::new(
        &wetdem::engine::gpu::AdapterChoice { allow_software: true, ..Default::default() },
        false,
    )
    .unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}

/// `gpu_context` with SHADER_F64 (lavapipe has it), for the f64 kernels.
pub fn gpu_context_f64() -> wetdem::engine::gpu::GpuContext {
    wetdem::engine::gpu::GpuContext::new(
        &wetdem::engine::gpu::AdapterChoice { allow_software: true, ..Default::default() },
        true,
    )
    .unwrap_or_else(|e| panic!("the f64 GPU tests need an adapter with SHADER_F64 (lavapipe has it): {e}"))
}

// ---- Closed-form scenarios, shared by the CPU tests and their GPU twins ----

/// Radius of the spheres of the closed-form scenarios (m).
pub const R: f64 = 5e-4;

/// Head-on approach at 0.01 m/s each of two dry spheres with damping ratio `zeta`, at
/// 1000 steps per collision. Returns the engine, the steps to run until well after the
/// separation, and the closed-form restitution.
pub fn head_on(zeta: f64, viscous: Viscous) -> (CpuEngine, u64, f64) {
    head_on_at(R, 0.0, zeta, viscous)
}

pub const HEAD_ON_SPEED: f64 = 0.01;

/// `head_on` at any scale: spheres of `radius` starting 2e-4 radius apart, the pair
/// centred at `at` on the x axis (a position as large as a drum's radius makes a step's
/// displacement a few ulps of it in f32).
pub fn head_on_at(radius: f64, at: f64, zeta: f64, viscous: Viscous) -> (CpuEngine, u64, f64) {
    let meff = 0.5 * wetdem::model::laws::sphere_mass(DENSITY, radius);
    let kn = 100.0;
    let dt = wetdem::model::laws::collision_time(meff, kn) / 1000.0;
    let mut prm = params(dt);
    prm.gamma_n = 2.0 * zeta * (meff * kn).sqrt();
    prm.friction = 0.0;
    prm.viscous = viscous;
    let gap = 2e-4 * radius;
    let mut p = pair(radius, gap, HEAD_ON_SPEED, false);
    for x in &mut p.pos {
        x.x += at;
    }
    let steps = (gap / (2.0 * HEAD_ON_SPEED) / dt) as u64 + 3000;
    (engine(p, prm, None), steps, wetdem::model::laws::restitution(zeta))
}

/// A sphere of `radius` resting on facet 0 of a drum at rest of `diameter`, gravity along
/// the facet's outward normal `o`, dashpots at damping ratio 0.5, 50 steps a collision;
/// placed just touching the facet, at rest. Returns the engine, `o` and the overlap
/// under its weight, `m g / kn`, which the damped spring settles at.
pub fn resting_sphere(radius: f64, diameter: f64) -> (CpuEngine, DVec3, f64) {
    let drum = Drum::new(diameter, 0.5 * diameter, 48, 0.0);
    let a = 0.5 * drum.facet_angle;
    let o = DVec3::new(a.cos(), 0.0, -a.sin());
    let m = wetdem::model::laws::sphere_mass(DENSITY, radius);
    let mut prm = params(wetdem::model::laws::collision_time(m, 100.0) / 50.0);
    prm.gravity = 9.81 * o;
    prm.gamma_n = 0.5 * 2.0 * (m * prm.kn).sqrt();
    prm.viscous = Viscous::Exponential;
    let mut p = Particles::default();
    p.push(o * (drum.apothem - radius), DVec3::ZERO, DVec3::ZERO, radius, false);
    let overlap = m * 9.81 / prm.kn;
    (engine(p, prm, Some(drum)), o, overlap)
}

/// Rebound over approach speed of a `head_on` pair.
pub fn rebound(e: &CpuEngine) -> f64 {
    (e.p.vel[1].x - e.p.vel[0].x) / (2.0 * HEAD_ON_SPEED)
}

/// A wet pair at contact (so bonded at t = 0) pulled apart at 0.3 m/s each, without
/// damping or lubrication, dt = 1.5e-7 s. Returns the engine, the bond's work from contact
/// to rupture (the integral of paper eq. 5) and d_rupt(V_b), V_b = L_i + L_j.
pub fn bond_pull() -> (CpuEngine, f64, f64) {
    let mut prm = params(1.5e-7);
    prm.gamma_n = 0.0;
    prm.viscosity = 0.0;
    let vb = 2.0 * 0.09 * wetdem::model::laws::sphere_volume(R);
    let d_rupt = wetdem::model::laws::rupture_distance(prm.theta, vb);
    let pr = wetdem::model::laws::pair_radii(R, R);
    let lambda = wetdem::model::laws::capillary_lambda(prm.lambda_c, pr.ratio, vb, pr.rh);
    let work = wetdem::model::laws::capillary_work(prm.kappa, pr.rg, lambda, d_rupt);
    (engine(pair(R, 0.0, -0.3, true), prm, None), work, d_rupt)
}

/// A wet pair at contact separating at 0.05 m/s each with lubrication only (surface
/// tension 0, `viscous` treatment). Returns the engine, the initial separation speed and the
/// closed-form slowdown `(C/m_eff) ln((d_rupt + delta0)/delta0)`, `C = 3/2 pi Rg^2 eta`.
pub fn lubricated_pair(dt: f64, viscous: Viscous) -> (CpuEngine, f64, f64) {
    let mut prm = params(dt);
    prm.kappa = 0.0;
    prm.gamma_n = 0.0;
    prm.viscous = viscous;
    let v = 0.05;
    let meff = 0.5 * wetdem::model::laws::sphere_mass(DENSITY, R);
    let c = 1.5 * std::f64::consts::PI * R * R * prm.viscosity;
    let d_rupt = wetdem::model::laws::rupture_distance(prm.theta, 2.0 * 0.09 * wetdem::model::laws::sphere_volume(R));
    let slowdown = c / meff * ((d_rupt + prm.delta0) / prm.delta0).ln();
    (engine(pair(R, 0.0, -v, true), prm.clone(), None), 2.0 * v, slowdown)
}

/// A sphere sliding without spin at 0.1 m/s along y on facet 0 of a drum at rest, gravity
/// along the facet's outward normal `o`, damped tangential spring (so it settles after the
/// slip: the 5/7 result does not depend on it). Returns the engine, the steps for 30 ms
/// (the slip lasts 9.7 ms), v0 and `o`.
pub fn sliding_sphere() -> (CpuEngine, u64, f64, DVec3) {
    let drum = Drum::new(0.1, 0.2, 4, 0.0);
    let a = 0.5 * drum.facet_angle;
    let o = DVec3::new(a.cos(), 0.0, -a.sin());
    let m = wetdem::model::laws::sphere_mass(DENSITY, R);
    let mut prm = params(wetdem::model::laws::collision_time(m, 100.0) / 50.0);
    prm.gravity = 9.81 * o;
    prm.friction = 0.3;
    prm.gamma_t = 0.5 * 2.0 * (2.0 / 7.0 * m * prm.kt).sqrt();
    prm.gamma_n = 0.3 * 2.0 * (m * prm.kn).sqrt();
    let v0 = 0.1;
    let mut p = Particles::default();
    p.push(o * (drum.apothem - R + m * 9.81 / prm.kn), DVec3::new(0.0, v0, 0.0), DVec3::ZERO, R, false);
    let steps = (0.03 / prm.dt) as u64;
    (engine(p, prm, Some(drum)), steps, v0, o)
}

/// 60 wet and dry spheres converging on each other, no walls, no gravity, exponential
/// dashpots at 30 steps per collision.
pub fn colliding_cluster() -> CpuEngine {
    let p = cluster(60, R, 2.0, 2, 11);
    let mut prm =
        params(wetdem::model::laws::collision_time(0.5 * wetdem::model::laws::sphere_mass(DENSITY, R), 100.0) / 30.0);
    prm.viscous = Viscous::Exponential;
    engine(p, prm, None)
}

/// Total momentum error relative to `sum m |v|` at the start.
pub fn momentum_scale(e: &CpuEngine) -> f64 {
    e.p.vel.iter().zip(&e.mass).map(|(v, m)| m * v.length()).sum()
}

/// A small wet drum of 1 mm spheres, turning, run on the CPU until it is a dense flowing
/// bed with bonds; returns the engine at that state.
pub fn wet_drum(n: usize) -> CpuEngine {
    wet_drum_with(n, 15.0, 3000, 4e-3)
}

/// `wet_drum` turning at `omega` (rad/s), run `settle` steps, with dashpots `gamma`.
pub fn wet_drum_with(n: usize, omega: f64, settle: u64, gamma: f64) -> CpuEngine {
    wet_drum_treated(n, omega, settle, gamma, Viscous::Exponential)
}

/// `wet_drum_with` under the `viscous` treatment.
pub fn wet_drum_treated(n: usize, omega: f64, settle: u64, gamma: f64, viscous: Viscous) -> CpuEngine {
    let drum = Drum::new(0.016, 0.008, 48, omega);
    let p = in_drum(&drum, n, 5e-4, 1.5, 3, 9, 0.05);
    let mut prm = params(1.5e-5);
    prm.gravity = DVec3::new(0.0, 0.0, -9.81);
    prm.viscous = viscous;
    prm.gamma_n = gamma;
    prm.gamma_t = gamma;
    let mut e = engine(p, prm, Some(drum));
    e.run(settle).unwrap();
    e
}

// ---- The contact models' closed forms (tests/contact_models.rs and their GPU twins) ----

/// Young's modulus, Poisson ratio of the Hertz scenarios: a soft solid (E* = 5.5e6 Pa), so
/// that a 1 mm sphere's contact lasts 1e-4 s at centimetres a second.
pub const YOUNG: f64 = 1e7;
pub const POISSON: f64 = 0.3;

/// Hertz-Mindlin laws of restitution `e` (and, with `mu_r`, the epsd rolling law) at `dt`,
/// no gravity, explicit damping: `LawParams::new` of such a material.
pub fn hertz_params(dt: f64, e: f64, mu_r: Option<f64>) -> LawParams {
    use wetdem::model::laws::{NormalModel, RollingModel, TangentialModel};
    let m = Material {
        normal: NormalModel::Hertz,
        tangential: TangentialModel::Mindlin,
        youngs_modulus: Some(YOUNG),
        poisson_ratio: Some(POISSON),
        restitution: Some(e),
        rolling: if mu_r.is_some() { RollingModel::Epsd } else { RollingModel::None },
        rolling_friction: mu_r,
        ..Material::default()
    };
    LawParams::new(&m, &Liquid::default(), 1e-3, dt, Viscous::Explicit, DVec3::ZERO)
}

/// Two spheres of radius R meeting head-on at `v` each under the Hertz law of restitution
/// `e`, at 2000 steps per (undamped) contact time. Returns the engine, the steps to well
/// after the separation, and the undamped contact time and peak overlap in closed form.
pub fn hertz_head_on(v: f64, e: f64) -> (CpuEngine, u64, f64, f64) {
    hertz_head_on_at(v, e, None)
}

/// `hertz_head_on` with the time step `dt` (None: 2000 steps a contact).
pub fn hertz_head_on_at(v: f64, e: f64, dt: Option<f64>) -> (CpuEngine, u64, f64, f64) {
    use wetdem::model::laws;
    let m = laws::sphere_mass(DENSITY, R);
    let probe = hertz_params(1.0, e, None);
    let (meff, rstar) = (0.5 * m, 0.5 * R);
    let t_c = laws::normal::collision_time(&probe, meff, rstar, 2.0 * v);
    let peak = laws::normal::peak_overlap(&probe, meff, rstar, 2.0 * v);
    let mut prm = hertz_params(dt.unwrap_or(t_c / 2000.0), e, None);
    prm.friction = 0.0;
    let gap = 1e-3 * peak;
    let steps = ((gap / (2.0 * v) + 1.5 * t_c) / prm.dt) as u64;
    (engine(pair(R, gap, v, false), prm, None), steps, t_c, peak)
}

/// A sphere of radius R on facet 0 of a drum at rest (0.1 m across and 0.05 m long: a
/// facet 6.5 mm wide under it, a plane for its millimetres of travel along the axis),
/// gravity along the facet's outward normal `o`, Hertz-Mindlin of restitution `e` (epsd
/// rolling with `mu_r`), friction `mu`, resting at the Hertz overlap of its weight,
/// `(3 m g / (4 E* sqrt(R)))^(2/3)`, moving along y at `v` and spinning at `w` about
/// `o x y` (its contact point at `R o` then moves at `v + w R`: `w = -v/R` rolls it without
/// slip); dt a thousandth of the tangential period
/// `2 pi sqrt((2/7) m / (8 G* a))`. Returns the engine, `o`, the overlap and the period.
pub fn sphere_on_a_plane(e: f64, mu: f64, mu_r: Option<f64>, v: f64, w: f64) -> (CpuEngine, DVec3, f64, f64) {
    use wetdem::model::laws;
    let drum = Drum::new(0.1, 0.05, 48, 0.0);
    let a = 0.5 * drum.facet_angle;
    let o = DVec3::new(a.cos(), 0.0, -a.sin());
    let m = laws::sphere_mass(DENSITY, R);
    let probe = hertz_params(1.0, e, mu_r);
    let overlap = (3.0 * m * 9.81 / (4.0 * probe.e_star * R.sqrt())).powf(2.0 / 3.0);
    let kt = 8.0 * probe.g_star * (R * overlap).sqrt();
    let period = 2.0 * std::f64::consts::PI * (2.0 / 7.0 * m / kt).sqrt();
    let mut prm = hertz_params(period / 1000.0, e, mu_r);
    prm.gravity = 9.81 * o;
    prm.friction = mu;
    let mut p = Particles::default();
    let axis = o.cross(DVec3::Y);
    p.push(o * (drum.apothem - R + overlap), DVec3::new(0.0, v, 0.0), axis * w, R, false);
    (engine(p, prm, Some(drum)), o, overlap, period)
}

/// A wet pair at contact (bonded at t = 0) under Willett's bridge, pulled apart at 0.3 m/s
/// each without damping or lubrication, dt = 1.5e-7 s. Returns the engine, the bridge's
/// work from contact to rupture in closed form (`laws::willett_work`) and d_rupt.
pub fn willett_pull() -> (CpuEngine, f64, f64) {
    use wetdem::model::laws;
    let mut prm = params(1.5e-7);
    prm.gamma_n = 0.0;
    prm.viscosity = 0.0;
    prm.capillary = laws::CapillaryModel::Willett;
    let vb = 2.0 * 0.09 * laws::sphere_volume(R);
    let d_rupt = laws::rupture_distance(prm.theta, vb);
    let rh = laws::pair_radii(R, R).rh;
    let work = laws::willett_work(prm.kappa, rh, (vb / rh).sqrt(), d_rupt);
    (engine(pair(R, 0.0, -0.3, true), prm, None), work, d_rupt)
}

/// Steps a bonded pair being pulled apart until its bond breaks (at most 20 000 steps):
/// the gap it broke at and the kinetic energy lost by then.
pub fn pull_apart(e: &mut CpuEngine) -> (f64, f64) {
    let ke0 = e.energy().kinetic;
    for _ in 0..20_000 {
        e.step().unwrap();
        if e.bonds().is_empty() {
            let gap = (e.p.pos[1] - e.p.pos[0]).length() - e.p.radius[0] - e.p.radius[1];
            return (gap, ke0 - e.energy().kinetic);
        }
    }
    panic!("the bond must break");
}
