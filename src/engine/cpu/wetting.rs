//! The bonds a freshly wetted bed holds (docs/model.md, "Bonds at wetting", a choice of the
//! model): the engine forms them when the wet particles are set (`CpuEngine::bond_wetted`),
//! and the bed's choice of wet particles reads the same rule (`experiment::bed`).

use super::neighbor::{CellGrid, SearchInput};
use crate::model::laws;
use glam::DVec3;

/// The bonds wetting forms among `members` (wet particle indices; docs/model.md, "Bonds
/// at wetting", a choice): every pair whose gap is within the rupture distance of the
/// bridge it would hold. The bridge volumes follow from the counts, so the set is found by
/// shrinking: start from every pair within the rupture distance of the largest bridge it
/// could hold (each end's whole liquid, `max_reach`) and drop, until none is dropped, the
/// pairs beyond the rupture distance that the current counts give. Dropping a pair only
/// enlarges its neighbours' bridges, so a kept pair never fails later: every bond of the
/// result holds at its own volume. Pairs (i, j), i < j, sorted.
pub fn wetting_bonds(pos: &[DVec3], radius: &[f64], liquid: &[f64], members: &[u32], theta: f64) -> Vec<(u32, u32)> {
    let sub = |v: &[f64]| members.iter().map(|&i| v[i as usize]).collect::<Vec<f64>>();
    let (r, l) = (sub(radius), sub(liquid));
    let p: Vec<DVec3> = members.iter().map(|&i| pos[i as usize]).collect();
    let lmax = l.iter().cloned().fold(0.0, f64::max);
    if members.len() < 2 || lmax <= 0.0 {
        return Vec::new();
    }
    let input = SearchInput { pos: &p, radius: &r, skin: laws::rupture_distance(theta, 2.0 * lmax) };
    let grid = CellGrid::new(&input);
    let gap = |a: usize, b: usize| (p[b] - p[a]).length() - r[a] - r[b];
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    let mut row = Vec::new();
    for a in 0..p.len() {
        row.clear();
        grid.row(&input, a, &mut row);
        for &b in &row {
            if gap(a, b as usize) <= laws::rupture_distance(theta, l[a] + l[b as usize]) {
                pairs.push((a, b as usize));
            }
        }
    }
    loop {
        let mut nb = vec![0u32; p.len()];
        for &(a, b) in &pairs {
            nb[a] += 1;
            nb[b] += 1;
        }
        let holds = |&&(a, b): &&(usize, usize)| {
            gap(a, b) <= laws::rupture_distance(theta, laws::bond_volume(l[a], nb[a], l[b], nb[b]))
        };
        let kept: Vec<(usize, usize)> = pairs.iter().filter(holds).copied().collect();
        if kept.len() == pairs.len() {
            break;
        }
        pairs = kept;
    }
    let mut out: Vec<(u32, u32)> = pairs
        .into_iter()
        .map(|(a, b)| {
            let (i, j) = (members[a], members[b]);
            (i.min(j), i.max(j))
        })
        .collect();
    out.sort_unstable();
    out
}
