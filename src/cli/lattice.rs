//! `shatter lattice`: the elastic constants and ideal tensile strength of the crystalline
//! sample's hcp lattice under a parameter file.

use std::path::PathBuf;

use clap::Args;

use shatter::analysis::lattice::{Lattice, LatticeProperties, Strength};

use super::sample::load_params;
use super::say;

#[derive(Args)]
pub struct LatticeArgs {
    /// Parameter file (TOML); Table I defaults otherwise. The `[bonds.crystalline]` material
    /// applies.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Also write the numbers (SI units) as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn run(a: LatticeArgs) -> anyhow::Result<()> {
    let params = load_params(&a.params)?;
    let lattice = Lattice::of(&params)?;
    let p = LatticeProperties::of(&lattice)?;
    let e = &p.elastic;
    let gpa = 1e-9;
    say(format_args!(
        "hcp lattice, a = {} mm, {:?} beams, breaking angle {:?}",
        lattice.spacing * 1e3,
        lattice.beams.beam_theory,
        lattice.beams.breaking_angle
    ));
    say(format_args!(
        "Young's modulus: {:.3} GPa along a1 (the impact axis), {:.3} GPa along c (across it)",
        e.young_a * gpa,
        e.young_c * gpa
    ));
    say(format_args!(
        "Poisson ratios: {:.4} (a1 -> a2), {:.4} (a1 -> c), {:.4} (c -> a1)",
        e.poisson_aa, e.poisson_ac, e.poisson_ca
    ));
    say(format_args!(
        "shear moduli: {:.3} GPa (basal), {:.3} GPa (planes containing c); bulk modulus {:.3} GPa",
        e.shear_a * gpa,
        e.shear_c * gpa,
        e.bulk * gpa
    ));
    say(format_args!(
        "longitudinal wave speed along a1: {:.0} m/s (lattice density {:.0} kg/m^3)",
        e.wave_speed_a,
        lattice.bulk_density()
    ));
    let line = |axis: &str, s: &Strength| {
        say(format_args!(
            "ideal tensile strength along {axis}: {:.1} MPa at a strain of {:.5}, first break {} \
             in bonds at {:.1} deg to the axis",
            s.stress * 1e-6,
            s.strain,
            s.mode.as_str(),
            s.bond_angle_deg
        ))
    };
    line("a1", &p.strength_a);
    line("c", &p.strength_c);
    say(format_args!(
        "periodic cell against the lattice sum: largest difference {:.1e} of the largest constant",
        p.sum_deviation()
    ));
    if let Some(path) = &a.json {
        let strength = |s: &Strength| {
            serde_json::json!({
                "stress_pa": s.stress,
                "strain": s.strain,
                "mode": s.mode.as_str(),
                "bond_angle_deg": s.bond_angle_deg,
            })
        };
        let rows = |m: &nalgebra::Matrix6<f64>| -> Vec<Vec<f64>> {
            (0..6)
                .map(|i| (0..6).map(|j| m[(i, j)]).collect())
                .collect()
        };
        let doc = serde_json::json!({
            "spacing_m": lattice.spacing,
            "stiffness_pa": rows(&p.stiffness),
            "lattice_sum_stiffness_pa": rows(&p.stiffness_sum),
            "young_a_pa": e.young_a,
            "young_c_pa": e.young_c,
            "poisson_aa": e.poisson_aa,
            "poisson_ac": e.poisson_ac,
            "poisson_ca": e.poisson_ca,
            "shear_a_pa": e.shear_a,
            "shear_c_pa": e.shear_c,
            "bulk_pa": e.bulk,
            "wave_speed_a_m_s": e.wave_speed_a,
            "strength_a": strength(&p.strength_a),
            "strength_c": strength(&p.strength_c),
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)? + "\n")
            .map_err(|err| anyhow::anyhow!("cannot write {}: {err}", path.display()))?;
    }
    Ok(())
}
