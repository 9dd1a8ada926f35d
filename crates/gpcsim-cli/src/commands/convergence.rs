//! `gpcsim convergence`: gPC against Monte Carlo at equal accuracy (the paper's Fig. 4).

use anyhow::{Context, bail};
use clap::Args;
use gpcsim::convergence::{ConvergenceConfig, ConvergenceResult, Method};
use gpcsim::launch::TruckParams;
use gpcsim::system::{Integrator, System};
use gpcsim_report::csv::{CsvOut, Field};
use gpcsim_report::{Color, Figure, Panel, Scale, Series};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Convergence and cost: gPC degrees and Monte Carlo sizes against a high-degree reference.
///
/// RMSE over all time steps of the mean and std of every state against a gPC reference of
/// degree R, for gPC of degrees 1..P and Monte Carlo of each size in the list; FLOPs per time
/// step counted from the kernels, measured wall time per step, and the Monte Carlo size of
/// equal accuracy N = σ²/RMSE² for each degree (extrapolated linearly beyond the largest
/// measured N, and marked so). Writes convergence.csv, convergence.json and log-log figures.
#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// Largest gPC degree studied.
    #[arg(long, default_value_t = 4)]
    pub max_degree: usize,
    /// Degree of the reference solution (must be above --max-degree).
    #[arg(long, default_value_t = 5)]
    pub reference_degree: usize,
    /// Monte Carlo sample sizes, comma-separated, increasing.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "100,1000,10000,100000,1000000"
    )]
    pub mc_samples: Vec<u64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A model file to study instead of the truck launch.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output directory (default gpcsim-out/convergence for the launch, gpcsim-out/<name>-convergence).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: ConvergenceArgs) -> anyhow::Result<()> {
    let (system, default_out): (System, PathBuf) = match &args.model {
        Some(path) => {
            let m = gpcsim_model::load(path)?;
            let out = PathBuf::from("gpcsim-out").join(format!("{}-convergence", m.name));
            (m.system, out)
        }
        None => (
            TruckParams::default().system(Integrator::Euler)?,
            PathBuf::from("gpcsim-out/convergence"),
        ),
    };
    let out = args.out.clone().unwrap_or(default_out);
    let config = ConvergenceConfig {
        max_degree: args.max_degree,
        reference_degree: args.reference_degree,
        mc_samples: args.mc_samples.clone(),
        seed: args.seed,
        ..ConvergenceConfig::default()
    };
    config.validate()?;
    if args.reference_degree > 10 {
        bail!(
            "--reference-degree {} is too high for a sensible run time (at most 10)",
            args.reference_degree
        );
    }
    let say = |s: &str| eprintln!("convergence: {s}");
    let result = gpcsim::convergence::run(&system, &config, Some(&say))?;
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut written = vec![write_csv(&out.join("convergence.csv"), &result)?];
    let summary = json!({
        "model": system.name,
        "steps": result.steps,
        "reference_degree": result.reference_degree,
        "mc_flops_per_sample_step": result.mc_flops_per_sample_step,
        "mc_wall_s_per_sample_step": result.mc_wall_s_per_sample_step,
        "threads": rayon::current_num_threads(),
        "rows": result.rows,
        "equivalences": result.equivalences,
    });
    gpcsim_report::json::write_json_atomic(&out.join("convergence.json"), &summary)?;
    written.push(out.join("convergence.json"));
    written.extend(figure(&system, &result, Axis::Flops).save(&out.join("rmse_vs_flops"))?);
    written.extend(figure(&system, &result, Axis::Wall).save(&out.join("rmse_vs_wall"))?);

    let mut rows = Vec::new();
    for e in &result.equivalences {
        rows.push(vec![
            e.degree.to_string(),
            e.terms.to_string(),
            e.state.clone(),
            e.gpc_flops_per_step.to_string(),
            format!("{:.3e}", e.equivalent_samples),
            format!("{:.3e}", e.equivalent_samples_paper),
            format!("{:.3e}", e.mc_flops_per_step),
            format!("{:.3e}", e.flops_ratio),
            format!(
                "{:.3e}{}",
                e.wall_ratio,
                if e.extrapolated {
                    " (extrapolated)"
                } else {
                    ""
                }
            ),
        ]);
    }
    crate::output::out!(
        "{}",
        gpcsim_report::table::format_table(
            &[
                "degree",
                "M",
                "state",
                "gPC FLOPs/step",
                "equivalent MC N",
                "N (paper form)",
                "MC FLOPs/step at N",
                "FLOPs ratio",
                "wall ratio"
            ],
            &rows
        )
    );
    crate::output::outln!("wrote {} files to {}", written.len(), out.display());
    Ok(())
}

fn write_csv(path: &Path, result: &ConvergenceResult) -> anyhow::Result<PathBuf> {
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
    Ok(csv.finish()?)
}

#[derive(Clone, Copy)]
enum Axis {
    Flops,
    Wall,
}

/// RMSE of the mean against cost, log-log: gPC degrees as points, Monte Carlo as a line, and
/// the 1/√N slope through the largest Monte Carlo run.
fn figure(system: &System, result: &ConvergenceResult, axis: Axis) -> Figure {
    let n = system.states.len();
    let (x_label, title) = match axis {
        Axis::Flops => (
            "FLOPs per time step",
            "RMSE of the mean against FLOPs per time step",
        ),
        Axis::Wall => (
            "wall time per time step [s]",
            "RMSE of the mean against wall time per time step",
        ),
    };
    let mut fig = Figure::new(
        format!("{}: {title}", system.name),
        if n > 1 { 1200 } else { 700 },
        (450 * n.div_ceil(2)) as u32,
    )
    .with_columns(if n > 1 { 2 } else { 1 });
    for state in &system.states {
        let cost = |r: &gpcsim::convergence::ConvergenceRow| match axis {
            Axis::Flops => r.flops_per_step as f64,
            Axis::Wall => r.wall_s_per_step,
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
