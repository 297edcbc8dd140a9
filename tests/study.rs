//! `wetdem study` as a user runs it (docs/study.md): bad study files exit 2 naming the
//! key and line; `--list`, `--only K`, `--report` and `--interim`; the aggregate files; a
//! study killed with SIGINT resumes and ends with the same results as an uninterrupted one.
use std::path::{Path, PathBuf};
use std::process::Command;

fn wetdem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wetdem"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wetdem-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Two size ratios of a 400-particle bed, 2 rotations each: a few seconds a run.
const STUDY: &str = r#"
[study]
base = "quick"
replicas = 1
rotations = 2.0

[set]
"bed.count" = 400
"bed.granule" = 30
"bed.free_wet" = 40
"bed.settle_rotations" = 0.2

[sweep]
"bed.size_ratio" = [1.0, 3.0]
"#;

fn write_study(dir: &Path, text: &str) -> PathBuf {
    let f = dir.join("s.toml");
    std::fs::write(&f, text).unwrap();
    f
}

fn study(file: &Path, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let o = wetdem().arg("study").arg(file).arg("--out").arg(out).args(extra).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

#[test]
fn bad_study_files_exit_2_naming_the_key_and_line() {
    let d = tmp("bad");
    let (code, _, err) =
        study(&write_study(&d, &STUDY.replace("rotations = 2.0", "rotations = -1.0")), &d.join("o"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("s.toml:5") && err.contains("study.rotations"), "{err}");
    let (code, _, err) = study(&write_study(&d, &STUDY.replace("[1.0, 3.0]", "[1.0, 0.5]")), &d.join("o"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("s.toml:14") && err.contains("sweep.bed.size_ratio") && err.contains("size_ratio=0.5"),
        "{err}"
    );
    let (code, _, err) =
        study(&write_study(&d, &STUDY.replace("base = \"quick\"", "base = \"nowhere\"")), &d.join("o"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("study.base") && err.contains("paper-mm"), "{err}");
    let (code, _, err) = study(&write_study(&d, &STUDY.replace("replicas", "replica")), &d.join("o"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("replica"), "{err}");
}

#[test]
fn list_only_report_and_a_resumed_study() {
    let d = tmp("runs");
    let file = write_study(&d, STUDY);
    let whole = d.join("whole");
    let (code, list, err) = study(&file, &whole, &["--list"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(list.lines().count(), 2, "{list}");
    assert!(list.contains("000_size_ratio=1_r0") && list.contains("bed.size_ratio=3.0"), "{list}");

    // --only 1: that run alone, and the aggregate of what has finished.
    let (code, _, err) = study(&file, &whole, &["--only", "1", "-q"]);
    assert_eq!(code, 0, "{err}");
    assert!(whole.join("001_size_ratio=3_r0/summary.json").is_file());
    assert!(!whole.join("000_size_ratio=1_r0").exists());
    let csv = std::fs::read_to_string(whole.join("study.csv")).unwrap();
    assert!(csv.lines().skip(1).all(|l| l.starts_with("001_")), "{csv}");
    let kept = std::fs::metadata(whole.join("001_size_ratio=3_r0/summary.json")).unwrap().modified().unwrap();

    // The whole study keeps the finished run and adds the other.
    let (code, _, err) = study(&file, &whole, &["-q"]);
    assert_eq!(code, 0, "{err}");
    let again = std::fs::metadata(whole.join("001_size_ratio=3_r0/summary.json")).unwrap().modified().unwrap();
    assert_eq!(kept, again, "a finished run was run again");
    for f in ["study.csv", "study.md", "fig4.png", "fig5.png"] {
        assert!(whole.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(whole.join("study.csv")).unwrap();
    assert!(
        csv.starts_with(
            "run,bed.size_ratio,replica,seed,rotations,n_g,accreted,eroded,bonds,free_wet,accreted_distinct,eroded_distinct,clustered_elsewhere,largest_other,granule_y,other_y,axial_msd\n"
        ),
        "{csv}"
    );
    // Every wet particle is in the granule, unbonded, or bonded elsewhere (30 seed + 40
    // free wet, STUDY): fails if the granule is not taken out of granules.csv's sizes
    // once, or a row is matched to another sample's; the largest other cluster is no
    // larger than what is bonded elsewhere, or 1 with nothing bonded but a free one left.
    for l in csv.lines().skip(1) {
        let f: Vec<f64> = l.split(',').skip(5).map(|x| x.parse().unwrap()).collect();
        let (n_g, free, elsewhere, largest) = (f[0], f[4], f[7], f[8]);
        assert_eq!(n_g + free + elsewhere, 70.0, "{l}");
        assert!(largest <= elsewhere || (largest == 1.0 && elsewhere == 0.0 && free > 0.0), "{l}");
    }
    // Each run: the sample at wetting, 10 a rotation, and the one at the horizon (which
    // may fall on the last tenth): 21 or 22 rows, the last at 2 rotations.
    for run in ["000_", "001_"] {
        let rows: Vec<&str> = csv.lines().filter(|l| l.starts_with(run)).collect();
        assert!((21..=22).contains(&rows.len()), "{run}: {} rows", rows.len());
        let rot: f64 = rows.last().unwrap().split(',').nth(4).unwrap().parse().unwrap();
        assert!((rot - 2.0).abs() < 1e-3, "{run} ends at {rot} rotations");
    }
    // Every run finished: the interim aggregate is the report's, nothing cut.
    let (code, _, err) = study(&file, &whole, &["--interim"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read_to_string(whole.join("interim/study.csv")).unwrap(),
        csv,
        "the interim of a finished study"
    );
    let md = std::fs::read_to_string(whole.join("study.md")).unwrap();
    // The seed of this study is 30 particles: each run starts there, and the report says so.
    assert!(md.contains("| N_g starts at the seed's size (100 in the paper) | first samples 30 to 30, each its run's bed.granule: true | yes |"), "{md}");
    // Two values of alpha, one run each: a line through two points has no residual, so
    // no interval and no verdict (not "slope b +- inf" and "no").
    assert!(!md.contains("inf") && !md.contains("NaN"), "{md}");
    assert!(md.contains("through 2 runs: no interval without a third | not decided |"), "{md}");
    assert!(md.contains("no interval (a line through two runs has no residual to measure) (2 runs)"), "{md}");
    // A changed study file does not pass the old runs off as its own.
    let changed = write_study(&d, &STUDY.replace("\"bed.count\" = 400", "\"bed.count\" = 401"));
    let (code, _, err) = study(&changed, &whole, &["-q"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("another scene"), "{err}");
    let file = write_study(&d, STUDY);
    let (code, report, _) = study(&file, &whole, &["--report"]);
    assert_eq!(code, 0);
    assert!(report.contains("The paper's statements"), "{report}");

    // Interrupted with SIGINT once the first runs are under way, then resumed: the same
    // samples as the uninterrupted study, byte for byte.
    let cut = d.join("cut");
    let child = wetdem().arg("study").arg(&file).arg("--out").arg(&cut).arg("-q").spawn().unwrap();
    let t = std::time::Instant::now();
    while !cut.join("000_size_ratio=1_r0/granule.csv").exists() && t.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "the study must stop with 130 on SIGINT");
    assert!(cut.join("000_size_ratio=1_r0/checkpoint.bin").is_file());
    // --interim on the stopped study: the samples so far, each a row of the whole study's.
    let (code, md, err) = study(&file, &cut, &["--interim"]);
    assert_eq!(code, 0, "{err}");
    assert!(md.contains(": interim, at "), "{md}");
    let whole_csv = std::fs::read_to_string(whole.join("study.csv")).unwrap();
    let interim = std::fs::read_to_string(cut.join("interim/study.csv")).unwrap();
    assert!(interim.lines().skip(1).count() > 0, "{interim}");
    assert!(interim.lines().all(|l| whole_csv.lines().any(|w| w == l)), "{interim}");
    let (code, _, err) = study(&file, &cut, &["-q"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(cut.join("study.csv")).unwrap(),
        std::fs::read(whole.join("study.csv")).unwrap(),
        "the resumed study differs from the uninterrupted one"
    );
}

/// A study whose horizon grows (its file's `rotations` raised) continues its finished runs
/// from their final checkpoints: `--list` says `Shorter` (and the time left), the report leaves them out until
/// they reach the new horizon, and each ends with the final state of the study run to it
/// at once, byte for byte.
#[test]
fn a_study_with_a_longer_horizon_continues_its_finished_runs() {
    let d = tmp("longer");
    let straight = d.join("straight");
    let (code, _, err) = study(&write_study(&d, STUDY), &straight, &["-q"]);
    assert_eq!(code, 0, "{err}");
    let grown = d.join("grown");
    let short = write_study(&d, &STUDY.replace("rotations = 2.0", "rotations = 1.2"));
    let (code, _, err) = study(&short, &grown, &["-q"]);
    assert_eq!(code, 0, "{err}");
    let file = write_study(&d, STUDY);
    let (code, list, err) = study(&file, &grown, &["--list"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(list.matches("\tShorter\t").count(), 2, "{list}");
    // what is left of each: 0.8 of 2 rotations, not the whole run's cost
    assert_eq!(list.matches(" left\n").count(), 2, "{list}");
    let (code, report, _) = study(&file, &grown, &["--report"]);
    assert_eq!(code, 0);
    assert!(report.contains("2 runs (0 finished)"), "{report}");
    // The interim aggregate holds both, cut at the 1.2 rotations they reached: each row
    // one of the straight study's (the physics does not depend on the horizon), but the
    // sample the shorter horizon took at its end, which the straight run may not have.
    let (code, md, err) = study(&file, &grown, &["--interim"]);
    assert_eq!(code, 0, "{err}");
    assert!(md.contains("interim, at 1.20 of 2 rotations") && md.contains("0 finished, 2 under way"), "{md}");
    assert!(!md.contains("NaN") && !md.contains("inf"), "{md}");
    let rows = |f: &Path| std::fs::read_to_string(f).unwrap().lines().map(String::from).collect::<Vec<_>>();
    let (interim, whole) = (rows(&grown.join("interim/study.csv")), rows(&straight.join("study.csv")));
    for run in ["000_", "001_"] {
        let mine: Vec<&String> = interim.iter().filter(|l| l.starts_with(run)).collect();
        let (last, before) = mine.split_last().unwrap();
        assert!(before.iter().all(|l| whole.contains(l)), "{run}: an interim row is not the straight study's");
        let rot: f64 = last.split(',').nth(4).unwrap().parse().unwrap();
        assert!((rot - 1.2).abs() < 1e-3, "{run}: the interim ends at {rot} rotations");
        // every straight sample to 1.2 rotations is there (10 a rotation and the one at wetting)
        assert!(before.len() >= 12, "{run}: {} rows", before.len());
    }
    assert!(grown.join("interim/fig4.png").is_file() && grown.join("interim/fig5.png").is_file());
    // the study's own report is left as --report wrote it
    assert!(std::fs::read_to_string(grown.join("study.md")).unwrap().contains("2 runs (0 finished)"));
    // Run 0 continued to 2 rotations, run 1 not yet: the interim cuts run 0 at run 1's 1.2.
    let (code, _, err) = study(&file, &grown, &["-q", "--only", "0"]);
    assert_eq!(code, 0, "{err}");
    let (code, md, err) = study(&file, &grown, &["--interim"]);
    assert_eq!(code, 0, "{err}");
    assert!(md.contains("interim, at 1.20 of 2 rotations") && md.contains("1 finished, 1 under way"), "{md}");
    let cut: Vec<String> =
        rows(&grown.join("interim/study.csv")).into_iter().filter(|l| l.starts_with("000_")).collect();
    let ends: f64 = cut.last().unwrap().split(',').nth(4).unwrap().parse().unwrap();
    // The cut keeps what lies within half run 1's spacing of 1.2, and run 0 samples as
    // often: both spacings are floor(spr / 10) / spr, within 1/spr (< 1e-3 at more than a
    // thousand steps a rotation) of 0.1, so its last kept sample is within 0.05 + 1e-3.
    assert!((ends - 1.2).abs() <= 0.05 + 1e-3, "run 0 is cut at {ends} rotations, not at run 1's 1.2");
    let (code, _, err) = study(&file, &grown, &["-q"]);
    assert_eq!(code, 0, "{err}");
    for run in ["000_size_ratio=1_r0", "001_size_ratio=3_r0"] {
        let read = |o: &Path| std::fs::read(o.join(run).join("state_final.csv")).unwrap();
        assert!(read(&grown) == read(&straight), "{run}: the continued run differs from the straight one");
    }
    let (_, list, _) = study(&file, &grown, &["--list"]);
    assert_eq!(list.matches("\tFinished\t").count(), 2, "{list}");
}

/// `wetdem study --backend gpu` (lavapipe in CI) runs the study's runs as one GPU
/// ensemble (docs/gpu.md, Ensembles): three size ratios of a 300-particle bed, each
/// settled, wetted and sampled on its own schedule while the ensemble steps them
/// together. Each run's summary records its ensemble (3 members, its index), and each run
/// is bit-identical to the same scene run alone with `wetdem run --backend gpu`: its
/// final state, granule log, granule samples and thermo log (but the timing columns).
#[test]
fn a_gpu_study_runs_as_one_ensemble_equal_to_solo_runs() {
    let d = tmp("ensemble");
    let text = STUDY
        .replace("rotations = 2.0", "rotations = 0.05")
        .replace("\"bed.count\" = 400", "\"bed.count\" = 300")
        .replace("[1.0, 3.0]", "[1.0, 3.0, 5.0]");
    let (code, _, err) = study(&write_study(&d, &text), &d.join("o"), &["--backend", "gpu", "-q"]);
    assert_eq!(code, 0, "{err}");
    let thermo = |p: &Path| -> Vec<String> {
        // All but the last two columns (particle-steps per second, seconds left).
        let t = std::fs::read_to_string(p).unwrap();
        t.lines().map(|l| l.rsplitn(3, ',').nth(2).unwrap_or("").to_string()).collect()
    };
    for (k, run) in ["000_size_ratio=1_r0", "001_size_ratio=3_r0", "002_size_ratio=5_r0"].iter().enumerate() {
        let dir = d.join("o").join(run);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["backend"], "gpu");
        assert_eq!(summary["ensemble"]["members"], 3, "{run}");
        assert_eq!(summary["ensemble"]["index"], k, "{run}");
        let solo = d.join(format!("solo-{k}"));
        let out = wetdem()
            .args(["run", "-q", "--backend", "gpu", "--threads", "1"])
            .arg(dir.join("scene.toml"))
            .arg("--out")
            .arg(&solo)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        for f in ["state_final.csv", "granules.csv", "granule.csv"] {
            let (a, b) = (std::fs::read(dir.join(f)).unwrap(), std::fs::read(solo.join(f)).unwrap());
            assert!(a == b, "{run}: {f} differs from the solo run's");
        }
        assert_eq!(thermo(&dir.join("thermo.csv")), thermo(&solo.join("thermo.csv")), "{run}: thermo.csv");
    }
}
