//! What holds the particles from outside: the impact's plate, or a packing's spherical
//! confinement.

use glam::DVec3;

use crate::dem::laws::hertz::{Body, ContactCoefficients, ContactResponse};
use crate::dem::laws::plate::plate_contact;
use crate::dem::laws::wall::{sphere_wall_contact, sphere_wall_overlap};

/// The rigid boundary of a simulation; its material is `[plate]`'s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// The plate z = 0, normal +z ([`crate::dem::laws::plate`]).
    Plate,
    /// The inside of a sphere of this radius (m) about the origin
    /// ([`crate::dem::laws::wall`]).
    Sphere(f64),
}

impl Boundary {
    /// The boundary's force and torque on a particle, if it touches.
    #[inline]
    pub fn contact(self, p: &Body, c: &ContactCoefficients) -> Option<ContactResponse> {
        match self {
            Self::Plate => plate_contact(p, c),
            Self::Sphere(wall) => sphere_wall_contact(p, wall, c),
        }
    }

    /// Overlap of a particle at `x` of radius `r` with the boundary, m (negative apart).
    #[inline]
    pub fn overlap(self, x: DVec3, r: f64) -> f64 {
        match self {
            Self::Plate => r - x.z,
            Self::Sphere(wall) => sphere_wall_overlap(x, r, wall),
        }
    }

    /// From a particle's centre `x` to the boundary's nearest point, m.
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
        }
    }
}
