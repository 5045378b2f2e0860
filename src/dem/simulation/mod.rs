//! The simulation: state, the time-step pipeline and the energy ledger.
//!
//! [`Simulation::step`] is the whole pipeline of one time step, stage by stage. Each stage is a
//! method that loops over particles, bonds or contact pairs in parallel (rayon) in fixed-size
//! chunks; pair forces go to per-pair buffers and are gathered per particle in a fixed order
//! (the bond stage sums its slots' shares itself, in slot order, into rows per chunk that the
//! gather adds in chunk order, or, for a sample numbered at random, a bond's first-end share
//! over chunks that own whole particles and its second-end share into a buffer; see
//! [`crate::dem::kernels::bond_stage`]), and every sum is formed chunk by chunk in index order, so results
//! are bit-identical for any thread count.

use std::time::Instant;

use glam::DVec3;
use rayon::iter::Either;
use rayon::prelude::*;

use crate::dem::kernels::bond_stage::{BondLayout, BondRows, BondStage, ChunkResult, Owned, Sums};
use crate::dem::kernels::contact_stage::{ContactStage, ContactSums};
use crate::dem::kernels::incidence::{EndForce, PairForce, PairGather, SecondEnds};
use crate::dem::kernels::integrator::{FirstHalf, half_kick};
use crate::dem::kernels::lanes::Row;
use crate::dem::laws::beam::{BeamStiffness, BreakMode, beam_bond};
use crate::dem::laws::hertz::{Body, ContactCoefficients};
use crate::dem::laws::plate::Spring;
use crate::dem::laws::stability::{
    CriticalStep, bond_frequency, contact_frequency, contact_overlap, damped_critical_step,
    damping_rate,
};
use crate::dem::laws::static_friction::mindlin_factor;
use crate::dem::laws::thresholds::{ThresholdLaw, draw_thresholds_by_class};
use crate::dem::state::{Bonds, Particles};
use crate::isa::Isa;
use crate::params::Params;
use crate::spatial::{Drift, VerletList};
use crate::specimen::{BondLabel, Sample};
use crate::{Error, Result};

mod boundary;
mod confinement;
mod crushing;
mod observe;
mod stages;
mod time_step;

pub use boundary::{Boundary, Surface};

#[cfg(test)]
pub(crate) mod tests;

/// Items per parallel work unit (also the granularity of the deterministic partial sums).
///
/// 512 rather than 2,048: with larger units a worker that finishes its share of a stage early
/// waits longer for the others; small samples on two threads run faster with it, large ones
/// the same (docs/performance.md, "Parallel work"). Trajectories do not depend on it: a
/// particle's bond slots all lie in one unit. Only the grouping of the energy diagnostics'
/// partial sums does.
const CHUNK: usize = 512;

/// Most [`CHUNK`]s one rayon task of a particle or contact stage takes. Rayon splits a stage
/// only as far as the thread count asks, and again where a part is stolen, so a part that is
/// never stolen runs as one task; the thread done first then waits on it. Tasks of at most 8
/// chunks (about 40 us) keep both threads busy through these stages (docs/performance.md,
/// "Parallel work"). Which thread runs a task changes no result.
const TASK_CHUNKS: usize = 8;

/// How many particles ahead the gather prefetches its bond and contact slots
/// ([`Incidence::prefetch`]): the fastest of the distances measured (docs/performance.md,
/// "Stage 5").
const PREFETCH_AHEAD: usize = 16;

/// Broken bond slots are compacted out at a neighbor rebuild once they exceed this fraction
/// (compaction moves every bond array; below it, the broken slots cost little).
const COMPACT_FRACTION: f64 = 0.02;

/// Particles with at most this many intact bonds are made free at a neighbor rebuild
/// ([`VerletList::build_with_clearance`]): single elements and small clusters, which are what
/// flies off fast after an impact and would otherwise force a rebuild every few tens of steps.
const LOOSE_BONDS: u8 = 3;

/// Whether a step's bond stage also sums the energy of the bonds intact after it, for
/// [`Simulation::thermo_after_step`] (that step's kernel issues 2.3% more instructions).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BondEnergy {
    /// Forces only.
    Skip,
    /// Forces and the bonds' stored energy.
    Sum,
}

/// What stage 3 (the bond slots) adds to the ledger.
struct BondTotals {
    /// Elastic energy released by the bonds broken this step, J.
    released: f64,
    /// Energy stored in the intact bonds, J, when the step asked for it.
    stored: Option<f64>,
    /// Energy stored in the bonded pairs' contacts, J.
    contact_energy: f64,
    /// Power dissipated by those contacts, W.
    dissipation: f64,
    /// Bonded pairs in contact.
    contacts: usize,
}

/// What stage 4 (the Verlet candidates) or the plate in stage 5 adds to the ledger.
#[derive(Debug, Clone, Copy, Default)]
struct ContactTotals {
    /// Stored energy, J.
    energy: f64,
    /// Dissipated power, W.
    dissipation: f64,
    /// Normal force on the plate, N (zero for particle contacts).
    force: f64,
    /// Contacts.
    contacts: usize,
    /// The deepest overlap with the plate over the particle's radius (zero for particle
    /// contacts).
    overlap: f64,
    /// Normal force on the upper platen of a crushing test, N.
    upper_force: f64,
    /// Power the upper platen puts in, W: its force on the particles dotted with its velocity.
    upper_power: f64,
}

impl ContactTotals {
    /// The sum of two parts (their order fixes the rounding).
    fn add(self, b: Self) -> Self {
        Self {
            energy: self.energy + b.energy,
            dissipation: self.dissipation + b.dissipation,
            force: self.force + b.force,
            contacts: self.contacts + b.contacts,
            overlap: self.overlap.max(b.overlap),
            upper_force: self.upper_force + b.upper_force,
            upper_power: self.upper_power + b.upper_power,
        }
    }
}

/// One broken bond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BreakEvent {
    /// Simulated time of the break, s.
    pub time: f64,
    /// Index of the bond in the sample.
    pub bond: u32,
    /// Bond midpoint at the break, m.
    pub midpoint: DVec3,
    /// Bond midpoint at t = 0, m: where the bond sat in the sample as it was set up
    /// ([`Simulation::initial_positions`]).
    pub initial_midpoint: DVec3,
    /// Unit chord direction (i to j) at the break.
    pub direction: DVec3,
    /// The bond's label.
    pub label: BondLabel,
    /// The dominant term of the breaking rule.
    pub mode: BreakMode,
}

/// Energies of the current state and losses so far, J; plate force, N.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ledger {
    /// Elastic energy stored in intact bonds (filled in by [`Simulation::thermo`]).
    pub bond_energy: f64,
    /// Elastic energy stored in particle-particle and particle-plate contacts.
    pub contact_energy: f64,
    /// Energy dissipated by contact damping and friction so far.
    pub damping_loss: f64,
    /// Elastic energy released by broken bonds so far.
    pub fracture_loss: f64,
    /// Kinetic energy removed by viscous cooling so far ([`Simulation::set_cooling`]; zero
    /// in an impact).
    pub cooling_loss: f64,
    /// Normal force on the plate (or the confining wall), N.
    pub plate_force: f64,
    /// Normal force on the upper platen of a crushing test, N (zero otherwise).
    pub platen_force: f64,
    /// Power the upper platen puts in at this step, W.
    pub platen_power: f64,
    /// Work the upper platen has done on the particles so far, J: the trapezoidal sum of its
    /// power over the steps (subtracted in the total).
    pub platen_work: f64,
    /// Particles touching the plate (or the confining wall).
    pub plate_contacts: usize,
    /// The deepest overlap with the plate (or the wall) over the particle's radius.
    pub plate_overlap: f64,
    /// Overlapping particle pairs.
    pub particle_contacts: usize,
}

/// Wall-clock seconds spent in each stage of the step pipeline (see [`Simulation::step`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Stage 1: half kick, drift, rotate, and the displacement summary for the staleness test.
    pub integrate: f64,
    /// Stage 2: the staleness decision and Verlet-list rebuilds.
    pub neighbors: f64,
    /// Stage 3: bond slots (beams, breaking, bonded pairs' contacts).
    pub bonds: f64,
    /// Stage 4: contacts of the Verlet candidates.
    pub contacts: f64,
    /// Stage 5: gather, plate, second half kick.
    pub gather: f64,
    /// Stage 6: break events.
    pub breaks: f64,
    /// Verlet-list rebuilds.
    pub rebuilds: u64,
}

/// A snapshot of the observables written to `thermo.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thermo {
    /// Simulated time, s.
    pub time: f64,
    /// Translational kinetic energy, J.
    pub kinetic: f64,
    /// Rotational kinetic energy, J.
    pub rotational: f64,
    /// The ledger at this time.
    pub ledger: Ledger,
    /// Kinetic + rotational + stored energies + losses, J: conserved.
    pub total: f64,
    /// Bonds broken so far.
    pub broken_bonds: usize,
    /// Total linear momentum, kg m/s.
    pub momentum: DVec3,
    /// Total angular momentum about the origin (orbital + spin), kg m^2/s.
    pub angular_momentum: DVec3,
}

/// The state of one simulation and everything its step pipeline needs.
pub struct Simulation {
    /// Parameters (validated).
    pub params: Params,
    /// Particle state.
    pub particles: Particles,
    /// Intact bonds.
    pub bonds: Bonds,
    /// Contact candidates.
    pub contacts: VerletList,
    /// Energies and losses.
    pub ledger: Ledger,
    /// Break events, in order.
    pub breaks: Vec<BreakEvent>,
    /// Particle positions at t = 0, m (the frame of the break events' initial midpoints).
    initial_positions: Vec<DVec3>,
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Time of the first plate contact, s.
    pub first_contact: Option<f64>,
    /// Number of bonds in the sample.
    pub n_bonds_initial: usize,
    /// Time spent per stage.
    pub timers: StageTimes,
    /// Each particle's second-end bond slots.
    bond_incidence: SecondEnds,
    /// In the buffer layout, each slot's share on its second particle (the first's is summed
    /// by the kernel); empty in the rows layout.
    bond_buffer: Vec<EndForce>,
    /// The bond stage's chunks, and where its second ends' shares go.
    bond_layout: BondLayout,
    /// In the rows layout, each chunk's sums over the particles of its span; empty in the
    /// buffer layout.
    bond_rows: Vec<Vec<Row>>,
    /// The buffer layout even where rows would pay (for comparing the two).
    buffer_only: bool,
    contact_buffer: Vec<PairForce>,
    particle_coeff: ContactCoefficients,
    plate_coeff: ContactCoefficients,
    skin: f64,
    new_breaks: Vec<(u32, BreakMode)>,
    /// The bond energy the last step's bond stage summed, if it was asked to
    /// ([`BondEnergy::Sum`]).
    staged_energy: Option<f64>,
    /// No particle may move faster than this, m/s ([`Self::bound_speed`]; infinite unless set).
    speed_bound: f64,
    /// Simulated time of the positions the Verlet list was built from, s.
    built_at: f64,
    /// Why the state has left what the dynamics allow, once it has ([`Self::fault`]).
    fault: Option<String>,
    /// The lane path of every kernel, chosen once here ([`Self::use_isa`]).
    isa: Isa,
    /// The plate, or a packing's spherical wall ([`Self::confine`]).
    boundary: Boundary,
    /// Velocity factor exp(-dt / tau) of viscous cooling after each step
    /// ([`Self::set_cooling`]); `None` in an impact.
    cooling: Option<f64>,
    /// Particles that never move, and whose pairs are no contacts ([`Self::hold`]); empty
    /// when none is held.
    held: Vec<bool>,
    /// Share of the skin kept for radius growth since the Verlet build, m (zero until radii
    /// change, [`Self::set_radii`]).
    growth_reserve: f64,
    /// Contact radii at the last Verlet build, once radii change.
    built_radius: Vec<f64>,
    /// The upper platen's height at the time it was set, m, and that time, s
    /// ([`Self::press`]).
    platen_start: (f64, f64),
    /// Mindlin's 8 G* between the elements and the plate, with `plate.static_friction`.
    shear_factor: Option<f64>,
    /// Per particle, the static-friction spring's state at the lower and the upper surface
    /// (empty without static friction).
    surface_shear: Vec<[DVec3; 2]>,
}

impl Simulation {
    /// Sets up a sample at rest with thresholds drawn from `seed`; checks the time step
    /// against the bond network's stability limit.
    pub fn new(sample: &Sample, params: &Params, seed: u64) -> Result<Self> {
        params.validate()?;
        if sample.is_empty() {
            return Err(Error::InvalidInput("the sample has no particles".into()));
        }
        let particles = Particles::from_sample(sample, params.elements.density_kg_m3);
        // Each bond label has its own material ([bonds.<label>] over [beams]).
        let materials = BondLabel::ALL.map(|l| params.bonds.resolve(&params.beams, l));
        let laws = materials.each_ref().map(ThresholdLaw::of);
        let class: Vec<usize> = sample.bonds.iter().map(|b| b.label as usize).collect();
        let thresholds = draw_thresholds_by_class(&laws, &class, seed)?;
        // Slots in ascending (i, j), as the bond kernel's first-end sums need; each keeps its
        // sample index and the threshold drawn for it.
        let mut order: Vec<usize> = (0..sample.bonds.len()).collect();
        order.sort_unstable_by_key(|&k| (sample.bonds[k].i, sample.bonds[k].j));
        let mut bonds = Bonds::default();
        for k in order {
            let (b, th) = (&sample.bonds[k], thresholds[k]);
            let chord = sample.position[b.j as usize] - sample.position[b.i as usize];
            let l0 = sample.rest_length(b);
            if !(l0 > 0.0 && chord.length() > 0.0) {
                return Err(Error::InvalidInput(format!(
                    "bond {k} ({}-{}) has zero length; particles of a bond must not coincide",
                    b.i, b.j
                )));
            }
            let beams = &materials[b.label as usize];
            // A bond that starts beyond its own strain threshold breaks at once, releasing
            // energy that no motion put in: the rest length does not belong to this bond.
            let strain = chord.length() / l0 - 1.0;
            if strain.is_nan() || strain.abs() >= beams.strain_threshold {
                return Err(Error::InvalidInput(format!(
                    "bond {k} ({}-{}) has rest length {l0:e} m but its particles are {:e} m \
                     apart: a strain of {strain:e} at rest, beyond its strain threshold {}; \
                     expected a rest length within that strain of the bond's length",
                    b.i,
                    b.j,
                    chord.length(),
                    beams.strain_threshold
                )));
            }
            let k_b = BeamStiffness::of(
                beams.beam_theory,
                beams.youngs_modulus_pa,
                beams.shear_modulus_pa,
                beams.diameter_m,
                l0,
                beams.shear_coefficient,
            );
            bonds.push(b.i, b.j, k as u32, chord, l0, k_b, th, b.label);
        }
        let el = &params.elements;
        let it = &params.interaction;
        let particle_coeff = ContactCoefficients::new(
            el.youngs_modulus_pa,
            el.poisson_ratio,
            el.youngs_modulus_pa,
            el.poisson_ratio,
            it.gamma_n,
            it.gamma_t,
            it.friction,
        );
        let plate_coeff = ContactCoefficients::new(
            el.youngs_modulus_pa,
            el.poisson_ratio,
            params.plate.youngs_modulus_pa,
            params.plate.poisson_ratio,
            it.gamma_n,
            it.gamma_t,
            it.friction,
        );
        let r_max = particles.radius.iter().copied().fold(0.0, f64::max);
        let initial_positions = particles.x.clone();
        let mut sim = Self {
            params: params.clone(),
            n_bonds_initial: bonds.len(),
            timers: StageTimes::default(),
            bond_buffer: Vec::new(),
            bond_layout: BondLayout::default(),
            bond_rows: Vec::new(),
            buffer_only: false,
            particles,
            bonds,
            contacts: VerletList::default(),
            ledger: Ledger::default(),
            breaks: Vec::new(),
            initial_positions,
            time: 0.0,
            steps: 0,
            first_contact: None,
            bond_incidence: SecondEnds::default(),
            contact_buffer: Vec::new(),
            particle_coeff,
            plate_coeff,
            skin: params.run.neighbor_skin * 2.0 * r_max,
            new_breaks: Vec::new(),
            staged_energy: None,
            speed_bound: f64::INFINITY,
            built_at: 0.0,
            fault: None,
            isa: Isa::detect(),
            boundary: Boundary::Plate,
            cooling: None,
            held: Vec::new(),
            growth_reserve: 0.0,
            built_radius: Vec::new(),
            platen_start: (0.0, 0.0),
            shear_factor: params.plate.static_friction.then(|| {
                mindlin_factor(
                    el.youngs_modulus_pa,
                    el.poisson_ratio,
                    params.plate.youngs_modulus_pa,
                    params.plate.poisson_ratio,
                )
            }),
            surface_shear: if params.plate.static_friction {
                vec![[DVec3::ZERO; 2]; sample.len()]
            } else {
                Vec::new()
            },
        };
        sim.check_time_step(0.0)?;
        sim.lay_out_bonds();
        sim.rebuild_neighbors();
        sim.prime();
        Ok(sim)
    }

    /// The lane path the kernels take (the widest the CPU has, unless [`Self::use_isa`]).
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Runs every kernel on `isa` from the next step on: the same bits on any path, so this
    /// only compares their speeds.
    pub fn use_isa(&mut self, isa: Isa) {
        self.isa = isa;
    }

    /// One time step (velocity Verlet, MODEL.md section 3):
    ///
    /// 1. [`Self::integrate_first_half`]: half kick with the current forces, drift, rotate;
    /// 2. [`Self::update_neighbors`]: rebuild the Verlet list once two particles may together
    ///    have used up the skin, or a free particle half its clearance (tested from stage 1's
    ///    summary of the displacements, [`Drift`]);
    /// 3. [`Self::compute_bonds`]: every bond slot: beam law of intact bonds, breaking those
    ///    that meet the elliptic rule (they exert no force from this step on), and the Hertz
    ///    contact of the slot's two particles; both ends' shares are summed into the chunk's
    ///    rows (or the first end's into its particle, the second end's into the bond buffer:
    ///    [`BondLayout`]);
    /// 4. [`Self::compute_contacts`]: Hertz law of every Verlet candidate (pairs without an
    ///    intact bond) into the contact buffer;
    /// 5. [`Self::gather_and_kick`]: per-particle sum of bonds (the rows of the chunks that
    ///    cover the particle, or its first-end sum plus its second-end slots), contacts and
    ///    plate, second half kick;
    /// 6. [`Self::record_breaks`]: break events (broken slots are compacted at a later rebuild);
    /// 7. [`Self::cool`]: viscous cooling, where a packing asks for it.
    pub fn step(&mut self, bond_energy: BondEnergy) {
        let dt = self.params.run.time_step_s;
        let mut clock = Instant::now();
        let mut lap = |slot: &mut f64| {
            let now = Instant::now();
            *slot += (now - clock).as_secs_f64();
            clock = now;
        };
        let mut t = self.timers;
        self.move_platen(self.time + dt);
        let drift = self.integrate_first_half();
        lap(&mut t.integrate);
        if self.update_neighbors(&drift) {
            t.rebuilds += 1;
        }
        lap(&mut t.neighbors);
        let bonded = self.compute_bonds(dt, bond_energy);
        lap(&mut t.bonds);
        let free = self.compute_contacts();
        lap(&mut t.contacts);
        let plate = self.gather_and_kick(true);
        lap(&mut t.gather);
        self.update_ledger(bonded, free, plate, dt);
        self.time += dt;
        self.steps += 1;
        if self.first_contact.is_none() && self.ledger.plate_contacts > 0 {
            self.first_contact = Some(self.time);
        }
        self.record_breaks();
        lap(&mut t.breaks);
        if let Some(decay) = self.cooling {
            self.cool(decay);
        }
        self.timers = t;
    }

    /// Forces at t = 0, before the first step (no kick, no work correction).
    fn prime(&mut self) {
        let bonded = self.compute_bonds(0.0, BondEnergy::Skip);
        let free = self.compute_contacts();
        let plate = self.gather_and_kick(false);
        self.update_ledger(bonded, free, plate, 0.0);
        self.record_breaks();
    }

    fn update_ledger(
        &mut self,
        bonded: BondTotals,
        free: ContactTotals,
        plate: ContactTotals,
        dt: f64,
    ) {
        self.ledger.fracture_loss += bonded.released;
        self.staged_energy = bonded.stored;
        self.ledger.contact_energy = bonded.contact_energy + free.energy + plate.energy;
        self.ledger.plate_force = plate.force;
        self.ledger.platen_force = plate.upper_force;
        self.ledger.platen_work += 0.5 * (self.ledger.platen_power + plate.upper_power) * dt;
        self.ledger.platen_power = plate.upper_power;
        self.ledger.plate_contacts = plate.contacts;
        self.ledger.plate_overlap = plate.overlap;
        self.ledger.particle_contacts = bonded.contacts + free.contacts;
        // Damping and friction dissipate over the step dt: a pair contact's power at the
        // half-step velocities, a surface's at the full-step ones (`gather_and_kick`). A pair's
        // booking is off by D . F dt^2 / (2 m) a step, which matters only where a contact
        // takes a large fraction of an element's speed in one step.
        self.ledger.damping_loss +=
            (bonded.dissipation + free.dissipation + plate.dissipation) * dt;
    }

    /// Particle-particle and particle-plate contact coefficients (for diagnostics that re-evaluate
    /// contact laws, [`crate::dem::forces`]).
    pub fn contact_coefficients(&self) -> (&ContactCoefficients, &ContactCoefficients) {
        (&self.particle_coeff, &self.plate_coeff)
    }

    /// The plate, or the spherical wall of a packing.
    pub fn boundary(&self) -> Boundary {
        self.boundary
    }

    /// Particle positions at t = 0, as the sample was given to [`Self::new`], m.
    pub fn initial_positions(&self) -> &[DVec3] {
        &self.initial_positions
    }

    /// Time of the last break, if any bond has broken.
    pub fn last_break(&self) -> Option<f64> {
        self.breaks.last().map(|e| e.time)
    }

    /// Number of bonds broken so far.
    pub fn broken_bonds(&self) -> usize {
        self.breaks.len()
    }

    /// Intact bonds as (i, j) particle pairs.
    pub fn intact_bonds(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        let b = &self.bonds;
        (0..b.len())
            .filter(|&k| !b.broken[k])
            .map(|k| (b.i[k], b.j[k]))
    }
}
