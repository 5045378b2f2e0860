//! The critical collision energy K_c (MODEL.md section 4): the energy of the steepest descent of
//! the ensemble-averaged largest fragment <m_1st>(K).
//!
//! Method (documented choice). On the sampled grid K_0 < K_1 < ... the finite-difference
//! slopes s_j = (<m_1st>_{j+1} - <m_1st>_j) / (K_{j+1} - K_j) belong to the interval midpoints
//! c_j = (K_j + K_{j+1}) / 2. The steepest interval j* maximises -s_j; K_c is then refined as
//! the vertex of the parabola through (c, -s) at j* - 1, j*, j* + 1 (Newton divided differences,
//! so unequal spacing is handled). With the steepest interval at the edge of the grid, K_c = c_j*
//! and the result is flagged `at_grid_edge`. The parabola is chosen over "where the interpolated
//! curve crosses 1/2" because MODEL.md and the paper define K_c by the maximum of the variation,
//! not by the level 1/2; the two coincide only for a symmetric transition. The crossing of 1/2 is
//! reported alongside (`half_crossing_j`), since the paper notes m_1st ~ 1/2 at K_c.
//!
//! Uncertainty: a bootstrap over realizations ([`BOOTSTRAP_RESAMPLES`] resamples; at each energy
//! the realizations are drawn with replacement, and the estimator is re-run on the resampled
//! means) with a fixed-seed xoshiro256++ stream ([`BOOTSTRAP_SEED`]), so it is deterministic; the
//! reported uncertainty is the larger of the bootstrap standard deviation and the width of the
//! steepest grid interval.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;

use super::ensemble_stats::SampleGroup;

/// Bootstrap resamples of the realizations.
pub const BOOTSTRAP_RESAMPLES: usize = 1000;

/// Seed of the bootstrap random stream.
pub const BOOTSTRAP_SEED: u64 = 0x4b43_b007_5eed;

/// The steepest descent of a curve on a grid, refined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteepestDescent {
    /// Refined energy of the steepest descent, J.
    pub energy_j: f64,
    /// The steepest grid interval [K_j*, K_j*+1], J.
    pub interval_j: [f64; 2],
    /// Its finite-difference slope d<m_1st>/dK, 1/J (negative for a descent).
    pub slope_per_j: f64,
    /// Whether the steepest interval is the first or last of the grid (no parabola).
    pub at_grid_edge: bool,
}

/// The critical energy of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CriticalEnergy {
    /// K_c, J.
    pub kc_j: f64,
    /// Reported uncertainty: max(bootstrap standard deviation, grid spacing), J.
    pub uncertainty_j: f64,
    /// Standard deviation of the bootstrap estimates, J.
    pub bootstrap_sd_j: f64,
    /// Bootstrap resamples that gave an estimate.
    pub bootstrap_resamples: usize,
    /// Width of the steepest grid interval, J.
    pub grid_spacing_j: f64,
    /// The steepest descent on the measured means.
    pub steepest: SteepestDescent,
    /// Energy where the linearly interpolated <m_1st> first falls below 1/2, J (if it does).
    pub half_crossing_j: Option<f64>,
}

/// Steepest descent of `y(k)` (k ascending; non-finite y are skipped); `None` with fewer than
/// two finite points or when y never decreases.
pub fn steepest_descent(k: &[f64], y: &[f64]) -> Option<SteepestDescent> {
    let pts: Vec<(f64, f64)> = k
        .iter()
        .zip(y)
        .filter(|(k, y)| k.is_finite() && y.is_finite())
        .map(|(&k, &y)| (k, y))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    // Descent rate -dy/dk at the interval midpoints.
    let c: Vec<f64> = pts.windows(2).map(|w| 0.5 * (w[0].0 + w[1].0)).collect();
    let d: Vec<f64> = pts
        .windows(2)
        .map(|w| -(w[1].1 - w[0].1) / (w[1].0 - w[0].0))
        .collect();
    let mut j = 0;
    for (i, &di) in d.iter().enumerate() {
        if di > d[j] {
            j = i;
        }
    }
    if d[j] <= 0.0 || !d[j].is_finite() {
        return None;
    }
    let at_grid_edge = j == 0 || j + 1 == d.len();
    let energy_j = if at_grid_edge {
        c[j]
    } else {
        parabola_vertex([c[j - 1], c[j], c[j + 1]], [d[j - 1], d[j], d[j + 1]])
    };
    Some(SteepestDescent {
        energy_j,
        interval_j: [pts[j].0, pts[j + 1].0],
        slope_per_j: -d[j],
        at_grid_edge,
    })
}

/// Vertex of the parabola through three points whose middle one is the highest (x ascending),
/// clamped to [x0, x2].
fn parabola_vertex(x: [f64; 3], y: [f64; 3]) -> f64 {
    let f01 = (y[1] - y[0]) / (x[1] - x[0]);
    let f12 = (y[2] - y[1]) / (x[2] - x[1]);
    let f012 = (f12 - f01) / (x[2] - x[0]);
    if f012 >= 0.0 || !f012.is_finite() {
        return x[1];
    }
    (0.5 * (x[0] + x[1]) - f01 / (2.0 * f012)).clamp(x[0], x[2])
}

/// Where the linear interpolation of y(k) first falls below `level`.
pub fn level_crossing(k: &[f64], y: &[f64], level: f64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = k
        .iter()
        .zip(y)
        .filter(|(k, y)| k.is_finite() && y.is_finite())
        .map(|(&k, &y)| (k, y))
        .collect();
    pts.windows(2).find_map(|w| {
        let ((k0, y0), (k1, y1)) = (w[0], w[1]);
        (y0 >= level && y1 < level).then(|| k0 + (y0 - level) / (y0 - y1) * (k1 - k0))
    })
}

/// K_c of a sample from its records' largest fragments, with the bootstrap uncertainty drawn
/// from a stream seeded with `seed`.
pub fn critical_energy_seeded(group: &SampleGroup, seed: u64) -> Option<CriticalEnergy> {
    let k: Vec<f64> = group.by_energy.iter().map(|(k, _)| *k).collect();
    let values: Vec<Vec<f64>> = group
        .by_energy
        .iter()
        .map(|(_, runs)| {
            runs.iter()
                .map(|r| r.largest_fragment_mass_fraction)
                .filter(|m| m.is_finite())
                .collect()
        })
        .collect();
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let means: Vec<f64> = values.iter().map(|v| mean(v)).collect();
    let steepest = steepest_descent(&k, &means)?;

    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut estimates = Vec::with_capacity(BOOTSTRAP_RESAMPLES);
    let mut resampled = vec![0.0; k.len()];
    for _ in 0..BOOTSTRAP_RESAMPLES {
        for (m, v) in resampled.iter_mut().zip(&values) {
            *m = if v.is_empty() {
                f64::NAN
            } else {
                (0..v.len())
                    .map(|_| v[rng.random_range(0..v.len())])
                    .sum::<f64>()
                    / v.len() as f64
            };
        }
        if let Some(s) = steepest_descent(&k, &resampled) {
            estimates.push(s.energy_j);
        }
    }
    let bootstrap_sd_j = if estimates.len() > 1 {
        let m = estimates.iter().sum::<f64>() / estimates.len() as f64;
        (estimates.iter().map(|e| (e - m).powi(2)).sum::<f64>() / (estimates.len() - 1) as f64)
            .sqrt()
    } else {
        f64::NAN
    };
    let grid_spacing_j = steepest.interval_j[1] - steepest.interval_j[0];
    Some(CriticalEnergy {
        kc_j: steepest.energy_j,
        uncertainty_j: if bootstrap_sd_j.is_finite() {
            bootstrap_sd_j.max(grid_spacing_j)
        } else {
            grid_spacing_j
        },
        bootstrap_sd_j,
        bootstrap_resamples: estimates.len(),
        grid_spacing_j,
        steepest,
        half_crossing_j: level_crossing(&k, &means, 0.5),
    })
}

/// K_c of a sample with the project's fixed bootstrap seed [`BOOTSTRAP_SEED`].
pub fn critical_energy(group: &SampleGroup) -> Option<CriticalEnergy> {
    critical_energy_seeded(group, BOOTSTRAP_SEED)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::ensemble_stats::group_by_sample;
    use crate::analysis::ensemble_stats::tests::record;
    use rand_distr::{Distribution, Normal};

    fn sigmoid(k: f64, k0: f64, w: f64) -> f64 {
        1.0 - 1.0 / (1.0 + (-(k - k0) / w).exp())
    }

    /// 30 realizations per energy on 30, 35, ..., 100 J, each the sigmoid plus Gaussian noise.
    fn noisy_records(k0: f64, w: f64, noise: f64, seed: u64) -> Vec<crate::analysis::RunRecord> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let normal = Normal::new(0.0, noise).unwrap();
        let mut recs = Vec::new();
        for i in 0..15 {
            let k = 30.0 + 5.0 * i as f64;
            for r in 0..30 {
                let m = sigmoid(k, k0, w) + normal.sample(&mut rng);
                recs.push(record("s", k, r, m));
            }
        }
        recs
    }

    #[test]
    fn parabola_vertex_of_an_exact_parabola() {
        // y = -(x - 2.3)^2 at unequal abscissae.
        let x = [1.0, 2.0, 4.0];
        let y = x.map(|x: f64| -(x - 2.3).powi(2));
        assert!((parabola_vertex(x, y) - 2.3).abs() < 1e-12);
    }

    #[test]
    fn noiseless_symmetric_sigmoid_is_exact_and_off_grid_is_close() {
        let k: Vec<f64> = (0..15).map(|i| 30.0 + 5.0 * i as f64).collect();
        // Midpoint on a grid point: the three slopes are symmetric about it.
        let y: Vec<f64> = k.iter().map(|&k| sigmoid(k, 65.0, 4.0)).collect();
        let s = steepest_descent(&k, &y).unwrap();
        assert!((s.energy_j - 65.0).abs() < 1e-9, "{}", s.energy_j);
        // Off the grid, the parabola must do better than the grid spacing of 5 J.
        let y: Vec<f64> = k.iter().map(|&k| sigmoid(k, 61.3, 4.0)).collect();
        let s = steepest_descent(&k, &y).unwrap();
        assert!((s.energy_j - 61.3).abs() < 0.5, "{}", s.energy_j);
        assert!(!s.at_grid_edge);
        assert!(s.slope_per_j < 0.0);
        let half = level_crossing(&k, &y, 0.5).unwrap();
        assert!((half - 61.3).abs() < 0.2, "{half}");
    }

    #[test]
    fn recovers_the_midpoint_of_a_noisy_sigmoid() {
        // Noise 0.05 per realization, 30 realizations: 0.009 on each mean, about 4% of the
        // largest secant slope over 5 J. The bootstrap spread measured here is 0.39 J
        // (estimate 61.38 J), so a tolerance of 1 J (one fifth of the grid spacing, 2.5
        // bootstrap deviations)
        // tests the refinement beyond the grid.
        let recs = noisy_records(61.3, 4.0, 0.05, 11);
        let (groups, _) = group_by_sample(&recs);
        let kc = critical_energy(&groups[0]).unwrap();
        eprintln!(
            "K_c = {} (sd {}, half crossing {:?})",
            kc.kc_j, kc.bootstrap_sd_j, kc.half_crossing_j
        );
        assert!((kc.kc_j - 61.3).abs() < 1.0, "{kc:?}");
        assert!(kc.bootstrap_sd_j > 0.0 && kc.bootstrap_sd_j < 2.0, "{kc:?}");
        assert_eq!(kc.grid_spacing_j, 5.0);
        assert_eq!(kc.uncertainty_j, 5.0);
        assert_eq!(kc.bootstrap_resamples, BOOTSTRAP_RESAMPLES);
    }

    #[test]
    fn bootstrap_is_deterministic() {
        let recs = noisy_records(61.3, 4.0, 0.05, 3);
        let (groups, _) = group_by_sample(&recs);
        let a = critical_energy(&groups[0]).unwrap();
        let b = critical_energy(&groups[0]).unwrap();
        assert_eq!(a, b);
        let c = critical_energy_seeded(&groups[0], 12345).unwrap();
        assert_eq!(a.kc_j, c.kc_j);
        assert_ne!(a.bootstrap_sd_j, c.bootstrap_sd_j);
    }

    #[test]
    fn degenerate_curves_give_none_or_the_edge() {
        assert!(steepest_descent(&[10.0], &[1.0]).is_none());
        assert!(steepest_descent(&[10.0, 20.0], &[0.5, 0.9]).is_none());
        assert!(steepest_descent(&[10.0, 20.0], &[f64::NAN, 0.9]).is_none());
        let s = steepest_descent(&[10.0, 20.0, 30.0], &[1.0, 0.2, 0.1]).unwrap();
        assert!(s.at_grid_edge);
        assert_eq!(s.energy_j, 15.0);
    }
}
