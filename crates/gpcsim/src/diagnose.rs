//! Why a simulation became non-finite: a domain error of a term, or a genuine divergence.
//!
//! When a run reports a non-finite state, the deterministic trajectory of the inputs concerned
//! is integrated again with every evaluation of every term checked: the first term that
//! returns a non-finite value from finite time, inputs and states is a **domain error** — a
//! division by zero, the logarithm or square root of a negative number, a negative power of
//! zero, an overflow inside the term — and is reported as such, with the term, the inputs and
//! the states. If every term stays finite until the states themselves overflow, the
//! simulation genuinely diverged.

use crate::integrate::{SolverSettings, Stages, explicit_step};
use crate::system::Problem;

/// A term that returned a non-finite value from finite arguments.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "domain error: the term {term} of the rate of {state} is {value} at step {step} (t = {time}) \
     with {inputs} and states {states} (a division by zero, the log or sqrt of a negative number, \
     a negative power of zero, or an overflow inside the term)"
)]
pub struct DomainError {
    /// The term, as the model wrote it (or its kind for a polynomial term).
    pub term: String,
    /// The state whose rate holds the term.
    pub state: String,
    /// What it returned.
    pub value: f64,
    /// The step being taken.
    pub step: usize,
    /// The stage's time.
    pub time: f64,
    /// The inputs, as `name = value` text.
    pub inputs: String,
    /// The states at the evaluation, as `name = value` text.
    pub states: String,
}

/// Integrates the deterministic trajectory of `inputs` up to step `until` (inclusive) and
/// returns the first domain error of a term, if any (see the module).
pub fn domain_error(
    problem: &Problem,
    settings: &SolverSettings,
    inputs: &[f64],
    until: usize,
) -> Option<DomainError> {
    let system = problem.system();
    let n = system.states.len();
    let grid = system.grid;
    let tfs = &system.time_functions;
    let describe = |names: &mut dyn Iterator<Item = &str>, values: &[f64]| -> String {
        let parts: Vec<String> = names
            .zip(values)
            .map(|(name, v)| format!("{name} = {v}"))
            .collect();
        parts.join(", ")
    };
    let mut x = vec![0.0; n];
    system.initial_values(inputs, &mut x);
    if x.iter().any(|v| !v.is_finite()) {
        // An initial value itself: report its non-polynomial part.
        for (s, e) in system.initial.iter().enumerate() {
            for h in &e.nonpolynomial {
                let v = h.eval(0.0, 0, inputs, &[]);
                if !v.is_finite() {
                    return Some(DomainError {
                        term: h.description.clone(),
                        state: format!("{} (its initial value)", system.states[s].name),
                        value: v,
                        step: 0,
                        time: 0.0,
                        inputs: describe(&mut system.input_names().into_iter(), inputs),
                        states: String::from("-"),
                    });
                }
            }
        }
        return None;
    }
    let tableau = settings.integrator.tableau();
    let mut stages = Stages::new(tableau, n);
    let mut found: Option<DomainError> = None;
    for k in 0..grid.steps().min(until.saturating_add(1)) {
        let diverged = explicit_step(
            tableau,
            grid.time(k),
            grid.dt(),
            &mut x,
            &mut stages,
            |_, t, y, o| {
                for ((o, e), s) in o.iter_mut().zip(&system.rates).zip(0..) {
                    *o = e.eval(tfs, t, k, inputs, y);
                    if found.is_some() || o.is_finite() || y.iter().any(|v| !v.is_finite()) {
                        continue;
                    }
                    let term = e
                        .nonpolynomial
                        .iter()
                        .find(|h| !h.eval(t, k, inputs, y).is_finite())
                        .map(|h| h.description.clone());
                    let Some(term) = term else {
                        // Polynomial terms of finite arguments overflow only when the states do.
                        continue;
                    };
                    found = Some(DomainError {
                        term,
                        state: system.states[s].name.clone(),
                        value: *o,
                        step: k,
                        time: t,
                        inputs: describe(&mut system.input_names().into_iter(), inputs),
                        states: describe(&mut system.state_names().into_iter(), y),
                    });
                }
            },
        );
        if found.is_some() || diverged {
            break;
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::Uniform;
    use crate::system::{Expression, Input, NonPolynomialTerm, System, TimeGrid};
    use crate::test_models::{poly, states, term};

    /// `dy/dt = log(k − t)`, `k ~ U(0.5, 1.5)`: log of a negative once `t > k`.
    fn logarithm() -> Problem {
        Problem::new(System {
            name: "log".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "k".into(),
                distribution: Uniform::new(0.5, 1.5).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![Expression {
                terms: vec![],
                nonpolynomial: vec![NonPolynomialTerm::new(
                    "log(k - t)",
                    vec![0],
                    vec![],
                    |t, _, u, _| (u[0] - t).ln(),
                )],
            }],
            grid: TimeGrid::new(2.0, 0.01).unwrap(),
        })
        .unwrap()
    }

    #[test]
    fn a_log_of_a_negative_is_a_domain_error_with_its_inputs() {
        let problem = logarithm();
        let e = domain_error(&problem, &SolverSettings::default(), &[0.7], usize::MAX).unwrap();
        assert_eq!(e.term, "log(k - t)");
        assert_eq!(e.state, "y");
        // log(0.7 - t) is -inf at t = 0.7 and NaN after.
        assert!((e.time - 0.7).abs() < 0.011, "{}", e.time);
        assert!(e.inputs.contains("k = 0.7"), "{}", e.inputs);
        assert!(
            e.to_string()
                .starts_with("domain error: the term log(k - t)")
        );
        // A genuine blow-up is not a domain error.
        let blow = Problem::new(crate::test_models::blow_up()).unwrap();
        assert!(domain_error(&blow, &SolverSettings::default(), &[1.0], usize::MAX).is_none());
    }
}
