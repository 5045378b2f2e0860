//! A small writer of VTK XML UnstructuredGrid (`.vtu`) and Collection (`.pvd`) files, ASCII
//! encoded (readable by ParaView, VTK, meshio and vtkio; numbers in Rust's shortest round-trip
//! exponent form, so values survive exactly).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use glam::DVec3;

use crate::{Error, Result};

/// Values of one data array.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// 64-bit floats.
    F64(Vec<f64>),
    /// 32-bit integers.
    I32(Vec<i32>),
}

impl Values {
    fn vtk_type(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::I32(_) => "Int32",
        }
    }

    fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::I32(v) => v.len(),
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

    /// Writes the grid as a `.vtu` file.
    pub fn write(&self, path: &Path) -> Result<()> {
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
        self.write_to(&mut w)
            .and_then(|()| w.flush())
            .map_err(|e| Error::io(path, e))
    }

    fn write_to(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(w, r#"<?xml version="1.0"?>"#)?;
        writeln!(
            w,
            r#"<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">"#
        )?;
        writeln!(w, "<UnstructuredGrid>")?;
        writeln!(
            w,
            r#"<Piece NumberOfPoints="{}" NumberOfCells="{}">"#,
            self.points.len(),
            self.n_cells()
        )?;
        writeln!(w, "<PointData>")?;
        for d in &self.point_data {
            write_array(w, d)?;
        }
        writeln!(w, "</PointData>\n<CellData>")?;
        for d in &self.cell_data {
            write_array(w, d)?;
        }
        writeln!(w, "</CellData>\n<Points>")?;
        write_array(w, &DataArray::vectors("Points", &self.points))?;
        writeln!(w, "</Points>\n<Cells>")?;
        let ppc = self.points_per_cell();
        let conn = self.connectivity.iter().map(|&c| c as i32).collect();
        write_array(w, &DataArray::ints("connectivity", conn))?;
        let offsets = (1..=self.n_cells()).map(|k| (k * ppc) as i32).collect();
        write_array(w, &DataArray::ints("offsets", offsets))?;
        writeln!(w, r#"<DataArray type="UInt8" Name="types" format="ascii">"#)?;
        write_lines(w, &vec![self.kind as i32; self.n_cells()], 1)?;
        writeln!(
            w,
            "</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>"
        )
    }
}

fn write_array(w: &mut impl Write, d: &DataArray) -> std::io::Result<()> {
    writeln!(
        w,
        r#"<DataArray type="{}" Name="{}" NumberOfComponents="{}" format="ascii">"#,
        d.values.vtk_type(),
        d.name,
        d.components
    )?;
    match &d.values {
        Values::F64(v) => write_lines(w, v, d.components)?,
        Values::I32(v) => write_lines(w, v, d.components)?,
    }
    writeln!(w, "</DataArray>")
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
