//! ParaView output: VTK XML snapshots of a simulation and their `.pvd` time series.
//!
//! Each snapshot `k` writes three `.vtu` files into the series folder (`OUT/vtk/`), all in m, s,
//! N and Pa, tension positive, in the run's `output.vtk_encoding` ([`xml`]: compressed binary
//! or ASCII, the same values either way):
//!
//! - `particles_k.vtu`: one VTK_VERTEX cell per particle; point data `radius`, `phase`
//!   (0 crystalline, 1 amorphous), `grain`, `fragment` (0 = largest), `velocity`,
//!   `displacement` (from the position at the first snapshot), `stress` (Love-Weber tensor, 9
//!   components sigma_xx, sigma_xy, sigma_xz, sigma_yx, ..., see [`crate::analysis::stress`])
//!   and its cylindrical components about the impact axis `stress_rr`, `stress_tt`, `stress_zz`,
//!   `stress_rt`, `stress_rz`, `stress_tz` (symmetric parts);
//! - `bonds_k.vtu`: the particle centres as points, one VTK_LINE cell per intact bond; cell data
//!   `label` (0 crystalline, 1 amorphous, 2 amorphous-crystalline, 3 inter-crystalline),
//!   `bond` (its row in the sample), `axial_force`, `axial_stress`, `circumferential_stress`;
//! - `broken_k.vtu`: every bond broken so far as a VTK_LINE between the current centres of its
//!   two particles (two points per cell); cell data `break_time`, `label`, `mode` (0 axial,
//!   1 bending), `bond`.
//!
//! `shatter.pvd` lists them as parts 0, 1 and 2 of each time step; it is rewritten after every
//! snapshot, so an interrupted run leaves a valid series.

pub mod read;
pub mod xml;

use std::path::{Path, PathBuf};

use glam::DVec3;

use crate::analysis::find_fragments;
use crate::analysis::stress::{
    HCP_PACKING_FRACTION, beam_area, bond_stress, love_weber_stress, to_cylindrical,
};
use crate::dem::Simulation;
use crate::dem::laws::beam::BreakMode;
use crate::specimen::{Phase, Sample};
use crate::{Error, Result};

pub use xml::{CellKind, CollectionEntry, DataArray, Grid, Values, VtkEncoding, write_collection};

/// Name of the time-series file in the series folder.
pub const SERIES_FILE: &str = "shatter.pvd";

/// Part names in the order of their `.pvd` part index.
pub const PARTS: [&str; 3] = ["particles", "bonds", "broken"];

/// Writes snapshots of one simulation into a folder and keeps its `.pvd` up to date.
pub struct VtkSeries {
    dir: PathBuf,
    initial: Vec<DVec3>,
    phase: Vec<i32>,
    grain: Vec<i32>,
    sample_bonds: Vec<(u32, u32)>,
    entries: Vec<CollectionEntry>,
    last_time: Option<f64>,
    encoding: VtkEncoding,
}

impl VtkSeries {
    /// A series in `dir` (created) for a simulation of `sample`, its `.vtu` files in
    /// `encoding`; displacements are measured from `initial` (the positions at t = 0).
    pub fn create(
        dir: &Path,
        sample: &Sample,
        initial: &[DVec3],
        encoding: VtkEncoding,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            initial: initial.to_vec(),
            phase: sample
                .phase
                .iter()
                .map(|p| match p {
                    Phase::Crystalline => 0,
                    Phase::Amorphous => 1,
                })
                .collect(),
            grain: sample.grain.iter().map(|&g| g as i32).collect(),
            sample_bonds: sample.bonds.iter().map(|b| (b.i, b.j)).collect(),
            entries: Vec::new(),
            last_time: None,
            encoding,
        })
    }

    /// Simulated time of the last snapshot written, s.
    pub fn last_time(&self) -> Option<f64> {
        self.last_time
    }

    /// Number of snapshots written.
    pub fn len(&self) -> usize {
        self.entries.len() / PARTS.len()
    }

    /// True before the first snapshot.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Writes the current state of `sim` as the next snapshot and updates the `.pvd`.
    pub fn write(&mut self, sim: &Simulation) -> Result<()> {
        let k = self.len();
        let grids = [
            self.particle_grid(sim),
            bond_grid(sim),
            self.broken_grid(sim),
        ];
        for (part, (name, grid)) in PARTS.iter().zip(grids).enumerate() {
            let file = format!("{name}_{k:06}.vtu");
            grid.write(&self.dir.join(&file), self.encoding)?;
            self.entries.push(CollectionEntry {
                time: sim.time,
                part,
                file,
            });
        }
        self.last_time = Some(sim.time);
        write_collection(&self.dir.join(SERIES_FILE), &self.entries)
    }

    fn particle_grid(&self, sim: &Simulation) -> Grid {
        let p = &sim.particles;
        let n = p.len();
        let bonds = sim.bond_forces();
        let contacts = sim.contact_forces();
        let sigma = love_weber_stress(&p.x, &p.radius, &bonds, &contacts, HCP_PACKING_FRACTION);
        let mut fragment = vec![0i32; n];
        for (id, f) in find_fragments(&p.mass, &p.x, &p.v, sim.intact_bonds())
            .iter()
            .enumerate()
        {
            for &a in &f.particles {
                fragment[a as usize] = id as i32;
            }
        }
        let disp: Vec<DVec3> =
            p.x.iter()
                .zip(&self.initial)
                .map(|(x, x0)| *x - *x0)
                .collect();
        let mut tensor = Vec::with_capacity(9 * n);
        let mut cyl: [Vec<f64>; 6] = Default::default();
        for (s, x) in sigma.iter().zip(&p.x) {
            // Row-major sigma_ab: glam stores columns, so transpose.
            tensor.extend(s.transpose().to_cols_array());
            let c = to_cylindrical(s, *x);
            for (v, value) in cyl
                .iter_mut()
                .zip([c.rr(), c.tt(), c.zz(), c.rt(), c.rz(), c.tz()])
            {
                v.push(value);
            }
        }
        let mut point_data = vec![
            DataArray::scalars("radius", p.radius.clone()),
            DataArray::ints("phase", self.phase.clone()),
            DataArray::ints("grain", self.grain.clone()),
            DataArray::ints("fragment", fragment),
            DataArray::vectors("velocity", &p.v),
            DataArray::vectors("displacement", &disp),
            DataArray::new("stress", 9, Values::F64(tensor)),
        ];
        for (name, v) in ["rr", "tt", "zz", "rt", "rz", "tz"].iter().zip(cyl) {
            point_data.push(DataArray::scalars(&format!("stress_{name}"), v));
        }
        Grid {
            points: p.x.clone(),
            kind: CellKind::Vertex,
            connectivity: (0..n as u32).collect(),
            point_data,
            cell_data: Vec::new(),
        }
    }

    fn broken_grid(&self, sim: &Simulation) -> Grid {
        let x = &sim.particles.x;
        let mut points = Vec::with_capacity(2 * sim.breaks.len());
        let (mut time, mut label, mut mode, mut id) = (vec![], vec![], vec![], vec![]);
        for e in &sim.breaks {
            let (i, j) = self.sample_bonds[e.bond as usize];
            points.push(x[i as usize]);
            points.push(x[j as usize]);
            time.push(e.time);
            label.push(e.label as i32);
            mode.push(match e.mode {
                BreakMode::Axial => 0,
                BreakMode::Bending => 1,
            });
            id.push(e.bond as i32);
        }
        Grid {
            connectivity: (0..points.len() as u32).collect(),
            points,
            kind: CellKind::Line,
            point_data: Vec::new(),
            cell_data: vec![
                DataArray::scalars("break_time", time),
                DataArray::ints("label", label),
                DataArray::ints("mode", mode),
                DataArray::ints("bond", id),
            ],
        }
    }
}

fn bond_grid(sim: &Simulation) -> Grid {
    let x = &sim.particles.x;
    let area = beam_area(sim.params.beams.diameter_m);
    let forces = sim.bond_forces();
    let mut conn = Vec::with_capacity(2 * forces.len());
    let mut cols: [Vec<f64>; 3] = Default::default();
    let (mut label, mut id) = (vec![], vec![]);
    for b in &forces {
        conn.extend([b.i, b.j]);
        let s = bond_stress(b, x[b.i as usize], area);
        cols[0].push(s.axial_force);
        cols[1].push(s.axial);
        cols[2].push(s.circumferential);
        label.push(b.label as i32);
        id.push(b.id as i32);
    }
    let [force, axial, hoop] = cols;
    Grid {
        points: x.clone(),
        kind: CellKind::Line,
        connectivity: conn,
        point_data: Vec::new(),
        cell_data: vec![
            DataArray::ints("label", label),
            DataArray::ints("bond", id),
            DataArray::scalars("axial_force", force),
            DataArray::scalars("axial_stress", axial),
            DataArray::scalars("circumferential_stress", hoop),
        ],
    }
}

#[cfg(test)]
mod tests;
