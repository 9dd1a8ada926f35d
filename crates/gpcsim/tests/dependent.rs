//! Dependent inputs and isoprobabilistic germs ([`gpcsim::input_map`]) through Galerkin,
//! collocation and Monte Carlo, against closed forms, direct quadrature and a second method.

use gpcsim::collocation::Collocation;
use gpcsim::distribution::{Distribution, Gamma, Normal, Uniform};
use gpcsim::family::Family;
use gpcsim::galerkin::Galerkin;
use gpcsim::input_map::{Correlation, CorrelationKind, Germ, InputMap};
use gpcsim::integrate::SolverSettings;
use gpcsim::method::{Method, Progress};
use gpcsim::montecarlo::{MonteCarlo, Sampling};
use gpcsim::quadrature::GaussRule;
use gpcsim::system::{Input, Problem, System, TimeGrid};
use gpcsim::test_models::{poly, states, term};
use gpcsim::tolerance::{EXACT_RELATIVE, MC_STANDARD_ERRORS};
use rand::SeedableRng;

/// Spearman's ρ of the Nataf tests.
const RHO_S: f64 = 0.5;

fn input(name: &str, d: Distribution) -> Input {
    Input {
        name: name.into(),
        distribution: d,
    }
}

/// States y₀ = t·x₀, y₁ = t·x₁, y₂ = t·x₀x₁ (y(0) = 0): forward Euler with dt = 1/4 sums the
/// constant rates exactly, so at t = 1 the states are x₀, x₁ and x₀x₁ to rounding.
fn products(inputs: Vec<Input>) -> System {
    System {
        name: "products".into(),
        states: states(&["y0", "y1", "y01"]),
        inputs,
        time_functions: vec![],
        initial: (0..3).map(|_| poly(vec![])).collect(),
        rates: vec![
            poly(vec![term(1.0, None, &[(0, 1)], &[])]),
            poly(vec![term(1.0, None, &[(1, 1)], &[])]),
            poly(vec![term(1.0, None, &[(0, 1), (1, 1)], &[])]),
        ],
        grid: TimeGrid::new(1.0, 0.25).unwrap(),
    }
}

fn correlated(system: System, rho: f64, kind: CorrelationKind) -> Problem {
    let c = Correlation::new(
        vec![system.inputs[0].name.clone(), system.inputs[1].name.clone()],
        vec![vec![1.0, rho], vec![rho, 1.0]],
        kind,
    );
    let map = InputMap::new(&system.inputs, &[], Some(&c)).unwrap();
    Problem::with_input_map(system, map).unwrap()
}

fn normals() -> (Problem, f64, f64) {
    let (m0, s0, m1, s1, rho) = (1.0, 2.0, -0.5, 0.5, 0.6);
    let system = products(vec![
        input("a", Normal::new(m0, s0).unwrap().into()),
        input("b", Normal::new(m1, s1).unwrap().into()),
    ]);
    // E[ab] = ρσ₀σ₁ + μ₀μ₁; Var[ab] = σ₀²σ₁²(1 + ρ²) + μ₀²σ₁² + μ₁²σ₀² + 2ρμ₀μ₁σ₀σ₁ (Isserlis).
    let mean = rho * s0 * s1 + m0 * m1;
    let var = s0 * s0 * s1 * s1 * (1.0 + rho * rho)
        + m0 * m0 * s1 * s1
        + m1 * m1 * s0 * s0
        + 2.0 * rho * m0 * m1 * s0 * s1;
    (
        correlated(system, rho, CorrelationKind::Pearson),
        mean,
        var.sqrt(),
    )
}

fn close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= EXACT_RELATIVE * want.abs().max(1.0),
        "{what}: {got} vs {want}"
    );
}

fn end(stats: &gpcsim::stats::Statistics, s: usize) -> (f64, f64) {
    let r = stats.len() - 1;
    (stats.mean(r, s), stats.std(r, s))
}

#[test]
fn correlated_normals_are_exact_in_galerkin_and_collocation() {
    let (problem, mean, std) = normals();
    assert!(problem.input_map().is_linear());
    let settings = SolverSettings::default();
    let g = Galerkin::new(&problem, 2, settings).unwrap();
    assert!(g.is_exact());
    assert_eq!(g.families(), &[Family::Hermite, Family::Hermite]);
    let gs = g.run().unwrap().trajectory.statistics();
    let c = Collocation::new(2)
        .with_settings(settings)
        .run(&problem)
        .unwrap();
    let cs = c.pce.statistics();
    for (stats, name) in [(&gs, "galerkin"), (&cs, "collocation")] {
        let (m, s) = end(stats, 2);
        close(m, mean, &format!("{name} E[ab]"));
        close(s, std, &format!("{name} std[ab]"));
        // Marginals unchanged by the correlation.
        close(end(stats, 0).0, 1.0, name);
        close(end(stats, 1).1, 0.5, name);
    }
    let solution = gpcsim::method::StochasticGalerkin::new(2)
        .solve(&problem, &mut |_: Progress| {})
        .unwrap();
    assert!(solution.exactness.exact);
}

fn monte_carlo(problem: &Problem, samples: u64, sampling: Sampling, threads: usize) -> Vec<f64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mc = MonteCarlo::new(samples, 11)
        .unwrap()
        .with_sampling(sampling)
        .with_chunk(1000)
        .unwrap();
    let r = pool.install(|| mc.run(problem, &mut |_, _| {}).unwrap());
    let last = r.stats.len() - 1;
    (0..3)
        .flat_map(|s| {
            [
                r.stats.mean(last, s),
                r.stats.std(last, s),
                r.standard_error(last, s),
            ]
        })
        .collect()
}

#[test]
fn monte_carlo_reproduces_the_correlation_on_any_thread_count() {
    let (problem, mean, _) = normals();
    for sampling in [Sampling::Random, Sampling::Qmc] {
        let one = monte_carlo(&problem, 20_000, sampling, 1);
        let four = monte_carlo(&problem, 20_000, sampling, 4);
        assert_eq!(one, four, "{sampling:?}: thread count changed the numbers");
        // E[ab] within its standard error.
        let (m, se) = (one[6], one[8]);
        assert!(
            (m - mean).abs() <= MC_STANDARD_ERRORS * se,
            "{sampling:?}: E[ab] {m} vs {mean} (se {se})"
        );
    }
}

/// Spearman's ρ of `x` and `y` (no ties).
fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let ranks = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        for (rank, &i) in idx.iter().enumerate() {
            r[i] = rank as f64;
        }
        r
    };
    let (rx, ry) = (ranks(x), ranks(y));
    let n = x.len() as f64;
    let mean = (n - 1.0) / 2.0;
    let cov: f64 = rx
        .iter()
        .zip(&ry)
        .map(|(a, b)| (a - mean) * (b - mean))
        .sum();
    let var: f64 = rx.iter().map(|a| (a - mean).powi(2)).sum();
    cov / var
}

fn nataf() -> Problem {
    let system = products(vec![
        input("u", Uniform::new(1.0, 3.0).unwrap().into()),
        input("g", Gamma::new(2.0, 0.5).unwrap().into()),
    ]);
    correlated(system, RHO_S, CorrelationKind::Spearman)
}

#[test]
fn nataf_samples_have_the_given_rank_correlation() {
    let problem = nataf();
    let map = problem.input_map();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
    let n = 40_000;
    let (mut x, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let xi = [map.sample_germ(0, &mut rng), map.sample_germ(1, &mut rng)];
        let v = map.map(&xi);
        x.push(v[0]);
        y.push(v[1]);
    }
    // The sample Spearman ρ has standard error ≈ (1 − ρ²)·1.06/√n < 1/√n (Fieller et al. 1957).
    let rho = spearman(&x, &y);
    let se = 1.0 / (n as f64).sqrt();
    assert!(
        (rho - RHO_S).abs() <= MC_STANDARD_ERRORS * se,
        "Spearman {rho} vs {RHO_S}"
    );
    // Marginals: u uniform on [1, 3] (mean 2), g gamma (mean 1).
    let mx = x.iter().sum::<f64>() / n as f64;
    assert!((mx - 2.0).abs() < MC_STANDARD_ERRORS * (1.0 / 3f64.sqrt()) / (n as f64).sqrt());
    assert!(x.iter().all(|v| (1.0..=3.0).contains(v)) && y.iter().all(|v| *v > 0.0));
}

#[test]
fn nataf_collocation_agrees_with_monte_carlo_and_galerkin_is_flagged() {
    let problem = nataf();
    assert!(!problem.input_map().is_linear());
    let c = Collocation::new(10).run(&problem).unwrap();
    let cs = c.pce.statistics();
    let mc = monte_carlo(&problem, 200_000, Sampling::Random, 2);
    for s in 0..3 {
        let (m, _) = end(&cs, s);
        let (mm, se) = (mc[3 * s], mc[3 * s + 2]);
        assert!(
            (m - mm).abs() <= 3.0 * se,
            "state {s}: collocation {m} vs Monte Carlo {mm} ± {se}"
        );
    }
    // The products' mean is not that of independent inputs (E[u]E[g] = 2).
    assert!(end(&cs, 2).0 - 2.0 > 10.0 * mc[8]);
    let solution = gpcsim::method::StochasticGalerkin::new(4)
        .with_checks(gpcsim::method::Checks {
            estimate: false,
            ..Default::default()
        })
        .solve(&problem, &mut |_: Progress| {})
        .unwrap();
    assert!(!solution.exactness.exact);
    assert!(solution.exactness.approximations[0].contains("u, g"));
    // Projected, yet close: the transforms are smooth.
    let (gm, _) = solution.at_end(2);
    assert!((gm - end(&cs, 2).0).abs() < 1e-3, "{gm}");
}

/// Φ(z) = 1/2 + ∫₀ᶻ φ, by a 40-point Gauss–Legendre rule on [0, z]: independent of the
/// library's Φ, and exact to rounding for the entire integrand on |z| ≤ 5.
fn phi(z: f64) -> f64 {
    let rule = GaussRule::new(Family::Legendre, 40).unwrap();
    let density = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
    0.5 + z * rule.integrate(|s| density(0.5 * z * (1.0 + s)))
}

#[test]
fn hermite_germ_on_uniform_equals_direct_quadrature() {
    let (low, high) = (2.0, 5.0);
    let mut system = products(vec![
        input("u", Uniform::new(low, high).unwrap().into()),
        input("v", Normal::new(0.0, 1.0).unwrap().into()),
    ]);
    system.rates.truncate(1);
    system.initial.truncate(1);
    system.states.truncate(1);
    let map = InputMap::new(&system.inputs, &[Germ::Hermite], None).unwrap();
    let problem = Problem::with_input_map(system, map).unwrap();
    let degree = 8;
    let c = Collocation::new(degree).run(&problem).unwrap();
    // Direct: y(1) = u = low + (high − low) Φ(ξ), on the (p + 1)-point Gauss–Hermite rule,
    // projected on the orthonormal Hermite polynomials Heₖ/√k!.
    let rule = GaussRule::new(Family::Hermite, degree + 1).unwrap();
    let mut coefficients = vec![0.0; degree + 1];
    for (&x, &w) in rule.nodes.iter().zip(&rule.weights) {
        let f = low + (high - low) * phi(x);
        let (mut h0, mut h1) = (1.0, x);
        let mut factorial = 1.0;
        coefficients[0] += w * f;
        for (k, c) in coefficients.iter_mut().enumerate().skip(1) {
            factorial *= k as f64;
            *c += w * f * h1 / factorial.sqrt();
            (h0, h1) = (h1, x * h1 - k as f64 * h0);
        }
    }
    let pce = c.pce.at(c.pce.len() - 1);
    let got = pce.coefficients(0);
    let mean = coefficients[0];
    let std = coefficients[1..].iter().map(|c| c * c).sum::<f64>().sqrt();
    close(got[0], mean, "mean");
    close(pce.std(0), std, "std");
    // The truth: u is uniform, mean (low + high)/2, std (high − low)/√12, approached in p.
    close(mean, (low + high) / 2.0, "mean is exact by symmetry");
    assert!(
        (std - (high - low) / 12f64.sqrt()).abs() < 1e-3 * std,
        "{std}"
    );

    let solution = gpcsim::method::StochasticGalerkin::new(degree)
        .with_checks(gpcsim::method::Checks {
            estimate: false,
            ..Default::default()
        })
        .solve(&problem, &mut |_: Progress| {})
        .unwrap();
    assert!(!solution.exactness.exact);
    let (gm, gs) = solution.at_end(0);
    close(gm, mean, "galerkin mean");
    // Galerkin projects u by a finer rule (2(p + 1) + 1 points): its degree-p truncation has
    // at most the whole variance (Bessel), and is as close to it as collocation's.
    let truth = (high - low) / 12f64.sqrt();
    assert!(
        gs <= truth && truth - gs <= truth - std + 1e-12,
        "galerkin std {gs} vs {truth}"
    );
}

#[test]
fn a_map_over_other_inputs_is_refused() {
    let system = products(vec![
        input("a", Normal::new(0.0, 1.0).unwrap().into()),
        input("b", Normal::new(0.0, 1.0).unwrap().into()),
    ]);
    let mut other = system.inputs.clone();
    other[1].distribution = Normal::new(0.0, 2.0).unwrap().into();
    let map = InputMap::new(&other, &[], None).unwrap();
    assert!(matches!(
        Problem::with_input_map(system, map),
        Err(gpcsim::system::SystemError::InputMapMismatch { map: 2, inputs: 2 })
    ));
}
