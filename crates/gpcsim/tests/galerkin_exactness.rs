//! The Galerkin right-hand side against brute-force tensor Gauss quadrature of the projection
//! $\langle f(x(\xi), u(\xi))\,\Phi_i\rangle$: for polynomial systems the two must agree to
//! rounding, since the quadrature has enough points to be exact.

use gpcsim::distribution::{Beta, Distribution, Gamma, Normal, Uniform};
use gpcsim::galerkin::Galerkin;
use gpcsim::integrate::{Integrator, SolverSettings};
use gpcsim::pce::BasisEvaluator;
use gpcsim::quadrature::TensorRule;
use gpcsim::system::Problem;
use gpcsim::system::{
    Expression, Input, Monomial, StateInfo, System, Term, TimeFunction, TimeGrid,
};
use gpcsim::test_models::truck::{HandGalerkin, TruckParams};
use gpcsim::tolerance::PROJECTION_ROUNDING;

/// Projection of the RHS by a tensor Gauss rule of `points` per dimension.
fn quadrature_rhs(g: &Galerkin, x: &[f64], t: f64, step: usize, points: usize) -> Vec<f64> {
    let sys = g.system();
    let fams = g.families().to_vec();
    let rule = TensorRule::isotropic(&fams, points).unwrap();
    let basis = g.basis();
    let m = basis.len();
    let states = sys.states.len();
    let ev = BasisEvaluator::new(basis, &fams);
    let mut scratch = ev.scratch();
    let mut phi = vec![0.0; m];
    let mut out = vec![0.0; states * m];
    for q in 0..rule.len() {
        let xi = rule.node(q);
        ev.eval_into(xi, &mut scratch, &mut phi);
        let u: Vec<f64> = sys
            .inputs
            .iter()
            .zip(xi)
            .map(|(i, &z)| i.distribution.from_standard(z))
            .collect();
        let xs: Vec<f64> = (0..states)
            .map(|s| {
                x[s * m..(s + 1) * m]
                    .iter()
                    .zip(&phi)
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect();
        for s in 0..states {
            let f = sys.rates[s].eval(&sys.time_functions, t, step, &u, &xs);
            for i in 0..m {
                out[s * m + i] += rule.weights[q] * f * phi[i];
            }
        }
    }
    out
}

fn pseudo_random_state(len: usize, m: usize, scale: &[f64]) -> Vec<f64> {
    // Deterministic, decaying coefficients so that high-order terms matter but stay small.
    (0..len)
        .map(|i| {
            let s = i / m;
            let k = i % m;
            let v = ((i as f64 * 0.754_877_666).fract() - 0.5) * 2.0;
            scale[s] * v / (1.0 + k as f64).powf(0.7)
        })
        .collect()
}

fn assert_close(a: &[f64], b: &[f64], what: &str) {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= PROJECTION_ROUNDING * scale,
            "{what}: entry {i}: galerkin {x} vs quadrature {y} (scale {scale})"
        );
    }
}

#[test]
fn truck_rhs_is_the_exact_projection() {
    let sys = Problem::new(TruckParams::default().system().unwrap()).unwrap();
    for degree in [2, 3] {
        let g = Galerkin::new(&sys, degree, SolverSettings::default()).unwrap();
        let m = g.terms();
        let x = pseudo_random_state(g.state_len(), m, &[150.0, 30.0, 30.0, 1000.0]);
        let mut ws = g.workspace();
        let mut dx = vec![0.0; g.state_len()];
        for (t, k) in [(1.0, 1000), (2.2, 2200)] {
            g.rhs(t, k, &x, &mut ws, &mut dx);
            // Integrand degree <= 3p + 1 (d times a quadratic times Phi_i): p + 2 points suffice.
            let q = quadrature_rhs(&g, &x, t, k, degree * 3 / 2 + 2);
            assert_close(&dx, &q, &format!("truck degree {degree} t={t}"));
        }
    }
}

#[test]
fn mixed_families_cubic_products_and_input_products_are_exact() {
    let inputs = vec![
        Input {
            name: "a".into(),
            distribution: Distribution::Normal(Normal::new(1.0, 0.3).unwrap()),
        },
        Input {
            name: "b".into(),
            distribution: Distribution::Uniform(Uniform::new(0.5, 1.5).unwrap()),
        },
        Input {
            name: "g".into(),
            distribution: Distribution::Gamma(Gamma::new(2.0, 0.5).unwrap()),
        },
        Input {
            name: "h".into(),
            distribution: Distribution::Beta(Beta::new(2.0, 3.0, -1.0, 2.0).unwrap()),
        },
    ];
    let term = |c: f64, tf: Option<usize>, u: &[(usize, u32)], s: &[(usize, u32)]| Term {
        coefficient: c,
        time_function: tf,
        inputs: Monomial::from_powers(u.iter().copied()),
        states: Monomial::from_powers(s.iter().copied()),
    };
    let poly = |terms| Expression {
        terms,
        nonpolynomial: vec![],
    };
    let sys = System {
        name: "mixed".into(),
        states: vec![
            StateInfo {
                name: "x".into(),
                unit: String::new(),
            },
            StateInfo {
                name: "y".into(),
                unit: String::new(),
            },
        ],
        inputs,
        time_functions: vec![TimeFunction::new("sin t", |t, _| t.sin())],
        initial: vec![
            poly(vec![term(1.0, None, &[(0, 1)], &[])]),
            poly(vec![term(0.5, None, &[(1, 1), (2, 1)], &[])]),
        ],
        rates: vec![
            poly(vec![
                term(-1.0, None, &[(0, 1)], &[(0, 1)]),
                term(0.3, Some(0), &[(1, 1), (3, 1)], &[(0, 1), (1, 1)]),
                term(-0.2, None, &[], &[(0, 3)]),
                term(0.1, None, &[(2, 2)], &[(0, 2), (1, 1)]),
                term(2.0, Some(0), &[], &[]),
            ]),
            poly(vec![
                term(0.7, None, &[(3, 1)], &[(1, 2)]),
                term(-0.4, None, &[(0, 1), (1, 1), (2, 1)], &[]),
                term(1.0, None, &[], &[(0, 1)]),
            ]),
        ],
        grid: TimeGrid::new(1.0, 0.01).unwrap(),
    };
    let sys = Problem::new(sys).unwrap();
    for degree in [1, 2, 3] {
        let g = Galerkin::new(&sys, degree, SolverSettings::new(Integrator::Rk4)).unwrap();
        assert!(g.is_exact());
        let x = pseudo_random_state(g.state_len(), g.terms(), &[1.0, 0.8]);
        let mut ws = g.workspace();
        let mut dx = vec![0.0; g.state_len()];
        g.rhs(0.3, 30, &x, &mut ws, &mut dx);
        // Highest integrand degree: U of degree 2 times a cubic of degree-p states times Phi_i.
        let points = (2 + 3 * degree + degree) / 2 + 1;
        let q = quadrature_rhs(&g, &x, 0.3, 30, points);
        assert_close(&dx, &q, &format!("mixed degree {degree}"));
        // Initial values are exact projections too: y0 = 0.5 b g.
        let m = g.terms();
        let mean_y0 = g.initial()[m];
        assert!((mean_y0 - 0.5 * 1.0 * 1.0).abs() < 1e-14);
    }
}

#[test]
fn flop_count_matches_the_executed_operations() {
    let sys = Problem::new(TruckParams::default().system().unwrap()).unwrap();
    let g = Galerkin::new(&sys, 4, SolverSettings::default()).unwrap();
    // flops_per_rhs runs the kernel with a counter; it must be positive and stable.
    let a = g.flops_per_rhs();
    let b = g.flops_per_rhs();
    assert_eq!(a, b);
    assert!(a > 0);
    assert_eq!(g.flops_per_step(), a + 2 * g.state_len() as u64);
}

#[test]
fn compiled_truck_agrees_with_the_hand_written_one() {
    let params = TruckParams::default();
    let sys = Problem::new(params.system().unwrap()).unwrap();
    for degree in [1, 3, 4] {
        let g = Galerkin::new(&sys, degree, SolverSettings::default()).unwrap();
        let mut hand = HandGalerkin::new(&params, degree).unwrap();
        assert_eq!(hand.terms(), g.terms());
        let x = pseudo_random_state(g.state_len(), g.terms(), &[150.0, 30.0, 30.0, 1000.0]);
        let mut ws = g.workspace();
        let mut a = vec![0.0; g.state_len()];
        let mut b = vec![0.0; g.state_len()];
        for (t, k) in [(0.5, 500), (2.0, 2000), (2.3, 2300)] {
            g.rhs(t, k, &x, &mut ws, &mut a);
            hand.rhs(t, k, &x, &mut b);
            assert_close(&a, &b, &format!("hand-written degree {degree} t={t}"));
        }
    }
}
