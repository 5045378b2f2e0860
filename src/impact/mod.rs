//! One impact: a sample fired at the plate, run until fragmentation ends (MODEL.md section 3).
//!
//! The sample is turned about its centroid by the requested orientation, centred on the z axis
//! and placed a small gap above the plate z = 0; every particle gets velocity -v z_hat with
//! K = (1/2) M v^2, or, aimed at an angle a from the plate normal ([`Impact::aim`]),
//! v (sin a x_hat - cos a z_hat) with the same K. After the first plate contact the run ends once no bond has broken for
//! `run.quiet_time_s` (the 2008 paper's 50 us rule), or at `run.max_time_s`. With
//! `run.quiet_break_fraction` f > 0, a quiet time may hold up to f N_bonds breaks.

use glam::{DQuat, DVec3};

use crate::analysis::{Fragment, FragmentStats, find_fragments};
use crate::dem::kernels::workers::with_workers_awake;
use crate::dem::{Simulation, Thermo};
use crate::params::Params;
use crate::specimen::Sample;
use crate::{Error, Result};

mod record;

pub use record::Summary;

/// How fast the sample is fired.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImpactSpeed {
    /// Collision energy K = (1/2) M v^2, J.
    Energy(f64),
    /// Impact velocity v, m/s.
    Velocity(f64),
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// No bond broke for the quiet time after first contact (or no more than
    /// `run.quiet_break_fraction` of the bonds).
    Quiet,
    /// The maximum simulated time was reached.
    MaxTime,
}

impl EndReason {
    /// Name used in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            EndReason::Quiet => "quiet",
            EndReason::MaxTime => "max_time",
        }
    }
}

/// A prepared impact: the simulation at t = 0 and the collision's numbers.
pub struct Impact {
    /// The simulation, sample in flight towards the plate.
    pub sim: Simulation,
    /// Sample mass M, kg.
    pub mass: f64,
    /// Impact speed v, m/s (of the whole velocity).
    pub velocity: f64,
    /// Collision energy K, J.
    pub energy: f64,
    /// Angle between the velocity and the plate normal, degrees (0: head-on).
    pub angle_deg: f64,
    /// Realization seed.
    pub seed: u64,
}

/// The result of a finished impact.
pub struct ImpactOutcome {
    /// Why it ended.
    pub end_reason: EndReason,
    /// Fragments, largest first.
    pub fragments: Vec<Fragment>,
    /// Their statistics.
    pub stats: FragmentStats,
    /// Observables at the end.
    pub final_thermo: Thermo,
    /// Observables at t = 0.
    pub initial_thermo: Thermo,
}

/// Steps between two checks of the energy balance at most (more often where thermo rows are
/// taken more often): an unstable integration grows by orders of magnitude within a few
/// hundred steps, and a check costs one pass over the particles.
pub const GUARD_EVERY: u64 = 100;

/// Gap between the lowest particle surface and the plate at t = 0, in units of the smallest
/// radius: small, so little time is spent in flight.
const START_GAP: f64 = 1e-3;

impl Impact {
    /// Turns, places and launches `sample`; checks the time step against bonds and contacts.
    pub fn prepare(
        sample: &Sample,
        params: &Params,
        speed: ImpactSpeed,
        orientation: DQuat,
        seed: u64,
    ) -> Result<Self> {
        params.validate()?;
        let mut s = sample.clone();
        s.rotate_about_centroid(orientation);
        let c = s.centroid();
        let (bottom, _) = s.surface_z_range();
        let r_min = s.radius.iter().copied().fold(f64::INFINITY, f64::min);
        let shift = DVec3::new(-c.x, -c.y, START_GAP * r_min - bottom);
        for p in &mut s.position {
            *p += shift;
        }
        let mass = s.mass(params.elements.density_kg_m3);
        let (velocity, energy) = match speed {
            ImpactSpeed::Energy(k) => {
                if !(k.is_finite() && k > 0.0) {
                    return Err(Error::InvalidInput(format!(
                        "collision energy {k} J is invalid: expected a finite number > 0"
                    )));
                }
                ((2.0 * k / mass).sqrt(), k)
            }
            ImpactSpeed::Velocity(v) => {
                if !(v.is_finite() && v > 0.0) {
                    return Err(Error::InvalidInput(format!(
                        "impact velocity {v} m/s is invalid: expected a finite number > 0 \
                         (the speed towards the plate)"
                    )));
                }
                (v, 0.5 * mass * v * v)
            }
        };
        let gap = START_GAP * r_min;
        if velocity * params.run.max_time_s < gap {
            return Err(Error::InvalidInput(format!(
                "impact speed {velocity:e} m/s is too slow: the sample would not cross its {gap:e} m \
                 gap to the plate within run.max_time_s = {} s; expected at least {:e} m/s",
                params.run.max_time_s,
                gap / params.run.max_time_s
            )));
        }
        let mut sim = Simulation::new(&s, params, seed)?;
        sim.particles.v.fill(-velocity * DVec3::Z);
        sim.check_time_step(velocity)?;
        check_quiet_time(&s, params)?;
        let e0 = sim.thermo().total;
        if !(e0.is_finite() && e0 > 0.0) {
            return Err(Error::InvalidInput(format!(
                "the sample's energy at t = 0 is {e0:e} J: expected a finite number > 0; check \
                 the sample's positions and radii"
            )));
        }
        // With the energy conserved, no element is faster than sqrt(2 E / m); the balance may
        // drift by run.max_energy_error before the run fails.
        let m_min = sim.particles.lightest();
        let e_max = e0 * (1.0 + params.run.max_energy_error);
        sim.bound_speed((2.0 * e_max / m_min).sqrt());
        Ok(Self {
            sim,
            mass,
            velocity,
            energy,
            angle_deg: 0.0,
            seed,
        })
    }

    /// Fires the sample at `angle_deg` degrees from the plate normal, tilted towards +x: every
    /// particle's velocity becomes v (sin a, 0, -cos a), with the speed and energy unchanged.
    /// The angle must lie in [0, 90), and the normal speed must still cross the start gap
    /// within `run.max_time_s`.
    pub fn aim(&mut self, angle_deg: f64) -> Result<()> {
        if !(angle_deg.is_finite() && (0.0..90.0).contains(&angle_deg)) {
            return Err(Error::InvalidInput(format!(
                "impact angle {angle_deg} degrees is invalid: expected a number in [0, 90) \
                 degrees from the plate normal (0 = head-on)"
            )));
        }
        let a = angle_deg.to_radians();
        let normal = self.velocity * a.cos();
        let p = &self.sim.params;
        let gap = START_GAP
            * self
                .sim
                .particles
                .radius
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
        if normal * p.run.max_time_s < gap {
            return Err(Error::InvalidInput(format!(
                "at {angle_deg} degrees the speed towards the plate is {normal:e} m/s: the sample \
                 would not cross its {gap:e} m gap within run.max_time_s = {} s; lower the angle",
                p.run.max_time_s
            )));
        }
        // Head-on keeps the velocity prepare gave, to the sign of its zeros.
        if angle_deg > 0.0 {
            let v = self.velocity * DVec3::new(a.sin(), 0.0, -a.cos());
            self.sim.particles.v.fill(v);
        }
        self.angle_deg = angle_deg;
        Ok(())
    }

    /// Runs to the end, calling `observe` at t = 0, every `thermo_every` steps and at the end.
    pub fn run(
        &mut self,
        thermo_every: u64,
        mut observe: impl FnMut(&Simulation, &Thermo) -> Result<()>,
    ) -> Result<ImpactOutcome> {
        let thermo_every = thermo_every.max(1);
        let quiet = self.sim.params.run.quiet_time_s;
        let allowed = (self.sim.params.run.quiet_break_fraction * self.sim.n_bonds_initial as f64)
            .floor() as usize;
        // Breaks before this index are older than the quiet window.
        let mut window = 0;
        let max_time = self.sim.params.run.max_time_s;
        let dt = self.sim.params.run.time_step_s;
        let initial = self.sim.thermo();
        observe(&self.sim, &initial)?;
        let mut last = initial;
        // The other workers poll for work between the stages instead of falling asleep.
        let end_reason = with_workers_awake(|| -> Result<EndReason> {
            Ok(loop {
                if let Some(t0) = self.sim.first_contact {
                    // Quiet: at least `quiet` since first contact, and at most `allowed` breaks
                    // less than `quiet` ago (none, by default: then this is "no break for
                    // `quiet`", t - max(first contact, last break) >= quiet).
                    let breaks = &self.sim.breaks;
                    let now = self.sim.time;
                    while window < breaks.len() && now - breaks[window].time >= quiet - 0.5 * dt {
                        window += 1;
                    }
                    if now - t0 >= quiet - 0.5 * dt && breaks.len() - window <= allowed {
                        break EndReason::Quiet;
                    }
                }
                if self.sim.time >= max_time - 0.5 * dt {
                    break EndReason::MaxTime;
                }
                let (row, check) = self.sim.guarded_step(thermo_every, GUARD_EVERY)?;
                if row || check {
                    let th = self.thermo_checked(initial.total)?;
                    if row {
                        observe(&self.sim, &th)?;
                        last = th;
                    }
                }
            })
        })?;
        // The last row is written once, whether or not the final step is a thermo step.
        let final_thermo = if last.time == self.sim.time {
            last
        } else {
            let th = self.thermo_checked(initial.total)?;
            observe(&self.sim, &th)?;
            th
        };
        let p = &self.sim.particles;
        let fragments = find_fragments(&p.mass, &p.x, &p.v, self.sim.intact_bonds());
        let stats = FragmentStats::from_fractions(fragments.iter().map(|f| f.mass_fraction));
        Ok(ImpactOutcome {
            end_reason,
            fragments,
            stats,
            final_thermo,
            initial_thermo: initial,
        })
    }

    /// The record `summary.json` holds for this finished impact; `shatter impact` and the
    /// campaign runner both build it here. `sample` says where the sample came from,
    /// `orientation_deg` is the "rx,ry,rz" text the orientation was parsed from, and
    /// `wall_time_s` the wall-clock time of [`Impact::run`].
    pub fn summary(
        &self,
        outcome: &ImpactOutcome,
        sample: String,
        orientation_deg: String,
        wall_time_s: f64,
    ) -> Summary {
        let sim = &self.sim;
        let e0 = outcome.initial_thermo.total;
        Summary {
            sample,
            n_particles: sim.particles.len(),
            n_bonds: sim.n_bonds_initial,
            mass_kg: self.mass,
            energy_j: self.energy,
            velocity_m_s: self.velocity,
            angle_deg: self.angle_deg,
            orientation_deg,
            seed: self.seed,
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
            end_reason: outcome.end_reason.as_str().to_string(),
            energy_balance_error: (outcome.final_thermo.total - e0).abs() / e0,
            damping_loss_j: outcome.final_thermo.ledger.damping_loss,
            fracture_loss_j: outcome.final_thermo.ledger.fracture_loss,
            version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// The observables after a step ([`Simulation::thermo_after_step`]), checked: finite,
    /// and the total energy within `run.max_energy_error` of `e0`, the energy at t = 0.
    fn thermo_checked(&self, e0: f64) -> Result<Thermo> {
        let th = self.sim.thermo_after_step();
        if !th.total.is_finite() || !th.momentum.is_finite() {
            return Err(self.sim.diverged(
                "the total energy or momentum is not finite; lower run.time_step_s".into(),
            ));
        }
        let limit = self.sim.params.run.max_energy_error;
        let error = (th.total - e0).abs() / e0;
        if error.is_nan() || error > limit {
            return Err(self.sim.diverged(format!(
                "the energy balance is off by {error:.3e} of the initial {e0:.4e} J, beyond \
                 run.max_energy_error = {limit}; the integration is unstable: lower \
                 run.time_step_s (now {:e} s), or the contact damping interaction.gamma_n and \
                 gamma_t",
                self.sim.params.run.time_step_s
            )));
        }
        Ok(th)
    }
}

/// Refuses a quiet time shorter than an elastic wave takes to cross the sample, 2 R / c with
/// c = sqrt(E_b / rho) (the fastest beam material's bar speed): a run would end as quiet before
/// a crack could have run across it.
fn check_quiet_time(s: &Sample, params: &Params) -> Result<()> {
    let transit = wave_transit_time(s, params);
    let quiet = params.run.quiet_time_s;
    if quiet < transit {
        return Err(Error::param(
            "run.quiet_time_s",
            quiet,
            &format!(
                "at least the {transit:.3e} s an elastic wave takes to cross this sample \
                 (2 R / sqrt(E_b / rho)); a shorter quiet time ends a run before a crack can \
                 cross it"
            ),
        ));
    }
    Ok(())
}

/// The time an elastic wave takes to cross the sample, 2 R / c, with R its reach from the
/// centroid and c = sqrt(E_b / rho) the fastest beam material's bar speed, s.
pub fn wave_transit_time(s: &Sample, params: &Params) -> f64 {
    let c = s.centroid();
    let reach = s
        .position
        .iter()
        .zip(&s.radius)
        .map(|(p, r)| (*p - c).length() + r)
        .fold(0.0, f64::max);
    let e_b = crate::specimen::BondLabel::ALL
        .iter()
        .map(|&l| params.bonds.resolve(&params.beams, l).youngs_modulus_pa)
        .fold(0.0, f64::max);
    2.0 * reach / (e_b / params.elements.density_kg_m3).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::orientation::parse_orientation;
    use crate::specimen::{BondLabel, Phase, SampleBond};

    fn rod() -> Sample {
        Sample {
            position: vec![
                DVec3::new(1.0e-3, 2.0e-3, 5.0e-3),
                DVec3::new(1.5e-3, 2.0e-3, 5.0e-3),
            ],
            radius: vec![0.25e-3; 2],
            phase: vec![Phase::Crystalline; 2],
            grain: vec![0; 2],
            bonds: vec![SampleBond {
                i: 0,
                j: 1,
                label: BondLabel::Crystalline,
                rest_length: None,
            }],
        }
    }

    #[test]
    fn aim_tilts_the_velocity_and_keeps_the_energy() {
        let speed = ImpactSpeed::Velocity(2.0);
        let q = DQuat::IDENTITY;
        let mut imp = Impact::prepare(&rod(), &Params::default(), speed, q, 1).unwrap();
        let k0 = imp.sim.thermo().kinetic;
        imp.aim(30.0).unwrap();
        for v in &imp.sim.particles.v {
            assert!((*v - DVec3::new(1.0, 0.0, -3f64.sqrt())).length() < 1e-15);
        }
        assert!((imp.sim.thermo().kinetic - k0).abs() < 1e-14 * k0);
        assert_eq!(
            (imp.angle_deg, imp.velocity, imp.energy),
            (30.0, 2.0, imp.energy)
        );
        for bad in [90.0, 120.0, -1.0, f64::NAN] {
            let err = imp.aim(bad).unwrap_err().to_string();
            assert!(err.contains("impact angle"), "{err}");
        }
        // A grazing angle whose normal speed cannot cross the start gap in time.
        let mut p = Params::default();
        p.run.max_time_s = 1e-7;
        let mut slow = Impact::prepare(&rod(), &p, ImpactSpeed::Velocity(10.0), q, 1).unwrap();
        let err = slow.aim(89.999).unwrap_err().to_string();
        assert!(err.contains("lower the angle"), "{err}");
    }

    #[test]
    fn prepare_turns_centres_and_launches() {
        let q = parse_orientation("0,90,0").unwrap();
        let imp =
            Impact::prepare(&rod(), &Params::default(), ImpactSpeed::Energy(1e-3), q, 1).unwrap();
        let x = &imp.sim.particles.x;
        // Turned 90 degrees about y, the rod along x now stands along z, centred on the z axis,
        // its lowest surface 1e-3 radius above the plate.
        let chord = x[1] - x[0];
        assert!(
            (chord - DVec3::new(0.0, 0.0, -0.5e-3)).length() < 1e-15,
            "{chord}"
        );
        let c = 0.5 * (x[0] + x[1]);
        assert!(c.x.abs() < 1e-15 && c.y.abs() < 1e-15);
        let bottom = x[0].z.min(x[1].z) - 0.25e-3;
        assert!((bottom - 0.25e-6).abs() < 1e-15, "{bottom}");
        // K = M v^2 / 2, all particles moving down.
        let v = (2.0 * 1e-3 / imp.mass).sqrt();
        assert!((imp.velocity - v).abs() < 1e-12 * v);
        assert!(imp.sim.particles.v.iter().all(|u| *u == -v * DVec3::Z));
    }

    #[test]
    fn run_ends_quiet_after_contact_without_breaks() {
        // A slow unbreakable rod bounces: no break, so the run ends quiet_time after contact.
        let mut p = Params::default();
        p.run.quiet_time_s = 5e-6;
        p.beams.strain_threshold = 10.0;
        p.beams.bending_threshold_deg = 90.0;
        let mut imp =
            Impact::prepare(&rod(), &p, ImpactSpeed::Velocity(1.0), DQuat::IDENTITY, 1).unwrap();
        let out = imp.run(100, |_, _| Ok(())).unwrap();
        assert_eq!(out.end_reason, EndReason::Quiet);
        let t0 = imp.sim.first_contact.unwrap();
        assert!(
            (imp.sim.time - t0 - 5e-6).abs() < 1e-12,
            "{} {}",
            imp.sim.time,
            t0
        );
        assert_eq!(out.fragments.len(), 1);
    }

    #[test]
    fn quiet_break_fraction_ends_at_the_first_step_the_trickle_allows() {
        // A small ball shattered at 150 m/s: the default rule waits for a window with no break;
        // with a fraction the run ends at the first step whose window holds at most f N breaks,
        // on the same trajectory (so its breaks are the first ones of the default run).
        let s = crate::sample::crystalline::hcp_sphere(1.5e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
        let mut p = Params::default();
        p.run.quiet_time_s = 10e-6;
        let go = |p: &Params| {
            let mut imp =
                Impact::prepare(&s, p, ImpactSpeed::Velocity(150.0), DQuat::IDENTITY, 3).unwrap();
            let out = imp.run(1000, |_, _| Ok(())).unwrap();
            assert_eq!(out.end_reason, EndReason::Quiet);
            let times: Vec<f64> = imp.sim.breaks.iter().map(|b| b.time).collect();
            (
                imp.sim.time,
                imp.sim.first_contact.unwrap(),
                times,
                imp.sim.n_bonds_initial,
            )
        };
        let (end0, _, all, n) = go(&p);
        p.run.quiet_break_fraction = 0.05;
        let allowed = (0.05 * n as f64).floor() as usize;
        let (end, t0, some, _) = go(&p);
        let dt = p.run.time_step_s;
        let q = p.run.quiet_time_s - 0.5 * dt;
        assert_eq!(some[..], all[..some.len()]);
        // The default run: nothing broke in its last quiet time.
        assert!(end0 - all.last().copied().unwrap_or(0.0) >= q);
        // Breaks within the quiet time before t, and whether the rule holds at t.
        let recent = |t: f64| some.iter().filter(|&&b| t - b < q).count();
        let holds = |t: f64| t - t0 >= q && recent(t) <= allowed;
        assert!(
            holds(end),
            "{} breaks in the window, {allowed} allowed",
            recent(end)
        );
        assert!(!holds(end - dt), "the rule held a step earlier");
        assert!(
            recent(end) > 0 && end < end0,
            "the fraction must end this run early: {end} vs {end0}, {} recent",
            recent(end)
        );
    }

    /// A 1.5 mm hcp ball launched at 50 m/s with Table I.
    fn launched_ball() -> Impact {
        let s = crate::sample::crystalline::hcp_sphere(1.5e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
        let speed = ImpactSpeed::Velocity(50.0);
        Impact::prepare(&s, &Params::default(), speed, DQuat::IDENTITY, 1).unwrap()
    }

    #[test]
    fn a_diverging_run_fails_with_the_cause_named() {
        // Six times the critical step, set past the check: the run must fail, not finish.
        let mut imp = launched_ball();
        imp.sim.params.run.time_step_s = 2e-7;
        let err = imp
            .run(1000, |_, _| Ok(()))
            .err()
            .expect("diverges")
            .to_string();
        assert!(
            err.contains("diverged") && err.contains("run.time_step_s"),
            "{err}"
        );
        assert!(
            imp.sim.steps <= 2 * GUARD_EVERY,
            "caught at step {}",
            imp.sim.steps
        );
    }

    #[test]
    fn a_particle_faster_than_the_energy_allows_stops_the_run_before_the_grid_bins_it() {
        // A speed no energy of the run can give: the first step's displacement exceeds what
        // the bound allows, and the run fails there (binning it would not end).
        let mut imp = launched_ball();
        imp.sim.particles.v[7] = DVec3::new(1e12, 0.0, 0.0);
        let err = imp
            .run(100, |_, _| Ok(()))
            .err()
            .expect("diverges")
            .to_string();
        assert!(err.contains("moved farther"), "{err}");
        assert_eq!(imp.sim.steps, 1);
    }

    #[test]
    fn the_quiet_time_must_cover_a_wave_crossing() {
        let s = crate::sample::crystalline::hcp_sphere(3e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
        let mut p = Params::default();
        // 2 R / sqrt(E_b / rho) = 2 (3 mm + a radius or less) / 1414 m/s: 4.2 to 4.6 us.
        p.run.quiet_time_s = 4.0e-6;
        let speed = ImpactSpeed::Velocity(10.0);
        let err = Impact::prepare(&s, &p, speed, DQuat::IDENTITY, 1)
            .err()
            .expect("a quiet time shorter than a wave crossing")
            .to_string();
        assert!(err.contains("run.quiet_time_s"), "{err}");
        p.run.quiet_time_s = 4.7e-6;
        assert!(Impact::prepare(&s, &p, speed, DQuat::IDENTITY, 1).is_ok());
    }
}
