//! A hostile but realistic user: runs that would diverge are refused or fail with the cause
//! named, absurd runs are refused, no folder shows stale results, campaigns lock their folder,
//! exit non-zero on failed runs and repair damaged sample folders, and a closed stdout does not
//! stop the work.
//!
//! Runs are small (1.5-2 mm hcp spheres, a few hundred particles) and short.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_shatter");

fn shatter(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run the shatter binary")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

/// Runs `shatter args`, asserts success and returns stdout and stderr together.
fn ok(args: &[&str]) -> String {
    let out = shatter(args);
    let all = format!("{}{}", text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "shatter {args:?} failed:\n{all}");
    all
}

/// Runs `shatter args`, asserts a clean failure (non-zero, not the panic code, a message) and
/// returns stdout and stderr together.
fn fail(args: &[&str]) -> String {
    let out = shatter(args);
    let all = format!("{}{}", text(&out.stdout), text(&out.stderr));
    assert!(!out.status.success(), "shatter {args:?} succeeded:\n{all}");
    assert_ne!(out.status.code(), Some(101), "{args:?} panicked:\n{all}");
    assert!(!all.contains("panicked"), "{args:?} panicked:\n{all}");
    assert!(!text(&out.stderr).trim().is_empty(), "{args:?}: no message");
    all
}

/// A 1 mm impact of 5 us into `out`, which must succeed.
fn small_impact(out: &Path) {
    ok(&[
        "impact",
        "--radius-mm",
        "1",
        "--max-time-us",
        "5",
        "-o",
        s(out),
    ]);
}

fn write(path: &Path, body: &str) -> PathBuf {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, body).unwrap();
    path.to_path_buf()
}

/// A small impact with the parameter file `toml`, into a fresh folder; its output.
fn impact_with(toml: &str, extra: &[&str]) -> (Output, tempfile::TempDir) {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(&tmp.path().join("p.toml"), toml);
    let out = tmp.path().join("run");
    let mut args = vec![
        "impact",
        "--radius-mm",
        "1.5",
        "--max-time-us",
        "20",
        "--params",
        s(&p),
        "-o",
        s(&out),
    ];
    args.extend_from_slice(extra);
    (shatter(&args), tmp)
}

/// Asserts that `impact_with(toml)` fails, writes no run folder, and names every `needle`.
fn refused(toml: &str, extra: &[&str], needles: &[&str]) {
    let (out, tmp) = impact_with(toml, extra);
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{toml} {extra:?} was accepted");
    assert_ne!(out.status.code(), Some(101), "{err}");
    for n in needles {
        assert!(err.contains(n), "{toml} {extra:?}: `{n}` not in\n{err}");
    }
    assert!(
        !tmp.path().join("run").exists(),
        "a refused run created its folder"
    );
}

// ---------------------------------------------------------------------------------------------
// Runs that would diverge, or never end
// ---------------------------------------------------------------------------------------------

#[test]
fn damping_too_strong_for_the_step_is_refused_naming_it() {
    // Runs of the default sample become unstable between gamma_n = 5 and 10 kg/s at
    // dt = 1e-8 s (energy errors 4.8e-3 and 0.76); the estimate refuses both.
    for g in ["10", "20", "50", "1e3", "1e6", "1e30"] {
        refused(
            &format!("[interaction]\ngamma_n = {g}\n"),
            &[],
            &["unstable", "interaction.gamma_n", "run.time_step_s"],
        );
    }
    refused(
        "[interaction]\ngamma_t = 50\n",
        &[],
        &["contact damping", "gamma_t"],
    );
    // Damping that the step resolves runs, and its balance closes.
    let (out, tmp) = impact_with("[interaction]\ngamma_n = 0.5\n", &[]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("run/summary.json")).unwrap(),
    )
    .unwrap();
    let err = summary["energy_balance_error"].as_f64().unwrap();
    assert!(err < 1e-2, "{err}");
    assert!(summary["fracture_loss_j"].as_f64().unwrap() >= 0.0);
}

#[test]
fn speeds_beyond_the_contact_law_are_refused() {
    for v in ["3e8", "1e9", "1000"] {
        refused(
            "",
            &["--velocity-m-s", v],
            &["beyond the contact law", "m/s"],
        );
    }
    refused("", &["--energy-j", "1e20"], &["beyond the contact law"]);
    // Too slow to reach the plate within the run: a run of round-off, refused.
    refused(
        "",
        &["--velocity-m-s", "1e-200"],
        &["too slow", "run.max_time_s"],
    );
}

#[test]
fn the_speed_limit_is_each_elements_own() {
    // Elements of two sizes: the heaviest element is not the smallest, and neither overlaps
    // by a radius at 200 m/s (the limit of the small ones is about 350 m/s).
    let tmp = tempfile::tempdir().unwrap();
    let dir = edited_sample(tmp.path(), "mixed", |p, _| {
        for line in p.iter_mut().skip(1).step_by(2) {
            let mut f: Vec<String> = line.split(',').map(str::to_string).collect();
            f[3] = "0.000125".into();
            *line = f.join(",");
        }
    });
    let run = tmp.path().join("run");
    // The light elements' bonds need a shorter step than Table I's.
    let p = write(&tmp.path().join("p.toml"), "[run]\ntime_step_s = 5e-9\n");
    let at = |v: &str| {
        shatter(&[
            "impact",
            "--sample",
            s(&dir),
            "--params",
            s(&p),
            "--velocity-m-s",
            v,
            "--max-time-us",
            "3",
            "-o",
            s(&run),
        ])
    };
    let out = at("200");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&at("500").stderr);
    assert!(err.contains("beyond the contact law"), "{err}");
}

#[test]
fn absurd_step_counts_quiet_times_and_threads_are_refused() {
    refused(
        "[run]\ntime_step_s = 1e-30\n",
        &[],
        &["run.time_step_s", "steps"],
    );
    refused("[run]\nmax_time_s = 1e6\n", &[], &["run.max_time_s"]);
    refused("[run]\nquiet_time_s = 0\n", &[], &["run.quiet_time_s"]);
    // An elastic wave crosses the 1.5 mm sphere in about 2.3 us.
    refused(
        "[run]\nquiet_time_s = 1e-6\n",
        &[],
        &["run.quiet_time_s", "elastic wave"],
    );
    refused(
        "[run]\nmax_energy_error = 0\n",
        &[],
        &["run.max_energy_error"],
    );
    let started = Instant::now();
    let err = fail(&["--threads", "100000", "impact", "--radius-mm", "1"]);
    assert!(
        err.contains("--threads 100000") && err.contains("1024"),
        "{err}"
    );
    assert!(started.elapsed() < Duration::from_secs(5));
}

#[test]
fn a_run_whose_energy_balance_leaves_its_bound_fails_and_leaves_no_summary() {
    // The default run's balance closes to about 4e-5; a bound of 1e-9 is broken within the
    // first hundred steps of contact, as an unstable run breaks 0.01.
    let (out, tmp) = impact_with("[run]\nmax_energy_error = 1e-9\n", &[]);
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("energy balance") && err.contains("run.max_energy_error"),
        "{err}"
    );
    let run = tmp.path().join("run");
    assert!(!run.join("summary.json").exists());
    assert!(
        run.join("thermo.csv").exists(),
        "the rows up to the failure are kept"
    );
    let render = fail(&["render", s(&run)]);
    assert!(render.contains("summary.json"), "{render}");
    let report = fail(&["report", s(&run)]);
    assert!(report.contains("did not finish"), "{report}");
}

// ---------------------------------------------------------------------------------------------
// Bad samples
// ---------------------------------------------------------------------------------------------

/// A written 1 mm sample folder, copied to `name` with `edit` applied to (particles, bonds).
fn edited_sample(
    root: &Path,
    name: &str,
    edit: impl Fn(&mut Vec<String>, &mut Vec<String>),
) -> PathBuf {
    let base = root.join("base");
    if !base.exists() {
        ok(&["sample", "crystalline", "--radius-mm", "1", "-o", s(&base)]);
    }
    let dir = root.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let lines = |f: &str| -> Vec<String> {
        std::fs::read_to_string(base.join(f))
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect()
    };
    let (mut p, mut b) = (lines("particles.csv"), lines("bonds.csv"));
    edit(&mut p, &mut b);
    write(&dir.join("particles.csv"), &(p.join("\n") + "\n"));
    write(&dir.join("bonds.csv"), &(b.join("\n") + "\n"));
    dir
}

fn impact_on(sample: &Path, out: &Path) -> Output {
    shatter(&[
        "impact",
        "--sample",
        s(sample),
        "--max-time-us",
        "5",
        "-o",
        s(out),
    ])
}

/// An edit of a sample's (particles, bonds) lines.
type Edit = dyn Fn(&mut Vec<String>, &mut Vec<String>);

#[test]
fn impossible_samples_are_refused_naming_the_value() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let cases: Vec<(&str, Box<Edit>, &[&str])> = vec![
        (
            "far",
            Box::new(|p, _| p[1] = format!("1e300{}", &p[1][p[1].find(',').unwrap()..])),
            &["particles.csv:2", "column `x`", "1e300"],
        ),
        (
            "tiny",
            Box::new(|p, _| {
                let mut f: Vec<&str> = p[1].split(',').collect();
                f[3] = "1e-300";
                p[1] = f.join(",");
            }),
            &["particles.csv:2", "radius 1e-300"],
        ),
        (
            "grain",
            Box::new(|p, _| {
                let cut = p[1].rfind(',').unwrap();
                p[1] = format!("{},-5", &p[1][..cut]);
            }),
            &["particles.csv:2", "grain", "-5"],
        ),
        (
            "rest",
            Box::new(|_, b| {
                b[0] += ",rest_length";
                for (k, l) in b.iter_mut().enumerate().skip(1) {
                    *l += if k == 1 { ",1.0" } else { ",0.0005" };
                }
            }),
            &["bond 0", "rest length 1e0 m", "strain threshold"],
        ),
    ];
    for (name, edit, needles) in cases {
        let dir = edited_sample(root, name, edit);
        let out = impact_on(&dir, &root.join(format!("run_{name}")));
        let err = text(&out.stderr);
        assert!(!out.status.success(), "{name}: accepted");
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` not in\n{err}");
        }
        assert!(
            !err.contains("lower run.time_step_s"),
            "{name} sends the user to the time step:\n{err}"
        );
    }
    // A folder where particles.csv should be.
    let dir = edited_sample(root, "dir", |_, _| {});
    std::fs::remove_file(dir.join("particles.csv")).unwrap();
    std::fs::create_dir(dir.join("particles.csv")).unwrap();
    let err = text(&impact_on(&dir, &root.join("run_dir")).stderr);
    assert!(err.contains("particles.csv is a folder"), "{err}");
    let err = fail(&[
        "impact",
        "--radius-mm",
        "1",
        "--orientation",
        "",
        "-o",
        s(&root.join("o")),
    ]);
    assert!(
        err.contains("orientation") && err.contains("rx,ry,rz"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// Output folders
// ---------------------------------------------------------------------------------------------

#[test]
fn an_impact_into_its_own_folder_replaces_it_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let first = [
        "impact",
        "--radius-mm",
        "1.5",
        "--velocity-m-s",
        "30",
        "--max-time-us",
        "20",
        "--snapshot-every-us",
        "5",
        "-o",
        s(&run),
    ];
    ok(&first);
    ok(&["render", s(&run)]);
    ok(&["report", s(&run)]);
    let snapshots = |d: &Path| std::fs::read_dir(d.join("vtk")).unwrap().count();
    assert!(snapshots(&run) > 8);
    let second = [
        "impact",
        "--radius-mm",
        "1.5",
        "--velocity-m-s",
        "200",
        "--max-time-us",
        "5",
        "-o",
        s(&run),
    ];
    let said = ok(&second);
    assert!(
        said.contains("replacing the earlier `shatter impact` result"),
        "{said}"
    );
    // Only the second run's files: one snapshot, no pictures or report of the first.
    assert_eq!(snapshots(&run), 4);
    assert!(!run.join("render").exists() && !run.join("report.html").exists());
    let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
    assert!(summary.contains("\"velocity_m_s\": 200.0"), "{summary}");
}

#[test]
fn a_run_refused_in_a_result_folder_leaves_no_earlier_result() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    small_impact(&run);
    ok(&["report", s(&run)]);
    let p = write(&tmp.path().join("p.toml"), "[interaction]\ngamma_n = 20\n");
    let args = [
        "impact",
        "--radius-mm",
        "1",
        "--params",
        s(&p),
        "-o",
        s(&run),
    ];
    let err = fail(&args);
    assert!(err.contains("interaction.gamma_n"), "{err}");
    assert!(!run.join("summary.json").exists() && !run.join("report.html").exists());
    let err = fail(&["report", s(&run)]);
    assert!(err.contains("did not finish"), "{err}");
}

#[test]
fn a_result_folder_with_the_users_files_is_not_cleared() {
    let tmp = tempfile::tempdir().unwrap();
    let here = tmp.path().join("here");
    std::fs::create_dir_all(&here).unwrap();
    // `-o .` twice: the second replaces the first's files in the current folder.
    let run = |extra: &[&str]| {
        Command::new(BIN)
            .args([
                "impact",
                "--radius-mm",
                "1",
                "--max-time-us",
                "5",
                "-o",
                ".",
            ])
            .args(extra)
            .current_dir(&here)
            .output()
            .unwrap()
    };
    assert!(run(&[]).status.success());
    assert!(run(&[]).status.success());
    write(&here.join("notes.txt"), "mine");
    std::fs::create_dir_all(here.join("scripts")).unwrap();
    let out = run(&[]);
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("did not write") && err.contains("notes.txt"),
        "{err}"
    );
    assert!(here.join("notes.txt").exists() && here.join("summary.json").exists());
    // --overwrite never clears the folder the command runs in.
    let out = run(&["--overwrite"]);
    assert!(!out.status.success() && text(&out.stderr).contains("current folder"));
    assert!(here.join("notes.txt").exists());
    // A folder that holds only the user's parameter file is not a result either.
    let pf = tmp.path().join("pf");
    let params = write(
        &pf.join("params.toml"),
        "# mine\n[run]\nquiet_time_s = 5e-5\n",
    );
    let err = fail(&[
        "impact",
        "--radius-mm",
        "1",
        "--params",
        s(&params),
        "-o",
        s(&pf),
    ]);
    assert!(err.contains("--overwrite"), "{err}");
    assert!(
        std::fs::read_to_string(&params)
            .unwrap()
            .starts_with("# mine")
    );
}

#[test]
fn a_folder_of_other_files_is_refused_unless_overwrite() {
    let tmp = tempfile::tempdir().unwrap();
    let mine = tmp.path().join("mine");
    write(&mine.join("thesis.tex"), "\\documentclass{article}");
    let args = [
        "impact",
        "--radius-mm",
        "1",
        "--max-time-us",
        "5",
        "-o",
        s(&mine),
    ];
    let err = fail(&args);
    assert!(
        err.contains("thesis.tex") && err.contains("--overwrite"),
        "{err}"
    );
    assert!(mine.join("thesis.tex").exists());
    // A sample folder is not an impact's, and the other way round.
    let sample = tmp.path().join("sample");
    ok(&[
        "sample",
        "crystalline",
        "--radius-mm",
        "1",
        "-o",
        s(&sample),
    ]);
    let err = fail(&["impact", "--radius-mm", "1", "-o", s(&sample)]);
    assert!(err.contains("shatter sample"), "{err}");
    let spec = write(
        &tmp.path().join("c.toml"),
        "seed = 1\nrealizations = 1\nmax_time_us = 5\n[[samples]]\nkind = \"crystalline\"\nradius_mm = 1\nenergies_j = [0.05]\n",
    );
    let err = fail(&["campaign", s(&spec), "--out", s(&mine)]);
    assert!(err.contains("--overwrite"), "{err}");
    // Nor can a merge write into an impact's folder.
    let shard = tmp.path().join("shard");
    ok(&["campaign", s(&spec), "--out", s(&shard)]);
    let run = tmp.path().join("run");
    small_impact(&run);
    let err = fail(&["campaign", "merge", s(&run), s(&shard)]);
    assert!(err.contains("shatter impact"), "{err}");
    assert!(!run.join("campaign.sqlite").exists());
    let mut with = args.to_vec();
    with.push("--overwrite");
    let said = ok(&with);
    assert!(said.contains("--overwrite: removed"), "{said}");
    assert!(!mine.join("thesis.tex").exists() && mine.join("summary.json").exists());
}

#[test]
fn render_draws_the_last_snapshot_by_default() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    ok(&[
        "impact",
        "--radius-mm",
        "1.5",
        "--max-time-us",
        "12",
        "--snapshot-every-us",
        "4",
        "-o",
        s(&run),
    ]);
    let last = ok(&["render", s(&run)]);
    assert!(last.contains("snapshot at t = 12.00 us"), "{last}");
    let first = ok(&["render", s(&run), "--time-us", "0"]);
    assert!(first.contains("snapshot at t = 0.00 us"), "{first}");
    for bad in ["nan", "inf", "-1"] {
        let err = fail(&["render", s(&run), "--time-us", bad]);
        assert!(err.contains("snapshot time"), "{err}");
    }
}

// ---------------------------------------------------------------------------------------------
// Campaigns
// ---------------------------------------------------------------------------------------------

const SMALL: &str = "seed = 3\nrealizations = 2\nmax_time_us = 10\n[[samples]]\n\
                     kind = \"crystalline\"\nradius_mm = 1.5\nenergies_j = [0.05, 0.2]\n";

#[test]
fn a_campaign_with_failed_runs_exits_non_zero_and_analyze_refuses_one_without_results() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write(
        &tmp.path().join("c.toml"),
        "seed = 1\nrealizations = 2\nmax_time_us = 5\nparams = \"p.toml\"\n[[samples]]\n\
         kind = \"crystalline\"\nradius_mm = 1.5\nenergies_j = [0.1]\n",
    );
    write(&tmp.path().join("p.toml"), "[interaction]\ngamma_n = 20\n");
    let out = tmp.path().join("out");
    let err = fail(&["campaign", s(&spec), "--out", s(&out)]);
    assert!(err.contains("2 of the campaign's runs failed"), "{err}");
    assert!(err.contains("interaction.gamma_n"), "{err}");
    let err = fail(&["analyze", s(&out)]);
    assert!(err.contains("no successful run"), "{err}");
    let err = fail(&["report", s(&out)]);
    assert!(err.contains("shatter analyze"), "{err}");
}

#[test]
fn a_second_campaign_into_a_locked_folder_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write(
        &tmp.path().join("c.toml"),
        "seed = 3\nrealizations = 20\nmax_time_us = 15\n[[samples]]\nkind = \"crystalline\"\n\
         radius_mm = 1.5\nenergies_j = [0.05, 0.2]\n",
    );
    let out = tmp.path().join("out");
    let mut first = Command::new(BIN)
        .args(["--threads", "1", "campaign", s(&spec), "--out", s(&out)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The database exists once the first holds the lock.
    let started = Instant::now();
    while !out.join("campaign.sqlite").exists() {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the first never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let second = shatter(&["campaign", s(&spec), "--out", s(&out)]);
    let still_running = first.try_wait().unwrap().is_none();
    let err = text(&second.stderr);
    first.kill().ok();
    first.wait().unwrap();
    assert!(
        still_running,
        "the first campaign ended before the test could check the lock"
    );
    assert!(!second.status.success(), "{err}");
    assert!(err.contains("another `shatter campaign`"), "{err}");
    // The lock dies with its process: the campaign resumes (here a shard of one run).
    ok(&["campaign", s(&spec), "--out", s(&out), "--shard", "0/40"]);
}

#[test]
fn damaged_sample_folders_are_rewritten_on_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write(&tmp.path().join("c.toml"), SMALL);
    let out = tmp.path().join("out");
    ok(&["campaign", s(&spec), "--out", s(&out)]);
    let sample = std::fs::read_dir(out.join("samples"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let particles = std::fs::read(sample.join("particles.csv")).unwrap();
    let bonds = std::fs::read(sample.join("bonds.csv")).unwrap();
    std::fs::write(
        sample.join("particles.csv"),
        &particles[..particles.len() / 2],
    )
    .unwrap();
    let said = ok(&["campaign", s(&spec), "--out", s(&out)]);
    assert!(
        said.contains("was damaged") && said.contains("written again"),
        "{said}"
    );
    // A damaged sample is made again, not read back.
    assert!(!said.contains("samples read from"), "{said}");
    assert_eq!(
        std::fs::read(sample.join("particles.csv")).unwrap(),
        particles
    );
    std::fs::remove_file(sample.join("bonds.csv")).unwrap();
    ok(&["campaign", s(&spec), "--out", s(&out)]);
    assert_eq!(std::fs::read(sample.join("bonds.csv")).unwrap(), bonds);
    // The parameters that the rerun command points at are checked too.
    let params = std::fs::read(sample.join("params.toml")).unwrap();
    std::fs::write(sample.join("params.toml"), "[run]\ntime_step_s = 5e-9\n").unwrap();
    let said = ok(&["campaign", s(&spec), "--out", s(&out)]);
    assert!(said.contains("was damaged"), "{said}");
    assert_eq!(std::fs::read(sample.join("params.toml")).unwrap(), params);
    // An intact folder is left alone, and its samples are read back rather than made again.
    let said = ok(&["campaign", s(&spec), "--out", s(&out)]);
    assert!(!said.contains("damaged"), "{said}");
    assert!(said.contains("samples read from"), "{said}");
    // Another campaign in the folder reads none of them, and is refused as before.
    let other = write(
        &tmp.path().join("d.toml"),
        &SMALL.replace("seed = ", "seed = 9"),
    );
    let said = fail(&["campaign", s(&other), "--out", s(&out)]);
    assert!(!said.contains("samples read from"), "{said}");
}

#[test]
fn merge_and_report_name_the_damaged_database() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write(&tmp.path().join("c.toml"), SMALL);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    ok(&["campaign", s(&spec), "--out", s(&a), "--shard", "0/2"]);
    ok(&["campaign", s(&spec), "--out", s(&b), "--shard", "1/2"]);
    // Damage the second shard's database past its first page.
    let db = b.join("campaign.sqlite");
    let mut bytes = std::fs::read(&db).unwrap();
    assert!(bytes.len() > 8192, "{}", bytes.len());
    for x in &mut bytes[4096..8192] {
        *x = 0xA5;
    }
    std::fs::write(&db, &bytes).unwrap();
    let merged = tmp.path().join("m");
    let err = fail(&["campaign", "merge", s(&merged), s(&a), s(&b)]);
    assert!(err.contains(&format!("{}", db.display())), "{err}");
    assert!(
        !err.contains(&format!("{}", merged.join("campaign.sqlite").display())),
        "{err}"
    );
    let err = fail(&["report", s(&b)]);
    assert!(err.contains(&format!("{}", db.display())), "{err}");
}

#[test]
fn a_campaigns_params_file_is_named_with_its_key_and_campaign_file() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write(
        &tmp.path().join("c.toml"),
        "seed = 1\nparams = \"nope.toml\"\n[[samples]]\nkind = \"crystalline\"\nradius_mm = 1\nenergies_j = [0.1]\n",
    );
    let err = fail(&["campaign", s(&spec), "--out", s(&tmp.path().join("o"))]);
    assert!(
        err.contains("c.toml") && err.contains("params = \"nope.toml\""),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// A closed stdout
// ---------------------------------------------------------------------------------------------

/// Runs `args` with stdout closed by its reader at once; the exit status and stderr.
fn with_closed_stdout(args: &[&str]) -> (std::process::ExitStatus, String) {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (child.wait().unwrap(), err)
}

#[test]
fn a_closed_stdout_does_not_stop_the_work() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let (status, err) = with_closed_stdout(&["impact", "--radius-mm", "1", "-o", s(&run)]);
    assert!(
        status.success() && !err.contains("panicked"),
        "{status:?} {err}"
    );
    assert!(run.join("summary.json").exists());
    let spec = write(&tmp.path().join("c.toml"), SMALL);
    let out = tmp.path().join("out");
    let (status, err) = with_closed_stdout(&["campaign", s(&spec), "--out", s(&out)]);
    assert!(
        status.success() && !err.contains("panicked"),
        "{status:?} {err}"
    );
    assert!(
        out.join("analysis/analysis.json").exists(),
        "the analysis was skipped"
    );
}
