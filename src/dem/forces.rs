//! Pair forces of the current state, re-evaluated on demand for diagnostics (stress, output).
//!
//! The step pipeline keeps only per-particle sums; these accessors evaluate the same laws
//! ([`crate::dem::laws::beam`], [`crate::dem::laws::hertz`], [`crate::dem::laws::plate`]) once more from the current positions,
//! orientations and velocities, so the step loop does no extra work unless a snapshot asks.
//! They return what the last step would have computed at this state (the bond and contact
//! forces depend only on it; damping uses the current, full-step velocities).

use glam::DVec3;
use rayon::prelude::*;

use crate::dem::laws::beam::beam_bond;
use crate::dem::laws::hertz::{Body, hertz_contact};
use crate::dem::laws::plate::Spring;
use crate::dem::simulation::Simulation;
use crate::specimen::BondLabel;

/// The force one intact bond exerts, as the beam law gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondForce {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Index of the bond in the sample.
    pub id: u32,
    /// Label.
    pub label: BondLabel,
    /// Force on j, N (the force on i is its negative); includes the transverse (bending) part.
    pub force_j: DVec3,
    /// Axial force N = E_b A eps, N: positive in tension (= -F_j . n).
    pub axial_force: f64,
    /// Unit chord direction n, from i to j.
    pub direction: DVec3,
    /// Chord length L, m.
    pub length: f64,
}

/// The force of one contact: between particles i and j, or between particle i and the plate
/// (or another rigid surface of the boundary).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// First particle.
    pub i: u32,
    /// Second particle; `None` for the plate.
    pub j: Option<u32>,
    /// Force on j (on i for the plate), N; for a pair, i feels its negative.
    pub force: DVec3,
    /// Branch vectors from each centre to the contact point, m (for the plate only the first).
    pub branch: [DVec3; 2],
}

impl Simulation {
    /// The current force of every intact bond, in slot order.
    pub fn bond_forces(&self) -> Vec<BondForce> {
        let (x, q, b) = (&self.particles.x, &self.particles.q, &self.bonds);
        (0..b.len())
            .into_par_iter()
            .filter(|&k| !b.broken[k])
            .map(|k| {
                let g = b.geometry(k, x, q);
                let r = beam_bond(&g, b.rest_length[k], &b.stiffness(k));
                let length = g.chord.length();
                let n = g.chord / length;
                BondForce {
                    i: b.i[k],
                    j: b.j[k],
                    id: b.id[k],
                    label: b.label[k],
                    force_j: r.force_j,
                    axial_force: b.axial[k] * r.strain,
                    direction: n,
                    length,
                }
            })
            .collect()
    }

    /// The current contact forces: Verlet candidates, bond slots whose pair interacts by contact
    /// (broken slots, or all with `interaction.bonded_contacts`) and the plate.
    pub fn contact_forces(&self) -> Vec<ContactForce> {
        let p = &self.particles;
        let (pair_coeff, plate_coeff) = self.contact_coefficients();
        let body = |a: usize| Body {
            x: p.x[a],
            v: p.v[a],
            w: p.w[a],
            r: p.radius[a],
        };
        let pair = |i: u32, j: u32| {
            let (a, c) = (body(i as usize), body(j as usize));
            hertz_contact(&a, &c, pair_coeff).map(|r| {
                let d = c.x - a.x;
                let dist = d.length();
                let n = d / dist;
                let xi = a.r + c.r - dist;
                ContactForce {
                    i,
                    j: Some(j),
                    force: r.force_j,
                    branch: [(a.r - 0.5 * xi) * n, -(c.r - 0.5 * xi) * n],
                }
            })
        };
        let b = &self.bonds;
        let bonded = self.params.interaction.bonded_contacts;
        let mut out: Vec<ContactForce> = (0..self.contacts.len())
            .into_par_iter()
            .filter_map(|k| pair(self.contacts.first[k], self.contacts.second[k]))
            .collect();
        out.extend(
            (0..b.len())
                .filter(|&k| bonded || b.broken[k])
                .filter_map(|k| pair(b.i[k], b.j[k])),
        );
        let boundary = self.boundary();
        for (side, surface) in std::iter::once(boundary.lower())
            .chain(boundary.upper())
            .enumerate()
        {
            out.extend((0..p.len()).filter_map(|a| {
                // The static-friction spring as the last step left it, evaluated, not advanced.
                let (factor, mut shear) = self.surface_spring(a, side);
                let spring = factor.map(|factor| Spring {
                    shear: &mut shear,
                    factor,
                    dt: 0.0,
                });
                surface
                    .contact(&body(a), plate_coeff, spring)
                    .map(|r| ContactForce {
                        i: a as u32,
                        j: None,
                        force: r.force_j,
                        branch: [surface.branch(p.x[a]), DVec3::ZERO],
                    })
            }));
        }
        out
    }
}
