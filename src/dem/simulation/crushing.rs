//! What a crushing test asks of the engine beyond an impact: a second, moving platen
//! ([`Boundary::Platens`]; the test itself is driven by [`crate::crush`]), and the state of
//! the static friction its slow loading needs.

use super::*;

impl Simulation {
    /// From now on the particles lie between the plate z = 0 and an upper platen that is at
    /// height `top` (m) now and moves at `velocity` (m/s along z, negative downwards). Its
    /// force is [`Ledger::platen_force`], and the work it does, [`Ledger::platen_work`], is
    /// taken from the total energy.
    pub fn press(&mut self, top: f64, velocity: f64) -> Result<()> {
        if !(top.is_finite() && velocity.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "a platen at height {top} m moving at {velocity} m/s: expected finite numbers"
            )));
        }
        self.boundary = Boundary::Platens { top, velocity };
        self.platen_start = (top, self.time);
        Ok(())
    }

    /// Height of the upper platen, m, if there is one.
    pub fn platen_height(&self) -> Option<f64> {
        match self.boundary {
            Boundary::Platens { top, .. } => Some(top),
            _ => None,
        }
    }

    /// Mindlin's 8 G* of the static friction at the plate and platens (`None` without it), and
    /// particle `a`'s spring state at the lower (`side` 0) or upper (1) surface.
    pub(crate) fn surface_spring(&self, a: usize, side: usize) -> (Option<f64>, DVec3) {
        let state = self.surface_shear.get(a).map_or(DVec3::ZERO, |s| s[side]);
        (self.shear_factor, state)
    }

    /// Puts the upper platen where it is at time `t` (from its start, so that its height
    /// carries no rounding from step to step).
    pub(super) fn move_platen(&mut self, t: f64) {
        if let Boundary::Platens { top, velocity } = &mut self.boundary {
            let (start, t0) = self.platen_start;
            *top = start + *velocity * (t - t0);
        }
    }
}
