//! Multiphase (type III) samples: polyhedral crystallites in an amorphous matrix (paper
//! Section II and Appendix A; MODEL.md section 5).
//!
//! 1. Grains are packed by Appendix A ([`super::grains`]) in a sphere `grains.confinement_ratio`
//!    times the sample's, so that the sample is cut from the grain packing; a sample smaller
//!    than 10 grains' worth is cut from the middle of a 10-grain packing, so that the grain
//!    size stays the material's.
//! 2. Each grain is filled with an hcp lattice (spacing d) in its own random orientation,
//!    centred on its centroid: sites inside the grain (up to r/2 beyond its faces) and the
//!    sphere become crystalline
//!    particles with the grain's id; where sites of two grains come closer than d across their
//!    shared face, the one of the higher-numbered grain is dropped.
//! 3. The interstitial space is filled with amorphous particles, up to as many as fill the
//!    space outside the grains to the type II solid fraction, inserted one by one at random
//!    free positions at 0.75 of their radius. They are packed as in type II with the
//!    crystallites held: random velocities, growth towards full size inside the spherical
//!    confinement (each particle grows while it has room, see [`super::packing`]), viscous
//!    cooling. Particles that still overlap at full size, where a pocket jammed before its
//!    particles had grown, are removed, so the sample starts stress-free.
//! 4. All particles are bonded along the Voronoi tessellation ([`super::voronoi`]); pairs in
//!    one grain keep only nearest-neighbor lattice bonds (the crystallites are "connected
//!    like in the [crystalline] method"). Labels: crystalline (same grain), inter-crystalline
//!    (two grains), amorphous-crystalline, amorphous.

use std::path::Path;
use std::time::Instant;

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;

use super::amorphous::{check_radius, packing_json, target_fraction};
use super::crystalline::hcp_sites;
use super::gev::Gev;
use super::grains::{GrainPacking, grain_volume_fraction, pack_grains, random_rotation};
use super::packing::{Progress, Schedule, pack};
use super::sphere_volume;
use super::stats::{Crystallites, SampleStats};
use super::voronoi::voronoi_pairs;
use super::{BondLabel, Phase, Sample, SampleBond};
use crate::params::Params;
use crate::spatial::CellGrid;
use crate::{Error, Result};

/// Lattice sites up to this many element radii outside a grain's faces still belong to it:
/// the crystallite fills its grain up to the faces instead of stopping half a particle short,
/// which would leave gaps thinner than an element between grains, too thin for the matrix.
const CRYSTAL_REACH: f64 = 0.5;

/// Fewest grains a sample is cut from (see `multiphase_sphere`).
const MIN_GRAINS: usize = 10;

/// Radius scale the interstitial particles start from before growing to full size: small
/// enough that random insertion puts more particles into the thin pockets between grains than
/// fit there at full size (at 0.85 the insertion, not the space, limited the matrix).
const GROW_START: f64 = 0.75;
/// Monte-Carlo points for the grain volume fraction (standard error ~ 0.1%).
const VOLUME_SAMPLES: usize = 200_000;

/// The grain-size record of a multiphase sample (the paper's Fig. 9).
#[derive(Debug, Clone, Serialize)]
pub struct GrainReport {
    /// Max caliper diameters as placed, m.
    pub initial_sizes_m: Vec<f64>,
    /// Max caliper diameters after expand-and-clip, m.
    pub final_sizes_m: Vec<f64>,
    /// GEV fit to the placed sizes normalised by their mean.
    pub initial_fit: Option<Gev>,
    /// GEV fit to the final sizes normalised by their mean.
    pub final_fit: Option<Gev>,
}

/// A multiphase sphere of `radius` (m) from the generator `seed`.
pub fn multiphase_sphere(
    radius: f64,
    params: &Params,
    seed: u64,
) -> Result<(Sample, SampleStats, GrainReport)> {
    multiphase_sphere_reporting(radius, params, seed, &|_, _| {})
}

/// [`multiphase_sphere`], telling `progress` how far the packing has come.
pub fn multiphase_sphere_reporting(
    radius: f64,
    params: &Params,
    seed: u64,
    progress: Progress,
) -> Result<(Sample, SampleStats, GrainReport)> {
    let started = Instant::now();
    params.validate()?;
    let d = params.elements.diameter_m;
    let r = 0.5 * d;
    check_radius(radius, d)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    // A small sample is cut from the middle of a packing of at least MIN_GRAINS grains of the
    // material's size: a few grains as large as the sphere cannot be placed at random.
    let g = &params.grains;
    let grain_radius =
        radius.max(g.reference_radius_m * (MIN_GRAINS as f64 / g.count as f64).cbrt());
    let packing = pack_grains(
        grain_radius * params.grains.confinement_ratio,
        params.grains.count_for(grain_radius),
        &params.grains,
        &mut rng,
    )?;

    // Crystallites: lattice sites inside each grain; where two grains' sites come closer than
    // d across their shared face, the later grain's site is dropped.
    let mut position = Vec::new();
    let mut grain = Vec::new();
    for (g, body) in packing.grains.iter().enumerate() {
        let c = body.centroid();
        for s in hcp_sites(d, body.bounding_radius() + d, random_rotation(&mut rng)) {
            let p = c + s;
            if body.contains(p, -CRYSTAL_REACH * r) && p.length() + r <= radius {
                position.push(p);
                grain.push(g as i64);
            }
        }
    }
    let grid = CellGrid::new(&position, d);
    let mut dropped = vec![false; position.len()];
    for (a, b) in grid.pairs(&position, |i, j, dist| {
        grain[i] != grain[j] && dist < d * (1.0 - 1e-9)
    }) {
        if !dropped[a as usize] {
            dropped[b as usize] = true;
        }
    }
    let (position, grain): (Vec<DVec3>, Vec<i64>) = position
        .into_iter()
        .zip(grain)
        .zip(&dropped)
        .filter(|(_, d)| !**d)
        .map(|(pg, _)| pg)
        .unzip();
    let (mut position, mut grain) = (position, grain);
    let n_crystal = position.len();

    // Interstitial particles by random sequential insertion at the starting radius scale.
    let sphere = sphere_volume(radius);
    let grain_fraction = grain_volume_fraction(&packing.grains, radius, VOLUME_SAMPLES, &mut rng);
    let v_particle = sphere_volume(r);
    let fill = target_fraction(params.packing.packing_fraction, radius, d);
    let wanted = (fill * (1.0 - grain_fraction) * sphere / v_particle).round() as usize;
    let sites = insert_randomly(
        &position,
        r,
        radius,
        wanted,
        params.packing.inflation,
        &mut rng,
    );
    let n_amorphous = sites.len();
    position.extend_from_slice(&sites);
    grain.extend(std::iter::repeat_n(-1, n_amorphous));
    let n = position.len();
    let radii = vec![r; n];
    let mobile: Vec<bool> = (0..n).map(|k| k >= n_crystal).collect();
    let schedule = Schedule {
        wall_start: radius,
        wall_end: radius,
        grow_start: GROW_START,
    };
    let packed = pack(
        &position,
        &radii,
        &mobile,
        schedule,
        params,
        rng.random(),
        progress,
    )?;
    // The packing's deepest overlaps can exceed what the inflation removes where growing
    // particles press a jammed one against a held crystallite; those particles are removed
    // below with the others that overlap at full size, so the sample starts stress-free.
    // Where the growth jammed short of full size, interstitial particles that would overlap at
    // full size are removed (in pair order), so the sample starts stress-free.
    // The wall holds the packing with overlaps below the inflation: a particle poking out of
    // the sphere at full size (by a tiny fraction of r) is removed too.
    let mut removed: Vec<bool> = (0..n)
        .map(|k| mobile[k] && packed.position[k].length() + r > radius)
        .collect();
    let grid = CellGrid::new(&packed.position, d);
    for (a, b) in grid.pairs(&packed.position, |_, _, dist| dist < d * (1.0 - 1e-9)) {
        let (a, b) = (a as usize, b as usize);
        if removed[a] || removed[b] {
            continue;
        }
        removed[if mobile[b] { b } else { a }] = true;
    }
    let n_removed = removed.iter().filter(|r| **r).count();
    let (position, grain): (Vec<DVec3>, Vec<i64>) = packed
        .position
        .iter()
        .zip(&grain)
        .zip(&removed)
        .filter(|(_, r)| !**r)
        .map(|((p, g), _)| (*p, *g))
        .unzip();
    let radii = vec![r; position.len()];

    // Bonds.
    let pairs = voronoi_pairs(&position, &radii, radius, params.packing.bond_cutoff)?;
    let nn = d * (1.0 + 1e-6);
    let bonds: Vec<SampleBond> = pairs
        .into_iter()
        .filter_map(|(i, j)| {
            let (gi, gj) = (grain[i as usize], grain[j as usize]);
            let label = match (gi >= 0, gj >= 0) {
                (true, true) if gi == gj => {
                    if (position[j as usize] - position[i as usize]).length() > nn {
                        return None;
                    }
                    BondLabel::Crystalline
                }
                (true, true) => BondLabel::InterCrystalline,
                (false, false) => BondLabel::Amorphous,
                _ => BondLabel::AmorphousCrystalline,
            };
            Some(SampleBond {
                i,
                j,
                label,
                rest_length: None,
            })
        })
        .collect();
    let phase = grain
        .iter()
        .map(|g| {
            if *g >= 0 {
                Phase::Crystalline
            } else {
                Phase::Amorphous
            }
        })
        .collect();
    let sample = Sample {
        position,
        radius: radii,
        phase,
        grain,
        bonds,
    };
    if sample.bonds.is_empty() {
        return Err(Error::InvalidInput(
            "the multiphase sample has no bonds".into(),
        ));
    }
    let mut stats = SampleStats::measure(&sample, "multiphase", radius, Some(seed));
    let mut generator = packing_json(&packed);
    let obj = generator
        .as_object_mut()
        .expect("packing json is an object");
    obj.insert("interstitial_removed_at_full_size".into(), n_removed.into());
    obj.insert("interstitial_inserted".into(), n_amorphous.into());
    for (k, v) in grain_json(&packing, grain_fraction) {
        obj.insert(k, v);
    }
    stats.phase_volume_fractions = [
        ("amorphous".to_string(), 1.0 - grain_fraction),
        ("crystalline".to_string(), grain_fraction),
    ]
    .into();
    // A crystallite is whole when every vertex of its grain lies inside the sphere.
    let whole: Vec<bool> = packing
        .grains
        .iter()
        .map(|g| g.vertices.iter().all(|v| v.length() <= radius))
        .collect();
    stats.crystallites = Some(Crystallites::measure(&sample, &whole));
    stats.generator = generator;
    stats.generation_time_s = started.elapsed().as_secs_f64();
    let norm = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
        v.iter().map(|x| x / m).collect::<Vec<_>>()
    };
    let report = GrainReport {
        initial_fit: Gev::fit(&norm(&packing.initial_sizes)),
        final_fit: Gev::fit(&norm(&packing.final_sizes)),
        initial_sizes_m: packing.initial_sizes.clone(),
        final_sizes_m: packing.final_sizes.clone(),
    };
    Ok((sample, stats, report))
}

/// Up to `wanted` centres inserted one by one at random positions in the sphere where a particle
/// of radius `GROW_START r` (inflated) touches neither the `fixed` particles (radius r) nor the
/// earlier insertions; stops after `ATTEMPTS_PER_PARTICLE * wanted` tries (random sequential
/// adsorption jams near 38% at the small radius, 0.38 / GROW_START^3 ~ 0.9 once grown, more
/// than fits: the growth jams and the excess is removed).
fn insert_randomly(
    fixed: &[DVec3],
    r: f64,
    radius: f64,
    wanted: usize,
    inflation: f64,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<DVec3> {
    // Most tries land in a crystallite; 400 per particle fill the pockets (40 left 60% of
    // them empty at 12.7 mm, 2000 add 1.7% more elements in three times the time).
    const ATTEMPTS_PER_PARTICLE: usize = 400;
    let small = GROW_START * r * (1.0 + inflation);
    let big = r * (1.0 + inflation);
    let cell = 2.0 * big;
    let dim = ((2.0 * radius / cell).ceil() as usize).max(1) + 2;
    let key = |p: DVec3| -> [usize; 3] {
        [p.x, p.y, p.z].map(|c| (((c + radius) / cell).floor().max(0.0) as usize + 1).min(dim - 2))
    };
    let mut cells: Vec<Vec<(DVec3, f64)>> = vec![Vec::new(); dim * dim * dim];
    let index = |k: [usize; 3]| (k[0] * dim + k[1]) * dim + k[2];
    for p in fixed {
        cells[index(key(*p))].push((*p, big));
    }
    let mut out = Vec::with_capacity(wanted);
    for _ in 0..ATTEMPTS_PER_PARTICLE * wanted {
        if out.len() >= wanted {
            break;
        }
        let p = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * (radius - r);
        if p.length() + r > radius {
            continue;
        }
        let k = key(p);
        let mut free = true;
        'scan: for a in k[0] - 1..=k[0] + 1 {
            for b in k[1] - 1..=k[1] + 1 {
                for c in k[2] - 1..=k[2] + 1 {
                    if cells[index([a, b, c])]
                        .iter()
                        .any(|(q, rq)| (*q - p).length() < rq + small)
                    {
                        free = false;
                        break 'scan;
                    }
                }
            }
        }
        if free {
            cells[index(k)].push((p, small));
            out.push(p);
        }
    }
    out
}

/// Grain statistics for `sample.json`.
fn grain_json(packing: &GrainPacking, grain_fraction: f64) -> Vec<(String, serde_json::Value)> {
    vec![
        ("grains".into(), packing.grains.len().into()),
        ("grain_volume_fraction".into(), grain_fraction.into()),
        (
            "grain_fraction_as_placed".into(),
            packing.initial_fraction.into(),
        ),
        ("grain_moves_accepted".into(), packing.moves_accepted.into()),
        (
            "grain_moves_attempted".into(),
            packing.moves_attempted.into(),
        ),
        ("grain_pairs_clipped".into(), packing.clipped_pairs.into()),
    ]
}

impl GrainReport {
    /// Writes `grain_sizes.csv` (one row per grain), `grain_size_fits.json` and the Fig. 9 plot.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join("grain_sizes.csv");
        let mut text = String::from("grain,initial_size_m,final_size_m\n");
        for (k, (a, b)) in self
            .initial_sizes_m
            .iter()
            .zip(&self.final_sizes_m)
            .enumerate()
        {
            text.push_str(&format!("{k},{a:e},{b:e}\n"));
        }
        std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
        let path = dir.join("grain_size_fits.json");
        let json = serde_json::json!({
            "sizes_normalised_by": "the mean of each distribution",
            "initial": self.initial_fit,
            "final": self.final_fit,
        });
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&json).expect("json") + "\n",
        )
        .map_err(|e| Error::io(&path, e))?;
        super::figures::grain_size_figure(self, dir)
    }
}
