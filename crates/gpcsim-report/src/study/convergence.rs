//! The convergence study's outputs: `convergence.csv`, `convergence.json` and the log-log
//! figures of the RMSE of the mean against FLOPs and wall time per step.

use crate::csv::{CsvOut, Field};
use crate::{Color, Figure, Panel, ReportError, Result, Scale, Series};
use gpcsim::convergence::{ConvergenceResult, Method};
use gpcsim::system::System;
use std::path::{Path, PathBuf};

/// Writes the study's table, summary and figures into the staging directory of `out`
/// ([`OutputDir::path`](crate::outdir::OutputDir::path)); returns the written files relative
/// to the output directory, to pass to
/// [`OutputDir::commit`](crate::outdir::OutputDir::commit).
///
/// # Errors
///
/// The first error of the CSV, JSON or figure writers.
pub fn write_all(
    out: &crate::outdir::OutputDir,
    system: &System,
    result: &ConvergenceResult,
    summary: &serde_json::Value,
) -> Result<Vec<PathBuf>> {
    let dir = out.path();
    // The staging directory exists; this only matters if something removed it meanwhile.
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = vec![write_csv(&dir.join("convergence.csv"), result)?];
    crate::json::write_json_atomic(&dir.join("convergence.json"), summary)?;
    written.push(dir.join("convergence.json"));
    written.extend(figure(system, result, CostAxis::Flops).save(&dir.join("rmse_vs_flops"))?);
    written.extend(figure(system, result, CostAxis::Wall).save(&dir.join("rmse_vs_wall"))?);
    out.relative_all(written)
}

/// `convergence.csv`: `method,size,state,rmse_mean,rmse_std,flops_per_step,wall_s_per_step,equivalent_mc_samples`.
pub fn write_csv(path: &Path, result: &ConvergenceResult) -> Result<PathBuf> {
    let mut csv = CsvOut::create(
        path,
        &[
            "method",
            "size",
            "state",
            "rmse_mean",
            "rmse_std",
            "flops_per_step",
            "wall_s_per_step",
            "equivalent_mc_samples",
        ],
    )?;
    for r in &result.rows {
        csv.row(&[
            Field::from(r.method.name()),
            Field::UInt(r.size),
            Field::from(r.state.as_str()),
            Field::Num(r.rmse_mean),
            Field::Num(r.rmse_std),
            Field::UInt(r.flops_per_step),
            Field::Num(r.wall_s_per_step),
            Field::Num(r.equivalent_mc_samples),
        ])?;
    }
    csv.finish()
}

/// The cost axis of a convergence figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CostAxis {
    /// FLOPs per time step.
    Flops,
    /// Wall time per time step.
    Wall,
}

/// RMSE of the mean against cost, log-log: gPC degrees as points, Monte Carlo as a line, and
/// the 1/√N slope through the largest Monte Carlo run.
pub fn figure(system: &System, result: &ConvergenceResult, axis: CostAxis) -> Figure {
    let n = system.states.len();
    let (x_label, title) = match axis {
        CostAxis::Flops => (
            "FLOPs per time step",
            "RMSE of the mean against FLOPs per time step",
        ),
        CostAxis::Wall => (
            "wall time per time step [s]",
            "RMSE of the mean against wall time per time step",
        ),
    };
    let mut fig = super::state_grid(format!("{}: {title}", system.name), n, 450);
    for state in &system.states {
        let cost = |r: &gpcsim::convergence::ConvergenceRow| match axis {
            CostAxis::Flops => r.flops_per_step as f64,
            CostAxis::Wall => r.wall_s_per_step,
        };
        let unit = if state.unit.is_empty() {
            String::new()
        } else {
            format!(" [{}]", state.unit)
        };
        let mut panel = Panel::new(
            state.name.clone(),
            x_label,
            format!("RMSE of the mean{unit}"),
        )
        .with_scales(Scale::Log, Scale::Log);
        let mc: Vec<_> = result
            .rows
            .iter()
            .filter(|r| r.method == Method::Mc && r.state == state.name)
            .collect();
        let (mx, my): (Vec<f64>, Vec<f64>) = mc.iter().map(|r| (cost(r), r.rmse_mean)).unzip();
        if let (Some(&x_last), Some(&y_last)) = (mx.last(), my.last()) {
            // y = y_last * sqrt(x_last / x): the 1/sqrt(N) slope (cost is linear in N).
            let xs: Vec<f64> = mx.clone();
            let ys: Vec<f64> = xs.iter().map(|x| y_last * (x_last / x).sqrt()).collect();
            panel = panel.with_series(Series::dashed("1/√N", xs, ys, Color::GREY));
        }
        panel = panel.with_series(Series::line(
            "Monte Carlo",
            mx.clone(),
            my.clone(),
            Color::palette(1),
        ));
        panel = panel.with_series(Series::points("", mx, my, Color::palette(1)));
        for (i, r) in result
            .rows
            .iter()
            .filter(|r| r.method == Method::Gpc && r.state == state.name)
            .enumerate()
        {
            panel = panel.with_series(Series::Points {
                label: format!("gPC p={}", r.size),
                x: vec![cost(r)],
                y: vec![r.rmse_mean],
                color: Color::palette(2 + i),
                size: 6,
            });
        }
        fig = fig.with_panel(panel);
    }
    fig
}
