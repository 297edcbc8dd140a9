//! What a run logs besides its granule (docs/scene.md): the thermo log (`thermo.csv`,
//! LAMMPS's `thermo` in spirit) and the granule population at each sample
//! (`granules.csv`). Both are kept in memory and written whole; a resumed run reads its
//! own file back and drops the rows past its checkpoint, so the file continues exactly.

use crate::engine::cpu::{liquid_split, CpuEngine};
use crate::experiment::output;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The population of the wet-particle graph at a sample.
#[derive(Debug, Clone, Default)]
pub struct Population {
    /// component size -> how many (wet particles without a bond are components of 1)
    pub sizes: BTreeMap<usize, usize>,
    /// bonds per wet particle, averaged over the wet particles
    pub coordination: f64,
    pub liquid_bridges: f64,
    pub liquid_films: f64,
    /// radius of gyration of the tracked granule's centres (m)
    pub granule_rg: f64,
}

/// The population from the bonds (ids), the component labels (by id) and the tracked
/// granule (`GranuleTracker::choose`).
pub fn population(e: &CpuEngine, bonds: &[(u32, u32)], labels: &[i64], granule: Option<i64>) -> Population {
    let idx = e.index_of_id();
    let wet = e.wet_by_id();
    let mut by_label: BTreeMap<i64, usize> = BTreeMap::new();
    let mut singles = 0;
    for id in 0..e.len() {
        if !wet[id] {
            continue;
        }
        match labels[id] {
            l if l >= 0 => *by_label.entry(l).or_insert(0) += 1,
            _ => singles += 1,
        }
    }
    let mut sizes: BTreeMap<usize, usize> = BTreeMap::new();
    for &c in by_label.values() {
        *sizes.entry(c).or_insert(0) += 1;
    }
    if singles > 0 {
        sizes.insert(1, singles);
    }
    let n_wet = wet.iter().filter(|&&w| w).count();
    let members: Vec<usize> = (0..e.len())
        .filter(|&id| match granule {
            Some(g) if g >= 0 => labels[id] == g,
            Some(g) => id as i64 == -g - 2,
            None => false,
        })
        .map(|id| idx[id])
        .collect();
    let centre = members.iter().map(|&i| e.p.pos[i]).sum::<glam::DVec3>() / members.len().max(1) as f64;
    let rg2 =
        members.iter().map(|&i| (e.p.pos[i] - centre).length_squared()).sum::<f64>() / members.len().max(1) as f64;
    let (liquid_bridges, liquid_films) = liquid_split(e, bonds);
    Population {
        sizes,
        coordination: if n_wet > 0 { 2.0 * bonds.len() as f64 / n_wet as f64 } else { 0.0 },
        liquid_bridges,
        liquid_films,
        granule_rg: rg2.sqrt(),
    }
}

/// A CSV kept in memory and written whole (temp + rename): `thermo.csv`, `granules.csv`.
/// `push` writes it at most once a second (a rewrite costs ~0.5 ms, and thermo lines come
/// every hundredth of a run); `flush` writes what is not yet written, at the end of a
/// run, at a checkpoint (a resumed run continues from the file) and at a stop.
#[derive(Debug, Clone)]
pub struct CsvLog {
    name: &'static str,
    text: String,
    /// bytes of `text` in the file, and when they were written
    written: usize,
    at: Option<std::time::Instant>,
}

impl CsvLog {
    pub fn new(name: &'static str, header: &str) -> CsvLog {
        CsvLog { name, text: format!("{header}\n"), written: 0, at: None }
    }

    /// The log a resumed run continues: its file in `dir`, without the rows whose first
    /// field (the step) is past `step`; a new one if there is none.
    pub fn resume(name: &'static str, header: &str, dir: &Path, step: u64) -> CsvLog {
        let mut log = CsvLog::new(name, header);
        if let Ok(old) = std::fs::read_to_string(dir.join(name)) {
            for line in old.lines().skip(1) {
                if line.split(',').next().and_then(|s| s.parse::<u64>().ok()).is_some_and(|s| s <= step) {
                    log.text.push_str(line);
                    log.text.push('\n');
                }
            }
        }
        log
    }

    pub fn push(&mut self, dir: &Path, row: &str) -> std::io::Result<()> {
        self.text.push_str(row);
        self.text.push('\n');
        if self.at.is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0) {
            self.flush(dir)?;
        }
        Ok(())
    }

    /// Write the rows not yet in the file.
    pub fn flush(&mut self, dir: &Path) -> std::io::Result<()> {
        if self.written != self.text.len() {
            output::write_atomic(&dir.join(self.name), self.text.as_bytes())?;
            (self.written, self.at) = (self.text.len(), Some(std::time::Instant::now()));
        }
        Ok(())
    }
}

pub const THERMO_HEADER: &str = "step,time,rotations,kinetic,rotational,contacts,bonds,n_g,free_wet,liquid_bridges,liquid_films,liquid_drift,list_builds,particle_steps_per_second,seconds_left";
pub const GRANULES_HEADER: &str =
    "step,rotations,wet,components,singletons,largest,mean_coordination,liquid_bridges,liquid_films,granule_rg,sizes";

/// A `granules.csv` row: `sizes` lists `size:count` pairs, smallest first.
pub fn granules_row(step: u64, rotations: f64, p: &Population) -> String {
    let wet: usize = p.sizes.iter().map(|(s, c)| s * c).sum();
    let components: usize = p.sizes.iter().filter(|(s, _)| **s > 1).map(|(_, c)| c).sum();
    let singles = p.sizes.get(&1).copied().unwrap_or(0);
    let largest = p.sizes.keys().last().copied().unwrap_or(0);
    let mut sizes = String::new();
    for (s, c) in &p.sizes {
        let _ = write!(sizes, "{}{s}:{c}", if sizes.is_empty() { "" } else { " " });
    }
    format!(
        "{step},{rotations:?},{wet},{components},{singles},{largest},{:?},{:e},{:e},{:e},{sizes}",
        p.coordination, p.liquid_bridges, p.liquid_films, p.granule_rg
    )
}
