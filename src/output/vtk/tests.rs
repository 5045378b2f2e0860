//! Re-reads the written files with an independent reader (vtkio) and checks counts and fields;
//! the binary files must give this module's reader the ASCII files' values bit for bit.

use glam::{DQuat, DVec3};
use vtkio::model::{Attribute, Attributes, CellType, DataSet, Piece, UnstructuredGridPiece};

use super::read::{read_collection, read_vtu};
use super::*;
use crate::analysis::stress::love_weber_stress;
use crate::dem::BondEnergy;
use crate::impact::{Impact, ImpactSpeed};
use crate::params::Params;
use crate::sample::BondLabel;
use crate::sample::crystalline::hcp_sphere;

fn piece(path: &Path) -> UnstructuredGridPiece {
    let vtk = vtkio::Vtk::import(path).unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
    match vtk.data {
        DataSet::UnstructuredGrid { mut pieces, .. } => match pieces.remove(0) {
            Piece::Inline(p) => *p,
            _ => panic!("not inline"),
        },
        _ => panic!("not an unstructured grid"),
    }
}

/// (name, values) of every point or cell array.
fn arrays(a: &[Attribute]) -> Vec<(String, Vec<f64>)> {
    a.iter()
        .map(|at| match at {
            Attribute::DataArray(d) => (d.name.clone(), d.data.cast_into::<f64>().unwrap()),
            Attribute::Field { name, .. } => panic!("unexpected field {name}"),
        })
        .collect()
}

fn get<'a>(a: &'a [(String, Vec<f64>)], name: &str) -> &'a [f64] {
    &a.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no {name}"))
        .1
}

/// The piece's points.
fn points(p: &UnstructuredGridPiece) -> Vec<DVec3> {
    p.points
        .cast_into::<f64>()
        .unwrap()
        .chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect()
}

/// The piece's cells as lists of point indices.
fn cells(p: &UnstructuredGridPiece) -> Vec<Vec<u64>> {
    let (connectivity, offsets) = p.cells.cell_verts.clone().into_xml();
    let mut start = 0;
    offsets
        .iter()
        .filter(|&&o| o > 0)
        .map(|&o| {
            let cell = connectivity[start..o as usize].to_vec();
            start = o as usize;
            cell
        })
        .collect()
}

/// `v` as the flat x, y, z list of a VTK vector array.
fn flat(v: &[DVec3]) -> Vec<f64> {
    v.iter().flat_map(|p| p.to_array()).collect()
}

fn names(a: &Attributes, cell: bool) -> Vec<String> {
    let v = if cell { &a.cell } else { &a.point };
    arrays(v).into_iter().map(|(n, _)| n).collect()
}

#[test]
fn snapshots_round_trip_through_vtkio() {
    // A small ball with weak bonds hits the plate: after 3 us it has contacts, stress and breaks.
    let mut p = Params::default();
    p.beams.strain_threshold = 2e-4;
    let mut sample = hcp_sphere(1.0e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
    // Phases, grains and bond labels that vary from particle to particle and bond to bond (the
    // labels all resolve to the same [beams] material), so that a field written from the
    // wrong source or in the wrong order shows.
    for k in 0..sample.len() {
        sample.grain[k] = (k % 7) as i64 - 1;
        if k % 3 == 0 {
            sample.phase[k] = crate::sample::Phase::Amorphous;
        }
    }
    for (k, b) in sample.bonds.iter_mut().enumerate() {
        b.label = BondLabel::ALL[k % 4];
    }
    let mut imp =
        Impact::prepare(&sample, &p, ImpactSpeed::Velocity(50.0), DQuat::IDENTITY, 3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let bin = tempfile::tempdir().unwrap();
    let x0 = imp.sim.particles.x.clone();
    let mut series = VtkSeries::create(dir.path(), &sample, &x0, VtkEncoding::Ascii).unwrap();
    let mut binary = VtkSeries::create(bin.path(), &sample, &x0, VtkEncoding::Binary).unwrap();
    series.write(&imp.sim).unwrap();
    binary.write(&imp.sim).unwrap();
    for _ in 0..300 {
        imp.sim.step(BondEnergy::Skip);
    }
    series.write(&imp.sim).unwrap();
    binary.write(&imp.sim).unwrap();
    let sim = &imp.sim;
    let n = sim.particles.len();
    assert!(!sim.breaks.is_empty(), "the test needs broken bonds");

    let parts = piece(&dir.path().join("particles_000001.vtu"));
    assert_eq!(parts.num_points(), n);
    assert_eq!(parts.cells.types, vec![CellType::Vertex; n]);
    let expect = [
        "radius",
        "phase",
        "grain",
        "fragment",
        "velocity",
        "displacement",
        "stress",
        "stress_rr",
        "stress_tt",
        "stress_zz",
        "stress_rt",
        "stress_rz",
        "stress_tz",
    ];
    assert_eq!(names(&parts.data, false), expect);
    let pd = arrays(&parts.data.point);
    // Points, and every point array against the state or the sample, exactly (the writer's
    // reals are in shortest round-trip form, its integers are integers).
    assert_eq!(points(&parts), sim.particles.x);
    assert_eq!(
        cells(&parts),
        (0..n as u64).map(|a| vec![a]).collect::<Vec<_>>()
    );
    assert_eq!(get(&pd, "radius"), sim.particles.radius.as_slice());
    assert_eq!(get(&pd, "velocity"), flat(&sim.particles.v).as_slice());
    let phase: Vec<f64> = sample
        .phase
        .iter()
        .map(|p| match p {
            crate::sample::Phase::Crystalline => 0.0,
            crate::sample::Phase::Amorphous => 1.0,
        })
        .collect();
    assert_eq!(get(&pd, "phase"), phase.as_slice());
    let grain: Vec<f64> = sample.grain.iter().map(|&g| g as f64).collect();
    assert_eq!(get(&pd, "grain"), grain.as_slice());
    // Fragments: the connected components over the intact bonds, 0 the most massive. Checked
    // as a partition: both ends of every intact bond share an id, and each id's particles are
    // one fragment of find_fragments with that rank.
    let fragment = get(&pd, "fragment");
    for (i, j) in sim.intact_bonds() {
        assert_eq!(fragment[i as usize], fragment[j as usize], "bond {i}-{j}");
    }
    let frags = find_fragments(
        &sim.particles.mass,
        &sim.particles.x,
        &sim.particles.v,
        sim.intact_bonds(),
    );
    assert!(frags.len() > 1, "the test needs more than one fragment");
    for (id, f) in frags.iter().enumerate() {
        let members: Vec<u32> = (0..n as u32)
            .filter(|&a| fragment[a as usize] == id as f64)
            .collect();
        assert_eq!(members, f.particles, "fragment {id}");
    }
    let displacement: Vec<DVec3> = sim
        .particles
        .x
        .iter()
        .zip(&x0)
        .map(|(x, x0)| *x - *x0)
        .collect();
    assert_eq!(get(&pd, "displacement"), flat(&displacement).as_slice());
    let sigma = love_weber_stress(
        &sim.particles.x,
        &sim.particles.radius,
        &sim.bond_forces(),
        &sim.contact_forces(),
        HCP_PACKING_FRACTION,
    );
    let stress = get(&pd, "stress");
    assert_eq!(stress.len(), 9 * n);
    for (k, s) in sigma.iter().enumerate() {
        assert_eq!(&stress[9 * k..9 * k + 9], s.transpose().to_cols_array());
    }
    let bottom = (0..n)
        .min_by(|&a, &b| sim.particles.x[a].z.total_cmp(&sim.particles.x[b].z))
        .unwrap();
    assert!(
        stress[9 * bottom + 8] < 0.0,
        "the particle on the plate is compressed"
    );
    let disp = get(&pd, "displacement");
    assert!(
        disp[2] < -1e-5,
        "moved down about 50 m/s x 3 us: {}",
        disp[2]
    );

    let bonds = piece(&dir.path().join("bonds_000001.vtu"));
    let intact = sim.intact_bonds().count();
    assert_eq!(bonds.num_points(), n);
    assert_eq!(bonds.cells.types, vec![CellType::Line; intact]);
    assert_eq!(
        names(&bonds.data, true),
        [
            "label",
            "bond",
            "axial_force",
            "axial_stress",
            "circumferential_stress"
        ]
    );
    let cd = arrays(&bonds.data.cell);
    // The particle centres as points, one line per intact bond between its two particles,
    // with the bond's row in the sample and that row's label.
    assert_eq!(points(&bonds), sim.particles.x);
    let lines = cells(&bonds);
    let (ids, labels) = (get(&cd, "bond"), get(&cd, "label"));
    assert_eq!(
        (lines.len(), ids.len(), labels.len()),
        (intact, intact, intact)
    );
    let mut seen = std::collections::HashSet::new();
    for k in 0..intact {
        assert!(seen.insert(ids[k] as u32), "bond {} twice", ids[k]);
        let b = &sample.bonds[ids[k] as usize];
        assert_eq!(lines[k], [u64::from(b.i), u64::from(b.j)], "line {k}");
        assert_eq!(labels[k], b.label as i32 as f64, "line {k}");
    }
    let intact_pairs: std::collections::HashSet<(u32, u32)> = sim.intact_bonds().collect();
    assert!(
        lines
            .iter()
            .all(|l| intact_pairs.contains(&(l[0] as u32, l[1] as u32)))
    );
    let area = beam_area(p.beams.diameter_m);
    for (k, b) in sim.bond_forces().iter().enumerate() {
        let s = bond_stress(b, sim.particles.x[b.i as usize], area);
        assert_eq!(get(&cd, "circumferential_stress")[k], s.circumferential);
        assert_eq!(get(&cd, "axial_stress")[k], s.axial);
    }

    let broken = piece(&dir.path().join("broken_000001.vtu"));
    assert_eq!(broken.num_points(), 2 * sim.breaks.len());
    assert_eq!(broken.cells.types.len(), sim.breaks.len());
    let bd = arrays(&broken.data.cell);
    let times: Vec<f64> = sim.breaks.iter().map(|e| e.time).collect();
    assert_eq!(get(&bd, "break_time"), times.as_slice());
    // Each broken bond as a line between the current centres of its sample row's particles,
    // with its row, label and mode.
    let ends: Vec<DVec3> = sim
        .breaks
        .iter()
        .flat_map(|e| {
            let b = &sample.bonds[e.bond as usize];
            [sim.particles.x[b.i as usize], sim.particles.x[b.j as usize]]
        })
        .collect();
    assert_eq!(points(&broken), ends);
    let pairs: Vec<Vec<u64>> = (0..sim.breaks.len() as u64)
        .map(|k| vec![2 * k, 2 * k + 1])
        .collect();
    assert_eq!(cells(&broken), pairs);
    let of = |f: &dyn Fn(&crate::dem::BreakEvent) -> f64| -> Vec<f64> {
        sim.breaks.iter().map(f).collect()
    };
    assert_eq!(get(&bd, "bond"), of(&|e| e.bond as f64).as_slice());
    assert_eq!(get(&bd, "label"), of(&|e| e.label as i32 as f64).as_slice());
    assert_eq!(
        get(&bd, "mode"),
        of(&|e| match e.mode {
            crate::dem::laws::beam::BreakMode::Axial => 0.0,
            crate::dem::laws::beam::BreakMode::Bending => 1.0,
        })
        .as_slice()
    );
    assert_eq!(
        sim.breaks
            .iter()
            .map(|e| e.label)
            .collect::<std::collections::HashSet<_>>()
            .len(),
        4,
        "breaks of every label"
    );
    // Before the impact: nothing broken (an empty file is still valid), no stress.
    let broken0 = piece(&dir.path().join("broken_000000.vtu"));
    assert_eq!((broken0.num_points(), broken0.cells.types.len()), (0, 0));
    let pd0 = arrays(&piece(&dir.path().join("particles_000000.vtu")).data.point);
    // (touching neighbors may overlap by rounding, ~1e-19 m: negligible Hertz forces)
    assert!(
        get(&pd0, "stress").iter().all(|&s| s.abs() < 1e-3),
        "at rest, stress-free"
    );

    // The time series lists three parts per snapshot; this module's own reader agrees.
    let entries = read_collection(&dir.path().join(SERIES_FILE)).unwrap();
    assert_eq!(entries.len(), 6);
    assert_eq!(entries[3].0.time, sim.time);
    assert_eq!(entries[4].0.file, "bonds_000001.vtu");
    let own = read_vtu(&entries[4].1).unwrap();
    assert_eq!(own.connectivity.len(), 2 * intact);
    assert_eq!(
        own.scalars("circumferential_stress").unwrap(),
        get(&cd, "circumferential_stress")
    );

    // The binary series: the same files and times, and every array's values bit for bit.
    assert_eq!(
        std::fs::read(dir.path().join(SERIES_FILE)).unwrap(),
        std::fs::read(bin.path().join(SERIES_FILE)).unwrap()
    );
    for (e, ascii_path) in &entries {
        let binary_path = bin.path().join(&e.file);
        let text = std::fs::read(&binary_path).unwrap();
        let marker = b"compressor=\"vtkZLibDataCompressor\"";
        assert!(
            text.windows(marker.len()).any(|w| w == marker),
            "{}",
            e.file
        );
        let (a, b) = (
            read_vtu(ascii_path).unwrap(),
            read_vtu(&binary_path).unwrap(),
        );
        assert_eq!(bits(&flat(&a.points)), bits(&flat(&b.points)), "{}", e.file);
        assert_eq!(a.connectivity, b.connectivity, "{}", e.file);
        let mut names: Vec<&String> = a.arrays.keys().collect();
        names.sort();
        let mut bnames: Vec<&String> = b.arrays.keys().collect();
        bnames.sort();
        assert_eq!(names, bnames, "{}", e.file);
        for name in names {
            let (ca, va) = &a.arrays[name];
            let (cb, vb) = &b.arrays[name];
            assert_eq!((ca, bits(va)), (cb, bits(vb)), "{} {name}", e.file);
        }
        if e.file.starts_with("bonds_000001") || e.file.starts_with("particles_000001") {
            let (sa, sb) = (
                std::fs::metadata(ascii_path).unwrap().len(),
                std::fs::metadata(&binary_path).unwrap().len(),
            );
            assert!(2 * sb < sa, "{}: binary {sb} B, ascii {sa} B", e.file);
        }
    }
}

/// The bit patterns of `v` (so that -0.0 and 0.0 differ, and NaN equals itself).
fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn compressed_arrays_have_vtk_block_headers_and_survive_edge_sizes() {
    use super::xml::{BLOCK_BYTES, compress};
    // Empty, one short block, exactly two blocks, and two and a bit.
    for n in [0, 5, 2 * BLOCK_BYTES / 8, 2 * BLOCK_BYTES / 8 + 3] {
        let values: Vec<f64> = (0..n).map(|k| (k as f64).sqrt() * -1e-7).collect();
        let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        let c = compress(&bytes);
        let h = |k: usize| u64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap()) as usize;
        let blocks = bytes.len().div_ceil(BLOCK_BYTES);
        assert_eq!(
            (h(0), h(1), h(2)),
            (blocks, BLOCK_BYTES, bytes.len() % BLOCK_BYTES),
            "{n} values"
        );
        let compressed: usize = (0..blocks).map(|k| h(3 + k)).sum();
        assert_eq!(c.len(), 8 * (3 + blocks) + compressed, "{n} values");
        // Through a file and this module's reader.
        let grid = Grid {
            points: vec![DVec3::ZERO; n],
            kind: CellKind::Vertex,
            connectivity: (0..n as u32).collect(),
            point_data: vec![DataArray::scalars("v", values.clone())],
            cell_data: Vec::new(),
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.vtu");
        grid.write(&path, VtkEncoding::Binary).unwrap();
        let back = read_vtu(&path).unwrap();
        assert_eq!(
            bits(back.scalars("v").unwrap()),
            bits(&values),
            "{n} values"
        );
        assert_eq!(back.connectivity, grid.connectivity);
    }
}

#[test]
fn damaged_binary_files_are_errors_not_panics() {
    let n = 3000;
    let grid = Grid {
        points: (0..n).map(|k| DVec3::splat(k as f64)).collect(),
        kind: CellKind::Vertex,
        connectivity: (0..n as u32).collect(),
        point_data: vec![DataArray::scalars(
            "radius",
            (0..n).map(|k| 1.0 / (k as f64 + 1.0)).collect(),
        )],
        cell_data: Vec::new(),
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.vtu");
    grid.write(&path, VtkEncoding::Binary).unwrap();
    let good = std::fs::read(&path).unwrap();
    let data = good.windows(2).position(|w| w == b"\n_").unwrap() + 2;
    let cut = dir.path().join("cut.vtu");
    // Cut inside the data, a header that claims too much, and a flipped compressed byte.
    let mut cases = vec![good[..data + 100].to_vec()];
    let mut big = good.clone();
    big[data + 24..data + 32].copy_from_slice(&u64::MAX.to_le_bytes());
    cases.push(big);
    let mut flipped = good.clone();
    flipped[data + 40] ^= 0xff;
    cases.push(flipped);
    for (k, bytes) in cases.into_iter().enumerate() {
        std::fs::write(&cut, bytes).unwrap();
        let err = read_vtu(&cut).expect_err("a damaged file").to_string();
        assert!(
            err.contains("cut.vtu") && err.contains("array"),
            "case {k}: {err}"
        );
    }
}
