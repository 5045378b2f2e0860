//! Bonded samples as data: particle positions, radii, phases and grains, and the bonds between
//! them, with their labels.
//!
//! A [`Sample`] is pure geometry and topology, independent of material parameters and of the
//! realization (Weibull thresholds are drawn when a simulation is set up). This is a leaf
//! module: the engine, the generators, the parameters and the outputs all take their samples
//! from here, and it takes nothing from them.
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Material phase of a particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Part of an ordered (hcp) crystallite.
    Crystalline,
    /// Part of the random (amorphous) matrix.
    Amorphous,
}

impl Phase {
    /// The name used in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Crystalline => "crystalline",
            Phase::Amorphous => "amorphous",
        }
    }

    /// Parses a file name; `None` for anything else.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "crystalline" => Some(Phase::Crystalline),
            "amorphous" => Some(Phase::Amorphous),
            _ => None,
        }
    }
}

/// Label of a bond, after the phases (and grains) of its two ends (paper, Section II).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BondLabel {
    /// Both ends in the same crystallite.
    Crystalline = 0,
    /// Both ends amorphous.
    Amorphous = 1,
    /// One end amorphous, one crystalline: the amorphous-crystalline interface.
    AmorphousCrystalline = 2,
    /// Ends in two different crystallites: the inter-crystalline interface.
    InterCrystalline = 3,
}

impl BondLabel {
    /// All labels, in index order.
    pub const ALL: [BondLabel; 4] = [
        BondLabel::Crystalline,
        BondLabel::Amorphous,
        BondLabel::AmorphousCrystalline,
        BondLabel::InterCrystalline,
    ];

    /// The name used in files.
    pub fn as_str(self) -> &'static str {
        match self {
            BondLabel::Crystalline => "crystalline",
            BondLabel::Amorphous => "amorphous",
            BondLabel::AmorphousCrystalline => "amorphous_crystalline",
            BondLabel::InterCrystalline => "inter_crystalline",
        }
    }

    /// Parses a file name; `None` for anything else.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.as_str() == s)
    }
}

/// One bond of a sample: particle indices with `i < j`, label, and optional rest length (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleBond {
    /// Lower particle index.
    pub i: u32,
    /// Higher particle index.
    pub j: u32,
    /// Bond label.
    pub label: BondLabel,
    /// Rest length in m; `None` means the initial distance.
    pub rest_length: Option<f64>,
}

/// A bonded sample of spherical elements (SI units).
#[derive(Debug, Clone, Default)]
pub struct Sample {
    /// Particle centres, m.
    pub position: Vec<DVec3>,
    /// Particle radii, m.
    pub radius: Vec<f64>,
    /// Particle phases.
    pub phase: Vec<Phase>,
    /// Grain id per particle (-1 for none).
    pub grain: Vec<i64>,
    /// Bonds, each with `i < j`, no duplicates.
    pub bonds: Vec<SampleBond>,
}

impl Sample {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when the sample has no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Rotates every particle about the centroid of the particle centres.
    pub fn rotate_about_centroid(&mut self, q: DQuat) {
        let c = self.centroid();
        for p in &mut self.position {
            *p = c + q * (*p - c);
        }
    }

    /// Arithmetic mean of the particle centres (m).
    pub fn centroid(&self) -> DVec3 {
        if self.is_empty() {
            return DVec3::ZERO;
        }
        self.position.iter().copied().sum::<DVec3>() / self.len() as f64
    }

    /// The lowest and the highest z of the particles' surfaces, m.
    pub fn surface_z_range(&self) -> (f64, f64) {
        self.position
            .iter()
            .zip(&self.radius)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (p, r)| {
                (lo.min(p.z - r), hi.max(p.z + r))
            })
    }

    /// Total mass (kg) for a uniform density (kg/m^3).
    pub fn mass(&self, density: f64) -> f64 {
        self.radius.iter().map(|r| sphere_mass(*r, density)).sum()
    }

    /// Rest length of bond `b`: the stored one, else the current distance.
    pub fn rest_length(&self, b: &SampleBond) -> f64 {
        b.rest_length
            .unwrap_or_else(|| (self.position[b.j as usize] - self.position[b.i as usize]).length())
    }
}

/// Volume (m^3) of a sphere of radius `r` (m).
pub fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

/// Mass (kg) of a sphere of radius `r` (m) and density `rho` (kg/m^3).
pub fn sphere_mass(r: f64, rho: f64) -> f64 {
    rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r
}
