//! `shatter campaign merge`: shard databases of one campaign into one.
//!
//! Every shard must hold the same campaign (fingerprint), and so must the output when it
//! already exists; all are checked before anything is written. A run stored twice (the same
//! sample, energy and realization) is kept once: a successful copy wins over a failed one,
//! otherwise the copy already in the output (or met first, in argument order) is kept. Runs
//! are deterministic, so two successful copies hold the same results.

use std::path::{Path, PathBuf};

use rusqlite::{OptionalExtension, params};

use super::schema::run_column_list;
use super::{AtPath, CampaignDb, DB_FILE, SampleRow};
use crate::{Error, Result};

/// What a merge did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MergeReport {
    /// Runs copied into the output.
    pub added: usize,
    /// Failed runs in the output replaced by a successful copy.
    pub replaced: usize,
    /// Copies left out because the output already had the run.
    pub duplicates: usize,
}

/// Merges the results folders `shards` into the results folder `out` (created if needed).
pub fn merge(out: &Path, shards: &[PathBuf]) -> Result<MergeReport> {
    if shards.is_empty() {
        return Err(Error::InvalidInput(
            "no shard folders to merge: expected at least one".into(),
        ));
    }
    let out_db = out.join(DB_FILE);
    let dbs = shards
        .iter()
        .map(|d| CampaignDb::open(&d.join(DB_FILE)))
        .collect::<Result<Vec<_>>>()?;
    for db in &dbs {
        db.require_current_layout("merged")?;
    }
    let first = dbs[0].campaign()?;
    for db in &dbs[1..] {
        let c = db.campaign()?;
        if c.fingerprint != first.fingerprint {
            return Err(Error::InvalidInput(format!(
                "{} holds campaign {}, but {} holds campaign {}: shards of different campaigns \
                 cannot be merged",
                db.path().display(),
                c.fingerprint,
                dbs[0].path().display(),
                first.fingerprint
            )));
        }
    }
    for (dir, db) in shards.iter().zip(&dbs) {
        if out_db.exists() && same_file(&out_db, db.path()) {
            return Err(Error::InvalidInput(format!(
                "the merge output {} is also a shard ({}): expected a separate folder",
                out.display(),
                dir.display()
            )));
        }
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let samples = read_samples(&dbs[0])?;
    let mut target = CampaignDb::create_or_resume(&out_db, &first, &samples)?;
    drop(dbs);
    for dir in shards {
        copy_files(dir, out)?;
    }
    let mut report = MergeReport::default();
    for dir in shards {
        merge_one(&mut target, &dir.join(DB_FILE), &mut report)?;
    }
    Ok(report)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// The `samples` rows, by name.
pub(crate) fn read_samples(db: &CampaignDb) -> Result<Vec<SampleRow>> {
    let mut st = db
        .conn
        .prepare(
            "SELECT name, kind, source, n_particles, n_bonds, content_hash, params_toml \
             FROM samples ORDER BY name",
        )
        .at(db.path())?;
    st.query_map([], |r| {
        Ok(SampleRow {
            name: r.get(0)?,
            kind: r.get(1)?,
            source: r.get(2)?,
            n_particles: r.get::<_, i64>(3)? as usize,
            n_bonds: r.get::<_, i64>(4)? as usize,
            content_hash: r.get(5)?,
            params_toml: r.get(6)?,
        })
    })
    .at(db.path())?
    .collect::<rusqlite::Result<_>>()
    .at(db.path())
}

/// Copies `campaign.toml`, `params.toml` and the `samples/` folders the output lacks.
fn copy_files(from: &Path, to: &Path) -> Result<()> {
    for f in ["campaign.toml", "params.toml"] {
        let (a, b) = (from.join(f), to.join(f));
        if a.is_file() && !b.exists() {
            std::fs::copy(&a, &b).map_err(|e| Error::io(&b, e))?;
        }
    }
    let samples = from.join("samples");
    let Ok(entries) = std::fs::read_dir(&samples) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let target = to.join("samples").join(&name);
        if !entry.path().is_dir() || name.to_string_lossy().starts_with('.') || target.exists() {
            continue;
        }
        std::fs::create_dir_all(&target).map_err(|e| Error::io(&target, e))?;
        for file in std::fs::read_dir(entry.path())
            .map_err(|e| Error::io(entry.path(), e))?
            .flatten()
        {
            let dest = target.join(file.file_name());
            std::fs::copy(file.path(), &dest).map_err(|e| Error::io(&dest, e))?;
        }
    }
    Ok(())
}

fn merge_one(target: &mut CampaignDb, shard: &Path, report: &mut MergeReport) -> Result<()> {
    let path = target.path().to_path_buf();
    let shard_text = shard.to_string_lossy().into_owned();
    target
        .conn
        .execute("ATTACH DATABASE ?1 AS shard", params![shard_text])
        .at(&path)?;
    let result = (|| -> rusqlite::Result<()> {
        let tx = target.conn.transaction()?;
        let runs: Vec<(i64, String, f64, u32, String)> = tx
            .prepare(
                "SELECT id, sample, energy_j, realization, status FROM shard.runs \
                 ORDER BY run_index",
            )?
            .query_map([], |r| {
                Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?))
            })?
            .collect::<rusqlite::Result<_>>()?;
        let cols = run_column_list();
        for (id, sample, energy, realization, status) in runs {
            let existing: Option<(i64, String)> = tx
                .query_row(
                    "SELECT id, status FROM main.runs WHERE sample = ?1 AND energy_j = ?2 \
                     AND realization = ?3",
                    params![sample, energy, realization],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )
                .optional()?;
            match existing {
                Some((old, s)) if s == "failed" && status == "ok" => {
                    tx.execute("DELETE FROM main.runs WHERE id = ?1", params![old])?;
                    report.replaced += 1;
                }
                Some(_) => {
                    report.duplicates += 1;
                    continue;
                }
                None => report.added += 1,
            }
            tx.execute(
                &format!(
                    "INSERT INTO main.runs ({cols}) SELECT {cols} FROM shard.runs WHERE id = ?1"
                ),
                params![id],
            )?;
            let new = tx.last_insert_rowid();
            tx.execute(
                "INSERT INTO main.fragments SELECT ?2, rank, n_particles, mass_kg, \
                 mass_fraction FROM shard.fragments WHERE run_id = ?1",
                params![id, new],
            )?;
            tx.execute(
                "INSERT INTO main.breaks SELECT ?2, seq, time_s, x, y, z, nx, ny, nz, label, \
                 mode, bond, x0, y0, z0 FROM shard.breaks WHERE run_id = ?1",
                params![id, new],
            )?;
        }
        tx.commit()
    })();
    let detached = target.conn.execute("DETACH DATABASE shard", []);
    result.at(&path)?;
    detached.at(&path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::db::tests::{run, shard};

    #[test]
    fn a_successful_copy_wins_in_either_order() {
        let tmp = tempfile::tempdir().unwrap();
        let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
        shard(&a, &[run(0, false), run(1, true)]);
        shard(&b, &[run(0, true), run(1, false)]);
        for (out, order) in [("ab", [&a, &b]), ("ba", [&b, &a])] {
            let out = tmp.path().join(out);
            let shards = order.map(|p| p.to_path_buf());
            let r = merge(&out, &shards).unwrap();
            assert_eq!(r.added + r.replaced + r.duplicates, 4, "{r:?}");
            let db = CampaignDb::open(&out.join(DB_FILE)).unwrap();
            assert_eq!(db.counts().unwrap(), (2, 0));
            let records = load_records_of(&out);
            assert_eq!(records, [(0, 1), (1, 1)]);
            // The NaN m21 comes back as NaN (SQLite keeps it as NULL).
            let recs = crate::campaign::load_records(&out.join(DB_FILE)).unwrap();
            assert!(recs.iter().all(|r| r.m21.is_nan()));
        }
    }

    /// (realization, fragment rows) of every run in the folder `dir`.
    fn load_records_of(dir: &Path) -> Vec<(u32, usize)> {
        crate::campaign::load_records(&dir.join(DB_FILE))
            .unwrap()
            .iter()
            .map(|r| (r.realization, r.fragment_mass_fractions.len()))
            .collect()
    }
}
