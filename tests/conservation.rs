//! Conservation laws and determinism of the CPU engine.
mod common;

use common::*;
use glam::DVec3;
use wetdem::engine::cpu::CpuEngine;
use wetdem::model::drum::Drum;
use wetdem::model::laws::{self, Viscous};

/// Newton's third law: every pair force is applied as an exact opposite pair, and
/// there is no external force without gravity and walls, so the total momentum of a
/// colliding wet and dry cluster is conserved up to the rounding of the sums:
/// relative 1e-13 of `sum m |v|` (f64 epsilon 2.2e-16 times ~100 terms).
#[test]
fn momentum_is_conserved_in_a_free_cluster() {
    let mut e = colliding_cluster();
    let (p0, scale) = (e.momentum(), momentum_scale(&e));
    let mut max_contacts = 0;
    for _ in 0..20 {
        e.run(500).unwrap();
        max_contacts = max_contacts.max(e.contacts());
        let err = (e.momentum() - p0).length() / scale;
        assert!(err < 1e-13, "momentum drift {err:e}");
    }
    assert!(max_contacts > 10, "the cluster must collide ({max_contacts} contacts)");
    assert!(!e.bonds().is_empty());
}

/// 80 wet spheres of a cluster, fast enough to form and break bonds on impact.
fn impact_cluster() -> CpuEngine {
    let mut p = cluster(80, 5e-4, 1.5, 1, 5);
    for v in &mut p.vel {
        *v *= 30.0;
    }
    let prm = params(laws::collision_time(0.5 * laws::sphere_mass(DENSITY, 5e-4), 100.0) / 30.0);
    engine(p, prm, None)
}

/// docs/model.md 4: bond liquid `L_i/n_i + L_j/n_j` summed over bonds, plus the films of
/// unbonded wet particles, is `sum L_i` at every step while bonds form and break.
/// Each V_b is two divisions and an add; the sum over ~100 terms: relative 1e-13.
#[test]
fn liquid_is_conserved_while_bonds_form_and_break() {
    let mut e = impact_cluster();
    let total = e.liquid_total();
    let (mut formed, mut broken) = (0, 0);
    let mut prev: std::collections::BTreeSet<(u32, u32)> = e.bonds().into_iter().collect();
    for _ in 0..4000 {
        e.step().unwrap();
        let now: std::collections::BTreeSet<(u32, u32)> = e.bonds().into_iter().collect();
        formed += now.difference(&prev).count();
        broken += prev.difference(&now).count();
        prev = now;
        let err = (e.liquid_held() - total).abs() / total;
        assert!(err < 1e-13, "liquid drift {err:e} at step {}", e.step);
    }
    println!("bonds formed {formed}, broken {broken}");
    assert!(formed > 20 && broken > 0, "formed {formed}, broken {broken}");
}

/// Between list builds the engine recounts the bonds of only the particles whose bonds
/// formed or broke in the step (`bond_recount`); the counts must stay those of a full
/// count. Runs of 25 steps (the first step of a run counts afresh, the other 24 do
/// not) through impacts that form and break bonds: after each run every particle's
/// count equals its bonds in `bonds()`, exactly (integers), and the liquid held (each
/// `V_b` from the counts' shares) stays `sum L_i` to the 1e-13 of the test above.
#[test]
fn bond_counts_kept_between_builds_equal_a_full_count() {
    let mut e = impact_cluster();
    e.set_skin(2e-3); // builds rare enough for runs without one
    let total = e.liquid_total();
    let mut changes = 0;
    let mut prev = e.bonds();
    for _ in 0..160 {
        let builds = e.list.builds;
        e.run(25).unwrap();
        let bonds = e.bonds();
        if bonds != prev && e.list.builds == builds {
            changes += 1; // bonds changed in a run without a build: only recounts kept them
        }
        prev = bonds;
        let idx = e.index_of_id();
        let mut want = vec![0u32; e.len()];
        for &(a, b) in &prev {
            want[idx[a as usize]] += 1;
            want[idx[b as usize]] += 1;
        }
        assert_eq!(e.nbonds, want, "bond counts at step {}", e.step);
        let err = (e.liquid_held() - total).abs() / total;
        assert!(err < 1e-13, "liquid drift {err:e} at step {}", e.step);
    }
    assert!(changes > 5, "only {changes} runs changed bonds between builds");
}

/// Without damping, friction or liquid, contacts are linear springs and velocity Verlet
/// is symplectic: total energy (kinetic + rotational + springs + gravity) shows no
/// drift over 1e5 steps, and its fluctuation is O(dt^2), so halving dt shrinks it about
/// 4x. The fluctuation is compared over the same short horizon (20 collision times, while
/// the two runs still follow the same trajectory; over long runs the gas is chaotic and
/// each dt meets different collisions).
#[test]
fn energy_has_no_drift_and_second_order_fluctuation() {
    let r = 5e-4;
    let tcol = laws::collision_time(0.5 * laws::sphere_mass(DENSITY, r), 100.0);
    let make = |dt: f64| {
        let drum = Drum::new(0.012, 0.006, 24, 0.0);
        let p = in_drum(&drum, 40, r, 1.3, 0, 3, 0.05);
        let mut prm = params(dt);
        prm.gamma_n = 0.0;
        prm.gamma_t = 0.0;
        prm.friction = 0.0;
        prm.gravity = DVec3::new(0.0, 0.0, -9.81);
        engine(p, prm, Some(drum))
    };
    // Energy scale: kinetic energy plus the weight over the drum's diameter.
    let e = make(1.0);
    let scale = e.energy().kinetic + e.mass.iter().sum::<f64>() * 9.81 * 0.012;
    let short = |dt: f64| -> f64 {
        let mut e = make(dt);
        let e0 = e.energy().total();
        let mut worst: f64 = 0.0;
        for _ in 0..(20.0 * tcol / dt) as u64 {
            e.step().unwrap();
            worst = worst.max((e.energy().total() - e0).abs());
        }
        worst / scale
    };
    let (f1, f2) = (short(tcol / 20.0), short(tcol / 40.0));
    let ratio = f1 / f2;
    println!("fluctuation over 20 t_col: dt = t_col/20 {f1:.3e}, t_col/40 {f2:.3e}, ratio {ratio:.2}");
    assert!((3.0..5.0).contains(&ratio), "fluctuation ratio {ratio}, expected about 4");
    // Long run: the energy's block means neither grow nor decay.
    let mut e = make(tcol / 20.0);
    let e0 = e.energy().total();
    let mut blocks = Vec::new();
    for _ in 0..20 {
        let mut mean = 0.0;
        for _ in 0..5000 {
            e.step().unwrap();
            mean += e.energy().total() / 5000.0;
        }
        blocks.push((mean - e0) / scale);
    }
    let contacts_seen = e.list.builds;
    let drift = blocks.last().unwrap() - blocks.first().unwrap();
    let max_dev = blocks.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    println!("1e5 steps: drift of block means {drift:.3e}, largest block deviation {max_dev:.3e} (list builds {contacts_seen})");
    // What is left is the integration error of contact onsets (the spring's derivative
    // jumps), a random walk that shrinks with dt: measured 1.2e-3 at t_col/20, 1.6e-4 at
    // t_col/40, 5.6e-5 at t_col/80 (each over 1e5 steps).
    assert!(drift.abs() < 2e-3 && max_dev < 2e-3, "energy drift {drift:e}, deviation {max_dev:e}");
}

/// 800 particles (radii 0.4-0.8 mm, every third wet) in a turning drum, on `threads`.
fn polydisperse_wet_drum(threads: usize, viscous: Viscous) -> CpuEngine {
    let drum = Drum::new(0.016, 0.008, 48, 15.0);
    let p = in_drum(&drum, 800, 4e-4, 2.0, 3, 9, 0.05);
    let mut prm = params(1.5e-5);
    prm.gravity = DVec3::new(0.0, 0.0, -9.81);
    prm.viscous = viscous;
    let mut e = engine(p, prm, Some(drum));
    e.set_threads(threads);
    e
}

/// Same scene, 1, 2 and 3 threads, with particles re-sorted in space as they move:
/// bit-identical states (each slot and each particle is written by exactly one thread,
/// and every sum has a fixed order whatever the partition), under the exponential
/// treatment and the split one (whose damping update reads every impulse from the same
/// velocities and sums each particle's in slot order).
#[test]
fn thread_count_does_not_change_a_bit() {
    for viscous in [Viscous::Exponential, Viscous::Split] {
        thread_count_keeps_the_bits(viscous);
    }
}

fn thread_count_keeps_the_bits(viscous: Viscous) {
    let run = |threads: usize| {
        let mut e = polydisperse_wet_drum(threads, viscous);
        e.set_reorder_steps(50);
        e.run(1500).unwrap();
        let idx = e.index_of_id();
        let by_id = |v: &Vec<DVec3>| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        assert!(e.list.builds > 4, "the run must rebuild and re-sort");
        assert_eq!(e.lost_history, 0);
        (by_id(&e.p.pos), by_id(&e.p.vel), by_id(&e.p.omega), e.bonds(), e.config().threads)
    };
    let a = run(1);
    for t in [2, 3] {
        let b = run(t);
        assert_eq!(b.4, t, "the team must really have {t} threads");
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        assert_eq!(a.2, b.2);
        assert_eq!(a.3, b.3);
    }
}

/// The split update keeps each damped pair's decays from step to step while its split
/// mass, coefficient and contact are unchanged (`Decay`), and each call of `run` starts
/// with none kept: the drum stepped 1500 steps in one call and in 1500 calls of one step
/// (every decay computed afresh each step) must end in the same bits, which a key that
/// missed something a decay depends on would break. Two sweeps, so that the sweep's dt is
/// not the step's.
#[test]
fn the_kept_decays_change_no_bits() {
    let run = |calls: u64| {
        let mut e = polydisperse_wet_drum(1, Viscous::Split);
        e.params.damping_sweeps = 2;
        for _ in 0..calls {
            e.run(1500 / calls).unwrap();
        }
        let idx = e.index_of_id();
        let by_id = |v: &Vec<DVec3>| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        (by_id(&e.p.pos), by_id(&e.p.vel), by_id(&e.p.omega), e.bonds())
    };
    let (a, b) = (run(1), run(1500));
    assert!(!a.3.is_empty(), "the bed must have bonds");
    // (`==`, not `assert_eq!`: 800 vectors each side would bury the message.)
    assert!(a.0 == b.0, "positions differ: a kept decay is stale");
    assert!(a.1 == b.1 && a.2 == b.2, "velocities or spins differ");
    assert!(a.3 == b.3, "bonds differ");
}

/// The gather reads the pairs' reverse sides either from the slots the law ran for or
/// from every reverse slot (those left out hold +0): the same bits, 1 and 2 threads,
/// while bonds form and break and the particles are re-sorted; the split treatment's
/// damping gather and its counts of damped pairs read them the same two ways.
#[test]
fn the_two_gathers_give_the_same_bits() {
    for viscous in [Viscous::Exponential, Viscous::Split] {
        the_gathers_agree(viscous);
    }
}

fn the_gathers_agree(viscous: Viscous) {
    let run = |by_hits: bool, threads: usize| {
        let mut e = polydisperse_wet_drum(threads, viscous);
        e.set_gather_by_hits(Some(by_hits));
        e.set_reorder_steps(50);
        e.set_skin(3e-4); // a build now, so that the choice holds from the first step
        e.run(1500).unwrap();
        let idx = e.index_of_id();
        let by_id = |v: &Vec<DVec3>| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        assert!(e.list.builds > 4, "the run must rebuild and re-sort");
        (by_id(&e.p.pos), by_id(&e.p.vel), by_id(&e.p.omega), e.bonds())
    };
    let a = run(false, 1);
    assert!(!a.3.is_empty(), "the bed must have bonds");
    for (by_hits, threads) in [(true, 1), (true, 2), (false, 2)] {
        let b = run(by_hits, threads);
        assert_eq!(a.0, b.0, "positions, by hits {by_hits}, {threads} threads");
        assert_eq!(a.1, b.1);
        assert_eq!(a.2, b.2);
        assert_eq!(a.3, b.3);
    }
}

/// The dry contacts' lanes in AVX registers and in SSE2 ones (`CpuEngine::set_avx`) run
/// the same IEEE operations: the wet drum (its dry contacts take the lanes) ends in the
/// same bits either way, 1 and 2 threads, under both treatments. On a processor without
/// AVX both runs take SSE2 and the test says so.
#[test]
fn the_avx_lanes_give_the_same_bits() {
    if !wetdem::model::lanes::avx_detected() {
        println!("this processor has no AVX: both runs take the SSE2 lanes");
    }
    for viscous in [Viscous::Exponential, Viscous::Split] {
        let run = |avx: bool, threads: usize| {
            let mut e = polydisperse_wet_drum(threads, viscous);
            e.set_avx(avx);
            assert_eq!(e.avx(), avx && wetdem::model::lanes::avx_detected());
            e.run(1500).unwrap();
            let idx = e.index_of_id();
            let by_id = |v: &Vec<DVec3>| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
            (by_id(&e.p.pos), by_id(&e.p.vel), by_id(&e.p.omega), e.bonds())
        };
        let a = run(false, 1);
        for (avx, threads) in [(true, 1), (true, 2)] {
            let b = run(avx, threads);
            assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2, "{viscous:?}: AVX {avx}, {threads} threads differ");
            assert_eq!(a.3, b.3);
        }
    }
}

/// The skin decides only when the lists are rebuilt and how many apart pairs they hold:
/// a pair apart contributes an exact zero, and the re-sorts fall on fixed steps
/// (`numerics.reorder_steps`), so a wet polydisperse drum run with a skin of 0.1 mm and
/// of 0.5 mm (1 and 2 threads) ends in the same bits, with about 3x fewer builds at the
/// larger skin (asserted: at least 1.5x, so that the schedules really differ).
#[test]
fn the_skin_does_not_change_a_bit() {
    let run = |skin: f64, threads: usize| {
        let mut e = polydisperse_wet_drum(threads, Viscous::Exponential);
        e.set_reorder_steps(100);
        e.set_skin(skin);
        e.run(1500).unwrap();
        let idx = e.index_of_id();
        let by_id = |v: &Vec<DVec3>| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        assert_eq!(e.lost_history, 0);
        (by_id(&e.p.pos), by_id(&e.p.vel), by_id(&e.p.omega), e.bonds(), e.list.builds)
    };
    let a = run(1e-4, 1);
    assert!(!a.3.is_empty(), "the bed must have bonds");
    for (skin, threads) in [(5e-4, 1), (5e-4, 2)] {
        let b = run(skin, threads);
        assert!(a.4 as f64 > 1.5 * b.4 as f64, "builds: {} at 0.1 mm, {} at {skin} m", a.4, b.4);
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        assert_eq!(a.2, b.2);
        assert_eq!(a.3, b.3);
    }
}
