//! Granule labelling (docs/model.md 9): connected components of the wet-particle graph (the
//! bonds), the tracked granule, and the accretion / erosion bookkeeping.

/// Union-find with path halving and union by size.
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    pub fn new(n: usize) -> UnionFind {
        UnionFind { parent: (0..n as u32).collect(), size: vec![1; n] }
    }

    pub fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let p = self.parent[a as usize];
            self.parent[a as usize] = self.parent[p as usize];
            a = self.parent[a as usize];
        }
        a
    }

    pub fn union(&mut self, a: u32, b: u32) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a as usize] < self.size[b as usize] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b as usize] = a;
        self.size[a as usize] += self.size[b as usize];
    }
}

/// Component label per particle: the smallest particle index of its component, or -1
/// for a particle without bonds (dry or a free wet particle).
pub fn label_components(n: usize, bonds: &[(u32, u32)]) -> Vec<i64> {
    let mut uf = UnionFind::new(n);
    let mut bonded = vec![false; n];
    for &(i, j) in bonds {
        uf.union(i, j);
        bonded[i as usize] = true;
        bonded[j as usize] = true;
    }
    let mut min_of_root = vec![u32::MAX; n];
    for i in 0..n as u32 {
        if bonded[i as usize] {
            let r = uf.find(i) as usize;
            min_of_root[r] = min_of_root[r].min(i);
        }
    }
    (0..n as u32).map(|i| if bonded[i as usize] { min_of_root[uf.find(i) as usize] as i64 } else { -1 }).collect()
}

/// One row of `granule.csv`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct GranuleSample {
    /// size of the tracked granule
    pub n_g: usize,
    /// cumulative accreted `N_g+`
    pub accreted: usize,
    /// cumulative eroded `N_g-`
    pub eroded: usize,
    /// bonds in the whole bed
    pub bonds: usize,
    /// wet particles with no bond
    pub free_wet: usize,
    /// label of the tracked granule's component (a particle index)
    pub label: i64,
    /// distinct particles accreted at least once so far (each counted once however often
    /// it comes back: unlike `accreted`, not a function of how often the granule is sampled)
    pub accreted_distinct: usize,
    /// distinct particles eroded at least once so far
    pub eroded_distinct: usize,
}

/// Follows the granule grown from a seed set. Before the first sample the granule is
/// the seed itself, so `N_g = |seed| + N_g+ - N_g-` holds at every sample by construction.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct GranuleTracker {
    seed: Vec<u32>,
    member: Vec<bool>,
    accreted: usize,
    eroded: usize,
    /// per particle: ever accreted (bit 0), ever eroded (bit 1)
    ever: Vec<u8>,
}

impl GranuleTracker {
    pub fn new(n: usize, seed: &[u32]) -> GranuleTracker {
        let mut member = vec![false; n];
        for &s in seed {
            member[s as usize] = true;
        }
        GranuleTracker { seed: seed.to_vec(), member, accreted: 0, eroded: 0, ever: vec![0; n] }
    }

    pub fn seed_len(&self) -> usize {
        self.seed.len()
    }

    /// The tracked granule's label in `labels`: the component holding the most seed
    /// particles (ties: the smallest label). An unbonded seed particle is a component of
    /// one, returned as `-(index) - 2`.
    pub fn choose(&self, labels: &[i64]) -> i64 {
        let mut counts: std::collections::BTreeMap<i64, usize> = Default::default();
        for &s in &self.seed {
            // A singleton is labelled by its own index (distinct from every component).
            let l = if labels[s as usize] >= 0 { labels[s as usize] } else { -(s as i64) - 2 };
            *counts.entry(l).or_insert(0) += 1;
        }
        let mut best = (0usize, i64::MAX);
        for (&l, &c) in &counts {
            let key = if l >= 0 { l } else { -l - 2 };
            if c > best.0 || (c == best.0 && key < best.1) {
                best = (c, key);
            }
        }
        counts
            .iter()
            .find(|(&l, &c)| c == best.0 && (if l >= 0 { l } else { -l - 2 }) == best.1)
            .map(|(&l, _)| l)
            .unwrap_or(-1)
    }

    /// Sample the tracked granule (`choose`) and book what joined and left it.
    pub fn sample(&mut self, labels: &[i64], wet: &[bool], bonds: usize) -> GranuleSample {
        let chosen = self.choose(labels);
        let in_granule = |i: usize| -> bool {
            if chosen >= 0 {
                labels[i] == chosen
            } else {
                i as i64 == -chosen - 2
            }
        };
        let mut n_g = 0;
        let mut free_wet = 0;
        for i in 0..labels.len() {
            let now = wet[i] && in_granule(i);
            n_g += now as usize;
            free_wet += (wet[i] && labels[i] < 0) as usize;
            match (self.member[i], now) {
                (false, true) => {
                    self.accreted += 1;
                    self.ever[i] |= 1;
                }
                (true, false) => {
                    self.eroded += 1;
                    self.ever[i] |= 2;
                }
                _ => {}
            }
            self.member[i] = now;
        }
        GranuleSample {
            n_g,
            accreted: self.accreted,
            eroded: self.eroded,
            bonds,
            free_wet,
            label: if chosen >= 0 { chosen } else { -chosen - 2 },
            accreted_distinct: self.ever.iter().filter(|&&e| e & 1 != 0).count(),
            eroded_distinct: self.ever.iter().filter(|&&e| e & 2 != 0).count(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_of_a_hand_made_graph() {
        // 0-1-2 chain, 3-4 pair, 5 alone, 6-7 joined through 8.
        let bonds = [(0, 1), (1, 2), (4, 3), (6, 8), (8, 7)];
        let l = label_components(9, &bonds);
        assert_eq!(l, vec![0, 0, 0, 3, 3, -1, 6, 6, 6]);
    }

    #[test]
    fn accretion_and_erosion_balance() {
        let wet = vec![true; 6];
        let mut t = GranuleTracker::new(6, &[0, 1]);
        // The seed is bonded and captures 2: accreted 1 (particle 2).
        let s = t.sample(&label_components(6, &[(0, 1), (1, 2)]), &wet, 2);
        assert_eq!((s.n_g, s.accreted, s.eroded, s.free_wet), (3, 1, 0, 3));
        // 2 breaks off, 3 and 4 join: accreted 3, eroded 1.
        let s = t.sample(&label_components(6, &[(0, 1), (1, 3), (3, 4)]), &wet, 3);
        assert_eq!((s.n_g, s.accreted, s.eroded), (4, 3, 1));
        assert_eq!(s.n_g, 2 + s.accreted - s.eroded);
        // The seed splits 1:1: the tie goes to the component with the smaller label.
        let s = t.sample(&label_components(6, &[(0, 5), (1, 3)]), &wet, 2);
        assert_eq!(s.label, 0);
        assert_eq!(s.n_g, 2);
        assert_eq!(s.n_g, 2 + s.accreted - s.eroded);
    }

    /// A particle that joins and leaves again and again is booked at every crossing in
    /// `accreted`/`eroded`, once in the distinct counts.
    #[test]
    fn distinct_counts_book_each_particle_once() {
        let wet = vec![true; 4];
        let mut t = GranuleTracker::new(4, &[0, 1]);
        for _ in 0..5 {
            t.sample(&label_components(4, &[(0, 1), (1, 2)]), &wet, 2);
            t.sample(&label_components(4, &[(0, 1)]), &wet, 1);
        }
        let s = t.sample(&label_components(4, &[(0, 1), (1, 2), (2, 3)]), &wet, 3);
        assert_eq!((s.accreted, s.eroded), (7, 5));
        assert_eq!((s.accreted_distinct, s.eroded_distinct), (2, 1));
    }
}
