//! `gpcsim run`: any model file, by Galerkin, collocation or Monte Carlo.

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use gpcsim::collocation::{Collocation, Grid};
use gpcsim::method::{Method, StochasticGalerkin};
use gpcsim::montecarlo::{MonteCarlo, Sampling};
use gpcsim_report::study::{self, StudyResults};
use std::path::PathBuf;

use crate::{progress, summary};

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
    let problem = model.problem();
    let settings = model.settings;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("gpcsim-out").join(&model.name));
    if args.method != MethodName::Mc && args.degree == 0 {
        bail!("--degree must be at least 1");
    }
    let (method, label): (Box<dyn Method>, String) = match args.method {
        MethodName::Galerkin => (
            Box::new(StochasticGalerkin::new(args.degree).with_settings(settings)),
            format!("Galerkin p={}", args.degree),
        ),
        MethodName::Collocation => {
            let grid = match args.smolyak {
                Some(level) => Grid::Smolyak { level },
                None => Grid::Tensor {
                    points_per_dim: args.points.unwrap_or(args.degree + 1),
                },
            };
            (
                Box::new(Collocation {
                    degree: args.degree,
                    grid,
                    settings,
                }),
                format!("collocation p={}", args.degree),
            )
        }
        MethodName::Mc => {
            let sampling = if args.qmc {
                Sampling::Qmc
            } else {
                Sampling::Random
            };
            (
                Box::new(
                    MonteCarlo::new(args.samples, args.seed)?
                        .with_sampling(sampling)
                        .with_settings(settings),
                ),
                format!("{} N={}", if args.qmc { "QMC" } else { "MC" }, args.samples),
            )
        }
    };
    let bar = progress::bar(
        if args.method == MethodName::Mc {
            args.samples
        } else {
            0
        },
        "Monte Carlo",
    );
    let solution = method.solve(&problem, &mut |p| bar.set(p.done))?;
    bar.finish();
    for approximation in &solution.exactness.approximations {
        if args.method != MethodName::Mc {
            eprintln!("note: approximate: {approximation}");
        }
    }
    let stats = &solution.statistics;
    let mut summary = summary::problem(system, Some(&args.model));
    summary["solution"] = serde_json::to_value(&solution)?;
    summary["at_t_end"] = summary::at_t_end(system, stats);
    let sobol = solution.pce.as_ref().map(|p| p.sobol_trajectory());
    let results = StudyResults {
        system,
        primary_label: label,
        primary: stats,
        sobol: sobol.as_ref(),
        baseline: None,
        baseline_label: String::new(),
    };
    let written = study::write_all(&out, &results, &summary)
        .with_context(|| format!("writing outputs of {}", model.name))?;
    let last = stats.len() - 1;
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
