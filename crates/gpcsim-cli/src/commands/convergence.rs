//! `gpcsim convergence`: gPC against Monte Carlo at equal accuracy (the paper's Fig. 4).

use anyhow::bail;
use clap::Args;
use gpcsim::convergence::ConvergenceConfig;
use serde_json::json;
use std::path::PathBuf;

/// Convergence and cost: gPC degrees and Monte Carlo sizes against a high-degree reference.
///
/// RMSE over all time steps of the mean and std of every state against a gPC reference of
/// degree R, for gPC of degrees 1..P and Monte Carlo of each size in the list; FLOPs per time
/// step counted from the kernels, measured wall time per step, and the Monte Carlo size of
/// equal accuracy N = σ²/RMSE² for each degree (extrapolated linearly beyond the largest
/// measured N, and marked so). Writes convergence.csv, convergence.json and log-log figures.
#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// Largest gPC degree studied, at least 1.
    #[arg(long, default_value_t = 4, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<1>)]
    pub max_degree: usize,
    /// Degree of the reference solution: above --max-degree, at most 10.
    #[arg(long, default_value_t = 5, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<2>)]
    pub reference_degree: usize,
    /// Monte Carlo sample sizes, comma-separated, increasing, each at least 2.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "100,1000,10000,100000,1000000",
        allow_negative_numbers = true,
        value_parser = crate::output::at_least::<2>
    )]
    pub mc_samples: Vec<u64>,
    /// Seed of the Monte Carlo streams.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = crate::output::at_least::<0>)]
    pub seed: u64,
    /// A model file to study instead of the truck launch.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output directory (default gpcsim-out/convergence for the launch, gpcsim-out/NAME-convergence for a model named NAME).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Largest reference degree: beyond it the reference run takes too long to be useful.
const MAX_REFERENCE_DEGREE: usize = 10;

/// Refuses option values out of range, each with its own message, before the model is read.
fn check_options(args: &ConvergenceArgs) -> anyhow::Result<()> {
    if args.reference_degree <= args.max_degree {
        bail!(
            "the reference degree must be above --max-degree {}, got --reference-degree {}",
            args.max_degree,
            args.reference_degree
        );
    }
    if args.reference_degree > MAX_REFERENCE_DEGREE {
        bail!(
            "the reference degree must be at most {MAX_REFERENCE_DEGREE} for a sensible run time, got --reference-degree {}",
            args.reference_degree
        );
    }
    if args.mc_samples.is_empty() {
        bail!("--mc-samples needs at least one sample size");
    }
    if let Some(w) = args.mc_samples.windows(2).find(|w| w[1] <= w[0]) {
        bail!(
            "--mc-samples must be increasing, got {} after {}",
            w[1],
            w[0]
        );
    }
    Ok(())
}

pub fn run(args: ConvergenceArgs) -> anyhow::Result<()> {
    check_options(&args)?;
    let (model, default_out) = match &args.model {
        Some(path) => {
            let m = gpcsim_model::load(path)?;
            let out = PathBuf::from("gpcsim-out").join(format!("{}-convergence", m.name));
            (m, out)
        }
        None => (
            gpcsim_model::parse(
                gpcsim_model::embedded("truck-launch").expect("the truck is embedded"),
                "truck-launch.toml",
            )?,
            PathBuf::from("gpcsim-out/convergence"),
        ),
    };
    let system = &model.system;
    let out = args.out.clone().unwrap_or(default_out);
    let config = ConvergenceConfig {
        max_degree: args.max_degree,
        reference_degree: args.reference_degree,
        mc_samples: args.mc_samples.clone(),
        seed: args.seed,
        settings: model.settings,
        ..ConvergenceConfig::default()
    };
    config.validate()?;
    let out_dir = crate::outputs::claim_with_summary(&out, "convergence.json")?;
    let status = crate::progress::Status::new();
    let result = gpcsim::convergence::run(&model.problem(), &config, &mut |s| {
        status.say("convergence", s)
    })?;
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
    let files = gpcsim_report::study::convergence::write_all(&out_dir, system, &result, &summary)?;
    let written = out_dir.commit(&files)?;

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
