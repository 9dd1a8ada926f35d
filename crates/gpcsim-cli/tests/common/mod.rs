//! What the end-to-end tests share: running the binary, reading its output, temporary
//! directories and the example models.

#![allow(dead_code, reason = "each test binary uses its own part")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `gpcsim` binary with `args` from the crate's directory.
pub fn gpcsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gpcsim"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run gpcsim")
}

/// The run's stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The run's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a failure with exactly one line on stderr, starting with `error: `, that mentions
/// every part.
pub fn assert_refused(o: &Output, parts: &[&str]) {
    assert!(
        !o.status.success(),
        "expected a refusal, got success: {}",
        stdout(o)
    );
    let err = stderr(o);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one line, got: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    for part in parts {
        assert!(err.contains(part), "{err:?} does not mention {part:?}");
    }
}

/// A fresh temporary directory path named after the test and the process (not created).
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gpcsim-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The repository's `models/` directory.
pub fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}
