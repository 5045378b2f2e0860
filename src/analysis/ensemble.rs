//! The per-run data an ensemble analysis reads: what a campaign stores for each finished run.
//!
//! Positions and directions are in the impact frame: the impact axis is z (the sample moves
//! towards -z onto the plate z = 0) and passes through x = y = 0, the sample's centroid at
//! launch. A break's initial position is its bond's midpoint at t = 0, in the sample at rest as
//! it was launched (turned by the run's orientation, centred on the axis, just above the plate):
//! the sample's own frame, in which the impact axis is z. Until the first contact the sample
//! only moves rigidly along -z, so this is also where the bond sat just before the impact. The
//! campaign database (`campaign::db`) writes and reads these records; the analysis
//! (`analysis::ensemble_stats` and friends) consumes them.

use glam::DVec3;

use crate::specimen::BondLabel;

/// One broken bond, as recorded at the moment it broke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BreakRecord {
    /// Time of the break, s.
    pub time_s: f64,
    /// Bond midpoint at the break, m (impact frame).
    pub position: DVec3,
    /// Unit chord direction i -> j at the break.
    pub direction: DVec3,
    /// Bond midpoint at t = 0, m (the sample's own frame); `None` where the database predates
    /// its recording.
    pub initial_position: Option<DVec3>,
    /// The bond's label.
    pub label: BondLabel,
}

/// What a crushing test adds to its record.
#[derive(Debug, Clone, PartialEq)]
pub struct CrushRecord {
    /// Peak force on the upper platen, N.
    pub peak_force_n: f64,
    /// Platen travel at the peak, m.
    pub displacement_at_peak_m: f64,
    /// Work of the upper platen up to the peak, J.
    pub work_to_peak_j: f64,
    /// Height of the sample between the platens at the start, m.
    pub height_m: f64,
    /// `force_drop`, `gave_way` or `max_displacement`.
    pub end_reason: String,
}

/// One finished run of a campaign: an impact, or a crushing test (`energy_j` 0, `crush` set).
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The sample's name in the campaign (unique per campaign, e.g. "crystalline-12.7mm").
    pub sample: String,
    /// Microstructure: `crystalline`, `amorphous`, `multiphase`, or `folder` for a sample read
    /// from disk.
    pub kind: String,
    /// Collision energy K, J.
    pub energy_j: f64,
    /// Realization index at this energy, 0-based.
    pub realization: u32,
    /// Realization seed (Weibull thresholds).
    pub seed: u64,
    /// Sample mass M, kg.
    pub mass_kg: f64,
    /// Bonds at the start.
    pub n_bonds: usize,
    /// Bonds broken.
    pub broken_bonds: usize,
    /// m_1st / M.
    pub largest_fragment_mass_fraction: f64,
    /// m_2 / m_1 of the fragments other than the largest.
    pub m21: f64,
    /// Every fragment's mass over M (lone particles included), largest first.
    pub fragment_mass_fractions: Vec<f64>,
    /// Every broken bond, in the order they broke.
    pub breaks: Vec<BreakRecord>,
    /// The crushing test's results; `None` for an impact.
    pub crush: Option<CrushRecord>,
}
