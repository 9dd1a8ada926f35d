//! Renders a representative 2×2 figure (4 panels × 3 series × 2,400 points)
//! and reports how long it took.
//!
//! ```text
//! cargo run --release -p gpcsim-report --example sample_figure -- /tmp/report-sample [WIDTH HEIGHT]
//! ```

use std::path::PathBuf;
use std::time::Instant;

use gpcsim_report::{Color, Figure, Panel, Scale, Series};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let stem: PathBuf = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("report-sample"));
    let mut size = std::env::args().skip(2).map(|a| a.parse::<u32>());
    let width = size.next().transpose()?.unwrap_or(1600);
    let height = size.next().transpose()?.unwrap_or(1200);
    let n = 2_400;
    let t: Vec<f64> = (0..n).map(|i| 10.0 * i as f64 / (n - 1) as f64).collect();
    let mean: Vec<f64> = t
        .iter()
        .map(|t| (-0.4 * t).exp() * (1.0 + 0.3 * (3.0 * t).cos()))
        .collect();
    let sd: Vec<f64> = t.iter().map(|t| 0.05 + 0.02 * t).collect();
    let lower: Vec<f64> = mean.iter().zip(&sd).map(|(m, s)| m - 2.0 * s).collect();
    let upper: Vec<f64> = mean.iter().zip(&sd).map(|(m, s)| m + 2.0 * s).collect();
    let mc: Vec<f64> = mean
        .iter()
        .zip(&t)
        .map(|(m, t)| m * (1.0 + 0.02 * (40.0 * t).sin()))
        .collect();

    let trajectory = Panel::new("Trajectory x(t)", "time t [s]", "x [mol/L]")
        .with_series(Series::band(
            "mean ± 2σ (gPC)",
            t.clone(),
            lower.clone(),
            upper.clone(),
            Color::palette(0),
        ))
        .with_series(Series::line(
            "mean (gPC)",
            t.clone(),
            mean.clone(),
            Color::palette(0),
        ))
        .with_series(Series::dashed(
            "mean (Monte Carlo)",
            t.clone(),
            mc.clone(),
            Color::palette(1),
        ));

    let log_panel = Panel::new("Trajectory, log scale", "time t [s]", "x [mol/L]")
        .with_scales(Scale::Linear, Scale::Log)
        .with_series(Series::band(
            "mean ± 2σ",
            t.clone(),
            lower,
            upper,
            Color::palette(2),
        ))
        .with_series(Series::line(
            "mean",
            t.clone(),
            mean.clone(),
            Color::palette(2),
        ))
        .with_series(Series::dashed(
            "Monte Carlo",
            t.clone(),
            mc,
            Color::palette(1),
        ));

    let orders: Vec<f64> = (1..=n).map(|p| p as f64 / 100.0).collect();
    let err_gpc: Vec<f64> = orders.iter().map(|p| 10f64.powf(-1.5 * p)).collect();
    let err_mc: Vec<f64> = orders.iter().map(|p| 0.3 / (p * 1000.0).sqrt()).collect();
    let convergence = Panel::new("Convergence", "polynomial order p", "relative L2 error")
        .with_scales(Scale::Log, Scale::Log)
        .with_series(Series::line(
            "gPC",
            orders.clone(),
            err_gpc,
            Color::palette(0),
        ))
        .with_series(Series::dashed(
            "MC (∝ N^-1/2)",
            orders.clone(),
            err_mc.clone(),
            Color::palette(1),
        ))
        .with_series(Series::points(
            "measured",
            orders.iter().step_by(100).copied().collect(),
            err_mc.iter().step_by(100).map(|e| e * 1.3).collect(),
            Color::palette(3),
        ));

    let sobol = Panel::new("Sobol indices", "time t [s]", "first-order index S_i [-]")
        .with_series(Series::line(
            "S_k",
            t.clone(),
            t.iter().map(|t| 0.6 - 0.04 * t).collect(),
            Color::palette(0),
        ))
        .with_series(Series::line(
            "S_θ",
            t.clone(),
            t.iter().map(|t| 0.3 + 0.03 * t).collect(),
            Color::palette(1),
        ))
        .with_series(Series::line(
            "S_x0",
            t.clone(),
            t.iter().map(|t| 0.1 + 0.01 * (t).sin()).collect(),
            Color::palette(2),
        ));

    let figure = Figure::new(
        "gpcsim report sample: decay model with uncertain rate",
        width,
        height,
    )
    .with_columns(2)
    .with_panel(trajectory)
    .with_panel(log_panel)
    .with_panel(convergence)
    .with_panel(sobol);

    let start = Instant::now();
    let written = figure.save(&stem)?;
    let elapsed = start.elapsed();
    for path in &written {
        println!("{}", path.display());
    }
    println!(
        "rendered SVG + PNG in {:.1} ms",
        elapsed.as_secs_f64() * 1e3
    );
    Ok(())
}
