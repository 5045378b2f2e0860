//! The observables of the state: energies, momenta and the plate's load ([`Thermo`]).

use super::*;

impl Simulation {
    /// Observables of the current state (deterministic sums), with the bond energy summed
    /// afresh over the intact bonds ([`Self::bond_energy`]).
    pub fn thermo(&self) -> Thermo {
        self.thermo_with(self.bond_energy())
    }

    /// [`Self::thermo`] right after a [`Self::step`] with [`BondEnergy::Sum`],
    /// without its pass over the bonds: the bond energy is the one the step's bond stage
    /// summed at these very positions (the same terms, added in another order). After a step
    /// that was not asked, the same as [`Self::thermo`]. Not valid once the particles have
    /// been changed outside a step.
    pub fn thermo_after_step(&self) -> Thermo {
        self.thermo_with(self.staged_energy.unwrap_or_else(|| self.bond_energy()))
    }

    pub(super) fn thermo_with(&self, bond_energy: f64) -> Thermo {
        let p = &self.particles;
        let parts: Vec<[f64; 8]> = (0..p.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut acc = [0.0; 8];
                for a in c * CHUNK..((c + 1) * CHUNK).min(p.len()) {
                    let (m, v, w) = (p.mass[a], p.v[a], p.w[a]);
                    let inertia = p.inertia(a);
                    acc[0] += 0.5 * m * v.length_squared();
                    acc[1] += 0.5 * inertia * w.length_squared();
                    let mom = m * v;
                    let ang = p.x[a].cross(mom) + inertia * w;
                    acc[2] += mom.x;
                    acc[3] += mom.y;
                    acc[4] += mom.z;
                    acc[5] += ang.x;
                    acc[6] += ang.y;
                    acc[7] += ang.z;
                }
                acc
            })
            .collect();
        let mut s = [0.0; 8];
        for part in parts {
            for (a, b) in s.iter_mut().zip(part) {
                *a += b;
            }
        }
        let l = &Ledger {
            bond_energy,
            ..self.ledger
        };
        Thermo {
            time: self.time,
            kinetic: s[0],
            rotational: s[1],
            ledger: *l,
            total: s[0]
                + s[1]
                + l.bond_energy
                + l.contact_energy
                + l.damping_loss
                + l.fracture_loss
                + l.cooling_loss
                - l.platen_work,
            broken_bonds: self.breaks.len(),
            momentum: DVec3::new(s[2], s[3], s[4]),
            angular_momentum: DVec3::new(s[5], s[6], s[7]),
        }
    }
}
