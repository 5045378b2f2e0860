//! The fragment mass distribution F(m) (MODEL.md section 4): a histogram of fragment masses
//! m / M in logarithmic bins, divided by the bin width and by the number of realizations, so
//! that the integral of F over a mass range is the mean number of fragments per realization in
//! it.
//!
//! Convention: every fragment counts, the largest included, as in the paper's Figs. 6 and 7
//! (its peak near m = 1/2 at K_c is the two large halves). Bin edges are 10^(k / b) for integer
//! k with b = [`BINS_PER_DECADE`], the same grid for every sample and energy. The mass of one
//! element (the smallest fragment in the sample's records) makes the low-mass end discrete: a
//! bin narrower than one element holds at most one possible cluster size, so its count per width
//! is a lattice artefact, and a bin a few elements wide holds a varying number of cluster sizes
//! (with b = 5 the bins 1.5 to 3.7 elements wide hold 1, 3 and 3 sizes). Fits use only bins at
//! least [`FIT_MIN_BIN_WIDTH_ELEMENTS`] = 3 elements wide ([`MassBin::resolves_discreteness`]),
//! which puts them above about five element masses. On the synthetic whole-element campaign of
//! the analysis tests this lowers the power-law chi^2 per degree of freedom from about 20 (one
//! element wide) to about 3, with tau within its standard error.

use serde::Serialize;

use super::ensemble::RunRecord;

/// Logarithmic bins per decade of mass.
pub const BINS_PER_DECADE: u32 = 5;

/// Narrowest bin used by the fits, in single-element masses.
pub const FIT_MIN_BIN_WIDTH_ELEMENTS: f64 = 3.0;

/// One logarithmic mass bin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MassBin {
    /// Lower edge, m / M.
    pub lo: f64,
    /// Upper edge, m / M.
    pub hi: f64,
    /// Geometric centre sqrt(lo hi), m / M.
    pub center: f64,
    /// Fragments in the bin, all realizations together.
    pub count: u64,
    /// F = count / (width n_realizations), fragments per unit m / M per realization.
    pub f: f64,
    /// Poisson standard error of F: sqrt(count) / (width n_realizations).
    pub f_se: f64,
}

impl MassBin {
    /// Bin width, m / M.
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }

    /// Whether the bin is wide enough for the fits: at least [`FIT_MIN_BIN_WIDTH_ELEMENTS`]
    /// element masses, so that the discreteness of cluster sizes does not show in its count.
    pub fn resolves_discreteness(&self, single_element_mass: f64) -> bool {
        self.width() >= FIT_MIN_BIN_WIDTH_ELEMENTS * single_element_mass * (1.0 - 1e-9)
    }
}

/// F(m) of one sample at one energy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MassDistribution {
    /// Collision energy, J.
    pub energy_j: f64,
    /// Realizations averaged.
    pub realizations: usize,
    /// Fragments counted, all realizations together.
    pub fragments: usize,
    /// Mass of one element (smallest fragment of the sample), m / M.
    pub single_element_mass: f64,
    /// Bins per decade.
    pub bins_per_decade: u32,
    /// The bins, ascending, from the smallest to the largest fragment (empty ones included).
    pub bins: Vec<MassBin>,
}

/// Index k of the bin [10^(k/b), 10^((k+1)/b)) holding `m`.
fn bin_index(m: f64) -> i64 {
    // The small offset puts masses on an edge (1.0, 0.01) into the bin that starts there.
    (BINS_PER_DECADE as f64 * m.log10() + 1e-9).floor() as i64
}

fn edge(k: i64) -> f64 {
    10f64.powf(k as f64 / BINS_PER_DECADE as f64)
}

/// The smallest positive fragment mass over the records (the single-element mass), if any.
pub fn single_element_mass<'a>(records: impl IntoIterator<Item = &'a RunRecord>) -> Option<f64> {
    records
        .into_iter()
        .flat_map(|r| r.fragment_mass_fractions.iter().copied())
        .filter(|m| m.is_finite() && *m > 0.0)
        .min_by(f64::total_cmp)
}

/// F(m) over the given realizations of one energy; `None` without realizations or fragments.
pub fn mass_distribution(
    runs: &[&RunRecord],
    energy_j: f64,
    single_element_mass: f64,
) -> Option<MassDistribution> {
    let masses = runs
        .iter()
        .flat_map(|r| r.fragment_mass_fractions.iter().copied());
    mass_histogram(masses, runs.len(), energy_j, single_element_mass)
}

/// F(m) of the fragment masses `masses` (m / M; non-finite and non-positive ones are left out)
/// of `realizations` runs at one energy; `None` without realizations or fragments.
pub fn mass_histogram(
    masses: impl IntoIterator<Item = f64>,
    realizations: usize,
    energy_j: f64,
    single_element_mass: f64,
) -> Option<MassDistribution> {
    let masses: Vec<f64> = masses
        .into_iter()
        .filter(|m| m.is_finite() && *m > 0.0)
        .collect();
    if realizations == 0 || masses.is_empty() {
        return None;
    }
    let k_lo = masses.iter().map(|&m| bin_index(m)).min()?;
    let k_hi = masses.iter().map(|&m| bin_index(m)).max()?;
    let mut counts = vec![0u64; (k_hi - k_lo + 1) as usize];
    for &m in &masses {
        counts[(bin_index(m) - k_lo) as usize] += 1;
    }
    let n = realizations as f64;
    let bins = counts
        .iter()
        .enumerate()
        .map(|(i, &count)| {
            let k = k_lo + i as i64;
            let (lo, hi) = (edge(k), edge(k + 1));
            let norm = (hi - lo) * n;
            MassBin {
                lo,
                hi,
                center: (lo * hi).sqrt(),
                count,
                f: count as f64 / norm,
                f_se: (count as f64).sqrt() / norm,
            }
        })
        .collect();
    Some(MassDistribution {
        energy_j,
        realizations,
        fragments: masses.len(),
        single_element_mass,
        bins_per_decade: BINS_PER_DECADE,
        bins,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::ensemble_stats::tests::record;

    #[test]
    fn counts_per_width_and_realization() {
        let mut a = record("s", 50.0, 0, 0.5);
        a.fragment_mass_fractions = vec![0.5, 0.3, 0.01, 0.01, 0.001];
        let mut b = record("s", 50.0, 1, 0.9);
        b.fragment_mass_fractions = vec![1.0];
        let d = mass_distribution(&[&a, &b], 50.0, 0.001).unwrap();
        assert_eq!(d.fragments, 6);
        assert_eq!(d.bins.iter().map(|b| b.count).sum::<u64>(), 6);
        // 0.001 = 10^-3 starts the first bin, 1.0 starts the last one.
        assert!((d.bins[0].lo - 1e-3).abs() < 1e-15);
        assert!((d.bins.last().unwrap().lo - 1.0).abs() < 1e-12);
        assert_eq!(d.bins.len(), 16);
        let b01 = d.bins.iter().find(|b| (b.lo - 0.01).abs() < 1e-12).unwrap();
        assert_eq!(b01.count, 2);
        assert!((b01.f - 2.0 / (b01.width() * 2.0)).abs() < 1e-9);
        // Integral of F = fragments per realization.
        let integral: f64 = d.bins.iter().map(|b| b.f * b.width()).sum();
        assert!((integral - 3.0).abs() < 1e-12);
        // Widths 0.585 x 10^(k/5) mass units: 5.85e-3 >= 3e-3 at 0.01, 3.69e-3 at 6.3e-3, 2.3e-3
        // at 4e-3.
        assert!(!d.bins[0].resolves_discreteness(0.001));
        assert!(!d.bins[3].resolves_discreteness(0.001));
        assert!(d.bins[4].resolves_discreteness(0.001));
    }

    #[test]
    fn no_fragments_is_none() {
        let mut a = record("s", 50.0, 0, 0.5);
        a.fragment_mass_fractions.clear();
        assert!(mass_distribution(&[&a], 50.0, 1e-3).is_none());
        assert!(mass_distribution(&[], 50.0, 1e-3).is_none());
        assert_eq!(single_element_mass([&a]), None);
    }
}
