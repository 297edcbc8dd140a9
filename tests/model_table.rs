//! docs/model.md section 6's table: the rebound/approach ratio of a head-on 0.01 m/s collision
//! of two 10 um Table 1 spheres (overdamped, zeta = 2.6: the exact answer is 0) for the
//! explicit, exponential and split treatments at several steps per collision.
mod common;

use common::*;
use wetdem::model::laws::{self, Viscous};

fn rebound(steps_per_collision: f64, viscous: Viscous) -> f64 {
    let r = 5e-6;
    let m = laws::sphere_mass(DENSITY, r);
    let tcol = laws::collision_time(0.5 * m, 100.0);
    let mut prm = params(tcol / steps_per_collision);
    prm.viscous = viscous;
    prm.viscosity = 0.0;
    let mut e = wetdem::engine::cpu::CpuEngine::new(
        pair(r, 0.0, 0.005, false),
        prm,
        None,
        &wetdem::engine::EngineConfig::new(DENSITY, 0.09, 1e-6),
    );
    e.run(2000).unwrap();
    (e.p.vel[1].x - e.p.vel[0].x) / 0.01 // > 0: separating
}

/// The split treatment's row: the overdamped pair sticks at every step count, as the
/// exact answer (each step's update takes `1 - exp(-c dt/m_eff)` of the approach, and the
/// springs' push never outlasts the damping: measured 0.0000 from 3 steps on).
#[test]
fn the_split_treatment_sticks_at_every_step_count() {
    for spc in [3.0, 5.0, 8.0, 10.0, 20.0] {
        let r = rebound(spc, Viscous::Split);
        println!("{spc} steps per collision: split {r:.4}");
        assert!(r.max(0.0) < 0.005, "split at {spc}: {r}");
    }
}

#[test]
fn explicit_and_exponential_dashpots_match_model_md() {
    let table = [(3.0, 5.57, 1.09), (5.0, 2.68, 0.0), (8.0, 1.21, 0.0), (10.0, 0.0, 0.0), (20.0, 0.0, 0.0)];
    for (spc, explicit, exponential) in table {
        let (a, b) = (rebound(spc, Viscous::Explicit), rebound(spc, Viscous::Exponential));
        println!("{spc} steps per collision: explicit {a:.3}, exponential {b:.3}");
        // docs/model.md quotes two decimals.
        assert!((a.max(0.0) - explicit).abs() < 0.01, "explicit at {spc}: {a} vs {explicit}");
        assert!((b.max(0.0) - exponential).abs() < 0.01, "exponential at {spc}: {b} vs {exponential}");
    }
}
