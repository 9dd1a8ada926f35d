//! `gpcsim launch`: the truck launch study (stochastic Galerkin against a Monte Carlo baseline).

use anyhow::{Context, bail};
use clap::Args;
use gpcsim::galerkin::Galerkin;
use gpcsim::launch::TruckParams;
use gpcsim::montecarlo::MonteCarlo;
use gpcsim::system::Integrator;
use serde_json::json;
use std::path::{Path, PathBuf};

use crate::progress;
use crate::study::{self, StudyResults};

/// The truck launch study (the main job): stochastic Galerkin against a Monte Carlo baseline.
///
/// The truck launch and 1-2 upshift torque phase (shared/spec/launch-model.md), embedded: no
/// input file needed. Intrusive stochastic Galerkin over (c, d, u1, lambda_c) with Hermite chaos of
/// total degree P, against a Monte Carlo baseline on the same integrator and step. Writes
/// stats.csv, sobol.csv, mc_stats.csv, discrepancy.csv, summary.json and figures (SVG and PNG)
/// into DIR, and prints a summary table.
#[derive(Debug, Args)]
pub struct LaunchArgs {
    /// Total degree of the Hermite chaos (M = (P+4)!/(4! P!) terms).
    #[arg(long, default_value_t = 4)]
    pub degree: usize,
    /// Time step [s]; must divide t_end into whole steps.
    #[arg(long)]
    pub dt: Option<f64>,
    /// End time [s].
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Monte Carlo samples.
    #[arg(long, default_value_t = 1_000_000, conflicts_with = "no_mc")]
    pub mc: u64,
    /// Skip the Monte Carlo baseline.
    #[arg(long)]
    pub no_mc: bool,
    /// Seed of the Monte Carlo streams (same seed, same numbers, on any thread count).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// TOML file overriding any parameter of the spec by its name, and `[c]`, `[d]`, `[u1]`,
    /// `[lambda_c]` tables with `mean` and `std`.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Integrator: euler (the paper's) or rk4.
    #[arg(long, value_enum, default_value_t = IntegratorName::Euler)]
    pub integrator: IntegratorName,
    /// Output directory.
    #[arg(long, default_value = "gpcsim-out/launch")]
    pub out: PathBuf,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorName {
    Euler,
    Rk4,
}

impl From<IntegratorName> for Integrator {
    fn from(i: IntegratorName) -> Self {
        match i {
            IntegratorName::Euler => Integrator::Euler,
            IntegratorName::Rk4 => Integrator::Rk4,
        }
    }
}

/// Reads a params file: every key must be a parameter of the spec.
pub fn read_params(path: &Path) -> anyhow::Result<TruckParams> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read params file {}", path.display()))?;
    parse_params(&text).with_context(|| format!("params file {}", path.display()))
}

/// Parses params text, naming the unknown or malformed parameter.
pub fn parse_params(text: &str) -> anyhow::Result<TruckParams> {
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| anyhow::anyhow!("{}", e.message()))?;
    let defaults = serde_json::to_value(TruckParams::default())?;
    let known = defaults.as_object().expect("params serialize to an object");
    for (key, value) in &table {
        let Some(default) = known.get(key) else {
            bail!("unknown parameter {key:?}");
        };
        match (default, value) {
            (serde_json::Value::Object(fields), toml::Value::Table(t)) => {
                for (k, v) in t {
                    if !fields.contains_key(k) {
                        bail!("unknown key {key}.{k:?} (expected mean or std)");
                    }
                    if v.as_float().or(v.as_integer().map(|i| i as f64)).is_none() {
                        bail!("parameter {key}.{k} must be a number, got {v}");
                    }
                }
            }
            (serde_json::Value::Object(_), other) => {
                bail!("parameter {key} must be a table with mean and std, got {other}")
            }
            (_, v) => {
                if v.as_float().or(v.as_integer().map(|i| i as f64)).is_none() {
                    bail!("parameter {key} must be a number, got {v}");
                }
            }
        }
    }
    // Integers are numbers too: normalise before the typed read.
    let normalised: toml::Table = table.into_iter().map(|(k, v)| (k, to_float(v))).collect();
    let params: TruckParams = normalised
        .try_into()
        .map_err(|e: toml::de::Error| anyhow::anyhow!("{}", e.message()))?;
    Ok(params)
}

fn to_float(v: toml::Value) -> toml::Value {
    match v {
        toml::Value::Integer(i) => toml::Value::Float(i as f64),
        toml::Value::Table(t) => {
            toml::Value::Table(t.into_iter().map(|(k, v)| (k, to_float(v))).collect())
        }
        other => other,
    }
}

pub fn run(args: LaunchArgs) -> anyhow::Result<()> {
    let mut params = match &args.params {
        Some(path) => read_params(path)?,
        None => TruckParams::default(),
    };
    if let Some(dt) = args.dt {
        params.dt = dt;
    }
    if let Some(t_end) = args.t_end {
        params.t_end = t_end;
    }
    if args.degree == 0 {
        bail!("--degree must be at least 1");
    }
    let system = params.system(args.integrator.into())?;
    let steps = system.grid.steps();
    eprintln!(
        "truck launch: {} steps of {} s, gPC degree {}{}",
        steps,
        system.grid.dt(),
        args.degree,
        if args.no_mc {
            String::new()
        } else {
            format!(", Monte Carlo {} samples", args.mc)
        }
    );
    let galerkin = Galerkin::new(&system, args.degree)?;
    let run = galerkin.run()?;
    let stats = run.trajectory.statistics();
    let sobol = run.trajectory.sobol_trajectory();

    let mc = if args.no_mc {
        None
    } else {
        let bar = progress::bar(args.mc, "Monte Carlo");
        let report = |done: u64, _total: u64| bar.set(done);
        let result = MonteCarlo::new(args.mc, args.seed)?.run(&system, Some(&report))?;
        bar.finish();
        Some(result)
    };

    let last = stats.len() - 1;
    let names = system.state_names();
    let mut at_end = serde_json::Map::new();
    for (s, name) in names.iter().enumerate() {
        let mut entry = json!({
            "gpc": { "mean": stats.mean(last, s), "std": stats.std(last, s) },
        });
        if let Some(mc) = &mc {
            entry["mc"] = json!({
                "mean": mc.stats.mean(last, s),
                "std": mc.stats.std(last, s),
                "standard_error_of_mean": mc.stats.std(last, s) / (mc.samples as f64).sqrt(),
            });
            entry["discrepancy_percent"] =
                json!(stats.mean_discrepancy_percent(&mc.stats, last, s));
        }
        at_end.insert(name.to_string(), entry);
    }
    let gpc_seconds = galerkin.offline_seconds() + run.online_seconds;
    let mut summary = json!({
        "model": system.name,
        "t_end": system.grid.t_end(),
        "dt": system.grid.dt(),
        "steps": steps,
        "integrator": system.grid.integrator.name(),
        "inputs": system.inputs.iter().map(|i| json!({"name": i.name, "distribution": i.distribution.describe()})).collect::<Vec<_>>(),
        "gpc": {
            "method": "intrusive stochastic Galerkin",
            "degree": args.degree,
            "terms": galerkin.terms(),
            "tensors": galerkin.tensors(),
            "flops_per_step": galerkin.flops_per_step(),
            "offline_seconds": galerkin.offline_seconds(),
            "online_seconds": run.online_seconds,
        },
        "at_t_end": at_end,
    });
    if let Some(mc) = &mc {
        summary["mc"] = json!({
            "samples": mc.samples,
            "seed": args.seed,
            "flops_per_step_per_sample": mc.flops_per_step,
            "flops_per_step": mc.flops_total_per_step,
            "wall_seconds": mc.wall_seconds,
            "threads": rayon::current_num_threads(),
        });
        summary["speedup_wall"] = json!(mc.wall_seconds / gpc_seconds);
        summary["flops_ratio_per_step"] =
            json!(mc.flops_total_per_step as f64 / galerkin.flops_per_step() as f64);
    }
    let results = StudyResults {
        system: &system,
        primary_label: format!("gPC p={}", args.degree),
        primary: &stats,
        sobol: Some(&sobol),
        baseline: mc.as_ref().map(|m| &m.stats),
        baseline_label: mc
            .as_ref()
            .map_or(String::new(), |m| format!("MC N={}", m.samples)),
    };
    let written = study::write_all(&args.out, &results, &summary)?;

    // Terminal table.
    let mut rows = Vec::new();
    for (s, name) in names.iter().enumerate() {
        let mut row = vec![
            name.to_string(),
            format!("{:.6}", stats.mean(last, s)),
            format!("{:.6}", stats.std(last, s)),
        ];
        if let Some(mc) = &mc {
            row.push(format!("{:.6}", mc.stats.mean(last, s)));
            row.push(format!("{:.6}", mc.stats.std(last, s)));
            row.push(
                stats
                    .mean_discrepancy_percent(&mc.stats, last, s)
                    .map_or("-".to_string(), |d| format!("{d:.2e}")),
            );
        }
        rows.push(row);
    }
    let header: Vec<&str> = if mc.is_some() {
        vec![
            "state",
            "gPC mean",
            "gPC std",
            "MC mean",
            "MC std",
            "discrepancy %",
        ]
    } else {
        vec!["state", "gPC mean", "gPC std"]
    };
    crate::output::outln!("at t = {} s:", system.grid.t_end());
    crate::output::out!("{}", gpcsim_report::table::format_table(&header, &rows));
    crate::output::outln!(
        "gPC (M = {}): offline {:.2} ms, online {:.2} ms, {} FLOPs/step",
        galerkin.terms(),
        galerkin.offline_seconds() * 1e3,
        run.online_seconds * 1e3,
        galerkin.flops_per_step()
    );
    if let Some(mc) = &mc {
        crate::output::outln!(
            "Monte Carlo (N = {}): {:.2} s on {} threads, {} FLOPs/step; speed-up of gPC: {:.0}x",
            mc.samples,
            mc.wall_seconds,
            rayon::current_num_threads(),
            mc.flops_total_per_step,
            mc.wall_seconds / gpc_seconds
        );
    }
    crate::output::outln!("wrote {} files to {}", written.len(), args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_override_by_name() {
        let p = parse_params("I_e = 0.5\ndt = 2e-3\n[c]\nmean = 21000\nstd = 100\n").unwrap();
        assert_eq!(p.I_e, 0.5);
        assert_eq!(p.dt, 2e-3);
        assert_eq!(p.c.mean, 21000.0);
        assert_eq!(p.c.std, 100.0);
        assert_eq!(p.d, TruckParams::default().d);
    }

    #[test]
    fn unknown_and_malformed_params_are_named() {
        let e = parse_params("I_ee = 0.5").unwrap_err().to_string();
        assert!(e.contains("I_ee"), "{e}");
        let e = parse_params("m = \"heavy\"").unwrap_err().to_string();
        assert!(e.contains("parameter m"), "{e}");
        let e = parse_params("[c]\nmean = 1\nsigma = 2")
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.\"sigma\""), "{e}");
        let e = parse_params("c = 3").unwrap_err().to_string();
        assert!(e.contains("parameter c must be a table"), "{e}");
        assert!(parse_params("m = ").is_err());
    }
}
