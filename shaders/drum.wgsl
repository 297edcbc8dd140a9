// The drum's walls as a particle sees them: the twin of `Drum::contacts` in
// src/model/drum.rs, held equal by tests/gpu_laws.rs. Reads the module's `turn` table
// ((cos, sin) of the drum's phase, and of facet k's own angle at TURN_FACETS + k: a
// facet's frame is their product, so no sine or cosine is evaluated here).

// Where the facets' own angles start in `turn`.
const TURN_FACETS: u32 = 256u;

struct DrumShape {
    apothem: real,
    half_chord: real,
    half_len: real,
    facet_angle: real,
}

// At most this many walls touch a sphere (two facets and the two end planes).
const WALL_SLOTS: u32 = 4u;

struct WallContacts {
    count: u32,
    wall: array<u32, 4>,
    n: array<vec3<real>, 4>,
    delta: array<real, 4>,
}

fn facet_count(d: DrumShape) -> u32 {
    return u32(round(6.283185307179586 / d.facet_angle));
}

// The gap from a sphere to facet k and the normal from the centre towards it
// (`Drum::facet_gap`): the facet's plane inside its strip, else its nearer edge.
struct FacetGap {
    delta: real,
    n: vec3<real>,
}

fn facet_gap(d: DrumShape, x: vec3<real>, radius: real, o: vec3<real>, tg: vec3<real>) -> FacetGap {
    let s = x.x * tg.x + x.z * tg.z;
    let depth = d.apothem - (x.x * o.x + x.z * o.z);
    let off = s - clamp(s, -d.half_chord, d.half_chord);
    if (off == 0.0) {
        return FacetGap(depth - radius, o);
    }
    let dist = sqrt(depth * depth + off * off);
    return FacetGap(dist - radius, (depth * o - off * tg) / dist);
}

fn add_wall(c: ptr<function, WallContacts>, wall: u32, n: vec3<real>, delta: real) {
    if ((*c).count < WALL_SLOTS) {
        (*c).wall[(*c).count] = wall;
        (*c).n[(*c).count] = n;
        (*c).delta[(*c).count] = delta;
        (*c).count += 1u;
    }
}

// The walls a sphere at `x` overlaps at the drum's `phase` (whose (cos, sin) is `rot`), in
// `Drum::contacts`' order: facets, then the +y and -y end planes.
fn drum_contacts(d: DrumShape, x: vec3<real>, radius: real, phase: real, rot: vec2<real>) -> WallContacts {
    var c: WallContacts;
    c.count = 0u;
    let nf = i32(facet_count(d));
    let reach = d.apothem - radius;
    if (reach <= 0.0 || x.x * x.x + x.z * x.z >= reach * reach) {
        // Only to pick the facet (its neighbours are tried too): f32 is enough.
        let psi = real(atan2(f32(-x.z), f32(x.x)));
        var rel = psi - phase;
        rel = rel - 6.283185307179586 * floor(rel / 6.283185307179586);
        let k0 = min(i32(rel / d.facet_angle), nf - 1);
        for (var dk = -1; dk <= 1; dk++) {
            let k = u32(((k0 + dk) % nf + nf) % nf);
            let fk = turn[TURN_FACETS + k];
            let ca = fk.x * rot.x - fk.y * rot.y;
            let sa = fk.y * rot.x + fk.x * rot.y;
            let g = facet_gap(d, x, radius, vec3<real>(ca, 0.0, -sa), vec3<real>(-sa, 0.0, -ca));
            if (g.delta < 0.0) {
                add_wall(&c, k, g.n, g.delta);
            }
        }
    }
    let dp = d.half_len - x.y - radius;
    if (dp < 0.0) {
        add_wall(&c, u32(nf), vec3<real>(0.0, 1.0, 0.0), dp);
    }
    let dm = d.half_len + x.y - radius;
    if (dm < 0.0) {
        add_wall(&c, u32(nf) + 1u, vec3<real>(0.0, -1.0, 0.0), dm);
    }
    return c;
}
