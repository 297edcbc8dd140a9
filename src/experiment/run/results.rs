//! A run's results as a value (for the Python package and anyone reading a run folder):
//! its summary, its granule table, its final state and its bonds, read back from the files
//! `wetdem run` writes (`summary.json`, `granule.csv`, `state_final.csv`,
//! `bonds_final.csv`), whichever engine or front end wrote them; and any of wetdem's CSV
//! tables as named columns.

use std::path::{Path, PathBuf};

/// A CSV column: numbers (f64; empty cells NaN) or, where a cell is not a number, text.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    Numbers(Vec<f64>),
    Text(Vec<String>),
}

/// A CSV table as named columns, in the file's order.
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub columns: Vec<(String, Column)>,
}

impl Table {
    /// The numbers of column `name`.
    pub fn numbers(&self, name: &str) -> Option<&[f64]> {
        self.columns.iter().find(|c| c.0 == name).and_then(|c| match &c.1 {
            Column::Numbers(v) => Some(v.as_slice()),
            Column::Text(_) => None,
        })
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| match &c.1 {
            Column::Numbers(v) => v.len(),
            Column::Text(v) => v.len(),
        })
    }
}

/// Read a CSV file of wetdem's (a header line, comma-separated cells, no quoting but the
/// study's `"..."` failure texts, which are read as text).
pub fn read_table(path: &Path) -> Result<Table, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap_or_default().split(',').map(str::to_string).collect();
    let cells: Vec<Vec<&str>> = lines.filter(|l| !l.is_empty()).map(|l| l.split(',').collect()).collect();
    let columns = header
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let raw: Vec<&str> = cells.iter().map(|row| row.get(k).copied().unwrap_or("")).collect();
            let parsed: Option<Vec<f64>> =
                raw.iter().map(|s| if s.is_empty() { Some(f64::NAN) } else { s.parse().ok() }).collect();
            let col = match parsed {
                Some(v) => Column::Numbers(v),
                None => Column::Text(raw.iter().map(|s| s.to_string()).collect()),
            };
            (name.clone(), col)
        })
        .collect();
    Ok(Table { columns })
}

/// A run folder's results.
#[derive(Debug, Clone)]
pub struct RunResults {
    pub dir: PathBuf,
    pub summary: serde_json::Value,
    /// `granule.csv` (empty without a wetted bed)
    pub granule: Table,
    /// `state_final.csv`: per particle id, position, velocity, spin, radius, wet, granule
    pub state: Table,
    /// `bonds_final.csv`: the bonds at the end (ids, smaller first) and each bridge's liquid
    /// (m^3)
    pub bonds: Vec<(u32, u32, f64)>,
}

impl RunResults {
    /// The results of the finished run in `dir`.
    pub fn load(dir: &Path) -> Result<RunResults, String> {
        let summary_path = dir.join("summary.json");
        let text = std::fs::read_to_string(&summary_path)
            .map_err(|e| format!("{} holds no finished run ({}: {e})", dir.display(), summary_path.display()))?;
        let summary: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("{} is damaged: {e}", summary_path.display()))?;
        let granule =
            if dir.join("granule.csv").is_file() { read_table(&dir.join("granule.csv"))? } else { Table::default() };
        let state = read_table(&dir.join("state_final.csv"))?;
        let bonds = if dir.join("bonds_final.csv").is_file() {
            let t = read_table(&dir.join("bonds_final.csv"))?;
            let col = |n: &str| t.numbers(n).map(<[f64]>::to_vec).unwrap_or_default();
            let (a, b, v) = (col("a"), col("b"), col("volume"));
            a.iter().zip(&b).zip(&v).map(|((&a, &b), &v)| (a as u32, b as u32, v)).collect()
        } else {
            Vec::new()
        };
        Ok(RunResults { dir: dir.to_path_buf(), summary, granule, state, bonds })
    }
}

/// `bonds_final.csv`: each bond (ids, smaller first, sorted) with its bridge's liquid
/// `V_b = L_a/n_a + L_b/n_b` (docs/model.md 4) from the bond counts, whichever engine ran.
pub fn bonds_csv(bonds: &[(u32, u32)], liquid_by_id: &[f64]) -> String {
    use std::fmt::Write as _;
    let mut n = vec![0u32; liquid_by_id.len()];
    for &(a, b) in bonds {
        n[a as usize] += 1;
        n[b as usize] += 1;
    }
    let mut s = String::from("a,b,volume\n");
    for &(a, b) in bonds {
        let v = crate::model::laws::bond_volume(
            liquid_by_id[a as usize],
            n[a as usize],
            liquid_by_id[b as usize],
            n[b as usize],
        );
        let _ = writeln!(s, "{a},{b},{v:e}");
    }
    s
}
