//! Hertz contact between two spheres, with normal damping and regularised Coulomb friction
//! (MODEL.md section 2; Pöschel & Schwager, *Computational Granular Dynamics*, ch. 3).
//!
//! Overlap xi = r_i + r_j - |x_j - x_i| > 0, unit normal n = (x_j - x_i) / |x_j - x_i|.
//! Effective radius 1/R = 1/r_i + 1/r_j, effective modulus 1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j.
//!
//! - Normal: F_n = (4/3) E* sqrt(R) xi^(3/2) - gamma_n v_n (N), repulsive only (clipped at 0),
//!   with v_n = (v_c,j - v_c,i) . n, the normal relative velocity (positive when separating).
//! - Tangential: F_t = -min(gamma_t |v_t|, mu |F_n|) t_hat, v_t the tangential relative velocity
//!   at the contact point (including w x r terms), t_hat = v_t / |v_t|.
//! - Lever arms a_i = r_i - xi/2, a_j = r_j - xi/2 (so a_i + a_j = |x_j - x_i| and angular
//!   momentum is conserved): torque on i = a_i n x F_i, on j = -a_j n x F_j.
//! - Stored energy (8/15) E* sqrt(R) xi^(5/2) (J); dissipated power -(F_damp . v_rel) >= 0 (W).

use glam::DVec3;

use crate::dem::kernels::lanes::{Real, V3};

/// Coefficients of a contact law, shared by all pairs of one kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactCoefficients {
    /// (4/3) E*, Pa.
    pub hertz: f64,
    /// Normal damping gamma_n, kg/s.
    pub gamma_n: f64,
    /// Tangential damping gamma_t, kg/s.
    pub gamma_t: f64,
    /// Coulomb friction coefficient mu.
    pub friction: f64,
}

impl ContactCoefficients {
    /// Coefficients between materials (E_a, nu_a) and (E_b, nu_b).
    pub fn new(
        e_a: f64,
        nu_a: f64,
        e_b: f64,
        nu_b: f64,
        gamma_n: f64,
        gamma_t: f64,
        friction: f64,
    ) -> Self {
        let e_star = 1.0 / ((1.0 - nu_a * nu_a) / e_a + (1.0 - nu_b * nu_b) / e_b);
        Self {
            hertz: 4.0 / 3.0 * e_star,
            gamma_n,
            gamma_t,
            friction,
        }
    }

    /// Contact stiffness dF_n/dxi = (3/2)(4/3) E* sqrt(R xi) (N/m) at overlap `xi`.
    pub fn stiffness(&self, r_eff: f64, xi: f64) -> f64 {
        1.5 * self.hertz * (r_eff * xi).sqrt()
    }
}

/// Kinematics of one side of a contact.
#[derive(Debug, Clone, Copy)]
pub struct Body {
    /// Centre, m.
    pub x: DVec3,
    /// Velocity, m/s.
    pub v: DVec3,
    /// Angular velocity, rad/s.
    pub w: DVec3,
    /// Radius, m.
    pub r: f64,
}

/// What the contact law returns for one pair.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactResponse {
    /// Force on body j, N (the force on i is its negative).
    pub force_j: DVec3,
    /// Torque on body i, N m.
    pub torque_i: DVec3,
    /// Torque on body j, N m.
    pub torque_j: DVec3,
    /// Stored Hertz energy, J.
    pub energy: f64,
    /// Power dissipated by damping and friction, W (>= 0).
    pub dissipation: f64,
    /// Magnitude of the normal force, N.
    pub normal_force: f64,
    /// The part of `force_j` whose power is booked as `dissipation` (damping and friction):
    /// all of it but the elastic normal force, N.
    pub dissipative_force_j: DVec3,
}

/// The contact force between two overlapping spheres; `None` when they do not overlap.
#[inline]
pub fn hertz_contact(a: &Body, b: &Body, c: &ContactCoefficients) -> Option<ContactResponse> {
    let d = b.x - a.x;
    let dist2 = d.length_squared();
    let reach = a.r + b.r;
    if dist2 >= reach * reach {
        return None;
    }
    let dist = dist2.sqrt();
    let n = d / dist;
    let xi = reach - dist;
    let r_eff = a.r * b.r / reach;
    let arm_a = a.r - 0.5 * xi;
    let arm_b = b.r - 0.5 * xi;
    let v_rel = (b.v - a.v) - (arm_b * b.w + arm_a * a.w).cross(n);
    Some(contact_response(n, xi, r_eff, v_rel, arm_a, arm_b, c))
}

/// The shared normal + tangential law, given the contact normal (from i to j), overlap,
/// effective radius, relative contact velocity of j with respect to i, and the lever arms.
#[inline]
pub fn contact_response(
    n: DVec3,
    xi: f64,
    r_eff: f64,
    v_rel: DVec3,
    arm_i: f64,
    arm_j: f64,
    c: &ContactCoefficients,
) -> ContactResponse {
    let t = contact_law(n.into(), xi, r_eff, v_rel.into(), arm_i, arm_j, c);
    let force_j: DVec3 = t.force_j.into();
    ContactResponse {
        force_j,
        torque_i: t.torque_i.into(),
        torque_j: t.torque_j.into(),
        energy: t.energy,
        dissipation: t.dissipation,
        normal_force: t.normal_force,
        dissipative_force_j: force_j - t.elastic * n,
    }
}

/// [`ContactResponse`] over any [`Real`].
#[derive(Debug, Clone, Copy)]
pub struct ContactTerms<T> {
    /// Force on j.
    pub force_j: V3<T>,
    /// Torque on i.
    pub torque_i: V3<T>,
    /// Torque on j.
    pub torque_j: V3<T>,
    /// Stored Hertz energy.
    pub energy: T,
    /// Dissipated power.
    pub dissipation: T,
    /// Normal force magnitude.
    pub normal_force: T,
    /// Its elastic part, the Hertz force.
    pub elastic: T,
}

/// The contact law of the module doc for an overlap `xi` > 0, for one pair or four in lanes.
/// At `xi` = 0 (a masked lane) every term is an exact zero for any finite velocities, so a
/// kernel may add a masked lane's terms without multiplying them by its mask.
#[inline(always)]
pub fn contact_law<T: Real>(
    n: V3<T>,
    xi: T,
    r_eff: T,
    v_rel: V3<T>,
    arm_i: T,
    arm_j: T,
    c: &ContactCoefficients,
) -> ContactTerms<T> {
    let zero = T::splat(0.0);
    let sqrt_r_xi = (r_eff * xi).sqrt();
    let elastic = T::splat(c.hertz) * sqrt_r_xi * xi;
    let v_n = v_rel.dot(n);
    // No overlap (a masked lane of a kernel), no force: damping alone must not pull.
    let normal = xi.select_gt(
        zero,
        T::splat(-c.gamma_n).mul_add(v_n, elastic).max(zero),
        zero,
    );
    let damping_n = normal - elastic;

    // Tangential: viscous, -gamma_t v_t, unless Coulomb caps it at mu N, where
    // (gamma_t |v_t|)^2 > (mu N)^2; only then are |v_t| and a division needed.
    let v_t = n.mul_add(-v_n, v_rel);
    let speed2 = v_t.dot(v_t);
    let gamma_t = T::splat(c.gamma_t);
    let cap = T::splat(c.friction) * normal;
    let excess = normal.select_gt(
        zero,
        (gamma_t * gamma_t).mul_add(speed2, -(cap * cap)),
        zero,
    );
    let mut coef = normal.select_gt(zero, gamma_t, zero);
    if excess.any_positive() {
        coef = excess.select_gt(zero, cap / speed2.sqrt(), coef);
    }
    // F_t = -coef v_t. Both torques are -a (n x F_t) = (coef a) (n x v_t), and the friction
    // power is F_t . v_t = -coef |v_t|^2.
    let force_j = v_t.mul_add(-coef, n.scale(normal));
    let spin = n.cross_fused(v_t);
    ContactTerms {
        force_j,
        torque_i: spin.scale(coef * arm_i),
        torque_j: spin.scale(coef * arm_j),
        energy: T::splat(0.4) * elastic * xi,
        dissipation: coef.mul_add(speed2, -(damping_n * v_n)),
        normal_force: normal,
        elastic,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coeff() -> ContactCoefficients {
        ContactCoefficients::new(3e9, 0.2, 3e9, 0.2, 1e-4, 1e-4, 1.0)
    }

    fn body(x: DVec3, v: DVec3, w: DVec3) -> Body {
        Body {
            x,
            v,
            w,
            r: 0.25e-3,
        }
    }

    #[test]
    fn zero_overlap_gives_exact_zeros_at_any_velocity() {
        // Sliding, approaching and spinning fast: at xi = 0 nothing may leak through,
        // not even a rounding-sized term (kernels add masked lanes unmultiplied).
        let c = coeff();
        let n = V3::new(0.6, -0.8, 0.0);
        for v in [
            V3::new(3.0, 40.0, -7.0),
            V3::new(-250.0, 0.5, 1e3),
            V3::new(0.0, 0.0, 0.0),
        ] {
            let t = contact_law(n, 0.0, 1.25e-4, v, 2.5e-4, 2.5e-4, &c);
            for x in [
                t.force_j.x,
                t.force_j.y,
                t.force_j.z,
                t.torque_i.x,
                t.torque_i.y,
                t.torque_i.z,
                t.torque_j.x,
                t.torque_j.y,
                t.torque_j.z,
                t.energy,
                t.dissipation,
                t.normal_force,
            ] {
                assert_eq!(x, 0.0, "velocity {v:?}");
            }
        }
    }

    #[test]
    fn no_force_without_overlap() {
        let a = body(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
        let b = body(DVec3::new(0.5e-3, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO);
        assert!(hertz_contact(&a, &b, &coeff()).is_none());
    }

    #[test]
    fn normal_force_is_minus_energy_gradient() {
        let c = ContactCoefficients {
            gamma_n: 0.0,
            gamma_t: 0.0,
            ..coeff()
        };
        let at = |dx: f64| {
            let a = body(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
            let b = body(DVec3::new(0.49e-3 + dx, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO);
            hertz_contact(&a, &b, &c).unwrap()
        };
        let h = 1e-10;
        let fd = -(at(h).energy - at(-h).energy) / (2.0 * h);
        let f = at(0.0).force_j.x;
        assert!((fd - f).abs() < 1e-6 * f, "{fd} vs {f}");
    }

    #[test]
    fn momentum_and_angular_momentum_balance() {
        let a = body(
            DVec3::ZERO,
            DVec3::new(1.0, 2.0, 0.0),
            DVec3::new(100.0, 0.0, 30.0),
        );
        let b = body(
            DVec3::new(0.3e-3, 0.3e-3, 0.1e-3),
            DVec3::new(-1.0, 0.5, 3.0),
            DVec3::new(0.0, -50.0, 20.0),
        );
        let r = hertz_contact(&a, &b, &coeff()).unwrap();
        // Forces -F on a, +F on b; total torque about the origin must vanish.
        let total = r.torque_i + r.torque_j + (b.x - a.x).cross(r.force_j);
        // Round-off scale: the largest term, |d| |F|.
        let scale = (b.x - a.x).length() * r.force_j.length();
        assert!(total.length() < 1e-14 * scale, "{total}");
        assert!(r.dissipation >= 0.0);
    }

    #[test]
    fn friction_is_capped_by_coulomb() {
        let c = ContactCoefficients {
            gamma_t: 1e6,
            ..coeff()
        };
        let a = body(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
        let b = body(
            DVec3::new(0.49e-3, 0.0, 0.0),
            DVec3::new(0.0, 5.0, 0.0),
            DVec3::ZERO,
        );
        let r = hertz_contact(&a, &b, &c).unwrap();
        let ft = r.force_j.y.abs();
        assert!((ft - c.friction * r.normal_force).abs() < 1e-12 * ft);
        assert!(r.force_j.y < 0.0);
    }

    #[test]
    fn normal_force_and_energy_are_the_closed_form() {
        // Two Table I elements (E^p = 3.0 GPa, nu = 0.2, d_e = 0.5 mm; nu from MODEL.md), by
        // hand: E* = E / (2 (1 - nu^2)) = 3.0e9 / 1.92 = 1.5625e9 Pa, R* = r / 2 = 1.25e-4 m.
        // At xi = 10 um: F = (4/3) E* sqrt(R*) xi^(3/2) = 0.736 569 563 7 N and
        // U = (8/15) E* sqrt(R*) xi^(5/2) = 2.946 278 255e-6 J.
        // Unequal spheres of 0.2 and 0.3 mm, the second of the plate's material (1000 GPa,
        // nu = 0.2): R* = 0.2 * 0.3 / 0.5 mm = 1.2e-4 m, 1/E* = 0.96 / 3e9 + 0.96 / 1e12 =
        // 3.2096e-10 / Pa, E* = 3.115 653 040 877 368e9 Pa.
        let el = crate::params::Params::default().elements;
        assert_eq!(
            (el.youngs_modulus_pa, el.poisson_ratio, el.diameter_m),
            (3.0e9, 0.2, 0.5e-3),
            "Table I"
        );
        let hertz = |e_star: f64, r_star: f64, xi: f64| {
            let f = 4.0 / 3.0 * e_star * r_star.sqrt() * xi.powf(1.5);
            (f, 8.0 / 15.0 * e_star * r_star.sqrt() * xi.powf(2.5))
        };
        let xi = 1e-5;
        let (f, u) = hertz(1.5625e9, 1.25e-4, xi);
        assert!((f - 0.736_569_563_7).abs() < 1e-10 && (u - 2.946_278_255e-6).abs() < 1e-15);
        for (r_i, r_j, e_j, e_star, r_star) in [
            (0.25e-3, 0.25e-3, 3.0e9, 1.5625e9, 1.25e-4),
            (0.2e-3, 0.3e-3, 1.0e12, 3.115_653_040_877_368e9, 1.2e-4),
        ] {
            let c = ContactCoefficients::new(3.0e9, 0.2, e_j, 0.2, 0.0, 0.0, 1.0);
            let a = Body {
                r: r_i,
                ..body(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO)
            };
            let b = Body {
                r: r_j,
                ..body(
                    DVec3::new(r_i + r_j - xi, 0.0, 0.0),
                    DVec3::ZERO,
                    DVec3::ZERO,
                )
            };
            let r = hertz_contact(&a, &b, &c).unwrap();
            // The overlap the law sees, r_i + r_j - |x_j - x_i|, is xi to the rounding of
            // the 0.5 mm centre distance (1e-16 of it, 5e-15 of xi), which F (xi^1.5) and U
            // (xi^2.5) carry as at most 1.5e-14: 1e-13 holds that and catches any factor in
            // E* or R*.
            let (f, u) = hertz(e_star, r_star, xi);
            assert!(
                (r.force_j.x - f).abs() < 1e-13 * f,
                "{r_i}: {} vs {f}",
                r.force_j.x
            );
            assert!((r.normal_force - f).abs() < 1e-13 * f);
            assert!(
                (r.energy - u).abs() < 1e-13 * u,
                "{r_i}: {} vs {u}",
                r.energy
            );
            assert!(r.force_j.y == 0.0 && r.force_j.z == 0.0);
        }
    }

    #[test]
    fn unequal_spheres_turn_about_their_own_contact_points() {
        // Radii 0.2 and 0.3 mm overlapping by xi along a generic normal, sliding and spinning.
        // By hand (module doc): the contact point lies a_i = r_i - xi/2 from i along n and
        // a_j = r_j - xi/2 from j against it; its velocities are v_i + w_i x (a_i n) and
        // v_j + w_j x (-a_j n), v_rel their difference (j minus i), v_n = v_rel . n and
        // v_t = v_rel - v_n n; F_j = ((4/3) E* sqrt(R* xi) xi - gamma_n v_n) n + F_t with
        // F_t = -gamma_t v_t below the Coulomb cap and -mu F_n v_t / |v_t| above it; the
        // torques are those of -F_j and F_j at the contact point: T_i = a_i n x (-F_j),
        // T_j = -a_j n x F_j. E* = 1.5625e9 Pa and R* = 1.2e-4 m (see the closed-form test).
        let (r_i, r_j, xi) = (0.2e-3, 0.3e-3, 2e-5);
        let n = DVec3::new(0.3, -0.5, 0.8).normalize();
        let a = Body {
            x: DVec3::ZERO,
            v: DVec3::new(0.4, -1.1, 0.3),
            w: DVec3::new(900.0, -300.0, 1500.0),
            r: r_i,
        };
        let b = Body {
            x: (r_i + r_j - xi) * n,
            v: DVec3::new(-0.7, 0.2, 0.5),
            w: DVec3::new(-400.0, 1200.0, 200.0),
            r: r_j,
        };
        // The overlap and normal as the positions give them, so that only the law differs.
        let d = b.x - a.x;
        let (n, xi) = (d.normalize(), r_i + r_j - d.length());
        let (arm_i, arm_j) = (r_i - 0.5 * xi, r_j - 0.5 * xi);
        let v_rel = (b.v + b.w.cross(-arm_j * n)) - (a.v + a.w.cross(arm_i * n));
        let v_n = v_rel.dot(n);
        let v_t = v_rel - v_n * n;
        for (gamma_t, capped) in [(1e-4, false), (1e3, true)] {
            let c = ContactCoefficients { gamma_t, ..coeff() };
            let f_n = 4.0 / 3.0 * 1.5625e9 * (1.2e-4 * xi).sqrt() * xi - c.gamma_n * v_n;
            assert_eq!(gamma_t * v_t.length() > c.friction * f_n, capped);
            let f_t = if capped {
                -c.friction * f_n * v_t.normalize()
            } else {
                -gamma_t * v_t
            };
            let f_j = f_n * n + f_t;
            // n x F_j = n x F_t: taken from F_t, whose 1e-4 N would otherwise carry the
            // rounding of F_n (2 N).
            let (t_i, t_j) = (arm_i * n.cross(-f_t), -arm_j * n.cross(f_t));
            let r = hertz_contact(&a, &b, &c).unwrap();
            // Every term is a product of a few roundings of quantities of its own size, so
            // the law and the hand formula agree to ~1e-16 of the force and of the friction
            // torque (observed: exactly and <= 2.1e-16); 1e-14 holds that, and a lever arm
            // of the other sphere (50% off) or without its half overlap (3% off) fails by far.
            let (tf, tt) = (1e-14 * f_j.length(), 1e-14 * t_j.length().max(t_i.length()));
            assert!(
                (r.force_j - f_j).length() < tf,
                "{capped}: {} vs {f_j}",
                r.force_j
            );
            assert!(
                (r.torque_i - t_i).length() < tt,
                "{capped}: {} vs {t_i}",
                r.torque_i
            );
            assert!(
                (r.torque_j - t_j).length() < tt,
                "{capped}: {} vs {t_j}",
                r.torque_j
            );
            // Angular momentum about any fixed point o is conserved: (x_i - o) x F_i +
            // (x_j - o) x F_j + T_i + T_j = 0, here with o 3 mm off.
            let o = DVec3::new(3e-3, -1e-3, 2e-3);
            let total =
                (a.x - o).cross(-r.force_j) + (b.x - o).cross(r.force_j) + r.torque_i + r.torque_j;
            // The two moments about o (3.7 mm arms) cancel to their rounding, 1e-16 of
            // |o| |F|.
            assert!(total.length() < 1e-14 * 3.7e-3 * f_j.length(), "{total}");
        }
    }
}
