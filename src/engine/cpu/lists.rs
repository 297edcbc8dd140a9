//! The neighbour list: the cell search of each row (with the bonds kept past the
//! skin), its installation with the history carried over, and the re-sort of the
//! particles in space every `reorder_steps` steps.

use super::neighbor::{CellGrid, NeighborList, SearchGrid, SearchInput};
use super::*;

impl CpuEngine {
    /// Pairs are searched within contact range plus the skin; a bond forms only at
    /// contact, so the only pairs interacting farther apart are existing bonds, which
    /// `row` adds from the current list until they break.
    pub(super) fn search_input(&self) -> SearchInput<'_> {
        SearchInput { pos: &self.p.pos, radius: &self.p.radius, skin: self.config.skin }
    }

    /// Row i of the next list: the cell search, plus the bonds of the current row i.
    pub(super) fn row(&self, grid: &SearchGrid, input: &SearchInput, i: usize, out: &mut Vec<u32>) {
        let first = out.len();
        grid.row(input, i, out);
        if !self.any_wet || !self.p.wet[i] || i + 1 >= self.list.start.len() {
            return;
        }
        for k in self.list.row(i) {
            if self.flags[k] & BOND != 0 {
                let j = self.list.nbr[k];
                if let Err(at) = out[first..].binary_search(&j) {
                    out.insert(first + at, j);
                }
            }
        }
    }

    /// Rebuild the list on the calling thread (at set-up, wetting, a new skin): never
    /// re-sorts, the team's rebuild at the steps of `reorder_due` does.
    pub(super) fn rebuild_serial(&mut self) {
        let input = self.search_input();
        let grid = SearchGrid::new(&input);
        let mut nbr = Vec::new();
        let mut lens = Vec::with_capacity(self.len());
        for i in 0..self.len() {
            let before = nbr.len();
            self.row(&grid, &input, i, &mut nbr);
            lens.push((nbr.len() - before) as u32);
        }
        let list = NeighborList::assemble(&lens, &[&nbr], &self.p.pos);
        self.install_list(list);
    }

    /// Whether the list of `step` re-sorts the particles first: at every multiple of
    /// `reorder_steps`, never at step 0 (the engine's first state is indexed as given).
    /// The team rebuilds at those steps whatever the particles moved, so the re-sorts, and
    /// with them the summation orders, fall on the same steps whatever the skin: the skin
    /// (and when it makes the lists rebuild) does not change a result's bits.
    pub(super) fn reorder_due(&self, step: u64) -> bool {
        crate::engine::resort_due(self.config.reorder_steps, step)
    }

    /// Carry springs and bonds from the current list to `list`, and make it current.
    pub(super) fn install_list(&mut self, list: NeighborList) {
        let (mut slots, mut flags) = self.spare_slots(list.len());
        let counts = self.carry_rows(&list, 0..self.len(), &mut slots, &mut flags);
        self.finish_install(list, slots, flags, counts);
    }

    /// Room for the slots and flags of a list of `len` slots: the arrays of the list
    /// before the current one, their stale contents left for `carry_rows` to overwrite.
    pub(super) fn spare_slots(&mut self, len: usize) -> (Vec<Slot>, Vec<u8>) {
        let (mut slots, mut flags) = std::mem::take(&mut self.spare);
        slots.resize(len, Slot::default());
        flags.resize(len, 0);
        (slots, flags)
    }

    /// The slots and flags of rows `rows` of the next `list` (`slots`/`flags` hold just
    /// those rows' slots): the pair constants, and the springs and bonds carried from the
    /// current list by a merge walk of the rows. Rows are independent, so the team fills
    /// them in parallel. Returns the history flags of those rows before and after, for
    /// `lost_history`.
    pub(super) fn carry_rows(
        &self,
        list: &NeighborList,
        rows: Range<usize>,
        slots: &mut [Slot],
        flags: &mut [u8],
    ) -> (usize, usize) {
        let base = list.start[rows.start] as usize;
        let mut map = vec![u32::MAX; slots.len()];
        list.map_rows_from(&self.list, rows.clone(), &mut map);
        let old = &self.list;
        let carried = if rows.end < old.start.len() {
            let old_slots = old.start[rows.start] as usize..old.start[rows.end] as usize;
            self.flags[old_slots].iter().filter(|&&f| f & CONTACT_FLAGS != 0).count()
        } else {
            0
        };
        let wet = &self.p.wet;
        let mut kept = 0;
        for (q, (slot, flag)) in slots.iter_mut().zip(flags.iter_mut()).enumerate() {
            let s = base + q;
            let (i, j) = (list.owner[s] as usize, list.nbr[s] as usize);
            let wetpair = wet[i] && wet[j];
            *slot = Slot { c: self.pair_table.get(i, j, self), ..Default::default() };
            let mut fl = OUT_ZERO | if wetpair { WETPAIR } else { 0 };
            let m = map[q];
            if m != u32::MAX {
                let o = &self.slots[m as usize];
                slot.xi = o.xi;
                slot.roll = o.roll;
                slot.vb = o.vb;
                slot.bridge = o.bridge;
                fl |= self.flags[m as usize] & CONTACT_FLAGS;
                if fl & WETPAIR == 0 {
                    fl &= !BOND;
                }
            }
            kept += (fl & CONTACT_FLAGS != 0) as usize;
            *flag = fl;
        }
        (carried, kept)
    }

    /// Make `list` current with the slots and flags `carry_rows` made for it; `counts`
    /// are the history flags (carried, kept) summed over all rows.
    pub(super) fn finish_install(
        &mut self,
        mut list: NeighborList,
        slots: Vec<Slot>,
        flags: Vec<u8>,
        counts: (usize, usize),
    ) {
        list.builds = self.list.builds + 1;
        self.lost_history += counts.0.saturating_sub(counts.1) as u64;
        self.spare = (std::mem::replace(&mut self.slots, slots), std::mem::replace(&mut self.flags, flags));
        // Every slot starts as OUT_ZERO, its output zero (the gather may add every slot's).
        self.out.clear();
        self.out.resize(list.len(), SlotOut::default());
        // The pairs with history (springs, bonds) are about those the law will run for.
        // Gathering by them pays where they are few (10-14 % of the listed pairs in the
        // dry, paper-mm and quick drums); in the all-wet drum (93 %) recording them costs
        // what it saves.
        // A rolling law's torques are summed from the hits alone.
        self.gather_by_hits = self.params.rolls() || self.gather_override.unwrap_or(2 * counts.1 < list.len());

        let n = self.len();
        let t = self.config.threads.max(1);
        // Balance the team by the work of a particle: its slots (both ends) plus itself.
        self.bounds = balanced_bounds(
            (0..n).map(|i| (list.start[i + 1] - list.start[i] + list.rstart[i + 1] - list.rstart[i]) as u64 + 4),
            n,
            t,
        );
        self.list = list;
    }

    /// Permute the particles into cell order (memory locality), carrying every
    /// per-particle array and the current list's history along.
    pub(super) fn reorder(&mut self) {
        let n = self.len();
        // Cells without the skin, so that the order does not depend on it either.
        let grid = CellGrid::new(&SearchInput { skin: 0.0, ..self.search_input() });
        let mut perm: Vec<u32> = (0..n as u32).collect();
        perm.sort_by_key(|&i| (grid.key(self.p.pos[i as usize]), i));
        let mut inv = vec![0u32; n];
        for (a, &i) in perm.iter().enumerate() {
            inv[i as usize] = a as u32;
        }
        fn apply<T: Clone>(v: &mut Vec<T>, perm: &[u32]) {
            *v = perm.iter().map(|&i| v[i as usize].clone()).collect();
        }
        let p = &mut self.p;
        apply(&mut p.id, &perm);
        apply(&mut p.pos, &perm);
        apply(&mut p.vel, &perm);
        apply(&mut p.omega, &perm);
        apply(&mut p.radius, &perm);
        apply(&mut p.wet, &perm);
        apply(&mut self.mass, &perm);
        apply(&mut self.inv_mass, &perm);
        apply(&mut self.inv_inertia, &perm);
        apply(&mut self.liquid, &perm);
        apply(&mut self.wall_c, &perm);
        apply(&mut self.force, &perm);
        apply(&mut self.torque, &perm);
        apply(&mut self.nbonds, &perm);
        apply(&mut self.share, &perm);
        apply(&mut self.wall_hist, &perm);
        if !self.wall_near.is_empty() {
            apply(&mut self.wall_near, &perm);
        }
        if !self.pair_table.class.is_empty() {
            apply(&mut self.pair_table.class, &perm);
        }
        // The old list in the new numbering, rows sorted again; a pair whose ends swap
        // roles sees its spring from the other side (xi -> -xi).
        let old = std::mem::take(&mut self.list);
        let mut pairs: Vec<(u32, u32, u32, bool)> = old
            .pairs()
            .into_iter()
            .enumerate()
            .map(|(s, (i, j))| {
                let (a, b) = (inv[i as usize], inv[j as usize]);
                if a < b {
                    (a, b, s as u32, false)
                } else {
                    (b, a, s as u32, true)
                }
            })
            .collect();
        pairs.sort_unstable();
        let mut lens = vec![0u32; n];
        for p in &pairs {
            lens[p.0 as usize] += 1;
        }
        let nbr: Vec<u32> = pairs.iter().map(|p| p.1).collect();
        let mut renumbered = NeighborList::assemble(&lens, &[&nbr], &self.p.pos);
        renumbered.builds = old.builds;
        self.slots = pairs
            .iter()
            .map(|&(_, _, s, flip)| {
                let mut slot = self.slots[s as usize];
                if flip {
                    // Seen from the other member: the spring and the rolling torque turn.
                    (slot.xi, slot.roll) = (-slot.xi, -slot.roll);
                }
                slot
            })
            .collect();
        self.flags = pairs.iter().map(|&(_, _, s, _)| self.flags[s as usize]).collect();
        self.list = renumbered;
    }

    /// The list object is kept but the partition is recomputed for a new team size.
    pub(super) fn install_list_keeping(&mut self, list: NeighborList) {
        let n = self.len();
        self.bounds = balanced_bounds(
            (0..n).map(|i| {
                (list.start.get(i + 1).unwrap_or(&0) - list.start.get(i).unwrap_or(&0)) as u64
                    + (list.rstart.get(i + 1).unwrap_or(&0) - list.rstart.get(i).unwrap_or(&0)) as u64
                    + 4
            }),
            n,
            self.config.threads,
        );
        self.list = list;
    }
}
