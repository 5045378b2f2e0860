//! Writers of the per-run result files (all SI units; CSV with a header row).
//!
//! - `summary.json`: one object, see [`Summary`](crate::impact::Summary) (an impact) or [`CrushSummary`](crate::crush::CrushSummary) (a crushing
//!   test, whose `test` is `crush`).
//! - `thermo.csv`: `time_s, kinetic_j, rotational_j, bond_energy_j, contact_energy_j,
//!   damping_loss_j, fracture_loss_j, energy_total_j, plate_force_n, broken_bonds, momentum_x,
//!   momentum_y, momentum_z, angular_momentum_x, angular_momentum_y, angular_momentum_z`;
//!   rows are flushed as they are written, so an interrupted run keeps what it computed.
//! - `crush.csv`: `time_s, displacement_m, force_top_n, force_bottom_n, broken_bonds,
//!   kinetic_j, rotational_j, bond_energy_j, contact_energy_j, damping_loss_j, fracture_loss_j,
//!   platen_work_j, energy_total_j, momentum_z`; flushed row by row like `thermo.csv`.
//! - `fragments.csv`: `id, n_particles, mass_kg, mass_fraction, com_x, com_y, com_z, v_x, v_y,
//!   v_z`, largest fragment first (id 0).
//! - `broken_bonds.csv`: `time_s, x, y, z, nx, ny, nz, label, mode, bond, x0, y0, z0`: bond
//!   midpoint and unit chord direction at the break, its label, the dominant term of the rule
//!   (`axial` or `bending`), the bond's row in the sample's bonds, and the bond's midpoint at
//!   t = 0 (in the sample as launched: turned by the orientation, centred on the impact axis).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::analysis::Fragment;
use crate::crush::CrushRow;
use crate::dem::{BreakEvent, Thermo};
use crate::params::Params;
use crate::{Error, Result};

fn create(path: &Path) -> Result<BufWriter<File>> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|e| Error::io(path, e))
}

fn csv_err(path: &Path, e: csv::Error) -> Error {
    Error::io(path, std::io::Error::other(e))
}

/// Writes `summary.json` into `dir`, under a temporary name renamed into place: a run
/// interrupted while writing it leaves none, and a folder with a `summary.json` holds a run
/// that finished. `s` is a [`Summary`](crate::impact::Summary) or a [`CrushSummary`](crate::crush::CrushSummary).
pub fn write_summary(dir: &Path, s: &impl Serialize) -> Result<()> {
    let path = dir.join("summary.json");
    let partial = dir.join("summary.json.partial");
    let mut w = create(&partial)?;
    serde_json::to_writer_pretty(&mut w, s).map_err(|e| Error::io(&partial, e.into()))?;
    writeln!(w)
        .and_then(|_| w.flush())
        .map_err(|e| Error::io(&partial, e))?;
    drop(w);
    std::fs::rename(&partial, &path).map_err(|e| Error::io(&path, e))
}

/// Reads a run folder's `summary.json` as JSON, checked to be a finished run's: an error that
/// says so for a folder whose run failed or never ended.
pub fn read_summary(dir: &Path) -> Result<serde_json::Value> {
    let path = dir.join("summary.json");
    if !path.is_file() {
        return Err(Error::InvalidInput(format!(
            "{} has no summary.json: its run did not finish (it failed or was stopped), or this \
             is not a run folder; run `shatter impact -o {}` (or `crush`) again",
            dir.display(),
            dir.display()
        )));
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        Error::InvalidInput(format!("{}: not a valid summary: {e}", path.display()))
    })?;
    // A crushing test has a breakage force where an impact has its energy.
    let measure = if json.get("test").and_then(|t| t.as_str()) == Some("crush") {
        "peak_force_n"
    } else {
        "energy_j"
    };
    for key in ["n_particles", "end_reason", measure, "broken_bonds"] {
        if json.get(key).is_none() {
            return Err(Error::InvalidInput(format!(
                "{}: not a valid summary: the key `{key}` is missing",
                path.display()
            )));
        }
    }
    Ok(json)
}

/// Writes the resolved parameters as `params.toml` into `dir`.
pub fn write_params(dir: &Path, p: &Params) -> Result<()> {
    write_params_to(&dir.join("params.toml"), p)
}

/// Writes the resolved parameters to `path` (the TOML that `--params` reads).
pub fn write_params_to(path: &Path, p: &Params) -> Result<()> {
    std::fs::write(path, params_text(p)).map_err(|e| Error::io(path, e))
}

/// The text of a `params.toml`: a comment line, then the resolved set as TOML.
pub fn params_text(p: &Params) -> String {
    format!(
        "# Resolved parameters of this run (SI units); `shatter impact --params` reads this file.\n{}",
        p.to_toml_string()
    )
}

/// Creates the CSV file `path` for rows written as they come, with its `header`.
fn streamed_csv(path: &Path, header: &[&str]) -> Result<csv::Writer<File>> {
    let f = File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = csv::Writer::from_writer(f);
    w.write_record(header).map_err(|e| csv_err(path, e))?;
    Ok(w)
}

/// Streams `thermo.csv`, one flushed row per call.
pub struct ThermoWriter {
    path: PathBuf,
    w: csv::Writer<File>,
}

impl ThermoWriter {
    /// Creates `thermo.csv` in `dir` and writes its header.
    pub fn create(dir: &Path) -> Result<Self> {
        let path = dir.join("thermo.csv");
        let w = streamed_csv(
            &path,
            &[
                "time_s",
                "kinetic_j",
                "rotational_j",
                "bond_energy_j",
                "contact_energy_j",
                "damping_loss_j",
                "fracture_loss_j",
                "energy_total_j",
                "plate_force_n",
                "broken_bonds",
                "momentum_x",
                "momentum_y",
                "momentum_z",
                "angular_momentum_x",
                "angular_momentum_y",
                "angular_momentum_z",
            ],
        )?;
        Ok(Self { path, w })
    }

    /// Appends one row and flushes it.
    pub fn write(&mut self, t: &Thermo) -> Result<()> {
        let l = &t.ledger;
        let row = [
            t.time,
            t.kinetic,
            t.rotational,
            l.bond_energy,
            l.contact_energy,
            l.damping_loss,
            l.fracture_loss,
            t.total,
            l.plate_force,
        ];
        let mut rec: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        rec.push(t.broken_bonds.to_string());
        for v in [t.momentum, t.angular_momentum] {
            rec.extend(v.to_array().iter().map(|c| format!("{c:e}")));
        }
        self.w
            .write_record(&rec)
            .map_err(|e| csv_err(&self.path, e))?;
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// Streams `crush.csv`, one flushed row per call.
pub struct CrushWriter {
    path: PathBuf,
    w: csv::Writer<File>,
}

impl CrushWriter {
    /// Creates `crush.csv` in `dir` and writes its header.
    pub fn create(dir: &Path) -> Result<Self> {
        let path = dir.join("crush.csv");
        let w = streamed_csv(
            &path,
            &[
                "time_s",
                "displacement_m",
                "force_top_n",
                "force_bottom_n",
                "broken_bonds",
                "kinetic_j",
                "rotational_j",
                "bond_energy_j",
                "contact_energy_j",
                "damping_loss_j",
                "fracture_loss_j",
                "platen_work_j",
                "energy_total_j",
                "momentum_z",
            ],
        )?;
        Ok(Self { path, w })
    }

    /// Appends one row and flushes it.
    pub fn write(&mut self, r: &CrushRow) -> Result<()> {
        let t = &r.thermo;
        let l = &t.ledger;
        let mut rec: Vec<String> = [t.time, r.displacement, r.force_top, r.force_bottom]
            .iter()
            .map(|v| format!("{v:e}"))
            .collect();
        rec.push(t.broken_bonds.to_string());
        let energies = [
            t.kinetic,
            t.rotational,
            l.bond_energy,
            l.contact_energy,
            l.damping_loss,
            l.fracture_loss,
            l.platen_work,
            t.total,
            t.momentum.z,
        ];
        rec.extend(energies.iter().map(|v| format!("{v:e}")));
        self.w
            .write_record(&rec)
            .map_err(|e| csv_err(&self.path, e))?;
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// Writes `fragments.csv` into `dir`.
pub fn write_fragments(dir: &Path, fragments: &[Fragment]) -> Result<()> {
    let path = dir.join("fragments.csv");
    let mut w = csv::Writer::from_writer(create(&path)?);
    let header = [
        "id",
        "n_particles",
        "mass_kg",
        "mass_fraction",
        "com_x",
        "com_y",
        "com_z",
        "v_x",
        "v_y",
        "v_z",
    ];
    w.write_record(header).map_err(|e| csv_err(&path, e))?;
    for (id, f) in fragments.iter().enumerate() {
        let mut rec = vec![id.to_string(), f.particles.len().to_string()];
        rec.push(format!("{:e}", f.mass));
        rec.push(format!("{:e}", f.mass_fraction));
        for v in [f.com, f.velocity] {
            rec.extend(v.to_array().iter().map(|c| format!("{c:e}")));
        }
        w.write_record(&rec).map_err(|e| csv_err(&path, e))?;
    }
    w.flush().map_err(|e| Error::io(&path, e))
}

/// Writes `broken_bonds.csv` into `dir`.
pub fn write_breaks(dir: &Path, breaks: &[BreakEvent]) -> Result<()> {
    let path = dir.join("broken_bonds.csv");
    let mut w = csv::Writer::from_writer(create(&path)?);
    w.write_record([
        "time_s", "x", "y", "z", "nx", "ny", "nz", "label", "mode", "bond", "x0", "y0", "z0",
    ])
    .map_err(|e| csv_err(&path, e))?;
    for b in breaks {
        let mut rec = vec![format!("{:e}", b.time)];
        for v in [b.midpoint, b.direction] {
            rec.extend(v.to_array().iter().map(|c| format!("{c:e}")));
        }
        rec.push(b.label.as_str().to_string());
        rec.push(b.mode.as_str().to_string());
        rec.push(b.bond.to_string());
        rec.extend(
            b.initial_midpoint
                .to_array()
                .iter()
                .map(|c| format!("{c:e}")),
        );
        w.write_record(&rec).map_err(|e| csv_err(&path, e))?;
    }
    w.flush().map_err(|e| Error::io(&path, e))
}
