//! Many processes on one study (docs/study.md): a run folder a live process holds is
//! refused at once by a second, naming it; a stale lock (its process gone) is taken over,
//! saying so; a lock of another host is not guessed at; and `--only K` processes at once
//! leave an aggregate of every finished run, with no temporary or lock file behind.

use std::path::{Path, PathBuf};
use std::process::Command;
use wetdem::experiment::run::lock::{host, Lock, Refused, RUN_LOCK};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wetdem-locks-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A study of two runs of 300 particles over a twentieth of a rotation: a fraction of a
/// second each.
fn tiny_study(dir: &Path) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(
        &p,
        "[study]\nbase = \"quick\"\nreplicas = 1\nrotations = 0.05\n[set]\n\"bed.count\" = 300\n\"bed.settle_rotations\" = 0.02\n[sweep]\n\"bed.size_ratio\" = [1.0, 2.0]\n",
    )
    .unwrap();
    p
}

fn write_lock(path: &Path, pid: u64, host: &str) {
    std::fs::write(path, format!("pid={pid}\nhost={host}\nsince=0\n")).unwrap();
}

/// A pid above Linux's largest (pid_max is at most 2^22): no process has it.
const GONE: u64 = 4_194_304 + 17;

#[test]
fn a_stale_lock_is_taken_over_and_another_hosts_is_not() {
    let d = scratch("stale");
    let path = d.join(RUN_LOCK);
    write_lock(&path, GONE, &host());
    let lock = Lock::take(&path).expect("a stale lock of this host is taken over");
    let was = lock.took_over.clone().expect("says it took one over");
    assert_eq!(was.pid as u64, GONE);
    assert!(std::fs::read_to_string(&path).unwrap().contains(&format!("pid={}", std::process::id())));
    drop(lock);
    // another host's lock: its process cannot be checked from here
    write_lock(&path, GONE, "some-other-node");
    match Lock::take(&path) {
        Err(Refused::Held(h)) => assert_eq!(h.host, "some-other-node"),
        other => panic!("another host's lock was not refused: {other:?}"),
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_run_held_by_a_live_process_is_refused_at_once_naming_it() {
    let d = scratch("held");
    let study = tiny_study(&d);
    let out = d.join("out");
    let run = out.join("000_size_ratio=1_r0");
    std::fs::create_dir_all(&run).unwrap();
    // this test's own process: alive for as long as the check takes
    write_lock(&run.join(RUN_LOCK), std::process::id() as u64, &host());
    let o = Command::new(env!("CARGO_BIN_EXE_wetdem"))
        .args(["study", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--only", "0", "-q"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("process {} on host {}", std::process::id(), host())), "{err}");
    assert!(!run.join("granule.csv").exists(), "the held run was run: {err}");
    // once the holder is gone, the same command takes it over and runs it
    write_lock(&run.join(RUN_LOCK), GONE, &host());
    let o = Command::new(env!("CARGO_BIN_EXE_wetdem"))
        .args(["study", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--only", "0", "-q"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("which has ended: taken over"), "{err}");
    assert!(run.join("granule.csv").exists() && !run.join(RUN_LOCK).exists());
    std::fs::remove_dir_all(&d).ok();
}

/// Files left behind that no finished study should hold.
fn leftovers(dir: &Path) -> Vec<String> {
    let mut v = Vec::new();
    for e in walk(dir) {
        let n = e.file_name().unwrap().to_string_lossy().to_string();
        if n.ends_with(".tmp") || n.ends_with(".lock") || n.contains(".stale-") {
            v.push(e.display().to_string());
        }
    }
    v
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            v.extend(walk(&p));
        } else {
            v.push(p);
        }
    }
    v
}

#[test]
fn only_k_processes_at_once_leave_an_aggregate_of_every_run() {
    let d = scratch("only");
    let study = tiny_study(&d);
    let out = d.join("out");
    for round in 0..3 {
        std::fs::remove_dir_all(&out).ok();
        let spawn = |k: &str| {
            Command::new(env!("CARGO_BIN_EXE_wetdem"))
                .args(["study", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--only", k, "-q"])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn("0"), spawn("1"));
        for c in [a, b] {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success(), "round {round}: {}", String::from_utf8_lossy(&o.stderr));
        }
        let csv = std::fs::read_to_string(out.join("study.csv")).unwrap();
        for run in ["000_size_ratio=1_r0", "001_size_ratio=2_r0"] {
            assert!(csv.lines().any(|l| l.starts_with(&format!("{run},"))), "round {round}: {run} missing:\n{csv}");
        }
        assert_eq!(leftovers(&out), Vec::<String>::new(), "round {round}");
    }
    std::fs::remove_dir_all(&d).ok();
}

/// The aggregate is written under `aggregate.lock`: while another process holds it (this
/// test, alive), `--report` waits and writes nothing; once it is let go, the report is
/// written. (Without the lock the report takes a fraction of a second: two seconds of
/// waiting can only fail to show a missing lock on a very slow machine, never fail a
/// correct one.)
#[test]
fn the_aggregate_waits_for_its_lock() {
    let d = scratch("aggregate");
    let study = tiny_study(&d);
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let held = Lock::take(&out.join(wetdem::experiment::study::report::AGGREGATE_LOCK)).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_wetdem"))
        .args(["study", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--report", "-q"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(2));
    assert!(child.try_wait().unwrap().is_none(), "--report did not wait for the aggregate's lock");
    assert!(!out.join("study.md").exists(), "the aggregate was written under another process's lock");
    drop(held);
    assert!(child.wait().unwrap().success());
    assert!(out.join("study.md").is_file() && !out.join("aggregate.lock").exists());
    std::fs::remove_dir_all(&d).ok();
}
