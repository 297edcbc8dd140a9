//! Checkpoints and resuming (docs/scene.md): a CPU run interrupted anywhere and resumed
//! from its checkpoint ends bit-identical to the uninterrupted run (state and granule
//! files byte for byte); a finished run continued to a longer horizon ends bit-identical
//! to the run to that horizon; SIGINT writes the checkpoint and exits 130; a checkpoint of
//! another scene or format is refused with exit 2, never used.
use std::path::{Path, PathBuf};
use std::process::Command;
use wetdem::experiment::run::{execute, BackendChoice, RunError, RunOptions};
use wetdem::experiment::scene::{load_scene, parse_scene, QUICK_SCENE};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wetdem-ck-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// 400 spheres, a third of a rotation of settling and 1.2 measured rotations (about 2000
/// settling steps, 12 granule samples, a checkpoint every 700 steps so that resumed runs
/// also pass periodic checkpoints).
const SETS: [&str; 7] = [
    "bed.count=400",
    "bed.granule=30",
    "bed.free_wet=40",
    "bed.settle_rotations=0.3",
    "time.rotations=1.2",
    "output.checkpoint_every=700",
    "numerics.threads=1",
];

fn opts(out: &Path) -> RunOptions {
    RunOptions { out: Some(out.to_path_buf()), quiet: true, backend: BackendChoice::Cpu, ..Default::default() }
}

/// The final state, the granule log, the granule samples and the thermo log but its
/// timing columns (thermo.csv and granules.csv are written at most once a second and at
/// checkpoints: a resumed run continues them from the files).
fn files(dir: &Path) -> (Vec<u8>, Vec<u8>, Vec<u8>, Vec<String>) {
    let read = |name: &str| std::fs::read(dir.join(name)).unwrap();
    let thermo = String::from_utf8(read("thermo.csv")).unwrap();
    let untimed = thermo.lines().map(|l| l.split(',').take(13).collect::<Vec<_>>().join(",")).collect();
    (read("state_final.csv"), read("granule.csv"), read("granules.csv"), untimed)
}

#[test]
fn a_resumed_run_is_bit_identical_to_the_uninterrupted_one() {
    resumed_runs_are_bit_identical("quick", QUICK_SCENE, &[]);
}

/// The same under Hertz-Mindlin, the epsd rolling law and Willett's bridge (the
/// hertz-drum preset): the contacts' rolling torques, which a checkpoint holds in its
/// section after the engine's, come back with the rest (without them the resumed runs
/// differ from the first step on: checked by dropping the section).
#[test]
fn a_resumed_run_under_the_rolling_law_is_bit_identical_to_the_uninterrupted_one() {
    let text = wetdem::experiment::presets::preset("hertz-drum").unwrap();
    resumed_runs_are_bit_identical("hertz-drum", text, &["bed.settle_rotations=0.15", "time.rotations=0.3"]);
}

fn resumed_runs_are_bit_identical(name: &str, text: &str, more: &[&str]) {
    let mut sets: Vec<String> = SETS.map(String::from).to_vec();
    sets.extend(more.iter().map(|s| s.to_string()));
    let (scene, src) = parse_scene(name, text, &sets).unwrap();
    let whole = tmp(&format!("{name}-whole"));
    let r = execute(&scene, &src, &opts(&whole)).unwrap();
    let settle = r.summary["settle_steps"].as_u64().unwrap();
    let steps = r.summary["steps"].as_u64().unwrap();
    let sample = steps / 12;
    let reference = files(&whole);
    // Mid-settling, at the end of settling (before wetting), between two granule samples,
    // on a sample, and twice in one run (resumed, interrupted again, resumed).
    let points: Vec<Vec<u64>> = vec![
        vec![settle / 3],
        vec![settle],
        vec![settle + 2 * sample + sample / 2],
        vec![settle + 5 * sample],
        vec![settle / 2, settle + 7 * sample + 3],
    ];
    for stops in points {
        let dir = tmp(&format!("{name}-cut-{}", stops[0]));
        let mut o = opts(&dir);
        for (k, &at) in stops.iter().enumerate() {
            o.stop_after = Some(at);
            o.resume = k > 0;
            let run_scene =
                if k > 0 { load_scene(&dir.join("scene.toml"), &[]).unwrap() } else { (scene.clone(), src.clone()) };
            match execute(&run_scene.0, &run_scene.1, &o) {
                Err(RunError::Interrupted(m)) => assert!(m.contains("--resume"), "{m}"),
                other => panic!("stop at {at}: expected an interruption, got {:?}", other.map(|r| r.dir)),
            }
            assert!(dir.join("checkpoint.bin").is_file());
        }
        o.stop_after = None;
        o.resume = true;
        let (s2, src2) = load_scene(&dir.join("scene.toml"), &[]).unwrap();
        execute(&s2, &src2, &o).unwrap();
        assert!(files(&dir) == reference, "interrupted at {stops:?}: the resumed run differs");
        assert!(dir.join("checkpoint.bin").is_file(), "a finished run keeps its final checkpoint");
        println!("interrupted at {stops:?} (settling {settle}, {steps} measured): identical");
    }
}

/// A run finished at 1.2 rotations, continued with `--set time.rotations=2` from its
/// final checkpoint, ends with the bits of the run made to 2 rotations at once: state and
/// bonds byte for byte, and its granule.csv is that run's with one row more, the sample
/// the first horizon took (no physics depends on the horizon: it only bounds the loop).
/// The first results are kept under their step; resuming a run at its own horizon, or
/// with another key than the horizon set, is refused (exit 2).
#[test]
fn a_finished_run_continued_to_a_longer_horizon_equals_the_run_to_it() {
    let sets = |rot: &str| -> Vec<String> {
        let mut v: Vec<String> = SETS.map(String::from).to_vec();
        v[4] = format!("time.rotations={rot}");
        v
    };
    let (long, src) = parse_scene("quick", QUICK_SCENE, &sets("2.0")).unwrap();
    let straight = tmp("straight");
    execute(&long, &src, &opts(&straight)).unwrap();
    let (short, src) = parse_scene("quick", QUICK_SCENE, &sets("1.2")).unwrap();
    let dir = tmp("continued");
    let first = execute(&short, &src, &opts(&dir)).unwrap();
    let done = first.summary["steps"].as_u64().unwrap();

    // `wetdem run --resume DIR` with these --set: (exit code, stderr)
    let resume = |sets: &[&str]| {
        let mut c = wetdem();
        c.args(["run", "-q", "--backend", "cpu"]);
        for s in sets {
            c.args(["--set", s]);
        }
        let o = c.arg("--resume").arg(&dir).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).to_string())
    };
    let (code, err) = resume(&[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("finished there") && err.contains("time.rotations=R"), "{err}");
    let (code, err) = resume(&["material.friction=0.4"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("material.friction") && err.contains("time.rotations"), "{err}");
    let (code, err) = resume(&["time.rotations=2.0"]);
    assert_eq!(code, Some(0), "{err}");
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    for f in ["state_final.csv", "bonds_final.csv"] {
        assert!(read(&dir, f) == read(&straight, f), "{f}: the continued run differs from the straight one");
    }
    for f in [format!("state_{done}.csv"), format!("bonds_{done}.csv"), format!("summary_{done}.json")] {
        assert!(dir.join(&f).is_file(), "the first horizon's {f} was not kept");
    }
    let rows =
        |d: &Path| String::from_utf8(read(d, "granule.csv")).unwrap().lines().map(String::from).collect::<Vec<_>>();
    let (cont, whole) = (rows(&dir), rows(&straight));
    let extra: Vec<&String> = cont.iter().filter(|l| !whole.contains(l)).collect();
    assert!(cont.iter().filter(|l| whole.contains(l)).count() == whole.len(), "rows of the straight run missing");
    assert!(
        extra.len() <= 1 && extra.iter().all(|l| l.starts_with(&format!("{done},"))),
        "rows besides the first horizon's sample: {extra:?}"
    );
}

/// A GPU run (lavapipe in CI, f32 kernels) interrupted in settling and between granule
/// samples, resumed twice, ends byte-identical to the uninterrupted GPU run: the
/// checkpoint holds the device's state of the run (positions, springs, lists and the
/// order it re-sorted the particles into), which the resumed engine takes up. A GPU
/// checkpoint is refused on the CPU engine, naming the backend that goes on with it.
#[test]
fn a_resumed_gpu_run_is_bit_identical_to_the_uninterrupted_one() {
    resumed_gpu_runs_are_bit_identical("quick", QUICK_SCENE, &[]);
}

/// The same on the GPU under the hertz-drum preset's laws: the rolling torques are GPU
/// state (`roll`, `wall_roll`) that its checkpoint holds only under a rolling law.
#[test]
fn a_resumed_gpu_run_under_the_rolling_law_is_bit_identical_to_the_uninterrupted_one() {
    let text = wetdem::experiment::presets::preset("hertz-drum").unwrap();
    resumed_gpu_runs_are_bit_identical("hertz-drum", text, &["bed.settle_rotations=0.15"]);
}

fn resumed_gpu_runs_are_bit_identical(name: &str, text: &str, more: &[&str]) {
    let mut sets: Vec<String> = SETS.map(String::from).to_vec();
    sets[4] = "time.rotations=0.3".into();
    sets.extend(more.iter().map(|s| s.to_string()));
    let (scene, src) = parse_scene(name, text, &sets).unwrap();
    let gpu = |out: &Path| RunOptions { backend: BackendChoice::Gpu { adapter: None }, ..opts(out) };
    let whole = tmp(&format!("{name}-gpu-whole"));
    let r = execute(&scene, &src, &gpu(&whole)).unwrap();
    assert_eq!(r.summary["backend"], "gpu");
    let settle = r.summary["settle_steps"].as_u64().unwrap();
    let steps = r.summary["steps"].as_u64().unwrap();
    let reference = files(&whole);
    let dir = tmp(&format!("{name}-gpu-cut"));
    let mut o = gpu(&dir);
    for (k, at) in [settle / 2, settle + steps / 2 + 7].into_iter().enumerate() {
        o.stop_after = Some(at);
        o.resume = k > 0;
        let (s, src) =
            if k > 0 { load_scene(&dir.join("scene.toml"), &[]).unwrap() } else { (scene.clone(), src.clone()) };
        match execute(&s, &src, &o) {
            Err(RunError::Interrupted(m)) => assert!(m.contains("--resume") && m.contains("--backend gpu"), "{m}"),
            other => panic!("stop at {at}: expected an interruption, got {:?}", other.map(|r| r.dir)),
        }
    }
    let (s2, src2) = load_scene(&dir.join("scene.toml"), &[]).unwrap();
    let on_cpu = RunOptions { resume: true, ..opts(&dir) };
    match execute(&s2, &src2, &on_cpu) {
        Err(RunError::BadInput(m)) => assert!(m.contains("GPU engine") && m.contains("--backend gpu"), "{m}"),
        other => panic!("a GPU checkpoint resumed on the CPU: {:?}", other.map(|r| r.dir)),
    }
    o.stop_after = None;
    o.resume = true;
    execute(&s2, &src2, &o).unwrap();
    assert!(files(&dir) == reference, "the resumed GPU run differs from the uninterrupted one");
}

fn wetdem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wetdem"))
}

/// SIGINT: the chunk of steps in progress ends, the checkpoint is written, exit 130 with
/// the command that continues (that resuming is exact is the test above). Then the
/// refusals: another scene's checkpoint, another format's, a directory without one.
#[cfg(unix)]
#[test]
fn sigint_writes_a_checkpoint_and_resume_finishes_the_run() {
    let sets: Vec<String> =
        ["bed.count=400", "bed.granule=30", "bed.free_wet=40", "time.rotations=30"].map(String::from).to_vec();
    let dir = tmp("sigint");
    let mut cmd = wetdem();
    cmd.args(["run", "--backend", "cpu", "--threads", "1", "-q", "--out"]).arg(&dir);
    for s in &sets {
        cmd.args(["--set", s]);
    }
    let child = cmd.stderr(std::process::Stdio::piped()).spawn().unwrap();
    // Wait for the run to start writing, then interrupt it.
    let t = std::time::Instant::now();
    while !dir.join("scene.toml").exists() && t.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("wetdem run --resume"), "{err}");
    assert!(dir.join("checkpoint.bin").is_file());

    // Another scene's checkpoint is refused: copy it next to a different scene.
    let other = tmp("other");
    std::fs::create_dir_all(&other).unwrap();
    let text = std::fs::read_to_string(dir.join("scene.toml")).unwrap().replace("friction = 0.5", "friction = 0.4");
    std::fs::write(other.join("scene.toml"), text).unwrap();
    std::fs::copy(dir.join("checkpoint.bin"), other.join("checkpoint.bin")).unwrap();
    let out = wetdem().args(["run", "--backend", "cpu", "--resume"]).arg(&other).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("another scene") && err.contains("friction"), "{err}");

    // A checkpoint of another format version is refused too.
    let mut bytes = std::fs::read(dir.join("checkpoint.bin")).unwrap();
    bytes[8] = bytes[8].wrapping_add(1);
    std::fs::write(other.join("checkpoint.bin"), &bytes).unwrap();
    std::fs::copy(dir.join("scene.toml"), other.join("scene.toml")).unwrap();
    let out = wetdem().args(["run", "--backend", "cpu", "--resume"]).arg(&other).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("format"), "{err}");

    // A directory without a checkpoint is bad input.
    let empty = tmp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = wetdem().args(["run", "--resume"]).arg(&empty).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
