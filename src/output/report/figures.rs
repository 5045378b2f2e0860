//! The run report's figures, drawn with plotters from the run's own files: the energy budget
//! and the plate force with the broken bonds over time (`thermo.csv`), the force-displacement
//! curve of a crushing test (`crush.csv`), and the fragment mass distribution F(m) of the run
//! (`fragments.csv`, on the campaign analysis' logarithmic bins).

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::analysis::distribution::{MassDistribution, mass_histogram};
use crate::analysis::figures::{LABEL_PX, TICK_PX, log_range};
use crate::output::render::plot_err;
use crate::plot::{FONT, register_font};
use crate::{Error, Result};

/// File names of the figures in the report's folder.
pub const ENERGY_BUDGET: &str = "energy_budget.png";
/// Plate force and broken bonds over time.
pub const FORCE_AND_BREAKS: &str = "plate_force_broken_bonds.png";
/// F(m) of the run.
pub const FRAGMENT_MASSES: &str = "fragment_masses.png";
/// Platen forces and broken bonds against the platen's travel (a crushing test).
pub const FORCE_DISPLACEMENT: &str = "force_displacement.png";

/// Figure size, px: as wide as the report's column shows it, so text keeps its size.
const SIZE: (u32, u32) = (1000, 480);
/// Width of the legend column to the right of a chart, px.
const LEGEND_PX: u32 = 190;
/// Caption size, px.
const CAPTION_PX: u32 = 20;

/// A CSV file of numbers (`thermo.csv`, `fragments.csv`), by column name.
#[derive(Debug, Clone, Default)]
pub struct Columns {
    columns: HashMap<String, Vec<f64>>,
    rows: usize,
}

impl Columns {
    /// Reads `path`; a value that is not a number is an error naming its row and column.
    pub fn read(path: &Path) -> Result<Self> {
        let io = |e: csv::Error| Error::io(path, std::io::Error::other(e));
        let mut r = csv::Reader::from_path(path).map_err(io)?;
        let header: Vec<String> = r.headers().map_err(io)?.iter().map(String::from).collect();
        let mut columns: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
        let mut rows = 0;
        for (k, rec) in r.records().enumerate() {
            let rec = rec.map_err(io)?;
            for ((name, col), v) in header.iter().zip(&mut columns).zip(&rec) {
                col.push(v.trim().parse().map_err(|_| {
                    Error::InvalidInput(format!(
                        "{}: row {}, column {name}: '{v}' is not a number",
                        path.display(),
                        k + 1
                    ))
                })?);
            }
            rows += 1;
        }
        Ok(Self {
            columns: header.into_iter().zip(columns).collect(),
            rows,
        })
    }

    /// Rows read.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The column `name`, or an error naming it.
    pub fn column(&self, name: &str) -> std::result::Result<&[f64], String> {
        self.columns
            .get(name)
            .map(|v| v.as_slice())
            .ok_or_else(|| format!("no column {name}"))
    }

    /// Time in microseconds.
    fn time_us(&self) -> std::result::Result<Vec<f64>, String> {
        Ok(self.column("time_s")?.iter().map(|t| t * 1e6).collect())
    }

    /// The most common spacing of `time_s` (its rows' interval), s; `None` below two rows.
    pub fn interval_s(&self) -> Option<f64> {
        let t = self.column("time_s").ok()?;
        let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        d.sort_by(f64::total_cmp);
        d.get(d.len() / 2).copied()
    }
}

/// A term of an energy budget: column, legend label, colour.
pub type EnergyTerm = (&'static str, &'static str, RGBColor);

/// The terms of an impact's energy budget.
pub const ENERGY_TERMS: [EnergyTerm; 7] = [
    ("kinetic_j", "kinetic", RGBColor(31, 90, 200)),
    ("rotational_j", "rotational", RGBColor(230, 140, 20)),
    ("bond_energy_j", "bond (stored)", RGBColor(20, 150, 70)),
    (
        "contact_energy_j",
        "contact (stored)",
        RGBColor(150, 60, 180),
    ),
    ("damping_loss_j", "damping loss", RGBColor(140, 90, 40)),
    ("fracture_loss_j", "fracture loss", RGBColor(210, 40, 40)),
    ("energy_total_j", "total", BLACK),
];

/// The terms of a crushing test's energy budget: an impact's, and the work the upper platen
/// did, which the total has taken away.
pub const CRUSH_ENERGY_TERMS: [EnergyTerm; 8] = [
    ENERGY_TERMS[0],
    ENERGY_TERMS[1],
    ENERGY_TERMS[2],
    ENERGY_TERMS[3],
    ENERGY_TERMS[4],
    ENERGY_TERMS[5],
    ("platen_work_j", "platen work", RGBColor(0, 160, 170)),
    ENERGY_TERMS[6],
];

/// A padded range from 0 (or the lowest value, if negative) to the highest value.
fn from_zero(values: impl IntoIterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let span = if hi > lo { hi - lo } else { 1.0 };
    lo - 0.02 * span * f64::from(u8::from(lo < 0.0))..hi + 0.06 * span
}

/// A padded range over the time axis.
fn time_range(t: &[f64]) -> Range<f64> {
    let hi = t
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    0.0..if hi > 0.0 { hi * 1.02 } else { 1.0 }
}

/// Tick labels for an axis spanning `range`: as many decimals as a tenth of the span needs.
fn ticks(range: &Range<f64>) -> impl Fn(&f64) -> String + use<> {
    let step = (range.end - range.start).abs() / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 12.0) as usize
    } else {
        0
    };
    move |v: &f64| {
        let v = if v.abs() < step * 1e-6 { 0.0 } else { *v };
        format!("{v:.decimals$}")
    }
}

/// Draws the axes, their labels and a light grid.
fn mesh<DB: DrawingBackend, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
    x_ticks: &dyn Fn(&f64) -> String,
    y_ticks: &dyn Fn(&f64) -> String,
) -> std::result::Result<(), String>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .bold_line_style(RGBColor(205, 205, 205))
        .light_line_style(RGBColor(243, 243, 243))
        .x_label_formatter(x_ticks)
        .y_label_formatter(y_ticks)
        .draw()
        .map_err(|e| e.to_string())
}

type TimeChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart against time (μs), or the platen's travel, on `area`: `x` and `y` ranges, axis
/// descriptions (an empty `x` one leaves that axis unlabelled), the y tick labels; caption and
/// axes drawn.
fn time_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    (x, y): (Range<f64>, Range<f64>),
    (x_desc, y_desc): (&str, &str),
    y_ticks: &dyn Fn(&f64) -> String,
) -> std::result::Result<TimeChart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, CAPTION_PX))
        .margin(12)
        .margin_right(40)
        .x_label_area_size(if x_desc.is_empty() { 30 } else { 50 })
        .y_label_area_size(90)
        .build_cartesian_2d(x.clone(), y)
        .map_err(|e| e.to_string())?;
    mesh(&mut chart, x_desc, y_desc, &ticks(&x), y_ticks)?;
    Ok(chart)
}

/// Draws a legend of lines in the column `area`, top down.
fn side_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(&str, RGBColor)],
) -> std::result::Result<(), String> {
    let style = (FONT, TICK_PX + 1).into_font().color(&BLACK);
    for (k, (label, color)) in entries.iter().enumerate() {
        let y = 60 + 28 * k as i32;
        // The total is dashed in the chart: two dashes here.
        let dashes: &[(i32, i32)] = if *label == "total" {
            &[(8, 20), (28, 42)]
        } else {
            &[(8, 42)]
        };
        for &(a, b) in dashes {
            area.draw(&PathElement::new([(a, y), (b, y)], color.stroke_width(3)))
                .map_err(|e| e.to_string())?;
        }
        area.draw_text(label, &style, (50, y - 9))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Draws a figure into the PNG `path` with `draw`.
fn png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> std::result::Result<(), String>,
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    draw(&root).map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))
}

/// Terms whose peak stays below this fraction of the total's get a panel of their own.
const SMALL_TERM: f64 = 0.15;

/// The energy budget over time: every term of `energy_total_j` and the total (top), and the
/// terms too small to read there on their own scale (bottom).
pub fn energy_budget(t: &Columns, energy_terms: &[EnergyTerm], path: &Path) -> Result<()> {
    let size = (SIZE.0, 720);
    png(path, size, |root| {
        let time = t.time_us()?;
        let mut terms = Vec::new();
        for &(col, label, color) in energy_terms {
            terms.push((t.column(col)?, label, color));
        }
        let peak = |v: &[f64]| {
            v.iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max)
        };
        let total = terms.iter().map(|(v, _, _)| peak(v)).fold(0.0, f64::max);
        let small: Vec<_> = terms
            .iter()
            .filter(|(v, _, _)| peak(v) < SMALL_TERM * total)
            .collect();
        let (left, right) = root.split_horizontally(size.0 - LEGEND_PX);
        let (top, bottom) = if small.is_empty() {
            (left.clone(), None)
        } else {
            let (a, b) = left.split_vertically(size.1 * 11 / 20);
            (a, Some(b))
        };
        let x = time_range(&time);
        let draw = |area: &DrawingArea<BitMapBackend<'_>, Shift>,
                    caption: &str,
                    shown: &[&(&[f64], &str, RGBColor)],
                    x_desc: &str|
         -> std::result::Result<(), String> {
            let y = from_zero(shown.iter().flat_map(|(v, _, _)| v.iter().copied()));
            let axes = (x_desc, "Energy (J)");
            let mut chart = time_chart(area, caption, (x.clone(), y.clone()), axes, &ticks(&y))?;
            for (values, label, color) in shown {
                let pts = time.iter().copied().zip(values.iter().copied());
                if *label == "total" {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 8, 5, color.stroke_width(2)))
                        .map_err(|e| e.to_string())?;
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                        .map_err(|e| e.to_string())?;
                }
            }
            Ok(())
        };
        let all: Vec<_> = terms.iter().collect();
        let x_desc = "Time t (μs)";
        match &bottom {
            Some(b) => {
                draw(&top, "Energy budget", &all, "")?;
                let caption = format!(
                    "Terms below {:.0}% of the total, enlarged",
                    100.0 * SMALL_TERM
                );
                draw(b, &caption, &small, x_desc)?;
            }
            None => draw(&top, "Energy budget", &all, x_desc)?,
        }
        let entries: Vec<(&str, RGBColor)> = terms.iter().map(|(_, l, c)| (*l, *c)).collect();
        side_legend(&right, &entries)
    })
}

/// The plate force (top) and the broken bonds (bottom) over time; with `n_bonds`, the last
/// count is marked with its share of the bonds.
pub fn force_and_breaks(t: &Columns, n_bonds: Option<u64>, path: &Path) -> Result<()> {
    let size = (SIZE.0, 680);
    png(path, size, |root| {
        let time = t.time_us()?;
        let force = t.column("plate_force_n")?;
        let broken = t.column("broken_bonds")?;
        let x = time_range(&time);
        let (top, bottom) = root.split_vertically(size.1 / 2);
        let blue = RGBColor(31, 90, 200);
        let red = RGBColor(210, 40, 40);
        let y = from_zero(force.iter().copied());
        let pulse = pulse_window(&time, force).unwrap_or(x.clone());
        let caption = if pulse.end < x.end {
            "Plate force pulse"
        } else {
            "Plate force"
        };
        let axes = ("Time t (μs)", "Plate force (N)");
        let mut chart = time_chart(&top, caption, (pulse, y.clone()), axes, &ticks(&y))?;
        chart
            .draw_series(LineSeries::new(
                time.iter().copied().zip(force.iter().copied()),
                blue.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;

        let y = from_zero(broken.iter().copied());
        let axes = ("Time t (μs)", "Broken bonds");
        let whole = |v: &f64| format!("{v:.0}");
        let mut chart = time_chart(
            &bottom,
            "Broken bonds",
            (x.clone(), y.clone()),
            axes,
            &whole,
        )?;
        chart
            .draw_series(LineSeries::new(
                time.iter().copied().zip(broken.iter().copied()),
                red.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        if let Some(&last) = broken.last() {
            let share = n_bonds.filter(|&n| n > 0).map_or(String::new(), |n| {
                format!(", {:.1}% of the bonds", 100.0 * last / n as f64)
            });
            // Top left, where a count that only grows leaves room.
            let at = (
                x.start + 0.02 * (x.end - x.start),
                y.end - 0.04 * (y.end - y.start),
            );
            let style = (FONT, TICK_PX + 1).into_font().color(&BLACK);
            chart
                .draw_series([Text::new(format!("{last:.0} broken{share}"), at, style)])
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

/// A crushing test: the forces on both platens (top) and the broken bonds (bottom) against the
/// upper platen's travel, the peak force marked: `peak` (travel m, force N) as the test took it
/// at every step, or else the largest force of the rows.
pub fn force_displacement(t: &Columns, peak: Option<(f64, f64)>, path: &Path) -> Result<()> {
    let size = (SIZE.0, 680);
    png(path, size, |root| {
        let travel: Vec<f64> = t
            .column("displacement_m")?
            .iter()
            .map(|d| d * 1e3)
            .collect();
        let top_force = t.column("force_top_n")?;
        let bottom_force = t.column("force_bottom_n")?;
        let broken = t.column("broken_bonds")?;
        let (charts, legend) = root.split_horizontally(size.0 - LEGEND_PX);
        let (upper, lower) = charts.split_vertically(size.1 / 2);
        let x = time_range(&travel);
        let blue = RGBColor(31, 90, 200);
        let orange = RGBColor(230, 140, 20);
        let red = RGBColor(210, 40, 40);
        let y = from_zero(top_force.iter().chain(bottom_force).copied());
        let axes = ("Platen travel (mm)", "Platen force (N)");
        let caption = "Force-displacement";
        let mut chart = time_chart(&upper, caption, (x.clone(), y.clone()), axes, &ticks(&y))?;
        for (force, color) in [(bottom_force, orange), (top_force, blue)] {
            chart
                .draw_series(LineSeries::new(
                    travel.iter().copied().zip(force.iter().copied()),
                    color.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
        }
        let peak = peak.map(|(d, f)| (d * 1e3, f)).or_else(|| {
            travel
                .iter()
                .zip(top_force)
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(d, f)| (*d, *f))
        });
        if let Some((d, f)) = peak.filter(|p| p.1 > 0.0) {
            chart
                .draw_series([Circle::new((d, f), 5, BLACK.stroke_width(2))])
                .map_err(|e| e.to_string())?;
            // Top left, where a curve that rises from zero leaves room.
            let style = (FONT, TICK_PX + 1).into_font().color(&BLACK);
            let label = format!("peak (circle) {} N at {} mm", sig_text(f), sig_text(d));
            let at = (
                x.start + 0.02 * (x.end - x.start),
                y.end - 0.04 * (y.end - y.start),
            );
            chart
                .draw_series([Text::new(label, at, style)])
                .map_err(|e| e.to_string())?;
        }
        // At least ten bonds of range, so that whole-number ticks stay distinct.
        let y = from_zero(broken.iter().copied().chain([10.0]));
        let whole = |v: &f64| format!("{v:.0}");
        let axes = (axes.0, "Broken bonds");
        let mut chart = time_chart(&lower, "Broken bonds", (x.clone(), y), axes, &whole)?;
        chart
            .draw_series(LineSeries::new(
                travel.iter().copied().zip(broken.iter().copied()),
                red.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        side_legend(
            &legend,
            &[
                ("upper platen", blue),
                ("lower platen", orange),
                ("broken bonds", red),
            ],
        )
    })
}

/// A number to three significant figures as plain text, in e-notation outside [1e-3, 1e5).
fn sig_text(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e5).contains(&v.abs()) {
        format!("{v:.2e}")
    } else {
        super::format::sig(v, 3)
    }
}

/// Force below this fraction of its peak counts as the end of the pulse.
const PULSE_END: f64 = 0.02;

/// The time window of the force pulse, [0, 1.25 x the last time the force exceeds
/// [`PULSE_END`] of its peak], when that is under 60% of the run; `None` otherwise.
fn pulse_window(time: &[f64], force: &[f64]) -> Option<Range<f64>> {
    let peak = force
        .iter()
        .copied()
        .filter(|f| f.is_finite())
        .fold(0.0, f64::max);
    let last = time
        .iter()
        .zip(force)
        .rfind(|(_, f)| **f > PULSE_END * peak)
        .map(|(t, _)| *t)?;
    let end = time.last().copied()?;
    (peak > 0.0 && last > 0.0 && 1.25 * last < 0.6 * end).then_some(0.0..1.25 * last)
}

/// F(m) of one run's fragment masses (m / M) on the analysis' bins; `None` without fragments.
pub fn run_mass_distribution(masses: &[f64], energy_j: f64) -> Option<MassDistribution> {
    let single = masses
        .iter()
        .copied()
        .filter(|m| m.is_finite() && *m > 0.0)
        .min_by(f64::total_cmp)?;
    mass_histogram(masses.iter().copied(), 1, energy_j, single)
}

/// F(m) as a log-log histogram: one bar per non-empty bin, and the single-element mass marked.
pub fn fragment_masses(d: &MassDistribution, path: &Path) -> Result<()> {
    png(path, SIZE, |root| {
        let bins: Vec<_> = d.bins.iter().filter(|b| b.count > 0 && b.f > 0.0).collect();
        let x = log_range(d.bins.iter().flat_map(|b| [b.lo, b.hi])).ok_or("no masses")?;
        let y = log_range(bins.iter().map(|b| b.f)).ok_or("no fragments")?;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("Fragment mass distribution ({} fragments)", d.fragments),
                (FONT, CAPTION_PX),
            )
            .margin(12)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(x.clone().log_scale(), y.clone().log_scale())
            .map_err(|e| e.to_string())?;
        let decade = |v: &f64| format!("{v:.0e}");
        mesh(
            &mut chart,
            "Fragment mass m / M",
            "F(m), fragments per unit m / M",
            &decade,
            &decade,
        )?;
        let fill = RGBColor(31, 90, 200);
        chart
            .draw_series(
                bins.iter().map(|b| {
                    Rectangle::new([(b.lo, y.start), (b.hi, b.f)], fill.mix(0.55).filled())
                }),
            )
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                bins.iter()
                    .map(|b| Rectangle::new([(b.lo, y.start), (b.hi, b.f)], fill.stroke_width(1))),
            )
            .map_err(|e| e.to_string())?;
        let m1 = d.single_element_mass;
        chart
            .draw_series(DashedLineSeries::new(
                [(m1, y.start), (m1, y.end)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
        let style = (FONT, TICK_PX).into_font().color(&BLACK);
        chart
            .draw_series([Text::new(" one element", (m1, y.end / 2.5), style)])
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}
