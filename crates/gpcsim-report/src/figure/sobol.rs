//! Sobol' bar charts of a surrogate: per output, the first-order and total index of every
//! input side by side.
//!
//! ```text
//! S_i  = Var(E[y | x_i]) / Var(y)          first order: x_i alone
//! ST_i = E[Var(y | x_~i)] / Var(y)         total: x_i with all its interactions
//! ```
//!
//! For a PCE both are sums of squared coefficients (Sudret 2008): S_i over the terms in x_i
//! only, ST_i over the terms that involve x_i. ST_i − S_i is the share of interactions.
//! One panel per output, two columns, pages of [`DEFAULT_PANELS_PER_PAGE`] panels; each
//! panel's caption carries the output's trust note (e.g. its LOO error), so a reader sees how
//! far the bars can be trusted.
//!
//! ## Reference
//! B. Sudret, *Global sensitivity analysis using polynomial chaos expansions*, Reliab. Eng.
//! Syst. Saf. 93 (2008) 964–979.

use super::{Color, DEFAULT_PANELS_PER_PAGE, Figure, Panel, Series};

/// Height of a row of Sobol' panels, as the study figures'.
const ROW_HEIGHT: u32 = 400;

/// The indices of one output.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolBars {
    /// The output's name (the panel's title).
    pub output: String,
    /// First-order index of each input.
    pub first: Vec<f64>,
    /// Total index of each input.
    pub total: Vec<f64>,
    /// How far to trust them (e.g. `LOO error 2.1e-4`), shown under the title; may be empty.
    pub trust: String,
}

/// The bar chart of `outputs` over the inputs `inputs`; `title` heads every page.
///
/// A panel whose indices are all undefined (an output of zero variance gives NaN) gets a note
/// saying so instead of bars. Validation is [`Figure::validate`]'s: an index vector whose
/// length is not the number of inputs is a [`crate::ReportError::LengthMismatch`].
///
/// ```
/// use gpcsim_report::figure::sobol::{sobol_figure, SobolBars};
/// let bars = SobolBars { output: "y".into(), first: vec![0.3, 0.4, 0.0],
///                        total: vec![0.56, 0.44, 0.24], trust: "LOO error 1e-4".into() };
/// let names = ["x1", "x2", "x3"].map(String::from);
/// let figure = sobol_figure("ishigami: Sobol' indices", &names, &[bars]);
/// figure.validate()?;
/// assert_eq!(figure.panels[0].x_categories, names);
/// assert_eq!(figure.panels[0].series.len(), 2);
/// # Ok::<(), gpcsim_report::ReportError>(())
/// ```
pub fn sobol_figure(title: &str, inputs: &[String], outputs: &[SobolBars]) -> Figure {
    let n = outputs.len();
    let columns = if n > 1 { 2 } else { 1 };
    let rows = n.clamp(1, DEFAULT_PANELS_PER_PAGE).div_ceil(columns);
    let width = if n > 1 { 1200 } else { 700 };
    let mut figure = Figure::new(title, width, ROW_HEIGHT * rows as u32)
        .with_columns(columns)
        .with_panels_per_page(DEFAULT_PANELS_PER_PAGE);
    let x: Vec<f64> = (0..inputs.len()).map(|i| i as f64).collect();
    for bars in outputs {
        let caption = if bars.trust.is_empty() {
            bars.output.clone()
        } else {
            format!("{} ({})", bars.output, bars.trust)
        };
        let mut panel = Panel::new(caption, "input", "Sobol' index [-]")
            .with_categories(inputs.iter().cloned())
            .with_series(Series::bars(
                "first order S",
                x.clone(),
                bars.first.clone(),
                Vec::new(),
                Color::palette(0),
            ))
            .with_series(Series::bars(
                "total ST",
                x.clone(),
                bars.total.clone(),
                Vec::new(),
                Color::palette(1),
            ));
        if bars.first.iter().chain(&bars.total).all(|v| !v.is_finite()) {
            panel = panel.with_note("undefined: the output has no variance");
        }
        figure = figure.with_panel(panel);
    }
    figure
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (1..=n).map(|i| format!("x{i}")).collect()
    }

    #[test]
    fn one_panel_per_output_with_both_indices() {
        let outputs: Vec<SobolBars> = (0..3)
            .map(|o| SobolBars {
                output: format!("y{o}"),
                first: vec![0.2, 0.3],
                total: vec![0.6, 0.7],
                trust: String::new(),
            })
            .collect();
        let figure = sobol_figure("t", &names(2), &outputs);
        assert_eq!(figure.panels.len(), 3);
        figure.validate().unwrap();
        let svg = figure.render_svg().unwrap();
        assert!(svg.contains("x2") && svg.contains("total ST"));
    }

    #[test]
    fn undefined_indices_get_a_note_and_wrong_lengths_are_refused() {
        let flat = SobolBars {
            output: "c".into(),
            first: vec![f64::NAN; 2],
            total: vec![f64::NAN; 2],
            trust: "LOO error 0".into(),
        };
        let figure = sobol_figure("t", &names(2), &[flat]);
        assert!(figure.panels[0].note.contains("no variance"));
        figure.validate().unwrap();
        let short = SobolBars {
            output: "y".into(),
            first: vec![0.5],
            total: vec![0.5, 0.5],
            trust: String::new(),
        };
        assert!(sobol_figure("t", &names(2), &[short]).validate().is_err());
    }
}
