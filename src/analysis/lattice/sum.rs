//! The lattice sum: the textbook frame element of every bond, assembled over the periodic cell,
//! the internal coordinates condensed out (the module doc of [`super`]).
//!
//! The element of a bond of length L in its own frame (x along the bond), with the end
//! displacements (u, v, w) and rotations (theta_x, theta_y, theta_z) of ends 1 and 2:
//! - axial EA / L [1, -1; -1, 1] on (u_1, u_2), torsion GJ / L on (theta_x1, theta_x2);
//! - bending in the x-y plane on (v_1, theta_z1, v_2, theta_z2), c = EI / ((1 + Phi) L^3):
//!   c [12, 6L, -12, 6L; 6L, (4 + Phi) L^2, -6L, (2 - Phi) L^2; -12, -6L, 12, -6L;
//!   6L, (2 - Phi) L^2, -6L, (4 + Phi) L^2], and in the x-z plane the same with the signs of
//!   the theta_y couplings to w reversed;
//! - A = pi d^2 / 4, I = pi d^4 / 64, J = 2 I; Phi = 12 E I / (kappa G A L^2) for a Timoshenko
//!   beam, 0 for Euler-Bernoulli.
//!
//! The variables z = (e, u_B, phi_A, phi_B): Voigt strain, site B's offset, the sites'
//! rotations. End 1 of a bond from site s moves by u_s, end 2 by eps r0 + u_t; the energy per cell
//! is (1/2) z^T H z with H = sum_b B_b^T K_b B_b.

use nalgebra::{Matrix3, Matrix6, SMatrix};

use super::cell::bonds;
use super::{Lattice, strain_tensor};
use crate::params::BeamTheory;
use crate::{Error, Result};

/// The 12 x 12 element matrix of a bond of `lattice`'s material and length `l`, in the bond's
/// frame.
pub fn element(lattice: &Lattice, l: f64) -> SMatrix<f64, 12, 12> {
    let b = &lattice.beams;
    let (e, g, d) = (b.youngs_modulus_pa, b.shear_modulus_pa, b.diameter_m);
    let area = std::f64::consts::PI * d * d / 4.0;
    let inertia = std::f64::consts::PI * d.powi(4) / 64.0;
    let phi = match b.beam_theory {
        BeamTheory::EulerBernoulli => 0.0,
        BeamTheory::Timoshenko => 12.0 * e * inertia / (b.shear_coefficient * g * area * l * l),
    };
    let mut k = SMatrix::<f64, 12, 12>::zeros();
    let mut pair = |i: usize, j: usize, v: f64| {
        k[(i, i)] += v;
        k[(j, j)] += v;
        k[(i, j)] -= v;
        k[(j, i)] -= v;
    };
    pair(0, 6, e * area / l);
    pair(3, 9, g * 2.0 * inertia / l);
    let c = e * inertia / ((1.0 + phi) * l.powi(3));
    let block = |sign: f64| {
        let (a, s) = (6.0 * l * sign, l * l);
        [
            [12.0, a, -12.0, a],
            [a, (4.0 + phi) * s, -a, (2.0 - phi) * s],
            [-12.0, -a, 12.0, -a],
            [a, (2.0 - phi) * s, -a, (4.0 + phi) * s],
        ]
    };
    for (dofs, sign) in [([1, 5, 7, 11], 1.0), ([2, 4, 8, 10], -1.0)] {
        let m = block(sign);
        for (r, &i) in dofs.iter().enumerate() {
            for (s, &j) in dofs.iter().enumerate() {
                k[(i, j)] += c * m[r][s];
            }
        }
    }
    k
}

/// World to the frame of a bond along the unit `n` (x along the bond).
pub fn frame(n: glam::DVec3) -> Matrix3<f64> {
    let p = n.any_orthonormal_vector();
    let q = n.cross(p);
    #[rustfmt::skip]
    let m = Matrix3::new(
        n.x, n.y, n.z,
        p.x, p.y, p.z,
        q.x, q.y, q.z,
    );
    m
}

/// The lattice sum's stiffness C (Voigt, Pa).
pub fn stiffness(lattice: &Lattice) -> Result<Matrix6<f64>> {
    let a = lattice.spacing;
    let k = element(lattice, a);
    let mut h = SMatrix::<f64, 15, 15>::zeros();
    for bond in bonds(a) {
        let frame = frame(bond.rest / a);
        // Rows: the element's 12 dofs; columns: z.
        let mut b = SMatrix::<f64, 12, 15>::zeros();
        for j in 0..6 {
            let mut e = [0.0; 6];
            e[j] = 1.0;
            let moved = strain_tensor(&e) * bond.rest;
            let local = frame * nalgebra::Vector3::from(moved.to_array());
            b.fixed_view_mut::<3, 1>(6, j).copy_from(&local);
        }
        if bond.s == 1 {
            b.fixed_view_mut::<3, 3>(0, 6).copy_from(&frame);
        }
        if bond.t == 1 {
            b.fixed_view_mut::<3, 3>(6, 6).copy_from(&frame);
        }
        b.fixed_view_mut::<3, 3>(3, 9 + 3 * bond.s)
            .copy_from(&frame);
        b.fixed_view_mut::<3, 3>(9, 9 + 3 * bond.t)
            .copy_from(&frame);
        h += b.transpose() * k * b;
    }
    let h_ee = h.fixed_view::<6, 6>(0, 0);
    let h_eq = h.fixed_view::<6, 9>(0, 6);
    let h_qq = h.fixed_view::<9, 9>(6, 6).into_owned();
    let inv = h_qq.try_inverse().ok_or_else(|| {
        Error::InvalidInput(
            "the lattice sum has a zero internal mode: its bonds cannot hold it".into(),
        )
    })?;
    let volume = 2f64.sqrt() * a.powi(3);
    Ok((h_ee - h_eq * inv * h_eq.transpose()) / volume)
}
