// The drum's walls as a particle sees them: the twin of `Drum::contacts` in
// src/model/drum.rs, in the positions' precision (`preal`, the gap to a wall cancels
// like a pair's distance), held equal by tests/gpu_laws.rs. Reads the module's `turn` table
// ((cos, sin) of the drum's phase, and of facet k's own angle at TURN_FACETS + k: a
// facet's frame is their product, so no sine or cosine is evaluated here).

// Where the facets' own angles start in `turn` (in a member's rows of it).
const TURN_FACETS: u32 = 256u;

struct DrumShape {
    apothem: preal,
    half_chord: preal,
    half_len: preal,
    facet_angle: preal,
}

// At most this many walls touch a sphere (two facets and the two end planes).
const WALL_SLOTS: u32 = 4u;

// The facet search in three pieces, as `Drum::contacts` does it: whether a sphere can
// reach the mantle at all, the facet nearest its angle (it and its two neighbours are
// tried), and the gap to one facet. The callers loop over the three facets and the end
// planes themselves, in this order: a function returning the list in an array made the
// force pass five times slower on lavapipe (the array went to memory).

fn facet_count(d: DrumShape) -> i32 {
    return i32(round(6.283185307179586 / d.facet_angle));
}

// Whether a sphere is close enough to the mantle to touch a facet (the cheap, common
// test: most particles are not).
fn near_mantle(d: DrumShape, x: vec3<preal>, radius: preal) -> bool {
    let reach = d.apothem - radius;
    return reach <= 0.0 || x.x * x.x + x.z * x.z >= reach * reach;
}

// The facet whose strip holds the centre's angle at the drum's `phase`.
fn nearest_facet(d: DrumShape, x: vec3<preal>, phase: preal) -> i32 {
    // Only to pick the facet (its neighbours are tried too): f32 is enough.
    let psi = preal(atan2(f32(-x.z), f32(x.x)));
    var rel = psi - phase;
    rel = rel - 6.283185307179586 * floor(rel / 6.283185307179586);
    return min(i32(rel / d.facet_angle), facet_count(d) - 1);
}

// Facet k0 + dk, wrapped around the drum.
fn facet_index(d: DrumShape, k0: i32, dk: i32) -> u32 {
    let nf = facet_count(d);
    return u32(((k0 + dk) % nf + nf) % nf);
}

// The gap from a sphere to facet k and the normal from the centre towards it
// (`Drum::facet_gap`): the facet's plane inside its strip, else its nearer edge; the
// facet's frame from the turn table (its facets' angles from index `facets`) and the
// drum's (cos, sin) of its phase, `rot`.
struct FacetGap {
    delta: preal,
    n: vec3<preal>,
}

fn facet_gap(d: DrumShape, x: vec3<preal>, radius: preal, k: u32, rot: vec2<preal>, facets: u32) -> FacetGap {
    let fk = turn[facets + k];
    let ca = fk.x * rot.x - fk.y * rot.y;
    let sa = fk.y * rot.x + fk.x * rot.y;
    let o = vec3<preal>(ca, 0.0, -sa);
    let tg = vec3<preal>(-sa, 0.0, -ca);
    let s = x.x * tg.x + x.z * tg.z;
    let depth = d.apothem - (x.x * o.x + x.z * o.z);
    let off = s - clamp(s, -d.half_chord, d.half_chord);
    if (off == 0.0) {
        return FacetGap(depth - radius, o);
    }
    let dist = sqrt(depth * depth + off * off);
    return FacetGap(dist - radius, (depth * o - off * tg) / dist);
}
