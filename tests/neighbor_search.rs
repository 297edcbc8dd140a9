//! The Verlet list equals brute force on random polydisperse configurations.
mod common;

use common::Rng;
use glam::DVec3;
use wetdem::engine::cpu::neighbor::{brute_force_pairs, NeighborList, SearchInput};

fn config(n: usize, ratio: f64, clustered: bool, seed: u64) -> (Vec<DVec3>, Vec<f64>) {
    let mut rng = Rng(seed);
    let r = 1e-5;
    let box_ = r * (n as f64).cbrt() * 4.0;
    let mut pos = Vec::new();
    let mut rad = Vec::new();
    for i in 0..n {
        // Crowded: half the particles in a small corner, the rest spread out (empty cells).
        let b = if clustered && i % 2 == 0 { 0.15 * box_ } else { box_ };
        pos.push(DVec3::new(rng.range(0.0, b), rng.range(0.0, b), rng.range(0.0, b)));
        rad.push(r * rng.range(1.0, ratio));
    }
    (pos, rad)
}

#[test]
fn verlet_list_equals_brute_force() {
    for (k, (ratio, clustered)) in
        [(1.0, false), (3.0, false), (5.0, false), (5.0, true), (10.0, true)].into_iter().enumerate()
    {
        let (pos, rad) = config(1500, ratio, clustered, 100 + k as u64);
        let input = SearchInput { pos: &pos, radius: &rad, skin: 2e-6 };
        let list = NeighborList::build(&input);
        let want = brute_force_pairs(&input);
        let got = list.pairs();
        assert!(!want.is_empty());
        assert_eq!(got, want, "size ratio {ratio}, clustered {clustered}");
        // The reverse adjacency holds every slot exactly once, under its second member.
        let mut seen = vec![0u32; list.len()];
        for j in 0..pos.len() {
            for &s in list.reverse(j) {
                assert_eq!(list.nbr[s as usize] as usize, j);
                seen[s as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
    }
}

#[test]
fn history_map_finds_every_pair_kept_across_builds() {
    let (pos, rad) = config(800, 3.0, false, 7);
    let input = SearchInput { pos: &pos, radius: &rad, skin: 2e-6 };
    let a = NeighborList::build(&input);
    let mut rng = Rng(3);
    let moved: Vec<DVec3> = pos.iter().map(|p| *p + rng.vec(1e-6)).collect();
    let input2 = SearchInput { pos: &moved, ..input };
    let b = NeighborList::build(&input2);
    let map = b.map_from(&a);
    let old: std::collections::HashMap<(u32, u32), usize> =
        a.pairs().into_iter().enumerate().map(|(k, p)| (p, k)).collect();
    for (s, p) in b.pairs().into_iter().enumerate() {
        match old.get(&p) {
            Some(&k) => assert_eq!(map[s] as usize, k),
            None => assert_eq!(map[s], u32::MAX),
        }
    }
}

/// The thermo line counts the pairs in contact from the list (`overlapping_pairs`), no
/// longer by a cell search of the positions (`vtk::contact_counts`, kept for GPU runs):
/// the list holds every pair within contact range, so the two counts are equal, in a
/// settled wet drum (many contacts, bonds listed beyond the cutoff) and after it has
/// turned for a while with list builds in between (measured 329, 351, 377 contacts).
#[test]
fn contacts_from_the_list_equal_the_cell_search() {
    let mut e = common::wet_drum(300);
    for _ in 0..3 {
        let by_search = wetdem::experiment::output::vtk::contact_counts(&e).iter().sum::<i32>() / 2;
        assert!(by_search > 150, "a settled bed has contacts ({by_search})");
        assert_eq!(e.overlapping_pairs(), by_search as usize);
        let builds = e.list.builds;
        e.run(400).unwrap();
        assert!(e.list.builds > builds);
    }
}
