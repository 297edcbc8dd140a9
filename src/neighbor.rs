//! Neighbour search: linked cells, then a Verlet half list (j > i) with a skin.
//!
//! A pair (i, j) is listed while `|r_j - r_i| < R_i + R_j + reach_ij + skin`, where
//! `reach_ij` is the longest distance at which the pair can interact without touching
//! (a capillary bond's largest rupture distance for two wet particles, else 0). The list
//! stays valid until some particle has moved `skin / 2` from where it was at the build.
//! Rows are sorted by j, so history is carried to a new list by a merge walk, and the
//! reverse adjacency (the slots where a particle is the second member) lets each
//! particle gather its forces without atomics.

use glam::DVec3;
use rayon::prelude::*;

#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    /// row i holds slots `start[i]..start[i+1]`
    pub start: Vec<u32>,
    /// the j of each slot (j > i), sorted within a row
    pub nbr: Vec<u32>,
    /// reverse adjacency: slots whose second member is j: `rslot[rstart[j]..rstart[j+1]]`
    pub rstart: Vec<u32>,
    pub rslot: Vec<u32>,
    /// the i of each slot (the row it belongs to)
    pub owner: Vec<u32>,
    /// positions at the build
    pub ref_pos: Vec<DVec3>,
    pub skin: f64,
    /// number of builds so far
    pub builds: u64,
}

/// What the search needs to know of each particle.
pub struct SearchInput<'a> {
    pub pos: &'a [DVec3],
    pub radius: &'a [f64],
    /// liquid volume per particle (0 = dry), m^3
    pub liquid: &'a [f64],
    /// `1 + theta/2`: a bond's rupture distance is at most `reach_coef (L_i + L_j)^(1/3)`
    /// (its liquid when both ends have one bond, MODEL.md 4)
    pub reach_coef: f64,
}

impl NeighborList {
    pub fn len(&self) -> usize {
        self.nbr.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nbr.is_empty()
    }

    /// Slots of row i.
    #[inline(always)]
    pub fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.start[i] as usize..self.start[i + 1] as usize
    }

    /// Slots where i is the second member.
    #[inline(always)]
    pub fn reverse(&self, i: usize) -> &[u32] {
        &self.rslot[self.rstart[i] as usize..self.rstart[i + 1] as usize]
    }

    /// Whether any particle has moved more than half the skin since the build.
    pub fn max_displacement2(&self, pos: &[DVec3]) -> f64 {
        pos.par_iter().zip(self.ref_pos.par_iter()).map(|(p, q)| (*p - *q).length_squared()).reduce(|| 0.0, f64::max)
    }

    /// Build from scratch.
    pub fn build(input: &SearchInput, skin: f64) -> NeighborList {
        let n = input.pos.len();
        let rows = candidate_rows(input, skin);
        let mut start = Vec::with_capacity(n + 1);
        let mut nbr = Vec::with_capacity(rows.iter().map(|r| r.len()).sum());
        start.push(0u32);
        for r in &rows {
            nbr.extend_from_slice(r);
            start.push(nbr.len() as u32);
        }
        let mut owner = vec![0u32; nbr.len()];
        for i in 0..n {
            for s in start[i]..start[i + 1] {
                owner[s as usize] = i as u32;
            }
        }
        // Reverse adjacency by counting sort: slots appear in increasing order per j.
        let mut rstart = vec![0u32; n + 1];
        for &j in &nbr {
            rstart[j as usize + 1] += 1;
        }
        for i in 0..n {
            rstart[i + 1] += rstart[i];
        }
        let mut fill = rstart.clone();
        let mut rslot = vec![0u32; nbr.len()];
        for (s, &j) in nbr.iter().enumerate() {
            rslot[fill[j as usize] as usize] = s as u32;
            fill[j as usize] += 1;
        }
        NeighborList { start, nbr, rstart, rslot, owner, ref_pos: input.pos.to_vec(), skin, builds: 1 }
    }

    /// For each slot of `self`, the slot of `old` holding the same pair (u32::MAX if new).
    /// Both lists must index the same particles.
    pub fn map_from(&self, old: &NeighborList) -> Vec<u32> {
        let n = self.start.len() - 1;
        let mut map = vec![u32::MAX; self.nbr.len()];
        let chunks = split_rows(&self.start, &mut map, 512);
        chunks.into_par_iter().for_each(|(rows, out)| {
            let base = self.start[rows.start] as usize;
            for i in rows {
                let new_row = self.row(i);
                let old_row = if i + 1 < old.start.len() { old.row(i) } else { 0..0 };
                let mut o = old_row.start;
                for s in new_row {
                    let j = self.nbr[s];
                    while o < old_row.end && old.nbr[o] < j {
                        o += 1;
                    }
                    if o < old_row.end && old.nbr[o] == j {
                        out[s - base] = o as u32;
                    }
                }
            }
        });
        debug_assert_eq!(n, self.start.len() - 1);
        map
    }
}

/// Split a per-slot array into chunks of whole rows (about `rows_per_chunk` rows each),
/// for parallel passes that write each slot exactly once.
pub fn split_rows<'a, T>(
    start: &[u32],
    data: &'a mut [T],
    rows_per_chunk: usize,
) -> Vec<(std::ops::Range<usize>, &'a mut [T])> {
    let n = start.len() - 1;
    let mut out = Vec::with_capacity(n / rows_per_chunk + 1);
    let mut rest = data;
    let mut i = 0;
    while i < n {
        let e = (i + rows_per_chunk).min(n);
        let len = (start[e] - start[i]) as usize;
        let (a, b) = rest.split_at_mut(len);
        out.push((i..e, a));
        rest = b;
        i = e;
    }
    out
}

/// The distance below which a pair is listed.
fn pair_cutoff(input: &SearchInput, i: usize, j: usize, skin: f64) -> f64 {
    let (li, lj) = (input.liquid[i], input.liquid[j]);
    let extra = if li > 0.0 && lj > 0.0 { input.reach_coef * (li + lj).cbrt() } else { 0.0 };
    input.radius[i] + input.radius[j] + extra + skin
}

/// Candidate rows by linked cells: for each i, every j > i within its pair cutoff,
/// sorted by j.
fn candidate_rows(input: &SearchInput, skin: f64) -> Vec<Vec<u32>> {
    let n = input.pos.len();
    if n == 0 {
        return Vec::new();
    }
    let rmax = input.radius.iter().cloned().fold(0.0, f64::max);
    let lmax = input.liquid.iter().cloned().fold(0.0, f64::max);
    let mut cell = 2.0 * rmax + input.reach_coef * (2.0 * lmax).cbrt() + skin;
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in input.pos {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    // Keep the grid at most ~8 cells a particle (a stray particle far away would
    // otherwise make a huge, empty grid).
    let span = hi - lo;
    loop {
        let dims = (span / cell).floor() + DVec3::ONE;
        if dims.x * dims.y * dims.z <= (8 * n).max(4096) as f64 {
            break;
        }
        cell *= 1.5;
    }
    let dims = [(span.x / cell) as usize + 1, (span.y / cell) as usize + 1, (span.z / cell) as usize + 1];
    let cell_of = |p: DVec3| -> [usize; 3] {
        let c = (p - lo) / cell;
        [(c.x as usize).min(dims[0] - 1), (c.y as usize).min(dims[1] - 1), (c.z as usize).min(dims[2] - 1)]
    };
    let flat = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
    let ncell = dims[0] * dims[1] * dims[2];
    // Counting sort of particles by cell.
    let cells: Vec<usize> = input.pos.iter().map(|p| flat(cell_of(*p))).collect();
    let mut cstart = vec![0u32; ncell + 1];
    for &c in &cells {
        cstart[c + 1] += 1;
    }
    for c in 0..ncell {
        cstart[c + 1] += cstart[c];
    }
    let mut fill = cstart.clone();
    let mut sorted = vec![0u32; n];
    for (i, &c) in cells.iter().enumerate() {
        sorted[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    (0..n)
        .into_par_iter()
        .map(|i| {
            let p = input.pos[i];
            let c = cell_of(p);
            let mut row = Vec::new();
            for dz in -1i64..=1 {
                let z = c[2] as i64 + dz;
                if z < 0 || z >= dims[2] as i64 {
                    continue;
                }
                for dy in -1i64..=1 {
                    let y = c[1] as i64 + dy;
                    if y < 0 || y >= dims[1] as i64 {
                        continue;
                    }
                    for dx in -1i64..=1 {
                        let x = c[0] as i64 + dx;
                        if x < 0 || x >= dims[0] as i64 {
                            continue;
                        }
                        let f = flat([x as usize, y as usize, z as usize]);
                        for &j in &sorted[cstart[f] as usize..cstart[f + 1] as usize] {
                            let j = j as usize;
                            if j <= i {
                                continue;
                            }
                            let cut = pair_cutoff(input, i, j, skin);
                            if (input.pos[j] - p).length_squared() < cut * cut {
                                row.push(j as u32);
                            }
                        }
                    }
                }
            }
            row.sort_unstable();
            row
        })
        .collect()
}

/// Every listed pair by brute force (for tests).
pub fn brute_force_pairs(input: &SearchInput, skin: f64) -> Vec<(u32, u32)> {
    let n = input.pos.len();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let cut = pair_cutoff(input, i, j, skin);
            if (input.pos[j] - input.pos[i]).length_squared() < cut * cut {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

impl NeighborList {
    /// Every listed pair, (i, j) with i < j, in row order.
    pub fn pairs(&self) -> Vec<(u32, u32)> {
        self.nbr.iter().zip(&self.owner).map(|(&j, &i)| (i, j)).collect()
    }
}
