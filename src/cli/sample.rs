//! `shatter sample`: generate a sample and write it as a sample folder.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use shatter::dem::Simulation;
use shatter::output::VtkSeries;
use shatter::output::folder::{self, FolderCommand};
use shatter::params::{Params, VtkEncoding};
use shatter::sample::stats::SampleStats;
use shatter::sample::{
    Sample, amorphous, crystalline, io, multiphase, orientation::parse_orientation,
};

#[derive(Args)]
pub struct SampleArgs {
    #[command(subcommand)]
    kind: SampleKind,
}

#[derive(Subcommand)]
enum SampleKind {
    /// hcp lattice trimmed to a sphere, nearest neighbors bonded (the paper's type I).
    Crystalline(CrystallineCmd),
    /// Random packing in a shrinking confinement, Voronoi-bonded (the paper's type II).
    Amorphous(PackedCmd),
    /// Polyhedral crystallites in an amorphous matrix, paper Appendix A (the paper's type III).
    Multiphase(PackedCmd),
}

#[derive(Args)]
struct PackedCmd {
    #[command(flatten)]
    generator: PackedArgs,
    #[command(flatten)]
    vtk: VtkArgs,
    /// Output sample folder (particles.csv, bonds.csv, sample.json): new, empty, or an
    /// earlier sample's (replaced whole).
    #[arg(short, long)]
    out: PathBuf,
    /// Replace the output folder's contents even if they are not an earlier sample.
    #[arg(long)]
    overwrite: bool,
}

/// Options of the amorphous and multiphase generators, shared with `shatter impact`.
#[derive(Args, Clone, Debug)]
pub struct PackedArgs {
    /// Sphere radius, mm.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub radius_mm: f64,
    /// Generator seed: the same seed gives the same sample.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Parameter file (TOML): [elements], [packing] and [grains] shape the sample.
    #[arg(long)]
    pub params: Option<PathBuf>,
}

#[derive(Args)]
struct CrystallineCmd {
    #[command(flatten)]
    generator: CrystallineArgs,
    #[command(flatten)]
    vtk: VtkArgs,
    /// Output sample folder (particles.csv, bonds.csv, and vtk/ for ParaView): new, empty, or
    /// an earlier sample's (replaced whole).
    #[arg(short, long)]
    out: PathBuf,
    /// Replace the output folder's contents even if they are not an earlier sample.
    #[arg(long)]
    overwrite: bool,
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

/// `--vtk-encoding`, shared by the commands that write VTK snapshots.
#[derive(Args, Clone, Debug)]
pub struct VtkArgs {
    /// Encoding of the VTK snapshots in vtk/: zlib-compressed binary or ASCII, the same values
    /// either way (default: output.vtk_encoding of --params, itself "binary" by default).
    #[arg(long, value_enum)]
    vtk_encoding: Option<EncodingArg>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum EncodingArg {
    /// Raw appended arrays, zlib compressed.
    Binary,
    /// Numbers as text.
    Ascii,
}

impl VtkArgs {
    /// Sets `params.output.vtk_encoding` from the option, if given.
    pub fn apply(&self, params: &mut Params) {
        if let Some(e) = self.vtk_encoding {
            params.output.vtk_encoding = match e {
                EncodingArg::Binary => VtkEncoding::Binary,
                EncodingArg::Ascii => VtkEncoding::Ascii,
            };
        }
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
    let (out, overwrite) = match &args.kind {
        SampleKind::Crystalline(c) => (&c.out, c.overwrite),
        SampleKind::Amorphous(c) | SampleKind::Multiphase(c) => (&c.out, c.overwrite),
    };
    // An earlier sample goes at once; a new folder is made once the sample is.
    let early = folder::claim_existing(out, FolderCommand::Sample, overwrite)
        .with_context(|| format!("preparing the output folder {}", out.display()))?;
    if let Some(line) = early
        .as_ref()
        .and_then(|c| c.notice(out, FolderCommand::Sample))
    {
        eprintln!("{line}");
    }
    let (sample, stats, out, params, grains) = match args.kind {
        SampleKind::Crystalline(c) => {
            let mut params = load_params(&c.generator.params)?;
            c.vtk.apply(&mut params);
            let started = std::time::Instant::now();
            let s = c.generator.generate(&params)?;
            let mut stats =
                SampleStats::measure(&s, "crystalline", c.generator.radius_mm * 1e-3, None);
            stats.generation_time_s = started.elapsed().as_secs_f64();
            (s, stats, c.out, params, None)
        }
        SampleKind::Amorphous(c) => {
            let mut params = load_params(&c.generator.params)?;
            c.vtk.apply(&mut params);
            let bar = packing_bar();
            let (s, stats) = amorphous::amorphous_sphere_reporting(
                c.generator.radius_mm * 1e-3,
                &params,
                c.generator.seed,
                &|done, all| {
                    bar.set_length(all);
                    bar.set_position(done);
                },
            )?;
            bar.finish_and_clear();
            (s, stats, c.out, params, None)
        }
        SampleKind::Multiphase(c) => {
            let mut params = load_params(&c.generator.params)?;
            c.vtk.apply(&mut params);
            let bar = packing_bar();
            let (s, stats, grains) = multiphase::multiphase_sphere_reporting(
                c.generator.radius_mm * 1e-3,
                &params,
                c.generator.seed,
                &|done, all| {
                    bar.set_length(all);
                    bar.set_position(done);
                },
            )?;
            bar.finish_and_clear();
            (s, stats, c.out, params, Some(grains))
        }
    };
    // The sample at rest, for its ParaView snapshot; made before a new folder is.
    let sim = Simulation::new(&sample, &params, 0)?;
    if early.is_none() {
        folder::claim(&out, FolderCommand::Sample, overwrite)
            .with_context(|| format!("preparing the output folder {}", out.display()))?;
    }
    if let Some(grains) = grains {
        grains.write(&out)?;
    }
    io::write_sample(&sample, &out).context("writing the sample folder")?;
    stats.write(&out)?;
    // The sample at rest as a ParaView snapshot (zero stress, nothing broken).
    let encoding = params.output.vtk_encoding;
    VtkSeries::create(&out.join("vtk"), &sample, &sample.position, encoding)?.write(&sim)?;
    say!("{}\n-> {}", stats.describe(), out.display());
    Ok(())
}

/// A bar over the packing's steps on a terminal; hidden otherwise.
fn packing_bar() -> ProgressBar {
    let bar = ProgressBar::new(0);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] packing: step {pos} / {len}")
            .expect("valid template"),
    );
    // The grain packing and the lattices come before the first step.
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}
