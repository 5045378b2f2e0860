//! Estimate of the critical time step of the explicit integrator.
//!
//! Velocity Verlet is stable for omega_max dt < 2. For bonds, omega_max^2 is bounded by the
//! largest Gershgorin row sum of the mass-normalised stiffness matrix of the linearised beam
//! network (the 12x12 Euler-Bernoulli element of each bond: axial E A / L, transverse
//! 12 E I / L^3, coupling 6 E I / L^2, end rotation 4 E I / L with 2 E I / L across, torsion
//! G J / L). For contacts, the Hertz stiffness (3/2)(4/3) E* sqrt(R xi) is taken at the
//! overlap that absorbs the kinetic energy of one particle at the given speed,
//! (8/15) E* sqrt(R) xi^(5/2) = (1/2) m v^2, against the plate and against another particle.

use super::hertz::ContactCoefficients;
use super::state::{Bonds, Particles};

/// The estimated critical step and what sets it.
#[derive(Debug, Clone, PartialEq)]
pub struct CriticalStep {
    /// Critical time step 2 / omega_max, s.
    pub dt: f64,
    /// Which interaction sets it.
    pub limited_by: &'static str,
}

/// Critical time step of the bond network (`None` without bonds).
pub fn bond_critical_step(p: &Particles, b: &Bonds) -> Option<f64> {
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
        // E I from k_b = 2 E I / L; axial spring E A / L; torsion G J / L.
        let ei = s.bending * l / 2.0;
        let axial = s.axial / l;
        let transverse = 12.0 * ei / (l * l * l);
        let couple = 6.0 * ei / (l * l);
        let bend = 4.0 * ei / l;
        let bend_cross = 2.0 * ei / l;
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
    (w2 > 0.0).then(|| 2.0 / w2.sqrt())
}

/// Critical time step of a Hertz contact that absorbs the kinetic energy of a relative motion
/// at speed `v` (m/s), for the reduced mass `m` (kg: the particle's against the plate, half of
/// it between equal particles) and effective radius `r_eff` (m).
pub fn contact_critical_step(c: &ContactCoefficients, m: f64, r_eff: f64, v: f64) -> Option<f64> {
    if v <= 0.0 {
        return None;
    }
    let e_star = 0.75 * c.hertz;
    let xi = (15.0 * m * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4);
    let k = c.stiffness(r_eff, xi);
    Some(2.0 / (k / m).sqrt())
}
