//! The sweep's tables and plot: bench.csv, bench.md, bench.png (its Pareto fronts).

use super::*;

pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for r in rows {
        let v = &r.variant;
        let o = &r.outcome;
        let e = &r.errors;
        writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.4},{:.4e},{:.4e},{},{},{},{},{},{}",
            r.scene,
            v.label,
            v.backend.name(),
            v.steps_per_collision,
            v.viscous.name(),
            v.skin,
            v.reorder_steps,
            v.slots,
            v.workgroup,
            v.nudge.is_some(),
            o.particles,
            o.steps,
            o.wall_seconds,
            r.seconds_per_step(),
            r.particle_steps_per_second(),
            o.builds,
            if o.unstable.is_some() {
                "unstable"
            } else if o.capacity.is_some() {
                "gpu-lists-full"
            } else {
                "ok"
            },
            o.refused.is_some(),
            e.cells().join(","),
            o.bonds,
            o.n_g.map(|x| x.to_string()).unwrap_or_default(),
        )
        .unwrap();
    }
    s
}

/// The Markdown table for BENCHMARKS.md.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| scene | variant | particle-steps/s | wall s (horizon) | builds | pos err / d_min | KE err | dE err | bonds err | N_g err | restitution err | note |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in rows {
        let e = &r.errors;
        let note = match (&r.outcome.unstable, &r.outcome.refused, r.is_reference && r.variant.nudge.is_none()) {
            _ if r.outcome.capacity.is_some() => "GPU lists full (raise numerics.gpu_slots)",
            (Some(_), Some(_), _) => "unstable (refused at start-up)",
            (Some(_), None, _) => "unstable (NOT refused)",
            (None, Some(_), _) => "refused at start-up, ran",
            (None, None, true) => "reference",
            (None, None, false) if r.variant.nudge.is_some() => "chaos floor",
            _ => "",
        };
        writeln!(
            s,
            "| {} | {} | {:.3e} | {:.2} | {} | {} | {} |",
            r.scene,
            r.variant.label,
            r.particle_steps_per_second(),
            r.outcome.wall_seconds,
            r.outcome.builds,
            e.cells().join(" | "),
            note
        )
        .unwrap();
    }
    s
}

/// Indices of the rows on the Pareto front of (cost, error): no other row is both
/// cheaper and more accurate.
pub fn pareto(points: &[(usize, f64, f64)]) -> Vec<usize> {
    let mut front = Vec::new();
    for &(i, c, e) in points {
        let dominated = points.iter().any(|&(j, c2, e2)| j != i && c2 <= c && e2 <= e && (c2 < c || e2 < e));
        if !dominated {
            front.push(i);
        }
    }
    front
}

/// The run-time-against-error plot: one panel per scene and error, wall seconds for the
/// horizon against the error, the Pareto front joined, the chaos floor dashed.
pub fn plot(rows: &[Row], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    use plotters::style::{register_font, FontStyle};
    let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    type Panel = (&'static str, fn(&Errors) -> Option<f64>);
    let panels: [Panel; 2] =
        [("position error / d_min (short horizon)", |e| e.pos), ("kinetic energy error (relative)", |e| e.kinetic)];
    let (w, h) = (1400u32, 360 * scenes.len() as u32);
    // Written whole: to a temporary name with the encoder's extension, then renamed.
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((scenes.len(), 2));
        for (si, scene) in scenes.iter().enumerate() {
            for (pi, (title, f)) in panels.iter().enumerate() {
                draw_panel(&areas[si * 2 + pi], rows, scene, title, *f)?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    std::fs::rename(&tmp, path).map_err(|e| e.to_string())
}

/// One panel of `plot`: one scene's rows, error against wall seconds, the Pareto front
/// and the chaos floor (the nudged copies' spread).
fn draw_panel(
    area: &plotters::drawing::DrawingArea<plotters::prelude::BitMapBackend, plotters::coord::Shift>,
    rows: &[Row],
    scene: &str,
    title: &str,
    f: fn(&Errors) -> Option<f64>,
) -> Result<(), String> {
    use plotters::prelude::*;
    let pts: Vec<(usize, f64, f64)> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.scene == scene && !r.is_reference)
        .filter_map(|(i, r)| f(&r.errors).filter(|e| *e > 0.0).map(|e| (i, r.outcome.wall_seconds, e)))
        .collect();
    let floor: Vec<f64> =
        rows.iter().filter(|r| r.scene == scene && r.variant.nudge.is_some()).filter_map(|r| f(&r.errors)).collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, 0.0f64, f64::MAX, 0.0f64);
    for &(_, x, y) in &pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    for &y in &floor {
        if y > 0.0 {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{scene}: {title}"), ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), (y0 / 3.0..y1 * 3.0).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("wall seconds for the horizon")
        .x_label_formatter(&|x| format!("{x:.2}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(|e| e.to_string())?;
    let front = pareto(&pts);
    let mut fp: Vec<(f64, f64)> = pts.iter().filter(|p| front.contains(&p.0)).map(|&(_, x, y)| (x, y)).collect();
    fp.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart.draw_series(LineSeries::new(fp, RED.stroke_width(2))).map_err(|e| e.to_string())?;
    if let Some(fl) = floor.iter().cloned().filter(|y| *y > 0.0).reduce(f64::max) {
        chart
            .draw_series(DashedLineSeries::new(vec![(x0 / 1.5, fl), (x1 * 1.5, fl)], 6, 4, BLACK.into()))
            .map_err(|e| e.to_string())?;
    }
    for &(i, x, y) in &pts {
        let r = &rows[i];
        let color = match (r.variant.backend, r.variant.viscous) {
            (Backend::GpuF32, _) => GREEN.to_rgba(),
            (Backend::GpuMixed, _) => RGBColor(230, 120, 0).to_rgba(),
            (Backend::GpuF64, _) => CYAN.to_rgba(),
            (_, Viscous::Explicit) => MAGENTA.to_rgba(),
            _ => BLUE.to_rgba(),
        };
        chart.draw_series(std::iter::once(Circle::new((x, y), 4, color.filled()))).map_err(|e| e.to_string())?;
        let short = r.variant.label.replace("cpu-f64 ", "").replace("gpu-f32 ", "gpu ");
        chart.draw_series(std::iter::once(Text::new(short, (x, y), ("sans-serif", 10)))).map_err(|e| e.to_string())?;
    }
    Ok(())
}
