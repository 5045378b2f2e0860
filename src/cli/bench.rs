//! `shatter bench`: cost per bond-step and per particle-step of impact simulations.
//!
//! For each radius, an hcp sphere (Table I parameters) is fired at the plate and stepped a fixed
//! number of steps from the first contact on; the wall time of those steps is divided by
//! steps x bonds and steps x particles. Each thread count runs the same steps, so the ratios
//! between them are measured on the same machine in the same run.

use std::time::Instant;

use clap::Args;
use glam::DQuat;

use shatter::dem::StageTimes;
use shatter::impact::{Impact, ImpactSpeed};
use shatter::params::Params;
use shatter::sample::crystalline::hcp_sphere;

#[derive(Args)]
pub struct BenchArgs {
    /// Sample radii, mm (12.7 is the paper's ~97,000-particle sphere).
    #[arg(long, value_delimiter = ',', default_values_t = [5.9, 12.7])]
    radius_mm: Vec<f64>,
    /// Steps timed per case.
    #[arg(long, default_value_t = 500)]
    steps: u64,
    /// Thread counts to compare.
    #[arg(long, value_delimiter = ',', default_values_t = [1, 2])]
    threads: Vec<usize>,
    /// Impact velocity, m/s.
    #[arg(long, default_value_t = 80.0)]
    velocity_m_s: f64,
    /// Time step, s.
    #[arg(long, default_value_t = 1e-8)]
    time_step_s: f64,
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.steps > 0, "--steps must be at least 1");
    let mut params = Params::default();
    params.run.time_step_s = a.time_step_s;
    println!(
        "{:>9} {:>9} {:>9} {:>7} {:>7} {:>10} {:>12} {:>10} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "radius_mm",
        "particles",
        "bonds",
        "threads",
        "steps",
        "wall_s",
        "ns/bond-step",
        "ns/part-st",
        "bonds%",
        "contact%",
        "gather%",
        "integr%",
        "neigh%",
        "breaks%",
        "rebuilds"
    );
    for &r in &a.radius_mm {
        let sample = hcp_sphere(r * 1e-3, params.elements.diameter_m, DQuat::IDENTITY)?;
        for &threads in &a.threads {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            let (wall, t, n_p, n_b) = pool.install(|| -> anyhow::Result<_> {
                let mut imp = Impact::prepare(
                    &sample,
                    &params,
                    ImpactSpeed::Velocity(a.velocity_m_s),
                    DQuat::IDENTITY,
                    1,
                )?;
                while imp.sim.first_contact.is_none() {
                    imp.sim.step();
                }
                imp.sim.timers = StageTimes::default();
                let start = Instant::now();
                for _ in 0..a.steps {
                    imp.sim.step();
                }
                let wall = start.elapsed().as_secs_f64();
                Ok((
                    wall,
                    imp.sim.timers,
                    imp.sim.particles.len(),
                    imp.sim.n_bonds_initial,
                ))
            })?;
            let per = 1e9 * wall / a.steps as f64;
            let pct = |x: f64| 100.0 * x / wall;
            println!(
                "{:>9} {:>9} {:>9} {:>7} {:>7} {:>10.3} {:>12.2} {:>10.2} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8}",
                r,
                n_p,
                n_b,
                threads,
                a.steps,
                wall,
                per / n_b as f64,
                per / n_p as f64,
                pct(t.bonds),
                pct(t.contacts),
                pct(t.gather),
                pct(t.integrate),
                pct(t.neighbors),
                pct(t.breaks),
                t.rebuilds
            );
        }
    }
    Ok(())
}
