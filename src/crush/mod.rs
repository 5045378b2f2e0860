//! One crushing test: a sample compressed between two rigid platens (the single-particle
//! compression test of comminution research).
//!
//! The sample is turned about its centroid, centred on the z axis and laid on the plate z = 0
//! (its lowest surface touching, no overlap), at rest. An upper platen of the plate's material
//! starts a small gap above its highest surface and moves down at a constant speed V; the
//! plate stays fixed. The upper platen's displacement is its travel since it first touched the
//! sample. The run ends at the maximum displacement, or once the force on the upper platen has
//! fallen below a fraction of its peak past the peak: a breakage if bonds broke since a wave's
//! transit time before the peak, else the sample gave way whole (it tilted or slid out between
//! the platens), and its peak force is no breakage force.
//!
//! The platens have static friction ([`crate::dem::laws::static_friction`]) unless the settings
//! ask for the paper's viscous law, with which a sample standing on two point contacts tilts
//! over whole.
//!
//! The loading is quasi-static when the time to the peak is many times the time an elastic
//! wave takes to cross the sample, 2 R / sqrt(E_b / rho). With a failure at a strain eps_f of
//! the diameter, that ratio is eps_f sqrt(E_b / rho) / V: at the default V = 0.2 m/s and Table
//! I's 1,414 m/s it is 70 at eps_f = 1% (the summary gives the measured ratio).
//!
//! The work the upper platen does is booked in the energy ledger ([`crate::dem::Ledger::platen_work`]),
//! so the energy balance E_kin + E_stored + losses - W = 0 holds through the test; its error
//! is measured against the energy put in, E_0 + W, or the sample's kinetic energy at the platen
//! speed, M V^2 / 2, if that is larger: the first steps of a contact put in too little for a
//! ratio to mean anything (the trapezoid rule books a few tenths of the first step's F dz
//! amiss, which is rounding, not instability).

use glam::{DQuat, DVec3};

use crate::analysis::{Fragment, FragmentStats, find_fragments};
use crate::dem::kernels::workers::with_workers_awake;
use crate::dem::{Simulation, Thermo};
use crate::impact::{GUARD_EVERY, wave_transit_time};
use crate::params::Params;
use crate::specimen::Sample;
use crate::{Error, Result};

mod record;

pub use record::CrushSummary;

/// Default speed of the upper platen, m/s (quasi-static: see the module doc).
pub const DEFAULT_SPEED_M_S: f64 = 0.2;

/// Default maximum platen travel, as a fraction of the sample's diameter.
pub const DEFAULT_MAX_DISPLACEMENT: f64 = 0.1;

/// Default end of a test: the force has fallen below this fraction of its peak.
pub const DEFAULT_STOP_FORCE_FRACTION: f64 = 0.2;

/// Gap between the sample's highest surface and the upper platen at t = 0, in units of the
/// smallest radius.
const START_GAP: f64 = 1e-3;

/// How a crushing test loads its sample and when it stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrushSettings {
    /// Speed of the upper platen, m/s (> 0).
    pub speed_m_s: f64,
    /// Platen travel at which the test ends, m; `None`: [`DEFAULT_MAX_DISPLACEMENT`] of the
    /// sample's diameter.
    pub max_displacement_m: Option<f64>,
    /// The test ends once the force has fallen below this fraction of its peak, past the peak,
    /// in [0, 1) (0: never; the maximum displacement ends it).
    pub stop_force_fraction: f64,
    /// Static friction at the platens (`plate.static_friction`, set for the test): without it
    /// the paper's viscous friction lets the sample tilt or slide out whole.
    pub static_friction: bool,
}

impl Default for CrushSettings {
    fn default() -> Self {
        Self {
            speed_m_s: DEFAULT_SPEED_M_S,
            max_displacement_m: None,
            stop_force_fraction: DEFAULT_STOP_FORCE_FRACTION,
            static_friction: true,
        }
    }
}

impl CrushSettings {
    /// Refuses settings that no test can run with.
    pub fn validate(&self) -> Result<()> {
        let v = self.speed_m_s;
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::InvalidInput(format!(
                "platen speed {v} m/s is invalid: expected a finite number > 0 (--speed-m-s, or \
                 `speed_m_s` in a campaign)"
            )));
        }
        if let Some(d) = self.max_displacement_m
            && !(d.is_finite() && d > 0.0)
        {
            return Err(Error::InvalidInput(format!(
                "maximum displacement {d} m is invalid: expected a finite number > 0 \
                 (--max-displacement-mm, or `max_displacement_mm` in a campaign)"
            )));
        }
        let f = self.stop_force_fraction;
        if !(0.0..1.0).contains(&f) {
            return Err(Error::InvalidInput(format!(
                "stop force fraction {f} is invalid: expected a number in [0, 1) of the peak \
                 force (--stop-force-fraction, or `stop_force_fraction` in a campaign)"
            )));
        }
        Ok(())
    }

    /// The platen travel at which a test of a sample `height` high ends, m; an error if the
    /// maximum displacement asked for is not below the height.
    pub fn travel(&self, height: f64) -> Result<f64> {
        let d = self
            .max_displacement_m
            .unwrap_or(DEFAULT_MAX_DISPLACEMENT * height);
        if d >= height {
            return Err(Error::InvalidInput(format!(
                "maximum displacement {d:e} m is invalid: the sample is only {height:e} m high; \
                 expected less (--max-displacement-mm, or `max_displacement_mm` in a campaign)"
            )));
        }
        Ok(d)
    }
}

/// Why a crushing test ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrushEnd {
    /// The force fell below the stop fraction of its peak, with bonds broken since a wave's
    /// transit time before the peak.
    ForceDrop,
    /// The force fell below the stop fraction of its peak with no bond broken since then: the
    /// sample gave way whole.
    GaveWay,
    /// The upper platen travelled the maximum displacement.
    MaxDisplacement,
}

impl CrushEnd {
    /// Name used in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            CrushEnd::ForceDrop => "force_drop",
            CrushEnd::GaveWay => "gave_way",
            CrushEnd::MaxDisplacement => "max_displacement",
        }
    }
}

/// One observation of a test: the platens' travel and forces, with the energies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrushRow {
    /// The upper platen's travel since it first touched the sample, m (0 before).
    pub displacement: f64,
    /// Normal force on the upper platen, N.
    pub force_top: f64,
    /// Normal force on the plate below, N.
    pub force_bottom: f64,
    /// Energies, momenta and bonds broken.
    pub thermo: Thermo,
}

/// The peak of the force on the upper platen.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Peak {
    /// Its force, N.
    pub force: f64,
    /// The displacement there, m.
    pub displacement: f64,
    /// The work the platen had done by then, J.
    pub work: f64,
    /// Its time, s.
    pub time: f64,
}

/// The height of `sample` between the platens once turned by `orientation`, m.
pub fn height(sample: &Sample, orientation: DQuat) -> f64 {
    let mut s = sample.clone();
    s.rotate_about_centroid(orientation);
    let (lo, hi) = s.surface_z_range();
    hi - lo
}

/// A prepared crushing test: the sample between the platens, at rest.
pub struct Crush {
    /// The simulation.
    pub sim: Simulation,
    /// Sample mass M, kg.
    pub mass: f64,
    /// Diameter of the sample along the loading axis, m.
    pub height: f64,
    /// The loading and the stop rule (the maximum displacement resolved).
    pub settings: CrushSettings,
    /// Travel at which the test ends, m.
    pub max_displacement: f64,
    /// Time an elastic wave takes to cross the sample, s.
    pub transit_time: f64,
    /// Realization seed.
    pub seed: u64,
}

/// The result of a finished crushing test.
pub struct CrushOutcome {
    /// Why it ended.
    pub end: CrushEnd,
    /// The peak force.
    pub peak: Peak,
    /// Fragments, largest first.
    pub fragments: Vec<Fragment>,
    /// Their statistics.
    pub stats: FragmentStats,
    /// The last observation.
    pub last: CrushRow,
    /// Observables at t = 0.
    pub initial: Thermo,
}

impl Crush {
    /// Turns the sample, lays it on the plate at rest and sets the upper platen above it.
    pub fn prepare(
        sample: &Sample,
        params: &Params,
        settings: CrushSettings,
        orientation: DQuat,
        seed: u64,
    ) -> Result<Self> {
        params.validate()?;
        settings.validate()?;
        if sample.is_empty() {
            return Err(Error::InvalidInput("the sample has no particles".into()));
        }
        let mut s = sample.clone();
        s.rotate_about_centroid(orientation);
        let c = s.centroid();
        let shift = DVec3::new(-c.x, -c.y, -s.surface_z_range().0);
        for p in &mut s.position {
            *p += shift;
        }
        // The shift's rounding may leave the lowest surface a hair below the plate.
        let below = s.surface_z_range().0.min(0.0);
        for p in &mut s.position {
            p.z -= below;
        }
        let top = s.surface_z_range().1;
        let r_min = s.radius.iter().copied().fold(f64::INFINITY, f64::min);
        let max_displacement = settings.travel(top)?;
        let mut params = params.clone();
        params.plate.static_friction = settings.static_friction;
        let mut sim = Simulation::new(&s, &params, seed)?;
        // The platen strikes the sample at V; its contacts must stay within the Hertz law's
        // small overlaps at that speed, as an impact's do.
        sim.check_time_step(settings.speed_m_s)?;
        sim.press(top + START_GAP * r_min, -settings.speed_m_s)?;
        let mass = s.mass(params.elements.density_kg_m3);
        let transit_time = wave_transit_time(&s, &params);
        Ok(Self {
            sim,
            mass,
            height: top,
            settings,
            max_displacement,
            transit_time,
            seed,
        })
    }

    /// Runs the test to its end, calling `observe` at t = 0, every `every` steps and at the end.
    pub fn run(
        &mut self,
        every: u64,
        mut observe: impl FnMut(&Simulation, &CrushRow) -> Result<()>,
    ) -> Result<CrushOutcome> {
        let every = every.max(1);
        let speed = self.settings.speed_m_s;
        let stop = self.settings.stop_force_fraction;
        let m_min = self.sim.particles.lightest();
        let max_error = self.sim.params.run.max_energy_error;
        let initial = self.sim.thermo();
        let e0 = initial.total;
        let mut contact_height: Option<f64> = None;
        let mut peak = Peak::default();
        if self.sim.platen_height().is_none() {
            return Err(Error::InvalidInput(
                "a crushing test's simulation has no upper platen (Simulation::press)".into(),
            ));
        }
        let mut last = self.row(initial, contact_height);
        observe(&self.sim, &last)?;
        let end = with_workers_awake(|| -> Result<CrushEnd> {
            loop {
                let l = &self.sim.ledger;
                let top = self.sim.platen_height().unwrap_or(0.0);
                if contact_height.is_none() && l.platen_force > 0.0 {
                    contact_height = Some(top);
                }
                let travel = contact_height.map_or(0.0, |h| h - top);
                if l.platen_force > peak.force {
                    peak = Peak {
                        force: l.platen_force,
                        displacement: travel,
                        work: l.platen_work,
                        time: self.sim.time,
                    };
                }
                if travel >= self.max_displacement {
                    return Ok(CrushEnd::MaxDisplacement);
                }
                if stop > 0.0 && travel > peak.displacement && l.platen_force < stop * peak.force {
                    // A breakage if a bond broke since a transit time before the peak, the time a
                    // wave needs to carry a break inside the sample to the platen.
                    let since = peak.time - self.transit_time;
                    return Ok(if self.sim.last_break().is_some_and(|t| t > since) {
                        CrushEnd::ForceDrop
                    } else {
                        CrushEnd::GaveWay
                    });
                }
                // Each element's kinetic energy is at most the energy put in; the platen's own
                // speed is the floor while little has been.
                let e_in = (e0 + l.platen_work).max(0.0) * (1.0 + max_error);
                self.sim
                    .bound_speed((2.0 * e_in / m_min).sqrt() + 2.0 * speed);
                let (row, check) = self.sim.guarded_step(every, GUARD_EVERY)?;
                if row || check {
                    let th = self.checked(e0)?;
                    if row {
                        last = self.row(th, contact_height);
                        observe(&self.sim, &last)?;
                    }
                }
            }
        })?;
        if last.thermo.time != self.sim.time {
            last = self.row(self.checked(e0)?, contact_height);
            observe(&self.sim, &last)?;
        }
        let p = &self.sim.particles;
        let fragments = find_fragments(&p.mass, &p.x, &p.v, self.sim.intact_bonds());
        let stats = FragmentStats::from_fractions(fragments.iter().map(|f| f.mass_fraction));
        Ok(CrushOutcome {
            end,
            peak,
            fragments,
            stats,
            last,
            initial,
        })
    }

    /// The observation of the current state, with its `thermo`.
    fn row(&self, thermo: Thermo, contact_height: Option<f64>) -> CrushRow {
        let top = self.sim.platen_height().unwrap_or(0.0);
        CrushRow {
            displacement: contact_height.map_or(0.0, |h| h - top),
            force_top: thermo.ledger.platen_force,
            force_bottom: thermo.ledger.plate_force,
            thermo,
        }
    }

    /// The observables after a step, checked: finite, and the energy balance within
    /// `run.max_energy_error` of the energy put in (the initial energy and the platen's work).
    fn checked(&self, e0: f64) -> Result<Thermo> {
        let th = self.sim.thermo_after_step();
        if !th.total.is_finite() || !th.momentum.is_finite() {
            return Err(self.sim.diverged(
                "the total energy or momentum is not finite; lower run.time_step_s".into(),
            ));
        }
        let put_in = e0 + th.ledger.platen_work;
        let error = self.balance_error(th.total, e0, th.ledger.platen_work);
        let limit = self.sim.params.run.max_energy_error;
        if error.is_nan() || error > limit {
            return Err(self.sim.diverged(format!(
                "the energy balance is off by {error:.3e} of the {put_in:.4e} J put in, beyond \
                 run.max_energy_error = {limit}; the integration is unstable: lower \
                 run.time_step_s (now {:e} s), or the contact damping interaction.gamma_n and \
                 gamma_t",
                self.sim.params.run.time_step_s
            )));
        }
        Ok(th)
    }

    /// The record `summary.json` holds for this finished test.
    pub fn summary(
        &self,
        outcome: &CrushOutcome,
        sample: String,
        orientation_deg: String,
        wall_time_s: f64,
    ) -> CrushSummary {
        let sim = &self.sim;
        let last = &outcome.last.thermo;
        let work = last.ledger.platen_work;
        let speed = self.settings.speed_m_s;
        let loading = outcome.peak.displacement / speed;
        CrushSummary {
            test: "crush".to_string(),
            sample,
            n_particles: sim.particles.len(),
            n_bonds: sim.n_bonds_initial,
            mass_kg: self.mass,
            height_m: self.height,
            speed_m_s: speed,
            max_displacement_m: self.max_displacement,
            stop_force_fraction: self.settings.stop_force_fraction,
            orientation_deg,
            seed: self.seed,
            peak_force_n: outcome.peak.force,
            displacement_at_peak_m: outcome.peak.displacement,
            work_to_peak_j: outcome.peak.work,
            work_total_j: work,
            final_displacement_m: outcome.last.displacement,
            transit_time_s: self.transit_time,
            loading_to_transit_ratio: loading / self.transit_time,
            broken_bonds: sim.broken_bonds(),
            broken_fraction: sim.broken_bonds() as f64 / sim.n_bonds_initial.max(1) as f64,
            n_fragments: outcome.stats.count,
            largest_fragment_mass_fraction: outcome.stats.largest,
            m21: outcome.stats.m21,
            time_step_s: sim.params.run.time_step_s,
            steps: sim.steps,
            simulated_time_s: sim.time,
            first_contact_s: sim.first_contact,
            last_break_s: sim.last_break(),
            wall_time_s,
            stage_wall_s: sim.timers,
            end_reason: outcome.end.as_str().to_string(),
            energy_balance_error: self.balance_error(last.total, outcome.initial.total, work),
            damping_loss_j: last.ledger.damping_loss,
            fracture_loss_j: last.ledger.fracture_loss,
            version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

impl Crush {
    /// |E_total - E_0| over the energy put in, E_0 + W, or M V^2 / 2 if that is larger (see
    /// the module doc).
    fn balance_error(&self, total: f64, e0: f64, work: f64) -> f64 {
        let off = (total - e0).abs();
        let floor = 0.5 * self.mass * self.settings.speed_m_s.powi(2);
        if off == 0.0 {
            0.0
        } else {
            off / (e0 + work).abs().max(floor)
        }
    }
}
