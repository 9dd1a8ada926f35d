//! Quantile bands and exceedance probabilities over time, from a trajectory surrogate
//! ([`gpcsim::surrogate::Bands`]): their tables and figures.
//!
//! | file | columns or content |
//! |---|---|
//! | `quantiles.csv` | `t,state,probability,quantile,standard_error` at every recorded step |
//! | `exceedance.csv` | `t,condition,probability,standard_error,events,samples` |
//! | `quantiles.svg/png` | per state: mean ± 2σ (band) beside the outermost quantiles (dashed) |
//! | `exceedance.svg/png` | per condition: P over time with its ± 2 SE band |
//!
//! The standard errors are the sampling errors of the N surrogate samples (see
//! [`gpcsim::surrogate::quantile`]); the surrogate's own error estimate comes on top.

use super::{STATS_ROW, StudyResults, state_grid, state_label};
use crate::csv::{CsvOut, Field, format_f64};
use crate::figure::LineStyle;
use crate::{Color, Figure, Panel, Result, Series};
use gpcsim::surrogate::Bands;
use gpcsim::system::System;
use std::path::{Path, PathBuf};

/// `t,state,probability,quantile,standard_error`: every requested quantile of every state at
/// every recorded step.
pub fn write_quantiles_csv(path: &Path, bands: &Bands) -> Result<PathBuf> {
    let mut out = CsvOut::create(
        path,
        &["t", "state", "probability", "quantile", "standard_error"],
    )?;
    for (r, &t) in bands.times.iter().enumerate() {
        for (s, state) in bands.states.iter().enumerate() {
            for q in 0..bands.probabilities.len() {
                let v = bands.quantile(r, s, q);
                out.row(&[
                    Field::Num(t),
                    Field::Text(state),
                    Field::Num(v.probability),
                    Field::Num(v.value),
                    Field::Num(v.standard_error),
                ])?;
            }
        }
    }
    out.finish()
}

/// `t,condition,probability,standard_error,events,samples`: every condition at every step.
pub fn write_exceedance_csv(path: &Path, bands: &Bands) -> Result<PathBuf> {
    let mut out = CsvOut::create(
        path,
        &[
            "t",
            "condition",
            "probability",
            "standard_error",
            "events",
            "samples",
        ],
    )?;
    let names: Vec<String> = bands.conditions.iter().map(ToString::to_string).collect();
    for (r, &t) in bands.times.iter().enumerate() {
        for (c, name) in names.iter().enumerate() {
            let p = bands.exceedance(r, c);
            out.row(&[
                Field::Num(t),
                Field::Text(name),
                Field::Num(p.value),
                Field::Num(p.standard_error),
                Field::UInt(p.events as u64),
                Field::UInt(p.samples as u64),
            ])?;
        }
    }
    out.finish()
}

/// `5 %` from 0.05.
fn percent(p: f64) -> String {
    format!("{} %", format_f64(p * 100.0))
}

/// Per state: the primary method's mean ± 2σ band and mean, beside the lowest and highest
/// requested quantiles as dashed lines (and the median, when requested, dash-dotted).
pub fn quantile_figure(results: &StudyResults, bands: &Bands) -> Figure {
    let system = results.system;
    let n = system.states.len();
    let probabilities = &bands.probabilities;
    let (lo, hi) = (
        probabilities.iter().copied().fold(f64::INFINITY, f64::min),
        probabilities
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max),
    );
    let range = if probabilities.len() > 1 {
        format!("{}–{} quantiles", percent(lo), percent(hi))
    } else {
        probabilities.first().map_or("quantiles".to_string(), |&p| {
            format!("{} quantile", percent(p))
        })
    };
    let title = format!(
        "{}: mean ± 2σ and {range} (N = {} surrogate samples)",
        system.name, bands.samples
    );
    let mut fig = state_grid(title, n, STATS_ROW);
    let blue = Color::palette(0);
    let orange = Color::palette(1);
    let t = bands.times.clone();
    let index = |p: f64| probabilities.iter().position(|&x| x == p);
    for s in 0..n {
        let mut panel = Panel::new(
            system.states[s].name.clone(),
            "time [s]",
            state_label(system, s),
        );
        let stats = results.primary;
        let mean = stats.mean_series(s);
        let std = stats.std_series(s);
        let lower: Vec<f64> = mean.iter().zip(&std).map(|(m, d)| m - 2.0 * d).collect();
        let upper: Vec<f64> = mean.iter().zip(&std).map(|(m, d)| m + 2.0 * d).collect();
        panel = panel
            .with_series(Series::band(
                format!("{} ± 2σ", results.primary_label),
                stats.times.clone(),
                lower,
                upper,
                blue,
            ))
            .with_series(Series::line(
                format!("{} mean", results.primary_label),
                stats.times.clone(),
                mean,
                blue,
            ));
        let series = |q: usize| -> Vec<f64> {
            (0..t.len())
                .map(|r| bands.quantile(r, s, q).value)
                .collect()
        };
        if let Some(q) = index(lo) {
            let label = if probabilities.len() > 1 {
                range.clone()
            } else {
                format!("{} quantile", percent(lo))
            };
            panel = panel.with_series(Series::dashed(label, t.clone(), series(q), orange));
        }
        if probabilities.len() > 1
            && let Some(q) = index(hi)
        {
            panel = panel.with_series(Series::dashed("", t.clone(), series(q), orange));
        }
        if let Some(q) = index(0.5)
            && probabilities.len() > 1
        {
            panel = panel.with_series(Series::styled(
                "median",
                t.clone(),
                series(q),
                orange,
                LineStyle::DashDot,
            ));
        }
        if t.is_empty() {
            panel = panel.with_note("no statistics recorded");
        }
        fig = fig.with_panel(panel);
    }
    fig
}

/// Per condition: its probability over time with a ± 2 standard-error band.
pub fn exceedance_figure(system: &System, bands: &Bands) -> Figure {
    let n = bands.conditions.len();
    let mut fig = state_grid(
        format!(
            "{}: exceedance probability (N = {} surrogate samples)",
            system.name, bands.samples
        ),
        n,
        STATS_ROW,
    );
    let t = bands.times.clone();
    for (c, condition) in bands.conditions.iter().enumerate() {
        let p: Vec<f64> = (0..t.len()).map(|r| bands.exceedance(r, c).value).collect();
        let se: Vec<f64> = (0..t.len())
            .map(|r| bands.exceedance(r, c).standard_error)
            .collect();
        let lower = p
            .iter()
            .zip(&se)
            .map(|(p, e)| (p - 2.0 * e).max(0.0))
            .collect();
        let upper = p
            .iter()
            .zip(&se)
            .map(|(p, e)| (p + 2.0 * e).min(1.0))
            .collect();
        let panel = Panel::new(format!("P({condition})"), "time [s]", "probability [-]")
            .with_series(Series::band(
                "± 2 SE",
                t.clone(),
                lower,
                upper,
                Color::palette(0),
            ))
            .with_series(Series::line("probability", t.clone(), p, Color::palette(0)));
        fig = fig.with_panel(panel);
    }
    fig
}

/// Checks, before anything is computed, that the band figures of `system` with `conditions`
/// exceedance conditions can be laid out (see [`super::validate_figures`]).
///
/// # Errors
///
/// As [`Figure::validate_layout`].
pub fn validate_band_figures(system: &System, conditions: usize) -> Result<()> {
    let grid = |title: &str, panels: usize| {
        let mut figure = state_grid(format!("{}: {title}", system.name), panels, STATS_ROW);
        figure.panels = (0..panels)
            .map(|i| Panel::new(format!("panel {i}"), "", ""))
            .collect();
        figure
    };
    grid("quantiles", system.states.len()).validate_layout()?;
    if conditions > 0 {
        grid("exceedance", conditions).validate_layout()?;
    }
    Ok(())
}

/// Writes `quantiles.csv` and its figure when quantiles were asked for, `exceedance.csv` and
/// its figure when conditions were, into `dir`; returns the files written.
///
/// # Errors
///
/// The first error of the CSV or figure writers.
pub fn write_bands(dir: &Path, results: &StudyResults, bands: &Bands) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    if !bands.probabilities.is_empty() {
        written.push(write_quantiles_csv(&dir.join("quantiles.csv"), bands)?);
        written.extend(quantile_figure(results, bands).save(&dir.join("quantiles"))?);
    }
    if !bands.conditions.is_empty() {
        written.push(write_exceedance_csv(&dir.join("exceedance.csv"), bands)?);
        written.extend(exceedance_figure(results.system, bands).save(&dir.join("exceedance"))?);
    }
    Ok(written)
}
