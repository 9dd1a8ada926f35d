//! The step index `k_step`, the time step `dt` and `round`: values at chosen `(t, k)` (apart from
//! each other, as at Runge–Kutta stages), through whole simulations under Euler and RK4, and the
//! errors for their misuse.

use gpcsim::integrate::{Integrator, SolverSettings};
use gpcsim::simulate::simulate_one;
use gpcsim::system::System;
use gpcsim::tolerance::EXACT_RELATIVE;
use gpcsim_model::expr::{ExprErrorKind, Function};
use gpcsim_model::{
    Context, ExpressionProblem, Model, ModelError, ModelErrorKind, NameRole, parse,
};

/// dt = 0.25 is exact in binary, so stage times t_k + dt/2 are exact and `t/dt` at them is
/// exactly k + 1/2.
const CLOCK: &str = r#"
name = "clock"

[time]
t_end = 1.0
dt = 0.25
method = "euler"

[constants]
three = "round(2.5)"
minus_three = "round(-2.5)"
two = "round(2.4999)"

[[input]]
name = "u"
distribution = "uniform"
low = 0.0
high = 4.0

[let]
on = "step(k_step - round(0.5/dt))"

[[state]]
name = "a"
initial = "dt"
rate = "k_step"

[[state]]
name = "b"
initial = 0
rate = "round(t/dt)"

[[state]]
name = "c"
initial = "2*dt + round(u)"
rate = "(u + round(u))*on"
"#;

fn clock() -> Model {
    parse(CLOCK, "clock.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn rates(s: &System, t: f64, k: usize, u: &[f64], x: &[f64]) -> Vec<f64> {
    s.rates
        .iter()
        .map(|r| r.eval(&s.time_functions, t, k, u, x))
        .collect()
}

fn time_function(s: &System, description: &str) -> usize {
    s.time_functions
        .iter()
        .position(|f| f.description == description)
        .unwrap_or_else(|| {
            let all: Vec<_> = s.time_functions.iter().map(|f| &f.description).collect();
            panic!("no time function {description:?} in {all:?}")
        })
}

#[test]
fn round_folds_on_constants_halves_away_from_zero() {
    let m = clock();
    assert_eq!(m.constant("three"), Some(3.0));
    assert_eq!(m.constant("minus_three"), Some(-3.0));
    assert_eq!(m.constant("two"), Some(2.0));
    assert_eq!(Function::from_name("round"), Some(Function::Round));
    assert_eq!(Function::Round.apply(&[0.5]), 1.0);
    assert_eq!(Function::Round.apply(&[-0.5]), -1.0);
    assert_eq!(
        gpcsim_model::expr::evaluate("round(x)", &[("x", 1.5)]).unwrap(),
        2.0
    );
}

#[test]
fn step_index_time_step_and_round_evaluate_at_stages() {
    let m = clock();
    let s = &m.system;
    // dt is a number in initial values; round(u) is an opaque factor there.
    let mut x0 = [f64::NAN; 3];
    s.initial_values(&[2.6], &mut x0);
    assert_eq!(x0, [0.25, 0.0, 0.5 + 3.0]);

    // Time factors of k_step and of t, shared by name.
    let k_fn = &s.time_functions[time_function(s, "k_step")];
    let round_fn = &s.time_functions[time_function(s, "round(t/0.25)")];
    let on_fn = &s.time_functions[time_function(s, "step(k_step - 2)")];
    // (t, k) as at the stages of step k = 1: t = 0.25, 0.375, 0.5; the function gets k, not t/dt.
    for t in [0.25, 0.375, 0.5] {
        assert_eq!(k_fn.eval(t, 1), 1.0, "t = {t}");
        assert_eq!(on_fn.eval(t, 1), 0.0, "t = {t}");
        assert_eq!(on_fn.eval(t, 2), 1.0, "t = {t}");
    }
    assert_eq!(k_fn.eval(0.0, 7), 7.0);
    assert_eq!(on_fn.eval(100.0, 1), 0.0, "t is irrelevant to k_step");
    assert_eq!(round_fn.eval(0.375, 1), 2.0, "round(1.5) = 2");
    assert_eq!(round_fn.eval(0.3, 9), 1.0, "round uses t, not k");

    // The rate with round(u)*on is non-polynomial, and its term gets k too.
    let c_rate = &s.rates[2];
    assert_eq!(c_rate.terms.len(), 1, "{:?}", c_rate.terms);
    assert_eq!(c_rate.nonpolynomial.len(), 1);
    let h = &c_rate.nonpolynomial[0];
    assert_eq!(h.inputs, [0]);
    assert_eq!(h.eval(100.0, 1, &[2.6], &[0.0; 3]), 0.0);
    assert_eq!(h.eval(0.0, 2, &[2.6], &[0.0; 3]), 3.0);

    for (t, k, want) in [
        (0.375, 1, [1.0, 2.0, 0.0]),
        (0.5, 1, [1.0, 2.0, 0.0]),
        (0.5, 2, [2.0, 2.0, 5.6]),
        (0.0, 3, [3.0, 0.0, 5.6]),
    ] {
        let got = rates(s, t, k, &[2.6], &[0.0; 3]);
        for (e, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g - w).abs() <= EXACT_RELATIVE * w.abs(),
                "rate {e} at t = {t}, k = {k}: {g} vs {w}"
            );
        }
    }
}

/// The states after each step, by the integrators' own arithmetic: a' = k, b' = round(t/dt),
/// c' = (u + round(u)) step(k - 2).
fn expected(integrator: Integrator, u: f64) -> Vec<[f64; 3]> {
    let dt = 0.25;
    let mut x = [dt, 0.0, 2.0 * dt + u.round()];
    let mut out = vec![x];
    for k in 0..4usize {
        let kf = k as f64;
        let c_rate = if k >= 2 { u + u.round() } else { 0.0 };
        match integrator {
            Integrator::Euler => {
                x[0] += dt * kf;
                x[1] += dt * kf;
                x[2] += dt * c_rate;
            }
            Integrator::Rk4 => {
                // Stages at t_k, t_k + dt/2 (twice), t_k + dt: round(t/dt) = k, k + 1, k + 1,
                // k + 1 (halves away from zero); k_step = k at every stage.
                let b = [kf, kf + 1.0, kf + 1.0, kf + 1.0];
                let sum = |v: [f64; 4]| v[0] + 2.0 * v[1] + 2.0 * v[2] + v[3];
                x[0] += dt / 6.0 * sum([kf; 4]);
                x[1] += dt / 6.0 * sum(b);
                x[2] += dt / 6.0 * sum([c_rate; 4]);
            }
            other => unimplemented!("expected values for {other}"),
        }
        out.push(x);
    }
    out
}

#[test]
fn whole_simulations_see_the_step_index_at_every_stage() {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let s = clock().problem();
        let settings = SolverSettings::new(integrator);
        for u in [0.4, 2.6] {
            let got = simulate_one(&s, &settings, &[u]).unwrap();
            let want = expected(integrator, u);
            assert_eq!(got.len(), want.len());
            for (r, (g, w)) in got.iter().zip(&want).enumerate() {
                for e in 0..3 {
                    assert!(
                        (g[e] - w[e]).abs() <= EXACT_RELATIVE * w[e].abs(),
                        "{integrator:?} u = {u} step {r} state {e}: {} vs {}",
                        g[e],
                        w[e]
                    );
                }
            }
        }
        // Under RK4 a stage-time rule would differ: b grows by dt(6k + 5)/6, a by dt k.
        let end = simulate_one(&s, &settings, &[1.0]).unwrap()[4].clone();
        match integrator {
            Integrator::Euler => assert_eq!(end[0], end[1] + 0.25),
            Integrator::Rk4 => assert!(end[1] > end[0] + 0.25, "{end:?}"),
            other => unreachable!("{other}"),
        }
    }
}

fn error(text: &str) -> ModelError {
    let e = match parse(text, "clock.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    };
    assert!(!e.to_string().contains('\n'), "one line: {e}");
    e
}

fn with(from: &str, to: &str) -> String {
    assert!(CLOCK.contains(from), "{from:?} not in the clock model");
    CLOCK.replacen(from, to, 1)
}

fn not_allowed(e: &ModelError) -> (&str, NameRole, Context) {
    match &e.kind {
        ModelErrorKind::Expression {
            problem:
                ExpressionProblem::NotAllowed {
                    name,
                    role,
                    context,
                },
            ..
        } => (name.as_str(), *role, *context),
        other => panic!("not a NotAllowed error: {other:?}"),
    }
}

#[test]
fn step_index_and_time_step_where_they_are_not_allowed() {
    let e = error(&with(r#"initial = "dt""#, r#"initial = "k_step""#));
    assert_eq!(
        not_allowed(&e),
        ("k_step", NameRole::StepIndex, Context::Initial)
    );
    assert_eq!(
        e.to_string(),
        "clock.toml: [[state]] \"a\" key initial: step index \"k_step\" is not allowed in an \
         initial value (allowed: numbers, constants, inputs and dt) at column 1 of \"k_step\""
    );
    let e = error(&with(r#"three = "round(2.5)""#, r#"three = "k_step""#));
    assert_eq!(
        not_allowed(&e),
        ("k_step", NameRole::StepIndex, Context::Constant)
    );
    let e = error(&with(r#"three = "round(2.5)""#, r#"three = "2*dt""#));
    assert_eq!(
        not_allowed(&e),
        ("dt", NameRole::TimeStep, Context::Constant)
    );
    assert_eq!(
        e.to_string(),
        "clock.toml: [constants] key three: time step \"dt\" is not allowed in a constant \
         (allowed: numbers and earlier constants); dt is set by [time], whose values may be \
         expressions of constants, so only initial values, lets and rates may use it at column 3 \
         of \"2*dt\""
    );
    let e = error(&with("t_end = 1.0", r#"t_end = "4*dt""#));
    assert_eq!(
        not_allowed(&e),
        ("dt", NameRole::TimeStep, Context::Parameter)
    );
    assert!(e.to_string().contains("[time] key t_end"), "{e}");
    let e = error(&with("high = 4.0", r#"high = "dt*16""#));
    assert_eq!(
        not_allowed(&e),
        ("dt", NameRole::TimeStep, Context::Parameter)
    );
    assert!(e.to_string().contains("[[input]] \"u\" key high"), "{e}");
}

#[test]
fn predefined_names_and_round_are_reserved() {
    for (from, to, name, reason) in [
        (
            r#"three = "round(2.5)""#,
            "k_step = 1",
            "k_step",
            "the step index",
        ),
        (r#"three = "round(2.5)""#, "dt = 1", "dt", "the time step"),
        (
            r#"on = "step(k_step - round(0.5/dt))""#,
            "round = \"1\"",
            "round",
            "a function name",
        ),
        (r#"name = "a""#, r#"name = "dt""#, "dt", "the time step"),
        (
            r#"name = "u""#,
            r#"name = "k_step""#,
            "k_step",
            "the step index",
        ),
    ] {
        let e = error(&with(from, to));
        assert_eq!(e.kind, ModelErrorKind::ReservedName { name: name.into() });
        assert!(
            e.to_string().ends_with(&format!(
                "name \"{name}\" is reserved ({reason}; reserved: t, k_step, dt and the \
                 function names)"
            )),
            "{e}"
        );
    }
}

#[test]
fn round_is_a_function_of_one_argument() {
    let e = error(&with(r#"rate = "k_step""#, r#"rate = "round(t, 2)""#));
    assert!(
        matches!(
            &e.kind,
            ModelErrorKind::Expression {
                problem: ExpressionProblem::Syntax(ExprErrorKind::WrongArgumentCount {
                    function: Function::Round,
                    expected: 1,
                    found: 2
                }),
                column: 1,
                ..
            }
        ),
        "{e}"
    );
    let e = error(&with(r#"rate = "k_step""#, r#"rate = "round*2""#));
    assert!(
        e.to_string()
            .contains("function round needs its arguments in parentheses")
    );
    let e = error(&with(r#"rate = "k_step""#, r#"rate = "rnd(t)""#));
    assert!(
        e.to_string().contains(
            "unknown function \"rnd\" (functions: exp log sqrt sin cos tanh abs min max step round)"
        ),
        "{e}"
    );
    // round of a state is opaque: its power must still be a constant integer.
    let e = error(&with(r#"rate = "k_step""#, r#"rate = "round(a)^0.5""#));
    assert!(e.to_string().contains("constant integer"), "{e}");
}
