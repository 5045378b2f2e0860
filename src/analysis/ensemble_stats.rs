//! Ensemble averages over realizations (MODEL.md section 4): records grouped per sample and per
//! collision energy, each observable reduced to its mean and standard error.
//!
//! The standard error of a mean over n realizations is s / sqrt(n) with the unbiased sample
//! standard deviation s (n - 1 in the denominator); it is NaN for n = 1 (undefined, written as
//! `null` in JSON and `NaN` in CSV). Non-finite per-run values are left out of their observable's
//! mean (the count `n` is per observable).

use serde::Serialize;

use super::ensemble::RunRecord;

/// Threshold on m_1st / M between the damage regime (above) and the fragmentation regime
/// (below), MODEL.md section 4.
pub const FRAGMENTED_BELOW: f64 = 0.5;

/// A mean over realizations with its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanSe {
    /// Mean.
    pub mean: f64,
    /// Standard error of the mean (NaN for fewer than two values).
    pub se: f64,
    /// Number of finite values averaged.
    pub n: usize,
}

impl MeanSe {
    /// Mean and standard error of the finite values (mean NaN when there are none).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                se: f64::NAN,
                n,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let se = if n > 1 {
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            (var / n as f64).sqrt()
        } else {
            f64::NAN
        };
        Self { mean, se, n }
    }
}

/// The ensemble at one collision energy of one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyPoint {
    /// Collision energy K, J.
    pub energy_j: f64,
    /// Realizations at this energy.
    pub realizations: usize,
    /// <m_1st / M>.
    pub largest_fragment: MeanSe,
    /// <m_21> (m_2 / m_1 of the fragments other than the largest, over M).
    pub m21: MeanSe,
    /// Fraction of realizations in the fragmentation regime (m_1st / M < 1/2).
    pub fraction_fragmented: f64,
    /// Broken bonds per realization.
    pub broken_bonds: MeanSe,
    /// Broken bonds over initial bonds, per realization.
    pub broken_fraction: MeanSe,
}

/// The records of one sample, ordered by energy then realization.
#[derive(Debug, Clone)]
pub struct SampleGroup<'a> {
    /// Sample name.
    pub sample: String,
    /// Microstructure (the `kind` of its first record).
    pub kind: String,
    /// The distinct energies, ascending, each with its records.
    pub by_energy: Vec<(f64, Vec<&'a RunRecord>)>,
}

impl SampleGroup<'_> {
    /// All records of the sample.
    pub fn records(&self) -> impl Iterator<Item = &RunRecord> {
        self.by_energy.iter().flat_map(|(_, r)| r.iter().copied())
    }

    /// Index into `by_energy` of the energy closest to `k` (the lower one on a tie).
    pub fn nearest_energy(&self, k: f64) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (i, (e, _)) in self.by_energy.iter().enumerate() {
            let d = (e - k).abs();
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((i, d));
            }
        }
        best.map(|(i, _)| i)
    }
}

/// Groups records per sample (in order of first appearance) and per energy (ascending). Records
/// with a non-finite energy are dropped; their number is returned.
pub fn group_by_sample(records: &[RunRecord]) -> (Vec<SampleGroup<'_>>, usize) {
    let mut groups: Vec<SampleGroup> = Vec::new();
    let mut dropped = 0;
    for r in records {
        if !r.energy_j.is_finite() {
            dropped += 1;
            continue;
        }
        let g = match groups.iter_mut().position(|g| g.sample == r.sample) {
            Some(i) => &mut groups[i],
            None => {
                groups.push(SampleGroup {
                    sample: r.sample.clone(),
                    kind: r.kind.clone(),
                    by_energy: Vec::new(),
                });
                groups.last_mut().expect("just pushed")
            }
        };
        match g.by_energy.iter_mut().find(|(e, _)| *e == r.energy_j) {
            Some((_, v)) => v.push(r),
            None => g.by_energy.push((r.energy_j, vec![r])),
        }
    }
    for g in &mut groups {
        g.by_energy.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, v) in &mut g.by_energy {
            v.sort_by_key(|r| (r.realization, r.seed));
        }
    }
    (groups, dropped)
}

/// The ensemble averages at each energy of a sample.
pub fn energy_points(group: &SampleGroup) -> Vec<EnergyPoint> {
    group
        .by_energy
        .iter()
        .map(|(k, runs)| {
            let finite_m1: Vec<f64> = runs
                .iter()
                .map(|r| r.largest_fragment_mass_fraction)
                .filter(|m| m.is_finite())
                .collect();
            let fragmented = finite_m1.iter().filter(|&&m| m < FRAGMENTED_BELOW).count();
            EnergyPoint {
                energy_j: *k,
                realizations: runs.len(),
                largest_fragment: MeanSe::of(finite_m1.iter().copied()),
                m21: MeanSe::of(runs.iter().map(|r| r.m21)),
                fraction_fragmented: if finite_m1.is_empty() {
                    f64::NAN
                } else {
                    fragmented as f64 / finite_m1.len() as f64
                },
                broken_bonds: MeanSe::of(runs.iter().map(|r| r.broken_bonds as f64)),
                broken_fraction: MeanSe::of(
                    runs.iter()
                        .map(|r| r.broken_bonds as f64 / r.n_bonds as f64),
                ),
            }
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A record with the given sample, energy, realization and largest fragment.
    pub(crate) fn record(sample: &str, energy_j: f64, realization: u32, m1st: f64) -> RunRecord {
        RunRecord {
            sample: sample.to_string(),
            kind: "amorphous".to_string(),
            energy_j,
            realization,
            seed: realization as u64,
            mass_kg: 1e-2,
            n_bonds: 1000,
            broken_bonds: 10 * (realization as usize + 1),
            largest_fragment_mass_fraction: m1st,
            m21: 0.1,
            fragment_mass_fractions: vec![m1st, 1.0 - m1st],
            breaks: Vec::new(),
            crush: None,
        }
    }

    #[test]
    fn mean_and_standard_error() {
        let s = MeanSe::of([1.0, 2.0, 3.0, f64::NAN]);
        assert_eq!(s.n, 3);
        assert!((s.mean - 2.0).abs() < 1e-15);
        // s = 1, se = 1 / sqrt(3).
        assert!((s.se - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        assert!(MeanSe::of([4.0]).se.is_nan());
        assert!(MeanSe::of([]).mean.is_nan());
    }

    #[test]
    fn groups_per_sample_and_sorted_energy() {
        let recs = vec![
            record("b", 20.0, 1, 0.3),
            record("a", 10.0, 0, 0.9),
            record("b", 10.0, 0, 0.8),
            record("b", 20.0, 0, 0.6),
            record("a", f64::NAN, 0, 0.9),
        ];
        let (groups, dropped) = group_by_sample(&recs);
        assert_eq!(dropped, 1);
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[0].sample, "b");
        let energies: Vec<f64> = groups[0].by_energy.iter().map(|e| e.0).collect();
        assert_eq!(energies, vec![10.0, 20.0]);
        assert_eq!(groups[0].by_energy[1].1[0].realization, 0);
        let pts = energy_points(&groups[0]);
        assert_eq!(pts[1].realizations, 2);
        assert!((pts[1].fraction_fragmented - 0.5).abs() < 1e-15);
        assert!((pts[1].largest_fragment.mean - 0.45).abs() < 1e-15);
        assert!((pts[1].broken_bonds.mean - 15.0).abs() < 1e-12);
        assert_eq!(groups[0].nearest_energy(14.0), Some(0));
        assert_eq!(groups[0].nearest_energy(16.0), Some(1));
    }
}
