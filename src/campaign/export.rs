//! `shatter export DIR`: the campaign database as CSV tables that pandas reads as they are.
//!
//! - `runs.csv`: one row per run (failed ones included), the `runs` columns of
//!   `campaign::db::schema` (`sample, kind, energy_j, realization, seed, run_index, status,
//!   error`, then every summary field); empty cells are NULL (NaN in pandas).
//! - `fragments.csv`: `sample, kind, energy_j, realization, seed, rank, n_particles, mass_kg,
//!   mass_fraction`, one row per fragment of every successful run, largest first (rank 0).
//! - `breaks.csv`: `sample, kind, energy_j, realization, seed, seq, time_s, x, y, z, nx, ny,
//!   nz, label, mode, bond, x0, y0, z0`, one row per broken bond, in breaking order (`x0, y0,
//!   z0`, the bond's midpoint at t = 0, only from a database that records it).
//!
//! Rows are ordered by sample, energy and realization. Reals are written in Rust's shortest
//! round-trip form, so the CSV holds exactly the stored values.

use std::path::{Path, PathBuf};

use rusqlite::types::ValueRef;

use super::db::schema::run_column_list;
use super::db::{AtPath, CampaignDb, DB_FILE};
use crate::{Error, Result};

const KEY: &str = "r.sample, r.kind, r.energy_j, r.realization, r.seed";
const ORDER: &str = "r.sample, r.energy_j, r.realization";

/// Writes `runs.csv`, `fragments.csv` and `breaks.csv` into the results folder `dir`; returns
/// the files written and their row counts.
pub fn export(dir: &Path) -> Result<Vec<(PathBuf, usize)>> {
    let db = CampaignDb::open(&dir.join(DB_FILE))?;
    let runs = format!("SELECT {} FROM runs r ORDER BY {ORDER}", run_column_list());
    let fragments = format!(
        "SELECT {KEY}, f.rank, f.n_particles, f.mass_kg, f.mass_fraction FROM fragments f \
         JOIN runs r ON r.id = f.run_id ORDER BY {ORDER}, f.rank"
    );
    let initial = if db.has_initial_midpoints() {
        ", b.x0, b.y0, b.z0"
    } else {
        ""
    };
    let breaks = format!(
        "SELECT {KEY}, b.seq, b.time_s, b.x, b.y, b.z, b.nx, b.ny, b.nz, b.label, b.mode, \
         b.bond{initial} FROM breaks b JOIN runs r ON r.id = b.run_id ORDER BY {ORDER}, b.seq"
    );
    [
        ("runs.csv", runs),
        ("fragments.csv", fragments),
        ("breaks.csv", breaks),
    ]
    .into_iter()
    .map(|(file, sql)| {
        let path = dir.join(file);
        let n = write_query(&db, &sql, &path)?;
        Ok((path, n))
    })
    .collect()
}

/// Writes the rows of `sql` with a header of its column names; returns the row count.
fn write_query(db: &CampaignDb, sql: &str, path: &Path) -> Result<usize> {
    let csv_err = |e: csv::Error| Error::io(path, std::io::Error::other(e));
    let mut st = db.conn.prepare(sql).at(db.path())?;
    let header: Vec<String> = st.column_names().map(str::to_string).collect();
    let mut w = csv::Writer::from_path(path).map_err(csv_err)?;
    w.write_record(&header).map_err(csv_err)?;
    let mut rows = st.query([]).at(db.path())?;
    let mut n = 0;
    let mut rec = Vec::with_capacity(header.len());
    while let Some(row) = rows.next().at(db.path())? {
        rec.clear();
        for k in 0..header.len() {
            rec.push(match row.get_ref(k).at(db.path())? {
                ValueRef::Null => String::new(),
                ValueRef::Integer(i) => i.to_string(),
                ValueRef::Real(f) => format!("{f:?}"),
                ValueRef::Text(t) | ValueRef::Blob(t) => String::from_utf8_lossy(t).into_owned(),
            });
        }
        w.write_record(&rec).map_err(csv_err)?;
        n += 1;
    }
    w.flush().map_err(|e| Error::io(path, e))?;
    Ok(n)
}
