//! Times the bond kernel alone (stage 3 of the step) on a fixed, deformed state.
//!
//! `cargo run --release --example kernel_bench -- RADIUS_MM [REPS] [nocontact] [energy]`:
//! builds the hcp sphere, perturbs positions, velocities, spins and orientations (about half
//! the bonds compressed, so the bonded pairs' contacts are exercised as in an impact), and
//! evaluates every bond slot REPS times on one thread, in the chunks and layout the simulation
//! plans ([`BondLayout`]; the hcp sphere gets the rows layout). Prints the minimum and median
//! ns per bond: the minimum is the figure least disturbed by other load on the machine, so
//! compare builds by it. With `nocontact`, intact bonded pairs skip their contact
//! (`bonded_contacts = false`), which shows what the contact part of the kernel costs. With
//! `energy`, it times the kernel that also sums the intact bonds' energy (the one a step
//! before a thermo row runs, [`BondStage::sum_energy`]).

use std::time::Instant;

use glam::DQuat;
use glam::DVec3;
use shatter::dem::Simulation;
use shatter::dem::kernels::bond_stage::{BondLayout, BondStage, Owned, Sums};
use shatter::dem::kernels::incidence::EndForce;
use shatter::dem::kernels::lanes::Row;
use shatter::params::Params;
use shatter::sample::crystalline::hcp_sphere;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let r: f64 = args.get(1).map_or(8.6, |s| s.parse().unwrap());
    let reps: usize = args.get(2).map_or(40, |s| s.parse().unwrap());
    let mut params = Params::default();
    let flag = |f: &str| args.iter().skip(3).any(|a| a == f);
    if flag("nocontact") {
        params.interaction.bonded_contacts = false;
    }
    let s = hcp_sphere(r * 1e-3, params.elements.diameter_m, DQuat::IDENTITY).unwrap();
    let mut sim = Simulation::new(&s, &params, 1).unwrap();
    sim.particles.perturb(1e-6, 1e-3);
    let (contact, _) = sim.contact_coefficients();
    let stage = BondStage {
        sum_energy: flag("energy"),
        ..BondStage::new(
            &sim.particles,
            &sim.bonds,
            contact,
            &params,
            1e-8,
            sim.isa(),
        )
    };
    let n = sim.bonds.len();

    let np = sim.particles.len();
    let (mut force, mut torque) = (vec![DVec3::ZERO; np], vec![DVec3::ZERO; np]);
    let layout = BondLayout::plan(&sim.bonds.i, &sim.bonds.j, np);
    let mut out = vec![EndForce::default(); if layout.rows() { 0 } else { n }];
    let bounds = &layout.chunks;
    let mut rows: Vec<Vec<Row>> = layout
        .spans
        .iter()
        .map(|&(a, b)| vec![Row::default(); b - a])
        .collect();
    let mut times = Vec::with_capacity(reps);
    let mut broke = 0;
    let mut contacts = 0;
    for _ in 0..reps {
        let t = Instant::now();
        broke = 0;
        contacts = 0;
        for (c, w) in bounds.windows(2).enumerate() {
            let ((s0, p0), (s1, p1)) = (w[0], w[1]);
            let sums = if layout.rows() {
                Sums::Rows {
                    first: layout.spans[c].0,
                    rows: &mut rows[c],
                }
            } else {
                let owned = Owned {
                    first: p0,
                    force: &mut force[p0..p1],
                    torque: &mut torque[p0..p1],
                };
                Sums::Buffer {
                    out: &mut out[s0..s1],
                    owned,
                }
            };
            let res = stage.run_chunk(s0, s1 - s0, sums);
            broke += res.broke.len();
            contacts += res.contacts;
        }
        times.push(t.elapsed().as_secs_f64() * 1e9 / n as f64);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "radius {r} mm, {} particles, {n} bonds in {} chunks, {} layout ({contacts} in contact, \
         {broke} would break): \
         min {:.2} ns/bond, median {:.2} ns/bond over {reps} passes",
        sim.particles.len(),
        bounds.len() - 1,
        if layout.rows() { "rows" } else { "buffer" },
        times[0],
        times[reps / 2]
    );
}
