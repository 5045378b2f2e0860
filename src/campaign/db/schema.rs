//! The tables of `campaign.sqlite` and the row of one finished run.
//!
//! - `campaign`: one row: `fingerprint` (hex; see `campaign::fingerprint`), `spec_toml` (the
//!   resolved campaign), `params_toml` (the resolved campaign parameters), `run_count` (runs
//!   in the whole campaign), `created_version`.
//! - `samples`: `name` (primary key), `kind`, `source`, `n_particles`, `n_bonds`,
//!   `content_hash`, `params_toml` (the resolved parameters of this sample's runs).
//! - `runs`: `id`, then [`RUN_COLUMNS`]: the run key (`sample`, `energy_j`, `realization`,
//!   UNIQUE together), `kind`, `seed`, `run_index`, `status` (`ok` or `failed`), `error`, and
//!   every `summary.json` field (NULL for a failed run); `sample_source` is summary's `sample`,
//!   the `wall_*_s` columns are its `stage_wall_s` and `neighbor_rebuilds` its `rebuilds`.
//! - `fragments`: `run_id`, `rank` (0 = largest), `n_particles`, `mass_kg`, `mass_fraction`.
//! - `breaks`: `run_id`, `seq` (order of breaking), `time_s`, `x, y, z` (bond midpoint at the
//!   break, m), `nx, ny, nz` (unit chord i -> j), `label`, `mode` (`axial` or `bending`), `bond`
//!   (row in the sample's bonds), `x0, y0, z0` (the bond's midpoint at t = 0, m: in the sample
//!   as launched, turned by the orientation, centred on the impact axis).
//!
//! SQLite stores NaN as NULL; readers map NULL reals back to NaN. Layout 1 had no `x0, y0, z0`:
//! such a database is read (its breaks without initial midpoints) but neither resumed nor
//! merged. Layouts 1 and 2 had no `runs.angle_deg`; every run of theirs was head-on, and the
//! column is added with 0 when such a file is opened (a layout 2 file is then layout 3).

use rusqlite::types::Value;

use crate::campaign::runner::FinishedRun;

/// Version of this layout, kept in SQLite's `user_version`.
pub const SCHEMA_VERSION: i64 = 3;

/// The layout before `runs` held `angle_deg`; opened, it becomes [`SCHEMA_VERSION`].
pub const SCHEMA_WITHOUT_ANGLE: i64 = 2;

/// The layout before `breaks` held the initial midpoints `x0, y0, z0`; still read.
pub const SCHEMA_WITHOUT_INITIAL_MIDPOINTS: i64 = 1;

/// Columns of `runs` after `id`, with their SQL types, in the order [`run_values`] gives them.
pub const RUN_COLUMNS: &[(&str, &str)] = &[
    ("sample", "TEXT NOT NULL"),
    ("kind", "TEXT NOT NULL"),
    ("energy_j", "REAL NOT NULL"),
    ("realization", "INTEGER NOT NULL"),
    ("seed", "INTEGER NOT NULL"),
    ("run_index", "INTEGER NOT NULL"),
    ("status", "TEXT NOT NULL CHECK (status IN ('ok', 'failed'))"),
    ("error", "TEXT"),
    ("sample_source", "TEXT"),
    ("n_particles", "INTEGER"),
    ("n_bonds", "INTEGER"),
    ("mass_kg", "REAL"),
    ("velocity_m_s", "REAL"),
    ("orientation_deg", "TEXT"),
    ("broken_bonds", "INTEGER"),
    ("broken_fraction", "REAL"),
    ("n_fragments", "INTEGER"),
    ("largest_fragment_mass_fraction", "REAL"),
    ("m21", "REAL"),
    ("time_step_s", "REAL"),
    ("steps", "INTEGER"),
    ("simulated_time_s", "REAL"),
    ("first_contact_s", "REAL"),
    ("last_break_s", "REAL"),
    ("end_reason", "TEXT"),
    ("energy_balance_error", "REAL"),
    ("damping_loss_j", "REAL"),
    ("fracture_loss_j", "REAL"),
    ("version", "TEXT"),
    ("wall_time_s", "REAL"),
    ("wall_integrate_s", "REAL"),
    ("wall_neighbors_s", "REAL"),
    ("wall_bonds_s", "REAL"),
    ("wall_contacts_s", "REAL"),
    ("wall_gather_s", "REAL"),
    ("wall_breaks_s", "REAL"),
    ("neighbor_rebuilds", "INTEGER"),
    ("angle_deg", "REAL"),
];

/// The statements that create the tables (idempotent).
pub fn create_sql() -> String {
    let runs: Vec<String> = RUN_COLUMNS
        .iter()
        .map(|(n, t)| format!("    {n} {t}"))
        .collect();
    format!(
        "CREATE TABLE IF NOT EXISTS campaign (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    fingerprint TEXT NOT NULL,
    spec_toml TEXT NOT NULL,
    params_toml TEXT NOT NULL,
    run_count INTEGER NOT NULL,
    created_version TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS samples (
    name TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    source TEXT NOT NULL,
    n_particles INTEGER NOT NULL,
    n_bonds INTEGER NOT NULL,
    content_hash TEXT NOT NULL,
    params_toml TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY,
{},
    UNIQUE (sample, energy_j, realization)
);
CREATE TABLE IF NOT EXISTS fragments (
    run_id INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    rank INTEGER NOT NULL,
    n_particles INTEGER NOT NULL,
    mass_kg REAL NOT NULL,
    mass_fraction REAL NOT NULL,
    PRIMARY KEY (run_id, rank)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS breaks (
    run_id INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    seq INTEGER NOT NULL,
    time_s REAL NOT NULL,
    x REAL NOT NULL,
    y REAL NOT NULL,
    z REAL NOT NULL,
    nx REAL NOT NULL,
    ny REAL NOT NULL,
    nz REAL NOT NULL,
    label TEXT NOT NULL,
    mode TEXT NOT NULL,
    bond INTEGER NOT NULL,
    x0 REAL NOT NULL,
    y0 REAL NOT NULL,
    z0 REAL NOT NULL,
    PRIMARY KEY (run_id, seq)
) WITHOUT ROWID;
",
        runs.join(",\n")
    )
}

/// The `runs` column names, comma-separated.
pub fn run_column_list() -> String {
    RUN_COLUMNS
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

fn int(v: impl TryInto<i64>) -> Value {
    v.try_into().map_or(Value::Null, Value::Integer)
}

fn real(v: f64) -> Value {
    Value::Real(v)
}

fn opt_real(v: Option<f64>) -> Value {
    v.map_or(Value::Null, Value::Real)
}

fn text(v: &str) -> Value {
    Value::Text(v.to_string())
}

/// The values of [`RUN_COLUMNS`] for `run`.
pub fn run_values(run: &FinishedRun) -> Vec<Value> {
    let mut v = vec![
        text(&run.sample),
        text(&run.kind),
        real(run.energy_j),
        int(run.realization),
        int(run.seed),
        int(run.run_index),
    ];
    match &run.result {
        Err(error) => {
            v.extend([text("failed"), text(error)]);
            v.resize(RUN_COLUMNS.len(), Value::Null);
        }
        Ok(r) => {
            let s = &r.summary;
            let w = &s.stage_wall_s;
            v.extend([
                text("ok"),
                Value::Null,
                text(&s.sample),
                int(s.n_particles),
                int(s.n_bonds),
                real(s.mass_kg),
                real(s.velocity_m_s),
                text(&s.orientation_deg),
                int(s.broken_bonds),
                real(s.broken_fraction),
                int(s.n_fragments),
                real(s.largest_fragment_mass_fraction),
                real(s.m21),
                real(s.time_step_s),
                int(s.steps),
                real(s.simulated_time_s),
                opt_real(s.first_contact_s),
                opt_real(s.last_break_s),
                text(&s.end_reason),
                real(s.energy_balance_error),
                real(s.damping_loss_j),
                real(s.fracture_loss_j),
                text(&s.version),
                real(s.wall_time_s),
                real(w.integrate),
                real(w.neighbors),
                real(w.bonds),
                real(w.contacts),
                real(w.gather),
                real(w.breaks),
                int(w.rebuilds),
                real(s.angle_deg),
            ]);
        }
    }
    debug_assert_eq!(v.len(), RUN_COLUMNS.len());
    v
}
