//! Figures of sample generation: the grain size distributions before and after packing (the
//! paper's Fig. 9), PNG and SVG.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::gev::Gev;
use super::multiphase::GrainReport;
use crate::plot::{FONT, register_font};
use crate::{Error, Result};

/// Bins of the size histograms.
const BINS: usize = 12;

fn normalised(v: &[f64]) -> Vec<f64> {
    let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
    v.iter().map(|x| x / m).collect()
}

/// Probability density histogram of `v` on [lo, hi).
fn density(v: &[f64], lo: f64, hi: f64) -> Vec<(f64, f64)> {
    let w = (hi - lo) / BINS as f64;
    let mut c = [0usize; BINS];
    for x in v {
        let k = ((x - lo) / w).floor();
        if k >= 0.0 && (k as usize) < BINS {
            c[k as usize] += 1;
        }
    }
    c.iter()
        .enumerate()
        .map(|(k, n)| {
            (
                lo + (k as f64 + 0.5) * w,
                *n as f64 / (v.len().max(1) as f64 * w),
            )
        })
        .collect()
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    r: &GrainReport,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let a = normalised(&r.initial_sizes_m);
    let b = normalised(&r.final_sizes_m);
    let hi = a.iter().chain(&b).copied().fold(0.0, f64::max) * 1.05;
    let lo = 0.0;
    let (da, db) = (density(&a, lo, hi), density(&b, lo, hi));
    let curve = |g: &Option<Gev>| -> Vec<(f64, f64)> {
        g.map(|g| {
            (0..200)
                .map(|k| lo + (hi - lo) * k as f64 / 199.0)
                .map(|x| (x, g.pdf(x)))
                .collect()
        })
        .unwrap_or_default()
    };
    let (ca, cb) = (curve(&r.initial_fit), curve(&r.final_fit));
    let ymax = da
        .iter()
        .chain(&db)
        .chain(&ca)
        .chain(&cb)
        .map(|p| p.1)
        .fold(0.0, f64::max)
        * 1.15;
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Grain size distribution before and after packing",
            (FONT, 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, 0.0..ymax.max(1e-9))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("grain size (max caliper) / mean")
        .y_desc("probability density")
        .label_style((FONT, 15))
        .draw()
        .map_err(|e| e.to_string())?;
    let w = (hi - lo) / BINS as f64;
    for (data, color, name) in [(&da, RED, "initial"), (&db, BLUE, "final")] {
        chart
            .draw_series(data.iter().map(|(x, y)| {
                Rectangle::new(
                    [(x - 0.45 * w, 0.0), (x + 0.45 * w, *y)],
                    color.mix(0.3).filled(),
                )
            }))
            .map_err(|e| e.to_string())?
            .label(format!("{name} sizes"))
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.mix(0.3).filled())
            });
    }
    for (data, color, name) in [(&ca, RED, "initial"), (&cb, BLUE, "final")] {
        if !data.is_empty() {
            chart
                .draw_series(LineSeries::new(data.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(format!("{name}: GEV fit"))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 15, y)], color.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Writes `grain_size_distribution.png` and `.svg` into `dir`.
pub fn grain_size_figure(r: &GrainReport, dir: &Path) -> Result<()> {
    register_font();
    let png = dir.join("grain_size_distribution.png");
    draw(BitMapBackend::new(&png, (800, 560)).into_drawing_area(), r)
        .map_err(|e| Error::InvalidInput(format!("drawing {}: {e}", png.display())))?;
    let svg = dir.join("grain_size_distribution.svg");
    draw(SVGBackend::new(&svg, (800, 560)).into_drawing_area(), r)
        .map_err(|e| Error::InvalidInput(format!("drawing {}: {e}", svg.display())))?;
    Ok(())
}
