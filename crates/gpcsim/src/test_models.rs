//! Small reference systems for tests, benchmarks and examples, each with what it checks: closed
//! forms, a hand-written oracle of the truck ([`truck`](mod@truck)), systems shaped to exercise
//! every kind of term. The term builders ([`term`], [`poly`], [`states`]) write systems
//! compactly.
//!
//! These are not the product's models (those are the model files of `gpcsim-model`): they are
//! the independent truth the product is checked against.

pub mod truck;

use crate::distribution::{Normal, Uniform};
use crate::system::{
    Expression, Input, Monomial, NonPolynomialTerm, Problem, StateInfo, System, Term, TimeFunction,
    TimeGrid,
};

/// `c g(t) u^a x^b` with `g` the time function `time_function`, from `(variable, power)` lists.
pub fn term(
    coefficient: f64,
    time_function: Option<usize>,
    inputs: &[(usize, u32)],
    states: &[(usize, u32)],
) -> Term {
    Term {
        coefficient,
        time_function,
        inputs: Monomial::from_powers(inputs.iter().copied()),
        states: Monomial::from_powers(states.iter().copied()),
    }
}

/// A polynomial expression of `terms`.
pub fn poly(terms: Vec<Term>) -> Expression {
    Expression {
        terms,
        nonpolynomial: Vec::new(),
    }
}

/// States named `names`, no units.
pub fn states(names: &[&str]) -> Vec<StateInfo> {
    names
        .iter()
        .map(|n| StateInfo {
            name: n.to_string(),
            unit: String::new(),
        })
        .collect()
}

/// `dy/dt = −k y`, `y(0) = 1`, `k ~ U(0, 1)`, on `[0, 1]` with `dt = 10⁻³`. With forward Euler
/// `y(1) = (1 − k dt)^(1/dt)`, so `E[y(1)] = (1 − (1 − dt)^(1/dt + 1)) / (dt (1/dt + 1))`, close to
/// `1 − 1/e`.
pub fn decay_uniform() -> Problem {
    Problem::new(System {
        name: "decay-uniform".into(),
        states: states(&["y"]),
        inputs: vec![Input {
            name: "k".into(),
            distribution: Uniform::new(0.0, 1.0).expect("valid").into(),
        }],
        time_functions: vec![],
        initial: vec![poly(vec![term(1.0, None, &[], &[])])],
        rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
        grid: TimeGrid::new(1.0, 1e-3).expect("whole steps"),
    })
    .expect("valid")
}

/// `dy/dt = −k y`, `y(0) = 1`, `k ~ N(k, 0.1²)` on `[0, 2]` with step `dt`.
pub fn decay_normal(k: f64, dt: f64) -> System {
    System {
        name: "decay".into(),
        states: states(&["y"]),
        inputs: vec![Input {
            name: "k".into(),
            distribution: Normal::new(k, 0.1).expect("valid").into(),
        }],
        time_functions: vec![],
        initial: vec![poly(vec![term(1.0, None, &[], &[])])],
        rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
        grid: TimeGrid::new(2.0, dt).expect("whole steps"),
    }
}

/// `dy/dt = a y²`, `y(0) = 1`, `a ~ U(0, 1)`: blows up at `t = 1/a`, inside `[0, 2]` for `a > 1/2`.
pub fn blow_up() -> System {
    System {
        name: "blow-up".into(),
        states: states(&["y"]),
        inputs: vec![Input {
            name: "a".into(),
            distribution: Uniform::new(0.0, 1.0).expect("valid").into(),
        }],
        time_functions: vec![],
        initial: vec![poly(vec![term(1.0, None, &[], &[])])],
        rates: vec![poly(vec![term(1.0, None, &[(0, 1)], &[(0, 2)])])],
        grid: TimeGrid::new(2.0, 1e-3).expect("whole steps"),
    }
}

/// Three states, three inputs: quadratic and cubic state monomials, input products, time
/// functions (one using the step index), repeated terms, constants, one non-polynomial term
/// in a rate and one in an initial value; on `[0, 3]` with `dt = 0.01`.
pub fn mixed() -> System {
    let inputs = vec![
        Input {
            name: "a".into(),
            distribution: Normal::new(1.0, 0.1).expect("valid").into(),
        },
        Input {
            name: "b".into(),
            distribution: Uniform::new(0.5, 1.5).expect("valid").into(),
        },
        Input {
            name: "c".into(),
            distribution: Uniform::new(0.2, 0.4).expect("valid").into(),
        },
    ];
    let time_functions = vec![
        TimeFunction::new("cos t", |t, _| t.cos()),
        TimeFunction::new("1 + 0.1 k mod 3", |_, k| 1.0 + 0.1 * (k % 3) as f64),
    ];
    let h = NonPolynomialTerm::new("0.1 sin(x0) exp(-b)", vec![1], vec![0], |_, _, u, x| {
        0.1 * x[0].sin() * (-u[1]).exp()
    });
    let rates = vec![
        poly(vec![
            term(-0.8, None, &[(0, 1)], &[(0, 1)]),
            term(0.1, None, &[], &[(0, 1), (1, 1)]),
            term(-0.05, None, &[], &[(0, 3)]),
            term(0.3, Some(0), &[(0, 1), (1, 1)], &[]),
            term(0.2, None, &[], &[]),
            term(0.05, None, &[], &[(0, 3)]), // repeated monomial
        ]),
        Expression {
            terms: vec![
                term(-0.5, None, &[], &[(1, 1)]),
                term(0.2, Some(1), &[(2, 2)], &[(0, 2)]),
                term(-0.01, None, &[(1, 1)], &[(1, 2), (2, 1)]),
                term(0.3, None, &[(2, 1)], &[]),
                term(0.1, Some(0), &[(2, 1)], &[]),
            ],
            nonpolynomial: vec![h],
        },
        poly(vec![
            term(0.3, None, &[(0, 1)], &[(0, 1), (1, 1)]),
            term(-0.4, None, &[], &[(2, 1)]),
            term(0.2, Some(1), &[(1, 2)], &[(2, 1)]),
            term(-0.02, Some(0), &[(0, 1), (2, 1)], &[(0, 1), (1, 1), (2, 1)]),
        ]),
    ];
    let initial = vec![
        poly(vec![
            term(1.0, None, &[], &[]),
            term(0.1, None, &[(0, 1)], &[]),
        ]),
        Expression {
            terms: vec![term(0.5, None, &[], &[])],
            nonpolynomial: vec![NonPolynomialTerm::new(
                "sqrt(b)",
                vec![1],
                vec![],
                |_, _, u, _| u[1].sqrt(),
            )],
        },
        poly(vec![term(2.0, None, &[(2, 1)], &[])]),
    ];
    System {
        name: "mixed".into(),
        states: states(&["x0", "x1", "x2"]),
        inputs,
        time_functions,
        initial,
        rates,
        grid: TimeGrid::new(3.0, 0.01).expect("whole steps"),
    }
}

/// A system shaped like the truck launch: 4 states, 4 inputs, 25 polynomial terms.
pub fn truck_shaped(steps: usize) -> System {
    let dist = |m: f64| -> crate::distribution::Distribution {
        Normal::new(m, 0.05 * m).expect("valid").into()
    };
    let inputs = (0..4)
        .map(|j| Input {
            name: format!("u{j}"),
            distribution: dist(1.0 + 0.1 * j as f64),
        })
        .collect();
    let rates = vec![
        poly(vec![
            term(0.5, None, &[(0, 1)], &[]),
            term(-0.1, None, &[(1, 1)], &[(0, 1)]),
            term(-0.02, None, &[(2, 1)], &[(0, 2)]),
            term(0.01, None, &[], &[(1, 1)]),
            term(-0.003, None, &[(0, 1), (3, 1)], &[(0, 1), (1, 1)]),
            term(0.2, Some(0), &[], &[]),
        ]),
        poly(vec![
            term(0.2, None, &[], &[(0, 1)]),
            term(-0.05, None, &[(3, 1)], &[(1, 1)]),
            term(-0.01, None, &[(1, 1)], &[(1, 2)]),
            term(0.003, None, &[(2, 1)], &[(0, 1), (2, 1)]),
            term(-0.001, None, &[], &[(1, 3)]),
            term(0.01, None, &[(0, 1), (1, 1)], &[]),
        ]),
        poly(vec![
            term(0.3, None, &[], &[(1, 1)]),
            term(-0.2, None, &[(0, 1)], &[(2, 1)]),
            term(0.01, None, &[(2, 1), (3, 1)], &[(0, 1)]),
            term(-0.002, None, &[], &[(2, 1), (3, 1)]),
            term(0.001, None, &[(1, 1)], &[(0, 2)]),
            term(-0.01, None, &[(3, 1)], &[(2, 2)]),
            term(0.05, None, &[], &[]),
        ]),
        poly(vec![
            term(0.1, None, &[], &[(2, 1)]),
            term(-0.1, None, &[(1, 1)], &[(3, 1)]),
            term(0.002, None, &[(0, 1)], &[(1, 1), (2, 1)]),
            term(-0.001, None, &[], &[(3, 2)]),
            term(0.02, None, &[(2, 1)], &[]),
            term(0.001, Some(0), &[(3, 1)], &[(0, 1)]),
        ]),
    ];
    System {
        name: "truck-shaped".into(),
        states: states(&["v", "w", "z", "q"]),
        inputs,
        time_functions: vec![TimeFunction::new("ramp", |t, _| (t * 0.1).min(1.0))],
        initial: (0..4)
            .map(|_| poly(vec![term(0.1, None, &[], &[])]))
            .collect(),
        rates,
        grid: TimeGrid::new(steps as f64 * 1e-3, 1e-3).expect("whole steps"),
    }
}

/// The hand-written truck of [`truck::TruckParams::default`], validated.
pub fn truck() -> Problem {
    Problem::new(
        truck::TruckParams::default()
            .system()
            .expect("the default truck is valid"),
    )
    .expect("the default truck is valid")
}
