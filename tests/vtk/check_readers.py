"""Reads the same snapshots in ASCII and compressed binary with VTK's own reader and with meshio,
and checks that both readers get the same values from both encodings, bit for bit.

Usage: check_readers.py ASCII_VTK_DIR BINARY_VTK_DIR
Each folder holds a shatter.pvd series; the two must list the same files at the same times.
Prints one line per file and a closing "N passed, N failed" line; exits 1 on any failure.
"""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkCommand
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader


def series(folder):
    """(time, part, file) of every DataSet of the folder's shatter.pvd."""
    root = ET.parse(folder / "shatter.pvd").getroot()
    return [(d.get("timestep"), d.get("part"), d.get("file")) for d in root.iter("DataSet")]


def read_vtk(path):
    """Every array of a .vtu as VTK's XML reader gives it, by name; errors raise."""
    errors = []
    reader = vtkXMLUnstructuredGridReader()
    reader.AddObserver(vtkCommand.ErrorEvent, lambda obj, ev: errors.append(ev))
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    if errors or reader.GetErrorCode() != 0:
        raise RuntimeError(f"VTK could not read {path}: {errors}")
    out = {}
    if grid.GetNumberOfPoints() > 0:
        out["Points"] = vtk_to_numpy(grid.GetPoints().GetData())
    else:
        out["Points"] = np.zeros((0, 3))
    cells = grid.GetCells()
    out["connectivity"] = vtk_to_numpy(cells.GetConnectivityArray())
    out["offsets"] = vtk_to_numpy(cells.GetOffsetsArray())
    types = grid.GetCellTypes()  # the array of cell types (VTK >= 9.6)
    out["types"] = vtk_to_numpy(types) if types is not None else np.zeros(0, np.uint8)
    for kind, data in (("point", grid.GetPointData()), ("cell", grid.GetCellData())):
        for k in range(data.GetNumberOfArrays()):
            a = data.GetArray(k)
            out[f"{kind}:{a.GetName()}"] = vtk_to_numpy(a)
    return out


def read_meshio(path):
    """Every array of a .vtu as meshio gives it, by name."""
    m = meshio.read(path)
    out = {"Points": m.points}
    for b, block in enumerate(m.cells):
        out[f"cells:{b}:{block.type}"] = block.data
    for name, v in m.point_data.items():
        out[f"point:{name}"] = v
    for name, blocks in m.cell_data.items():
        for b, v in enumerate(blocks):
            out[f"cell:{b}:{name}"] = v
    return out


def same_bits(a, b):
    """Whether two arrays have the same dtype, shape and bytes (NaN equals itself, 0 != -0)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def compare(name, ascii_arrays, binary_arrays):
    """Problems found between one reader's view of the two encodings."""
    problems = []
    if sorted(ascii_arrays) != sorted(binary_arrays):
        problems.append(f"{name}: arrays {sorted(ascii_arrays)} vs {sorted(binary_arrays)}")
    for key in sorted(set(ascii_arrays) & set(binary_arrays)):
        a, b = ascii_arrays[key], binary_arrays[key]
        if not same_bits(a, b):
            problems.append(
                f"{name}: {key} differs (ascii {a.dtype}{a.shape}, binary {b.dtype}{b.shape})"
            )
    return problems


def main(ascii_dir, binary_dir):
    ascii_dir, binary_dir = Path(ascii_dir), Path(binary_dir)
    passed, failed = 0, 0
    files_a, files_b = series(ascii_dir), series(binary_dir)
    if files_a != files_b or not files_a:
        print(f"FAIL: the two series differ or are empty:\n  {files_a}\n  {files_b}")
        failed += 1
    for time, part, file in files_a:
        pa, pb = ascii_dir / file, binary_dir / file
        head = pb.read_bytes()[:400].decode("utf-8", "replace")
        problems = []
        if 'compressor="vtkZLibDataCompressor"' not in head or 'format="appended"' not in pb.read_text(
            "latin-1"
        ):
            problems.append(f"{file}: the binary file is not zlib-compressed appended data")
        if 'format="ascii"' not in pa.read_text("latin-1"):
            problems.append(f"{file}: the ASCII file is not ASCII")
        readers = "vtk and meshio"
        try:
            va, vb = read_vtk(pa), read_vtk(pb)
            problems += compare(f"{file} (vtk)", va, vb)
            n_values = sum(v.size for v in va.values())
            if len(va["types"]) == 0:
                # meshio 5.3 fails on any grid without cells (it indexes the first cell type),
                # in either encoding: VTK alone reads these.
                readers = "vtk (meshio cannot read a grid without cells)"
            else:
                ma, mb = read_meshio(pa), read_meshio(pb)
                problems += compare(f"{file} (meshio)", ma, mb)
                # The two readers agree with each other on the points and the point data
                # (meshio keeps a 1-component array as a column, VTK as a vector).
                for key, v in vb.items():
                    m = mb.get(key)
                    if key == "Points" or key.startswith("point:"):
                        if m is None or not same_bits(
                            v.reshape(len(v), -1), m.reshape(len(m), -1)
                        ):
                            problems.append(f"{file}: vtk and meshio disagree on {key}")
        except Exception as e:  # a reader that fails is a failed check, with its message
            problems.append(f"{file}: {type(e).__name__}: {e}")
            n_values = 0
        sa, sb = pa.stat().st_size, pb.stat().st_size
        if problems:
            failed += 1
            print(f"FAIL {file} (t = {time} s)")
            for p in problems:
                print(f"  {p}")
        else:
            passed += 1
            print(
                f"ok   {file} (t = {time} s): {n_values} values equal bit for bit in {readers}; "
                f"ascii {sa} B, binary {sb} B ({sa / max(sb, 1):.1f}x)"
            )
    print(f"vtk readers: {passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
