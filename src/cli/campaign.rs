//! `shatter campaign`: run (or resume) a campaign; `shatter campaign merge`: merge shards;
//! `shatter export`: the database as CSV.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use shatter::campaign::runner::RunSummary;
use shatter::campaign::spec::Test;
use shatter::campaign::{DB_FILE, Prepared, Shard, db, export, runner};
use shatter::output::folder::FolderCommand;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct CampaignArgs {
    #[command(subcommand)]
    command: Option<CampaignCommand>,
    /// Campaign file (TOML): samples, energies, realizations, base seed, parameters.
    #[arg(required = true)]
    spec: Option<PathBuf>,
    /// Results folder (campaign.sqlite, campaign.toml, params.toml, samples/).
    #[arg(long, short, required = true)]
    out: Option<PathBuf>,
    /// Run only shard I of N: the runs whose index in the sorted run list is I modulo N.
    #[arg(long, default_value = "0/1")]
    shard: Shard,
    /// Run again the runs stored as failed (they are kept as failed otherwise).
    #[arg(long)]
    retry_failed: bool,
    /// Clear the results folder first when it holds something other than a campaign's results.
    #[arg(long)]
    overwrite: bool,
}

#[derive(Subcommand)]
enum CampaignCommand {
    /// Merge the databases of shard folders of one campaign into the folder OUT.
    Merge {
        /// Output results folder (created, or extended when it holds the same campaign).
        out: PathBuf,
        /// Shard results folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
}

#[derive(Args)]
pub struct ExportArgs {
    /// Results folder of a campaign: writes runs.csv, fragments.csv and breaks.csv into it.
    dir: PathBuf,
}

pub fn run(a: CampaignArgs, threads: usize) -> anyhow::Result<()> {
    if let Some(CampaignCommand::Merge { out, shards }) = a.command {
        // The merged folder is a campaign folder like any other: checked by the same rule,
        // locked while the merge writes it, and marked once it holds the merged campaign.
        shatter::output::folder::check(&out, FolderCommand::Campaign, false)
            .with_context(|| format!("checking the merge folder {}", out.display()))?;
        let _lock = match out.exists() {
            true => Some(shatter::campaign::lock_folder(&out)?),
            false => None,
        };
        let r = db::merge(&out, &shards)?;
        shatter::output::folder::claim_campaign(&out, false)?;
        say!(
            "merged {} folders into {}: {} runs added, {} failed runs replaced, {} duplicates left out",
            shards.len(),
            out.join(DB_FILE).display(),
            r.added,
            r.replaced,
            r.duplicates
        );
        return Ok(());
    }
    let (spec, out) = (
        a.spec.expect("clap requires SPEC"),
        a.out.expect("clap requires --out"),
    );
    // The folder is checked before the samples are made, which may take minutes.
    shatter::output::folder::check(&out, FolderCommand::Campaign, a.overwrite)?;
    let prepared = Prepared::load_resuming(&spec, (!a.overwrite).then_some(out.as_path()))?;
    if prepared.samples_reused {
        eprintln!(
            "samples read from {} (this campaign, resumed), not made again",
            out.join("samples").display()
        );
    }
    let folder = prepared
        .open_results(&out, a.overwrite)
        .with_context(|| format!("opening the results folder {}", out.display()))?;
    if let Some(line) = folder.claimed.notice(&out, FolderCommand::Campaign) {
        eprintln!("{line}");
    }
    for name in &folder.rewritten {
        eprintln!(
            "sample folder {} was damaged (its files no longer match the stored sample and its \
             runs' parameters): written again",
            out.join("samples").join(name).display()
        );
    }
    let mut store = folder.db;
    let pending = prepared.pending(&store, a.shard, a.retry_failed)?;
    let in_shard = prepared
        .runs
        .iter()
        .filter(|r| a.shard.contains(r.index))
        .count();
    say!(
        "campaign {}: {} runs, shard {}/{} holds {}, {} to run on {} threads -> {}",
        prepared.fingerprint,
        prepared.runs.len(),
        a.shard.index,
        a.shard.count,
        in_shard,
        pending.len(),
        threads,
        out.display()
    );
    let on_terminal = std::io::stderr().is_terminal();
    let bar = progress_bar(pending.len() as u64, on_terminal);
    let start = Instant::now();
    let (mut finished, mut failed) = (0usize, 0usize);
    let retry = a.retry_failed;
    runner::execute(
        &prepared.campaign,
        &prepared.samples,
        &pending,
        threads,
        |done| {
            store.insert(&done, retry)?;
            finished += 1;
            let what = match done.test {
                Test::Impact => format!(
                    "sample {} K = {} J realization {} seed {}",
                    done.sample, done.energy_j, done.realization, done.seed
                ),
                Test::Crush => format!(
                    "sample {} crushing test {} seed {}",
                    done.sample, done.realization, done.seed
                ),
            };
            match &done.result {
                Err(e) => {
                    failed += 1;
                    let again = prepared.rerun_command(&out, &prepared.runs[done.run_index]);
                    bar.suspend(|| {
                        eprintln!("run failed (recorded): {what}: {e}\n  repeat it alone: {again}")
                    });
                }
                // Off a terminal (a batch job's log) each run gets a line instead of the bar.
                Ok(r) if !on_terminal => {
                    let peak = match &r.summary {
                        RunSummary::Crush(c) => {
                            format!("peak force {:.4e} N ({}), ", c.peak_force_n, c.end_reason)
                        }
                        RunSummary::Impact(_) => String::new(),
                    };
                    eprintln!(
                        "[{finished}/{}] {what}: {peak}m_1st/M = {:.4}, {} broken bonds, {:.1} s",
                        pending.len(),
                        r.summary.largest_fragment_mass_fraction(),
                        r.summary.broken_bonds(),
                        r.summary.wall_time_s()
                    )
                }
                Ok(_) => {}
            }
            bar.set_message(format!("{failed} failed"));
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    let (ok, bad) = store.counts()?;
    say!(
        "ran {} runs ({} failed) in {:.1} s; {} holds {} ok and {} failed of {} runs",
        pending.len(),
        failed,
        start.elapsed().as_secs_f64(),
        store.path().display(),
        ok,
        bad,
        prepared.runs.len()
    );
    drop(store);
    if ok == 0 && bad == 0 {
        // A shard with no run of its own (more shards than runs): nothing to analyze yet.
        say!("no run stored yet: nothing to analyze");
        return Ok(());
    }
    let analyzed = analyze(AnalyzeArgs { dir: out.clone() });
    anyhow::ensure!(
        bad == 0,
        "{bad} of the campaign's runs failed (they are stored as failed; the messages above say \
         why): fix the cause and run again with --retry-failed"
    );
    analyzed
}

#[derive(Args)]
pub struct AnalyzeArgs {
    /// Results folder of a campaign: reads campaign.sqlite, writes analysis/ (analysis.json,
    /// CSV tables, PNG and SVG figures).
    dir: PathBuf,
}

/// `shatter analyze DIR`: the ensemble statistics of every sample of a campaign.
pub fn analyze(a: AnalyzeArgs) -> anyhow::Result<()> {
    let db_path = a.dir.join(DB_FILE);
    anyhow::ensure!(
        db_path.is_file(),
        "{} is not a campaign results folder: {} is missing",
        a.dir.display(),
        db_path.display()
    );
    let (ok, failed) = db::CampaignDb::open(&db_path)?.counts()?;
    anyhow::ensure!(
        ok > 0,
        "{} holds no successful run to analyze ({failed} failed): see why with `shatter export {}` \
         (runs.csv, its error column)",
        db_path.display(),
        a.dir.display()
    );
    let records = db::load_records(&db_path)?;
    let out = a.dir.join("analysis");
    let analysis = shatter::analysis::write_analysis(&records, &out)
        .with_context(|| format!("writing the analysis into {}", out.display()))?;
    for s in &analysis.samples {
        let result = match (&s.strength, &s.critical_energy) {
            (Some(st), _) => match st.weibull.ok() {
                Some(w) => format!(
                    "{} broke: Weibull F_0 = {:.4e} +- {:.2e} N, m = {:.2} +- {:.2}",
                    st.breakages, w.scale_n, w.scale_se_n, w.modulus, w.modulus_se
                ),
                None => format!("{} broke: no Weibull fit", st.breakages),
            },
            (None, Some(k)) => format!("K_c = {:.1} +- {:.1} J", k.kc_j, k.uncertainty_j),
            (None, None) => "K_c not determined".into(),
        };
        say!("{} ({}): {} runs, {result}", s.sample, s.kind, s.runs);
    }
    for n in &analysis.notes {
        say!("note: {n}");
    }
    say!("{} files -> {}", analysis.files.len(), out.display());
    Ok(())
}

pub fn export(a: ExportArgs) -> anyhow::Result<()> {
    for (path, rows) in export::export(&a.dir)? {
        say!("{rows} rows -> {}", path.display());
    }
    Ok(())
}

/// A bar over runs on a terminal; hidden otherwise.
fn progress_bar(runs: u64, on_terminal: bool) -> ProgressBar {
    let bar = ProgressBar::new(runs);
    if !on_terminal {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs, {msg}, ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_message("0 failed");
    bar
}
