//! Fig. 8: broken-bond maps, the probability of a broken bond per cell at (x, y) in the plane
//! perpendicular to the impact axis (where the bonds sat in the sample, see
//! `analysis::maps`), as square heat maps with a colour bar: one row per sample, the energy
//! nearest K_c on the left and the highest energy on the right.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{CAPTION_PX, DrawResult, LABEL_PX, TICK_PX, err, tick};
use crate::analysis::report::{EnergyChoice, MapEntry, SampleAnalysis};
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

/// Width and height of one map panel (map, colour bar, two title lines), px.
pub(super) const PANEL_PX: (u32, u32) = (540, 470);

/// Height of the two title lines over a map, px.
const TITLE_PX: u32 = 52;

/// Margin around the map, and its axis label areas (x below, y to the left), px.
const MAP_MARGIN_PX: u32 = 10;
const X_LABELS_PX: u32 = 45;
const Y_LABELS_PX: u32 = 60;

/// Fig. 8, all samples with maps: one row per sample, near K_c on the left, the highest energy
/// on the right.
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
                Some(entry) => heat_map(area, &s.sample, entry)?,
                None => {
                    area.draw_text(
                        &format!("{}: no map {}", s.sample, energy_words(*which)),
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

/// "near K_c" or "at the highest energy".
fn energy_words(which: EnergyChoice) -> &'static str {
    match which {
        EnergyChoice::NearKc => "near K_c",
        EnergyChoice::Highest => "at the highest energy",
    }
}

/// Thousands separated by commas.
fn grouped(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The side of the square map that fits an area of `height` px with its title, margins and
/// axis labels, px.
fn map_side(height: u32) -> u32 {
    height.saturating_sub(TITLE_PX + 2 * MAP_MARGIN_PX + X_LABELS_PX)
}

/// One heat map, square (x and y on one scale), with a colour bar and two title lines.
fn heat_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    sample: &str,
    entry: &MapEntry,
) -> DrawResult {
    let map = &entry.map;
    let (w, h) = area.dim_in_pixel();
    let title = (FONT, CAPTION_PX - 2).into_font().color(&BLACK);
    let subtitle = (FONT, TICK_PX).into_font().color(&BLACK);
    let centred = |style: TextStyle<'static>| style.pos(Pos::new(HPos::Center, VPos::Top));
    let middle = (w / 2) as i32;
    area.draw_text(sample, &centred(title.clone()), (middle, 4))
        .map_err(err)?;
    let words = format!(
        "K = {} J ({}), {} breaks in {} runs",
        map.energy_j,
        energy_words(entry.which),
        grouped(map.breaks),
        map.realizations
    );
    area.draw_text(&words, &centred(subtitle.clone()), (middle, 28))
        .map_err(err)?;
    let (_, body) = area.split_vertically(TITLE_PX);
    let side = map_side(h);
    let left_w = (side + 2 * MAP_MARGIN_PX + Y_LABELS_PX).min(w);
    let (left, bar) = body.split_horizontally(left_w);
    let r = map.half_width_m * 1e3;
    let p_max = map.max_probability();
    let scale = if p_max > 0.0 { p_max } else { 1.0 };
    let mut chart = ChartBuilder::on(&left)
        .margin(MAP_MARGIN_PX)
        .x_label_area_size(X_LABELS_PX)
        .y_label_area_size(Y_LABELS_PX)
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
    // The bar spans the map's height; its label goes under it, beside the x axis labels.
    let mut bar_chart = ChartBuilder::on(&bar)
        .margin_top(MAP_MARGIN_PX)
        .margin_bottom(MAP_MARGIN_PX + X_LABELS_PX)
        .margin_left(6)
        .margin_right(4)
        .right_y_label_area_size(58)
        .build_cartesian_2d(0.0..1.0, 0.0..scale)
        .map_err(err)?;
    bar_chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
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
    let (_, bar_h) = bar.dim_in_pixel();
    let label = (FONT, TICK_PX - 2).into_font().color(&BLACK);
    let below = (bar_h - MAP_MARGIN_PX - X_LABELS_PX + 8) as i32;
    for (k, line) in ["probability", "per cell"].iter().enumerate() {
        bar.draw_text(line, &label, (6, below + 15 * k as i32))
            .map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::maps::BrokenBondMap;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(2.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(viridis(0.5), RGBColor(33, 145, 140));
    }

    #[test]
    fn the_map_is_square_and_nothing_leaves_the_panel() {
        // A uniform map drawn on one panel: its cells, all the colour of the top of the scale,
        // cover a square of the panel (cells are whole pixels at most one apart in size), and
        // no ink touches the panel's edges, the long title of a paper-size sample included.
        crate::plot::register_font();
        let bins = 40;
        let entry = MapEntry {
            which: EnergyChoice::Highest,
            map: BrokenBondMap {
                energy_j: 194.0,
                realizations: 12,
                breaks: 887_123,
                half_width_m: 12.4e-3,
                bins,
                kernel_m: 0.25e-3,
                probability: vec![1.0 / (bins * bins) as f64; bins * bins],
            },
        };
        let (w, h) = PANEL_PX;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            heat_map(&root, "multiphase-12.7mm-seed1", &entry).unwrap();
            root.present().unwrap();
        }
        let px = |x: u32, y: u32| {
            let k = 3 * (y * w + x) as usize;
            (buf[k], buf[k + 1], buf[k + 2])
        };
        let top = viridis(1.0);
        let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
        for y in 0..h {
            for x in 0..w {
                if px(x, y) == (top.0, top.1, top.2) {
                    (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
                }
            }
        }
        let (mw, mh) = (x1 + 1 - x0, y1 + 1 - y0);
        assert!(mw > 300 && mw.abs_diff(mh) <= 1, "map of {mw} x {mh} px");
        // The map ends left of the colour bar, which is not that colour at its top.
        assert!(x1 < w - 60, "map reaches x = {x1}");
        for (x, y) in (0..w)
            .flat_map(|x| [(x, 0), (x, h - 1)])
            .chain((0..h).flat_map(|y| [(0, y), (w - 1, y)]))
        {
            assert_eq!(px(x, y), (255, 255, 255), "ink at the edge, ({x}, {y})");
        }
        assert_eq!(grouped(5144), "5,144");
        assert_eq!(grouped(1_234_567), "1,234,567");
        assert_eq!(grouped(12), "12");
    }
}
