//! The CSV a black box reads and writes (see the [module documentation](super#the-protocol)).

use super::BatchError;
use std::fmt::Write as _;

/// The CSV a black box reads: the header of input names, then the given rows of `points`
/// (row-major, `names.len()` values a row), each value in shortest round-trip form.
///
/// ```text
/// x1,x2
/// 0.5,-0.25
/// ```
pub fn input_csv(names: &[String], points: &[f64], rows: &[usize]) -> String {
    let d = names.len();
    let mut text = String::with_capacity(32 * (rows.len() + 1) * d.max(1));
    text.push_str(&names.join(","));
    text.push('\n');
    for &r in rows {
        for (j, v) in points[r * d..(r + 1) * d].iter().enumerate() {
            if j > 0 {
                text.push(',');
            }
            let _ = write!(text, "{v:?}");
        }
        text.push('\n');
    }
    text
}

/// The cells of one CSV line, trimmed, with surrounding double quotes removed.
fn cells(line: &str) -> impl Iterator<Item = &str> {
    line.split(',').map(|c| {
        let c = c.trim();
        c.strip_prefix('"')
            .and_then(|c| c.strip_suffix('"'))
            .unwrap_or(c)
    })
}

/// A black box's stdout read: the output names and the `rows × names.len()` values.
///
/// `inputs` are the input names (an output may not take one), `expected` the output names
/// of earlier batches, if any. NaN and infinite values are kept (they mark failed rows).
pub fn parse_output_csv(
    stdout: &str,
    rows: usize,
    inputs: &[String],
    expected: Option<&[String]>,
) -> Result<(Vec<String>, Vec<f64>), BatchError> {
    let mut lines = stdout
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let header_line = loop {
        match lines.next() {
            None => return Err(BatchError::NoHeader),
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((_, l)) => break l,
        }
    };
    let names: Vec<String> = cells(header_line).map(str::to_string).collect();
    let bad = |problem: String| BatchError::BadHeader {
        header: header_line.to_string(),
        problem,
    };
    for (j, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(bad(format!("column {} has no name", j + 1)));
        }
        if names[..j].contains(name) {
            return Err(bad(format!("{name:?} appears twice")));
        }
        if inputs.contains(name) {
            return Err(bad(format!("{name:?} is an input's name")));
        }
        if name.parse::<f64>().is_ok() {
            return Err(bad(format!(
                "{name:?} is a number (the first line must name the outputs)"
            )));
        }
    }
    if let Some(expected) = expected
        && expected != names.as_slice()
    {
        return Err(BatchError::HeaderChanged {
            expected: expected.to_vec(),
            found: names,
        });
    }
    let k = names.len();
    let mut values = Vec::with_capacity(rows * k);
    let mut found = 0;
    let mut blank_since: Option<usize> = None;
    for (line, text) in lines {
        if text.trim().is_empty() {
            blank_since.get_or_insert(line);
            continue;
        }
        if let Some(blank) = blank_since {
            // A blank line inside the data: a row went missing.
            return Err(BatchError::ColumnCount {
                line: blank,
                expected: k,
                found: 0,
            });
        }
        found += 1;
        let start = values.len();
        for (j, cell) in cells(text).enumerate() {
            if j < k {
                let v = cell.parse::<f64>().map_err(|_| BatchError::NonNumeric {
                    line,
                    column: names[j].clone(),
                    cell: cell.to_string(),
                })?;
                values.push(v);
            } else {
                values.push(f64::NAN);
            }
        }
        let columns = values.len() - start;
        if columns != k {
            return Err(BatchError::ColumnCount {
                line,
                expected: k,
                found: columns,
            });
        }
    }
    if found != rows {
        return Err(BatchError::RowCount {
            expected: rows,
            found,
        });
    }
    Ok((names, values))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn inputs_are_written_to_round_trip() {
        let x = [0.1, -1.0 / 3.0, 1e-300, 2.5, f64::MAX, -0.0];
        let text = input_csv(&names(&["a", "b"]), &x, &[0, 1, 2]);
        assert_eq!(
            text,
            "a,b\n0.1,-0.3333333333333333\n1e-300,2.5\n1.7976931348623157e308,-0.0\n"
        );
        let back: Vec<u64> = text
            .lines()
            .skip(1)
            .flat_map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap().to_bits()))
            .collect();
        assert_eq!(back, x.map(f64::to_bits));
        assert_eq!(
            input_csv(&names(&["a", "b"]), &x, &[2]),
            "a,b\n1.7976931348623157e308,-0.0\n"
        );
    }

    #[test]
    fn outputs_are_read_with_nan_kept() {
        let (n, v) =
            parse_output_csv("y, \"z\"\r\n1.5,2\n nan ,-inf\n\n", 2, &names(&["x"]), None).unwrap();
        assert_eq!(n, ["y", "z"]);
        assert_eq!(v[..2], [1.5, 2.0]);
        assert!(v[2].is_nan() && v[3] == f64::NEG_INFINITY);
    }

    #[test]
    fn malformed_outputs_are_named() {
        let inputs = names(&["x"]);
        let e = |text: &str, rows: usize| parse_output_csv(text, rows, &inputs, None).unwrap_err();
        assert_eq!(e("", 1), BatchError::NoHeader);
        assert_eq!(
            e("y\n1\n", 2),
            BatchError::RowCount {
                expected: 2,
                found: 1
            }
        );
        assert_eq!(
            e("y,z\n1,2\n3\n", 2),
            BatchError::ColumnCount {
                line: 3,
                expected: 2,
                found: 1
            }
        );
        assert_eq!(
            e("y,z\n1,2,3\n", 1),
            BatchError::ColumnCount {
                line: 2,
                expected: 2,
                found: 3
            }
        );
        assert_eq!(
            e("y\n1\nabc\n", 2),
            BatchError::NonNumeric {
                line: 3,
                column: "y".into(),
                cell: "abc".into()
            }
        );
        assert!(matches!(e("y,y\n1,2\n", 1), BatchError::BadHeader { .. }));
        assert!(matches!(e("x\n1\n", 1), BatchError::BadHeader { .. }));
        assert!(matches!(e("1.5\n2\n", 1), BatchError::BadHeader { .. }));
        assert!(matches!(e("y,\n1,2\n", 1), BatchError::BadHeader { .. }));
        assert!(matches!(
            e("y\n1\n\n2\n", 2),
            BatchError::ColumnCount { line: 3, .. }
        ));
        let earlier = names(&["z"]);
        assert!(matches!(
            parse_output_csv("y\n1\n", 1, &inputs, Some(&earlier)),
            Err(BatchError::HeaderChanged { .. })
        ));
    }
}
