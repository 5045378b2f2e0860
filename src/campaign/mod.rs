//! Ensemble campaigns: samples x energies x realizations (impacts) or samples x realizations
//! (crushing tests), run in parallel, stored in SQLite, resumable, splittable into shards.
//!
//! The steps, in order:
//! 1. [`Prepared::load`] reads the campaign file ([`spec`]), its parameters, and makes every
//!    sample ([`samples`]); anything wrong stops here, before a file is written. Resuming,
//!    [`Prepared::load_resuming`] reads the samples back from the results folder instead.
//! 2. [`Prepared::open_results`] creates (or, for the same campaign, reopens) the results
//!    folder, locked for as long as the campaign holds it ([`ResultsFolder`]):
//!    `campaign.sqlite` ([`db`]), a copy of the campaign file (`campaign.toml`), the
//!    resolved parameters (`params.toml`), and each sample as a sample folder with the resolved
//!    parameters of its runs (`samples/<name>/{particles.csv, bonds.csv, params.toml}`). On
//!    resume, a sample folder whose content no longer hashes to the stored hash, or whose
//!    `params.toml` is not its runs' parameters, is rewritten.
//! 3. [`Prepared::pending`] lists the runs of the shard not yet stored ([`plan`]).
//! 4. [`runner::execute`] runs them; the caller commits each finished run.
//!
//! A run's seed is [`hash::run_seed`] of (base seed, sample name, energy, realization), so any
//! run can be repeated alone:
//! `shatter impact --sample DIR/samples/NAME --params DIR/samples/NAME/params.toml
//! --energy-j K --seed SEED --orientation O` gives the stored results (`shatter crush` with the
//! sample's `speed_m_s`, `stop_force_fraction` and `max_displacement_mm` for a crushing test,
//! whose energy is 0). Failed runs stay stored
//! as failed and are not retried on resume unless asked (`retry_failed`).

pub mod db;
pub mod energies;
pub mod export;
pub mod hash;
pub mod plan;
pub mod runner;
pub mod samples;
pub mod spec;

use std::fs::{File, TryLockError};
use std::path::{Path, PathBuf};

pub use db::{CampaignDb, DB_FILE, load_records};
pub use plan::{PlannedRun, Shard};
pub use spec::Campaign;

use db::{CampaignRow, SampleRow};
use samples::PreparedSample;

use crate::output::folder::{self, Claimed};
use crate::output::{params_text, write_params};
use crate::sample::io;
use crate::{Error, Result};

/// A campaign with its samples made and its runs listed, ready to run.
pub struct Prepared {
    /// The resolved campaign.
    pub campaign: Campaign,
    /// Its samples, in the order of [`Campaign::samples`].
    pub samples: Vec<PreparedSample>,
    /// The sorted run list of the whole campaign.
    pub runs: Vec<PlannedRun>,
    /// Hex fingerprint: a hash of the resolved campaign (parameters included) and of every
    /// sample's content. Two folders hold the same campaign exactly when it is equal.
    pub fingerprint: String,
    /// The campaign file's text, as read.
    pub spec_text: String,
    /// The samples were read from the results folder of this campaign, not made again.
    pub samples_reused: bool,
}

impl Prepared {
    /// Reads the campaign file at `path` and makes its samples (step 1).
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_resuming(path, None)
    }

    /// [`Self::load`], but where the results folder `out` already holds this campaign (the
    /// same resolved campaign, and each sample folder's content the stored hash), its samples
    /// are read from there instead of made again: a paper-size amorphous sample takes minutes
    /// to make. Anything else (no folder, another campaign, a damaged sample) makes them.
    pub fn load_resuming(path: &Path, out: Option<&Path>) -> Result<Self> {
        let spec_text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let campaign = Campaign::from_toml_str(&spec_text, path)?;
        let stored = out.and_then(|out| stored_samples(&campaign, out));
        let samples_reused = stored.is_some();
        let samples = match stored {
            Some(s) => s,
            None => samples::prepare_all(&campaign, path)?,
        };
        let runs = plan::plan(&campaign);
        let fingerprint = fingerprint(&campaign, &samples);
        Ok(Self {
            campaign,
            samples,
            runs,
            fingerprint,
            spec_text,
            samples_reused,
        })
    }

    /// Creates or reopens the results folder `out` (step 2). `overwrite` allows a folder that
    /// holds something other than a campaign's results to be cleared first.
    pub fn open_results(&self, out: &Path, overwrite: bool) -> Result<ResultsFolder> {
        let claimed = folder::claim_campaign(out, overwrite)?;
        let lock = lock_folder(out)?;
        let c = &self.campaign;
        let row = CampaignRow {
            fingerprint: self.fingerprint.clone(),
            spec_toml: c.to_toml_string(),
            params_toml: c.params.to_toml_string(),
            run_count: self.runs.len(),
        };
        let sample_rows: Vec<SampleRow> = c
            .samples
            .iter()
            .zip(&self.samples)
            .map(|(s, p)| SampleRow {
                name: s.name.clone(),
                kind: s.kind.clone(),
                source: p.description.clone(),
                n_particles: p.sample.len(),
                n_bonds: p.sample.bonds.len(),
                content_hash: hash::hex(p.hash),
                params_toml: s.params.to_toml_string(),
            })
            .collect();
        let db = CampaignDb::create_or_resume(&out.join(DB_FILE), &row, &sample_rows)?;
        write_if_missing(&out.join("campaign.toml"), &self.spec_text)?;
        if !out.join("params.toml").exists() {
            write_params(out, &c.params)?;
        }
        let mut rewritten = Vec::new();
        for (s, p) in c.samples.iter().zip(&self.samples) {
            let dir = out.join("samples").join(&s.name);
            if dir.is_dir() {
                let params = std::fs::read_to_string(dir.join("params.toml"));
                let intact = params.is_ok_and(|t| t == params_text(&s.params))
                    && io::read_sample(&dir).is_ok_and(|read| hash::sample_hash(&read) == p.hash);
                if intact {
                    continue;
                }
                std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
                rewritten.push(s.name.clone());
            }
            // Written under a temporary name and renamed, so a kill leaves no half folder.
            let tmp = out.join("samples").join(format!(".{}.partial", s.name));
            io::write_sample(&p.sample, &tmp)?;
            write_params(&tmp, &s.params)?;
            std::fs::rename(&tmp, &dir).map_err(|e| Error::io(&dir, e))?;
        }
        Ok(ResultsFolder {
            db,
            claimed,
            rewritten,
            _lock: lock,
        })
    }

    /// The runs of `shard` not yet in `db`; with `retry_failed`, failed runs are listed again
    /// (step 3).
    pub fn pending(
        &self,
        db: &CampaignDb,
        shard: Shard,
        retry_failed: bool,
    ) -> Result<Vec<PlannedRun>> {
        let stored = db.stored_runs()?;
        Ok(self
            .runs
            .iter()
            .filter(|r| shard.contains(r.index))
            .filter(|r| {
                let key = (
                    self.campaign.samples[r.sample].name.clone(),
                    r.energy_j.to_bits(),
                    r.realization,
                );
                match stored.get(&key) {
                    None => true,
                    Some(&ok) => retry_failed && !ok,
                }
            })
            .cloned()
            .collect())
    }

    /// The `shatter impact` (or `shatter crush`) command that repeats `run` alone in results
    /// folder `out`.
    pub fn rerun_command(&self, out: &Path, run: &PlannedRun) -> String {
        let s = &self.campaign.samples[run.sample];
        let dir: PathBuf = out.join("samples").join(&s.name);
        let common = format!(
            "--sample {} --params {} --seed {} --orientation '{}'",
            dir.display(),
            dir.join("params.toml").display(),
            run.seed,
            s.orientation
        );
        match &s.crush {
            None => {
                let angle = if s.angle_deg > 0.0 {
                    format!(" --angle-deg {}", s.angle_deg)
                } else {
                    String::new()
                };
                format!("shatter impact {common} --energy-j {}{angle}", run.energy_j)
            }
            Some(c) => {
                let travel = c
                    .max_displacement_mm
                    .map(|d| format!(" --max-displacement-mm {d}"))
                    .unwrap_or_default();
                format!(
                    "shatter crush {common} --speed-m-s {} --stop-force-fraction {}{travel}",
                    c.speed_m_s, c.stop_force_fraction
                )
            }
        }
    }
}

/// An open results folder: its database, held under the folder's lock until dropped.
pub struct ResultsFolder {
    /// The campaign database.
    pub db: CampaignDb,
    /// What the folder held before ([`Claimed::Resumed`] for a campaign resumed).
    pub claimed: Claimed,
    /// Samples whose folders were damaged and have been written again.
    pub rewritten: Vec<String>,
    _lock: File,
}

/// The lock file that one `shatter campaign` at a time holds in its results folder.
pub const LOCK_FILE: &str = "campaign.lock";

/// Takes the folder's lock (an advisory lock that ends with its process, so a killed campaign
/// leaves none behind); an error when another campaign holds it.
pub fn lock_folder(out: &Path) -> Result<File> {
    let path = out.join(LOCK_FILE);
    let file = File::create(&path).map_err(|e| Error::io(&path, e))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(TryLockError::WouldBlock) => Err(Error::InvalidInput(format!(
            "another `shatter campaign` is writing into {} (it holds {}): wait for it to end, \
             or give this one another --out (shards of one campaign run in their own folders \
             and are merged with `shatter campaign merge`)",
            out.display(),
            path.display()
        ))),
        Err(TryLockError::Error(e)) => Err(Error::io(&path, e)),
    }
}

/// The samples of `campaign` as its results folder `out` stores them, if the folder's database
/// holds this very campaign and every sample folder reads back to its stored content hash.
fn stored_samples(campaign: &Campaign, out: &Path) -> Option<Vec<PreparedSample>> {
    let path = out.join(DB_FILE);
    if !path.is_file() {
        return None;
    }
    let db = CampaignDb::open(&path).ok()?;
    if db.campaign().ok()?.spec_toml != campaign.to_toml_string() {
        return None;
    }
    let rows = db::read_samples(&db).ok()?;
    campaign
        .samples
        .iter()
        .map(|s| {
            let row = rows.iter().find(|r| r.name == s.name)?;
            let sample = io::read_sample(&out.join("samples").join(&s.name)).ok()?;
            let hash = hash::sample_hash(&sample);
            (hash::hex(hash) == row.content_hash).then(|| PreparedSample {
                sample,
                description: row.source.clone(),
                hash,
            })
        })
        .collect()
}

fn write_if_missing(path: &Path, text: &str) -> Result<()> {
    if path.exists() {
        return Ok(());
    }
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// The campaign fingerprint: `h = fnv1a64(resolved campaign TOML)`, then
/// `h = splitmix64(h ^ sample_hash)` for each sample in order, as 16 hex digits.
pub fn fingerprint(c: &Campaign, samples: &[PreparedSample]) -> String {
    let h = samples
        .iter()
        .fold(hash::fnv1a64(c.to_toml_string().as_bytes()), |h, s| {
            hash::splitmix64(h ^ s.hash)
        });
    hash::hex(h)
}
