//! What a run will cost before it starts (`wetdem check`, `wetdem study --list`): its
//! steps, the wall time at the rates BENCHMARKS.md measured on the project's 2-core
//! machine, and the memory of the CPU engine, from the scene alone (no pour): a bed the
//! machine cannot hold is refused before minutes of pouring.

use super::setup::{drum_and_bed, time_plan, time_step, BedPlan};
use crate::engine::cpu::Particles;
use crate::experiment::bed;
use crate::experiment::scene::{Scene, SceneError, Source};
use crate::model::laws::{Treatment, Viscous};
use glam::DVec3;

/// ns a particle-step of the CPU engine on one thread (BENCHMARKS.md, "The rates a run's
/// estimate uses", 2026-12-19, the 2-core AMD EPYC machine, the slower of two rounds): a
/// dry bed (the dry 5000 drum, 67-78 ns), a wet one under a force-pass treatment
/// (paper-mm 91-111 ns, the 10 um drum 74: the slower taken), and what each sweep of the
/// split update adds (20-25 ns at 10 um: the larger taken; so the paper's 10 um scene in
/// two sweeps is estimated at 161 ns against the 120-125 measured, on the safe side).
pub const NS_DRY: f64 = 78.0;
pub const NS_WET: f64 = 111.0;
pub const NS_SWEEP: f64 = 25.0;
/// The date of those rates, said beside every estimate.
pub const RATES_OF: &str = "2026-12-19";
/// Two threads' speed-up over one (1.6-2.1 measured; BENCHMARKS.md).
pub const TWO_THREADS: f64 = 1.8;

/// The CPU engine's bytes a particle: its arrays (positions, velocities, forces, masses,
/// wall springs, the damping scratch: about 600 B) and, a listed pair at 222 B (the pair's
/// indices, its history slot, flag, output and the spare slot of the next build), the
/// pairs within reach of a dense bed (about 10 a particle in the half list at the default
/// skin): measured 0.43 KB a particle for a freshly poured dry bed (loose, few pairs).
pub const BYTES_PER_PARTICLE: u64 = 600 + 222 * 10;

/// A run's cost before it starts.
#[derive(Debug, Clone)]
pub struct Estimate {
    pub particles: usize,
    pub settle_steps: u64,
    pub steps: u64,
    pub treatment: Treatment,
    pub ns_per_particle_step: f64,
    /// s on one thread and on two
    pub seconds: (f64, f64),
    pub bytes: u64,
}

impl Estimate {
    /// The report's line: steps, expected wall time, memory.
    pub fn line(&self) -> String {
        format!(
            "expected: {} particles x {} steps ({} settling) at {:.0} ns a particle-step = {} on 1 thread, {} on 2 \
             (the rates of BENCHMARKS.md's 2-core machine, {RATES_OF}, for the {} treatment; a run prints its own); \
             memory about {} for the CPU engine",
            self.particles,
            self.steps + self.settle_steps,
            self.settle_steps,
            self.ns_per_particle_step,
            duration(self.seconds.0),
            duration(self.seconds.1),
            self.treatment.name(),
            bytes(self.bytes)
        )
    }
}

/// A duration as a person reads it.
pub fn duration(s: f64) -> String {
    match s {
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7200.0 => format!("{:.0} min", s / 60.0),
        s if s < 2.0 * 86400.0 => format!("{:.1} h", s / 3600.0),
        s => format!("{:.1} days", s / 86400.0),
    }
}

fn bytes(b: u64) -> String {
    match b {
        b if b < 1 << 30 => format!("{} MiB", (b >> 20).max(1)),
        b => format!("{:.1} GiB", b as f64 / (1u64 << 30) as f64),
    }
}

/// The particles of a scene without pouring: the bed's and cluster's counts, and two
/// spheres of each of their size classes (wet where the bed will be wetted) for the
/// stability margins, which read the radii and wet flags only.
fn stand_ins(s: &Scene, plan: Option<&BedPlan>) -> (usize, Particles) {
    let mut p = Particles::default();
    let mut n = 0;
    let mut add = |dia: &[f64], wet: bool| {
        for &d in dia {
            for _ in 0..2 {
                p.push(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO, 0.5 * d, wet);
            }
        }
    };
    if let Some(b) = plan {
        n += b.class_counts.iter().sum::<usize>();
        add(&b.class_diameters, false);
    }
    if let Some(c) = &s.cluster {
        n += c.count;
        add(&bed::class_diameters(c.d_min, c.size_ratio, c.classes), c.wet_fraction > 0.0);
    }
    for q in &s.particles {
        p.push(DVec3::from_array(q.pos), DVec3::from_array(q.vel), DVec3::from_array(q.omega), q.radius, q.wet);
        n += 1;
    }
    (n, p)
}

/// The scene's run cost (no pour; the errors are `setup`'s, but for the pour's own).
pub fn estimate(s: &Scene, src: &Source) -> Result<Estimate, SceneError> {
    let g = DVec3::from_array(s.gravity);
    let (drum, mut plan) = drum_and_bed(s, src, g)?;
    let (particles, stand) = stand_ins(s, plan.as_ref());
    let d_min = 2.0 * stand.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    let (dt, treatment, _) = time_step(s, src, &stand, d_min, drum.as_ref(), plan.as_ref())?;
    let (steps, _, _) = time_plan(s, src, dt, drum.as_ref(), plan.as_mut())?;
    let settle_steps = plan.as_ref().map_or(0, |b| b.settle_steps);
    let wet = stand.wet.iter().any(|&w| w) || plan.as_ref().is_some_and(|b| b.granule + b.free_wet >= 2);
    let sweeps = if treatment.viscous == Viscous::Split { treatment.sweeps as f64 } else { 0.0 };
    let ns = if wet { NS_WET } else { NS_DRY } + NS_SWEEP * sweeps;
    let one = ns * 1e-9 * particles as f64 * (steps + settle_steps) as f64;
    Ok(Estimate {
        particles,
        settle_steps,
        steps,
        treatment,
        ns_per_particle_step: ns,
        seconds: (one, one / TWO_THREADS),
        bytes: BYTES_PER_PARTICLE * particles as u64,
    })
}

/// Bytes of memory this machine has free for a run (`MemAvailable`), if it says.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    line.split_whitespace().nth(1)?.parse::<u64>().ok().map(|kb| kb * 1024)
}

/// Refuse (the scene's error, exit 2) a bed of `particles` whose CPU engine cannot fit
/// this machine's free memory, before it is poured; naming the figure and what would fit.
pub fn check_memory(src: &Source, key: &str, particles: usize) -> Result<(), SceneError> {
    let Some(free) = available_memory() else { return Ok(()) };
    let need = BYTES_PER_PARTICLE * particles as u64;
    if need <= free {
        return Ok(());
    }
    Err(src.error(
        key,
        format!(
            "{particles} particles need about {} for the CPU engine ({:.1} KB a particle), more than the {} this machine has free: at most about {} particles fit",
            bytes(need),
            BYTES_PER_PARTICLE as f64 / 1000.0,
            bytes(free),
            free / BYTES_PER_PARTICLE
        ),
    ))
}
