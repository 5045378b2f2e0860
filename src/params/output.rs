//! Output settings (`[output]`): how a run writes its files. They change no result.
//!
//! ```toml
//! [output]
//! vtk_encoding = "binary"   # or "ascii"
//! ```

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// How VTK XML snapshots store their arrays.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum VtkEncoding {
    /// Raw appended data, zlib compressed (`vtkZLibDataCompressor`, UInt64 block headers):
    /// about a fifth of the ASCII size, with the same values bit for bit.
    #[default]
    Binary,
    /// Numbers as text (shortest round-trip form): exact, and readable in an editor.
    Ascii,
}

impl VtkEncoding {
    /// The name used in parameter files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            VtkEncoding::Binary => "binary",
            VtkEncoding::Ascii => "ascii",
        }
    }
}

impl fmt::Display for VtkEncoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for VtkEncoding {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "binary" => Ok(VtkEncoding::Binary),
            "ascii" => Ok(VtkEncoding::Ascii),
            _ => Err(format!(
                "output.vtk_encoding = \"{s}\" is unknown: expected \"binary\" or \"ascii\""
            )),
        }
    }
}

impl Serialize for VtkEncoding {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for VtkEncoding {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_str(EncodingVisitor)
    }
}

/// Reads the encoding's name; any other value is refused naming the key.
struct EncodingVisitor;

impl serde::de::Visitor<'_> for EncodingVisitor {
    type Value = VtkEncoding;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("output.vtk_encoding = \"binary\" or \"ascii\"")
    }

    fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<VtkEncoding, E> {
        s.parse().map_err(E::custom)
    }
}

/// The `[output]` table.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputParams {
    /// Encoding of the VTK snapshots (`vtk/*.vtu`). Default "binary".
    pub vtk_encoding: VtkEncoding,
}

#[cfg(test)]
mod tests {
    use super::super::Params;
    use std::path::Path;

    fn parse(text: &str) -> crate::Result<Params> {
        Params::from_toml_str(text, Path::new("test.toml"))
    }

    #[test]
    fn vtk_encoding_defaults_to_binary_and_round_trips() {
        let p = Params::default();
        assert_eq!(p.output.vtk_encoding, super::VtkEncoding::Binary);
        let text = p.to_toml_string();
        assert!(
            text.contains("[output]\nvtk_encoding = \"binary\""),
            "{text}"
        );
        let a = parse("[output]\nvtk_encoding = \"ascii\"\n").unwrap();
        assert_eq!(a.output.vtk_encoding, super::VtkEncoding::Ascii);
        assert_eq!(parse(&a.to_toml_string()).unwrap(), a);
    }

    #[test]
    fn unknown_vtk_encoding_is_named() {
        let err = parse("[output]\nvtk_encoding = \"base64\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("output.vtk_encoding") && err.contains("\"binary\" or \"ascii\""),
            "{err}"
        );
        let err = parse("[output]\nvtk_encoding = 1\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("output.vtk_encoding"), "{err}");
        let err = parse("[output]\nencoding = \"ascii\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("encoding") && err.contains("vtk_encoding"),
            "{err}"
        );
    }
}
