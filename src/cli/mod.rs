//! Command-line interface: parsing (clap), thread pool, error reporting at the edge (anyhow).

/// `println!` that stops printing, instead of panicking, once stdout is closed (`| head`):
/// the command's work and its files go on.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::say(format_args!($($arg)*))
    };
}

mod bench;
mod campaign;
mod crush;
mod impact;
mod lattice;
mod render;
mod runs;
mod sample;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// shatter: DEM simulation of brittle impact fragmentation.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fire a bonded sample at the hard plate and report its fragments.
    Impact(impact::ImpactArgs),
    /// Compress a bonded sample between two platens and report its breakage force.
    Crush(crush::CrushArgs),
    /// Generate a sample and write it as a sample folder.
    Sample(sample::SampleArgs),
    /// Measure ns per bond-step and per particle-step.
    Bench(bench::BenchArgs),
    /// Run or resume a campaign (samples x energies x realizations) into a results database;
    /// `campaign merge` merges shard folders.
    Campaign(campaign::CampaignArgs),
    /// Write a campaign's runs.csv, fragments.csv and breaks.csv.
    Export(campaign::ExportArgs),
    /// Ensemble statistics of a campaign: tables, fits and figures in DIR/analysis.
    Analyze(campaign::AnalyzeArgs),
    /// Draw PNG pictures (cross-sections, fragments) of a run or sample folder into DIR/render.
    Render(render::RenderArgs),
    /// Write one self-contained DIR/report.html for a run or campaign folder.
    Report(render::ReportArgs),
    /// Elastic constants and ideal tensile strength of the crystalline hcp lattice.
    Lattice(lattice::LatticeArgs),
}

/// Most worker threads `--threads` accepts: beyond it a typo, not a machine.
const MAX_THREADS: usize = 1024;

/// Writes one line to stdout, ignoring a closed pipe.
pub fn say(text: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{text}");
}

/// Runs the command; errors are printed with their context and give exit code 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = cli.threads {
        anyhow::ensure!(
            (1..=MAX_THREADS).contains(&n),
            "--threads {n} is invalid: expected at least 1 and at most {MAX_THREADS} (this machine has {} cores)",
            std::thread::available_parallelism().map_or(1, |c| c.get())
        );
        pool = pool.num_threads(n);
    }
    let pool = pool.build()?;
    pool.install(|| match cli.command {
        Command::Impact(a) => impact::run(a),
        Command::Crush(a) => crush::run(a),
        Command::Sample(a) => sample::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Campaign(a) => campaign::run(a, rayon::current_num_threads()),
        Command::Export(a) => campaign::export(a),
        Command::Analyze(a) => campaign::analyze(a),
        Command::Render(a) => render::run(a),
        Command::Report(a) => render::report(a),
        Command::Lattice(a) => lattice::run(a),
    })
}
