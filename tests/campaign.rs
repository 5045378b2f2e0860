//! End-to-end tests of `shatter campaign`, `shatter campaign merge` and `shatter export`: the
//! results database survives a SIGKILL and resumes without duplicates, shards merge into the
//! unsharded campaign, results do not depend on the thread count, bad campaign files fail
//! before any run, failed runs are recorded, and a stored run repeats alone with
//! `shatter impact`.
//!
//! Runs are tiny (1.5 mm hcp spheres, 159 particles, 15 us simulated: ~0.1 s each).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use rusqlite::Connection;

const BIN: &str = env!("CARGO_BIN_EXE_shatter");

/// 8 + 6 = 14 runs over two samples, an energy list and an energy range.
const SPEC: &str = r#"
seed = 7
realizations = 4
max_time_us = 15

[[samples]]
kind = "crystalline"
radius_mm = 1.5
energies_j = [0.05, 0.2]

[[samples]]
name = "tilted"
kind = "crystalline"
radius_mm = 1.5
orientation = "0,30,0"
energies_j = { from = 0.1, to = 0.3, count = 2 }
realizations = 3
"#;
const SPEC_RUNS: usize = 14;

fn shatter(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run the shatter binary")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ok(args: &[&str]) -> String {
    let out = shatter(args);
    assert!(
        out.status.success(),
        "shatter {args:?} failed\nstdout:\n{}\nstderr:\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stdout)
}

fn fail(args: &[&str]) -> String {
    let out = shatter(args);
    let err = text(&out.stderr);
    assert!(
        !out.status.success(),
        "shatter {args:?} succeeded:\n{}",
        text(&out.stdout)
    );
    assert_ne!(out.status.code(), Some(101), "panicked:\n{err}");
    assert!(!err.contains("panicked"), "panicked:\n{err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

fn write_spec(dir: &Path, name: &str, body: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

/// Runs the campaign `spec` into `out` with `extra` arguments.
fn campaign(spec: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["campaign", s(spec), "--out", s(out)];
    args.extend_from_slice(extra);
    ok(&args)
}

fn db(dir: &Path) -> Connection {
    Connection::open(dir.join("campaign.sqlite")).expect("open campaign.sqlite")
}

/// Every row of `sql`, each value as text (reals in shortest round-trip form).
fn rows(conn: &Connection, sql: &str) -> Vec<Vec<String>> {
    let mut st = conn.prepare(sql).unwrap();
    let n = st.column_count();
    st.query_map([], |r| {
        (0..n)
            .map(|k| {
                Ok(match r.get_ref(k)? {
                    rusqlite::types::ValueRef::Null => "NULL".to_string(),
                    rusqlite::types::ValueRef::Integer(i) => i.to_string(),
                    rusqlite::types::ValueRef::Real(f) => format!("{f:?}"),
                    rusqlite::types::ValueRef::Text(t) => text(t),
                    rusqlite::types::ValueRef::Blob(b) => format!("{b:?}"),
                })
            })
            .collect()
    })
    .unwrap()
    .collect::<Result<_, _>>()
    .unwrap()
}

/// Everything stored about the runs except row ids and wall-clock times, in key order.
#[derive(Debug, PartialEq)]
struct Dump {
    runs: Vec<Vec<String>>,
    fragments: Vec<Vec<String>>,
    breaks: Vec<Vec<String>>,
    campaign: Vec<Vec<String>>,
}

fn dump(dir: &Path) -> Dump {
    let c = db(dir);
    let cols: Vec<String> = rows(&c, "SELECT name FROM pragma_table_info('runs')")
        .into_iter()
        .map(|r| r[0].clone())
        .filter(|n| n != "id" && !n.starts_with("wall_"))
        .collect();
    assert!(cols.len() >= 29, "{cols:?}");
    let key = "r.sample, r.energy_j, r.realization";
    Dump {
        runs: rows(
            &c,
            &format!("SELECT {} FROM runs r ORDER BY {key}", cols.join(", ")),
        ),
        fragments: rows(
            &c,
            &format!(
                "SELECT {key}, f.* FROM fragments f JOIN runs r ON r.id = f.run_id \
                 ORDER BY {key}, f.rank"
            ),
        )
        .into_iter()
        .map(|mut r| {
            r.remove(3); // run_id
            r
        })
        .collect(),
        breaks: rows(
            &c,
            &format!(
                "SELECT {key}, b.* FROM breaks b JOIN runs r ON r.id = b.run_id \
                 ORDER BY {key}, b.seq"
            ),
        )
        .into_iter()
        .map(|mut r| {
            r.remove(3);
            r
        })
        .collect(),
        campaign: rows(
            &c,
            "SELECT fingerprint, spec_toml, params_toml, run_count FROM campaign",
        ),
    }
}

/// The uninterrupted, unsharded campaign on 2 threads, made once and shared by the tests.
fn reference() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let spec = write_spec(tmp.path(), "c.toml", SPEC);
        campaign(&spec, &tmp.path().join("out"), &["--threads", "2"]);
        tmp
    })
    .path()
}

fn reference_out() -> PathBuf {
    reference().join("out")
}

fn count_runs(dir: &Path) -> usize {
    // Opened without SQLITE_OPEN_CREATE, so polling never creates the file itself.
    let flags =
        rusqlite::OpenFlags::SQLITE_OPEN_READ_WRITE | rusqlite::OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let Ok(c) = Connection::open_with_flags(dir.join("campaign.sqlite"), flags) else {
        return 0;
    };
    c.query_row("SELECT count(*) FROM runs", [], |r| r.get::<_, i64>(0))
        .map_or(0, |n| n as usize)
}

#[test]
fn reference_campaign_is_complete_and_consistent() {
    let d = dump(&reference_out());
    assert_eq!(d.runs.len(), SPEC_RUNS);
    let c = db(&reference_out());
    let bad: i64 = c
        .query_row(
            "SELECT count(*) FROM runs r WHERE status != 'ok' OR n_fragments != \
             (SELECT count(*) FROM fragments f WHERE f.run_id = r.id) OR broken_bonds != \
             (SELECT count(*) FROM breaks b WHERE b.run_id = r.id)",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(
        bad, 0,
        "runs whose fragments or breaks do not match their summary"
    );
    let broken: i64 = c
        .query_row("SELECT sum(broken_bonds) FROM runs", [], |r| r.get(0))
        .unwrap();
    assert!(
        broken > 100,
        "the runs must break bonds to mean much: {broken}"
    );
    // Seeds are distinct across runs.
    let seeds: i64 = c
        .query_row("SELECT count(DISTINCT seed) FROM runs", [], |r| r.get(0))
        .unwrap();
    assert_eq!(seeds as usize, SPEC_RUNS);
    for f in [
        "campaign.toml",
        "params.toml",
        "samples/tilted/particles.csv",
    ] {
        assert!(reference_out().join(f).is_file(), "{f} not written");
    }
    // Running the same command again finds everything stored and runs nothing.
    let again = campaign(&reference().join("c.toml"), &reference_out(), &[]);
    assert!(again.contains(", 0 to run"), "{again}");
    assert_eq!(dump(&reference_out()), d);
}

#[test]
fn killed_campaign_resumes_without_duplicates() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), "c.toml", SPEC);
    let out = tmp.path().join("out");
    let mut child = Command::new(BIN)
        .args(["--threads", "1", "campaign", s(&spec), "--out", s(&out)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while count_runs(&out) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no runs committed"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the kill"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let at_kill = count_runs(&out);
    assert!(
        (3..SPEC_RUNS).contains(&at_kill),
        "{at_kill} runs stored at the kill: expected some, not all"
    );
    let resumed = campaign(&spec, &out, &["--threads", "2"]);
    assert!(
        resumed.contains(&format!(", {} to run", SPEC_RUNS - at_kill)),
        "{resumed}"
    );
    assert_eq!(dump(&out), dump(&reference_out()));
}

#[test]
fn shards_merge_into_the_whole_campaign() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), "c.toml", SPEC);
    let (a, b, m) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("m"),
    );
    let sa = campaign(&spec, &a, &["--shard", "0/2"]);
    campaign(&spec, &b, &["--shard", "1/2"]);
    assert!(sa.contains("holds 7, 7 to run"), "{sa}");
    assert_eq!(count_runs(&a) + count_runs(&b), SPEC_RUNS);
    ok(&["campaign", "merge", s(&m), s(&a), s(&b)]);
    assert_eq!(dump(&m), dump(&reference_out()));
    // Merging a shard again adds nothing.
    let again = ok(&["campaign", "merge", s(&m), s(&a)]);
    assert!(
        again.contains("0 runs added") && again.contains("7 duplicates"),
        "{again}"
    );
    assert_eq!(dump(&m), dump(&reference_out()));
    // A shard of another campaign is refused, naming both fingerprints.
    let other = write_spec(tmp.path(), "o.toml", &SPEC.replace("seed = 7", "seed = 8"));
    let o = tmp.path().join("o");
    campaign(&other, &o, &["--shard", "0/7"]);
    let err = fail(&["campaign", "merge", s(&tmp.path().join("m2")), s(&a), s(&o)]);
    assert!(err.contains("holds campaign"), "{err}");
    assert!(
        !tmp.path().join("m2").exists(),
        "a refused merge wrote its output"
    );
    // So is resuming a folder with another campaign file.
    let err = fail(&["campaign", s(&other), "--out", s(&a)]);
    assert!(
        err.contains("holds campaign") && err.contains("not this one"),
        "{err}"
    );
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), "c.toml", SPEC);
    let out = tmp.path().join("out");
    campaign(&spec, &out, &["--threads", "1"]);
    assert_eq!(dump(&out), dump(&reference_out()));
}

/// `shatter campaign` of `body` must fail naming `needle`, and write nothing.
fn bad_campaign(body: &str, needle: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), "c.toml", body);
    let out = tmp.path().join("out");
    let err = fail(&["campaign", s(&spec), "--out", s(&out)]);
    assert!(err.contains(needle), "expected `{needle}` in:\n{err}");
    assert!(
        err.contains("c.toml"),
        "the campaign file is not named:\n{err}"
    );
    assert!(
        !out.exists(),
        "a rejected campaign created its folder:\n{err}"
    );
}

#[test]
fn bad_campaign_files_fail_before_any_run() {
    let sample = "seed = 1\nrealizations = 2\n[[samples]]\nkind = \"crystalline\"\n";
    bad_campaign("seed = 1\n[[samples]\n", "line 2");
    bad_campaign("seed = 1\nrealisations = 2\n", "realisations");
    bad_campaign(
        &format!("{sample}radius_mm = 1.5\nenergies_j = [0.1]\ncolour = 1\n"),
        "colour",
    );
    bad_campaign(
        &format!("{sample}radius_mm = 1.5\nenergies_j = []\n"),
        "energies_j is empty",
    );
    bad_campaign(
        &format!("{sample}radius_mm = -1.5\nenergies_j = [0.1]\n"),
        "radius_mm = -1.5",
    );
    bad_campaign(
        "seed = 1\nrealizations = 1\n[[samples]]\nkind = \"amorphous\"\nradius_mm = 0.6\n\
         energies_j = [0.1]\n",
        "a packed sample needs 1.5 to 100",
    );
    bad_campaign(
        "seed = 1\nrealizations = 1\n[[samples]]\nsample = \"no_such_folder\"\n\
         energies_j = [0.1]\n",
        "no_such_folder",
    );
    // The hcp generator refuses a radius of more than 200 element diameters.
    bad_campaign(
        &format!(
            "{sample}radius_mm = 1.5\nenergies_j = [0.1]\n[[samples]]\nkind = \
             \"crystalline\"\nradius_mm = 500\nenergies_j = [0.1]\n"
        ),
        "samples[1] ('crystalline-500mm') cannot be made",
    );
    bad_campaign(
        &format!("{sample}radius_mm = 1.5\nenergies_j = [0.1]\n[samples.run]\n"),
        "unknown field `run`",
    );
    bad_campaign(
        &format!("{sample}radius_mm = 1.5\nenergies_j = [0.1]\nparams = \"missing.toml\"\n"),
        "missing.toml",
    );
    for (extra, needle) in [
        (
            "energies_j = [0.1]\n",
            "a crushing test has no collision energy",
        ),
        (
            "angle_deg = 30\n",
            "`angle_deg` is given with test = \"crush\"",
        ),
        (
            "max_time_us = 30\n",
            "`max_time_us` is given with test = \"crush\"",
        ),
        ("speed_m_s = 0\n", "platen speed 0 m/s is invalid"),
        (
            "stop_force_fraction = 1\n",
            "stop force fraction 1 is invalid",
        ),
        // The 1.5 mm sphere is 3 mm high between the platens.
        ("max_displacement_mm = 5\n", "maximum displacement"),
    ] {
        bad_campaign(
            &format!("{sample}radius_mm = 1.5\ntest = \"crush\"\n{extra}"),
            needle,
        );
    }
    bad_campaign(
        &format!("{sample}radius_mm = 1.5\nenergies_j = [0.1]\nspeed_m_s = 0.2\n"),
        "`speed_m_s` applies to crushing tests only",
    );
}

#[test]
fn a_crushing_campaign_gives_the_breakage_forces_and_their_weibull_fit() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(
        tmp.path(),
        "c.toml",
        "seed = 5\nrealizations = 4\n[[samples]]\nname = \"granule\"\nkind = \"crystalline\"\n\
         radius_mm = 1.5\ntest = \"crush\"\nspeed_m_s = 0.5\n",
    );
    let out = tmp.path().join("out");
    let printed = campaign(&spec, &out, &["--threads", "2"]);
    assert!(
        printed.contains("granule (crystalline): 4 runs"),
        "{printed}"
    );
    let c = db(&out);
    let runs = rows(
        &c,
        "SELECT test, energy_j, velocity_m_s, angle_deg, speed_m_s, peak_force_n, end_reason, \
         seed, steps, broken_bonds, displacement_at_peak_m, work_to_peak_j FROM runs \
         ORDER BY realization",
    );
    assert_eq!(runs.len(), 4);
    for r in &runs {
        assert_eq!(&r[..5], ["crush", "0.0", "NULL", "NULL", "0.5"], "{r:?}");
        assert!(r[5].parse::<f64>().unwrap() > 0.0, "{r:?}");
    }
    // Each stored test repeats alone with `shatter crush`, to the bit.
    let r = &runs[2];
    let sample = out.join("samples").join("granule");
    let again = tmp.path().join("again");
    ok(&[
        "crush",
        "--sample",
        s(&sample),
        "--params",
        s(&sample.join("params.toml")),
        "--seed",
        &r[7],
        "--speed-m-s",
        "0.5",
        "-o",
        s(&again),
    ]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("summary.json")).unwrap())
            .unwrap();
    let num = |k: &str| format!("{:?}", summary[k].as_f64().unwrap());
    assert_eq!(num("peak_force_n"), r[5]);
    assert_eq!(summary["steps"].as_u64().unwrap().to_string(), r[8]);
    assert_eq!(summary["broken_bonds"].as_u64().unwrap().to_string(), r[9]);
    assert_eq!(num("displacement_at_peak_m"), r[10]);
    assert_eq!(num("work_to_peak_j"), r[11]);

    // The analysis: every test in breakage_forces.csv with its stored force, the breakages'
    // mean in strength.csv, and the Weibull plot.
    let analysis = out.join("analysis");
    let (h, tests) = read_csv(&analysis.join("breakage_forces.csv"));
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    assert_eq!(tests.len(), 4);
    let mut stored: Vec<f64> = runs.iter().map(|r| r[5].parse().unwrap()).collect();
    stored.sort_by(f64::total_cmp);
    let listed: Vec<f64> = tests
        .iter()
        .map(|t| t[col("peak_force_N")].parse().unwrap())
        .collect();
    assert_eq!(listed, stored, "ascending, exactly as stored");
    let broke: Vec<f64> = runs
        .iter()
        .filter(|r| r[6] == "force_drop")
        .map(|r| r[5].parse().unwrap())
        .collect();
    for t in &tests {
        assert_eq!(
            &t[col("censored")] == "true",
            &t[col("end_reason")] != "force_drop"
        );
    }
    let (h, fits) = read_csv(&analysis.join("strength.csv"));
    let fit = |n: &str| fits[0][h.iter().position(|c| c == n).unwrap()].to_string();
    // The hcp ball's tip element breaks out in every test (docs/model-notes.md, "Crushing
    // between platens"), so every test ends in a force drop.
    assert_eq!(broke.len(), 4, "{runs:?}");
    assert_eq!(fit("breakages"), "4");
    let mean = broke.iter().sum::<f64>() / 4.0;
    let listed: f64 = fit("breakage_force_mean_N").parse().unwrap();
    assert!((listed - mean).abs() <= 1e-12 * mean, "{listed} vs {mean}");
    assert_eq!(fit("status"), "ok", "{}", fit("reason"));
    // Without censoring F_0 = (mean of F^m)^(1/m), a power mean: within the forces' span.
    let f0: f64 = fit("F0_N").parse().unwrap();
    assert!(stored[0] <= f0 && f0 <= stored[3], "{f0} vs {stored:?}");
    for f in ["breakage_force_weibull.png", "breakage_force_weibull.svg"] {
        assert!(analysis.join(f).is_file(), "{f}");
    }
    // Impact figures are neither drawn nor noted as skipped for a campaign without impacts.
    let json = std::fs::read_to_string(analysis.join("analysis.json")).unwrap();
    assert!(!json.contains("fig3_largest_fragment skipped"), "{json}");
    ok(&["report", s(&out)]);
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("Weibull modulus m"), "no strength table");
    ok(&["export", s(&out)]);
    let (h, rows) = read_csv(&out.join("runs.csv"));
    assert!(h.iter().any(|c| c == "peak_force_n") && h.iter().any(|c| c == "test"));
    assert_eq!(rows.len(), 4);
}

#[test]
fn failed_run_is_recorded_and_the_others_complete() {
    let tmp = tempfile::tempdir().unwrap();
    // At 1e20 J an element would overlap the plate by far more than its radius.
    let spec = write_spec(
        tmp.path(),
        "c.toml",
        "seed = 1\nrealizations = 2\nmax_time_us = 5\n[[samples]]\nkind = \"crystalline\"\n\
         radius_mm = 1.5\nenergies_j = [0.1, 1e20]\n",
    );
    let out = tmp.path().join("out");
    // The campaign stores every run and then exits non-zero for the failed ones.
    let args = ["campaign", s(&spec), "--out", s(&out)];
    let err = fail(&args);
    assert!(err.contains("2 of the campaign's runs failed"), "{err}");
    let stdout = text(&shatter(&args).stdout);
    assert!(stdout.contains(", 0 to run"), "{stdout}");
    let c = db(&out);
    let r = rows(
        &c,
        "SELECT energy_j, status, error, n_fragments FROM runs ORDER BY energy_j, realization",
    );
    assert_eq!(r.len(), 4);
    for row in &r[..2] {
        assert_eq!(
            (row[1].as_str(), row[2].as_str()),
            ("ok", "NULL"),
            "{row:?}"
        );
    }
    for row in &r[2..] {
        assert_eq!(row[1], "failed", "{row:?}");
        assert!(
            row[2].contains("beyond the contact law") && row[2].contains("--energy-j"),
            "{row:?}"
        );
        assert_eq!(row[3], "NULL");
    }
    // Failed runs are not retried on resume unless asked (above); retried, they fail again.
    let args = ["campaign", s(&spec), "--out", s(&out), "--retry-failed"];
    fail(&args);
    let retried = text(&shatter(&args).stdout);
    assert!(
        retried.contains(", 2 to run") && retried.contains("(2 failed)"),
        "{retried}"
    );
    assert_eq!(count_runs(&out), 4);
}

/// Header and rows of a CSV file.
fn read_csv(path: &Path) -> (Vec<String>, Vec<csv::StringRecord>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let header = r.headers().unwrap().iter().map(str::to_string).collect();
    (header, r.records().collect::<Result<_, _>>().unwrap())
}

#[test]
fn export_writes_one_row_per_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("copy");
    std::fs::create_dir_all(&dir).unwrap();
    // Export from a copy: the shared reference folder stays as it is.
    ok(&["campaign", "merge", s(&dir), s(&reference_out())]);
    ok(&["export", s(&dir)]);
    let (h, runs) = read_csv(&dir.join("runs.csv"));
    assert_eq!(runs.len(), SPEC_RUNS);
    assert_eq!(
        h[..7],
        [
            "sample",
            "kind",
            "energy_j",
            "realization",
            "seed",
            "run_index",
            "status"
        ]
    );
    for col in [
        "n_particles",
        "n_bonds",
        "mass_kg",
        "velocity_m_s",
        "orientation_deg",
        "broken_bonds",
        "broken_fraction",
        "n_fragments",
        "largest_fragment_mass_fraction",
        "m21",
        "time_step_s",
        "steps",
        "simulated_time_s",
        "first_contact_s",
        "last_break_s",
        "wall_time_s",
        "end_reason",
        "energy_balance_error",
        "damping_loss_j",
        "fracture_loss_j",
        "version",
    ] {
        assert!(h.iter().any(|c| c == col), "runs.csv lacks `{col}`: {h:?}");
    }
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let n_frag: usize = runs
        .iter()
        .map(|r| r[col("n_fragments")].parse::<usize>().unwrap())
        .sum();
    let n_break: usize = runs
        .iter()
        .map(|r| r[col("broken_bonds")].parse::<usize>().unwrap())
        .sum();
    let (fh, frags) = read_csv(&dir.join("fragments.csv"));
    assert_eq!(
        fh,
        [
            "sample",
            "kind",
            "energy_j",
            "realization",
            "seed",
            "rank",
            "n_particles",
            "mass_kg",
            "mass_fraction"
        ]
    );
    assert_eq!(frags.len(), n_frag);
    let (bh, breaks) = read_csv(&dir.join("breaks.csv"));
    assert_eq!(
        bh[5..],
        [
            "seq", "time_s", "x", "y", "z", "nx", "ny", "nz", "label", "mode", "bond", "x0", "y0",
            "z0"
        ]
    );
    assert_eq!(breaks.len(), n_break);
    // The mass fractions of each run's fragments add up to one.
    let first = &runs[0];
    let sum: f64 = frags
        .iter()
        .filter(|f| f[0] == first[0] && f[2] == first[2] && f[3] == first[3])
        .map(|f| f[8].parse::<f64>().unwrap())
        .sum();
    assert!((sum - 1.0).abs() < 1e-12, "{sum}");

    // Every cell against the database, column by column under its header's name: integers and
    // text exactly, reals bit for bit (the export writes Rust's shortest round-trip form), NULL
    // as an empty cell. runs.csv holds every column of `runs` but the row id, in table order.
    let c = db(&dir);
    let table: Vec<String> = rows(&c, "SELECT name FROM pragma_table_info('runs')")
        .into_iter()
        .map(|r| r[0].clone())
        .filter(|n| n != "id")
        .collect();
    assert_eq!(h, table, "runs.csv columns vs the runs table");
    let key = "r.sample, r.energy_j, r.realization";
    let run_key = "r.sample, r.kind, r.energy_j, r.realization, r.seed";
    let cells = [
        (
            "runs.csv",
            format!("SELECT r.* FROM runs r ORDER BY {key}"),
            SPEC_RUNS,
        ),
        (
            "fragments.csv",
            format!(
                "SELECT {run_key}, f.rank, f.n_particles, f.mass_kg, f.mass_fraction \
                 FROM fragments f JOIN runs r ON r.id = f.run_id ORDER BY {key}, f.rank"
            ),
            n_frag,
        ),
        (
            "breaks.csv",
            format!(
                "SELECT {run_key}, b.seq, b.time_s, b.x, b.y, b.z, b.nx, b.ny, b.nz, b.label, \
                 b.mode, b.bond, b.x0, b.y0, b.z0 FROM breaks b JOIN runs r ON r.id = b.run_id \
                 ORDER BY {key}, b.seq"
            ),
            n_break,
        ),
    ]
    .into_iter()
    .map(|(file, sql, n)| {
        let (rows, cells) = csv_matches_db(&dir.join(file), &c, &sql);
        assert_eq!(rows, n, "{file} rows");
        cells
    })
    .sum::<usize>();
    assert!(cells > 10_000, "only {cells} cells compared");
}

/// Compares every cell of the CSV file `path` with the row and column of the same name that
/// `sql` gives (same row order); returns the numbers of rows and cells compared.
fn csv_matches_db(path: &Path, conn: &Connection, sql: &str) -> (usize, usize) {
    let (header, records) = read_csv(path);
    let mut st = conn.prepare(sql).unwrap();
    let names: Vec<String> = st.column_names().map(str::to_string).collect();
    let at: Vec<usize> = header
        .iter()
        .map(|h| {
            names
                .iter()
                .position(|n| n == h)
                .unwrap_or_else(|| panic!("{path:?}: no column `{h}` in the query"))
        })
        .collect();
    let mut db_rows = st.query([]).unwrap();
    let mut checked = 0;
    for (k, rec) in records.iter().enumerate() {
        let row = db_rows
            .next()
            .unwrap()
            .unwrap_or_else(|| panic!("{path:?} has more rows than the database ({k})"));
        for (c, name) in header.iter().enumerate() {
            let cell = &rec[c];
            let ok = match row.get_ref(at[c]).unwrap() {
                rusqlite::types::ValueRef::Null => cell.is_empty(),
                rusqlite::types::ValueRef::Integer(i) => cell.parse::<i64>().ok() == Some(i),
                rusqlite::types::ValueRef::Real(f) => {
                    cell.parse::<f64>().ok().map(f64::to_bits) == Some(f.to_bits())
                }
                rusqlite::types::ValueRef::Text(t) => cell.as_bytes() == t,
                rusqlite::types::ValueRef::Blob(b) => panic!("blob {b:?} in `{name}`"),
            };
            assert!(
                ok,
                "{path:?} row {k} column `{name}`: `{cell}` vs {:?}",
                row.get_ref(at[c]).unwrap()
            );
            checked += 1;
        }
    }
    assert!(
        db_rows.next().unwrap().is_none(),
        "{path:?} has fewer rows than the database"
    );
    (records.len(), checked)
}

/// SplitMix64's finaliser (Steele, Lea & Flood, OOPSLA 2014), written out for the test.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// 64-bit FNV-1a (offset basis 0xCBF29CE484222325, prime 0x100000001B3).
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

#[test]
fn stored_seeds_are_the_documented_hash() {
    // The reference implementations against published vectors: the first output of the
    // SplitMix64 generator seeded 0, and FNV-1a of "" and "a".
    assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    assert_eq!(fnv1a64(b""), 0xCBF2_9CE4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xAF63_DC4C_8601_EC8C);
    // README: h = sm(base), h = sm(h ^ fnv1a64(name)), h = sm(h ^ bits(energy_j)),
    // h = sm(h ^ realization), seed = h >> 1.
    let seed = |name: &str, energy_j: f64, realization: u64| {
        let mut h = splitmix64(7);
        h = splitmix64(h ^ fnv1a64(name.as_bytes()));
        h = splitmix64(h ^ energy_j.to_bits());
        h = splitmix64(h ^ realization);
        h >> 1
    };
    // Two of them as a Python transcription of the README's formula gives them.
    assert_eq!(
        seed("crystalline-1.5mm", 0.05, 0),
        1_122_928_823_185_612_907
    );
    assert_eq!(seed("tilted", 0.3, 2), 6_183_382_903_468_960_959);
    // The campaign's 14 runs: its generated sample's name, its energies as the spec gives them
    // (the range's ends exactly), the realizations, each with its seed.
    let mut expected = Vec::new();
    for (name, energies, realizations) in [
        ("crystalline-1.5mm", [0.05, 0.2], 4),
        ("tilted", [0.1, 0.3], 3),
    ] {
        for e in energies {
            for r in 0..realizations {
                expected.push(vec![
                    name.to_string(),
                    format!("{e:?}"),
                    r.to_string(),
                    seed(name, e, r).to_string(),
                ]);
            }
        }
    }
    let stored = rows(
        &db(&reference_out()),
        "SELECT sample, energy_j, realization, seed FROM runs ORDER BY sample, energy_j, \
         realization",
    );
    assert_eq!(stored, expected);
}

#[test]
fn a_stored_run_repeats_alone_with_shatter_impact() {
    let out = reference_out();
    let c = db(&out);
    let r = rows(
        &c,
        "SELECT sample, energy_j, seed, orientation_deg, broken_bonds, n_fragments, \
         largest_fragment_mass_fraction, m21, steps FROM runs WHERE sample = 'tilted' \
         ORDER BY energy_j DESC, realization DESC LIMIT 1",
    );
    let r = &r[0];
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let sample = out.join("samples").join(&r[0]);
    ok(&[
        "impact",
        "--sample",
        s(&sample),
        "--params",
        s(&sample.join("params.toml")),
        "--energy-j",
        &r[1],
        "--seed",
        &r[2],
        "--orientation",
        &r[3],
        "-o",
        s(&run),
    ]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let num = |k: &str| format!("{:?}", summary[k].as_f64().unwrap());
    let int = |k: &str| summary[k].as_u64().unwrap().to_string();
    assert_eq!(int("seed"), r[2]);
    assert_eq!(int("broken_bonds"), r[4]);
    assert_eq!(int("n_fragments"), r[5]);
    assert_eq!(num("largest_fragment_mass_fraction"), r[6]);
    assert_eq!(num("m21"), r[7]);
    assert_eq!(int("steps"), r[8]);
}
