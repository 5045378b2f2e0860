//! Static friction at the plate and the platens: a tangential spring capped by Coulomb's law
//! (Cundall & Strack 1979, with Mindlin's no-slip stiffness), where the contact law of MODEL.md
//! has only the viscous branch min(gamma_t |v_t|, mu F_n).
//!
//! Each particle carries, per flat surface it touches, the spring's state u = F_s / sqrt(k_t)
//! (in the surface's plane), so that the spring stores E_s = |F_s|^2 / (2 k_t) = |u|^2 / 2 and
//! keeps that energy as Mindlin's stiffness changes with the overlap. Over a step of length
//! dt, with v_t the tangential velocity of the contact point relative to the surface and F_n
//! the normal force:
//!
//! - F_s = sqrt(k_t) u and F_s' = F_s - k_t v_t dt, with Mindlin's k_t = 8 G* sqrt(R xi),
//!   1/G* = (2 - nu_p)/G_p + (2 - nu_w)/G_w and G = E / (2 (1 + nu));
//! - F_t = F_s' - gamma_t v_t (a tangential dashpot);
//! - if |F_t| > mu F_n the contact slips: F_t is scaled to mu F_n and the spring holds it,
//!   F_s' = F_t;
//! - u' = F_s' / sqrt(k_t); the spring is released (u = 0) once the contact opens.
//!
//! The power lost is what the force takes from the particle less what the spring stores:
//! P = -F_t . v_t - (|u'|^2 - |u|^2) / (2 dt). While the contact sticks that is
//! gamma_t |v_t|^2 + k_t |v_t|^2 dt / 2 >= 0. The energy balance closes as the integrator's
//! does: the spring's energy is booked exactly, its work on the particle to first order in dt.
//! Keeping E_s while k_t changes is this law's answer to the path dependence of Mindlin's
//! stiffness (the force scales as sqrt(k_t) under a stuck spring).
//!
//! Without it a sample slowly pressed between frictionless-in-effect platens can tilt or slide
//! out whole; impacts, whose contacts slide fast, keep the paper's law by default.

use glam::DVec3;

/// Mindlin's tangential stiffness factor 8 G* of an element against a surface, Pa.
pub fn mindlin_factor(e_a: f64, nu_a: f64, e_b: f64, nu_b: f64) -> f64 {
    let g = |e: f64, nu: f64| e / (2.0 * (1.0 + nu));
    8.0 / ((2.0 - nu_a) / g(e_a, nu_a) + (2.0 - nu_b) / g(e_b, nu_b))
}

/// The spring's share of a contact: the tangential force on the particle, the energy stored and
/// the power lost.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stick {
    /// Tangential force on the particle, N.
    pub force: DVec3,
    /// Energy stored in the spring, J.
    pub energy: f64,
    /// Power lost to the dashpot and to slip, W.
    pub dissipation: f64,
}

/// Advances the spring state `shear` (u = F_s / sqrt(k_t)) of a contact by one step `dt` (0:
/// only evaluates it) and returns its force. `v_t`: tangential velocity of the contact point relative to the surface; `xi`,
/// `r`: overlap and radius; `normal`: normal force; `factor`: 8 G*; `gamma_t`, `mu`: dashpot
/// and Coulomb coefficient.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn stick_slip(
    shear: &mut DVec3,
    v_t: DVec3,
    xi: f64,
    r: f64,
    normal: f64,
    dt: f64,
    factor: f64,
    gamma_t: f64,
    mu: f64,
) -> Stick {
    let k_t = factor * (r * xi).sqrt();
    let root = k_t.sqrt();
    let old = *shear;
    let mut spring = root * old - k_t * dt * v_t;
    let mut force = spring - gamma_t * v_t;
    let cap = mu * normal.max(0.0);
    let size = force.length();
    if size > cap {
        force *= if size > 0.0 { cap / size } else { 0.0 };
        spring = force;
    }
    *shear = if root > 0.0 {
        spring / root
    } else {
        DVec3::ZERO
    };
    let energy = 0.5 * shear.length_squared();
    let dissipation = if dt > 0.0 {
        -force.dot(v_t) - (energy - 0.5 * old.length_squared()) / dt
    } else {
        0.0
    };
    Stick {
        force,
        energy,
        dissipation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mindlin_factor_of_equal_materials() {
        // Equal materials: 8 G* = 8 G / (2 (2 - nu)) = 2 E / ((1 + nu) (2 - nu)).
        let f = mindlin_factor(3e9, 0.2, 3e9, 0.2);
        assert!((f - 2.0 * 3e9 / (1.2 * 1.8)).abs() < 1e-6 * f);
    }

    #[test]
    fn a_stuck_contact_is_a_spring_and_a_slipping_one_is_capped() {
        let (xi, r, dt, factor): (f64, f64, f64, f64) = (1e-6, 0.25e-3, 1e-8, 2.7e9);
        let k_t = factor * (r * xi).sqrt();
        let mut shear = DVec3::ZERO;
        let v = DVec3::new(1e-3, 0.0, 0.0);
        // Stuck: the spring loads by k_t v dt a step; the loss is gamma_t v^2 + k_t v^2 dt / 2.
        for _ in 0..10 {
            let s = stick_slip(&mut shear, v, xi, r, 1.0, dt, factor, 1e-4, 1.0);
            assert!(s.dissipation >= 0.0);
        }
        let spring = k_t.sqrt() * shear;
        assert!((spring.x + 10.0 * k_t * 1e-3 * dt).abs() < 1e-12 * k_t * 1e-3 * dt);
        let s = stick_slip(&mut shear, v, xi, r, 1.0, dt, factor, 1e-4, 1.0);
        let expected = 1e-4 * 1e-6 + 0.5 * k_t * 1e-6 * dt;
        assert!((s.dissipation - expected).abs() < 1e-6 * expected, "{s:?}");
        let spring = k_t.sqrt() * shear;
        assert!((s.energy - 0.5 * spring.length_squared() / k_t).abs() < 1e-15);
        // A deeper overlap stiffens the spring: its force grows as sqrt(k_t), its energy stays.
        let deeper = stick_slip(
            &mut shear,
            DVec3::ZERO,
            4.0 * xi,
            r,
            1.0,
            dt,
            factor,
            0.0,
            1.0,
        );
        assert!((deeper.energy - s.energy).abs() < 1e-12 * s.energy);
        assert!(
            (deeper.force.length() - 2f64.sqrt() * spring.length()).abs() < 1e-9 * spring.length()
        );
        // Slipping: the force is mu F_n against the motion, and the spring holds it.
        let fast = DVec3::new(0.0, 10.0, 0.0);
        let s = stick_slip(&mut shear, fast, xi, r, 1e-3, dt, factor, 1e-4, 0.5);
        assert!((s.force.length() - 0.5e-3).abs() < 1e-15);
        assert!((k_t.sqrt() * shear - s.force).length() < 1e-15);
        assert!(s.dissipation > 0.0);
    }
}
