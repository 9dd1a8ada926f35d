//! How far the binary's results can be trusted, end to end: every result carries an error
//! estimate, `--degree auto` meets its tolerance, settings known to be inexact are refused
//! (or forced and marked), unstable steps and domain errors are errors, oversized runs are
//! refused before they start.

mod common;

use common::{assert_refused, gpcsim, models, stderr, temp_dir};
use std::path::Path;
use std::time::{Duration, Instant};

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Writes a model file into `dir` and returns its path as text.
fn model_file(dir: &Path, name: &str, text: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn ishigami_by_default_lands_within_its_own_stated_error() {
    // The closed form (a = 7, b = 0.1): mean a/2, variance 1/2 (1 + b π⁴/5)² + a²/8 + b² π⁸ 8/225.
    let pi = std::f64::consts::PI;
    let var = 0.5 * (1.0 + 0.1 * pi.powi(4) / 5.0).powi(2)
        + 49.0 / 8.0
        + 0.01 * pi.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
    let model = models().join("ishigami.toml");
    for method in ["galerkin", "collocation"] {
        let dir = temp_dir(&format!("ishigami-{method}"));
        let o = gpcsim(&[
            "run",
            model.to_str().unwrap(),
            "--method",
            method,
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("degree auto: chose degree"),
            "{}",
            stderr(&o)
        );
        let s = summary(&dir);
        let solution = &s["solution"];
        assert_eq!(solution["degree_choice"]["met"], true, "{method}");
        assert_eq!(s["error_exceeds_tolerance"], false);
        let e = &solution["error_estimate"];
        let mean = s["at_t_end"]["y"]["mean"].as_f64().unwrap();
        let std = s["at_t_end"]["y"]["std"].as_f64().unwrap();
        let (em, es) = (
            e["mean_at_end"][0].as_f64().unwrap(),
            e["std_at_end"][0].as_f64().unwrap(),
        );
        assert!(
            (mean - 3.5).abs() <= em.max(1e-12),
            "{method}: {mean} ± {em}"
        );
        assert!((std - var.sqrt()).abs() <= es, "{method}: {std} ± {es}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn inexact_collocation_settings_are_refused_or_forced_and_marked() {
    let model = models().join("decay-uniform.toml");
    let model = model.to_str().unwrap();
    let dir = temp_dir("forced");
    let out = dir.to_str().unwrap();
    let o = gpcsim(&[
        "run",
        model,
        "--method",
        "collocation",
        "--degree",
        "3",
        "--points",
        "1",
        "--out",
        out,
    ]);
    assert_refused(&o, &["needs at least 4 points", "--points 4", "--force"]);
    let o = gpcsim(&[
        "run",
        model,
        "--method",
        "collocation",
        "--degree",
        "8",
        "--smolyak",
        "2",
        "--out",
        out,
    ]);
    assert_refused(&o, &["level 8", "--smolyak 8"]);
    let o = gpcsim(&[
        "run",
        model,
        "--method",
        "collocation",
        "--degree",
        "3",
        "--points",
        "1",
        "--force",
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("approximate"), "{}", stderr(&o));
    let s = summary(&dir);
    assert_eq!(s["solution"]["exactness"]["exact"], false);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn options_that_do_not_apply_are_refused() {
    let model = models().join("decay-uniform.toml");
    let model = model.to_str().unwrap();
    for (args, part) in [
        (vec!["--qmc"], "--qmc does not apply to --method galerkin"),
        (vec!["--points", "3"], "--points does not apply"),
        (vec!["--samples", "100"], "--samples does not apply"),
        (
            vec!["--tolerance", "-1"],
            "--tolerance must be a positive number",
        ),
        (vec!["--degree", "0"], "at least 1"),
    ] {
        let mut all = vec!["run", model];
        all.extend(args);
        assert_refused(&gpcsim(&all), &[part]);
    }
    assert_refused(
        &gpcsim(&["run", model, "--method", "mc", "--degree", "2"]),
        &["--degree does not apply to --method mc"],
    );
    assert_refused(
        &gpcsim(&["run", model, "--method", "collocation", "--points", "4"]),
        &["need a fixed --degree"],
    );
    assert_refused(&gpcsim(&["launch", "--dt", "-1"]), &["dt = -1"]);
}

#[test]
fn unstable_steps_and_domain_errors_are_errors_naming_the_cause() {
    let dir = temp_dir("unstable");
    let stiff = model_file(
        &dir,
        "stiff",
        "name = \"stiff\"\n[time]\nt_end = 1.0\ndt = 0.01\n[[input]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = 500.0\nhigh = 1500.0\n[[state]]\nname = \"y\"\ninitial = 1.0\nrate = \"-k*y\"\n",
    );
    for method in ["galerkin", "collocation", "mc"] {
        let o = gpcsim(&[
            "run",
            &stiff,
            "--method",
            method,
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert_refused(&o, &["unstable", "state y", "use dt <="]);
    }
    let division = model_file(
        &dir,
        "division",
        "name = \"division\"\n[time]\nt_end = 1.0\ndt = 0.01\n[[input]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = -1.0\nhigh = 1.0\n[[state]]\nname = \"y\"\ninitial = 1.0\nrate = \"-y/k\"\n",
    );
    for method in ["galerkin", "collocation", "mc"] {
        let o = gpcsim(&[
            "run",
            &division,
            "--method",
            method,
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert_refused(&o, &["domain error", "k = 0"]);
    }
    assert!(
        !dir.join("stats.csv").exists(),
        "no output of a refused run"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_long_horizon_oscillator_is_flagged_and_the_truck_is_not() {
    let dir = temp_dir("oscillator");
    let oscillator = model_file(
        &dir,
        "oscillator",
        "name = \"oscillator\"\n[time]\nt_end = 50.0\ndt = 0.01\nmethod = \"rk4\"\nrecord_every = 10\n[[input]]\nname = \"w\"\ndistribution = \"normal\"\nmean = 2.0\nstd = 0.1\n[[state]]\nname = \"x\"\ninitial = 1.0\nrate = \"v\"\n[[state]]\nname = \"v\"\ninitial = 0.0\nrate = \"-w^2*x\"\n",
    );
    let out = dir.join("out");
    let o = gpcsim(&[
        "run",
        &oscillator,
        "--degree",
        "6",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("exceeds the tolerance"),
        "{}",
        stderr(&o)
    );
    let s = summary(&out);
    assert_eq!(s["error_exceeds_tolerance"], true);
    assert_eq!(s["solution"]["error_estimate"]["exceeds_tolerance"], true);

    let launch = dir.join("launch");
    let o = gpcsim(&["launch", "--no-mc", "--out", launch.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let s = summary(&launch);
    assert_eq!(s["gpc"]["error_estimate"]["exceeds_tolerance"], false);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn monte_carlo_reports_its_standard_errors() {
    let dir = temp_dir("mc");
    let model = models().join("decay-uniform.toml");
    let o = gpcsim(&[
        "run",
        model.to_str().unwrap(),
        "--method",
        "mc",
        "--samples",
        "4000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = &summary(&dir)["solution"]["error_estimate"];
    assert_eq!(e["estimator"], "standard error");
    // σ/√N for the mean: σ(1) ≈ 0.11 here.
    let se = e["mean_at_end"][0].as_f64().unwrap();
    assert!((se - 0.11 / 4000f64.sqrt()).abs() < 2e-4, "{se}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn oversized_runs_are_refused_before_they_start() {
    let dir = temp_dir("oversized");
    let out = dir.to_str().unwrap();
    for (args, part) in [
        (
            vec!["launch", "--no-mc", "--t-end", "10000", "--out", out],
            "GiB",
        ),
        (
            vec!["launch", "--no-mc", "--dt", "1e-300", "--out", out],
            "above the limit",
        ),
    ] {
        let started = Instant::now();
        let o = gpcsim(&args);
        assert_refused(&o, &[part]);
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "{args:?} took {:?}",
            started.elapsed()
        );
    }
}

#[test]
fn a_run_owns_its_output_directory() {
    let dir = temp_dir("owned");
    let model = models().join("decay-uniform.toml");
    let model = model.to_str().unwrap();
    let out = dir.to_str().unwrap();
    let o = gpcsim(&["run", model, "--degree", "2", "--out", out]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("sobol.csv").exists() && dir.join("manifest.json").exists());
    // A Monte Carlo run into the same directory leaves no Sobol' table of the earlier run.
    let o = gpcsim(&[
        "run",
        model,
        "--method",
        "mc",
        "--samples",
        "500",
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dir.join("sobol.csv").exists(), "stale sobol.csv");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    let listed = manifest["files"].as_array().unwrap().len();
    let present = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(listed + 1, present, "{manifest}"); // the manifest itself is not listed
    // An unusable output is refused before anything is computed.
    let started = Instant::now();
    assert_refused(
        &gpcsim(&["launch", "--out", "/dev/null"]),
        &["/dev/null", "must be a directory"],
    );
    assert!(started.elapsed() < Duration::from_secs(2));
    let _ = std::fs::remove_dir_all(&dir);
}
