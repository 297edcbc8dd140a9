//! What a run writes as it goes and at its end: granule samples, thermo lines, state
//! files, and the summary (docs/scene.md, Outputs).

use super::*;

impl Runner<'_> {
    /// A granule sample: the liquid's bookkeeping, the tracker, granule.csv.
    pub(super) fn sample(&mut self, step: u64) -> Result<(), RunError> {
        let bonds = self.bonds();
        let e = &*self.sim.cpu;
        let total = self.book.liquid_total;
        if total > 0.0 {
            let drift = (liquid_in_bonds_and_films(e, &bonds) - total).abs() / total;
            self.book.liquid_drift_max = self.book.liquid_drift_max.max(drift);
        }
        let Some(first) = self.book.glog.as_ref().filter(|_| self.book.tracker.is_some()).map(|g| g.rows.is_empty())
        else {
            return Ok(());
        };
        let y = analytics::axial_by_id(e);
        if self.axial0.is_none() {
            self.axial0 = Some(axial_reference(&self.dir, &y, first).map_err(|err| self.io_err(err))?);
        }
        let (Some(t), Some(g)) = (self.book.tracker.as_mut(), self.book.glog.as_mut()) else { return Ok(()) };
        let labels = label_components(e.len(), &bonds);
        let wet = e.wet_by_id();
        let s = t.sample(&labels, &wet, bonds.len());
        let chosen = t.choose(&labels);
        let time = step as f64 * e.params.dt - self.book.t0;
        let omega = e.drum.as_ref().map(|d| d.omega).unwrap_or(0.0);
        let rotations = omega * time / std::f64::consts::TAU;
        let (granule_y, other_y) = analytics::axial_centroids(&y, &wet, &labels, chosen);
        let msd = match self.axial0.as_ref().and_then(Option::as_ref) {
            Some(y0) => analytics::axial_msd(&y, y0),
            None => f64::NAN,
        };
        g.push(step - self.book.step0, time, rotations, s, output::Axial { granule_y, other_y, msd });
        g.write(&self.dir).map_err(|e| RunError::Other(format!("writing granule.csv: {e}")))?;
        let pop = analytics::population(e, &bonds, &labels, Some(chosen));
        let row = analytics::granules_row(step - self.book.step0, rotations, &pop);
        self.granules.push(&self.dir, &row).map_err(|e| RunError::Other(format!("writing granules.csv: {e}")))?;
        Ok(())
    }

    /// A thermo.csv line at `done` measured steps.
    pub(super) fn thermo_line(&mut self, done: u64) -> Result<(), RunError> {
        self.sim.sync();
        let bonds = self.bonds();
        let e = &*self.sim.cpu;
        let en = e.energy_without_springs();
        let contacts = if self.sim.is_gpu() {
            crate::experiment::output::vtk::contact_counts(e).iter().sum::<i32>() as usize / 2
        } else {
            e.overlapping_pairs()
        };
        let (bridges, films) = crate::engine::cpu::liquid_split(e, &bonds);
        let total = self.book.liquid_total;
        let drift = if total > 0.0 { (bridges + films - total).abs() / total } else { 0.0 };
        let last = self.book.glog.as_ref().and_then(|g| g.rows.last()).map(|r| r.3);
        let builds = self.sim.builds();
        let secs = self.started.elapsed().as_secs_f64();
        let rate = e.len() as f64 * (done - self.done_at_start) as f64 / secs.max(1e-9);
        let left = (self.steps - done) as f64 * e.len() as f64 / rate.max(1e-9);
        let rotations = self.steps_per_rotation.map(|s| done as f64 / s).unwrap_or(0.0);
        let row = format!(
            "{done},{:?},{rotations:?},{:e},{:e},{contacts},{},{},{},{bridges:e},{films:e},{drift:e},{builds},{rate:.4e},{left:.1}",
            done as f64 * self.dt,
            en.kinetic,
            en.rotational,
            bonds.len(),
            last.map(|s| s.n_g.to_string()).unwrap_or_default(),
            last.map(|s| s.free_wet.to_string()).unwrap_or_default(),
        );
        self.thermo.push(&self.dir, &row).map_err(|e| RunError::Other(format!("writing thermo.csv: {e}")))?;
        if done == self.steps {
            self.flush_logs()?;
        }
        Ok(())
    }

    pub(super) fn last_n_g(&self) -> Option<usize> {
        self.book.glog.as_ref().and_then(|g| g.rows.last()).map(|r| r.3.n_g)
    }

    /// A state output at `done` measured steps: the CSV `name`, and with `output.vtk` the
    /// ParaView frame of that step.
    pub(super) fn state_output(&mut self, done: u64, name: &str) -> Result<(), RunError> {
        self.sim.sync();
        let bonds = self.bonds();
        let e = &*self.sim.cpu;
        let labels = label_components(e.len(), &bonds);
        output::write_atomic(&self.dir.join(name), output::state_csv(e, &labels).as_bytes())
            .map_err(|err| self.io_err(err))?;
        if self.vtk {
            let granule = self.book.tracker.as_ref().map(|t| t.choose(&labels));
            let frame = crate::experiment::output::vtk::Frame { bonds: &bonds, labels: &labels, granule };
            let (t0, dt) = (self.book.t0, self.dt);
            crate::experiment::output::vtk::write_frame(&self.dir, e, &frame, done, |s| t0 + s as f64 * dt)
                .map_err(|m| RunError::Other(format!("error: {m}")))?;
        }
        Ok(())
    }

    /// The final checkpoint (kept: the run can be continued to a longer horizon; none
    /// with `output.checkpoint_every = 0`), the final state, the summary.
    pub(super) fn finish(mut self) -> Result<RunReport, RunError> {
        if self.checkpoint_every == u64::MAX {
            let _ = std::fs::remove_file(self.dir.join(checkpoint::FILE));
        } else {
            self.checkpoint()?;
        }
        self.state_output(self.steps, "state_final.csv")?;
        let bonds = self.bonds();
        let idx = self.sim.cpu.index_of_id();
        let liquid: Vec<f64> = idx.iter().map(|&i| self.sim.cpu.liquid[i]).collect();
        output::write_atomic(
            &self.dir.join("bonds_final.csv"),
            super::super::results::bonds_csv(&bonds, &liquid).as_bytes(),
        )
        .map_err(|err| self.io_err(err))?;
        let sim = self.sim;
        let liquid_final = liquid_in_bonds_and_films(sim.cpu, &bonds);
        let gpu_builds = sim.is_gpu().then(|| sim.builds());
        let e = &mut *sim.cpu;
        let io_err = |err: std::io::Error| RunError::Other(format!("writing to {}: {err}", self.dir.display()));
        if gpu_builds.is_some() {
            // The CPU side's lists are stale after a GPU run: rebuild them for the energy
            // (the tangential springs, on the GPU, are not counted then).
            e.refresh_wet();
        }
        let book = &self.book;
        let n = e.len();
        let last = book.glog.as_ref().and_then(|g| g.rows.last()).map(|r| r.3);
        let summary = Summary {
            engine: self.label.clone(),
            particles: n,
            wet: e.p.wet.iter().filter(|&&w| w).count(),
            dt: self.dt,
            steps: self.steps,
            settle_steps: self.plan.as_ref().map(|b| b.settle_steps).unwrap_or(0),
            wall_seconds: book.wall,
            settle_seconds: book.settle_seconds,
            particle_steps_per_second: if book.wall > 0.0 { n as f64 * self.steps as f64 / book.wall } else { 0.0 },
            neighbor_builds: gpu_builds.unwrap_or(e.list.builds),
            list_pairs: e.list_len(),
            contacts: e.contacts(),
            phase_seconds: e.timings,
            phase_percent: phase_percent(&e.timings).into_iter().collect(),
            drum: e.drum.as_ref().map(|d| DrumSummary {
                diameter: d.diameter,
                length: d.length,
                facets: d.facets,
                mesh: d.mesh.as_ref().map(|m| MeshSummary {
                    file: m.source.clone(),
                    triangles: m.tris.len(),
                    patches: m.patches,
                    volume: m.volume,
                }),
                omega: d.omega,
                steps_per_rotation: self.steps_per_rotation,
            }),
            rotations: self.steps_per_rotation.map(|s| self.steps as f64 / s),
            stability: &self.margins,
            energy: e.energy(),
            liquid: LiquidSummary {
                total: book.liquid_total,
                in_bonds_and_films: liquid_final,
                max_relative_drift: book.liquid_drift_max,
            },
            granule: last.map(|s| GranuleSummary {
                n_g: s.n_g,
                accreted: s.accreted,
                eroded: s.eroded,
                bonds: s.bonds,
                free_wet: s.free_wet,
                seed_point: book.seed_point,
            }),
            axial: AxialSummary::of(book.glog.as_ref(), e.drum.as_ref().map(|d| d.length)),
            exit: "ok",
        };
        let text = to_json(&summary);
        output::write_atomic(&self.dir.join("summary.json"), text.as_bytes()).map_err(io_err)?;
        if let Some(g) = &book.glog {
            crate::experiment::study::plot::granule_png(&g.rows, &self.dir.join("granule.png"))
                .map_err(|m| RunError::Other(format!("error: plotting granule.png: {m}")))?;
        }
        let shares = phase_percent(&e.timings);
        if !shares.is_empty() {
            let parts: Vec<String> = shares.iter().map(|(k, p)| format!("{k} {p:.0} %")).collect();
            log(self.opts.quiet, format!("  time by phase: {}", parts.join(", ")));
        }
        log(
            self.opts.quiet,
            format!(
                "  done: {} steps in {:.2} s ({:.3e} particle-steps/s){}",
                self.steps,
                book.wall,
                summary.particle_steps_per_second,
                last.map(|s| format!(", N_g {} (+{} -{})", s.n_g, s.accreted, s.eroded)).unwrap_or_default()
            ),
        );
        let summary = serde_json::from_str(&text).expect("our own JSON");
        Ok(RunReport { dir: self.dir, summary })
    }
}

/// The file holding each particle's axial coordinate at wetting (id order), the
/// reference of granule.csv's `axial_msd`.
pub(super) const AXIAL_REFERENCE: &str = "axial0.csv";

/// The axial coordinates at wetting: written at the first sample (`first`, from `y`),
/// read back at a later one (a resumed run); None where a resumed run has none (a run
/// begun before they were recorded: its `axial_msd` is NaN).
fn axial_reference(dir: &Path, y: &[f64], first: bool) -> std::io::Result<Option<Vec<f64>>> {
    let path = dir.join(AXIAL_REFERENCE);
    if first {
        let mut text = String::from("y\n");
        for v in y {
            text.push_str(&format!("{v:?}\n"));
        }
        output::write_atomic(&path, text.as_bytes())?;
        return Ok(Some(y.to_vec()));
    }
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(None) };
    let v: Vec<f64> = text.lines().skip(1).filter_map(|l| l.parse().ok()).collect();
    Ok((v.len() == y.len()).then_some(v))
}

/// Each phase's share of the CPU engine's stepping time, in percent, largest first (as
/// LAMMPS's timing breakdown); empty when nothing was timed (a GPU run).
pub(super) fn phase_percent(t: &PhaseTimes) -> Vec<(&'static str, f64)> {
    let parts = [
        ("pairs", t.pairs),
        ("gather", t.gather),
        ("drift", t.drift),
        ("lists", t.neighbor),
        ("bonds", t.bonds),
        ("damping", t.damping),
    ];
    let total: f64 = parts.iter().map(|p| p.1).sum();
    if total <= 0.0 {
        return Vec::new();
    }
    // The damping phase only where the split treatment runs it.
    let mut v: Vec<(&'static str, f64)> =
        parts.iter().filter(|p| p.0 != "damping" || p.1 > 0.0).map(|&(k, x)| (k, 100.0 * x / total)).collect();
    v.sort_by(|a, b| b.1.total_cmp(&a.1));
    v
}

pub(super) fn to_json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("summaries serialize")
}

/// `summary.json` of a finished run (docs/scene.md).
#[derive(Serialize)]
pub(super) struct Summary<'a> {
    #[serde(flatten)]
    engine: EngineLabel,
    particles: usize,
    wet: usize,
    dt: f64,
    steps: u64,
    settle_steps: u64,
    wall_seconds: f64,
    settle_seconds: f64,
    particle_steps_per_second: f64,
    neighbor_builds: u64,
    list_pairs: usize,
    contacts: usize,
    phase_seconds: PhaseTimes,
    /// the share of each phase in the CPU engine's stepping time (empty on the GPU)
    phase_percent: std::collections::BTreeMap<&'static str, f64>,
    drum: Option<DrumSummary>,
    rotations: Option<f64>,
    stability: &'a Margins,
    energy: Energy,
    liquid: LiquidSummary,
    granule: Option<GranuleSummary>,
    axial: Option<AxialSummary>,
    exit: &'static str,
}

/// Axial mixing over the run (docs/scene.md, summary.json): the particles' dispersion
/// coefficient along the drum's axis, the centroids of the granule and of the largest
/// other wet cluster at the last sample and how far apart they are.
#[derive(Serialize)]
pub(super) struct AxialSummary {
    /// m^2/s (None where granule.csv has no `axial_msd`, or too few samples before it saturates)
    dispersion: Option<f64>,
    /// samples the dispersion was fitted over
    dispersion_samples: usize,
    granule_y: f64,
    other_y: f64,
    separation: f64,
}

impl AxialSummary {
    fn of(g: Option<&output::GranuleLog>, length: Option<f64>) -> Option<AxialSummary> {
        let (g, length) = (g?, length?);
        let last = g.last_axial()?;
        let fit = g.axial_dispersion(length);
        Some(AxialSummary {
            dispersion: fit.map(|f| f.0),
            dispersion_samples: fit.map_or(0, |f| f.1),
            granule_y: last.granule_y,
            other_y: last.other_y,
            separation: (last.granule_y - last.other_y).abs(),
        })
    }
}

#[derive(Serialize)]
pub(super) struct DrumSummary {
    diameter: f64,
    length: f64,
    facets: u32,
    /// the drum's mesh file, its triangles and patches (drum.mesh)
    #[serde(skip_serializing_if = "Option::is_none")]
    mesh: Option<MeshSummary>,
    omega: f64,
    steps_per_rotation: Option<f64>,
}

#[derive(Serialize)]
pub(super) struct MeshSummary {
    file: String,
    triangles: usize,
    patches: u32,
    volume: f64,
}

#[derive(Serialize)]
pub(super) struct LiquidSummary {
    total: f64,
    in_bonds_and_films: f64,
    max_relative_drift: f64,
}

#[derive(Serialize)]
pub(super) struct GranuleSummary {
    n_g: usize,
    accreted: usize,
    eroded: usize,
    bonds: usize,
    free_wet: usize,
    seed_point: Option<[f64; 3]>,
}

/// `summary.json` of a run stopped as unstable (exit 3).
#[derive(Serialize)]
pub(super) struct UnstableSummary<'a> {
    #[serde(flatten)]
    pub(super) engine: EngineLabel,
    pub(super) exit: &'static str,
    pub(super) unstable: &'a crate::engine::cpu::Instability,
}
