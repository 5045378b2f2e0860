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
//!
//! The step pipeline runs stage 1 through [`FirstHalf`]: [`half_kick`] and [`drift_rotate`]
//! of four or eight particles at a time in SIMD lanes, with the scalar functions' operations
//! in their order, so that the results are the same bits.

use std::ops::Range;

use glam::{DQuat, DVec3};

use crate::dem::kernels::lanes::{F4, Lanes, V3, flat3, flat3_mut, flat4, flat4_mut};
use crate::isa::Isa;
#[cfg(target_arch = "x86_64")]
use crate::isa::Level;
use crate::spatial::Drift;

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

/// Stage 1 of a chunk of particles: [`half_kick`] and [`drift_rotate`] of each, with its
/// displacement since the Verlet build added to the staleness summary ([`Drift`]).
///
/// Four or eight particles at a time in SIMD lanes, with the operations of the scalar
/// functions in their order and no fused multiply-add, so every lane gives the scalar result
/// bit for bit (a test checks it). A group in which some particle turns by more than the
/// Taylor range of [`drift_rotate`], or whose spin is not finite, runs the scalar functions
/// instead, as does the chunk's remainder. A group's particles are consecutive, so their
/// records move as whole vectors, transposed in registers ([`Lanes::load_vec3s`],
/// [`Lanes::store_quats`]).
///
/// Whole-record loads take about a quarter off the stage against one load or store per lane
/// and component (docs/performance.md, "Stage 1").
pub struct FirstHalf<'a> {
    /// Forces, N.
    pub f: &'a [DVec3],
    /// Torques, N m.
    pub t: &'a [DVec3],
    /// 1 / m.
    pub inv_mass: &'a [f64],
    /// 1 / I.
    pub inv_inertia: &'a [f64],
    /// Positions at the last Verlet build.
    pub reference: &'a [DVec3],
    /// Free particles' clearances (0 for ordinary ones).
    pub clearance: &'a [f32],
    /// The staleness test's shift u.
    pub shift: DVec3,
    /// Time step, s.
    pub dt: f64,
    /// The lane path.
    pub isa: Isa,
}

impl FirstHalf<'_> {
    /// Particles `base..base + n`, whose positions, orientations, velocities and spins are
    /// `bodies` (n of each); returns their [`Drift`].
    pub fn run_chunk(&self, base: usize, bodies: Bodies<'_>) -> Drift {
        match self.isa.level() {
            // SAFETY: an Isa at this level exists only where the CPU has it (crate::isa).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { self.run_chunk_avx512(base, bodies) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { self.run_chunk_avx2(base, bodies) },
            _ => self.chunk::<F4>(base, bodies),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_chunk_avx2(&self, base: usize, bodies: Bodies<'_>) -> Drift {
        self.chunk::<crate::dem::kernels::lanes::F4Avx>(base, bodies)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    fn run_chunk_avx512(&self, base: usize, bodies: Bodies<'_>) -> Drift {
        self.chunk::<crate::dem::kernels::lanes::F8Avx512>(base, bodies)
    }

    /// The scalar functions alone, for testing the lanes against.
    pub fn run_chunk_scalar(&self, base: usize, bodies: Bodies<'_>) -> Drift {
        let mut drift = Drift::default();
        let n = bodies.0.len();
        self.scalar(base, 0..n, bodies, &mut drift);
        drift
    }

    /// The scalar functions for chunk particles `range` (`base + range` in the global arrays).
    #[inline(always)]
    fn scalar(&self, base: usize, range: Range<usize>, (x, q, v, w): Bodies<'_>, d: &mut Drift) {
        let half_dt = 0.5 * self.dt;
        for m in range {
            let a = base + m;
            let (f, t, im, ii) = (self.f[a], self.t[a], self.inv_mass[a], self.inv_inertia[a]);
            half_kick(&mut v[m], &mut w[m], f, t, im, ii, half_dt);
            drift_rotate(&mut x[m], &mut q[m], v[m], w[m], self.dt);
            d.add(x[m] - self.reference[a], self.shift, self.clearance[a]);
        }
    }

    #[inline(always)]
    fn chunk<L: Lanes>(&self, base: usize, bodies: Bodies<'_>) -> Drift {
        let (x, q, v, w) = bodies;
        let n = x.len();
        // The unchecked record loads and stores in `group` rely on these bounds, checked once
        // per chunk: every record index is below base + n <= f.len(), and 4 f.len() fits the
        // 32-bit offsets of the lane-by-lane forms.
        assert!(q.len() == n && v.len() == n && w.len() == n);
        assert!(base + n <= self.f.len() && base + n <= self.t.len());
        assert!(base + n <= self.inv_mass.len() && base + n <= self.inv_inertia.len());
        assert!(base + n <= self.reference.len() && base + n <= self.clearance.len());
        assert!(
            4 * self.f.len() < i32::MAX as usize,
            "too many particles for 32-bit gathers"
        );
        let mut drift = Drift::default();
        let mut lanes = LaneDrift::<L>::new();
        let mut k = 0;
        while k + L::N <= n {
            if !self.group::<L>(base, k, (x, q, v, w), &mut lanes) {
                self.scalar(base, k..k + L::N, (x, q, v, w), &mut drift);
            }
            k += L::N;
        }
        self.scalar(base, k..n, (x, q, v, w), &mut drift);
        lanes.merge_into(drift)
    }

    /// Particles `k..k + L::N` of the chunk (`base + k..` in the global arrays); false, with
    /// nothing written, where the scalar functions must take the group.
    #[inline(always)]
    fn group<L: Lanes>(
        &self,
        base: usize,
        k: usize,
        (x, q, v, w): Bodies<'_>,
        drift: &mut LaneDrift<L>,
    ) -> bool {
        // SAFETY (loads and stores of the group's records): `chunk` asserted every array's
        // length (base + n at least, 4 f.len() below i32::MAX), and k + L::N <= n.
        let (f, t, mut vk, mut wk, xk) = unsafe {
            (
                L::load_vec3s(flat3(self.f), base + k),
                L::load_vec3s(flat3(self.t), base + k),
                L::load_vec3s(flat3(v), k),
                L::load_vec3s(flat3(w), k),
                L::load_vec3s(flat3(x), k),
            )
        };
        let (inv_m, inv_i) = unsafe {
            (
                L::load(self.inv_mass, base + k),
                L::load(self.inv_inertia, base + k),
            )
        };
        // half_kick: v += (half_dt / m) F, w += (half_dt / I) T.
        let half_dt = L::splat(0.5 * self.dt);
        let (km, ki) = (half_dt * inv_m, half_dt * inv_i);
        vk = V3::new(vk.x + km * f.x, vk.y + km * f.y, vk.z + km * f.z);
        wk = V3::new(wk.x + ki * t.x, wk.y + ki * t.y, wk.z + ki * t.z);
        // drift_rotate: x += dt v; the rotation's half angle vector and its square.
        let dt = L::splat(self.dt);
        let xn = V3::new(xk.x + dt * vk.x, xk.y + dt * vk.y, xk.z + dt * vk.z);
        let h = L::splat(0.5 * self.dt);
        let half = V3::new(h * wk.x, h * wk.y, h * wk.z);
        let h2 = half.x * half.x + half.y * half.y + half.z * half.z;
        if !(L::splat(1e-4) - h2).all_positive() {
            return false;
        }
        let (one, h2h2) = (L::splat(1.0), h2 * h2);
        let c = one - h2 / L::splat(2.0) + h2h2 / L::splat(24.0);
        let s = one - h2 / L::splat(6.0) + h2h2 / L::splat(120.0);
        let (x0, y0, z0, w0) = (s * half.x, s * half.y, s * half.z, c);
        // SAFETY: as above.
        let (qv, qw) = unsafe { L::load_quats(flat4(q), k) };
        let (x1, y1, z1, w1) = (qv.x, qv.y, qv.z, qw);
        // glam's DQuat product (rotation * q), term by term.
        let rx = w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1;
        let ry = w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1;
        let rz = w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1;
        let rw = w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1;
        let norm = L::splat(1.5) - L::splat(0.5) * (rx * rx + ry * ry + rz * rz + rw * rw);
        // A lane that does not turn keeps its orientation untouched.
        let zero = L::splat(0.0);
        let keep = |new: L, old: L| h2.select_gt(zero, new * norm, old);
        let qn = (
            V3::new(keep(rx, x1), keep(ry, y1), keep(rz, z1)),
            keep(rw, w1),
        );
        // SAFETY: as above.
        unsafe {
            L::store_vec3s(vk, flat3_mut(v), k);
            L::store_vec3s(wk, flat3_mut(w), k);
            L::store_vec3s(xn, flat3_mut(x), k);
            L::store_quats(qn, flat4_mut(q), k);
        }
        // Drift::add in lanes: d = x - x_ref, measured against the shift.
        // SAFETY: as above.
        let reference = unsafe { L::load_vec3s(flat3(self.reference), base + k) };
        let clearance = L::from_array(L::lanes(|l| f64::from(self.clearance[base + k + l])));
        let d = V3::new(xn.x - reference.x, xn.y - reference.y, xn.z - reference.z);
        drift.add(d, self.shift, clearance);
        true
    }
}

/// A [`Drift`] per SIMD lane, with the scalar rules in lanes: min and max of the box, the two
/// largest ordinary |d - u|^2 (t2 = max(t2, min(t1, a)), t1 = max(t1, a), which keeps the same
/// two values as `Drift`'s), and the largest free 2 |d - u| - c. All of them are max and min
/// only, so merging the lanes gives the summary of the scalar pass.
struct LaneDrift<L: Lanes> {
    lo: V3<L>,
    hi: V3<L>,
    t1: L,
    t2: L,
    free: L,
}

impl<L: Lanes> LaneDrift<L> {
    #[inline(always)]
    fn new() -> Self {
        let (inf, zero) = (L::splat(f64::INFINITY), L::splat(0.0));
        Self {
            lo: V3::new(inf, inf, inf),
            hi: V3::new(-inf, -inf, -inf),
            t1: zero,
            t2: zero,
            free: -inf,
        }
    }

    #[inline(always)]
    fn add(&mut self, d: V3<L>, u: DVec3, clearance: L) {
        self.lo = V3::new(self.lo.x.min(d.x), self.lo.y.min(d.y), self.lo.z.min(d.z));
        self.hi = V3::new(self.hi.x.max(d.x), self.hi.y.max(d.y), self.hi.z.max(d.z));
        let e = V3::new(
            d.x - L::splat(u.x),
            d.y - L::splat(u.y),
            d.z - L::splat(u.z),
        );
        let a2 = e.x * e.x + e.y * e.y + e.z * e.z;
        let zero = L::splat(0.0);
        // Ordinary lanes (clearance 0) feed the top two; free ones (clearance > 0) the excess.
        let ordinary = clearance.select_gt(zero, zero, a2);
        self.t2 = self.t2.max(self.t1.min(ordinary));
        self.t1 = self.t1.max(ordinary);
        // Only where a lane is free: otherwise every lane would add -inf, which leaves the
        // maximum as it is, and the square root's latency would hold up the pass.
        if clearance.any_positive() {
            let excess = L::splat(2.0) * a2.sqrt() - clearance;
            self.free =
                self.free
                    .max(clearance.select_gt(zero, excess, L::splat(f64::NEG_INFINITY)));
        }
    }

    fn merge_into(self, mut drift: Drift) -> Drift {
        let (lo, hi) = (
            (
                self.lo.x.to_array(),
                self.lo.y.to_array(),
                self.lo.z.to_array(),
            ),
            (
                self.hi.x.to_array(),
                self.hi.y.to_array(),
                self.hi.z.to_array(),
            ),
        );
        let (t1, t2, free) = (self.t1.to_array(), self.t2.to_array(), self.free.to_array());
        for l in 0..L::N {
            drift = drift.merge(Drift::from_parts(
                DVec3::new(lo.0[l], lo.1[l], lo.2[l]),
                DVec3::new(hi.0[l], hi.1[l], hi.2[l]),
                (t1[l], t2[l]),
                free[l],
            ));
        }
        drift
    }
}

/// A chunk's positions, orientations, velocities and spins.
pub type Bodies<'a> = (
    &'a mut [DVec3],
    &'a mut [DQuat],
    &'a mut [DVec3],
    &'a mut [DVec3],
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_half_in_lanes_is_bit_identical_to_the_scalar_functions() {
        // 45 particles: five full groups of eight and a remainder; spins from zero (no
        // rotation: q must stay untouched) through the Taylor range to a few large ones
        // (their groups take the scalar path), free and ordinary particles.
        let n = 45;
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut vec = |s: f64| DVec3::new(rnd() * s, rnd() * s, rnd() * s);
        let f: Vec<DVec3> = (0..n).map(|_| vec(1e-2)).collect();
        // No torque where there is no spin, so that those particles do not turn at all.
        let t: Vec<DVec3> = (0..n)
            .map(|k| if k % 9 == 0 { DVec3::ZERO } else { vec(1e-9) })
            .collect();
        let x0: Vec<DVec3> = (0..n).map(|_| vec(1e-2)).collect();
        let reference: Vec<DVec3> = x0.iter().map(|&p| p + vec(1e-4)).collect();
        let v0: Vec<DVec3> = (0..n).map(|_| vec(100.0)).collect();
        let w0: Vec<DVec3> = (0..n)
            .map(|k| match k % 9 {
                0 => DVec3::ZERO,
                4 if k > 30 => vec(1e7),
                _ => vec(1e5),
            })
            .collect();
        let q0: Vec<DQuat> = (0..n)
            .map(|k| DQuat::from_scaled_axis(DVec3::new(0.3, -0.2, 0.1) * k as f64).normalize())
            .collect();
        let inv_mass: Vec<f64> = (0..n).map(|k| 1e5 * (1.0 + k as f64 * 0.01)).collect();
        let inv_inertia: Vec<f64> = (0..n).map(|k| 1e12 * (1.0 + k as f64 * 0.02)).collect();
        let clearance: Vec<f32> = (0..n)
            .map(|k| if k % 5 == 2 { 1e-3 } else { 0.0 })
            .collect();
        let stage = FirstHalf {
            f: &f,
            t: &t,
            inv_mass: &inv_mass,
            inv_inertia: &inv_inertia,
            reference: &reference,
            clearance: &clearance,
            shift: DVec3::new(1e-6, -2e-6, 3e-6),
            dt: 1e-8,
            isa: Isa::detect(),
        };
        type State = (Vec<DVec3>, Vec<DQuat>, Vec<DVec3>, Vec<DVec3>);
        let run = |go: &dyn Fn(&mut State) -> Drift| {
            let mut s = (x0.clone(), q0.clone(), v0.clone(), w0.clone());
            let d = go(&mut s);
            (s, d)
        };
        let (want, dw) =
            run(&|s| stage.run_chunk_scalar(0, (&mut s.0, &mut s.1, &mut s.2, &mut s.3)));
        // Every lane path this CPU has, each through the dispatch.
        let paths: Vec<(&str, (State, Drift))> = ["portable", "avx2", "avx512"]
            .map(|name| {
                let stage = FirstHalf {
                    isa: Isa::at_most(name).unwrap(),
                    ..stage
                };
                let got = run(&|s| stage.run_chunk(0, (&mut s.0, &mut s.1, &mut s.2, &mut s.3)));
                (name, got)
            })
            .into();
        let bits3 = |v: &[DVec3]| {
            v.iter()
                .flat_map(|p| p.to_array().map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        let bits4 = |v: &[DQuat]| {
            v.iter()
                .flat_map(|p| p.to_array().map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        for (name, (got, dg)) in &paths {
            assert_eq!(bits3(&got.0), bits3(&want.0), "{name}: x");
            assert_eq!(bits4(&got.1), bits4(&want.1), "{name}: q");
            assert_eq!(bits3(&got.2), bits3(&want.2), "{name}: v");
            assert_eq!(bits3(&got.3), bits3(&want.3), "{name}: w");
            assert_eq!(dg, &dw, "{name}: drift summary");
        }
        // The scene covers what it claims: untouched orientations, large turns, free particles.
        assert_eq!(want.1[0], q0[0]);
        assert!(w0.iter().any(|w| (0.5e-8 * *w).length_squared() >= 1e-4));
        assert!(clearance.iter().any(|&c| c > 0.0));
    }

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
        // 1000 steps at constant spin, on the Taylor branch (h = |w| dt / 2 = 1e-3) and on the
        // sin/cos branch (h = 0.015), against the one rotation by the total angle.
        let steps = 1000;
        let dt = 1e-3;
        for w in [
            DVec3::new(0.0, 0.0, 2.0),
            30.0 * DVec3::new(1.0, -2.0, 0.5).normalize(),
        ] {
            let (mut q, mut x) = (DQuat::IDENTITY, DVec3::ZERO);
            for _ in 0..steps {
                drift_rotate(&mut x, &mut q, DVec3::ZERO, w, dt);
            }
            let expect = DQuat::from_axis_angle(w.normalize(), w.length() * dt * steps as f64);
            // The angle of the rotation between them, 2 atan2(|vector part|, |scalar part|)
            // of q expect^-1 (exact to rounding at small angles, unlike 1 - |q . expect|).
            let d = q * expect.conjugate();
            let angle = 2.0 * d.xyz().length().atan2(d.w.abs());
            // Each step rounds the step rotation's four components and the 16 products and
            // sums of the quaternion product and the renormalisation: a few units of 1.1e-16
            // in each component, which turn q by at most twice that. 4 EPSILON (9e-16 rad)
            // per step bounds the accumulated error, 8.9e-13 rad here; the errors observed
            // are 1.0e-15 and 5.0e-15 rad, as roundings of both signs partly cancel. A bound
            // on 1 - |q . expect| = 1 - cos(angle / 2) ~ angle^2 / 8 instead would have to be
            // 1e-25 for the same angle, far below the rounding of the dot product itself.
            let bound = steps as f64 * 4.0 * f64::EPSILON;
            assert!(angle < bound, "{w}: {angle:e} rad after {steps} steps");
        }
    }
}
