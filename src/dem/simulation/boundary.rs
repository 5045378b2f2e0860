//! What holds the particles from outside: the impact's plate, a crushing test's two platens, or
//! a packing's spherical confinement.

use glam::DVec3;

use crate::dem::laws::hertz::{Body, ContactCoefficients, ContactResponse};
use crate::dem::laws::plate::{Spring, plate_contact, platen_contact};
use crate::dem::laws::wall::{sphere_wall_contact, sphere_wall_overlap};

/// The rigid boundary of a simulation; its material is `[plate]`'s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// The plate z = 0, normal +z ([`crate::dem::laws::plate`]).
    Plate,
    /// The inside of a sphere of this radius (m) about the origin
    /// ([`crate::dem::laws::wall`]).
    Sphere(f64),
    /// The plate z = 0 below and an upper platen at z = `top` (m), facing down and moving at
    /// `velocity` (m/s, along z) ([`crate::dem::laws::plate::platen_contact`]).
    Platens {
        /// Height of the upper platen, m.
        top: f64,
        /// Its velocity along z, m/s.
        velocity: f64,
    },
}

/// One rigid surface of a [`Boundary`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Surface {
    /// The plate z = 0.
    Plate,
    /// The inside of a sphere of this radius about the origin, m.
    Sphere(f64),
    /// A platen at this height facing down, moving at this velocity along z (m, m/s).
    Platen(f64, f64),
}

impl Boundary {
    /// The surface below (the plate) or around (the sphere) the particles.
    #[inline]
    pub fn lower(self) -> Surface {
        match self {
            Self::Plate | Self::Platens { .. } => Surface::Plate,
            Self::Sphere(wall) => Surface::Sphere(wall),
        }
    }

    /// The moving upper platen of a crushing test.
    #[inline]
    pub fn upper(self) -> Option<Surface> {
        match self {
            Self::Platens { top, velocity } => Some(Surface::Platen(top, velocity)),
            _ => None,
        }
    }
}

impl Surface {
    /// The surface's force and torque on a particle, if it touches; a flat surface with a
    /// static-friction `spring` advances it (the sphere's law has none).
    #[inline]
    pub fn contact(
        self,
        p: &Body,
        c: &ContactCoefficients,
        spring: Option<Spring<'_>>,
    ) -> Option<ContactResponse> {
        match self {
            Self::Plate => plate_contact(p, c, spring),
            Self::Sphere(wall) => sphere_wall_contact(p, wall, c),
            Self::Platen(top, velocity) => platen_contact(p, top, velocity, c, spring),
        }
    }

    /// Overlap of a particle at `x` of radius `r` with the surface, m (negative apart).
    #[inline]
    pub fn overlap(self, x: DVec3, r: f64) -> f64 {
        match self {
            Self::Plate => r - x.z,
            Self::Sphere(wall) => sphere_wall_overlap(x, r, wall),
            Self::Platen(top, _) => r - (top - x.z),
        }
    }

    /// From a particle's centre `x` to the surface's nearest point, m.
    pub fn branch(self, x: DVec3) -> DVec3 {
        match self {
            Self::Plate => -x.z * DVec3::Z,
            Self::Sphere(wall) => {
                let d = x.length();
                if d > 0.0 {
                    (wall / d - 1.0) * x
                } else {
                    DVec3::ZERO
                }
            }
            Self::Platen(top, _) => (top - x.z) * DVec3::Z,
        }
    }

    /// Its velocity, m/s.
    pub fn velocity(self) -> DVec3 {
        match self {
            Self::Platen(_, v) => v * DVec3::Z,
            _ => DVec3::ZERO,
        }
    }
}
