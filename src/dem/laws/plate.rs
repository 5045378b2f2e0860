//! Contact between a sphere and the hard plate z = 0 (normal +z), MODEL.md section 2.
//!
//! The same Hertz law as particle-particle contacts ([`crate::dem::laws::hertz::contact_response`]) with
//! R = r_i and 1/E* = (1 - nu_p^2)/E^p + (1 - nu_w^2)/E^w. Overlap xi = r_i - z_i; the contact
//! point lies a distance a = r_i - xi below the centre. The plate is immovable: the force and
//! torque act on the particle only, and the force on the plate is reported.
//!
//! A crushing test adds an upper platen z = h facing down (normal -z) that moves along z at
//! velocity V_p ([`platen_contact`]): overlap xi = r_i - (h - z_i), contact point a above the
//! centre, and the relative velocity is the particle's less V_p. The power the platen puts in
//! is F_p . V_p, with F_p its force on the particle.
//!
//! With `plate.static_friction`, both surfaces replace the viscous tangential law by the
//! capped spring of [`crate::dem::laws::static_friction`], whose state the caller keeps per
//! particle and surface ([`Spring`]).

use glam::DVec3;

use crate::dem::laws::hertz::{Body, ContactCoefficients, ContactResponse, contact_response};
use crate::dem::laws::static_friction::stick_slip;

/// The static-friction spring of one particle at one surface, and how to advance it.
#[derive(Debug)]
pub struct Spring<'a> {
    /// The spring's state u = F_s / sqrt(k_t), sqrt(J) (in the surface's plane), advanced in
    /// place.
    pub shear: &'a mut DVec3,
    /// Mindlin's 8 G*, Pa.
    pub factor: f64,
    /// The step it is advanced by, s (0: only evaluated).
    pub dt: f64,
}

/// The contact with a flat surface of normal `n` (towards the particle): the Hertz law of
/// MODEL.md, or with a `spring` its normal part and the spring's tangential force.
#[inline]
fn flat_contact(
    n: DVec3,
    xi: f64,
    arm: f64,
    p: &Body,
    v_rel: DVec3,
    c: &ContactCoefficients,
    spring: Option<Spring<'_>>,
) -> ContactResponse {
    let Some(s) = spring else {
        return contact_response(n, xi, p.r, v_rel, 0.0, arm, c);
    };
    let normal_only = ContactCoefficients {
        gamma_t: 0.0,
        friction: 0.0,
        ..*c
    };
    let mut r = contact_response(n, xi, p.r, v_rel, 0.0, arm, &normal_only);
    let v_t = v_rel - v_rel.dot(n) * n;
    let stick = stick_slip(
        s.shear,
        v_t,
        xi,
        p.r,
        r.normal_force,
        s.dt,
        s.factor,
        c.gamma_t,
        c.friction,
    );
    r.force_j += stick.force;
    r.dissipative_force_j += stick.force;
    r.torque_j += (-arm * n).cross(stick.force);
    r.energy += stick.energy;
    r.dissipation += stick.dissipation;
    r
}

/// Force (N) and torque (N m) on a particle touching the plate z = 0; `None` without overlap.
/// In the returned response, `force_j`/`torque_j` act on the particle. A `spring` is
/// released when the particle does not touch.
#[inline]
pub fn plate_contact(
    p: &Body,
    c: &ContactCoefficients,
    spring: Option<Spring<'_>>,
) -> Option<ContactResponse> {
    let xi = p.r - p.x.z;
    if xi <= 0.0 {
        if let Some(s) = spring {
            *s.shear = DVec3::ZERO;
        }
        return None;
    }
    let arm = p.r - xi;
    // The plate plays body i (at rest), the particle body j, the normal points from plate to it.
    let v_rel = p.v + p.w.cross(-arm * DVec3::Z);
    Some(flat_contact(DVec3::Z, xi, arm, p, v_rel, c, spring))
}

/// Force (N) and torque (N m) on a particle touching the upper platen z = `height`, which faces
/// down and moves at `velocity` m/s along z; `None` without overlap (a `spring` is then
/// released).
#[inline]
pub fn platen_contact(
    p: &Body,
    height: f64,
    velocity: f64,
    c: &ContactCoefficients,
    spring: Option<Spring<'_>>,
) -> Option<ContactResponse> {
    let xi = p.r - (height - p.x.z);
    if xi <= 0.0 {
        if let Some(s) = spring {
            *s.shear = DVec3::ZERO;
        }
        return None;
    }
    let arm = p.r - xi;
    // The platen plays body i, the particle body j, the normal points down from the platen.
    let v_rel = p.v - velocity * DVec3::Z + p.w.cross(arm * DVec3::Z);
    Some(flat_contact(-DVec3::Z, xi, arm, p, v_rel, c, spring))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plate_pushes_up_and_damps() {
        let c = ContactCoefficients::new(3e9, 0.2, 1e12, 0.2, 1e-4, 1e-4, 1.0);
        let p = Body {
            x: DVec3::new(0.0, 0.0, 0.24e-3),
            v: DVec3::new(0.0, 0.0, -1.0),
            w: DVec3::ZERO,
            r: 0.25e-3,
        };
        let r = plate_contact(&p, &c, None).unwrap();
        // By hand: R = r = 0.25 mm, 1/E* = 0.96 / 3e9 + 0.96 / 1e12 = 3.2096e-10 / Pa,
        // E* = 3.115 653 040 877 368e9 Pa, and the damping gamma_n |v_n| = 1e-4 N pushes too.
        let xi: f64 = 0.01e-3;
        let elastic = 4.0 / 3.0 * 3.115_653_040_877_368e9 * (0.25e-3 * xi).sqrt() * xi;
        // The law's overlap r - z rounds to 1e-16 of 0.25 mm, 2.5e-15 of xi, so F to 4e-15.
        assert!((r.force_j.z - (elastic + 1e-4)).abs() < 1e-13 * elastic);
        assert!(r.dissipation > 0.0);
        let above = Body {
            x: DVec3::new(0.0, 0.0, 0.26e-3),
            ..p
        };
        assert!(plate_contact(&above, &c, None).is_none());
    }

    #[test]
    fn a_platen_is_the_plate_turned_upside_down_and_moving() {
        let c = ContactCoefficients::new(3e9, 0.2, 1e12, 0.2, 1e-4, 1e-4, 0.5);
        // A particle 0.24 mm below the platen at h = 1 mm that moves down at 2 m/s, spinning:
        // the mirror image of one 0.24 mm above the plate moving up at 2 m/s relative to it.
        let below = Body {
            x: DVec3::new(0.1e-3, 0.0, 1e-3 - 0.24e-3),
            v: DVec3::new(0.3, 0.0, -1.0),
            w: DVec3::new(0.0, 700.0, 0.0),
            r: 0.25e-3,
        };
        let up = platen_contact(&below, 1e-3, -3.0, &c, None).unwrap();
        // Mirrored in z (and the spin's x, y turned as an axial vector), relative to the platen.
        let mirror = Body {
            x: DVec3::new(0.1e-3, 0.0, 0.24e-3),
            v: DVec3::new(0.3, 0.0, -2.0),
            w: DVec3::new(0.0, -700.0, 0.0),
            r: 0.25e-3,
        };
        let down = plate_contact(&mirror, &c, None).unwrap();
        let flip = |v: DVec3| DVec3::new(v.x, v.y, -v.z);
        let spin = |v: DVec3| DVec3::new(-v.x, -v.y, v.z);
        assert!((up.force_j - flip(down.force_j)).length() < 1e-12 * down.normal_force);
        assert!((up.torque_j - spin(down.torque_j)).length() < 1e-12 * down.torque_j.length());
        assert!((up.energy - down.energy).abs() < 1e-12 * down.energy);
        assert!((up.dissipation - down.dissipation).abs() < 1e-12 * down.dissipation);
        assert!(up.force_j.z < 0.0 && up.torque_j.length() > 0.0);
        assert!(platen_contact(&below, 1.1e-3, -3.0, &c, None).is_none());
    }
}
