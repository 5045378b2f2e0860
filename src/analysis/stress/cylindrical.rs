//! Cylindrical components of a tensor about the impact axis (the z axis through x = y = 0).
//!
//! At a point x = (x, y, z) with rho = sqrt(x^2 + y^2) > 0 the local orthonormal basis is
//! e_r = (x, y, 0) / rho, e_theta = (-y, x, 0) / rho, e_z = (0, 0, 1), and the components of a
//! tensor sigma are sigma_ab = e_a . sigma e_b (a, b in r, theta, z): the tensor rotated by the
//! angle theta = atan2(y, x) about z. On the axis (rho = 0) the azimuth is undefined; there the
//! basis is taken as e_r = x_hat, e_theta = y_hat.

use glam::{DMat3, DVec3};

/// Cylindrical components of a (not necessarily symmetric) tensor, sigma_ab = e_a . sigma e_b.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylindrical {
    /// Rows r, theta, z; columns r, theta, z.
    pub m: [[f64; 3]; 3],
}

impl Cylindrical {
    /// sigma_rr.
    pub fn rr(&self) -> f64 {
        self.m[0][0]
    }
    /// sigma_theta-theta, the circumferential (hoop) component.
    pub fn tt(&self) -> f64 {
        self.m[1][1]
    }
    /// sigma_zz, the axial component.
    pub fn zz(&self) -> f64 {
        self.m[2][2]
    }
    /// Symmetric part (sigma_r-theta + sigma_theta-r) / 2.
    pub fn rt(&self) -> f64 {
        0.5 * (self.m[0][1] + self.m[1][0])
    }
    /// Symmetric part (sigma_rz + sigma_zr) / 2.
    pub fn rz(&self) -> f64 {
        0.5 * (self.m[0][2] + self.m[2][0])
    }
    /// Symmetric part (sigma_theta-z + sigma_z-theta) / 2.
    pub fn tz(&self) -> f64 {
        0.5 * (self.m[1][2] + self.m[2][1])
    }
}

/// The cylindrical basis (e_r, e_theta, e_z) at `x`.
pub fn cylindrical_basis(x: DVec3) -> [DVec3; 3] {
    let rho = x.x.hypot(x.y);
    if rho > 0.0 {
        [
            DVec3::new(x.x / rho, x.y / rho, 0.0),
            DVec3::new(-x.y / rho, x.x / rho, 0.0),
            DVec3::Z,
        ]
    } else {
        [DVec3::X, DVec3::Y, DVec3::Z]
    }
}

/// The unit azimuthal direction e_theta about the z axis at `x`; zero on the axis, where it is
/// undefined (so a projection on it vanishes there).
pub fn azimuthal_direction(x: DVec3) -> DVec3 {
    let rho = x.x.hypot(x.y);
    if rho > 0.0 {
        DVec3::new(-x.y / rho, x.x / rho, 0.0)
    } else {
        DVec3::ZERO
    }
}

/// Cylindrical components of the Cartesian tensor `sigma` (glam column-major: `sigma.col(b)[a]`
/// is sigma_ab) at the point `x`.
pub fn to_cylindrical(sigma: &DMat3, x: DVec3) -> Cylindrical {
    let e = cylindrical_basis(x);
    let mut m = [[0.0; 3]; 3];
    for (a, ea) in e.iter().enumerate() {
        for (b, eb) in e.iter().enumerate() {
            m[a][b] = ea.dot(*sigma * *eb);
        }
    }
    Cylindrical { m }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// sigma_ab built from rows.
    fn tensor(rows: [[f64; 3]; 3]) -> DMat3 {
        DMat3::from_cols_array_2d(&rows).transpose()
    }

    #[test]
    fn isotropic_and_axial_tensors_are_invariant() {
        // p I + q z z: the same components at every azimuth and radius, no shear.
        let s = tensor([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 5.0]]);
        for k in 0..12 {
            let th = k as f64 * 0.53 + 0.1;
            let c = to_cylindrical(&s, DVec3::new(3.0 * th.cos(), 3.0 * th.sin(), -1.0));
            assert!((c.rr() - 2.0).abs() < 1e-14 && (c.tt() - 2.0).abs() < 1e-14);
            assert!((c.zz() - 5.0).abs() < 1e-14);
            assert!(c.rt().abs() < 1e-14 && c.rz().abs() < 1e-14 && c.tz().abs() < 1e-14);
        }
    }

    #[test]
    fn uniaxial_x_tensor_by_hand() {
        // sigma = x x. On the y axis: e_r = y, e_theta = -x, so sigma_tt = 1, sigma_rr = 0.
        let s = tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]);
        let c = to_cylindrical(&s, DVec3::new(0.0, 2.0, 0.0));
        assert!(
            (c.tt() - 1.0).abs() < 1e-15 && c.rr().abs() < 1e-15,
            "{c:?}"
        );
        // At 45 degrees: e_r = (1, 1)/sqrt2, e_theta = (-1, 1)/sqrt2: rr = tt = 1/2, rt = -1/2.
        let c = to_cylindrical(&s, DVec3::new(1.0, 1.0, 7.0));
        assert!((c.rr() - 0.5).abs() < 1e-15 && (c.tt() - 0.5).abs() < 1e-15);
        assert!((c.rt() + 0.5).abs() < 1e-15 && c.zz().abs() < 1e-15);
    }

    #[test]
    fn transform_keeps_the_invariants() {
        // A general non-symmetric tensor: trace and Frobenius norm are rotation invariant.
        let s = tensor([[1.0, 2.0, -3.0], [0.5, -4.0, 6.0], [7.0, 0.25, 9.0]]);
        let c = to_cylindrical(&s, DVec3::new(-0.3, 1.7, 2.0));
        let trace = c.m[0][0] + c.m[1][1] + c.m[2][2];
        let norm: f64 = c.m.iter().flatten().map(|v| v * v).sum();
        let norm0: f64 = s.to_cols_array().iter().map(|v| v * v).sum();
        assert!((trace - (1.0 - 4.0 + 9.0)).abs() < 1e-12);
        assert!((norm - norm0).abs() < 1e-12 * norm0);
        // sigma_rz = e_r . sigma z = (x s_xz + y s_yz) / rho.
        let rho = 0.3f64.hypot(1.7);
        assert!((c.m[0][2] - (-0.3 * -3.0 + 1.7 * 6.0) / rho).abs() < 1e-12);
    }
}
