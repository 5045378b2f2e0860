//! Analysis of simulation results: fragments and their statistics (MODEL.md section 4).

pub mod fragments;

pub use fragments::{Fragment, FragmentStats, find_fragments};
