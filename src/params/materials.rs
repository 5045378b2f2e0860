//! Per-label beam materials: the multiphase sample's four bond labels may each carry their own
//! stiffness, thresholds and Weibull shape (paper Section II; MODEL.md section 5).
//!
//! `[bonds.<label>]` tables give any subset of the `[beams]` keys; what a table leaves out, and
//! every label without a table, falls back to `[beams]`.
//! ```toml
//! [bonds.amorphous]
//! strain_threshold = 0.015
//! [bonds.inter_crystalline]
//! youngs_modulus_pa = 4.0e9
//! weibull_shape = 5.0
//! ```

use serde::{Deserialize, Serialize};

use super::BeamParams;
use crate::Result;
use crate::specimen::BondLabel;

/// Overrides of the beam material for one label; `None` keeps the `[beams]` value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeamOverride {
    /// Young's modulus E^b, Pa.
    pub youngs_modulus_pa: Option<f64>,
    /// Shear modulus G^b, Pa.
    pub shear_modulus_pa: Option<f64>,
    /// Cross-section diameter d_b, m.
    pub diameter_m: Option<f64>,
    /// Weibull scale of eps_th.
    pub strain_threshold: Option<f64>,
    /// Weibull scale of theta_th, degrees.
    pub bending_threshold_deg: Option<f64>,
    /// Weibull shape of both thresholds.
    pub weibull_shape: Option<f64>,
}

/// The optional material of each bond label.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BondMaterials {
    /// Bonds inside one crystallite (and all bonds of a crystalline sample).
    pub crystalline: BeamOverride,
    /// Bonds between two amorphous-phase particles.
    pub amorphous: BeamOverride,
    /// Bonds between an amorphous and a crystalline particle.
    pub amorphous_crystalline: BeamOverride,
    /// Bonds between particles of two different crystallites.
    pub inter_crystalline: BeamOverride,
}

impl BondMaterials {
    /// The override table of `label`.
    pub fn of(&self, label: BondLabel) -> &BeamOverride {
        match label {
            BondLabel::Crystalline => &self.crystalline,
            BondLabel::Amorphous => &self.amorphous,
            BondLabel::AmorphousCrystalline => &self.amorphous_crystalline,
            BondLabel::InterCrystalline => &self.inter_crystalline,
        }
    }

    /// The beam material of `label`: `[beams]` with the label's overrides applied.
    pub fn resolve(&self, beams: &BeamParams, label: BondLabel) -> BeamParams {
        let o = self.of(label);
        BeamParams {
            youngs_modulus_pa: o.youngs_modulus_pa.unwrap_or(beams.youngs_modulus_pa),
            shear_modulus_pa: o.shear_modulus_pa.unwrap_or(beams.shear_modulus_pa),
            diameter_m: o.diameter_m.unwrap_or(beams.diameter_m),
            strain_threshold: o.strain_threshold.unwrap_or(beams.strain_threshold),
            bending_threshold_deg: o
                .bending_threshold_deg
                .unwrap_or(beams.bending_threshold_deg),
            weibull_shape: o.weibull_shape.unwrap_or(beams.weibull_shape),
            ..beams.clone()
        }
    }

    /// Validates every label's resolved material, naming the key as `bonds.<label>.<key>`.
    pub fn validate(&self, beams: &BeamParams) -> Result<()> {
        for label in BondLabel::ALL {
            let prefix = format!("bonds.{}", label.as_str());
            super::validate_beams(&self.resolve(beams, label), &prefix)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_fall_back_to_beams() {
        let beams = BeamParams::default();
        let m = BondMaterials {
            amorphous: BeamOverride {
                strain_threshold: Some(0.01),
                ..Default::default()
            },
            ..Default::default()
        };
        let a = m.resolve(&beams, BondLabel::Amorphous);
        assert_eq!(a.strain_threshold, 0.01);
        assert_eq!(a.youngs_modulus_pa, beams.youngs_modulus_pa);
        assert_eq!(m.resolve(&beams, BondLabel::Crystalline), beams);
    }
}
