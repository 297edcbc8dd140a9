// The GPU engine's step, one entry point per phase (appended to laws.wgsl when the module
// is built). In `real` (f32, or f64 where the adapter has SHADER_F64: the prelude file
// real_f32.wgsl or real_f64.wgsl, chosen at start-up), positions relative to the drum
// centre. Specialised at pipeline creation by override constants (WET, DRUM, K) rather
// than by run-time branches.
//
// Per step: kick_drift -> decide -> [count_cells -> scan_cells -> scatter ->
// [sort_cells -> permute -> permute_commit] -> build -> commit] (indirect: zero
// workgroups unless some particle moved half the skin; the re-sort only at every
// REORDER_EVERY-th build) -> bond_update (WET: bonds and their counts) -> forces (gather per
// particle, walls, gravity); the second half kick is fused into the next step's
// kick_drift (and a submission ends with `kick`). No float atomics: forces are gathered
// per particle from full neighbour lists sorted by index, so the sums have a fixed order.

override WET: bool = true;
override DRUM: bool = true;
override K: u32 = 32u;
// invocations a workgroup of the per-particle kernels (the host dispatches n / WG groups)
override WG: u32 = 64u;           // neighbour slots per particle (at most KMAX)
const KMAX: u32 = 64u;
override CLAMP_NORMAL: bool = false;
override EXPONENTIAL: bool = true;
// Re-sort the particle arrays by cell every this many list builds (0 = never).
override REORDER_EVERY: u32 = 10u;

struct Params {
    gravity: vec4<real>,     // xyz
    // kn, kt, gamma_n, gamma_t
    contact: vec4<real>,
    // friction, kappa, theta, viscosity
    liquid: vec4<real>,
    // delta0, lambda_c, dt, half skin^2
    misc: vec4<real>,
    // drum: apothem, half chord, half length, facet angle
    drum: vec4<real>,
    // drum: omega, phase at the submission's first step, omega*dt, circle radius^2
    drum2: vec4<real>,
    // grid origin xyz, cell size
    grid: vec4<real>,
    // unused, skin, unused, unused
    reach: vec4<real>,
    // grid dims xyz, number of particles (last: the same offsets in f32 and f64)
    dims: vec4<u32>,
}


@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<real>>;    // xyz, radius
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<real>>;    // xyz, 1/m
@group(0) @binding(3) var<storage, read_write> omg: array<vec4<real>>;    // xyz, 1/I
@group(0) @binding(4) var<storage, read_write> frc: array<vec4<real>>;
@group(0) @binding(5) var<storage, read_write> trq: array<vec4<real>>;
@group(0) @binding(6) var<storage, read_write> refp: array<vec4<real>>;
@group(0) @binding(7) var<storage, read_write> props: array<vec4<real>>; // mass, liquid, wall gn, wall gt
// ctrl: 0 some particle moved past half the skin (1) or not (0), 1 first unstable
// (index << 2 | code, or ~0), 2 overflowed lists, 4 compacted bonds, 5 this build
// re-sorts (1) or not (0), 6 re-sorts, 13 builds

@group(0) @binding(8) var<storage, read_write> ctrl: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read_write> cell_count: array<atomic<u32>>;
@group(0) @binding(10) var<storage, read_write> cell_start: array<u32>;
@group(0) @binding(11) var<storage, read_write> cell_items: array<u32>;
// The lists, K slots a particle: a slot holds j (bits 0-29) and the pair's CONTACT and
// BOND flags (bits 30, 31). A rebuild writes the new_ arrays from the current ones and
// `commit` copies them back: two arrays of one list, not one of two, so that no binding
// is larger than one list's springs (16 K bytes a particle).
@group(0) @binding(12) var<storage, read_write> nbr_count: array<u32>;
@group(0) @binding(13) var<storage, read_write> nbr: array<u32>;
@group(0) @binding(14) var<storage, read_write> hist: array<vec4<real>>;  // spring xyz, bond liquid
@group(0) @binding(15) var<storage, read_write> new_count: array<u32>;
@group(0) @binding(16) var<storage, read_write> new_nbr: array<u32>;
@group(0) @binding(17) var<storage, read_write> new_hist: array<vec4<real>>;
@group(0) @binding(20) var<storage, read_write> nbonds: array<u32>;
@group(0) @binding(21) var<storage, read_write> wall_hist: array<vec4<real>>; // 4 per particle: xi, wall index
// The drum's turn, from the host in f64: (cos, sin) of its phase at step s of the
// submission at index s, and of facet k's angle in the drum at TURN_FACETS + k; a facet's
// normal is their product, so the kernels need no sine or cosine.
@group(0) @binding(18) var<storage, read> turn: array<vec2<real>>;
// The re-sort (`permute`, `permute_commit`): the moved particles' vec4s, PERMUTED a
// particle, before they are copied back; `moved_u` the inverse permutation (old index ->
// new, first n) and the moved `orig` (next n); `orig` the index each particle had when
// the engine was made (the host maps its outputs through it).
@group(0) @binding(19) var<storage, read_write> moved: array<vec4<real>>;
@group(0) @binding(22) var<storage, read_write> moved_u: array<u32>;
@group(0) @binding(23) var<storage, read_write> orig: array<u32>;
const PERMUTED: u32 = 10u;
// Steps of the submission done (written by `decide` alone, zeroed by the host at each
// submission): a plain load for every invocation, where an atomic one cost more.
@group(0) @binding(24) var<storage, read_write> clock: array<u32>;

// The rebuild's indirect dispatch sizes (particles, cells, one group), written by
// `decide` only: it is bound in group 1, which only decide's pipeline layout has, so
// the buffer is never storage and indirect in the same dispatch.
@group(1) @binding(0) var<storage, read_write> args: array<u32>;
// Bonds compacted for the host at granule samples: (i, j) engine indices, i < j, in
// whatever order the invocations reach them (the host sorts); ctrl[4] counts them.
@group(1) @binding(1) var<storage, read_write> bond_out: array<u32>;

const CONTACT: u32 = 0x40000000u;
const BOND: u32 = 0x80000000u;
const JMASK: u32 = 0x3fffffffu;
// A wall spring's w: the wall's index (facets, then the two end planes), or NO_WALL.
const NO_WALL: real = -1.0;

fn n_particles() -> u32 {
    return P.dims.w;
}

// First slot of particle i's row.
fn row_base(i: u32) -> u32 {
    return i * K;
}

// ---- integration ----

@compute @workgroup_size(WG)
fn kick_drift(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    let dt = P.misc.z;
    let half = 0.5 * dt;
    var v = vel[i];
    var w = omg[i];
    // The previous step's second half kick, except at a submission's first step (the
    // previous submission ended with `kick`); two separate adds, as unfused.
    if (clock[0] > 0u) {
        v = vec4<real>(v.xyz + half * v.w * frc[i].xyz, v.w);
        w = vec4<real>(w.xyz + half * w.w * trq[i].xyz, w.w);
    }
    v = vec4<real>(v.xyz + half * v.w * frc[i].xyz, v.w);
    w = vec4<real>(w.xyz + half * w.w * trq[i].xyz, w.w);
    let p = pos[i];
    let dx = dt * v.xyz;
    let x = p.xyz + dx;
    vel[i] = v;
    omg[i] = w;
    pos[i] = vec4<real>(x, p.w);
    var code = 0u;
    // NaN compares false with everything.
    if (!(abs(x.x) < 3.0e38 && abs(x.y) < 3.0e38 && abs(x.z) < 3.0e38 && abs(w.x) < 3.0e38)) {
        code = 1u;
    } else if (dot(dx, dx) > p.w * p.w) {
        code = 2u;
    } else if (DRUM && (x.x * x.x + x.z * x.z > P.drum2.w || abs(x.y) > P.drum.z)) {
        code = 3u;
    }
    if (code != 0u) {
        atomicMin(&ctrl[1], (i << 2u) | code);
    }
    // Some particle moved past half the skin since the build: rebuild. Rare, so a
    // store only then (atomics on one address from every invocation were a tenth of
    // the step on lavapipe).
    let m = x - refp[i].xyz;
    if (dot(m, m) > P.misc.w) {
        atomicStore(&ctrl[0], 1u);
    }
}

// One thread: whether to rebuild, as indirect dispatch arguments.
@compute @workgroup_size(1)
fn decide() {
    let rebuild = atomicLoad(&ctrl[0]) != 0u;
    atomicStore(&ctrl[0], 0u);
    clock[0] += 1u;
    var groups = 0u;
    var cells = 0u;
    var one = 0u;
    if (rebuild) {
        groups = (n_particles() + WG - 1u) / WG;
        cells = (P.dims.x * P.dims.y * P.dims.z + 64u) / 64u;
        one = 1u;
        atomicAdd(&ctrl[13], 1u);
    }
    // Every REORDER_EVERY-th build re-sorts the particles by cell first.
    var sort_groups = 0u;
    var cell_groups = 0u;
    var reorder = 0u;
    if (groups > 0u && REORDER_EVERY > 0u && atomicLoad(&ctrl[13]) % max(REORDER_EVERY, 1u) == 0u) {
        sort_groups = groups;
        cell_groups = cells;
        reorder = 1u;
        atomicAdd(&ctrl[6], 1u);
    }
    atomicStore(&ctrl[5], reorder);
    // Byte offsets 0, 12, 24, 36, 48 on the host.
    set_groups(0u, groups);
    set_groups(3u, cells);
    set_groups(6u, one);
    set_groups(9u, sort_groups);
    set_groups(12u, cell_groups);
}

// One indirect dispatch's arguments: x workgroups by 1 by 1.
fn set_groups(at: u32, x: u32) {
    args[at] = x;
    args[at + 1u] = 1u;
    args[at + 2u] = 1u;
}

// ---- binning: count -> prefix sum -> scatter (a counting sort by cell) ----

fn cell_coord(x: vec3<real>) -> vec3<u32> {
    let c = (x - P.grid.xyz) / P.grid.w;
    let d = P.dims.xyz;
    return vec3<u32>(clamp(vec3<i32>(floor(c)), vec3<i32>(0), vec3<i32>(d) - vec3<i32>(1)));
}

fn cell_index(c: vec3<u32>) -> u32 {
    return (c.z * P.dims.y + c.y) * P.dims.x + c.x;
}

@compute @workgroup_size(WG)
fn count_cells(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    atomicAdd(&cell_count[cell_index(cell_coord(pos[i].xyz))], 1u);
}

var<workgroup> partial: array<u32, 256>;

// One workgroup: exclusive prefix sum of the counts into cell_start; the counts become
// the scatter cursors.
@compute @workgroup_size(256)
fn scan_cells(@builtin(local_invocation_id) lid: vec3<u32>) {
    let ncell = P.dims.x * P.dims.y * P.dims.z;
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
    let slot = atomicAdd(&cell_count[cell_index(cell_coord(pos[i].xyz))], 1u);
    cell_items[slot] = i;
}

// ---- re-sorting the particles by cell (every REORDER_EVERY-th build) ----

// Each cell's items by index, so that the new order does not depend on the order the
// scatter's atomics came in (same bits run after run). A cell holds a few particles.
@compute @workgroup_size(64)
fn sort_cells(@builtin(global_invocation_id) id: vec3<u32>) {
    let c = id.x;
    if (c >= P.dims.x * P.dims.y * P.dims.z) {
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

// Particle s of the new order is cell_items[s] of the old: its state into `moved`.
@compute @workgroup_size(WG)
fn permute(@builtin(global_invocation_id) id: vec3<u32>) {
    let s = id.x;
    let n = n_particles();
    if (s >= n) {
        return;
    }
    let o = cell_items[s];
    let m = s * PERMUTED;
    moved[m] = pos[o];
    moved[m + 1u] = vel[o];
    moved[m + 2u] = omg[o];
    moved[m + 3u] = frc[o];
    moved[m + 4u] = trq[o];
    moved[m + 5u] = props[o];
    for (var q = 0u; q < 4u; q++) {
        moved[m + 6u + q] = wall_hist[o * 4u + q];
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
    vel[s] = moved[m + 1u];
    omg[s] = moved[m + 2u];
    frc[s] = moved[m + 3u];
    trq[s] = moved[m + 4u];
    props[s] = moved[m + 5u];
    for (var q = 0u; q < 4u; q++) {
        wall_hist[s * 4u + q] = moved[m + 6u + q];
    }
    orig[s] = moved_u[n + s];
}

// ---- neighbour lists with a Verlet skin, history carried over ----


// Pairs are listed within contact range plus the skin; a bond forms only at contact,
// so the only pairs that interact farther apart are existing bonds, which `build`
// keeps from the old rows until they break. (Listing every wet pair within its largest
// rupture distance instead needs about 100 slots a particle in a dense wet bed.)
fn cutoff(i: u32, j: u32) -> real {
    return pos[i].w + pos[j].w + P.reach.y;
}

// Insert j into the sorted row unless it is there; false when the row is full.
fn insert_sorted(list: ptr<function, array<u32, KMAX>>, n: ptr<function, u32>, j: u32) -> bool {
    var k = *n;
    while (k > 0u && (*list)[k - 1u] > j) {
        k -= 1u;
    }
    if (k > 0u && (*list)[k - 1u] == j) {
        return true;
    }
    if (*n >= K) {
        return false;
    }
    var m = *n;
    while (m > k) {
        (*list)[m] = (*list)[m - 1u];
        m -= 1u;
    }
    (*list)[k] = j;
    *n += 1u;
    return true;
}

@compute @workgroup_size(WG)
fn build(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    // After a re-sort the cells hold the new indices in order, and cell_items[s] is the
    // old index of particle s: the old rows are found through it.
    let reordering = atomicLoad(&ctrl[5]) == 1u;
    let xi = pos[i].xyz;
    let c = vec3<i32>(cell_coord(xi));
    let d = vec3<i32>(P.dims.xyz);
    var list: array<u32, KMAX>;
    var n = 0u;
    var overflow = false;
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
                    if (dot(dd, dd) < cut * cut && !insert_sorted(&list, &n, j)) {
                        overflow = true;
                    }
                }
            }
        }
    }
    // Existing bonds stay listed until they break.
    let old_i = select(i, cell_items[i], reordering);
    let base = row_base(old_i);
    let old_n = nbr_count[old_i];
    for (var q = 0u; q < old_n; q++) {
        let s = nbr[base + q];
        let j = select(s & JMASK, moved_u[s & JMASK], reordering);
        if ((s & BOND) != 0u && !insert_sorted(&list, &n, j)) {
            overflow = true;
        }
    }

    if (overflow) {
        atomicAdd(&ctrl[2], 1u);
    }
    // Carry springs and bonds over: each new pair looked up (by its old index) in the
    // old row, which is sorted by that index.
    let new_base = row_base(i);
    for (var k = 0u; k < n; k++) {
        let j = list[k];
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
            new_nbr[new_base + k] = j | (nbr[base + lo] & ~JMASK);
            new_hist[new_base + k] = hist[base + lo];
        } else {
            new_nbr[new_base + k] = j;
            new_hist[new_base + k] = vec4<real>(0.0);
        }
    }
    new_count[i] = n;

    refp[i] = pos[i];
    // Leave the cell counts at zero for the next rebuild (a cell per thread, strided).
    let ncell = P.dims.x * P.dims.y * P.dims.z;
    for (var c = i; c <= ncell; c += n_particles()) {
        atomicStore(&cell_count[c], 0u);
    }
}

// The rebuilt rows become the current ones (after every row was built from the old).
@compute @workgroup_size(WG)
fn commit(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    let base = row_base(i);
    let n = new_count[i];
    nbr_count[i] = n;
    for (var k = 0u; k < n; k++) {
        nbr[base + k] = new_nbr[base + k];
        hist[base + k] = new_hist[base + k];
    }
}

// ---- capillary bonds (docs/model.md 4 a-b) ----

@compute @workgroup_size(WG)
fn bond_update(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (!WET || i >= n_particles()) {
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
        let delta = length(q.xyz - p.xyz) - p.w - q.w;
        let vb = hist[base + k].w;
        if ((f & BOND) != 0u) {
            if (vb > 0.0 && delta > rupture_distance(P.liquid.z, vb)) {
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

// ---- forces: pairs (gathered), walls, gravity ----

// The laws' parameters from the uniform block (src/model/laws.rs LawParams).
fn law_params() -> LawParams {
    return LawParams(P.contact.x, P.contact.y, P.contact.z, P.liquid.x, P.liquid.y, P.liquid.w, P.misc.x,
                     P.misc.z, EXPONENTIAL, CLAMP_NORMAL);
}

struct ForceTorque {
    f: vec3<real>,
    // for pairs: sum of n x Ft (the torque is the radius times it); for walls the torque
    t: vec3<real>,
}

// Particle i's row of the list: the combined pair law (`pair_force`) for each listed
// pair within reach, the springs, contact flags and bond volumes written back; summed in
// the row's order (sorted by j), so the sum is the same at every launch.
fn pair_sum(i: u32, law: LawParams) -> ForceTorque {
    let pi = pos[i];
    let vi = vel[i];
    let wi = omg[i];
    let mass = props[i].x;
    var out = ForceTorque(vec3<real>(0.0), vec3<real>(0.0));
    let base = row_base(i);
    for (var k = 0u; k < nbr_count[i]; k++) {
        var fl = nbr[base + k];
        let j = fl & JMASK;
        let pj = pos[j];
        let bonded = WET && (fl & BOND) != 0u;
        let dd = pj.xyz - pi.xyz;
        let rsum = pi.w + pj.w;
        if (dot(dd, dd) >= rsum * rsum && !bonded) {
            // Apart and unbonded: the spring is deleted (docs/model.md 3).
            if ((fl & CONTACT) != 0u) {
                nbr[base + k] = fl & ~CONTACT;
                hist[base + k] = vec4<real>(0.0, 0.0, 0.0, hist[base + k].w);
            }
            continue;
        }
        let kin = pair_kinematics(pi.xyz, pj.xyz, vi.xyz, vel[j].xyz, wi.xyz, omg[j].xyz, pi.w, pj.w);
        let meff = effective_mass(mass, props[j].x);
        let c = PairConstants(meff, effective_damping(law.gamma_n, meff, law.dt, EXPONENTIAL),
                              effective_damping(P.contact.w, 2.0 / 7.0 * meff, law.dt, EXPONENTIAL), sqrt(pi.w * pj.w));
        var h = hist[base + k];
        var bridge = Bridge(0.0, 1.0);
        if (bonded) {
            let vb = bond_volume(props[i].y, nbonds[i], props[j].y, nbonds[j]);
            h.w = vb;
            let rmin = min(pi.w, pj.w);
            let rmax = max(pi.w, pj.w);
            let rh = 2.0 * rmin * rmax / (rmin + rmax);
            bridge = Bridge(rupture_distance(P.liquid.z, vb), capillary_lambda(P.misc.y, rmax / rmin, vb, rh));
        }
        let pf = pair_force(law, kin, c, bonded, bridge, h.xyz);
        fl = select(fl & ~CONTACT, fl | CONTACT, pf.contact);
        hist[base + k] = vec4<real>(pf.xi, h.w);
        nbr[base + k] = fl;
        out.f += -pf.f_normal * kin.n + pf.ft;
        out.t += cross(kin.n, pf.ft);
    }
    return out;
}

// One wall contact (docs/model.md 8: the contact law with the wall's velocity at the
// contact point and m_eff = m_i), its spring from the previous step's entry of this wall.
fn wall_contact(i: u32, law: LawParams, wall: u32, n: vec3<real>, delta: real, x: vec3<real>, v: vec3<real>,
                w: vec3<real>, radius: real, out_slot: u32) -> ForceTorque {
    let lever = radius * n;
    let cp = x + lever;
    let omega = P.drum2.x;
    let vw = vec3<real>(omega * cp.z, 0.0, -omega * cp.x);
    let u = (v + cross(w, lever)) - vw;
    let vn = dot(u, n);
    let ut = u - vn * n;
    let pr = props[i];
    var old = vec3<real>(0.0);
    for (var q = 0u; q < WALL_SLOTS; q++) {
        let h = wall_hist[i * WALL_SLOTS + q];
        if (h.w == real(wall)) {
            old = h.xyz;
        }
    }
    let k = contact_force(law, n, delta, ut, vn, pr.z, pr.w, old);
    wall_hist_next[out_slot] = vec4<real>(k.xi, real(wall));
    return ForceTorque(-k.fnc * n + k.ft, cross(lever, k.ft));
}

var<private> wall_hist_next: array<vec4<real>, 4>;

// The walls particle i touches at this step of the submission (`drum_contacts`), their
// springs kept in its WALL_SLOTS history entries.
fn wall_sum(i: u32, law: LawParams) -> ForceTorque {
    let p = pos[i];
    let d = DrumShape(P.drum.x, P.drum.y, P.drum.z, P.drum.w);
    let s_now = clock[0];
    let c = drum_contacts(d, p.xyz, p.w, P.drum2.y + real(s_now) * P.drum2.z, turn[s_now]);
    var out = ForceTorque(vec3<real>(0.0), vec3<real>(0.0));
    for (var q = 0u; q < c.count; q++) {
        let wf = wall_contact(i, law, c.wall[q], c.n[q], c.delta[q], p.xyz, vel[i].xyz, omg[i].xyz, p.w, q);
        out.f += wf.f;
        out.t += wf.t;
    }
    // Entries fill from the first, so the old ones end at the first NO_WALL: a
    // particle away from the walls reads one entry and writes none.
    for (var q = 0u; q < WALL_SLOTS; q++) {
        if (q < c.count) {
            wall_hist[i * WALL_SLOTS + q] = wall_hist_next[q];
        } else if (wall_hist[i * WALL_SLOTS + q].w != NO_WALL) {
            wall_hist[i * WALL_SLOTS + q] = vec4<real>(0.0, 0.0, 0.0, NO_WALL);
        } else {
            break;
        }
    }
    return out;
}

// The CPU's `forces` and `gather` in one kernel: gravity, the pair sum, the walls.
@compute @workgroup_size(WG)
fn forces(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    let law = law_params();
    let pairs = pair_sum(i, law);
    var f = props[i].x * P.gravity.xyz + pairs.f;
    var t = pos[i].w * pairs.t;
    if (DRUM) {
        let walls = wall_sum(i, law);
        f += walls.f;
        t += walls.t;
    }
    frc[i] = vec4<real>(f, 0.0);
    trq[i] = vec4<real>(t, 0.0);
}

// The second half kick, after every particle's forces (which read the neighbours'
// half-step velocities) are done.
@compute @workgroup_size(WG)
fn kick(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= n_particles()) {
        return;
    }
    let half = 0.5 * P.misc.z;
    let v = vel[i];
    let w = omg[i];
    vel[i] = vec4<real>(v.xyz + half * v.w * frc[i].xyz, v.w);
    omg[i] = vec4<real>(w.xyz + half * w.w * trq[i].xyz, w.w);
}

// The bond list for the host (granule labelling): each bond once, from its smaller end.
// Room for n K / 2 bonds, the most the rows can hold.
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
            let at = atomicAdd(&ctrl[4], 1u);
            bond_out[2u * at] = i;
            bond_out[2u * at + 1u] = j;
        }
    }
}
