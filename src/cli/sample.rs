//! `shatter sample`: generate a sample and write it as a sample folder.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};

use shatter::dem::Simulation;
use shatter::output::VtkSeries;
use shatter::params::Params;
use shatter::sample::{Sample, crystalline, io, orientation::parse_orientation};

#[derive(Args)]
pub struct SampleArgs {
    #[command(subcommand)]
    kind: SampleKind,
}

#[derive(Subcommand)]
enum SampleKind {
    /// hcp lattice trimmed to a sphere, nearest neighbours bonded (the paper's type I).
    Crystalline(CrystallineCmd),
}

#[derive(Args)]
struct CrystallineCmd {
    #[command(flatten)]
    generator: CrystallineArgs,
    /// Output sample folder (particles.csv, bonds.csv, and vtk/ for ParaView).
    #[arg(short, long)]
    out: PathBuf,
}

/// Options of the crystalline generator, shared with `shatter impact`.
#[derive(Args, Clone, Debug)]
pub struct CrystallineArgs {
    /// Sphere radius, mm.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub radius_mm: f64,
    /// Extra lattice rotation "rx,ry,rz" (degrees about fixed axes), applied after the default
    /// orientation (basal cleavage planes containing the impact axis).
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    pub lattice_rotation: String,
    /// Parameter file (TOML); `elements.diameter_m` sets the lattice spacing.
    #[arg(long)]
    pub params: Option<PathBuf>,
}

impl CrystallineArgs {
    /// Generates the sample these options describe.
    pub fn generate(&self, params: &Params) -> anyhow::Result<Sample> {
        let rot = parse_orientation(&self.lattice_rotation)?;
        let s = crystalline::hcp_sphere(self.radius_mm * 1e-3, params.elements.diameter_m, rot)?;
        Ok(s)
    }
}

/// Loads the parameter file, or the defaults.
pub fn load_params(path: &Option<PathBuf>) -> anyhow::Result<Params> {
    match path {
        Some(p) => Ok(Params::load(p)?),
        None => Ok(Params::default()),
    }
}

pub fn run(args: SampleArgs) -> anyhow::Result<()> {
    match args.kind {
        SampleKind::Crystalline(c) => {
            let params = load_params(&c.generator.params)?;
            let s = c.generator.generate(&params)?;
            io::write_sample(&s, &c.out).context("writing the sample folder")?;
            // The sample at rest as a ParaView snapshot (zero stress, nothing broken).
            let sim = Simulation::new(&s, &params, 0)?;
            VtkSeries::create(&c.out.join("vtk"), &s, &s.position)?.write(&sim)?;
            println!(
                "crystalline sample: radius {} mm, {} particles, {} bonds ({:.3} per particle) -> {}",
                c.generator.radius_mm,
                s.len(),
                s.bonds.len(),
                s.bonds.len() as f64 / s.len() as f64,
                c.out.display()
            );
            Ok(())
        }
    }
}
