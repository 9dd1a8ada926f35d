//! A-posteriori error estimates of spectral solutions.
//!
//! **Estimator.** A gPC solution of degree `p` is compared with the same method one level
//! lower — Galerkin of degree `p − 1`; collocation of degree `p − 1` on the grid one level
//! smaller (`n − 1` points per input, or Smolyak level `ℓ − 1`) — and the change of every
//! statistic is taken as the estimate of the error of the degree-`p` statistic:
//!
//! ```text
//! ε_μ(s, t) = |μ_p(s, t) − μ_{p−1}(s, t)|       ε_σ(s, t) = |σ_p(s, t) − σ_{p−1}(s, t)|
//! ```
//!
//! When the expansion converges (spectrally, for smooth dependence on the inputs), the error of
//! degree `p` is smaller than the change from `p − 1` to `p`, so the estimate is conservative;
//! where the expansion has stopped converging (gPC's long-time failure on oscillators, a
//! non-smooth output) the change stays large and the estimate says so. The estimate is
//! reported per state as its maximum over the recorded steps and its value at the last step,
//! and judged relative to the state's scale `max_t max(|μ(t)|, σ(t))`.
//!
//! ## Reference
//! D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton 2010, §6.4 and §7.2 (the
//! error of gPC Galerkin and collocation, and its estimation by successive degrees);
//! O. Le Maître, O. Knio, *Spectral Methods for Uncertainty Quantification*, Springer 2010,
//! §4.5.

use crate::collocation::Collocation;
use crate::integrate::SolverSettings;
use crate::method::{
    Checks, ErrorEstimate, Method, MethodError, Progress, Solution, StochasticGalerkin,
};
use crate::stats::Statistics;
use crate::system::Problem;

/// The default tolerance of the relative error estimate.
pub const DEFAULT_TOLERANCE: f64 = 1e-3;

/// Per state, `max_t max(|μ(t)|, σ(t))`: the scale errors are judged against (1 where it is 0).
pub fn state_scales(stats: &Statistics) -> Vec<f64> {
    (0..stats.states)
        .map(|s| {
            let scale = (0..stats.len())
                .map(|r| stats.mean(r, s).abs().max(stats.std(r, s)))
                .fold(0.0, f64::max);
            if scale > 0.0 && scale.is_finite() {
                scale
            } else {
                1.0
            }
        })
        .collect()
}

/// The change of every statistic from `lower` to `higher` (same recorded steps) as the error
/// estimate of `higher`, judged against `tolerance` relative to each state's scale.
pub fn change_estimate(
    lower: &Statistics,
    higher: &Statistics,
    estimator: impl Into<String>,
    tolerance: f64,
) -> ErrorEstimate {
    let states = higher.states;
    let steps = higher.len().min(lower.len());
    let last = steps.saturating_sub(1);
    let mut mean_max = vec![0.0f64; states];
    let mut std_max = vec![0.0f64; states];
    for r in 0..steps {
        for s in 0..states {
            mean_max[s] = mean_max[s].max((higher.mean(r, s) - lower.mean(r, s)).abs());
            std_max[s] = std_max[s].max((higher.std(r, s) - lower.std(r, s)).abs());
        }
    }
    let mean_at_end: Vec<f64> = (0..states)
        .map(|s| (higher.mean(last, s) - lower.mean(last, s)).abs())
        .collect();
    let std_at_end: Vec<f64> = (0..states)
        .map(|s| (higher.std(last, s) - lower.std(last, s)).abs())
        .collect();
    ErrorEstimate::new(
        estimator.into(),
        mean_max,
        mean_at_end,
        std_max,
        std_at_end,
        state_scales(higher),
        tolerance,
    )
}

/// The spectral methods whose degree [`AutoDegree`] chooses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Spectral {
    /// Stochastic Galerkin of degree `p`.
    Galerkin,
    /// Collocation of degree `p` on the tensor Gauss grid of `p + 1` points per input.
    CollocationTensor,
    /// Collocation of degree `p` on the Smolyak grid of level `p`.
    CollocationSmolyak,
}

/// How [`AutoDegree`] chose its degree: every degree tried with its largest relative error
/// estimate, and why it stopped.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DegreeChoice {
    /// The degree returned.
    pub degree: usize,
    /// The tolerance it was chosen for.
    pub tolerance: f64,
    /// `(degree, largest relative error estimate over the states)` of every degree solved.
    pub tried: Vec<(usize, f64)>,
    /// Whether the returned degree meets the tolerance.
    pub met: bool,
    /// Why the search stopped, one line.
    pub reason: String,
}

/// Chooses the smallest degree whose error estimate meets the tolerance: solves degrees
/// `1, 2, …` of a [`Spectral`] method, each estimated by the change from the degree before (see
/// the module), within a cost cap — before each degree its run time is estimated from the
/// measured times of the previous degrees (their growth factor, at least the growth of the
/// basis size), and the search stops before a degree estimated above `max_seconds`, above
/// `max_degree`, or refused by a size limit. It returns the last degree solved, with its
/// [`DegreeChoice`] in the solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoDegree {
    /// Which method.
    pub spectral: Spectral,
    /// How it integrates.
    pub settings: SolverSettings,
    /// The tolerance (and `force` for the methods' own refusals).
    pub checks: Checks,
    /// The largest degree tried.
    pub max_degree: usize,
    /// The cost cap, seconds per degree, estimated before running it.
    pub max_seconds: f64,
}

impl AutoDegree {
    /// The largest degree tried unless set.
    pub const DEFAULT_MAX_DEGREE: usize = 20;
    /// The cost cap per degree unless set, seconds.
    pub const DEFAULT_MAX_SECONDS: f64 = 60.0;

    /// `spectral` with the default tolerance, degree range and cost cap.
    pub fn new(spectral: Spectral) -> Self {
        Self {
            spectral,
            settings: SolverSettings::default(),
            checks: Checks::default(),
            max_degree: Self::DEFAULT_MAX_DEGREE,
            max_seconds: Self::DEFAULT_MAX_SECONDS,
        }
    }

    fn method(&self, degree: usize) -> Box<dyn Method> {
        // The search checks stability once, before the first degree.
        let checks = Checks {
            estimate: false,
            stability: false,
            ..self.checks
        };
        match self.spectral {
            Spectral::Galerkin => Box::new(
                StochasticGalerkin::new(degree)
                    .with_settings(self.settings)
                    .with_checks(checks),
            ),
            Spectral::CollocationTensor => Box::new(
                Collocation::tensor(degree, degree + 1)
                    .with_settings(self.settings)
                    .with_checks(checks),
            ),
            Spectral::CollocationSmolyak => Box::new(
                Collocation::smolyak(degree, degree)
                    .with_settings(self.settings)
                    .with_checks(checks),
            ),
        }
    }
}

/// Whether an error means "this degree is too large to build", which ends the search.
fn is_size_limit(error: &MethodError) -> bool {
    use crate::collocation::CollocationError;
    use crate::galerkin::GalerkinError;
    matches!(
        error,
        MethodError::Galerkin(
            GalerkinError::Tensor(_)
                | GalerkinError::Basis(_)
                | GalerkinError::ProjectionRuleTooLarge { .. }
        ) | MethodError::Collocation(
            CollocationError::TooManyNodes { .. }
                | CollocationError::Basis(_)
                | CollocationError::Quadrature(_)
        )
    )
}

impl Method for AutoDegree {
    fn solve(
        &self,
        problem: &Problem,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Solution, MethodError> {
        if self.checks.stability {
            crate::stability::check(problem, &self.settings)?;
        }
        let tolerance = self.checks.tolerance;
        // Degree 0 (the mean-only expansion) is the reference of degree 1.
        let mut previous = self.method(0).solve(problem, &mut |_| {})?;
        let mut times = vec![previous.cost.total_seconds()];
        let mut tried = Vec::new();
        let terms = |p: usize| crate::basis::total_degree_size(problem.inputs.len(), p);
        let mut degree = 1;
        loop {
            let stop =
                |mut solution: Solution, tried: &[(usize, f64)], met: bool, reason: String| {
                    solution.degree_choice = Some(DegreeChoice {
                        degree: tried.last().map_or(0, |&(p, _)| p),
                        tolerance,
                        tried: tried.to_vec(),
                        met,
                        reason,
                    });
                    Ok(solution)
                };
            if degree > self.max_degree {
                return stop(
                    previous,
                    &tried,
                    false,
                    format!(
                        "the largest degree allowed, {}, does not meet the tolerance",
                        self.max_degree
                    ),
                );
            }
            // Estimated before running: the last time times the growth of the last two, at
            // least the growth of the basis.
            let last = *times.last().expect("degree 0 ran");
            let growth = match times.len() {
                1 => 1.0,
                n => times[n - 1] / times[n - 2].max(1e-9),
            };
            let basis_growth = terms(degree) as f64 / terms(degree - 1).max(1) as f64;
            let estimated = last * growth.max(basis_growth);
            if degree > 1 && estimated > self.max_seconds {
                return stop(
                    previous,
                    &tried,
                    false,
                    format!(
                        "degree {degree} is estimated at {estimated:.1} s, above the cost cap of {} s",
                        self.max_seconds
                    ),
                );
            }
            let mut solution = match self.method(degree).solve(problem, progress) {
                Ok(s) => s,
                Err(e) if degree > 1 && is_size_limit(&e) => {
                    return stop(
                        previous,
                        &tried,
                        false,
                        format!("degree {degree} is refused: {e}"),
                    );
                }
                Err(e) => return Err(e),
            };
            times.push(solution.cost.total_seconds());
            let estimate = change_estimate(
                &previous.statistics,
                &solution.statistics,
                format!("change from degree {} to {degree}", degree - 1),
                tolerance,
            );
            let worst = estimate.relative_max.iter().copied().fold(0.0, f64::max);
            let met = !estimate.exceeds_tolerance;
            solution.error_estimate = Some(estimate);
            tried.push((degree, worst));
            if met {
                return stop(
                    solution,
                    &tried,
                    true,
                    format!("degree {degree} is the smallest that meets the tolerance"),
                );
            }
            previous = solution;
            degree += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(values: &[(f64, f64)]) -> Statistics {
        let mut s = Statistics::with_capacity(1, values.len());
        for (r, &(m, d)) in values.iter().enumerate() {
            s.push(r as f64, &[m], &[d]);
        }
        s
    }

    #[test]
    fn the_change_between_degrees_is_the_estimate() {
        let low = stats(&[(1.0, 0.0), (2.0, 0.5), (3.0, 1.0)]);
        let high = stats(&[(1.0, 0.0), (2.1, 0.5), (3.0, 1.2)]);
        let e = change_estimate(&low, &high, "change", 1e-3);
        assert!((e.mean_max[0] - 0.1).abs() < 1e-12);
        assert_eq!(e.mean_at_end[0], 0.0);
        assert!((e.std_max[0] - 0.2).abs() < 1e-12);
        assert!((e.std_at_end[0] - 0.2).abs() < 1e-12);
        // Scale 3: relative 0.2 / 3 exceeds 1e-3.
        assert_eq!(e.scale[0], 3.0);
        assert!(e.exceeds_tolerance);
        let e = change_estimate(&high, &high, "change", 1e-3);
        assert!(!e.exceeds_tolerance);
    }

    use crate::distribution::{Normal, Uniform};
    use crate::integrate::Integrator;
    use crate::system::{Expression, Input, NonPolynomialTerm, System, TimeGrid};
    use crate::test_models::{poly, states, term};

    /// x'' = −ω² x, x(0) = 1, ω ~ N(2, 0.1²), RK4 with dt = 0.01 to `t_end`.
    fn oscillator(t_end: f64) -> Problem {
        Problem::new(System {
            name: "oscillator".into(),
            states: states(&["x", "v"]),
            inputs: vec![Input {
                name: "omega".into(),
                distribution: Normal::new(2.0, 0.1).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])]), poly(vec![])],
            rates: vec![
                poly(vec![term(1.0, None, &[], &[(1, 1)])]),
                poly(vec![term(-1.0, None, &[(0, 2)], &[(0, 1)])]),
            ],
            grid: TimeGrid::new(t_end, 0.01).unwrap(),
        })
        .unwrap()
    }

    #[test]
    fn the_long_horizon_oscillator_is_flagged_and_a_short_one_is_not() {
        let rk4 = SolverSettings::new(Integrator::Rk4)
            .with_record_every(10)
            .unwrap();
        let long = StochasticGalerkin::new(6)
            .with_settings(rk4)
            .solve(&oscillator(50.0), &mut |_| {})
            .unwrap();
        let e = long.error_estimate.as_ref().unwrap();
        assert!(e.exceeds_tolerance, "{e:?}");
        // The truth at t = 50: E[x] = cos(100) e^(-12.5) ≈ 0 and std ≈ 1/√2; degree 6 is far off,
        // and the estimate is of that size.
        let (mean, std) = long.at_end(0);
        let wrong = mean.abs().max((std - 0.5f64.sqrt()).abs());
        assert!(wrong > 0.05, "degree 6 happens to be right: {mean} {std}");
        assert!(
            e.relative_max[0] > 0.1 * wrong,
            "{:?} vs {wrong}",
            e.relative_max
        );
        let short = StochasticGalerkin::new(6)
            .with_settings(rk4)
            .solve(&oscillator(2.0), &mut |_| {})
            .unwrap();
        assert!(!short.error_estimate.unwrap().exceeds_tolerance);
    }

    #[test]
    fn the_degree_4_truck_is_not_flagged() {
        let s = StochasticGalerkin::new(4)
            .solve(&crate::test_models::truck(), &mut |_| {})
            .unwrap();
        let e = s.error_estimate.unwrap();
        assert!(!e.exceeds_tolerance, "{:?}", e.relative_max);
        assert!(
            e.relative_max.iter().all(|&r| r < 1e-4),
            "{:?}",
            e.relative_max
        );
    }

    /// The Ishigami function (a = 7, b = 0.1) of three U(−π, π) inputs, as one Euler step of
    /// length 1 from 0.
    fn ishigami() -> Problem {
        let u = || {
            Uniform::new(-std::f64::consts::PI, std::f64::consts::PI)
                .unwrap()
                .into()
        };
        let h = NonPolynomialTerm::new("ishigami", vec![0, 1, 2], vec![], |_, _, u, _| {
            u[0].sin() + 7.0 * u[1].sin().powi(2) + 0.1 * u[2].powi(4) * u[0].sin()
        });
        Problem::new(System {
            name: "ishigami".into(),
            states: states(&["y"]),
            inputs: (0..3)
                .map(|j| Input {
                    name: format!("u{}", j + 1),
                    distribution: u(),
                })
                .collect(),
            time_functions: vec![],
            initial: vec![poly(vec![])],
            rates: vec![Expression {
                terms: vec![],
                nonpolynomial: vec![h],
            }],
            grid: TimeGrid::new(1.0, 1.0).unwrap(),
        })
        .unwrap()
    }

    #[test]
    fn auto_degree_lands_within_its_stated_error_of_the_closed_form() {
        let pi = std::f64::consts::PI;
        let var = 0.5 * (1.0 + 0.1 * pi.powi(4) / 5.0).powi(2)
            + 49.0 / 8.0
            + 0.01 * pi.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
        let (true_mean, true_std) = (3.5, var.sqrt());
        for spectral in [Spectral::Galerkin, Spectral::CollocationTensor] {
            let s = AutoDegree::new(spectral)
                .solve(&ishigami(), &mut |_| {})
                .unwrap();
            let choice = s.degree_choice.as_ref().unwrap();
            assert!(choice.met, "{spectral:?}: {choice:?}");
            let e = s.error_estimate.as_ref().unwrap();
            let (mean, std) = s.at_end(0);
            assert!(
                (mean - true_mean).abs() <= e.mean_at_end[0].max(1e-12),
                "{spectral:?} degree {}: mean {mean} vs {true_mean}, stated {}",
                choice.degree,
                e.mean_at_end[0]
            );
            assert!(
                (std - true_std).abs() <= e.std_at_end[0].max(1e-12),
                "{spectral:?} degree {}: std {std} vs {true_std}, stated {}",
                choice.degree,
                e.std_at_end[0]
            );
            // The choice is the smallest degree meeting the tolerance.
            let (last, worst) = *choice.tried.last().unwrap();
            assert_eq!(last, choice.degree);
            assert!(worst <= choice.tolerance);
            assert!(
                choice.tried[..choice.tried.len() - 1]
                    .iter()
                    .all(|&(_, w)| w > choice.tolerance)
            );
        }
    }

    #[test]
    fn collocation_below_the_needed_rule_is_refused_unless_forced() {
        let problem = crate::test_models::decay_uniform();
        let err = Collocation::tensor(3, 3)
            .solve(&problem, &mut |_| {})
            .unwrap_err();
        assert!(err.to_string().contains("needs at least 4 points"), "{err}");
        let err = Collocation::smolyak(8, 5)
            .solve(&problem, &mut |_| {})
            .unwrap_err();
        assert!(err.to_string().contains("needs level 8"), "{err}");
        let forced = Collocation::tensor(3, 3)
            .with_checks(Checks {
                force: true,
                ..Checks::default()
            })
            .solve(&problem, &mut |_| {})
            .unwrap();
        assert!(!forced.exactness.exact);
    }

    #[test]
    fn unstable_euler_is_refused_by_every_method() {
        let stiff = Problem::new(System {
            name: "stiff".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "k".into(),
                distribution: Uniform::new(500.0, 1500.0).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
            grid: TimeGrid::new(1.0, 0.01).unwrap(),
        })
        .unwrap();
        let methods: Vec<Box<dyn Method>> = vec![
            Box::new(StochasticGalerkin::new(3)),
            Box::new(Collocation::new(3)),
            Box::new(crate::montecarlo::MonteCarlo::new(100, 1).unwrap()),
            Box::new(AutoDegree::new(Spectral::Galerkin)),
        ];
        for m in methods {
            let err = m.solve(&stiff, &mut |_| {}).unwrap_err();
            assert!(matches!(err, MethodError::Stability(_)), "{err}");
        }
    }
}
