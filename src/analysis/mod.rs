//! Analysis of simulation results (MODEL.md section 4): fragments of one run, and the ensemble
//! statistics of a campaign with their tables and figures ([`write_analysis`]).
//!
//! Ensemble modules, by what they compute: [`ensemble_stats`] (means and standard errors per
//! energy), [`critical_energy`] (K_c and its bootstrap), [`distribution`] (F(m)), [`fits`]
//! (power law), [`astrom`] (the Åström two-term form), [`maps`] (broken-bond maps),
//! [`crack_planes`] (crack-plane classes), [`strength`] (breakage forces of crushing tests and
//! their Weibull fit), [`report`] (the per-sample reduction, the CSV tables and
//! `analysis.json`), and [`figures`] (the plots). [`lattice`] gives the crystalline sample's
//! lattice as a material: its elastic constants and tensile strengths.

pub mod astrom;
pub mod crack_planes;
pub mod critical_energy;
pub mod distribution;
pub mod ensemble;
pub mod ensemble_stats;
pub mod figures;
pub mod fits;
pub mod fragments;
pub mod lattice;
pub mod maps;
pub mod report;
pub mod strength;
pub mod stress;
#[cfg(test)]
mod synthetic;
pub mod tables;

pub use ensemble::{BreakRecord, RunRecord};
pub use fragments::{Fragment, FragmentStats, find_fragments};
pub use report::{Analysis, SampleAnalysis, write_analysis};
