//! Atomic file output.
//!
//! Every file this crate produces is first written to a hidden temporary
//! sibling (`.{name}.tmp-{pid}-{n}` in the same directory) and then renamed
//! over the final name. Because a rename within one directory is atomic on
//! POSIX filesystems, a reader never observes a half-written file under the
//! final name: it sees either the previous content or the complete new one.
//! If anything fails, the temporary file is removed.
//!
//! * [`write_atomic`] writes a byte buffer in one go.
//! * [`AtomicFile`] is a streaming [`Write`]r; call [`AtomicFile::commit`]
//!   to publish it. Dropping it without committing discards the data.
//! * [`write_via_temp_path`] hands a temporary path to a closure, for
//!   libraries that insist on writing to a path themselves.
//!
//! Parent directories of the final path are created as needed.
//!
//! These guarantees are per file. For a whole run's output, write into the staging
//! directory of a [`crate::outdir::OutputDir`], which publishes all files at once; a
//! temporary file left by a killed process is removed by the next claim of that directory.

use std::ffi::{OsStr, OsString};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{ReportError, Result};

/// Distinguishes temporary files created by different threads of one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Creates the parent directory of `path` (if it has a non-empty one) and
/// returns a fresh temporary sibling path.
///
/// The temporary name ends in `.{extension}` when one is given, so that tools
/// which infer the format from the extension still work.
fn prepare_temp_path(path: &Path, extension: Option<&OsStr>) -> Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| ReportError::NoFileName {
        path: path.to_path_buf(),
    })?;
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(dir) = parent {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    }
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut temp_name = OsString::from(".");
    temp_name.push(name);
    temp_name.push(format!(".tmp-{}-{n}", std::process::id()));
    if let Some(ext) = extension {
        temp_name.push(".");
        temp_name.push(ext);
    }
    Ok(match parent {
        Some(dir) => dir.join(temp_name),
        None => PathBuf::from(temp_name),
    })
}

/// Whether `name` is a temporary file name of this module (`.{name}.tmp-{pid}-{n}`, optionally
/// followed by `.{extension}`): such a file is never part of a finished output, and one left
/// behind belongs to a process that died while writing.
pub(crate) fn is_temp_file_name(name: &OsStr) -> bool {
    let Some(name) = name.to_str() else {
        return false;
    };
    let Some(rest) = name.strip_prefix('.') else {
        return false;
    };
    let Some(at) = rest.rfind(".tmp-") else {
        return false;
    };
    if at == 0 {
        return false;
    }
    let ids = &rest[at + ".tmp-".len()..];
    let ids = ids.split_once('.').map_or(ids, |(ids, _extension)| ids);
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    ids.split_once('-')
        .is_some_and(|(pid, n)| digits(pid) && digits(n))
}

/// Renames `temp` to `path`, removing `temp` if that fails.
fn persist(temp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(temp, path).map_err(|source| {
        let _ = std::fs::remove_file(temp);
        ReportError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// Writes `bytes` to `path` atomically (temporary sibling + rename).
///
/// Parent directories are created. On error no file appears under `path`
/// (an existing file there is left untouched) and the temporary file is
/// removed.
///
/// # Errors
///
/// [`ReportError::NoFileName`] if `path` has no file name, [`ReportError::Io`]
/// if creating, writing, syncing or renaming fails.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("gpcsim-report-doc-atomic-{}", std::process::id()));
/// let path = dir.join("nested/hello.txt");
/// gpcsim_report::atomic::write_atomic(&path, b"hello\n")?;
/// assert_eq!(std::fs::read(&path).unwrap(), b"hello\n");
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok::<(), gpcsim_report::ReportError>(())
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes).map_err(io_err(file.temp_path()))?;
    file.commit()
}

/// Runs `write` with a temporary sibling path of `path` (same directory, same
/// extension), then renames the temporary file to `path` if `write`
/// succeeded. The temporary file is removed on failure.
///
/// # Errors
///
/// The error of `write`, or [`ReportError::NoFileName`] / [`ReportError::Io`]
/// as for [`write_atomic`].
pub fn write_via_temp_path<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&Path) -> Result<()>,
{
    write_via_temp_path_with_extension(path, path.extension(), write)
}

/// Like [`write_via_temp_path`], but the temporary file gets the given
/// extension (or none) instead of the final path's.
pub(crate) fn write_via_temp_path_with_extension<F>(
    path: &Path,
    extension: Option<&OsStr>,
    write: F,
) -> Result<()>
where
    F: FnOnce(&Path) -> Result<()>,
{
    let temp = prepare_temp_path(path, extension)?;
    match write(&temp) {
        Ok(()) => persist(&temp, path),
        Err(e) => {
            let _ = std::fs::remove_file(&temp);
            Err(e)
        }
    }
}

/// A buffered file writer that only becomes visible under its final name on
/// [`commit`](AtomicFile::commit).
///
/// ```no_run
/// use std::io::Write;
/// # fn main() -> Result<(), gpcsim_report::ReportError> {
/// let mut out = gpcsim_report::atomic::AtomicFile::create("out/data.txt".as_ref())?;
/// writeln!(out, "hello").map_err(|source| gpcsim_report::ReportError::Io {
///     path: out.temp_path().to_path_buf(),
///     source,
/// })?;
/// out.commit()?;
/// # Ok(()) }
/// ```
///
/// Dropping an `AtomicFile` without committing deletes the temporary file and
/// leaves the final path untouched.
#[derive(Debug)]
pub struct AtomicFile {
    /// `None` only transiently inside `commit`.
    writer: Option<BufWriter<File>>,
    temp_path: PathBuf,
    final_path: PathBuf,
}

impl AtomicFile {
    /// Creates the temporary sibling file for `path` (creating parent
    /// directories as needed).
    ///
    /// # Errors
    ///
    /// [`ReportError::NoFileName`] if `path` has no file name,
    /// [`ReportError::Io`] if the directory or file cannot be created.
    pub fn create(path: &Path) -> Result<Self> {
        let temp_path = prepare_temp_path(path, None)?;
        let file = File::create(&temp_path).map_err(io_err(&temp_path))?;
        Ok(Self {
            writer: Some(BufWriter::with_capacity(64 * 1024, file)),
            temp_path,
            final_path: path.to_path_buf(),
        })
    }

    /// The final path this file will be published under.
    pub fn path(&self) -> &Path {
        &self.final_path
    }

    /// The temporary path currently being written.
    pub fn temp_path(&self) -> &Path {
        &self.temp_path
    }

    /// Flushes, syncs and renames the temporary file to the final path.
    ///
    /// # Errors
    ///
    /// [`ReportError::Io`] if any of these steps fails; the temporary file is
    /// then removed and the final path left as it was.
    pub fn commit(mut self) -> Result<()> {
        let Some(writer) = self.writer.take() else {
            // Unreachable in practice: `writer` is only taken here.
            return Ok(());
        };
        let file = writer
            .into_inner()
            .map_err(|e| io_err(&self.temp_path)(e.into_error()))?;
        file.sync_all().map_err(io_err(&self.temp_path))?;
        drop(file);
        let result = persist(&self.temp_path, &self.final_path);
        // Whatever happened, there is nothing left for `Drop` to clean up:
        // `persist` removes the temporary file on failure.
        self.temp_path = PathBuf::new();
        result
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.writer.as_mut() {
            Some(w) => w.write(buf),
            None => Err(io::Error::other("AtomicFile already committed")),
        }
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        match self.writer.as_mut() {
            Some(w) => w.write_all(buf),
            None => Err(io::Error::other("AtomicFile already committed")),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match self.writer.as_mut() {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Close the handle before unlinking (required on Windows).
        drop(self.writer.take());
        if !self.temp_path.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.temp_path);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A fresh, empty scratch directory unique to this test.
    pub(crate) fn scratch_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("gpcsim-report-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        dir
    }

    pub(crate) fn dir_entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .expect("read dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn write_atomic_exact_content_and_no_temp_left() {
        let dir = scratch_dir("atomic-write");
        let path = dir.join("nested/deeper/out.bin");
        let bytes: Vec<u8> = (0..=255u8).cycle().take(100_000).collect();
        write_atomic(&path, &bytes).expect("write");
        assert_eq!(std::fs::read(&path).expect("read"), bytes);
        assert_eq!(dir_entries(&dir.join("nested/deeper")), vec!["out.bin"]);

        // Overwrite with shorter content: no stale tail may remain.
        write_atomic(&path, b"short").expect("rewrite");
        assert_eq!(std::fs::read(&path).expect("read"), b"short");
        assert_eq!(dir_entries(&dir.join("nested/deeper")), vec!["out.bin"]);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn atomic_file_dropped_without_commit_leaves_nothing() {
        let dir = scratch_dir("atomic-drop");
        let path = dir.join("never.txt");
        {
            let mut f = AtomicFile::create(&path).expect("create");
            f.write_all(b"partial").expect("write");
            f.flush().expect("flush");
            assert!(f.temp_path().exists());
            assert!(!path.exists());
        }
        assert!(!path.exists());
        assert!(dir_entries(&dir).is_empty(), "{:?}", dir_entries(&dir));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn atomic_file_drop_keeps_previous_content() {
        let dir = scratch_dir("atomic-keep");
        let path = dir.join("keep.txt");
        write_atomic(&path, b"old").expect("write");
        {
            let mut f = AtomicFile::create(&path).expect("create");
            f.write_all(b"new but abandoned").expect("write");
        }
        assert_eq!(std::fs::read(&path).expect("read"), b"old");
        assert_eq!(dir_entries(&dir), vec!["keep.txt"]);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn atomic_file_commit_publishes() {
        let dir = scratch_dir("atomic-commit");
        let path = dir.join("done.txt");
        let mut f = AtomicFile::create(&path).expect("create");
        for i in 0..1000 {
            writeln!(f, "line {i}").expect("write");
        }
        assert!(!path.exists(), "must not be visible before commit");
        f.commit().expect("commit");
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(text.lines().count(), 1000);
        assert_eq!(text.lines().last(), Some("line 999"));
        assert_eq!(dir_entries(&dir), vec!["done.txt"]);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn write_via_temp_path_keeps_extension_and_cleans_up_on_error() {
        let dir = scratch_dir("atomic-via");
        let path = dir.join("img.png");
        write_via_temp_path(&path, |tmp| {
            assert_eq!(tmp.extension().and_then(|e| e.to_str()), Some("png"));
            assert_eq!(tmp.parent(), Some(dir.as_path()));
            std::fs::write(tmp, b"ok").map_err(io_err(tmp))
        })
        .expect("write");
        assert_eq!(std::fs::read(&path).expect("read"), b"ok");

        let failing = dir.join("fail.png");
        let err = write_via_temp_path(&failing, |tmp| {
            std::fs::write(tmp, b"half").map_err(io_err(tmp))?;
            Err(ReportError::FontUnavailable)
        })
        .expect_err("must fail");
        assert!(matches!(err, ReportError::FontUnavailable));
        assert!(!failing.exists());
        assert_eq!(dir_entries(&dir), vec!["img.png"]);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn temp_file_names_are_recognised() {
        for (path, ext) in [
            ("d/stats.csv", None),
            ("d/fig.v2.png", Some("png")),
            ("x", None),
        ] {
            let temp = prepare_temp_path(Path::new(path), ext.map(OsStr::new)).expect("temp");
            assert!(
                is_temp_file_name(temp.file_name().expect("name")),
                "{temp:?}"
            );
        }
        for name in [
            "stats.csv",
            ".stats.csv",
            ".stats.csv.tmp-",
            ".stats.csv.tmp-12",
            ".stats.csv.tmp-12-",
            ".stats.csv.tmp-a-1",
            "stats.csv.tmp-1-2",
            "..tmp-1-2",
        ] {
            assert!(!is_temp_file_name(OsStr::new(name)), "{name}");
        }
    }

    #[test]
    fn path_without_file_name_is_an_error() {
        let err = write_atomic(Path::new("/"), b"x").expect_err("must fail");
        assert!(matches!(err, ReportError::NoFileName { .. }), "{err}");
    }
}
