//! The one rule for output folders, the same for every command that writes one.
//!
//! - A folder that does not exist, or is empty, is created and claimed.
//! - A folder that holds an earlier result of the same command is replaced whole: its old
//!   files go first, so no file of the earlier result can pass for one of the new. A folder is
//!   a command's result when its [`MARKER`] names the command, or (folders written before the
//!   marker existed) when it holds the command's main file (`summary.json`, `crush.csv`,
//!   `particles.csv`, `campaign.sqlite`) and nothing but files that command writes. Only the
//!   command's own files are removed: a result folder that also holds other files is refused.
//! - A campaign folder is resumed, never cleared ([`claim_campaign`]).
//! - A folder that holds anything else is refused, unless the caller was told to overwrite it
//!   (and never when it is the current folder or holds it).
//!
//! The marker is written first, so a run that fails leaves a folder that its next run may
//! replace, and whose missing `summary.json` tells `render` and `report` it did not finish.

use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// The file that names the command a folder belongs to (one line: the command's name).
pub const MARKER: &str = ".shatter";

/// A command that writes an output folder, and the names it writes there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FolderCommand {
    /// `shatter impact`.
    Impact,
    /// `shatter crush`.
    Crush,
    /// `shatter sample`.
    Sample,
    /// `shatter campaign`.
    Campaign,
}

impl FolderCommand {
    /// The command's name, as the marker holds it.
    pub fn name(self) -> &'static str {
        match self {
            FolderCommand::Impact => "impact",
            FolderCommand::Crush => "crush",
            FolderCommand::Sample => "sample",
            FolderCommand::Campaign => "campaign",
        }
    }

    /// The file that marks an unmarked folder as this command's result.
    fn main_file(self) -> &'static str {
        match self {
            FolderCommand::Impact => "summary.json",
            FolderCommand::Crush => "crush.csv",
            FolderCommand::Sample => "particles.csv",
            FolderCommand::Campaign => "campaign.sqlite",
        }
    }

    /// Every top-level name the command (and `render` and `report` after it) writes.
    fn writes(self) -> &'static [&'static str] {
        match self {
            FolderCommand::Impact => &[
                "params.toml",
                "thermo.csv",
                "fragments.csv",
                "broken_bonds.csv",
                "summary.json",
                "summary.json.partial",
                "vtk",
                "render",
                "report",
                "report.html",
            ],
            FolderCommand::Crush => &[
                "params.toml",
                "crush.csv",
                "fragments.csv",
                "broken_bonds.csv",
                "summary.json",
                "summary.json.partial",
                "force_displacement.png",
                "vtk",
                "render",
                "report",
                "report.html",
            ],
            FolderCommand::Sample => &[
                "particles.csv",
                "bonds.csv",
                "sample.json",
                "params.toml",
                "grain_sizes.csv",
                "grain_size_fits.json",
                "grain_size_distribution.png",
                "grain_size_distribution.svg",
                "vtk",
                "render",
                "report.html",
            ],
            FolderCommand::Campaign => &[
                "campaign.sqlite",
                "campaign.sqlite-journal",
                "campaign.toml",
                "params.toml",
                "samples",
                "analysis",
                "runs.csv",
                "fragments.csv",
                "breaks.csv",
                "report.html",
                "campaign.lock",
            ],
        }
    }
}

/// What [`claim`] found in the folder it claimed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Claimed {
    /// The folder was new or empty.
    New,
    /// It held an earlier result of the same command, now removed.
    Replaced,
    /// It held other files, removed as asked.
    Overwritten,
    /// A campaign folder, resumed with what it holds.
    Resumed,
}

impl Claimed {
    /// A line for the user when the folder's old contents went, naming the folder.
    pub fn notice(&self, dir: &Path, command: FolderCommand) -> Option<String> {
        match self {
            Claimed::Replaced => Some(format!(
                "replacing the earlier `shatter {}` result in {}",
                command.name(),
                dir.display()
            )),
            Claimed::Overwritten => Some(format!(
                "--overwrite: removed the earlier contents of {}",
                dir.display()
            )),
            Claimed::New | Claimed::Resumed => None,
        }
    }
}

/// What the rule does with a folder, decided before anything is touched.
enum Plan {
    New,
    Replace,
    Resume,
    Overwrite,
}

fn plan(dir: &Path, entries: &[PathBuf], command: FolderCommand, overwrite: bool) -> Result<Plan> {
    if entries.is_empty() {
        return Ok(Plan::New);
    }
    let others: Vec<&PathBuf> = entries
        .iter()
        .filter(|p| !is_written_by(p, command))
        .collect();
    let own = match marked_command(dir) {
        Some(c) => c == command.name(),
        None => others.is_empty() && dir.join(command.main_file()).exists(),
    };
    if own && command == FolderCommand::Campaign {
        return Ok(Plan::Resume);
    }
    if own && others.is_empty() {
        return Ok(Plan::Replace);
    }
    if overwrite {
        refuse_to_clear_home(dir)?;
        return Ok(Plan::Overwrite);
    }
    let listed = |ps: &[&PathBuf]| {
        let names: Vec<String> = ps
            .iter()
            .take(3)
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        format!(
            "{}{}",
            names.join(", "),
            if ps.len() > 3 { ", ..." } else { "" }
        )
    };
    let what = if own {
        format!(
            "an earlier `shatter {}` result and files it did not write ({})",
            command.name(),
            listed(&others)
        )
    } else {
        let all: Vec<&PathBuf> = entries.iter().collect();
        match marked_command(dir) {
            Some(c) => format!("the result of `shatter {c}` ({})", listed(&all)),
            None => format!(
                "files that are not an earlier `shatter {}` result ({})",
                command.name(),
                listed(&all)
            ),
        }
    };
    Err(Error::InvalidInput(format!(
        "{} holds {what}: choose another output folder, or pass --overwrite to replace its \
         contents",
        dir.display()
    )))
}

fn is_written_by(p: &Path, command: FolderCommand) -> bool {
    p.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| command.writes().contains(&n))
}

/// Whether [`claim`] would accept `dir` for `command`, without touching it: a command checks
/// its folder before long work, and claims it once its input has been accepted.
pub fn check(dir: &Path, command: FolderCommand, overwrite: bool) -> Result<()> {
    plan(dir, &entries(dir)?, command, overwrite).map(|_| ())
}

/// Claims `dir` for `command` by the rule of this module, clearing it where the rule says so,
/// and writes its marker. `overwrite` allows clearing a folder that holds anything else.
pub fn claim(dir: &Path, command: FolderCommand, overwrite: bool) -> Result<Claimed> {
    let entries = entries(dir)?;
    let claimed = match plan(dir, &entries, command, overwrite)? {
        Plan::New => Claimed::New,
        Plan::Resume => Claimed::Resumed,
        Plan::Replace => {
            clear(&entries)?;
            Claimed::Replaced
        }
        Plan::Overwrite => {
            clear(&entries)?;
            Claimed::Overwritten
        }
    };
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let marker = dir.join(MARKER);
    std::fs::write(&marker, format!("{}\n", command.name())).map_err(|e| Error::io(&marker, e))?;
    Ok(claimed)
}

/// [`claim`] at once for a folder that exists, so that an earlier result goes before the new
/// command's input is checked (a command refused after this leaves no stale result); `None`
/// for a folder not made yet, which [`claim`] creates once the input is accepted.
pub fn claim_existing(
    dir: &Path,
    command: FolderCommand,
    overwrite: bool,
) -> Result<Option<Claimed>> {
    if dir.exists() {
        claim(dir, command, overwrite).map(Some)
    } else {
        Ok(None)
    }
}

/// [`claim`] for a campaign: a folder with the same campaign's results is resumed as it is.
pub fn claim_campaign(dir: &Path, overwrite: bool) -> Result<Claimed> {
    claim(dir, FolderCommand::Campaign, overwrite)
}

/// The command whose marker `dir` holds, if any.
pub fn marked_command(dir: &Path) -> Option<String> {
    std::fs::read_to_string(dir.join(MARKER))
        .ok()
        .map(|s| s.trim().to_string())
}

/// The folder's entries other than the marker, sorted; none when it does not exist.
fn entries(dir: &Path) -> Result<Vec<PathBuf>> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    if !dir.is_dir() {
        return Err(Error::InvalidInput(format!(
            "{} is a file, not a folder: expected an output folder (new, empty, or an earlier \
             result of the same command)",
            dir.display()
        )));
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        if p.file_name().is_some_and(|n| n != MARKER) {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

fn clear(entries: &[PathBuf]) -> Result<()> {
    for p in entries {
        let gone = if p.is_dir() && !p.is_symlink() {
            std::fs::remove_dir_all(p)
        } else {
            std::fs::remove_file(p)
        };
        gone.map_err(|e| Error::io(p, e))?;
    }
    Ok(())
}

/// `--overwrite` clears an output folder, never the folder the command runs in or one that
/// holds it.
fn refuse_to_clear_home(dir: &Path) -> Result<()> {
    let (Ok(target), Ok(cwd)) = (dir.canonicalize(), std::env::current_dir()) else {
        return Ok(());
    };
    let cwd = cwd.canonicalize().unwrap_or(cwd);
    if cwd.starts_with(&target) {
        return Err(Error::InvalidInput(format!(
            "--overwrite would remove {}, which holds the current folder: expected an output \
             folder of its own",
            dir.display()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_commands_folder_is_replaced_whole_and_another_refused() {
        let root = tempfile::tempdir().unwrap();
        let d = root.path().join("run");
        assert_eq!(
            claim(&d, FolderCommand::Impact, false).unwrap(),
            Claimed::New
        );
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        std::fs::create_dir_all(d.join("vtk")).unwrap();
        std::fs::write(d.join("vtk/particles_9.vtu"), "").unwrap();
        assert_eq!(
            claim(&d, FolderCommand::Impact, false).unwrap(),
            Claimed::Replaced
        );
        assert!(!d.join("summary.json").exists() && !d.join("vtk").exists());
        // An impact folder is not a sample folder.
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        let err = claim(&d, FolderCommand::Sample, false)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("shatter impact") && err.contains("--overwrite"),
            "{err}"
        );
        assert_eq!(
            claim(&d, FolderCommand::Sample, true).unwrap(),
            Claimed::Overwritten
        );
        assert_eq!(marked_command(&d).as_deref(), Some("sample"));
    }

    #[test]
    fn unmarked_folders_belong_to_the_command_whose_files_they_hold() {
        let root = tempfile::tempdir().unwrap();
        let d = root.path().join("old");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("thermo.csv"), "").unwrap();
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        assert_eq!(
            claim(&d, FolderCommand::Impact, false).unwrap(),
            Claimed::Replaced
        );
        // A user's parameter file alone is not a result.
        let params = root.path().join("params");
        std::fs::create_dir_all(&params).unwrap();
        std::fs::write(params.join("params.toml"), "# mine").unwrap();
        assert!(claim(&params, FolderCommand::Impact, false).is_err());
        assert!(claim(&params, FolderCommand::Sample, false).is_err());
        assert!(params.join("params.toml").exists());
        let other = root.path().join("mine");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::write(other.join("thesis.tex"), "").unwrap();
        std::fs::write(other.join("thermo.csv"), "").unwrap();
        let err = claim(&other, FolderCommand::Impact, false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("thesis.tex"), "{err}");
        assert!(other.join("thesis.tex").exists());
    }

    #[test]
    fn a_campaign_folder_is_resumed_with_its_files() {
        let root = tempfile::tempdir().unwrap();
        let d = root.path().join("c");
        claim_campaign(&d, false).unwrap();
        std::fs::write(d.join("campaign.sqlite"), "").unwrap();
        assert_eq!(claim_campaign(&d, false).unwrap(), Claimed::Resumed);
        assert!(d.join("campaign.sqlite").exists());
    }

    #[test]
    fn overwrite_never_clears_the_current_folder() {
        let root = tempfile::tempdir().unwrap();
        let cwd = std::env::current_dir().unwrap();
        assert!(refuse_to_clear_home(&cwd).is_err());
        assert!(refuse_to_clear_home(root.path()).is_ok());
    }
}
