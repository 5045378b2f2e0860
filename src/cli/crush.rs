//! `shatter crush`: one crushing test between two platens, written to a run folder.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use shatter::crush::{
    Crush, CrushEnd, CrushSettings, DEFAULT_SPEED_M_S, DEFAULT_STOP_FORCE_FRACTION,
};
use shatter::output::folder::{self, FolderCommand};
use shatter::output::report::force_displacement_figure;
use shatter::output::{CrushWriter, VtkSeries, write_params, write_summary};
use shatter::sample::orientation::parse_orientation;

use super::runs::{Kind, observation_steps, obtain_sample, write_run_end};
use super::sample::{CrystallineArgs, VtkArgs, load_params};

#[derive(Args)]
pub struct CrushArgs {
    /// Read the sample from this folder (particles.csv, bonds.csv) instead of generating one.
    #[arg(long, conflicts_with = "kind")]
    sample: Option<PathBuf>,
    /// Sample to generate when no --sample folder is given.
    #[arg(long, value_enum, default_value = "crystalline")]
    kind: Kind,
    #[command(flatten)]
    generator: CrystallineArgs,
    /// Generator seed of an amorphous or multiphase sample (the sample, not the realization).
    #[arg(long, default_value_t = 1)]
    sample_seed: u64,
    /// Realization seed: draws the Weibull breaking thresholds.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Rotation "rx,ry,rz" (degrees about fixed axes) applied to the sample before the test;
    /// the platens load it along z.
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    orientation: String,
    /// Speed of the upper platen, m/s.
    #[arg(long, default_value_t = DEFAULT_SPEED_M_S, allow_negative_numbers = true)]
    speed_m_s: f64,
    /// End the test at this travel of the upper platen, mm (default: a tenth of the sample's
    /// height).
    #[arg(long, allow_negative_numbers = true)]
    max_displacement_mm: Option<f64>,
    /// End the test once the force has fallen below this fraction of its peak (0: only the
    /// maximum displacement ends it).
    #[arg(long, default_value_t = DEFAULT_STOP_FORCE_FRACTION, allow_negative_numbers = true)]
    stop_force_fraction: f64,
    /// The paper's viscous friction at the platens instead of static friction (a tangential
    /// spring capped by Coulomb's law): the sample may then tilt or slide out whole.
    #[arg(long)]
    viscous_friction: bool,
    /// Write a crush.csv row every this many steps.
    #[arg(long, default_value_t = 100)]
    every: u64,
    /// Write a ParaView snapshot (OUT/vtk/*.vtu, shatter.pvd) every this many simulated us;
    /// the initial and final states are always written.
    #[arg(long, allow_negative_numbers = true)]
    snapshot_every_us: Option<f64>,
    #[command(flatten)]
    vtk: VtkArgs,
    /// Output folder: new, empty, or an earlier crushing test's (replaced whole).
    #[arg(long, short, default_value = "runs/crush")]
    out: PathBuf,
    /// Replace the output folder's contents even if they are not an earlier crushing test.
    #[arg(long)]
    overwrite: bool,
}

pub fn run(a: CrushArgs) -> anyhow::Result<()> {
    let mut params = load_params(&a.generator.params)?;
    a.vtk.apply(&mut params);
    anyhow::ensure!(a.every >= 1, "--every 0 is invalid: expected at least 1");
    let settings = CrushSettings {
        speed_m_s: a.speed_m_s,
        max_displacement_m: a.max_displacement_mm.map(|d| d * 1e-3),
        stop_force_fraction: a.stop_force_fraction,
        static_friction: !a.viscous_friction,
    };
    settings.validate()?;
    let early = folder::claim_existing(&a.out, FolderCommand::Crush, a.overwrite)
        .with_context(|| format!("preparing the output folder {}", a.out.display()))?;
    if let Some(line) = early
        .as_ref()
        .and_then(|c| c.notice(&a.out, FolderCommand::Crush))
    {
        eprintln!("{line}");
    }
    let (sample, source) = obtain_sample(&a.sample, a.kind, &a.generator, a.sample_seed, &params)?;
    let orientation = parse_orientation(&a.orientation)?;
    let mut crush = Crush::prepare(&sample, &params, settings, orientation, a.seed)?;
    let (snapshot_every, observe_every) =
        observation_steps(a.snapshot_every_us, params.run.time_step_s, a.every)?;
    // From here on, a run that fails leaves no summary.json.
    if early.is_none() {
        folder::claim(&a.out, FolderCommand::Crush, a.overwrite)
            .with_context(|| format!("preparing the output folder {}", a.out.display()))?;
    }
    write_params(&a.out, &crush.sim.params)?;
    let mut rows = CrushWriter::create(&a.out)?;
    let mut vtk = VtkSeries::create(
        &a.out.join("vtk"),
        &sample,
        &crush.sim.particles.x,
        params.output.vtk_encoding,
    )?;
    let mut row_time = None;

    let bar = progress_bar(crush.max_displacement);
    bar.set_message(format!(
        "{} particles, {} bonds, V = {} m/s",
        sample.len(),
        sample.bonds.len(),
        a.speed_m_s
    ));
    let start = Instant::now();
    let outcome = crush.run(observe_every, |sim, row| {
        bar.set_position((row.displacement * 1e9).round() as u64);
        bar.set_message(format!(
            "F = {:.4e} N, broken bonds {}",
            row.force_top, row.thermo.broken_bonds
        ));
        let last = !sim.steps.is_multiple_of(observe_every);
        if sim.steps.is_multiple_of(a.every) || last {
            rows.write(row)?;
            row_time = Some(sim.time);
        }
        if snapshot_every.is_some_and(|s| sim.steps.is_multiple_of(s)) {
            vtk.write(sim)?;
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();

    let sim = &crush.sim;
    if row_time != Some(sim.time) {
        rows.write(&outcome.last)?;
    }
    write_run_end(&a.out, sim, &mut vtk, &outcome.fragments)?;
    let peak = &outcome.peak;
    force_displacement_figure(&a.out, (peak.displacement, peak.force))?;
    let summary = crush.summary(&outcome, source, a.orientation.clone(), wall);
    write_summary(&a.out, &summary)?;
    if outcome.end == CrushEnd::GaveWay {
        eprintln!(
            "warning: the sample gave way whole at {:.4} mm of travel (the force fell below {} of \
             its peak with no bond broken since): it tilted or slid between the platens, and \
             its peak force is no breakage force; see docs/model-notes.md, \"Crushing between \
             platens\"",
            outcome.last.displacement * 1e3,
            summary.stop_force_fraction
        );
    }
    say!(
        "{} particles, {} bonds, V = {} m/s: peak force {:.4e} N at {:.4} mm, work to the peak \
         {:.4e} J; {} bonds broken ({:.2}%), {} fragments, m_1st/M = {:.4}; {} steps, \
         loading {:.0}x the wave transit ({}), {:.1} s wall -> {}",
        summary.n_particles,
        summary.n_bonds,
        summary.speed_m_s,
        summary.peak_force_n,
        summary.displacement_at_peak_m * 1e3,
        summary.work_to_peak_j,
        summary.broken_bonds,
        100.0 * summary.broken_fraction,
        summary.n_fragments,
        summary.largest_fragment_mass_fraction,
        summary.steps,
        summary.loading_to_transit_ratio,
        summary.end_reason,
        wall,
        a.out.display()
    );
    Ok(())
}

/// A bar over the platen's travel (nm) on a terminal; hidden otherwise.
fn progress_bar(max_displacement_m: f64) -> ProgressBar {
    let bar = ProgressBar::new((max_displacement_m * 1e9).round() as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] travel {pos} nm / {len} nm  {msg}",
        )
        .expect("valid template"),
    );
    bar
}
