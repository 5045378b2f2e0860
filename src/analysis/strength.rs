//! Granule strength from a campaign's crushing tests: the breakage forces of the realizations and
//! their two-parameter Weibull fit, as a lab reports a batch of granules.
//!
//! A test whose force dropped after bonds broke (`end_reason = force_drop`) gives a breakage
//! force F, its peak. A test that reached its maximum displacement, or in which the sample gave
//! way whole, carried its peak without breaking: its strength is only known to exceed the peak,
//! so it enters the fit as right-censored there, not as a breakage and not dropped (dropping it
//! would bias the strength low).
//!
//! The Weibull law P(F) = 1 - exp(-(F / F_0)^m) is fitted by maximum likelihood. With r
//! breakages F_i and every test's peak x_j (breakages and censored alike),
//!
//! ln L = r ln m + (m - 1) sum_i ln F_i - r m ln F_0 - sum_j (x_j / F_0)^m,
//!
//! whose maximum over F_0 is F_0^m = sum_j x_j^m / r; m is the root of
//!
//! r / m + sum_i ln F_i - r sum_j x_j^m ln x_j / sum_j x_j^m = 0,
//!
//! which decreases in m (found by bisection on ln m). The standard errors are those of the
//! observed information in (m, u = ln F_0) at the maximum, with z_j = (x_j / F_0)^m and
//! l_j = ln x_j - u: I = [[r / m^2 + sum z l^2, -m sum z l], [-m sum z l, m^2 r]],
//! se(F_0) = F_0 se(u). They are asymptotic; the maximum-likelihood modulus is biased high for
//! few realizations, so a modulus from ten tests is an estimate to a few tens of percent. A fit
//! needs two breakages of different force, and counts only when each parameter's standard error
//! is below its value ([`super::fits::check_determined`]).
//!
//! The plotting positions of the Weibull plot are median ranks, (i - 0.3) / (n + 0.4)
//! (Bernard), of Johnson's adjusted ranks, which step over the censored tests.
//! The strength scale is the Hiramatsu-Oka tensile strength of a sphere, sigma = 2.8 F / (pi
//! d^2), of F_0 and the mean height d of the samples between the platens.

use serde::Serialize;

use super::ensemble::{CrushRecord, RunRecord};
use super::fits::{FitOutcome, check_determined};

/// The `end_reason` of a test that broke.
pub const BROKE: &str = "force_drop";

/// One crushing test of a sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BreakageForce {
    /// Realization, 0-based.
    pub realization: u32,
    /// Its seed.
    pub seed: u64,
    /// Peak force on the upper platen, N.
    pub peak_force_n: f64,
    /// Platen travel at the peak, m.
    pub displacement_at_peak_m: f64,
    /// Work of the upper platen up to the peak, J.
    pub work_to_peak_j: f64,
    /// Why the test ended.
    pub end_reason: String,
    /// The sample did not break: its strength exceeds the peak.
    pub censored: bool,
    /// Plotting position of a breakage on the Weibull plot (None for a censored test).
    pub probability: Option<f64>,
}

/// The two-parameter Weibull law of the breakage force.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WeibullFit {
    /// Weibull modulus m.
    pub modulus: f64,
    /// Its standard error.
    pub modulus_se: f64,
    /// Characteristic force F_0 (breakage probability 1 - 1/e), N.
    pub scale_n: f64,
    /// Its standard error, N.
    pub scale_se_n: f64,
    /// Median force F_0 (ln 2)^(1/m), N.
    pub median_n: f64,
    /// ln L at the maximum.
    pub log_likelihood: f64,
}

/// The strength of one sample over its crushing tests.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrengthAnalysis {
    /// Tests analysed.
    pub tests: usize,
    /// Tests left out: their peak force is not a finite positive number.
    pub unusable: usize,
    /// Tests that broke.
    pub breakages: usize,
    /// Tests censored at their peak (no breakage).
    pub censored: usize,
    /// Every test, by ascending peak force.
    pub forces: Vec<BreakageForce>,
    /// Mean breakage force, N (NaN without breakages).
    pub mean_force_n: f64,
    /// Its sample standard deviation, N (NaN with fewer than two).
    pub sd_force_n: f64,
    /// Mean work to the peak of the breakages, J.
    pub mean_work_to_peak_j: f64,
    /// Mean m_1st / M after the tests that broke.
    pub mean_largest_fragment: f64,
    /// Mean height of the sample between the platens, m.
    pub diameter_m: f64,
    /// The Weibull fit.
    pub weibull: FitOutcome<WeibullFit>,
    /// Hiramatsu-Oka strength of F_0, 2.8 F_0 / (pi d^2), Pa (with a fit).
    pub strength_scale_pa: Option<f64>,
}

/// The strength analysis of a sample's crushing tests; `None` if no record is a crushing test.
pub fn strength(records: &[&RunRecord]) -> Option<StrengthAnalysis> {
    let crushed: Vec<(&RunRecord, &CrushRecord)> = records
        .iter()
        .filter_map(|r| r.crush.as_ref().map(|c| (*r, c)))
        .collect();
    if crushed.is_empty() {
        return None;
    }
    let mut tests: Vec<(&RunRecord, f64, bool)> = crushed
        .iter()
        .filter(|(_, c)| c.peak_force_n.is_finite() && c.peak_force_n > 0.0)
        .map(|(r, c)| (*r, c.peak_force_n, c.end_reason != BROKE))
        .collect();
    let unusable = crushed.len() - tests.len();
    // Breakages before censored tests of the same force, as the adjusted ranks assume.
    tests.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
    let peaks: Vec<(f64, bool)> = tests.iter().map(|t| (t.1, t.2)).collect();
    let positions = plotting_positions(&peaks);
    let forces: Vec<BreakageForce> = tests
        .iter()
        .zip(&positions)
        .map(|((r, f, censored), p)| {
            let c = r.crush.as_ref().expect("filtered to crushing tests");
            BreakageForce {
                realization: r.realization,
                seed: r.seed,
                peak_force_n: *f,
                displacement_at_peak_m: c.displacement_at_peak_m,
                work_to_peak_j: c.work_to_peak_j,
                end_reason: c.end_reason.clone(),
                censored: *censored,
                probability: *p,
            }
        })
        .collect();
    let broke: Vec<&BreakageForce> = forces.iter().filter(|f| !f.censored).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let f: Vec<f64> = broke.iter().map(|b| b.peak_force_n).collect();
    let mean_force_n = mean(&f);
    let sd_force_n = if f.len() > 1 {
        (f.iter().map(|x| (x - mean_force_n).powi(2)).sum::<f64>() / (f.len() - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    let work: Vec<f64> = broke.iter().map(|b| b.work_to_peak_j).collect();
    let m1: Vec<f64> = tests
        .iter()
        .filter(|t| !t.2)
        .map(|t| t.0.largest_fragment_mass_fraction)
        .collect();
    let heights: Vec<f64> = tests
        .iter()
        .filter_map(|t| t.0.crush.as_ref().map(|c| c.height_m))
        .filter(|h| h.is_finite() && *h > 0.0)
        .collect();
    let diameter_m = mean(&heights);
    let weibull = fit_weibull(&peaks);
    let strength_scale_pa = weibull
        .ok()
        .filter(|_| diameter_m.is_finite())
        .map(|w| 2.8 * w.scale_n / (std::f64::consts::PI * diameter_m * diameter_m));
    Some(StrengthAnalysis {
        unusable,
        tests: forces.len(),
        breakages: broke.len(),
        censored: forces.len() - broke.len(),
        mean_force_n,
        sd_force_n,
        mean_work_to_peak_j: mean(&work),
        mean_largest_fragment: mean(&m1),
        diameter_m,
        forces,
        weibull,
        strength_scale_pa,
    })
}

/// Median-rank plotting positions of the breakages among `tests` (force, censored), sorted by
/// force: Johnson's adjusted ranks, then Bernard's (rank - 0.3) / (n + 0.4).
pub fn plotting_positions(tests: &[(f64, bool)]) -> Vec<Option<f64>> {
    let n = tests.len() as f64;
    let mut rank = 0.0;
    tests
        .iter()
        .enumerate()
        .map(|(j, &(_, censored))| {
            if censored {
                return None;
            }
            let reverse = n - j as f64;
            rank += (n + 1.0 - rank) / (1.0 + reverse);
            Some((rank - 0.3) / (n + 0.4))
        })
        .collect()
}

/// The maximum-likelihood Weibull law of `tests` (force, censored); see the module doc.
pub fn fit_weibull(tests: &[(f64, bool)]) -> FitOutcome<WeibullFit> {
    let broke: Vec<f64> = tests.iter().filter(|t| !t.1).map(|t| t.0).collect();
    let r = broke.len() as f64;
    if broke.len() < 2 {
        return FitOutcome::failed(format!(
            "{} breakage{} among {} tests: a Weibull fit needs at least two",
            broke.len(),
            if broke.len() == 1 { "" } else { "s" },
            tests.len()
        ));
    }
    if tests.iter().any(|t| !(t.0.is_finite() && t.0 > 0.0)) {
        return FitOutcome::failed("a peak force is not a finite positive number");
    }
    let (lo, hi) = broke
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    if hi <= lo {
        return FitOutcome::failed(format!(
            "all {} breakage forces are equal ({lo:e} N): the modulus is unbounded",
            broke.len()
        ));
    }
    // Forces over the largest peak, censored ones included, so that x^m <= 1 at any m.
    let top = tests.iter().map(|t| t.0).fold(hi, f64::max);
    let ln_x: Vec<f64> = tests.iter().map(|t| (t.0 / top).ln()).collect();
    let sum_ln_broke: f64 = broke.iter().map(|x| (x / top).ln()).sum();
    let score = |m: f64| {
        let (mut s0, mut s1) = (0.0, 0.0);
        for &l in &ln_x {
            let w = (m * l).exp();
            s0 += w;
            s1 += w * l;
        }
        r / m + sum_ln_broke - r * s1 / s0
    };
    let (mut a, mut b) = (1e-3f64.ln(), 1e4f64.ln());
    if score(a.exp()) <= 0.0 || score(b.exp()) >= 0.0 {
        return FitOutcome::failed(format!(
            "no modulus in [1e-3, 1e4] maximises the likelihood of {} breakages",
            broke.len()
        ));
    }
    for _ in 0..200 {
        let mid = 0.5 * (a + b);
        if score(mid.exp()) > 0.0 {
            a = mid;
        } else {
            b = mid;
        }
        if b - a < 1e-14 {
            break;
        }
    }
    let m = (0.5 * (a + b)).exp();
    let s0: f64 = ln_x.iter().map(|l| (m * l).exp()).sum();
    let u = (s0 / r).ln() / m + top.ln();
    let (mut szl, mut szl2) = (0.0, 0.0);
    for t in tests {
        let l = t.0.ln() - u;
        let z = (m * l).exp();
        szl += z * l;
        szl2 += z * l * l;
    }
    let i_mm = r / (m * m) + szl2;
    let i_mu = -m * szl;
    let i_uu = m * m * r;
    let det = i_mm * i_uu - i_mu * i_mu;
    let scale = u.exp();
    let (modulus_se, scale_se_n) = if det > 0.0 {
        ((i_uu / det).sqrt(), scale * (i_mm / det).sqrt())
    } else {
        (f64::NAN, f64::NAN)
    };
    let log_likelihood = r * m.ln() + (m - 1.0) * broke.iter().map(|x| x.ln()).sum::<f64>()
        - r * m * u
        - tests
            .iter()
            .map(|t| ((t.0.ln() - u) * m).exp())
            .sum::<f64>();
    if let Err(reason) = check_determined(&[("m", m, modulus_se), ("F_0", scale, scale_se_n)]) {
        return FitOutcome::failed(reason);
    }
    FitOutcome::Ok(WeibullFit {
        modulus: m,
        modulus_se,
        scale_n: scale,
        scale_se_n,
        median_n: scale * std::f64::consts::LN_2.powf(1.0 / m),
        log_likelihood,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Weibull};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn draws(m: f64, f0: f64, n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let w = Weibull::new(f0, m).unwrap();
        (0..n).map(|_| w.sample(&mut rng)).collect()
    }

    #[test]
    fn a_large_weibull_sample_gives_back_its_law_within_the_asymptotic_errors() {
        let (m, f0, n) = (6.0, 50.0, 4000);
        let tests: Vec<(f64, bool)> = draws(m, f0, n, 11)
            .into_iter()
            .map(|x| (x, false))
            .collect();
        let fit = fit_weibull(&tests);
        let w = fit.ok().expect("a fit");
        // The asymptotic variances of a complete sample: 0.608 m^2 / n and 1.109 / (m^2 n) for
        // ln F_0 (the inverse Fisher information of the Weibull law).
        let se_m = (0.608 * m * m / n as f64).sqrt();
        let se_f0 = f0 * (1.109 / (m * m * n as f64)).sqrt();
        assert!((w.modulus_se / se_m - 1.0).abs() < 0.1, "{w:?} {se_m}");
        assert!((w.scale_se_n / se_f0 - 1.0).abs() < 0.1, "{w:?} {se_f0}");
        assert!((w.modulus - m).abs() < 4.0 * se_m, "{w:?}");
        assert!((w.scale_n - f0).abs() < 4.0 * se_f0, "{w:?}");
        assert!((w.median_n - f0 * 2f64.ln().powf(1.0 / m)).abs() < 4.0 * se_f0);
    }

    #[test]
    fn censoring_above_a_force_still_recovers_the_law() {
        // Type I censoring: every test above 52 N is stopped there, exp(-1.04^6) = 28% of them.
        let (m, f0, n, cut) = (6.0, 50.0, 4000, 52.0);
        let tests: Vec<(f64, bool)> = draws(m, f0, n, 12)
            .into_iter()
            .map(|x| if x > cut { (cut, true) } else { (x, false) })
            .collect();
        let censored = tests.iter().filter(|t| t.1).count();
        assert!(censored > n / 5, "{censored}");
        let w = *fit_weibull(&tests).ok().expect("a fit");
        assert!((w.modulus - m).abs() < 4.0 * w.modulus_se, "{w:?}");
        assert!((w.scale_n - f0).abs() < 4.0 * w.scale_se_n, "{w:?}");
        // Dropping the censored tests instead would put F_0 far below 50 N.
        let dropped: Vec<(f64, bool)> = tests.iter().copied().filter(|t| !t.1).collect();
        let biased = *fit_weibull(&dropped).ok().expect("a fit");
        assert!(biased.scale_n < f0 - 10.0 * w.scale_se_n, "{biased:?}");
    }

    #[test]
    fn the_score_vanishes_at_the_fit() {
        let tests = [
            (40.0, false),
            (52.0, false),
            (47.0, false),
            (61.0, true),
            (44.0, false),
        ];
        let w = *fit_weibull(&tests).ok().expect("a fit");
        let ll = |m: f64, f0: f64| {
            tests
                .iter()
                .map(|&(x, c)| {
                    let z = (x / f0).powf(m);
                    if c {
                        -z
                    } else {
                        m.ln() - f0.ln() + (m - 1.0) * (x / f0).ln() - z
                    }
                })
                .sum::<f64>()
        };
        assert!((ll(w.modulus, w.scale_n) - w.log_likelihood).abs() < 1e-9);
        for (dm, df) in [(1e-3, 0.0), (-1e-3, 0.0), (0.0, 1e-3), (0.0, -1e-3)] {
            let (m, f0) = (w.modulus * (1.0 + dm), w.scale_n * (1.0 + df));
            assert!(ll(m, f0) < w.log_likelihood, "({m}, {f0})");
        }
    }

    #[test]
    fn too_few_or_equal_breakages_fail_with_a_reason() {
        for (tests, needle) in [
            (vec![(40.0, false)], "1 breakage among 1"),
            (vec![(40.0, false), (50.0, true)], "1 breakage"),
            (vec![(40.0, false), (40.0, false)], "equal"),
            (vec![], "0 breakages"),
        ] {
            match fit_weibull(&tests) {
                FitOutcome::Failed { reason } => assert!(reason.contains(needle), "{reason}"),
                FitOutcome::Ok(w) => panic!("{tests:?} fitted: {w:?}"),
            }
        }
    }

    #[test]
    fn adjusted_ranks_are_plain_ranks_without_censoring_and_step_over_it() {
        let p = plotting_positions(&[(1.0, false), (2.0, false), (3.0, false)]);
        let bernard = |i: f64| (i - 0.3) / 3.4;
        for (k, q) in p.iter().enumerate() {
            assert!((q.unwrap() - bernard(k as f64 + 1.0)).abs() < 1e-12);
        }
        // After a censored test the rank steps by (n + 1 - previous) / (1 + tests left):
        // (4 + 1 - 1) / (1 + 2) = 4/3, then (5 - 7/3) / 2 = 4/3.
        let p = plotting_positions(&[(1.0, false), (2.0, true), (3.0, false), (4.0, false)]);
        assert_eq!(p[1], None);
        let ranks = [1.0, 1.0 + 4.0 / 3.0, 1.0 + 8.0 / 3.0];
        for (q, r) in [p[0], p[2], p[3]].iter().zip(ranks) {
            assert!((q.unwrap() - (r - 0.3) / 4.4).abs() < 1e-12, "{p:?}");
        }
    }
}
