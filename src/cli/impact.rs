//! `shatter impact`: one impact, written to a run folder.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use shatter::impact::{Impact, ImpactSpeed};
use shatter::output::folder::{self, FolderCommand};
use shatter::output::{ThermoWriter, VtkSeries, write_params, write_summary};
use shatter::sample::orientation::parse_orientation;

use super::runs::{Kind, observation_steps, obtain_sample, write_run_end};
use super::sample::{CrystallineArgs, VtkArgs, load_params};

#[derive(Args)]
pub struct ImpactArgs {
    /// Read the sample from this folder (particles.csv, bonds.csv) instead of generating one.
    #[arg(long, conflicts_with = "kind")]
    sample: Option<PathBuf>,
    /// Sample to generate when no --sample folder is given.
    #[arg(long, value_enum, default_value = "crystalline")]
    kind: Kind,
    #[command(flatten)]
    generator: CrystallineArgs,
    /// Collision energy K = M v^2 / 2, J.
    #[arg(long, conflicts_with = "velocity_m_s", allow_negative_numbers = true)]
    energy_j: Option<f64>,
    /// Impact velocity, m/s (default 120 when no energy is given).
    #[arg(long, allow_negative_numbers = true)]
    velocity_m_s: Option<f64>,
    /// Generator seed of an amorphous or multiphase sample (the sample, not the realization).
    #[arg(long, default_value_t = 1)]
    sample_seed: u64,
    /// Realization seed: draws the Weibull breaking thresholds.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Angle of the velocity from the plate normal, degrees, tilted towards +x (0 = head-on);
    /// the speed or energy is that of the whole velocity.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    angle_deg: f64,
    /// Rotation "rx,ry,rz" (degrees about fixed axes) applied to the sample before impact.
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    orientation: String,
    /// Maximum simulated time, us (overrides run.max_time_s).
    #[arg(long, allow_negative_numbers = true)]
    max_time_us: Option<f64>,
    /// Write a thermo.csv row every this many steps.
    #[arg(long, default_value_t = 100)]
    thermo_every: u64,
    /// Write a ParaView snapshot (OUT/vtk/*.vtu, shatter.pvd) every this many simulated us;
    /// the initial and final states are always written.
    #[arg(long, allow_negative_numbers = true)]
    snapshot_every_us: Option<f64>,
    #[command(flatten)]
    vtk: VtkArgs,
    /// Output folder: new, empty, or an earlier impact run's (replaced whole).
    #[arg(long, short, default_value = "runs/impact")]
    out: PathBuf,
    /// Replace the output folder's contents even if they are not an earlier impact run.
    #[arg(long)]
    overwrite: bool,
}

pub fn run(a: ImpactArgs) -> anyhow::Result<()> {
    let mut params = load_params(&a.generator.params)?;
    a.vtk.apply(&mut params);
    if let Some(t) = a.max_time_us {
        anyhow::ensure!(
            t.is_finite() && t > 0.0,
            "--max-time-us {t} is invalid: expected a finite number > 0"
        );
        params.run.max_time_s = t * 1e-6;
    }
    anyhow::ensure!(
        a.thermo_every >= 1,
        "--thermo-every 0 is invalid: expected at least 1"
    );
    // An earlier result goes at once, so a run refused below leaves none behind; a new folder
    // is made only once the input is accepted.
    let early = folder::claim_existing(&a.out, FolderCommand::Impact, a.overwrite)
        .with_context(|| format!("preparing the output folder {}", a.out.display()))?;
    if let Some(line) = early
        .as_ref()
        .and_then(|c| c.notice(&a.out, FolderCommand::Impact))
    {
        eprintln!("{line}");
    }
    let (sample, source) = obtain_sample(&a.sample, a.kind, &a.generator, a.sample_seed, &params)?;
    let orientation = parse_orientation(&a.orientation)?;
    let speed = match (a.energy_j, a.velocity_m_s) {
        (Some(k), _) => ImpactSpeed::Energy(k),
        (None, Some(v)) => ImpactSpeed::Velocity(v),
        (None, None) => ImpactSpeed::Velocity(120.0),
    };
    let mut impact = Impact::prepare(&sample, &params, speed, orientation, a.seed)?;
    impact.aim(a.angle_deg)?;
    let (snapshot_every, observe_every) =
        observation_steps(a.snapshot_every_us, params.run.time_step_s, a.thermo_every)?;
    // From here on, a run that fails leaves no summary.json.
    if early.is_none() {
        folder::claim(&a.out, FolderCommand::Impact, a.overwrite)
            .with_context(|| format!("preparing the output folder {}", a.out.display()))?;
    }
    write_params(&a.out, &impact.sim.params)?;
    let mut thermo = ThermoWriter::create(&a.out)?;
    let mut vtk = VtkSeries::create(
        &a.out.join("vtk"),
        &sample,
        &impact.sim.particles.x,
        params.output.vtk_encoding,
    )?;
    let mut thermo_time = None;

    let bar = progress_bar(params.run.max_time_s);
    bar.set_message(format!(
        "{} particles, {} bonds, v = {:.1} m/s",
        sample.len(),
        sample.bonds.len(),
        impact.velocity
    ));
    let start = Instant::now();
    let outcome = impact.run(observe_every, |sim, th| {
        bar.set_position((sim.time * 1e9).round() as u64);
        bar.set_message(format!("broken bonds {}", th.broken_bonds));
        // The run's last observation may fall between the intervals: always a thermo row.
        let last = !sim.steps.is_multiple_of(observe_every);
        if sim.steps.is_multiple_of(a.thermo_every) || last {
            thermo.write(th)?;
            thermo_time = Some(sim.time);
        }
        if snapshot_every.is_some_and(|s| sim.steps.is_multiple_of(s)) {
            vtk.write(sim)?;
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();

    let sim = &impact.sim;
    if thermo_time != Some(sim.time) {
        thermo.write(&outcome.final_thermo)?;
    }
    write_run_end(&a.out, sim, &mut vtk, &outcome.fragments)?;
    let summary = impact.summary(&outcome, source, a.orientation.clone(), wall);
    write_summary(&a.out, &summary)?;
    say!(
        "{} particles, {} bonds, K = {:.4} J (v = {:.2} m/s): {} bonds broken ({:.2}%), {} fragments, \
         m_1st/M = {:.4}, m21 = {:.4e}; {} steps, {:.1} us simulated ({}), {:.1} s wall -> {}",
        summary.n_particles,
        summary.n_bonds,
        summary.energy_j,
        summary.velocity_m_s,
        summary.broken_bonds,
        100.0 * summary.broken_fraction,
        summary.n_fragments,
        summary.largest_fragment_mass_fraction,
        summary.m21,
        summary.steps,
        summary.simulated_time_s * 1e6,
        summary.end_reason,
        wall,
        a.out.display()
    );
    Ok(())
}

/// A bar over simulated time (ns) on a terminal; hidden otherwise.
fn progress_bar(max_time_s: f64) -> ProgressBar {
    let bar = ProgressBar::new((max_time_s * 1e9).round() as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] t = {pos} ns / {len} ns  {msg}",
        )
        .expect("valid template"),
    );
    bar
}
