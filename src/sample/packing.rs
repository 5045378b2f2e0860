//! Random packing of spheres in a spherical confinement with viscous cooling (paper Section II:
//! "a spherical, slowly shrinking confinement is used to obtain a randomly packed spherical
//! system"; MODEL.md section 5).
//!
//! The engine's own laws move the particles: Hertz contacts ([`crate::dem::laws::hertz`], normal
//! force with normal damping, no friction, so the packing is isotropic and dense) and velocity
//! Verlet for translation (rotation plays no part without friction). The confinement is a
//! concave spherical wall of radius R_w(t) treated with the plate law
//! ([`crate::dem::laws::plate::plate_contact`]) along the local inward normal. Viscous cooling adds
//! F = -m v / tau to every mobile particle.
//!
//! Schedule over `compress_steps`: the wall radius moves at a constant rate from `wall_start`
//! towards `wall_end` (holding while the packing pushes back harder than a gas, see [`HOLD`]),
//! and the radius of each mobile particle from `grow_start` r towards r at a constant rate
//! while its own deepest overlap is small ([`GROW_HOLD`]): growth compresses the interstitial
//! pockets of a multiphase sample, which a shrinking wall cannot reach while the crystallites
//! are held, and a pocket that jams does not stop the others. Then `settle_steps` at the final
//! size with faster cooling.
//!
//! Radii are inflated by `packing.inflation` during packing; once the caller sets them back
//! the packing's overlaps vanish where they are smaller (the amorphous generator checks that
//! they all are; the multiphase one removes the particles that still overlap), and the sample
//! starts stress-free.
//!
//! Time step: dt = t_c / `steps_per_contact`, with the Hertz contact duration
//! t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5) of the smallest pair at v = 2 `speed_m_s`.
//! All forces are summed per particle in a fixed order (pair buffer + incidence gather), so the
//! packing is identical for any thread count.

use glam::DVec3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use super::sphere_mass;
use crate::dem::kernels::incidence::{PairForce, PairGather};
use crate::dem::laws::hertz::{Body, ContactCoefficients, hertz_contact};
use crate::dem::laws::plate::plate_contact;
use crate::isa::Isa;
use crate::params::Params;
use crate::spatial::VerletList;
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
    let coeff = ContactCoefficients::new(
        el.youngs_modulus_pa,
        el.poisson_ratio,
        el.youngs_modulus_pa,
        el.poisson_ratio,
        params.interaction.gamma_n,
        0.0,
        0.0,
    );
    let r_inf: Vec<f64> = radius.iter().map(|r| r * (1.0 + p.inflation)).collect();
    let inv_mass: Vec<f64> = radius
        .iter()
        .zip(mobile)
        .map(|(&r, &m)| {
            if m {
                1.0 / sphere_mass(r, el.density_kg_m3)
            } else {
                0.0
            }
        })
        .collect();
    let r_min = radius.iter().copied().fold(f64::INFINITY, f64::min);
    let r_max = r_inf.iter().copied().fold(0.0, f64::max);
    let m_min = sphere_mass(r_min, el.density_kg_m3);
    let t_c = hertz_contact_time(
        0.5 * m_min,
        0.5 * r_min,
        0.75 * coeff.hertz,
        2.0 * p.speed_m_s,
    );
    let dt = t_c / p.steps_per_contact;

    let mut x = start.to_vec();
    let mut v = vec![DVec3::ZERO; n];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let normal = Normal::new(0.0, p.speed_m_s / 3f64.sqrt()).expect("finite speed");
    let n_mobile = mobile.iter().filter(|m| **m).count().max(1);
    let mut mean = DVec3::ZERO;
    for (vi, &m) in v.iter_mut().zip(mobile) {
        let d = DVec3::new(
            normal.sample(&mut rng),
            normal.sample(&mut rng),
            normal.sample(&mut rng),
        );
        if m {
            *vi = d;
            mean += d;
        }
    }
    mean /= n_mobile as f64;
    for (vi, &m) in v.iter_mut().zip(mobile) {
        if m {
            *vi -= mean;
        }
    }
    let kinetic = |v: &[DVec3]| -> f64 {
        v.iter()
            .zip(&inv_mass)
            .filter(|(_, im)| **im > 0.0)
            .map(|(v, im)| v.length_squared() / im)
            .sum::<f64>()
    };
    let k0 = kinetic(&v).max(f64::MIN_POSITIVE);

    let skin = 0.3 * 2.0 * r_max;
    // The list is built with radii grown ahead of the schedule, and rebuilt before the growth
    // catches up or a particle has moved too far: every overlapping pair is always in it.
    let growth_lead = 0.25 * skin / (2.0 * r_max);
    let total = p.compress_steps + p.settle_steps;
    let grow_rate = (1.0 - schedule.grow_start).max(0.0) / p.compress_steps as f64;
    let radii =
        |scale: &[f64]| -> Vec<f64> { r_inf.iter().zip(scale).map(|(r, g)| r * g).collect() };

    let isa = Isa::detect();
    let mut list = VerletList::default();
    let mut built_scale = vec![f64::NEG_INFINITY; n];
    let mut rebuilds = 0;
    let mut buffer: Vec<PairForce> = Vec::new();
    let mut force = vec![DVec3::ZERO; n];
    let mut step: u64 = 0;
    let start_scale = schedule.grow_start.min(1.0);
    let mut scale: Vec<f64> = mobile
        .iter()
        .map(|&m| if m { start_scale } else { 1.0 })
        .collect();
    let mut r_now = radii(&scale);
    let mut overlap: Vec<f64> = Vec::new();
    let mut pressed = vec![0.0; n];
    let compute = |x: &[DVec3],
                   v: &[DVec3],
                   r_now: &[f64],
                   wall: f64,
                   list: &VerletList,
                   buffer: &mut Vec<PairForce>,
                   overlap: &mut Vec<f64>,
                   force: &mut [DVec3],
                   pressed: &mut [f64],
                   growing: bool| {
        buffer.resize(list.len(), PairForce::default());
        overlap.resize(list.len(), 0.0);
        buffer
            .par_iter_mut()
            .zip(overlap.par_iter_mut())
            .zip(list.first.par_iter().zip(&list.second))
            .for_each(|((slot, overlap), (&a, &b))| {
                let (a, b) = (a as usize, b as usize);
                let body = |k: usize| Body {
                    x: x[k],
                    v: v[k],
                    w: DVec3::ZERO,
                    r: r_now[k],
                };
                *slot = match hertz_contact(&body(a), &body(b), &coeff) {
                    Some(c) => PairForce {
                        force_j: c.force_j,
                        torque: [DVec3::ZERO; 2],
                    },
                    None => PairForce::default(),
                };
                if growing {
                    let s = r_now[a] + r_now[b];
                    *overlap = (s - (x[b] - x[a]).length()) / s;
                }
            });
        let overlap = &overlap[..];
        force
            .par_iter_mut()
            .zip(pressed.par_iter_mut())
            .enumerate()
            .map(|(k, (f, pressed))| {
                *f = list.incidence.gather(k, buffer).0;
                if growing {
                    *pressed = list
                        .incidence
                        .row(k)
                        .iter()
                        .map(|e| overlap[(e >> 1) as usize])
                        .fold(0.0, f64::max);
                }
                let d = x[k].length();
                if inv_mass[k] > 0.0 && d > 0.0 && d + r_now[k] > wall {
                    let out = x[k] / d;
                    let body = Body {
                        x: DVec3::new(0.0, 0.0, wall - d),
                        v: DVec3::new(0.0, 0.0, -v[k].dot(out)),
                        w: DVec3::ZERO,
                        r: r_now[k],
                    };
                    if let Some(c) = plate_contact(&body, &coeff) {
                        *f -= c.force_j.z * out;
                    }
                    return (d + r_now[k] - wall) / r_now[k];
                }
                0.0
            })
            .reduce(|| 0.0, f64::max)
    };
    let rebuild = |x: &[DVec3], scale: &[f64], list: &mut VerletList, built: &mut Vec<f64>| {
        *built = scale.iter().map(|g| (g + growth_lead).min(1.0)).collect();
        let r_list = radii(built);
        *list = VerletList::build(x, &r_list, skin, |i, j| !mobile[i] && !mobile[j], isa);
    };
    rebuild(&x, &scale, &mut list, &mut built_scale);
    rebuilds += 1;
    // The wall follows the schedule, but holds while it presses into the packing by more than
    // `HOLD` of the inflation: a jammed packing is not crushed; the caller trims what lies
    // outside the sample radius.
    let hold = HOLD * p.inflation;
    let wall_rate = (schedule.wall_start - schedule.wall_end).max(0.0) / p.compress_steps as f64;
    let mut wall = schedule.wall_start;
    let mut wall_overlap = compute(
        &x,
        &v,
        &r_now,
        wall,
        &list,
        &mut buffer,
        &mut overlap,
        &mut force,
        &mut pressed,
        grow_rate > 0.0,
    );
    let half = 0.5 * dt;
    while step < total {
        let tau = if step < p.compress_steps {
            p.compress_cooling_steps
        } else {
            p.settle_cooling_steps
        } * dt;
        let decay = (-dt / tau).exp();
        x.par_iter_mut()
            .zip(v.par_iter_mut())
            .zip(force.par_iter().zip(&inv_mass))
            .for_each(|((x, v), (f, &im))| {
                if im > 0.0 {
                    *v += (half * im) * *f;
                    *x += dt * *v;
                }
            });
        step += 1;
        if step.is_multiple_of(100) {
            progress(step, total);
        }
        let growing = step <= p.compress_steps && grow_rate > 0.0;
        if growing {
            let limit = GROW_HOLD * p.inflation;
            scale
                .par_iter_mut()
                .zip(&pressed)
                .zip(mobile)
                .for_each(|((g, &o), &m)| {
                    if m && o < limit {
                        *g = (*g + grow_rate).min(1.0);
                    }
                });
        }
        // Only growth changes the radii; without it the list answers to the motion alone.
        if (growing && scale.iter().zip(&built_scale).any(|(g, b)| g > b)) || list.is_stale(&x) {
            rebuild(&x, &scale, &mut list, &mut built_scale);
            rebuilds += 1;
        }
        if growing {
            r_now = radii(&scale);
        }
        if wall_overlap < hold {
            wall = (wall - wall_rate).max(schedule.wall_end);
        }
        wall_overlap = compute(
            &x,
            &v,
            &r_now,
            wall,
            &list,
            &mut buffer,
            &mut overlap,
            &mut force,
            &mut pressed,
            grow_rate > 0.0 && step < p.compress_steps,
        );
        v.par_iter_mut()
            .zip(force.par_iter().zip(&inv_mass))
            .for_each(|(v, (f, &im))| {
                if im > 0.0 {
                    *v += (half * im) * *f;
                    *v *= decay;
                }
            });
        if x.iter().any(|p| !p.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "the packing diverged at step {step} (dt = {dt:.3e} s); raise \
                 packing.steps_per_contact or lower packing.speed_m_s"
            )));
        }
    }
    let max_overlap = list
        .first
        .par_iter()
        .zip(&list.second)
        .map(|(&a, &b)| {
            let (a, b) = (a as usize, b as usize);
            let s = r_now[a] + r_now[b];
            (s - (x[b] - x[a]).length()) / s
        })
        .reduce(|| 0.0, f64::max)
        .max(0.0);
    let max_wall_overlap = x
        .iter()
        .zip(&r_now)
        .zip(mobile)
        .filter(|(_, m)| **m)
        .map(|((p, r), _)| (p.length() + r - wall) / r)
        .fold(0.0, f64::max);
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
        residual_kinetic: kinetic(&v) / k0,
        position: x,
        max_overlap,
        max_wall_overlap,
        dt,
        steps: total,
        rebuilds,
    })
}
