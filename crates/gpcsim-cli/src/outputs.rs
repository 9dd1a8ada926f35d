//! Claiming a run's output directory (see [`gpcsim_report::outdir`]): before computing, so
//! that an unusable or busy `--out` fails at once; the run's files are swapped in whole, with a
//! manifest, when it completes.

use gpcsim_report::outdir::{Manifest, OutputDir};
use std::path::Path;

/// Claims `dir` for a run whose summary is `summary.json`.
pub fn claim(dir: &Path) -> anyhow::Result<OutputDir> {
    claim_with_summary(dir, "summary.json")
}

/// Claims `dir` for a run whose summary is `summary`.
pub fn claim_with_summary(dir: &Path, summary: &str) -> anyhow::Result<OutputDir> {
    let manifest = Manifest::from_env()
        .with_version(env!("CARGO_PKG_VERSION"))
        .with_summary(summary);
    OutputDir::claim(dir, manifest)
        .map_err(|e| anyhow::anyhow!("--out {}: {}", dir.display(), inner(&e)))
}

/// The message of a report error without the repeated path of its `I/O error on PATH:` prefix.
fn inner(e: &gpcsim_report::ReportError) -> String {
    match e {
        gpcsim_report::ReportError::Io { source, .. } => source.to_string(),
        other => other.to_string(),
    }
}
