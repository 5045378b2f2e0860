//! The hcp lattice of beam bonds as a material: its elastic constants and its ideal tensile
//! strength, for any bond material ([`BeamParams`], every model variant included).
//!
//! The lattice is the crystalline sample's: spacing a = d_e, the ideal c / a = sqrt(8/3), every
//! nearest pair bonded at L0 = a. Its periodic cell holds two sites, A at 0 and
//! B at (a/2, a / (2 sqrt 3), h) with h = a sqrt(2/3), and 12 bonds; the c axis is z and a1 is
//! x. In the crystalline sample's default orientation a1 is the impact axis (world z), the c
//! axis lies across it (world x), and the basal direction across a1 is world y.
//!
//! Two independent computations of the stiffness C (Voigt order xx, yy, zz, yz, xz, xy, with
//! engineering shear strains):
//! - [`cell`], the periodic block: the cell takes a homogeneous strain, site B's offset and both
//!   sites' rotations relax (Newton on the engine's own law,
//!   [`beam_bond`](crate::dem::laws::beam::beam_bond)) until no force or
//!   torque is left, and the stress is the bonds' virial sigma = (1/V) sum_b d_b (x) F_i,b
//!   (chord d_b, force F_i,b on its first end). C comes from central differences of sigma.
//! - [`sum`], the lattice sum: the textbook 12 x 12 frame element of each bond (axial EA / L,
//!   torsion GJ / L, bending EI / ((1 + Phi) L^3) [12, 6L, (4 + Phi) L^2, (2 - Phi) L^2], Phi = 0
//!   for Euler-Bernoulli) assembled over the cell, its quadratic form H in the strain e and the
//!   nine internal coordinates q, and the internal ones condensed out:
//!   C = (H_ee - H_eq H_qq^-1 H_qe) / V.
//!
//! Contacts do not enter: touching neighbors at rest have zero Hertz stiffness.
//!
//! The engineering constants follow from the compliance S = C^-1: E_i = 1 / S_ii,
//! nu_ij = -S_ij / S_ii (contraction along j under tension along i), G = 1 / S_44, 1 / S_66, the
//! bulk modulus 1 / sum_(i,j<3) S_ij, and the longitudinal wave speed along a1
//! sqrt(C_11 / rho_b) with the lattice's density rho_b = rho pi / (3 sqrt 2).
//!
//! **Ideal tensile strength.** Uniaxial stress along an axis (the other five stress
//! components held at zero by Newton on the strain, with S as its Jacobian) is raised until the
//! first bond meets the elliptic rule ([`breaking_rule`], the variant's angle) with its
//! thresholds at their Weibull scales. Every bond of a family is alike here, so this is the
//! strength without disorder. [`block`] pulls a periodic block of many cells whose bonds have
//! drawn thresholds, for the strength with disorder.

pub mod block;
pub mod cell;
pub mod sum;
#[cfg(test)]
mod tests;

use glam::{DMat3, DVec3};
use nalgebra::Matrix6;

use crate::dem::laws::beam::{BeamStiffness, BreakMode, breaking_rule};
use crate::dem::laws::thresholds::ThresholdLaw;
use crate::params::{BeamParams, Params};
use crate::specimen::BondLabel;
use crate::{Error, Result};

pub use cell::Cell;

/// Voigt pairs (i, j) of the six stress and strain components.
pub const VOIGT: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)];

/// The strain tensor of Voigt strains `e` (engineering shear: eps_ij = e / 2 for i != j).
pub fn strain_tensor(e: &[f64; 6]) -> DMat3 {
    let mut m = [[0.0; 3]; 3];
    for (k, &(i, j)) in VOIGT.iter().enumerate() {
        let v = if i == j { e[k] } else { e[k] / 2.0 };
        m[i][j] = v;
        m[j][i] = v;
    }
    DMat3::from_cols_array_2d(&m)
}

/// The Voigt components of a stress tensor (its symmetric part).
pub fn stress_voigt(s: &DMat3) -> [f64; 6] {
    VOIGT.map(|(i, j)| 0.5 * (s.col(j)[i] + s.col(i)[j]))
}

/// The hcp lattice of one bond material.
#[derive(Debug, Clone)]
pub struct Lattice {
    /// Site spacing and bond rest length a, m.
    pub spacing: f64,
    /// Element density rho, kg/m^3.
    pub density: f64,
    /// The bonds' material.
    pub beams: BeamParams,
    /// The bonds' stiffness at L0 = a.
    pub stiffness: BeamStiffness,
}

impl Lattice {
    /// The crystalline sample's lattice under `params`: element diameter, density, and the
    /// material of its bonds (`[bonds.crystalline]` over `[beams]`).
    pub fn of(params: &Params) -> Result<Self> {
        params.validate()?;
        let beams = params.bonds.resolve(&params.beams, BondLabel::Crystalline);
        let a = params.elements.diameter_m;
        Ok(Self {
            spacing: a,
            density: params.elements.density_kg_m3,
            stiffness: BeamStiffness::of(
                beams.beam_theory,
                beams.youngs_modulus_pa,
                beams.shear_modulus_pa,
                beams.diameter_m,
                a,
                beams.shear_coefficient,
            ),
            beams,
        })
    }

    /// The lattice's density rho pi / (3 sqrt 2) (two elements of diameter a per cell of
    /// volume sqrt(2) a^3), kg/m^3.
    pub fn bulk_density(&self) -> f64 {
        self.density * std::f64::consts::PI / (3.0 * 2f64.sqrt())
    }
}

/// Engineering constants of a transversely isotropic stiffness (c axis z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elastic {
    /// Young's modulus along a1, the impact axis, Pa.
    pub young_a: f64,
    /// Young's modulus along the c axis, across the impact axis, Pa.
    pub young_c: f64,
    /// Contraction across a1 in the basal plane under tension along a1.
    pub poisson_aa: f64,
    /// Contraction along c under tension along a1.
    pub poisson_ac: f64,
    /// Contraction along a1 under tension along c.
    pub poisson_ca: f64,
    /// Shear modulus in the basal plane (C_66), Pa.
    pub shear_a: f64,
    /// Shear modulus of the planes containing c (C_44), Pa.
    pub shear_c: f64,
    /// Bulk modulus, Pa.
    pub bulk: f64,
    /// Longitudinal wave speed along a1, m/s.
    pub wave_speed_a: f64,
}

impl Elastic {
    /// The constants of stiffness `c` (Pa, Voigt) for a lattice of density `rho_b`.
    pub fn of(c: &Matrix6<f64>, rho_b: f64) -> Result<Self> {
        let s = c.try_inverse().ok_or_else(|| {
            Error::InvalidInput("the lattice's stiffness is singular: it has a zero mode".into())
        })?;
        let bulk = 1.0
            / (0..3)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .map(|(i, j)| s[(i, j)])
                .sum::<f64>();
        Ok(Self {
            young_a: 1.0 / s[(0, 0)],
            young_c: 1.0 / s[(2, 2)],
            poisson_aa: -s[(0, 1)] / s[(0, 0)],
            poisson_ac: -s[(0, 2)] / s[(0, 0)],
            poisson_ca: -s[(2, 0)] / s[(2, 2)],
            shear_a: 1.0 / s[(5, 5)],
            shear_c: 1.0 / s[(3, 3)],
            bulk,
            wave_speed_a: (c[(0, 0)] / rho_b).sqrt(),
        })
    }
}

/// The first break of the lattice under a growing stress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strength {
    /// The stress along the loading axis at the first break, Pa.
    pub stress: f64,
    /// The strain along that axis then.
    pub strain: f64,
    /// Which term of the rule dominated.
    pub mode: BreakMode,
    /// The angle between the first broken bond and the loading axis, degrees.
    pub bond_angle_deg: f64,
}

/// The lattice's stiffness, constants and ideal strengths, from the periodic cell.
#[derive(Debug, Clone)]
pub struct LatticeProperties {
    /// C from the periodic cell with the engine's law, Pa.
    pub stiffness: Matrix6<f64>,
    /// C from the lattice sum, Pa.
    pub stiffness_sum: Matrix6<f64>,
    /// The constants of `stiffness`.
    pub elastic: Elastic,
    /// Ideal tensile strength along a1 (the impact axis).
    pub strength_a: Strength,
    /// Ideal tensile strength along c.
    pub strength_c: Strength,
}

impl LatticeProperties {
    /// Computes everything for `lattice`.
    pub fn of(lattice: &Lattice) -> Result<Self> {
        let cell = Cell::new(lattice);
        let stiffness = cell.stiffness(1e-6)?;
        let stiffness_sum = sum::stiffness(lattice)?;
        let elastic = Elastic::of(&stiffness, lattice.bulk_density())?;
        let compliance = stiffness.try_inverse().ok_or_else(|| {
            Error::InvalidInput("the lattice's stiffness is singular: it has a zero mode".into())
        })?;
        let law = ThresholdLaw::of(&lattice.beams);
        let uniaxial = |k: usize| {
            let mut t = [0.0; 6];
            t[k] = 1.0;
            cell.strength(&t, &compliance, &law, DVec3::AXES[k])
        };
        Ok(Self {
            stiffness,
            stiffness_sum,
            elastic,
            strength_a: uniaxial(0)?,
            strength_c: uniaxial(2)?,
        })
    }

    /// The largest difference between the two stiffnesses, over the largest entry.
    pub fn sum_deviation(&self) -> f64 {
        let scale = self.stiffness.abs().max();
        (self.stiffness - self.stiffness_sum).abs().max() / scale
    }
}

/// Whether a bond of strain `strain` and rule angle `theta` has met the rule of `law`.
fn breaks(beams: &BeamParams, law: &ThresholdLaw, strain: f64, theta: f64) -> Option<BreakMode> {
    breaking_rule(
        strain,
        theta,
        law.strain_scale,
        law.bending_scale,
        beams.tension_only,
    )
}
