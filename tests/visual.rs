//! End-to-end tests of the visual outputs: `impact --snapshot-every-us`, the VTK files of
//! `impact` and `sample`, `shatter render` and `shatter report`.

use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_shatter");

fn run(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(BIN).args(args).output().expect("run shatter");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let (success, stdout, stderr) = run(args);
    assert!(success, "shatter {args:?} failed:\n{stdout}\n{stderr}");
    stdout
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// (time, file) of every DataSet of a .pvd file.
fn pvd(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let attr = |tag: &str, k: &str| {
        let key = format!("{k}=\"");
        let s = tag.find(&key).unwrap() + key.len();
        tag[s..s + tag[s..].find('"').unwrap()].to_string()
    };
    text.split("<DataSet")
        .skip(1)
        .map(|t| (attr(t, "timestep").parse().unwrap(), attr(t, "file")))
        .collect()
}

/// An attribute of the `Piece` of a .vtu file (NumberOfPoints, NumberOfCells).
fn piece_count(vtu: &Path, key: &str) -> usize {
    // The XML header is text in either encoding; binary data may follow it.
    let text = String::from_utf8_lossy(&std::fs::read(vtu).unwrap()).into_owned();
    let key = format!("{key}=\"");
    let s = text.find(&key).unwrap() + key.len();
    text[s..s + text[s..].find('"').unwrap()].parse().unwrap()
}

fn number_of_points(vtu: &Path) -> usize {
    piece_count(vtu, "NumberOfPoints")
}

/// The disk budget the README states for a compressed binary snapshot: at most this many bytes
/// per element, per intact bond and per broken bond, and per file for its XML.
const BYTES_PER_ELEMENT: usize = 200;
const BYTES_PER_BOND: usize = 40;
const BYTES_PER_BROKEN_BOND: usize = 42;
const BYTES_PER_HEADER: usize = 2048;

/// A 1 mm ball for 1 us into `out`, with `extra` options.
fn short_impact(out: &Path, extra: &[&str]) {
    let mut args = vec![
        "impact",
        "--radius-mm",
        "1",
        "--max-time-us",
        "1",
        "-o",
        p(out),
    ];
    args.extend(extra);
    ok(&args);
}

#[test]
fn impact_snapshots_render_and_report() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    ok(&[
        "impact",
        "--radius-mm",
        "1.5",
        "--velocity-m-s",
        "150",
        "--max-time-us",
        "6",
        "--snapshot-every-us",
        "2",
        "--thermo-every",
        "30",
        "-o",
        p(&out),
    ]);
    // Snapshots at 0, 2, 4 and 6 us, three parts each.
    let entries = pvd(&out.join("vtk/shatter.pvd"));
    let times: Vec<f64> = entries.iter().step_by(3).map(|e| e.0).collect();
    assert_eq!(times.len(), 4, "{entries:?}");
    for (k, t) in times.iter().enumerate() {
        assert!((t - 2e-6 * k as f64).abs() < 1e-12, "snapshot {k} at {t}");
    }
    assert_eq!(entries[11].1, "broken_000003.vtu");
    for (_, f) in &entries {
        assert!(out.join("vtk").join(f).is_file(), "{f}");
    }
    // The last snapshot, with stress and broken bonds, keeps within the README's budget.
    let vtk = out.join("vtk");
    let size = |f: &str| std::fs::metadata(vtk.join(f)).unwrap().len() as usize;
    let elements = piece_count(&vtk.join("particles_000003.vtu"), "NumberOfPoints");
    let bonds = piece_count(&vtk.join("bonds_000003.vtu"), "NumberOfCells");
    let broken = piece_count(&vtk.join("broken_000003.vtu"), "NumberOfCells");
    assert!(
        broken > 0,
        "the budget is checked on a snapshot with broken bonds"
    );
    let bytes = size("particles_000003.vtu") + size("bonds_000003.vtu") + size("broken_000003.vtu");
    let budget = 3 * BYTES_PER_HEADER
        + BYTES_PER_ELEMENT * elements
        + BYTES_PER_BOND * bonds
        + BYTES_PER_BROKEN_BOND * broken;
    assert!(
        bytes <= budget,
        "{bytes} B for {elements} elements, {bonds} bonds, {broken} broken; budget {budget} B"
    );
    // thermo.csv keeps its own interval (every 30 steps, 0.3 us) and the final row.
    let thermo = std::fs::read_to_string(out.join("thermo.csv")).unwrap();
    let t: Vec<f64> = thermo
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(t.len(), 600 / 30 + 1, "rows at 0, 0.3, ..., 6 us");
    assert!((t[1] - 0.3e-6).abs() < 1e-12 && (t[20] - 6e-6).abs() < 1e-12);

    let printed = ok(&["render", p(&out), "--time-us", "2.4"]);
    assert!(
        printed.contains("t = 2.00 us"),
        "nearest snapshot: {printed}"
    );
    for f in ["slab_phases.png", "slab_hoop_stress.png", "fragments.png"] {
        let bytes = std::fs::read(out.join("render").join(f)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    ok(&["report", p(&out)]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    // The three pictures of render and the report's own three figures.
    assert_eq!(html.matches("<img src=\"data:image/png;base64,").count(), 6);
    for f in [
        "energy_budget.png",
        "plate_force_broken_bonds.png",
        "fragment_masses.png",
    ] {
        let bytes = std::fs::read(out.join("report").join(f)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    assert!(html.contains("<p class=\"headline\">A crystalline sample of radius 1.5 mm"));
    assert!(html.contains("largest_fragment_mass_fraction") && html.contains("[beams]"));
    // A later run into the same folder replaces it whole, the report's files included.
    short_impact(&out, &[]);
    assert!(!out.join("report").exists() && !out.join("report.html").exists());
}

#[test]
fn final_state_is_written_without_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    ok(&[
        "impact",
        "--radius-mm",
        "1",
        "--velocity-m-s",
        "50",
        "--max-time-us",
        "1.05",
        "-o",
        p(&out),
    ]);
    let entries = pvd(&out.join("vtk/shatter.pvd"));
    assert_eq!(entries.len(), 3, "one snapshot: {entries:?}");
    assert!(
        (entries[0].0 - 1.05e-6).abs() < 1e-12,
        "at the end: {}",
        entries[0].0
    );
    let (success, _, err) = run(&["impact", "--snapshot-every-us", "0", "-o", p(&out)]);
    assert!(
        !success && err.contains("--snapshot-every-us 0 is invalid"),
        "{err}"
    );
}

#[test]
fn sample_is_written_for_paraview_and_renders() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    ok(&["sample", "crystalline", "--radius-mm", "1.2", "-o", p(&dir)]);
    let rows = std::fs::read_to_string(dir.join("particles.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(
        number_of_points(&dir.join("vtk/particles_000000.vtu")),
        rows
    );
    assert_eq!(number_of_points(&dir.join("vtk/broken_000000.vtu")), 0);
    ok(&["render", p(&dir)]);
    assert!(dir.join("render/slab_phases.png").is_file());
    let (success, _, err) = run(&["report", p(&dir)]);
    assert!(!success && err.contains("neither a run folder"), "{err}");
}

#[test]
fn vtk_encoding_is_chosen_by_flag_or_parameter_and_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let run_with = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        short_impact(&out, extra);
        let vtu = std::fs::read(out.join("vtk/bonds_000000.vtu")).unwrap();
        let params = std::fs::read_to_string(out.join("params.toml")).unwrap();
        (
            out,
            String::from_utf8_lossy(&vtu[..400]).into_owned(),
            params,
        )
    };
    let zlib = "compressor=\"vtkZLibDataCompressor\"";
    // The default: compressed binary, recorded in the resolved parameters.
    let (binary, head, params) = run_with("binary", &[]);
    assert!(head.contains(zlib), "{head}");
    assert!(
        params.contains("[output]\nvtk_encoding = \"binary\""),
        "{params}"
    );
    // The flag, and the parameter file (read back from the resolved set).
    let (ascii, head, params) = run_with("ascii", &["--vtk-encoding", "ascii"]);
    assert!(
        !head.contains(zlib) && head.contains("format=\"ascii\""),
        "{head}"
    );
    assert!(params.contains("vtk_encoding = \"ascii\""));
    let resolved = ascii.join("params.toml");
    let (_, head, _) = run_with("from_params", &["--params", p(&resolved)]);
    assert!(head.contains("format=\"ascii\""), "{head}");
    let (_, head, _) = run_with(
        "flag_wins",
        &["--params", p(&resolved), "--vtk-encoding", "binary"],
    );
    assert!(head.contains(zlib));
    // render reads both alike.
    for out in [&binary, &ascii] {
        let printed = ok(&["render", p(out)]);
        assert!(printed.contains("t = 1.00 us"), "{printed}");
    }
    let a = std::fs::read(ascii.join("render/slab_phases.png")).unwrap();
    let b = std::fs::read(binary.join("render/slab_phases.png")).unwrap();
    assert_eq!(
        a, b,
        "the same snapshot draws the same picture from either encoding"
    );
    // A sample folder follows the flag too.
    let s = tmp.path().join("sample");
    ok(&[
        "sample",
        "crystalline",
        "--radius-mm",
        "1",
        "--vtk-encoding",
        "ascii",
        "-o",
        p(&s),
    ]);
    let head = std::fs::read_to_string(s.join("vtk/particles_000000.vtu")).unwrap();
    assert!(head.contains("format=\"ascii\""));
    // Unknown values are refused, by the flag and by the parameter file.
    let s = tmp.path().join("refused");
    let (success, _, err) = run(&["impact", "--vtk-encoding", "base64", "-o", p(&s)]);
    assert!(
        !success && err.contains("base64") && err.contains("ascii"),
        "{err}"
    );
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[output]\nvtk_encoding = \"hdf5\"\n").unwrap();
    let (success, _, err) = run(&["impact", "--params", p(&bad), "-o", p(&s)]);
    assert!(!success && err.contains("output.vtk_encoding"), "{err}");
}
