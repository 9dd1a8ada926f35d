//! The outputs of each study, in one home: which tables (and their columns), which figures and
//! which summary a launch study, a model run and a convergence study write. The command-line
//! tool only parses arguments, runs the methods and calls these.
//!
//! | file | columns or content |
//! |---|---|
//! | `stats.csv` | `t,<state>_mean,<state>_std,...` at every recorded step |
//! | `sobol.csv` | `t,state,input,first,total` (spectral methods) |
//! | `mc_stats.csv` | as `stats.csv`, of the Monte Carlo baseline |
//! | `discrepancy.csv` | `t,<state>,...`: percentage discrepancy of the means against the baseline |
//! | `summary.json` | the run's summary (the serialised solutions and the problem) |
//! | `stats.svg/png`, `sobol_total.*`, `discrepancy.*` | the figures |

pub mod bands;
pub mod convergence;

use crate::csv::{CsvOut, format_f64, format_opt_f64};
use crate::figure::{DEFAULT_PANELS_PER_PAGE, LineStyle};
use crate::{Color, Figure, Panel, ReportError, Result, Scale, Series};
use gpcsim::stats::{SobolTrajectory, Statistics};
use gpcsim::system::System;
use std::path::{Path, PathBuf};

/// What a study computed.
pub struct StudyResults<'a> {
    /// The system studied (names, units).
    pub system: &'a System,
    /// Legend text of the primary method, e.g. `gPC, degree 4`.
    pub primary_label: String,
    /// The primary method's statistics.
    pub primary: &'a Statistics,
    /// Its Sobol' indices, for spectral methods.
    pub sobol: Option<&'a SobolTrajectory>,
    /// A Monte Carlo baseline to compare with.
    pub baseline: Option<&'a Statistics>,
    /// Legend text of the baseline.
    pub baseline_label: String,
}

fn state_label(system: &System, s: usize) -> String {
    let st = &system.states[s];
    if st.unit.is_empty() {
        st.name.clone()
    } else {
        format!("{} [{}]", st.name, st.unit)
    }
}

/// `t,<state>_mean,<state>_std,...`
pub fn write_stats_csv(path: &Path, system: &System, stats: &Statistics) -> Result<PathBuf> {
    let mut header = vec!["t".to_string()];
    for s in &system.states {
        header.push(format!("{}_mean", s.name));
        header.push(format!("{}_std", s.name));
    }
    let mut out = CsvOut::create(path, &header)?;
    let mut row = Vec::with_capacity(header.len());
    for r in 0..stats.len() {
        row.clear();
        row.push(format_f64(stats.times[r]));
        for s in 0..stats.states {
            row.push(format_f64(stats.mean(r, s)));
            row.push(format_f64(stats.std(r, s)));
        }
        out.row(&row)?;
    }
    out.finish()
}

/// `t,state,input,first,total`
pub fn write_sobol_csv(path: &Path, system: &System, sobol: &SobolTrajectory) -> Result<PathBuf> {
    let mut out = CsvOut::create(path, &["t", "state", "input", "first", "total"])?;
    for r in 0..sobol.times.len() {
        let t = format_f64(sobol.times[r]);
        for (s, state) in system.states.iter().enumerate() {
            for (j, input) in system.inputs.iter().enumerate() {
                out.row(&[
                    t.clone(),
                    state.name.clone(),
                    input.name.clone(),
                    format_f64(sobol.first(r, s, j)),
                    format_f64(sobol.total(r, s, j)),
                ])?;
            }
        }
    }
    out.finish()
}

/// `t,<state>,...`: percentage discrepancy of the means, empty where the baseline mean is 0.
pub fn write_discrepancy_csv(
    path: &Path,
    system: &System,
    primary: &Statistics,
    baseline: &Statistics,
) -> Result<PathBuf> {
    let mut header = vec!["t".to_string()];
    header.extend(system.states.iter().map(|s| s.name.clone()));
    let mut out = CsvOut::create(path, &header)?;
    for r in 0..primary.len().min(baseline.len()) {
        let mut row = vec![format_f64(primary.times[r])];
        for s in 0..primary.states {
            row.push(format_opt_f64(
                primary.mean_discrepancy_percent(baseline, r, s),
            ));
        }
        out.row(&row)?;
    }
    out.finish()
}

/// How the study figures show statistics.
///
/// A static model (e.g. `models/ishigami.toml`: one Euler step of length 1)
/// records only t = 0 and the end; drawn over time, its statistics would be a
/// meaningless ramp between the two. [`Presentation::Auto`] draws bar charts of
/// the final statistics for such trajectories, and curves otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Presentation {
    /// Bars when the trajectory has at most two recorded times (t = 0 and
    /// the end), curves over time otherwise.
    #[default]
    Auto,
    /// Curves over time.
    Trajectories,
    /// Bar charts of the statistics at the last recorded time.
    Bars,
}

impl Presentation {
    /// Whether a trajectory of `times` recorded times is drawn as bars.
    ///
    /// ```
    /// use gpcsim_report::study::Presentation;
    /// assert!(Presentation::Auto.bars(2));
    /// assert!(!Presentation::Auto.bars(2401));
    /// assert!(Presentation::Bars.bars(2401));
    /// assert!(!Presentation::Trajectories.bars(2));
    /// ```
    pub fn bars(self, times: usize) -> bool {
        match self {
            Presentation::Auto => times <= 2,
            Presentation::Trajectories => false,
            Presentation::Bars => true,
        }
    }
}

/// Height of a row of panels in the statistics and convergence figures.
const STATS_ROW: usize = 450;
/// Height of a row of panels in the discrepancy and Sobol' figures.
const INDEX_ROW: usize = 400;

/// An empty figure for `panels` panels (one per state): two columns (one for
/// a single panel), pages of [`DEFAULT_PANELS_PER_PAGE`] panels, `row_height`
/// pixels per row of a full page.
pub(crate) fn state_grid(title: String, panels: usize, row_height: usize) -> Figure {
    let columns = if panels > 1 { 2 } else { 1 };
    let full_rows = panels.clamp(1, DEFAULT_PANELS_PER_PAGE).div_ceil(columns);
    Figure::new(
        title,
        if panels > 1 { 1200 } else { 700 },
        (row_height * full_rows) as u32,
    )
    .with_columns(columns)
    .with_panels_per_page(DEFAULT_PANELS_PER_PAGE)
}

/// Checks, before anything is computed, that the figures of a study of
/// `system` can be laid out: the statistics figure, the discrepancy figure
/// when there is a baseline and the Sobol' figure when there are indices.
/// Looks at no data (see [`Figure::validate_layout`]); with pagination any
/// number of states fits, so what this catches is a system without states.
///
/// # Errors
///
/// As [`Figure::validate_layout`], e.g. [`ReportError::NoPanels`] for a
/// system without states.
pub fn validate_figures(system: &System, baseline: bool, sobol: bool) -> Result<()> {
    let n = system.states.len();
    let grid = |title: &str, row: usize| {
        let mut figure = state_grid(format!("{}: {title}", system.name), n, row);
        figure.panels = system
            .states
            .iter()
            .map(|s| Panel::new(s.name.clone(), "", ""))
            .collect();
        figure
    };
    grid("mean ± 2σ", STATS_ROW).validate_layout()?;
    if baseline {
        grid("discrepancy", INDEX_ROW).validate_layout()?;
    }
    if sobol {
        grid("Sobol' indices", INDEX_ROW).validate_layout()?;
    }
    Ok(())
}

/// The label of the last recorded time, for bar charts: `t = 2.4 s`.
fn final_time_label(times: &[f64]) -> String {
    match times.last() {
        Some(t) => format!("t = {} s", format_f64(*t)),
        None => "end".to_owned(),
    }
}

/// Mean ± 2σ of each state over time, the baseline's band overlaid (the
/// paper's Fig. 2); bars for a static model. As [`stats_figure_with`] with
/// [`Presentation::Auto`].
pub fn stats_figure(results: &StudyResults) -> Figure {
    stats_figure_with(results, Presentation::Auto)
}

/// Mean ± 2σ of each state, one panel per state (pages of
/// [`DEFAULT_PANELS_PER_PAGE`]).
///
/// Over time: the primary method as a band and a solid mean; the baseline
/// as a bold dash-dotted mean and dashed ±2σ edges, so that all four legend
/// entries differ. As bars: the final mean with a ±2σ error bar, the
/// baseline's beside it.
pub fn stats_figure_with(results: &StudyResults, presentation: Presentation) -> Figure {
    let system = results.system;
    let n = system.states.len();
    let bars = presentation.bars(results.primary.len());
    let title = if bars {
        format!(
            "{}: mean ± 2σ at {}",
            system.name,
            final_time_label(&results.primary.times)
        )
    } else {
        format!("{}: mean ± 2σ", system.name)
    };
    let mut fig = state_grid(title, n, STATS_ROW);
    let blue = Color::palette(0);
    let orange = Color::palette(1);
    for s in 0..n {
        let mut panel = Panel::new(
            system.states[s].name.clone(),
            if bars { "" } else { "time [s]" },
            state_label(system, s),
        );
        if bars {
            panel = panel.with_categories([final_time_label(&results.primary.times)]);
            panel = add_final_bar(panel, results.primary, s, &results.primary_label, blue);
            if let Some(b) = results.baseline {
                panel = add_final_bar(panel, b, s, &results.baseline_label, orange);
            }
            if results.primary.is_empty() {
                panel = panel.with_note("no statistics recorded");
            }
        } else {
            panel = add_band(
                panel,
                results.primary,
                s,
                &results.primary_label,
                blue,
                false,
            );
            if let Some(b) = results.baseline {
                panel = add_band(panel, b, s, &results.baseline_label, orange, true);
            }
            if results.primary.is_empty() {
                panel = panel.with_note("no statistics recorded");
            }
        }
        fig = fig.with_panel(panel);
    }
    fig
}

/// A bar of the final mean of state `s` with a ±2σ error bar.
fn add_final_bar(panel: Panel, stats: &Statistics, s: usize, label: &str, color: Color) -> Panel {
    let (mean, two_sigma) = match stats.len() {
        0 => (f64::NAN, f64::NAN),
        len => (stats.mean(len - 1, s), 2.0 * stats.std(len - 1, s)),
    };
    panel.with_series(Series::bars(
        format!("{label}: mean ± 2σ"),
        vec![0.0],
        vec![mean],
        vec![two_sigma],
        color,
    ))
}

fn add_band(
    panel: Panel,
    stats: &Statistics,
    s: usize,
    label: &str,
    color: Color,
    baseline: bool,
) -> Panel {
    let t = stats.times.clone();
    let mean = stats.mean_series(s);
    let std = stats.std_series(s);
    let lower: Vec<f64> = mean.iter().zip(&std).map(|(m, d)| m - 2.0 * d).collect();
    let upper: Vec<f64> = mean.iter().zip(&std).map(|(m, d)| m + 2.0 * d).collect();
    if baseline {
        // The baseline is drawn as lines on top, so that both bands stay
        // visible: a bold dash-dotted mean and dashed edges, told apart in
        // the legend by their swatches.
        panel
            .with_series(
                Series::styled(
                    format!("{label} mean"),
                    t.clone(),
                    mean,
                    color,
                    LineStyle::DashDot,
                )
                .bold(),
            )
            .with_series(Series::dashed(
                format!("{label} ± 2σ"),
                t.clone(),
                lower,
                color,
            ))
            .with_series(Series::dashed("", t, upper, color))
    } else {
        panel
            .with_series(Series::band(
                format!("{label} ± 2σ"),
                t.clone(),
                lower,
                upper,
                color,
            ))
            .with_series(Series::line(format!("{label} mean"), t, mean, color))
    }
}

/// Percentage discrepancy of the means over time (the paper's Fig. 3), log
/// scale; bars for a static model. As [`discrepancy_figure_with`] with
/// [`Presentation::Auto`].
pub fn discrepancy_figure(results: &StudyResults, baseline: &Statistics) -> Figure {
    discrepancy_figure_with(results, baseline, Presentation::Auto)
}

/// Percentage discrepancy of the means against `baseline`, one panel per
/// state: over time on a log scale, or as a bar at the last recorded time.
/// Where the baseline mean is 0 the discrepancy is undefined: a gap (a note
/// when that is everywhere).
pub fn discrepancy_figure_with(
    results: &StudyResults,
    baseline: &Statistics,
    presentation: Presentation,
) -> Figure {
    let system = results.system;
    let n = system.states.len();
    let len = results.primary.len().min(baseline.len());
    let bars = presentation.bars(len);
    let mut fig = state_grid(
        format!("{}: |μ_gPC − μ_MC| / |μ_MC| · 100", system.name),
        n,
        INDEX_ROW,
    );
    for s in 0..n {
        let mut panel = Panel::new(
            system.states[s].name.clone(),
            if bars { "" } else { "time [s]" },
            "discrepancy of the mean [%]",
        );
        panel.legend = false;
        if bars {
            let value = len
                .checked_sub(1)
                .and_then(|r| results.primary.mean_discrepancy_percent(baseline, r, s))
                .unwrap_or(f64::NAN);
            panel = panel
                .with_categories([final_time_label(&results.primary.times[..len])])
                .with_series(Series::bars(
                    "",
                    vec![0.0],
                    vec![value],
                    Vec::new(),
                    Color::palette(0),
                ));
            if !value.is_finite() {
                panel = panel.with_note("undefined: the baseline mean is 0");
            }
            fig = fig.with_panel(panel);
            continue;
        }
        let (mut t, mut d) = (Vec::new(), Vec::new());
        for r in 0..len {
            if let Some(v) = results.primary.mean_discrepancy_percent(baseline, r, s)
                && v > 0.0
            {
                t.push(results.primary.times[r]);
                d.push(v);
            }
        }
        let scale = if d.is_empty() {
            Scale::Linear
        } else {
            Scale::Log
        };
        panel = panel.with_scales(Scale::Linear, scale);
        if d.is_empty() {
            // Means identical everywhere: draw the zero line.
            t = results.primary.times.clone();
            d = vec![0.0; t.len()];
            if t.is_empty() {
                panel = panel.with_note("no statistics recorded");
            }
        }
        panel = panel.with_series(Series::line("", t, d, Color::palette(0)));
        fig = fig.with_panel(panel);
    }
    fig
}

/// Total-effect Sobol' indices of each state over time (the paper's Fig. 5);
/// grouped bars for a static model. As [`sobol_figure_with`] without
/// statistics and with [`Presentation::Auto`]: the indices are taken as
/// undefined where all of a state's indices are 0, which happens exactly
/// where its variance is 0 (for a positive variance Σⱼ Sᵀⱼ ≥ 1).
pub fn sobol_figure(system: &System, sobol: &SobolTrajectory) -> Figure {
    sobol_figure_with(system, sobol, None, Presentation::Auto)
}

/// Sobol' indices of each state, one panel per state (pages of
/// [`DEFAULT_PANELS_PER_PAGE`]).
///
/// Sobol' indices are undefined where a state's variance is 0 (e.g. at
/// t = 0), where `gpcsim` reports them as 0. They are drawn as gaps there
/// (NaN), not as zeros: where `stats` (the statistics of the same method and
/// times) is given, at the times its standard deviation of the state is 0 or
/// not finite; otherwise where all of the state's indices are 0. A state
/// whose indices are undefined everywhere gets a panel with a note.
///
/// Over time: the total-effect index of each input. As bars: first-order and
/// total indices of each input at the last recorded time, grouped by input.
pub fn sobol_figure_with(
    system: &System,
    sobol: &SobolTrajectory,
    stats: Option<&Statistics>,
    presentation: Presentation,
) -> Figure {
    let n = system.states.len();
    let times = sobol.times.len();
    let inputs = sobol.inputs.min(system.inputs.len());
    let stats = stats.filter(|st| st.len() == times && st.states == sobol.states);
    let undefined = |r: usize, s: usize| match stats {
        Some(st) => !(st.std(r, s) > 0.0 && st.std(r, s).is_finite()),
        None => (0..sobol.inputs).all(|j| {
            let (f, t) = (sobol.first(r, s, j), sobol.total(r, s, j));
            (f == 0.0 || !f.is_finite()) && (t == 0.0 || !t.is_finite())
        }),
    };
    let index = |value: f64, r: usize, s: usize| {
        if undefined(r, s) { f64::NAN } else { value }
    };
    let bars = presentation.bars(times);
    let title = if bars {
        format!(
            "{}: Sobol' indices at {}",
            system.name,
            final_time_label(&sobol.times)
        )
    } else {
        format!("{}: total-effect Sobol' indices", system.name)
    };
    let mut fig = state_grid(title, n, INDEX_ROW);
    for s in 0..n {
        let mut panel;
        if bars {
            panel = Panel::new(system.states[s].name.clone(), "input", "Sobol' index [-]")
                .with_categories(system.inputs[..inputs].iter().map(|i| i.name.clone()));
            let last = times.checked_sub(1);
            let at = |f: &dyn Fn(usize, usize, usize) -> f64| -> Vec<f64> {
                (0..inputs)
                    .map(|j| last.map_or(f64::NAN, |r| index(f(r, s, j), r, s)))
                    .collect()
            };
            let x: Vec<f64> = (0..inputs).map(|j| j as f64).collect();
            let first = at(&|r, s, j| sobol.first(r, s, j));
            let total = at(&|r, s, j| sobol.total(r, s, j));
            let defined = first.iter().chain(&total).any(|v| v.is_finite());
            panel = panel
                .with_series(Series::bars(
                    "first-order Sⱼ",
                    x.clone(),
                    first,
                    Vec::new(),
                    Color::palette(0),
                ))
                .with_series(Series::bars(
                    "total Sᵀⱼ",
                    x,
                    total,
                    Vec::new(),
                    Color::palette(1),
                ));
            if inputs == 0 {
                panel = panel.with_note("no uncertain inputs");
            } else if !defined {
                panel = panel.with_note("undefined: the variance is 0");
                panel.legend = false;
            }
        } else {
            panel = Panel::new(
                system.states[s].name.clone(),
                "time [s]",
                "total Sobol' index [-]",
            );
            let mut defined = false;
            for (j, input) in system.inputs[..inputs].iter().enumerate() {
                let y: Vec<f64> = (0..times)
                    .map(|r| index(sobol.total(r, s, j), r, s))
                    .collect();
                defined |= y.iter().any(|v| v.is_finite());
                panel = panel.with_series(Series::line(
                    input.name.clone(),
                    sobol.times.clone(),
                    y,
                    Color::palette(j),
                ));
            }
            if inputs == 0 {
                panel = panel.with_note("no uncertain inputs");
            } else if !defined {
                panel = panel.with_note("undefined: the variance is 0 at every time");
                panel.legend = false;
            }
        }
        fig = fig.with_panel(panel);
    }
    fig
}

/// Writes every table and figure of a study into the staging directory of `out`
/// ([`OutputDir::path`](crate::outdir::OutputDir::path)); returns the written files relative
/// to the output directory (`stats.csv`, `sobol.csv`, ...), to pass to
/// [`OutputDir::commit`](crate::outdir::OutputDir::commit). Only what this run computed is
/// written: `sobol.csv` only with Sobol' indices, `mc_stats.csv` and `discrepancy.*` only with a
/// baseline; committing removes any such file of an earlier run.
///
/// # Errors
///
/// The first error of the CSV, JSON or figure writers.
pub fn write_all(
    out: &crate::outdir::OutputDir,
    results: &StudyResults,
    summary: &serde_json::Value,
) -> Result<Vec<PathBuf>> {
    let dir = out.path();
    // The staging directory exists; this only matters if something removed it meanwhile.
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let system = results.system;
    let mut written = vec![write_stats_csv(
        &dir.join("stats.csv"),
        system,
        results.primary,
    )?];
    if let Some(sobol) = results.sobol {
        written.push(write_sobol_csv(&dir.join("sobol.csv"), system, sobol)?);
    }
    if let Some(b) = results.baseline {
        written.push(write_stats_csv(&dir.join("mc_stats.csv"), system, b)?);
        written.push(write_discrepancy_csv(
            &dir.join("discrepancy.csv"),
            system,
            results.primary,
            b,
        )?);
    }
    crate::json::write_json_atomic(&dir.join("summary.json"), summary)?;
    written.push(dir.join("summary.json"));
    written.extend(stats_figure(results).save(&dir.join("stats"))?);
    if let Some(b) = results.baseline {
        written.extend(discrepancy_figure(results, b).save(&dir.join("discrepancy"))?);
    }
    if let Some(sobol) = results.sobol {
        written.extend(sobol_figure(system, sobol).save(&dir.join("sobol_total"))?);
    }
    out.relative_all(written)
}
