//! Stress measures of the bond network (MODEL.md sections 1 and 4). Tension is positive.
//!
//! **Per bond.** The axial force N = E_b A eps (N, from the beam law: N = -F_j . n) and the axial
//! stress sigma_axial = N / A, with the beam cross-section A = pi d_b^2 / 4 (`beams.diameter_m`
//! is the diameter d_b, so A = pi r_b^2). The circumferential stress is the bond's uniaxial
//! stress tensor sigma_axial n (x) n projected on the azimuthal direction e_theta about the
//! impact axis at the bond midpoint m: sigma_theta = e_theta . (sigma_axial n n^T) e_theta
//! = sigma_axial (n . e_theta)^2, e_theta = (-m_y, m_x, 0) / sqrt(m_x^2 + m_y^2). A bond
//! running around the axis carries its full stress as hoop stress, a radial or axial bond none.
//! On the axis e_theta is undefined and sigma_theta is 0.
//!
//! **Per particle** (Love-Weber): sigma_p = (1/V_p) sum_c d_c (x) f_c, (sigma)_ab = d_a f_b,
//! over every interaction c of particle p: f_c the force c exerts on p, d_c the branch vector from
//! the centre of p to the point where it acts. Bonds act at the chord midpoint (d = +-L n / 2,
//! so both ends of a bond get the same L n (x) F_i / 2); Hertz contacts at the contact point
//! (d = (r - xi/2) n); the plate at the particle's foot on z = 0 (d = -z e_z). The tensor is not
//! symmetrised (beam shear forces make it slightly non-symmetric); cylindrical components are
//! in [`cylindrical`].
//!
//! **Volume.** V_p = (4/3) pi r_p^3 / phi, the particle's share of space for a packing fraction
//! phi; the default phi = pi / (3 sqrt 2) ~ 0.7405 of the hcp lattice makes V_p exactly the
//! Voronoi cell a^3 / sqrt 2 of an hcp site of spacing a = 2 r, so an interior particle of a
//! uniformly strained crystal gets the continuum stress. Without a tessellation this is an
//! approximation for random packings (phi ~ 0.64 there) and near the free surface.

pub mod cylindrical;

use glam::{DMat3, DVec3};

pub use cylindrical::{Cylindrical, azimuthal_direction, to_cylindrical};

use crate::dem::{BondForce, ContactForce};

/// Packing fraction of the hcp (and fcc) lattice, pi / (3 sqrt 2).
pub const HCP_PACKING_FRACTION: f64 = 0.740_480_489_693_061;

/// Beam cross-section area A = pi d_b^2 / 4 (m^2) for the diameter `d_b` (m).
pub fn beam_area(d_b: f64) -> f64 {
    std::f64::consts::PI * d_b * d_b / 4.0
}

/// Axial and circumferential stress of one bond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondStress {
    /// Axial force N, N (tension positive).
    pub axial_force: f64,
    /// sigma_axial = N / A, Pa.
    pub axial: f64,
    /// sigma_theta = sigma_axial (n . e_theta)^2 at the midpoint, Pa.
    pub circumferential: f64,
}

/// The stresses of bond `b` whose end `i` is at `x_i`, for the beam cross-section `area` (m^2).
pub fn bond_stress(b: &BondForce, x_i: DVec3, area: f64) -> BondStress {
    let mid = x_i + 0.5 * b.length * b.direction;
    let axial = b.axial_force / area;
    let c = b.direction.dot(azimuthal_direction(mid));
    BondStress {
        axial_force: b.axial_force,
        axial,
        circumferential: axial * c * c,
    }
}

/// Volume V_p = (4/3) pi r^3 / phi (m^3) attributed to a particle of radius `r` at packing
/// fraction `phi`.
pub fn particle_volume(r: f64, phi: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r / phi
}

/// d (x) f: (d (x) f)_ab = d_a f_b, as a glam matrix (`col(b)[a]`).
fn dyad(d: DVec3, f: DVec3) -> DMat3 {
    DMat3::from_cols(d * f.x, d * f.y, d * f.z)
}

/// Love-Weber stress of every particle (Pa) from bond and contact forces, with the volumes of
/// [`particle_volume`] at packing fraction `phi`. `x` and `radius` are the particles' centres and
/// radii.
pub fn love_weber_stress(
    x: &[DVec3],
    radius: &[f64],
    bonds: &[BondForce],
    contacts: &[ContactForce],
    phi: f64,
) -> Vec<DMat3> {
    let mut s = vec![DMat3::ZERO; x.len()];
    for b in bonds {
        // Both ends: d = +-L n / 2, f = -+F_j, the same dyad.
        let m = dyad(0.5 * b.length * b.direction, -b.force_j);
        s[b.i as usize] += m;
        s[b.j as usize] += m;
    }
    for c in contacts {
        match c.j {
            Some(j) => {
                s[c.i as usize] += dyad(c.branch[0], -c.force);
                s[j as usize] += dyad(c.branch[1], c.force);
            }
            None => s[c.i as usize] += dyad(c.branch[0], c.force),
        }
    }
    for (m, &r) in s.iter_mut().zip(radius) {
        *m *= 1.0 / particle_volume(r, phi);
    }
    s
}

#[cfg(test)]
mod tests;
