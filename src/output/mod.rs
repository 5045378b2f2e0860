//! Files a run writes: `summary.json`, `thermo.csv` (or `crush.csv`), `fragments.csv`,
//! `broken_bonds.csv` and the resolved `params.toml` ([`run_files`]); ParaView snapshots
//! ([`vtk`]); pictures ([`render`]); the HTML report ([`report`]); the rule every output folder
//! follows ([`folder`]).

pub mod folder;
pub mod render;
pub mod report;
pub mod run_files;
pub mod vtk;

pub use run_files::{
    CrushWriter, ThermoWriter, params_text, read_summary, write_breaks, write_fragments,
    write_params, write_params_to, write_summary,
};
pub use vtk::VtkSeries;
