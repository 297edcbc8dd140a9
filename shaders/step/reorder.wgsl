// ---- re-sorting the particles by cell (every numerics.reorder_steps steps, with a build) ----

// Each cell's items by index, so that the new order does not depend on the order the
// scatter's atomics came in (same bits run after run). A cell holds a few particles.
@compute @workgroup_size(64)
fn sort_cells(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= E.cells) {
        return;
    }
    let a = cell_start[c];
    let b = cell_start[c + 1u];
    for (var s = a + 1u; s < b; s++) {
        let v = cell_items[s];
        var t = s;
        while (t > a && cell_items[t - 1u] > v) {
            cell_items[t] = cell_items[t - 1u];
            t -= 1u;
        }
        cell_items[t] = v;
    }
}

// Particle s of the new order is cell_items[s] of the old (its member's items fill its
// own range of indices): its state into `moved`. A member that does not re-sort at this
// step keeps its order.
@compute @workgroup_size(WG)
fn permute(@builtin(global_invocation_id) id: vec3<u32>) {
    let s = id.x;
    let n = n_particles();
    if (s >= n) {
        return;
    }
    enter(s);
    let o = select(s, cell_items[s], build_mode() == 2u);
    let m = s * PERMUTED;
    moved[m] = pos[o];
    moved[m + 1u] = vec4<preal>(vel[o]);
    moved[m + 2u] = vec4<preal>(omg[o]);
    moved[m + 3u] = vec4<preal>(frc[o]);
    moved[m + 4u] = vec4<preal>(trq[o]);
    moved[m + 5u] = vec4<preal>(props[o]);
    for (var q = 0u; q < 4u; q++) {
        moved[m + 6u + q] = vec4<preal>(wall_hist[o * 4u + q]);
        if (ROLLING != ROLLING_NONE) {
            moved[m + 10u + q] = vec4<preal>(wall_roll[o * 4u + q]);
        }
    }
    moved_u[o] = s;
    moved_u[n + s] = orig[o];
}

// ... and back, now in the new order (after every invocation has read the old).
@compute @workgroup_size(WG)
fn permute_commit(@builtin(global_invocation_id) id: vec3<u32>) {
    let s = id.x;
    let n = n_particles();
    if (s >= n) {
        return;
    }
    let m = s * PERMUTED;
    pos[s] = moved[m];
    vel[s] = vec4<real>(moved[m + 1u]);
    omg[s] = vec4<real>(moved[m + 2u]);
    frc[s] = vec4<real>(moved[m + 3u]);
    trq[s] = vec4<real>(moved[m + 4u]);
    props[s] = vec4<real>(moved[m + 5u]);
    for (var q = 0u; q < 4u; q++) {
        wall_hist[s * 4u + q] = vec4<real>(moved[m + 6u + q]);
        if (ROLLING != ROLLING_NONE) {
            wall_roll[s * 4u + q] = vec4<real>(moved[m + 10u + q]);
        }
    }
    orig[s] = moved_u[n + s];
}
