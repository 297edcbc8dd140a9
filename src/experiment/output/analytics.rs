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

/// Each particle's axial coordinate (y), by id.
pub fn axial_by_id(e: &CpuEngine) -> Vec<f64> {
    let mut y = vec![0.0; e.len()];
    for (i, &id) in e.p.id.iter().enumerate() {
        y[id as usize] = e.p.pos[i].y;
    }
    y
}

/// Along the drum's axis: the centroid of the tracked granule `chosen` (as
/// `GranuleTracker::choose` gives it: a component's label, or `-id - 2` for one particle)
/// and that of the largest wet cluster of two or more apart from it (NaN without one; the
/// smaller label on a tie), from labels and wetness by id.
pub fn axial_centroids(y: &[f64], wet: &[bool], labels: &[i64], chosen: i64) -> (f64, f64) {
    let mut sums: BTreeMap<i64, (f64, usize)> = BTreeMap::new();
    for id in 0..y.len() {
        if wet[id] && labels[id] >= 0 {
            let s = sums.entry(labels[id]).or_insert((0.0, 0));
            (s.0, s.1) = (s.0 + y[id], s.1 + 1);
        }
    }
    let granule = if chosen >= 0 {
        sums.get(&chosen).map_or(f64::NAN, |s| s.0 / s.1 as f64)
    } else {
        y.get((-chosen - 2) as usize).copied().unwrap_or(f64::NAN)
    };
    let other = sums
        .iter()
        .filter(|(l, s)| **l != chosen && s.1 >= 2)
        .max_by(|a, b| a.1 .1.cmp(&b.1 .1).then(b.0.cmp(a.0)))
        .map_or(f64::NAN, |(_, s)| s.0 / s.1 as f64);
    (granule, other)
}

/// The mean squared axial displacement of every particle from `y0` (m^2).
pub fn axial_msd(y: &[f64], y0: &[f64]) -> f64 {
    y.iter().zip(y0).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / y.len().max(1) as f64
}

#[cfg(test)]
mod axial_tests {
    use super::*;

    /// Two wet clusters (labels 0 and 5) and a dry particle: the chosen granule's centroid,
    /// the other's, and with nothing else bonded, NaN.
    #[test]
    fn centroids_of_the_granule_and_of_the_largest_other_cluster() {
        let y = [1.0, 3.0, -2.0, -4.0, -6.0, 10.0];
        let wet = [true, true, true, true, true, false];
        let labels = [0, 0, 5, 5, 5, 0];
        assert_eq!(axial_centroids(&y, &wet, &labels, 0), (2.0, -4.0));
        assert_eq!(axial_centroids(&y, &wet, &labels, 5), (-4.0, 2.0));
        let (g, o) = axial_centroids(&y, &wet, &[0, 0, -1, -1, -1, -1], 0);
        assert!(g == 2.0 && o.is_nan());
        assert_eq!(axial_msd(&[1.0, 2.0], &[0.0, 0.0]), 2.5);
    }
}
