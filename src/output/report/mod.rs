//! `shatter report`: one self-contained HTML page for a run or a campaign folder.
//!
//! Everything is inline (PNG images as base64 data URLs, CSS in the head, no script, no external
//! URL), so the page opens offline and can be mailed as one file.
//!
//! - A run folder (it holds `summary.json`), [`run`]: a headline sentence of what happened, the
//!   summary as tables with units (the physics, then the steps and timings), the energy budget,
//!   the plate force and the broken bonds over time (from `thermo.csv`), the run's fragment mass
//!   distribution (from `fragments.csv`), the pictures of `render/`, then `fragments.csv`,
//!   `broken_bonds.csv`, `thermo.csv` and `params.toml` collapsed. The figures are also written
//!   as PNGs into `DIR/report/`. A crushing test's folder ([`crush`]) has its breakage force
//!   and work in the tables, and its force-displacement curve and energy budget from
//!   `crush.csv` in place of the figures over time.
//! - A campaign folder (it holds `campaign.sqlite` or `analysis/`), [`campaign`]: a table of
//!   K_c per sample with its uncertainty, the figures under `analysis/` with captions, the
//!   analysis' notes, and its CSV tables, `analysis.json` and `params.toml` collapsed.

mod campaign;
mod crush;
mod figures;
mod format;
mod page;
mod run;

use std::path::{Path, PathBuf};

use super::folder::{FolderCommand, marked_command};
use crate::{Error, Result};

pub use page::escape;

/// Folder of a run report's figures, inside the run folder.
pub const FIGURES_DIR: &str = "report";

/// What kind of folder a report is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FolderKind {
    /// One impact or crushing test (`shatter impact -o`, `shatter crush -o`).
    Run,
    /// A campaign (several runs and their analysis).
    Campaign,
}

/// Tells a run folder from a campaign folder; an error for anything else.
pub fn folder_kind(dir: &Path) -> Result<FolderKind> {
    if dir.join("campaign.sqlite").is_file() || dir.join("analysis").is_dir() {
        Ok(FolderKind::Campaign)
    } else if dir.join("summary.json").is_file()
        || [FolderCommand::Impact, FolderCommand::Crush]
            .iter()
            .any(|c| marked_command(dir).as_deref() == Some(c.name()))
    {
        Ok(FolderKind::Run)
    } else {
        Err(Error::InvalidInput(format!(
            "{} is neither a run folder (with summary.json) nor a campaign folder (with \
             campaign.sqlite or analysis/)",
            dir.display()
        )))
    }
}

/// Draws a crushing test's force-displacement curve from `dir/crush.csv` into
/// `dir/force_displacement.png`, the peak (travel m, force N) marked, and returns its path.
pub fn force_displacement_figure(dir: &Path, peak: (f64, f64)) -> Result<PathBuf> {
    let columns = figures::Columns::read(&dir.join("crush.csv"))?;
    let png = dir.join(figures::FORCE_DISPLACEMENT);
    figures::force_displacement(&columns, Some(peak), &png)?;
    Ok(png)
}

/// Writes `dir/report.html` and returns its path.
pub fn write_report(dir: &Path) -> Result<PathBuf> {
    let kind = folder_kind(dir)?;
    let name = dir
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| dir.display().to_string());
    let mut page = page::Page::new(&match kind {
        FolderKind::Run => format!("shatter run: {name}"),
        FolderKind::Campaign => format!("shatter campaign: {name}"),
    });
    match kind {
        FolderKind::Run => run::write(dir, &mut page)?,
        FolderKind::Campaign => campaign::write(dir, &mut page)?,
    }
    let params = dir.join("params.toml");
    if params.is_file() {
        page.pre_collapsed("Parameters (params.toml)", &read(&params)?);
    }
    let out = dir.join("report.html");
    std::fs::write(&out, page.finish()).map_err(|e| Error::io(&out, e))?;
    Ok(out)
}

fn read(p: &Path) -> Result<String> {
    std::fs::read_to_string(p).map_err(|e| Error::io(p, e))
}

fn rel(p: &Path, dir: &Path) -> String {
    p.strip_prefix(dir).unwrap_or(p).display().to_string()
}

/// Files in `dir` ending in `.ext`, sorted; with `deep`, in its subfolders too.
fn list(dir: &Path, ext: &str, deep: bool) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() && deep {
            out.extend(list(&p, ext, true));
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case(ext)) {
            out.push(p);
        }
    }
    out.sort();
    out
}

#[cfg(test)]
mod tests;
