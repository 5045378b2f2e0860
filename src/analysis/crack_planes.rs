//! Broken bonds classified by the crack plane they open. A broken bond opens a crack plane whose
//! normal n is the bond direction; its orientation against the impact axis z is the elevation
//! angle of n above the x-y plane, asin |n_z|:
//!
//! - meridional (the plane contains the impact direction, as the wedge-cutting meridional cracks
//!   of the paper): elevation below [`MERIDIONAL_MAX_ELEVATION_DEG`] = 30 degrees, |n_z| < 1/2;
//! - azimuthal (the plane is perpendicular to the impact axis, the paper's secondary cracks):
//!   elevation above [`AZIMUTHAL_MIN_ELEVATION_DEG`] = 60 degrees, |n_z| > sqrt(3)/2;
//! - oblique: in between.
//!
//! The bands are 30 degrees wide at each end. Note that "meridional" here tests the plane's
//! orientation only (it is parallel to z), not that it passes through the axis. For isotropic
//! bond directions the expected fractions are 1/2 meridional, 1 - sqrt(3)/2 = 0.134 azimuthal and
//! 0.366 oblique ([`ISOTROPIC_FRACTIONS`]), the baseline against which a preference shows.

use glam::DVec3;
use serde::Serialize;

use super::ensemble_stats::{MeanSe, SampleGroup};

/// Largest elevation of the normal above the x-y plane for a meridional plane, degrees.
pub const MERIDIONAL_MAX_ELEVATION_DEG: f64 = 30.0;

/// Smallest elevation of the normal above the x-y plane for an azimuthal plane, degrees.
pub const AZIMUTHAL_MIN_ELEVATION_DEG: f64 = 60.0;

/// Fractions (meridional, azimuthal, oblique) for isotropic bond directions.
pub const ISOTROPIC_FRACTIONS: [f64; 3] = [0.5, 0.133_974_596_215_561_36, 0.366_025_403_784_438_6];

/// Orientation class of a crack plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CrackPlane {
    /// Plane containing the impact direction (normal nearly perpendicular to z).
    Meridional,
    /// Plane perpendicular to the impact axis (normal nearly along z).
    Azimuthal,
    /// Neither.
    Oblique,
}

impl CrackPlane {
    /// The three classes in table order.
    pub const ALL: [CrackPlane; 3] = [
        CrackPlane::Meridional,
        CrackPlane::Azimuthal,
        CrackPlane::Oblique,
    ];

    /// Snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            CrackPlane::Meridional => "meridional",
            CrackPlane::Azimuthal => "azimuthal",
            CrackPlane::Oblique => "oblique",
        }
    }
}

/// The crack plane opened by a bond of direction `direction` (any length); `None` for a zero or
/// non-finite direction.
pub fn classify_crack_plane(direction: DVec3) -> Option<CrackPlane> {
    let n = direction.try_normalize()?;
    let elevation = n.z.abs().clamp(0.0, 1.0).asin().to_degrees();
    Some(if elevation < MERIDIONAL_MAX_ELEVATION_DEG {
        CrackPlane::Meridional
    } else if elevation > AZIMUTHAL_MIN_ELEVATION_DEG {
        CrackPlane::Azimuthal
    } else {
        CrackPlane::Oblique
    })
}

/// Crack-plane counts per realization at one energy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrackPlanePoint {
    /// Collision energy, J.
    pub energy_j: f64,
    /// Realizations.
    pub realizations: usize,
    /// Meridional breaks per realization.
    pub meridional: MeanSe,
    /// Azimuthal breaks per realization.
    pub azimuthal: MeanSe,
    /// Oblique breaks per realization.
    pub oblique: MeanSe,
    /// Breaks with no usable direction, all realizations together.
    pub unclassified: usize,
}

impl CrackPlanePoint {
    /// The statistic of one class.
    pub fn of(&self, class: CrackPlane) -> &MeanSe {
        match class {
            CrackPlane::Meridional => &self.meridional,
            CrackPlane::Azimuthal => &self.azimuthal,
            CrackPlane::Oblique => &self.oblique,
        }
    }
}

/// Crack-plane counts vs K for a sample.
pub fn crack_planes_vs_energy(group: &SampleGroup) -> Vec<CrackPlanePoint> {
    group
        .by_energy
        .iter()
        .map(|(k, runs)| {
            let mut per_run = Vec::with_capacity(runs.len());
            let mut unclassified = 0;
            for r in runs {
                let mut c = [0usize; 3];
                for b in &r.breaks {
                    match classify_crack_plane(b.direction) {
                        Some(CrackPlane::Meridional) => c[0] += 1,
                        Some(CrackPlane::Azimuthal) => c[1] += 1,
                        Some(CrackPlane::Oblique) => c[2] += 1,
                        None => unclassified += 1,
                    }
                }
                per_run.push(c);
            }
            let stat = |i: usize| MeanSe::of(per_run.iter().map(|c| c[i] as f64));
            CrackPlanePoint {
                energy_j: *k,
                realizations: runs.len(),
                meridional: stat(0),
                azimuthal: stat(1),
                oblique: stat(2),
                unclassified,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_made_directions() {
        let deg = |a: f64| a.to_radians();
        // A horizontal bond opens a vertical plane: meridional, whatever its azimuth.
        for d in [DVec3::X, DVec3::Y, DVec3::new(-1.0, 1.0, 0.0)] {
            assert_eq!(classify_crack_plane(d), Some(CrackPlane::Meridional));
        }
        // A bond along z opens a plane perpendicular to the axis, either sign and length.
        for d in [DVec3::Z, -DVec3::Z * 3.0] {
            assert_eq!(classify_crack_plane(d), Some(CrackPlane::Azimuthal));
        }
        // Elevations 29, 31, 59, 61 degrees straddle the band edges.
        let at = |e: f64| DVec3::new(deg(e).cos(), 0.0, -deg(e).sin());
        assert_eq!(classify_crack_plane(at(29.0)), Some(CrackPlane::Meridional));
        assert_eq!(classify_crack_plane(at(31.0)), Some(CrackPlane::Oblique));
        assert_eq!(classify_crack_plane(at(59.0)), Some(CrackPlane::Oblique));
        assert_eq!(classify_crack_plane(at(61.0)), Some(CrackPlane::Azimuthal));
        assert_eq!(
            classify_crack_plane(DVec3::new(1.0, 1.0, 1.0)),
            Some(CrackPlane::Oblique)
        );
        assert_eq!(classify_crack_plane(DVec3::ZERO), None);
        assert_eq!(classify_crack_plane(DVec3::new(f64::NAN, 0.0, 1.0)), None);
    }

    #[test]
    fn isotropic_directions_give_the_isotropic_fractions() {
        // Uniform |n_z| on [0, 1] is the isotropic law (Archimedes); a midpoint grid of n_z.
        let k = 100_000;
        let mut c = [0usize; 3];
        for i in 0..k {
            let z = (i as f64 + 0.5) / k as f64;
            let d = DVec3::new((1.0 - z * z).sqrt(), 0.0, z);
            let idx = CrackPlane::ALL
                .iter()
                .position(|&p| Some(p) == classify_crack_plane(d))
                .unwrap();
            c[idx] += 1;
        }
        for (n, f) in c.iter().zip(ISOTROPIC_FRACTIONS) {
            assert!((*n as f64 / k as f64 - f).abs() < 1e-4);
        }
    }
}
