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

pub mod convergence;

use crate::csv::{CsvOut, format_f64, format_opt_f64};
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
pub fn write_stats_csv(
    path: &Path,
    system: &System,
    stats: &Statistics,
) -> Result<PathBuf> {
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
pub fn write_sobol_csv(
    path: &Path,
    system: &System,
    sobol: &SobolTrajectory,
) -> Result<PathBuf> {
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

/// Mean ± 2σ of each state over time, the baseline's band overlaid (the paper's Fig. 2).
pub fn stats_figure(results: &StudyResults) -> Figure {
    let system = results.system;
    let n = system.states.len();
    let mut fig = Figure::new(
        format!("{}: mean ± 2σ", system.name),
        if n > 1 { 1200 } else { 700 },
        (450 * n.div_ceil(2)) as u32,
    )
    .with_columns(if n > 1 { 2 } else { 1 });
    let blue = Color::palette(0);
    let orange = Color::palette(1);
    for s in 0..n {
        let mut panel = Panel::new(
            system.states[s].name.clone(),
            "time [s]",
            state_label(system, s),
        );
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
        fig = fig.with_panel(panel);
    }
    fig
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
        // The baseline is drawn as dashed edges on top, so that both bands stay visible.
        panel
            .with_series(Series::dashed(
                format!("{label} mean"),
                t.clone(),
                mean,
                color,
            ))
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

/// Percentage discrepancy of the means over time (the paper's Fig. 3), log scale.
pub fn discrepancy_figure(results: &StudyResults, baseline: &Statistics) -> Figure {
    let system = results.system;
    let n = system.states.len();
    let mut fig = Figure::new(
        format!("{}: |μ_gPC − μ_MC| / |μ_MC| · 100", system.name),
        if n > 1 { 1200 } else { 700 },
        (400 * n.div_ceil(2)) as u32,
    )
    .with_columns(if n > 1 { 2 } else { 1 });
    for s in 0..n {
        let (mut t, mut d) = (Vec::new(), Vec::new());
        for r in 0..results.primary.len().min(baseline.len()) {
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
        let mut panel = Panel::new(
            system.states[s].name.clone(),
            "time [s]",
            "discrepancy of the mean [%]",
        )
        .with_scales(Scale::Linear, scale);
        if d.is_empty() {
            // Means identical everywhere: draw the zero line.
            t = results.primary.times.clone();
            d = vec![0.0; t.len()];
        }
        panel = panel.with_series(Series::line("", t, d, Color::palette(0)));
        panel.legend = false;
        fig = fig.with_panel(panel);
    }
    fig
}

/// Total-effect Sobol' indices of each state over time (the paper's Fig. 5).
pub fn sobol_figure(system: &System, sobol: &SobolTrajectory) -> Figure {
    let n = system.states.len();
    let mut fig = Figure::new(
        format!("{}: total-effect Sobol' indices", system.name),
        if n > 1 { 1200 } else { 700 },
        (400 * n.div_ceil(2)) as u32,
    )
    .with_columns(if n > 1 { 2 } else { 1 });
    for s in 0..n {
        let mut panel = Panel::new(
            system.states[s].name.clone(),
            "time [s]",
            "total Sobol' index [-]",
        );
        for (j, input) in system.inputs.iter().enumerate() {
            let y: Vec<f64> = (0..sobol.times.len())
                .map(|r| sobol.total(r, s, j))
                .collect();
            panel = panel.with_series(Series::line(
                input.name.clone(),
                sobol.times.clone(),
                y,
                Color::palette(j),
            ));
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
