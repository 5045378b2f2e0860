//! The results database `DIR/campaign.sqlite` (SQLite, WAL journal; layout in [`schema`]).
//!
//! Each finished run is committed in one transaction by a single writer, so a campaign killed
//! at any moment loses only its runs in flight; `UNIQUE (sample, energy_j, realization)` makes a
//! duplicated run an error rather than a second row. `synchronous = NORMAL`: a commit survives
//! the process being killed; only a power cut may lose the last commits (never corrupting the
//! file).

mod merge;
mod records;
pub mod schema;
#[cfg(test)]
mod tests;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rusqlite::{Connection, OptionalExtension, params, params_from_iter};

use super::runner::FinishedRun;
use crate::{Error, Result};

pub(crate) use merge::read_samples;
pub use merge::{MergeReport, merge};
pub use records::load_records;

/// The database file's name in a results folder.
pub const DB_FILE: &str = "campaign.sqlite";

/// The `campaign` row.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignRow {
    /// Hex fingerprint of the campaign.
    pub fingerprint: String,
    /// The resolved campaign, TOML.
    pub spec_toml: String,
    /// The resolved campaign parameters, TOML.
    pub params_toml: String,
    /// Runs in the whole campaign (all shards).
    pub run_count: usize,
}

/// A `samples` row.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRow {
    /// Name in the campaign.
    pub name: String,
    /// Kind.
    pub kind: String,
    /// Where it came from.
    pub source: String,
    /// Particles.
    pub n_particles: usize,
    /// Bonds.
    pub n_bonds: usize,
    /// Hex hash of its content.
    pub content_hash: String,
    /// The resolved parameters of its runs, TOML.
    pub params_toml: String,
}

/// Key of a run: sample name, energy (as f64 bits) and realization.
pub type RunKey = (String, u64, u32);

/// Adds the database path to rusqlite errors.
pub(crate) trait AtPath<T> {
    fn at(self, path: &Path) -> Result<T>;
}

impl<T> AtPath<T> for rusqlite::Result<T> {
    fn at(self, path: &Path) -> Result<T> {
        self.map_err(|source| Error::Database {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// An open campaign database.
pub struct CampaignDb {
    pub(crate) conn: Connection,
    path: PathBuf,
    /// The layout version of the file ([`schema::SCHEMA_VERSION`], or an older one still read).
    layout: i64,
}

impl CampaignDb {
    fn connect(path: &Path) -> Result<Self> {
        let conn = Connection::open(path).at(path)?;
        conn.pragma_update(None, "journal_mode", "WAL").at(path)?;
        conn.pragma_update(None, "synchronous", "NORMAL").at(path)?;
        conn.pragma_update(None, "foreign_keys", true).at(path)?;
        conn.busy_timeout(std::time::Duration::from_secs(30))
            .at(path)?;
        let mut db = Self {
            conn,
            path: path.to_path_buf(),
            layout: 0,
        };
        db.layout = db.check_version()?;
        db.add_missing_columns()?;
        Ok(db)
    }

    /// Adds the `runs` columns that a file of an earlier layout lacks
    /// ([`schema::ADDED_RUN_COLUMNS`]); a file of layout 2 or 3 is then of this layout (one of
    /// layout 1 still lacks the breaks' initial midpoints).
    fn add_missing_columns(&mut self) -> Result<()> {
        if self.layout == 0 || self.layout == schema::SCHEMA_VERSION {
            return Ok(());
        }
        let present: Vec<String> = {
            let mut st = self
                .conn
                .prepare("SELECT name FROM pragma_table_info('runs')")
                .at(&self.path)?;
            st.query_map([], |r| r.get(0))
                .at(&self.path)?
                .collect::<rusqlite::Result<_>>()
                .at(&self.path)?
        };
        let tx = self.conn.transaction().at(&self.path)?;
        for &name in schema::ADDED_RUN_COLUMNS {
            if present.iter().any(|p| p == name) {
                continue;
            }
            let sql = schema::RUN_COLUMNS
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, t)| *t)
                .expect("an added column is a run column");
            tx.execute_batch(&format!("ALTER TABLE runs ADD COLUMN {name} {sql};"))
                .at(&self.path)?;
            if name == "angle_deg" {
                tx.execute_batch("UPDATE runs SET angle_deg = 0 WHERE status = 'ok';")
                    .at(&self.path)?;
            }
        }
        let upgraded = self.layout != schema::SCHEMA_WITHOUT_INITIAL_MIDPOINTS;
        if upgraded {
            tx.pragma_update(None, "user_version", schema::SCHEMA_VERSION)
                .at(&self.path)?;
        }
        tx.commit().at(&self.path)?;
        if upgraded {
            self.layout = schema::SCHEMA_VERSION;
        }
        Ok(())
    }

    /// Opens an existing campaign database; an error names the path when there is none.
    pub fn open(path: &Path) -> Result<Self> {
        if !path.is_file() {
            return Err(Error::io(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no campaign database here: expected the --out folder of `shatter campaign`",
                ),
            ));
        }
        let db = Self::connect(path)?;
        db.check_integrity()?;
        db.campaign()?;
        Ok(db)
    }

    /// Creates the database for `campaign`, or opens it to resume when it holds the same
    /// campaign; a different fingerprint is refused with [`Error::CampaignMismatch`].
    pub fn create_or_resume(
        path: &Path,
        campaign: &CampaignRow,
        samples: &[SampleRow],
    ) -> Result<Self> {
        let mut db = Self::connect(path)?;
        db.require_current_layout("resumed")?;
        db.conn.execute_batch(&schema::create_sql()).at(path)?;
        let tx = db.conn.transaction().at(path)?;
        let stored: Option<String> = tx
            .query_row("SELECT fingerprint FROM campaign WHERE id = 1", [], |r| {
                r.get(0)
            })
            .optional()
            .at(path)?;
        match stored {
            Some(f) if f != campaign.fingerprint => {
                return Err(Error::CampaignMismatch {
                    path: path.to_path_buf(),
                    stored: f,
                    given: campaign.fingerprint.clone(),
                });
            }
            Some(_) => {}
            None => {
                insert_campaign(&tx, campaign, samples).at(path)?;
                tx.pragma_update(None, "user_version", schema::SCHEMA_VERSION)
                    .at(path)?;
            }
        }
        tx.commit().at(path)?;
        db.layout = schema::SCHEMA_VERSION;
        Ok(db)
    }

    /// SQLite's own check of the file (`PRAGMA quick_check`): an error that names this file
    /// when it is damaged.
    pub fn check_integrity(&self) -> Result<()> {
        let verdict: String = self
            .conn
            .pragma_query_value(None, "quick_check", |r| r.get(0))
            .at(&self.path)?;
        if verdict != "ok" {
            return Err(Error::InvalidInput(format!(
                "{} is damaged (SQLite's check: {verdict}); restore it from a shard or a copy",
                self.path.display()
            )));
        }
        Ok(())
    }

    /// The file's layout version; refuses one this build does not read (0: a new, empty file).
    fn check_version(&self) -> Result<i64> {
        let v: i64 = self
            .conn
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .at(&self.path)?;
        if ![
            0,
            schema::SCHEMA_WITHOUT_INITIAL_MIDPOINTS,
            schema::SCHEMA_WITHOUT_ANGLE,
            schema::SCHEMA_WITHOUT_CRUSH,
            schema::SCHEMA_VERSION,
        ]
        .contains(&v)
        {
            return Err(Error::InvalidInput(format!(
                "{}: database layout version {v} is not one this build reads (versions {} to {})",
                self.path.display(),
                schema::SCHEMA_WITHOUT_INITIAL_MIDPOINTS,
                schema::SCHEMA_VERSION
            )));
        }
        Ok(v)
    }

    /// Whether the `breaks` table holds the bonds' initial midpoints `x0, y0, z0`.
    pub fn has_initial_midpoints(&self) -> bool {
        self.layout != schema::SCHEMA_WITHOUT_INITIAL_MIDPOINTS
    }

    /// Refuses to write into a database of the older layout: its breaks lack the initial
    /// midpoints that every new row holds. `what` says what was asked ("resumed", "merged").
    pub(crate) fn require_current_layout(&self, what: &str) -> Result<()> {
        if self.has_initial_midpoints() {
            return Ok(());
        }
        Err(Error::InvalidInput(format!(
            "{}: database layout version {} records no initial midpoints of the broken bonds \
             (breaks.x0, y0, z0), which this build writes, so it cannot be {what}; `shatter \
             analyze` and `shatter export` still read it (without broken-bond maps); run the \
             campaign again into a new folder to record them",
            self.path.display(),
            self.layout
        )))
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The `campaign` row.
    pub fn campaign(&self) -> Result<CampaignRow> {
        self.conn
            .query_row(
                "SELECT fingerprint, spec_toml, params_toml, run_count FROM campaign WHERE id = 1",
                [],
                |r| {
                    Ok(CampaignRow {
                        fingerprint: r.get(0)?,
                        spec_toml: r.get(1)?,
                        params_toml: r.get(2)?,
                        run_count: r.get::<_, i64>(3)? as usize,
                    })
                },
            )
            .at(&self.path)
    }

    /// Every stored run's key and whether it succeeded.
    pub fn stored_runs(&self) -> Result<HashMap<RunKey, bool>> {
        let mut st = self
            .conn
            .prepare("SELECT sample, energy_j, realization, status FROM runs")
            .at(&self.path)?;
        let rows = st
            .query_map([], |r| {
                let key = (
                    r.get::<_, String>(0)?,
                    r.get::<_, f64>(1)?.to_bits(),
                    r.get(2)?,
                );
                Ok((key, r.get::<_, String>(3)? == "ok"))
            })
            .at(&self.path)?;
        rows.collect::<rusqlite::Result<_>>().at(&self.path)
    }

    /// Runs stored: (ok, failed).
    pub fn counts(&self) -> Result<(usize, usize)> {
        self.conn
            .query_row(
                "SELECT count(*) FILTER (WHERE status = 'ok'), \
                 count(*) FILTER (WHERE status = 'failed') FROM runs",
                [],
                |r| Ok((r.get::<_, i64>(0)? as usize, r.get::<_, i64>(1)? as usize)),
            )
            .at(&self.path)
    }

    /// Commits one finished run, its fragments and breaks, in one transaction. With
    /// `replace_failed`, a failed row of the same run is deleted first (`--retry-failed`); any
    /// other existing row of the same run makes this an error.
    pub fn insert(&mut self, run: &FinishedRun, replace_failed: bool) -> Result<()> {
        let path = self.path.clone();
        let tx = self.conn.transaction().at(&path)?;
        if replace_failed {
            tx.execute(
                "DELETE FROM runs WHERE sample = ?1 AND energy_j = ?2 AND realization = ?3 \
                 AND status = 'failed'",
                params![run.sample, run.energy_j, run.realization],
            )
            .at(&path)?;
        }
        let cols = schema::run_column_list();
        let marks = vec!["?"; schema::RUN_COLUMNS.len()].join(", ");
        tx.prepare_cached(&format!("INSERT INTO runs ({cols}) VALUES ({marks})"))
            .and_then(|mut st| st.execute(params_from_iter(schema::run_values(run))))
            .at(&path)?;
        let id = tx.last_insert_rowid();
        if let Ok(r) = &run.result {
            let mut st = tx
                .prepare_cached("INSERT INTO fragments VALUES (?1, ?2, ?3, ?4, ?5)")
                .at(&path)?;
            for (rank, f) in r.fragments.iter().enumerate() {
                st.execute(params![
                    id,
                    rank as i64,
                    f.n_particles as i64,
                    f.mass_kg,
                    f.mass_fraction
                ])
                .at(&path)?;
            }
            let mut st = tx
                .prepare_cached(
                    "INSERT INTO breaks VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, \
                     ?13, ?14, ?15)",
                )
                .at(&path)?;
            for (seq, b) in r.breaks.iter().enumerate() {
                let (m, d, m0) = (b.midpoint, b.direction, b.initial_midpoint);
                st.execute(params![
                    id,
                    seq as i64,
                    b.time,
                    m.x,
                    m.y,
                    m.z,
                    d.x,
                    d.y,
                    d.z,
                    b.label.as_str(),
                    b.mode.as_str(),
                    b.bond,
                    m0.x,
                    m0.y,
                    m0.z
                ])
                .at(&path)?;
            }
        }
        tx.commit().at(&path)
    }
}

fn insert_campaign(
    conn: &Connection,
    c: &CampaignRow,
    samples: &[SampleRow],
) -> rusqlite::Result<()> {
    conn.execute(
        "INSERT INTO campaign VALUES (1, ?1, ?2, ?3, ?4, ?5)",
        params![
            c.fingerprint,
            c.spec_toml,
            c.params_toml,
            c.run_count as i64,
            env!("CARGO_PKG_VERSION")
        ],
    )?;
    for s in samples {
        conn.execute(
            "INSERT INTO samples VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![
                s.name,
                s.kind,
                s.source,
                s.n_particles as i64,
                s.n_bonds as i64,
                s.content_hash,
                s.params_toml
            ],
        )?;
    }
    Ok(())
}
