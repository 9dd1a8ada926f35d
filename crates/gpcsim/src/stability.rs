//! Whether an explicit integrator is stable on a problem, checked before any method runs.
//!
//! An explicit Runge–Kutta step maps a linear mode `ẋ = λ x` to `x ↦ R(hλ) x` with the method's
//! stability function (from its tableau)
//!
//! ```text
//! R(z) = 1 + z Σᵢ bᵢ gᵢ,     gᵢ = 1 + z Σ_{j<i} a_ij g_j
//! ```
//!
//! (Euler `1 + z`, Heun `1 + z + z²/2`, RK4 the degree-4 Taylor polynomial of `eᶻ`).
//!
//! **Criterion.** Along the deterministic trajectories of a few probe points of the inputs (all
//! inputs at their means, and each input in turn at its 0.1 % and 99.9 % quantiles), the
//! Jacobian `J = ∂f/∂x` is evaluated at every step (every `⌈steps/2000⌉`-th step on long grids).
//! For every eigenvalue `λ` of `J` with `Re λ < 0` — a mode that the ODE damps — the step must
//! not amplify it: `|R(hλ)| ≤ 1`. A damped mode that the integrator amplifies is a numerical
//! instability, never physics, so the problem is refused with the step, the state that the mode
//! lives in (the largest component of its eigenvector), `h|λ|` against the method's bound on the
//! negative real axis, and the largest `Δt` that would pass at that point. Modes with
//! `Re λ ≥ 0` (growth, oscillation) are the model's own and are left alone.
//!
//! The derivatives of polynomial terms are exact; non-polynomial terms are differentiated by
//! central differences.
//!
//! ## Reference
//! E. Hairer, G. Wanner, *Solving Ordinary Differential Equations II*, 2nd ed., Springer 1996,
//! §IV.2 (stability function of explicit Runge–Kutta methods).

use crate::integrate::{ButcherTableau, Diverged, SolverSettings};
use crate::simulate::{SimulateError, simulate_one};
use crate::system::{Problem, System};
use nalgebra::{Complex, DMatrix};

/// Quantiles of each input at which the probes are put.
pub const PROBE_QUANTILES: [f64; 2] = [0.001, 0.999];

/// Most Jacobians evaluated per probe trajectory.
pub const MAX_CHECKS_PER_PROBE: usize = 2000;

/// `|R(hλ)|` may exceed 1 by this much before a damped mode counts as amplified: rounding of
/// `R` near the edge of the stability region, where `|R| = 1` exactly.
const AMPLIFICATION_SLACK: f64 = 1e-9;

/// The stability function `R(z)` of an explicit tableau.
///
/// ```
/// use gpcsim::integrate::{EULER, RK4};
/// use gpcsim::stability::amplification;
/// use nalgebra::Complex;
/// assert_eq!(amplification(&EULER, Complex::new(-2.0, 0.0)).re, -1.0);
/// let z = Complex::new(-1.0, 0.0);
/// assert!((amplification(&RK4, z).re - 0.375).abs() < 1e-15); // 1 - 1 + 1/2 - 1/6 + 1/24
/// ```
pub fn amplification(tableau: &ButcherTableau, z: Complex<f64>) -> Complex<f64> {
    let s = tableau.stages();
    let mut g = vec![Complex::new(0.0, 0.0); s];
    for i in 0..s {
        let mut sum = Complex::new(0.0, 0.0);
        for &(j, a) in tableau.a[i] {
            sum += g[j] * a;
        }
        g[i] = Complex::new(1.0, 0.0) + z * sum;
    }
    let mut b = Complex::new(0.0, 0.0);
    for (gi, &n) in g.iter().zip(tableau.b_numerators) {
        b += gi * n;
    }
    Complex::new(1.0, 0.0) + z * b / tableau.b_denominator
}

/// The largest `x` with `|R(−x)| ≤ 1` on `[0, x]`: the stability interval on the negative real
/// axis (Euler and Heun 2, RK4 ≈ 2.785), by bisection.
pub fn real_stability_bound(tableau: &ButcherTableau) -> f64 {
    let stable = |x: f64| amplification(tableau, Complex::new(-x, 0.0)).norm() <= 1.0;
    // Walk out in small steps to the first unstable point, then bisect.
    let mut lo = 0.0;
    let mut hi = 0.0;
    while hi < 100.0 {
        hi += 0.01;
        if !stable(hi) {
            break;
        }
        lo = hi;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// A damped mode that the integrator amplifies.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{integrator} with dt = {dt} is unstable for this problem: at step {step} (t = {time}) with {inputs}, \
     a damped mode of state {state} (eigenvalue {re:.4e}{im:+.4e}i) has dt*|lambda| = {h_lambda:.4} \
     and is amplified by {amplification:.4} per step (stability bound {bound:.4} on the real axis); \
     use dt <= {suggested_dt:.3e}"
)]
pub struct Unstable {
    /// The integrator's name.
    pub integrator: &'static str,
    /// The step `Δt`.
    pub dt: f64,
    /// The step index at which the mode was found.
    pub step: usize,
    /// Its time.
    pub time: f64,
    /// The probe's inputs, as `name = value` text.
    pub inputs: String,
    /// The state the mode lives in.
    pub state: String,
    /// Real part of the eigenvalue.
    pub re: f64,
    /// Imaginary part of the eigenvalue.
    pub im: f64,
    /// `Δt |λ|`.
    pub h_lambda: f64,
    /// `|R(Δt λ)|`.
    pub amplification: f64,
    /// The method's stability interval on the negative real axis.
    pub bound: f64,
    /// A step that passes at this point.
    pub suggested_dt: f64,
}

/// Why a problem failed the stability check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StabilityError {
    /// The integrator amplifies a damped mode.
    #[error(transparent)]
    Unstable(Box<Unstable>),
    /// A term of the rates is not finite at a probe (a division by zero, ...).
    #[error(transparent)]
    Domain(Box<crate::diagnose::DomainError>),
    /// A probe trajectory itself became non-finite.
    #[error("the stability probe at {inputs}: {diverged}")]
    ProbeDiverged {
        /// The probe's inputs, as `name = value` text.
        inputs: String,
        /// Where it diverged.
        diverged: Diverged,
    },
    /// A non-finite Jacobian entry.
    #[error(
        "the Jacobian of the rates is not finite at step {step} with {inputs} (a domain error?)"
    )]
    NonFiniteJacobian {
        /// The step index.
        step: usize,
        /// The probe's inputs.
        inputs: String,
    },
}

/// What the check looked at.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StabilityReport {
    /// Probe points simulated.
    pub probes: usize,
    /// Jacobians evaluated in all.
    pub jacobians: usize,
    /// The largest `Δt |λ|` over the damped modes seen (0 when there were none).
    pub max_h_lambda: f64,
    /// The method's stability interval on the negative real axis.
    pub bound: f64,
}

/// The probe points: every input at its mean, then each input alone at each quantile of
/// [`PROBE_QUANTILES`].
pub fn probe_points(system: &System) -> Vec<Vec<f64>> {
    let mean: Vec<f64> = system
        .inputs
        .iter()
        .map(|i| i.distribution.mean())
        .collect();
    let mut points = vec![mean.clone()];
    for (j, input) in system.inputs.iter().enumerate() {
        for p in PROBE_QUANTILES {
            if let Ok(v) = input.distribution.inverse_cdf(p) {
                let mut point = mean.clone();
                point[j] = v;
                points.push(point);
            }
        }
    }
    points
}

/// `J[e][i] = ∂f_e/∂x_i` at `(t, k, u, x)` into `jac` (row-major `n × n`).
pub fn jacobian(system: &System, t: f64, k: usize, u: &[f64], x: &[f64], jac: &mut DMatrix<f64>) {
    let n = system.states.len();
    jac.fill(0.0);
    let mut shifted = x.to_vec();
    for (e, rate) in system.rates.iter().enumerate() {
        for term in &rate.terms {
            let g = term
                .time_function
                .map_or(1.0, |m| system.time_functions[m].eval(t, k));
            let base = term.coefficient * g * term.inputs.eval(u);
            if base == 0.0 {
                continue;
            }
            for &(i, p) in term.states.powers() {
                // ∂/∂x_i of x_i^p Π_others = p x_i^(p-1) Π_others.
                let mut v = base * f64::from(p);
                for &(j, q) in term.states.powers() {
                    let q = if j == i { q - 1 } else { q };
                    v *= x[j].powi(q as i32);
                }
                jac[(e, i)] += v;
            }
        }
        for h in &rate.nonpolynomial {
            for &i in &h.states {
                let step = 1e-6 * x[i].abs().max(1.0);
                shifted[i] = x[i] + step;
                let up = h.eval(t, k, u, &shifted);
                shifted[i] = x[i] - step;
                let down = h.eval(t, k, u, &shifted);
                shifted[i] = x[i];
                jac[(e, i)] += (up - down) / (2.0 * step);
            }
        }
    }
    debug_assert_eq!(jac.nrows(), n);
}

/// Checks that `settings.integrator` with the problem's `Δt` amplifies no damped mode along the
/// probe trajectories (see the module).
pub fn check(
    problem: &Problem,
    settings: &SolverSettings,
) -> Result<StabilityReport, StabilityError> {
    let system = problem.system();
    let tableau = settings.integrator.tableau();
    let dt = system.grid.dt();
    let steps = system.grid.steps();
    let bound = real_stability_bound(tableau);
    let every = steps.div_ceil(MAX_CHECKS_PER_PROBE).max(1);
    let n = system.states.len();
    // Record the states every `every` steps along each probe.
    let probe_settings = SolverSettings::new(settings.integrator)
        .with_record_every(every)
        .expect("every >= 1");
    let points = probe_points(system);
    let mut report = StabilityReport {
        probes: points.len(),
        jacobians: 0,
        max_h_lambda: 0.0,
        bound,
    };
    let mut jac = DMatrix::<f64>::zeros(n, n);
    for u in &points {
        let describe = || {
            let parts: Vec<String> = system
                .inputs
                .iter()
                .zip(u)
                .map(|(i, v)| format!("{} = {v}", i.name))
                .collect();
            parts.join(", ")
        };
        let trajectory = match simulate_one(problem, &probe_settings, u) {
            Ok(tr) => tr,
            Err(SimulateError::Diverged(diverged)) => {
                if let Some(e) =
                    crate::diagnose::domain_error(problem, &probe_settings, u, diverged.step)
                {
                    return Err(StabilityError::Domain(Box::new(e)));
                }
                return Err(StabilityError::ProbeDiverged {
                    inputs: describe(),
                    diverged,
                });
            }
            Err(other) => unreachable!("a probe has one lane of the right size: {other}"),
        };
        let recorded = probe_settings.recorded_steps(steps);
        for (x, &k) in trajectory.iter().zip(&recorded) {
            if k == steps {
                break;
            }
            let t = system.grid.time(k);
            jacobian(system, t, k, u, x, &mut jac);
            report.jacobians += 1;
            if jac.iter().any(|v| !v.is_finite()) {
                return Err(StabilityError::NonFiniteJacobian {
                    step: k,
                    inputs: describe(),
                });
            }
            let eigen = jac.clone().complex_eigenvalues();
            for lambda in eigen.iter() {
                if lambda.re >= 0.0 {
                    continue;
                }
                let z = lambda * dt;
                report.max_h_lambda = report.max_h_lambda.max(z.norm());
                let amp = amplification(tableau, z).norm();
                if amp > 1.0 + AMPLIFICATION_SLACK {
                    let state = mode_state(&jac, *lambda, n);
                    // The largest step that keeps this eigenvalue inside the region: scale z down.
                    let mut s = 1.0;
                    while s > 1e-12 && amplification(tableau, z * s).norm() > 1.0 {
                        s *= 0.9;
                    }
                    return Err(StabilityError::Unstable(Box::new(Unstable {
                        integrator: tableau.name,
                        dt,
                        step: k,
                        time: t,
                        inputs: describe(),
                        state: system.states[state].name.clone(),
                        re: lambda.re,
                        im: lambda.im,
                        h_lambda: z.norm(),
                        amplification: amp,
                        bound,
                        suggested_dt: dt * s,
                    })));
                }
            }
        }
    }
    Ok(report)
}

/// The state with the largest component in the eigenvector of `λ`: the null vector of
/// `J − λI`, by inverse iteration on the complex matrix.
fn mode_state(jac: &DMatrix<f64>, lambda: Complex<f64>, n: usize) -> usize {
    let shift = lambda + Complex::new(1e-10 * lambda.norm().max(1.0), 0.0);
    let a: DMatrix<Complex<f64>> = DMatrix::from_fn(n, n, |i, j| {
        let v = Complex::new(jac[(i, j)], 0.0);
        if i == j { v - shift } else { v }
    });
    let mut v = nalgebra::DVector::from_element(n, Complex::new(1.0, 0.0));
    if let Some(lu) = Some(a.lu()) {
        for _ in 0..3 {
            if let Some(next) = lu.solve(&v) {
                let norm = next.norm();
                if norm.is_finite() && norm > 0.0 {
                    v = next / Complex::new(norm, 0.0);
                }
            }
        }
    }
    (0..n)
        .max_by(|&i, &j| v[i].norm().total_cmp(&v[j].norm()))
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::Uniform;
    use crate::integrate::{EULER, HEUN, Integrator, RK4};
    use crate::system::{Input, TimeGrid};
    use crate::test_models::{poly, states, term};

    #[test]
    fn stability_intervals_are_the_known_ones() {
        assert!((real_stability_bound(&EULER) - 2.0).abs() < 1e-9);
        assert!((real_stability_bound(&HEUN) - 2.0).abs() < 1e-9);
        // RK4: 2.785293563405... (Hairer & Wanner, Fig. IV.2.1).
        assert!((real_stability_bound(&RK4) - 2.785_293_563).abs() < 1e-6);
    }

    /// dy/dt = -k y, k ~ U(low, high), on [0, 1] with step dt.
    fn stiff(low: f64, high: f64, dt: f64) -> Problem {
        Problem::new(System {
            name: "stiff".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "k".into(),
                distribution: Uniform::new(low, high).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
            grid: TimeGrid::new(1.0, dt).unwrap(),
        })
        .unwrap()
    }

    #[test]
    fn unstable_euler_is_refused_with_a_step_that_works() {
        // k up to 1500 with dt = 0.01: dt*k = 15 > 2.
        let problem = stiff(500.0, 1500.0, 0.01);
        let err = check(&problem, &SolverSettings::new(Integrator::Euler)).unwrap_err();
        let StabilityError::Unstable(u) = &err else {
            panic!("{err}")
        };
        assert_eq!(u.state, "y");
        assert!(u.h_lambda > 2.0);
        // The suggested step passes at that point: dt*k <= 2.
        let k_seen = -u.re;
        assert!(u.suggested_dt * k_seen <= 2.0 + 1e-9, "{}", u.suggested_dt);
        assert!(err.to_string().contains("use dt <="), "{err}");
        // The same problem with a small enough step passes.
        let fine = stiff(500.0, 1500.0, 1e-3);
        let report = check(&fine, &SolverSettings::new(Integrator::Euler)).unwrap();
        assert!(report.max_h_lambda < 2.0 && report.max_h_lambda > 1.0);
    }

    #[test]
    fn stable_problems_pass() {
        for integrator in Integrator::ALL {
            let report = check(&stiff(0.0, 1.0, 1e-3), &SolverSettings::new(integrator)).unwrap();
            assert_eq!(report.probes, 3);
            assert!(report.jacobians > 0);
        }
        let truck = crate::test_models::truck();
        check(&truck, &SolverSettings::default()).unwrap();
    }

    #[test]
    fn the_jacobian_of_polynomial_terms_is_exact() {
        let system = crate::test_models::mixed();
        let (u, x) = ([1.1, 0.9, 0.3], [0.7, -0.4, 1.3]);
        let mut jac = DMatrix::zeros(3, 3);
        jacobian(&system, 0.4, 40, &u, &x, &mut jac);
        // Against central differences of the whole rate.
        for e in 0..3 {
            for i in 0..3 {
                let h = 1e-6;
                let (mut a, mut b) = (x, x);
                a[i] += h;
                b[i] -= h;
                let tf = &system.time_functions;
                let fd = (system.rates[e].eval(tf, 0.4, 40, &u, &a)
                    - system.rates[e].eval(tf, 0.4, 40, &u, &b))
                    / (2.0 * h);
                assert!((jac[(e, i)] - fd).abs() < 1e-7, "J[{e}][{i}]");
            }
        }
    }
}
