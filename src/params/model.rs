//! The model choices that the paper leaves open, each a `[beams]` key (docs/model-notes.md,
//! "The critical energy"). The defaults are the paper's model as its 2008 source defines it,
//! but for the beam theory: shear-deformable beams, as bonds as thick as they are long are.

use serde::{Deserialize, Serialize};

/// Which beam theory gives the bonds' transverse stiffness (`beams.beam_theory`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BeamTheory {
    /// Slender beams, no shear deformation: MODEL.md's model.
    EulerBernoulli,
    /// Shear-deformable beams (`beams.shear_coefficient`, `beams.shear_modulus_pa`), for bonds
    /// about as thick as they are long: the default.
    #[default]
    Timoshenko,
}

/// Which angle the breaking rule compares with theta_th (`beams.breaking_angle`; the law's
/// module doc, `dem::laws::beam`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BreakingAngle {
    /// max(theta_i, theta_j), each end's axis against the chord: the 2008 model paper's
    /// definition, and the default.
    #[default]
    Chord,
    /// The angle between the two ends' axes.
    Relative,
    /// sqrt(max(theta_i, theta_j)^2 + psi^2) with the twist psi.
    ChordAndTwist,
}

/// How a bond's two thresholds are drawn (`beams.threshold_draws`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThresholdDraws {
    /// eps_th and theta_th from two independent draws (the default).
    #[default]
    Independent,
    /// Both from one uniform draw per bond: a bond weak in tension is weak in bending too.
    Shared,
}

/// What the thresholds' table values are of their Weibull laws (`beams.threshold_values`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThresholdValues {
    /// The scale lambda, P(X <= x) = 1 - exp(-(x / lambda)^m) (the default).
    #[default]
    Scale,
    /// The mean, lambda Gamma(1 + 1/m).
    Mean,
}
