//! The Åström two-term fit of the fragment mass distribution (MODEL.md section 4, the paper's
//! Eq. (1) and Fig. 7):
//!
//!   F(m) = C [ (1 - beta) m^-tau exp(-m / m0) + beta exp(-m / m1) ],
//!
//! with tau fixed at (2D - 1)/D = 5/3 or free, fitted by nonlinear least squares on ln F
//! (Levenberg-Marquardt, the `levenberg-marquardt` crate).
//!
//! Parameterisation (unconstrained vector p): p0 = ln C (C > 0); p1 = logit beta, so
//! beta = 1 / (1 + e^-p1) stays in (0, 1); 1/m0 = 1 + |p2| and 1/m1 = 1 + |p3|, so the cutoffs
//! stay in (0, 1] (masses are fractions of M; a cutoff as a rate keeps the bound m = 1 a finite
//! point, where a fit in m itself would flatten and wander off); p4 = tau when free. Residuals
//! are
//! sqrt(n_i) (ln F_model,i - ln F_i) over the non-empty bins at least three elements wide, n_i the
//! bin's fragment count (ln F has variance about 1/n_i). The model value of a bin is its average
//! over the bin, (1/width) * integral of F dm by 6-point Gauss-Legendre in ln m, so wide bins
//! where the exponentials bend are not biased; the Jacobian is analytic. Several starting points
//! (a grid in beta, m0, m1) are tried and the lowest chi^2 kept. Uncertainties come from the
//! covariance s^2 (J^T J)^-1 with s^2 = chi^2 / (bins - parameters), carried to C, beta, m0, m1
//! by the derivatives of the parameterisation (delta method).
//!
//! A fit is kept only where it determines its parameters: the covariance has a positive, finite
//! variance for every parameter, and C, beta, 1 - beta (the weight of each term), m0, m1 and a
//! free tau each have a standard error below their value ([`super::fits::check_determined`]).
//! Otherwise it is [`FitOutcome::Failed`] with the values in the reason, and is not drawn.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};
use serde::Serialize;

use super::distribution::MassDistribution;
use super::fits::{FitOutcome, check_determined};

/// tau = (2D - 1) / D in D = 3 dimensions.
pub const TAU_3D: f64 = 5.0 / 3.0;

/// Gauss-Legendre nodes and weights on [-1, 1], 6 points.
const GAUSS_6: [(f64, f64); 6] = [
    (-0.932_469_514_203_152, 0.171_324_492_379_170_4),
    (-0.661_209_386_466_264_5, 0.360_761_573_048_138_6),
    (-0.238_619_186_083_196_9, 0.467_913_934_572_691),
    (0.238_619_186_083_196_9, 0.467_913_934_572_691),
    (0.661_209_386_466_264_5, 0.360_761_573_048_138_6),
    (0.932_469_514_203_152, 0.171_324_492_379_170_4),
];

/// A fitted Åström form with standard errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AstromFit {
    /// Whether tau was held fixed.
    pub tau_fixed: bool,
    /// tau.
    pub tau: f64,
    /// Its standard error (NaN when fixed).
    pub tau_se: f64,
    /// beta.
    pub beta: f64,
    /// Its standard error.
    pub beta_se: f64,
    /// m0, m / M.
    pub m0: f64,
    /// Its standard error.
    pub m0_se: f64,
    /// m1, m / M.
    pub m1: f64,
    /// Its standard error.
    pub m1_se: f64,
    /// 1 / m0, the fitted parameter.
    pub inv_m0: f64,
    /// Its standard error.
    pub inv_m0_se: f64,
    /// 1 / m1, the fitted parameter.
    pub inv_m1: f64,
    /// Its standard error.
    pub inv_m1_se: f64,
    /// C, fragments per unit m / M per realization.
    pub c: f64,
    /// Its standard error.
    pub c_se: f64,
    /// chi^2 / (bins - parameters).
    pub chi2_per_dof: f64,
    /// Bins fitted.
    pub bins_used: usize,
    /// Why the minimiser stopped.
    pub termination: String,
}

impl AstromFit {
    /// The branching-merging term C (1 - beta) m^-tau exp(-m/m0).
    pub fn power_term(&self, m: f64) -> f64 {
        self.c * (1.0 - self.beta) * m.powf(-self.tau) * (-m * self.inv_m0).exp()
    }

    /// The Poisson nucleation term C beta exp(-m/m1).
    pub fn exp_term(&self, m: f64) -> f64 {
        self.c * self.beta * (-m * self.inv_m1).exp()
    }

    /// F(m).
    pub fn eval(&self, m: f64) -> f64 {
        self.power_term(m) + self.exp_term(m)
    }
}

/// The fitted parameters p, by index (see the module doc).
const PARAMETERS: [&str; 5] = ["ln C", "logit beta", "1/m0 - 1", "1/m1 - 1", "tau"];

/// 1/m of a cutoff from its parameter: 1 + |p|, so m lies in (0, 1].
fn inverse_cutoff(p: f64) -> f64 {
    1.0 + p.abs()
}

/// One fitted bin: edges, ln F, and sqrt(weight).
#[derive(Debug, Clone, Copy)]
struct FitBin {
    lo: f64,
    hi: f64,
    ln_f: f64,
    sqrt_w: f64,
}

/// The least-squares problem in the unconstrained parameters p (see the module doc).
struct AstromProblem {
    bins: Vec<FitBin>,
    fixed_tau: Option<f64>,
    p: DVector<f64>,
}

impl AstromProblem {
    fn tau(&self) -> f64 {
        self.fixed_tau.unwrap_or_else(|| self.p[4])
    }

    /// Bin average of F and of dF/dp_k (k over the parameters), for one bin.
    fn bin_average(&self, b: &FitBin) -> (f64, [f64; 5]) {
        let (c, beta) = (self.p[0].exp(), 1.0 / (1.0 + (-self.p[1]).exp()));
        let (l0, l1) = (inverse_cutoff(self.p[2]), inverse_cutoff(self.p[3]));
        let (s0, s1) = (self.p[2].signum(), self.p[3].signum());
        let tau = self.tau();
        let (u0, u1) = (b.lo.ln(), b.hi.ln());
        let (mid, half) = (0.5 * (u0 + u1), 0.5 * (u1 - u0));
        let (mut f, mut d) = (0.0, [0.0; 5]);
        for (x, w) in GAUSS_6 {
            let u = mid + half * x;
            let m = u.exp();
            // dm = m du.
            let wm = w * half * m;
            let t1 = (-tau * u - l0 * m).exp();
            let t2 = (-l1 * m).exp();
            let fm = c * ((1.0 - beta) * t1 + beta * t2);
            f += wm * fm;
            d[0] += wm * fm;
            d[1] += wm * c * beta * (1.0 - beta) * (t2 - t1);
            d[2] += wm * c * (1.0 - beta) * t1 * (-m) * s0;
            d[3] += wm * c * beta * t2 * (-m) * s1;
            d[4] += wm * c * (1.0 - beta) * t1 * (-u);
        }
        let width = b.hi - b.lo;
        (f / width, d.map(|x| x / width))
    }

    fn n_params(&self) -> usize {
        if self.fixed_tau.is_some() { 4 } else { 5 }
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for AstromProblem {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.p.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let r = DVector::from_iterator(
            self.bins.len(),
            self.bins
                .iter()
                .map(|b| b.sqrt_w * (self.bin_average(b).0.ln() - b.ln_f)),
        );
        r.iter().all(|x| x.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let n = self.n_params();
        let mut j = DMatrix::zeros(self.bins.len(), n);
        for (i, b) in self.bins.iter().enumerate() {
            let (f, d) = self.bin_average(b);
            for k in 0..n {
                j[(i, k)] = b.sqrt_w * d[k] / f;
            }
        }
        j.iter().all(|x| x.is_finite()).then_some(j)
    }
}

/// Fits the Åström form to `dist`, with tau fixed at `fixed_tau` or free (`None`).
pub fn fit_astrom(dist: &MassDistribution, fixed_tau: Option<f64>) -> FitOutcome<AstromFit> {
    let bins: Vec<FitBin> = dist
        .bins
        .iter()
        .filter(|b| b.count > 0 && b.resolves_discreteness(dist.single_element_mass))
        .map(|b| FitBin {
            lo: b.lo,
            hi: b.hi,
            ln_f: b.f.ln(),
            sqrt_w: (b.count as f64).sqrt(),
        })
        .collect();
    let n_params = if fixed_tau.is_some() { 4 } else { 5 };
    if bins.len() <= n_params {
        return FitOutcome::failed(format!(
            "{} non-empty bins at least three elements wide; the Åström fit with {n_params} \
             parameters needs more",
            bins.len()
        ));
    }
    let mut best: Option<(f64, AstromProblem, String)> = None;
    for beta in [0.5f64, 0.9, 0.99, 0.999, 0.9999] {
        for m0 in [0.003, 0.03, 0.3] {
            for m1 in [0.03, 0.1, 0.3] {
                let mut p = DVector::from_vec(vec![
                    0.0,
                    (beta / (1.0 - beta)).ln(),
                    1.0 / m0 - 1.0,
                    1.0 / m1 - 1.0,
                    fixed_tau.unwrap_or(TAU_3D),
                ]);
                if fixed_tau.is_some() {
                    p = p.rows(0, 4).into_owned();
                }
                let mut problem = AstromProblem {
                    bins: bins.clone(),
                    fixed_tau,
                    p,
                };
                // ln C from the weighted mean misfit at C = 1.
                let Some(r) = problem.residuals() else {
                    continue;
                };
                let sw: f64 = bins.iter().map(|b| b.sqrt_w * b.sqrt_w).sum();
                let shift: f64 = bins.iter().zip(r.iter()).map(|(b, r)| b.sqrt_w * r).sum();
                problem.p[0] = -shift / sw;
                let (problem, report) = LevenbergMarquardt::new().minimize(problem);
                if !report.termination.was_successful() {
                    continue;
                }
                let chi2 = 2.0 * report.objective_function;
                if chi2.is_finite() && best.as_ref().is_none_or(|b| chi2 < b.0) {
                    best = Some((chi2, problem, format!("{:?}", report.termination)));
                }
            }
        }
    }
    let Some((chi2, problem, termination)) = best else {
        return FitOutcome::failed(
            "Levenberg-Marquardt did not converge from any starting point".to_string(),
        );
    };
    let dof = (bins.len() - n_params) as f64;
    let s2 = chi2 / dof;
    let Some(j) = problem.jacobian() else {
        return FitOutcome::failed("non-finite Jacobian at the minimum");
    };
    let Some(inverse) = (j.transpose() * &j).try_inverse() else {
        return FitOutcome::failed("singular covariance at the minimum (J^T J has no inverse)");
    };
    let cov = inverse * s2;
    if let Some(k) = (0..n_params).find(|&k| !(cov[(k, k)].is_finite() && cov[(k, k)] > 0.0)) {
        return FitOutcome::failed(format!(
            "singular covariance at the minimum: the variance of {} is {:.2e}",
            PARAMETERS[k],
            cov[(k, k)]
        ));
    }
    let se = |k: usize| cov[(k, k)].sqrt();
    let p = &problem.p;
    let (c, beta) = (p[0].exp(), 1.0 / (1.0 + (-p[1]).exp()));
    let (l0, l1) = (inverse_cutoff(p[2]), inverse_cutoff(p[3]));
    let fit = AstromFit {
        tau_fixed: fixed_tau.is_some(),
        tau: problem.tau(),
        tau_se: if fixed_tau.is_some() { f64::NAN } else { se(4) },
        beta,
        beta_se: beta * (1.0 - beta) * se(1),
        m0: 1.0 / l0,
        m0_se: se(2) / (l0 * l0),
        m1: 1.0 / l1,
        m1_se: se(3) / (l1 * l1),
        inv_m0: l0,
        inv_m0_se: se(2),
        inv_m1: l1,
        inv_m1_se: se(3),
        c,
        c_se: c * se(0),
        chi2_per_dof: s2,
        bins_used: bins.len(),
        termination,
    };
    let mut estimates = vec![
        ("C", fit.c, fit.c_se),
        ("beta", fit.beta, fit.beta_se),
        ("1 - beta", 1.0 - fit.beta, fit.beta_se),
        ("m0", fit.m0, fit.m0_se),
        ("m1", fit.m1, fit.m1_se),
    ];
    if fixed_tau.is_none() {
        estimates.push(("tau", fit.tau, fit.tau_se));
    }
    match check_determined(&estimates) {
        Ok(()) => FitOutcome::Ok(fit),
        Err(reason) => FitOutcome::failed(reason),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::distribution::{mass_distribution, single_element_mass};
    use crate::analysis::ensemble_stats::tests::record;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    const LO: f64 = 1e-4;

    /// Draws from p(m) ~ (1-beta) m^-tau e^(-m/m0) + beta e^(-m/m1) on [LO, 1]: picks the term
    /// by its weight, the first by rejection from the truncated power law, the second by the
    /// inverse CDF of the truncated exponential.
    fn astrom_draws(n: usize, tau: f64, beta: f64, m0: f64, m1: f64, seed: u64) -> Vec<f64> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        // Term weights by numerical integration in ln m.
        let k = 20_000;
        let (mut w1, mut w2) = (0.0, 0.0);
        for i in 0..k {
            let u = LO.ln() * (1.0 - (i as f64 + 0.5) / k as f64);
            let m = u.exp();
            let du = -LO.ln() / k as f64;
            w1 += (1.0 - beta) * m.powf(-tau) * (-m / m0).exp() * m * du;
            w2 += beta * (-m / m1).exp() * m * du;
        }
        let p1 = w1 / (w1 + w2);
        let a = 1.0 - tau;
        (0..n)
            .map(|_| {
                if rng.random::<f64>() < p1 {
                    loop {
                        let u = rng.random::<f64>();
                        let m = (LO.powf(a) + u * (1.0 - LO.powf(a))).powf(1.0 / a);
                        if rng.random::<f64>() < (-(m - LO) / m0).exp() {
                            break m;
                        }
                    }
                } else {
                    let (e0, e1) = ((-LO / m1).exp(), (-1.0 / m1).exp());
                    -m1 * (e0 - rng.random::<f64>() * (e0 - e1)).ln()
                }
            })
            .collect()
    }

    fn synthetic(tau: f64, beta: f64, m0: f64, m1: f64) -> MassDistribution {
        distribution_of(&astrom_draws(1_000_000, tau, beta, m0, m1, 7), 50)
    }

    #[test]
    fn recovers_astrom_parameters_tau_fixed_and_free() {
        // beta = 0.99, m0 = 0.01, m1 = 0.1: the power-law term dominates below m ~ 0.02 and
        // its cutoff is visible; the exponential term holds ~1.5% of 10^6 fragments (~15000).
        // The fits' standard errors at this size (measured, tau free) are 0.00047 on beta, 2.2%
        // on m0, 1.0% on m1 and 0.0068 on tau; the tolerances are three to five of them, and
        // each estimate must also lie within five of its own reported standard errors.
        let (tau, beta, m0, m1) = (TAU_3D, 0.99, 0.01, 0.1);
        let d = synthetic(tau, beta, m0, m1);
        for fixed in [Some(TAU_3D), None] {
            let fit = fit_astrom(&d, fixed).ok().cloned().unwrap();
            eprintln!("{fit:?}");
            assert!((fit.beta - beta).abs() < 0.0015, "{fit:?}");
            assert!((fit.m0 / m0 - 1.0).abs() < 0.10, "{fit:?}");
            assert!((fit.m1 / m1 - 1.0).abs() < 0.05, "{fit:?}");
            assert!((fit.tau - tau).abs() < 0.02, "{fit:?}");
            assert!((fit.beta - beta).abs() < 5.0 * fit.beta_se, "{fit:?}");
            assert!((fit.m0 - m0).abs() < 5.0 * fit.m0_se, "{fit:?}");
            assert!((fit.m1 - m1).abs() < 5.0 * fit.m1_se, "{fit:?}");
            assert!(fit.beta_se.is_finite() && fit.m0_se > 0.0 && fit.m1_se > 0.0);
            assert!(fit.chi2_per_dof < 3.0, "{fit:?}");
            assert_eq!(fit.tau_se.is_nan(), fixed.is_some());
        }
    }

    #[test]
    fn bin_average_matches_the_point_form_for_a_narrow_bin() {
        // 1/m0 = 30 and 1/m1 = 5.
        let fit = AstromProblem {
            bins: Vec::new(),
            fixed_tau: Some(TAU_3D),
            p: DVector::from_vec(vec![0.5, 2.0, 29.0, -4.0]),
        };
        let b = FitBin {
            lo: 0.01,
            hi: 0.010001,
            ln_f: 0.0,
            sqrt_w: 1.0,
        };
        let (c, beta) = (0.5f64.exp(), 1.0 / (1.0 + (-2.0f64).exp()));
        let m: f64 = 0.0100005;
        let point =
            c * ((1.0 - beta) * m.powf(-TAU_3D) * (-30.0 * m).exp() + beta * (-5.0 * m).exp());
        assert!((fit.bin_average(&b).0 / point - 1.0).abs() < 1e-8);
    }

    /// F(m) of `masses` split over `runs` realizations.
    fn distribution_of(masses: &[f64], runs: usize) -> MassDistribution {
        let recs: Vec<_> = masses
            .chunks(masses.len().div_ceil(runs))
            .enumerate()
            .map(|(r, c)| {
                let mut rec = record("s", 194.0, r as u32, 0.1);
                rec.fragment_mass_fractions = c.to_vec();
                rec
            })
            .collect();
        let refs: Vec<_> = recs.iter().collect();
        let ms = single_element_mass(refs.iter().copied()).unwrap();
        mass_distribution(&refs, 194.0, ms).unwrap()
    }

    #[test]
    fn a_cutoff_the_data_do_not_show_stays_at_the_sample_mass() {
        // 2e5 fragments of a pure power law, tau = 5/3 on [1e-4, 1]: no cutoff below M. With
        // tau fixed the fit puts m0 at its bound M (0.99999999999893 measured), not at 1e12,
        // and every parameter it keeps is determined.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let masses: Vec<f64> = (0..200_000)
            .map(|_| {
                crate::analysis::fits::tests::power_law_draw(rng.random::<f64>(), TAU_3D, LO, 1.0)
            })
            .collect();
        let d = distribution_of(&masses, 4);
        let fit = fit_astrom(&d, Some(TAU_3D)).ok().cloned().unwrap();
        assert!(fit.m0 <= 1.0 && fit.m0 > 0.999, "{fit:?}");
        assert!(fit.m1 > 0.0 && fit.m1 <= 1.0, "{fit:?}");
    }

    #[test]
    fn a_fit_that_cannot_tell_a_parameter_from_zero_fails() {
        // beta = 0.99999: the power-law term holds 1e-5 of the weight, which 1e5 fragments do
        // not resolve. With tau fixed m0 is left undetermined (3.4e-2 +- 8.7e-2 measured); with
        // tau free, 1 - beta (1.0e-5 +- 2.4e-5). Both are failures, with the reason.
        let d = distribution_of(&astrom_draws(100_000, TAU_3D, 0.99999, 0.01, 0.1, 11), 4);
        for fixed in [Some(TAU_3D), None] {
            let fit = fit_astrom(&d, fixed);
            let FitOutcome::Failed { reason } = &fit else {
                panic!("tau {fixed:?}: {fit:?}");
            };
            assert!(reason.contains("not below its value"), "{reason}");
        }
        // Whatever a fit keeps is determined and bounded: 400 fragments of the same form as the
        // recovery test.
        let d = distribution_of(&astrom_draws(400, TAU_3D, 0.99, 0.01, 0.1, 9), 4);
        for fixed in [Some(TAU_3D), None] {
            if let FitOutcome::Ok(f) = fit_astrom(&d, fixed) {
                assert!(
                    f.m0 > 0.0 && f.m0 <= 1.0 && f.m1 > 0.0 && f.m1 <= 1.0,
                    "{f:?}"
                );
                for (v, se) in [
                    (f.c, f.c_se),
                    (f.beta, f.beta_se),
                    (f.m0, f.m0_se),
                    (f.m1, f.m1_se),
                ] {
                    assert!(se < v, "{f:?}");
                }
                assert!(f.beta_se < 1.0 - f.beta, "{f:?}");
            }
        }
    }

    #[test]
    fn too_few_bins_fail_explicitly() {
        let mut a = record("s", 50.0, 0, 0.5);
        a.fragment_mass_fractions = vec![0.5, 0.3, 0.2];
        let d = mass_distribution(&[&a], 50.0, 0.2).unwrap();
        assert!(matches!(fit_astrom(&d, None), FitOutcome::Failed { .. }));
        assert!(matches!(
            fit_astrom(&d, Some(TAU_3D)),
            FitOutcome::Failed { .. }
        ));
    }
}
