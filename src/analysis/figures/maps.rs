//! Fig. 8: broken-bond maps, the probability of a broken bond per cell at (x, y) in the plane
//! perpendicular to the impact axis, as heat maps with a colour bar: one row per sample, the
//! energy nearest K_c on the left and the highest energy on the right.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{CAPTION_PX, DrawResult, LABEL_PX, TICK_PX, err, tick};
use crate::analysis::maps::BrokenBondMap;
use crate::analysis::report::{EnergyChoice, SampleAnalysis};
use crate::plot::FONT;

/// Steps of the colour bar.
const BAR_STEPS: usize = 64;

/// Anchors of the perceptually uniform viridis colour map, equally spaced on [0, 1].
const VIRIDIS: [(u8, u8, u8); 5] = [
    (68, 1, 84),
    (59, 82, 139),
    (33, 145, 140),
    (94, 201, 98),
    (253, 231, 37),
];

/// Viridis colour of `t` in [0, 1] (clamped), linearly interpolated between the anchors.
pub(crate) fn viridis(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + f * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Fig. 8, all samples with maps.
pub(super) fn fig8<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[SampleAnalysis],
) -> DrawResult {
    let shown: Vec<&SampleAnalysis> = samples.iter().filter(|s| !s.maps.is_empty()).collect();
    let cells = root.split_evenly((shown.len().max(1), 2));
    for (row, s) in shown.iter().enumerate() {
        for (col, which) in [EnergyChoice::NearKc, EnergyChoice::Highest]
            .iter()
            .enumerate()
        {
            let area = &cells[row * 2 + col];
            match s.maps.iter().find(|m| m.which == *which) {
                Some(entry) => heat_map(area, &s.sample, &entry.map)?,
                None => {
                    area.draw_text(
                        &format!("{}: no map ({})", s.sample, which.name()),
                        &(FONT, LABEL_PX).into_font().color(&BLACK),
                        (20, 40),
                    )
                    .map_err(err)?;
                }
            }
        }
    }
    Ok(())
}

/// One heat map with its colour bar.
fn heat_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    sample: &str,
    map: &BrokenBondMap,
) -> DrawResult {
    let (w, _) = area.dim_in_pixel();
    let (left, bar) = area.split_horizontally((w as f64 * 0.74) as u32);
    let r = map.half_width_m * 1e3;
    let p_max = map.max_probability();
    let scale = if p_max > 0.0 { p_max } else { 1.0 };
    let mut chart = ChartBuilder::on(&left)
        .caption(
            format!("{sample}, K = {} J ({} breaks)", map.energy_j, map.breaks),
            (FONT, CAPTION_PX - 2),
        )
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-r..r, -r..r)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (mm)")
        .y_desc("y (mm)")
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()
        .map_err(err)?;
    let c = map.cell_m() * 1e3;
    chart
        .draw_series((0..map.bins * map.bins).map(|k| {
            let (ix, iy) = (k % map.bins, k / map.bins);
            let (x, y) = map.cell_origin(ix, iy);
            let (x, y) = (x * 1e3, y * 1e3);
            let color = viridis(map.probability[k] / scale);
            Rectangle::new([(x, y), (x + c, y + c)], color.filled())
        }))
        .map_err(err)?;
    let mut bar_chart = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(55)
        .margin_left(4)
        .margin_right(4)
        .right_y_label_area_size(90)
        .build_cartesian_2d(0.0..1.0, 0.0..scale)
        .map_err(err)?;
    bar_chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("probability per cell")
        .axis_desc_style((FONT, TICK_PX))
        .label_style((FONT, TICK_PX - 2))
        .y_label_formatter(&|v| format!("{v:.1e}"))
        .draw()
        .map_err(err)?;
    let step = scale / BAR_STEPS as f64;
    bar_chart
        .draw_series((0..BAR_STEPS).map(|i| {
            let y0 = i as f64 * step;
            Rectangle::new(
                [(0.0, y0), (1.0, y0 + step)],
                viridis((i as f64 + 0.5) / BAR_STEPS as f64).filled(),
            )
        }))
        .map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(2.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(viridis(0.5), RGBColor(33, 145, 140));
    }
}
