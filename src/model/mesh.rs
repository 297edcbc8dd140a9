//! A drum's walls from a triangle mesh (docs/model.md 8b): the triangles of an STL file
//! in the drum's own frame (they turn with it about +y), welded into a closed, consistently
//! oriented surface, grouped into patches (triangles joined through flat or convex edges),
//! and binned into a uniform grid so that a sphere's centre cell lists every triangle it can
//! touch.
//!
//! The STL reader is written here rather than taken from a crate: the errors must name the
//! line (ASCII) or triangle (binary) at fault and what would be right, which the readers on
//! crates.io do not report.

use super::drum::WallContact;
use glam::DVec3;
use std::collections::HashMap;
use std::path::Path;

/// At most this many walls a sphere is pushed by at once (the engines' history slots).
pub const SLOTS: usize = 4;

/// Cosine above which two triangles' normals count as one plane (3 degrees): a facet split
/// on its diagonal, an end cap's fan, and a finely meshed curve, which a sphere touches at
/// one point however many triangles its overlap spans; the built-in drum's 48 facets turn
/// by 7.5 degrees and stay apart.
const FLAT_COS: f64 = 0.998_629_534_754_573_8;

/// Most bin entries a mesh may need (4 bytes each, on both engines).
const MAX_BIN_ITEMS: usize = 1 << 27;

/// Most triangles a mesh may have: the GPU holds their indices and patches in the
/// positions' precision, exact in f32 up to 2^24 (and 2^24 triangles take 1.6 GB as
/// f64 rows on the CPU, 0.8 GB on the GPU, before their bins).
pub const MAX_TRIANGLES: usize = 1 << 24;

/// One triangle in the drum frame: corner `a`, edges `e1 = b - a`, `e2 = c - a`, unit
/// normal `n` pointing out of the drum (away from the particles), and `span`, the longer
/// edge from `a` (the ball about `a` of that radius holds the triangle: a fine mesh lists
/// hundreds of triangles a cell, and this rejects most before their nearest point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tri {
    pub a: DVec3,
    pub e1: DVec3,
    pub e2: DVec3,
    pub n: DVec3,
    pub span: f64,
}

/// Triangles a particle keeps between steps (CPU engine): those of its cell within
/// `radius + margin` of `at` (drum frame), valid while the centre stays within `margin` of
/// `at` (then every triangle it can touch is among them, `Mesh::contacts_near`). A particle
/// riding the wall turns with the drum and keeps them for many steps; on a fine mesh that
/// saves scanning its cell's hundreds of candidates each step.
#[derive(Debug, Clone, Copy)]
pub struct NearCache {
    at: DVec3,
    margin2: f64,
    len: u8,
    tris: [u32; NEAR_CAP],
}

/// Most triangles a `NearCache` holds (more: the cell's list is scanned, as without one).
pub const NEAR_CAP: usize = 31;
const STALE: u8 = u8::MAX;
const OVERFLOW: u8 = u8::MAX - 1;

impl Default for NearCache {
    fn default() -> Self {
        NearCache { at: DVec3::ZERO, margin2: 0.0, len: STALE, tris: [0; NEAR_CAP] }
    }
}

/// The uniform grid the triangles are binned into: cell `(ix, iy, iz)` spans
/// `lo + cell * (ix, iy, iz)` to one cell further; `start[c]..start[c + 1]` of `items` are the
/// triangles within `reach` of cell c, ascending.
#[derive(Debug, Clone)]
pub struct Bins {
    pub lo: DVec3,
    pub cell: f64,
    pub dims: [u32; 3],
    pub start: Vec<u32>,
    pub items: Vec<u32>,
}

/// A closed triangle mesh, binned for spheres of radius up to `reach`.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// the file it came from, for messages
    pub source: String,
    pub tris: Vec<Tri>,
    /// patch of each triangle (numbered in order of their first triangle)
    pub patch: Vec<u32>,
    pub patches: u32,
    /// m^3 enclosed
    pub volume: f64,
    /// largest distance of a vertex from the axis (m)
    pub radius: f64,
    /// least and largest y of a vertex (m)
    pub y_range: (f64, f64),
    pub reach: f64,
    pub bins: Bins,
    /// the triangles by their (y, z) extent, for the inside test's ray along +x
    columns: Bins,
}

impl Mesh {
    /// Weld, check and bin `tris` (corners in metres, in the drum frame) for spheres of
    /// radius up to `reach`. Errors name the triangle (numbered from 1, as in the file) or
    /// edge at fault.
    pub fn new(source: &str, corners: &[[DVec3; 3]], reach: f64) -> Result<Mesh, String> {
        if corners.is_empty() {
            return Err(format!("{source}: no triangles"));
        }
        let (ids, verts) = weld(corners);
        let mut tris = Vec::with_capacity(corners.len());
        for (t, c) in corners.iter().enumerate() {
            let n = (c[1] - c[0]).cross(c[2] - c[0]);
            let scale = (c[1] - c[0]).length().max((c[2] - c[0]).length()).max((c[2] - c[1]).length());
            if n.length().partial_cmp(&(1e-12 * scale * scale)) != Some(std::cmp::Ordering::Greater) {
                return Err(format!(
                    "{source}: triangle {} has no area (corners {}, {}, {}): remove it or give it three distinct, non-collinear corners",
                    t + 1,
                    at(c[0]),
                    at(c[1]),
                    at(c[2])
                ));
            }
            let (e1, e2) = (c[1] - c[0], c[2] - c[0]);
            tris.push(Tri { a: c[0], e1, e2, n: n.normalize(), span: e1.length().max(e2.length()) });
        }
        let edges = edge_map(&ids);
        check_closed(source, &edges, &verts)?;
        let mut volume: f64 = tris.iter().map(|t| t.a.dot(t.e1.cross(t.e2)) / 6.0).sum();
        if volume < 0.0 {
            // Wound inwards: turn every triangle round so that normals point out of the drum.
            for t in &mut tris {
                *t = Tri { a: t.a, e1: t.e2, e2: t.e1, n: -t.n, span: t.span };
            }
            volume = -volume;
        }
        let (patch, patches) = patches(source, &tris, &edges, &verts, &ids)?;
        let radius = verts.iter().map(|v| (v.x * v.x + v.z * v.z).sqrt()).fold(0.0, f64::max);
        let y_range = verts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v.y), b.max(v.y)));
        let bins = bin(source, &tris, reach, [0, 1, 2])?;
        let columns = bin(source, &tris, 0.0, [1, 2])?;
        Ok(Mesh { source: source.into(), tris, patch, patches, volume, radius, y_range, reach, bins, columns })
    }

    /// Read an STL file (ASCII or binary) and make its mesh, `scale` metres per file unit.
    pub fn from_stl(path: &Path, scale: f64, reach: f64) -> Result<Mesh, String> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| format!("{name}: cannot read the mesh: {e}"))?;
        let corners = read_stl(&name, &bytes)?;
        let scaled: Vec<[DVec3; 3]> = corners.iter().map(|c| c.map(|v| v * scale)).collect();
        Mesh::new(&name, &scaled, reach)
    }

    /// The cell of a point, or None outside the grid (then no triangle is within reach).
    #[inline(always)]
    fn cell_of(b: &Bins, p: DVec3) -> Option<usize> {
        let c = (p - b.lo) / b.cell;
        let [nx, ny, nz] = b.dims;
        let inside = c.x >= 0.0 && c.y >= 0.0 && c.z >= 0.0;
        let (ix, iy, iz) = (c.x as u32, c.y as u32, c.z as u32);
        (inside && ix < nx && iy < ny && iz < nz).then(|| ((iz * ny + iy) * nx + ix) as usize)
    }

    /// The triangles a centre's cell lists (every one within `reach` of it).
    #[inline(always)]
    pub fn near(&self, p: DVec3) -> &[u32] {
        match Mesh::cell_of(&self.bins, p) {
            Some(c) => &self.bins.items[self.bins.start[c] as usize..self.bins.start[c + 1] as usize],
            None => &[],
        }
    }

    /// The walls a sphere at `p` (drum frame) overlaps, normals in the drum frame, written to
    /// `out`; returns how many. One contact per patch, its nearest point; at most `SLOTS`,
    /// the deepest (docs/model.md 8b).
    #[inline]
    pub fn contacts(&self, p: DVec3, radius: f64, out: &mut [WallContact; SLOTS]) -> usize {
        self.contacts_among(self.near(p), p, radius, out)
    }

    /// The contacts with the triangles of `list` (ascending), kept by `keep`.
    #[inline(always)]
    fn contacts_among(&self, list: &[u32], p: DVec3, radius: f64, out: &mut [WallContact; SLOTS]) -> usize {
        let mut m = 0;
        for &t in list {
            let Some((delta, n)) = gap(&self.tris[t as usize], p, radius) else { continue };
            keep(out, &mut m, WallContact { wall: self.patch[t as usize], n, delta });
        }
        m
    }

    /// `contacts` through a particle's kept triangles, found again when it has moved past
    /// their margin: the same contacts in the same order (the kept list is the cell's,
    /// filtered to the triangles that a centre within the margin can touch, in the cell's
    /// ascending order), so the bits do not depend on it (tests/mesh_drum.rs).
    #[inline]
    pub fn contacts_near(&self, p: DVec3, radius: f64, kept: &mut NearCache, out: &mut [WallContact; SLOTS]) -> usize {
        if kept.len == STALE || (p - kept.at).length_squared() >= kept.margin2 {
            self.keep_near(p, radius, kept);
        }
        let list: &[u32] = if kept.len == OVERFLOW { self.near(p) } else { &kept.tris[..kept.len as usize] };
        self.contacts_among(list, p, radius, out)
    }

    /// Fill `kept` at `p`: a tenth of the radius as the margin (a wide one would keep most
    /// of a fine mesh's cell), at most what the cell's reach leaves past the radius (every
    /// triangle within `radius + margin` of `p` must be in its cell's list).
    fn keep_near(&self, p: DVec3, radius: f64, kept: &mut NearCache) {
        let margin = (0.1 * radius).min(self.reach - radius).max(0.0);
        let within = (radius + margin) * (radius + margin);
        (kept.at, kept.margin2, kept.len) = (p, margin * margin, 0);
        for &t in self.near(p) {
            if closest(&self.tris[t as usize], p).0.distance_squared(p) < within {
                if kept.len as usize == NEAR_CAP {
                    kept.len = OVERFLOW;
                    return;
                }
                kept.tris[kept.len as usize] = t;
                kept.len += 1;
            }
        }
    }

    /// Whether a point lies inside the closed surface: the parity of the triangles a ray
    /// along +x crosses (a ray through an edge or corner exactly has measure zero for the
    /// pour's random points; explicit particles on a wall are refused by their gap anyway).
    pub fn inside(&self, p: DVec3) -> bool {
        let b = &self.columns;
        let c = ((p - b.lo) / b.cell).floor().as_ivec3();
        let [_, ny, nz] = b.dims;
        if c.y < 0 || c.z < 0 || c.y as u32 >= ny || c.z as u32 >= nz {
            return false;
        }
        let k = (c.z as u32 * ny + c.y as u32) as usize;
        let mut crossings = 0u32;
        for &t in &b.items[b.start[k] as usize..b.start[k + 1] as usize] {
            crossings += crosses_x(&self.tris[t as usize], p) as u32;
        }
        crossings % 2 == 1
    }

    /// Whether a sphere lies inside with every triangle farther than `clear` from its centre
    /// (for the pour; `clear` at most `reach`).
    pub fn holds(&self, p: DVec3, clear: f64) -> bool {
        debug_assert!(clear <= self.reach);
        self.inside(p)
            && self.near(p).iter().all(|&t| closest(&self.tris[t as usize], p).0.distance_squared(p) > clear * clear)
    }
}

/// The gap and unit normal (from the centre towards the wall) from a sphere to one
/// triangle, when it overlaps it from the front (the particles' side): the plane's distance
/// when the nearest point is inside the face, else the distance to that point on an edge or
/// corner. A centre behind a triangle's plane is not pushed by it (walls are one-sided, so
/// that a lifter's back faces never reach through it).
#[inline(always)]
pub fn gap(t: &Tri, p: DVec3, radius: f64) -> Option<(f64, DVec3)> {
    let depth = (t.a - p).dot(t.n);
    if !(0.0..radius).contains(&depth) || (p - t.a).length_squared() >= (radius + t.span) * (radius + t.span) {
        return None;
    }
    let (q, face) = closest(t, p);
    if face {
        return Some((depth - radius, t.n));
    }
    let d = q - p;
    let dd = d.length_squared();
    if dd >= radius * radius {
        return None;
    }
    let dist = dd.sqrt();
    Some((dist - radius, d / dist))
}

/// Keep a contact in `out`: the nearer of two from one patch (in the first one's place),
/// else appended while there is room, else in place of the shallowest if deeper. The
/// same rule, in the same order, as `keep_wall` in shaders/mesh.wgsl.
#[inline(always)]
pub fn keep(out: &mut [WallContact; SLOTS], m: &mut usize, c: WallContact) {
    for o in out[..*m].iter_mut() {
        if o.wall == c.wall {
            if c.delta < o.delta {
                *o = c;
            }
            return;
        }
    }
    if *m < SLOTS {
        out[*m] = c;
        *m += 1;
        return;
    }
    let (mut s, mut worst) = (0, out[0].delta);
    for (k, o) in out.iter().enumerate().skip(1) {
        if o.delta > worst {
            (s, worst) = (k, o.delta);
        }
    }
    if c.delta < worst {
        out[s] = c;
    }
}

/// The nearest point of a triangle to `p`, and whether it lies inside the face (Ericson,
/// Real-Time Collision Detection 5.1.5: the Voronoi regions of corners, edges and face).
#[inline(always)]
pub fn closest(t: &Tri, p: DVec3) -> (DVec3, bool) {
    let (a, ab, ac) = (t.a, t.e1, t.e2);
    let ap = p - a;
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, false);
    }
    let bp = ap - ab;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (a + ab, false);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + d1 / (d1 - d3) * ab, false);
    }
    let cp = ap - ac;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (a + ac, false);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + d2 / (d2 - d6) * ac, false);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (a + ab + w * (ac - ab), false);
    }
    let denom = 1.0 / (va + vb + vc);
    (a + ab * (vb * denom) + ac * (vc * denom), true)
}

/// Whether the ray from `p` along +x crosses the triangle (its (y, z) projection holds
/// p's, strictly, and the crossing lies ahead).
fn crosses_x(t: &Tri, p: DVec3) -> bool {
    let (b, c) = (t.a + t.e1, t.a + t.e2);
    let side = |u: DVec3, v: DVec3| (v.y - u.y) * (p.z - u.z) - (v.z - u.z) * (p.y - u.y);
    let (s0, s1, s2) = (side(t.a, b), side(b, c), side(c, t.a));
    let held = (s0 > 0.0 && s1 > 0.0 && s2 > 0.0) || (s0 < 0.0 && s1 < 0.0 && s2 < 0.0);
    if !held || t.n.x == 0.0 {
        return false;
    }
    // The plane's x at (p.y, p.z).
    let x = t.a.x + ((t.a - p).dot(t.n) - (t.a.x - p.x) * t.n.x) / t.n.x;
    x > p.x
}

/// A point for messages, in the mesh's units after the scale (m).
fn at(v: DVec3) -> String {
    format!("({:.6e}, {:.6e}, {:.6e})", v.x, v.y, v.z)
}

/// Vertices welded by their exact coordinates (STL repeats each corner per triangle):
/// each triangle's three vertex ids, and the vertices.
fn weld(corners: &[[DVec3; 3]]) -> (Vec<[u32; 3]>, Vec<DVec3>) {
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let mut verts = Vec::new();
    let ids = corners
        .iter()
        .map(|c| {
            c.map(|v| {
                // +0 and -0 are one point.
                let key = [(v.x + 0.0).to_bits(), (v.y + 0.0).to_bits(), (v.z + 0.0).to_bits()];
                *index.entry(key).or_insert_with(|| {
                    verts.push(v);
                    (verts.len() - 1) as u32
                })
            })
        })
        .collect();
    (ids, verts)
}

/// Each undirected edge (lower vertex id first) and the triangles that have it, with
/// whether they run it from the lower id to the higher.
type Edges = HashMap<(u32, u32), Vec<(u32, bool)>>;

fn edge_map(ids: &[[u32; 3]]) -> Edges {
    let mut edges: Edges = HashMap::new();
    for (t, v) in ids.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push((t as u32, a < b));
        }
    }
    edges
}

/// Every edge shared by exactly two triangles that run it in opposite senses: a closed,
/// consistently wound surface (else the inside test and the patches mean nothing).
fn check_closed(source: &str, edges: &Edges, verts: &[DVec3]) -> Result<(), String> {
    let mut keys: Vec<&(u32, u32)> = edges.keys().collect();
    keys.sort_unstable();
    for k in keys {
        let users = &edges[k];
        let (a, b) = (at(verts[k.0 as usize]), at(verts[k.1 as usize]));
        let tri_list = || users.iter().map(|u| (u.0 + 1).to_string()).collect::<Vec<_>>().join(", ");
        match users.len() {
            1 => {
                return Err(format!(
                "{source}: the mesh is open: the edge {a} - {b} has one triangle ({}); a drum's mesh must be closed \
                     (every edge shared by two triangles), with its end caps",
                tri_list()
            ))
            }
            2 if users[0].1 == users[1].1 => {
                return Err(format!(
                "{source}: triangles {} run the edge {a} - {b} in the same sense: the mesh's triangles must be wound \
                     consistently (all counter-clockwise seen from outside, or all clockwise)",
                tri_list()
            ))
            }
            2 => {}
            _ => {
                return Err(format!(
                    "{source}: the edge {a} - {b} has {} triangles ({}): a drum's mesh must be one closed surface, \
                     every edge shared by exactly two",
                    users.len(),
                    tri_list()
                ))
            }
        }
    }
    Ok(())
}

/// Patches: triangles joined through flat or convex edges (seen from the particles), by
/// union-find; numbered in the order of their first triangle. Two neighbours folded flat
/// onto each other (a fan over a section that is not star-shaped) are refused.
fn patches(
    source: &str,
    tris: &[Tri],
    edges: &Edges,
    verts: &[DVec3],
    ids: &[[u32; 3]],
) -> Result<(Vec<u32>, u32), String> {
    let mut parent: Vec<u32> = (0..tris.len() as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    let mut keys: Vec<&(u32, u32)> = edges.keys().collect();
    keys.sort_unstable();
    for k in keys {
        let (ta, tb) = (edges[k][0].0, edges[k][1].0);
        let (a, b) = (&tris[ta as usize], &tris[tb as usize]);
        // B's corner off the edge: behind A's plane (away from the particles) is a convex
        // edge, in front of it a concave one.
        let far = ids[tb as usize].iter().find(|&&v| v != k.0 && v != k.1).copied().unwrap_or(k.0);
        let flat = a.n.dot(b.n) > FLAT_COS;
        if a.n.dot(b.n) < -FLAT_COS {
            return Err(format!(
                "{source}: triangles {} and {} fold back onto each other at the edge {} - {} (their normals opposite): \
                 the surface overlaps itself there",
                ta + 1,
                tb + 1,
                at(verts[k.0 as usize]),
                at(verts[k.1 as usize])
            ));
        }
        let convex = (verts[far as usize] - verts[k.0 as usize]).dot(a.n) > 0.0;
        if flat || convex {
            let (ra, rb) = (root(&mut parent, ta), root(&mut parent, tb));
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
    }
    let mut number: HashMap<u32, u32> = HashMap::new();
    let patch = (0..tris.len() as u32)
        .map(|t| {
            let r = root(&mut parent, t);
            let next = number.len() as u32;
            *number.entry(r).or_insert(next)
        })
        .collect();
    Ok((patch, number.len() as u32))
}

/// Bin the triangles into a grid over the axes `axes` (the others span one cell): each
/// cell lists the triangles whose box, grown by `reach`, meets it.
///
/// A cell lists about `(cell + 2 reach)^2 / A` triangles of area A where the surface
/// crosses it, so on a mesh finer than the particles small cells keep a sphere's candidates
/// near the least, `(2 reach)^2 / A`: the cell is half a reach (2 reaches cost 2.6 times the
/// candidates), widened to stay within 2^21 cells and `MAX_BIN_ITEMS` entries. Without a
/// reach (the inside test's columns) about 8 cells a triangle.
fn bin<const A: usize>(source: &str, tris: &[Tri], reach: f64, axes: [usize; A]) -> Result<Bins, String> {
    let boxes: Vec<(DVec3, DVec3)> = tris
        .iter()
        .map(|t| {
            let (b, c) = (t.a + t.e1, t.a + t.e2);
            (t.a.min(b).min(c) - DVec3::splat(reach), t.a.max(b).max(c) + DVec3::splat(reach))
        })
        .collect();
    let lo = boxes.iter().fold(DVec3::INFINITY, |m, b| m.min(b.0));
    let hi = boxes.iter().fold(DVec3::NEG_INFINITY, |m, b| m.max(b.1));
    let span = hi - lo;
    let volume: f64 = axes.iter().map(|&a| span[a]).product();
    let most_cells = (1u64 << 21) as f64;
    let mut cell = if reach > 0.0 {
        (0.5 * reach).max((volume / most_cells).powf(1.0 / A as f64))
    } else {
        (volume / (8.0 * tris.len() as f64).clamp(64.0, most_cells)).powf(1.0 / A as f64)
    };
    loop {
        let mut dims = [1u32; 3];
        for &a in &axes {
            dims[a] = ((span[a] / cell).ceil() as u32).max(1);
        }
        let ranges: Vec<[(u32, u32); 3]> = boxes
            .iter()
            .map(|&(bl, bh)| {
                [0, 1, 2].map(|a| {
                    if !axes.contains(&a) {
                        return (0, 0);
                    }
                    let f = |x: f64| (((x - lo[a]) / cell).floor().max(0.0) as u32).min(dims[a] - 1);
                    (f(bl[a]), f(bh[a]))
                })
            })
            .collect();
        let entries = |r: &[(u32, u32); 3]| r.iter().map(|&(a, b)| (b - a + 1) as usize).product::<usize>();
        let total: usize = ranges.iter().map(entries).sum();
        let cells = dims.iter().map(|&d| d as usize).product::<usize>();
        if total > MAX_BIN_ITEMS || cells as f64 > 2.0 * most_cells {
            if cell > 4.0 * reach.max(1e-300) && total > MAX_BIN_ITEMS {
                return Err(format!(
                    "{source}: {} triangles need {total} bin entries ({} MB) even in cells of {cell:.3e} m, past the {} a mesh may use: \
                     use a coarser mesh",
                    tris.len(),
                    (total * 4) >> 20,
                    MAX_BIN_ITEMS
                ));
            }
            cell *= 1.5;
            continue;
        }
        let mut start = vec![0u32; cells + 1];
        let index = |ix: u32, iy: u32, iz: u32| ((iz * dims[1] + iy) * dims[0] + ix) as usize;
        let each = |f: &mut dyn FnMut(usize, u32)| {
            for (t, [x, y, z]) in ranges.iter().enumerate() {
                for iz in z.0..=z.1 {
                    for iy in y.0..=y.1 {
                        for ix in x.0..=x.1 {
                            f(index(ix, iy, iz), t as u32);
                        }
                    }
                }
            }
        };
        each(&mut |c, _| start[c + 1] += 1);
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        let mut items = vec![0u32; total];
        let mut fill = start.clone();
        each(&mut |c, t| {
            items[fill[c] as usize] = t;
            fill[c] += 1;
        });
        return Ok(Bins { lo, cell, dims, start, items });
    }
}

/// The triangles of an STL file (binary when its size is 84 + 50 n bytes for the n its
/// header gives, else ASCII), in file units.
pub fn read_stl(name: &str, bytes: &[u8]) -> Result<Vec<[DVec3; 3]>, String> {
    if bytes.is_empty() {
        return Err(format!("{name}: the file is empty: expected an STL mesh (ASCII 'solid ...' or binary)"));
    }
    let too_many = |n: usize| {
        format!(
            "{name}: {n} triangles, more than the {MAX_TRIANGLES} a drum's mesh may have (they would not fit the engines' \
             memory and indices): coarsen the mesh"
        )
    };
    let ascii = bytes.trim_ascii_start().starts_with(b"solid");
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if bytes.len() as u64 == 84 + 50 * n as u64 || (!ascii && n > MAX_TRIANGLES) {
            if n > MAX_TRIANGLES {
                return Err(too_many(n));
            }
            return read_binary(name, bytes, n);
        }
    }
    let text = std::str::from_utf8(bytes).ok().filter(|t| t.trim_start().starts_with("solid"));
    match text {
        Some(t) => read_ascii(name, t),
        None if bytes.len() >= 84 => {
            let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
            Err(format!(
                "{name}: not ASCII STL (it does not start with 'solid'), and as binary STL it is truncated or padded: \
                 its header gives {n} triangles, which take 84 + 50 x {n} = {} bytes, the file has {}",
                84 + 50 * n,
                bytes.len()
            ))
        }
        None => Err(format!(
            "{name}: {} bytes, neither ASCII STL ('solid ...') nor binary STL (at least an 84-byte header)",
            bytes.len()
        )),
    }
}

fn read_binary(name: &str, bytes: &[u8], n: usize) -> Result<Vec<[DVec3; 3]>, String> {
    let mut out = Vec::with_capacity(n);
    for t in 0..n {
        let rec = &bytes[84 + 50 * t..84 + 50 * (t + 1)];
        let f = |k: usize| f32::from_le_bytes([rec[4 * k], rec[4 * k + 1], rec[4 * k + 2], rec[4 * k + 3]]) as f64;
        // Floats 0-2 are the normal (recomputed from the corners), 3-11 the corners.
        let c = [0, 1, 2].map(|v| DVec3::new(f(3 + 3 * v), f(4 + 3 * v), f(5 + 3 * v)));
        if !c.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "{name}: triangle {} has a corner that is not a finite number: {}, {}, {}",
                t + 1,
                at(c[0]),
                at(c[1]),
                at(c[2])
            ));
        }
        out.push(c);
    }
    Ok(out)
}

fn read_ascii(name: &str, text: &str) -> Result<Vec<[DVec3; 3]>, String> {
    let mut out = Vec::new();
    let mut corners: Vec<DVec3> = Vec::new();
    let mut open: Option<usize> = None;
    let mut ended = false;
    for (no, line) in text.lines().enumerate() {
        let no = no + 1;
        let mut w = line.split_whitespace();
        match w.next() {
            Some("facet") => {
                if open.is_some() {
                    return Err(format!("{name}:{no}: 'facet' before the previous facet's 'endfacet'"));
                }
                open = Some(no);
                corners.clear();
            }
            Some("vertex") => {
                if open.is_none() {
                    return Err(format!("{name}:{no}: 'vertex' outside a facet"));
                }
                let mut v = [0.0; 3];
                for (k, x) in v.iter_mut().enumerate() {
                    let word = w.next().ok_or_else(|| format!("{name}:{no}: a vertex needs three numbers (x y z)"))?;
                    *x = word.parse::<f64>().map_err(|_| {
                        format!("{name}:{no}: '{word}' is not a number (coordinate {} of a vertex)", ["x", "y", "z"][k])
                    })?;
                    if !x.is_finite() {
                        return Err(format!(
                            "{name}:{no}: coordinate {} of a vertex is {word}: it must be finite",
                            ["x", "y", "z"][k]
                        ));
                    }
                }
                corners.push(DVec3::from_array(v));
            }
            Some("endfacet") => {
                let Some(start) = open.take() else {
                    return Err(format!("{name}:{no}: 'endfacet' without 'facet'"));
                };
                if corners.len() != 3 {
                    return Err(format!(
                        "{name}:{start}: the facet has {} vertices; an STL facet is a triangle (three)",
                        corners.len()
                    ));
                }
                out.push([corners[0], corners[1], corners[2]]);
                if out.len() > MAX_TRIANGLES {
                    return Err(format!(
                        "{name}:{no}: more than the {MAX_TRIANGLES} triangles a drum's mesh may have: coarsen the mesh"
                    ));
                }
            }
            Some("endsolid") => ended = true,
            _ => {}
        }
    }
    if let Some(start) = open {
        return Err(format!("{name}:{start}: the file ends inside this facet (truncated: no 'endfacet')"));
    }
    if out.is_empty() {
        return Err(format!(
            "{name}: no facets: an ASCII STL holds 'facet ... outer loop vertex x y z (x3) endloop endfacet'"
        ));
    }
    if !ended {
        return Err(format!("{name}: no 'endsolid' after {} facets (truncated?)", out.len()));
    }
    Ok(out)
}

/// An ASCII STL of triangles (metres), for the generators and tests.
pub fn write_ascii(name: &str, tris: &[[DVec3; 3]]) -> String {
    let mut s = format!("solid {name}\n");
    for t in tris {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
        s.push_str(&format!("facet normal {:e} {:e} {:e}\n  outer loop\n", n.x, n.y, n.z));
        for v in t {
            s.push_str(&format!("    vertex {:e} {:e} {:e}\n", v.x, v.y, v.z));
        }
        s.push_str("  endloop\nendfacet\n");
    }
    s.push_str(&format!("endsolid {name}\n"));
    s
}

/// The built-in drum of `facets` facets (diameter, length) as triangles: facet k (its
/// edges at angles k and k + 1 facet widths from +x towards -z) split on a diagonal, facets
/// in order, then the +y end cap and the -y end cap as fans from their centres (so that the
/// patches are numbered as the built-in drum numbers its walls).
pub fn faceted_drum(diameter: f64, length: f64, facets: u32) -> Vec<[DVec3; 3]> {
    let (r, h) = (0.5 * diameter, 0.5 * length);
    let step = std::f64::consts::TAU / facets as f64;
    let rim = |k: u32, y: f64| {
        let a = (k % facets) as f64 * step;
        DVec3::new(r * a.cos(), y, -r * a.sin())
    };
    let mut out = Vec::new();
    for k in 0..facets {
        let (p0, p1, q0, q1) = (rim(k, h), rim(k + 1, h), rim(k, -h), rim(k + 1, -h));
        out.push([p0, q0, q1]);
        out.push([p0, q1, p1]);
    }
    for (y, flip) in [(h, false), (-h, true)] {
        let c = DVec3::new(0.0, y, 0.0);
        for k in 0..facets {
            let (a, b) = (rim(k, y), rim(k + 1, y));
            out.push(if flip { [c, b, a] } else { [c, a, b] });
        }
    }
    out
}
