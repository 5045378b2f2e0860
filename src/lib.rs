//! shatter: a discrete element simulator of brittle impact fragmentation.
//!
//! Bonded spherical elements (beam-truss bonds, Hertz contacts, a hard plate) after Carmona et
//! al., "Fragmentation processes in two-phase materials". The equations are in `MODEL.md`; each
//! interaction law lives in its own module of [`dem`] with its formulas in the module doc.

#![warn(missing_docs)]

pub mod analysis;
pub mod campaign;
pub mod crush;
pub mod dem;
pub mod error;
pub mod impact;
pub mod isa;
pub mod output;
pub mod params;
pub mod plot;
pub mod sample;
pub mod spatial;
pub mod specimen;

pub use error::{Error, Result};
