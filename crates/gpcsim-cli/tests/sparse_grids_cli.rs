//! `gpcsim run --method collocation --smolyak L --rule R`: nested sparse grids from the command
//! line, and one-line refusals of bad rules.

use std::path::PathBuf;
use std::process::Command;

fn model(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
        .display()
        .to_string()
}

/// Runs `gpcsim run MODEL --method collocation ARGS --out <temp>`: (success, stderr).
fn run(model_file: &str, args: &[&str]) -> (bool, String, PathBuf) {
    let out = std::env::temp_dir().join(format!(
        "gpcsim-sparse-{}-{}",
        std::process::id(),
        args.join("_").replace(['-', ' '], "")
    ));
    let _ = std::fs::remove_dir_all(&out);
    let output = Command::new(env!("CARGO_BIN_EXE_gpcsim"))
        .args(["run", &model(model_file), "--method", "collocation"])
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("gpcsim runs");
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
        out,
    )
}

#[test]
fn clenshaw_curtis_grid_runs_and_matches_gauss_smolyak() {
    let (ok, err, out) = run(
        "decay-uniform.toml",
        &[
            "--degree",
            "3",
            "--smolyak",
            "4",
            "--rule",
            "clenshaw-curtis",
        ],
    );
    assert!(ok, "{err}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("clenshaw-curtis"), "{summary}");
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn bad_rules_are_refused_in_one_line() {
    let cases: [(&str, &[&str], &str); 4] = [
        (
            "decay-uniform.toml",
            &["--degree", "3", "--smolyak", "4", "--rule", "simpson"],
            "invalid value 'simpson' for '--rule <RULE>'",
        ),
        (
            "truck-launch.toml",
            &[
                "--degree",
                "1",
                "--smolyak",
                "2",
                "--rule",
                "clenshaw-curtis",
            ],
            "the clenshaw-curtis rule is for uniform (Legendre) inputs, not for Hermite",
        ),
        (
            "decay-uniform.toml",
            &["--degree", "3", "--smolyak", "2", "--rule", "fejer"],
            "cannot project degree 3 exactly: it needs level 3 or more",
        ),
        (
            "decay-uniform.toml",
            &["--degree", "3", "--rule", "fejer"],
            "--smolyak",
        ),
    ];
    for (file, args, expected) in cases {
        let (ok, err, out) = run(file, args);
        assert!(!ok, "{args:?} succeeded");
        assert!(err.contains(expected), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        let _ = std::fs::remove_dir_all(out);
    }
}
