//! Estimate of the critical time step of the explicit integrator.
//!
//! Velocity Verlet is stable for omega_max dt < 2. For bonds, omega_max^2 is bounded by the
//! largest Gershgorin row sum of the mass-normalised stiffness matrix of the linearised beam
//! network (the 12x12 Euler-Bernoulli element of each bond: axial E A / L, transverse
//! 12 E I / L^3, coupling 6 E I / L^2, end rotation 4 E I / L with 2 E I / L across, torsion
//! G J / L). For contacts, the Hertz stiffness (3/2)(4/3) E* sqrt(R xi) is taken at the
//! overlap that absorbs the kinetic energy of one particle at the given speed,
//! (8/15) E* sqrt(R) xi^(5/2) = (1/2) m v^2, against the plate and against another particle.
//!
//! Viscous contact damping lowers the limit. For a mode of frequency omega damped at the rate
//! lambda = 2 zeta omega (x'' + lambda x' + omega^2 x = 0), central differences are stable for
//! dt < (2 / omega)(sqrt(1 + zeta^2) - zeta) = 4 / (sqrt(4 omega^2 + lambda^2) + lambda)
//! (Belytschko, Liu & Moran, *Nonlinear Finite Elements*, section 6.3); with no stiffness this
//! is lambda dt < 2. lambda is estimated, as omega is for the bonds, by the largest eigenvalue
//! of M^-1 C for the damping matrix C of the contacts an element can have at once: with
//! x^T C x = sum over contacts of gamma (n . (x_j - x_i))^2 <= 2 sum over particles of
//! x_i^T (sum over its contacts of gamma n n^T) x_i, it is at most 2 / m times the largest
//! eigenvalue of sum gamma_n n n^T, which is 4 gamma_n for the twelve neighbors of the densest
//! packings (hcp, fcc: sum n n^T = 4 I). Across the normal the same holds with
//! sum (I - n n^T) = 8 I, and the contact point's speed carries the spins too, whose share of a
//! unit of kinetic energy is 1/m + r^2/I = 3.5/m (I = (2/5) m r^2). The plate adds one contact:
//! gamma_n / m and 3.5 gamma_t / m. On the default sample this estimate puts the limit of
//! dt = 1e-8 s at gamma_n = 4.3 kg/s; runs there become unstable between 5 and 10 kg/s
//! (docs/model-notes.md).
//!
//! The contact law holds for overlaps small against the radius: [`contact_overlap`] gives the
//! overlap at an impact speed, which the simulation refuses beyond one radius.

use crate::dem::laws::hertz::ContactCoefficients;
use crate::dem::state::{Bonds, Particles};

/// The estimated critical step and what sets it.
#[derive(Debug, Clone, PartialEq)]
pub struct CriticalStep {
    /// Critical time step 2 / omega_max, s.
    pub dt: f64,
    /// Which interaction sets it.
    pub limited_by: &'static str,
    /// The same interaction's critical step without damping, 2 / omega, s.
    pub undamped: f64,
}

/// The critical step of a mode of angular frequency `omega` (rad/s) damped at the rate
/// `lambda` (1/s): 4 / (sqrt(4 omega^2 + lambda^2) + lambda), which is 2 / omega undamped.
pub fn damped_critical_step(omega: f64, lambda: f64) -> f64 {
    4.0 / ((4.0 * omega * omega + lambda * lambda).sqrt() + lambda)
}

/// Estimate of the damping rate lambda (1/s) of the contacts of the lightest element, of mass
/// `m` (kg): twelve neighbors in the densest packing and the plate, normal and tangential.
pub fn damping_rate(particle: &ContactCoefficients, plate: &ContactCoefficients, m: f64) -> f64 {
    let neighbors = 2.0 * (4.0 * particle.gamma_n + 8.0 * 3.5 * particle.gamma_t);
    let wall = plate.gamma_n + 3.5 * plate.gamma_t;
    (neighbors + wall) / m
}

/// Angular frequency omega_max (rad/s) of the bond network (`None` without bonds).
pub fn bond_frequency(p: &Particles, b: &Bonds) -> Option<f64> {
    if b.is_empty() {
        return None;
    }
    let mut row_t = vec![0.0f64; p.len()];
    let mut row_r = vec![0.0f64; p.len()];
    for k in 0..b.len() {
        if b.broken[k] {
            continue;
        }
        let (i, j) = (b.i[k] as usize, b.j[k] as usize);
        let l = b.rest_length[k];
        let s = b.stiffness(k);
        // E I from k_b = 2 E I / L; axial spring E A / L; torsion G J / L. A Timoshenko
        // beam's bending energy k_d (phi_i^2 + phi_j^2) + k_c phi_i phi_j gives the end
        // rotations 2 k_d and k_c, and its S mode (phi_i = phi_j = u / L) 2 k_d + k_c.
        let axial = s.axial / l;
        let (transverse, couple, bend, bend_cross) = if s.shear {
            let s_mode = 2.0 * s.bending + s.bending_cross;
            (
                2.0 * s_mode / (l * l),
                s_mode / l,
                2.0 * s.bending,
                s.bending_cross.abs(),
            )
        } else {
            let ei = s.bending * l / 2.0;
            (
                12.0 * ei / (l * l * l),
                6.0 * ei / (l * l),
                4.0 * ei / l,
                2.0 * ei / l,
            )
        };
        for (a, c) in [(i, j), (j, i)] {
            let (ma, mc) = (p.mass[a], p.mass[c]);
            let (ia, ic) = (p.inertia(a), p.inertia(c));
            let t = (axial.max(transverse)) * (1.0 / ma + 1.0 / (ma * mc).sqrt())
                + couple * (1.0 / (ma * ia).sqrt() + 1.0 / (ma * ic).sqrt());
            let r = bend.max(s.torsion) / ia
                + bend_cross.max(s.torsion) / (ia * ic).sqrt()
                + couple * (1.0 / (ia * ma).sqrt() + 1.0 / (ia * mc).sqrt());
            row_t[a] += t;
            row_r[a] += r;
        }
    }
    let w2 = row_t.iter().chain(&row_r).copied().fold(0.0, f64::max);
    (w2 > 0.0).then(|| w2.sqrt())
}

/// The overlap xi (m) at which a Hertz contact has absorbed the kinetic energy of a relative
/// motion at speed `v` (m/s), (8/15) E* sqrt(R) xi^(5/2) = (1/2) m v^2, for the reduced mass
/// `m` (kg: the particle's against the plate, half of it between equal particles) and
/// effective radius `r_eff` (m).
pub fn contact_overlap(c: &ContactCoefficients, m: f64, r_eff: f64, v: f64) -> f64 {
    let e_star = 0.75 * c.hertz;
    (15.0 * m * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
}

/// Angular frequency (rad/s) of a Hertz contact at the overlap [`contact_overlap`] of speed
/// `v`, for the reduced mass `m` and effective radius `r_eff` (`None` at rest).
pub fn contact_frequency(c: &ContactCoefficients, m: f64, r_eff: f64, v: f64) -> Option<f64> {
    if v <= 0.0 {
        return None;
    }
    let k = c.stiffness(r_eff, contact_overlap(c, m, r_eff, v));
    Some((k / m).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_damped_step_has_the_central_difference_limits() {
        // Undamped: 2 / omega; no stiffness: lambda dt < 2; between, (2/omega)(sqrt(1+z^2)-z).
        assert_eq!(damped_critical_step(1e7, 0.0), 2e-7);
        assert!((damped_critical_step(0.0, 4e8) - 0.5e-8).abs() < 1e-24);
        let (w, z): (f64, f64) = (3e7, 0.7);
        let expect = 2.0 / w * ((1.0 + z * z).sqrt() - z);
        assert!((damped_critical_step(w, 2.0 * z * w) - expect).abs() < 1e-15 * expect);
        assert!(damped_critical_step(w, 1e6) < damped_critical_step(w, 1e5));
    }

    #[test]
    fn the_damping_rate_counts_twelve_neighbors_and_the_plate() {
        let c = |gn: f64, gt: f64| ContactCoefficients::new(3e9, 0.2, 3e9, 0.2, gn, gt, 1.0);
        let m = 2e-7;
        // Normal only: 2 * 4 gamma_n from the neighbors, gamma_n from the plate.
        assert!((damping_rate(&c(1.0, 0.0), &c(1.0, 0.0), m) - 9.0 / m).abs() < 1e-6 / m);
        // Tangential only: 2 * 8 * 3.5 gamma_t and 3.5 gamma_t.
        assert!((damping_rate(&c(0.0, 1.0), &c(0.0, 1.0), m) - 59.5 / m).abs() < 1e-6 / m);
    }

    #[test]
    fn the_overlap_at_a_speed_absorbs_its_kinetic_energy() {
        let c = ContactCoefficients::new(3e9, 0.2, 1e12, 0.2, 0.0, 0.0, 1.0);
        let (m, r, v) = (1.96e-7, 0.25e-3, 120.0);
        let xi = contact_overlap(&c, m, r, v);
        let stored = 8.0 / 15.0 * 0.75 * c.hertz * r.sqrt() * xi.powf(2.5);
        assert!(
            (stored - 0.5 * m * v * v).abs() < 1e-12 * stored,
            "{stored}"
        );
    }
}
