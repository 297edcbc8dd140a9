// ---- neighbour lists with a Verlet skin, history carried over ----

// One thread: which members rebuild (those with a particle past half the skin, and at
// the steps of `decide`'s RESORT variant those the host marked as due to re-sort, which
// rebuild whatever moved, as on the CPU), and the rebuild's indirect dispatch arguments.
@compute @workgroup_size(1)
fn decide() {
    clock[0] += 1u;
    let s = clock[0];
    var rebuild = false;
    var resort = false;
    for (var m = 0u; m < E.members; m++) {
        // A retired member (no particles) neither moves nor is due.
        let due = RESORT && ((clock[CLOCK_DUE + 2u * s + m / 32u] >> (m % 32u)) & 1u) != 0u;
        let moved = atomicLoad(&ctrl[member_slot(m, M_MOVED)]) != 0u;
        atomicStore(&ctrl[member_slot(m, M_MOVED)], 0u);
        var mode = 0u;
        if (moved || due) {
            mode = select(1u, 2u, due);
            atomicAdd(&ctrl[member_slot(m, M_BUILDS)], 1u);
            atomicAdd(&ctrl[member_slot(m, M_RESORTS)], select(0u, 1u, due));
        }
        atomicStore(&ctrl[member_slot(m, M_BUILD)], mode);
        rebuild = rebuild || moved || due;
        resort = resort || due;
    }
    var groups = 0u;
    var cells = 0u;
    var one = 0u;
    if (rebuild) {
        groups = (n_particles() + WG - 1u) / WG;
        cells = (E.cells + 64u) / 64u;
        one = 1u;
        atomicAdd(&ctrl[CTRL_BUILDS], 1u);
    }
    // Then the build re-sorts the particles by cell first.
    var sort_groups = 0u;
    var cell_groups = 0u;
    if (resort) {
        sort_groups = groups;
        cell_groups = cells;
        atomicAdd(&ctrl[CTRL_RESORTS], 1u);
    }
    set_groups(ARGS_PARTICLES, groups);
    set_groups(ARGS_CELLS, cells);
    set_groups(ARGS_ONE, one);
    set_groups(ARGS_SORT_PARTICLES, sort_groups);
    set_groups(ARGS_SORT_CELLS, cell_groups);
}

// One indirect dispatch's arguments: x workgroups by 1 by 1.
fn set_groups(at: u32, x: u32) {
    args[at] = x;
    args[at + 1u] = 1u;
    args[at + 2u] = 1u;
}



// Pairs are listed within contact range plus the skin; a bond forms only at contact,
// so the only pairs that interact farther apart are existing bonds, which `build`
// keeps from the old rows until they break. (Listing every wet pair within its largest
// rupture distance instead needs about 100 slots a particle in a dense wet bed.)
fn cutoff(i: u32, j: u32) -> preal {
    return pos[i].w + pos[j].w + P.reach.y;
}

// Insert j into the sorted new row at `base` (its `width` slots of new_nbr) unless it is
// there; false when the row is full. The row lives in the buffer, not in the invocation's
// registers: a large sphere's row holds hundreds of small neighbours.
fn insert_sorted(base: u32, width: u32, n: ptr<function, u32>, j: u32) -> bool {
    var k = *n;
    while (k > 0u && new_nbr[base + k - 1u] > j) {
        k -= 1u;
    }
    if (k > 0u && new_nbr[base + k - 1u] == j) {
        return true;
    }
    if (*n >= width) {
        return false;
    }
    var m = *n;
    while (m > k) {
        new_nbr[base + m] = new_nbr[base + m - 1u];
        m -= 1u;
    }
    new_nbr[base + k] = j;
    *n += 1u;
    return true;
}

// Each particle's new row, for the members that rebuild at this step (every particle is
// binned whenever some member rebuilds, so each member's cell items fill its own range
// of particle indices, and the cells of every member are sound).
@compute @workgroup_size(WG)
fn build(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    enter(i);
    // Leave the cell counts at zero for the next rebuild (a cell per thread, strided).
    for (var c = i; c <= E.cells; c += n_particles()) {
        atomicStore(&cell_count[c], 0u);
    }
    let mode = build_mode();
    if (mode == 0u) {
        return;
    }
    // After a re-sort the cells hold the new indices in order, and cell_items[s] is the
    // old index of particle s: the old rows are found through it.
    let reordering = mode == 2u;
    let xi = pos[i].xyz;
    let c = vec3<i32>(cell_coord(xi));
    let d = vec3<i32>(P.dims.xyz);
    // The particle's row is the same slots before and after a re-sort (found through its
    // index at creation): the old row is read there while the new one is built in new_nbr.
    let base = row_base(i);
    let width = row_width(i);
    var n = 0u;
    // Pairs in reach past the row's end, counted for the capacity message.
    var missed = 0u;
    for (var z = max(c.z - 1, 0); z <= min(c.z + 1, d.z - 1); z++) {
        for (var y = max(c.y - 1, 0); y <= min(c.y + 1, d.y - 1); y++) {
            for (var x = max(c.x - 1, 0); x <= min(c.x + 1, d.x - 1); x++) {
                let cell = cell_index(vec3<u32>(u32(x), u32(y), u32(z)));
                for (var s = cell_start[cell]; s < cell_start[cell + 1u]; s++) {
                    let j = select(cell_items[s], s, reordering);
                    if (j == i) {
                        continue;
                    }
                    let cut = cutoff(i, j);
                    let dd = pos[j].xyz - xi;
                    // Insertion keeps the row sorted by j (a fixed summation order).
                    if (dot(dd, dd) < cut * cut && !insert_sorted(base, width, &n, j)) {
                        missed += 1u;
                    }
                }
            }
        }
    }
    // Existing bonds stay listed until they break.
    let old_i = select(i, cell_items[i], reordering);
    let old_n = nbr_count[old_i];
    for (var q = 0u; q < old_n; q++) {
        let s = nbr[base + q];
        let j = select(s & JMASK, moved_u[s & JMASK], reordering);
        if ((s & BOND) != 0u && !insert_sorted(base, width, &n, j)) {
            missed += 1u;
        }
    }

    if (missed > 0u) {
        atomicAdd(&ctrl[CTRL_OVERFLOW], 1u);
        // The most any row wanted, in thousandths of its width (the host names the
        // gpu_slots that would hold it).
        atomicMax(&ctrl[CTRL_NEED], ((n + missed) * 1000u + width - 1u) / width);
    }
    // Carry springs and bonds over: each new pair looked up (by its old index) in the
    // old row, which is sorted by that index.
    for (var k = 0u; k < n; k++) {
        let j = new_nbr[base + k];
        let key = select(j, cell_items[j], reordering);
        var lo = 0u;
        var hi = old_n;
        while (lo < hi) {
            let mid = (lo + hi) / 2u;
            if ((nbr[base + mid] & JMASK) < key) {
                lo = mid + 1u;
            } else {
                hi = mid;
            }
        }
        if (lo < old_n && (nbr[base + lo] & JMASK) == key) {
            new_nbr[base + k] = j | (nbr[base + lo] & ~JMASK);
            new_hist[base + k] = hist[base + lo];
            if (ROLLING != ROLLING_NONE) {
                new_roll[base + k] = roll[base + lo];
            }
        } else {
            new_nbr[base + k] = j;
            new_hist[base + k] = vec4<real>(0.0);
            if (ROLLING != ROLLING_NONE) {
                new_roll[base + k] = vec4<real>(0.0);
            }
        }
    }
    new_count[i] = n;
    refp[i] = pos[i];
}

// The rebuilt rows become the current ones (after every row was built from the old).
@compute @workgroup_size(WG)
fn commit(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    enter(i);
    if (build_mode() == 0u) {
        return;
    }
    let base = row_base(i);
    let n = new_count[i];
    nbr_count[i] = n;
    for (var k = 0u; k < n; k++) {
        nbr[base + k] = new_nbr[base + k];
        hist[base + k] = new_hist[base + k];
        if (ROLLING != ROLLING_NONE) {
            roll[base + k] = new_roll[base + k];
        }
    }
}
