//! `gpcsim`: the command-line tool. Argument parsing and I/O only; the numerics live in the
//! `gpcsim` library.

mod blackbox;
mod commands;
mod output;
mod outputs;
mod progress;
mod report;
mod summary;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Uncertainty quantification of ODE systems by generalized polynomial chaos.
#[derive(Debug, Parser)]
#[command(
    name = "gpcsim",
    version,
    about = "Uncertainty quantification of ODE systems by generalized polynomial chaos: stochastic Galerkin, collocation, Monte Carlo"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Launch(commands::launch::LaunchArgs),
    Convergence(commands::convergence::ConvergenceArgs),
    Run(commands::run::RunArgs),
    Model(commands::model::ModelArgs),
    Quad(commands::quad::QuadArgs),
    Basis(commands::basis::BasisArgs),
    Tensor(commands::tensor::TensorArgs),
    Bench(commands::bench::BenchArgs),
    Sample(commands::sample::SampleArgs),
    Uq(commands::uq::UqArgs),
    Fit(commands::fit::FitArgs),
    Eval(commands::eval::EvalArgs),
    Stats(commands::stats::StatsArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                };
            }
            eprintln!("{}", output::one_line(&e.to_string()));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Launch(args) => commands::launch::run(args),
        Command::Convergence(args) => commands::convergence::run(args),
        Command::Run(args) => commands::run::run(args),
        Command::Model(args) => commands::model::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Quad(args) => commands::quad::run(args),
        Command::Basis(args) => commands::basis::run(args),
        Command::Tensor(args) => commands::tensor::run(args),
        Command::Sample(args) => commands::sample::run(args),
        Command::Uq(args) => commands::uq::run(args),
        Command::Fit(args) => commands::fit::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Stats(args) => commands::stats::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", output::one_line(&output::chain_message(&e)));
            ExitCode::FAILURE
        }
    }
}
