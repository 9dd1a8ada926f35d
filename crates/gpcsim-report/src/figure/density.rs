//! The probability density of each output of a surrogate, estimated from surrogate samples by
//! a Gaussian kernel density estimate, with requested quantiles marked.
//!
//! ```text
//! f̂(y) = 1/(N h) Σ_i K((y − y_i)/h),   K the standard normal density, h the bandwidth
//! ```
//!
//! Each quantile q_p is drawn as a vertical dashed line from 0 to the density's maximum,
//! labelled `q(p) = value ± SE` with its sampling standard error, so the figure says how far
//! its marks can be trusted. One panel per output, two columns, pages of
//! [`DEFAULT_PANELS_PER_PAGE`] panels.
//!
//! ## Reference
//! B. W. Silverman, *Density Estimation for Statistics and Data Analysis*, Chapman & Hall
//! 1986, ch. 3.

use super::{Color, DEFAULT_PANELS_PER_PAGE, Figure, LineStyle, Panel, Series};

/// Height of a row of density panels.
const ROW_HEIGHT: u32 = 450;

/// The density of one output and its quantiles.
#[derive(Debug, Clone, PartialEq)]
pub struct DensityPanel {
    /// The output's name (the panel's title and x label).
    pub output: String,
    /// Grid points of the estimate.
    pub x: Vec<f64>,
    /// The estimated density at each grid point.
    pub pdf: Vec<f64>,
    /// The kernel bandwidth, shown in the legend.
    pub bandwidth: f64,
    /// Quantiles to mark: (probability, value, standard error).
    pub quantiles: Vec<(f64, f64, f64)>,
}

/// Shortest text that shows `v` to 4 significant digits.
fn short(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.3e}")
    }
}

/// The density figure of `outputs`; `title` heads every page.
///
/// ```
/// use gpcsim_report::figure::density::{density_figure, DensityPanel};
/// let x: Vec<f64> = (0..101).map(|i| -4.0 + 0.08 * i as f64).collect();
/// let pdf = x.iter().map(|v| (-v * v / 2.0).exp() / (2.0 * std::f64::consts::PI).sqrt()).collect();
/// let panel = DensityPanel { output: "y".into(), x, pdf, bandwidth: 0.1,
///                            quantiles: vec![(0.5, 0.0, 0.004)] };
/// let figure = density_figure("PDF", &[panel]);
/// figure.validate()?;
/// assert_eq!(figure.panels[0].series.len(), 2); // the density and one quantile
/// # Ok::<(), gpcsim_report::ReportError>(())
/// ```
pub fn density_figure(title: &str, outputs: &[DensityPanel]) -> Figure {
    let n = outputs.len();
    let columns = if n > 1 { 2 } else { 1 };
    let rows = n.clamp(1, DEFAULT_PANELS_PER_PAGE).div_ceil(columns);
    let width = if n > 1 { 1200 } else { 700 };
    let mut figure = Figure::new(title, width, ROW_HEIGHT * rows as u32)
        .with_columns(columns)
        .with_panels_per_page(DEFAULT_PANELS_PER_PAGE);
    for out in outputs {
        let top = out
            .pdf
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let mut panel = Panel::new(out.output.clone(), out.output.clone(), "density").with_series(
            Series::line(
                format!("KDE (bandwidth {})", short(out.bandwidth)),
                out.x.clone(),
                out.pdf.clone(),
                Color::palette(0),
            ),
        );
        for (i, &(p, q, se)) in out.quantiles.iter().enumerate() {
            panel = panel.with_series(Series::styled(
                format!("q({}) = {} ± {}", short(p), short(q), short(se)),
                vec![q, q],
                vec![0.0, top],
                Color::palette(1 + i % 7),
                LineStyle::Dashed,
            ));
        }
        if top == 0.0 {
            panel = panel.with_note("no density: the output is constant");
        }
        figure = figure.with_panel(panel);
    }
    figure
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_vertical_lines_up_to_the_peak() {
        let x = vec![0.0, 1.0, 2.0];
        let panel = DensityPanel {
            output: "y".into(),
            x: x.clone(),
            pdf: vec![0.1, 0.5, 0.1],
            bandwidth: 0.3,
            quantiles: vec![(0.01, 0.2, 0.01), (0.99, 1.8, 0.02)],
        };
        let figure = density_figure("t", &[panel.clone(), panel]);
        assert_eq!(figure.panels.len(), 2);
        match &figure.panels[0].series[2] {
            Series::Line { x, y, label, .. } => {
                assert_eq!(
                    (x.as_slice(), y.as_slice()),
                    (&[1.8, 1.8][..], &[0.0, 0.5][..])
                );
                assert_eq!(label, "q(0.99) = 1.8 ± 0.02");
            }
            other => panic!("{other:?}"),
        }
        figure.validate().unwrap();
        assert!(figure.render_svg().unwrap().contains("q(0.01)"));
    }

    #[test]
    fn numbers_are_short() {
        assert_eq!(short(0.5), "0.5");
        assert_eq!(short(2.71234), "2.7123");
        assert_eq!(short(1.5e-7), "1.500e-7");
        assert_eq!(short(0.0), "0");
    }
}
