//! `run` and `launch` as surrogate writers: `pce.json`, quantile bands and exceedance over
//! time, checked against the closed form of the linear decay and against the run's own tables.

mod common;

use common::{assert_refused, gpcsim, models, stderr, temp_dir};
use gpcsim::surrogate::{SurrogateSource, TrajectorySurrogate};
use gpcsim::tolerance::EXACT_RELATIVE;
use std::path::Path;

/// Agreement of a sampled statistic with its closed form, in standard errors.
const SE_BAND: f64 = 3.0;

/// The time step of `models/decay-uniform.toml`.
const DT: f64 = 1e-3;

/// Rows of a CSV file: header, then the fields of each row.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// Forward Euler on dy/dt = −k y, y(0) = 1 gives y_n = (1 − k Δt)ⁿ exactly, so with
/// k ~ U(0.5, 1.5), P(y_n > c) = P(k < (1 − c^(1/n))/Δt), in closed form.
fn euler_exceedance(n: usize, c: f64) -> f64 {
    let k = (1.0 - c.powf(1.0 / n as f64)) / DT;
    (k - 0.5).clamp(0.0, 1.0)
}

/// The p-quantile of y_n = (1 − k Δt)ⁿ, decreasing in k: at k = 0.5 + (1 − p).
fn euler_quantile(n: usize, p: f64) -> f64 {
    (1.0 - (1.5 - p) * DT).powi(n as i32)
}

fn run_decay(out: &Path, extra: &[&str]) -> std::process::Output {
    let model = models().join("decay-uniform.toml");
    let mut args = vec![
        "run",
        model.to_str().unwrap(),
        "--degree",
        "5",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    gpcsim(&args)
}

#[test]
fn decay_exceedance_and_quantiles_match_the_closed_form_within_three_standard_errors() {
    let out = temp_dir("decay-bands");
    let o = run_decay(
        &out,
        &[
            "--quantiles",
            "0.05,0.5,0.95",
            "--exceed",
            "y > 0.5",
            "--exceed",
            "y <= 0.3",
            "--stat-samples",
            "20000",
            "--seed",
            "7",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = csv(&out.join("exceedance.csv"));
    assert_eq!(
        header,
        [
            "t",
            "condition",
            "probability",
            "standard_error",
            "events",
            "samples"
        ]
    );
    let mut checked = 0;
    for row in &rows {
        let t: f64 = row[0].parse().unwrap();
        let n = (t / DT).round() as usize;
        if !n.is_multiple_of(100) || n == 0 {
            continue;
        }
        let (p, se): (f64, f64) = (row[2].parse().unwrap(), row[3].parse().unwrap());
        let truth = match row[1].as_str() {
            "y > 0.5" => euler_exceedance(n, 0.5),
            "y < 0.3" => 1.0 - euler_exceedance(n, 0.3),
            other => panic!("unexpected condition {other}"),
        };
        assert!(
            (p - truth).abs() <= SE_BAND * se,
            "t = {t}, {}: {p} vs {truth} (SE {se})",
            row[1]
        );
        assert_eq!(row[5], "20000");
        checked += 1;
    }
    assert_eq!(checked, 20, "10 times x 2 conditions");
    let (header, rows) = csv(&out.join("quantiles.csv"));
    assert_eq!(
        header,
        ["t", "state", "probability", "quantile", "standard_error"]
    );
    for row in rows.iter().filter(|r| r[0] == "0.5" || r[0] == "1") {
        let n = (row[0].parse::<f64>().unwrap() / DT).round() as usize;
        let (p, q, se): (f64, f64, f64) = (
            row[2].parse().unwrap(),
            row[3].parse().unwrap(),
            row[4].parse().unwrap(),
        );
        let truth = euler_quantile(n, p);
        assert!(
            (q - truth).abs() <= SE_BAND * se,
            "n {n}, p {p}: {q} vs {truth} (SE {se})"
        );
    }
    for f in [
        "quantiles.svg",
        "quantiles.png",
        "exceedance.svg",
        "exceedance.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn pce_json_means_equal_the_stats_csv_means_and_the_bands_bracket_them() {
    let out = temp_dir("decay-pce");
    let o = run_decay(
        &out,
        &["--quantiles", "0.05,0.95", "--stat-samples", "2000"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let surrogate = TrajectorySurrogate::load(out.join("pce.json")).unwrap();
    assert_eq!(surrogate.source(), SurrogateSource::Galerkin);
    assert_eq!(surrogate.states(), ["y"]);
    assert_eq!(surrogate.inputs()[0].name, "k");
    assert!(surrogate.error_estimate().is_some());
    let (header, rows) = csv(&out.join("stats.csv"));
    assert_eq!(header, ["t", "y_mean", "y_std"]);
    let t = surrogate.trajectory();
    assert_eq!(t.len(), rows.len());
    for (r, row) in rows.iter().enumerate() {
        assert_eq!(t.times[r], row[0].parse::<f64>().unwrap());
        assert_eq!(t.mean(r, 0), row[1].parse::<f64>().unwrap(), "step {r}");
        // The std is summed in another order by the method: equal to rounding.
        let std: f64 = row[2].parse().unwrap();
        assert!(
            (t.std(r, 0) - std).abs() <= EXACT_RELATIVE * std,
            "step {r}"
        );
    }
    let (_, q) = csv(&out.join("quantiles.csv"));
    assert_eq!(q.len(), 2 * rows.len());
    for (r, row) in rows.iter().enumerate() {
        let mean: f64 = row[1].parse().unwrap();
        let (lo, hi): (f64, f64) = (
            q[2 * r][3].parse().unwrap(),
            q[2 * r + 1][3].parse().unwrap(),
        );
        assert!(lo <= mean && mean <= hi, "step {r}: {lo} {mean} {hi}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn collocation_writes_its_surrogate_and_monte_carlo_says_it_has_none() {
    let out = temp_dir("decay-collocation");
    let o = run_decay(&out, &["--method", "collocation"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = TrajectorySurrogate::load(out.join("pce.json")).unwrap();
    assert_eq!(s.source(), SurrogateSource::Collocation);
    assert_eq!(s.evaluations(), 6, "the 6-point Gauss rule of degree 5");
    assert!(!out.join("quantiles.csv").exists());
    let _ = std::fs::remove_dir_all(&out);

    let model = models().join("decay-uniform.toml");
    let out = temp_dir("decay-mc");
    let o = gpcsim(&[
        "run",
        model.to_str().unwrap(),
        "--method",
        "mc",
        "--samples",
        "200",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("pce.json").exists());
    assert!(
        stderr(&o).contains("Monte Carlo has no PCE"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_band_options_are_one_line_errors() {
    let out = temp_dir("decay-bad");
    let cases: [(&[&str], &[&str]); 6] = [
        (
            &["--exceed", "y = 3"],
            &["--exceed", "y = 3", "no comparison"],
        ),
        (
            &["--exceed", "w > 1"],
            &["unknown state \"w\"", "the states are y"],
        ),
        (&["--exceed", "y > big"], &["threshold \"big\""]),
        (&["--quantiles", "0.05,1.5"], &["--quantiles", "\"1.5\""]),
        (
            &["--quantiles", "0.5", "--stat-samples", "5"],
            &["--stat-samples", "at least"],
        ),
        (
            &["--stat-samples", "500"],
            &["--stat-samples needs --quantiles or --exceed"],
        ),
    ];
    for (extra, parts) in cases {
        let o = run_decay(&out, extra);
        assert_refused(&o, parts);
        assert!(!out.exists(), "nothing is written on a refusal: {extra:?}");
    }
    let model = models().join("decay-uniform.toml");
    let o = gpcsim(&[
        "run",
        model.to_str().unwrap(),
        "--method",
        "mc",
        "--quantiles",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_refused(&o, &["Monte Carlo has none"]);
}

#[test]
fn launch_writes_the_truck_trajectory_surrogate_and_the_shaft_torque_exceedance() {
    let out = temp_dir("launch-bands");
    let o = gpcsim(&[
        "launch",
        "--degree",
        "2",
        "--no-mc",
        "--quantiles",
        "0.05,0.95",
        "--exceed",
        "tau_s > 5000",
        "--stat-samples",
        "1000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = TrajectorySurrogate::load(out.join("pce.json")).unwrap();
    assert_eq!(s.states().len(), 4);
    assert_eq!(s.inputs().len(), 4);
    let (_, rows) = csv(&out.join("exceedance.csv"));
    assert_eq!(rows.len(), s.trajectory().len());
    for row in &rows {
        let p: f64 = row[2].parse().unwrap();
        assert!((0.0..=1.0).contains(&p));
    }
    for f in ["quantiles.svg", "exceedance.png", "stats.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let o = gpcsim(&[
        "launch",
        "--no-mc",
        "--exceed",
        "torque > 1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_refused(&o, &["unknown state \"torque\"", "tau_s"]);
    let _ = std::fs::remove_dir_all(&out);
}
