//! What `shatter impact` and `shatter crush` share: the sample a run takes, how often it is
//! observed, and the files it ends with.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::ValueEnum;

use shatter::analysis::Fragment;
use shatter::dem::Simulation;
use shatter::output::{VtkSeries, write_breaks, write_fragments};
use shatter::params::Params;
use shatter::sample::{Sample, amorphous, io, multiphase};

use super::sample::CrystallineArgs;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Kind {
    /// hcp sphere (type I), generated from --radius-mm.
    Crystalline,
    /// Random packing, Voronoi-bonded (type II), from --radius-mm and --sample-seed.
    Amorphous,
    /// Crystallites in an amorphous matrix (type III), from --radius-mm and --sample-seed.
    Multiphase,
}

/// The sample of a run: read from `--sample DIR`, or generated as `kind` with `generator`'s
/// radius and `sample_seed`; with a line that says where it came from.
pub fn obtain_sample(
    dir: &Option<PathBuf>,
    kind: Kind,
    generator: &CrystallineArgs,
    sample_seed: u64,
    params: &Params,
) -> anyhow::Result<(Sample, String)> {
    let radius = generator.radius_mm * 1e-3;
    Ok(match dir {
        Some(dir) => (
            io::read_sample(dir).context("reading the sample folder")?,
            dir.display().to_string(),
        ),
        None => match kind {
            Kind::Crystalline => (
                generator.generate(params)?,
                format!(
                    "crystalline radius_mm={} lattice_rotation={}",
                    generator.radius_mm, generator.lattice_rotation
                ),
            ),
            Kind::Amorphous => (
                amorphous::amorphous_sphere(radius, params, sample_seed)?.0,
                format!(
                    "amorphous radius_mm={} sample_seed={}",
                    generator.radius_mm, sample_seed
                ),
            ),
            Kind::Multiphase => (
                multiphase::multiphase_sphere(radius, params, sample_seed)?.0,
                format!(
                    "multiphase radius_mm={} sample_seed={}",
                    generator.radius_mm, sample_seed
                ),
            ),
        },
    })
}

/// The steps between snapshots (`--snapshot-every-us`, if given) and between observations of
/// a run that writes a row every `every` steps: rows and snapshots fall on the multiples of
/// their intervals, so the run observes every gcd of the two.
pub fn observation_steps(
    snapshot_every_us: Option<f64>,
    dt: f64,
    every: u64,
) -> anyhow::Result<(Option<u64>, u64)> {
    let snapshot_every = match snapshot_every_us {
        Some(t) => {
            anyhow::ensure!(
                t.is_finite() && t * 1e-6 >= dt,
                "--snapshot-every-us {t} is invalid: expected a finite number of us of at least \
                 one time step ({} us)",
                dt * 1e6
            );
            Some(((t * 1e-6 / dt).round() as u64).max(1))
        }
        None => None,
    };
    Ok((
        snapshot_every,
        snapshot_every.map_or(every, |s| gcd(s, every)),
    ))
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// Ends a run's files: the final state as a snapshot (unless the last one was of it), the
/// fragments and the broken bonds.
pub fn write_run_end(
    out: &Path,
    sim: &Simulation,
    vtk: &mut VtkSeries,
    fragments: &[Fragment],
) -> anyhow::Result<()> {
    if vtk.last_time() != Some(sim.time) {
        vtk.write(sim)?;
    }
    write_fragments(out, fragments)?;
    write_breaks(out, &sim.breaks)?;
    Ok(())
}
