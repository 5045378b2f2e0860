//! The record of one finished crushing test, as its `summary.json` holds it.

use serde::Serialize;

use crate::dem::StageTimes;

/// Everything a crushing test's `summary.json` holds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CrushSummary {
    /// `crush`: what kind of run the folder holds.
    pub test: String,
    /// Where the sample came from (a folder, or a generator and its arguments).
    pub sample: String,
    /// Particles.
    pub n_particles: usize,
    /// Bonds at the start.
    pub n_bonds: usize,
    /// Sample mass M, kg.
    pub mass_kg: f64,
    /// Height of the sample between the platens at the start, m.
    pub height_m: f64,
    /// Speed of the upper platen, m/s.
    pub speed_m_s: f64,
    /// Travel at which the test ends, m.
    pub max_displacement_m: f64,
    /// The test ends once the force falls below this fraction of its peak.
    pub stop_force_fraction: f64,
    /// Orientation applied before the test, "rx,ry,rz" degrees about fixed axes.
    pub orientation_deg: String,
    /// Realization seed (Weibull thresholds).
    pub seed: u64,
    /// Peak force on the upper platen: the breakage force, N.
    pub peak_force_n: f64,
    /// Platen travel at the peak, m.
    pub displacement_at_peak_m: f64,
    /// Work of the upper platen up to the peak, J.
    pub work_to_peak_j: f64,
    /// Work of the upper platen over the whole test, J.
    pub work_total_j: f64,
    /// Platen travel at the end, m.
    pub final_displacement_m: f64,
    /// Time an elastic wave takes to cross the sample, 2 R / sqrt(E_b / rho), s.
    pub transit_time_s: f64,
    /// Time from first contact to the peak over the transit time: quasi-static when large.
    pub loading_to_transit_ratio: f64,
    /// Bonds broken.
    pub broken_bonds: usize,
    /// Fraction of bonds broken.
    pub broken_fraction: f64,
    /// Fragments (lone particles included).
    pub n_fragments: usize,
    /// m_1st / M.
    pub largest_fragment_mass_fraction: f64,
    /// m_2 / m_1 of the fragments other than the largest.
    pub m21: f64,
    /// Time step, s.
    pub time_step_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated_time_s: f64,
    /// First contact with a platen, s (null if none).
    pub first_contact_s: Option<f64>,
    /// Last bond break, s (null if none).
    pub last_break_s: Option<f64>,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Wall-clock time per stage of the step pipeline, s, and Verlet-list rebuilds.
    pub stage_wall_s: StageTimes,
    /// `force_drop` (the force fell after bonds broke), `gave_way` (it fell with no bond
    /// broken since a wave's transit time before the peak: the peak is no breakage force) or
    /// `max_displacement`.
    pub end_reason: String,
    /// |E_total(end) - E_total(0)| / (E_total(0) + W): how well the energy balance closed
    /// (over M V^2 / 2 where that is larger).
    pub energy_balance_error: f64,
    /// Energy dissipated by damping and friction, J.
    pub damping_loss_j: f64,
    /// Elastic energy released by broken bonds, J.
    pub fracture_loss_j: f64,
    /// shatter version.
    pub version: String,
}
