//! A small writer of VTK XML UnstructuredGrid (`.vtu`) and Collection (`.pvd`) files, readable by
//! ParaView, VTK, meshio and vtkio, in one of two encodings ([`VtkEncoding`]):
//!
//! - ASCII: numbers in Rust's shortest round-trip exponent form, so values survive exactly;
//! - binary: every array as raw little-endian bytes in the file's `<AppendedData
//!   encoding="raw">`, zlib compressed in blocks of [`BLOCK_BYTES`] (`compressor=
//!   "vtkZLibDataCompressor"`, `header_type="UInt64"`). Each array starts with the header
//!   `[blocks, block size, size of the last partial block (0: none), compressed size of each
//!   block]`, then the compressed blocks. The bytes are the values' own, so a reader gets the
//!   ASCII file's values bit for bit.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use flate2::Compression;
use flate2::write::ZlibEncoder;
use glam::DVec3;
use rayon::prelude::*;

pub use crate::params::VtkEncoding;
use crate::{Error, Result};

/// Uncompressed bytes per zlib block of a binary array. zlib's window is 32 KiB, so larger
/// blocks gain little ratio; 256 KiB keeps the headers short and gives the threads work.
pub const BLOCK_BYTES: usize = 1 << 18;

/// zlib level 1. On a paper-size snapshot, whose bytes are mostly float mantissas, level 6
/// gives files 0.3% smaller in 1.3 to 2.4 times the time, and level 9 none smaller.
const LEVEL: Compression = Compression::fast();

/// Values of one data array.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// 64-bit floats.
    F64(Vec<f64>),
    /// 32-bit integers.
    I32(Vec<i32>),
    /// Bytes (cell types).
    U8(Vec<u8>),
}

impl Values {
    fn vtk_type(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::I32(_) => "Int32",
            Values::U8(_) => "UInt8",
        }
    }

    fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::I32(v) => v.len(),
            Values::U8(v) => v.len(),
        }
    }

    /// The values as little-endian bytes, as VTK's `byte_order="LittleEndian"` stores them.
    fn to_le_bytes(&self) -> Vec<u8> {
        match self {
            Values::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U8(v) => v.clone(),
        }
    }
}

/// A named point or cell data array with `components` values per item.
#[derive(Debug, Clone, PartialEq)]
pub struct DataArray {
    /// Name shown in ParaView.
    pub name: String,
    /// Components per point or cell (1 scalar, 3 vector, 9 tensor).
    pub components: usize,
    /// The values, item-major.
    pub values: Values,
}

impl DataArray {
    /// A scalar float array.
    pub fn scalars(name: &str, v: Vec<f64>) -> Self {
        Self::new(name, 1, Values::F64(v))
    }

    /// A scalar integer array.
    pub fn ints(name: &str, v: Vec<i32>) -> Self {
        Self::new(name, 1, Values::I32(v))
    }

    /// A 3-vector array.
    pub fn vectors(name: &str, v: &[DVec3]) -> Self {
        Self::new(
            name,
            3,
            Values::F64(v.iter().flat_map(|u| u.to_array()).collect()),
        )
    }

    /// An array of any width.
    pub fn new(name: &str, components: usize, values: Values) -> Self {
        Self {
            name: name.to_string(),
            components,
            values,
        }
    }
}

/// Cell kinds used here (VTK cell type ids).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellKind {
    /// VTK_VERTEX (1): one point per cell.
    Vertex = 1,
    /// VTK_LINE (3): two points per cell.
    Line = 3,
}

/// An unstructured grid whose cells are all of one kind.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Point coordinates, m.
    pub points: Vec<DVec3>,
    /// Cell kind.
    pub kind: CellKind,
    /// Point indices, `kind`'s number of points per cell.
    pub connectivity: Vec<u32>,
    /// Point data arrays.
    pub point_data: Vec<DataArray>,
    /// Cell data arrays.
    pub cell_data: Vec<DataArray>,
}

impl Grid {
    fn points_per_cell(&self) -> usize {
        match self.kind {
            CellKind::Vertex => 1,
            CellKind::Line => 2,
        }
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.connectivity.len() / self.points_per_cell()
    }

    /// Writes the grid as a `.vtu` file in `encoding`.
    pub fn write(&self, path: &Path, encoding: VtkEncoding) -> Result<()> {
        let (np, nc) = (self.points.len(), self.n_cells());
        for (d, n, what) in self
            .point_data
            .iter()
            .map(|d| (d, np, "point"))
            .chain(self.cell_data.iter().map(|d| (d, nc, "cell")))
        {
            if d.values.len() != n * d.components {
                return Err(Error::InvalidInput(format!(
                    "{what} data '{}' has {} values; expected {n} x {}",
                    d.name,
                    d.values.len(),
                    d.components
                )));
            }
        }
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut w = BufWriter::new(file);
        self.write_to(&mut w, encoding)
            .and_then(|()| w.flush())
            .map_err(|e| Error::io(path, e))
    }

    /// The points and cells as arrays: `Points`, then `connectivity`, `offsets`, `types`.
    fn geometry(&self) -> (DataArray, [DataArray; 3]) {
        let ppc = self.points_per_cell();
        let conn = self.connectivity.iter().map(|&c| c as i32).collect();
        let offsets = (1..=self.n_cells()).map(|k| (k * ppc) as i32).collect();
        let types = vec![self.kind as u8; self.n_cells()];
        (
            DataArray::vectors("Points", &self.points),
            [
                DataArray::ints("connectivity", conn),
                DataArray::ints("offsets", offsets),
                DataArray::new("types", 1, Values::U8(types)),
            ],
        )
    }

    fn write_to(&self, w: &mut impl Write, encoding: VtkEncoding) -> std::io::Result<()> {
        let (points, cells) = self.geometry();
        let sections: [(&str, Vec<&DataArray>); 4] = [
            ("PointData", self.point_data.iter().collect()),
            ("CellData", self.cell_data.iter().collect()),
            ("Points", vec![&points]),
            ("Cells", cells.iter().collect()),
        ];
        // Binary: every array compressed first, so that the header can give its offset.
        let blobs: Vec<Vec<u8>> = match encoding {
            VtkEncoding::Ascii => Vec::new(),
            VtkEncoding::Binary => sections
                .iter()
                .flat_map(|(_, arrays)| arrays)
                .map(|d| compress(&d.values.to_le_bytes()))
                .collect(),
        };
        writeln!(w, r#"<?xml version="1.0"?>"#)?;
        match encoding {
            VtkEncoding::Ascii => writeln!(
                w,
                r#"<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">"#
            )?,
            VtkEncoding::Binary => writeln!(
                w,
                r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64" compressor="vtkZLibDataCompressor">"#
            )?,
        }
        writeln!(w, "<UnstructuredGrid>")?;
        writeln!(
            w,
            r#"<Piece NumberOfPoints="{}" NumberOfCells="{}">"#,
            self.points.len(),
            self.n_cells()
        )?;
        let mut k = 0;
        let mut offset = 0;
        for (section, arrays) in &sections {
            writeln!(w, "<{section}>")?;
            for d in arrays {
                let head = format!(
                    r#"<DataArray type="{}" Name="{}" NumberOfComponents="{}""#,
                    d.values.vtk_type(),
                    d.name,
                    d.components
                );
                match encoding {
                    VtkEncoding::Ascii => {
                        writeln!(w, r#"{head} format="ascii">"#)?;
                        match &d.values {
                            Values::F64(v) => write_lines(w, v, d.components)?,
                            Values::I32(v) => write_lines(w, v, d.components)?,
                            Values::U8(v) => write_lines(w, v, d.components)?,
                        }
                        writeln!(w, "</DataArray>")?;
                    }
                    VtkEncoding::Binary => {
                        writeln!(w, r#"{head} format="appended" offset="{offset}"/>"#)?;
                        offset += blobs[k].len();
                    }
                }
                k += 1;
            }
            writeln!(w, "</{section}>")?;
        }
        writeln!(w, "</Piece>\n</UnstructuredGrid>")?;
        if encoding == VtkEncoding::Binary {
            // The data starts after the underscore; readers (meshio) want a newline before
            // the closing tag.
            w.write_all(b"<AppendedData encoding=\"raw\">\n_")?;
            for b in &blobs {
                w.write_all(b)?;
            }
            w.write_all(b"\n</AppendedData>\n")?;
        }
        writeln!(w, "</VTKFile>")
    }
}

/// One array's bytes as VTK's compressed binary form: the UInt64 header, then the zlib
/// blocks (compressed in parallel; the result does not depend on the thread count).
pub fn compress(bytes: &[u8]) -> Vec<u8> {
    let blocks: Vec<Vec<u8>> = bytes
        .par_chunks(BLOCK_BYTES)
        .map(|chunk| {
            let mut z = ZlibEncoder::new(Vec::new(), LEVEL);
            // Writing to a Vec cannot fail.
            z.write_all(chunk).expect("in-memory zlib");
            z.finish().expect("in-memory zlib")
        })
        .collect();
    let mut header = vec![
        blocks.len() as u64,
        BLOCK_BYTES as u64,
        (bytes.len() % BLOCK_BYTES) as u64,
    ];
    header.extend(blocks.iter().map(|b| b.len() as u64));
    let mut out: Vec<u8> = header.iter().flat_map(|h| h.to_le_bytes()).collect();
    for b in blocks {
        out.extend(b);
    }
    out
}

/// Values one item per line; floats in exponent form.
fn write_lines<T: VtkNumber>(w: &mut impl Write, v: &[T], per_line: usize) -> std::io::Result<()> {
    for item in v.chunks(per_line.max(1)) {
        for (k, x) in item.iter().enumerate() {
            if k > 0 {
                w.write_all(b" ")?;
            }
            x.put(w)?;
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}

trait VtkNumber {
    fn put(&self, w: &mut impl Write) -> std::io::Result<()>;
}

impl VtkNumber for f64 {
    fn put(&self, w: &mut impl Write) -> std::io::Result<()> {
        write!(w, "{self:e}")
    }
}

impl VtkNumber for i32 {
    fn put(&self, w: &mut impl Write) -> std::io::Result<()> {
        write!(w, "{self}")
    }
}

impl VtkNumber for u8 {
    fn put(&self, w: &mut impl Write) -> std::io::Result<()> {
        write!(w, "{self}")
    }
}

/// One entry of a `.pvd` collection: a file for part `part` at time `time` (s).
#[derive(Debug, Clone, PartialEq)]
pub struct CollectionEntry {
    /// Simulated time, s.
    pub time: f64,
    /// Part index (particles, bonds, broken bonds).
    pub part: usize,
    /// File name, relative to the `.pvd` file.
    pub file: String,
}

/// Writes a `.pvd` time series over `entries`.
pub fn write_collection(path: &Path, entries: &[CollectionEntry]) -> Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for e in entries {
        s.push_str(&format!(
            "<DataSet timestep=\"{:e}\" group=\"\" part=\"{}\" file=\"{}\"/>\n",
            e.time, e.part, e.file
        ));
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    std::fs::write(path, s).map_err(|e| Error::io(path, e))
}
