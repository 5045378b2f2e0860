//! Typed simulation parameters. Defaults are the paper's Table I (SI units throughout).
//!
//! A TOML file may give any subset of the sections `[elements]`, `[beams]`, `[plate]`,
//! `[interaction]`, `[run]` and `[output]`; the rest keep their defaults. Unknown keys are
//! rejected by name, and [`Params::validate`] rejects impossible values, naming the key and the
//! accepted range.
//! Every run writes the fully resolved set (`params.toml`) next to its results.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

mod generator;
mod materials;
mod model;
mod output;

pub use generator::{GrainParams, PackingParams};
pub use materials::{BeamOverride, BondMaterials};
pub use model::{BeamTheory, BreakingAngle, ThresholdDraws, ThresholdValues};
pub use output::{OutputParams, VtkEncoding};

/// Spherical elements (paper Table I, "Spherical elements").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ElementParams {
    /// Element diameter d_e used by the generators (lattice spacing), m. Table I: 0.5 mm.
    pub diameter_m: f64,
    /// Density rho, kg/m^3. Table I: 3000.
    pub density_kg_m3: f64,
    /// Young's modulus E^p of the elements (Hertz contacts), Pa. Table I: 3.0 GPa.
    pub youngs_modulus_pa: f64,
    /// Poisson ratio of the elements (not in the paper; MODEL.md: 0.2), dimensionless.
    pub poisson_ratio: f64,
}

impl Default for ElementParams {
    fn default() -> Self {
        Self {
            diameter_m: 0.5e-3,
            density_kg_m3: 3000.0,
            youngs_modulus_pa: 3.0e9,
            poisson_ratio: 0.2,
        }
    }
}

/// Beam-truss bonds (paper Table I, "Beams"; MODEL.md section 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeamParams {
    /// Young's modulus E^b of the beams, Pa. Table I: 6.0 GPa.
    pub youngs_modulus_pa: f64,
    /// Shear modulus G^b of the beams, Pa. Not in the paper (the 2008 paper lists G^b = E^b);
    /// default 2.5 GPa = E^b / (2 (1 + nu)), an isotropic beam material with the elements'
    /// nu = 0.2 (docs/model-notes.md, "The critical energy").
    pub shear_modulus_pa: f64,
    /// Cross-section diameter d_b, m. Table I: 0.5 mm.
    pub diameter_m: f64,
    /// Weibull scale of the strain threshold eps_th, dimensionless. Table I: 0.02.
    pub strain_threshold: f64,
    /// Weibull scale of the bending threshold theta_th, degrees. Table I: 3.5.
    pub bending_threshold_deg: f64,
    /// Weibull shape m of both thresholds, dimensionless. Table I: 10.
    pub weibull_shape: f64,
    /// When true only tension (eps > 0) enters the breaking rule; the paper squares eps, so
    /// compression counts too (false, the default).
    pub tension_only: bool,
    /// The beam theory of the transverse stiffness: "timoshenko" (the default: a beam with
    /// d_b = L0 is shear-deformable) or "euler-bernoulli" (MODEL.md's).
    pub beam_theory: BeamTheory,
    /// Shear coefficient kappa of a Timoshenko beam's circular section, dimensionless. Default
    /// 0.9 (Cowper's 6 (1 + nu) / (7 + 6 nu) is 0.857-0.9 for nu = 0-0.5).
    pub shear_coefficient: f64,
    /// The angle of the breaking rule: "chord" (the default), "relative" or "chord-and-twist".
    pub breaking_angle: BreakingAngle,
    /// "independent" (the default) or "shared": one draw per bond for both thresholds.
    pub threshold_draws: ThresholdDraws,
    /// Whether `strain_threshold` and `bending_threshold_deg` are the Weibull "scale" (the
    /// default) or the "mean".
    pub threshold_values: ThresholdValues,
}

impl Default for BeamParams {
    fn default() -> Self {
        Self {
            youngs_modulus_pa: 6.0e9,
            shear_modulus_pa: 2.5e9,
            diameter_m: 0.5e-3,
            strain_threshold: 0.02,
            bending_threshold_deg: 3.5,
            weibull_shape: 10.0,
            tension_only: false,
            beam_theory: BeamTheory::Timoshenko,
            shear_coefficient: 0.9,
            breaking_angle: BreakingAngle::Chord,
            threshold_draws: ThresholdDraws::Independent,
            threshold_values: ThresholdValues::Scale,
        }
    }
}

/// The hard plate (paper Table I, "Hard plate").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlateParams {
    /// Young's modulus E^w of the plate, Pa. Table I: 1000 GPa.
    pub youngs_modulus_pa: f64,
    /// Poisson ratio of the plate (not in the paper; MODEL.md: 0.2), dimensionless.
    pub poisson_ratio: f64,
    /// Static friction at the plate and the platens: a tangential spring of Mindlin's
    /// stiffness capped at mu F_n ([`crate::dem::laws::static_friction`]) in place of the
    /// paper's viscous branch. Not in the paper: false by default; `shatter crush` turns it on.
    /// Written only when on, so that campaigns without it keep their fingerprints.
    #[serde(skip_serializing_if = "is_false")]
    pub static_friction: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl Default for PlateParams {
    fn default() -> Self {
        Self {
            youngs_modulus_pa: 1.0e12,
            poisson_ratio: 0.2,
            static_friction: false,
        }
    }
}

/// Contact interaction (paper Table I, "Interaction"; MODEL.md section 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InteractionParams {
    /// Coulomb friction coefficient mu, dimensionless. Table I: 1.
    pub friction: f64,
    /// Normal damping coefficient gamma_n, kg/s. Table I: 1e-4.
    pub gamma_n: f64,
    /// Tangential (viscous friction) coefficient gamma_t, kg/s. Table I: 1e-4.
    pub gamma_t: f64,
    /// Whether bonded pairs also interact by Hertz contact when they overlap (MODEL.md: yes).
    pub bonded_contacts: bool,
}

impl Default for InteractionParams {
    fn default() -> Self {
        Self {
            friction: 1.0,
            gamma_n: 1.0e-4,
            gamma_t: 1.0e-4,
            bonded_contacts: true,
        }
    }
}

/// Run control and numerics (MODEL.md section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunParams {
    /// Integration time step dt, s. Default 1e-8 s (the 2008 paper's).
    pub time_step_s: f64,
    /// The run ends once no bond has broken for this long after first contact, s. Default 50 us.
    pub quiet_time_s: f64,
    /// Breaks that still count as quiet: the run also ends once the bonds broken within the
    /// last `quiet_time_s` are at most this fraction of the sample's bonds. Default 0 (the
    /// 2008 paper's rule: any break restarts the quiet time). A large, nearly undamped sample
    /// keeps shedding single bonds long after it has fragmented; a small fraction (1e-4, 56
    /// bonds per 50 us at the paper's size) ends such a run when that trickle is all that is
    /// left (docs/model-notes.md).
    pub quiet_break_fraction: f64,
    /// The run ends at this simulated time in any case, s. Default 1 ms.
    pub max_time_s: f64,
    /// A run fails once its energy balance |E(t) - E(0)| / E(0) exceeds this: the sign of an
    /// unstable integration (a step too long, or damping too strong for it). Default 0.01:
    /// the default run closes to 4e-5, and to 4e-4 at the largest step it accepts, while an
    /// unstable one passes 0.01 within a few hundred steps (docs/model-notes.md).
    pub max_energy_error: f64,
    /// Largest accepted fraction of the estimated critical time step, dimensionless. Default 0.5.
    pub stability_fraction: f64,
    /// Verlet-list skin as a fraction of the largest particle diameter, dimensionless.
    /// Default 0.4; the list is rebuilt once the two largest displacements since the last
    /// build, relative to the sample's common motion, add up to the skin, or once a free
    /// particle (at most 3 intact bonds and at most 3 others within 3 skins, such as an
    /// ejected element) has moved half its own clearance, at least 1.5 skins. Results do not depend on it beyond round-off (it moves
    /// the rebuilds at which broken bond slots are compacted, and so the order of some sums).
    /// 0.4 keeps the cut, 1.4 d, below the hcp second neighbors at sqrt(2) d, and needs
    /// 35-40% fewer rebuilds than 0.25 in a fragmenting run (docs/performance.md).
    pub neighbor_skin: f64,
}

impl Default for RunParams {
    fn default() -> Self {
        Self {
            time_step_s: 1.0e-8,
            quiet_time_s: 50.0e-6,
            quiet_break_fraction: 0.0,
            max_time_s: 1.0e-3,
            max_energy_error: 0.01,
            stability_fraction: 0.5,
            neighbor_skin: 0.4,
        }
    }
}

/// The full parameter set.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Spherical elements.
    pub elements: ElementParams,
    /// Beam-truss bonds.
    pub beams: BeamParams,
    /// The hard plate.
    pub plate: PlateParams,
    /// Contact interaction.
    pub interaction: InteractionParams,
    /// Run control.
    pub run: RunParams,
    /// Per-label beam materials (`[bonds.<label>]`), falling back to `[beams]`.
    pub bonds: BondMaterials,
    /// Amorphous packing (sample generation).
    pub packing: PackingParams,
    /// Multiphase grain packing (sample generation, Appendix A).
    pub grains: GrainParams,
    /// How the run's files are written (they change no result).
    pub output: OutputParams,
}

impl Params {
    /// Parses TOML text (any subset of keys) and validates it. `path` names the source in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let p: Params = toml::from_str(text).map_err(|e| Error::ParamFile {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        p.validate()?;
        Ok(p)
    }

    /// Reads and validates a TOML parameter file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// The fully resolved set as TOML text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("parameters always serialise")
    }

    /// Rejects impossible values, naming the key and the accepted range.
    pub fn validate(&self) -> Result<()> {
        let e = &self.elements;
        positive("elements.diameter_m", e.diameter_m)?;
        positive("elements.density_kg_m3", e.density_kg_m3)?;
        positive("elements.youngs_modulus_pa", e.youngs_modulus_pa)?;
        poisson("elements.poisson_ratio", e.poisson_ratio)?;
        validate_beams(&self.beams, "beams")?;
        self.bonds.validate(&self.beams)?;
        self.packing.validate()?;
        self.grains.validate()?;
        let w = &self.plate;
        positive("plate.youngs_modulus_pa", w.youngs_modulus_pa)?;
        poisson("plate.poisson_ratio", w.poisson_ratio)?;
        let i = &self.interaction;
        non_negative("interaction.friction", i.friction)?;
        non_negative("interaction.gamma_n", i.gamma_n)?;
        non_negative("interaction.gamma_t", i.gamma_t)?;
        let r = &self.run;
        positive("run.time_step_s", r.time_step_s)?;
        positive("run.quiet_time_s", r.quiet_time_s)?;
        let f = r.quiet_break_fraction;
        if !(f.is_finite() && (0.0..1.0).contains(&f)) {
            return Err(Error::param(
                "run.quiet_break_fraction",
                f,
                "a fraction of the bonds in [0, 1)",
            ));
        }
        positive("run.max_time_s", r.max_time_s)?;
        in_range(
            "run.max_energy_error",
            r.max_energy_error,
            0.0,
            1.0,
            "a fraction in (0, 1]",
        )?;
        let steps = r.max_time_s / r.time_step_s;
        if steps.is_nan() || steps > MAX_STEPS {
            return Err(Error::param(
                "run.time_step_s",
                r.time_step_s,
                &format!(
                    "a step that runs run.max_time_s = {} s in at most {MAX_STEPS:e} steps \
                     (it would take {steps:.3e}; raise run.time_step_s or lower run.max_time_s)",
                    r.max_time_s
                ),
            ));
        }
        in_range(
            "run.stability_fraction",
            r.stability_fraction,
            0.0,
            1.0,
            "a number in (0, 1]",
        )?;
        in_range(
            "run.neighbor_skin",
            r.neighbor_skin,
            0.0,
            1.0,
            "a number in (0, 1] (fraction of the largest particle diameter)",
        )?;
        Ok(())
    }
}

/// Most steps a run may take (`run.max_time_s / run.time_step_s`): a thousand times the
/// default run's 10^5, days of one core for a paper-size sample. More is a mistyped step.
pub const MAX_STEPS: f64 = 1e8;

/// Validates one beam material; keys are named `<prefix>.<key>`.
pub(crate) fn validate_beams(b: &BeamParams, prefix: &str) -> Result<()> {
    let key = |k: &str| format!("{prefix}.{k}");
    positive(&key("youngs_modulus_pa"), b.youngs_modulus_pa)?;
    positive(&key("shear_modulus_pa"), b.shear_modulus_pa)?;
    positive(&key("diameter_m"), b.diameter_m)?;
    positive(&key("strain_threshold"), b.strain_threshold)?;
    in_range(
        &key("bending_threshold_deg"),
        b.bending_threshold_deg,
        0.0,
        180.0,
        "a finite angle in (0, 180] degrees",
    )?;
    positive(&key("weibull_shape"), b.weibull_shape)?;
    in_range(
        &key("shear_coefficient"),
        b.shear_coefficient,
        0.0,
        1.0,
        "a number in (0, 1]",
    )
}

pub(crate) fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::param(key, v, "a finite number > 0"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::param(key, v, "a finite number >= 0"))
    }
}

fn poisson(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > -1.0 && v < 0.5 {
        Ok(())
    } else {
        Err(Error::param(key, v, "a Poisson ratio in (-1, 0.5)"))
    }
}

/// Accepts `lo < v <= hi`.
pub(crate) fn in_range(key: &str, v: f64, lo: f64, hi: f64, expected: &str) -> Result<()> {
    if v.is_finite() && v > lo && v <= hi {
        Ok(())
    } else {
        Err(Error::param(key, v, expected))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Params> {
        Params::from_toml_str(text, Path::new("test.toml"))
    }

    #[test]
    fn defaults_are_table_one() {
        let p = Params::default();
        assert_eq!(p.beams.youngs_modulus_pa, 6.0e9);
        assert_eq!(p.beams.diameter_m, 0.5e-3);
        assert_eq!(p.beams.strain_threshold, 0.02);
        assert_eq!(p.beams.bending_threshold_deg, 3.5);
        assert_eq!(p.beams.weibull_shape, 10.0);
        assert_eq!(p.elements.youngs_modulus_pa, 3.0e9);
        assert_eq!(p.elements.diameter_m, 0.5e-3);
        assert_eq!(p.elements.density_kg_m3, 3000.0);
        assert_eq!(p.plate.youngs_modulus_pa, 1.0e12);
        assert_eq!(p.interaction.friction, 1.0);
        assert_eq!(p.interaction.gamma_n, 1.0e-4);
        assert_eq!(p.interaction.gamma_t, 1.0e-4);
        assert_eq!(p.run.time_step_s, 1.0e-8);
        p.validate().unwrap();
    }

    #[test]
    fn subset_keeps_other_defaults() {
        let p = parse("[beams]\nweibull_shape = 4.0\n[run]\ntime_step_s = 5e-9\n").unwrap();
        assert_eq!(p.beams.weibull_shape, 4.0);
        assert_eq!(p.run.time_step_s, 5e-9);
        assert_eq!(p.beams.strain_threshold, 0.02);
        assert_eq!(p.elements, ElementParams::default());
    }

    #[test]
    fn unknown_key_is_named() {
        let err = parse("[beams]\nyoung = 1.0\n").unwrap_err().to_string();
        assert!(err.contains("young"), "{err}");
        assert!(err.contains("youngs_modulus_pa"), "{err}");
        let err = parse("[beam]\n").unwrap_err().to_string();
        assert!(err.contains("beam"), "{err}");
    }

    #[test]
    fn impossible_values_are_named_with_range() {
        for (text, key) in [
            (
                "[beams]\nyoungs_modulus_pa = -1.0",
                "beams.youngs_modulus_pa",
            ),
            ("[beams]\nweibull_shape = 0.0", "beams.weibull_shape"),
            ("[elements]\ndiameter_m = 0.0", "elements.diameter_m"),
            ("[elements]\npoisson_ratio = 0.5", "elements.poisson_ratio"),
            ("[interaction]\ngamma_n = -1e-4", "interaction.gamma_n"),
            ("[run]\ntime_step_s = 0.0", "run.time_step_s"),
            ("[run]\nstability_fraction = 2.0", "run.stability_fraction"),
            (
                "[run]\nquiet_break_fraction = 1.0",
                "run.quiet_break_fraction",
            ),
            (
                "[run]\nquiet_break_fraction = -1e-4",
                "run.quiet_break_fraction",
            ),
        ] {
            let err = parse(text).unwrap_err().to_string();
            assert!(err.contains(key), "{text}: {err}");
            assert!(err.contains("expected"), "{text}: {err}");
        }
    }

    #[test]
    fn resolved_set_round_trips() {
        let mut p = Params::default();
        p.beams.tension_only = true;
        p.run.max_time_s = 3e-4;
        let back = parse(&p.to_toml_string()).unwrap();
        assert_eq!(p, back);
    }
}
