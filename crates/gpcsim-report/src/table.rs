//! Plain-text tables for terminal output.

/// Formats `header` and `rows` as an aligned plain-text table.
///
/// * Columns are separated by two spaces; a dashed rule follows the header.
/// * A column whose non-empty cells all parse as numbers (`f64`, which also
///   accepts `NaN` and `inf`) is right-aligned, header included; other
///   columns are left-aligned.
/// * Widths count Unicode scalar values, so `σ` or `±` count as one column.
/// * Short rows are padded with empty cells; cells beyond the header get an
///   empty header.
/// * Lines carry no trailing whitespace; the result ends with a newline.
///
/// ```
/// let text = gpcsim_report::table::format_table(
///     &["param", "mean"],
///     &[vec!["k".into(), "1.5".into()], vec!["theta".into(), "-0.25".into()]],
/// );
/// assert_eq!(text, "param   mean\n-----  -----\nk        1.5\ntheta  -0.25\n");
/// ```
pub fn format_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let columns = rows
        .iter()
        .map(Vec::len)
        .chain(std::iter::once(header.len()))
        .max()
        .unwrap_or(0);
    if columns == 0 {
        return String::new();
    }
    fn cell(row: &[String], c: usize) -> &str {
        row.get(c).map(String::as_str).unwrap_or("")
    }
    let head = |c: usize| header.get(c).copied().unwrap_or("");
    let width_of = |s: &str| s.chars().count();

    let mut widths = vec![0usize; columns];
    let mut numeric = vec![true; columns];
    let mut any_value = vec![false; columns];
    for (c, w) in widths.iter_mut().enumerate() {
        *w = width_of(head(c));
    }
    for row in rows {
        for c in 0..columns {
            let text = cell(row, c);
            widths[c] = widths[c].max(width_of(text));
            let trimmed = text.trim();
            if !trimmed.is_empty() {
                any_value[c] = true;
                numeric[c] &= trimmed.parse::<f64>().is_ok();
            }
        }
    }
    let right_align: Vec<bool> = (0..columns).map(|c| numeric[c] && any_value[c]).collect();

    let mut out = String::new();
    let mut push_line = |cells: &mut dyn Iterator<Item = &str>| {
        let start = out.len();
        for (c, text) in cells.enumerate() {
            if c > 0 {
                out.push_str("  ");
            }
            let pad = widths[c].saturating_sub(width_of(text));
            if right_align[c] {
                out.extend(std::iter::repeat_n(' ', pad));
                out.push_str(text);
            } else {
                out.push_str(text);
                out.extend(std::iter::repeat_n(' ', pad));
            }
        }
        let trimmed_len = out[start..].trim_end().len();
        out.truncate(start + trimmed_len);
        out.push('\n');
    };
    push_line(&mut (0..columns).map(head));
    let rules: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
    push_line(&mut rules.iter().map(String::as_str));
    for row in rows {
        push_line(&mut (0..columns).map(|c| cell(row, c)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn aligns_numbers_right_and_text_left() {
        let text = format_table(
            &["name", "value", "σ"],
            &[
                s(&["alpha", "1", "0.5"]),
                s(&["b", "-12.25", "NaN"]),
                s(&["gamma long", "3e-7", ""]),
            ],
        );
        let expected = "\
name         value    σ
----------  ------  ---
alpha            1  0.5
b           -12.25  NaN
gamma long    3e-7
";
        assert_eq!(text, expected);
    }

    #[test]
    fn ragged_rows_do_not_panic() {
        let text = format_table(&["a"], &[s(&[]), s(&["x", "2"])]);
        assert_eq!(text, "a\n-  -\n\nx  2\n");
        assert_eq!(format_table(&[], &[]), "");
    }
}
