//! Fragment mass distributions, log-log: Fig. 6 (F(m) at the energy nearest K_c with the fitted
//! power laws, all samples) and Fig. 7 (F(m) at the highest energy with the Åström fits and the
//! two terms of the tau = 5/3 fit, one panel per sample). Curves are the point form of the
//! fitted functions; the fits themselves use bin averages (see `analysis::astrom`).

use plotters::coord::Shift;
use plotters::coord::combinators::LogCoord;
use plotters::prelude::*;

use super::{
    CAPTION_PX, DrawResult, LABEL_PX, TICK_PX, draw_markers, err, legend, log_range, panel_row, pm,
    sample_color, wrap_text,
};
use crate::analysis::distribution::MassDistribution;
use crate::analysis::fits::FitOutcome;
use crate::analysis::report::{EnergyChoice, SampleAnalysis};
use crate::plot::FONT;

/// Height of the fit-parameter lines under each Fig. 7 panel (four lines), px.
const PARAMETER_LINES_PX: u32 = 88;

/// Left and right inset of those lines, px.
const TEXT_INSET_PX: u32 = 20;

/// Points of a fitted curve per decade.
const CURVE_POINTS_PER_DECADE: usize = 40;

fn nonempty(d: &MassDistribution) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
    d.bins
        .iter()
        .filter(|b| b.count > 0 && b.f.is_finite() && b.f > 0.0)
        .map(|b| (b.center, b.f, b.f_se))
}

pub(super) fn has_data(samples: &[SampleAnalysis], which: EnergyChoice) -> bool {
    panels(samples, which) > 0
}

pub(super) fn panels(samples: &[SampleAnalysis], which: EnergyChoice) -> usize {
    samples
        .iter()
        .filter(|s| {
            s.mass(which)
                .is_some_and(|m| nonempty(&m.distribution).next().is_some())
        })
        .count()
}

/// A log-spaced curve of `f` over [lo, hi], keeping the points inside the y range.
fn curve(lo: f64, hi: f64, y_min: f64, f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let decades = (hi / lo).log10().max(0.1);
    let n = (decades * CURVE_POINTS_PER_DECADE as f64).ceil() as usize + 1;
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .map(|m| (m, f(m)))
        .filter(|&(_, y)| y.is_finite() && y >= y_min)
        .collect()
}

type LogLogChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A log-log chart of F(m) on `area` over the given data (x, F, se).
fn mass_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    data: &[(f64, f64, f64)],
) -> std::result::Result<LogLogChart<'a, DB>, String> {
    let x = log_range(data.iter().map(|p| p.0)).ok_or("no masses")?;
    let y = log_range(data.iter().map(|p| p.1)).ok_or("no F")?;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, CAPTION_PX))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x.log_scale(), y.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("Fragment mass m / M")
        .y_desc("F(m) per realization")
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Data points with Poisson error bars (the lower bar stops at the axis).
fn draw_data<'a, DB: DrawingBackend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    data: &[(f64, f64, f64)],
    kind: &str,
    color: RGBColor,
    label: &str,
    y_min: f64,
) -> DrawResult
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    chart
        .draw_series(data.iter().map(|&(m, f, se)| {
            ErrorBar::new_vertical(m, (f - se).max(y_min), f, f + se, color.stroke_width(1), 5)
        }))
        .map_err(err)?;
    let markers: Vec<(f64, f64)> = data.iter().map(|&(m, f, _)| (m, f)).collect();
    draw_markers(chart, &markers, kind, color.filled(), label)?;
    Ok(())
}

/// Fig. 6: F(m) at the energy nearest K_c, all samples, with the power laws below 1% of M.
pub(super) fn fig6<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[SampleAnalysis],
) -> DrawResult {
    let data: Vec<Vec<(f64, f64, f64)>> = samples
        .iter()
        .map(|s| {
            s.mass(EnergyChoice::NearKc)
                .map(|m| nonempty(&m.distribution).collect())
                .unwrap_or_default()
        })
        .collect();
    let flat: Vec<_> = data.iter().flatten().copied().collect();
    let mut chart = mass_chart(root, "Fragment mass distribution near K_c", &flat)?;
    let y_min = chart.y_range().start;
    for (i, (s, d)) in samples.iter().zip(&data).enumerate() {
        let Some(m) = s.mass(EnergyChoice::NearKc).filter(|_| !d.is_empty()) else {
            continue;
        };
        let color = sample_color(&s.kind, i);
        let label = match m.power_law {
            FitOutcome::Ok(_) => format!("{} (K = {} J)", s.sample, m.distribution.energy_j),
            FitOutcome::Failed { .. } => format!(
                "{} (K = {} J), no power-law fit",
                s.sample, m.distribution.energy_j
            ),
        };
        draw_data(&mut chart, d, &s.kind, color, &label, y_min)?;
        if let Some(p) = m.power_law.ok() {
            let pts = curve(p.mass_range[0], p.mass_range[1], y_min, |x| p.eval(x));
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(err)?
                .label(format!("  τ = {}", pm(p.tau, p.tau_se)))
                .legend(move |(x, y)| PathElement::new([(x - 10, y), (x + 10, y)], color));
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// Fig. 7: F(m) at the highest energy with the Åström fits, one panel per sample.
pub(super) fn fig7<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[SampleAnalysis],
) -> DrawResult {
    let shown: Vec<(usize, &SampleAnalysis)> = samples
        .iter()
        .enumerate()
        .filter(|(_, s)| {
            s.mass(EnergyChoice::Highest)
                .is_some_and(|m| nonempty(&m.distribution).next().is_some())
        })
        .collect();
    for (panel, (i, s)) in panel_row(root, shown.len()).iter().zip(shown) {
        let m = s.mass(EnergyChoice::Highest).ok_or("no distribution")?;
        let data: Vec<_> = nonempty(&m.distribution).collect();
        let caption = format!("{}, K = {} J", s.sample, m.distribution.energy_j);
        let (_, h) = panel.dim_in_pixel();
        let (upper, lower) = panel.split_vertically(h.saturating_sub(PARAMETER_LINES_PX));
        let mut chart = mass_chart(&upper, &caption, &data)?;
        let mut lines = Vec::new();
        let y_min = chart.y_range().start;
        let (lo, hi) = (chart.x_range().start, chart.x_range().end);
        let color = sample_color(&s.kind, i);
        draw_data(&mut chart, &data, &s.kind, color, "F(m)", y_min)?;
        let grey = RGBColor(90, 90, 90);
        if let Some(a) = m.astrom_fixed_tau.as_ref().and_then(|f| f.ok()) {
            lines.push(format!(
                "τ = 5/3: β = {}, m0 = {}, m1 = {}",
                pm(a.beta, a.beta_se),
                pm(a.m0, a.m0_se),
                pm(a.m1, a.m1_se)
            ));
            chart
                .draw_series(LineSeries::new(
                    curve(lo, hi, y_min, |x| a.eval(x)),
                    grey.stroke_width(2),
                ))
                .map_err(err)?
                .label("Åström, τ = 5/3")
                .legend(move |(x, y)| {
                    PathElement::new([(x - 10, y), (x + 10, y)], grey.stroke_width(2))
                });
            for (term, name) in [(0, "(1-β) m^-τ exp(-m/m0)"), (1, "β exp(-m/m1)")] {
                let f = |x: f64| {
                    if term == 0 {
                        a.power_term(x)
                    } else {
                        a.exp_term(x)
                    }
                };
                chart
                    .draw_series(DashedLineSeries::new(
                        curve(lo, hi, y_min, f),
                        3,
                        4,
                        grey.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label(format!("  {name}"))
                    .legend(move |(x, y)| PathElement::new([(x - 10, y), (x + 10, y)], grey));
            }
        }
        if let Some(a) = m.astrom_free_tau.as_ref().and_then(|f| f.ok()) {
            let c = RGBColor(0, 150, 80);
            lines.push(format!(
                "τ free: τ = {}, β = {}, m0 = {}, m1 = {}",
                pm(a.tau, a.tau_se),
                pm(a.beta, a.beta_se),
                pm(a.m0, a.m0_se),
                pm(a.m1, a.m1_se)
            ));
            chart
                .draw_series(DashedLineSeries::new(
                    curve(lo, hi, y_min, |x| a.eval(x)),
                    8,
                    5,
                    c.stroke_width(2),
                ))
                .map_err(err)?
                .label("Åström, τ free")
                .legend(move |(x, y)| {
                    PathElement::new([(x - 10, y), (x + 10, y)], c.stroke_width(2))
                });
        }
        legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
        // A failed fit is not drawn; its line says why, in the fits' order.
        if let Some(FitOutcome::Failed { reason }) = &m.astrom_fixed_tau {
            lines.insert(0, format!("τ = 5/3: no fit, {reason}"));
        }
        if let Some(FitOutcome::Failed { reason }) = &m.astrom_free_tau {
            lines.push(format!("τ free: no fit, {reason}"));
        }
        let style = (FONT, TICK_PX).into_font().color(&BLACK);
        let (w, _) = lower.dim_in_pixel();
        let wrapped: Vec<String> = lines
            .iter()
            .flat_map(|l| wrap_text(&lower, l, &style, w.saturating_sub(2 * TEXT_INSET_PX)))
            .collect();
        for (k, line) in wrapped.iter().enumerate() {
            lower
                .draw_text(line, &style, (TEXT_INSET_PX as i32, 6 + 20 * k as i32))
                .map_err(err)?;
        }
    }
    Ok(())
}
