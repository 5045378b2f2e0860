//! `shatter lattice`: the elastic constants and ideal tensile strength of the crystalline
//! sample's hcp lattice under a parameter file.

use std::path::PathBuf;

use clap::Args;

use shatter::analysis::lattice::block::Block;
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
    /// Cells of the periodic block with drawn thresholds, along a1, a2 and c ("0" skips the
    /// block's tension tests).
    #[arg(long, default_value = "8,8,5")]
    block: String,
    /// Realizations of the block's thresholds: seeds 1 to N.
    #[arg(long, default_value_t = 3)]
    realizations: u64,
}

/// The block's cells from "n1,n2,n3", or `None` for "0".
fn parse_block(text: &str) -> anyhow::Result<Option<[usize; 3]>> {
    if text.trim() == "0" {
        return Ok(None);
    }
    let v: Vec<usize> = text
        .split(',')
        .map(|p| p.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            anyhow::anyhow!(
                "--block {text:?} is invalid: expected three cell counts \"n1,n2,n3\" or 0"
            )
        })?;
    let cells: [usize; 3] = v.try_into().map_err(|_| {
        anyhow::anyhow!("--block {text:?} is invalid: expected three cell counts \"n1,n2,n3\" or 0")
    })?;
    Ok(Some(cells))
}

/// The mean and standard deviation of `v`.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

pub fn run(a: LatticeArgs) -> anyhow::Result<()> {
    let cells = parse_block(&a.block)?;
    anyhow::ensure!(
        (1..=1000).contains(&a.realizations),
        "--realizations {} is invalid: expected 1 to 1000",
        a.realizations
    );
    let params = load_params(&a.params)?;
    let lattice = Lattice::of(&params)?;
    let block = cells.map(|c| Block::new(&lattice, c)).transpose()?;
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
    let mut blocks = Vec::new();
    if let Some(block) = &block {
        let cells = block.cells();
        for (axis, name) in [(0, "a1"), (2, "c")] {
            let tests = (1..=a.realizations)
                .map(|seed| block.tension_drawn(axis, seed))
                .collect::<shatter::Result<Vec<_>>>()?;
            let (s, s_sd) = mean_sd(&tests.iter().map(|t| t.strength).collect::<Vec<_>>());
            let strain = mean_sd(&tests.iter().map(|t| t.strain_at_peak).collect::<Vec<_>>()).0;
            let broken: usize = tests.iter().map(|t| t.broken_at_peak).sum();
            let bending: usize = tests.iter().map(|t| t.bending_at_peak).sum();
            let per = |k: usize| k as f64 / (tests.len() * block.len()) as f64;
            say(format_args!(
                "block of {cells:?} cells ({} bonds), drawn thresholds, {} realizations: tensile \
                 strength along {name} {:.1} +- {:.1} MPa at a strain of {strain:.5}, {:.2}% of the \
                 bonds broken at the peak ({:.0}% of them in bending)",
                block.len(),
                tests.len(),
                s * 1e-6,
                s_sd * 1e-6,
                100.0 * per(broken),
                100.0 * bending as f64 / broken.max(1) as f64,
            ));
            blocks.push(serde_json::json!({
                "axis": name,
                "cells": cells,
                "bonds": block.len(),
                "seeds": (1..=a.realizations).collect::<Vec<_>>(),
                "strength_pa": tests.iter().map(|t| t.strength).collect::<Vec<_>>(),
                "strain_at_peak": tests.iter().map(|t| t.strain_at_peak).collect::<Vec<_>>(),
                "broken_at_peak": tests.iter().map(|t| t.broken_at_peak).collect::<Vec<_>>(),
                "bending_at_peak": tests.iter().map(|t| t.bending_at_peak).collect::<Vec<_>>(),
                "young_pa": tests[0].young,
            }));
        }
    }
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
            "block_tension": blocks,
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)? + "\n")
            .map_err(|err| anyhow::anyhow!("cannot write {}: {err}", path.display()))?;
    }
    Ok(())
}
