//! What a packing asks of the engine beyond an impact: a spherical confining wall, viscous
//! cooling, held particles and radii that grow (MODEL.md section 5; the generators'
//! [`crate::sample`] packing drives them step by step).

use super::*;

/// Share of the Verlet skin kept for radius growth once radii change: the list is rebuilt
/// when a radius has grown by half of it since the build (two ends of a pair use it all).
const GROWTH_RESERVE: f64 = 0.5;

impl Simulation {
    /// From now on the particles are held by the inside of a sphere of radius `wall` (m)
    /// about the origin instead of the plate; the wall's material is `[plate]`'s. A packing
    /// moves it by calling this between steps.
    pub fn confine(&mut self, wall: f64) {
        self.boundary = Boundary::Sphere(wall);
    }

    /// Viscous cooling F = -m v / tau (and its angular counterpart) from the next step on,
    /// applied exactly as the factor exp(-dt / tau) on every velocity after the step; its
    /// loss is booked as [`Ledger::cooling_loss`]. `None` ends it.
    pub fn set_cooling(&mut self, tau: Option<f64>) {
        let dt = self.params.run.time_step_s;
        self.cooling = tau.map(|tau| (-dt / tau).exp());
    }

    /// Stage 7: multiplies every velocity by `decay` and books the kinetic energy removed.
    pub(super) fn cool(&mut self, decay: f64) {
        let p = &mut self.particles;
        let keep = 1.0 - decay * decay;
        let parts: Vec<f64> =
            p.v.par_chunks_mut(CHUNK)
                .zip(p.w.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, (v, w))| {
                    let mut lost = 0.0;
                    for (k, (v, w)) in v.iter_mut().zip(w.iter_mut()).enumerate() {
                        let a = c * CHUNK + k;
                        // A held particle has neither velocity nor inverse inertia.
                        let spin = if *w == DVec3::ZERO {
                            0.0
                        } else {
                            w.length_squared() / p.inv_inertia[a]
                        };
                        lost += 0.5 * keep * (p.mass[a] * v.length_squared() + spin);
                        *v *= decay;
                        *w *= decay;
                    }
                    lost
                })
                .collect();
        self.ledger.cooling_loss += parts.iter().sum::<f64>();
    }

    /// Holds the particles flagged in `held`: they never move (zero inverse mass and inertia,
    /// velocities zeroed), and a pair of two held particles is no contact candidate. Forces
    /// on them are still computed, so their neighbors feel them as immovable walls.
    pub fn hold(&mut self, held: &[bool]) -> Result<()> {
        let p = &mut self.particles;
        if held.len() != p.len() {
            return Err(Error::InvalidInput(format!(
                "{} hold flags for {} particles",
                held.len(),
                p.len()
            )));
        }
        for (a, &h) in held.iter().enumerate() {
            if h {
                p.inv_mass[a] = 0.0;
                p.inv_inertia[a] = 0.0;
                p.v[a] = DVec3::ZERO;
                p.w[a] = DVec3::ZERO;
            }
        }
        self.held = if held.iter().any(|&h| h) {
            held.to_vec()
        } else {
            Vec::new()
        };
        self.rebuild_neighbors();
        self.built_at = self.time;
        Ok(())
    }

    /// Sets every particle's contact radius (m), as a packing inflates or grows its
    /// particles; masses and the beams keep their values. The Verlet list stays complete: the
    /// first change rebuilds it; once radii grow after that, [`GROWTH_RESERVE`] of the skin
    /// is kept for growth from then on, and the list is rebuilt whenever a radius has grown
    /// by more than half of it since the build.
    pub fn set_radii(&mut self, radius: &[f64]) -> Result<()> {
        let p = &mut self.particles;
        if radius.len() != p.len() || radius.iter().any(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(Error::InvalidInput(format!(
                "set_radii needs {} positive finite radii, one per particle",
                p.len()
            )));
        }
        p.radius.copy_from_slice(radius);
        let rebuild = if self.built_radius.is_empty() {
            // Marks the radii as set: the rebuild below records them.
            self.built_radius = vec![0.0; radius.len()];
            true
        } else {
            let grown = radius
                .par_iter()
                .zip(&self.built_radius)
                .map(|(r, b)| r - b)
                .reduce(|| 0.0, f64::max);
            if grown > 0.0 && self.growth_reserve == 0.0 {
                // The list was built with the whole skin for motion.
                self.growth_reserve = GROWTH_RESERVE * self.skin;
                true
            } else {
                2.0 * grown > self.growth_reserve
            }
        };
        if rebuild {
            self.rebuild_neighbors();
            self.built_at = self.time;
            self.timers.rebuilds += 1;
        }
        Ok(())
    }

    /// Each particle's deepest overlap with a contact candidate, over r_i + r_j (zero where
    /// none overlaps), into `out` (one entry per particle). Bonded pairs are not candidates.
    pub fn deepest_overlaps(&self, out: &mut Vec<f64>) {
        let (x, r, list) = (&self.particles.x, &self.particles.radius, &self.contacts);
        out.resize(x.len(), 0.0);
        out.par_iter_mut().enumerate().for_each(|(k, o)| {
            *o = list
                .incidence
                .row(k)
                .iter()
                .map(|e| {
                    let pair = (e >> 1) as usize;
                    let (a, b) = (list.first[pair] as usize, list.second[pair] as usize);
                    let s = r[a] + r[b];
                    let d2 = (x[b] - x[a]).length_squared();
                    if d2 < s * s { (s - d2.sqrt()) / s } else { 0.0 }
                })
                .fold(0.0, f64::max);
        });
    }

    /// Recomputes the forces of the current state, as at set-up, after positions or
    /// velocities were changed outside a step.
    pub fn refresh_forces(&mut self) {
        self.prime();
    }
}

#[cfg(test)]
mod tests {
    use glam::DQuat;

    use super::*;
    use crate::sample::crystalline::hcp_sites;
    use crate::specimen::Phase;

    const R: f64 = 0.25e-3;

    /// A fixed xorshift stream of uniform numbers in [-0.5, 0.5).
    fn stream() -> impl FnMut() -> f64 {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// Unbonded elements of radius [`R`] at `position`, with velocities up to `speed` (m/s)
    /// per component.
    fn gas(position: Vec<DVec3>, speed: f64) -> (Sample, Vec<DVec3>) {
        let mut rnd = stream();
        let n = position.len();
        let v = (0..n)
            .map(|_| 2.0 * speed * DVec3::new(rnd(), rnd(), rnd()))
            .collect();
        let sample = Sample {
            position,
            radius: vec![R; n],
            phase: vec![Phase::Amorphous; n],
            grain: vec![-1; n],
            bonds: Vec::new(),
        };
        (sample, v)
    }

    /// `n` points at random in a sphere of radius `reach`, m.
    fn scattered(n: usize, reach: f64) -> Vec<DVec3> {
        let mut rnd = stream();
        let mut position = Vec::new();
        while position.len() < n {
            let x = 2.0 * reach * DVec3::new(rnd(), rnd(), rnd());
            if x.length() < reach {
                position.push(x);
            }
        }
        position
    }

    /// Overlapping pairs by brute force, leaving out pairs of two held particles.
    fn overlapping_pairs(sim: &Simulation, held: &[bool]) -> usize {
        let (x, r) = (&sim.particles.x, &sim.particles.radius);
        let mut count = 0;
        for a in 0..x.len() {
            for b in a + 1..x.len() {
                if !(held[a] && held[b]) && (x[b] - x[a]).length() < r[a] + r[b] {
                    count += 1;
                }
            }
        }
        count
    }

    #[test]
    fn a_cooled_gas_in_the_wall_books_every_joule() {
        // Elements an eighth of a diameter apart, at up to 3 m/s, inside a wall that the outer
        // ones nearly touch. With friction and damping on, the wall's and the pairs' losses
        // and the cooling's close the balance. The integrator's error is 1.3e-6 of the total
        // without cooling and 2e-8 with it (measured); cooling removes 0.98 of it, so a
        // cooling loss left out of the ledger fails by far more than the tolerance.
        let reach = 2.5e-3;
        let (sample, v) = gas(hcp_sites(2.25 * R, reach - R, DQuat::IDENTITY), 3.0);
        let params = Params::default();
        let mut sim = Simulation::new(&sample, &params, 1).unwrap();
        sim.confine(reach + 0.05 * R);
        sim.particles.v = v;
        sim.refresh_forces();
        let (dt, steps) = (params.run.time_step_s, 4000);
        sim.set_cooling(Some(0.5 * steps as f64 * dt));
        let start = sim.thermo();
        let (mut wall_contacts, mut pair_contacts) = (0, 0);
        for _ in 0..steps {
            sim.step(BondEnergy::Skip);
            wall_contacts += sim.ledger.plate_contacts;
            pair_contacts += sim.ledger.particle_contacts;
        }
        let end = sim.thermo();
        assert!(
            wall_contacts > 100 && pair_contacts > 100,
            "{wall_contacts} {pair_contacts}"
        );
        let cooled = sim.ledger.cooling_loss / start.total;
        // The kinetic energy decays as exp(-2 t / tau): 1 - exp(-4) of it by the end.
        assert!(cooled > 0.95 && cooled < 0.99, "cooling removed {cooled}");
        let error = (end.total - start.total).abs() / start.total;
        assert!(error < 1e-5, "energy balance off by {error:e}");
        assert!(
            sim.particles
                .x
                .iter()
                .all(|x| x.length() < reach + 0.05 * R)
        );
    }

    #[test]
    fn growing_radii_never_lose_a_contact() {
        // Radii grow from 0.3 to 1.1 r in 400 steps while the particles, made 1e12 times
        // heavier, barely move: every new contact comes from growth alone (1.2 skins per pair
        // in all, so the list goes stale several times without a rebuild for motion), and the
        // list must hold it. Every 4th particle is held; its pairs with other held ones are
        // no contacts.
        let (sample, v) = gas(scattered(400, 2.0e-3), 0.05);
        let mut params = Params::default();
        params.elements.density_kg_m3 *= 1e12;
        let mut sim = Simulation::new(&sample, &params, 1).unwrap();
        let held: Vec<bool> = (0..sample.len()).map(|k| k % 4 == 0).collect();
        sim.particles.v = v;
        sim.hold(&held).unwrap();
        sim.confine(2.5e-3);
        let start = sim.particles.x.clone();
        let mut checked = 0;
        for step in 0..=400 {
            let scale = 0.3 + 0.8 * step as f64 / 400.0;
            sim.set_radii(&vec![scale * R; sample.len()]).unwrap();
            sim.step(BondEnergy::Skip);
            if step % 8 == 0 {
                let want = overlapping_pairs(&sim, &held);
                assert_eq!(sim.ledger.particle_contacts, want, "step {step}");
                checked += want;
            }
        }
        assert!(checked > 1000, "too few contacts to test: {checked}");
        // Growth alone rebuilt the list: at least once per half reserve (a quarter skin) of
        // the 0.8 r grown, with the default skin of 0.8 r.
        assert!(sim.timers.rebuilds >= 4, "{} rebuilds", sim.timers.rebuilds);
        for (k, (x, x0)) in sim.particles.x.iter().zip(&start).enumerate() {
            if held[k] {
                assert_eq!(x, x0, "held particle {k} moved");
            }
        }
    }

    #[test]
    fn bad_hold_flags_and_radii_are_refused() {
        let (sample, _) = gas(scattered(10, 1e-3), 0.0);
        let mut sim = Simulation::new(&sample, &Params::default(), 1).unwrap();
        assert!(sim.hold(&[true; 3]).is_err());
        assert!(sim.set_radii(&[R; 9]).is_err());
        let mut bad = vec![R; 10];
        bad[4] = f64::NAN;
        assert!(sim.set_radii(&bad).is_err());
    }
}
