//! Power-law fit of the fragment mass distribution, F(m) = A m^-tau for m below 1% of M
//! (MODEL.md section 4, the paper's Fig. 6).
//!
//! Weighted linear least squares of ln F on ln m over the bins of [`MassDistribution`] that lie
//! wholly below [`POWER_LAW_MAX_MASS`] and are at least three elements wide (see
//! [`super::distribution`]). ln F of a bin with n fragments has variance about 1/n (Poisson),
//! so the weight is n; empty bins (ln 0) are left out and counted in `empty_bins_skipped`. For a
//! power law the bin average over a logarithmic bin is a constant multiple of the value at the
//! geometric centre, so fitting at the centres leaves tau unbiased. The standard error is
//! sqrt(s^2 / S_xx) with S_xx the weighted spread of ln m and s^2 = chi^2 / (n - 2), the
//! residual variance (so over-dispersion between realizations widens it).
//!
//! A fit counts only when its parameters are determined ([`check_determined`]): a parameter
//! whose standard error is not finite or is at least its magnitude makes the fit
//! [`FitOutcome::Failed`], with the values in the reason. Such a fit is neither tabulated nor
//! drawn.

use serde::Serialize;

use super::distribution::MassDistribution;

/// Upper mass of the power-law window, m / M (the paper: "less than one percent").
pub const POWER_LAW_MAX_MASS: f64 = 0.01;

/// A fit that either gave parameters or failed with a reason (never a panic).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum FitOutcome<T> {
    /// The fit converged.
    Ok(T),
    /// The fit could not be made; why.
    Failed {
        /// What was wrong (too few bins, no convergence, singular covariance, ...).
        reason: String,
    },
}

impl<T> FitOutcome<T> {
    /// The parameters, if the fit succeeded.
    pub fn ok(&self) -> Option<&T> {
        match self {
            FitOutcome::Ok(t) => Some(t),
            FitOutcome::Failed { .. } => None,
        }
    }

    /// A failure with the given reason.
    pub fn failed(reason: impl Into<String>) -> Self {
        FitOutcome::Failed {
            reason: reason.into(),
        }
    }
}

/// One fitted parameter for [`check_determined`]: its name, value and standard error.
pub type Estimate<'a> = (&'a str, f64, f64);

/// `Ok` when every estimate is finite with a finite standard error below its magnitude, else
/// the reason naming the first that is not (a fit that cannot tell its parameter from zero
/// says nothing about it).
pub fn check_determined(estimates: &[Estimate]) -> std::result::Result<(), String> {
    for &(name, value, se) in estimates {
        if !(value.is_finite() && se.is_finite()) {
            return Err(format!("{name} = {value:.3e} ± {se:.2e} is not finite"));
        }
        if se >= value.abs() {
            return Err(format!(
                "{name} = {value:.3e} ± {se:.2e}: its uncertainty is not below its value"
            ));
        }
    }
    Ok(())
}

/// F(m) = amplitude m^-tau over a mass window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PowerLawFit {
    /// Exponent tau.
    pub tau: f64,
    /// Its standard error.
    pub tau_se: f64,
    /// Amplitude A (F at m / M = 1 of the fitted line).
    pub amplitude: f64,
    /// Mass window of the bins used, [lowest lower edge, highest upper edge], m / M.
    pub mass_range: [f64; 2],
    /// Non-empty bins fitted.
    pub bins_used: usize,
    /// Empty bins inside the window, left out.
    pub empty_bins_skipped: usize,
    /// chi^2 per degree of freedom of the weighted fit.
    pub chi2_per_dof: f64,
}

impl PowerLawFit {
    /// The fitted F at mass `m`.
    pub fn eval(&self, m: f64) -> f64 {
        self.amplitude * m.powf(-self.tau)
    }
}

/// Fits F(m) = A m^-tau to the bins below `max_mass` (needs at least three non-empty bins).
pub fn fit_power_law(dist: &MassDistribution, max_mass: f64) -> FitOutcome<PowerLawFit> {
    let window: Vec<_> = dist
        .bins
        .iter()
        .filter(|b| b.hi <= max_mass * (1.0 + 1e-9))
        .filter(|b| b.resolves_discreteness(dist.single_element_mass))
        .collect();
    let used: Vec<_> = window.iter().filter(|b| b.count > 0).collect();
    let empty_bins_skipped = window.len() - used.len();
    if used.len() < 3 {
        return FitOutcome::failed(format!(
            "{} non-empty bins below m/M = {max_mass} at least three elements ({:.3e} each) wide; \
             a power law needs at least 3",
            used.len(),
            dist.single_element_mass
        ));
    }
    let pts: Vec<(f64, f64, f64)> = used
        .iter()
        .map(|b| (b.center.ln(), b.f.ln(), b.count as f64))
        .collect();
    let sw: f64 = pts.iter().map(|p| p.2).sum();
    let xm = pts.iter().map(|p| p.2 * p.0).sum::<f64>() / sw;
    let ym = pts.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
    let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - xm).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| p.2 * (p.0 - xm) * (p.1 - ym)).sum();
    if sxx <= 0.0 {
        return FitOutcome::failed("the fitted bins span no range of ln m");
    }
    let slope = sxy / sxx;
    let intercept = ym - slope * xm;
    let chi2: f64 = pts
        .iter()
        .map(|p| p.2 * (p.1 - intercept - slope * p.0).powi(2))
        .sum();
    let chi2_per_dof = chi2 / (pts.len() - 2) as f64;
    let (tau, tau_se) = (-slope, (chi2_per_dof / sxx).sqrt());
    if let Err(reason) = check_determined(&[("tau", tau, tau_se)]) {
        return FitOutcome::failed(reason);
    }
    FitOutcome::Ok(PowerLawFit {
        tau,
        tau_se,
        amplitude: intercept.exp(),
        mass_range: [used[0].lo, used[used.len() - 1].hi],
        bins_used: used.len(),
        empty_bins_skipped,
        chi2_per_dof,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::analysis::distribution::mass_distribution;
    use crate::analysis::ensemble_stats::tests::record;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Inverse-CDF draw from p(m) ~ m^-tau on [lo, hi].
    pub(crate) fn power_law_draw(u: f64, tau: f64, lo: f64, hi: f64) -> f64 {
        let a = 1.0 - tau;
        (lo.powf(a) + u * (hi.powf(a) - lo.powf(a))).powf(1.0 / a)
    }

    fn fit_synthetic(tau: f64, seed: u64) -> (PowerLawFit, MassDistribution) {
        // 10 realizations x 20000 fragments on [1e-5, 1]: 4e4 to 6e4 of them in the 11 bins
        // the fit takes (6.3e-5 to 1e-2 of M; the bins below are narrower than three element
        // masses), which give tau a statistical error of 3e-3 to 5e-3.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let recs: Vec<_> = (0..10)
            .map(|r| {
                let mut rec = record("s", 100.0, r, 0.5);
                rec.fragment_mass_fractions = (0..20_000)
                    .map(|_| power_law_draw(rng.random::<f64>(), tau, 1e-5, 1.0))
                    .collect();
                rec
            })
            .collect();
        let refs: Vec<_> = recs.iter().collect();
        let ms = super::super::distribution::single_element_mass(refs.iter().copied()).unwrap();
        let d = mass_distribution(&refs, 100.0, ms).unwrap();
        (
            fit_power_law(&d, POWER_LAW_MAX_MASS).ok().copied().unwrap(),
            d,
        )
    }

    #[test]
    fn recovers_tau_of_a_pure_power_law() {
        for (tau, seed) in [(1.6, 1), (5.0 / 3.0, 2), (1.9, 3)] {
            let (fit, d) = fit_synthetic(tau, seed);
            // The statistical error of tau from the counts alone: ln F of a bin with n
            // fragments has variance 1/n (Poisson), so the slope weighted by n has variance
            // 1 / S_xx, S_xx = sum n (ln m - mean)^2 over the fitted bins.
            let bins: Vec<_> = d
                .bins
                .iter()
                .filter(|b| b.count > 0 && b.lo >= fit.mass_range[0] && b.hi <= fit.mass_range[1])
                .collect();
            assert_eq!(bins.len(), fit.bins_used);
            let n: f64 = bins.iter().map(|b| b.count as f64).sum();
            let mean = bins
                .iter()
                .map(|b| b.count as f64 * b.center.ln())
                .sum::<f64>()
                / n;
            let sxx: f64 = bins
                .iter()
                .map(|b| b.count as f64 * (b.center.ln() - mean).powi(2))
                .sum();
            let sigma = 1.0 / sxx.sqrt();
            eprintln!(
                "tau {tau}: fitted {} +- {} ({} sigma, sigma {sigma:e}, {n} fragments) ({fit:?})",
                fit.tau,
                fit.tau_se,
                (fit.tau - tau) / sigma
            );
            // 4 sigma (0.013 to 0.021 here): an unbiased fit stays inside with probability
            // 1 - 6e-5; a bias of 1% of tau does not (observed: 0.3, 1.4 and -2.1 sigma).
            assert!(
                (fit.tau - tau).abs() < 4.0 * sigma,
                "tau {tau}: {fit:?}, sigma {sigma}"
            );
            // The fit's own error is sigma times sqrt(chi^2 / dof); with 9 degrees of freedom
            // chi^2 / dof lies in [0.19, 2.62] with probability 0.99, so tau_se in [0.44, 1.62]
            // sigma (observed 0.85, 1.30, 0.87).
            let ratio = fit.tau_se / sigma;
            assert!(
                (0.44..1.62).contains(&ratio),
                "tau_se {} = {ratio} sigma",
                fit.tau_se
            );
            assert!(fit.mass_range[1] <= 0.01 * (1.0 + 1e-9));
        }
    }

    #[test]
    fn an_undetermined_slope_fails() {
        // Two realizations of 1000 elements (single mass 1e-3) with fragment counts in the four
        // bins of 6.3e-3 to 4e-2 of M that jump up and down: 30, 2, 60 and 5 fragments. The
        // weighted fit gives tau = 0.71 with a standard error of 1.13: no slope at all.
        let recs: Vec<_> = (0..2)
            .map(|r| {
                let mut a = record("s", 50.0, r, 0.1);
                let mut masses = vec![0.1];
                for (n, m) in [
                    (15, 8e-3),
                    (1, 1.2e-2),
                    (30, 2e-2),
                    (3 - r as usize, 3.2e-2),
                ] {
                    masses.extend(std::iter::repeat_n(m, n));
                }
                masses.push(1e-3);
                a.fragment_mass_fractions = masses;
                a
            })
            .collect();
        let refs: Vec<_> = recs.iter().collect();
        let d = mass_distribution(&refs, 50.0, 1e-3).unwrap();
        let fit = fit_power_law(&d, 0.04);
        let FitOutcome::Failed { reason } = &fit else {
            panic!("{fit:?}");
        };
        assert!(
            reason.starts_with("tau = 7.1") && reason.contains("not below its value"),
            "{reason}"
        );
    }

    #[test]
    fn the_rule_names_the_undetermined_parameter() {
        assert!(check_determined(&[("tau", 1.7, 0.1), ("m0", 0.02, 0.019)]).is_ok());
        let e = check_determined(&[("tau", 1.7, 0.1), ("m0", 3.7e12, 4.1e26)]).unwrap_err();
        assert!(e.starts_with("m0 = 3.700e12 ± 4.10e26"), "{e}");
        // Equal to its value is not below it; negative values count by magnitude.
        assert!(check_determined(&[("beta", 0.5, 0.5)]).is_err());
        assert!(check_determined(&[("tau", -1.2, 0.3)]).is_ok());
        assert!(check_determined(&[("tau", 1.2, f64::NAN)]).is_err());
        assert!(check_determined(&[("C", f64::INFINITY, 1.0)]).is_err());
    }

    #[test]
    fn too_few_bins_fail_explicitly() {
        let mut a = record("s", 50.0, 0, 0.5);
        a.fragment_mass_fractions = vec![0.5, 0.4, 0.1];
        let d = mass_distribution(&[&a], 50.0, 0.1).unwrap();
        assert!(matches!(
            fit_power_law(&d, POWER_LAW_MAX_MASS),
            FitOutcome::Failed { .. }
        ));
        let json = serde_json::to_string(&fit_power_law(&d, 0.01)).unwrap();
        assert!(json.contains("\"status\":\"failed\""), "{json}");
    }
}
