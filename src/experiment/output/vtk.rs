//! ParaView output (docs/scene.md, "ParaView"): VTK XML PolyData written with vtkio,
//! binary (base64) and zlib-compressed: `vtk/particles_<step>.vtp` (a vertex per
//! particle with what a user colours by), `vtk/bridges_<step>.vtp` (a line per liquid
//! bridge with its volume, gap and capillary force), `vtk/drum_<step>.vtp` (the faceted
//! mantle and end planes at that instant's angle), and the `.pvd` collections that give
//! ParaView the simulated times (written here: a few lines of XML that vtkio does not
//! cover).

use crate::engine::cpu::neighbor::{CellGrid, SearchInput};
use crate::engine::cpu::CpuEngine;
use crate::experiment::output;
use crate::model::drum::{Drum, DrumPose};
use crate::model::laws;
use crate::model::mesh::Mesh;
use std::path::Path;
use vtkio::model::{Attribute, Attributes, ByteOrder, DataSet, IOBuffer, PolyDataPiece, Version, VertexNumbers, Vtk};
use vtkio::xml::Compressor;

/// What a frame shows beyond the engine's particle state: the bonds (particle ids), the
/// component labels (by id) and the tracked granule (`GranuleTracker::choose`: a label,
/// or `-(id) - 2` for a seed particle alone), if any.
pub struct Frame<'a> {
    pub bonds: &'a [(u32, u32)],
    pub labels: &'a [i64],
    pub granule: Option<i64>,
}

fn polydata(points: Vec<f32>, topo: [Option<VertexNumbers>; 3], data: Attributes) -> Vtk {
    let [verts, lines, polys] = topo;
    Vtk {
        version: Version::XML { major: 1, minor: 0 },
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(PolyDataPiece { points: IOBuffer::F32(points), verts, lines, polys, strips: None, data }),
    }
}

/// The XML text of a data set, binary and zlib-compressed (level 6).
fn xml(vtk: Vtk) -> Result<Vec<u8>, String> {
    let file = vtk.try_into_xml_format(Compressor::ZLib, 6).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    file.write(&mut out).map_err(|e| e.to_string())?;
    Ok(out)
}

fn cells(sizes: impl Iterator<Item = Vec<u64>>) -> VertexNumbers {
    let (mut connectivity, mut offsets) = (Vec::new(), Vec::new());
    for c in sizes {
        connectivity.extend(c);
        offsets.push(connectivity.len() as u64);
    }
    VertexNumbers::XML { connectivity, offsets }
}

/// Reals as f32: ParaView colours and glyphs by them, and f32 halves the frame (the
/// state CSV keeps the full f64 state).
fn scalars(name: &str, v: Vec<f64>) -> Attribute {
    Attribute::scalars(name, 1).with_data(v.into_iter().map(|x| x as f32).collect::<Vec<f32>>())
}

fn ints(name: &str, v: Vec<i32>) -> Attribute {
    Attribute::scalars(name, 1).with_data(v)
}

fn vectors(name: &str, v: &[glam::DVec3]) -> Attribute {
    Attribute::vectors(name).with_data(v.iter().flat_map(|x| x.as_vec3().to_array()).collect::<Vec<f32>>())
}

/// Bonds per particle index (engine order) from id pairs.
fn bond_counts(e: &CpuEngine, bonds: &[(u32, u32)]) -> Vec<u32> {
    let idx = e.index_of_id();
    let mut nb = vec![0u32; e.len()];
    for &(a, b) in bonds {
        nb[idx[a as usize]] += 1;
        nb[idx[b as usize]] += 1;
    }
    nb
}

/// Pair contacts per particle (gap < 0), from the positions alone, so that it holds for
/// a GPU run too.
pub fn contact_counts(e: &CpuEngine) -> Vec<i32> {
    let input = SearchInput { pos: &e.p.pos, radius: &e.p.radius, skin: 0.0 };
    let grid = CellGrid::new(&input);
    let mut count = vec![0i32; e.len()];
    let mut row = Vec::new();
    for i in 0..e.len() {
        row.clear();
        grid.row(&input, i, &mut row);
        for &j in &row {
            count[i] += 1;
            count[j as usize] += 1;
        }
    }
    count
}

/// `particles_<step>.vtp`: one vertex per particle (engine order) with its id, radius,
/// velocity, speed, angular velocity, wet flag, liquid (m^3, film or shared into
/// bridges), component label, state (0 dry, 1 wet outside the tracked granule, 2 in it),
/// bonds and pair contacts. Positions and reals in f32 (for viewing; `state_*.csv` has
/// the f64 state).
pub fn particles(e: &CpuEngine, f: &Frame) -> Result<Vec<u8>, String> {
    let p = &e.p;
    let n = p.len();
    let nb = bond_counts(e, f.bonds);
    let label = |i: usize| f.labels[p.id[i] as usize];
    let state: Vec<i32> = (0..n)
        .map(|i| match (p.wet[i], f.granule) {
            (false, _) => 0,
            (true, Some(g)) if (g >= 0 && label(i) == g) || -(p.id[i] as i64) - 2 == g => 2,
            (true, _) => 1,
        })
        .collect();
    let mut data = Attributes::new();
    data.point = vec![
        ints("id", p.id.iter().map(|&x| x as i32).collect()),
        scalars("radius", p.radius.clone()),
        vectors("velocity", &p.vel),
        scalars("speed", p.vel.iter().map(|v| v.length()).collect()),
        vectors("angular_velocity", &p.omega),
        ints("wet", p.wet.iter().map(|&w| w as i32).collect()),
        scalars("liquid", e.liquid.clone()),
        ints("granule_label", (0..n).map(|i| label(i) as i32).collect()),
        ints("state", state),
        ints("bonds", nb.iter().map(|&x| x as i32).collect()),
        ints("contacts", contact_counts(e)),
    ];
    let verts = cells((0..n as u64).map(|i| vec![i]));
    let points = p.pos.iter().flat_map(|x| x.as_vec3().to_array()).collect();
    xml(polydata(points, [Some(verts), None, None], data))
}

/// `bridges_<step>.vtp`: a line per bond between its particles' centres, with the bridge
/// volume (docs/model.md 4, from the bond counts), the gap and the capillary force (N, > 0
/// attractive here, for colouring).
pub fn bridges(e: &CpuEngine, f: &Frame) -> Result<Vec<u8>, String> {
    let idx = e.index_of_id();
    let nb = bond_counts(e, f.bonds);
    let prm = &e.params;
    let (mut points, mut volume, mut gap, mut force) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &(a, b) in f.bonds {
        let (i, j) = (idx[a as usize], idx[b as usize]);
        let (ri, rj) = (e.p.radius[i], e.p.radius[j]);
        let vb = laws::bond_volume(e.liquid[i], nb[i], e.liquid[j], nb[j]);
        let delta = (e.p.pos[j] - e.p.pos[i]).length() - ri - rj;
        let pr = laws::pair_radii(ri, rj);
        let lambda = laws::capillary_lambda(prm.lambda_c, pr.ratio, vb, pr.rh);
        let d_rupt = laws::rupture_distance(prm.theta, vb);
        points.extend(e.p.pos[i].as_vec3().to_array());
        points.extend(e.p.pos[j].as_vec3().to_array());
        volume.push(vb);
        gap.push(delta);
        force.push(-laws::capillary_force(prm.kappa, pr.rg, delta, lambda, d_rupt));
    }
    let lines = cells((0..f.bonds.len() as u64).map(|k| vec![2 * k, 2 * k + 1]));
    let mut data = Attributes::new();
    data.cell = vec![scalars("volume", volume), scalars("gap", gap), scalars("capillary_force", force)];
    xml(polydata(points, [None, Some(lines), None], data))
}

/// `drum_<step>.vtp`: the facets (quads between the edge lines on the circle of diameter
/// D) and the two end planes, at the drum's angle at `time`; cell data `wall` (facet
/// index; `facets` for the +y end, `facets + 1` for the -y end, as the contacts number them).
pub fn drum(d: &Drum, time: f64) -> Result<Vec<u8>, String> {
    if let Some(m) = &d.mesh {
        return mesh(m, &d.pose(d.phase(time)));
    }
    let nf = d.facets as u64;
    let (r, h) = (0.5 * d.diameter, 0.5 * d.length);
    let phase = d.phase(time);
    let mut points = Vec::new();
    for k in 0..nf {
        // Angles from +x towards -z (drum.rs).
        let a = k as f64 * d.facet_angle + phase;
        let (x, z) = ((r * a.cos()) as f32, (-r * a.sin()) as f32);
        points.extend([x, h as f32, z, x, -h as f32, z]);
    }
    let facets = (0..nf).map(|k| {
        let m = (k + 1) % nf;
        vec![2 * k, 2 * m, 2 * m + 1, 2 * k + 1]
    });
    let ends = [(0..nf).map(|k| 2 * k).collect::<Vec<u64>>(), (0..nf).rev().map(|k| 2 * k + 1).collect()];
    let polys = cells(facets.chain(ends));
    let mut data = Attributes::new();
    data.cell = vec![ints("wall", (0..nf as i32 + 2).collect())];
    xml(polydata(points, [None, None, Some(polys)], data))
}

/// `drum_<step>.vtp` of a drum from a mesh: its triangles turned to the drum's angle, cell
/// data `wall` (the patch, as the contacts and their history number the walls).
fn mesh(m: &Mesh, pose: &DrumPose) -> Result<Vec<u8>, String> {
    let mut points = Vec::with_capacity(9 * m.tris.len());
    for t in &m.tris {
        for v in [t.a, t.a + t.e1, t.a + t.e2] {
            let p = pose.to_lab(v);
            points.extend([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    let polys = cells((0..m.tris.len() as u64).map(|k| vec![3 * k, 3 * k + 1, 3 * k + 2]));
    let mut data = Attributes::new();
    data.cell = vec![ints("wall", m.patch.iter().map(|&p| p as i32).collect())];
    xml(polydata(points, [None, None, Some(polys)], data))
}

/// A `.pvd` collection: each file with its simulated time (s).
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        s.push_str(&format!("    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{file}\"/>\n"));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// The series written so far, from the files in `dir/vtk` (so a resumed run carries on
/// the same collections): (measured step, file name) of `particles_<step>.vtp`, sorted.
fn frames_on_disk(dir: &Path) -> Vec<u64> {
    let mut steps: Vec<u64> = std::fs::read_dir(dir.join("vtk"))
        .map(|d| {
            d.filter_map(|e| {
                let name = e.ok()?.file_name().into_string().ok()?;
                name.strip_prefix("particles_")?.strip_suffix(".vtp")?.parse().ok()
            })
            .collect()
        })
        .unwrap_or_default();
    steps.sort_unstable();
    steps
}

/// Write the frame of measured step `step` (engine time `time`) and rewrite the three
/// collections whole, so that an interrupted run still opens. `time_of(step)` gives the
/// simulated time of each frame on disk.
pub fn write_frame(
    dir: &Path,
    e: &CpuEngine,
    f: &Frame,
    step: u64,
    time_of: impl Fn(u64) -> f64,
) -> Result<(), String> {
    let vdir = dir.join("vtk");
    std::fs::create_dir_all(&vdir).map_err(|x| format!("cannot create {}: {x}", vdir.display()))?;
    let write = |name: String, bytes: Vec<u8>| {
        output::write_atomic(&vdir.join(&name), &bytes).map_err(|x| format!("writing {name}: {x}"))
    };
    write(format!("bridges_{step}.vtp"), bridges(e, f)?)?;
    if let Some(d) = &e.drum {
        write(format!("drum_{step}.vtp"), drum(d, time_of(step))?)?;
    }
    // The particles last: their file marks the frame as whole for `frames_on_disk`.
    write(format!("particles_{step}.vtp"), particles(e, f)?)?;
    let steps = frames_on_disk(dir);
    for kind in ["particles", "bridges", "drum"] {
        if kind == "drum" && e.drum.is_none() {
            continue;
        }
        let entries: Vec<(f64, String)> = steps.iter().map(|&s| (time_of(s), format!("vtk/{kind}_{s}.vtp"))).collect();
        output::write_atomic(&dir.join(format!("{kind}.pvd")), pvd(&entries).as_bytes())
            .map_err(|x| format!("writing {kind}.pvd: {x}"))?;
    }
    Ok(())
}
