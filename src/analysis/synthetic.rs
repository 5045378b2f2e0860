//! Tests of [`super::write_analysis`] on synthetic campaigns: three samples with a sigmoid
//! largest-fragment curve, power-law fragment masses quantised to whole elements, and isotropic
//! breaks of bonds that sat in a ball and broke in flight; plus degenerate inputs.

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::figures::{CRACK_PLANES, FIG3, FIG5, FIG6, FIG7, FIG8};
use super::tables::{
    CRACK_PLANES_CSV, CRITICAL_ENERGY_CSV, FIG3_CSV, FIG5_CSV, FIG6_CSV, FIG7_CSV, FIG8_CSV,
    FITS_CSV,
};
use super::{BreakRecord, FragmentStats, RunRecord, write_analysis};
use crate::specimen::BondLabel;

/// Elements per synthetic sample (single-element mass 1e-4).
const ELEMENTS: f64 = 10_000.0;

fn synthetic_run(
    sample: &str,
    kind: &str,
    k0: f64,
    k: f64,
    r: u32,
    rng: &mut Xoshiro256PlusPlus,
) -> RunRecord {
    let w = 6.0;
    let noise = 0.08 * (rng.random::<f64>() - 0.5);
    let m1st = (1.0 - 1.0 / (1.0 + (-(k - k0) / w).exp()) + noise).clamp(0.05, 1.0);
    let mut masses = vec![(m1st * ELEMENTS).round() / ELEMENTS];
    let mut left = 1.0 - masses[0];
    while left > 0.5 / ELEMENTS {
        // Power law tau = 1.7 on [1, 500] elements, whole elements.
        let a: f64 = 1.0 - 1.7;
        let u = rng.random::<f64>();
        let n = (1.0 + u * (500f64.powf(a) - 1.0)).powf(1.0 / a).round();
        let m = (n / ELEMENTS).min(left).max(1.0 / ELEMENTS);
        masses.push(m);
        left -= m;
    }
    masses.sort_by(|a, b| b.total_cmp(a));
    let stats = FragmentStats::from_fractions(masses.iter().copied());
    let broken = (20.0 * k) as usize + rng.random_range(0..50);
    let breaks = (0..broken)
        .map(|i| {
            let dir = DVec3::new(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            );
            // Where the bond sat: in a 4 mm ball, every other one on the crack plane y = 0; where it broke: up to 30 mm away, as in a flying fragment.
            let initial = loop {
                let p = DVec3::new(
                    2.0 * rng.random::<f64>() - 1.0,
                    2.0 * rng.random::<f64>() - 1.0,
                    2.0 * rng.random::<f64>() - 1.0,
                );
                if p.length() <= 1.0 {
                    break 4e-3 * p;
                }
            };
            let initial = if i % 2 == 0 {
                DVec3::new(initial.x, 0.0, initial.z)
            } else {
                initial
            };
            let flight = 3e-2 * rng.random::<f64>() * dir.normalize_or_zero();
            BreakRecord {
                time_s: 1e-6 * i as f64,
                position: initial + flight,
                direction: dir,
                initial_position: Some(initial),
                label: BondLabel::Amorphous,
            }
        })
        .collect();
    RunRecord {
        sample: sample.to_string(),
        kind: kind.to_string(),
        energy_j: k,
        realization: r,
        seed: r as u64,
        mass_kg: 0.02,
        n_bonds: 60_000,
        broken_bonds: broken,
        largest_fragment_mass_fraction: stats.largest,
        m21: stats.m21,
        fragment_mass_fractions: masses,
        breaks,
        crush: None,
    }
}

/// Three samples, 30 to 150 J in steps of 10 J, 8 realizations.
pub(crate) fn synthetic_campaign() -> Vec<RunRecord> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(42);
    let mut recs = Vec::new();
    for (sample, kind, k0) in [
        ("crystalline-6mm", "crystalline", 58.0),
        ("amorphous-6mm", "amorphous", 86.0),
        ("multiphase-6mm", "multiphase", 72.0),
    ] {
        for i in 0..13 {
            let k = 30.0 + 10.0 * i as f64;
            for r in 0..8 {
                recs.push(synthetic_run(sample, kind, k0, k, r, &mut rng));
            }
        }
    }
    recs
}

fn first_line(path: &std::path::Path) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .next()
        .unwrap_or_default()
        .to_string()
}

#[test]
fn write_analysis_writes_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("analysis");
    let recs = synthetic_campaign();
    let a = write_analysis(&recs, &out).unwrap();
    assert_eq!(a.samples.len(), 3);
    for stem in [FIG3, FIG5, FIG6, FIG7, FIG8, CRACK_PLANES] {
        for ext in ["png", "svg"] {
            let name = format!("{stem}.{ext}");
            let len = std::fs::metadata(out.join(&name))
                .map(|m| m.len())
                .unwrap_or(0);
            assert!(len > 1000, "{name}: {len} bytes; notes {:?}", a.notes);
            assert!(a.files.contains(&name), "{name} not listed");
        }
    }
    for (csv, column) in [
        (FIG3_CSV, "m1st_over_M_se"),
        (FIG5_CSV, "K_over_Kc"),
        (FIG6_CSV, "F_per_run_per_unit_m_over_M"),
        (FIG7_CSV, "power_term_fixed_tau"),
        (FIG8_CSV, "x_lo_mm"),
        (CRACK_PLANES_CSV, "azimuthal_per_run_mean"),
        (CRITICAL_ENERGY_CSV, "Kc_uncertainty_J"),
        (FITS_CSV, "m0_over_M"),
    ] {
        let header = first_line(&out.join(csv));
        assert!(header.starts_with("sample,kind,"), "{csv}: {header}");
        assert!(header.contains(column), "{csv}: {header}");
        let rows = std::fs::read_to_string(out.join(csv))
            .unwrap()
            .lines()
            .count();
        assert!(rows > 3, "{csv} has {rows} lines");
        assert!(a.files.contains(&csv.to_string()));
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap();
    assert_eq!(json["samples"].as_array().unwrap().len(), 3);
    // The K_c ordering of the synthetic sigmoids comes back, each within its grid spacing.
    for (s, k0) in a.samples.iter().zip([58.0, 86.0, 72.0]) {
        let kc = s.critical_energy.unwrap();
        assert!((kc.kc_j - k0).abs() < 10.0, "{}: {kc:?}", s.sample);
        let pl = s.mass_distributions[0].power_law.ok().unwrap();
        assert!((pl.tau - 1.7).abs() < 0.2, "{}: {pl:?}", s.sample);
        assert_eq!(s.maps.len(), 2);
        // The maps span the 4 mm ball the bonds sat in, not the 30 mm their breaks reach: 3%
        // of a ball lies farther than 0.95 R from its axis, (1 - 0.95^2)^(3/2), so among the
        // sample's > 10^4 breaks some do (all miss with probability e^-300).
        for m in &s.maps {
            let r = m.map.half_width_m;
            assert!(r <= 4e-3 && r > 3.8e-3, "{}: half-width {r}", s.sample);
        }
    }
    assert!(
        a.notes.iter().all(|n| !n.contains("figure")),
        "{:?}",
        a.notes
    );
    for f in &a.files {
        assert!(
            std::fs::metadata(out.join(f)).unwrap().len() > 0,
            "{f} is empty"
        );
    }
    assert_eq!(a.files.len(), 6 * 2 + 8 + 1, "{:?}", a.files);
}

#[test]
fn degenerate_input_does_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    // No records at all.
    let a = write_analysis(&[], &dir.path().join("empty")).unwrap();
    assert!(a.samples.is_empty() && !a.notes.is_empty());
    assert!(dir.path().join("empty/analysis.json").exists());

    // One energy, one realization, no fragments, no breaks, NaN observables.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut r = synthetic_run("lonely", "crystalline", 50.0, 40.0, 0, &mut rng);
    r.fragment_mass_fractions.clear();
    r.breaks.clear();
    r.largest_fragment_mass_fraction = f64::NAN;
    r.m21 = f64::NAN;
    let mut nan_energy = r.clone();
    nan_energy.energy_j = f64::NAN;
    let out = dir.path().join("one");
    let a = write_analysis(&[r.clone(), nan_energy], &out).unwrap();
    assert_eq!(a.samples.len(), 1);
    assert!(a.samples[0].critical_energy.is_none());
    for stem in [FIG3, FIG5, FIG6, FIG7, FIG8, CRACK_PLANES] {
        assert!(
            a.notes
                .iter()
                .any(|n| n.contains(stem) && n.contains("skipped")),
            "{stem}: {:?}",
            a.notes
        );
    }
    assert!(out.join("analysis.json").exists() && out.join(FIG3_CSV).exists());

    // Finite but flat: one realization per energy, nothing breaks up, one fragment each.
    let flat: Vec<RunRecord> = (0..3)
        .map(|i| {
            let mut f = synthetic_run("flat", "amorphous", 1e9, 10.0 + i as f64, 0, &mut rng);
            f.fragment_mass_fractions = vec![1.0];
            f.largest_fragment_mass_fraction = 1.0;
            f.m21 = 0.0;
            f
        })
        .collect();
    let a = write_analysis(&flat, &dir.path().join("flat")).unwrap();
    assert!(a.samples[0].critical_energy.is_none());
    assert!(a.files.contains(&format!("{FIG3}.png")), "{:?}", a.notes);
    let fit = &a.samples[0].mass_distributions[0];
    assert!(fit.power_law.ok().is_none());
    assert!(fit.astrom_fixed_tau.as_ref().unwrap().ok().is_none());
}

#[test]
fn breaks_without_initial_positions_are_not_mapped() {
    // Records of a database that predates the initial midpoints: every statistic but the maps,
    // and a note that says why there are none.
    let mut recs = synthetic_campaign();
    for r in &mut recs {
        for b in &mut r.breaks {
            b.initial_position = None;
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let a = write_analysis(&recs, dir.path()).unwrap();
    for s in &a.samples {
        assert!(s.maps.is_empty(), "{}", s.sample);
        assert!(s.critical_energy.is_some() && !s.crack_planes.is_empty());
        assert!(
            a.notes
                .iter()
                .any(|n| n.starts_with(&s.sample) && n.contains("no initial positions")),
            "{}: {:?}",
            s.sample,
            a.notes
        );
    }
    assert!(!a.files.contains(&format!("{FIG8}.png")));
    assert!(
        a.notes
            .iter()
            .any(|n| n.contains(FIG8) && n.contains("skipped"))
    );
}
