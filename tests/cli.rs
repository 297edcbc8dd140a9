//! The command line as a user runs it: bad inputs (exit 2), stability refusal, outputs,
//! no silent overwrite, instability (exit 3).
use std::path::{Path, PathBuf};
use std::process::Command;

fn wetdem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wetdem"))
}

fn tmp(name: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("wetdem-test-{}-{name}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A small valid scene with explicit particles, to be broken one key at a time.
const BASE: &str = r#"
[time]
dt = 1e-5
steps = 10

[drum]
diameter = 0.02
facets = 24
froude = 0.5

[[particle]]
pos = [0.0, 0.0, -0.005]
radius = 5e-4
wet = true

[[particle]]
pos = [0.0, 0.0, -0.0039]
radius = 5e-4
wet = true
"#;

fn check_scene(text: &str) -> (i32, String) {
    let d = tmp("scene");
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let out = wetdem().arg("check").arg(&f).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn base_scene_is_valid() {
    let (code, err) = check_scene(BASE);
    assert_eq!(code, 0, "{err}");
}

/// A free wet cluster (no drum): 50 spheres of 1 mm in a ball, random velocities.
const CLUSTER: &str = "gravity = [0.0, 0.0, 0.0]\n[time]\ndt = \"auto\"\nsteps = 200\n\
[cluster]\ncount = 50\nd_min = 1e-3\npacking = 0.3\nspeed = 0.01\n[output]\ngranule_every = 100\n";

/// A `[cluster]` scene runs, places its particles inside the ball without overlaps, wet,
/// with the requested root-mean-square speed and no net momentum.
#[test]
fn a_cluster_scene_runs() {
    let (sc, src) = wetdem::experiment::scene::parse_scene("cluster", CLUSTER, &[]).unwrap();
    let st = wetdem::experiment::run::setup(&sc, &src).unwrap();
    let p = &st.engine.p;
    assert_eq!(p.len(), 50);
    assert!(p.wet.iter().all(|&w| w));
    let rms = (p.vel.iter().map(|v| v.length_squared()).sum::<f64>() / 50.0).sqrt();
    assert!((rms - 0.01).abs() < 1e-12, "rms speed {rms}");
    let momentum: glam::DVec3 = p.vel.iter().zip(&p.radius).map(|(v, r)| *v * r.powi(3)).sum();
    assert!(momentum.length() < 1e-15, "net momentum {momentum}");
    for i in 0..50 {
        for j in 0..i {
            assert!((p.pos[i] - p.pos[j]).length() >= p.radius[i] + p.radius[j], "overlap {i} {j}");
        }
    }
    let d = tmp("cluster");
    let scene = d.join("cluster.toml");
    std::fs::write(&scene, CLUSTER).unwrap();
    let out = wetdem().args(["run", "-q"]).arg(&scene).arg("--out").arg(d.join("run")).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn bad_inputs_exit_2_naming_the_culprit() {
    let cases: Vec<(String, &str)> = vec![
        // (scene text, what the message must name)
        (BASE.replace("steps = 10", "steps = 10\nstesp = 3"), "unknown field `stesp`"),
        (BASE.replace("dt = 1e-5", "dt = \"fast\""), "\"auto\""),
        (BASE.replace("dt = 1e-5", "dt = -1e-5"), "time.dt"),
        (BASE.replace("facets = 24", "facets = 2"), "drum.facets"),
        (BASE.replace("diameter = 0.02", "diameter = -0.02"), "drum.diameter"),
        (BASE.replace("diameter = 0.02", "diameter = 0.0009"), "too small for the largest particle"),
        (BASE.replace("pos = [0.0, 0.0, -0.0039]", "pos = [0.0, 0.0, -0.02]"), "particle[1].pos"),
        (
            BASE.replace("radius = 5e-4\nwet = true\n\n[[particle]]", "radius = 0.0\nwet = true\n\n[[particle]]"),
            "particle[0].radius",
        ),
        (BASE.replace("steps = 10", "rotations = 1.0\nsteps = 10"), "not both"),
        (BASE.replace("steps = 10", ""), "time.steps"),
        (
            BASE.replace("[drum]\ndiameter = 0.02\nfacets = 24\nfroude = 0.5", "")
                .replace("steps = 10", "rotations = 2.0"),
            "needs a [drum]",
        ),
        (BASE.replace("froude = 0.5", "froude = 0.5\nomega = 3.0"), "not both"),
        (format!("[material]\ndensity = 0.0\n{BASE}"), "material.density"),
        (format!("[liquid]\ncontact_angle_deg = 95.0\n{BASE}"), "liquid.contact_angle_deg"),
        (format!("[liquid]\nliquid_content = 1.5\n{BASE}"), "liquid.liquid_content"),
        (BASE.replace("dt = 1e-5", "dt = 1e-3"), "spring stability limit"),
        (format!("{BASE}\n[bed]\ncount = 10\nd_min = 1e-3\nsize_ratio = 1.0\n"), "cannot be combined"),
        ("[time]\ndt = 1e-5\nsteps = 1\n".to_string(), "no particles"),
        ("[time\ndt = 1".to_string(), "s.toml:1"),
        (format!("{BASE}\n[output]\nsamples_per_rotation = 0\n"), "output.samples_per_rotation"),
        (format!("{BASE}\n[cluster]\ncount = 10\nd_min = 1e-3\n"), "cannot be combined with [drum]"),
        (CLUSTER.replace("packing = 0.3", "packing = 0.6"), "cluster.packing"),
        (CLUSTER.replace("count = 50", "count = 50\nsize_ratio = 2.0"), "cluster.classes"),
        (CLUSTER.replace("speed = 0.01", "speed = -1.0"), "cluster.speed"),
        (format!("{BASE}\n[numerics]\ngpu_precision = \"f16\"\n"), "expected one of `auto`, `f32`, `mixed`, `f64`"),
    ];

    for (text, want) in &cases {
        let (code, err) = check_scene(text);
        assert_eq!(code, 2, "expected exit 2 for a scene that should mention {want:?}; got {code}: {err}");
        assert!(err.contains(want), "message should name {want:?}: {err}");
    }
    assert!(cases.len() >= 10);
}

#[test]
fn line_numbers_point_at_the_key() {
    let text = BASE.replace("facets = 24", "facets = 2");
    let line = text.lines().position(|l| l.starts_with("facets")).unwrap() + 1;
    let (_, err) = check_scene(&text);
    assert!(err.contains(&format!("s.toml:{line}: `drum.facets`")), "{err}");
}

#[test]
fn bad_set_overrides_exit_2() {
    let out = wetdem().args(["check", "--set", "time.dt=-3"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--set: `time.dt`"));
    let out = wetdem().args(["check", "--set", "bed.cuont=3"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown field `cuont`"));
}

/// docs/model.md 6 and docs/stability.md: Table 1's dt = 1e-7 s is refused with the force
/// pass's treatments (explicit: the dashpot limit; exponential: the tangential index of
/// 5.06, at least 4), each naming a dt that passes; t_col/10 is refused with explicit dashpots by the
/// combined dashpot + lubrication limit of wet contacts. The preset's split treatment runs
/// Table 1's dt (its index is the spring's alone, 3.06), saying that it is not accurate
/// there in any sweep count (four sweeps held 30 % more bonds in the drum) and naming
/// t_col/5; the exponential treatment at t_col/10 starts too, saying
/// that it is inaccurate and which dt is not (docs/stability.md 4). `allow_unstable` runs
/// Table 1's dt with exponential dashpots anyway and records why it was unsafe.
#[test]
fn table1_dt_is_refused_and_the_preset_runs() {
    let scene = repo("configs/paper-table1.toml");
    let check = |sets: &[&str]| {
        let mut c = wetdem();
        c.arg("check").arg(&scene);
        for s in sets {
            c.args(["--set", s]);
        }
        let out = c.output().unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let (code, err) = check(&["time.dt=1e-7", "time.viscous=explicit"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("dashpot limit") && err.contains("would pass"), "{err}");
    let (code, err) = check(&["time.dt=1e-7", "time.viscous=exponential"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("tangential spring-dashpot") && err.contains("5.06") && err.contains("would pass"), "{err}");
    // At t_col/10 (3.0e-8 s) explicit dashpots pass the dashpot (3.7e-8 s) and
    // lubrication (5.0e-8 s) limits but not their sum on a wet contact (2.5e-8 s).
    let (code, err) = check(&["time.viscous=explicit", "time.steps_per_collision=10"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("wet-contact limit"), "{err}");
    // Stable but not accurate: said, with the dt that is (exponential: t_col/198, 1.5e-9 s;
    // split in two sweeps at Table 1's dt: t_col/5, and no sweep count offered instead).
    let (code, out) = check_out(&scene, &["time.viscous=exponential", "time.steps_per_collision=10"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("heavily damped") && out.contains("dt <= 1.518") && out.contains("damping_sweeps = 1"),
        "{out}"
    );
    let (code, out) = check_out(&scene, &["time.dt=1e-7"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("split:2") && out.contains("dt <= 6.0") && !out.contains("damping_sweeps = 4"), "{out}");
    let (code, out) = check_out(&scene, &[]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("split:2") && !out.contains("heavily damped"), "{out}");
    // The refusal comes before either engine starts: the GPU backend refuses alike.
    let out = wetdem()
        .args(["run", "-q", "--backend", "gpu"])
        .arg(&scene)
        .args(["--set", "time.dt=1e-7", "--set", "time.viscous=exponential", "--out"])
        .arg(tmp("table1-gpu").join("run"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("tangential spring-dashpot") && err.contains("would pass"), "{err}");

    // A small, short version of the preset runs; Table 1's dt with allow_unstable too,
    // recording the refusal it overrode.
    let d = tmp("table1");
    let verbatim = ["time.dt=1e-7", "time.allow_unstable=true", "time.viscous=exponential"];
    for (name, extra) in [("preset", None), ("verbatim", Some(verbatim))] {
        let mut c = wetdem();
        c.args(["run", "-q"]).arg(&scene);
        for s in ["bed.count=400", "bed.granule=20", "bed.free_wet=20", "bed.settle_rotations=0.002"] {
            c.args(["--set", s]);
        }
        c.args(["--set", "time.rotations=0.002"]);
        for s in extra.iter().flatten() {
            c.args(["--set", s]);
        }
        let out = c.arg("--out").arg(d.join(name)).output().unwrap();
        let code = out.status.code();
        assert!(
            code == Some(0) || (extra.is_some() && code == Some(3)),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(name).join("summary.json")).unwrap()).unwrap();
        if extra.is_some() && code == Some(0) {
            let warnings = summary["stability"]["warnings"].as_array().unwrap();
            assert!(warnings.iter().any(|w| w.as_str().unwrap().contains("allow_unstable: ")), "{warnings:?}");
        }
    }
}

/// `wetdem check SCENE --set ...`: its exit code and what it printed (stdout and stderr).
fn check_out(scene: &std::path::Path, sets: &[&str]) -> (Option<i32>, String) {
    let mut c = wetdem();
    c.arg("check").arg(scene);
    for s in sets {
        c.args(["--set", s]);
    }
    let out = c.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code(), text)
}

/// The quick scene, shortened: every output of docs/scene.md, the granule bookkeeping
/// `N_g = seed + N_g+ - N_g-` at every sample, no silent overwrite.
#[test]
fn a_bed_run_writes_all_outputs_and_never_overwrites() {
    let d = tmp("quick").join("run");
    let args = |force: bool| {
        let mut c = wetdem();
        c.args(["run", "-q", "--set", "time.rotations=0.3", "--set", "bed.settle_rotations=0.2"])
            .args(["--set", "bed.count=1000", "--set", "bed.granule=50", "--set", "bed.free_wet=100"])
            .args(["--set", "output.state_every=2000", "--out"])
            .arg(&d);
        if force {
            c.arg("--force");
        }
        c.output().unwrap()
    };
    let out = args(false);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["scene.toml", "summary.json", "granule.csv", "state_final.csv", "state_2000.csv", "bonds_final.csv"] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    // The bonds at the end, as the last granule sample counts them, with their bridges'
    // liquid: the model's L_a/n_a + L_b/n_b, so together at most all the liquid.
    let r = wetdem::experiment::run::results::RunResults::load(&d).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert_eq!(r.bonds.len() as f64, r.granule.numbers("bonds").unwrap().last().copied().unwrap());
    let in_bridges: f64 = r.bonds.iter().map(|b| b.2).sum();
    let total = summary["liquid"]["total"].as_f64().unwrap();
    assert!(in_bridges > 0.0 && in_bridges <= total * (1.0 + 1e-12), "{in_bridges} of {total}");
    assert!(r.bonds.windows(2).all(|w| (w[0].0, w[0].1) < (w[1].0, w[1].1)) && r.bonds.iter().all(|b| b.0 < b.1));
    let g = std::fs::read_to_string(d.join("granule.csv")).unwrap();
    let mut lines = g.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,time,rotations,n_g,accreted,eroded,bonds,free_wet,accreted_distinct,eroded_distinct,granule_y,other_y,axial_msd"
    );
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert!(rows.len() >= 3);
    let half = 0.5 * summary["drum"]["length"].as_f64().unwrap();
    for r in &rows {
        assert_eq!(r[3], 50.0 + r[4] - r[5], "N_g = 50 + N_g+ - N_g- at {r:?}");
        // the granule's centroid lies inside the drum; the displacement since wetting is
        // zero at wetting and at most the drum's length squared
        assert!(r[10].abs() <= half && r[12] >= 0.0 && r[12] <= 4.0 * half * half, "{r:?}");
    }
    assert_eq!(rows[0][12], 0.0, "the axial displacement at wetting");
    assert_eq!(summary["axial"]["granule_y"].as_f64(), Some(rows[rows.len() - 1][10]));
    let state = std::fs::read_to_string(d.join("state_final.csv")).unwrap();
    assert!(state.starts_with("id,x,y,z,vx,vy,vz,wx,wy,wz,radius,wet,granule\n"));
    assert_eq!(state.lines().count(), 1001);
    // The recorded scene runs again as it is and reads back the overrides.
    let recorded = std::fs::read_to_string(d.join("scene.toml")).unwrap();
    assert!(recorded.contains("rotations = 0.3"));
    // Existing results are refused without --force, replaced with it.
    let again = args(false);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert_eq!(args(true).status.code(), Some(0));
}

/// A run that blows up stops with exit 3, names the particle and step, keeps its files:
/// on the CPU engine and on the GPU's f32 and f64 kernels.
#[test]
fn an_unstable_run_exits_3_and_keeps_what_it_wrote() {
    let d = tmp("unstable");
    let f = d.join("s.toml");
    // Two particles rammed into each other at 50 m/s with a dt near the spring limit.
    let text = BASE
        .replace("wet = true\n\n[[particle]]", "wet = true\nvel = [0.0, 0.0, 50.0]\n\n[[particle]]")
        .replace("dt = 1e-5", "dt = 1.5e-4\nallow_unstable = true");
    std::fs::write(&f, text).unwrap();
    let backends: [&[&str]; 3] =
        [&[], &["--backend", "gpu"], &["--backend", "gpu", "--set", "numerics.gpu_precision=f64"]];
    for (k, backend) in backends.into_iter().enumerate() {
        let run = d.join(format!("run{k}"));
        let out = wetdem().args(["run", "-q"]).arg(&f).args(backend).arg("--out").arg(&run).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{backend:?}: {err}");
        assert!(err.contains("unstable at step") && err.contains("particle"), "{backend:?}: {err}");
        let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
        assert!(summary.contains("\"unstable\""), "{backend:?}");
        assert!(
            std::fs::read_dir(&run).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().starts_with("state_")),
            "{backend:?}"
        );
    }
}

/// `--backend gpu` runs the same scene on the GPU engine (lavapipe in CI) and writes the
/// same outputs, recording the adapter; in f32 and in f64.
#[test]
fn the_gpu_backend_runs_a_bed() {
    for precision in ["f32", "f64"] {
        gpu_run(precision);
    }
}

fn gpu_run(precision: &str) {
    let d = tmp(&format!("gpu-{precision}")).join("run");
    let out = wetdem()
        .args(["run", "-q", "--backend", "gpu", "--set", "time.rotations=0.1", "--set", "bed.settle_rotations=0.05"])
        .args(["--set", "bed.count=800", "--set", "bed.granule=40", "--set", "bed.free_wet=60"])
        .args(["--set", &format!("numerics.gpu_precision={precision}"), "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["backend"], "gpu");
    assert_eq!(summary["precision"], precision);
    assert!(summary["adapter"].as_str().is_some_and(|a| !a.is_empty()));

    assert!(summary["liquid"]["max_relative_drift"].as_f64().unwrap() < 1e-12);
    let g = std::fs::read_to_string(d.join("granule.csv")).unwrap();
    for row in g.lines().skip(1) {
        let r: Vec<f64> = row.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(r[3], 40.0 + r[4] - r[5]);
    }
    assert_eq!(std::fs::read_to_string(d.join("state_final.csv")).unwrap().lines().count(), 801);
}

/// At the paper's 10 um scale f32 positions do not resolve the resting contacts: with
/// the default `numerics.gpu_precision = "auto"`, `--backend gpu` runs the mixed kernels
/// (f64 positions) and the start-up report and summary say so; asking for f32 runs f32
/// with the warning.
#[test]
fn the_gpu_backend_takes_mixed_precision_at_10um() {
    for (precision, want) in [("auto", "mixed"), ("f32", "f32")] {
        let d = tmp(&format!("gpu-10um-{precision}")).join("run");
        let out = wetdem()
            .args([
                "run",
                "bench/wet-10um-5k",
                "--backend",
                "gpu",
                "--set",
                "bed.count=300",
                "--set",
                "time.rotations=0.002",
            ])
            .args(["--set", "bed.settle_rotations=0.01", "--set", "bed.granule=20", "--set", "bed.free_wet=20"])
            .args(["--set", &format!("numerics.gpu_precision={precision}"), "--out"])
            .arg(&d)
            .output()
            .unwrap();
        let log = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{log}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["precision"], want, "{log}");
        let warned = summary.to_string().contains("resting contacts are not resolved");
        if want == "mixed" {
            assert!(log.contains("precision auto: mixed precision (f64 positions, f32 forces)"), "{log}");
            assert!(!warned, "{summary}");
        } else {
            assert!(log.contains("warning: GPU engine (f32)") && warned, "{log}");
        }
    }
}

/// The presets are built into the binary: from a directory without configs/, `check`,
/// `study --list` and the bench's and stress's scenes still resolve (an installed binary
/// runs them anywhere).
#[test]
fn presets_resolve_outside_the_repository() {
    let d = tmp("anywhere");
    for args in
        [vec!["check", "bench/dry-5k"], vec!["check", "configs/bench/wet-10um-5k.toml"], vec!["check", "paper-mm"]]
    {
        let out = wetdem().args(&args).current_dir(&d).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let out = wetdem().args(["study", "study/quick", "--list"]).current_dir(&d).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 6);
    let out = wetdem().args(["check", "no-such-preset"]).current_dir(&d).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// A bed that cannot fit its drum is refused before the pour tries (which would run for
/// hours at 2e6 particles): the dry 50k drum overfilled 4x and 40x, naming the fill asked
/// for, how many fit and a diameter that holds them; and a bed that fits still pours.
#[test]
fn an_overfilled_drum_is_refused_before_the_pour() {
    let scene = repo("configs/bench/dry-50k.toml");
    for n in ["200000", "2000000"] {
        let (code, err) = check_out(&scene, &[&format!("bed.count={n}")]);
        assert_eq!(code, Some(2), "{err}");
        for part in
            ["`bed.count`", &format!("{n} particles"), "do not fit the drum", "a fill of", "fit, or a drum of diameter"]
        {
            assert!(err.contains(part), "bed.count={n}: no `{part}` in {err}");
        }
    }
    // 5000 of them fit easily (a fill of 2 %)
    let (code, err) = check_out(&scene, &["bed.count=5000"]);
    assert_eq!(code, Some(0), "{err}");
}

/// `check --backend gpu` says what the GPU run needs against the adapter's limits (on the
/// software adapter the tests run on: lavapipe's 128 MiB binding), and fails naming the
/// adapter asked for where there is none of that name. The quick scene's 3000 particles at
/// 29 slots in f32: a largest binding of 4 bytes x 29 slots x their rows, well inside.
#[test]
fn check_says_what_a_gpu_run_needs() {
    let out = wetdem().args(["check", "quick", "--backend", "gpu"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{text} (a GPU adapter is needed: apt-get install mesa-vulkan-drivers)");
    for p in ["f32", "mixed", "f64"] {
        let line = text.lines().find(|l| l.trim_start().starts_with(&format!("{p}:"))).unwrap_or_default();
        assert!(line.contains("MiB of device memory") && line.contains("(fits)"), "{p}: {text}");
    }
    let out = wetdem().args(["check", "quick", "--backend", "gpu", "--adapter", "no-such-card"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no-such-card"), "{err}");
}
