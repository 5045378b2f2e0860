//! The record of one finished impact, as `summary.json` holds it: written by
//! [`crate::output::write_summary`], stored by the campaign database.

use serde::Serialize;

use crate::dem::StageTimes;

/// Everything `summary.json` holds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    /// Where the sample came from (a folder, or a generator and its arguments).
    pub sample: String,
    /// Particles.
    pub n_particles: usize,
    /// Bonds at the start.
    pub n_bonds: usize,
    /// Sample mass M, kg.
    pub mass_kg: f64,
    /// Collision energy K, J.
    pub energy_j: f64,
    /// Impact speed v, m/s (of the whole velocity).
    pub velocity_m_s: f64,
    /// Angle between the velocity and the plate normal, degrees (0: head-on).
    pub angle_deg: f64,
    /// Orientation applied before impact, "rx,ry,rz" degrees about fixed axes.
    pub orientation_deg: String,
    /// Realization seed (Weibull thresholds).
    pub seed: u64,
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
    /// First plate contact, s (null if none).
    pub first_contact_s: Option<f64>,
    /// Last bond break, s (null if none).
    pub last_break_s: Option<f64>,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Wall-clock time per stage of the step pipeline, s, and Verlet-list rebuilds.
    pub stage_wall_s: StageTimes,
    /// `quiet` or `max_time`.
    pub end_reason: String,
    /// |E_total(end) - E_total(0)| / E_total(0): how well the energy balance closed.
    pub energy_balance_error: f64,
    /// Energy dissipated by damping and friction, J.
    pub damping_loss_j: f64,
    /// Elastic energy released by broken bonds, J.
    pub fracture_loss_j: f64,
    /// shatter version.
    pub version: String,
}
