// A drum's walls from a mesh (MESH): the twin of src/model/mesh.rs's `contacts`, `gap`,
// `keep` and `closest`, in the positions' precision, held equal by tests/gpu_engine.rs.
// The triangles, in the drum frame, as vec4 rows (`mesh_tri`, each two vec2s of `turn`
// from E.mesh_at): two header rows (the bins' corner and cell, their dims and where the
// items start in the bins), then four a triangle (corner a and its patch, edges e1 and e2,
// outward unit normal). The bins (`mesh_bins`, `member_of` after the particles): each
// cell's first item (cells + 1 of them), then the items (triangle indices).

fn mesh_tri(k: u32) -> vec4<preal> {
    let at = E.mesh_at + 2u * k;
    return vec4<preal>(turn[at], turn[at + 1u]);
}

fn mesh_bins(k: u32) -> u32 {
    return member_of[E.n + k];
}

struct MeshGap {
    hit: bool,
    delta: preal,
    n: vec3<preal>,
}

// The walls a sphere touches, kept by `keep_wall` (at most WALL_SLOTS: the deepest).
var<private> mesh_wall: array<u32, 4>;
var<private> mesh_delta: array<preal, 4>;
var<private> mesh_n: array<vec3<preal>, 4>;
var<private> mesh_count: u32;

// A lab point in the drum frame, `rot` the (cos, sin) of the drum's phase.
fn to_drum(x: vec3<preal>, rot: vec2<preal>) -> vec3<preal> {
    return vec3<preal>(x.x * rot.x - x.z * rot.y, x.y, x.x * rot.y + x.z * rot.x);
}

// A drum-frame vector in the lab.
fn to_lab(v: vec3<preal>, rot: vec2<preal>) -> vec3<preal> {
    return vec3<preal>(v.x * rot.x + v.z * rot.y, v.y, -v.x * rot.y + v.z * rot.x);
}

// The items of the cell holding p: (first, end) in mesh_bins, empty outside the grid.
fn mesh_cell(p: vec3<preal>) -> vec2<u32> {
    let lo = mesh_tri(0);
    let dims = mesh_tri(1);
    let c = (p - lo.xyz) / lo.w;
    if (c.x < 0.0 || c.y < 0.0 || c.z < 0.0 || c.x >= dims.x || c.y >= dims.y || c.z >= dims.z) {
        return vec2<u32>(0u, 0u);
    }
    let k = (u32(c.z) * u32(dims.y) + u32(c.y)) * u32(dims.x) + u32(c.x);
    let at = u32(dims.w);
    return vec2<u32>(at + mesh_bins(k), at + mesh_bins(k + 1u));
}

// The nearest point of triangle t to p (Ericson's Voronoi regions), and in .w whether it
// lies inside the face (1) or on an edge or corner (0).
fn closest_on(t: u32, p: vec3<preal>) -> vec4<preal> {
    let a = mesh_tri(2u + 4u * t).xyz;
    let ab = mesh_tri(3u + 4u * t).xyz;
    let ac = mesh_tri(4u + 4u * t).xyz;
    let ap = p - a;
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) {
        return vec4<preal>(a, 0.0);
    }
    let bp = ap - ab;
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) {
        return vec4<preal>(a + ab, 0.0);
    }
    let vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
        return vec4<preal>(a + d1 / (d1 - d3) * ab, 0.0);
    }
    let cp = ap - ac;
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) {
        return vec4<preal>(a + ac, 0.0);
    }
    let vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
        return vec4<preal>(a + d2 / (d2 - d6) * ac, 0.0);
    }
    let va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return vec4<preal>(a + ab + w * (ac - ab), 0.0);
    }
    let denom = 1.0 / (va + vb + vc);
    return vec4<preal>(a + ab * (vb * denom) + ac * (vc * denom), 1.0);
}

// The gap from a sphere to triangle t when it overlaps it from the front (`mesh::gap`).
fn tri_gap(t: u32, p: vec3<preal>, radius: preal) -> MeshGap {
    let none = MeshGap(false, 0.0, vec3<preal>(0.0));
    let nrow = mesh_tri(5u + 4u * t);
    let n = nrow.xyz;
    let ap = p - mesh_tri(2u + 4u * t).xyz;
    let depth = -dot(ap, n);
    let reach = radius + nrow.w;
    if (!(depth >= 0.0 && depth < radius) || dot(ap, ap) >= reach * reach) {
        return none;
    }
    let q = closest_on(t, p);
    if (q.w == 1.0) {
        return MeshGap(true, depth - radius, n);
    }
    let d = q.xyz - p;
    let dd = dot(d, d);
    if (dd >= radius * radius) {
        return none;
    }
    let dist = sqrt(dd);
    return MeshGap(true, dist - radius, d / dist);
}

// Keep a wall (`mesh::keep`): the nearer of two from one patch, else appended while
// there is room, else in place of the shallowest if deeper.
fn keep_wall(wall: u32, g: MeshGap) {
    for (var k = 0u; k < mesh_count; k++) {
        if (mesh_wall[k] == wall) {
            if (g.delta < mesh_delta[k]) {
                mesh_delta[k] = g.delta;
                mesh_n[k] = g.n;
            }
            return;
        }
    }
    if (mesh_count < WALL_SLOTS) {
        mesh_wall[mesh_count] = wall;
        mesh_delta[mesh_count] = g.delta;
        mesh_n[mesh_count] = g.n;
        mesh_count += 1u;
        return;
    }
    var s = 0u;
    var worst = mesh_delta[0];
    for (var k = 1u; k < WALL_SLOTS; k++) {
        if (mesh_delta[k] > worst) {
            s = k;
            worst = mesh_delta[k];
        }
    }
    if (g.delta < worst) {
        mesh_wall[s] = wall;
        mesh_delta[s] = g.delta;
        mesh_n[s] = g.n;
    }
}

// The walls a sphere at p (drum frame) overlaps, into mesh_wall/delta/n (drum frame).
fn mesh_contacts(p: vec3<preal>, radius: preal) {
    mesh_count = 0u;
    let r = mesh_cell(p);
    for (var k = r.x; k < r.y; k++) {
        let t = mesh_bins(k);
        let g = tri_gap(t, p, radius);
        if (g.hit) {
            keep_wall(u32(mesh_tri(2u + 4u * t).w), g);
        }
    }
}

// The gap to patch `wall` from the centre's cell, as `mesh_contacts` keeps it (the split
// damping's sweeps find their walls again; the CPU keeps the force pass's gaps instead).
fn mesh_patch_gap(p: vec3<preal>, radius: preal, wall: u32) -> MeshGap {
    var best = MeshGap(false, 0.0, vec3<preal>(0.0));
    let r = mesh_cell(p);
    for (var k = r.x; k < r.y; k++) {
        let t = mesh_bins(k);
        if (u32(mesh_tri(2u + 4u * t).w) != wall) {
            continue;
        }
        let g = tri_gap(t, p, radius);
        if (g.hit && (!best.hit || g.delta < best.delta)) {
            best = g;
        }
    }
    return best;
}
