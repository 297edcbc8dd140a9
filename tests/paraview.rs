//! ParaView output (docs/scene.md, "ParaView"): the VTK files read back with vtkio and
//! held to the run's own state (counts, arrays, positions, times), then opened and
//! rendered by ParaView itself (`pvpython`, tests/paraview/check_and_render.py). Without
//! pvpython the second test fails saying how to install it.
use std::path::{Path, PathBuf};
use std::process::Command;
use vtkio::model::{Attribute, DataSet, IOBuffer, Piece, Vtk};

fn run_with_vtk() -> PathBuf {
    static ONCE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("wetdem-vtk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = Command::new(env!("CARGO_BIN_EXE_wetdem"))
            .args(["run", "--backend", "cpu", "-q", "--out"])
            .arg(&dir)
            .args(["--set", "bed.count=600", "--set", "bed.granule=40", "--set", "bed.free_wet=60"])
            .args(["--set", "bed.settle_rotations=0.2", "--set", "time.rotations=0.5"])
            .args(["--set", "output.vtk=true", "--set", "output.state_every=2000"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        dir
    })
    .clone()
}

fn piece(path: &Path) -> vtkio::model::PolyDataPiece {
    let vtk = Vtk::import(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    match vtk.data {
        DataSet::PolyData { mut pieces, .. } => match pieces.remove(0) {
            Piece::Inline(p) => *p,
            _ => panic!("not inline"),
        },
        _ => panic!("not PolyData"),
    }
}

fn f32s(b: &IOBuffer) -> Vec<f32> {
    match b {
        IOBuffer::F32(v) => v.clone(),
        other => panic!("expected f32, got {:?}", other.scalar_type()),
    }
}

fn array<'a>(p: &'a vtkio::model::PolyDataPiece, name: &str) -> &'a IOBuffer {
    p.data
        .point
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == name => Some(&d.data),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no array {name}"))
}

/// The final frame holds the final state (positions to f32 rounding, 6e-8 relative;
/// wet flags exactly), one bridge per bond of the last sample, and the collections list
/// each frame once with the simulated times of their steps.
#[test]
fn vtk_files_hold_the_state_they_were_written_from() {
    let dir = run_with_vtk();
    let state = std::fs::read_to_string(dir.join("state_final.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        state.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let steps = summary["steps"].as_u64().unwrap();
    let p = piece(&dir.join(format!("vtk/particles_{steps}.vtp")));
    let pos = f32s(&p.points);
    assert_eq!(pos.len(), 3 * rows.len());
    let ids = match array(&p, "id") {
        IOBuffer::I32(v) => v.clone(),
        _ => panic!("id not i32"),
    };
    let wet = match array(&p, "wet") {
        IOBuffer::I32(v) => v.clone(),
        _ => panic!("wet not i32"),
    };
    let scale = rows.iter().flat_map(|r| r[1..4].iter()).fold(0.0f64, |a, x| a.max(x.abs()));
    for (k, &id) in ids.iter().enumerate() {
        let r = &rows[id as usize];
        for c in 0..3 {
            assert!((pos[3 * k + c] as f64 - r[1 + c]).abs() <= 6e-8 * scale, "particle {id}");
        }
        assert_eq!(wet[k] as f64, r[11], "wet flag of {id}");
    }
    let granule = std::fs::read_to_string(dir.join("granule.csv")).unwrap();
    let bonds: usize = granule.lines().last().unwrap().split(',').nth(6).unwrap().parse().unwrap();
    let b = piece(&dir.join(format!("vtk/bridges_{steps}.vtp")));
    assert_eq!(b.lines.as_ref().map(|l| l.num_cells()).unwrap_or(0), bonds);
    let d = piece(&dir.join(format!("vtk/drum_{steps}.vtp")));
    let facets = summary["drum"]["facets"].as_u64().unwrap() as usize;
    assert_eq!(d.polys.as_ref().unwrap().num_cells(), facets + 2);

    // The collections: frames at 0, every 2000 measured steps and the last, at times
    // t0 + step dt (t0 the time at wetting, the settling's end).
    let dt = summary["dt"].as_f64().unwrap();
    let t0 = summary["settle_steps"].as_u64().unwrap() as f64 * dt;
    let pvd = std::fs::read_to_string(dir.join("particles.pvd")).unwrap();
    let mut want: Vec<u64> = (0..steps).step_by(2000).collect();
    want.push(steps);
    let got: Vec<(f64, u64)> = pvd
        .lines()
        .filter(|l| l.contains("<DataSet"))
        .map(|l| {
            let t: f64 = l.split("timestep=\"").nth(1).unwrap().split('"').next().unwrap().parse().unwrap();
            let s: u64 = l.split("particles_").nth(1).unwrap().split('.').next().unwrap().parse().unwrap();
            (t, s)
        })
        .collect();
    assert_eq!(got.iter().map(|g| g.1).collect::<Vec<_>>(), want);
    for (t, s) in got {
        assert!((t - (t0 + s as f64 * dt)).abs() <= 1e-12 * t.max(1e-12), "frame {s} at {t} s");
    }
}

/// ParaView opens the three collections, finds the arrays, counts and times the run
/// wrote, and renders the last frame (tests/paraview/check_and_render.py).
#[test]
fn paraview_opens_and_renders_the_series() {
    let dir = run_with_vtk();
    pvpython("check_and_render.py", &dir, &dir.join("frame.png"));
}

/// A drum from a mesh (configs/lifter-drum.toml, its four lifter bars) in ParaView: every
/// drum frame holds the mesh's triangles, turned about +y by omega times the frames' time
/// apart (to f32 points' rounding: 2e-8 rad measured, 1e-5 asserted), and it renders
/// (tests/paraview/check_mesh.py).
#[test]
fn paraview_shows_the_mesh_drum_turning() {
    let dir = std::env::temp_dir().join(format!("wetdem-vtk-mesh-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_wetdem"))
        .args(["run", "configs/lifter-drum.toml", "--backend", "cpu", "-q", "--out"])
        .arg(&dir)
        .args(["--set", "bed.count=600", "--set", "bed.granule=40", "--set", "bed.free_wet=60"])
        .args(["--set", "bed.settle_rotations=0.2", "--set", "time.rotations=0.3", "--set", "output.state_every=2000"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let steps = summary["steps"].as_u64().unwrap();
    let d = piece(&dir.join(format!("vtk/drum_{steps}.vtp")));
    assert_eq!(d.polys.as_ref().unwrap().num_cells() as u64, summary["drum"]["mesh"]["triangles"].as_u64().unwrap());
    pvpython("check_mesh.py", &dir, &dir.join("mesh.png"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// thermo.csv and granules.csv against the run's bookkeeping: the liquid in bridges plus
/// films is the total liquid at every line (docs/model.md 4; ~1000 terms of one sign round to
/// ~1e-13 relative, so 1e-12), the drift column says so too; every granules.csv row
/// accounts for every wet particle, its largest component holds at least the granule's
/// N_g of the same sample; granule.png exists.
#[test]
fn thermo_and_granule_logs_match_the_bookkeeping() {
    let dir = run_with_vtk();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let total = summary["liquid"]["total"].as_f64().unwrap();
    let wet = summary["wet"].as_u64().unwrap() as usize;
    let thermo = std::fs::read_to_string(dir.join("thermo.csv")).unwrap();
    let lines: Vec<&str> = thermo.lines().skip(1).collect();
    assert!((90..=110).contains(&lines.len()), "{} thermo lines (about 100 by default)", lines.len());
    for l in &lines {
        let f: Vec<&str> = l.split(',').collect();
        let (bridges, films, drift): (f64, f64, f64) =
            (f[9].parse().unwrap(), f[10].parse().unwrap(), f[11].parse().unwrap());
        assert!(((bridges + films) - total).abs() <= 1e-12 * total, "{l}");
        assert!(drift <= 1e-12, "{l}");
    }
    let granule = std::fs::read_to_string(dir.join("granule.csv")).unwrap();
    let n_g: Vec<usize> = granule.lines().skip(1).map(|l| l.split(',').nth(3).unwrap().parse().unwrap()).collect();
    let granules = std::fs::read_to_string(dir.join("granules.csv")).unwrap();
    let rows: Vec<&str> = granules.lines().skip(1).collect();
    assert_eq!(rows.len(), n_g.len(), "one granules.csv row per granule sample");
    for (row, &ng) in rows.iter().zip(&n_g) {
        let f: Vec<&str> = row.split(',').collect();
        let sizes: Vec<(usize, usize)> = f[10]
            .split(' ')
            .map(|p| {
                let (s, c) = p.split_once(':').unwrap();
                (s.parse().unwrap(), c.parse().unwrap())
            })
            .collect();
        assert_eq!(sizes.iter().map(|(s, c)| s * c).sum::<usize>(), wet, "{row}");
        assert_eq!(f[2].parse::<usize>().unwrap(), wet);
        assert!(f[5].parse::<usize>().unwrap() >= ng, "{row}: largest below N_g {ng}");
    }
    assert!(dir.join("granule.png").is_file());
}

/// Run tests/paraview/SCRIPT with pvpython on a run's folder, writing a picture to `png`:
/// it must say "ok: " and leave a picture. Without pvpython the test fails saying how to
/// install it.
fn pvpython(script: &str, dir: &Path, png: &Path) {
    let have = |c: &str| {
        Command::new("sh").args(["-c", &format!("command -v {c}")]).output().is_ok_and(|o| o.status.success())
    };
    assert!(
        have("pvpython"),
        "pvpython not found: install ParaView (Debian: apt-get install paraview xvfb) to run this test"
    );
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/paraview").join(script);
    // A private Xvfb whenever one is installed, even where DISPLAY is set: an inherited
    // DISPLAY may name no server (CI's `:0` did, and pvpython aborts on it). `-displayfd`
    // prints its display number once it accepts clients (xvfb-run's fixed wait lost that
    // race on a loaded machine). Without Xvfb, the inherited display.
    let mut cmd = Command::new("pvpython");
    let xvfb = have("Xvfb").then(Xvfb::start);
    if let Some(x) = &xvfb {
        cmd.env("DISPLAY", &x.display);
    }
    let out = cmd.arg(&script).arg(dir).arg(png).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    println!("{text}");
    let hint = if xvfb.is_none() { "\n(no Xvfb: install it, Debian: apt-get install xvfb)" } else { "" };
    assert!(out.status.success() && text.contains("ok: "), "{text}{hint}");
    assert!(std::fs::metadata(png).map(|m| m.len() > 10_000).unwrap_or(false), "no picture: {text}");
}

/// A private X server for pvpython, stopped when dropped.
struct Xvfb {
    child: std::process::Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        use std::io::BufRead;
        let mut child = Command::new("Xvfb")
            // -noreset: pvpython connects more than once, and a server that resets when its
            // last client leaves refused the next connection on a loaded machine (without
            // it 1 of 6 runs passed beside two studies, with it 4 of 4).
            .args(["-displayfd", "1", "-screen", "0", "1280x1024x24", "-nolisten", "tcp", "-noreset"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("Xvfb did not start (Debian: apt-get install xvfb)");
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        assert!(!line.trim().is_empty(), "Xvfb printed no display number");
        Xvfb { child, display: format!(":{}", line.trim()) }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        // SIGTERM first, so that Xvfb removes its socket and lock file (a SIGKILL left
        // /tmp/.X11-unix/X<n> behind); SIGKILL if it has not gone within 2 s.
        let _ = Command::new("kill").args(["-TERM", &self.child.id().to_string()]).status();
        for _ in 0..40 {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
