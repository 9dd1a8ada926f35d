//! A run owns its output directory.
//!
//! [`atomic`](crate::atomic) makes each *file* appear whole; this module makes the whole
//! *directory* appear whole. A run [claims](OutputDir::claim) its output directory `DIR`
//! before it computes anything, writes every file into a private staging directory
//! ([`OutputDir::path`]) and [commits](OutputDir::commit) at the end, which swaps the staging
//! directory in for `DIR`. Hence:
//!
//! * `DIR` only ever holds the complete output of **one** run, with a `manifest.json` that lists
//!   exactly its files; no stale file of an earlier run (an old `sobol.csv` beside an `mc`
//!   summary) survives. A directory without `manifest.json` is not a finished gpcsim output
//!   ([`verify`] checks one).
//! * Two concurrent runs into one `DIR` cannot mix their files: the second claim fails at
//!   once with `another gpcsim run is writing DIR (pid N)`.
//! * A run that fails (its [`OutputDir`] is dropped uncommitted) leaves the previous output
//!   untouched; a run that is killed leaves a staging directory that the next claim removes.
//! * Unusable targets (`/dev/null`, a path below a regular file, an unwritable parent) are
//!   refused by [`OutputDir::claim`], before any computing.
//!
//! # Layout
//!
//! Everything lives in `DIR`'s parent `P` (created if missing; it must be writable):
//!
//! | path | what |
//! |---|---|
//! | `P/DIR/` | the last committed output, with `manifest.json` |
//! | `P/.DIR.lock` | the lock file (holds the owner's pid; removed on release, on Unix) |
//! | `P/.DIR.staging-PID/` | the staging directory of the running process `PID` |
//! | `P/.DIR.old-PID/` | the previous output, only for the instant of the swap |
//!
//! The lock is an advisory [`File::try_lock`] (`flock` on Unix) on the lock file. The
//! operating system releases it when the process ends, however it ends, so a killed run never
//! blocks the next one. Whoever holds the lock is the only live writer, so every
//! `.DIR.staging-*` or `.DIR.old-*` it finds is a leftover of a dead run and is removed.
//! Locks are per open file, not per process: a second claim of the same directory from the
//! same process fails exactly like one from another process.
//!
//! # Which directories may be replaced
//!
//! Committing *replaces* `DIR` as a whole, so [`OutputDir::claim`] refuses a `DIR` that holds
//! anything gpcsim did not write: it must be missing, empty, or hold only files listed in its
//! gpcsim `manifest.json`, atomic temporary files, or (for outputs of versions before
//! manifests) the known gpcsim output names (`stats.csv`, `sobol.csv`, `summary.json`,
//! `stats.png`, …). `--out .` or `--out ~/data` can never wipe a directory of other files.
//!
//! # Crash consistency
//!
//! [`OutputDir::commit`] writes and syncs `manifest.json` into the staging directory, then
//! swaps with two renames: `DIR → .DIR.old-PID`, `.DIR.staging-PID → DIR`, and finally removes
//! `.DIR.old-PID`. The second rename is the commit point. A crash (kill, power loss)
//!
//! * before the first rename leaves the previous `DIR` as it was; the next claim deletes the
//!   staging directory;
//! * **between the two renames** leaves no `DIR` but `.DIR.old-PID` (the previous complete
//!   output) and the staging directory: the next claim renames `.DIR.old-PID` back to `DIR`
//!   (the interrupted run did not reach its commit point, so it is rolled back) and deletes
//!   the staging directory;
//! * after the second rename leaves the new, complete `DIR`; the next claim deletes any
//!   remaining `.DIR.old-PID`.
//!
//! Readers that are not gpcsim runs (a plotting script) may see `DIR` missing during the
//! instant between the renames, but never a mixed or partial `DIR`.
//!
//! # Example
//!
//! ```
//! use gpcsim_report::outdir::{Manifest, OutputDir};
//! # let root = std::env::temp_dir().join(format!("gpcsim-report-doc-outdir-{}", std::process::id()));
//! # let _ = std::fs::remove_dir_all(&root);
//! let dir = root.join("launch");
//! // Claim first: a bad --out or a concurrent run fails here, before any computing.
//! let out = OutputDir::claim(&dir, Manifest::new(["gpcsim", "launch"]).with_summary("summary.json"))?;
//! // ... compute, then write into the staging directory:
//! gpcsim_report::json::write_json_atomic(&out.path().join("summary.json"), &[1.0, 2.0])?;
//! gpcsim_report::atomic::write_atomic(&out.path().join("stats.csv"), b"t,x\n0,1\n")?;
//! let written = out.commit(&["summary.json", "stats.csv"])?;
//! assert_eq!(written.last(), Some(&dir.join("manifest.json")));
//! assert_eq!(gpcsim_report::outdir::verify(&dir)?.len(), 2);
//! # std::fs::remove_dir_all(&root).ok();
//! # Ok::<(), gpcsim_report::ReportError>(())
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::ffi::{OsStr, OsString};
use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{self, ErrorKind, Write};
use std::path::{Component, Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use crate::error::{ReportError, Result};

/// Name of the manifest file inside a committed output directory.
pub const MANIFEST_FILE: &str = "manifest.json";

/// The `format` field of the manifests this version writes.
pub const MANIFEST_FORMAT: &str = "gpcsim-output/1";

/// Prefix of the `format` field of any gpcsim manifest (of any version).
const MANIFEST_FORMAT_PREFIX: &str = "gpcsim-output/";

/// Output names of gpcsim versions before manifests, accepted in a directory without one.
const LEGACY_OUTPUT_NAMES: &[&str] = &[
    "stats.csv",
    "sobol.csv",
    "mc_stats.csv",
    "discrepancy.csv",
    "summary.json",
    "stats.svg",
    "stats.png",
    "sobol_total.svg",
    "sobol_total.png",
    "discrepancy.svg",
    "discrepancy.png",
    "convergence.csv",
    "convergence.json",
    "rmse_vs_flops.svg",
    "rmse_vs_flops.png",
    "rmse_vs_wall.svg",
    "rmse_vs_wall.png",
];

/// How often [`OutputDir::claim`] retries when the lock file it locked was released and
/// unlinked by its previous owner in the meantime.
const LOCK_RETRIES: usize = 64;

/// What the caller tells the manifest about the run; [`OutputDir::commit`] adds the pid, the
/// start and end times and the list of files.
///
/// ```
/// let m = gpcsim_report::outdir::Manifest::new(["gpcsim", "launch", "--no-mc"])
///     .with_summary("summary.json")
///     .with_settings(serde_json::json!({ "degree": 4 }));
/// assert_eq!(m.command[1], "launch");
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Manifest {
    /// The command line, program name first.
    pub command: Vec<String>,
    /// The gpcsim version that wrote the output (defaults to this crate's version, which is
    /// the workspace's).
    pub version: String,
    /// The file of the output directory (relative to it) that holds the run's summary and
    /// settings, e.g. `summary.json`; [`OutputDir::commit`] checks that it was written.
    pub summary: Option<String>,
    /// Free-form settings of the run, copied into the manifest (`null` when not set).
    pub settings: serde_json::Value,
}

impl Manifest {
    /// A manifest header for the given command line, with this crate's version, no summary
    /// pointer and no settings.
    pub fn new<I, S>(command: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        Self {
            command: command.into_iter().map(Into::into).collect(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            summary: None,
            settings: serde_json::Value::Null,
        }
    }

    /// [`Manifest::new`] with this process's command line ([`std::env::args_os`], lossily
    /// converted to UTF-8).
    pub fn from_env() -> Self {
        Self::new(std::env::args_os().map(|a| a.to_string_lossy().into_owned()))
    }

    /// Sets the version recorded in the manifest.
    pub fn with_version(mut self, version: impl Into<String>) -> Self {
        self.version = version.into();
        self
    }

    /// Points the manifest at the run's summary file (relative to the output directory).
    pub fn with_summary(mut self, file: impl Into<String>) -> Self {
        self.summary = Some(file.into());
        self
    }

    /// Sets the free-form settings recorded in the manifest.
    pub fn with_settings(mut self, settings: serde_json::Value) -> Self {
        self.settings = settings;
        self
    }
}

/// `manifest.json` as written.
#[derive(Debug, Serialize, Deserialize)]
struct ManifestRecord {
    format: String,
    #[serde(default)]
    gpcsim_version: String,
    #[serde(default)]
    command: Vec<String>,
    #[serde(default)]
    summary: Option<String>,
    #[serde(default)]
    settings: serde_json::Value,
    #[serde(default)]
    pid: u32,
    #[serde(default)]
    started: String,
    #[serde(default)]
    finished: String,
    #[serde(default)]
    elapsed_s: f64,
    files: Vec<FileEntry>,
}

/// One file of a manifest: its path relative to the output directory (`/`-separated) and size.
#[derive(Debug, Serialize, Deserialize)]
struct FileEntry {
    path: String,
    bytes: u64,
}

/// An output directory claimed by this run: locked against other runs, with a fresh staging
/// directory to write into. See the [module documentation](self) for the protocol.
///
/// Dropping it without [`commit`](OutputDir::commit) (an error path) removes the staging
/// directory and releases the lock; the previous output is left untouched.
#[derive(Debug)]
pub struct OutputDir {
    /// `DIR` as the caller spelled it: for messages and the returned paths.
    dir: PathBuf,
    /// The directory that is swapped: `dir`, or the directory a symbolic link `dir` points to.
    target: PathBuf,
    /// `.NAME.staging-PID` beside `target`.
    staging: PathBuf,
    manifest: Manifest,
    started: SystemTime,
    committed: bool,
    /// Dropped (released) after `Drop::drop` has removed the staging directory.
    lock: Option<DirLock>,
}

impl OutputDir {
    /// Claims `dir` for this run, before any computing.
    ///
    /// In order: checks that `dir` has a file name and is not an existing non-directory
    /// (a regular file, `/dev/null`, …) nor a mount point; creates `dir`'s parent if needed;
    /// takes the lock (creating the lock file proves the parent writable); repairs an
    /// interrupted commit and removes leftovers of dead runs (staging and old directories,
    /// atomic temporary files inside `dir`); checks that `dir` holds only gpcsim outputs
    /// (see the [module documentation](self)); creates a fresh, empty staging directory.
    /// Apart from that repair and the removal of temporary files, `dir` is not modified.
    ///
    /// If `dir` is a symbolic link to a directory, the directory it points to is the one
    /// replaced (the link stays).
    ///
    /// # Errors
    ///
    /// [`ReportError::NoFileName`] if `dir` has no file name (`/`, `.`, `..`); otherwise
    /// [`ReportError::Io`] naming the offending path, with a one-line message. Another run
    /// holding the lock gives [`ErrorKind::ResourceBusy`] with the message
    /// `another gpcsim run is writing DIR (pid N)` (`pid unknown` if it cannot be read);
    /// an existing non-directory gives [`ErrorKind::NotADirectory`]; a directory holding
    /// foreign files gives [`ErrorKind::DirectoryNotEmpty`].
    pub fn claim(dir: &Path, manifest: Manifest) -> Result<OutputDir> {
        let started = SystemTime::now();
        if dir.file_name().is_none() {
            return Err(ReportError::NoFileName {
                path: dir.to_path_buf(),
            });
        }
        let target = resolve_symlink(dir)?;
        let (parent, name) = split(&target).ok_or_else(|| ReportError::NoFileName {
            path: dir.to_path_buf(),
        })?;
        check_target_kind(dir, &target, &parent)?;
        prepare_parent(dir, &parent)?;

        let lock = DirLock::acquire(&sibling(&parent, &name, "lock", None), dir)?;
        repair(&parent, &name, &target)?;
        check_owned(dir, &target)?;
        remove_temp_files(&target)?;

        let staging = sibling(&parent, &name, "staging-", Some(std::process::id()));
        fs::create_dir(&staging).map_err(|e| {
            io_error(
                &staging,
                e.kind(),
                format!("cannot create the staging directory: {e}"),
            )
        })?;
        Ok(OutputDir {
            dir: dir.to_path_buf(),
            target,
            staging,
            manifest,
            started,
            committed: false,
            lock: Some(lock),
        })
    }

    /// The directory this run writes its files into: the staging directory, hidden beside the
    /// final one. Its content becomes the final directory's on [`commit`](OutputDir::commit).
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The final output directory, as passed to [`claim`](OutputDir::claim).
    pub fn final_path(&self) -> &Path {
        &self.dir
    }

    /// The manifest header, to complete it (e.g. with settings known only after computing).
    pub fn manifest_mut(&mut self) -> &mut Manifest {
        &mut self.manifest
    }

    /// Publishes the run: checks that `files` are exactly the files in the staging directory,
    /// writes `manifest.json` into it, swaps it in for the final directory, removes the
    /// previous output and releases the lock.
    ///
    /// `files` are the run's files, each relative to the output directory (`stats.csv`) or a
    /// path inside [`path`](OutputDir::path) or [`final_path`](OutputDir::final_path) (as the
    /// `write_*` functions of this crate return them); duplicates are ignored and
    /// `manifest.json` is reserved. Returns the final paths (inside
    /// [`final_path`](OutputDir::final_path)) of `files`, in their order, then of
    /// `manifest.json`.
    ///
    /// The manifest records `format` ([`MANIFEST_FORMAT`]), `gpcsim_version`, `command`,
    /// `summary`, `settings`, `pid`, `started` and `finished` (RFC 3339, UTC), `elapsed_s` and
    /// `files` (`path` and `bytes` of every file except `manifest.json` itself, sorted by path).
    ///
    /// # Errors
    ///
    /// [`ReportError::Io`] if a listed file was not written ([`ErrorKind::NotFound`]), a file
    /// in the staging directory is not listed or a listed path is not inside the output
    /// directory ([`ErrorKind::InvalidInput`]), the summary pointer names no listed file, files
    /// gpcsim did not write appeared in the final directory since the claim
    /// ([`ErrorKind::DirectoryNotEmpty`]), or writing or renaming fails. On any error the final directory is left as it was (or, if
    /// the second rename fails, renamed back), the staging directory is removed and the lock
    /// released.
    pub fn commit<P: AsRef<Path>>(mut self, files: &[P]) -> Result<Vec<PathBuf>> {
        let mut listed: Vec<PathBuf> = Vec::with_capacity(files.len());
        let mut seen = BTreeSet::new();
        for f in files {
            let rel = self.relative(f.as_ref())?;
            if rel == Path::new(MANIFEST_FILE) {
                return Err(io_error(
                    &self.staging.join(&rel),
                    ErrorKind::InvalidInput,
                    format!("{MANIFEST_FILE} is written by commit and cannot be listed"),
                ));
            }
            if seen.insert(rel.clone()) {
                listed.push(rel);
            }
        }

        let mut present = BTreeMap::new();
        walk(&self.staging, Path::new(""), &mut present)?;
        for rel in &listed {
            if !present.contains_key(rel) {
                return Err(io_error(
                    &self.staging.join(rel),
                    ErrorKind::NotFound,
                    "listed as an output file but not written".to_string(),
                ));
            }
        }
        if let Some(extra) = present.keys().find(|p| !seen.contains(*p)) {
            return Err(io_error(
                &self.staging.join(extra),
                ErrorKind::InvalidInput,
                "written into the output directory but not listed as an output file".to_string(),
            ));
        }
        if let Some(summary) = &self.manifest.summary
            && !seen.contains(Path::new(summary))
        {
            return Err(io_error(
                &self.staging.join(summary),
                ErrorKind::NotFound,
                "the manifest's summary file is not among the output files".to_string(),
            ));
        }

        let finished = SystemTime::now();
        let mut entries = Vec::with_capacity(present.len());
        for (rel, bytes) in &present {
            entries.push(FileEntry {
                path: manifest_path(rel).ok_or_else(|| {
                    io_error(
                        &self.staging.join(rel),
                        ErrorKind::InvalidInput,
                        "output file names must be valid UTF-8".to_string(),
                    )
                })?,
                bytes: *bytes,
            });
        }
        let record = ManifestRecord {
            format: MANIFEST_FORMAT.to_string(),
            gpcsim_version: self.manifest.version.clone(),
            command: self.manifest.command.clone(),
            summary: self.manifest.summary.clone(),
            settings: self.manifest.settings.clone(),
            pid: std::process::id(),
            started: rfc3339(self.started),
            finished: rfc3339(finished),
            elapsed_s: finished
                .duration_since(self.started)
                .unwrap_or_default()
                .as_secs_f64(),
            files: entries,
        };
        crate::json::write_json_atomic(&self.staging.join(MANIFEST_FILE), &record)?;
        sync_dir(&self.staging);

        // Nothing else may have appeared in the final directory meanwhile: it is deleted below.
        check_owned(&self.dir, &self.target)?;

        // The swap. `target` has a parent and a file name: `claim` checked both.
        let (parent, name) = split(&self.target).expect("checked by claim");
        let old = sibling(&parent, &name, "old-", Some(std::process::id()));
        let had_old = match fs::symlink_metadata(&self.target) {
            Ok(_) => {
                fs::rename(&self.target, &old).map_err(|e| {
                    io_error(
                        &self.dir,
                        e.kind(),
                        format!(
                            "cannot move the previous output aside to {}: {e}",
                            old.display()
                        ),
                    )
                })?;
                true
            }
            Err(e) if e.kind() == ErrorKind::NotFound => false,
            Err(e) => return Err(io_error(&self.dir, e.kind(), e.to_string())),
        };
        if let Err(e) = fs::rename(&self.staging, &self.target) {
            if had_old {
                let _ = fs::rename(&old, &self.target);
            }
            return Err(io_error(
                &self.dir,
                e.kind(),
                format!("cannot move the new output into place: {e}"),
            ));
        }
        self.committed = true;
        sync_dir(&parent);
        if had_old {
            // A failure leaves `.NAME.old-PID`, which the next claim removes.
            let _ = fs::remove_dir_all(&old);
        }
        drop(self.lock.take());

        let mut written: Vec<PathBuf> = listed.iter().map(|rel| self.dir.join(rel)).collect();
        written.push(self.dir.join(MANIFEST_FILE));
        Ok(written)
    }

    /// `path` relative to the output directory: `path` itself if relative, or stripped of the
    /// staging or final directory prefix. Only plain components are accepted.
    pub(crate) fn relative(&self, path: &Path) -> Result<PathBuf> {
        let rel = path
            .strip_prefix(&self.staging)
            .or_else(|_| path.strip_prefix(&self.dir))
            .unwrap_or(path);
        let plain = rel.components().all(|c| matches!(c, Component::Normal(_)));
        if rel.as_os_str().is_empty() || !plain {
            return Err(io_error(
                path,
                ErrorKind::InvalidInput,
                format!(
                    "not a file inside the output directory {}",
                    self.dir.display()
                ),
            ));
        }
        Ok(rel.to_path_buf())
    }

    /// The paths of `written` (inside the staging directory) relative to the output directory.
    pub(crate) fn relative_all(&self, written: Vec<PathBuf>) -> Result<Vec<PathBuf>> {
        written.iter().map(|p| self.relative(p)).collect()
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.staging);
        }
        // `self.lock` is released after this, when the fields are dropped.
    }
}

/// Checks that `dir` is a complete gpcsim output: it has a `manifest.json` of a gpcsim
/// format and holds exactly the files that manifest lists, with the listed sizes. Returns
/// the listed files, relative to `dir`.
///
/// # Errors
///
/// [`ReportError::Io`] naming the first problem: no or an unreadable manifest
/// ([`ErrorKind::NotFound`] / [`ErrorKind::InvalidData`]), a listed file missing or of
/// another size, or a file present but not listed.
pub fn verify(dir: &Path) -> Result<Vec<PathBuf>> {
    let manifest_path = dir.join(MANIFEST_FILE);
    let record = read_manifest(&manifest_path)?.ok_or_else(|| {
        io_error(
            dir,
            ErrorKind::NotFound,
            format!("no {MANIFEST_FILE}: not a complete gpcsim output"),
        )
    })?;
    let mut present = BTreeMap::new();
    walk(dir, Path::new(""), &mut present)?;
    present.remove(Path::new(MANIFEST_FILE));
    let mut listed = Vec::with_capacity(record.files.len());
    for f in &record.files {
        let rel = PathBuf::from(&f.path);
        match present.remove(&rel) {
            Some(bytes) if bytes == f.bytes => listed.push(rel),
            Some(bytes) => {
                return Err(io_error(
                    &dir.join(&rel),
                    ErrorKind::InvalidData,
                    format!("has {bytes} bytes but the manifest lists {}", f.bytes),
                ));
            }
            None => {
                return Err(io_error(
                    &dir.join(&rel),
                    ErrorKind::NotFound,
                    "listed in the manifest but missing".to_string(),
                ));
            }
        }
    }
    if let Some(extra) = present.keys().next() {
        return Err(io_error(
            &dir.join(extra),
            ErrorKind::InvalidData,
            "present but not listed in the manifest".to_string(),
        ));
    }
    Ok(listed)
}

/// The advisory lock on `.NAME.lock`. Released (and the file unlinked, on Unix) on drop.
#[derive(Debug)]
struct DirLock {
    file: File,
    path: PathBuf,
}

impl DirLock {
    /// Locks `path` (creating it) without waiting, and writes this process's pid into it.
    ///
    /// The previous owner unlinks the file while still holding its lock, so a lock taken on
    /// a file that is no longer at `path` is worthless: then retry with a fresh file.
    fn acquire(path: &Path, dir: &Path) -> Result<DirLock> {
        for _ in 0..LOCK_RETRIES {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(path)
                .map_err(|e| {
                    io_error(
                        path,
                        e.kind(),
                        format!(
                            "cannot create the lock file (the parent of the output directory must be writable): {e}"
                        ),
                    )
                })?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let pid = fs::read_to_string(path)
                        .ok()
                        .and_then(|s| s.trim().parse::<u32>().ok())
                        .map_or("pid unknown".to_string(), |p| format!("pid {p}"));
                    return Err(io_error(
                        dir,
                        ErrorKind::ResourceBusy,
                        format!("another gpcsim run is writing {} ({pid})", dir.display()),
                    ));
                }
                Err(TryLockError::Error(e)) => {
                    return Err(io_error(
                        path,
                        e.kind(),
                        format!("cannot lock the output directory: {e}"),
                    ));
                }
            }
            if !still_at(&file, path) {
                continue;
            }
            let mut lock = DirLock {
                file,
                path: path.to_path_buf(),
            };
            lock.write_pid().map_err(|e| {
                io_error(path, e.kind(), format!("cannot write the lock file: {e}"))
            })?;
            return Ok(lock);
        }
        Err(io_error(
            path,
            ErrorKind::ResourceBusy,
            format!(
                "the lock of {} keeps changing hands; try again",
                dir.display()
            ),
        ))
    }

    fn write_pid(&mut self) -> io::Result<()> {
        self.file.set_len(0)?;
        self.file
            .write_all(format!("{}\n", std::process::id()).as_bytes())?;
        self.file.flush()
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Unlink while still holding the lock (closing `file` afterwards releases it);
        // `acquire` detects a lock taken on an unlinked file. Without inode numbers to
        // compare, the file stays.
        if cfg!(unix) {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Whether the locked `file` is still the file at `path` (not unlinked and replaced).
#[cfg(unix)]
fn still_at(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn still_at(_file: &File, _path: &Path) -> bool {
    true
}

fn io_error(path: &Path, kind: ErrorKind, message: String) -> ReportError {
    ReportError::Io {
        path: path.to_path_buf(),
        source: io::Error::new(kind, message),
    }
}

/// `dir`, or the canonical directory a symbolic link `dir` points to.
fn resolve_symlink(dir: &Path) -> Result<PathBuf> {
    match fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => fs::canonicalize(dir).map_err(|e| {
            io_error(
                dir,
                e.kind(),
                format!("is a symbolic link that cannot be followed: {e}"),
            )
        }),
        _ => Ok(dir.to_path_buf()),
    }
}

/// The parent (`.` for a bare name) and file name of `path`.
fn split(path: &Path) -> Option<(PathBuf, OsString)> {
    let name = path.file_name()?.to_os_string();
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Some((parent, name))
}

/// `parent/.NAME.{what}` or `parent/.NAME.{what}{pid}`.
fn sibling(parent: &Path, name: &OsStr, what: &str, pid: Option<u32>) -> PathBuf {
    let mut s = OsString::from(".");
    s.push(name);
    s.push(".");
    s.push(what);
    if let Some(pid) = pid {
        s.push(pid.to_string());
    }
    parent.join(s)
}

/// Whether `entry` is `.NAME.{what}DIGITS`.
fn is_sibling(entry: &OsStr, name: &OsStr, what: &str) -> bool {
    let (Some(entry), Some(name)) = (entry.to_str(), name.to_str()) else {
        return false;
    };
    entry
        .strip_prefix('.')
        .and_then(|e| e.strip_prefix(name))
        .and_then(|e| e.strip_prefix('.'))
        .and_then(|e| e.strip_prefix(what))
        .is_some_and(|digits| !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
}

fn describe(file_type: fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_char_device() {
            return "a character device";
        }
        if file_type.is_block_device() {
            return "a block device";
        }
        if file_type.is_fifo() {
            return "a named pipe";
        }
        if file_type.is_socket() {
            return "a socket";
        }
    }
    if file_type.is_file() {
        "a regular file"
    } else {
        "not a directory"
    }
}

/// `target` must be missing or a directory, and not a mount point.
fn check_target_kind(dir: &Path, target: &Path, parent: &Path) -> Result<()> {
    match fs::metadata(target) {
        Ok(m) if !m.is_dir() => Err(io_error(
            dir,
            ErrorKind::NotADirectory,
            format!(
                "exists and is {}; the output must be a directory",
                describe(m.file_type())
            ),
        )),
        Ok(m) => check_not_mount_point(dir, &m, parent),
        // A missing path, or one below a non-directory: `prepare_parent` says which.
        Err(e) if matches!(e.kind(), ErrorKind::NotFound | ErrorKind::NotADirectory) => Ok(()),
        Err(e) => Err(io_error(dir, e.kind(), e.to_string())),
    }
}

#[cfg(unix)]
fn check_not_mount_point(dir: &Path, meta: &fs::Metadata, parent: &Path) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    match fs::metadata(parent) {
        Ok(p) if p.dev() != meta.dev() => Err(io_error(
            dir,
            ErrorKind::InvalidInput,
            "is a mount point; gpcsim replaces its output directory as a whole, so choose a directory inside it".to_string(),
        )),
        _ => Ok(()),
    }
}

#[cfg(not(unix))]
fn check_not_mount_point(_dir: &Path, _meta: &fs::Metadata, _parent: &Path) -> Result<()> {
    Ok(())
}

/// Creates `parent` if missing; it and its nearest existing ancestor must be directories.
fn prepare_parent(dir: &Path, parent: &Path) -> Result<()> {
    let not_a_directory = |path: &Path, m: &fs::Metadata| {
        io_error(
            path,
            ErrorKind::NotADirectory,
            format!(
                "is {}, so {} cannot be created below it",
                describe(m.file_type()),
                dir.display()
            ),
        )
    };
    match fs::metadata(parent) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(m) => Err(not_a_directory(parent, &m)),
        Err(e) if matches!(e.kind(), ErrorKind::NotFound | ErrorKind::NotADirectory) => {
            let existing = parent
                .ancestors()
                .skip(1)
                .take_while(|a| !a.as_os_str().is_empty())
                .find_map(|a| fs::metadata(a).ok().map(|m| (a, m)));
            if let Some((ancestor, m)) = existing
                && !m.is_dir()
            {
                return Err(not_a_directory(ancestor, &m));
            }
            fs::create_dir_all(parent).map_err(|e| {
                io_error(
                    parent,
                    e.kind(),
                    format!("cannot create the parent of the output directory: {e}"),
                )
            })
        }
        Err(e) => Err(io_error(
            parent,
            e.kind(),
            format!("unusable as the parent of the output directory: {e}"),
        )),
    }
}

/// With the lock held: rolls back a commit interrupted between its renames and removes the
/// staging and old directories of dead runs.
fn repair(parent: &Path, name: &OsStr, target: &Path) -> Result<()> {
    let mut staging = Vec::new();
    let mut old = Vec::new();
    let entries = fs::read_dir(parent).map_err(|e| io_error(parent, e.kind(), e.to_string()))?;
    for entry in entries {
        let entry = entry.map_err(|e| io_error(parent, e.kind(), e.to_string()))?;
        let entry_name = entry.file_name();
        if is_sibling(&entry_name, name, "staging-") {
            staging.push(entry.path());
        } else if is_sibling(&entry_name, name, "old-") {
            old.push(entry.path());
        }
    }
    old.sort();
    let target_missing =
        matches!(fs::symlink_metadata(target), Err(e) if e.kind() == ErrorKind::NotFound);
    if target_missing && let Some(previous) = old.first() {
        fs::rename(previous, target).map_err(|e| {
            io_error(
                previous,
                e.kind(),
                format!(
                    "cannot restore the output of an interrupted run to {}: {e}",
                    target.display()
                ),
            )
        })?;
        old.remove(0);
    }
    for leftover in staging.iter().chain(&old) {
        remove_any(leftover).map_err(|e| {
            io_error(
                leftover,
                e.kind(),
                format!("cannot remove this leftover of an earlier gpcsim run: {e}"),
            )
        })?;
    }
    Ok(())
}

fn remove_any(path: &Path) -> io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => fs::remove_dir_all(path),
        Ok(_) => fs::remove_file(path),
        Err(e) if e.kind() == ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// Reads a gpcsim manifest: `None` if there is no file, an error if it is not one.
fn read_manifest(path: &Path) -> Result<Option<ManifestRecord>> {
    let text = match fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_error(path, e.kind(), e.to_string())),
    };
    match serde_json::from_str::<ManifestRecord>(&text) {
        Ok(r) if r.format.starts_with(MANIFEST_FORMAT_PREFIX) => Ok(Some(r)),
        _ => Err(io_error(
            path,
            ErrorKind::InvalidData,
            "is not a gpcsim manifest".to_string(),
        )),
    }
}

/// `target` may be replaced only if it holds nothing but gpcsim outputs.
fn check_owned(dir: &Path, target: &Path) -> Result<()> {
    match fs::symlink_metadata(target) {
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io_error(dir, e.kind(), e.to_string())),
        Ok(_) => {}
    }
    let mut present = BTreeMap::new();
    walk(target, Path::new(""), &mut present)?;
    if present.is_empty() {
        return Ok(());
    }
    let foreign = |why: String| {
        io_error(
            dir,
            ErrorKind::DirectoryNotEmpty,
            format!(
                "{why}; gpcsim replaces its output directory as a whole, so move those files away or choose another output directory"
            ),
        )
    };
    let manifest = match read_manifest(&target.join(MANIFEST_FILE)) {
        Ok(m) => m,
        Err(_) => {
            return Err(foreign(format!(
                "holds a {MANIFEST_FILE} that gpcsim did not write"
            )));
        }
    };
    let listed: BTreeSet<PathBuf> = manifest
        .iter()
        .flat_map(|m| m.files.iter().map(|f| PathBuf::from(&f.path)))
        .collect();
    for rel in present.keys() {
        let top_level = rel.components().count() == 1;
        let file_name = rel.file_name().unwrap_or_default();
        let ours = listed.contains(rel)
            || (manifest.is_some() && rel == Path::new(MANIFEST_FILE))
            || crate::atomic::is_temp_file_name(file_name)
            || (manifest.is_none()
                && top_level
                && file_name
                    .to_str()
                    .is_some_and(|n| LEGACY_OUTPUT_NAMES.contains(&n)));
        if !ours {
            return Err(foreign(format!(
                "holds {}, which no gpcsim run wrote",
                rel.display()
            )));
        }
    }
    Ok(())
}

/// Removes the atomic temporary files of dead runs from `target` (if it exists).
fn remove_temp_files(target: &Path) -> Result<()> {
    let mut present = BTreeMap::new();
    match walk(target, Path::new(""), &mut present) {
        Ok(()) => {}
        Err(ReportError::Io { source, .. }) if source.kind() == ErrorKind::NotFound => {
            return Ok(());
        }
        Err(e) => return Err(e),
    }
    for rel in present.keys() {
        if crate::atomic::is_temp_file_name(rel.file_name().unwrap_or_default()) {
            let path = target.join(rel);
            fs::remove_file(&path).map_err(|e| {
                io_error(
                    &path,
                    e.kind(),
                    format!("cannot remove this leftover temporary file: {e}"),
                )
            })?;
        }
    }
    Ok(())
}

/// Collects every non-directory below `root/rel` with its size, keyed by the path relative
/// to `root`. Symbolic links are not followed.
fn walk(root: &Path, rel: &Path, out: &mut BTreeMap<PathBuf, u64>) -> Result<()> {
    let dir = root.join(rel);
    let entries = fs::read_dir(&dir).map_err(|e| io_error(&dir, e.kind(), e.to_string()))?;
    for entry in entries {
        let entry = entry.map_err(|e| io_error(&dir, e.kind(), e.to_string()))?;
        let rel = rel.join(entry.file_name());
        let meta = fs::symlink_metadata(entry.path())
            .map_err(|e| io_error(&entry.path(), e.kind(), e.to_string()))?;
        if meta.is_dir() {
            walk(root, &rel, out)?;
        } else {
            out.insert(rel, meta.len());
        }
    }
    Ok(())
}

/// `rel` with `/` separators, if it is UTF-8.
fn manifest_path(rel: &Path) -> Option<String> {
    let parts: Option<Vec<&str>> = rel.components().map(|c| c.as_os_str().to_str()).collect();
    Some(parts?.join("/"))
}

/// Syncs a directory's entries to disk, where the platform allows it (best effort).
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// `t` as RFC 3339 in UTC with milliseconds, e.g. `2024-05-01T12:34:56.789Z`.
fn rfc3339(t: SystemTime) -> String {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs();
    let (y, m, day) = civil_from_days((secs / 86_400) as i64);
    let rem = secs % 86_400;
    format!(
        "{y:04}-{m:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        d.subsec_millis()
    )
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn rfc3339_known_instants() {
        let at = |s: u64, ms: u64| rfc3339(UNIX_EPOCH + Duration::from_millis(s * 1000 + ms));
        assert_eq!(at(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(at(951_782_400, 5), "2000-02-29T00:00:00.005Z");
        assert_eq!(at(1_700_000_000, 999), "2023-11-14T22:13:20.999Z");
        assert_eq!(at(4_107_542_399, 0), "2100-02-28T23:59:59.000Z");
    }

    #[test]
    fn sibling_names_round_trip() {
        let name = OsStr::new("launch");
        let s = sibling(Path::new("p"), name, "staging-", Some(42));
        assert_eq!(s, Path::new("p/.launch.staging-42"));
        assert!(is_sibling(s.file_name().unwrap(), name, "staging-"));
        assert!(!is_sibling(s.file_name().unwrap(), name, "old-"));
        assert!(!is_sibling(
            OsStr::new(".launch.staging-"),
            name,
            "staging-"
        ));
        assert!(!is_sibling(
            OsStr::new(".launch.staging-4x"),
            name,
            "staging-"
        ));
        // The staging directory of a directory called `launch.staging-5` is not `launch`'s.
        assert!(!is_sibling(
            OsStr::new(".launch.staging-5.staging-7"),
            name,
            "staging-"
        ));
        assert!(!is_sibling(OsStr::new(".launch.lock"), name, "staging-"));
    }

    #[test]
    fn manifest_paths_use_slashes() {
        assert_eq!(
            manifest_path(&Path::new("a").join("b.csv")).as_deref(),
            Some("a/b.csv")
        );
    }
}
