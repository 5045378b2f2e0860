//! The top of a crushing test's report: a headline, the summary as tables, and the figures of
//! `crush.csv` (the force-displacement curve and the energy budget with the platen's work).

use std::path::Path;

use super::figures::{self, Columns};
use super::format::{int, percent, sig};
use super::page::{Page, escape};
use super::run::{
    Summary, capitalize, figure_or_note, fragmentation_rows, grouped_table, row, sample_words,
    time_rows, timings_table, us,
};
use crate::Result;

/// Fills `page` with the headline, the tables and the loading figures of the test in `dir`.
pub(super) fn write(dir: &Path, s: &Summary<'_>, out: &Path, page: &mut Page) -> Result<()> {
    page.html(&format!("<p class=\"headline\">{}</p>", headline(s)));
    page.section("Summary");
    page.html("<div class=\"tables\">");
    page.html(&physics_table(s));
    page.html(&timings_table(s));
    page.html("</div>");

    page.section("Loading");
    let csv = dir.join("crush.csv");
    match csv.is_file().then(|| Columns::read(&csv)) {
        None => page.note("No crush.csv in this folder: no loading figures."),
        Some(Err(e)) => page.note(&format!("No loading figures: {e}")),
        Some(Ok(t)) if t.rows() == 0 => page.note("crush.csv has no rows: no loading figures."),
        Some(Ok(t)) => {
            let png = out.join(figures::FORCE_DISPLACEMENT);
            let caption = format!(
                "The normal forces on the upper (moving) and lower (fixed) platens and the bonds \
                 broken so far, against the upper platen's travel since it first touched the \
                 sample ({} rows of crush.csv). The two forces differ by the rate of change of \
                 the sample's momentum, which is small when the loading is slow beside the \
                 elastic wave's transit; the circle marks the peak, the breakage force.",
                int(t.rows() as u64)
            );
            let peak = s
                .float("displacement_at_peak_m")
                .zip(s.float("peak_force_n"));
            let drawn = figures::force_displacement(&t, peak, &png);
            figure_or_note(page, drawn, &png, &caption)?;
            let png = out.join(figures::ENERGY_BUDGET);
            let caption = format!(
                "Energy budget: the work the upper platen did, and where it went (kinetic and \
                 rotational energy, the elastic energy stored in bonds and contacts, the losses \
                 to damping and to broken bonds). The total, these terms less the work, stays at \
                 zero to within the energy balance error ({}).",
                s.float("energy_balance_error")
                    .map_or("n/a".into(), |e| sig(e, 2))
            );
            let drawn = figures::energy_budget(&t, &figures::CRUSH_ENERGY_TERMS, &png);
            figure_or_note(page, drawn, &png, &caption)?;
        }
    }
    Ok(())
}

/// Millimetres to `digits` significant figures, with the unit.
fn mm(d: f64, digits: usize) -> String {
    format!("{} mm", sig(d * 1e3, digits))
}

/// What happened, in a few sentences.
fn headline(s: &Summary<'_>) -> String {
    let or_na = |v: Option<String>| v.unwrap_or_else(|| "n/a".to_string());
    let sample = sample_words(&s.text("sample").unwrap_or_default());
    let counts = match (s.uint("n_particles"), s.uint("n_bonds")) {
        (Some(n), Some(b)) => format!(" ({} elements, {} bonds)", int(n), int(b)),
        _ => String::new(),
    };
    let speed = or_na(s.float("speed_m_s").map(|v| sig(v, 3)));
    let mut text = format!(
        "{}{counts} was compressed between two platens closing at {speed} m/s. ",
        capitalize(&sample)
    );
    let force = or_na(s.float("peak_force_n").map(|f| sig(f, 3)));
    let at = or_na(s.float("displacement_at_peak_m").map(|d| mm(d, 3)));
    let work = or_na(s.float("work_to_peak_j").map(|w| sig(w, 3)));
    text.push_str(&format!(
        "The force peaked at {force} N after {at} of platen travel and {work} J of work"
    ));
    text.push_str(&match s.float("loading_to_transit_ratio") {
        Some(r) => format!(
            ", a loading {} times as long as an elastic wave takes to cross the sample. ",
            sig(r, 2)
        ),
        None => ". ".to_string(),
    });
    let broken = match (s.uint("broken_bonds"), s.float("broken_fraction")) {
        (Some(0), _) => "no bond broke".to_string(),
        (Some(b), Some(f)) => format!("{} bonds broke ({} of its bonds)", int(b), percent(f, 3)),
        (Some(b), None) => format!("{} bonds broke", int(b)),
        _ => "n/a bonds broke".to_string(),
    };
    let fragments = or_na(s.uint("n_fragments").map(int));
    let m1 = or_na(s.float("largest_fragment_mass_fraction").map(|m| sig(m, 3)));
    text.push_str(&format!(
        "It ended in {fragments} fragments, the largest with m<sub>1st</sub>/M = {m1}, and \
         {broken}. "
    ));
    let travel = or_na(s.float("final_displacement_m").map(|d| mm(d, 3)));
    text.push_str(&match s.text("end_reason").as_deref() {
        Some("force_drop") => format!(
            "The test ended at {travel} of travel, once the force had fallen below {} of its \
             peak.",
            or_na(s.float("stop_force_fraction").map(|f| percent(f, 2)))
        ),
        Some("gave_way") => format!(
            "The sample gave way whole at {travel} of travel: the force fell below {} of its \
             peak with no bond broken since, so it tilted or slid between the platens, and the \
             peak is no breakage force.",
            or_na(s.float("stop_force_fraction").map(|f| percent(f, 2)))
        ),
        Some("max_displacement") => {
            format!("The test ended at its maximum travel, {travel}.")
        }
        other => format!(
            "The test ended at {travel} of travel ({}).",
            escape(other.unwrap_or("n/a"))
        ),
    });
    text
}

/// The physics: sample and loading, breakage, fragmentation, energy, times.
fn physics_table(s: &Summary<'_>) -> String {
    let w = s.float("work_total_j");
    let of_w = |v: f64| match w {
        Some(w) if w > 0.0 => format!("{} J ({} of W)", sig(v, 3), percent(v / w, 3)),
        _ => format!("{} J", sig(v, 3)),
    };
    let end_reason = s.text("end_reason").map(|r| match r.as_str() {
        "force_drop" => "force_drop: the force fell after the peak".to_string(),
        "max_displacement" => "max_displacement: the travel limit".to_string(),
        "gave_way" => "gave_way: the sample gave way whole, unbroken".to_string(),
        other => escape(other),
    });
    let num = |q: &str, key: &str, f: &dyn Fn(f64) -> String| row(q, s.float(key).map(f), key);
    let count = |q: &str, key: &str| row(q, s.uint(key).map(int), key);
    let joules = |j: f64| format!("{} J", sig(j, 3));
    let length = |d: f64| mm(d, 4);
    let groups = [
        (
            "Sample and loading",
            vec![
                row("Sample", s.text("sample").map(|t| escape(&t)), "sample"),
                count("Elements", "n_particles"),
                count("Bonds", "n_bonds"),
                num("Sample mass M", "mass_kg", &|m| {
                    format!("{} g", sig(m * 1e3, 3))
                }),
                num("Height between the platens", "height_m", &length),
                num("Platen speed V", "speed_m_s", &|v| {
                    format!("{} m/s", sig(v, 3))
                }),
                num("Maximum travel", "max_displacement_m", &length),
                num(
                    "Stop below this fraction of the peak",
                    "stop_force_fraction",
                    &|f| sig(f, 3),
                ),
                row(
                    "Orientation (about x, y, z)",
                    s.text("orientation_deg")
                        .map(|o| format!("{}°", escape(&o))),
                    "orientation_deg",
                ),
                row(
                    "Realization seed",
                    s.uint("seed").map(|v| v.to_string()),
                    "seed",
                ),
            ],
        ),
        (
            "Breakage",
            vec![
                num("Peak (breakage) force", "peak_force_n", &|f| {
                    format!("{} N", sig(f, 4))
                }),
                num("Travel at the peak", "displacement_at_peak_m", &length),
                num("Work to the peak", "work_to_peak_j", &joules),
                num("Work over the test W", "work_total_j", &joules),
                num("Travel at the end", "final_displacement_m", &length),
                num("Elastic wave transit 2R / c", "transit_time_s", &|t| {
                    us(t, 3)
                }),
                num(
                    "Loading time over the transit",
                    "loading_to_transit_ratio",
                    &|r| sig(r, 3),
                ),
            ],
        ),
        ("Fragmentation", fragmentation_rows(s)),
        (
            "Energy",
            vec![
                num("Lost to broken bonds", "fracture_loss_j", &of_w),
                num("Lost to damping and friction", "damping_loss_j", &of_w),
                num(
                    "Energy balance error |E(end) − E(0)| / (E(0) + W)",
                    "energy_balance_error",
                    &|e| sig(e, 2),
                ),
            ],
        ),
        ("Time", time_rows(s, end_reason)),
    ];
    grouped_table("Physics", &groups)
}
