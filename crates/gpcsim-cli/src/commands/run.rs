//! `gpcsim run`: any model file, by Galerkin, collocation or Monte Carlo.

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use gpcsim::collocation::{Collocation, Grid};
use gpcsim::galerkin::Galerkin;
use gpcsim::montecarlo::{MonteCarlo, Sampling};
use serde_json::json;
use std::path::PathBuf;

use crate::progress;
use crate::study::{self, StudyResults};

/// Any model file, by Galerkin, collocation or Monte Carlo.
///
/// Runs a TOML model file (see `gpcsim model truck-launch` for an example) and writes
/// stats.csv, sobol.csv (gPC methods), summary.json and figures into DIR.
///
/// galerkin: intrusive stochastic Galerkin over each input's own Askey family; every polynomial
/// term is projected exactly, while non-polynomial functions of uncertain quantities (exp, log,
/// sqrt, sin, cos, tanh, abs, min, max, step, division by an uncertain quantity) are projected
/// pseudo-spectrally at each evaluation, which is APPROXIMATE (aliasing).
/// collocation: non-intrusive pseudo-spectral projection on a tensor Gauss rule (or a Smolyak grid).
/// mc: Monte Carlo (or --qmc, scrambled Sobol' points) with streaming moments.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The model file.
    pub model: PathBuf,
    #[arg(long, value_enum, default_value_t = MethodName::Galerkin)]
    pub method: MethodName,
    /// Total degree of the chaos (galerkin, collocation).
    #[arg(long, default_value_t = 3)]
    pub degree: usize,
    /// Collocation: Gauss points per input (default degree + 1).
    #[arg(long)]
    pub points: Option<usize>,
    /// Collocation: use a Smolyak sparse grid of this level instead of the tensor rule.
    #[arg(long)]
    pub smolyak: Option<usize>,
    /// Monte Carlo samples.
    #[arg(long, default_value_t = 100_000)]
    pub samples: u64,
    /// Monte Carlo seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Monte Carlo with scrambled Sobol' points instead of pseudo-random ones.
    #[arg(long)]
    pub qmc: bool,
    /// Output directory (default gpcsim-out/<model name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodName {
    Galerkin,
    Collocation,
    Mc,
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let model = gpcsim_model::load(&args.model)?;
    let system = &model.system;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("gpcsim-out").join(&model.name));
    if args.method != MethodName::Mc && args.degree == 0 {
        bail!("--degree must be at least 1");
    }
    let mut summary = json!({
        "model": model.name,
        "file": args.model.display().to_string(),
        "t_end": system.grid.t_end(),
        "dt": system.grid.dt(),
        "steps": system.grid.steps(),
        "integrator": system.grid.integrator.name(),
        "states": system.state_names(),
        "inputs": system.inputs.iter().map(|i| json!({"name": i.name, "distribution": i.distribution.describe()})).collect::<Vec<_>>(),
    });
    let (stats, sobol, label) = match args.method {
        MethodName::Galerkin => {
            let g = Galerkin::new(system, args.degree)?;
            let run = g.run()?;
            summary["method"] = json!({
                "name": "galerkin",
                "degree": args.degree,
                "terms": g.terms(),
                "exact": g.is_exact(),
                "tensors": g.tensors(),
                "flops_per_step": g.flops_per_step(),
                "offline_seconds": g.offline_seconds(),
                "online_seconds": run.online_seconds,
            });
            if !g.is_exact() {
                eprintln!(
                    "note: non-polynomial terms are projected pseudo-spectrally (approximate)"
                );
            }
            (
                run.trajectory.statistics(),
                Some(run.trajectory.sobol_trajectory()),
                format!("Galerkin p={}", args.degree),
            )
        }
        MethodName::Collocation => {
            let grid = match args.smolyak {
                Some(level) => Grid::Smolyak { level },
                None => Grid::Tensor {
                    points_per_dim: args.points.unwrap_or(args.degree + 1),
                },
            };
            let c = Collocation {
                degree: args.degree,
                grid,
            };
            let result = c.run(system)?;
            summary["method"] = json!({
                "name": "collocation",
                "degree": args.degree,
                "terms": result.pce.basis.len(),
                "grid": format!("{grid:?}"),
                "nodes": result.nodes,
                "wall_seconds": result.wall_seconds,
            });
            (
                result.pce.statistics(),
                Some(result.pce.sobol_trajectory()),
                format!("collocation p={}", args.degree),
            )
        }
        MethodName::Mc => {
            let sampling = if args.qmc {
                Sampling::Qmc
            } else {
                Sampling::Random
            };
            let bar = progress::bar(args.samples, "Monte Carlo");
            let report = |done: u64, _: u64| bar.set(done);
            let mc = MonteCarlo::new(args.samples, args.seed)?
                .with_sampling(sampling)
                .run(system, Some(&report))?;
            bar.finish();
            summary["method"] = json!({
                "name": if args.qmc { "qmc" } else { "mc" },
                "samples": mc.samples,
                "seed": args.seed,
                "flops_per_step_per_sample": mc.flops_per_step,
                "flops_per_step": mc.flops_total_per_step,
                "wall_seconds": mc.wall_seconds,
            });
            let label = format!("{} N={}", if args.qmc { "QMC" } else { "MC" }, mc.samples);
            (mc.stats, None, label)
        }
    };
    let last = stats.len() - 1;
    let mut at_end = serde_json::Map::new();
    for (s, name) in system.state_names().iter().enumerate() {
        at_end.insert(
            name.to_string(),
            json!({"mean": stats.mean(last, s), "std": stats.std(last, s)}),
        );
    }
    summary["at_t_end"] = serde_json::Value::Object(at_end);
    let results = StudyResults {
        system,
        primary_label: label,
        primary: &stats,
        sobol: sobol.as_ref(),
        baseline: None,
        baseline_label: String::new(),
    };
    let written = study::write_all(&out, &results, &summary)
        .with_context(|| format!("writing outputs of {}", model.name))?;
    let rows: Vec<Vec<String>> = system
        .state_names()
        .iter()
        .enumerate()
        .map(|(s, n)| {
            vec![
                n.to_string(),
                format!("{:.6e}", stats.mean(last, s)),
                format!("{:.6e}", stats.std(last, s)),
            ]
        })
        .collect();
    crate::output::outln!("{} at t = {} s:", model.name, system.grid.t_end());
    crate::output::out!(
        "{}",
        gpcsim_report::table::format_table(&["state", "mean", "std"], &rows)
    );
    crate::output::outln!("wrote {} files to {}", written.len(), out.display());
    Ok(())
}
