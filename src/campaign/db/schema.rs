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
//!   `test` is `impact` or `crush`. A crushing test has `energy_j` 0 and NULL `velocity_m_s`
//!   and `angle_deg`, and fills `speed_m_s`, `height_m`, `peak_force_n`,
//!   `displacement_at_peak_m`, `work_to_peak_j` and `work_total_j` (NULL for an impact).
//! - `fragments`: `run_id`, `rank` (0 = largest), `n_particles`, `mass_kg`, `mass_fraction`.
//! - `breaks`: `run_id`, `seq` (order of breaking), `time_s`, `x, y, z` (bond midpoint at the
//!   break, m), `nx, ny, nz` (unit chord i -> j), `label`, `mode` (`axial` or `bending`), `bond`
//!   (row in the sample's bonds), `x0, y0, z0` (the bond's midpoint at t = 0, m: in the sample
//!   as launched, turned by the orientation, centred on the impact axis).
//!
//! SQLite stores NaN as NULL; readers map NULL reals back to NaN. Layout 1 had no `x0, y0, z0`:
//! such a database is read (its breaks without initial midpoints) but neither resumed nor
//! merged. Layouts 1 and 2 had no `runs.angle_deg`, layouts 1 to 3 no crushing tests; a file
//! of those layouts gains the columns it lacks when opened ([`ADDED_RUN_COLUMNS`]), and a file
//! of layout 2 or 3 is then of this layout.

use rusqlite::types::Value;

use crate::campaign::runner::{FinishedRun, RunSummary};

/// Version of this layout, kept in SQLite's `user_version`.
pub const SCHEMA_VERSION: i64 = 4;

/// The layout before `runs` held the crushing tests' columns; opened, it becomes
/// [`SCHEMA_VERSION`].
pub const SCHEMA_WITHOUT_CRUSH: i64 = 3;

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
    (
        "test",
        "TEXT NOT NULL DEFAULT 'impact' CHECK (test IN ('impact', 'crush'))",
    ),
    ("speed_m_s", "REAL"),
    ("height_m", "REAL"),
    ("peak_force_n", "REAL"),
    ("displacement_at_peak_m", "REAL"),
    ("work_to_peak_j", "REAL"),
    ("work_total_j", "REAL"),
];

/// The columns of `runs` that later layouts added: a file of an earlier layout gains those it
/// lacks when opened (`angle_deg`, of layout 3, with 0 for its successful runs, which were all
/// head-on; `test`, of layout 4, with `impact`; the crushing test's columns empty).
pub const ADDED_RUN_COLUMNS: &[&str] = &[
    "angle_deg",
    "test",
    "speed_m_s",
    "height_m",
    "peak_force_n",
    "displacement_at_peak_m",
    "work_to_peak_j",
    "work_total_j",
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

/// The values of [`RUN_COLUMNS`] for `run`: the key, status and test from the run, every other
/// column from the `summary.json` field of its name (`sample_source` from `sample`, the
/// `wall_*_s` stages and `neighbor_rebuilds` from `stage_wall_s`); NULL where the summary has
/// no such field (a crushing test's velocity, an impact's peak force) or the run failed.
pub fn run_values(run: &FinishedRun) -> Vec<Value> {
    let summary = run.result.as_ref().ok().map(|r| match &r.summary {
        RunSummary::Impact(s) => serde_json::to_value(s),
        RunSummary::Crush(s) => serde_json::to_value(s),
    });
    let summary = summary.map(|s| s.expect("a summary always serialises"));
    RUN_COLUMNS
        .iter()
        .map(|&(name, sql)| match name {
            "sample" => Value::Text(run.sample.clone()),
            "kind" => Value::Text(run.kind.clone()),
            "energy_j" => Value::Real(run.energy_j),
            "realization" => Value::Integer(run.realization.into()),
            "seed" => i64::try_from(run.seed).map_or(Value::Null, Value::Integer),
            "run_index" => run.run_index.try_into().map_or(Value::Null, Value::Integer),
            "status" => Value::Text(if run.result.is_ok() { "ok" } else { "failed" }.into()),
            "error" => run
                .result
                .as_ref()
                .err()
                .map_or(Value::Null, |e| Value::Text(e.clone())),
            "test" => Value::Text(run.test.as_str().into()),
            _ => summary
                .as_ref()
                .map_or(Value::Null, |s| summary_field(s, name, sql)),
        })
        .collect()
}

/// The summary field behind column `name`, as the column's SQL type.
fn summary_field(summary: &serde_json::Value, name: &str, sql: &str) -> Value {
    let stages = &summary["stage_wall_s"];
    let field = match name {
        "sample_source" => &summary["sample"],
        "neighbor_rebuilds" => &stages["rebuilds"],
        "wall_time_s" => &summary["wall_time_s"],
        _ => match name
            .strip_prefix("wall_")
            .and_then(|n| n.strip_suffix("_s"))
        {
            Some(stage) => &stages[stage],
            None => &summary[name],
        },
    };
    let value = if sql.starts_with("INTEGER") {
        field.as_i64().map(Value::Integer)
    } else if sql.starts_with("REAL") {
        field.as_f64().map(Value::Real)
    } else {
        field.as_str().map(|t| Value::Text(t.to_string()))
    };
    value.unwrap_or(Value::Null)
}
