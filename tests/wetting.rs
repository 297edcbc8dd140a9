//! Wetting a settled bed (docs/model.md 9, docs/model.md "Bonds at wetting"): the seed is one
//! granule (`N_g` = 100, nothing eroded at the first sample) in every shipped preset and
//! every size ratio 1..5, the liquid in bonds and films equals `sum L_i` to round-off,
//! and every wet particle, seed or free, is bonded by the same rule.

use std::path::Path;
use wetdem::engine::cpu::liquid_in_bonds_and_films;
use wetdem::experiment::bed::{max_reach, wetting_bonds};
use wetdem::experiment::granule::{label_components, GranuleTracker};
use wetdem::model::laws;
use wetdem::tools::bench::prepare_overridden;

/// Beds of 1000 particles (the presets' physics, drum and fill; 100 seed + 200 free wet as
/// in the presets), settled for a fifth of a rotation: long enough for the poured
/// particles to land (the pour fills the drum's lower part; the fall takes a few
/// hundredths of a rotation), short enough for CI (each at its preset's own dt: t_col/20,
/// and t_col/5 with the split update for the 10 um one).
fn check(preset: &str, alpha: f64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(preset);
    let sets = vec![format!("bed.size_ratio={alpha}"), "bed.count=1000".into(), "bed.settle_rotations=0.2".into()];
    let pr = prepare_overridden(&path, &sets, 2).unwrap();
    let s = &pr.scene;
    let e = pr.engine_at(pr.t_col / 10.0, pr.treatment.viscous, s.numerics.skin, 0, None, 1);
    let n = e.len();
    let bonds = e.bonds();
    let seed = pr.seed.as_ref().unwrap();
    let sample = GranuleTracker::new(n, seed).sample(&label_components(n, &bonds), &e.wet_by_id(), bonds.len());
    println!("{preset} alpha {alpha}: N_g {} (eroded {}), {} bonds", sample.n_g, sample.eroded, bonds.len());
    assert_eq!((sample.n_g, sample.eroded, sample.accreted), (100, 0, 0), "{preset} alpha {alpha}");

    // Liquid: each bond's V_b from the counts plus the films. Summing ~1000 terms of one
    // sign rounds to ~1000 eps relative at most: 1e-12.
    let total = e.liquid_total();
    let held = liquid_in_bonds_and_films(&e, &bonds);
    assert!((held - total).abs() <= 1e-12 * total, "{preset} alpha {alpha}: liquid {held:e} of {total:e}");

    // The same rule for every wet particle: the engine's bonds are exactly the consistent
    // set of all wet particles, and no free wet particle is within reach of the seed.
    let idx = e.index_of_id();
    let wet: Vec<u32> = (0..n as u32).filter(|&i| e.p.wet[i as usize]).collect();
    let theta = s.liquid.contact_angle_deg.to_radians();
    let mut rule: Vec<(u32, u32)> = wetting_bonds(&e.p.pos, &e.p.radius, &e.liquid, &wet, theta)
        .into_iter()
        .map(|(i, j)| {
            let (a, b) = (e.p.id[i as usize], e.p.id[j as usize]);
            (a.min(b), a.max(b))
        })
        .collect();
    rule.sort_unstable();
    assert_eq!(rule, bonds, "{preset} alpha {alpha}: the engine's bonds are not the wetting rule's");
    let in_seed: std::collections::HashSet<u32> = seed.iter().copied().collect();
    for &a in seed {
        for b in (0..n as u32).filter(|b| e.p.wet[idx[*b as usize]] && !in_seed.contains(b)) {
            let (i, j) = (idx[a as usize], idx[b as usize]);
            let gap = (e.p.pos[j] - e.p.pos[i]).length() - e.p.radius[i] - e.p.radius[j];
            assert!(gap > max_reach(theta, e.liquid[i], e.liquid[j]), "free wet {b} within reach of seed {a}");
        }
    }
    // And every bond holds at its own volume, so none breaks at the first bond check
    // but by the motion of that step.
    for ((a, b), vb) in e.bond_volumes() {
        let (i, j) = (idx[a as usize], idx[b as usize]);
        let gap = (e.p.pos[j] - e.p.pos[i]).length() - e.p.radius[i] - e.p.radius[j];
        assert!(gap <= laws::rupture_distance(theta, vb), "bond {a}-{b} beyond its rupture distance");
    }
}

#[test]
fn seed_is_one_granule_in_the_quick_preset() {
    for alpha in [1.0, 2.0, 3.0, 4.0, 5.0] {
        check("quick.toml", alpha);
    }
}

#[test]
fn seed_is_one_granule_in_the_paper_mm_preset() {
    for alpha in [1.0, 2.0, 3.0, 4.0, 5.0] {
        check("paper-mm.toml", alpha);
    }
}

#[test]
fn seed_is_one_granule_in_the_paper_table1_preset() {
    for alpha in [1.0, 2.0, 3.0, 4.0, 5.0] {
        check("paper-table1.toml", alpha);
    }
}
