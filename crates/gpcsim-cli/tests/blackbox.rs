//! The external-command path of `gpcsim uq` with small black boxes that need only sh and awk:
//! failures of every kind named by batch and rows, one retry, timeouts, NaN outputs, resume
//! after a kill, and the per-batch overhead.

mod common;

use common::{gpcsim, stderr, stdout, temp_dir};
use std::collections::HashSet;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The inputs of most tests: two uniforms on [0, 3].
const INPUTS: &str = "[[input]]\nname = \"x1\"\ndistribution = \"uniform\"\nlow = 0\nhigh = 3\n\n\
                      [[input]]\nname = \"x2\"\ndistribution = \"uniform\"\nlow = 0\nhigh = 3\n";

/// A directory with the inputs file; returns (dir, inputs path).
fn setup(name: &str) -> (std::path::PathBuf, String) {
    let dir = temp_dir(name);
    std::fs::create_dir_all(&dir).unwrap();
    let inputs = dir.join("inputs.toml");
    std::fs::write(&inputs, INPUTS).unwrap();
    (dir, inputs.display().to_string())
}

/// `gpcsim uq` on the inputs with `command`, 20 Sobol' points in batches of 5, OLS of degree 2.
fn uq(inputs: &str, out: &Path, command: &str, extra: &[&str]) -> Output {
    let out = out.display().to_string();
    let mut args = vec![
        "uq",
        inputs,
        "--command",
        command,
        "--samples",
        "20",
        "--batch",
        "5",
        "--method",
        "ols",
        "--degree",
        "2",
        "--stats-samples",
        "1000",
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    gpcsim(&args)
}

/// A failure whose last stderr line is the error, mentioning every part.
fn assert_failed(o: &Output, parts: &[&str]) {
    assert!(!o.status.success(), "expected a failure: {}", stdout(o));
    let err = stderr(o);
    let last = err
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    assert!(last.starts_with("error: "), "{err}");
    for part in parts {
        assert!(last.contains(part), "{last:?} does not mention {part:?}");
    }
}

#[test]
fn a_linear_black_box_is_fitted_exactly() {
    let (dir, inputs) = setup("linear");
    let o = uq(
        &inputs,
        &dir.join("out"),
        "awk -f tests/blackbox/linear.awk",
        &["--jobs", "2"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/fit.json")).unwrap()).unwrap();
    // y = x1 + 2 x2 and z = x1 x2 lie in the degree-2 basis: the LOO error is rounding only.
    for output in fit["outputs"].as_array().unwrap() {
        assert!(output["loo_error"].as_f64().unwrap() < 1e-20, "{output}");
    }
    let text = std::fs::read_to_string(dir.join("out/evaluations.csv")).unwrap();
    assert_eq!(text.lines().next().unwrap(), "row,x1,x2,y,z");
    assert_eq!(text.lines().count(), 21);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failing_command_is_named_with_its_batch_rows_and_stderr() {
    let (dir, inputs) = setup("failing");
    let o = uq(
        &inputs,
        &dir.join("out"),
        "echo 'model exploded' >&2; exit 3",
        &[],
    );
    assert_failed(
        &o,
        &[
            "batch 0 (rows 0-4)",
            "twice",
            "status 3",
            "model exploded",
            "0 of 20 rows",
        ],
    );
    // The retry is announced before the error.
    assert!(
        stderr(&o).contains("running it once more"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_command_is_named() {
    let (dir, inputs) = setup("missing");
    let o = uq(&inputs, &dir.join("out"), "no-such-model-gpcsim-test", &[]);
    assert_failed(
        &o,
        &[
            "batch 0",
            "command not found",
            "127",
            "no-such-model-gpcsim-test",
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn wrong_rows_columns_and_cells_are_named() {
    let (dir, inputs) = setup("malformed");
    let out = dir.join("out");
    let cases: [(&str, &[&str]); 4] = [
        (
            "awk 'NR==1{print \"y\"} NR>2{print 1}'",
            &["batch 0 (rows 0-4)", "4 output rows for 5 input rows"],
        ),
        (
            "awk 'NR==1{print \"y,z\"} NR>1{print 1}'",
            &["output line 2 has 1 columns, the header 2"],
        ),
        (
            "awk 'NR==1{print \"y\"} NR>1{print \"abc\"}'",
            &["output line 2", "\"abc\" is not a number"],
        ),
        ("true", &["wrote nothing on stdout"]),
    ];
    for (command, parts) in cases {
        let _ = std::fs::remove_dir_all(&out);
        assert_failed(&uq(&inputs, &out, command, &[]), parts);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_timeout_kills_the_run_and_is_named() {
    let (dir, inputs) = setup("timeout");
    let start = Instant::now();
    let o = uq(&inputs, &dir.join("out"), "sleep 30", &["--timeout", "0.3"]);
    assert_failed(&o, &["batch 0", "timeout of 0.3 s"]);
    // Two attempts of 0.3 s, not two of 30 s.
    assert!(
        start.elapsed() < Duration::from_secs(15),
        "{:?}",
        start.elapsed()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_batch_that_fails_once_is_retried_and_succeeds() {
    let (dir, inputs) = setup("flaky");
    let markers = dir.join("markers");
    std::fs::create_dir_all(&markers).unwrap();
    let command = format!("sh tests/blackbox/flaky.sh '{}'", markers.display());
    let o = uq(&inputs, &dir.join("out"), &command, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Four batches, each failed once: four markers, four announced retries.
    assert_eq!(std::fs::read_dir(&markers).unwrap().count(), 4);
    assert_eq!(
        stderr(&o).matches("running it once more").count(),
        4,
        "{}",
        stderr(&o)
    );
    assert!(
        stderr(&o).contains("4 batches failed once"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn nan_outputs_are_reported_and_left_out() {
    let (dir, inputs) = setup("nan");
    let o = uq(
        &inputs,
        &dir.join("out"),
        "awk -f tests/blackbox/nan.awk",
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/fit.json")).unwrap()).unwrap();
    // The rows with x1 > 2, read back from the journal.
    let text = std::fs::read_to_string(dir.join("out/evaluations.csv")).unwrap();
    let mut expected: Vec<u64> = text
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap() > 2.0)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    expected.sort_unstable();
    assert!(!expected.is_empty());
    let left_out: Vec<u64> = fit["left_out_rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(left_out, expected);
    assert_eq!(
        fit["evaluations"].as_u64().unwrap() as usize,
        20 - expected.len()
    );
    let note = format!("{} of 20 runs gave NaN", expected.len());
    assert!(stderr(&o).contains(&note) && stdout(&o).contains(&note));
    // Projection needs every node: refused, naming the rows.
    let gauss = gpcsim(&[
        "uq",
        &inputs,
        "--command",
        "awk -f tests/blackbox/nan.awk",
        "--design",
        "gauss",
        "--points",
        "3",
        "--method",
        "projection",
        "--degree",
        "2",
        "--out",
        &dir.join("gauss").display().to_string(),
    ]);
    assert_failed(
        &gauss,
        &["NaN", "design rows", "projection needs every node"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The rows a log of `logged.sh` holds, one entry per run of a row.
fn logged_rows(log: &Path) -> Vec<String> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(str::to_string)
        .collect()
}

/// The inputs text of the complete rows of an evaluations.csv (`x1,x2`).
fn journal_rows(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let complete = text.rfind('\n').map_or("", |i| &text[..i]);
    complete
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).take(2).collect::<Vec<_>>().join(","))
        .collect()
}

#[test]
fn a_killed_run_resumes_without_rerunning_completed_rows() {
    let (dir, inputs) = setup("resume");
    let out = dir.join("out");
    let log = dir.join("runs.log");
    let command = format!("sh tests/blackbox/logged.sh '{}' 0.15", log.display());
    let out_text = out.display().to_string();
    let args = [
        "uq",
        &inputs,
        "--command",
        &command,
        "--samples",
        "40",
        "--batch",
        "4",
        "--method",
        "ols",
        "--degree",
        "2",
        "--stats-samples",
        "1000",
        "--out",
        &out_text,
    ];
    let mut child = Command::new(env!("CARGO_BIN_EXE_gpcsim"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once three of its ten batches are in the journal.
    let journal = out.join("evaluations.csv");
    let start = Instant::now();
    while journal_rows(&journal).len() < 12 {
        assert!(start.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // A batch that was running goes on as an orphan; let it finish writing its log lines.
    std::thread::sleep(Duration::from_millis(600));
    let done = journal_rows(&journal);
    assert!(done.len() >= 12 && done.len() < 40, "{}", done.len());
    let before = logged_rows(&log).len();

    let o = gpcsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("resuming: {} of 40 rows", done.len())),
        "{}",
        stderr(&o)
    );
    let rerun: Vec<String> = logged_rows(&log)[before..].to_vec();
    // Only the missing rows ran again, each once.
    assert_eq!(rerun.len(), 40 - done.len());
    let done: HashSet<String> = done.into_iter().collect();
    assert!(
        rerun.iter().all(|r| !done.contains(r)),
        "a completed row ran again"
    );
    let all: HashSet<String> = journal_rows(&journal).into_iter().collect();
    assert_eq!(all.len(), 40);
    assert!(rerun.iter().all(|r| all.contains(r)));
    // A rerun on a complete journal runs nothing.
    let o = gpcsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(logged_rows(&log).len(), before + rerun.len());
    // Another design in the same directory is refused.
    let mut other = args.to_vec();
    other[5] = "41";
    assert_failed(
        &gpcsim(&other),
        &["design.csv", "another design", "sobol design, 41 samples"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unfittable_design_is_refused_before_the_model_runs() {
    let (dir, inputs) = setup("unfittable");
    let log = dir.join("runs.log");
    let command = format!("sh tests/blackbox/logged.sh '{}' 0", log.display());
    let out = dir.join("out").display().to_string();
    let uq = |method: &str, degree: &str| {
        gpcsim(&[
            "uq",
            &inputs,
            "--command",
            &command,
            "--samples",
            "20",
            "--method",
            method,
            "--degree",
            degree,
            "--out",
            &out,
        ])
    };
    // 20 points, 28 terms of degree 6 in 2 inputs.
    let o = uq("ols", "6");
    assert_failed(&o, &["20 points cannot determine 28 terms"]);
    let o = uq("projection", "2");
    assert_failed(&o, &["projection needs a quadrature design", "sobol"]);
    assert!(!log.exists(), "the model ran");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_overhead_per_batch_is_measured() {
    let (dir, inputs) = setup("timing");
    let o = uq(
        &inputs,
        &dir.join("out"),
        "awk -f tests/blackbox/linear.awk",
        &["--timing"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let line = err
        .lines()
        .find(|l| l.starts_with("timing: 4 batches"))
        .unwrap_or_else(|| panic!("{err}"));
    let mean: f64 = line
        .split("each took mean ")
        .nth(1)
        .and_then(|s| s.split(" ms").next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    // Not a timing target (CI machines vary): a sanity bound far above the 5 ms target.
    assert!((0.0..1000.0).contains(&mean), "{line}");
    std::fs::remove_dir_all(&dir).unwrap();
}
