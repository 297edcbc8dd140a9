//! Neighbour search: linked cells, then a Verlet half list (j > i) with a skin.
//!
//! A pair (i, j) is found while `|r_j - r_i| < R_i + R_j + skin` (contact range plus the
//! skin); the engine adds the existing capillary bonds to the rows itself (`CpuEngine::row`),
//! since a bond forms only at contact. The list stays valid while the two largest
//! displacements since the build sum to at most the skin (`Moved`).
//! Rows are sorted by j, so history is carried to a new list by a merge walk, and the
//! reverse adjacency (the slots where a particle is the second member) lets each
//! particle gather its forces without atomics.
//!
//! The build is split so that a team of threads can share it: `SearchGrid::new` (serial,
//! O(N)), `SearchGrid::row` per particle (parallel), `NeighborList::assemble` (serial).

use glam::DVec3;

#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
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
    /// number of builds so far
    pub builds: u64,
}

/// What the search needs to know of each particle.
#[derive(Clone, Copy)]
pub struct SearchInput<'a> {
    pub pos: &'a [DVec3],
    pub radius: &'a [f64],
    /// Verlet skin (m)
    pub skin: f64,
}

impl SearchInput<'_> {
    /// The distance below which a pair is listed.
    #[inline]
    pub fn cutoff(&self, i: usize, j: usize) -> f64 {
        self.radius[i] + self.radius[j] + self.skin
    }

    /// The largest cutoff of any pair.
    pub fn max_cutoff(&self) -> f64 {
        let rmax = self.radius.iter().cloned().fold(0.0, f64::max);
        2.0 * rmax + self.skin
    }

    /// The largest cutoff particle i can have with any partner.
    #[inline]
    fn reach_of(&self, i: usize, rmax: f64) -> f64 {
        self.radius[i] + rmax + self.skin
    }
}

/// Particles sorted into cubic cells. Cells are sized for the smallest pair (at least a
/// quarter of the largest cutoff), and each particle searches as many cells around it
/// as its own largest cutoff needs: with several sizes a small particle then looks at a
/// few small cells instead of 27 cells sized for the largest pair. (The list builds use
/// `SearchGrid`, one such grid per size; this one also keys the re-sort.)
pub struct CellGrid {
    lo: DVec3,
    cell: f64,
    dims: [usize; 3],
    cstart: Vec<u32>,
    sorted: Vec<u32>,
    rmax: f64,
}

impl CellGrid {
    pub fn new(input: &SearchInput) -> CellGrid {
        let rmin = input.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        let cell = (2.0 * rmin + input.skin).max(0.25 * input.max_cutoff());
        let rmax = input.radius.iter().cloned().fold(0.0, f64::max);
        CellGrid::of(input, 0..input.pos.len() as u32, cell, rmax)
    }

    /// The grid of `members` (ascending) with cells of `cell` (grown while there would be
    /// more than ~8 a member), for partners of radius at most `rmax`.
    fn of(
        input: &SearchInput,
        members: impl ExactSizeIterator<Item = u32> + Clone,
        mut cell: f64,
        rmax: f64,
    ) -> CellGrid {
        let n = members.len();
        if !cell.is_finite() {
            cell = 1.0;
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for i in members.clone() {
            lo = lo.min(input.pos[i as usize]);
            hi = hi.max(input.pos[i as usize]);
        }
        if n == 0 {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        // At most ~8 cells a particle (a stray particle far away would otherwise make a
        // huge, empty grid).
        let span = hi - lo;
        loop {
            let d = (span / cell).floor() + DVec3::ONE;
            if d.x * d.y * d.z <= (8 * n).max(4096) as f64 {
                break;
            }
            cell *= 1.5;
        }
        let dims = [(span.x / cell) as usize + 1, (span.y / cell) as usize + 1, (span.z / cell) as usize + 1];
        let mut g = CellGrid { lo, cell, dims, cstart: Vec::new(), sorted: vec![0; n], rmax };
        let ncell = dims[0] * dims[1] * dims[2];
        let cells: Vec<usize> = members.clone().map(|i| g.flat(g.cell_of(input.pos[i as usize]))).collect();
        let mut cstart = vec![0u32; ncell + 1];
        for &c in &cells {
            cstart[c + 1] += 1;
        }
        for c in 0..ncell {
            cstart[c + 1] += cstart[c];
        }
        let mut fill = cstart.clone();
        for (i, &c) in members.zip(&cells) {
            g.sorted[fill[c] as usize] = i;
            fill[c] += 1;
        }
        g.cstart = cstart;
        g
    }

    #[inline]
    fn cell_of(&self, p: DVec3) -> [usize; 3] {
        let c = (p - self.lo) / self.cell;
        let d = self.dims;
        [(c.x as usize).min(d[0] - 1), (c.y as usize).min(d[1] - 1), (c.z as usize).min(d[2] - 1)]
    }

    #[inline]
    fn flat(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// The cell index of a point, for spatial sorting.
    pub fn key(&self, p: DVec3) -> usize {
        self.flat(self.cell_of(p))
    }

    /// Append row i (every j > i within its cutoff, sorted) to `out`.
    pub fn row(&self, input: &SearchInput, i: usize, out: &mut Vec<u32>) {
        let first = out.len();
        self.scan(input, i, out);
        out[first..].sort_unstable();
    }

    /// Append every j > i of this grid within its cutoff of i, unsorted.
    fn scan(&self, input: &SearchInput, i: usize, out: &mut Vec<u32>) {
        let p = input.pos[i];
        let c = self.cell_of(p);
        // Cells within the particle's reach (a partner's centre can be at most
        // `reach` away, and a cell spans `cell`).
        let reach = input.reach_of(i, self.rmax);
        let reach2 = reach * reach;
        let w = (reach / self.cell).ceil() as usize;
        for z in c[2].saturating_sub(w)..(c[2] + w + 1).min(self.dims[2]) {
            for y in c[1].saturating_sub(w)..(c[1] + w + 1).min(self.dims[1]) {
                let x0 = c[0].saturating_sub(w);
                let x1 = (c[0] + w).min(self.dims[0] - 1);

                // Cells x0..=x1 of a row are contiguous in the sorted order.
                let (a, b) = (self.flat([x0, y, z]), self.flat([x1, y, z]));
                for &j in &self.sorted[self.cstart[a] as usize..self.cstart[b + 1] as usize] {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let d2 = (input.pos[j] - p).length_squared();
                    // Beyond the particle's largest reach: no need for the pair's cutoff.
                    if d2 >= reach2 {
                        continue;
                    }
                    let cut = input.cutoff(i, j);
                    if d2 < cut * cut {
                        out.push(j as u32);
                    }
                }
            }
        }
    }
}

/// The cells of a list build: one `CellGrid` per size of particle (radii within 1.25x
/// of each other share one), its cells sized for the largest pair of that size, so that
/// each particle searches 27 cells of its own size and, for the other sizes, only
/// cells holding those (in a bed of three sizes a small sphere used to examine ~125
/// cells sized for the smallest pair, most holding small spheres out of its reach). A
/// bed of one size has one grid, `CellGrid::new`'s. The rows are the same sets either
/// way, sorted, so the list does not depend on the grid.
pub struct SearchGrid {
    bins: Vec<CellGrid>,
}

impl SearchGrid {
    /// Radii within this factor of a bin's smallest share its grid.
    const BIN_RATIO: f64 = 1.25;

    pub fn new(input: &SearchInput) -> SearchGrid {
        let rmin = input.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        let rmax = input.radius.iter().cloned().fold(0.0, f64::max);
        if rmax <= rmin * Self::BIN_RATIO {
            return SearchGrid { bins: vec![CellGrid::new(input)] }; // one bin: no sort
        }
        let mut radii: Vec<f64> = input.radius.to_vec();
        radii.sort_unstable_by(f64::total_cmp);
        radii.dedup();
        // The bins' smallest radii, ascending.
        let mut starts: Vec<f64> = Vec::new();
        for &r in &radii {
            if starts.last().is_none_or(|&s| r > s * Self::BIN_RATIO) {
                starts.push(r);
            }
        }
        // (At least two: the largest radius is past 1.25x the smallest.)
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); starts.len()];
        let mut rmax = vec![0.0f64; starts.len()];
        for (i, &r) in input.radius.iter().enumerate() {
            let b = starts.partition_point(|&s| s <= r) - 1;
            members[b].push(i as u32);
            rmax[b] = rmax[b].max(r);
        }
        let bins = members
            .iter()
            .zip(&rmax)
            .map(|(m, &rm)| CellGrid::of(input, m.iter().copied(), 2.0 * rm + input.skin, rm))
            .collect();
        SearchGrid { bins }
    }

    /// Append row i (every j > i within its cutoff, sorted) to `out`.
    pub fn row(&self, input: &SearchInput, i: usize, out: &mut Vec<u32>) {
        let first = out.len();
        for g in &self.bins {
            g.scan(input, i, out);
        }
        out[first..].sort_unstable();
    }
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

    /// Build from scratch on one thread.
    pub fn build(input: &SearchInput) -> NeighborList {
        let grid = SearchGrid::new(input);
        let mut nbr = Vec::new();
        let mut lens = Vec::with_capacity(input.pos.len());
        for i in 0..input.pos.len() {
            let before = nbr.len();
            grid.row(input, i, &mut nbr);
            lens.push((nbr.len() - before) as u32);
        }
        NeighborList::assemble(&lens, &[&nbr], input.pos)
    }

    /// The list from row lengths and the rows' contents, concatenated in row order over
    /// `chunks` (one chunk per builder thread).
    pub fn assemble(lens: &[u32], chunks: &[&[u32]], pos: &[DVec3]) -> NeighborList {
        let n = lens.len();
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        for &l in lens {
            start.push(start.last().unwrap() + l);
        }
        let total = *start.last().unwrap() as usize;
        let mut nbr = Vec::with_capacity(total);
        for c in chunks {
            nbr.extend_from_slice(c);
        }
        assert_eq!(nbr.len(), total, "row lengths and rows disagree");
        let mut owner = vec![0u32; total];
        for i in 0..n {
            owner[start[i] as usize..start[i + 1] as usize].fill(i as u32);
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
        let mut rslot = vec![0u32; total];
        for (s, &j) in nbr.iter().enumerate() {
            rslot[fill[j as usize] as usize] = s as u32;
            fill[j as usize] += 1;
        }
        NeighborList { start, nbr, rstart, rslot, owner, ref_pos: pos.to_vec(), builds: 1 }
    }

    /// For each slot of rows `rows` of `self`, the slot of `old` holding the same pair
    /// (u32::MAX if new), by a merge walk of the sorted rows. Both lists must index the
    /// same particles.
    pub fn map_rows_from(&self, old: &NeighborList, rows: std::ops::Range<usize>, out: &mut [u32]) {
        let base = self.start[rows.start] as usize;
        for i in rows {
            let old_row = if i + 1 < old.start.len() { old.row(i) } else { 0..0 };
            let mut o = old_row.start;
            for s in self.row(i) {
                let j = self.nbr[s];
                while o < old_row.end && old.nbr[o] < j {
                    o += 1;
                }
                out[s - base] = if o < old_row.end && old.nbr[o] == j { o as u32 } else { u32::MAX };
            }
        }
    }

    /// The whole map of `map_rows_from`.
    pub fn map_from(&self, old: &NeighborList) -> Vec<u32> {
        let mut map = vec![u32::MAX; self.len()];
        self.map_rows_from(old, 0..self.start.len() - 1, &mut map);
        map
    }

    /// Every listed pair, (i, j) with i < j, in row order.
    pub fn pairs(&self) -> Vec<(u32, u32)> {
        self.nbr.iter().zip(&self.owner).map(|(&j, &i)| (i, j)).collect()
    }
}

/// Every listed pair by brute force (for tests).
pub fn brute_force_pairs(input: &SearchInput) -> Vec<(u32, u32)> {
    let n = input.pos.len();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let cut = input.cutoff(i, j);
            if (input.pos[j] - input.pos[i]).length_squared() < cut * cut {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}
