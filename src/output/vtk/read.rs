//! Reads back the `.vtu` and `.pvd` files that [`super`] writes (ASCII, one piece), for the
//! pictures of `shatter render`. It is not a general VTK reader: it knows this writer's layout.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::xml::CollectionEntry;
use crate::{Error, Result};

/// The arrays of one `.vtu` file, by name, as floats: (components, values).
#[derive(Debug, Clone, Default)]
pub struct VtuData {
    /// Point coordinates, m.
    pub points: Vec<DVec3>,
    /// Cell connectivity (point indices).
    pub connectivity: Vec<u32>,
    /// Point and cell data arrays by name.
    pub arrays: HashMap<String, (usize, Vec<f64>)>,
}

impl VtuData {
    /// The scalar array `name`, or an error naming the file's arrays.
    pub fn scalars(&self, name: &str) -> Result<&[f64]> {
        match self.arrays.get(name) {
            Some((1, v)) => Ok(v),
            _ => {
                let mut have: Vec<&str> = self.arrays.keys().map(|s| s.as_str()).collect();
                have.sort();
                Err(Error::InvalidInput(format!(
                    "no scalar array '{name}' in the VTK file; it has {}",
                    have.join(", ")
                )))
            }
        }
    }
}

fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}

fn bad(path: &Path, what: &str) -> Error {
    Error::InvalidInput(format!("{}: {what}", path.display()))
}

/// Reads a `.vtu` file written by [`super::Grid::write`].
pub fn read_vtu(path: &Path) -> Result<VtuData> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut data = VtuData::default();
    let mut rest = text.as_str();
    while let Some(open) = rest.find("<DataArray") {
        let after = &rest[open..];
        let tag_end = after
            .find('>')
            .ok_or_else(|| bad(path, "unterminated tag"))?;
        let tag = &after[..tag_end];
        let body_end = after
            .find("</DataArray>")
            .ok_or_else(|| bad(path, "unterminated DataArray"))?;
        let body = &after[tag_end + 1..body_end];
        let name = attribute(tag, "Name").unwrap_or("").to_string();
        let comps: usize = attribute(tag, "NumberOfComponents")
            .and_then(|c| c.parse().ok())
            .unwrap_or(1);
        let values = body
            .split_ascii_whitespace()
            .map(|t| t.parse::<f64>())
            .collect::<std::result::Result<Vec<f64>, _>>()
            .map_err(|e| bad(path, &format!("array '{name}': {e}")))?;
        match name.as_str() {
            "Points" => {
                data.points = values
                    .chunks_exact(3)
                    .map(|c| DVec3::new(c[0], c[1], c[2]))
                    .collect();
            }
            "connectivity" => data.connectivity = values.iter().map(|&v| v as u32).collect(),
            _ => {
                data.arrays.insert(name, (comps, values));
            }
        }
        rest = &after[body_end..];
    }
    Ok(data)
}

/// Reads the entries of a `.pvd` collection; file names are resolved against its folder.
pub fn read_collection(path: &Path) -> Result<Vec<(CollectionEntry, PathBuf)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for chunk in text.split("<DataSet").skip(1) {
        let tag = &chunk[..chunk
            .find("/>")
            .ok_or_else(|| bad(path, "unterminated DataSet"))?];
        let get =
            |k: &str| attribute(tag, k).ok_or_else(|| bad(path, &format!("DataSet without {k}")));
        let time: f64 = get("timestep")?
            .parse()
            .map_err(|_| bad(path, "bad timestep"))?;
        let part: usize = get("part")?.parse().map_err(|_| bad(path, "bad part"))?;
        let file = get("file")?.to_string();
        out.push((
            CollectionEntry {
                time,
                part,
                file: file.clone(),
            },
            dir.join(file),
        ));
    }
    Ok(out)
}
