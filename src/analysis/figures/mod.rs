//! The ensemble figures, each as PNG and SVG: the paper's Fig. 3 (largest fragment and m_21 vs
//! K), Fig. 5 (broken bonds vs K / K_c), Fig. 6 (F(m) near K_c with the power law), Fig. 7 (F(m)
//! at the highest energy with the Åström fit and its two terms), Fig. 8 (broken-bond maps), the
//! crack-plane classes vs K, and the Weibull plot of the crushing tests' breakage forces. A
//! figure without finite data is skipped with a note (an impact figure only where the campaign
//! has impacts); a drawing error is noted too (the tables still hold the numbers).
//!
//! Text uses the embedded font ([`crate::plot::FONT`]). Samples keep the paper's colours by kind
//! (crystalline blue squares, multiphase red triangles, amorphous black circles).

mod energy;
mod maps;
mod mass;
mod strength;

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::report::SampleAnalysis;
use crate::plot::{FONT, register_font};

/// Result of drawing one figure: a message on failure.
pub(crate) type DrawResult = std::result::Result<(), String>;

/// Figure stems (each written as `.png` and `.svg`).
pub const FIG3: &str = "fig3_largest_fragment";
/// Broken bonds vs K / K_c.
pub const FIG5: &str = "fig5_broken_bonds";
/// F(m) near K_c.
pub const FIG6: &str = "fig6_mass_distribution_kc";
/// F(m) at the highest energy.
pub const FIG7: &str = "fig7_mass_distribution_high";
/// Broken-bond maps.
pub const FIG8: &str = "fig8_broken_bond_maps";
/// Crack-plane classes vs K.
pub const CRACK_PLANES: &str = "crack_planes";
/// Weibull plot of the crushing tests' breakage forces.
pub const BREAKAGE_FORCE: &str = "breakage_force_weibull";

/// Axis label and tick font sizes, px.
pub(crate) const LABEL_PX: u32 = 18;
pub(crate) const TICK_PX: u32 = 14;
pub(crate) const CAPTION_PX: u32 = 20;

pub(crate) fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Draws a figure into `<stem>.png` and `<stem>.svg`; on success returns the two file names.
macro_rules! save_figure {
    ($dir:expr, $stem:expr, $size:expr, $files:expr, $notes:expr, |$root:ident| $body:expr) => {{
        let png = $dir.join(format!("{}.png", $stem));
        let svg = $dir.join(format!("{}.svg", $stem));
        let r1: DrawResult = (|| {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $body?;
            $root.present().map_err(err)
        })();
        let r2: DrawResult = (|| {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $body?;
            $root.present().map_err(err)
        })();
        match r1.and(r2) {
            Ok(()) => {
                $files.push(format!("{}.png", $stem));
                $files.push(format!("{}.svg", $stem));
            }
            Err(e) => $notes.push(format!("figure {} failed: {e}", $stem)),
        }
    }};
}

/// Writes every figure that has data; returns the files written, notes what was skipped.
pub fn write_figures(
    samples: &[SampleAnalysis],
    dir: &Path,
    notes: &mut Vec<String>,
) -> Vec<String> {
    register_font();
    let mut files = Vec::new();
    let impacts = samples.is_empty() || samples.iter().any(|s| s.strength.is_none());
    let skip = |notes: &mut Vec<String>, stem: &str, why: &str| {
        if impacts || stem == BREAKAGE_FORCE {
            notes.push(format!("figure {stem} skipped: {why}"));
        }
    };
    if energy::has_fig3_data(samples) {
        save_figure!(dir, FIG3, (1300, 560), files, notes, |root| energy::fig3(
            &root, samples
        ));
    } else {
        skip(notes, FIG3, "no finite <m_1st> at any energy");
    }
    if energy::has_fig5_data(samples) {
        save_figure!(dir, FIG5, (800, 600), files, notes, |root| energy::fig5(
            &root, samples
        ));
    } else {
        skip(
            notes,
            FIG5,
            "no sample with both K_c and broken-bond counts",
        );
    }
    if energy::has_crack_plane_data(samples) {
        let size = panels_size(samples.len(), (560, 480));
        save_figure!(dir, CRACK_PLANES, size, files, notes, |root| {
            energy::crack_planes(&root, samples)
        });
    } else {
        skip(notes, CRACK_PLANES, "no broken bonds with a direction");
    }
    if mass::has_data(samples, super::report::EnergyChoice::NearKc) {
        save_figure!(dir, FIG6, (800, 600), files, notes, |root| mass::fig6(
            &root, samples
        ));
    } else {
        skip(notes, FIG6, "no F(m) at an energy near K_c");
    }
    if mass::has_data(samples, super::report::EnergyChoice::Highest) {
        let n = mass::panels(samples, super::report::EnergyChoice::Highest);
        save_figure!(
            dir,
            FIG7,
            panels_size(n, (640, 630)),
            files,
            notes,
            |root| mass::fig7(&root, samples)
        );
    } else {
        skip(notes, FIG7, "no F(m) at the highest energy");
    }
    let rows = samples.iter().filter(|s| !s.maps.is_empty()).count();
    if rows > 0 {
        let (w, h) = maps::PANEL_PX;
        save_figure!(dir, FIG8, (2 * w, h * rows as u32), files, notes, |root| {
            maps::fig8(&root, samples)
        });
    } else {
        skip(notes, FIG8, "no broken bonds to map");
    }
    // Only a campaign of crushing tests has this figure; impact campaigns are not told so.
    if strength::has_data(samples) {
        save_figure!(dir, BREAKAGE_FORCE, (800, 600), files, notes, |root| {
            strength::weibull_plot(&root, samples)
        });
    } else if samples.iter().any(|s| s.strength.is_some()) {
        skip(notes, BREAKAGE_FORCE, "no crushing test broke");
    }
    files
}

/// A tick label without spurious decimals: whole numbers as integers, else up to 3 decimals.
pub(crate) fn tick(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 * v.abs().max(1.0) {
        format!("{:.0}", v)
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// "x ± se" rounded to two significant digits of se (exponent form for values outside
/// [1e-4, 1e5) or without a finite positive se).
pub(crate) fn pm(x: f64, se: f64) -> String {
    let plain = |v: f64| v == 0.0 || (1e-4..1e5).contains(&v.abs());
    if x.is_finite() && se.is_finite() && se > 0.0 && plain(x) && plain(se) {
        let d = (1 - se.log10().floor() as i32).clamp(0, 8) as usize;
        format!("{x:.d$} ± {se:.d$}")
    } else {
        let f = |v: f64| {
            if v.is_finite() && plain(v) {
                format!("{v:.3}")
            } else {
                format!("{v:.2e}")
            }
        };
        format!("{} ± {}", f(x), f(se))
    }
}

/// `text` broken at spaces into lines no wider than `width` px in `style` on `area` (a word
/// wider than that keeps a line of its own).
pub(crate) fn wrap_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle,
    width: u32,
) -> Vec<String> {
    let fits = |line: &str| {
        area.estimate_text_size(line, style)
            .is_ok_and(|(w, _)| w <= width)
    };
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let longer = if line.is_empty() {
            word.to_string()
        } else {
            format!("{line} {word}")
        };
        if line.is_empty() || fits(&longer) {
            line = longer;
        } else {
            lines.push(std::mem::replace(&mut line, word.to_string()));
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// Size of a row of `n` panels of `panel` pixels each.
fn panels_size(n: usize, panel: (u32, u32)) -> (u32, u32) {
    (panel.0 * n.max(1) as u32, panel.1)
}

/// Paper colour of a sample by kind (crystalline blue, multiphase red, amorphous black), else
/// one of a palette by index.
pub(crate) fn sample_color(kind: &str, index: usize) -> RGBColor {
    match kind {
        "crystalline" => RGBColor(31, 90, 200),
        "multiphase" => RGBColor(210, 40, 40),
        "amorphous" => BLACK,
        _ => [
            RGBColor(0, 150, 80),
            RGBColor(200, 120, 0),
            RGBColor(140, 50, 170),
            RGBColor(0, 150, 170),
        ][index % 4],
    }
}

/// Marker half-size, px.
const MARKER_PX: i32 = 5;

/// Draws markers of the paper's shape by kind (crystalline squares, multiphase triangles, else
/// circles) with a legend entry.
pub(crate) fn draw_markers<'a, DB: DrawingBackend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    points: &[(f64, f64)],
    kind: &str,
    style: ShapeStyle,
    label: &str,
) -> DrawResult
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    let s = MARKER_PX;
    let pts = points.iter().copied();
    match kind {
        "crystalline" => {
            let square = move |c| EmptyElement::at(c) + Rectangle::new([(-s, -s), (s, s)], style);
            chart
                .draw_series(pts.map(square))
                .map_err(err)?
                .label(label)
                .legend(move |c| EmptyElement::at(c) + Rectangle::new([(-s, -s), (s, s)], style));
        }
        "multiphase" => {
            chart
                .draw_series(
                    pts.map(|c| EmptyElement::at(c) + TriangleMarker::new((0, 0), s + 1, style)),
                )
                .map_err(err)?
                .label(label)
                .legend(move |c| EmptyElement::at(c) + TriangleMarker::new((0, 0), s + 1, style));
        }
        _ => {
            chart
                .draw_series(pts.map(|c| EmptyElement::at(c) + Circle::new((0, 0), s, style)))
                .map_err(err)?
                .label(label)
                .legend(move |c| EmptyElement::at(c) + Circle::new((0, 0), s, style));
        }
    }
    Ok(())
}

/// A padded linear range over the finite values; `None` without any.
pub(crate) fn linear_range(values: impl IntoIterator<Item = f64>) -> Option<Range<f64>> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        0.1 * lo.abs().max(1.0)
    };
    Some(lo - pad..hi + pad)
}

/// A range of whole decades over the finite positive values; `None` without any.
pub(crate) fn log_range(values: impl IntoIterator<Item = f64>) -> Option<Range<f64>> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return None;
    }
    let (mut a, mut b) = (lo.log10().floor(), hi.log10().ceil());
    if b <= a {
        a -= 1.0;
        b += 1.0;
    }
    Some(10f64.powf(a)..10f64.powf(b))
}

/// Draws the legend of a chart in the upper right.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
) -> DrawResult
where
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, TICK_PX))
        .draw()
        .map_err(err)
}

/// Splits `root` into a row of `n` panels.
pub(crate) fn panel_row<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    n: usize,
) -> Vec<DrawingArea<DB, Shift>> {
    root.split_evenly((1, n.max(1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_survive_degenerate_values() {
        assert!(linear_range([f64::NAN]).is_none());
        let r = linear_range([2.0, 2.0]).unwrap();
        assert!(r.start < 2.0 && r.end > 2.0);
        assert!(log_range([0.0, -1.0, f64::NAN]).is_none());
        let r = log_range([0.5]).unwrap();
        assert!(r.start < 0.5 && r.end > 0.5);
        assert_eq!(tick(&40.0), "40");
        assert_eq!(tick(&0.30000000000000004), "0.3");
        assert_eq!(tick(&1.25), "1.25");
        assert_eq!(pm(0.99921, 0.00048), "0.99921 ± 0.00048");
        assert_eq!(pm(1.6, 0.1), "1.60 ± 0.10");
        assert_eq!(pm(1.2e10, 3.0), "1.20e10 ± 3.000");
        register_font();
        let mut buf = vec![0u8; 3 * 400 * 100];
        let area = BitMapBackend::with_buffer(&mut buf, (400, 100)).into_drawing_area();
        let style = TextStyle::from((FONT, TICK_PX).into_font());
        let text = "τ free: no fit, 5 non-empty bins at least three elements wide; the Åström \
                    fit with 5 parameters needs more";
        let lines = wrap_text(&area, text, &style, 300);
        assert!(lines.len() >= 2, "{lines:?}");
        assert_eq!(lines.join(" "), text);
        for l in &lines {
            assert!(area.estimate_text_size(l, &style).unwrap().0 <= 300, "{l}");
        }
        assert_eq!(wrap_text(&area, "short", &style, 300), ["short"]);
        let r = log_range([2e-4, 0.3]).unwrap();
        assert!((r.start - 1e-4).abs() < 1e-18 && (r.end - 1.0).abs() < 1e-15);
    }
}
