//! Running a campaign's impacts and crushing tests in parallel.
//!
//! `threads` worker threads each own a one-thread rayon pool and take the next pending run
//! from a shared counter, so every run is single-threaded (its results do not depend on
//! the thread count) and the cores are kept busy with whole runs. Finished runs go over a
//! channel to the calling thread, the single writer, which hands each to `on_finished` (the
//! database commits it in one transaction).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use super::plan::PlannedRun;
use super::samples::PreparedSample;
use super::spec::{Campaign, CrushSpec, SampleSpec, Test};
use crate::analysis::Fragment;
use crate::crush::{Crush, CrushSummary};
use crate::dem::BreakEvent;
use crate::impact::Summary;
use crate::impact::{Impact, ImpactSpeed};
use crate::sample::orientation::parse_orientation;
use crate::{Error, Result};

/// `thermo_every` of campaign runs: the energy and momentum are checked for divergence this
/// often, as `shatter impact` does by default.
pub const THERMO_EVERY: u64 = 100;

/// One fragment as the database keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FragmentRow {
    /// Particles in it.
    pub n_particles: usize,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Mass over the sample mass.
    pub mass_fraction: f64,
}

/// The `summary.json` record of a run: an impact's or a crushing test's.
#[derive(Debug, Clone)]
pub enum RunSummary {
    /// An impact.
    Impact(Summary),
    /// A crushing test.
    Crush(CrushSummary),
}

impl RunSummary {
    /// m_1st / M at the end.
    pub fn largest_fragment_mass_fraction(&self) -> f64 {
        match self {
            RunSummary::Impact(s) => s.largest_fragment_mass_fraction,
            RunSummary::Crush(s) => s.largest_fragment_mass_fraction,
        }
    }

    /// Bonds broken.
    pub fn broken_bonds(&self) -> usize {
        match self {
            RunSummary::Impact(s) => s.broken_bonds,
            RunSummary::Crush(s) => s.broken_bonds,
        }
    }

    /// Wall-clock time of the run, s.
    pub fn wall_time_s(&self) -> f64 {
        match self {
            RunSummary::Impact(s) => s.wall_time_s,
            RunSummary::Crush(s) => s.wall_time_s,
        }
    }
}

/// What a successful run produced.
#[derive(Debug, Clone)]
pub struct RunResults {
    /// Its `summary.json` record.
    pub summary: RunSummary,
    /// Fragments, largest first.
    pub fragments: Vec<FragmentRow>,
    /// Broken bonds, in the order they broke.
    pub breaks: Vec<BreakEvent>,
}

/// A finished run, successful or not.
#[derive(Debug, Clone)]
pub struct FinishedRun {
    /// Sample name.
    pub sample: String,
    /// Sample kind (`crystalline`, ..., `folder`).
    pub kind: String,
    /// `impact` or `crush`.
    pub test: Test,
    /// Collision energy K, J (0 for a crushing test).
    pub energy_j: f64,
    /// Realization, 0-based.
    pub realization: u32,
    /// Realization seed.
    pub seed: u64,
    /// Index in the campaign's sorted run list.
    pub run_index: usize,
    /// The results, or the error that stopped the run.
    pub result: std::result::Result<RunResults, String>,
}

/// The database's rows of a run's fragments.
fn fragment_rows(fragments: &[Fragment]) -> Vec<FragmentRow> {
    fragments
        .iter()
        .map(|f| FragmentRow {
            n_particles: f.particles.len(),
            mass_kg: f.mass,
            mass_fraction: f.mass_fraction,
        })
        .collect()
}

/// One impact at the run's energy.
fn impact(spec: &SampleSpec, sample: &PreparedSample, run: &PlannedRun) -> Result<RunResults> {
    let q = parse_orientation(&spec.orientation)?;
    let speed = ImpactSpeed::Energy(run.energy_j);
    let mut imp = Impact::prepare(&sample.sample, &spec.params, speed, q, run.seed)?;
    imp.aim(spec.angle_deg)?;
    let start = Instant::now();
    let outcome = imp.run(THERMO_EVERY, |_, _| Ok(()))?;
    let wall = start.elapsed().as_secs_f64();
    let summary = imp.summary(
        &outcome,
        sample.description.clone(),
        spec.orientation.clone(),
        wall,
    );
    Ok(RunResults {
        summary: RunSummary::Impact(summary),
        fragments: fragment_rows(&outcome.fragments),
        breaks: std::mem::take(&mut imp.sim.breaks),
    })
}

/// One crushing test, as `shatter crush` runs it.
fn crush(
    spec: &SampleSpec,
    loading: &CrushSpec,
    sample: &PreparedSample,
    run: &PlannedRun,
) -> Result<RunResults> {
    let q = parse_orientation(&spec.orientation)?;
    let mut test = Crush::prepare(
        &sample.sample,
        &spec.params,
        loading.settings(),
        q,
        run.seed,
    )?;
    let start = Instant::now();
    let outcome = test.run(THERMO_EVERY, |_, _| Ok(()))?;
    let wall = start.elapsed().as_secs_f64();
    let summary = test.summary(
        &outcome,
        sample.description.clone(),
        spec.orientation.clone(),
        wall,
    );
    Ok(RunResults {
        summary: RunSummary::Crush(summary),
        fragments: fragment_rows(&outcome.fragments),
        breaks: std::mem::take(&mut test.sim.breaks),
    })
}

/// Runs one run of the campaign, an impact or a crushing test (on the calling thread's rayon
/// pool).
pub fn run_one(spec: &SampleSpec, sample: &PreparedSample, run: &PlannedRun) -> FinishedRun {
    let attempt = || match &spec.crush {
        None => impact(spec, sample, run),
        Some(loading) => crush(spec, loading, sample, run),
    };
    let result = match catch_unwind(AssertUnwindSafe(attempt)) {
        Ok(Ok(r)) => Ok(r),
        Ok(Err(e)) => Err(error_chain(&e)),
        Err(panic) => Err(format!(
            "the run panicked: {}",
            panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("(no message)")
        )),
    };
    FinishedRun {
        sample: spec.name.clone(),
        kind: spec.kind.clone(),
        test: spec.test(),
        energy_j: run.energy_j,
        realization: run.realization,
        seed: run.seed,
        run_index: run.index,
        result,
    }
}

/// The error and its causes, ": "-separated.
fn error_chain(e: &Error) -> String {
    let mut text = e.to_string();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// Runs `runs` of `c` on `threads` workers; `on_finished` sees each finished run on the
/// calling thread, in the order they finish. An error from `on_finished` stops the campaign
/// once the runs in flight end, and is returned.
pub fn execute(
    c: &Campaign,
    samples: &[PreparedSample],
    runs: &[PlannedRun],
    threads: usize,
    mut on_finished: impl FnMut(FinishedRun) -> Result<()>,
) -> Result<()> {
    let workers = threads.clamp(1, runs.len().max(1));
    let pools = (0..workers)
        .map(|_| rayon::ThreadPoolBuilder::new().num_threads(1).build())
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| Error::InvalidInput(format!("cannot start the worker threads: {e}")))?;
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        for pool in &pools {
            let tx = tx.clone();
            let (next, stop) = (&next, &stop);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let Some(run) = runs.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    let done =
                        pool.install(|| run_one(&c.samples[run.sample], &samples[run.sample], run));
                    if tx.send(done).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for done in rx {
            if let Err(e) = on_finished(done) {
                stop.store(true, Ordering::Relaxed);
                return Err(e);
            }
        }
        Ok(())
    })
}
