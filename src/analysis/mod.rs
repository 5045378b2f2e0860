//! Analysis of simulation results: fragments and their statistics (MODEL.md section 4).

pub mod ensemble;
pub mod fragments;
pub mod stress;

pub use ensemble::{BreakRecord, RunRecord};
pub use fragments::{Fragment, FragmentStats, find_fragments};
