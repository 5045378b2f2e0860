//! Beam-truss bond: a 3D Euler-Bernoulli beam between two particle centres (MODEL.md section 1).
//!
//! The bond joins particles i and j. Cross-section diameter d_b gives A = pi d_b^2 / 4,
//! I_b = pi d_b^4 / 64 and J = 2 I_b. At creation it stores its rest length L0 and, in the body
//! frame of each end particle, the bond frame (x axis along the initial chord, y perpendicular),
//! so the frame turns with the particle.
//!
//! At time t, with chord d = x_j - x_i, L = |d|, n = d / L, P = I - n n^T, and the current end
//! axes e_i, e_j (x) and y_i, y_j (y):
//!
//! - axial strain eps = (L - L0) / L0; bending vectors b_i = n x e_i, b_j = n x e_j;
//!   twist s = n . (y_i x y_j);
//! - stored energy, with k_b = 2 E_b I_b / L0:
//!   U = (1/2) E_b A L0 eps^2 + k_b (b_i.b_i + b_i.b_j + b_j.b_j) + (G_b J / (2 L0)) s^2;
//! - g_i = k_b (2 b_i + b_j), g_j = k_b (b_i + 2 b_j), h = G_b J s / L0,
//!   q = e_i x g_i + e_j x g_j + h (y_i x y_j);
//! - force on j: F_j = -E_b A eps n - P q / L, force on i: F_i = -F_j;
//! - torque on i: T_i = -e_i x (g_i x n) - h [ (n.y_i) y_j - (y_i.y_j) n ];
//! - torque on j: T_j = -e_j x (g_j x n) - h [ (y_i.y_j) n - (n.y_j) y_i ].
//!
//! Every force and torque is the exact gradient of U, so the bond conserves energy, linear and
//! angular momentum (F_i + F_j = 0, T_i + T_j + d x F_j = 0). For small angles it is the balanced
//! Euler-Bernoulli element: end moments (2 E I / L0)(2 phi_i + phi_j), transverse force
//! 6 E I (phi_i + phi_j) / L0^2.
//!
//! **Shear-deformable (Timoshenko) beams** ([`BeamTheory::Timoshenko`]). The bending energy in
//! modes, k_b [(3/4)(b_i + b_j)^2 + (1/4)(b_i - b_j)^2], has a symmetric (S-shaped) mode that
//! carries the transverse force and an antisymmetric (arc) mode that does not. Shear
//! deformation softens only the first, by 1 / (1 + Phi) with Phi = 12 E_b I_b / (kappa G_b A L0^2)
//! (kappa the shear coefficient):
//!   U_bend = k_d (b_i.b_i + b_j.b_j) + k_c b_i.b_j,
//!   k_d = k_b (4 + Phi) / (4 (1 + Phi)), k_c = k_b (2 - Phi) / (2 (1 + Phi)),
//! g_i = 2 k_d b_i + k_c b_j, g_j = k_c b_i + 2 k_d b_j. For small angles: end moments
//! (E I / (L0 (1 + Phi))) ((4 + Phi) phi_i + (2 - Phi) phi_j), transverse force
//! 6 E I (phi_i + phi_j) / (L0^2 (1 + Phi)), the textbook Timoshenko element. Phi = 0 is the
//! Euler-Bernoulli beam (k_d = k_c = k_b).
//!
//! Breaking (the paper's elliptic rule): the bond breaks the first step at which
//! (eps / eps_th)^2 + theta / theta_th >= 1. With `tension_only`, negative strain counts as zero.
//! The angle theta ([`BreakingAngle`]):
//! - `chord` (the 2008 model paper's definition): max(theta_i, theta_j), theta_i =
//!   atan2(|n x e_i|, n . e_i), each end's carried axis against the chord; torsion does not enter;
//! - `relative`: the angle between the two ends' axes, atan2(|e_i x e_j|, e_i . e_j), the relative
//!   rotation of the ends without twist (zero for an S-shaped bond);
//! - `chord-and-twist`: sqrt(max(theta_i, theta_j)^2 + psi^2), psi = asin(|s|) the twist.

use glam::DVec3;

use crate::dem::kernels::lanes::{Real, V3};
pub use crate::params::{BeamTheory, BreakingAngle};

/// Stiffness coefficients of one beam, precomputed from its material and rest length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamStiffness {
    /// Axial rigidity E_b A, N.
    pub axial: f64,
    /// Bending coefficient k_d of b_i.b_i and b_j.b_j, N m: k_b = 2 E_b I_b / L0 for an
    /// Euler-Bernoulli beam.
    pub bending: f64,
    /// Bending coefficient k_c of b_i.b_j, N m: k_b for an Euler-Bernoulli beam.
    pub bending_cross: f64,
    /// Torsional coefficient G_b J / L0, N m.
    pub torsion: f64,
    /// Whether k_c is its own coefficient (a Timoshenko beam), so the law takes its general form.
    pub shear: bool,
}

impl BeamStiffness {
    /// Euler-Bernoulli coefficients for Young's modulus `e` (Pa), shear modulus `g` (Pa),
    /// cross-section diameter `d` (m) and rest length `l0` (m).
    pub fn new(e: f64, g: f64, d: f64, l0: f64) -> Self {
        let area = std::f64::consts::PI * d * d / 4.0;
        let i_b = std::f64::consts::PI * d.powi(4) / 64.0;
        let j = 2.0 * i_b;
        let k_b = 2.0 * e * i_b / l0;
        Self {
            axial: e * area,
            bending: k_b,
            bending_cross: k_b,
            torsion: g * j / l0,
            shear: false,
        }
    }

    /// The coefficients of `theory`; a Timoshenko beam takes the shear coefficient `kappa`.
    pub fn of(theory: BeamTheory, e: f64, g: f64, d: f64, l0: f64, kappa: f64) -> Self {
        let eb = Self::new(e, g, d, l0);
        match theory {
            BeamTheory::EulerBernoulli => eb,
            BeamTheory::Timoshenko => {
                let phi = shear_parameter(e, g, d, l0, kappa);
                let k_b = eb.bending;
                Self {
                    bending: k_b * (4.0 + phi) / (4.0 * (1.0 + phi)),
                    bending_cross: k_b * (2.0 - phi) / (2.0 * (1.0 + phi)),
                    shear: true,
                    ..eb
                }
            }
        }
    }
}

/// Timoshenko's Phi = 12 E I / (kappa G A L0^2) of a circular section of diameter `d`
/// (I / A = d^2 / 16): 3 E d^2 / (4 kappa G L0^2).
pub fn shear_parameter(e: f64, g: f64, d: f64, l0: f64, kappa: f64) -> f64 {
    0.75 * e * d * d / (kappa * g * l0 * l0)
}

/// Current geometry of a bond: chord and the two end frames, in world coordinates.
#[derive(Debug, Clone, Copy)]
pub struct BeamGeometry {
    /// Chord d = x_j - x_i, m.
    pub chord: DVec3,
    /// Bond x axis as end i sees it (unit).
    pub e_i: DVec3,
    /// Bond y axis at end i (unit, perpendicular to e_i).
    pub y_i: DVec3,
    /// Bond x axis as end j sees it (unit).
    pub e_j: DVec3,
    /// Bond y axis at end j (unit).
    pub y_j: DVec3,
}

/// What the beam law returns for one bond.
#[derive(Debug, Clone, Copy, Default)]
pub struct BeamResponse {
    /// Force on particle j, N (the force on i is its negative).
    pub force_j: DVec3,
    /// Torque on particle i, N m.
    pub torque_i: DVec3,
    /// Torque on particle j, N m.
    pub torque_j: DVec3,
    /// Stored elastic energy U, J.
    pub energy: f64,
    /// Axial strain eps.
    pub strain: f64,
    /// sin theta = |n x e| at ends i and j.
    pub bend_sin: [f64; 2],
    /// cos theta = n . e at ends i and j.
    pub bend_cos: [f64; 2],
    /// Twist s = n . (y_i x y_j).
    pub twist: f64,
}

impl BeamResponse {
    /// Larger of the two bending angles theta_i, theta_j (rad).
    pub fn bending_angle(&self) -> f64 {
        let ti = self.bend_sin[0].atan2(self.bend_cos[0]);
        let tj = self.bend_sin[1].atan2(self.bend_cos[1]);
        ti.max(tj)
    }
}

/// Evaluates the beam law (forces, torques, energy and breaking measures) for one bond.
#[inline]
pub fn beam_bond(g: &BeamGeometry, l0: f64, k: &BeamStiffness) -> BeamResponse {
    let frames = BeamFrames {
        chord: g.chord.into(),
        e_i: g.e_i.into(),
        y_i: g.y_i.into(),
        e_j: g.e_j.into(),
        y_j: g.y_j.into(),
    };
    let stiffness = (k.axial, k.bending, k.bending_cross, k.torsion);
    let t = if k.shear {
        beam_law::<f64, true>(&frames, l0, 1.0 / l0, stiffness)
    } else {
        beam_law::<f64, false>(&frames, l0, 1.0 / l0, stiffness)
    };
    BeamResponse {
        force_j: t.force_j.into(),
        torque_i: t.torque_i.into(),
        torque_j: t.torque_j.into(),
        energy: t.energy,
        strain: t.strain,
        bend_sin: t.bend_sin2.map(f64::sqrt),
        bend_cos: t.bend_cos,
        twist: t.twist,
    }
}

/// [`BeamGeometry`] over any [`Real`] (one bond, or four in lanes).
#[derive(Debug, Clone, Copy)]
pub struct BeamFrames<T> {
    /// Chord x_j - x_i.
    pub chord: V3<T>,
    /// x axis at end i.
    pub e_i: V3<T>,
    /// y axis at end i.
    pub y_i: V3<T>,
    /// x axis at end j.
    pub e_j: V3<T>,
    /// y axis at end j.
    pub y_j: V3<T>,
}

/// [`BeamResponse`] over any [`Real`].
#[derive(Debug, Clone, Copy)]
pub struct BeamTerms<T> {
    /// Force on j.
    pub force_j: V3<T>,
    /// Torque on i.
    pub torque_i: V3<T>,
    /// Torque on j.
    pub torque_j: V3<T>,
    /// Stored energy.
    pub energy: T,
    /// Axial strain.
    pub strain: T,
    /// Chord length L.
    pub length: T,
    /// Chord direction n.
    pub direction: V3<T>,
    /// sin^2 theta = |n x e|^2 at i and j.
    pub bend_sin2: [T; 2],
    /// cos theta at i and j.
    pub bend_cos: [T; 2],
    /// Twist s = n . (y_i x y_j).
    pub twist: T,
}

/// The beam law of the module doc, for one bond or for a pack of lanes, with the stiffnesses
/// (E_b A, k_d, k_c, G_b J / L0) of [`BeamStiffness`]; `inv_l0` = 1 / L0 (stored, so the step
/// kernel does not divide). With `SHEAR` the bending energy has its general form
/// k_d (b_i.b_i + b_j.b_j) + k_c b_i.b_j; without, k_c is not read and the form is the
/// Euler-Bernoulli k_b (b_i.b_i + b_i.b_j + b_j.b_j) with k_b = k_d.
#[inline(always)]
pub fn beam_law<T: Real, const SHEAR: bool>(
    g: &BeamFrames<T>,
    l0: T,
    inv_l0: T,
    (axial, bending, bending_cross, torsion): (T, T, T, T),
) -> BeamTerms<T> {
    let len = g.chord.length();
    let inv_len = T::splat(1.0) / len;
    let n = g.chord.scale(inv_len);
    let eps = (len - l0) * inv_l0;
    let b_i = n.cross(g.e_i);
    let b_j = n.cross(g.e_j);
    let yy = g.y_i.cross(g.y_j);
    let s = n.dot(yy);

    // Fused operations from here on. Each term below that matters at rest (forces, torques,
    // energy, sin^2) is built from eps, b_i, b_j and s, exactly zero there, so it stays zero.
    //
    // P q and T_i in a reduced form, equal to the module doc's for unit n, e_i and e_j (so to
    // rounding), from c = n . e, e x b = n - c e and P e = b x n:
    //   P q = k_b n x (a_i b_i + a_j b_j) + h (y_i x y_j - s n), a_i = 2 c_i + c_j,
    //   a_j = c_i + 2 c_j; e_i x (n x g_i) = -c_i g_i - k_b tau n, tau = e_j . b_i.
    // T_j follows from the balance of angular momentum, T_i + T_j + d x F_j = 0 with
    // d x F_j = -n x P q: T_j = n x P q - T_i. Against the cross products of g_i and g_j
    // this takes about 30 fewer multiplications per bond.
    //
    // In the general (SHEAR) form, with alpha = 2 k_d and beta = k_c: a_i = alpha c_i + beta c_j,
    // a_j = alpha c_j + beta c_i, and T_i's bending part is -alpha c_i b_i - beta c_i b_j -
    // beta tau n; the Euler-Bernoulli form is alpha = 2 k_b, beta = k_b.
    let two = T::splat(2.0);
    let (c_i, c_j) = (n.dot(g.e_i), n.dot(g.e_j));
    let tau = g.e_j.dot(b_i);
    let h = torsion * s;
    let (bend, bending_torque) = if SHEAR {
        let alpha = two * bending;
        let bend = b_j.mul_add(
            c_i.mul_add(bending_cross, alpha * c_j),
            b_i.scale(c_j.mul_add(bending_cross, alpha * c_i)),
        );
        let beta_ci = bending_cross * c_i;
        let torque = n.mul_add(
            -(bending_cross * tau),
            b_j.mul_add(-beta_ci, b_i.scale(-(alpha * c_i))),
        );
        (bend, torque)
    } else {
        let kc_i = bending * c_i;
        let bend = b_j.mul_add(
            bending * c_j.mul_add(two, c_i),
            b_i.scale(bending * c_i.mul_add(two, c_j)),
        );
        let torque = n.mul_add(
            -(bending * tau),
            b_j.mul_add(-kc_i, b_i.scale(-(kc_i + kc_i))),
        );
        (bend, torque)
    };
    let q_perp = n.mul_add(-s, yy).mul_add(h, n.cross_fused(bend));

    let force_j = q_perp.mul_add(-inv_len, n.scale(-(axial * eps)));
    let yi_yj = g.y_i.dot(g.y_j);
    let w_i = n.mul_add(-yi_yj, g.y_j.scale(n.dot(g.y_i)));
    let torque_i = w_i.mul_add(-h, bending_torque);
    let torque_j = n.cross_fused(q_perp) - torque_i;

    let half = T::splat(0.5);
    let (bi2, bj2) = (b_i.dot(b_i), b_j.dot(b_j));
    let stored_bending = if SHEAR {
        bending.mul_add(
            bi2 + bj2,
            bending_cross.mul_add(b_i.dot(b_j), half * torsion * s * s),
        )
    } else {
        bending.mul_add(bi2 + b_i.dot(b_j) + bj2, half * torsion * s * s)
    };
    let energy = (half * axial * l0 * eps).mul_add(eps, stored_bending);
    BeamTerms {
        force_j,
        torque_i,
        torque_j,
        energy,
        strain: eps,
        length: len,
        direction: n,
        bend_sin2: [bi2, bj2],
        bend_cos: [c_i, c_j],
        twist: s,
    }
}

/// Which term of the breaking rule dominated when a bond broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BreakMode {
    /// The strain term (eps / eps_th)^2 was the larger.
    Axial,
    /// The bending term max(theta) / theta_th was the larger.
    Bending,
}

impl BreakMode {
    /// Name used in output files.
    pub fn as_str(self) -> &'static str {
        match self {
            BreakMode::Axial => "axial",
            BreakMode::Bending => "bending",
        }
    }
}

/// The measures of the rule's angle for one bond or for lanes: (sin^2, cos) of two angles,
/// of which the rule takes the larger, and the twist's sine where the twist enters.
#[derive(Debug, Clone, Copy)]
pub struct RuleAngles<T> {
    /// (sin^2, cos) of each angle.
    pub ends: [(T, T); 2],
    /// s = sin psi, for [`BreakingAngle::ChordAndTwist`].
    pub twist: Option<T>,
}

impl BreakingAngle {
    /// The rule's measures at a bond's `frames`, from its law's `terms`.
    #[inline(always)]
    pub fn angles<T: Real>(self, frames: &BeamFrames<T>, terms: &BeamTerms<T>) -> RuleAngles<T> {
        let chord = [
            (terms.bend_sin2[0], terms.bend_cos[0]),
            (terms.bend_sin2[1], terms.bend_cos[1]),
        ];
        match self {
            BreakingAngle::Chord => RuleAngles {
                ends: chord,
                twist: None,
            },
            BreakingAngle::Relative => {
                let r = frames.e_i.cross(frames.e_j);
                let end = (r.dot(r), frames.e_i.dot(frames.e_j));
                RuleAngles {
                    ends: [end, end],
                    twist: None,
                }
            }
            BreakingAngle::ChordAndTwist => RuleAngles {
                ends: chord,
                twist: Some(terms.twist),
            },
        }
    }

    /// The rule's angle of one bond (rad), from its geometry and its law's response: the
    /// same value as [`RuleAngles::angle`] of the bond's lanes.
    pub fn angle(self, g: &BeamGeometry, r: &BeamResponse) -> f64 {
        match self {
            BreakingAngle::Chord => r.bending_angle(),
            BreakingAngle::Relative => g.e_i.cross(g.e_j).length().atan2(g.e_i.dot(g.e_j)),
            BreakingAngle::ChordAndTwist => r.bending_angle().hypot(twist_angle(r.twist)),
        }
    }
}

/// The twist angle psi = asin(|s|) of the twist measure s.
fn twist_angle(s: f64) -> f64 {
    s.abs().min(1.0).asin()
}

impl RuleAngles<f64> {
    /// The angle (rad): the larger of atan2(sqrt(sin^2), cos), combined with the twist
    /// asin(|s|) as sqrt(theta^2 + psi^2) where it enters.
    pub fn angle(&self) -> f64 {
        let at = |(s2, c): (f64, f64)| s2.sqrt().atan2(c);
        let bend = at(self.ends[0]).max(at(self.ends[1]));
        match self.twist {
            None => bend,
            Some(s) => bend.hypot(twist_angle(s)),
        }
    }
}

/// The elliptic breaking rule: `Some(mode)` when (eps / eps_th)^2 + theta / theta_th >= 1 for
/// the bond's `strain` eps and rule angle `theta` (rad), with the dominant term. The step
/// kernel calls it only for the lanes [`surely_intact`] does not clear.
#[inline]
pub fn breaking_rule(
    strain: f64,
    theta: f64,
    eps_th: f64,
    theta_th: f64,
    tension_only: bool,
) -> Option<BreakMode> {
    let eps = if tension_only {
        strain.max(0.0)
    } else {
        strain
    };
    let a = eps / eps_th;
    let axial = a * a;
    let bending = theta / theta_th;
    (axial + bending >= 1.0).then_some(if axial >= bending {
        BreakMode::Axial
    } else {
        BreakMode::Bending
    })
}

/// K in the bound asin(s) <= s (1 + K s^2) on [0, 1]: (asin(s)/s - 1)/s^2 is a power series
/// in s^2 with positive coefficients, so it is largest at s = 1, where it is pi/2 - 1 =
/// 0.570796...; K is that rounded up.
const ASIN_SLACK: f64 = 0.5708;

/// Margin of [`surely_intact`], in units of the rule's left side: a bond is cleared only when
/// the bound is below 1 - `RULE_MARGIN`, far above the rounding of either evaluation (~1e-15).
const RULE_MARGIN: f64 = 1e-12;

/// A conservative test of the breaking rule with multiplications only, for lanes: positive
/// only where the bond is certainly intact, that is where
/// `theta_b / theta_th + (eps / eps_th)^2 < 1 - RULE_MARGIN` for an upper bound theta_b of
/// the rule's angle; zero or negative (or NaN) where [`breaking_rule`] must decide.
///
/// With s^2 = sin^2 theta and cos theta > 0 (theta < pi/2), theta = asin(s) <=
/// s (1 + K s^2) (`ASIN_SLACK`), 0.2% above theta at theta = 3.5 degrees; so theta^2 is at
/// most w = s^2 (1 + K s^2)^2, the larger of the two angles' w, plus the twist's where it
/// enters (theta^2 + psi^2 with psi = asin(|s|)). Multiplying the rule by eps_th^2 theta_th and
/// squaring both (positive) sides gives w c^2 < m^2 with c = eps_th^2 and
/// m = theta_th (c (1 - margin) - eps^2) > 0.
#[inline(always)]
pub fn surely_intact<T: Real>(strain: T, eps_th: T, theta_th: T, angles: &RuleAngles<T>) -> T {
    let zero = T::splat(0.0);
    let c = eps_th * eps_th;
    let m = theta_th * (c * T::splat(1.0 - RULE_MARGIN) - strain * strain);
    let bound = |s2: T| {
        let u = T::splat(1.0) + T::splat(ASIN_SLACK) * s2;
        s2 * u * u
    };
    let end = |(s2, cos): (T, T)| cos.select_gt(zero, bound(s2), T::splat(f64::INFINITY));
    let bend = end(angles.ends[0]).max(end(angles.ends[1]));
    let worst = match angles.twist {
        None => bend,
        Some(s) => bend + bound(s * s),
    };
    m.select_gt(zero, m * m - worst * (c * c), T::splat(-1.0))
}

#[cfg(test)]
mod tests;
