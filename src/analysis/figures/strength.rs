//! The Weibull plot of the crushing tests' breakage forces: ln(-ln(1 - P)) against the force,
//! with the fitted law m ln(F / F_0). The force axis is linear: the forces of one batch span far
//! less than a decade, where a logarithmic axis has no ticks to read. Each breakage sits at its
//! plotting position; a test that did not break is a cross on the upper edge at its peak.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    CAPTION_PX, DrawResult, FONT, LABEL_PX, TICK_PX, draw_markers, err, legend, linear_range, pm,
    sample_color, tick,
};
use crate::analysis::report::SampleAnalysis;

/// Whether any sample has a breakage to plot.
pub(super) fn has_data(samples: &[SampleAnalysis]) -> bool {
    samples
        .iter()
        .filter_map(|s| s.strength.as_ref())
        .any(|st| st.forces.iter().any(|f| f.probability.is_some()))
}

/// ln(-ln(1 - P)), the Weibull plot's ordinate.
fn weibull_y(p: f64) -> f64 {
    (-(1.0 - p).ln()).ln()
}

pub(super) fn weibull_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[SampleAnalysis],
) -> DrawResult {
    let crushed: Vec<(usize, &SampleAnalysis)> = samples
        .iter()
        .enumerate()
        .filter(|(_, s)| s.strength.is_some())
        .collect();
    let forces = || {
        crushed
            .iter()
            .flat_map(|(_, s)| &s.strength.as_ref().expect("filtered").forces)
    };
    let x_range = linear_range(
        forces()
            .map(|f| f.peak_force_n)
            .filter(|f| f.is_finite() && *f > 0.0),
    )
    .ok_or("no peak forces")?;
    let y_range = linear_range(
        forces()
            .filter_map(|f| f.probability)
            .map(weibull_y)
            .chain([-2.0, 1.0]),
    )
    .ok_or("no plotting positions")?;
    let mut chart = ChartBuilder::on(root)
        .caption("Breakage force of the crushing tests", (FONT, CAPTION_PX))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x_range.clone(), y_range.clone())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("Peak force F (N)")
        .y_desc("ln(-ln(1 - P))")
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()
        .map_err(err)?;
    for &(i, s) in &crushed {
        let st = s.strength.as_ref().expect("filtered");
        let color = sample_color(&s.kind, i);
        let points: Vec<(f64, f64)> = st
            .forces
            .iter()
            .filter_map(|f| f.probability.map(|p| (f.peak_force_n, weibull_y(p))))
            .collect();
        let label = format!("{}: {} of {} broke", s.sample, st.breakages, st.tests);
        draw_markers(&mut chart, &points, &s.kind, color.filled(), &label)?;
        if let Some(w) = st.weibull.ok() {
            // ln(-ln(1 - P)) = m ln(F / F_0): a curve on the linear force axis, between the
            // forces where it leaves the frame, F = F_0 exp(y / m).
            let at = |y: f64| w.scale_n * (y / w.modulus).exp();
            let a = at(y_range.start).max(x_range.start);
            let b = at(y_range.end).min(x_range.end);
            let curve = (0..=100).map(|k| {
                let f = a + (b - a) * f64::from(k) / 100.0;
                (f, w.modulus * (f / w.scale_n).ln())
            });
            chart
                .draw_series(LineSeries::new(curve, color.stroke_width(2)))
                .map_err(err)?
                .label(format!(
                    "m = {}, F_0 = {} N",
                    pm(w.modulus, w.modulus_se),
                    pm(w.scale_n, w.scale_se_n)
                ))
                .legend(move |(x, y)| PathElement::new([(x - 10, y), (x + 10, y)], color));
        }
        let censored: Vec<f64> = st
            .forces
            .iter()
            .filter(|f| f.censored)
            .map(|f| f.peak_force_n)
            .collect();
        if !censored.is_empty() {
            // On the upper edge: the strongest tests, right of the highest breakages.
            let y = y_range.end - 0.03 * (y_range.end - y_range.start);
            chart
                .draw_series(
                    censored
                        .iter()
                        .map(|&f| Cross::new((f, y), 5, color.stroke_width(2))),
                )
                .map_err(err)?
                .label(format!("{}: did not break (censored)", s.sample))
                .legend(move |c| Cross::new(c, 5, color.stroke_width(2)));
        }
    }
    // The points rise to the right, so the lower right is the emptiest corner.
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}
