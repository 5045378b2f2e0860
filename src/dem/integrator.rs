//! Velocity Verlet for translation, and its rotational counterpart for spheres (MODEL.md section 3).
//!
//! With forces F(t) and torques T(t), per particle of mass m and moment of inertia I
//! (isotropic, so there is no gyroscopic term):
//!
//! 1. half kick: v += (dt/2) F / m, w += (dt/2) T / I;
//! 2. drift: x += dt v; rotate: q <- exp(dt w) q (the exact rotation by angle |w| dt about w),
//!    renormalised (one Newton step, exact to round-off);
//! 3. forces and torques at the new positions and orientations (the step pipeline);
//! 4. half kick with the new forces.
//!
//! The scheme is second order, time-reversible and symplectic for the translational part; the
//! energy error stays bounded, of order (omega dt)^2 for the fastest mode omega.

use glam::{DQuat, DVec3};

/// Half kick (stages 1 and 4): `half_dt` = dt / 2.
#[inline]
pub fn half_kick(
    v: &mut DVec3,
    w: &mut DVec3,
    f: DVec3,
    t: DVec3,
    inv_mass: f64,
    inv_inertia: f64,
    half_dt: f64,
) {
    *v += (half_dt * inv_mass) * f;
    *w += (half_dt * inv_inertia) * t;
}

/// Drift and rotate (stage 2).
#[inline]
pub fn drift_rotate(x: &mut DVec3, q: &mut DQuat, v: DVec3, w: DVec3, dt: f64) {
    *x += dt * v;
    let half = 0.5 * dt * w;
    let h2 = half.length_squared();
    if h2 == 0.0 {
        return;
    }
    // exp(dt w) as a quaternion (cos h, sin(h)/h * half) with h = |w| dt / 2. For h < 1e-2 the
    // Taylor series to h^4 is exact to round-off (next terms < 2e-17), and cheaper than sin/cos.
    let rotation = if h2 < 1e-4 {
        let c = 1.0 - h2 / 2.0 + h2 * h2 / 24.0;
        let s = 1.0 - h2 / 6.0 + h2 * h2 / 120.0;
        DQuat::from_xyzw(s * half.x, s * half.y, s * half.z, c)
    } else {
        DQuat::from_scaled_axis(dt * w)
    };
    // Renormalise with one Newton step for 1/|q| (q (3 - |q|^2) / 2): |q| - 1 is ~1e-16 after
    // a unit rotation, so this restores |q| = 1 to round-off without a square root or division.
    let r = rotation * *q;
    *q = r * (1.5 - 0.5 * r.length_squared());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harmonic_oscillator_energy_is_bounded_and_second_order() {
        // x'' = -x, one period: the phase error of velocity Verlet is O(dt^2).
        let run = |dt: f64| {
            let (mut x, mut v, mut w, mut q) =
                (DVec3::X, DVec3::ZERO, DVec3::ZERO, DQuat::IDENTITY);
            let steps = (2.0 * std::f64::consts::PI / dt).round() as usize;
            let mut f = -x;
            let mut worst: f64 = 0.0;
            for _ in 0..steps {
                half_kick(&mut v, &mut w, f, DVec3::ZERO, 1.0, 1.0, dt / 2.0);
                drift_rotate(&mut x, &mut q, v, w, dt);
                f = -x;
                half_kick(&mut v, &mut w, f, DVec3::ZERO, 1.0, 1.0, dt / 2.0);
                worst = worst.max((0.5 * (x.length_squared() + v.length_squared()) - 0.5).abs());
            }
            (x - DVec3::X * (steps as f64 * dt).cos())
                .length()
                .max(worst)
        };
        let (e1, e2) = (run(0.02), run(0.01));
        assert!(e1 < 1e-3, "{e1}");
        let order = (e1 / e2).log2();
        assert!((order - 2.0).abs() < 0.2, "order {order}");
    }

    #[test]
    fn small_angle_rotation_matches_exact() {
        for w in [1e-3, 0.05, 1.9, 2.1, 30.0] {
            let axis = DVec3::new(1.0, -2.0, 0.5).normalize();
            let (mut q, mut x) = (DQuat::IDENTITY, DVec3::ZERO);
            drift_rotate(&mut x, &mut q, DVec3::ZERO, w * axis, 1e-2);
            let exact = DQuat::from_axis_angle(axis, w * 1e-2);
            assert!((q.dot(exact).abs() - 1.0).abs() < 1e-15, "w {w}");
            assert!((q - exact).length() < 1e-15, "w {w}: {q} vs {exact}");
        }
    }

    #[test]
    fn rotation_is_exact_for_constant_spin() {
        let mut q = DQuat::IDENTITY;
        let mut x = DVec3::ZERO;
        let w = DVec3::new(0.0, 0.0, 2.0);
        for _ in 0..1000 {
            drift_rotate(&mut x, &mut q, DVec3::ZERO, w, 1e-3);
        }
        let expect = DQuat::from_rotation_z(2.0);
        assert!(q.dot(expect).abs() > 1.0 - 1e-12);
    }
}
