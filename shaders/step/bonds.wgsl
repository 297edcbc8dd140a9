// ---- capillary bonds (docs/model.md 4 a-b) ----

@compute @workgroup_size(WG)
fn bond_update(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (!WET || !enter_stepping(i)) {
        return;
    }
    // Each particle's bond count (docs/model.md 4 b) in the same pass: its row is its own, and
    // both ends of a pair take the same decision.
    if (props[i].y == 0.0) {
        nbonds[i] = 0u;
        return;
    }
    let base = row_base(i);
    let p = pos[i];
    var c = 0u;
    for (var k = 0u; k < nbr_count[i]; k++) {
        var f = nbr[base + k];
        let j = f & JMASK;
        let q = pos[j];
        if (props[j].y == 0.0) {
            continue;
        }
        // The gap in the positions' precision: a bond forms at contact.
        let delta = length(q.xyz - p.xyz) - p.w - q.w;
        let vb = hist[base + k].w;
        if ((f & BOND) != 0u) {
            if (vb > 0.0 && real(delta) > rupture_distance(real(P.law.theta), vb)) {
                f &= ~BOND;
                hist[base + k].w = 0.0;
            }
        } else if (delta <= 0.0) {
            f |= BOND;
            hist[base + k].w = 0.0;
        }
        nbr[base + k] = f;
        c += select(0u, 1u, (f & BOND) != 0u);
    }
    nbonds[i] = c;
}


// The bond list for the host (granule labelling): each bond once, from its smaller end.
// Room for half the slots of the rows as bonds, the most they can hold.
@compute @workgroup_size(WG)
fn compact_bonds(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    let base = row_base(i);
    for (var k = 0u; k < nbr_count[i]; k++) {
        let s = nbr[base + k];
        let j = s & JMASK;
        if (j > i && (s & BOND) != 0u) {
            let at = atomicAdd(&ctrl[CTRL_BONDS], 1u);
            bond_out[2u * at] = i;
            bond_out[2u * at + 1u] = j;
        }
    }
}
