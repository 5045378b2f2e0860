//! Quenched disorder: per-bond breaking thresholds drawn from Weibull distributions
//! (MODEL.md section 1, "Quenched disorder").
//!
//! eps_th and theta_th are Weibull variates with shape m and scale lambda,
//! P(X <= x) = 1 - exp(-(x / lambda)^m); the mean is lambda Gamma(1 + 1/m). The table values are
//! the scales, or the means (`beams.threshold_values = "mean"`, lambda = value / Gamma(1 + 1/m)).
//! Independent draws (the default) take two variates per bond; shared draws
//! (`beams.threshold_draws = "shared"`) one unit-scale variate w per bond, eps_th = lambda_eps w
//! and theta_th = lambda_theta w, so a bond weak in tension is as weak in bending.
//! Draws come from one Xoshiro256++ stream seeded by the realization seed, in bond order
//! (strain then bending for each bond), so a seed fixes a realization completely.

use rand::SeedableRng;
use rand_distr::{Distribution, Weibull};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::params::{BeamParams, ThresholdDraws, ThresholdValues};
use crate::{Error, Result};

/// Weibull scales (the table values) and shape of the two thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThresholdLaw {
    /// Scale of eps_th.
    pub strain_scale: f64,
    /// Scale of theta_th, rad.
    pub bending_scale: f64,
    /// Shape m.
    pub shape: f64,
    /// One draw for both thresholds of a bond.
    pub shared: bool,
}

impl ThresholdLaw {
    /// The law of a bond material: its table thresholds read as scales or as means
    /// (lambda = mean / Gamma(1 + 1/m)), drawn independently or shared.
    pub fn of(beams: &BeamParams) -> Self {
        let per_scale = match beams.threshold_values {
            ThresholdValues::Scale => 1.0,
            ThresholdValues::Mean => 1.0 / gamma(1.0 + 1.0 / beams.weibull_shape),
        };
        Self {
            strain_scale: beams.strain_threshold * per_scale,
            bending_scale: beams.bending_threshold_deg.to_radians() * per_scale,
            shape: beams.weibull_shape,
            shared: beams.threshold_draws == ThresholdDraws::Shared,
        }
    }
}

/// Draws `(eps_th, theta_th)` for `n` bonds from the realization `seed`.
pub fn draw_thresholds(law: &ThresholdLaw, n: usize, seed: u64) -> Result<Vec<(f64, f64)>> {
    draw_thresholds_by_class(&[*law], &vec![0; n], seed)
}

/// Draws `(eps_th, theta_th)` for bonds of several materials: bond k follows
/// `laws[class[k]]`. One stream in bond order, strain then bending per bond, so a sample with
/// a single material gets the same draws as [`draw_thresholds`].
pub fn draw_thresholds_by_class(
    laws: &[ThresholdLaw],
    class: &[usize],
    seed: u64,
) -> Result<Vec<(f64, f64)>> {
    let dists = laws
        .iter()
        .map(|law| {
            let strain = Weibull::new(law.strain_scale, law.shape).map_err(|e| {
                Error::param("beams.strain_threshold", law.strain_scale, &e.to_string())
            })?;
            let bending = Weibull::new(law.bending_scale, law.shape).map_err(|e| {
                Error::param(
                    "beams.bending_threshold_deg",
                    law.bending_scale,
                    &e.to_string(),
                )
            })?;
            Ok((strain, bending))
        })
        .collect::<Result<Vec<_>>>()?;
    let units = laws
        .iter()
        .map(|law| {
            Weibull::new(1.0, law.shape)
                .map_err(|e| Error::param("beams.weibull_shape", law.shape, &e.to_string()))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    Ok(class
        .iter()
        .map(|&c| {
            if laws[c].shared {
                let w = units[c].sample(&mut rng);
                (laws[c].strain_scale * w, laws[c].bending_scale * w)
            } else {
                let (strain, bending) = &dists[c];
                (strain.sample(&mut rng), bending.sample(&mut rng))
            }
        })
        .collect())
}

/// Gamma function for x > 0 (Lanczos approximation, g = 7, relative error ~1e-15).
pub fn gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        std::f64::consts::PI / ((std::f64::consts::PI * x).sin() * gamma(1.0 - x))
    } else {
        let x = x - 1.0;
        let t = x + 7.5;
        let a = G[1..]
            .iter()
            .enumerate()
            .fold(G[0], |a, (k, g)| a + g / (x + k as f64 + 1.0));
        (2.0 * std::f64::consts::PI).sqrt() * t.powf(x + 0.5) * (-t).exp() * a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_known_values() {
        assert!((gamma(1.0) - 1.0).abs() < 1e-13);
        assert!((gamma(5.0) - 24.0).abs() < 1e-11);
        assert!((gamma(0.5) - std::f64::consts::PI.sqrt()).abs() < 1e-13);
    }

    #[test]
    fn weibull_moments_match_analytic() {
        // 1e5 draws, independent and shared: the sample mean and variance within 4 standard
        // errors of the law's, the errors from the law's own moments E[X^k] = lambda^k
        // Gamma(1 + k/m): sd / sqrt(n) for the mean (0.04% of it for m = 10), and
        // sqrt((mu_4 - sigma^4) / n) for the variance (about 0.6% of it).
        for shared in [false, true] {
            let law = ThresholdLaw {
                strain_scale: 0.02,
                bending_scale: 3.5f64.to_radians(),
                shape: 10.0,
                shared,
            };
            let n = 100_000;
            let draws = draw_thresholds(&law, n, 7).unwrap();
            let m = law.shape;
            let g = |k: f64| gamma(1.0 + k / m);
            for (k, scale) in [(0, law.strain_scale), (1, law.bending_scale)] {
                let xs: Vec<f64> = draws
                    .iter()
                    .map(|d| if k == 0 { d.0 } else { d.1 })
                    .collect();
                let mean = xs.iter().sum::<f64>() / n as f64;
                let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
                let mean_th = scale * g(1.0);
                let var_th = scale * scale * (g(2.0) - g(1.0).powi(2));
                let mu4 = scale.powi(4)
                    * (g(4.0) - 4.0 * g(3.0) * g(1.0) + 6.0 * g(2.0) * g(1.0).powi(2)
                        - 3.0 * g(1.0).powi(4));
                let se_mean = (var_th / n as f64).sqrt();
                let se_var = ((mu4 - var_th * var_th) / n as f64).sqrt();
                assert!(
                    (mean - mean_th).abs() < 4.0 * se_mean,
                    "shared {shared}: mean {mean} vs {mean_th} +- {se_mean}"
                );
                assert!(
                    (var - var_th).abs() < 4.0 * se_var,
                    "shared {shared}: var {var} vs {var_th} +- {se_var}"
                );
            }
            // Shared draws: each bond's two thresholds are its scales times one variate;
            // independent ones are uncorrelated (|r| within 4 / sqrt(n) of zero).
            let ratio = |d: &(f64, f64)| (d.0 / law.strain_scale) / (d.1 / law.bending_scale);
            let r = correlation(&draws);
            if shared {
                assert!(draws.iter().all(|d| (ratio(d) - 1.0).abs() < 1e-12));
            } else {
                assert!(r.abs() < 4.0 / (n as f64).sqrt(), "r = {r}");
            }
        }
    }

    fn correlation(d: &[(f64, f64)]) -> f64 {
        let n = d.len() as f64;
        let (ma, mb) = (
            d.iter().map(|x| x.0).sum::<f64>() / n,
            d.iter().map(|x| x.1).sum::<f64>() / n,
        );
        let cov: f64 = d.iter().map(|x| (x.0 - ma) * (x.1 - mb)).sum();
        let va: f64 = d.iter().map(|x| (x.0 - ma).powi(2)).sum();
        let vb: f64 = d.iter().map(|x| (x.1 - mb).powi(2)).sum();
        cov / (va * vb).sqrt()
    }

    #[test]
    fn same_seed_same_draws_other_seed_differs() {
        let law = ThresholdLaw {
            strain_scale: 0.02,
            bending_scale: 0.06,
            shape: 10.0,
            shared: false,
        };
        assert_eq!(
            draw_thresholds(&law, 100, 3).unwrap(),
            draw_thresholds(&law, 100, 3).unwrap()
        );
        assert_ne!(
            draw_thresholds(&law, 100, 3).unwrap(),
            draw_thresholds(&law, 100, 4).unwrap()
        );
    }
}
