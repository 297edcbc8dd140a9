//! The study's figures, after the paper's: Fig. 4 (N_g against N_r, one curve per swept
//! value, the replicas' mean with a band of one standard error) and Fig. 5 (N_g+ and N_g-
//! at the horizon against the first swept key, each replica a point, the means joined
//! with bars of one standard error).

use super::report::{mean_curve, Group, Sample};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;

type Res = Result<(), String>;
/// (N_r, mean, mean - SE, mean + SE) at each sample of a group.
type Curve = Vec<(f64, f64, f64, f64)>;
/// What a sample contributes to a series.
type Field = fn(&Sample) -> f64;
/// A count of a run's granule sample.
type Count = fn(&crate::experiment::granule::GranuleSample) -> usize;

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A line of the means with its legend entry.
fn line(chart: &mut Chart, pts: Vec<(f64, f64)>, color: RGBAColor, label: String) -> Res {
    chart
        .draw_series(LineSeries::new(pts, color.stroke_width(2)))
        .map_err(e)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    Ok(())
}

fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> Res {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(e)
}

fn e<T: std::fmt::Display>(x: T) -> String {
    x.to_string()
}

/// Draw into a temporary file, then rename: the figure is whole or absent.
fn draw(path: &Path, f: impl FnOnce(&Path) -> Res) -> Res {
    let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    let tmp = path.with_extension("tmp.png");
    f(&tmp)?;
    std::fs::rename(&tmp, path).map_err(e)
}

pub fn fig4(groups: &[Group], path: &Path) -> Res {
    let curves: Vec<(String, Curve)> = groups.iter().map(|g| (g.label.clone(), mean_curve(g, |s| s.n_g))).collect();
    let xmax = curves.iter().flat_map(|c| c.1.iter().map(|p| p.0)).fold(0.1, f64::max);
    let ymax = curves.iter().flat_map(|c| c.1.iter().map(|p| p.3)).fold(110.0, f64::max) * 1.05;
    let ymin = curves.iter().flat_map(|c| c.1.iter().map(|p| p.2)).fold(100.0, f64::min) * 0.95;
    draw(path, |tmp| {
        let root = BitMapBackend::new(tmp, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Granule size N_g against drum rotations (mean of replicas, band: +-1 standard error)",
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..xmax, ymin..ymax)
            .map_err(e)?;
        chart.configure_mesh().x_desc("N_r (rotations)").y_desc("N_g").draw().map_err(e)?;
        for (k, (label, c)) in curves.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let band: Vec<(f64, f64)> =
                c.iter().map(|p| (p.0, p.3)).chain(c.iter().rev().map(|p| (p.0, p.2))).collect();
            chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled()))).map_err(e)?;
            line(&mut chart, c.iter().map(|p| (p.0, p.1)).collect(), color, label.clone())?;
        }
        legend(&mut chart)?;
        root.present().map_err(e)
    })
}

pub fn fig5(groups: &[Group], xlabel: &str, path: &Path) -> Res {
    let xs: Vec<f64> = groups.iter().enumerate().map(|(k, g)| g.x.unwrap_or(k as f64)).collect();
    let last = |g: &Group, f: Field| -> Vec<f64> { g.runs.iter().filter_map(|r| r.samples.last()).map(f).collect() };
    let series: [(&str, Field, RGBAColor); 2] =
        [("N_g+ (accreted)", |s| s.accreted, BLUE.to_rgba()), ("N_g- (eroded)", |s| s.eroded, RED.to_rgba())];
    let ymax = groups
        .iter()
        .flat_map(|g| last(g, |s| s.accreted).into_iter().chain(last(g, |s| s.eroded)))
        .fold(1.0, f64::max)
        * 1.1;
    let (x0, x1) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
    let pad = ((x1 - x0) * 0.1).max(0.5);
    draw(path, |tmp| {
        let root = BitMapBackend::new(tmp, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "N_g+ and N_g- at the horizon (points: replicas; lines: means, bars +-1 standard error)",
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), 0.0..ymax)
            .map_err(e)?;
        chart.configure_mesh().x_desc(xlabel).y_desc("particles").draw().map_err(e)?;
        for (name, f, color) in series {
            let mut means = Vec::new();
            for (g, &x) in groups.iter().zip(&xs) {
                let v = last(g, f);
                chart.draw_series(v.iter().map(|y| Circle::new((x, *y), 4, color.filled()))).map_err(e)?;
                let (m, se) = super::fit::mean_se(&v);
                if se.is_finite() {
                    let bar = ErrorBar::new_vertical(x, m - se, m, m + se, color.stroke_width(2), 10);
                    chart.draw_series(std::iter::once(bar)).map_err(e)?;
                }
                means.push((x, m));
            }
            line(&mut chart, means, color, name.to_string())?;
        }
        legend(&mut chart)?;
        root.present().map_err(e)
    })
}

/// `granule.png` of one run: N_g, N_g+ and N_g- against the measured rotations.
pub fn granule_png(rows: &[(u64, f64, f64, crate::experiment::granule::GranuleSample)], path: &Path) -> Res {
    let xmax = rows.iter().map(|r| r.2).fold(0.1, f64::max);
    let ymax = rows.iter().flat_map(|r| [r.3.n_g, r.3.accreted, r.3.eroded]).max().unwrap_or(1) as f64 * 1.1 + 1.0;
    draw(path, |tmp| {
        let root = BitMapBackend::new(tmp, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Granule: size N_g, accreted N_g+ and eroded N_g- (cumulative)", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..xmax, 0.0..ymax)
            .map_err(e)?;
        chart.configure_mesh().x_desc("N_r (rotations)").y_desc("particles").draw().map_err(e)?;
        let series: [(&str, Count, RGBAColor); 3] = [
            ("N_g", |s| s.n_g, BLACK.to_rgba()),
            ("N_g+ (accreted)", |s| s.accreted, BLUE.to_rgba()),
            ("N_g- (eroded)", |s| s.eroded, RED.to_rgba()),
        ];
        for (name, f, color) in series {
            line(&mut chart, rows.iter().map(|r| (r.2, f(&r.3) as f64)).collect(), color, name.to_string())?;
        }
        legend(&mut chart)?;
        root.present().map_err(e)
    })
}
