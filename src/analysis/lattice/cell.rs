//! The periodic hcp cell under a homogeneous strain, relaxed with the engine's beam law.
//!
//! Under the strain eps, a bond from site s to the image of site t with rest chord r0 has the
//! chord (I + eps) r0 + u_t - u_s, where u_A = 0 (the cell's translation is free) and u_B is site
//! B's offset from the affine position; each site turns by its rotation vector phi. The nine
//! internal coordinates q = (u_B / a, phi_A, phi_B) relax by Newton (a central-difference
//! Jacobian) until the force on B and the torques on both sites vanish.

use glam::{DMat3, DQuat, DVec3};
use nalgebra::{Matrix6, SMatrix, SVector};

use super::{Lattice, Strength, breaks, strain_tensor, stress_voigt};
use crate::dem::laws::beam::{BeamGeometry, BeamResponse, BreakMode, beam_bond};
use crate::dem::laws::thresholds::ThresholdLaw;
use crate::{Error, Result};

/// The internal coordinates (u_B / a, phi_A, phi_B).
type Internal = SVector<f64, 9>;

/// One bond of the cell: from site `s` to the image of site `t`, rest chord `rest`.
#[derive(Debug, Clone, Copy)]
pub struct CellBond {
    /// The first end's site (0 = A, 1 = B).
    pub s: usize,
    /// The second end's site.
    pub t: usize,
    /// The chord at rest, m.
    pub rest: DVec3,
    /// The second end's cell, counted in lattice vectors from the first end's.
    pub image: [i32; 3],
}

/// The cell's sites (A, B) and lattice vectors for spacing `a`.
pub fn geometry(a: f64) -> ([DVec3; 2], [DVec3; 3]) {
    let h = a * (2.0f64 / 3.0).sqrt();
    let s3 = 3.0f64.sqrt();
    let sites = [DVec3::ZERO, DVec3::new(a / 2.0, a / (2.0 * s3), h)];
    let vectors = [
        DVec3::new(a, 0.0, 0.0),
        DVec3::new(a / 2.0, a * s3 / 2.0, 0.0),
        DVec3::new(0.0, 0.0, 2.0 * h),
    ];
    (sites, vectors)
}

/// The cell's 12 bonds: every pair of sites (or images) at distance `a`, each once (A to B,
/// and a site to its image along a positive direction).
pub fn bonds(a: f64) -> Vec<CellBond> {
    let (sites, v) = geometry(a);
    let mut out = Vec::new();
    for s in 0..2 {
        for t in s..2 {
            for n in
                (-1..=1).flat_map(|i| (-1..=1).flat_map(move |j| (-1..=1).map(move |k| [i, j, k])))
            {
                let rest = sites[t] - sites[s]
                    + v[0] * n[0] as f64
                    + v[1] * n[1] as f64
                    + v[2] * n[2] as f64;
                let positive = rest
                    .to_array()
                    .iter()
                    .find(|c| c.abs() > 1e-9 * a)
                    .is_some_and(|&c| c > 0.0);
                if ((rest.length() - a).abs() < 1e-9 * a) && (s < t || positive) {
                    out.push(CellBond {
                        s,
                        t,
                        rest,
                        image: n,
                    });
                }
            }
        }
    }
    out
}

/// The periodic cell of a [`Lattice`].
#[derive(Debug, Clone)]
pub struct Cell<'a> {
    lattice: &'a Lattice,
    bonds: Vec<CellBond>,
    volume: f64,
}

/// A relaxed state of the cell.
#[derive(Debug, Clone, Copy)]
struct Relaxed {
    strain: DMat3,
    q: Internal,
}

impl<'a> Cell<'a> {
    /// The cell of `lattice`.
    pub fn new(lattice: &'a Lattice) -> Self {
        let a = lattice.spacing;
        let (_, v) = geometry(a);
        Self {
            lattice,
            bonds: bonds(a),
            volume: v[0].dot(v[1].cross(v[2])),
        }
    }

    /// Each bond's geometry and the law's response at `strain` and `q`.
    fn responses(&self, strain: &DMat3, q: &Internal) -> Vec<(BeamGeometry, BeamResponse)> {
        let a = self.lattice.spacing;
        let f = DMat3::IDENTITY + *strain;
        let offset = [DVec3::ZERO, DVec3::new(q[0], q[1], q[2]) * a];
        let turn = [
            DQuat::from_scaled_axis(DVec3::new(q[3], q[4], q[5])),
            DQuat::from_scaled_axis(DVec3::new(q[6], q[7], q[8])),
        ];
        self.bonds
            .iter()
            .map(|b| {
                let x0 = b.rest / a;
                let y0 = x0.any_orthonormal_vector();
                let g = BeamGeometry {
                    chord: f * b.rest + offset[b.t] - offset[b.s],
                    e_i: turn[b.s] * x0,
                    y_i: turn[b.s] * y0,
                    e_j: turn[b.t] * x0,
                    y_j: turn[b.t] * y0,
                };
                (g, beam_bond(&g, a, &self.lattice.stiffness))
            })
            .collect()
    }

    /// The force on site B and the torques on A and B (what relaxation drives to zero).
    fn residual(&self, strain: &DMat3, q: &Internal) -> Internal {
        let mut force_b = DVec3::ZERO;
        let mut torque = [DVec3::ZERO; 2];
        for (b, (_, r)) in self.bonds.iter().zip(self.responses(strain, q)) {
            if b.t == 1 {
                force_b += r.force_j;
            }
            if b.s == 1 {
                force_b -= r.force_j;
            }
            torque[b.s] += r.torque_i;
            torque[b.t] += r.torque_j;
        }
        let mut out = Internal::zeros();
        for (k, v) in [force_b, torque[0], torque[1]].iter().enumerate() {
            out.fixed_rows_mut::<3>(3 * k)
                .copy_from_slice(&v.to_array());
        }
        out
    }

    /// Relaxes the internal coordinates at `strain`, starting from `q`.
    fn relax(&self, strain: &DMat3, mut q: Internal) -> Result<Relaxed> {
        const STEP: f64 = 1e-7;
        let scale = strain
            .to_cols_array()
            .iter()
            .fold(1e-12f64, |m, v| m.max(v.abs()));
        for _ in 0..50 {
            let mut jac = SMatrix::<f64, 9, 9>::zeros();
            for k in 0..9 {
                let (mut up, mut down) = (q, q);
                up[k] += STEP;
                down[k] -= STEP;
                let col =
                    (self.residual(strain, &up) - self.residual(strain, &down)) / (2.0 * STEP);
                jac.set_column(k, &col);
            }
            let dq = jac.lu().solve(&-self.residual(strain, &q)).ok_or_else(|| {
                Error::InvalidInput(
                    "the lattice cell has a zero mode: its bonds cannot hold it".into(),
                )
            })?;
            q += dq;
            if dq.amax() <= 1e-9 * scale {
                return Ok(Relaxed { strain: *strain, q });
            }
        }
        Err(Error::InvalidInput(format!(
            "the lattice cell did not relax at a strain of {scale:e}: its bonds' law is too far \
             from linear there"
        )))
    }

    /// The bonds' virial stress sigma = (1/V) sum_b d_b (x) F_i,b of a relaxed state, Pa.
    fn stress_of(&self, state: &Relaxed) -> DMat3 {
        let volume = self.volume * (DMat3::IDENTITY + state.strain).determinant();
        let sum = self
            .responses(&state.strain, &state.q)
            .iter()
            .fold(DMat3::ZERO, |m, (g, r)| {
                let f_i = -r.force_j;
                m + DMat3::from_cols(g.chord * f_i.x, g.chord * f_i.y, g.chord * f_i.z)
            });
        sum / volume
    }

    /// The relaxed stress at the Voigt strain `e`, Pa.
    pub fn stress(&self, e: &[f64; 6]) -> Result<[f64; 6]> {
        let state = self.relax(&strain_tensor(e), Internal::zeros())?;
        Ok(stress_voigt(&self.stress_of(&state)))
    }

    /// The stiffness C (Voigt, Pa) by central differences of the stress at strains +-`h`.
    pub fn stiffness(&self, h: f64) -> Result<Matrix6<f64>> {
        let mut c = Matrix6::zeros();
        for j in 0..6 {
            let mut e = [0.0; 6];
            e[j] = h;
            let up = self.stress(&e)?;
            e[j] = -h;
            let down = self.stress(&e)?;
            for i in 0..6 {
                c[(i, j)] = (up[i] - down[i]) / (2.0 * h);
            }
        }
        Ok(c)
    }

    /// The relaxed state under the stress `sigma` times the Voigt `direction`: Newton on the
    /// strain with the compliance `s` as its inverse Jacobian.
    fn under_stress(&self, sigma: f64, direction: &[f64; 6], s: &Matrix6<f64>) -> Result<Relaxed> {
        let target = Matrix6::from_fn(|i, _| direction[i] * sigma)
            .column(0)
            .into_owned();
        let mut e = s * target;
        let mut q = Internal::zeros();
        for _ in 0..30 {
            let state = self.relax(&strain_tensor(&e.into()), q)?;
            q = state.q;
            let miss = target - nalgebra::Vector6::from(stress_voigt(&self.stress_of(&state)));
            if miss.amax() <= 1e-11 * sigma.abs() {
                return Ok(state);
            }
            e += s * miss;
        }
        Err(Error::InvalidInput(format!(
            "the lattice cell found no strain for a stress of {sigma:e} Pa"
        )))
    }

    /// The first bond of `state` to meet the rule of `law`: its mode and chord.
    fn first_break(&self, state: &Relaxed, law: &ThresholdLaw) -> Option<(BreakMode, DVec3)> {
        let beams = &self.lattice.beams;
        self.responses(&state.strain, &state.q)
            .iter()
            .find_map(|(g, r)| {
                let theta = beams.breaking_angle.angle(g, r);
                breaks(beams, law, r.strain, theta).map(|m| (m, g.chord))
            })
    }

    /// The ideal strength under the Voigt stress `direction` (unit along `axis`): the stress at
    /// which the first bond meets the rule, bisected to 1e-10 of itself.
    pub fn strength(
        &self,
        direction: &[f64; 6],
        s: &Matrix6<f64>,
        law: &ThresholdLaw,
        axis: DVec3,
    ) -> Result<Strength> {
        let (mut lo, mut hi) = (0.0, 1e6);
        let mut broken = loop {
            let state = self.under_stress(hi, direction, s)?;
            if let Some(b) = self.first_break(&state, law) {
                break (state, b);
            }
            (lo, hi) = (hi, 2.0 * hi);
            if hi > 1e13 {
                return Err(Error::InvalidInput(
                    "the lattice does not break below 10 TPa: check the thresholds".into(),
                ));
            }
        };
        while hi - lo > 1e-10 * hi {
            let mid = 0.5 * (lo + hi);
            let state = self.under_stress(mid, direction, s)?;
            match self.first_break(&state, law) {
                Some(b) => (hi, broken) = (mid, (state, b)),
                None => lo = mid,
            }
        }
        let (state, (mode, chord)) = broken;
        Ok(Strength {
            stress: hi,
            strain: axis.dot(state.strain * axis),
            mode,
            bond_angle_deg: chord
                .normalize()
                .dot(axis)
                .abs()
                .min(1.0)
                .acos()
                .to_degrees(),
        })
    }
}
