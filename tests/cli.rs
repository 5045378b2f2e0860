//! End-to-end tests of the `shatter` binary: `shatter impact`, `shatter sample crystalline`,
//! the files an impact writes (summary.json, thermo.csv, fragments.csv, broken_bonds.csv,
//! params.toml) and the error messages for bad input.
//!
//! Runs are kept small (2 mm spheres, ~400 particles) and bounded with `--max-time-us`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_shatter");

/// Mass of one crystalline element with the default Table I parameters (d = 0.5 mm, rho = 3000).
fn element_mass() -> f64 {
    3000.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.25e-3_f64.powi(3)
}

fn shatter(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run the shatter binary")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Runs `shatter args`, asserts success and returns stdout.
fn ok(args: &[&str]) -> String {
    let out = shatter(args);
    assert!(
        out.status.success(),
        "shatter {args:?} failed with {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stdout)
}

/// Runs `shatter args`, asserts a clean failure (non-zero exit, no panic, a message on stderr)
/// and returns stderr.
fn fail(args: &[&str]) -> String {
    let out = shatter(args);
    let err = text(&out.stderr);
    assert!(
        !out.status.success(),
        "shatter {args:?} succeeded but should have failed\nstdout:\n{}\nstderr:\n{err}",
        text(&out.stdout)
    );
    assert_ne!(
        out.status.code(),
        Some(101),
        "shatter {args:?} exited with the panic code\n{err}"
    );
    assert!(
        !err.contains("panicked"),
        "shatter {args:?} panicked:\n{err}"
    );
    assert!(
        !err.trim().is_empty(),
        "shatter {args:?} failed without a message"
    );
    err
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

fn read_summary(dir: &Path) -> Value {
    let s = std::fs::read_to_string(dir.join("summary.json")).expect("read summary.json");
    serde_json::from_str(&s).expect("summary.json is JSON")
}

fn f64_of(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("summary `{key}` is not a number: {}", v[key]))
}

fn u64_of(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("summary `{key}` is not an integer: {}", v[key]))
}

/// Header and rows of a CSV file.
fn read_csv(path: &Path) -> (Vec<String>, Vec<csv::StringRecord>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let header = r
        .headers()
        .unwrap()
        .iter()
        .map(str::to_string)
        .collect::<Vec<_>>();
    let rows = r
        .records()
        .collect::<Result<Vec<_>, _>>()
        .unwrap_or_else(|e| panic!("{path:?}: {e}"));
    (header, rows)
}

/// Column `name` of `rows` parsed as f64.
fn column(header: &[String], rows: &[csv::StringRecord], name: &str) -> Vec<f64> {
    let c = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"));
    rows.iter()
        .map(|r| {
            r[c].parse::<f64>()
                .unwrap_or_else(|_| panic!("column `{name}`: `{}` is not a number", &r[c]))
        })
        .collect()
}

fn assert_rel(a: f64, b: f64, tol: f64, what: &str) {
    let scale = a.abs().max(b.abs());
    assert!(
        (a - b).abs() <= tol * scale,
        "{what}: {a:e} vs {b:e} (relative difference {:e} > {tol:e})",
        (a - b).abs() / scale
    );
}

/// summary.json without its wall-clock fields (and, optionally, the sample description).
fn comparable(mut v: Value, drop_sample: bool) -> Value {
    let m = v.as_object_mut().expect("summary.json is an object");
    m.remove("wall_time_s").expect("wall_time_s present");
    m.remove("stage_wall_s").expect("stage_wall_s present");
    if drop_sample {
        m.remove("sample");
    }
    v
}

fn bytes(dir: &Path, file: &str) -> Vec<u8> {
    std::fs::read(dir.join(file)).unwrap_or_else(|e| panic!("{:?}: {e}", dir.join(file)))
}

const RESULT_CSVS: [&str; 3] = ["thermo.csv", "fragments.csv", "broken_bonds.csv"];

const THERMO_HEADER: &str = "time_s,kinetic_j,rotational_j,bond_energy_j,contact_energy_j,\
damping_loss_j,fracture_loss_j,energy_total_j,plate_force_n,broken_bonds,momentum_x,momentum_y,\
momentum_z,angular_momentum_x,angular_momentum_y,angular_momentum_z";

/// Sites and nearest-neighbor pairs of an hcp lattice of spacing a within a sphere of radius
/// `radius_over_a` a about a lattice site, counted in exact integer arithmetic (independent of
/// the generator, and of the lattice's orientation, which turns every site about the centre).
/// Basal layers k (spacing a sqrt(2/3)) hold the triangular lattice i a1 + j a2, odd layers
/// shifted by (a / 2, a / (2 sqrt(3))): with s = k mod 2, 6 x = 3 (2 i + j + s),
/// 6 y = sqrt(3) (3 j + s), 6 z = 2 sqrt(6) k, so that
/// 36 |r|^2 / a^2 = 9 (2 i + j + s)^2 + 3 (3 j + s)^2 + 24 k^2 is an integer, and a neighbor
/// pair is one at 36 exactly. Sites on the sphere itself count as inside.
fn hcp_counts(radius_over_a: f64) -> (usize, usize) {
    let limit = (36.0 * radius_over_a * radius_over_a + 1e-9).floor() as i64;
    let n = radius_over_a.ceil() as i64 + 2;
    let scaled = |(i, j, k): (i64, i64, i64)| {
        let s = k.rem_euclid(2);
        (3 * (2 * i + j + s), 3 * j + s, k)
    };
    let norm = |(x, y, k): (i64, i64, i64)| x * x + 3 * y * y + 24 * k * k;
    let mut sites = std::collections::HashSet::new();
    for k in -2 * n..=2 * n {
        for j in -2 * n..=2 * n {
            for i in -3 * n..=3 * n {
                if norm(scaled((i, j, k))) <= limit {
                    sites.insert((i, j, k));
                }
            }
        }
    }
    let mut pairs = 0;
    for &(i, j, k) in &sites {
        let (x, y, z) = scaled((i, j, k));
        for dk in -1..=1 {
            for dj in -2..=2 {
                for di in -2..=2 {
                    let q = (i + di, j + dj, k + dk);
                    let (qx, qy, qz) = scaled(q);
                    if q > (i, j, k) && sites.contains(&q) && norm((qx - x, qy - y, qz - z)) == 36 {
                        pairs += 1;
                    }
                }
            }
        }
    }
    (sites.len(), pairs)
}

/// Parses "N particles, M bonds" out of a line printed by the binary.
fn printed_counts(stdout: &str) -> (usize, usize) {
    let words: Vec<&str> = stdout.split_whitespace().collect();
    let before = |unit: &str| -> usize {
        let k = words
            .iter()
            .position(|w| w.trim_end_matches(',') == unit)
            .unwrap_or_else(|| panic!("no `{unit}` in {stdout:?}"));
        words[k - 1]
            .parse()
            .unwrap_or_else(|_| panic!("no count before `{unit}` in {stdout:?}"))
    };
    (before("particles"), before("bonds"))
}

// ---------------------------------------------------------------------------------------------
// 1. One impact: the five files and their consistency.
// ---------------------------------------------------------------------------------------------

#[test]
fn impact_writes_five_consistent_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let stdout = ok(&[
        "impact",
        "--radius-mm",
        "2",
        "--velocity-m-s",
        "30",
        "--max-time-us",
        "200",
        "--seed",
        "7",
        "-o",
        path_str(&out),
    ]);
    for f in [
        "summary.json",
        "thermo.csv",
        "fragments.csv",
        "broken_bonds.csv",
        "params.toml",
    ] {
        assert!(out.join(f).is_file(), "{f} not written");
    }

    // summary.json
    let s = read_summary(&out);
    for key in [
        "n_particles",
        "n_bonds",
        "mass_kg",
        "energy_j",
        "velocity_m_s",
        "seed",
        "broken_bonds",
        "n_fragments",
        "largest_fragment_mass_fraction",
        "m21",
        "steps",
        "simulated_time_s",
        "wall_time_s",
        "end_reason",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks `{key}`: {s}");
    }
    let n_particles = u64_of(&s, "n_particles") as usize;
    let n_bonds = u64_of(&s, "n_bonds") as usize;
    let mass = f64_of(&s, "mass_kg");
    let energy = f64_of(&s, "energy_j");
    let velocity = f64_of(&s, "velocity_m_s");
    let broken = u64_of(&s, "broken_bonds") as usize;
    let n_fragments = u64_of(&s, "n_fragments") as usize;
    let largest = f64_of(&s, "largest_fragment_mass_fraction");
    let steps = u64_of(&s, "steps");
    let sim_time = f64_of(&s, "simulated_time_s");
    let end_reason = s["end_reason"].as_str().expect("end_reason is a string");

    // The 2 mm hcp sphere of 0.5 mm elements: 4 spacings, with the 6 sites at exactly 4 a
    // (in the basal plane through the centre) inside.
    assert_eq!(hcp_counts(4.0), (389, 1902));
    assert_eq!((n_particles, n_bonds), (389, 1902));
    assert_eq!(printed_counts(&stdout), (n_particles, n_bonds), "{stdout}");
    assert_eq!(u64_of(&s, "seed"), 7);
    assert_eq!(velocity, 30.0);
    assert_rel(
        mass,
        n_particles as f64 * element_mass(),
        1e-12,
        "mass_kg vs n_particles * element mass",
    );
    assert_rel(
        energy,
        0.5 * mass * velocity * velocity,
        1e-12,
        "energy_j vs M v^2 / 2",
    );
    let dt = 1e-8;
    assert_eq!(f64_of(&s, "time_step_s"), dt);
    assert_rel(
        sim_time,
        steps as f64 * dt,
        1e-6,
        "simulated_time_s vs steps * dt",
    );
    // At 30 m/s the contact zone cracks (a few bonds, within the first ~11 us) and the run ends
    // quiet: exactly 50 us (5000 steps) after the later of first contact and last break, well
    // before the 200 us bound.
    assert_eq!(end_reason, "quiet");
    assert!(broken > 0 && broken < n_bonds / 10, "{broken} bonds broken");
    let last_break = f64_of(&s, "last_break_s");
    let quiet_from = last_break.max(f64_of(&s, "first_contact_s"));
    assert_eq!(steps, ((quiet_from + 50e-6) / dt).round() as u64, "{s}");
    assert!(n_fragments >= 1 && n_fragments <= n_particles);
    assert!(largest > 0.0 && largest <= 1.0, "{largest}");
    assert!(f64_of(&s, "m21") >= 0.0);
    assert!(f64_of(&s, "wall_time_s") > 0.0);

    // thermo.csv
    let thermo_text = std::fs::read_to_string(out.join("thermo.csv")).unwrap();
    assert_eq!(thermo_text.lines().next(), Some(THERMO_HEADER));
    let (th, tr) = read_csv(&out.join("thermo.csv"));
    assert_eq!(th.len(), 16);
    // t = 0, every 100 steps, and the end.
    assert!(tr.len() as u64 >= steps / 100, "{} thermo rows", tr.len());
    let time = column(&th, &tr, "time_s");
    assert_eq!(time[0], 0.0);
    assert!(
        time.windows(2).all(|w| w[0] < w[1]),
        "time_s not increasing"
    );
    assert_rel(*time.last().unwrap(), sim_time, 1e-9, "last thermo time");
    assert_rel(
        column(&th, &tr, "kinetic_j")[0],
        energy,
        1e-9,
        "kinetic energy at t = 0",
    );
    // Energy balance on every row: K at t = 0; then the integrator's bounded error in the
    // vibrational energy and the damping's rectangle rule (1.8e-5 of K at worst is observed,
    // and 1.2e-5 at the end, the summary's energy_balance_error). 1e-4 bounds that and is
    // under a fiftieth of each ledger term at its peak (contact energy 0.77 K, bond energy
    // 0.12 K, fracture loss 0.021 K, damping loss 0.0063 K).
    let total = column(&th, &tr, "energy_total_j");
    assert_rel(total[0], energy, 1e-12, "total energy at t = 0");
    let worst = total
        .iter()
        .map(|e| (e - energy).abs() / energy)
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "energy balance {worst:e} of K");
    assert_rel(
        f64_of(&s, "energy_balance_error"),
        (total.last().unwrap() - energy).abs() / energy,
        1e-9,
        "energy_balance_error vs the last row",
    );
    // Each row's total is the sum of its parts (six sums of ~400 positive terms, rounding
    // ~1e-16 of each).
    let parts = [
        "kinetic_j",
        "rotational_j",
        "bond_energy_j",
        "contact_energy_j",
        "damping_loss_j",
        "fracture_loss_j",
    ]
    .map(|c| column(&th, &tr, c));
    for (k, e) in total.iter().enumerate() {
        let sum: f64 = parts.iter().map(|p| p[k]).sum();
        assert!(
            (sum - e).abs() <= 1e-12 * energy,
            "row {k}: {sum:e} vs {e:e}"
        );
    }
    assert!(
        parts[4].last().unwrap() > &0.0 && parts[5].last().unwrap() > &0.0,
        "damping and fracture losses"
    );
    assert_rel(
        column(&th, &tr, "momentum_z")[0],
        -mass * velocity,
        1e-9,
        "momentum_z at t = 0",
    );
    let thermo_broken = column(&th, &tr, "broken_bonds");
    assert_eq!(thermo_broken[0], 0.0);
    assert_eq!(*thermo_broken.last().unwrap(), broken as f64);
    assert!(thermo_broken.windows(2).all(|w| w[0] <= w[1]));

    // fragments.csv
    let (fh, fr) = read_csv(&out.join("fragments.csv"));
    assert_eq!(
        fh,
        [
            "id",
            "n_particles",
            "mass_kg",
            "mass_fraction",
            "com_x",
            "com_y",
            "com_z",
            "v_x",
            "v_y",
            "v_z"
        ]
    );
    assert_eq!(fr.len(), n_fragments);
    let ids = column(&fh, &fr, "id");
    assert!(ids.iter().enumerate().all(|(k, &id)| id == k as f64));
    let fractions = column(&fh, &fr, "mass_fraction");
    let sum: f64 = fractions.iter().sum();
    assert!((sum - 1.0).abs() <= 1e-9, "mass fractions sum to {sum}");
    let counts = column(&fh, &fr, "n_particles");
    assert_eq!(counts.iter().sum::<f64>(), n_particles as f64);
    assert!(counts.iter().all(|&c| c >= 1.0));
    let masses: f64 = column(&fh, &fr, "mass_kg").iter().sum();
    assert_rel(masses, mass, 1e-9, "fragment masses vs mass_kg");
    assert!(
        fractions.windows(2).all(|w| w[0] >= w[1]),
        "fragments not largest first: {fractions:?}"
    );
    assert_eq!(fractions[0], largest, "first fragment vs summary largest");
    // The fragments' momenta add up to the sample's at the end (the last thermo row): the
    // same products m v summed in another order, rounding ~1e-16 of sum |m v| ~ M v.
    let mass_f = column(&fh, &fr, "mass_kg");
    for (axis, c) in ["x", "y", "z"].iter().enumerate() {
        let v = column(&fh, &fr, &format!("v_{c}"));
        let p: f64 = mass_f.iter().zip(&v).map(|(m, v)| m * v).sum();
        let want = *column(&th, &tr, &format!("momentum_{c}")).last().unwrap();
        assert!(
            (p - want).abs() <= 1e-12 * mass * velocity,
            "momentum {axis}: fragments {p:e} vs thermo {want:e}"
        );
    }

    // broken_bonds.csv
    let (bh, br) = read_csv(&out.join("broken_bonds.csv"));
    assert_eq!(
        bh,
        [
            "time_s", "x", "y", "z", "nx", "ny", "nz", "label", "mode", "bond", "x0", "y0", "z0"
        ]
    );
    assert_eq!(br.len(), broken);
    let mut bond_rows: Vec<usize> = br.iter().map(|r| r[9].parse().unwrap()).collect();
    assert!(bond_rows.iter().all(|&b| b < n_bonds));
    bond_rows.sort_unstable();
    bond_rows.dedup();
    assert_eq!(bond_rows.len(), broken, "a bond broke twice");
    for r in &br {
        assert_eq!(&r[7], "crystalline", "label of a crystalline sample's bond");
        assert!(&r[8] == "axial" || &r[8] == "bending", "mode `{}`", &r[8]);
    }
    let break_times = column(&bh, &br, "time_s");
    assert!(break_times.windows(2).all(|w| w[0] <= w[1]));
    assert!(break_times.iter().all(|&t| t > 0.0 && t <= sim_time));
    assert_eq!(*break_times.last().unwrap(), last_break);
    // The chord directions are unit vectors (a normalised vector is 1 to ~2e-16, and the
    // shortest round-trip text loses nothing); the midpoints and directions themselves are
    // checked against the particles in tests/physics.rs.
    let [nx, ny, nz] = ["nx", "ny", "nz"].map(|c| column(&bh, &br, c));
    for (k, ((x, y), z)) in nx.iter().zip(&ny).zip(&nz).enumerate() {
        let len = (x * x + y * y + z * z).sqrt();
        assert!((len - 1.0).abs() < 1e-15, "row {k}: |n| = {len}");
    }

    // params.toml is read back by --params: the same run without --max-time-us (it is in the
    // file) gives the same results.
    let params = std::fs::read_to_string(out.join("params.toml")).unwrap();
    for section in ["[elements]", "[beams]", "[plate]", "[interaction]", "[run]"] {
        assert!(params.contains(section), "params.toml lacks {section}");
    }
    let again = tmp.path().join("again");
    ok(&[
        "impact",
        "--radius-mm",
        "2",
        "--velocity-m-s",
        "30",
        "--seed",
        "7",
        "--params",
        path_str(&out.join("params.toml")),
        "-o",
        path_str(&again),
    ]);
    assert_eq!(
        comparable(read_summary(&again), false),
        comparable(s, false)
    );
    for f in RESULT_CSVS.iter().chain(&["params.toml"]) {
        assert!(bytes(&out, f) == bytes(&again, f), "{f} differs on re-run");
    }
}

// ---------------------------------------------------------------------------------------------
// 2. --energy-j
// ---------------------------------------------------------------------------------------------

#[test]
fn energy_sets_velocity() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let k = 0.5;
    ok(&[
        "impact",
        "--radius-mm",
        "2",
        "--energy-j",
        "0.5",
        "--max-time-us",
        "2",
        "-o",
        path_str(&out),
    ]);
    let s = read_summary(&out);
    let mass = f64_of(&s, "mass_kg");
    assert_rel(
        mass,
        u64_of(&s, "n_particles") as f64 * element_mass(),
        1e-12,
        "mass_kg",
    );
    assert_eq!(f64_of(&s, "energy_j"), k);
    assert_rel(
        f64_of(&s, "velocity_m_s"),
        (2.0 * k / mass).sqrt(),
        1e-12,
        "velocity from energy",
    );
    assert_eq!(s["end_reason"], "max_time");
    assert_rel(f64_of(&s, "simulated_time_s"), 2e-6, 1e-6, "max time");
}

// ---------------------------------------------------------------------------------------------
// 3. Determinism across thread counts
// ---------------------------------------------------------------------------------------------

#[test]
fn results_do_not_depend_on_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |threads: &str| -> PathBuf {
        let out = tmp.path().join(format!("t{threads}"));
        ok(&[
            "--threads",
            threads,
            "impact",
            "--radius-mm",
            "2",
            "--velocity-m-s",
            "150",
            "--max-time-us",
            "60",
            "-o",
            path_str(&out),
        ]);
        out
    };
    let (a, b) = (run("1"), run("2"));
    let sa = read_summary(&a);
    // The run must exercise breaking and fragmentation for the comparison to mean much.
    assert!(u64_of(&sa, "broken_bonds") > 100, "{sa}");
    assert!(u64_of(&sa, "n_fragments") > 10, "{sa}");
    assert_eq!(comparable(read_summary(&b), false), comparable(sa, false));
    for f in RESULT_CSVS {
        assert!(
            bytes(&a, f) == bytes(&b, f),
            "{f} differs between --threads 1 and --threads 2"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 4. sample crystalline -> impact --sample
// ---------------------------------------------------------------------------------------------

#[test]
fn written_sample_runs_like_generated_one() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ball");
    let stdout = ok(&[
        "sample",
        "crystalline",
        "--radius-mm",
        "2",
        "-o",
        path_str(&dir),
    ]);
    let (n_p, n_b) = printed_counts(&stdout);
    let (ph, pr) = read_csv(&dir.join("particles.csv"));
    assert_eq!(ph, ["x", "y", "z", "radius", "phase", "grain"]);
    let (bh, brows) = read_csv(&dir.join("bonds.csv"));
    assert_eq!(&bh[..3], ["i", "j", "label"]);
    assert_eq!((pr.len(), brows.len()), (n_p, n_b));
    assert!(column(&ph, &pr, "radius").iter().all(|&r| r == 0.25e-3));

    let args = |out: &Path| -> Vec<String> {
        [
            "impact",
            "--velocity-m-s",
            "150",
            "--max-time-us",
            "5",
            "-o",
            path_str(out),
        ]
        .map(String::from)
        .to_vec()
    };
    let from_file = tmp.path().join("from_file");
    let mut a = args(&from_file);
    a.extend(["--sample".into(), path_str(&dir).into()]);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let generated = tmp.path().join("generated");
    let mut a = args(&generated);
    a.extend(["--radius-mm".into(), "2".into()]);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());

    let (sf, sg) = (read_summary(&from_file), read_summary(&generated));
    assert_eq!(u64_of(&sf, "n_particles") as usize, n_p);
    assert_eq!(u64_of(&sf, "n_bonds") as usize, n_b);
    assert_eq!(u64_of(&sg, "n_particles") as usize, n_p);
    assert_eq!(u64_of(&sg, "n_bonds") as usize, n_b);
    // The folder holds the generated sample exactly, so the whole run is the same.
    assert_eq!(comparable(sf, true), comparable(sg, true));
    for f in RESULT_CSVS {
        assert!(
            bytes(&from_file, f) == bytes(&generated, f),
            "{f} differs between the written and the generated sample"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 5. The paper's 12.7 mm sphere
// ---------------------------------------------------------------------------------------------

#[test]
fn paper_size_crystalline_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("paper");
    let stdout = ok(&[
        "sample",
        "crystalline",
        "--radius-mm",
        "12.7",
        "-o",
        path_str(&dir),
    ]);
    let (n_p, n_b) = printed_counts(&stdout);
    let (_, pr) = read_csv(&dir.join("particles.csv"));
    let (_, br) = read_csv(&dir.join("bonds.csv"));
    assert_eq!((pr.len(), br.len()), (n_p, n_b), "printed vs written");
    // The lattice is deterministic: exactly the sites within 25.4 spacings of a site (none lies
    // on the sphere: 36 |r|^2 / a^2 is an integer and 36 R^2 / a^2 = 23225.76 is not), and
    // their nearest-neighbor pairs, counted independently. The paper's 97,058 elements and
    // 565,174 beams differ by 0.013% and 0.026% (its sphere is not centred on a site).
    assert_eq!(hcp_counts(25.4), (97_045, 565_026));
    assert_eq!((n_p, n_b), (97_045, 565_026));
}

// ---------------------------------------------------------------------------------------------
// 6. Bad input
// ---------------------------------------------------------------------------------------------

/// `impact` of a small sphere with `extra` arguments; asserts a clean failure that wrote no run
/// folder and returns stderr.
fn bad_impact(extra: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut args = vec![
        "impact",
        "--radius-mm",
        "2",
        "--max-time-us",
        "1",
        "-o",
        path_str(&out),
    ];
    args.extend_from_slice(extra);
    let err = fail(&args);
    assert!(
        !out.exists(),
        "a rejected run still created its output folder ({extra:?})"
    );
    err
}

/// `bad_impact` with a parameter file holding `toml`.
fn bad_params(toml: &str) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("params.toml");
    std::fs::write(&p, toml).unwrap();
    bad_impact(&["--params", path_str(&p)])
}

#[test]
fn params_unknown_key_is_named() {
    let err = bad_params("[beams]\nyoungs_modulus = 6e9\n");
    assert!(err.contains("youngs_modulus"), "{err}");
    assert!(err.contains("unknown"), "{err}");
    // The accepted names are offered.
    assert!(err.contains("youngs_modulus_pa"), "{err}");
    let err = bad_params("[beam]\nweibull_shape = 10.0\n");
    assert!(err.contains("beam"), "{err}");
    assert!(err.contains("unknown"), "{err}");
}

#[test]
fn params_negative_beam_stiffness() {
    let err = bad_params("[beams]\nyoungs_modulus_pa = -6e9\n");
    assert!(err.contains("beams.youngs_modulus_pa"), "{err}");
    assert!(err.contains("expected"), "{err}");
}

#[test]
fn params_zero_weibull_shape() {
    for t in [
        "[beams]\nweibull_shape = 0\n",
        "[beams]\nweibull_shape = 0.0\n",
    ] {
        let err = bad_params(t);
        assert!(err.contains("beams.weibull_shape"), "{t}: {err}");
        assert!(err.contains("> 0"), "{t}: {err}");
    }
}

#[test]
fn params_file_missing() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("no_such_params.toml");
    let err = bad_impact(&["--params", path_str(&p)]);
    assert!(err.contains("no_such_params.toml"), "{err}");
    assert!(err.to_lowercase().contains("no such file"), "{err}");
}

#[test]
fn params_malformed_toml() {
    let err = bad_params("[beams\nweibull_shape = 10.0\n");
    assert!(err.contains("params.toml"), "{err}");
    assert!(err.contains("line 1"), "{err}");
    let err = bad_params("[run]\ntime_step_s = = 1e-8\n");
    assert!(err.contains("line 2"), "{err}");
}

#[test]
fn unstable_time_step() {
    let err = bad_params("[run]\ntime_step_s = 1e-6\n");
    assert!(
        err.contains("unstable") || err.contains("critical"),
        "{err}"
    );
    assert!(err.contains("run.time_step_s"), "{err}");
}

#[test]
fn missing_sample_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let gone = tmp.path().join("no_such_sample");
    let err = bad_impact(&["--sample", path_str(&gone)]);
    assert!(err.contains("no_such_sample"), "{err}");
    assert!(err.contains("not found"), "{err}");
}

/// `path:LINE:` with LINE >= 1, where path ends in `file`.
fn names_file_and_line(err: &str, file: &str) -> Option<usize> {
    let at = err.find(&format!("{file}:"))? + file.len() + 1;
    let digits: String = err[at..].chars().take_while(char::is_ascii_digit).collect();
    let line: usize = digits.parse().ok()?;
    (line >= 1 && err[at + digits.len()..].starts_with(':')).then_some(line)
}

#[test]
fn bad_sample_fixtures() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/samples/bad");
    // What each known fixture must report: file, line, and a word of the reason.
    let known = [
        ("duplicate_bond", "bonds.csv", 3, "duplicate"),
        ("missing_column", "particles.csv", 1, "radius"),
        ("overlap", "particles.csv", 4, "overlap"),
        ("unknown_label", "bonds.csv", 2, "glassy"),
    ];
    let mut seen = Vec::new();
    for e in std::fs::read_dir(&root).unwrap() {
        let dir = e.unwrap().path();
        let name = dir.file_name().unwrap().to_str().unwrap().to_string();
        let err = bad_impact(&["--sample", path_str(&dir)]);
        let line = ["particles.csv", "bonds.csv"]
            .iter()
            .find_map(|f| names_file_and_line(&err, f));
        assert!(
            line.is_some(),
            "{name}: the message names no file and line: {err}"
        );
        if let Some(&(_, file, line, word)) = known.iter().find(|k| k.0 == name) {
            assert_eq!(
                names_file_and_line(&err, file),
                Some(line),
                "{name}: expected {file}:{line}: in {err}"
            );
            assert!(err.contains(word), "{name}: no `{word}` in {err}");
        }
        seen.push(name);
    }
    for (name, ..) in known {
        assert!(seen.iter().any(|s| s == name), "fixture {name} missing");
    }
}

#[test]
fn good_sample_fixture_runs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/samples/good/tiny");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    ok(&[
        "impact",
        "--sample",
        path_str(&root),
        "--velocity-m-s",
        "1",
        "--max-time-us",
        "1",
        "-o",
        path_str(&out),
    ]);
    let s = read_summary(&out);
    assert_eq!((u64_of(&s, "n_particles"), u64_of(&s, "n_bonds")), (4, 4));
}

#[test]
fn malformed_orientation() {
    for o in ["1,2", "1,2,3,4", "a,b,c"] {
        let err = bad_impact(&["--orientation", o]);
        assert!(err.contains(o), "{o}: {err}");
        assert!(err.contains("rx,ry,rz"), "{o}: {err}");
    }
}

#[test]
fn negative_energy() {
    // Separate or attached, the value reaches the energy check.
    for k in ["-1", "0", "NaN"] {
        for args in [
            vec!["--energy-j".to_string(), k.to_string()],
            vec![format!("--energy-j={k}")],
        ] {
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let err = bad_impact(&args);
            assert!(err.contains("collision energy"), "{k}: {err}");
            assert!(err.contains("expected a finite number > 0"), "{k}: {err}");
        }
    }
    let err = bad_impact(&["--velocity-m-s", "-5"]);
    assert!(err.contains("impact velocity -5 m/s is invalid"), "{err}");
}

#[test]
fn zero_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = path_str(&out);
    for args in [
        vec!["--threads", "0", "impact", "--radius-mm", "2", "-o", o],
        vec!["impact", "--threads", "0", "--radius-mm", "2", "-o", o],
        vec![
            "--threads",
            "0",
            "sample",
            "crystalline",
            "--radius-mm",
            "2",
            "-o",
            o,
        ],
    ] {
        let err = fail(&args);
        assert!(err.contains("--threads"), "{args:?}: {err}");
        assert!(err.contains("at least 1"), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote output");
    }
}

#[test]
fn bench_takes_a_params_file_and_writes_the_resolved_set_beside_its_csv() {
    // The file's values reach the timed runs (the peer harness times shatter without the
    // bonded pairs' contacts this way); `--dt` overrides the file's time step; the other keys
    // keep Table I's defaults.
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("nobc.toml");
    std::fs::write(
        &p,
        "[interaction]\nbonded_contacts = false\nfriction = 0.5\n[run]\ntime_step_s = 5e-9\n",
    )
    .unwrap();
    let csv = tmp.path().join("bench.csv");
    let args = [
        "bench",
        "--radius-mm",
        "1.5",
        "--steps",
        "5",
        "--threads",
        "1",
        "--params",
        path_str(&p),
        "--dt",
        "2e-8",
        "--csv",
        path_str(&csv),
    ];
    ok(&args);
    let (_, rows) = read_csv(&csv);
    assert_eq!(rows.len(), 1, "one case at one thread count");
    let written = shatter::params::Params::load(&tmp.path().join("bench.params.toml")).unwrap();
    let mut expected = shatter::params::Params::default();
    expected.interaction.bonded_contacts = false;
    expected.interaction.friction = 0.5;
    expected.run.time_step_s = 2e-8;
    assert_eq!(written, expected);

    let err = fail(&["bench", "--params", path_str(&tmp.path().join("none.toml"))]);
    assert!(err.contains("none.toml"), "{err}");
    let err = fail(&["bench", "--radius-mm", "1.5", "--dt", "0"]);
    assert!(err.contains("run.time_step_s"), "{err}");
}

#[test]
fn lattice_reports_the_constants_and_refuses_a_bad_block() {
    // The JSON's constants are the lattice's: the bulk modulus is the axial sum alone,
    // 4 EA / (3 sqrt 2 a^2) for Table I's beams (EA = 6 GPa x pi (0.25 mm)^2).
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("lattice.json");
    let out = ok(&[
        "lattice",
        "--block",
        "2,2,2",
        "--realizations",
        "2",
        "--json",
        path_str(&json),
    ]);
    assert!(
        out.contains("Young's modulus") && out.contains("block of [2, 2, 2] cells"),
        "{out}"
    );
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let ea = 6e9 * std::f64::consts::PI * 0.25e-3f64.powi(2);
    let want = 4.0 * ea / (3.0 * 2f64.sqrt() * 0.5e-3f64.powi(2));
    assert_rel(f64_of(&v, "bulk_pa"), want, 1e-6, "bulk modulus");
    assert_eq!(
        v["block_tension"][0]["strength_pa"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    for bad in ["1,2,3", "2,2", "x"] {
        let err = fail(&["lattice", "--block", bad]);
        assert!(
            err.contains("--block") || err.contains("cells"),
            "{bad}: {err}"
        );
    }
    assert!(fail(&["lattice", "--realizations", "0"]).contains("--realizations"));
}

// ---------------------------------------------------------------------------------------------
// Crushing tests
// ---------------------------------------------------------------------------------------------

#[test]
fn crush_writes_its_files_and_its_work_is_the_force_over_the_travel() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("crush");
    let stdout = ok(&[
        "crush",
        "--radius-mm",
        "2",
        "--max-displacement-mm",
        "0.05",
        "--every",
        "20",
        "-o",
        path_str(&out),
    ]);
    assert!(stdout.contains("peak force"), "{stdout}");
    for f in [
        "summary.json",
        "crush.csv",
        "fragments.csv",
        "broken_bonds.csv",
        "params.toml",
        "force_displacement.png",
        "vtk/shatter.pvd",
    ] {
        assert!(out.join(f).is_file(), "{f} not written");
    }
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["test"], "crush");
    assert_eq!(s["end_reason"], "max_displacement");
    let num = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k} missing"));
    assert!(num("energy_balance_error") < 1e-3, "{s}");
    // The travel ends within one step's travel (2 nm) of the maximum.
    assert!((num("final_displacement_m") - 0.05e-3).abs() < 3e-9, "{s}");

    let mut r = csv::Reader::from_path(out.join("crush.csv")).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        &header[..5],
        [
            "time_s",
            "displacement_m",
            "force_top_n",
            "force_bottom_n",
            "broken_bonds"
        ]
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let rows: Vec<Vec<f64>> = r
        .records()
        .map(|rec| rec.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    let (d, f, w) = (
        col("displacement_m"),
        col("force_top_n"),
        col("platen_work_j"),
    );
    // The work is the integral of the upper force over the travel: the trapezoid over the
    // rows (every 20 steps, 40 nm of travel) against the engine's sum over every step. The
    // force is smooth on that scale; the ball's rigid oscillation (a 125 us period, 6,250
    // steps) is resolved, so the two sums agree to well within 1%.
    let integral: f64 = rows
        .windows(2)
        .map(|p| 0.5 * (p[0][f] + p[1][f]) * (p[1][d] - p[0][d]))
        .sum();
    let work = rows.last().unwrap()[w];
    assert!(
        work > 0.0 && (integral - work).abs() < 0.01 * work,
        "{integral} vs {work}"
    );
    assert!((work - num("work_total_j")).abs() <= 1e-12 * work);
    // The peak is the largest force of the rows, or above it (it is taken at every step).
    let peak = rows.iter().map(|r| r[f]).fold(0.0, f64::max);
    assert!(num("peak_force_n") >= peak && num("peak_force_n") < 1.01 * peak);

    ok(&["render", path_str(&out)]);
    ok(&["report", path_str(&out)]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("compressed between two platens"), "headline");
    assert!(html.contains("peak_force_n"), "breakage table");
    assert!(out.join("report/force_displacement.png").is_file());
    // A second run replaces the first; an impact may not take the folder.
    let err = fail(&["impact", "--radius-mm", "2", "-o", path_str(&out)]);
    assert!(err.contains("shatter crush"), "{err}");
}

#[test]
fn crush_refuses_bad_settings_before_it_makes_a_folder() {
    for (extra, named) in [
        (&["--speed-m-s", "0"][..], "--speed-m-s"),
        (&["--speed-m-s", "-0.1"][..], "--speed-m-s"),
        (&["--speed-m-s", "nan"][..], "--speed-m-s"),
        (
            &["--stop-force-fraction", "1.5"][..],
            "--stop-force-fraction",
        ),
        (&["--max-displacement-mm", "0"][..], "--max-displacement-mm"),
        (
            &["--max-displacement-mm", "100"][..],
            "--max-displacement-mm",
        ),
        (&["--every", "0"][..], "--every"),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("crush");
        let mut args = vec!["crush", "--radius-mm", "2", "-o", path_str(&out)];
        args.extend_from_slice(extra);
        let err = fail(&args);
        assert!(err.contains(named), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} made its folder");
    }
}

#[test]
fn static_friction_holds_a_ball_that_viscous_friction_lets_tilt() {
    // A 2 mm hcp ball stands on one element at each platen. With the paper's viscous friction
    // it turns over whole near 0.16 mm of travel (docs/model-notes.md, "Crushing between
    // platens"); the static friction of `shatter crush` holds it to the travel asked.
    let tmp = tempfile::tempdir().unwrap();
    let end = |extra: &[&str], name: &str| {
        let out = tmp.path().join(name);
        let mut args = vec![
            "crush",
            "--radius-mm",
            "2",
            "--max-displacement-mm",
            "0.22",
            "--every",
            "1000",
            "-o",
            path_str(&out),
        ];
        args.extend_from_slice(extra);
        let out_text = shatter(&args);
        assert!(out_text.status.success(), "{}", text(&out_text.stderr));
        let s: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        (
            s["end_reason"].as_str().unwrap().to_string(),
            text(&out_text.stderr),
        )
    };
    let (viscous, warning) = end(&["--viscous-friction"], "viscous");
    assert_eq!(viscous, "gave_way");
    assert!(warning.contains("gave way"), "{warning}");
    let (held, _) = end(&[], "static");
    assert_ne!(held, "gave_way");
}
