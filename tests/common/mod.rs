//! Helpers shared by the integration tests.
#![allow(dead_code)]

use glam::DVec3;
use wetdem::cpu::{Engine, Params, Particles};
use wetdem::drum::Drum;
use wetdem::physics::Viscous;
use wetdem::scene::{Liquid, Material};

pub const DENSITY: f64 = 3500.0;

/// Table 1 laws at the 1 mm scale, no gravity, explicit viscous terms.
pub fn params(dt: f64) -> Params {
    Params::new(&Material::default(), &Liquid::default(), 1e-3, dt, Viscous::Explicit, DVec3::ZERO)
}

/// An engine on the given particles (density 3500, w = 0.09, skin 0.1 mm).
pub fn engine(p: Particles, prm: Params, drum: Option<Drum>) -> Engine {
    Engine::new(p, prm, drum, DENSITY, 0.09, 1e-4)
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
pub fn gpu_context() -> wetdem::gpu::GpuContext {
    wetdem::gpu::GpuContext::new(&wetdem::gpu::AdapterChoice { allow_software: true, ..Default::default() }, false)
        .unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"))
}
