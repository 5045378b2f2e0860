//! Figures against the collision energy: Fig. 3 (<m_1st>/M and <m_21> vs K), Fig. 5 (broken
//! bonds vs K / K_c) and the crack-plane classes vs K.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    CAPTION_PX, DrawResult, LABEL_PX, TICK_PX, draw_markers, err, legend, linear_range, panel_row,
    sample_color, tick,
};
use crate::analysis::crack_planes::CrackPlane;
use crate::analysis::ensemble_stats::MeanSe;
use crate::analysis::report::SampleAnalysis;
use crate::plot::FONT;

/// (x, mean, se) of the finite means.
fn series(points: impl IntoIterator<Item = (f64, MeanSe)>) -> Vec<(f64, f64, f64)> {
    points
        .into_iter()
        .filter(|(x, s)| x.is_finite() && s.mean.is_finite())
        .map(|(x, s)| (x, s.mean, s.se))
        .collect()
}

/// The extent of means with their error bars.
fn with_bars(s: &[(f64, f64, f64)]) -> impl Iterator<Item = f64> + '_ {
    s.iter().flat_map(|&(_, m, e)| {
        let e = if e.is_finite() { e } else { 0.0 };
        [m - e, m + e]
    })
}

/// Draws one sample's points with error bars and a connecting line, with a legend entry.
fn draw_points<'a, DB: DrawingBackend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    pts: &[(f64, f64, f64)],
    kind: &str,
    color: RGBColor,
    label: &str,
) -> DrawResult
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    chart
        .draw_series(LineSeries::new(
            pts.iter().map(|&(x, m, _)| (x, m)),
            color.mix(0.5).stroke_width(1),
        ))
        .map_err(err)?;
    chart
        .draw_series(
            pts.iter().filter(|p| p.2.is_finite()).map(|&(x, m, e)| {
                ErrorBar::new_vertical(x, m - e, m, m + e, color.stroke_width(1), 6)
            }),
        )
        .map_err(err)?;
    let markers: Vec<(f64, f64)> = pts.iter().map(|&(x, m, _)| (x, m)).collect();
    draw_markers(chart, &markers, kind, color.filled(), label)?;
    Ok(())
}

pub(super) fn has_fig3_data(samples: &[SampleAnalysis]) -> bool {
    samples
        .iter()
        .flat_map(|s| &s.energies)
        .any(|e| e.largest_fragment.mean.is_finite())
}

/// Fig. 3: <m_1st>/M vs K (left) and <m_21> vs K (right), all samples.
pub(super) fn fig3<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[SampleAnalysis],
) -> DrawResult {
    let panels = panel_row(root, 2);
    let k_range = linear_range(
        samples
            .iter()
            .flat_map(|s| s.energies.iter().map(|e| e.energy_j)),
    )
    .ok_or("no energies")?;
    type Pick = fn(&crate::analysis::ensemble_stats::EnergyPoint) -> MeanSe;
    let picks: [(Pick, &str, &str); 2] = [
        (|e| e.largest_fragment, "<m_1st>/M", "Largest fragment"),
        (|e| e.m21, "<m_21>/M", "Mass average of the other fragments"),
    ];
    for (panel, (pick, ylabel, caption)) in panels.iter().zip(picks) {
        let all: Vec<Vec<(f64, f64, f64)>> = samples
            .iter()
            .map(|s| series(s.energies.iter().map(|e| (e.energy_j, pick(e)))))
            .collect();
        let y_range =
            linear_range(all.iter().flat_map(|s| with_bars(s)).chain([0.0])).unwrap_or(0.0..1.0);
        let y_range = y_range.start.max(-0.02)..y_range.end;
        let mut chart = ChartBuilder::on(panel)
            .caption(caption, (FONT, CAPTION_PX))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(k_range.clone(), y_range)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("Collision energy K (J)")
            .y_desc(ylabel)
            .axis_desc_style((FONT, LABEL_PX))
            .label_style((FONT, TICK_PX))
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()
            .map_err(err)?;
        if ylabel.starts_with("<m_1st>") {
            chart
                .draw_series(DashedLineSeries::new(
                    [(k_range.start, 0.5), (k_range.end, 0.5)],
                    6,
                    4,
                    RGBColor(120, 120, 120).stroke_width(1),
                ))
                .map_err(err)?
                .label("m_1st = M/2")
                .legend(|c| {
                    // Two dashes, as the line is drawn.
                    let grey = RGBColor(120, 120, 120);
                    EmptyElement::at(c)
                        + PathElement::new([(-10, 0), (-4, 0)], grey)
                        + PathElement::new([(2, 0), (8, 0)], grey)
                });
        }
        for (i, (s, pts)) in samples.iter().zip(&all).enumerate() {
            if !pts.is_empty() {
                draw_points(
                    &mut chart,
                    pts,
                    &s.kind,
                    sample_color(&s.kind, i),
                    &s.sample,
                )?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

pub(super) fn has_fig5_data(samples: &[SampleAnalysis]) -> bool {
    samples.iter().any(|s| {
        s.critical_energy.is_some() && s.energies.iter().any(|e| e.broken_bonds.mean.is_finite())
    })
}

/// Fig. 5: broken bonds per realization vs K / K_c, all samples with a K_c.
pub(super) fn fig5<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[SampleAnalysis],
) -> DrawResult {
    let all: Vec<Vec<(f64, f64, f64)>> = samples
        .iter()
        .map(|s| match s.critical_energy {
            Some(kc) => series(
                s.energies
                    .iter()
                    .map(|e| (e.energy_j / kc.kc_j, e.broken_bonds)),
            ),
            None => Vec::new(),
        })
        .collect();
    let x_range = linear_range(all.iter().flatten().map(|p| p.0).chain([1.0])).ok_or("no K/K_c")?;
    let y_range =
        linear_range(all.iter().flat_map(|s| with_bars(s)).chain([0.0])).ok_or("no counts")?;
    let mut chart = ChartBuilder::on(root)
        .caption("Total broken bonds", (FONT, CAPTION_PX))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x_range, y_range.start.max(0.0)..y_range.end)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("K / K_c")
        .y_desc("Broken bonds per realization")
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()
        .map_err(err)?;
    let grey = RGBColor(120, 120, 120);
    let y_top = chart.y_range().end;
    chart
        .draw_series(DashedLineSeries::new(
            [(1.0, 0.0), (1.0, y_top)],
            6,
            4,
            grey.stroke_width(1),
        ))
        .map_err(err)?
        .label("K = K_c")
        .legend(move |c| {
            EmptyElement::at(c)
                + PathElement::new([(-10, 0), (-4, 0)], grey)
                + PathElement::new([(2, 0), (8, 0)], grey)
        });
    for (i, (s, pts)) in samples.iter().zip(&all).enumerate() {
        if !pts.is_empty() {
            draw_points(
                &mut chart,
                pts,
                &s.kind,
                sample_color(&s.kind, i),
                &s.sample,
            )?;
        }
    }
    // The counts rise with K / K_c, so the lower right is the emptiest corner.
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

pub(super) fn has_crack_plane_data(samples: &[SampleAnalysis]) -> bool {
    samples.iter().flat_map(|s| &s.crack_planes).any(|p| {
        CrackPlane::ALL
            .iter()
            .any(|&c| p.of(c).mean.is_finite() && p.of(c).mean > 0.0)
    })
}

/// Crack-plane classes vs K: one panel per sample, broken bonds per realization of each class.
pub(super) fn crack_planes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[SampleAnalysis],
) -> DrawResult {
    let colors = [
        RGBColor(31, 90, 200),
        RGBColor(210, 40, 40),
        RGBColor(0, 140, 60),
    ];
    let kinds = ["crystalline", "multiphase", "amorphous"];
    for (panel, s) in panel_row(root, samples.len()).iter().zip(samples) {
        let all: Vec<Vec<(f64, f64, f64)>> = CrackPlane::ALL
            .iter()
            .map(|&c| series(s.crack_planes.iter().map(|p| (p.energy_j, *p.of(c)))))
            .collect();
        let (Some(x_range), Some(y_range)) = (
            linear_range(all.iter().flatten().map(|p| p.0)),
            linear_range(all.iter().flat_map(|s| with_bars(s)).chain([0.0])),
        ) else {
            continue;
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("Crack planes: {}", s.sample), (FONT, CAPTION_PX))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range, y_range.start.max(0.0)..y_range.end)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("Collision energy K (J)")
            .y_desc("Broken bonds per realization")
            .axis_desc_style((FONT, LABEL_PX))
            .label_style((FONT, TICK_PX))
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()
            .map_err(err)?;
        for ((class, pts), (color, kind)) in CrackPlane::ALL
            .iter()
            .zip(&all)
            .zip(colors.iter().zip(kinds))
        {
            if !pts.is_empty() {
                draw_points(&mut chart, pts, kind, *color, class.name())?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}
