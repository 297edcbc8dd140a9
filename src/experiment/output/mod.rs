//! Run outputs (docs/scene.md): particle states, `granule.csv`, `summary.json`, all
//! written whole through a temporary file and a rename, so a reader never sees half a
//! file and a crash never leaves one.

pub mod analytics;
pub mod vtk;

use crate::engine::cpu::CpuEngine;
use crate::experiment::granule::GranuleSample;
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

/// Write `data` to `path` atomically (temp file in the same directory, then rename).
pub fn write_atomic(path: &Path, data: &[u8]) -> io::Result<()> {
    // Named per process and call: two processes (or threads) writing the same file each
    // write their own whole temporary, and the last rename wins whole.
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".{}-{n}.tmp", std::process::id()));
    let tmp = PathBuf::from(tmp);
    let written = std::fs::write(&tmp, data).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    written
}

/// Files a run writes; a directory holding any of them holds results.
pub fn is_result_file(name: &str) -> bool {
    matches!(
        name,
        "scene.toml"
            | "summary.json"
            | "granule.csv"
            | "checkpoint.bin"
            | "thermo.csv"
            | "granules.csv"
            | "granule.png"
            | "particles.pvd"
            | "bridges.pvd"
            | "drum.pvd"
    )
        || (name.starts_with("state_") && name.ends_with(".csv"))
        // `wetdem bench` and `wetdem stress`
        || matches!(
            name,
            "bench.csv" | "bench.md" | "bench.png" | "skips.md" | "sweep.csv" | "sweep.png" | "extremes.csv"
                | "soak.csv" | "stress.md"
        )
        || name.ends_with(".tmp.png")
}

fn result_files(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let mut v = Vec::new();
    if dir.is_dir() {
        for e in std::fs::read_dir(dir)? {
            let e = e?;
            if let Some(n) = e.file_name().to_str() {
                if is_result_file(n) || n.ends_with(".tmp") {
                    v.push(e.path());
                }
            }
        }
    }
    v.sort();
    Ok(v)
}

/// Whether `dir` already holds results of a run.
pub fn holds_results(dir: &Path) -> bool {
    result_files(dir).map(|v| !v.is_empty()).unwrap_or(false)
}

/// Create `dir`; refuse one with results unless `force`, which removes the old results
/// (so that no stale state file is mixed with the new run's).
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), String> {
    let old = result_files(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    if !old.is_empty() {
        if !force {
            return Err(format!(
                "{} already holds results ({} files, e.g. {}); pass --force to replace them or --out DIR for a new directory",
                dir.display(),
                old.len(),
                old[0].file_name().unwrap().to_string_lossy()
            ));
        }
        for f in old {
            std::fs::remove_file(&f).map_err(|e| format!("cannot remove {}: {e}", f.display()))?;
        }
        // The ParaView frames of the old run, which the new .pvd files would otherwise list.
        let vtk = dir.join("vtk");
        if vtk.is_dir() {
            std::fs::remove_dir_all(&vtk).map_err(|e| format!("cannot remove {}: {e}", vtk.display()))?;
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))
}

/// The first of `base`, `base-2`, `base-3`, ... that holds no results.
pub fn fresh_dir(base: &Path) -> PathBuf {
    if !holds_results(base) {
        return base.to_path_buf();
    }
    for k in 2.. {
        let mut name = base.as_os_str().to_owned();
        name.push(format!("-{k}"));
        let p = PathBuf::from(name);
        if !holds_results(&p) {
            return p;
        }
    }
    unreachable!()
}

/// `id,x,y,z,vx,vy,vz,wx,wy,wz,radius,wet,granule`, one row per particle in id order,
/// shortest round-trip float formatting; `labels` are indexed by id.
pub fn state_csv(e: &CpuEngine, labels: &[i64]) -> String {
    let p = &e.p;
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by_key(|&i| p.id[i]);
    let mut s = String::with_capacity(p.len() * 200);
    s.push_str("id,x,y,z,vx,vy,vz,wx,wy,wz,radius,wet,granule\n");
    for i in order {
        let (r, v, w) = (p.pos[i], p.vel[i], p.omega[i]);
        let label = labels[p.id[i] as usize];

        let _ = writeln!(
            s,
            "{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{}",
            p.id[i], r.x, r.y, r.z, v.x, v.y, v.z, w.x, w.y, w.z, p.radius[i], p.wet[i] as u8, label
        );
    }
    s
}

/// `granule.csv`, kept in memory and written whole at each sample.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct GranuleLog {
    text: String,
    pub rows: Vec<(u64, f64, f64, GranuleSample)>,
}

impl GranuleLog {
    pub fn new() -> GranuleLog {
        GranuleLog {
            text: "step,time,rotations,n_g,accreted,eroded,bonds,free_wet,accreted_distinct,eroded_distinct\n".into(),
            rows: Vec::new(),
        }
    }

    pub fn push(&mut self, step: u64, time: f64, rotations: f64, s: GranuleSample) {
        let _ = writeln!(
            self.text,
            "{step},{time:?},{rotations:?},{},{},{},{},{},{},{}",
            s.n_g, s.accreted, s.eroded, s.bonds, s.free_wet, s.accreted_distinct, s.eroded_distinct
        );
        self.rows.push((step, time, rotations, s));
    }

    pub fn write(&self, dir: &Path) -> io::Result<()> {
        write_atomic(&dir.join("granule.csv"), self.text.as_bytes())
    }
}
