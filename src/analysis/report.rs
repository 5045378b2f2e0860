//! The ensemble analysis of a campaign: records reduced per sample, written as CSV tables, plots
//! and `analysis.json` ([`write_analysis`]).
//!
//! Per sample: the ensemble averages vs K ([`super::ensemble_stats`]), K_c
//! ([`super::critical_energy`]), F(m) with its power-law fit at the energy nearest K_c and at the
//! highest energy, the Åström fits (tau fixed at 5/3 and free) at the highest energy, the
//! broken-bond maps at those two energies, and the crack-plane classes vs K. A sample of crushing
//! tests gets its breakage forces and their Weibull fit instead ([`super::strength`]). Anything
//! that cannot
//! be computed (one energy, no fragments, no breaks, a failed fit) is left out with a note in
//! [`Analysis::notes`], never a panic.

use std::path::Path;

use serde::Serialize;

use super::astrom::{AstromFit, TAU_3D, fit_astrom};
use super::crack_planes::{
    AZIMUTHAL_MIN_ELEVATION_DEG, CrackPlanePoint, MERIDIONAL_MAX_ELEVATION_DEG,
    crack_planes_vs_energy,
};
use super::critical_energy::{
    BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CriticalEnergy, critical_energy,
};
use super::distribution::{
    BINS_PER_DECADE, MassDistribution, mass_distribution, single_element_mass,
};
use super::ensemble::RunRecord;
use super::ensemble_stats::{
    EnergyPoint, FRAGMENTED_BELOW, SampleGroup, energy_points, group_by_sample,
};
use super::fits::{FitOutcome, POWER_LAW_MAX_MASS, PowerLawFit, fit_power_law};
use super::maps::{
    BrokenBondMap, MAP_BINS, bond_spacing, broken_bond_map, has_initial_positions, map_half_width,
};
use super::strength::{StrengthAnalysis, strength};
use super::{figures, tables};
use crate::{Error, Result};

/// Which energy of a sample a distribution or map belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EnergyChoice {
    /// The sampled energy nearest K_c.
    NearKc,
    /// The highest sampled energy.
    Highest,
}

impl EnergyChoice {
    /// Snake-case name, as in the CSV tables.
    pub fn name(self) -> &'static str {
        match self {
            EnergyChoice::NearKc => "near_kc",
            EnergyChoice::Highest => "highest",
        }
    }
}

/// F(m) at one energy with its fits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MassAnalysis {
    /// Which energy.
    pub which: EnergyChoice,
    /// The distribution.
    pub distribution: MassDistribution,
    /// F = A m^-tau below 1% of M.
    pub power_law: FitOutcome<PowerLawFit>,
    /// The Åström form with tau = 5/3 (at the highest energy only).
    pub astrom_fixed_tau: Option<FitOutcome<AstromFit>>,
    /// The Åström form with tau free (at the highest energy only).
    pub astrom_free_tau: Option<FitOutcome<AstromFit>>,
}

/// A broken-bond map at one chosen energy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapEntry {
    /// Which energy.
    pub which: EnergyChoice,
    /// The map.
    #[serde(flatten)]
    pub map: BrokenBondMap,
}

/// Everything computed for one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampleAnalysis {
    /// Sample name.
    pub sample: String,
    /// Microstructure.
    pub kind: String,
    /// Runs analysed.
    pub runs: usize,
    /// Mass of one element (the smallest fragment), m / M.
    pub single_element_mass: Option<f64>,
    /// Ensemble averages per energy, ascending.
    pub energies: Vec<EnergyPoint>,
    /// K_c, if the largest fragment decreases anywhere on the grid.
    pub critical_energy: Option<CriticalEnergy>,
    /// F(m) at the energy nearest K_c and at the highest energy.
    pub mass_distributions: Vec<MassAnalysis>,
    /// Broken-bond maps at the energy nearest K_c and at the highest energy.
    pub maps: Vec<MapEntry>,
    /// Crack-plane classes per energy.
    pub crack_planes: Vec<CrackPlanePoint>,
    /// The breakage forces and their Weibull fit, for a sample of crushing tests (whose runs
    /// have no energy, so every impact statistic above is empty).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strength: Option<StrengthAnalysis>,
}

impl SampleAnalysis {
    /// The mass distribution at `which`, if computed.
    pub fn mass(&self, which: EnergyChoice) -> Option<&MassAnalysis> {
        self.mass_distributions.iter().find(|m| m.which == which)
    }
}

/// The constants of the methods, recorded with the results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Methods {
    /// K_c estimator, in words.
    pub critical_energy: &'static str,
    /// Bootstrap resamples for K_c.
    pub bootstrap_resamples: usize,
    /// Bootstrap seed.
    pub bootstrap_seed: u64,
    /// m_1st / M below which a realization counts as fragmented.
    pub fragmented_below: f64,
    /// F(m), in words.
    pub mass_distribution: &'static str,
    /// Logarithmic bins per decade of F(m).
    pub bins_per_decade: u32,
    /// Upper mass of the power-law fit, m / M.
    pub power_law_max_mass: f64,
    /// Fixed tau of the Åström fit.
    pub astrom_fixed_tau: f64,
    /// Åström fit, in words.
    pub astrom_fit: &'static str,
    /// When a fit counts as failed, in words.
    pub fit_rule: &'static str,
    /// Broken-bond maps, in words.
    pub broken_bond_map: &'static str,
    /// Cells per side of a broken-bond map.
    pub map_bins: usize,
    /// Meridional: normal elevation below this, degrees.
    pub meridional_max_elevation_deg: f64,
    /// Azimuthal: normal elevation above this, degrees.
    pub azimuthal_min_elevation_deg: f64,
    /// Weibull fit of the crushing tests' breakage forces, in words.
    pub breakage_force_fit: &'static str,
}

impl Default for Methods {
    fn default() -> Self {
        Self {
            critical_energy: "energy of the steepest descent of <m_1st>(K): vertex of the \
                parabola through the finite-difference descent rates -d<m_1st>/dK (at interval \
                midpoints) of the steepest grid interval and its two neighbors; uncertainty \
                max(bootstrap sd over realizations, spacing of the steepest interval)",
            bootstrap_resamples: BOOTSTRAP_RESAMPLES,
            bootstrap_seed: BOOTSTRAP_SEED,
            fragmented_below: FRAGMENTED_BELOW,
            mass_distribution: "all fragments (largest included, the paper's convention), \
                logarithmic bins, count / (bin width x realizations); fits use non-empty bins at \
                least three element masses wide",
            bins_per_decade: BINS_PER_DECADE,
            power_law_max_mass: POWER_LAW_MAX_MASS,
            astrom_fixed_tau: TAU_3D,
            astrom_fit: "Levenberg-Marquardt on sqrt(count)(ln F_model - ln F), bin-averaged \
                model; parameters ln C, logit beta, 1/m0 - 1, 1/m1 - 1 (absolute values, so m0 \
                and m1 lie in (0, 1]), tau; covariance chi2/dof (J^T J)^-1",
            fit_rule: "a fit is failed, and not drawn, when its covariance is singular or a \
                parameter's standard error is not below its magnitude (power law: tau; Åström: \
                C, beta, 1 - beta, m0, m1 and a free tau)",
            broken_bond_map: "each broken bond at its initial position (its midpoint at t = 0, \
                in the sample as launched: turned by the orientation, centred on the impact axis \
                z) projected on the x-y plane; square cells over +-R, R the largest distance of \
                such a position from the axis among the sample's breaks; each break spread by a \
                Gaussian of one bond spacing (4/3 pi R^3 / bonds)^(1/3), integrated over the \
                cells; probability per cell",
            map_bins: MAP_BINS,
            meridional_max_elevation_deg: MERIDIONAL_MAX_ELEVATION_DEG,
            azimuthal_min_elevation_deg: AZIMUTHAL_MIN_ELEVATION_DEG,
            breakage_force_fit: "two-parameter Weibull law P(F) = 1 - exp(-(F / F_0)^m) by \
                maximum likelihood; a test that did not break (gave_way, max_displacement) is \
                right-censored at its peak force; standard errors from the observed information \
                in (m, ln F_0); plotting positions (i - 0.3) / (n + 0.4) of Johnson's adjusted \
                ranks; strength scale 2.8 F_0 / (pi d^2) (Hiramatsu-Oka), d the mean height \
                between the platens",
        }
    }
}

/// The ensemble analysis, as written to `analysis.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    /// Per sample, in order of first appearance in the records.
    pub samples: Vec<SampleAnalysis>,
    /// Files written, relative to the output folder.
    pub files: Vec<String>,
    /// What was skipped or failed, and why.
    pub notes: Vec<String>,
    /// The methods' constants.
    pub methods: Methods,
}

/// Reduces one sample's records.
pub fn analyze_sample(group: &SampleGroup, notes: &mut Vec<String>) -> SampleAnalysis {
    let name = &group.sample;
    let records: Vec<&RunRecord> = group.records().collect();
    if let Some(strength) = strength(&records) {
        if let FitOutcome::Failed { reason } = &strength.weibull {
            notes.push(format!(
                "{name}: Weibull fit of the breakage force failed: {reason}"
            ));
        }
        if strength.unusable > 0 {
            notes.push(format!(
                "{name}: {} crushing tests left out: their peak force is not a finite positive \
                 number",
                strength.unusable
            ));
        }
        if strength.censored > 0 {
            notes.push(format!(
                "{name}: {} of {} crushing tests did not break (gave way or reached the maximum \
                 displacement); the fit takes their peaks as censored",
                strength.censored, strength.tests
            ));
        }
        return SampleAnalysis {
            sample: name.clone(),
            kind: group.kind.clone(),
            runs: records.len(),
            single_element_mass: single_element_mass(group.records()),
            energies: Vec::new(),
            critical_energy: None,
            mass_distributions: Vec::new(),
            maps: Vec::new(),
            crack_planes: Vec::new(),
            strength: Some(strength),
        };
    }
    let energies = energy_points(group);
    let kc = critical_energy(group);
    if kc.is_none() {
        notes.push(format!(
            "{name}: no K_c ({} energies; <m_1st> must decrease between two of them); F(m) \
             and the map at K_c are skipped",
            energies.len()
        ));
    }
    let m_single = single_element_mass(group.records());
    let half_width = map_half_width(group.records());
    let n_bonds = group.records().map(|r| r.n_bonds).max().unwrap_or(0);
    let kernel = bond_spacing(half_width, n_bonds);
    let mapped = has_initial_positions(group.records());
    if !mapped && group.records().any(|r| !r.breaks.is_empty()) {
        notes.push(format!(
            "{name}: the broken bonds carry no initial positions (a campaign database of layout \
             1); no broken-bond maps"
        ));
    }
    let mut chosen = Vec::new();
    if let Some(i) = kc.and_then(|kc| group.nearest_energy(kc.kc_j)) {
        chosen.push((EnergyChoice::NearKc, i));
    }
    if !group.by_energy.is_empty() {
        chosen.push((EnergyChoice::Highest, group.by_energy.len() - 1));
    }
    let mut mass_distributions = Vec::new();
    let mut maps = Vec::new();
    for (which, i) in chosen {
        let (k, runs) = &group.by_energy[i];
        let dist = m_single.and_then(|ms| mass_distribution(runs, *k, ms));
        match dist {
            Some(distribution) => {
                let power_law = fit_power_law(&distribution, POWER_LAW_MAX_MASS);
                let astrom =
                    |tau| (which == EnergyChoice::Highest).then(|| fit_astrom(&distribution, tau));
                let (astrom_fixed_tau, astrom_free_tau) = (astrom(Some(TAU_3D)), astrom(None));
                for (fit, label) in [
                    (Some(&power_law).and_then(fit_reason), "power law"),
                    (
                        astrom_fixed_tau.as_ref().and_then(fit_reason),
                        "Åström (tau fixed)",
                    ),
                    (
                        astrom_free_tau.as_ref().and_then(fit_reason),
                        "Åström (tau free)",
                    ),
                ] {
                    if let Some(reason) = fit {
                        notes.push(format!("{name}: {label} fit at K = {k} J failed: {reason}"));
                    }
                }
                mass_distributions.push(MassAnalysis {
                    which,
                    distribution,
                    power_law,
                    astrom_fixed_tau,
                    astrom_free_tau,
                });
            }
            None => notes.push(format!("{name}: no fragment masses at K = {k} J; no F(m)")),
        }
        if !mapped {
            continue;
        }
        match broken_bond_map(runs, *k, half_width, MAP_BINS, kernel) {
            Some(map) => maps.push(MapEntry { which, map }),
            None => notes.push(format!("{name}: no broken bonds at K = {k} J; no map")),
        }
    }
    SampleAnalysis {
        sample: name.clone(),
        kind: group.kind.clone(),
        runs: group.records().count(),
        single_element_mass: m_single,
        energies,
        critical_energy: kc,
        mass_distributions,
        maps,
        crack_planes: crack_planes_vs_energy(group),
        strength: None,
    }
}

fn fit_reason<T>(f: &FitOutcome<T>) -> Option<String> {
    match f {
        FitOutcome::Ok(_) => None,
        FitOutcome::Failed { reason } => Some(reason.clone()),
    }
}

/// Analyses `records` (any number of samples) and writes the CSV tables, the figures (PNG and
/// SVG) and `analysis.json` into `out_dir` (created if missing). Degenerate input (no records,
/// one energy, no fragments) gives notes and skipped figures, not an error; only I/O fails.
pub fn write_analysis(records: &[RunRecord], out_dir: &Path) -> Result<Analysis> {
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    let mut notes = Vec::new();
    let (groups, dropped) = group_by_sample(records);
    if dropped > 0 {
        notes.push(format!(
            "{dropped} records with a non-finite energy left out"
        ));
    }
    if groups.is_empty() {
        notes.push("no records to analyse".to_string());
    }
    let samples: Vec<SampleAnalysis> = groups
        .iter()
        .map(|g| analyze_sample(g, &mut notes))
        .collect();
    let mut files = tables::write_tables(&samples, out_dir)?;
    files.extend(figures::write_figures(&samples, out_dir, &mut notes));
    files.push("analysis.json".to_string());
    let analysis = Analysis {
        samples,
        files,
        notes,
        methods: Methods::default(),
    };
    let path = out_dir.join("analysis.json");
    let json = serde_json::to_string_pretty(&analysis)
        .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
    std::fs::write(&path, json).map_err(|e| Error::io(&path, e))?;
    Ok(analysis)
}
