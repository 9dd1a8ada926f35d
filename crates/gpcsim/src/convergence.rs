//! Convergence and cost: gPC of increasing degree and Monte Carlo of increasing size against a
//! high-degree gPC reference, with FLOPs per time step counted from the kernels.
//!
//! For each method and size, and each state, the root-mean-square error over all K recorded
//! times of the mean and of the standard deviation against the reference,
//!
//! ```text
//! RMSE_μ = ( (1/K) Σ_k (μ(t_k) − μ_ref(t_k))² )^(1/2)
//! ```
//!
//! (and `RMSE_σ` likewise). Monte Carlo's error of the mean is σ/√N, so the sample size that
//! matches a gPC error is, from the standard error,
//!
//! ```text
//! N_eq = σ̄²_ref / RMSE_μ²
//! ```
//!
//! with `σ̄²_ref` the reference variance averaged over time; and, per time step as the paper
//! writes it,
//!
//! ```text
//! N(t_k) = σ²_ref(t_k) / (μ(t_k) − μ_ref(t_k))²
//! ```
//!
//! summarised by its median over time. Monte Carlo's cost grows linearly in N: beyond the
//! largest measured size its FLOPs and wall time are extrapolated linearly from the measured
//! per-sample figures, and marked as such.

use crate::integrate::SolverSettings;
use crate::method::{Method as _, MethodError, StochasticGalerkin};
use crate::montecarlo::MonteCarlo;
use crate::stats::Statistics;
use crate::system::Problem;

/// Why a convergence study was refused or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConvergenceError {
    /// The reference degree is not above the largest studied degree.
    #[error("reference degree {reference} must be above the largest studied degree {max}")]
    ReferenceNotAbove {
        /// The reference degree ([`ConvergenceConfig::reference_degree`]).
        reference: usize,
        /// The largest studied degree ([`ConvergenceConfig::max_degree`]).
        max: usize,
    },
    /// [`ConvergenceConfig::max_degree`] is 0: no gPC degree to study.
    #[error("the largest studied degree must be at least 1")]
    NoDegrees,
    /// [`ConvergenceConfig::mc_samples`] is empty.
    #[error("the Monte Carlo sample list is empty")]
    EmptySamples,
    /// The Monte Carlo sample sizes are not strictly increasing, or the first is below 2.
    #[error("Monte Carlo sample sizes must be increasing and >= 2: {previous} then {next}")]
    SamplesNotIncreasing {
        /// The earlier size (the first size itself when that is below 2).
        previous: u64,
        /// The size after it (again the first size when that is below 2).
        next: u64,
    },
    /// The Monte Carlo part is estimated ([`estimate_mc_seconds`]) to take longer than
    /// [`ConvergenceConfig::limit_seconds`].
    #[error(
        "the study would take about {estimated_seconds:.0} s of Monte Carlo (limit {limit_seconds:.0} s): use fewer or smaller sample sizes"
    )]
    TooSlow {
        /// The estimate, in seconds.
        estimated_seconds: f64,
        /// The limit, in seconds.
        limit_seconds: f64,
    },
    /// A method failed, e.g. a run diverged.
    #[error(transparent)]
    Method(#[from] MethodError),
}

/// What to study.
///
/// ```
/// use gpcsim::convergence::{ConvergenceConfig, ConvergenceError};
/// let config = ConvergenceConfig::default();
/// assert!(config.validate().is_ok());
/// let bad = ConvergenceConfig {
///     reference_degree: 4,
///     ..config
/// };
/// assert!(matches!(
///     bad.validate(),
///     Err(ConvergenceError::ReferenceNotAbove { reference: 4, max: 4 })
/// ));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceConfig {
    /// The largest gPC degree studied: degrees `1..=max_degree` (at least 1).
    pub max_degree: usize,
    /// Degree of the gPC reference; above `max_degree`.
    pub reference_degree: usize,
    /// Monte Carlo sample sizes, strictly increasing, each at least 2.
    pub mc_samples: Vec<u64>,
    /// Seed of the Monte Carlo streams, the same for every size.
    pub seed: u64,
    /// Refuse studies whose Monte Carlo part is estimated above this many seconds (at
    /// 1 GFLOP/s per core).
    pub limit_seconds: f64,
    /// How every method integrates.
    pub settings: SolverSettings,
}

impl Default for ConvergenceConfig {
    fn default() -> Self {
        Self {
            max_degree: 4,
            reference_degree: 5,
            mc_samples: vec![100, 1_000, 10_000, 100_000, 1_000_000],
            seed: 1,
            limit_seconds: 3600.0,
            settings: SolverSettings::default(),
        }
    }
}

impl ConvergenceConfig {
    /// Checks the degrees and sample sizes (not the cost: [`run`] checks that against
    /// [`ConvergenceConfig::limit_seconds`]).
    ///
    /// # Errors
    ///
    /// [`ConvergenceError::NoDegrees`] if `max_degree` is 0;
    /// [`ConvergenceError::ReferenceNotAbove`] unless `reference_degree > max_degree`;
    /// [`ConvergenceError::EmptySamples`] if `mc_samples` is empty;
    /// [`ConvergenceError::SamplesNotIncreasing`] unless the sizes increase strictly from at
    /// least 2.
    pub fn validate(&self) -> Result<(), ConvergenceError> {
        if self.max_degree == 0 {
            return Err(ConvergenceError::NoDegrees);
        }
        if self.reference_degree <= self.max_degree {
            return Err(ConvergenceError::ReferenceNotAbove {
                reference: self.reference_degree,
                max: self.max_degree,
            });
        }
        let Some(&first) = self.mc_samples.first() else {
            return Err(ConvergenceError::EmptySamples);
        };
        if first < 2 {
            return Err(ConvergenceError::SamplesNotIncreasing {
                previous: first,
                next: first,
            });
        }
        for w in self.mc_samples.windows(2) {
            if w[1] <= w[0] {
                return Err(ConvergenceError::SamplesNotIncreasing {
                    previous: w[0],
                    next: w[1],
                });
            }
        }
        Ok(())
    }
}

/// Which method a row measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Stochastic Galerkin (gPC) of some degree.
    Gpc,
    /// Monte Carlo with some number of samples.
    Mc,
}

impl Method {
    /// The lowercase name used in tables, as serialised (`gpc`, `mc`).
    pub fn name(&self) -> &'static str {
        match self {
            Method::Gpc => "gpc",
            Method::Mc => "mc",
        }
    }
}

/// One method, size and state.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ConvergenceRow {
    /// The method measured.
    pub method: Method,
    /// Degree (gPC) or number of samples (MC).
    pub size: u64,
    /// The state's name.
    pub state: String,
    /// `RMSE_μ`, the RMSE of the mean against the reference over the recorded times (in the
    /// state's unit).
    pub rmse_mean: f64,
    /// `RMSE_σ`, the RMSE of the standard deviation (in the state's unit).
    pub rmse_std: f64,
    /// Floating-point operations of one time step of the whole method
    /// ([`Cost::flops_per_step`](crate::method::Cost::flops_per_step)).
    pub flops_per_step: u64,
    /// Online wall time per time step, in seconds.
    pub wall_s_per_step: f64,
    /// gPC: the Monte Carlo size of equal accuracy of the mean (standard error form);
    /// MC: its own size.
    pub equivalent_mc_samples: f64,
}

/// Headline figures for one gPC degree and one state.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Equivalence {
    /// The gPC degree p.
    pub degree: usize,
    /// Basis size M of that degree.
    pub terms: usize,
    /// The state's name.
    pub state: String,
    /// Floating-point operations of one time step of the gPC coefficient system.
    pub gpc_flops_per_step: u64,
    /// gPC online wall time per time step, in seconds.
    pub gpc_wall_s_per_step: f64,
    /// `N_eq = σ̄²_ref / RMSE_μ²` ([`equivalent_samples`]).
    pub equivalent_samples: f64,
    /// Median over time of `σ²_ref / (μ − μ_ref)²`, the paper's form
    /// ([`equivalent_samples_paper`]).
    pub equivalent_samples_paper: f64,
    /// Floating-point operations per time step of Monte Carlo with `equivalent_samples`
    /// samples: `N_eq` times the measured cost per sample and step.
    pub mc_flops_per_step: f64,
    /// Wall time per time step of Monte Carlo with `equivalent_samples` samples, in seconds:
    /// `N_eq` times the measured time per sample and step.
    pub mc_wall_s_per_step: f64,
    /// `mc_flops_per_step / gpc_flops_per_step`: how many times more operations Monte Carlo
    /// needs for the same accuracy of the mean.
    pub flops_ratio: f64,
    /// `mc_wall_s_per_step / gpc_wall_s_per_step`, the same for wall time.
    pub wall_ratio: f64,
    /// True when the equivalent size is beyond the largest measured Monte Carlo run.
    pub extrapolated: bool,
    /// True when it is even beyond [`EXTRAPOLATION_LIMIT`], the paper's largest size: the
    /// linear cost model is then an extrapolation over more than seven decades.
    pub beyond_extrapolation_limit: bool,
}

/// The largest Monte Carlo size the paper extrapolates to.
pub const EXTRAPOLATION_LIMIT: f64 = 1e13;

/// Everything the study measured.
#[derive(Debug, Clone)]
pub struct ConvergenceResult {
    /// One row per method, size and state: the gPC degrees in increasing order, then the
    /// Monte Carlo sizes.
    pub rows: Vec<ConvergenceRow>,
    /// One per gPC degree and state.
    pub equivalences: Vec<Equivalence>,
    /// Mean and standard deviation of the reference gPC.
    pub reference: Statistics,
    /// Degree of the reference.
    pub reference_degree: usize,
    /// Time steps of the problem's grid.
    pub steps: usize,
    /// Monte Carlo floating-point operations per sample and time step, measured on the largest
    /// run.
    pub mc_flops_per_sample_step: u64,
    /// Monte Carlo wall time per sample and time step, in seconds, measured on the largest run.
    pub mc_wall_s_per_sample_step: f64,
}

/// Seconds the study's Monte Carlo runs would take, estimated before running from the counted
/// FLOPs at 1 GFLOP/s per core, over the cores of the current rayon pool.
pub fn estimate_mc_seconds(problem: &Problem, config: &ConvergenceConfig) -> f64 {
    let plan = crate::simulate::BatchPlan::new(problem, config.settings);
    let per_sample = plan.flops_per_sample_step() as f64 * problem.grid.steps() as f64;
    let samples: f64 = config.mc_samples.iter().map(|&n| n as f64).sum();
    let cores = rayon::current_num_threads().max(1) as f64;
    per_sample * samples / (1e9 * cores)
}

/// Runs the study: reference, gPC degrees 1..=max, Monte Carlo at every size, all through the
/// [`Method`](crate::method::Method) interface. `progress` gets one line before each run.
///
/// # Errors
///
/// Those of [`ConvergenceConfig::validate`]; [`ConvergenceError::TooSlow`] if the Monte Carlo
/// part is estimated above [`ConvergenceConfig::limit_seconds`]; [`ConvergenceError::Method`]
/// if a run fails (e.g. diverges).
pub fn run(
    problem: &Problem,
    config: &ConvergenceConfig,
    progress: &mut dyn FnMut(&str),
) -> Result<ConvergenceResult, ConvergenceError> {
    config.validate()?;
    let estimated_seconds = estimate_mc_seconds(problem, config);
    if estimated_seconds > config.limit_seconds {
        return Err(ConvergenceError::TooSlow {
            estimated_seconds,
            limit_seconds: config.limit_seconds,
        });
    }
    let steps = problem.grid.steps();
    // The study measures the error against its own reference: no second run per degree.
    let checks = crate::method::Checks {
        estimate: false,
        ..Default::default()
    };
    let gpc_method = |degree: usize| {
        StochasticGalerkin::new(degree)
            .with_settings(config.settings)
            .with_checks(checks)
    };
    progress(&format!(
        "reference: gPC degree {}",
        config.reference_degree
    ));
    let reference = gpc_method(config.reference_degree)
        .solve(problem, &mut |_| {})?
        .statistics;
    let names: Vec<String> = problem.states.iter().map(|s| s.name.clone()).collect();
    let mut rows = Vec::new();
    let mut gpc = Vec::new();
    for degree in 1..=config.max_degree {
        progress(&format!("gPC degree {degree}"));
        let solution = gpc_method(degree).solve(problem, &mut |_| {})?;
        let terms = solution.pce.as_ref().map_or(0, |p| p.basis.len());
        let flops = solution.cost.flops_per_step;
        let wall = solution.cost.online_seconds / steps as f64;
        let stats = solution.statistics;
        for (s, name) in names.iter().enumerate() {
            let (rmse_mean, rmse_std) = stats.rmse_against(&reference, s);
            rows.push(ConvergenceRow {
                method: Method::Gpc,
                size: degree as u64,
                state: name.clone(),
                rmse_mean,
                rmse_std,
                flops_per_step: flops,
                wall_s_per_step: wall,
                equivalent_mc_samples: equivalent_samples(&reference, s, rmse_mean),
            });
        }
        gpc.push((degree, terms, flops, wall, stats));
    }
    let mut mc_flops_per_sample_step = 0;
    let mut mc_wall_s_per_sample_step = 0.0;
    for &n in &config.mc_samples {
        progress(&format!("Monte Carlo, {n} samples"));
        let solution = MonteCarlo::new(n, config.seed)
            .map_err(MethodError::from)?
            .with_settings(config.settings)
            .solve(problem, &mut |_| {})?;
        let wall = solution.cost.online_seconds / steps as f64;
        mc_flops_per_sample_step = solution.cost.flops_per_sample_step.unwrap_or(0);
        mc_wall_s_per_sample_step = wall / n as f64;
        for (s, name) in names.iter().enumerate() {
            let (rmse_mean, rmse_std) = solution.statistics.rmse_against(&reference, s);
            rows.push(ConvergenceRow {
                method: Method::Mc,
                size: n,
                state: name.clone(),
                rmse_mean,
                rmse_std,
                flops_per_step: solution.cost.flops_per_step,
                wall_s_per_step: wall,
                equivalent_mc_samples: n as f64,
            });
        }
    }
    let largest = *config.mc_samples.last().expect("validated non-empty") as f64;
    let mut equivalences = Vec::new();
    for (degree, terms, flops, wall, stats) in &gpc {
        for (s, name) in names.iter().enumerate() {
            let (rmse_mean, _) = stats.rmse_against(&reference, s);
            let n_eq = equivalent_samples(&reference, s, rmse_mean);
            let mc_flops = n_eq * mc_flops_per_sample_step as f64;
            let mc_wall = n_eq * mc_wall_s_per_sample_step;
            equivalences.push(Equivalence {
                degree: *degree,
                terms: *terms,
                state: name.clone(),
                gpc_flops_per_step: *flops,
                gpc_wall_s_per_step: *wall,
                equivalent_samples: n_eq,
                equivalent_samples_paper: equivalent_samples_paper(stats, &reference, s),
                mc_flops_per_step: mc_flops,
                mc_wall_s_per_step: mc_wall,
                flops_ratio: mc_flops / *flops as f64,
                wall_ratio: mc_wall / wall,
                extrapolated: n_eq > largest,
                beyond_extrapolation_limit: n_eq > EXTRAPOLATION_LIMIT,
            });
        }
    }
    Ok(ConvergenceResult {
        rows,
        equivalences,
        reference,
        reference_degree: config.reference_degree,
        steps,
        mc_flops_per_sample_step,
        mc_wall_s_per_sample_step,
    })
}

/// `σ̄²_ref / RMSE_μ²`, with `σ̄²_ref` the variance of state `s` in `reference` averaged over its
/// recorded times: the Monte Carlo sample size whose standard error of the mean is `rmse_mean`.
/// Infinite when the error is exactly zero.
///
/// ```
/// use gpcsim::{convergence::equivalent_samples, stats::Statistics};
/// let mut reference = Statistics::with_capacity(1, 2);
/// reference.push(0.0, &[1.0], &[1.0]);
/// reference.push(1.0, &[1.0], &[3.0]);
/// // σ̄² = (1 + 9)/2 = 5, so an RMSE of 0.01 matches N = 5/10⁻⁴ = 50 000 samples.
/// assert!((equivalent_samples(&reference, 0, 0.01) - 5e4).abs() < 1e-6);
/// assert_eq!(equivalent_samples(&reference, 0, 0.0), f64::INFINITY);
/// ```
pub fn equivalent_samples(reference: &Statistics, s: usize, rmse_mean: f64) -> f64 {
    let n = reference.len().max(1) as f64;
    let var: f64 = (0..reference.len())
        .map(|r| reference.std(r, s).powi(2))
        .sum::<f64>()
        / n;
    if rmse_mean == 0.0 {
        f64::INFINITY
    } else {
        var / (rmse_mean * rmse_mean)
    }
}

/// Median over recorded times of `σ²_ref / (μ − μ_ref)²` for state `s`, with μ from `stats` and
/// `σ_ref`, `μ_ref` from `reference` (the upper median for an even count). Times where the
/// reference variance is zero (e.g. t = 0) are skipped; times of zero error count as infinite.
/// NaN when no time is left.
pub fn equivalent_samples_paper(stats: &Statistics, reference: &Statistics, s: usize) -> f64 {
    let mut values: Vec<f64> = (0..stats.len().min(reference.len()))
        .filter_map(|r| {
            let var = reference.std(r, s).powi(2);
            let err = (stats.mean(r, s) - reference.mean(r, s)).powi(2);
            if var == 0.0 {
                None
            } else if err == 0.0 {
                Some(f64::INFINITY)
            } else {
                Some(var / err)
            }
        })
        .collect();
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_configurations_are_refused() {
        let base = ConvergenceConfig::default();
        assert!(base.validate().is_ok());
        let c = ConvergenceConfig {
            reference_degree: 4,
            ..base.clone()
        };
        assert!(matches!(
            c.validate(),
            Err(ConvergenceError::ReferenceNotAbove { .. })
        ));
        let c = ConvergenceConfig {
            mc_samples: vec![],
            ..base.clone()
        };
        assert_eq!(c.validate(), Err(ConvergenceError::EmptySamples));
        let c = ConvergenceConfig {
            mc_samples: vec![100, 100],
            ..base.clone()
        };
        assert!(matches!(
            c.validate(),
            Err(ConvergenceError::SamplesNotIncreasing { .. })
        ));
        let c = ConvergenceConfig {
            max_degree: 0,
            ..base
        };
        assert_eq!(c.validate(), Err(ConvergenceError::NoDegrees));
    }
}
