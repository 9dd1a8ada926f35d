//! JSON output.

use std::path::Path;

use serde::Serialize;

use crate::atomic::write_atomic;
use crate::error::{ReportError, Result};

/// Serialises `value` as pretty-printed JSON (with a trailing newline) and
/// writes it to `path` atomically (see [`crate::atomic`]).
///
/// Note that JSON has no representation for non-finite floats: `serde_json`
/// writes `NaN` and infinities as `null`.
///
/// # Errors
///
/// [`ReportError::Json`] if serialisation fails, otherwise as
/// [`write_atomic`].
///
/// ```
/// let dir = std::env::temp_dir().join(format!("gpcsim-report-doc-json-{}", std::process::id()));
/// let path = dir.join("values.json");
/// gpcsim_report::json::write_json_atomic(&path, &[1.0, 0.5])?;
/// assert_eq!(std::fs::read_to_string(&path).unwrap(), "[\n  1.0,\n  0.5\n]\n");
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok::<(), gpcsim_report::ReportError>(())
/// ```
pub fn write_json_atomic<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|source| ReportError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::atomic::tests::{dir_entries, scratch_dir};
    use std::collections::BTreeMap;

    #[test]
    fn json_round_trip() {
        let dir = scratch_dir("json");
        let path = dir.join("a/b.json");
        let mut value = BTreeMap::new();
        value.insert("mean", vec![0.1, 1.0 / 3.0, 1e-300]);
        value.insert("std", vec![]);
        write_json_atomic(&path, &value).expect("write");
        let text = std::fs::read_to_string(&path).expect("read");
        assert!(text.ends_with("}\n"));
        assert!(text.contains("\n  \"mean\""), "pretty printed: {text}");
        let back: BTreeMap<String, Vec<f64>> = serde_json::from_str(&text).expect("parse");
        assert_eq!(back["mean"], value["mean"]);
        assert!(back["std"].is_empty());
        assert_eq!(dir_entries(&dir.join("a")), vec!["b.json"]);
        std::fs::remove_dir_all(&dir).ok();
    }
}
