//! Files a run writes: `summary.json`, `thermo.csv`, `fragments.csv`, `broken_bonds.csv` and
//! the resolved `params.toml`.

pub mod run_files;

pub use run_files::{
    Summary, ThermoWriter, write_breaks, write_fragments, write_params, write_summary,
};
