//! Random packing of spheres in a spherical confinement with viscous cooling (paper Section II:
//! "a spherical, slowly shrinking confinement is used to obtain a randomly packed spherical
//! system"; MODEL.md section 5).
//!
//! The engine itself moves the particles ([`Simulation`], with no bonds): Hertz contacts with
//! normal damping and no friction, so the packing is isotropic and dense, velocity Verlet, the
//! confinement as the engine's spherical wall ([`Simulation::confine`], of the elements' own
//! material) and viscous cooling F = -m v / tau ([`Simulation::set_cooling`]). Held particles
//! (the crystallites of a multiphase sample) do not move ([`Simulation::hold`]).
//!
//! Schedule over `compress_steps`: the wall radius moves at a constant rate from `wall_start`
//! towards `wall_end` (holding while the packing pushes back harder than a gas, see [`HOLD`]),
//! and the radius of each mobile particle from `grow_start` r towards r at a constant rate
//! while its own deepest overlap is small ([`GROW_HOLD`]; [`Simulation::set_radii`]): growth
//! compresses the interstitial pockets of a multiphase sample, which a shrinking wall cannot
//! reach while the crystallites are held, and a pocket that jams does not stop the others.
//! Then `settle_steps` at the final size with faster cooling.
//!
//! Radii are inflated by `packing.inflation` during packing; once the caller sets them back
//! the packing's overlaps vanish where they are smaller (the amorphous generator checks that
//! they all are; the multiphase one removes the particles that still overlap), and the sample
//! starts stress-free. Masses are those of the true radii.
//!
//! Time step: dt = t_c / `steps_per_contact`, with the Hertz contact duration
//! t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5) of the smallest pair at v = 2 `speed_m_s`. The
//! engine sums every force in a fixed order, so the packing is identical for any thread count.

use glam::DVec3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::dem::laws::hertz::ContactCoefficients;
use crate::dem::simulation::{BondEnergy, Simulation};
use crate::params::Params;
use crate::specimen::{Phase, Sample, sphere_mass};
use crate::{Error, Result};

/// The wall holds while its largest overlap (over r) exceeds this multiple of
/// `packing.inflation`: the static pair overlaps under that pressure stay below the inflation,
/// while the wall still moves through the brief, shallower overlaps of gas collisions.
const HOLD: f64 = 1.0;

/// A particle's growth holds while its deepest pair overlap (over r_i + r_j) exceeds this
/// multiple of `packing.inflation`, so static overlaps stay well inside what the inflation
/// removes; particles with room keep growing where others have jammed.
const GROW_HOLD: f64 = 0.6;

/// How the confinement and the mobile particles change during compression.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    /// Confining radius at the start, m.
    pub wall_start: f64,
    /// Confining radius at the end, m.
    pub wall_end: f64,
    /// Radius scale of the mobile particles at the start (1 = no growth).
    pub grow_start: f64,
}

/// The packed configuration and how well it settled.
#[derive(Debug, Clone)]
pub struct Packed {
    /// Particle centres, m.
    pub position: Vec<DVec3>,
    /// Largest pair overlap over r_i + r_j, with the inflated radii.
    pub max_overlap: f64,
    /// Largest wall overlap over r_i, with the inflated radii.
    pub max_wall_overlap: f64,
    /// Kinetic energy per mobile particle at the end over its value at the start.
    pub residual_kinetic: f64,
    /// Confining radius at the end, m (above the scheduled one where the packing jammed).
    pub wall: f64,
    /// The smallest radius scale a mobile particle reached (below 1 where its growth jammed).
    pub grown: f64,
    /// Share of the mobile particles that reached full size.
    pub full_size: f64,
    /// Time step used, s.
    pub dt: f64,
    /// Steps taken.
    pub steps: u64,
    /// Neighbor-list rebuilds.
    pub rebuilds: usize,
}

/// Hertz contact duration of a head-on collision at speed `v`: 2.87 (m*^2/(R* E*^2 v))^(1/5).
pub fn hertz_contact_time(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
    2.868 * (m_eff * m_eff / (r_eff * e_star * e_star * v)).powf(0.2)
}

/// Reports a long generation's progress: (steps done, steps in all).
pub type Progress<'a> = &'a dyn Fn(u64, u64);

/// The engine's parameters for a packing with time step `dt`: frictionless contacts, and a
/// wall of the elements' own material.
fn engine_params(params: &Params, dt: f64) -> Params {
    let mut engine = params.clone();
    engine.run.time_step_s = dt;
    engine.interaction.gamma_t = 0.0;
    engine.interaction.friction = 0.0;
    engine.plate.youngs_modulus_pa = params.elements.youngs_modulus_pa;
    engine.plate.poisson_ratio = params.elements.poisson_ratio;
    engine
}

/// Random velocities of RMS speed `speed` for the mobile particles, their mean removed.
fn launch_velocities(mobile: &[bool], speed: f64, seed: u64) -> Vec<DVec3> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let normal = Normal::new(0.0, speed / 3f64.sqrt()).expect("finite speed");
    let mut v: Vec<DVec3> = mobile
        .iter()
        .map(|&m| {
            let d = DVec3::new(
                normal.sample(&mut rng),
                normal.sample(&mut rng),
                normal.sample(&mut rng),
            );
            if m { d } else { DVec3::ZERO }
        })
        .collect();
    let n_mobile = mobile.iter().filter(|m| **m).count().max(1);
    let mean = v.iter().sum::<DVec3>() / n_mobile as f64;
    for (vi, &m) in v.iter_mut().zip(mobile) {
        if m {
            *vi -= mean;
        }
    }
    v
}

/// Packs the particles; fixed particles (`mobile[i] == false`) are held in place. `progress`
/// hears of every hundredth step.
pub fn pack(
    start: &[DVec3],
    radius: &[f64],
    mobile: &[bool],
    schedule: Schedule,
    params: &Params,
    seed: u64,
    progress: Progress,
) -> Result<Packed> {
    let p = &params.packing;
    let n = start.len();
    if n == 0 || radius.len() != n || mobile.len() != n {
        return Err(Error::InvalidInput(
            "packing needs particles with one radius and one mobility flag each".into(),
        ));
    }
    let el = &params.elements;
    let e_star = 0.75
        * ContactCoefficients::new(
            el.youngs_modulus_pa,
            el.poisson_ratio,
            el.youngs_modulus_pa,
            el.poisson_ratio,
            0.0,
            0.0,
            0.0,
        )
        .hertz;
    let r_min = radius.iter().copied().fold(f64::INFINITY, f64::min);
    let m_min = sphere_mass(r_min, el.density_kg_m3);
    let t_c = hertz_contact_time(0.5 * m_min, 0.5 * r_min, e_star, 2.0 * p.speed_m_s);
    let dt = t_c / p.steps_per_contact;

    let sample = Sample {
        position: start.to_vec(),
        radius: radius.to_vec(),
        phase: vec![Phase::Amorphous; n],
        grain: vec![-1; n],
        bonds: Vec::new(),
    };
    let mut sim = Simulation::new(&sample, &engine_params(params, dt), seed)?;
    let held: Vec<bool> = mobile.iter().map(|m| !m).collect();
    sim.hold(&held)?;
    let r_inf: Vec<f64> = radius.iter().map(|r| r * (1.0 + p.inflation)).collect();
    let start_scale = schedule.grow_start.min(1.0);
    let mut scale: Vec<f64> = mobile
        .iter()
        .map(|&m| if m { start_scale } else { 1.0 })
        .collect();
    let radii =
        |scale: &[f64]| -> Vec<f64> { r_inf.iter().zip(scale).map(|(r, g)| r * g).collect() };
    sim.set_radii(&radii(&scale))?;
    sim.confine(schedule.wall_start);
    sim.particles.v = launch_velocities(mobile, p.speed_m_s, seed);
    sim.refresh_forces();
    let kinetic = |sim: &Simulation| -> f64 {
        let q = &sim.particles;
        q.v.iter()
            .zip(&q.mass)
            .map(|(v, m)| m * v.length_squared())
            .sum::<f64>()
    };
    let k0 = kinetic(&sim).max(f64::MIN_POSITIVE);

    let total = p.compress_steps + p.settle_steps;
    let grow_rate = (1.0 - schedule.grow_start).max(0.0) / p.compress_steps as f64;
    // The wall follows the schedule, but holds while it presses into the packing by more than
    // `HOLD` of the inflation: a jammed packing is not crushed; the caller trims what lies
    // outside the sample radius.
    let hold = HOLD * p.inflation;
    let wall_rate = (schedule.wall_start - schedule.wall_end).max(0.0) / p.compress_steps as f64;
    let mut wall = schedule.wall_start;
    let mut pressed: Vec<f64> = Vec::new();
    let diverged = |sim: &Simulation, step: u64| -> Result<()> {
        if sim.particles.x.iter().all(|x| x.is_finite()) {
            return Ok(());
        }
        Err(Error::InvalidInput(format!(
            "the packing diverged by step {step} (dt = {dt:.3e} s); raise \
             packing.steps_per_contact or lower packing.speed_m_s"
        )))
    };
    sim.set_cooling(Some(p.compress_cooling_steps * dt));
    for step in 1..=total {
        if step == p.compress_steps + 1 {
            sim.set_cooling(Some(p.settle_cooling_steps * dt));
        }
        // Growth from the overlaps of the current positions, where particles still grow.
        if step <= p.compress_steps && grow_rate > 0.0 {
            let limit = GROW_HOLD * p.inflation;
            sim.deepest_overlaps(&mut pressed);
            for ((g, &o), &m) in scale.iter_mut().zip(&pressed).zip(mobile) {
                if m && o < limit {
                    *g = (*g + grow_rate).min(1.0);
                }
            }
            sim.set_radii(&radii(&scale))?;
        }
        if sim.ledger.plate_overlap < hold {
            wall = (wall - wall_rate).max(schedule.wall_end);
            sim.confine(wall);
        }
        sim.step(BondEnergy::Skip);
        if step.is_multiple_of(100) {
            progress(step, total);
            diverged(&sim, step)?;
        }
    }
    diverged(&sim, total)?;
    sim.deepest_overlaps(&mut pressed);
    let max_overlap = pressed.iter().copied().fold(0.0, f64::max);
    let q = &sim.particles;
    let max_wall_overlap =
        q.x.iter()
            .zip(&q.radius)
            .zip(mobile)
            .filter(|(_, m)| **m)
            .map(|((x, r), _)| (x.length() + r - wall) / r)
            .fold(0.0, f64::max);
    let n_mobile = mobile.iter().filter(|m| **m).count().max(1);
    Ok(Packed {
        wall,
        grown: scale
            .iter()
            .zip(mobile)
            .filter(|(_, m)| **m)
            .map(|(g, _)| *g)
            .fold(1.0, f64::min),
        full_size: scale
            .iter()
            .zip(mobile)
            // The growth adds a fixed increment; its sum reaches 1 only to rounding.
            .filter(|(g, m)| **m && **g >= 1.0 - 1e-9)
            .count() as f64
            / n_mobile as f64,
        residual_kinetic: kinetic(&sim) / k0,
        max_overlap,
        max_wall_overlap,
        dt,
        steps: total,
        rebuilds: sim.timers.rebuilds as usize,
        position: sim.particles.x,
    })
}
