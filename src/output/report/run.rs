//! The report of one run folder: a headline sentence, the summary as two tables (the physics,
//! then the run's steps and timings), the figures of `thermo.csv` and `fragments.csv` (drawn
//! into `DIR/report/`), the pictures of `shatter render`, and the CSV files and parameters
//! collapsed.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;

use super::figures::{self, Columns};
use super::format::{int, percent, sig, trimmed};
use super::page::{Page, escape};
use super::{FIGURES_DIR, list};
use crate::output::run_files::read_summary;
use crate::{Error, Result};

/// Fills `page` with the report of the run folder `dir`: an impact's, or a crushing test's
/// ([`super::crush`]).
pub(super) fn write(dir: &Path, page: &mut Page) -> Result<()> {
    let json = read_summary(dir)?;
    let s = Summary {
        json: &json,
        used: Default::default(),
    };
    let out = dir.join(FIGURES_DIR);
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    if s.text("test").as_deref() == Some("crush") {
        super::crush::write(dir, &s, &out, page)?;
    } else {
        impact(dir, &s, &out, page)?;
    }
    fragments_and_files(dir, &s, &out, page)
}

/// An impact's headline, tables and figures over time.
fn impact(dir: &Path, s: &Summary<'_>, out: &Path, page: &mut Page) -> Result<()> {
    let quiet = quiet_time(dir);
    page.html(&format!("<p class=\"headline\">{}</p>", headline(s, quiet)));
    page.section("Summary");
    page.html("<div class=\"tables\">");
    page.html(&physics_table(s, quiet));
    page.html(&timings_table(s));
    page.html("</div>");

    page.section("Over time");
    let thermo = dir.join("thermo.csv");
    match thermo.is_file().then(|| Columns::read(&thermo)) {
        None => page.note("No thermo.csv in this folder: no figures over time."),
        Some(Err(e)) => page.note(&format!("No figures over time: {e}")),
        Some(Ok(t)) if t.rows() == 0 => page.note("thermo.csv has no rows: no figures over time."),
        Some(Ok(t)) => {
            let png = out.join(figures::ENERGY_BUDGET);
            let caption = format!(
                "Energy budget ({} rows of thermo.csv): kinetic and rotational energy, the elastic \
                 energy stored in bonds and contacts, and the energy lost to damping and to \
                 broken bonds. Their sum, the total, stays at its initial value to within the \
                 energy balance error ({}).",
                int(t.rows() as u64),
                s.float("energy_balance_error")
                    .map_or("n/a".into(), |e| sig(e, 2))
            );
            let drawn = figures::energy_budget(&t, &figures::ENERGY_TERMS, &png);
            figure_or_note(page, drawn, &png, &caption)?;
            let png = out.join(figures::FORCE_AND_BREAKS);
            let every = t
                .interval_s()
                .map_or(String::new(), |dt| format!(", one every {}", us(dt, 3)));
            let caption = format!(
                "The force of the sample on the plate and the bonds broken so far, as thermo.csv \
                 samples them (its rows{every}; <code>--thermo-every</code> samples finer). The \
                 force panel spans the pulse when it is short beside the run."
            );
            let drawn = figures::force_and_breaks(&t, s.uint("n_bonds"), &png);
            figure_or_note(page, drawn, &png, &caption)?;
        }
    }
    Ok(())
}

/// The sections every run report ends with: its fragment masses, the pictures of `render`,
/// and the data files collapsed.
fn fragments_and_files(dir: &Path, s: &Summary<'_>, out: &Path, page: &mut Page) -> Result<()> {
    page.section("Fragment masses");
    let fragments = dir.join("fragments.csv");
    let masses = fragments.is_file().then(|| {
        Columns::read(&fragments).and_then(|c| {
            c.column("mass_fraction")
                .map(|m| m.to_vec())
                .map_err(|e| Error::InvalidInput(format!("{}: {e}", fragments.display())))
        })
    });
    match masses {
        None => page.note("No fragments.csv in this folder: no mass distribution."),
        Some(Err(e)) => page.note(&format!("No mass distribution: {e}")),
        Some(Ok(m)) => {
            match figures::run_mass_distribution(&m, s.float("energy_j").unwrap_or(f64::NAN)) {
                None => page.note("fragments.csv lists no fragment mass: no mass distribution."),
                Some(d) => {
                    let png = out.join(figures::FRAGMENT_MASSES);
                    let caption = format!(
                        "F(m) of this run's {} fragments (fragments.csv, the largest included): the \
                     count in each logarithmic bin ({} per decade) over the bin's width in m / M, \
                     as the campaign analysis bins it. The dashed line is the mass of one element; \
                     bins narrower than a few elements show the discreteness of cluster sizes.",
                        int(d.fragments as u64),
                        d.bins_per_decade
                    );
                    figure_or_note(page, figures::fragment_masses(&d, &png), &png, &caption)?;
                }
            }
        }
    }

    page.section("Pictures");
    let mut pngs = list(&dir.join("render"), "png", false);
    // A crushing test's force-displacement curve has its own section.
    pngs.extend(
        list(dir, "png", false)
            .into_iter()
            .filter(|p| !p.ends_with(figures::FORCE_DISPLACEMENT)),
    );
    // The paper's order (Figs. 1, 2, 4), then any others by name.
    pngs.sort_by_key(|p| {
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
        let rank = PICTURES
            .iter()
            .position(|(f, _)| Some(*f) == name.as_deref())
            .unwrap_or(PICTURES.len());
        (rank, p.clone())
    });
    if pngs.is_empty() {
        page.html(&format!(
            "<p>No pictures: run <code>shatter render {}</code> first.</p>",
            escape(&dir.display().to_string())
        ));
    }
    for p in &pngs {
        page.figure(p, &picture_caption(p, dir))?;
    }

    page.section("Data files");
    for file in [
        "fragments.csv",
        "broken_bonds.csv",
        "thermo.csv",
        "crush.csv",
    ] {
        let p = dir.join(file);
        if p.is_file() {
            page.csv_collapsed(&p, file)?;
        }
    }
    Ok(())
}

/// The figure `png` with its caption once drawn, or a note of why it was not.
pub(super) fn figure_or_note(
    page: &mut Page,
    drawn: Result<()>,
    png: &Path,
    caption: &str,
) -> Result<()> {
    match drawn {
        Ok(()) => page.figure(png, caption),
        Err(e) => {
            page.note(&format!("A figure was not drawn: {e}"));
            Ok(())
        }
    }
}

/// `summary.json`, read by key; remembers the keys shown so that the rest can be listed.
pub(super) struct Summary<'a> {
    pub(super) json: &'a Value,
    pub(super) used: std::cell::RefCell<BTreeSet<String>>,
}

impl Summary<'_> {
    pub(super) fn get(&self, key: &str) -> Option<&Value> {
        self.used.borrow_mut().insert(key.to_string());
        self.json.get(key).filter(|v| !v.is_null())
    }

    pub(super) fn float(&self, key: &str) -> Option<f64> {
        self.get(key).and_then(Value::as_f64)
    }

    pub(super) fn uint(&self, key: &str) -> Option<u64> {
        self.get(key).and_then(Value::as_u64)
    }

    pub(super) fn text(&self, key: &str) -> Option<String> {
        self.get(key).and_then(Value::as_str).map(String::from)
    }
}

/// `run.quiet_time_s` of the folder's `params.toml`, if it can be read.
fn quiet_time(dir: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(dir.join("params.toml")).ok()?;
    let v: toml::Table = toml::from_str(&text).ok()?;
    v.get("run")?.get("quiet_time_s")?.as_float()
}

/// Microseconds to `digits` significant figures (trailing zeros dropped), with the unit.
pub(super) fn us(t: f64, digits: usize) -> String {
    format!("{} μs", trimmed(t * 1e6, digits))
}

/// The sample in words: "a crystalline sample of radius 3 mm", or the folder it came from.
pub(super) fn sample_words(source: &str) -> String {
    let mut words = source.split_whitespace();
    let kind = words.next().unwrap_or("");
    if !["crystalline", "amorphous", "multiphase"].contains(&kind) {
        return format!("the sample of <code>{}</code>", escape(source));
    }
    let mut out = format!("a {kind} sample");
    for w in words {
        match w.split_once('=') {
            Some(("radius_mm", r)) => out.push_str(&format!(" of radius {} mm", escape(r))),
            Some(("sample_seed", s)) => out.push_str(&format!(" (sample seed {})", escape(s))),
            Some(("lattice_rotation", r)) if r != "0,0,0" => {
                out.push_str(&format!(" (lattice turned {}°)", escape(r)))
            }
            _ => {}
        }
    }
    out
}

/// What happened, in two sentences.
fn headline(s: &Summary<'_>, quiet: Option<f64>) -> String {
    let or_na = |v: Option<String>| v.unwrap_or_else(|| "n/a".to_string());
    let sample = sample_words(&s.text("sample").unwrap_or_default());
    let counts = match (s.uint("n_particles"), s.uint("n_bonds")) {
        (Some(n), Some(b)) => format!(" ({} elements, {} bonds)", int(n), int(b)),
        _ => String::new(),
    };
    let turned = s
        .text("orientation_deg")
        .filter(|o| o != "0,0,0")
        .map(|o| format!(", turned {}°,", escape(&o)))
        .unwrap_or_default();
    let speed = or_na(s.float("velocity_m_s").map(|v| sig(v, 3)));
    let energy = or_na(s.float("energy_j").map(|k| sig(k, 3)));
    let mut text = format!(
        "{}{counts}{turned} hit the plate at {speed} m/s, with K = {energy} J. ",
        capitalize(&sample)
    );
    let broken = match (s.uint("broken_bonds"), s.float("broken_fraction")) {
        (Some(0), _) => "no bond broke".to_string(),
        (Some(b), Some(f)) => format!("{} bonds broke ({} of its bonds)", int(b), percent(f, 3)),
        (Some(b), None) => format!("{} bonds broke", int(b)),
        _ => "n/a bonds broke".to_string(),
    };
    let fragments = or_na(s.uint("n_fragments").map(int));
    let m1 = or_na(s.float("largest_fragment_mass_fraction").map(|m| sig(m, 3)));
    text.push_str(&format!(
        "It broke into {fragments} fragments, the largest with m<sub>1st</sub>/M = {m1}, and \
         {broken}. "
    ));
    let end = s.float("simulated_time_s").map(|t| us(t, 4));
    let last = s.float("last_break_s");
    text.push_str(&match (s.text("end_reason").as_deref(), end) {
        (Some("quiet"), Some(end)) => format!(
            "The run ended quiet at t = {end}: no bond broke in its last {}.",
            quiet.map_or("quiet time".to_string(), |q| us(q, 2))
        ),
        (Some("max_time"), Some(end)) => {
            let t_end = s.float("simulated_time_s").unwrap_or(f64::NAN);
            // Still breaking: the last break lies within the quiet time of the end.
            let recent = |l: f64| quiet.is_some_and(|q| t_end - l < q);
            format!(
                "The run stopped at its time limit, t = {end}{}.",
                match last {
                    Some(l) if recent(l) => format!(
                        ", while bonds were still breaking (the last at {})",
                        us(l, 4)
                    ),
                    Some(l) => format!("; the last bond broke at {}", us(l, 4)),
                    None => String::new(),
                }
            )
        }
        (reason, end) => format!(
            "The run ended at t = {} ({}).",
            or_na(end),
            escape(reason.unwrap_or("n/a"))
        ),
    });
    text
}

pub(super) fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// A table of groups of (quantity, value, summary.json key) rows.
pub(super) fn grouped_table(caption: &str, groups: &[(&str, Vec<[String; 3]>)]) -> String {
    let mut h = format!(
        "<table><caption>{}</caption>\n<tr><th>Quantity</th><th>Value</th>\
         <th>summary.json</th></tr>\n",
        escape(caption)
    );
    for (name, rows) in groups {
        h.push_str(&format!(
            "<tr class=\"group\"><th colspan=\"3\">{}</th></tr>\n",
            escape(name)
        ));
        for [q, v, k] in rows {
            h.push_str(&format!(
                "<tr><td>{q}</td><td class=\"num\">{v}</td><td class=\"key\">{}</td></tr>\n",
                escape(k)
            ));
        }
    }
    h.push_str("</table>");
    h
}

pub(super) fn row(q: &str, v: Option<String>, key: &str) -> [String; 3] {
    [
        q.to_string(),
        v.unwrap_or_else(|| "n/a".into()),
        key.to_string(),
    ]
}

/// The physics: sample and impact, fragmentation, energy, times.
fn physics_table(s: &Summary<'_>, quiet: Option<f64>) -> String {
    let k = s.float("energy_j");
    let of_k = |v: f64| match k {
        Some(k) if k > 0.0 => format!("{} J ({} of K)", sig(v, 3), percent(v / k, 3)),
        _ => format!("{} J", sig(v, 3)),
    };
    let end_reason = s.text("end_reason").map(|r| match r.as_str() {
        "quiet" => format!(
            "quiet: no break in the last {}",
            quiet.map_or("quiet time".into(), |q| us(q, 2))
        ),
        "max_time" => "max_time: the time limit".to_string(),
        other => escape(other),
    });
    // A row of the float or the count under `key`, named by it.
    let num = |q: &str, key: &str, f: &dyn Fn(f64) -> String| row(q, s.float(key).map(f), key);
    let count = |q: &str, key: &str| row(q, s.uint(key).map(int), key);
    let groups = [
        (
            "Sample and impact",
            vec![
                row("Sample", s.text("sample").map(|t| escape(&t)), "sample"),
                count("Elements", "n_particles"),
                count("Bonds", "n_bonds"),
                num("Sample mass M", "mass_kg", &|m| {
                    format!("{} g", sig(m * 1e3, 3))
                }),
                num("Collision energy K", "energy_j", &|k| {
                    format!("{} J", sig(k, 3))
                }),
                num("Impact speed v", "velocity_m_s", &|v| {
                    format!("{} m/s", sig(v, 3))
                }),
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
        ("Fragmentation", fragmentation_rows(s)),
        (
            "Energy",
            vec![
                num("Lost to broken bonds", "fracture_loss_j", &of_k),
                num("Lost to damping and friction", "damping_loss_j", &of_k),
                num(
                    "Energy balance error |E(end) − E(0)| / E(0)",
                    "energy_balance_error",
                    &|e| sig(e, 2),
                ),
            ],
        ),
        ("Time", time_rows(s, end_reason)),
    ];
    grouped_table("Physics", &groups)
}

/// The fragments a run left: m_1st / M, m21, their count and the bonds broken.
pub(super) fn fragmentation_rows(s: &Summary<'_>) -> Vec<[String; 3]> {
    let num = |q: &str, key: &str| row(q, s.float(key).map(|m| sig(m, 3)), key);
    vec![
        num(
            "Largest fragment m<sub>1st</sub>/M",
            "largest_fragment_mass_fraction",
        ),
        num(
            "m<sub>21</sub> (m<sub>2</sub>/m<sub>1</sub> of the others)",
            "m21",
        ),
        row("Fragments", s.uint("n_fragments").map(int), "n_fragments"),
        row(
            "Broken bonds",
            s.uint("broken_bonds")
                .map(|b| match s.float("broken_fraction") {
                    Some(f) => format!("{} ({})", int(b), percent(f, 3)),
                    None => int(b),
                }),
            "broken_bonds, broken_fraction",
        ),
    ]
}

/// When things happened: first contact, last break, the simulated time and why it ended.
pub(super) fn time_rows(s: &Summary<'_>, end_reason: Option<String>) -> Vec<[String; 3]> {
    let num = |q: &str, key: &str, digits| row(q, s.float(key).map(|t| us(t, digits)), key);
    vec![
        num("First contact", "first_contact_s", 3),
        num("Last break", "last_break_s", 4),
        num("Simulated time", "simulated_time_s", 4),
        row("End", end_reason, "end_reason"),
    ]
}

/// The run: steps, wall time and the stage timings, then any other key of the summary.
pub(super) fn timings_table(s: &Summary<'_>) -> String {
    let wall = s.float("wall_time_s");
    let steps = s.uint("steps");
    let mut rows = vec![
        row(
            "Time step",
            s.float("time_step_s")
                .map(|d| format!("{} ns", sig(d * 1e9, 3))),
            "time_step_s",
        ),
        row("Steps", steps.map(int), "steps"),
        row(
            "Wall time",
            wall.map(|w| match steps {
                Some(n) if n > 0 => format!("{} s ({} per step)", sig(w, 3), us(w / n as f64, 3)),
                _ => format!("{} s", sig(w, 3)),
            }),
            "wall_time_s",
        ),
    ];
    let mut stages: Vec<(String, f64)> = Vec::new();
    let mut counts: Vec<(String, u64)> = Vec::new();
    if let Some(Value::Object(m)) = s.get("stage_wall_s") {
        for (name, v) in m {
            match (v.as_u64(), v.as_f64()) {
                // Whole numbers that are not times: the rebuild count.
                (Some(n), _) if name == "rebuilds" => counts.push((name.clone(), n)),
                (_, Some(t)) => stages.push((name.clone(), t)),
                _ => {}
            }
        }
    }
    stages.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut stage_rows = Vec::new();
    for (name, t) in stages {
        let share = wall
            .filter(|w| *w > 0.0)
            .map_or(String::new(), |w| format!(" ({})", percent(t / w, 3)));
        stage_rows.push(row(
            &escape(&name),
            Some(format!("{} s{share}", sig(t, 3))),
            &format!("stage_wall_s.{name}"),
        ));
    }
    for (name, n) in counts {
        stage_rows.push(row(
            "Verlet-list rebuilds",
            Some(int(n)),
            &format!("stage_wall_s.{name}"),
        ));
    }
    rows.push(row(
        "shatter version",
        s.text("version").map(|v| escape(&v)),
        "version",
    ));
    // Whatever else the summary holds, as it is.
    let mut other = Vec::new();
    if let Value::Object(m) = s.json {
        for (key, v) in m {
            if !s.used.borrow().contains(key) {
                let text = v.as_str().map_or_else(|| v.to_string(), String::from);
                other.push(row(&escape(key), Some(escape(&text)), key));
            }
        }
    }
    let mut groups = vec![("Run", rows), ("Stage wall times", stage_rows)];
    if !other.is_empty() {
        groups.push(("Other", other));
    }
    grouped_table("Run and timings", &groups)
}

/// The pictures of `shatter render`, in reading order, with their captions.
const PICTURES: [(&str, &str); 3] = [
    (
        "slab_phases.png",
        "A slab through the impact axis, seen along y: particles by phase, interface bonds by \
         label (the paper's Fig. 1).",
    ),
    (
        "slab_hoop_stress.png",
        "The same slab, bonds coloured by circumferential (hoop) stress, tension red; broken \
         bonds black (the paper's Fig. 2).",
    ),
    (
        "fragments.png",
        "The two largest fragments, pulled apart along y (the paper's Fig. 4).",
    ),
];

/// A caption for a picture of `shatter render`, by its file name.
fn picture_caption(p: &Path, dir: &Path) -> String {
    let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
    let file = escape(&super::rel(p, dir));
    match PICTURES.iter().find(|(f, _)| Some(*f) == name.as_deref()) {
        Some((_, what)) => format!("{what} <span class=\"key\">{file}</span>"),
        None => file,
    }
}
