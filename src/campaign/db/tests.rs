//! Tests of the database across its layouts, and the synthetic runs the merge tests share.

use std::path::Path;

use glam::DVec3;
use rusqlite::Connection;

use super::{CampaignDb, CampaignRow, DB_FILE, merge, schema};
use crate::campaign::runner::{FinishedRun, FragmentRow, RunResults, RunSummary};
use crate::campaign::spec::Test;
use crate::crush::CrushSummary;
use crate::dem::laws::beam::BreakMode;
use crate::dem::{BreakEvent, StageTimes};
use crate::impact::Summary;
use crate::specimen::BondLabel;

/// The one break of every successful synthetic run: the bond sat at `initial_midpoint` and
/// broke 5 mm lower, after the ball had moved.
const BREAK: BreakEvent = BreakEvent {
    time: 3e-6,
    bond: 0,
    midpoint: DVec3::new(1e-4, -2e-4, 1e-3),
    initial_midpoint: DVec3::new(1e-4, -2e-4, 6e-3),
    direction: DVec3::X,
    label: BondLabel::Crystalline,
    mode: BreakMode::Axial,
};

pub(super) fn summary(energy_j: f64, seed: u64) -> Summary {
    Summary {
        sample: "synthetic".into(),
        n_particles: 2,
        n_bonds: 1,
        mass_kg: 1e-6,
        energy_j,
        velocity_m_s: 1.0,
        angle_deg: 0.0,
        orientation_deg: "0,0,0".into(),
        seed,
        broken_bonds: 1,
        broken_fraction: 1.0,
        n_fragments: 1,
        largest_fragment_mass_fraction: 1.0,
        m21: f64::NAN,
        time_step_s: 1e-8,
        steps: 10,
        simulated_time_s: 1e-7,
        first_contact_s: None,
        last_break_s: None,
        wall_time_s: 0.0,
        stage_wall_s: StageTimes::default(),
        end_reason: "max_time".into(),
        energy_balance_error: 0.0,
        damping_loss_j: 0.0,
        fracture_loss_j: 0.0,
        version: "test".into(),
    }
}

pub(super) fn run(realization: u32, ok: bool) -> FinishedRun {
    FinishedRun {
        sample: "s".into(),
        kind: "folder".into(),
        test: Test::Impact,
        energy_j: 2.0,
        realization,
        seed: 10 + u64::from(realization),
        run_index: realization as usize,
        result: if ok {
            Ok(RunResults {
                summary: RunSummary::Impact(summary(2.0, 10 + u64::from(realization))),
                fragments: vec![FragmentRow {
                    n_particles: 2,
                    mass_kg: 1e-6,
                    mass_fraction: 1.0,
                }],
                breaks: vec![BREAK],
            })
        } else {
            Err("synthetic failure".into())
        },
    }
}

pub(super) fn shard(dir: &Path, runs: &[FinishedRun]) {
    std::fs::create_dir_all(dir).unwrap();
    let row = CampaignRow {
        fingerprint: "f".into(),
        spec_toml: String::new(),
        params_toml: String::new(),
        run_count: 2,
    };
    let mut db = CampaignDb::create_or_resume(&dir.join(DB_FILE), &row, &[]).unwrap();
    for r in runs {
        db.insert(r, false).unwrap();
    }
}

/// Turns the database of `dir` into layout 1, whose `breaks` has no `x0, y0, z0`.
fn to_layout_1(dir: &Path) {
    let c = Connection::open(dir.join(DB_FILE)).unwrap();
    c.execute_batch(
        "ALTER TABLE breaks DROP COLUMN x0; ALTER TABLE breaks DROP COLUMN y0; \
         ALTER TABLE breaks DROP COLUMN z0; PRAGMA user_version = 1;",
    )
    .unwrap();
}

#[test]
fn breaks_keep_their_initial_midpoints() {
    let tmp = tempfile::tempdir().unwrap();
    shard(tmp.path(), &[run(0, true), run(1, false)]);
    let recs = crate::campaign::load_records(&tmp.path().join(DB_FILE)).unwrap();
    assert_eq!(recs.len(), 1);
    let b = &recs[0].breaks[0];
    assert_eq!(b.position, BREAK.midpoint);
    assert_eq!(b.initial_position, Some(BREAK.initial_midpoint));
    assert!(
        CampaignDb::open(&tmp.path().join(DB_FILE))
            .unwrap()
            .has_initial_midpoints()
    );
}

#[test]
fn a_layout_1_database_is_read_without_initial_midpoints_and_never_written() {
    let tmp = tempfile::tempdir().unwrap();
    let old = tmp.path().join("old");
    shard(&old, &[run(0, true), run(1, true)]);
    to_layout_1(&old);
    let db = old.join(DB_FILE);
    assert!(!CampaignDb::open(&db).unwrap().has_initial_midpoints());

    // Read: the breaks come back where they broke, without an initial position.
    let recs = crate::campaign::load_records(&db).unwrap();
    assert_eq!(recs.len(), 2);
    for r in &recs {
        assert_eq!(r.breaks.len(), 1);
        assert_eq!(r.breaks[0].position, BREAK.midpoint);
        assert_eq!(r.breaks[0].initial_position, None);
    }
    let files = crate::campaign::export::export(&old).unwrap();
    assert_eq!(files.len(), 3);
    let breaks = std::fs::read_to_string(old.join("breaks.csv")).unwrap();
    let header = breaks.lines().next().unwrap();
    assert!(header.ends_with(",label,mode,bond"), "{header}");

    // Not written: neither resumed nor merged, with a message that says why.
    let row = CampaignDb::open(&db).unwrap().campaign().unwrap();
    let resumed = CampaignDb::create_or_resume(&db, &row, &[]).err().unwrap();
    let merged = merge(&tmp.path().join("out"), std::slice::from_ref(&old)).unwrap_err();
    for e in [resumed.to_string(), merged.to_string()] {
        assert!(
            e.contains("layout version 1") && e.contains("initial midpoints"),
            "{e}"
        );
    }
    assert!(!tmp.path().join("out").join(DB_FILE).exists());
}

#[test]
fn an_unknown_layout_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    shard(tmp.path(), &[run(0, true)]);
    let c = Connection::open(tmp.path().join(DB_FILE)).unwrap();
    c.pragma_update(None, "user_version", 7).unwrap();
    drop(c);
    let e = CampaignDb::open(&tmp.path().join(DB_FILE))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("layout version 7"), "{e}");
}

#[test]
fn an_older_database_gains_head_on_angles_and_impact_tests() {
    // Layout 2 had no runs.angle_deg, layout 3 no crushing tests: opened, the ok runs of a
    // layout 2 file read angle 0 (every run then was head-on), its failed ones NULL, every run
    // is an impact with no peak force, and the file is of this layout.
    for (layout, dropped) in [
        (2, schema::ADDED_RUN_COLUMNS),
        (3, &schema::ADDED_RUN_COLUMNS[1..]),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        shard(tmp.path(), &[run(0, true), run(1, false)]);
        let path = tmp.path().join(DB_FILE);
        let drop: String = dropped
            .iter()
            .map(|c| format!("ALTER TABLE runs DROP COLUMN {c}; "))
            .collect();
        Connection::open(&path)
            .unwrap()
            .execute_batch(&format!("{drop}PRAGMA user_version = {layout};"))
            .unwrap();
        let db = CampaignDb::open(&path).unwrap();
        let rows: Vec<(Option<f64>, String, Option<f64>)> = db
            .conn
            .prepare("SELECT angle_deg, test, peak_force_n FROM runs ORDER BY realization")
            .unwrap()
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
            .unwrap()
            .map(|a| a.unwrap())
            .collect();
        assert_eq!(
            rows,
            vec![
                (Some(0.0), "impact".to_string(), None),
                (None, "impact".to_string(), None)
            ],
            "layout {layout}"
        );
        let now: i64 = db
            .conn
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .unwrap();
        assert_eq!(now, schema::SCHEMA_VERSION);
        assert!(db.has_initial_midpoints());
    }
}

#[test]
fn every_column_of_a_run_is_filled_from_its_summary() {
    // Columns are filled by name from the summary: a misspelt name would be NULL. An impact
    // fills all but the error and the crushing test's columns; a crushing test all but the
    // error, the velocity and the angle.
    let names: Vec<&str> = schema::RUN_COLUMNS.iter().map(|c| c.0).collect();
    let nulls = |run: &FinishedRun| -> Vec<&str> {
        schema::run_values(run)
            .iter()
            .zip(&names)
            .filter(|(v, _)| matches!(v, rusqlite::types::Value::Null))
            .map(|(_, n)| *n)
            .collect()
    };
    let mut impact = summary(2.0, 11);
    impact.first_contact_s = Some(1e-6);
    impact.last_break_s = Some(2e-6);
    impact.m21 = 0.1;
    let mut r = run(0, true);
    r.result.as_mut().unwrap().summary = RunSummary::Impact(impact.clone());
    assert_eq!(
        nulls(&r),
        [
            "error",
            "speed_m_s",
            "height_m",
            "peak_force_n",
            "displacement_at_peak_m",
            "work_to_peak_j",
            "work_total_j"
        ]
    );
    let crush = CrushSummary {
        test: "crush".into(),
        sample: impact.sample.clone(),
        n_particles: 2,
        n_bonds: 1,
        mass_kg: 1e-6,
        height_m: 1e-3,
        speed_m_s: 0.2,
        max_displacement_m: 1e-4,
        stop_force_fraction: 0.2,
        orientation_deg: "0,0,0".into(),
        seed: 11,
        peak_force_n: 50.0,
        displacement_at_peak_m: 5e-5,
        work_to_peak_j: 1e-3,
        work_total_j: 2e-3,
        final_displacement_m: 6e-5,
        transit_time_s: 1e-6,
        loading_to_transit_ratio: 250.0,
        broken_bonds: 1,
        broken_fraction: 1.0,
        n_fragments: 2,
        largest_fragment_mass_fraction: 0.5,
        m21: 0.1,
        time_step_s: 1e-8,
        steps: 10,
        simulated_time_s: 1e-7,
        first_contact_s: Some(1e-8),
        last_break_s: Some(5e-8),
        wall_time_s: 0.0,
        stage_wall_s: StageTimes::default(),
        end_reason: "force_drop".into(),
        energy_balance_error: 0.0,
        damping_loss_j: 0.0,
        fracture_loss_j: 0.0,
        version: "test".into(),
    };
    r.test = Test::Crush;
    r.result.as_mut().unwrap().summary = RunSummary::Crush(crush);
    assert_eq!(nulls(&r), ["error", "velocity_m_s", "angle_deg"]);
    // A failed run keeps its key, status, error and test.
    let failed = run(1, false);
    let filled: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| !nulls(&failed).contains(n))
        .collect();
    assert_eq!(
        filled,
        [
            "sample",
            "kind",
            "energy_j",
            "realization",
            "seed",
            "run_index",
            "status",
            "error",
            "test"
        ]
    );
}
