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
            | "axial0.csv"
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

/// granule.csv's columns before the axial ones.
pub const GRANULE_HEADER: &str =
    "step,time,rotations,n_g,accreted,eroded,bonds,free_wet,accreted_distinct,eroded_distinct";

/// granule.csv's axial columns (docs/scene.md): the granule's centroid along the drum's
/// axis, that of the largest wet cluster apart from it, and the particles' mean squared
/// axial displacement since wetting.
pub const AXIAL_COLUMNS: &str = "granule_y,other_y,axial_msd";

/// A sample's axial mixing (m, m, m^2; NaN where there is no such cluster, or no
/// reference positions from wetting).
#[derive(Debug, Clone, Copy)]
pub struct Axial {
    pub granule_y: f64,
    pub other_y: f64,
    pub msd: f64,
}

/// `granule.csv`, kept in memory and written whole at each sample.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct GranuleLog {
    text: String,
    pub rows: Vec<(u64, f64, f64, GranuleSample)>,
}

impl GranuleLog {
    pub fn new() -> GranuleLog {
        GranuleLog { text: format!("{GRANULE_HEADER},{AXIAL_COLUMNS}\n"), rows: Vec::new() }
    }

    /// A sample's row, with the axial columns (`Axial`) where the log has them (a run
    /// resumed from a checkpoint of a wetdem before them goes on without).
    pub fn push(&mut self, step: u64, time: f64, rotations: f64, s: GranuleSample, axial: Axial) {
        let _ = write!(
            self.text,
            "{step},{time:?},{rotations:?},{},{},{},{},{},{},{}",
            s.n_g, s.accreted, s.eroded, s.bonds, s.free_wet, s.accreted_distinct, s.eroded_distinct
        );
        if self.text.lines().next().is_some_and(|h| h.ends_with(AXIAL_COLUMNS)) {
            let _ = write!(self.text, ",{:?},{:?},{:?}", axial.granule_y, axial.other_y, axial.msd);
        }
        self.text.push('\n');
        self.rows.push((step, time, rotations, s));
    }

    /// The last sample's axial columns, where the log has them.
    pub fn last_axial(&self) -> Option<Axial> {
        let header: Vec<&str> = self.text.lines().next()?.split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n);
        let (a, b, c) = (col("granule_y")?, col("other_y")?, col("axial_msd")?);
        let f: Vec<f64> = self.text.lines().last()?.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
        Some(Axial { granule_y: *f.get(a)?, other_y: *f.get(b)?, msd: *f.get(c)? })
    }

    /// The particles' axial dispersion coefficient `D = d<dy^2>/dt / 2` (m^2/s) from the
    /// log's `axial_msd` column: the least-squares slope through the origin over the samples
    /// before the displacement saturates in a drum of `length` (while `<dy^2>` is below a
    /// quarter of its bound `L^2/6`, that of two uniform points in the drum), with how many
    /// samples it used; None without the column or with fewer than three samples.
    pub fn axial_dispersion(&self, length: f64) -> Option<(f64, usize)> {
        let mut lines = self.text.lines();
        let header: Vec<&str> = lines.next()?.split(',').collect();
        let (t, m) = (header.iter().position(|h| *h == "time")?, header.iter().position(|h| *h == "axial_msd")?);
        let pts: Vec<(f64, f64)> = lines
            .filter_map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                Some((f.get(t)?.parse().ok()?, f.get(m)?.parse().ok()?))
            })
            .filter(|(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && *y < length * length / 24.0)
            .collect();
        let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x * y, b + x * x));
        (pts.len() >= 3 && sxx > 0.0).then(|| (0.5 * sxy / sxx, pts.len()))
    }

    pub fn write(&self, dir: &Path) -> io::Result<()> {
        write_atomic(&dir.join("granule.csv"), self.text.as_bytes())
    }
}

#[cfg(test)]
mod granule_log_tests {
    use super::*;

    /// `<dy^2> = 2 D t` recovered exactly while below a quarter of its bound `L^2/6`, and
    /// the saturated samples past it left out.
    #[test]
    fn the_axial_dispersion_is_the_slope_before_saturation() {
        let mut g = GranuleLog::new();
        let (d, length) = (1e-6, 0.01);
        let s = GranuleSample::default();
        for k in 0..100 {
            let t = 0.1 * k as f64;
            let msd = (2.0 * d * t).min(length * length / 6.0);
            g.push(k, t, t, s, Axial { granule_y: 0.0, other_y: f64::NAN, msd });
        }
        let (fit, n) = g.axial_dispersion(length).unwrap();
        // 2 D t < L^2/24 for t < 2.08 s: 21 samples, on the line to rounding (the rest,
        // climbing to and then at the bound L^2/6 from t = 8.3 s, left out)
        assert_eq!(n, 21);
        assert!((fit / d - 1.0).abs() < 1e-12, "{fit}");
        assert!(g.last_axial().unwrap().other_y.is_nan());
    }
}
