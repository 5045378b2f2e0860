//! Simulation state as struct-of-arrays indexed by dense particle and bond ids.

use glam::{DQuat, DVec3};

use crate::dem::kernels::lanes::{Real, V3, rotate};
use crate::dem::laws::beam::{BeamGeometry, BeamStiffness};
use crate::specimen::{BondLabel, Sample, sphere_mass};

/// Particle state. Orientations start at the identity, so body and world frames coincide at t = 0.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Centres, m.
    pub x: Vec<DVec3>,
    /// Velocities, m/s.
    pub v: Vec<DVec3>,
    /// Angular velocities, rad/s.
    pub w: Vec<DVec3>,
    /// Orientations (body to world), unit quaternions.
    pub q: Vec<DQuat>,
    /// Total force of the current step, N.
    pub f: Vec<DVec3>,
    /// Total torque of the current step, N m.
    pub t: Vec<DVec3>,
    /// Radii, m.
    pub radius: Vec<f64>,
    /// Masses, kg.
    pub mass: Vec<f64>,
    /// 1 / mass, 1/kg.
    pub inv_mass: Vec<f64>,
    /// 1 / moment of inertia (solid sphere, I = 2/5 m r^2), 1/(kg m^2).
    pub inv_inertia: Vec<f64>,
}

impl Particles {
    /// Particles of a sample at rest, with uniform density `rho` (kg/m^3).
    pub fn from_sample(sample: &Sample, rho: f64) -> Self {
        let n = sample.len();
        let mass: Vec<f64> = sample.radius.iter().map(|&r| sphere_mass(r, rho)).collect();
        Self {
            x: sample.position.clone(),
            v: vec![DVec3::ZERO; n],
            w: vec![DVec3::ZERO; n],
            q: vec![DQuat::IDENTITY; n],
            f: vec![DVec3::ZERO; n],
            t: vec![DVec3::ZERO; n],
            radius: sample.radius.clone(),
            inv_mass: mass.iter().map(|m| 1.0 / m).collect(),
            inv_inertia: mass
                .iter()
                .zip(&sample.radius)
                .map(|(m, r)| 1.0 / (0.4 * m * r * r))
                .collect(),
            mass,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// A reproducible deformed, moving, spinning state for kernel tests and benchmarks:
    /// centres shifted by up to `shift` (m) per component, velocities up to 0.5 m/s and spins
    /// up to 500 rad/s per component, orientations turned by up to `turn` (rad) per axis, all
    /// uniform from a fixed xorshift stream.
    #[doc(hidden)]
    pub fn perturb(&mut self, shift: f64, turn: f64) {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for a in 0..self.len() {
            self.x[a] += 2.0 * shift * DVec3::new(rnd(), rnd(), rnd());
            self.v[a] = DVec3::new(rnd(), rnd(), rnd());
            self.w[a] = 1e3 * DVec3::new(rnd(), rnd(), rnd());
            self.q[a] = DQuat::from_scaled_axis(2.0 * turn * DVec3::new(rnd(), rnd(), rnd()));
        }
    }

    /// The lightest particle's mass, kg (infinite without particles).
    pub fn lightest(&self) -> f64 {
        self.mass.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Moment of inertia of particle `p`, kg m^2.
    pub fn inertia(&self, p: usize) -> f64 {
        1.0 / self.inv_inertia[p]
    }
}

/// The y axis of a bond's reference frame from its x axis (unit): glam's
/// `DVec3::any_orthonormal_vector` (Duff et al., "Building an orthonormal basis, revisited",
/// 2017), written for lanes with the same operations in the same order, unfused, so it gives
/// the same bits. The step kernel computes it rather than streaming three more numbers per
/// bond.
#[inline(always)]
pub fn bond_normal<T: Real>(axis: V3<T>) -> V3<T> {
    let sign = axis.z.sign();
    let a = -T::splat(1.0) / (sign + axis.z);
    let b = axis.x * axis.y * a;
    V3::new(b, sign + axis.y * axis.y * a, -axis.y)
}

/// Intact bonds, compacted from time to time; `id` maps a slot to the sample's bond index.
///
/// Each bond stores its reference frame's x axis `axis` once, and its y axis is
/// [`bond_normal`] of it: all particles start at the identity orientation, so the frame is the
/// same in both ends' body frames.
/// Every per-bond quantity the step kernel reads is its own `f64` array (vectors by
/// component), so a group of consecutive slots loads with one vector load per quantity.
#[derive(Debug, Clone, Default)]
pub struct Bonds {
    /// First particle (i < j).
    pub i: Vec<u32>,
    /// Second particle.
    pub j: Vec<u32>,
    /// Index of the bond in the sample.
    pub id: Vec<u32>,
    /// Rest length L0, m.
    pub rest_length: Vec<f64>,
    /// 1 / L0, 1/m.
    pub inv_rest_length: Vec<f64>,
    /// Axial rigidity E_b A, N ([`BeamStiffness::axial`]).
    pub axial: Vec<f64>,
    /// Bending coefficient k_d, N m ([`BeamStiffness::bending`]: 2 E_b I_b / L0 for an
    /// Euler-Bernoulli beam).
    pub bending: Vec<f64>,
    /// Bending coefficient k_c of a Timoshenko beam, N m ([`BeamStiffness::bending_cross`]);
    /// empty when every bond is an Euler-Bernoulli beam, whose law does not read it.
    pub bending_cross: Vec<f64>,
    /// Torsional coefficient G_b J / L0, N m ([`BeamStiffness::torsion`]).
    pub torsion: Vec<f64>,
    /// Bond x axis in the body frames, unit.
    pub axis: Soa3,
    /// Strain threshold eps_th.
    pub strain_threshold: Vec<f64>,
    /// Bending threshold theta_th, rad.
    pub bending_threshold: Vec<f64>,
    /// Label.
    pub label: Vec<BondLabel>,
    /// Broken flag, set during a step; broken slots are compacted out between steps.
    pub broken: Vec<bool>,
}

/// Vectors stored by component.
#[derive(Debug, Clone, Default)]
pub struct Soa3 {
    /// x components.
    pub x: Vec<f64>,
    /// y components.
    pub y: Vec<f64>,
    /// z components.
    pub z: Vec<f64>,
}

impl Soa3 {
    /// Vector `k`.
    #[inline]
    pub fn get(&self, k: usize) -> DVec3 {
        DVec3::new(self.x[k], self.y[k], self.z[k])
    }

    /// True when the three components have the same length `n`.
    fn has_len(&self, n: usize) -> bool {
        self.x.len() == n && self.y.len() == n && self.z.len() == n
    }

    fn push(&mut self, v: DVec3) {
        self.x.push(v.x);
        self.y.push(v.y);
        self.z.push(v.z);
    }

    fn retain(&mut self, keep: &[bool]) {
        retain(&mut self.x, keep);
        retain(&mut self.y, keep);
        retain(&mut self.z, keep);
    }
}

impl Bonds {
    /// Whether the bonds take the law's general (Timoshenko) form: `bending_cross` is filled.
    pub fn shear(&self) -> bool {
        !self.bending_cross.is_empty()
    }

    /// Number of slots (intact bonds plus broken ones not yet compacted).
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// True when there are no slots.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// True when every per-bond array has one entry per slot.
    pub fn check_lengths(&self) -> bool {
        let n = self.len();
        [
            self.j.len(),
            self.id.len(),
            self.rest_length.len(),
            self.inv_rest_length.len(),
            self.axial.len(),
            self.bending.len(),
            self.torsion.len(),
            self.strain_threshold.len(),
            self.bending_threshold.len(),
            self.label.len(),
            self.broken.len(),
        ]
        .iter()
        .all(|&m| m == n)
            && self.axis.has_len(n)
            && (!self.shear() || self.bending_cross.len() == n)
    }

    /// Stiffness coefficients of slot `k`.
    #[inline]
    pub fn stiffness(&self, k: usize) -> BeamStiffness {
        BeamStiffness {
            axial: self.axial[k],
            bending: self.bending[k],
            bending_cross: self
                .bending_cross
                .get(k)
                .copied()
                .unwrap_or(self.bending[k]),
            torsion: self.torsion[k],
            shear: self.shear(),
        }
    }

    /// Appends a bond at the current positions: its frame is the current chord direction.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        i: u32,
        j: u32,
        id: u32,
        chord: DVec3,
        rest_length: f64,
        stiffness: BeamStiffness,
        thresholds: (f64, f64),
        label: BondLabel,
    ) {
        let axis = chord.normalize();
        self.i.push(i);
        self.j.push(j);
        self.id.push(id);
        self.rest_length.push(rest_length);
        self.inv_rest_length.push(1.0 / rest_length);
        self.axial.push(stiffness.axial);
        self.bending.push(stiffness.bending);
        if stiffness.shear {
            // The first Timoshenko bond: the earlier ones are Euler-Bernoulli (k_c = k_d).
            if self.bending_cross.is_empty() {
                self.bending_cross
                    .extend_from_slice(&self.bending[..self.bending.len() - 1]);
            }
            self.bending_cross.push(stiffness.bending_cross);
        } else if self.shear() {
            self.bending_cross.push(stiffness.bending);
        }
        self.torsion.push(stiffness.torsion);
        self.axis.push(axis);
        self.strain_threshold.push(thresholds.0);
        self.bending_threshold.push(thresholds.1);
        self.label.push(label);
        self.broken.push(false);
    }

    /// The bond's current geometry from particle positions and orientations.
    #[inline]
    pub fn geometry(&self, b: usize, x: &[DVec3], q: &[DQuat]) -> BeamGeometry {
        let (i, j) = (self.i[b] as usize, self.j[b] as usize);
        let turn =
            |q: DQuat, v: DVec3| -> DVec3 { rotate(V3::new(q.x, q.y, q.z), q.w, v.into()).into() };
        let (axis, normal) = (self.axis.get(b), self.normal(b));
        BeamGeometry {
            chord: x[j] - x[i],
            e_i: turn(q[i], axis),
            y_i: turn(q[i], normal),
            e_j: turn(q[j], axis),
            y_j: turn(q[j], normal),
        }
    }

    /// The y axis of slot `b`'s frame ([`bond_normal`]).
    #[inline]
    pub fn normal(&self, b: usize) -> DVec3 {
        bond_normal(V3::from(self.axis.get(b))).into()
    }

    /// Removes broken slots, keeping the order of the rest. Returns how many were removed.
    pub fn compact(&mut self) -> usize {
        let keep: Vec<bool> = self.broken.iter().map(|b| !b).collect();
        let before = self.len();
        retain(&mut self.i, &keep);
        retain(&mut self.j, &keep);
        retain(&mut self.id, &keep);
        retain(&mut self.rest_length, &keep);
        retain(&mut self.inv_rest_length, &keep);
        retain(&mut self.axial, &keep);
        retain(&mut self.bending, &keep);
        if self.shear() {
            retain(&mut self.bending_cross, &keep);
        }
        retain(&mut self.torsion, &keep);
        self.axis.retain(&keep);
        retain(&mut self.strain_threshold, &keep);
        retain(&mut self.bending_threshold, &keep);
        retain(&mut self.label, &keep);
        retain(&mut self.broken, &keep);
        before - self.len()
    }
}

fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = keep.iter();
    v.retain(|_| *k.next().unwrap());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::kernels::lanes::F4;

    #[test]
    fn bond_normal_is_glams_orthonormal_vector_bit_for_bit() {
        let axes = [
            DVec3::X,
            DVec3::NEG_Z,
            DVec3::new(0.5, 0.75f64.sqrt(), 0.0),
            DVec3::new(0.5, -(0.75f64.sqrt()), -0.0),
            DVec3::new(1.0, -2.0, 3.0).normalize(),
            DVec3::new(-0.3, 0.1, -0.9).normalize(),
        ];
        for a in axes {
            let n: DVec3 = bond_normal(V3::from(a)).into();
            let want = a.any_orthonormal_vector();
            assert_eq!(
                n.to_array().map(f64::to_bits),
                want.to_array().map(f64::to_bits)
            );
            assert!(
                n.dot(a).abs() < 1e-15 && (n.length() - 1.0).abs() < 1e-15,
                "{a}"
            );
        }
        // In lanes too.
        let packed: V3<F4> = V3::pack([axes[0], axes[2], axes[3], axes[4]]);
        let lanes = bond_normal(packed).unpack();
        for (k, a) in [axes[0], axes[2], axes[3], axes[4]].into_iter().enumerate() {
            assert_eq!(lanes[k], a.any_orthonormal_vector());
        }
    }
}
