//! A run owns its output directory: `gpcsim_report::outdir`.
//!
//! The cross-process tests run this test binary a second time as a child
//! (`child_claims_and_waits`, active only when `GPCSIM_OUTDIR_CHILD` is set), which claims a
//! directory, reports its pid and waits until it is killed.

use std::ffi::OsStr;
use std::io::{BufRead, BufReader, ErrorKind};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use gpcsim::stats::{SobolTrajectory, Statistics};
use gpcsim::system::System;
use gpcsim_report::ReportError;
use gpcsim_report::atomic::write_atomic;
use gpcsim_report::outdir::{MANIFEST_FILE, MANIFEST_FORMAT, Manifest, OutputDir, verify};
use gpcsim_report::study::{self, StudyResults};

const CHILD_ENV: &str = "GPCSIM_OUTDIR_CHILD";

/// A fresh, empty scratch directory unique to this test and process.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "gpcsim-report-outdir-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// Names in `dir`, sorted; empty if `dir` is missing.
fn names(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn header() -> Manifest {
    Manifest::new(["gpcsim", "test"])
}

/// Claims `dir`, writes `files` (name, content) and commits them.
fn run(dir: &Path, files: &[(&str, &str)]) -> Vec<PathBuf> {
    let out = OutputDir::claim(dir, header()).expect("claim");
    for (name, content) in files {
        write_atomic(&out.path().join(name), content.as_bytes()).expect("write");
    }
    let list: Vec<&str> = files.iter().map(|(n, _)| *n).collect();
    out.commit(&list).expect("commit")
}

fn io_kind(err: &ReportError) -> ErrorKind {
    match err {
        ReportError::Io { source, .. } => source.kind(),
        other => panic!("expected an I/O error, got {other}"),
    }
}

fn manifest_json(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join(MANIFEST_FILE)).expect("manifest");
    serde_json::from_str(&text).expect("manifest is JSON")
}

// ---------------------------------------------------------------------------------------------
// Stale files

fn statistics(states: usize, rows: usize, scale: f64) -> Statistics {
    let mut stats = Statistics::with_capacity(states, rows);
    for r in 0..rows {
        let t = r as f64 * 1e-3;
        let mean: Vec<f64> = (0..states).map(|s| scale * (1.0 + s as f64 + t)).collect();
        let std: Vec<f64> = (0..states).map(|s| 0.1 * (1.0 + s as f64)).collect();
        stats.push(t, &mean, &std);
    }
    stats
}

fn sobol(system: &System, rows: usize) -> SobolTrajectory {
    let (states, inputs) = (system.states.len(), system.inputs.len());
    let n = rows * states * inputs;
    SobolTrajectory {
        times: (0..rows).map(|r| r as f64 * 1e-3).collect(),
        states,
        inputs,
        first: vec![0.2; n],
        total: vec![0.25; n],
    }
}

#[test]
fn stale_files_of_a_previous_run_are_gone() {
    let root = scratch("stale");
    let dir = root.join("launch");
    let system = gpcsim::test_models::truck_shaped(10);
    let rows = system.grid.steps() + 1;
    let primary = statistics(system.states.len(), rows, 1.0);
    let baseline = statistics(system.states.len(), rows, 1.01);
    let indices = sobol(&system, rows);

    // A galerkin-like run with Sobol' indices and a Monte Carlo baseline ...
    let out = OutputDir::claim(&dir, header().with_summary("summary.json")).expect("claim");
    let results = StudyResults {
        system: &system,
        primary_label: "gPC".into(),
        primary: &primary,
        sobol: Some(&indices),
        baseline: Some(&baseline),
        baseline_label: "MC".into(),
    };
    let files = study::write_all(&out, &results, &serde_json::json!({ "method": "galerkin" }))
        .expect("write");
    assert!(files.iter().all(|f| f.is_relative()), "{files:?}");
    assert!(
        !dir.exists(),
        "nothing is visible under the final name before commit"
    );
    let written = out.commit(&files).expect("commit");
    assert_eq!(written.len(), files.len() + 1);
    assert!(written.iter().all(|p| p.starts_with(&dir) && p.exists()));
    for f in [
        "sobol.csv",
        "mc_stats.csv",
        "discrepancy.csv",
        "sobol_total.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }

    // ... then an mc-like run without either: nothing of the first run may survive.
    let out = OutputDir::claim(&dir, header().with_summary("summary.json")).expect("claim");
    let results = StudyResults {
        system: &system,
        primary_label: "MC".into(),
        primary: &baseline,
        sobol: None,
        baseline: None,
        baseline_label: String::new(),
    };
    let files =
        study::write_all(&out, &results, &serde_json::json!({ "method": "mc" })).expect("write");
    out.commit(&files).expect("commit");
    assert_eq!(
        names(&dir),
        [
            "manifest.json",
            "stats.csv",
            "stats.png",
            "stats.svg",
            "summary.json"
        ]
    );
    let summary = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    assert!(summary.contains("\"mc\""), "{summary}");
    assert_eq!(verify(&dir).expect("complete").len(), 4);
    // No hidden leftovers beside it: no lock file, staging or old directory.
    assert_eq!(names(&root), ["launch"]);
    std::fs::remove_dir_all(&root).ok();
}

// ---------------------------------------------------------------------------------------------
// Concurrent runs

#[test]
fn a_second_claim_in_the_same_process_fails_at_once() {
    let root = scratch("busy-in-process");
    let dir = root.join("out");
    let first = OutputDir::claim(&dir, header()).expect("first claim");
    let start = Instant::now();
    let err = OutputDir::claim(&dir, header()).expect_err("second claim must fail");
    assert!(start.elapsed() < Duration::from_secs(2), "must not wait");
    assert_eq!(io_kind(&err), ErrorKind::ResourceBusy);
    let expected = format!(
        "another gpcsim run is writing {} (pid {})",
        dir.display(),
        std::process::id()
    );
    assert!(err.to_string().contains(&expected), "{err}");
    // The same directory spelled differently is the same lock.
    let respelled = root.join(".").join("out");
    let err = OutputDir::claim(&respelled, header()).expect_err("respelled claim must fail");
    assert_eq!(io_kind(&err), ErrorKind::ResourceBusy, "{err}");
    // The failed claims did not disturb the first one.
    write_atomic(&first.path().join("a.txt"), b"a").expect("write");
    first.commit(&["a.txt"]).expect("commit");
    // Released: the next claim succeeds.
    run(&dir, &[("b.txt", "b")]);
    assert_eq!(names(&dir), ["b.txt", "manifest.json"]);
    std::fs::remove_dir_all(&root).ok();
}

/// The child side of the cross-process tests: claims `$GPCSIM_OUTDIR_CHILD`, writes a file into
/// its staging directory, prints `CLAIMED <pid>` and waits for stdin to close (it is killed
/// before that; a watchdog ends it after two minutes). Does nothing in a normal test run.
#[test]
fn child_claims_and_waits() {
    let Some(dir) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let out = OutputDir::claim(Path::new(&dir), header()).expect("child claim");
    write_atomic(&out.path().join("partial.csv"), b"half of it").expect("child write");
    // A watchdog, in case the parent dies before killing this process.
    std::thread::spawn(|| {
        std::thread::sleep(Duration::from_secs(120));
        std::process::exit(2);
    });
    // On a line of its own: libtest has printed `test child_claims_and_waits ... ` before.
    println!("\nCLAIMED {}", std::process::id());
    let mut line = String::new();
    let _ = std::io::stdin().read_line(&mut line);
    // Not reached in the tests: the parent kills this process.
    drop(out);
}

/// Starts the child on `dir` and waits until it holds the claim; returns it and its pid.
fn spawn_claiming_child(dir: &Path) -> (std::process::Child, u32) {
    let mut child = Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "--exact",
            "child_claims_and_waits",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn child");
    let stdout = child.stdout.take().expect("child stdout");
    for line in BufReader::new(stdout).lines() {
        let line = line.expect("child output");
        if let Some((_, pid)) = line.split_once("CLAIMED ") {
            let pid: u32 = pid.trim().parse().expect("pid");
            assert_eq!(pid, child.id());
            return (child, pid);
        }
    }
    let status = child.wait().expect("wait");
    panic!("the child ended without claiming: {status}");
}

#[test]
fn a_claim_held_by_another_process_fails_at_once_and_its_kill_is_cleaned_up() {
    let root = scratch("busy-cross-process");
    let dir = root.join("out");
    run(&dir, &[("previous.csv", "complete")]);

    let (mut child, pid) = spawn_claiming_child(&dir);
    let staging = root.join(format!(".out.staging-{pid}"));
    assert!(staging.join("partial.csv").exists());

    let start = Instant::now();
    let err = OutputDir::claim(&dir, header()).expect_err("the child holds the lock");
    assert!(start.elapsed() < Duration::from_secs(2), "must not wait");
    assert_eq!(io_kind(&err), ErrorKind::ResourceBusy);
    let expected = format!(
        "another gpcsim run is writing {} (pid {pid})",
        dir.display()
    );
    assert!(err.to_string().contains(&expected), "{err}");

    // Kill it (SIGKILL: no destructor runs): the lock dies with it, its staging stays.
    child.kill().expect("kill");
    child.wait().expect("wait");
    assert!(
        staging.exists(),
        "a killed run leaves its staging directory"
    );
    assert_eq!(
        names(&dir),
        ["manifest.json", "previous.csv"],
        "the killed run did not touch the output"
    );
    verify(&dir).expect("the previous output is complete");

    // The next claim succeeds at once and removes the leftover.
    let out = OutputDir::claim(&dir, header()).expect("claim after the kill");
    assert!(!staging.exists(), "the killed run's staging is removed");
    write_atomic(&out.path().join("new.csv"), b"new").expect("write");
    out.commit(&["new.csv"]).expect("commit");
    assert_eq!(names(&dir), ["manifest.json", "new.csv"]);
    assert_eq!(names(&root), ["out"]);
    std::fs::remove_dir_all(&root).ok();
}

// ---------------------------------------------------------------------------------------------
// Leftovers of killed runs

#[test]
fn leftovers_of_killed_runs_are_removed_and_interrupted_swaps_repaired() {
    let root = scratch("leftovers");
    let dir = root.join("out");
    run(&dir, &[("kept.csv", "kept")]);

    // A run killed while writing: a staging directory with a temporary file in it, and a
    // temporary file of an older version that wrote straight into the output directory.
    let dead_staging = root.join(".out.staging-999999999");
    std::fs::create_dir_all(&dead_staging).expect("mkdir");
    std::fs::write(dead_staging.join(".stats.csv.tmp-999999999-0"), b"x").expect("write");
    std::fs::write(dir.join(".stats.csv.tmp-999999999-3"), b"x").expect("write");
    // A run killed after its swap but before removing the previous output.
    let dead_old = root.join(".out.old-999999998");
    std::fs::create_dir_all(&dead_old).expect("mkdir");
    // Similar names that belong to other directories are left alone.
    let unrelated = root.join(".out2.staging-1");
    std::fs::create_dir_all(&unrelated).expect("mkdir");

    let out = OutputDir::claim(&dir, header()).expect("claim");
    assert!(!dead_staging.exists());
    assert!(!dead_old.exists());
    assert!(unrelated.exists());
    assert_eq!(names(&dir), ["kept.csv", "manifest.json"]);
    drop(out);
    assert_eq!(names(&root), [".out2.staging-1", "out"]);

    // A run killed between the two renames of its commit: no `out`, the previous output
    // aside as `.out.old-PID` and the new one still staged. The next claim rolls back.
    std::fs::rename(&dir, root.join(".out.old-999999997")).expect("rename");
    let staged = root.join(".out.staging-999999997");
    std::fs::create_dir_all(&staged).expect("mkdir");
    std::fs::write(staged.join("new.csv"), b"new").expect("write");
    let out = OutputDir::claim(&dir, header()).expect("claim");
    assert_eq!(names(&dir), ["kept.csv", "manifest.json"]);
    verify(&dir).expect("the restored output is complete");
    drop(out);
    assert_eq!(names(&root), [".out2.staging-1", "out"]);
    std::fs::remove_dir_all(&root).ok();
}

// ---------------------------------------------------------------------------------------------
// Unusable targets

fn assert_refused(dir: &Path, kind: Option<ErrorKind>) -> String {
    let err = match OutputDir::claim(dir, header()) {
        Ok(_) => panic!("{} must be refused", dir.display()),
        Err(e) => e,
    };
    if let Some(kind) = kind {
        assert_eq!(io_kind(&err), kind, "{err}");
    }
    let message = err.to_string();
    assert!(!message.contains('\n'), "one line: {message}");
    message
}

#[test]
fn unusable_targets_are_refused_by_claim() {
    let root = scratch("unusable");

    if Path::new("/dev/null").exists() {
        let m = assert_refused(Path::new("/dev/null"), Some(ErrorKind::NotADirectory));
        assert!(
            m.contains("/dev/null") && m.contains("character device"),
            "{m}"
        );
        let m = assert_refused(Path::new("/dev/null/out"), None);
        assert!(m.contains("/dev/null"), "{m}");
    }

    // A regular file, and a path below one.
    let file = root.join("file");
    std::fs::write(&file, b"data").expect("write");
    let m = assert_refused(&file, Some(ErrorKind::NotADirectory));
    assert!(m.contains("regular file"), "{m}");
    let m = assert_refused(&file.join("out"), Some(ErrorKind::NotADirectory));
    assert!(m.contains(&file.display().to_string()), "{m}");
    let m = assert_refused(&file.join("deeper/out"), None);
    assert!(m.contains(&file.display().to_string()), "{m}");
    assert_eq!(std::fs::read(&file).expect("read"), b"data");

    // Paths without a file name.
    for p in [".", "..", "/"] {
        let err = OutputDir::claim(Path::new(p), header()).expect_err("no file name");
        assert!(matches!(err, ReportError::NoFileName { .. }), "{err}");
    }

    // Where even root cannot create directories.
    if Path::new("/proc/self").exists() {
        assert_refused(Path::new("/proc/gpcsim-no-such-dir/out"), None);
    }

    // A read-only parent, where permissions apply (not as root).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let ro = root.join("read-only");
        std::fs::create_dir(&ro).expect("mkdir");
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).expect("chmod");
        let permissions_apply = std::fs::write(ro.join("probe"), b"").is_err();
        if permissions_apply {
            let m = assert_refused(&ro.join("out"), Some(ErrorKind::PermissionDenied));
            assert!(m.contains(&ro.display().to_string()), "{m}");
        }
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    }

    // Nothing was left behind by the refused claims (no lock files, no staging).
    let mut left = names(&root);
    left.retain(|n| n != "read-only");
    assert_eq!(left, ["file"]);
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn directories_gpcsim_did_not_write_are_refused() {
    let root = scratch("foreign");

    // A directory of someone's files.
    let data = root.join("data");
    std::fs::create_dir(&data).expect("mkdir");
    std::fs::write(data.join("notes.txt"), b"mine").expect("write");
    let m = assert_refused(&data, Some(ErrorKind::DirectoryNotEmpty));
    assert!(m.contains("notes.txt"), "{m}");

    // Someone's manifest.json (a web project, say).
    let web = root.join("web");
    std::fs::create_dir(&web).expect("mkdir");
    std::fs::write(web.join("manifest.json"), br#"{"name": "app"}"#).expect("write");
    assert_refused(&web, Some(ErrorKind::DirectoryNotEmpty));

    // A gpcsim output to which a file was added by hand.
    let out = root.join("out");
    run(&out, &[("stats.csv", "t\n")]);
    std::fs::write(out.join("notes.txt"), b"mine").expect("write");
    let m = assert_refused(&out, Some(ErrorKind::DirectoryNotEmpty));
    assert!(m.contains("notes.txt"), "{m}");
    assert_eq!(names(&out), ["manifest.json", "notes.txt", "stats.csv"]);

    // An output of a version before manifests is recognised and replaced.
    let legacy = root.join("legacy");
    std::fs::create_dir(&legacy).expect("mkdir");
    for f in [
        "stats.csv",
        "sobol.csv",
        "summary.json",
        ".sobol.csv.tmp-12-0",
    ] {
        std::fs::write(legacy.join(f), b"old").expect("write");
    }
    run(&legacy, &[("stats.csv", "new")]);
    assert_eq!(names(&legacy), ["manifest.json", "stats.csv"]);

    // An empty directory is fine.
    let empty = root.join("empty");
    std::fs::create_dir(&empty).expect("mkdir");
    run(&empty, &[("a.csv", "a")]);
    assert_eq!(names(&empty), ["a.csv", "manifest.json"]);

    assert_eq!(names(&data), ["notes.txt"]);
    assert_eq!(names(&web), ["manifest.json"]);
    std::fs::remove_dir_all(&root).ok();
}

// ---------------------------------------------------------------------------------------------
// Failing runs

#[test]
fn a_dropped_or_failed_run_leaves_the_previous_output_intact() {
    let root = scratch("dropped");
    let dir = root.join("out");
    run(&dir, &[("stats.csv", "complete"), ("summary.json", "{}")]);
    let before = std::fs::read(dir.join(MANIFEST_FILE)).expect("manifest");

    // Dropped after writing part of its files (an error while computing or writing).
    {
        let out = OutputDir::claim(&dir, header()).expect("claim");
        write_atomic(&out.path().join("stats.csv"), b"half").expect("write");
        assert!(out.path().exists());
    }
    // Committed with a file listed but not written.
    {
        let out = OutputDir::claim(&dir, header()).expect("claim");
        write_atomic(&out.path().join("stats.csv"), b"new").expect("write");
        let err = out
            .commit(&["stats.csv", "sobol.csv"])
            .expect_err("sobol.csv is missing");
        assert_eq!(io_kind(&err), ErrorKind::NotFound, "{err}");
        assert!(err.to_string().contains("sobol.csv"), "{err}");
    }
    // Committed with a file written but not listed.
    {
        let out = OutputDir::claim(&dir, header()).expect("claim");
        write_atomic(&out.path().join("stats.csv"), b"new").expect("write");
        write_atomic(&out.path().join("stray.csv"), b"?").expect("write");
        let err = out
            .commit(&["stats.csv"])
            .expect_err("stray.csv is unlisted");
        assert_eq!(io_kind(&err), ErrorKind::InvalidInput, "{err}");
        assert!(err.to_string().contains("stray.csv"), "{err}");
    }
    // A summary pointer to a file that was not written; a path outside the directory.
    {
        let out = OutputDir::claim(&dir, header().with_summary("summary.json")).expect("claim");
        write_atomic(&out.path().join("stats.csv"), b"new").expect("write");
        out.commit(&["stats.csv"]).expect_err("no summary.json");
        let out = OutputDir::claim(&dir, header()).expect("claim");
        out.commit(&["../escape.csv"]).expect_err("outside");
    }

    // A file put into the output directory by hand while the run computed.
    {
        let out = OutputDir::claim(&dir, header()).expect("claim");
        write_atomic(&out.path().join("stats.csv"), b"new").expect("write");
        std::fs::write(dir.join("notes.txt"), b"mine").expect("write");
        let err = out
            .commit(&["stats.csv"])
            .expect_err("notes.txt would be deleted");
        assert_eq!(io_kind(&err), ErrorKind::DirectoryNotEmpty, "{err}");
        assert_eq!(std::fs::read(dir.join("notes.txt")).expect("kept"), b"mine");
        std::fs::remove_file(dir.join("notes.txt")).expect("rm");
    }

    assert_eq!(names(&dir), ["manifest.json", "stats.csv", "summary.json"]);
    assert_eq!(
        std::fs::read(dir.join("stats.csv")).expect("read"),
        b"complete"
    );
    assert_eq!(
        std::fs::read(dir.join(MANIFEST_FILE)).expect("read"),
        before
    );
    verify(&dir).expect("complete");
    assert_eq!(names(&root), ["out"], "no staging or lock file remains");
    // And the lock was released every time.
    run(&dir, &[("next.csv", "n")]);
    std::fs::remove_dir_all(&root).ok();
}

// ---------------------------------------------------------------------------------------------
// The manifest

#[test]
fn the_manifest_lists_exactly_the_files_present() {
    let root = scratch("manifest");
    let dir = root.join("out");
    let mut out = OutputDir::claim(
        &dir,
        Manifest::new(["gpcsim", "run", "model.toml", "--out", "out"]).with_summary("summary.json"),
    )
    .expect("claim");
    out.manifest_mut().settings = serde_json::json!({ "degree": 3 });
    assert_eq!(out.final_path(), dir);
    assert_eq!(out.path().parent(), dir.parent());
    assert!(
        out.path()
            .file_name()
            .and_then(OsStr::to_str)
            .is_some_and(|n| n.starts_with(".out.staging-"))
    );
    write_atomic(&out.path().join("summary.json"), b"{}\n").expect("write");
    write_atomic(&out.path().join("stats.csv"), b"t,x\n0,1\n").expect("write");
    write_atomic(&out.path().join("figures/stats.svg"), b"<svg/>").expect("write");
    let staged_svg = out.path().join("figures/stats.svg");
    // Relative names, staging paths and final paths are all accepted; duplicates collapse.
    let written = out
        .commit(&[
            PathBuf::from("summary.json"),
            dir.join("stats.csv"),
            staged_svg,
            PathBuf::from("stats.csv"),
        ])
        .expect("commit");
    assert_eq!(
        written,
        [
            dir.join("summary.json"),
            dir.join("stats.csv"),
            dir.join("figures/stats.svg"),
            dir.join(MANIFEST_FILE),
        ]
    );

    let m = manifest_json(&dir);
    assert_eq!(m["format"], MANIFEST_FORMAT);
    assert_eq!(m["gpcsim_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(
        m["command"],
        serde_json::json!(["gpcsim", "run", "model.toml", "--out", "out"])
    );
    assert_eq!(m["summary"], "summary.json");
    assert_eq!(m["settings"]["degree"], 3);
    assert_eq!(m["pid"], std::process::id());
    for key in ["started", "finished"] {
        let t = m[key].as_str().expect("time");
        assert!(
            t.len() == 24 && t.ends_with('Z') && t.as_bytes()[10] == b'T',
            "{t}"
        );
    }
    assert!(m["started"].as_str() <= m["finished"].as_str());
    assert!(m["elapsed_s"].as_f64().expect("elapsed") >= 0.0);
    let files: Vec<(String, u64)> = m["files"]
        .as_array()
        .expect("files")
        .iter()
        .map(|f| {
            (
                f["path"].as_str().expect("path").to_string(),
                f["bytes"].as_u64().expect("bytes"),
            )
        })
        .collect();
    assert_eq!(
        files,
        [
            ("figures/stats.svg".to_string(), 6),
            ("stats.csv".to_string(), 8),
            ("summary.json".to_string(), 3),
        ]
    );
    // Exactly the files present, with their sizes.
    for (path, bytes) in &files {
        assert_eq!(
            std::fs::metadata(dir.join(path))
                .expect("listed file")
                .len(),
            *bytes
        );
    }
    assert_eq!(
        names(&dir),
        ["figures", "manifest.json", "stats.csv", "summary.json"]
    );
    assert_eq!(names(&dir.join("figures")), ["stats.svg"]);
    assert_eq!(verify(&dir).expect("complete").len(), 3);

    // `verify` notices a missing, a changed and an added file.
    std::fs::write(dir.join("stats.csv"), b"changed").expect("write");
    assert_eq!(
        io_kind(&verify(&dir).expect_err("size")),
        ErrorKind::InvalidData
    );
    std::fs::write(dir.join("stats.csv"), b"t,x\n0,1\n").expect("write");
    std::fs::write(dir.join("extra.csv"), b"").expect("write");
    assert_eq!(
        io_kind(&verify(&dir).expect_err("extra")),
        ErrorKind::InvalidData
    );
    std::fs::remove_file(dir.join("extra.csv")).expect("rm");
    std::fs::remove_file(dir.join("summary.json")).expect("rm");
    assert_eq!(
        io_kind(&verify(&dir).expect_err("missing")),
        ErrorKind::NotFound
    );
    std::fs::remove_file(dir.join(MANIFEST_FILE)).expect("rm");
    assert_eq!(
        io_kind(&verify(&dir).expect_err("incomplete")),
        ErrorKind::NotFound
    );
    std::fs::remove_dir_all(&root).ok();
}

#[cfg(unix)]
#[test]
fn a_symlinked_output_directory_is_replaced_behind_its_link() {
    let root = scratch("symlink");
    let real = root.join("real");
    let link = root.join("link");
    run(&real, &[("old.csv", "old")]);
    std::os::unix::fs::symlink(&real, &link).expect("symlink");
    run(&link, &[("new.csv", "new")]);
    assert!(
        std::fs::symlink_metadata(&link)
            .expect("link")
            .file_type()
            .is_symlink()
    );
    assert_eq!(names(&real), ["manifest.json", "new.csv"]);
    // The link and its target are one directory: one lock.
    let held = OutputDir::claim(&real, header()).expect("claim");
    let err = OutputDir::claim(&link, header()).expect_err("same directory");
    assert_eq!(io_kind(&err), ErrorKind::ResourceBusy, "{err}");
    drop(held);
    std::fs::remove_dir_all(&root).ok();
}
