//! CSV tables of every plotted number, one per figure, plus K_c and the fit parameters, and for
//! crushing tests the breakage forces and their Weibull fit (`_N` newtons, `_Pa` pascals). Headers
//! carry units (`_J` joules, `_mm` millimetres, `_over_M` a mass over the sample mass; F(m) is
//! fragments per realization per unit m / M). A missing value is an empty field, an undefined
//! one (a standard error of one realization) `NaN`. A failed fit (see `analysis::fits`) has
//! `status` `failed`, no parameters and its `reason` in `fits.csv`, and no curve in the F(m)
//! tables.

use std::path::Path;

use super::astrom::AstromFit;
use super::fits::FitOutcome;
use super::report::{EnergyChoice, MassAnalysis, SampleAnalysis};
use crate::{Error, Result};

/// Table file names.
pub const FIG3_CSV: &str = "fig3_largest_fragment.csv";
/// Broken bonds vs K and K / K_c.
pub const FIG5_CSV: &str = "fig5_broken_bonds.csv";
/// F(m) near K_c.
pub const FIG6_CSV: &str = "fig6_mass_distribution_kc.csv";
/// F(m) at the highest energy.
pub const FIG7_CSV: &str = "fig7_mass_distribution_high.csv";
/// Broken-bond maps.
pub const FIG8_CSV: &str = "fig8_broken_bond_maps.csv";
/// Crack-plane classes vs K.
pub const CRACK_PLANES_CSV: &str = "crack_planes.csv";
/// K_c per sample.
pub const CRITICAL_ENERGY_CSV: &str = "critical_energy.csv";
/// Fit parameters per sample.
pub const FITS_CSV: &str = "fits.csv";
/// Every crushing test's peak force, with its plotting position.
pub const BREAKAGE_FORCES_CSV: &str = "breakage_forces.csv";
/// The breakage force's Weibull fit per crushing sample.
pub const STRENGTH_CSV: &str = "strength.csv";

fn num(x: f64) -> String {
    format!("{x}")
}

fn opt(x: Option<f64>) -> String {
    x.map(num).unwrap_or_default()
}

fn write_csv(dir: &Path, name: &str, header: &[&str], rows: &[Vec<String>]) -> Result<String> {
    let path = dir.join(name);
    let err = |e: csv::Error| Error::io(&path, e.into());
    let mut w = csv::Writer::from_path(&path).map_err(err)?;
    w.write_record(header).map_err(err)?;
    for r in rows {
        w.write_record(r).map_err(err)?;
    }
    w.flush().map_err(|e| Error::io(&path, e))?;
    Ok(name.to_string())
}

/// Writes every table; returns the file names.
pub fn write_tables(samples: &[SampleAnalysis], dir: &Path) -> Result<Vec<String>> {
    let mut fig3 = Vec::new();
    let mut fig5 = Vec::new();
    let mut planes = Vec::new();
    let mut kc_rows = Vec::new();
    for s in samples {
        let kc = s.critical_energy.map(|k| k.kc_j);
        for e in &s.energies {
            let id = [s.sample.clone(), s.kind.clone(), num(e.energy_j)];
            fig3.push(
                [
                    id.to_vec(),
                    vec![
                        e.realizations.to_string(),
                        num(e.largest_fragment.mean),
                        num(e.largest_fragment.se),
                        num(e.m21.mean),
                        num(e.m21.se),
                        num(e.fraction_fragmented),
                    ],
                ]
                .concat(),
            );
            fig5.push(
                [
                    id.to_vec(),
                    vec![
                        opt(kc.map(|kc| e.energy_j / kc)),
                        e.realizations.to_string(),
                        num(e.broken_bonds.mean),
                        num(e.broken_bonds.se),
                        num(e.broken_fraction.mean),
                        num(e.broken_fraction.se),
                    ],
                ]
                .concat(),
            );
        }
        for p in &s.crack_planes {
            planes.push(vec![
                s.sample.clone(),
                s.kind.clone(),
                num(p.energy_j),
                p.realizations.to_string(),
                num(p.meridional.mean),
                num(p.meridional.se),
                num(p.azimuthal.mean),
                num(p.azimuthal.se),
                num(p.oblique.mean),
                num(p.oblique.se),
                p.unclassified.to_string(),
            ]);
        }
        if let Some(k) = s.critical_energy {
            kc_rows.push(vec![
                s.sample.clone(),
                s.kind.clone(),
                num(k.kc_j),
                num(k.uncertainty_j),
                num(k.bootstrap_sd_j),
                num(k.grid_spacing_j),
                num(k.steepest.interval_j[0]),
                num(k.steepest.interval_j[1]),
                num(k.steepest.slope_per_j),
                k.steepest.at_grid_edge.to_string(),
                opt(k.half_crossing_j),
            ]);
        }
    }
    let mut files = vec![
        write_csv(
            dir,
            FIG3_CSV,
            &[
                "sample",
                "kind",
                "energy_J",
                "realizations",
                "m1st_over_M_mean",
                "m1st_over_M_se",
                "m21_over_M_mean",
                "m21_over_M_se",
                "fraction_fragmented",
            ],
            &fig3,
        )?,
        write_csv(
            dir,
            FIG5_CSV,
            &[
                "sample",
                "kind",
                "energy_J",
                "K_over_Kc",
                "realizations",
                "broken_bonds_mean",
                "broken_bonds_se",
                "broken_fraction_mean",
                "broken_fraction_se",
            ],
            &fig5,
        )?,
        write_csv(
            dir,
            CRACK_PLANES_CSV,
            &[
                "sample",
                "kind",
                "energy_J",
                "realizations",
                "meridional_per_run_mean",
                "meridional_per_run_se",
                "azimuthal_per_run_mean",
                "azimuthal_per_run_se",
                "oblique_per_run_mean",
                "oblique_per_run_se",
                "unclassified_total",
            ],
            &planes,
        )?,
        write_csv(
            dir,
            CRITICAL_ENERGY_CSV,
            &[
                "sample",
                "kind",
                "Kc_J",
                "Kc_uncertainty_J",
                "bootstrap_sd_J",
                "grid_spacing_J",
                "steepest_interval_lo_J",
                "steepest_interval_hi_J",
                "steepest_slope_per_J",
                "at_grid_edge",
                "half_crossing_J",
            ],
            &kc_rows,
        )?,
    ];
    files.push(mass_table(samples, dir, EnergyChoice::NearKc)?);
    files.push(mass_table(samples, dir, EnergyChoice::Highest)?);
    files.push(fits_table(samples, dir)?);
    files.push(maps_table(samples, dir)?);
    if samples.iter().any(|s| s.strength.is_some()) {
        files.extend(strength_tables(samples, dir)?);
    }
    Ok(files)
}

/// The crushing tests' breakage forces, one row per test, and their Weibull fit per sample.
fn strength_tables(samples: &[SampleAnalysis], dir: &Path) -> Result<Vec<String>> {
    let mut tests = Vec::new();
    let mut fits = Vec::new();
    for s in samples {
        let Some(st) = &s.strength else { continue };
        for f in &st.forces {
            tests.push(vec![
                s.sample.clone(),
                s.kind.clone(),
                f.realization.to_string(),
                f.seed.to_string(),
                num(f.peak_force_n),
                num(f.displacement_at_peak_m * 1e3),
                num(f.work_to_peak_j),
                f.end_reason.clone(),
                f.censored.to_string(),
                opt(f.probability),
            ]);
        }
        let (status, params, reason) = match &st.weibull {
            FitOutcome::Ok(w) => (
                "ok",
                [w.modulus, w.modulus_se, w.scale_n, w.scale_se_n, w.median_n].map(num),
                String::new(),
            ),
            FitOutcome::Failed { reason } => ("failed", Default::default(), reason.clone()),
        };
        fits.push(
            [
                vec![
                    s.sample.clone(),
                    s.kind.clone(),
                    st.tests.to_string(),
                    st.breakages.to_string(),
                    st.censored.to_string(),
                    num(st.mean_force_n),
                    num(st.sd_force_n),
                    num(st.mean_work_to_peak_j),
                    num(st.mean_largest_fragment),
                    num(st.diameter_m * 1e3),
                    status.to_string(),
                ],
                params.to_vec(),
                vec![opt(st.strength_scale_pa), reason],
            ]
            .concat(),
        );
    }
    Ok(vec![
        write_csv(
            dir,
            BREAKAGE_FORCES_CSV,
            &[
                "sample",
                "kind",
                "realization",
                "seed",
                "peak_force_N",
                "displacement_at_peak_mm",
                "work_to_peak_J",
                "end_reason",
                "censored",
                "plotting_position",
            ],
            &tests,
        )?,
        write_csv(
            dir,
            STRENGTH_CSV,
            &[
                "sample",
                "kind",
                "tests",
                "breakages",
                "censored",
                "breakage_force_mean_N",
                "breakage_force_sd_N",
                "work_to_peak_mean_J",
                "m1st_over_M_mean",
                "diameter_mm",
                "status",
                "weibull_modulus",
                "weibull_modulus_se",
                "F0_N",
                "F0_se_N",
                "median_force_N",
                "strength_scale_Pa",
                "reason",
            ],
            &fits,
        )?,
    ])
}

fn astrom_columns(fit: Option<&FitOutcome<AstromFit>>, m: f64) -> [String; 3] {
    match fit.and_then(FitOutcome::ok) {
        Some(f) => [num(f.eval(m)), num(f.power_term(m)), num(f.exp_term(m))],
        None => Default::default(),
    }
}

fn mass_table(samples: &[SampleAnalysis], dir: &Path, which: EnergyChoice) -> Result<String> {
    let mut header = vec![
        "sample",
        "kind",
        "energy_J",
        "bin_lo_over_M",
        "bin_hi_over_M",
        "m_center_over_M",
        "count",
        "F_per_run_per_unit_m_over_M",
        "F_se",
        "in_power_law_fit",
        "F_power_law",
    ];
    if which == EnergyChoice::Highest {
        header.extend([
            "F_astrom_fixed_tau",
            "power_term_fixed_tau",
            "exp_term_fixed_tau",
            "F_astrom_free_tau",
            "power_term_free_tau",
            "exp_term_free_tau",
        ]);
    }
    let mut rows = Vec::new();
    for s in samples {
        let Some(MassAnalysis {
            distribution: d,
            power_law,
            astrom_fixed_tau,
            astrom_free_tau,
            ..
        }) = s.mass(which)
        else {
            continue;
        };
        let pl = power_law.ok();
        for b in &d.bins {
            let in_fit = pl.is_some_and(|p| {
                b.count > 0
                    && b.lo >= p.mass_range[0] * (1.0 - 1e-9)
                    && b.hi <= p.mass_range[1] * (1.0 + 1e-9)
            });
            let mut row = vec![
                s.sample.clone(),
                s.kind.clone(),
                num(d.energy_j),
                num(b.lo),
                num(b.hi),
                num(b.center),
                b.count.to_string(),
                num(b.f),
                num(b.f_se),
                in_fit.to_string(),
                if in_fit {
                    opt(pl.map(|p| p.eval(b.center)))
                } else {
                    String::new()
                },
            ];
            if which == EnergyChoice::Highest {
                row.extend(astrom_columns(astrom_fixed_tau.as_ref(), b.center));
                row.extend(astrom_columns(astrom_free_tau.as_ref(), b.center));
            }
            rows.push(row);
        }
    }
    let name = match which {
        EnergyChoice::NearKc => FIG6_CSV,
        EnergyChoice::Highest => FIG7_CSV,
    };
    write_csv(dir, name, &header, &rows)
}

fn fits_table(samples: &[SampleAnalysis], dir: &Path) -> Result<String> {
    let mut rows = Vec::new();
    for s in samples {
        for m in &s.mass_distributions {
            let id = |fit: &str| {
                vec![
                    s.sample.clone(),
                    s.kind.clone(),
                    m.which.name().to_string(),
                    num(m.distribution.energy_j),
                    fit.to_string(),
                ]
            };
            let mut row = id("power_law");
            match &m.power_law {
                FitOutcome::Ok(p) => row.extend([
                    "ok".to_string(),
                    num(p.tau),
                    num(p.tau_se),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    num(p.amplitude),
                    String::new(),
                    num(p.chi2_per_dof),
                    p.bins_used.to_string(),
                ]),
                FitOutcome::Failed { reason } => failed(&mut row, reason),
            }
            rows.push(row);
            for (fit, label) in [
                (&m.astrom_fixed_tau, "astrom_fixed_tau"),
                (&m.astrom_free_tau, "astrom_free_tau"),
            ] {
                let Some(fit) = fit else { continue };
                let mut row = id(label);
                match fit {
                    FitOutcome::Ok(a) => row.extend([
                        "ok".to_string(),
                        num(a.tau),
                        num(a.tau_se),
                        num(a.beta),
                        num(a.beta_se),
                        num(a.m0),
                        num(a.m0_se),
                        num(a.m1),
                        num(a.m1_se),
                        num(a.c),
                        num(a.c_se),
                        num(a.chi2_per_dof),
                        a.bins_used.to_string(),
                    ]),
                    FitOutcome::Failed { reason } => failed(&mut row, reason),
                }
                rows.push(row);
            }
        }
    }
    for r in &mut rows {
        r.resize(FITS_COLUMNS, String::new());
    }
    write_csv(
        dir,
        FITS_CSV,
        &[
            "sample",
            "kind",
            "which",
            "energy_J",
            "fit",
            "status",
            "tau",
            "tau_se",
            "beta",
            "beta_se",
            "m0_over_M",
            "m0_se",
            "m1_over_M",
            "m1_se",
            "C_or_A",
            "C_or_A_se",
            "chi2_per_dof",
            "bins_used",
            "reason",
        ],
        &rows,
    )
}

/// Columns of `fits.csv`; a failed fit's row has its status and, in the last, the reason.
const FITS_COLUMNS: usize = 19;

/// A failed fit's row: the status, empty parameter cells and the reason.
fn failed(row: &mut Vec<String>, reason: &str) {
    row.push("failed".to_string());
    row.resize(FITS_COLUMNS - 1, String::new());
    row.push(reason.to_string());
}

fn maps_table(samples: &[SampleAnalysis], dir: &Path) -> Result<String> {
    let mut rows = Vec::new();
    for s in samples {
        for e in &s.maps {
            let m = &e.map;
            let c = m.cell_m() * 1e3;
            for iy in 0..m.bins {
                for ix in 0..m.bins {
                    let (x, y) = m.cell_origin(ix, iy);
                    let (x, y) = (x * 1e3, y * 1e3);
                    rows.push(vec![
                        s.sample.clone(),
                        s.kind.clone(),
                        e.which.name().to_string(),
                        num(m.energy_j),
                        num(x),
                        num(x + c),
                        num(y),
                        num(y + c),
                        num(m.probability[iy * m.bins + ix]),
                    ]);
                }
            }
        }
    }
    write_csv(
        dir,
        FIG8_CSV,
        &[
            "sample",
            "kind",
            "which",
            "energy_J",
            "x_lo_mm",
            "x_hi_mm",
            "y_lo_mm",
            "y_hi_mm",
            "probability",
        ],
        &rows,
    )
}
