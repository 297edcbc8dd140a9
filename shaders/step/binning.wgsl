// ---- binning: count -> prefix sum -> scatter (a counting sort by cell) ----

// A position's cell in the current member's grid (P) ...
fn cell_coord(x: vec3<preal>) -> vec3<u32> {
    let c = (x - P.grid.xyz) / P.grid.w;
    let d = P.dims.xyz;
    return vec3<u32>(clamp(vec3<i32>(floor(c)), vec3<i32>(0), vec3<i32>(d) - vec3<i32>(1)));
}

// ... and the cell's index: the member's cells come after the earlier members'.
fn cell_index(c: vec3<u32>) -> u32 {
    return P.ens.y + (c.z * P.dims.y + c.y) * P.dims.x + c.x;
}

@compute @workgroup_size(WG)
fn count_cells(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    enter(i);
    atomicAdd(&cell_count[cell_index(cell_coord(pos[i].xyz))], 1u);
}

var<workgroup> partial: array<u32, 256>;

// One workgroup: exclusive prefix sum of the counts into cell_start; the counts become
// the scatter cursors.
@compute @workgroup_size(256)
fn scan_cells(@builtin(local_invocation_id) lid: vec3<u32>) {
    let ncell = E.cells;
    let per = (ncell + 255u) / 256u;
    let a = min(lid.x * per, ncell);
    let b = min(a + per, ncell);
    var s = 0u;
    for (var c = a; c < b; c++) {
        s += atomicLoad(&cell_count[c]);
    }
    partial[lid.x] = s;
    workgroupBarrier();
    // Hillis-Steele scan of the 256 partial sums.
    for (var off = 1u; off < 256u; off <<= 1u) {
        var t = 0u;
        if (lid.x >= off) {
            t = partial[lid.x - off];
        }
        workgroupBarrier();
        partial[lid.x] += t;
        workgroupBarrier();
    }
    var run = partial[lid.x] - s;
    for (var c = a; c < b; c++) {
        let n = atomicLoad(&cell_count[c]);
        cell_start[c] = run;
        atomicStore(&cell_count[c], run);
        run += n;
    }
    if (lid.x == 255u) {
        cell_start[ncell] = partial[255];
    }
}

@compute @workgroup_size(WG)
fn scatter(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    enter(i);
    let slot = atomicAdd(&cell_count[cell_index(cell_coord(pos[i].xyz))], 1u);
    cell_items[slot] = i;
}
