//! Contact between a sphere and a concave spherical wall (a confinement of radius R_w
//! centred at the origin, the particles inside), MODEL.md section 2 and section 5.
//!
//! The Hertz law of the plate ([`crate::dem::laws::plate`]) along the local inward normal
//! n = -x/|x|: overlap xi = |x| + r_i - R_w, the contact point a distance a = r_i - xi from
//! the centre along -n, and the conforming-surface radius 1/R = 1/r_i - 1/R_w (a sphere in a
//! cavity of opposite curvature). The wall is immovable: force and torque act on the
//! particle only, and its share of the wall's load is reported.

use glam::DVec3;

use crate::dem::laws::hertz::{Body, ContactCoefficients, ContactResponse, contact_response};

/// Force (N) and torque (N m) on a particle touching the inside of the spherical wall of
/// radius `wall` (m) about the origin; `None` without overlap, or for a wall no larger than
/// the particle. `force_j`/`torque_j` act on the particle.
#[inline]
pub fn sphere_wall_contact(
    p: &Body,
    wall: f64,
    c: &ContactCoefficients,
) -> Option<ContactResponse> {
    // Most particles of a packing lie clear of the wall: no square root for them.
    let clear = wall - p.r;
    if clear <= 0.0 || p.x.length_squared() <= clear * clear {
        return None;
    }
    let d = p.x.length();
    let xi = d - clear;
    // The wall plays body i (at rest); the normal points from it into the particle.
    let n = -p.x / d;
    let arm = p.r - xi;
    let r_eff = p.r * wall / (wall - p.r);
    let v_rel = p.v + p.w.cross(-arm * n);
    Some(contact_response(n, xi, r_eff, v_rel, 0.0, arm, c))
}

/// The overlap of a particle at `x` of radius `r` with the wall of radius `wall`, m
/// (negative apart).
#[inline]
pub fn sphere_wall_overlap(x: DVec3, r: f64, wall: f64) -> f64 {
    x.length() + r - wall
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::laws::plate::plate_contact;

    const C: ContactCoefficients = ContactCoefficients {
        hertz: 4.0e9,
        gamma_n: 1e-4,
        gamma_t: 1e-4,
        friction: 0.5,
    };

    #[test]
    fn pushes_inward_with_the_conforming_radius() {
        let (r, wall, xi) = (0.25e-3, 5e-3, 0.01e-3);
        let dir = DVec3::new(1.0, -2.0, 2.0) / 3.0;
        let p = Body {
            x: (wall - r + xi) * dir,
            v: DVec3::ZERO,
            w: DVec3::ZERO,
            r,
        };
        let c = sphere_wall_contact(&p, wall, &C).unwrap();
        // By hand: R = r R_w / (R_w - r) = 0.25 mm * 5 / 4.75, F = (4/3) E* sqrt(R xi) xi.
        let force = 4.0e9 * (0.25e-3 * 5.0 / 4.75 * xi).sqrt() * xi;
        assert!((c.force_j + force * dir).length() < 1e-12 * force);
        assert!((c.normal_force - force).abs() < 1e-12 * force);
        assert!(sphere_wall_overlap(p.x, r, wall) > 0.0);
        let inside = Body {
            x: (wall - r - xi) * dir,
            ..p
        };
        assert!(sphere_wall_contact(&inside, wall, &C).is_none());
    }

    #[test]
    fn turned_onto_the_plate_it_is_the_plate_law_with_its_radius() {
        // A particle moving and spinning against the wall's bottom (x = -z) sees the plate law
        // with the plate z = 0 shifted to the wall, apart from the contact radius.
        let (r, wall, xi) = (0.25e-3, 1e3, 0.01e-3);
        let v = DVec3::new(0.3, -0.2, -1.0);
        let w = DVec3::new(100.0, 50.0, -20.0);
        let at_wall = Body {
            x: DVec3::new(0.0, 0.0, -(wall - r + xi)),
            v,
            w,
            r,
        };
        let on_plate = Body {
            x: DVec3::new(0.0, 0.0, r - xi),
            ..at_wall
        };
        let a = sphere_wall_contact(&at_wall, wall, &C).unwrap();
        let b = plate_contact(&on_plate, &C, None).unwrap();
        // R_w = 1 km: the conforming radius is r to 2.5e-7, the force to 1.3e-7.
        assert!((a.force_j - b.force_j).length() < 1e-6 * b.force_j.length());
        assert!((a.torque_j - b.torque_j).length() < 1e-6 * b.torque_j.length());
        assert!((a.dissipation - b.dissipation).abs() < 1e-6 * b.dissipation);
    }
}
