//! Amorphous (type II) samples (paper Section II; MODEL.md section 5).
//!
//! 1. N = phi (1 - 0.6 d / R) (R / r)^3 particles (the bracket: the wall layer's deficit) (radii optionally spread uniformly by
//!    `packing.radius_dispersion`, then N such that their volume is phi of the sphere's) start
//!    on the N sites of an hcp lattice closest to the centre, the lattice expanded to the
//!    solid fraction `packing.initial_fraction`, with random velocities.
//! 2. A spherical confinement shrinks from around them to the sample radius R while viscous
//!    cooling removes the energy ([`super::packing`]); then the packing settles at R. Where it
//!    jams first (the wall holds), the sample is the jammed sphere, a little larger than R; its
//!    radius is reported.
//! 3. The radii are set back from their packing inflation, so no pair overlaps, and Voronoi
//!    neighbors within `packing.bond_cutoff (r_i + r_j)` are bonded ([`super::voronoi`]).
//!    Rest lengths are the bonded distances: the sample starts stress-free.

use std::time::Instant;

use glam::DQuat;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::crystalline::hcp_sites;
use super::packing::{Packed, Progress, Schedule, pack};
use super::sphere_volume;
use super::stats::SampleStats;
use super::voronoi::voronoi_pairs;
use super::{BondLabel, Phase, Sample, SampleBond};
use crate::params::Params;
use crate::{Error, Result};

/// Radii of particles filling `fraction` of a sphere of `radius` with spread `dispersion`.
pub(crate) fn draw_radii(
    r: f64,
    dispersion: f64,
    volume: f64,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<f64> {
    let mut radii = Vec::new();
    let mut total = 0.0;
    while total < volume {
        let ri = if dispersion > 0.0 {
            r * (1.0 + dispersion * rng.random_range(-1.0..1.0))
        } else {
            r
        };
        total += sphere_volume(ri);
        radii.push(ri);
    }
    radii
}

/// Relative shortfall of a random packing's solid fraction per element diameter over the
/// radius: the layer against the confining wall is looser than the bulk. Measured with this
/// generator: a 3 mm sphere of 0.5 mm elements jams at 0.578 where the bulk reaches 0.64.
pub const WALL_DEFICIT: f64 = 0.6;

/// The solid fraction a sphere of `radius` is filled to: the bulk `fraction` less the wall
/// layer's deficit, so the packing jams close to the requested radius.
pub fn target_fraction(fraction: f64, radius: f64, diameter: f64) -> f64 {
    fraction * (1.0 - WALL_DEFICIT * diameter / radius).max(0.3)
}

/// Checks that the packing's overlaps disappear when the inflation is removed.
pub(crate) fn check_packing(packed: &Packed, params: &Params) -> Result<()> {
    let limit = params.packing.inflation / (1.0 + params.packing.inflation);
    if packed.max_overlap > limit {
        return Err(Error::InvalidInput(format!(
            "the packing did not relax: largest overlap {:.2}% of r_i + r_j exceeds the {:.2}% \
             removed by packing.inflation; lower packing.packing_fraction or raise \
             packing.inflation or packing.settle_steps",
            100.0 * packed.max_overlap,
            100.0 * limit
        )));
    }
    Ok(())
}

/// Validates a sample radius in element diameters.
pub(crate) fn check_radius(radius: f64, diameter: f64) -> Result<()> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(Error::InvalidInput(format!(
            "sample radius {radius} m is invalid: expected a finite number > 0"
        )));
    }
    let ratio = radius / diameter;
    if !(1.5..=100.0).contains(&ratio) {
        return Err(Error::InvalidInput(format!(
            "sample radius {:.4} mm is {ratio:.1} element diameters: a packed sample needs 1.5 to \
             100 (about 2.5e6 particles)",
            radius * 1e3
        )));
    }
    Ok(())
}

/// An amorphous sphere of `radius` (m) from the generator `seed`, with its statistics.
pub fn amorphous_sphere(radius: f64, params: &Params, seed: u64) -> Result<(Sample, SampleStats)> {
    amorphous_sphere_reporting(radius, params, seed, &|_, _| {})
}

/// [`amorphous_sphere`], telling `progress` how far the packing has come.
pub fn amorphous_sphere_reporting(
    radius: f64,
    params: &Params,
    seed: u64,
    progress: Progress,
) -> Result<(Sample, SampleStats)> {
    let started = Instant::now();
    params.validate()?;
    let p = &params.packing;
    let d = params.elements.diameter_m;
    check_radius(radius, d)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let sphere = sphere_volume(radius);
    let radii = draw_radii(
        0.5 * d,
        p.radius_dispersion,
        p.packing_fraction * sphere,
        &mut rng,
    );
    let n = radii.len();
    let r_max = radii.iter().copied().fold(0.0, f64::max) * (1.0 + p.inflation);
    let spacing = (d * (0.7405 / p.initial_fraction).cbrt()).max(2.02 * r_max);
    // Enough lattice sites, the closest N to the centre (ties broken by index).
    let mut reach = radius;
    let mut sites = loop {
        let s = hcp_sites(spacing, reach, DQuat::IDENTITY);
        if s.len() >= n {
            break s;
        }
        reach *= 1.2;
    };
    sites.sort_by(|a, b| a.length().total_cmp(&b.length()));
    sites.truncate(n);
    let wall_start = sites.iter().map(|s| s.length()).fold(0.0, f64::max) + r_max;
    let schedule = Schedule {
        wall_start: wall_start.max(radius),
        wall_end: radius,
        grow_start: 1.0,
    };
    let packed = pack(
        &sites,
        &radii,
        &vec![true; n],
        schedule,
        params,
        rng.random(),
        progress,
    )?;
    check_packing(&packed, params)?;
    // Where the packing jammed before the wall reached R, the sample is the jammed sphere.
    let position = packed.position.clone();
    let radius = position
        .iter()
        .zip(&radii)
        .map(|(x, r)| x.length() + r)
        .fold(radius, f64::max);
    let pairs = voronoi_pairs(&position, &radii, radius, p.bond_cutoff)?;
    let sample = Sample {
        position,
        radius: radii,
        phase: vec![Phase::Amorphous; n],
        grain: vec![-1; n],
        bonds: pairs
            .into_iter()
            .map(|(i, j)| SampleBond {
                i,
                j,
                label: BondLabel::Amorphous,
                rest_length: None,
            })
            .collect(),
    };
    let mut stats = SampleStats::measure(&sample, "amorphous", radius, Some(seed));
    stats.generator = packing_json(&packed);
    stats.generation_time_s = started.elapsed().as_secs_f64();
    Ok((sample, stats))
}

/// The packing's diagnostics for `sample.json`.
pub(crate) fn packing_json(p: &Packed) -> serde_json::Value {
    serde_json::json!({
        "packing_time_step_s": p.dt,
        "packing_final_wall_radius_m": p.wall,
        "packing_radius_scale_reached": p.grown,
        "packing_full_size_fraction": p.full_size,
        "packing_steps": p.steps,
        "packing_neighbor_rebuilds": p.rebuilds,
        "packing_max_overlap": p.max_overlap,
        "packing_max_wall_overlap": p.max_wall_overlap,
        "packing_residual_kinetic_fraction": p.residual_kinetic,
    })
}
