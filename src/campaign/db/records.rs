//! Reading the successful runs (impacts and crushing tests) back as [`RunRecord`]s for the
//! ensemble analysis.

use std::path::Path;

use glam::DVec3;
use rusqlite::params;

use super::{AtPath, CampaignDb};
use crate::analysis::ensemble::CrushRecord;
use crate::analysis::{BreakRecord, RunRecord};
use crate::specimen::BondLabel;
use crate::{Error, Result};

/// Every successful run of the campaign database `db_path`, ordered by sample name, energy and
/// realization, with its fragments (largest first) and broken bonds (in breaking order).
/// Failed runs are left out. A database of layout 1 gives breaks without initial midpoints.
pub fn load_records(db_path: &Path) -> Result<Vec<RunRecord>> {
    let db = CampaignDb::open(db_path)?;
    let (conn, path) = (&db.conn, db_path);
    let mut runs = conn
        .prepare(
            "SELECT id, sample, kind, energy_j, realization, seed, mass_kg, n_bonds, \
             broken_bonds, largest_fragment_mass_fraction, m21, test, peak_force_n, \
             displacement_at_peak_m, work_to_peak_j, height_m, end_reason FROM runs \
             WHERE status = 'ok' ORDER BY sample, energy_j, realization",
        )
        .at(path)?;
    let mut fragments = conn
        .prepare("SELECT mass_fraction FROM fragments WHERE run_id = ?1 ORDER BY rank")
        .at(path)?;
    let initial = db.has_initial_midpoints();
    let mut breaks = conn
        .prepare(if initial {
            "SELECT time_s, x, y, z, nx, ny, nz, label, x0, y0, z0 FROM breaks \
             WHERE run_id = ?1 ORDER BY seq"
        } else {
            "SELECT time_s, x, y, z, nx, ny, nz, label FROM breaks WHERE run_id = ?1 \
             ORDER BY seq"
        })
        .at(path)?;
    let real = |r: &rusqlite::Row, k: usize| -> rusqlite::Result<f64> {
        Ok(r.get::<_, Option<f64>>(k)?.unwrap_or(f64::NAN))
    };
    let heads = runs
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                RunRecord {
                    sample: r.get(1)?,
                    kind: r.get(2)?,
                    energy_j: r.get(3)?,
                    realization: r.get(4)?,
                    seed: r.get::<_, i64>(5)? as u64,
                    mass_kg: real(r, 6)?,
                    n_bonds: r.get::<_, i64>(7)? as usize,
                    broken_bonds: r.get::<_, i64>(8)? as usize,
                    largest_fragment_mass_fraction: real(r, 9)?,
                    m21: real(r, 10)?,
                    fragment_mass_fractions: Vec::new(),
                    breaks: Vec::new(),
                    crush: if r.get::<_, String>(11)? == "crush" {
                        Some(CrushRecord {
                            peak_force_n: real(r, 12)?,
                            displacement_at_peak_m: real(r, 13)?,
                            work_to_peak_j: real(r, 14)?,
                            height_m: real(r, 15)?,
                            end_reason: r.get::<_, Option<String>>(16)?.unwrap_or_default(),
                        })
                    } else {
                        None
                    },
                },
            ))
        })
        .at(path)?
        .collect::<rusqlite::Result<Vec<_>>>()
        .at(path)?;
    let mut out = Vec::with_capacity(heads.len());
    for (id, mut rec) in heads {
        rec.fragment_mass_fractions = fragments
            .query_map(params![id], |r| real(r, 0))
            .at(path)?
            .collect::<rusqlite::Result<_>>()
            .at(path)?;
        let raw = breaks
            .query_map(params![id], |r| {
                Ok((
                    [
                        real(r, 0)?,
                        real(r, 1)?,
                        real(r, 2)?,
                        real(r, 3)?,
                        real(r, 4)?,
                        real(r, 5)?,
                        real(r, 6)?,
                    ],
                    r.get::<_, String>(7)?,
                    if initial {
                        Some(DVec3::new(real(r, 8)?, real(r, 9)?, real(r, 10)?))
                    } else {
                        None
                    },
                ))
            })
            .at(path)?
            .collect::<rusqlite::Result<Vec<_>>>()
            .at(path)?;
        rec.breaks = raw
            .into_iter()
            .map(|(v, label, initial_position)| {
                let label = BondLabel::parse(&label).ok_or_else(|| {
                    Error::InvalidInput(format!(
                        "{}: run {id} has a broken bond labelled `{label}`: expected one of \
                         crystalline, amorphous, amorphous_crystalline, inter_crystalline",
                        path.display()
                    ))
                })?;
                Ok(BreakRecord {
                    time_s: v[0],
                    position: DVec3::new(v[1], v[2], v[3]),
                    direction: DVec3::new(v[4], v[5], v[6]),
                    initial_position,
                    label,
                })
            })
            .collect::<Result<_>>()?;
        out.push(rec);
    }
    Ok(out)
}
