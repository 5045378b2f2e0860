//! Reads back the `.vtu` and `.pvd` files that [`super`] writes (one piece, ASCII or raw
//! appended binary, zlib compressed or not), for the pictures of `shatter render`. It is not a
//! general VTK reader: it knows this writer's layout.

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use flate2::read::ZlibDecoder;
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

/// How the binary arrays of a file are laid out (its `VTKFile` attributes).
struct Binary<'a> {
    /// The bytes after `<AppendedData encoding="raw">` and its underscore.
    appended: &'a [u8],
    /// Width of the header integers, bytes (UInt32 or UInt64).
    header_bytes: usize,
    /// Whether arrays are zlib compressed.
    zlib: bool,
}

impl Binary<'_> {
    /// `len` bytes of the appended data from `start`, if it holds them.
    fn bytes(&self, start: usize, len: usize) -> Option<&[u8]> {
        self.appended.get(start..start.checked_add(len)?)
    }

    /// The header integer at `index` of the array at `at`.
    fn header(&self, at: usize, index: usize) -> Option<usize> {
        let start = at.checked_add(index.checked_mul(self.header_bytes)?)?;
        let b = self.bytes(start, self.header_bytes)?;
        let v = match self.header_bytes {
            4 => u32::from_le_bytes(b.try_into().ok()?) as u64,
            _ => u64::from_le_bytes(b.try_into().ok()?),
        };
        usize::try_from(v).ok()
    }

    /// The uncompressed bytes of the array at offset `at`.
    fn array(&self, at: usize) -> std::result::Result<Vec<u8>, String> {
        let short = || format!("the appended data ends inside the array at offset {at}");
        let int = |index| self.header(at, index).ok_or_else(short);
        if !self.zlib {
            let raw = self.bytes(at.saturating_add(self.header_bytes), int(0)?);
            return Ok(raw.ok_or_else(short)?.to_vec());
        }
        let (blocks, size, last) = (int(0)?, int(1)?, int(2)?);
        let mut start = blocks
            .checked_add(3)
            .and_then(|n| n.checked_mul(self.header_bytes))
            .and_then(|n| n.checked_add(at))
            .ok_or_else(short)?;
        let mut out = Vec::new();
        for k in 0..blocks {
            let compressed = int(3 + k)?;
            let block = self.bytes(start, compressed).ok_or_else(short)?;
            let want = if k + 1 == blocks && last > 0 {
                last
            } else {
                size
            };
            let mut raw = Vec::new();
            // At most `want` bytes plus one, so that a corrupt block cannot inflate without end.
            ZlibDecoder::new(block)
                .take(want as u64 + 1)
                .read_to_end(&mut raw)
                .map_err(|e| format!("block {k} of the array at offset {at}: {e}"))?;
            if raw.len() != want {
                return Err(format!(
                    "block {k} of the array at offset {at} holds {} bytes; its header says {want}",
                    raw.len()
                ));
            }
            out.extend(raw);
            start += compressed;
        }
        Ok(out)
    }
}

/// Little-endian values of VTK type `ty` as floats.
fn decode(bytes: &[u8], ty: &str) -> std::result::Result<Vec<f64>, String> {
    macro_rules! each {
        ($t:ty) => {{
            let n = std::mem::size_of::<$t>();
            if bytes.len() % n != 0 {
                return Err(format!(
                    "{} bytes are not a whole number of {ty}",
                    bytes.len()
                ));
            }
            bytes
                .chunks_exact(n)
                .map(|c| <$t>::from_le_bytes(c.try_into().expect("chunk of its size")) as f64)
                .collect()
        }};
    }
    Ok(match ty {
        "Float64" => each!(f64),
        "Float32" => each!(f32),
        "Int32" => each!(i32),
        "Int64" => each!(i64),
        "UInt8" => each!(u8),
        "UInt32" => each!(u32),
        "UInt64" => each!(u64),
        _ => return Err(format!("type {ty} is not one this reader knows")),
    })
}

/// Reads a `.vtu` file written by [`super::Grid::write`], in either encoding.
pub fn read_vtu(path: &Path) -> Result<VtuData> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    // The XML part ends where the raw appended data starts.
    let (xml_end, appended) = match find(&bytes, b"<AppendedData") {
        Some(at) => {
            let open = &bytes[at..];
            let underscore = open
                .iter()
                .position(|&b| b == b'>')
                .and_then(|gt| open[gt..].iter().position(|&b| b == b'_').map(|u| gt + u))
                .ok_or_else(|| bad(path, "AppendedData without its '_' marker"))?;
            (at, Some(&open[underscore + 1..]))
        }
        None => (bytes.len(), None),
    };
    let text = std::str::from_utf8(&bytes[..xml_end])
        .map_err(|_| bad(path, "the XML part is not UTF-8"))?;
    let binary = match appended {
        Some(appended) => {
            let file = text
                .find("<VTKFile")
                .map(|s| &text[s..s + text[s..].find('>').unwrap_or(0)])
                .ok_or_else(|| bad(path, "no VTKFile element"))?;
            let header_bytes = match attribute(file, "header_type").unwrap_or("UInt32") {
                "UInt32" => 4,
                "UInt64" => 8,
                other => return Err(bad(path, &format!("unknown header_type {other}"))),
            };
            let zlib = match attribute(file, "compressor") {
                None => false,
                Some("vtkZLibDataCompressor") => true,
                Some(other) => {
                    return Err(bad(
                        path,
                        &format!("compressor {other}: expected vtkZLibDataCompressor or none"),
                    ));
                }
            };
            Some(Binary {
                appended,
                header_bytes,
                zlib,
            })
        }
        None => None,
    };
    let mut data = VtuData::default();
    let mut rest = text;
    while let Some(open) = rest.find("<DataArray") {
        let after = &rest[open..];
        let tag_end = after
            .find('>')
            .ok_or_else(|| bad(path, "unterminated tag"))?;
        let tag = &after[..tag_end];
        let name = attribute(tag, "Name").unwrap_or("").to_string();
        let comps: usize = attribute(tag, "NumberOfComponents")
            .and_then(|c| c.parse().ok())
            .unwrap_or(1);
        let array_err = |e: String| bad(path, &format!("array '{name}': {e}"));
        let (values, next) = match attribute(tag, "format").unwrap_or("ascii") {
            "ascii" => {
                let body_end = after
                    .find("</DataArray>")
                    .ok_or_else(|| bad(path, "unterminated DataArray"))?;
                let values = after[tag_end + 1..body_end]
                    .split_ascii_whitespace()
                    .map(|t| t.parse::<f64>())
                    .collect::<std::result::Result<Vec<f64>, _>>()
                    .map_err(|e| array_err(e.to_string()))?;
                (values, body_end)
            }
            "appended" => {
                let b = binary.as_ref().ok_or_else(|| {
                    array_err("appended, but the file has no AppendedData".into())
                })?;
                let at: usize = attribute(tag, "offset")
                    .and_then(|o| o.trim().parse().ok())
                    .ok_or_else(|| array_err("appended without an offset".into()))?;
                let ty = attribute(tag, "type").unwrap_or("");
                let values = b
                    .array(at)
                    .and_then(|raw| decode(&raw, ty))
                    .map_err(array_err)?;
                (values, tag_end)
            }
            other => {
                return Err(array_err(format!(
                    "format {other}: expected ascii or appended"
                )));
            }
        };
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
        rest = &after[next..];
    }
    Ok(data)
}

/// Position of `needle` in `hay`.
fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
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
