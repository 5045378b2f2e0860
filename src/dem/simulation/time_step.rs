//! The time step's checks: the critical step of bonds, contacts and damping, the impact
//! speed's limit, and the speed bound behind the divergence guard.

use super::*;

impl Simulation {
    /// The estimated critical time step, for bonds and for contacts at relative speed `speed`,
    /// each lowered by the contacts' viscous damping ([`crate::dem::laws::stability`]).
    pub fn critical_step(&self, speed: f64) -> Option<CriticalStep> {
        let p = &self.particles;
        let lambda = self.damping_rate();
        // Each element against the plate and against an element like itself: the contact
        // frequency grows as m^-0.4 r^0.2, so the stiffest contact is any element's.
        let fastest = |c: &ContactCoefficients, share: f64| {
            p.mass
                .iter()
                .zip(&p.radius)
                .filter_map(|(&m, &r)| contact_frequency(c, share * m, share * r, speed))
                .reduce(f64::max)
        };
        let candidates = [
            (bond_frequency(p, &self.bonds), "beam bonds"),
            (
                fastest(&self.plate_coeff, 1.0),
                "Hertz contact with the plate",
            ),
            (
                fastest(&self.particle_coeff, 0.5),
                "Hertz contact between particles",
            ),
            (Some(0.0), "contact damping"),
        ];
        let mut best: Option<CriticalStep> = None;
        for (omega, what) in candidates {
            let Some(omega) = omega else { continue };
            let dt = damped_critical_step(omega, lambda);
            if dt.is_finite() && best.as_ref().is_none_or(|b| dt < b.dt) {
                let undamped = 2.0 / omega;
                best = Some(CriticalStep {
                    dt,
                    // Damping that halves a mode's step is what limits it.
                    limited_by: if dt < 0.5 * undamped {
                        "contact damping"
                    } else {
                        what
                    },
                    undamped,
                });
            }
        }
        best
    }

    /// Refuses a time step above `run.stability_fraction` of the critical one, and an impact
    /// speed at which an element would overlap the plate or another element by more than its
    /// radius (the Hertz law is a law of small overlaps).
    pub fn check_time_step(&self, speed: f64) -> Result<()> {
        let p = &self.particles;
        if speed > 0.0 {
            // The overlap at which each element, against the plate or an element like itself,
            // has absorbed its kinetic energy, against its radius; the worst of them.
            let (ratio, r) =
                p.mass
                    .iter()
                    .zip(&p.radius)
                    .map(|(&m, &r)| {
                        let xi = contact_overlap(&self.plate_coeff, m, r, speed).max(
                            contact_overlap(&self.particle_coeff, 0.5 * m, 0.5 * r, speed),
                        );
                        (xi / r, r)
                    })
                    .fold(
                        (0.0f64, 0.0),
                        |a, b| if b.0 > a.0 || b.0.is_nan() { b } else { a },
                    );
            if ratio.is_nan() || ratio >= 1.0 {
                // The overlap grows as v^(4/5): the speed at which it reaches one radius.
                let limit = speed * ratio.recip().powf(1.25);
                return Err(Error::InvalidInput(format!(
                    "impact speed {speed:e} m/s is beyond the contact law: an element of radius \
                     {r:e} m would overlap the plate or another element by {:e} m, more than its \
                     radius (the Hertz law holds for small overlaps); expected a speed below \
                     {limit:.0} m/s for these elements (--velocity-m-s, or --energy-j)",
                    ratio * r
                )));
            }
        }
        let dt = self.params.run.time_step_s;
        let safety = self.params.run.stability_fraction;
        if let Some(c) = self.critical_step(speed)
            && dt > safety * c.dt
        {
            let it = &self.params.interaction;
            let remedy = if c.limited_by == "contact damping" {
                format!(
                    "lower run.time_step_s, or the contact damping interaction.gamma_n = {} and \
                     interaction.gamma_t = {} kg/s, which alone allow at most {:e} s",
                    it.gamma_n,
                    it.gamma_t,
                    safety * damped_critical_step(0.0, self.damping_rate()),
                )
            } else {
                "lower run.time_step_s".to_string()
            };
            return Err(Error::UnstableTimeStep {
                dt,
                critical: c.dt,
                safety,
                allowed: safety * c.dt,
                limited_by: c.limited_by.to_string(),
                remedy,
            });
        }
        Ok(())
    }

    /// Sets the speed no particle can exceed, m/s: with the energy E conserved, no particle of
    /// mass m is faster than sqrt(2 E / m). From then on a step that moves a particle farther
    /// than this speed allows is a [`Self::fault`] (and is not binned into the neighbor grid).
    pub fn bound_speed(&mut self, speed: f64) {
        self.speed_bound = speed;
    }

    /// One step of a run that observes its state every `every` steps and checks it every
    /// `guard` steps: the step sums the bond energy when either is due, and a fault it finds
    /// is the run's divergence. Returns (observe, check) for the step taken.
    pub fn guarded_step(&mut self, every: u64, guard: u64) -> Result<(bool, bool)> {
        let next = self.steps + 1;
        let (row, check) = (next.is_multiple_of(every), next.is_multiple_of(guard));
        self.step(if row || check {
            BondEnergy::Sum
        } else {
            BondEnergy::Skip
        });
        if let Some(what) = self.fault() {
            return Err(self.diverged(format!(
                "{what}; the integration is unstable: lower run.time_step_s, or the contact \
                 damping interaction.gamma_n and gamma_t"
            )));
        }
        Ok((row, check))
    }

    /// The error of a run that has diverged at this step, for the reason `what`.
    pub fn diverged(&self, what: String) -> Error {
        Error::Diverged {
            step: self.steps,
            time: self.time,
            what,
        }
    }

    /// Why the state has diverged, once a step has found it so (`None` while it is sound).
    pub fn fault(&self) -> Option<&str> {
        self.fault.as_deref()
    }

    /// The bound on the contacts' damping rate ([`damping_rate`]) of this sample, 1/s.
    pub(super) fn damping_rate(&self) -> f64 {
        let m_min = self.particles.lightest();
        damping_rate(&self.particle_coeff, &self.plate_coeff, m_min)
    }
}
