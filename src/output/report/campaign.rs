//! The report of a campaign folder: a headline table of K_c per sample with its uncertainty (and
//! of the breakage force's Weibull fit per sample of crushing tests), the analysis' figures in the paper's order with captions, its notes, and its CSV tables,
//! `analysis.json` and the parameters collapsed.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::format::{int, sig, trimmed};
use super::page::{Page, escape};
use super::{list, read, rel};
use crate::analysis::figures::{BREAKAGE_FORCE, CRACK_PLANES, FIG3, FIG5, FIG6, FIG7, FIG8, pm};
use crate::{Error, Result};

/// The analysis' figures in reading order, with their captions.
const CAPTIONS: [(&str, &str); 7] = [
    (
        FIG3,
        "The mean largest fragment &lt;m<sub>1st</sub>&gt;/M (left) and &lt;m<sub>21</sub>&gt; \
         (right) against the collision energy K, with standard errors (the paper's Fig. 3). \
         K<sub>c</sub> is where &lt;m<sub>1st</sub>&gt; falls fastest.",
    ),
    (
        FIG5,
        "Broken bonds per realization against K / K<sub>c</sub> (the paper's Fig. 5).",
    ),
    (
        FIG6,
        "The fragment mass distribution F(m) at the energy nearest K<sub>c</sub>, with the \
         power laws fitted below 1% of M (the paper's Fig. 6).",
    ),
    (
        FIG7,
        "F(m) at the highest energy with the Åström fits, τ fixed at 5/3 and free, and the two \
         terms of the fixed fit (the paper's Fig. 7).",
    ),
    (
        FIG8,
        "Where the broken bonds sat in the sample: each bond at its midpoint at t = 0, seen \
         along the impact axis, near K<sub>c</sub> and at the highest energy (the paper's Fig. \
         8).",
    ),
    (
        CRACK_PLANES,
        "The crack-plane classes of the broken bonds (meridional, azimuthal, other) against K.",
    ),
    (
        BREAKAGE_FORCE,
        "The Weibull plot of the crushing tests' breakage forces: each breakage at its median \
         rank P, with the maximum-likelihood Weibull law, a straight line of slope m; a test \
         that did not break is a cross at its peak force (censored in the fit).",
    ),
];

/// Fills `page` with the report of the campaign folder `dir`.
pub(super) fn write(dir: &Path, page: &mut Page) -> Result<()> {
    let analysis = dir.join("analysis");
    if !analysis.is_dir() {
        return Err(Error::InvalidInput(format!(
            "{} has no analysis/: run `shatter analyze {}` first",
            dir.display(),
            dir.display()
        )));
    }
    let json_path = [dir.join("analysis.json"), analysis.join("analysis.json")]
        .into_iter()
        .find(|p| p.is_file());
    let json: Option<Value> = match &json_path {
        Some(p) => Some(
            serde_json::from_str(&read(p)?)
                .map_err(|e| Error::InvalidInput(format!("{}: {e}", p.display())))?,
        ),
        None => None,
    };
    let samples = json
        .as_ref()
        .and_then(|j| j.get("samples"))
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    if samples.is_empty() {
        page.note("No samples in analysis.json: no critical energies to show.");
    } else {
        let runs: u64 = samples
            .iter()
            .filter_map(|s| s.get("runs").and_then(Value::as_u64))
            .sum();
        let (crushed, impacts): (Vec<Value>, Vec<Value>) = samples
            .into_iter()
            .partition(|s| s.get("strength").is_some_and(|v| !v.is_null()));
        let n = impacts.len() + crushed.len();
        page.html(&format!(
            "<p class=\"headline\">{n} sample{}, {} runs.</p>",
            if n == 1 { "" } else { "s" },
            int(runs)
        ));
        if !impacts.is_empty() {
            page.html(
                "<p>The critical energy K<sub>c</sub> of each sample fired at the plate, where \
                 the mean largest fragment falls fastest with K:</p>",
            );
            kc_table(&impacts, page);
        }
        if !crushed.is_empty() {
            page.html(
                "<p>The breakage force of each sample crushed between the platens, with its \
                 Weibull fit over the tests:</p>",
            );
            strength_table(&crushed, page);
        }
    }

    page.section("Figures");
    let pngs = list(&analysis, "png", true);
    if pngs.is_empty() {
        page.html("<p>No figures (run <code>shatter analyze</code> first).</p>");
    }
    for p in ordered(pngs) {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned());
        let caption = CAPTIONS
            .iter()
            .find(|(s, _)| Some(*s) == stem.as_deref())
            .map(|(_, c)| *c);
        let file = escape(&rel(&p, dir));
        page.figure(
            &p,
            &match caption {
                Some(c) => format!("{c} <span class=\"key\">{file}</span>"),
                None => file,
            },
        )?;
    }

    let notes: Vec<String> = json
        .as_ref()
        .and_then(|j| j.get("notes"))
        .and_then(Value::as_array)
        .map(|n| n.iter().filter_map(Value::as_str).map(escape).collect())
        .unwrap_or_default();
    if !notes.is_empty() {
        page.section("Notes of the analysis");
        page.html(&format!(
            "<details><summary>{} notes: what was skipped or failed, and why</summary><ul>{}\
             </ul></details>",
            notes.len(),
            notes
                .iter()
                .map(|n| format!("<li>{n}</li>"))
                .collect::<String>()
        ));
    }

    page.section("Tables");
    for p in list(&analysis, "csv", true) {
        page.csv_collapsed(&p, &rel(&p, dir))?;
    }
    if let (Some(p), Some(j)) = (&json_path, &json) {
        page.pre_collapsed(
            &rel(p, dir),
            &serde_json::to_string_pretty(j).unwrap_or_default(),
        );
    }
    Ok(())
}

/// The analysis' figures first, in reading order, then any others by name.
fn ordered(mut pngs: Vec<PathBuf>) -> Vec<PathBuf> {
    let rank = |p: &PathBuf| {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned());
        CAPTIONS
            .iter()
            .position(|(s, _)| Some(*s) == stem.as_deref())
            .unwrap_or(CAPTIONS.len())
    };
    pngs.sort_by_key(|p| (rank(p), p.clone()));
    pngs
}

/// One row per sample: its runs, energies, K_c with its uncertainty, the half crossing and the
/// power law near K_c.
fn kc_table(samples: &[Value], page: &mut Page) {
    let text = |s: &Value, k: &str| s.get(k).and_then(Value::as_str).map(escape);
    let mut rows = Vec::new();
    for s in samples {
        let energies: Vec<f64> = s
            .get("energies")
            .and_then(Value::as_array)
            .map(|e| {
                e.iter()
                    .filter_map(|p| p.get("energy_j").and_then(Value::as_f64))
                    .collect()
            })
            .unwrap_or_default();
        let grid = match (energies.first(), energies.last()) {
            (Some(a), Some(b)) if energies.len() > 1 => {
                format!(
                    "{} from {} to {}",
                    energies.len(),
                    trimmed(*a, 3),
                    trimmed(*b, 3)
                )
            }
            (Some(a), _) => format!("1 ({})", trimmed(*a, 3)),
            _ => "none".to_string(),
        };
        let kc = s.get("critical_energy").filter(|v| !v.is_null());
        let num = |v: Option<&Value>, k: &str| v.and_then(|v| v.get(k)).and_then(Value::as_f64);
        let kc_text = match (num(kc, "kc_j"), num(kc, "uncertainty_j")) {
            (Some(k), Some(u)) => {
                let edge = kc
                    .and_then(|v| v.get("steepest"))
                    .and_then(|v| v.get("at_grid_edge"))
                    .and_then(Value::as_bool)
                    == Some(true);
                format!(
                    "<b>{}</b>{}",
                    pm(k, u),
                    if edge { " (at the grid's edge)" } else { "" }
                )
            }
            _ => "none (&lt;m<sub>1st</sub>&gt; never falls)".to_string(),
        };
        let sd = num(kc, "bootstrap_sd_j").map_or("n/a".into(), |v| sig(v, 2));
        let spacing = num(kc, "grid_spacing_j").map_or("n/a".into(), |v| sig(v, 2));
        let half = num(kc, "half_crossing_j").map_or("not reached".into(), |v| sig(v, 3));
        let tau = s
            .get("mass_distributions")
            .and_then(Value::as_array)
            .and_then(|m| {
                m.iter()
                    .find(|d| d.get("which").and_then(Value::as_str) == Some("near_kc"))
            })
            .and_then(|d| d.get("power_law"))
            .and_then(|p| match (num(Some(p), "tau"), num(Some(p), "tau_se")) {
                (Some(t), Some(se)) => Some(pm(t, se)),
                _ => p
                    .get("reason")
                    .and_then(Value::as_str)
                    .map(|r| format!("no fit: {}", escape(r))),
            })
            .unwrap_or_else(|| "no fit".to_string());
        rows.push(vec![
            text(s, "sample").unwrap_or_default(),
            text(s, "kind").unwrap_or_default(),
            s.get("runs")
                .and_then(Value::as_u64)
                .map_or("n/a".into(), int),
            grid,
            kc_text,
            format!("{sd}, {spacing}"),
            half,
            tau,
        ]);
    }
    page.table(
        &[
            "Sample",
            "Kind",
            "Runs",
            "Energies K (J)",
            "K<sub>c</sub> ± uncertainty (J)",
            "Bootstrap sd, grid spacing (J)",
            "K at &lt;m<sub>1st</sub>&gt;/M = 1/2 (J)",
            "τ of F(m) near K<sub>c</sub>",
        ],
        &rows,
        &[2, 4, 5, 6, 7],
    );
    page.note(
        "The uncertainty of K_c is the larger of the bootstrap standard deviation over \
         realizations and the spacing of the energy grid around the steepest descent.",
    );
}

/// One row per sample of crushing tests: its tests, breakages, mean breakage force, the Weibull
/// fit and the strength scale.
fn strength_table(samples: &[Value], page: &mut Page) {
    let text = |s: &Value, k: &str| s.get(k).and_then(Value::as_str).map(escape);
    let mut rows = Vec::new();
    for s in samples {
        let st = &s["strength"];
        let num = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
        let count = |k: &str| st.get(k).and_then(Value::as_u64).map_or("n/a".into(), int);
        let mean = match (num(st, "mean_force_n"), num(st, "sd_force_n")) {
            (Some(m), Some(sd)) => format!("{} (sd {})", sig(m, 4), sig(sd, 2)),
            (Some(m), None) => sig(m, 4),
            _ => "n/a".into(),
        };
        let w = &st["weibull"];
        let (modulus, scale) = match (
            num(w, "modulus"),
            num(w, "modulus_se"),
            num(w, "scale_n"),
            num(w, "scale_se_n"),
        ) {
            (Some(m), Some(m_se), Some(f), Some(f_se)) => (
                format!("<b>{}</b>", pm(m, m_se)),
                format!("<b>{}</b>", pm(f, f_se)),
            ),
            _ => {
                let why = w.get("reason").and_then(Value::as_str).map(escape);
                (format!("no fit: {}", why.unwrap_or_default()), "n/a".into())
            }
        };
        let sigma = num(st, "strength_scale_pa").map_or("n/a".into(), |p| sig(p * 1e-6, 3));
        rows.push(vec![
            text(s, "sample").unwrap_or_default(),
            text(s, "kind").unwrap_or_default(),
            count("tests"),
            format!("{}, {}", count("breakages"), count("censored")),
            mean,
            modulus,
            scale,
            sigma,
        ]);
    }
    page.table(
        &[
            "Sample",
            "Kind",
            "Tests",
            "Broke, censored",
            "Mean breakage force (N)",
            "Weibull modulus m",
            "F<sub>0</sub> (N)",
            "Strength 2.8 F<sub>0</sub> / (π d<sup>2</sup>) (MPa)",
        ],
        &rows,
        &[2, 4, 5, 6, 7],
    );
    page.note(
        "A test that did not break (the sample gave way whole, or the platen reached its maximum \
         travel) enters the maximum-likelihood fit as censored at its peak force: its strength \
         is only known to exceed it.",
    );
}
