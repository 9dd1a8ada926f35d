//! The `gpcsim` binary end to end: outputs, exit codes and one-line errors.

mod common;

use common::{gpcsim, models, stderr, stdout, temp_dir};
use std::process::Output;

/// Asserts a failure with exactly one `error:` line on stderr that mentions `needle`.
fn assert_one_line_error(o: &Output, needle: &str) {
    common::assert_refused(o, &[needle]);
}

#[test]
fn quad_prints_a_normalised_rule() {
    let o = gpcsim(&["quad", "--family", "hermite", "--points", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("node,weight"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let (a, b) = l.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), 5);
    let sum: f64 = rows.iter().map(|r| r.1).sum();
    assert!((sum - 1.0).abs() < 1e-13);
    // E[x^8] = 105 for N(0,1): exact for 5 points (degree 9).
    let m8: f64 = rows.iter().map(|(x, w)| w * x.powi(8)).sum();
    assert!((m8 - 105.0).abs() < 1e-10);
    let o = gpcsim(&[
        "quad", "--family", "jacobi", "--points", "3", "--alpha", "0.5", "--beta", "-0.5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn quad_refuses_bad_arguments() {
    assert_one_line_error(
        &gpcsim(&["quad", "--family", "chebyshev", "--points", "3"]),
        "chebyshev",
    );
    assert_one_line_error(
        &gpcsim(&["quad", "--family", "hermite", "--points", "0"]),
        "--points",
    );
    assert_one_line_error(
        &gpcsim(&[
            "quad", "--family", "laguerre", "--points", "3", "--alpha", "-2",
        ]),
        "alpha",
    );
    assert_one_line_error(
        &gpcsim(&["quad", "--family", "hermite", "--points", "x"]),
        "x",
    );
}

#[test]
fn basis_and_tensor_report_the_oracle_sizes() {
    let o = gpcsim(&["basis", "--dims", "4", "--degree", "4"]);
    assert!(o.status.success());
    let text = stdout(&o);
    assert_eq!(text.lines().count(), 70);
    assert_eq!(text.lines().nth(1), Some("1,0,0,0"));
    let o = gpcsim(&["tensor", "--dims", "4", "--degree", "4", "--order", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let row = stdout(&o).lines().nth(1).unwrap().to_string();
    let fields: Vec<&str> = row.split(',').collect();
    assert_eq!(fields[4], "70");
    assert_eq!(fields[5], "4980");
    assert_one_line_error(
        &gpcsim(&["tensor", "--dims", "30", "--degree", "9"]),
        "--force",
    );
    assert_one_line_error(
        &gpcsim(&["basis", "--dims", "0", "--degree", "2"]),
        "--dims",
    );
}

#[test]
fn launch_writes_every_output() {
    let dir = temp_dir("launch");
    let out = dir.to_str().unwrap();
    let o = gpcsim(&[
        "launch", "--degree", "2", "--mc", "2000", "--seed", "3", "--out", out,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "stats.csv",
        "sobol.csv",
        "mc_stats.csv",
        "discrepancy.csv",
        "summary.json",
        "stats.svg",
        "stats.png",
        "discrepancy.svg",
        "discrepancy.png",
        "sobol_total.svg",
        "sobol_total.png",
    ] {
        let p = dir.join(f);
        assert!(
            p.metadata().map(|m| m.len() > 0).unwrap_or(false),
            "missing {f}"
        );
    }
    let stats = std::fs::read_to_string(dir.join("stats.csv")).unwrap();
    assert_eq!(
        stats.lines().next().unwrap(),
        "t,omega_e_mean,omega_e_std,omega_s_mean,omega_s_std,omega_r_mean,omega_r_std,tau_s_mean,tau_s_std"
    );
    assert_eq!(stats.lines().count(), 1 + 2401);
    let sobol = std::fs::read_to_string(dir.join("sobol.csv")).unwrap();
    assert_eq!(sobol.lines().next().unwrap(), "t,state,input,first,total");
    assert_eq!(sobol.lines().count(), 1 + 2401 * 16);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["gpc"]["method"]["name"], "galerkin");
    assert_eq!(summary["gpc"]["method"]["terms"], 15);
    assert_eq!(summary["gpc"]["exactness"]["exact"], true);
    assert!(summary["gpc"]["cost"]["flops_per_step"].as_u64().unwrap() > 0);
    assert_eq!(summary["mc"]["method"]["name"], "monte_carlo");
    assert_eq!(summary["mc"]["method"]["samples"], 2000);
    assert_eq!(summary["mc"]["cost"]["model_evaluations"], 2000);
    assert!(
        summary["mc"]["error_estimate"]["mean_at_end"][0]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert!(
        summary["at_t_end"]["omega_e"]["mc"]["mean"]
            .as_f64()
            .unwrap()
            > 300.0
    );
    // No temporary files left behind.
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        assert!(!name.contains(".tmp"), "left over {name}");
    }
    let table = stdout(&o);
    assert!(
        table.contains("omega_e") && table.contains("speed-up"),
        "{table}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn launch_refuses_bad_input_by_name() {
    let dir = temp_dir("params");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "I_ee = 0.3\n").unwrap();
    assert_one_line_error(
        &gpcsim(&["launch", "--no-mc", "--params", bad.to_str().unwrap()]),
        "I_ee",
    );
    std::fs::write(&bad, "[d]\nmean = 150\nstd = -1\n").unwrap();
    assert_one_line_error(
        &gpcsim(&["launch", "--no-mc", "--params", bad.to_str().unwrap()]),
        "d",
    );
    std::fs::write(&bad, "m = \"heavy\"\n").unwrap();
    assert_one_line_error(
        &gpcsim(&["launch", "--no-mc", "--params", bad.to_str().unwrap()]),
        "m: expected a number",
    );
    assert_one_line_error(
        &gpcsim(&["launch", "--no-mc", "--dt", "7e-4"]),
        "whole number of steps",
    );
    assert_one_line_error(
        &gpcsim(&["launch", "--no-mc", "--params", "/nonexistent/p.toml"]),
        "p.toml",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_model_file_by_every_method() {
    let model = models().join("decay-uniform.toml");
    let model = model.to_str().unwrap();
    let mut means = Vec::new();
    for (method, extra) in [
        ("galerkin", vec!["--degree", "4"]),
        ("collocation", vec!["--degree", "4"]),
        ("mc", vec!["--samples", "4000"]),
    ] {
        let dir = temp_dir(&format!("run-{method}"));
        let mut args = vec![
            "run",
            model,
            "--method",
            method,
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend(extra);
        let o = gpcsim(&args);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let stats = std::fs::read_to_string(dir.join("stats.csv")).unwrap();
        assert_eq!(stats.lines().next().unwrap(), "t,y_mean,y_std");
        let last: Vec<f64> = stats
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        means.push(last[1]);
        assert_eq!(dir.join("sobol.csv").exists(), method != "mc");
        let _ = std::fs::remove_dir_all(&dir);
    }
    // E[(1 - k dt)^n], k ~ U(0.5, 1.5), is about e^-0.5 - e^-1.5 = 0.3834.
    assert!((means[0] - means[1]).abs() < 1e-6, "{means:?}");
    assert!((means[2] - means[0]).abs() < 0.01, "{means:?}");
}

#[test]
fn model_command_prints_the_embedded_file() {
    let o = gpcsim(&["model", "truck-launch"]);
    assert!(o.status.success());
    let on_disk = std::fs::read_to_string(models().join("truck-launch.toml")).unwrap();
    assert_eq!(stdout(&o), on_disk);
    assert_one_line_error(&gpcsim(&["model", "tractor"]), "tractor");
}

#[test]
fn model_errors_and_divergence_are_one_line() {
    let dir = temp_dir("models");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"bad\"\n[time]\nt_end = 1.0\ndt = 0.1\n[[input]]\nname = \"k\"\ndistribution = \"normal\"\nmean = 1.0\nstd = 0.1\n[[state]]\nname = \"y\"\ninitial = \"1\"\nrate = \"-kk*y\"\n",
    )
    .unwrap();
    assert_one_line_error(&gpcsim(&["run", bad.to_str().unwrap()]), "kk");
    let diverging = dir.join("blowup.toml");
    std::fs::write(
        &diverging,
        "name = \"blowup\"\n[time]\nt_end = 2.0\ndt = 0.01\n[[input]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = 0.9\nhigh = 1.1\n[[state]]\nname = \"y\"\ninitial = \"1\"\nrate = \"k*y^2\"\n",
    )
    .unwrap();
    for method in ["galerkin", "collocation", "mc"] {
        let out = dir.join(format!("out-{method}"));
        let mut args = vec![
            "run",
            diverging.to_str().unwrap(),
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
        ];
        if method == "mc" {
            args.extend(["--samples", "100"]);
        }
        let o = gpcsim(&args);
        assert_one_line_error(&o, "y");
        assert!(stderr(&o).contains("step"), "{method}: {}", stderr(&o));
        assert!(
            !out.join("stats.csv").exists(),
            "{method}: half-written output"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn convergence_on_a_small_model() {
    let dir = temp_dir("convergence");
    let model = models().join("decay-uniform.toml");
    let o = gpcsim(&[
        "convergence",
        "--model",
        model.to_str().unwrap(),
        "--max-degree",
        "3",
        "--reference-degree",
        "5",
        "--mc-samples",
        "100,1000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.join("convergence.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "method,size,state,rmse_mean,rmse_std,flops_per_step,wall_s_per_step,equivalent_mc_samples"
    );
    assert_eq!(csv.lines().count(), 1 + 3 + 2);
    for f in [
        "rmse_vs_flops.svg",
        "rmse_vs_flops.png",
        "rmse_vs_wall.png",
        "convergence.json",
    ] {
        assert!(dir.join(f).exists(), "missing {f}");
    }
    assert_one_line_error(
        &gpcsim(&[
            "convergence",
            "--max-degree",
            "4",
            "--reference-degree",
            "4",
            "--out",
            dir.to_str().unwrap(),
        ]),
        "reference degree",
    );
    assert_one_line_error(
        &gpcsim(&[
            "convergence",
            "--mc-samples",
            "1000,100",
            "--out",
            dir.to_str().unwrap(),
        ]),
        "increasing",
    );
    let _ = std::fs::remove_dir_all(&dir);
}
