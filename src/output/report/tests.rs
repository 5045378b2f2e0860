//! Run and campaign reports from small hand-made folders: the headline, the tables, the figures
//! drawn, the collapsed files, and degraded input noted rather than fatal.

use super::*;
use base64::Engine as _;

const SUMMARY: &str = r#"{
  "sample": "crystalline radius_mm=3 lattice_rotation=0,0,0",
  "n_particles": 1261, "n_bonds": 6612, "mass_kg": 0.0002475967710110424,
  "energy_j": 1.782696751279505, "velocity_m_s": 120.0, "orientation_deg": "0,0,0",
  "seed": 1, "broken_bonds": 2866, "broken_fraction": 0.43345432546884455,
  "n_fragments": 411, "largest_fragment_mass_fraction": 0.3457573354480578,
  "m21": 0.15043471991924923, "time_step_s": 1e-8, "steps": 32382,
  "simulated_time_s": 0.00032381999999987114, "first_contact_s": 1e-8,
  "last_break_s": 0.00027381999999989703, "wall_time_s": 4.550935215,
  "stage_wall_s": {"integrate": 0.309, "bonds": 3.30, "breaks": 0.0027, "rebuilds": 396},
  "end_reason": "quiet", "energy_balance_error": 0.00003738159338821723,
  "damping_loss_j": 0.04666549967250678, "fracture_loss_j": 0.4210067496618848,
  "version": "0.1.0", "note<>": "a key this report does not know"
}"#;

const THERMO_HEADER: &str = "time_s,kinetic_j,rotational_j,bond_energy_j,contact_energy_j,\
damping_loss_j,fracture_loss_j,energy_total_j,plate_force_n,broken_bonds,momentum_x,momentum_y,\
momentum_z,angular_momentum_x,angular_momentum_y,angular_momentum_z";

/// A run folder: the summary, 60 thermo rows of a made-up pulse, 50 fragments, a picture.
fn run_folder(d: &Path) {
    std::fs::write(d.join("summary.json"), SUMMARY).unwrap();
    let mut thermo = format!("{THERMO_HEADER}\n");
    for k in 0..60 {
        let t = k as f64 * 1e-6;
        let pulse = (-(k as f64 - 10.0).powi(2) / 20.0).exp();
        let (kin, frac) = (1.78 * (1.0 - 0.3 * pulse), 0.4 * (k as f64 / 60.0));
        thermo.push_str(&format!(
            "{t:e},{kin:e},1e-3,2e-3,{:e},1e-3,{frac:e},1.7827e0,{:e},{},0,0,-3e-2,0,0,0\n",
            0.5 * pulse,
            3000.0 * pulse,
            k * 40
        ));
    }
    std::fs::write(d.join("thermo.csv"), thermo).unwrap();
    let mut fragments = String::from("id,n_particles,mass_kg,mass_fraction\n");
    for k in 0..50 {
        let n = if k == 0 { 500 } else { 1 + k % 4 };
        fragments.push_str(&format!("{k},{n},1e-7,{:e}\n", n as f64 / 1261.0));
    }
    std::fs::write(d.join("fragments.csv"), fragments).unwrap();
    std::fs::create_dir(d.join("render")).unwrap();
    std::fs::write(d.join("render/slab_phases.png"), PNG).unwrap();
    std::fs::write(d.join("params.toml"), "[run]\nquiet_time_s = 5e-5\n").unwrap();
}

const PNG: &[u8] = b"\x89PNG\r\n\x1a\nfake";

fn is_png(p: &Path) -> bool {
    std::fs::read(p).is_ok_and(|b| b.len() > 1000 && &b[1..4] == b"PNG")
}

#[test]
fn a_run_report_reads_at_a_glance() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert!(folder_kind(d).is_err(), "an empty folder is neither");
    run_folder(d);
    let html = read(&write_report(d).unwrap()).unwrap();
    // The headline: sample, energy, speed, m_1st, fragments, broken bonds, end reason.
    assert!(
        html.contains(
            "<p class=\"headline\">A crystalline sample of radius 3 mm (1,261 elements, 6,612 \
             bonds) hit the plate at 120 m/s, with K = 1.78 J. It broke into 411 fragments, the \
             largest with m<sub>1st</sub>/M = 0.346, and 2,866 bonds broke (43.3% of its \
             bonds). The run ended quiet at t = 323.8 μs: no bond broke in its last 50 μs.</p>"
        ),
        "{}",
        &html[..html.find("Summary").unwrap_or(0)]
    );
    // Physics with units first, the timings apart after them.
    let physics = html.find("<caption>Physics</caption>").unwrap();
    let timings = html.find("<caption>Run and timings</caption>").unwrap();
    assert!(physics < timings);
    for (row, part) in [
        ("<td class=\"num\">0.248 g</td>", physics..timings),
        (
            "<td class=\"num\">0.421 J (23.6% of K)</td>",
            physics..timings,
        ),
        (
            "<td class=\"num\">3.7 × 10<sup>−5</sup></td>",
            physics..timings,
        ),
        ("<td class=\"num\">273.8 μs</td>", physics..timings),
        ("<td class=\"num\">0.01 μs</td>", physics..timings),
        ("<td class=\"num\">3.30 s (72.5%)</td>", timings..html.len()),
        ("<td class=\"num\">396</td>", timings..html.len()),
        ("<td class=\"num\">10.0 ns</td>", timings..html.len()),
    ] {
        let at = html.find(row).unwrap_or_else(|| panic!("no {row}"));
        assert!(part.contains(&at), "{row} in the wrong table");
    }
    assert!(
        html.contains("note&lt;&gt;"),
        "an unknown key is listed, escaped"
    );
    // The figures, drawn and embedded; the picture of render/ with its caption.
    for f in [
        figures::ENERGY_BUDGET,
        figures::FORCE_AND_BREAKS,
        figures::FRAGMENT_MASSES,
    ] {
        let p = d.join(FIGURES_DIR).join(f);
        assert!(is_png(&p), "{f}");
        let b64 = base64::engine::general_purpose::STANDARD.encode(std::fs::read(&p).unwrap());
        assert!(html.contains(&b64), "{f} embedded");
    }
    assert_eq!(html.matches("<img ").count(), 4);
    assert!(html.contains("(the paper's Fig. 1)"));
    assert!(
        html.contains("one every 1 μs"),
        "the thermo interval is said"
    );
    // The files, collapsed.
    assert!(html.contains("<details><summary>fragments.csv (50 rows, the first 40 shown)"));
    assert!(html.contains("<details><summary>thermo.csv (60 rows, the first 40 shown)"));
    assert!(html.contains("<details><summary>Parameters (params.toml)</summary><pre>[run]"));
    assert!(!html.contains("<td>49</td>"), "row 41 on is cut");
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no external URL"
    );
}

#[test]
fn a_run_that_hit_its_time_limit_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_folder(d);
    let summary = SUMMARY.replace("\"quiet\"", "\"max_time\"").replace(
        "radius_mm=3 lattice_rotation=0,0,0",
        "radius_mm=1.5 lattice_rotation=0,30,0",
    );
    std::fs::write(d.join("summary.json"), summary).unwrap();
    std::fs::write(d.join("params.toml"), "[run]\nquiet_time_s = 1e-4\n").unwrap();
    let html = read(&write_report(d).unwrap()).unwrap();
    assert!(html.contains("A crystalline sample of radius 1.5 mm (lattice turned 0,30,0°)"));
    assert!(html.contains(
        "The run stopped at its time limit, t = 323.8 μs, while bonds were still breaking (the \
         last at 273.8 μs)."
    ));
    // A last break longer than the quiet time before the end is not "still breaking".
    std::fs::write(d.join("params.toml"), "[run]\nquiet_time_s = 1e-5\n").unwrap();
    let html = read(&write_report(d).unwrap()).unwrap();
    assert!(html.contains(
        "The run stopped at its time limit, t = 323.8 μs; the last bond broke at 273.8 μs."
    ));
}

#[test]
fn damaged_run_files_are_noted_and_the_report_still_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_folder(d);
    let thermo = read(&d.join("thermo.csv"))
        .unwrap()
        .replacen("1e-3,2e-3", "1e-3,oops", 1);
    std::fs::write(d.join("thermo.csv"), thermo).unwrap();
    std::fs::write(d.join("fragments.csv"), "id,n\n0,3\n").unwrap();
    let html = read(&write_report(d).unwrap()).unwrap();
    assert!(
        html.contains("row 1, column bond_energy_j: &#x27;oops&#x27; is not a number")
            || html.contains("row 1, column bond_energy_j: 'oops' is not a number"),
        "the bad value is named"
    );
    assert!(html.contains("No mass distribution:") && html.contains("no column mass_fraction"));
    assert_eq!(html.matches("<img ").count(), 1, "only the picture is left");
    // A run that did not finish has no report.
    std::fs::write(d.join(crate::output::folder::MARKER), "impact\n").unwrap();
    std::fs::remove_file(d.join("summary.json")).unwrap();
    let err = write_report(d).unwrap_err().to_string();
    assert!(err.contains("did not finish"), "{err}");
}

#[test]
fn a_campaign_report_leads_with_kc_per_sample() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("analysis/sub")).unwrap();
    std::fs::write(d.join("analysis/crack_planes.png"), PNG).unwrap();
    std::fs::write(d.join("analysis/fig3_largest_fragment.png"), PNG).unwrap();
    std::fs::write(d.join("analysis/sub/extra.png"), PNG).unwrap();
    std::fs::write(
        d.join("analysis/critical_energy.csv"),
        "sample,kc_j\nx,58.1\n",
    )
    .unwrap();
    std::fs::write(
        d.join("analysis/analysis.json"),
        r#"{"samples": [
            {"sample": "xtal<1>", "kind": "crystalline", "runs": 30,
             "energies": [{"energy_j": 40}, {"energy_j": 58}, {"energy_j": 194}],
             "critical_energy": {"kc_j": 58.12, "uncertainty_j": 6.3, "bootstrap_sd_j": 2.1,
                                 "grid_spacing_j": 6.3, "half_crossing_j": 61.0,
                                 "steepest": {"at_grid_edge": false}},
             "mass_distributions": [{"which": "near_kc",
                                     "power_law": {"status": "ok", "tau": 1.62, "tau_se": 0.05}}]},
            {"sample": "flat", "kind": "amorphous", "runs": 3, "energies": [{"energy_j": 1}],
             "critical_energy": null,
             "mass_distributions": [{"which": "near_kc",
                                     "power_law": {"status": "failed",
                                                   "reason": "tau = 7.1e-1 ± 1.1e0: <vague>"}}]}],
          "notes": ["flat: no K_c (1 energies)"]}"#,
    )
    .unwrap();
    assert_eq!(folder_kind(d).unwrap(), FolderKind::Campaign);
    let html = read(&write_report(d).unwrap()).unwrap();
    assert!(html.contains("2 samples, 33 runs."));
    for cell in [
        "<td>xtal&lt;1&gt;</td>",
        "<td class=\"num\"><b>58.1 ± 6.3</b></td>",
        "<td class=\"num\">2.1, 6.3</td>",
        "<td class=\"num\">61.0</td>",
        "<td class=\"num\">1.620 ± 0.050</td>",
        "<td>3 from 40 to 194</td>",
        "none (&lt;m<sub>1st</sub>&gt; never falls)",
        "<td class=\"num\">no fit: tau = 7.1e-1 ± 1.1e0: &lt;vague&gt;</td>",
    ] {
        assert!(html.contains(cell), "no {cell}");
    }
    // Figures in reading order (Fig. 3 before the crack planes, others last), with captions.
    let at = |s: &str| html.find(s).unwrap_or_else(|| panic!("no {s}"));
    assert!(at("alt=\"fig3_largest_fragment.png\"") < at("alt=\"crack_planes.png\""));
    assert!(at("alt=\"crack_planes.png\"") < at("alt=\"extra.png\""));
    assert!(html.contains("(the paper's Fig. 3)"));
    assert!(html.contains("<li>flat: no K_c (1 energies)</li>"));
    assert!(html.contains("<summary>analysis/critical_energy.csv (1 rows)</summary>"));
    assert!(html.contains("<td>58.1</td>"));
    // Without analysis/, the report says what to run.
    std::fs::remove_dir_all(d.join("analysis")).unwrap();
    std::fs::write(d.join("campaign.sqlite"), "").unwrap();
    let err = write_report(d).unwrap_err().to_string();
    assert!(err.contains("shatter analyze"), "{err}");
}

#[test]
fn csv_cells_are_shortened() {
    use super::page::cell;
    assert_eq!(cell("0.5645161290322581"), "0.564516");
    assert_eq!(cell("1.6689e-5"), "1.66890e-5");
    assert_eq!(
        (cell("12"), cell("max_time")),
        ("12".into(), "max_time".into())
    );
}
