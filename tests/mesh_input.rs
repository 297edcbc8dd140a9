//! drum.mesh as a user writes it (docs/scene.md): the path relative to the scene file, the
//! size from the mesh, and every bad mesh refused with exit 2, naming the file, the line or
//! triangle, and what would be right.
use glam::DVec3;
use std::path::{Path, PathBuf};
use std::process::Command;
use wetdem::model::mesh;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wetdem-mesh-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("meshes")).unwrap();
    d
}

/// A bed of 200 spheres of 1 mm in a drum from `meshes/drum.stl` (relative to the scene).
fn scene(extra: &str) -> String {
    format!(
        r#"
[time]
dt = "auto"
rotations = 0.05

[drum]
mesh = "meshes/drum.stl"
froude = 0.5
{extra}

[bed]
count = 200
d_min = 1e-3
size_ratio = 1.0
classes = 1
settle_rotations = 0.02
granule = 10
free_wet = 10
"#
    )
}

fn check(d: &Path, stl: &[u8], extra: &str) -> (i32, String) {
    std::fs::write(d.join("meshes/drum.stl"), stl).unwrap();
    std::fs::write(d.join("s.toml"), scene(extra)).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_wetdem")).arg("check").arg(d.join("s.toml")).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap_or(-1), text)
}

fn drum_stl() -> String {
    mesh::write_ascii("drum", &mesh::faceted_drum(0.02, 0.016, 48))
}

/// Binary STL of triangles (normals zero: they are recomputed).
fn binary(tris: &[[DVec3; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend((tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
        for v in t {
            b.extend([v.x as f32, v.y as f32, v.z as f32].iter().flat_map(|x| x.to_le_bytes()));
        }
        b.extend([0u8; 2]);
    }
    b
}

/// The 48-facet drum as an STL, ASCII and binary, found relative to the scene file from
/// another directory: its diameter and length from the mesh, and the drum's own keys checked
/// against it.
#[test]
fn a_mesh_drum_takes_its_size_from_the_file() {
    let d = dir("good");
    let (code, text) = check(&d, drum_stl().as_bytes(), "");
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("drum D 2.0000e-2 m, L 1.6000e-2 m, mesh") && text.contains("192 triangles in 50 patches"),
        "{text}"
    );
    let (code, text) = check(&d, &binary(&mesh::faceted_drum(0.02, 0.016, 48)), "");
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("192 triangles in 50 patches"), "{text}");
    let (code, text) = check(&d, drum_stl().as_bytes(), "diameter = 0.02\nlength = 0.016");
    assert_eq!(code, 0, "{text}");
    for (extra, want) in [
        (
            "diameter = 0.03",
            "`drum.diameter`: 3.0000e-2 m disagrees with the mesh, which is 2.0000e-2 m across the axis",
        ),
        ("length = 0.02", "`drum.length`: 2.0000e-2 m disagrees with the mesh, which is 1.6000e-2 m along the axis"),
        ("facets = 24", "`drum.facets`: is the built-in drum's"),
        ("mesh_scale = 0", "`drum.mesh_scale`: must be a positive number"),
    ] {
        let (code, text) = check(&d, drum_stl().as_bytes(), extra);
        assert_eq!(code, 2, "{extra}: {text}");
        assert!(text.contains(want), "{extra}: no `{want}` in {text}");
    }
    // In millimetres, with the scale: the same drum.
    let mm: Vec<[DVec3; 3]> = mesh::faceted_drum(20.0, 16.0, 48);
    let (code, text) = check(&d, mesh::write_ascii("mm", &mm).as_bytes(), "mesh_scale = 1e-3");
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("drum D 2.0000e-2 m, L 1.6000e-2 m"), "{text}");
}

/// Every bad mesh: exit 2, the file, where, and what would be right; never a panic.
#[test]
fn bad_meshes_exit_2_naming_the_file_and_the_fault() {
    let d = dir("bad");
    let good = drum_stl();
    let lines: Vec<&str> = good.lines().collect();
    let open: String =
        lines[..lines.len() - 8].iter().map(|l| format!("{l}\n")).collect::<String>() + "endsolid drum\n";
    let mut nan = lines.clone();
    nan[3] = "    vertex nan 0 0";
    let mut word = lines.clone();
    word[4] = "    vertex 1.0 zero 0";
    let truncated: String = lines[..20].iter().map(|l| format!("{l}\n")).collect();
    let mut bin = binary(&mesh::faceted_drum(0.02, 0.016, 48));
    let short = bin[..bin.len() - 30].to_vec();
    bin[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut huge = vec![0u8; 84];
    huge[80..84].copy_from_slice(&(1u32 << 25).to_le_bytes());
    let small = mesh::write_ascii("tiny", &mesh::faceted_drum(0.004, 0.004, 48));
    let join = |v: Vec<&str>| v.iter().map(|l| format!("{l}\n")).collect::<String>();
    let cases: Vec<(&str, Vec<u8>, Vec<&str>)> = vec![
        ("empty", Vec::new(), vec!["drum.stl: the file is empty"]),
        ("open", open.into_bytes(), vec!["the mesh is open: the edge", "has one triangle (", "must be closed"]),
        ("nan", join(nan).into_bytes(), vec!["drum.stl:4: coordinate x of a vertex is nan: it must be finite"]),
        ("word", join(word).into_bytes(), vec!["drum.stl:5: 'zero' is not a number (coordinate y of a vertex)"]),
        ("truncated", truncated.into_bytes(), vec!["drum.stl:16: the file ends inside this facet (truncated"]),
        (
            "short binary",
            short,
            vec![
                "as binary STL it is truncated or padded: its header gives 192 triangles",
                "84 + 50 x 192 = 9684 bytes, the file has 9654",
            ],
        ),
        ("nan binary", bin, vec!["triangle 1 has a corner that is not a finite number"]),
        ("huge", huge, vec!["33554432 triangles, more than the 16777216", "coarsen the mesh"]),
        ("too small", small.into_bytes(), vec!["`bed.count`: 200 particles", "do not fit the drum", "scaled by"]),
    ];
    for (what, bytes, wants) in cases {
        let (code, text) = check(&d, &bytes, "");
        assert_eq!(code, 2, "{what}: {text}");
        assert!(!text.contains("panicked"), "{what}: {text}");
        for w in wants {
            assert!(text.contains(w), "{what}: no `{w}` in {text}");
        }
    }
    // A missing file, named with the scene key.
    std::fs::remove_file(d.join("meshes/drum.stl")).ok();
    std::fs::write(d.join("s.toml"), scene("").replace("meshes/drum.stl", "meshes/none.stl")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_wetdem")).arg("check").arg(d.join("s.toml")).output().unwrap();
    let text = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("drum.mesh") && text.contains("none.stl: cannot read the mesh"), "{text}");
}

/// A mesh drum's run continued from its checkpoint (the recorded scene.toml names the mesh
/// by its absolute path and the wall histories are keyed by patch) ends in the same bits as
/// the run made in one go.
#[test]
fn a_mesh_drum_run_resumes_to_the_same_bits() {
    let d = dir("resume");
    let run = |out: &str, rotations: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_wetdem"))
            .args(["run", "configs/lifter-drum.toml", "-q", "--out"])
            .arg(d.join(out))
            .args(["--set", "bed.count=300", "--set", "bed.granule=20", "--set", "bed.free_wet=20"])
            .args(["--set", "bed.settle_rotations=0.1", "--set", "output.vtk=false", "--set"])
            .arg(format!("time.rotations={rotations}"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run("whole", "0.3");
    run("parts", "0.15");
    let o = Command::new(env!("CARGO_BIN_EXE_wetdem"))
        .args(["run", "-q", "--resume"])
        .arg(d.join("parts"))
        .args(["--set", "time.rotations=0.3"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let state = |k: &str| std::fs::read_to_string(d.join(k).join("state_final.csv")).unwrap();
    assert_eq!(state("whole"), state("parts"), "the resumed run's final state differs");
}
