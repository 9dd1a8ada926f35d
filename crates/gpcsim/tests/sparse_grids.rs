//! Nested 1-D rules, Smolyak grids on them and the dimension-adaptive grid, against closed-form
//! moments and Genz's integrals (see `gpcsim::quadrature::{nested, smolyak, adaptive, genz}`).

use gpcsim::family::Family;
use gpcsim::quadrature::adaptive::{AdaptiveOptions, Stop, adaptive_smolyak};
use gpcsim::quadrature::genz::{Genz, GenzKind, genz_row};
use gpcsim::quadrature::nested::{GENZ_KEISTER_DEGREES, RuleKind, SparseGridError, rule_1d};
use gpcsim::quadrature::smolyak::{grid_degree, smolyak_rule, sparse_rule};
use gpcsim::quadrature::{GaussRule, TensorRule};
use std::convert::Infallible;

/// Exact moments in floating point: sums of up to ~2000 terms of size ≤ 1 (uniform) — a few
/// hundred ulps.
const UNIFORM_MOMENT: f64 = 1e-13;
/// Gaussian moments E[ξᵏ] = (k − 1)!! up to k = 50 (≈ 6·10³¹), relative: the nodes reach ±9
/// and the weights come from a 35 × 35 moment system (condition ≈ 10³); 10⁻¹⁰ leaves room.
const GAUSSIAN_MOMENT: f64 = 1e-10;
/// Leja rules: weights from a moment system whose condition grows with n; at 25 points it
/// stays below 10⁵, so 10⁻¹⁰ relative to the largest |moment term|.
const LEJA_MOMENT: f64 = 1e-10;
/// Genz's accuracy target of the issue.
const TARGET: f64 = 1e-6;

/// E[ξᵏ] for U(−1, 1).
fn uniform_moment(k: usize) -> f64 {
    if k % 2 == 1 {
        0.0
    } else {
        1.0 / (k + 1) as f64
    }
}

/// E[ξᵏ] for N(0, 1).
fn normal_moment(k: usize) -> f64 {
    if k % 2 == 1 {
        0.0
    } else {
        (1..k).step_by(2).map(|j| j as f64).product()
    }
}

#[test]
fn clenshaw_curtis_and_fejer_are_exact_to_their_degree_and_no_further() {
    for kind in [RuleKind::ClenshawCurtis, RuleKind::Fejer] {
        for level in 1..=9 {
            let rule = rule_1d(kind, &Family::Legendre, level).unwrap();
            let m = rule.len();
            assert_eq!(m, kind.points(level));
            assert_eq!(kind.exact_degree(level), m, "odd m: degree m");
            for k in 0..=m {
                let got = rule.integrate(|x| x.powi(k as i32));
                assert!(
                    (got - uniform_moment(k)).abs() < UNIFORM_MOMENT,
                    "{kind} level {level}, degree {k}: {got}"
                );
            }
            // Degree m + 1 (even) is not integrated exactly: the degree is sharp (the miss
            // shrinks fast with m, so this is checked on the small rules).
            let miss = rule.integrate(|x| x.powi(m as i32 + 1)) - uniform_moment(m + 1);
            if level <= 4 {
                assert!(miss.abs() > 1e-10, "{kind} level {level}: {miss}");
            }
            assert!(rule.weights.iter().all(|&w| w > 0.0));
        }
    }
    // Simpson's rule and the 5-point Clenshaw–Curtis rule in closed form (weights for dx/2).
    let cc5 = rule_1d(RuleKind::ClenshawCurtis, &Family::Legendre, 3).unwrap();
    let half = std::f64::consts::FRAC_1_SQRT_2;
    for (x, e) in cc5.nodes.iter().zip([-1.0, -half, 0.0, half, 1.0]) {
        assert!((x - e).abs() <= f64::EPSILON, "{x} vs {e}");
    }
    let expected = [1.0 / 30.0, 4.0 / 15.0, 2.0 / 5.0, 4.0 / 15.0, 1.0 / 30.0];
    for (w, e) in cc5.weights.iter().zip(expected) {
        assert!((w - e).abs() < 1e-15, "{w} vs {e}");
    }
}

#[test]
fn genz_keister_rules_are_exact_to_their_published_degrees() {
    for level in 1..=5 {
        let rule = rule_1d(RuleKind::GenzKeister, &Family::Hermite, level).unwrap();
        assert_eq!(rule.len(), [1, 3, 9, 19, 35][level - 1]);
        let degree = GENZ_KEISTER_DEGREES[level - 1];
        for k in 0..=degree {
            let got = rule.integrate(|x| x.powi(k as i32));
            let exact = normal_moment(k);
            // Relative to the size of the terms, Σ|w||x|ᵏ (odd moments cancel to 0).
            let size = rule
                .nodes
                .iter()
                .zip(&rule.weights)
                .map(|(x, w)| (w * x.powi(k as i32)).abs())
                .sum::<f64>();
            assert!(
                (got - exact).abs() <= GAUSSIAN_MOMENT * size.max(1.0),
                "level {level}, degree {k}: {got} vs {exact}"
            );
        }
        // The next even degree is not exact (its miss, 6·10⁻⁸ relative at level 5, is well above
        // the rounding allowed above).
        let k = degree + 1;
        let miss = (rule.integrate(|x| x.powi(k as i32)) - normal_moment(k)) / normal_moment(k);
        assert!(
            miss.abs() > 10.0 * GAUSSIAN_MOMENT,
            "level {level}: degree {k} relative miss {miss}"
        );
    }
    // Level 2 is the 3-point Gauss–Hermite rule: 0, ±√3 with weights 2/3, 1/6.
    let three = rule_1d(RuleKind::GenzKeister, &Family::Hermite, 2).unwrap();
    let gauss = GaussRule::new(Family::Hermite, 3).unwrap();
    for (a, b) in three.nodes.iter().zip(&gauss.nodes) {
        assert!((a - b).abs() < 1e-14);
    }
    assert!((three.weights[1] - 2.0 / 3.0).abs() < 1e-14);
}

#[test]
fn leja_weights_sum_to_one_and_integrate_degree_below_n() {
    let families = [
        Family::Legendre,
        Family::Hermite,
        Family::laguerre(1.5).unwrap(),
        Family::jacobi(0.5, 2.0).unwrap(),
    ];
    for family in families {
        // Exact moments from a Gauss rule of the family (degree 2·30 − 1).
        let gauss = GaussRule::new(family, 30).unwrap();
        for level in [1, 2, 5, 12, 25] {
            let rule = rule_1d(RuleKind::Leja, &family, level).unwrap();
            assert_eq!(rule.len(), level);
            let sum: f64 = rule.weights.iter().sum();
            assert!((sum - 1.0).abs() < LEJA_MOMENT, "{family:?} {level}: {sum}");
            for k in 0..level {
                let exact = gauss.integrate(|x| x.powi(k as i32));
                let got = rule.integrate(|x| x.powi(k as i32));
                let size = gauss.integrate(|x| x.abs().powi(k as i32)).max(1.0);
                assert!(
                    (got - exact).abs() < LEJA_MOMENT * size,
                    "{family:?} level {level}, degree {k}: {got} vs {exact}"
                );
            }
        }
    }
}

#[test]
fn nested_rules_contain_the_previous_level_bit_for_bit() {
    let cases = [
        (RuleKind::ClenshawCurtis, Family::Legendre, 10),
        (RuleKind::Fejer, Family::Legendre, 9),
        (RuleKind::GenzKeister, Family::Hermite, 5),
        (RuleKind::Leja, Family::Hermite, 20),
        (RuleKind::Leja, Family::Legendre, 20),
    ];
    for (kind, family, top) in cases {
        assert!(kind.is_nested());
        for level in 1..top {
            let lower = rule_1d(kind, &family, level).unwrap();
            let upper = rule_1d(kind, &family, level + 1).unwrap();
            let bits: std::collections::HashSet<u64> =
                upper.nodes.iter().map(|x| x.to_bits()).collect();
            assert!(
                lower.nodes.iter().all(|x| bits.contains(&x.to_bits())),
                "{kind} level {level}"
            );
        }
    }
    // Gauss rules are not nested: the 2-point nodes are not among the 3-point ones.
    let g2 = rule_1d(RuleKind::Gauss, &Family::Legendre, 2).unwrap();
    let g3 = rule_1d(RuleKind::Gauss, &Family::Legendre, 3).unwrap();
    assert!(!g3.nodes.contains(&g2.nodes[0]));
}

/// Σ w · Π ξᵢ^kᵢ.
fn monomial(rule: &TensorRule, k: &[usize]) -> f64 {
    (0..rule.len())
        .map(|q| {
            let x = rule.node(q);
            rule.weights[q]
                * k.iter()
                    .zip(x)
                    .map(|(&e, v)| v.powi(e as i32))
                    .product::<f64>()
        })
        .sum()
}

/// Every exponent vector of total degree ≤ `degree` in `d` dimensions.
fn exponents(d: usize, degree: usize) -> Vec<Vec<usize>> {
    let mut out = vec![vec![]];
    for _ in 0..d {
        out = out
            .into_iter()
            .flat_map(|k: Vec<usize>| {
                let used: usize = k.iter().sum();
                (0..=degree - used).map(move |e| {
                    let mut k = k.clone();
                    k.push(e);
                    k
                })
            })
            .collect();
    }
    out
}

#[test]
fn nested_smolyak_grids_are_exact_to_their_total_degree() {
    type Moment = fn(usize) -> f64;
    let cases: [(RuleKind, Family, Moment); 4] = [
        (RuleKind::ClenshawCurtis, Family::Legendre, uniform_moment),
        (RuleKind::Fejer, Family::Legendre, uniform_moment),
        (RuleKind::GenzKeister, Family::Hermite, normal_moment),
        (RuleKind::Leja, Family::Hermite, normal_moment),
    ];
    for (kind, family, moment) in cases {
        for level in 0..=4 {
            let rule = sparse_rule(&[family; 3], kind, level, usize::MAX).unwrap();
            let degree = grid_degree(kind, level);
            for k in exponents(3, degree) {
                let exact: f64 = k.iter().map(|&e| moment(e)).product();
                let got = monomial(&rule, &k);
                assert!(
                    (got - exact).abs() < 1e-11 * exact.abs().max(1.0),
                    "{kind} level {level}, exponents {k:?}: {got} vs {exact}"
                );
            }
        }
    }
    // Gauss is today's grid, node for node.
    let fams = [Family::Hermite, Family::Legendre, Family::Legendre];
    assert_eq!(
        sparse_rule(&fams, RuleKind::Gauss, 3, usize::MAX).unwrap(),
        smolyak_rule(&fams, 3, usize::MAX).unwrap()
    );
    // Node counts of the CC grids (Novak & Ritter 1996; Gerstner & Griebel 1998, Table 1:
    // d = 4 at levels 1–3: 9, 41, 137).
    let count = |d: usize, l: usize| {
        sparse_rule(
            &vec![Family::Legendre; d],
            RuleKind::ClenshawCurtis,
            l,
            usize::MAX,
        )
        .unwrap()
        .len()
    };
    assert_eq!([count(4, 1), count(4, 2), count(4, 3)], [9, 41, 137]);
}

fn genz_f(genz: &Genz) -> impl FnMut(&[f64], usize) -> Result<Vec<Vec<f64>>, Infallible> + '_ {
    move |x, d| Ok(x.chunks(d).map(|p| vec![genz.value_standard(p)]).collect())
}

#[test]
fn adaptive_grid_agrees_with_its_own_rule_and_respects_the_budget() {
    let genz = Genz::new(
        GenzKind::ProductPeak,
        (0..6).map(|i| 2f64.powi(-i)).collect(),
    );
    let fams = [Family::Legendre; 6];
    let options = AdaptiveOptions::new(1e-8, 20_000).unwrap();
    let grid = adaptive_smolyak(&fams, RuleKind::ClenshawCurtis, &options, genz_f(&genz)).unwrap();
    assert_eq!(grid.stop, Stop::Converged);
    // Second method: the combination rule of the final index set, summed directly.
    let direct: f64 = grid
        .values
        .iter()
        .zip(&grid.rule.weights)
        .map(|(v, w)| w * v[0])
        .sum();
    assert!((direct - grid.estimate[0]).abs() < 1e-12 * direct.abs());
    assert_eq!(grid.rule.len(), grid.values.len());
    assert!(grid.evaluations >= grid.rule.len());
    let exact = genz.exact();
    assert!(((grid.estimate[0] - exact) / exact).abs() < 1e-7);
    // Same options, same grid.
    let again = adaptive_smolyak(&fams, RuleKind::ClenshawCurtis, &options, genz_f(&genz)).unwrap();
    assert_eq!(again, grid);
    // A small budget stops it early, within the budget.
    let small = AdaptiveOptions::new(1e-12, 50).unwrap();
    let cut = adaptive_smolyak(&fams, RuleKind::ClenshawCurtis, &small, genz_f(&genz)).unwrap();
    assert_eq!(cut.stop, Stop::Budget);
    assert!(cut.evaluations <= 50 && cut.evaluations > 1);
    // Normal inputs on Genz–Keister: E[exp(ξ₀/2 + ξ₁/8)] = exp((1/4 + 1/64)/2).
    let f = |x: &[f64], d: usize| -> Result<Vec<Vec<f64>>, Infallible> {
        Ok(x.chunks(d)
            .map(|p| vec![(0.5 * p[0] + 0.125 * p[1]).exp()])
            .collect())
    };
    let options = AdaptiveOptions::new(1e-10, 5_000).unwrap();
    let gk = adaptive_smolyak(&[Family::Hermite; 2], RuleKind::GenzKeister, &options, f).unwrap();
    let exact = ((0.25 + 1.0 / 64.0) / 2.0f64).exp();
    assert!((gk.estimate[0] - exact).abs() < 1e-9, "{}", gk.estimate[0]);
}

#[test]
fn genz_targets_on_the_anisotropic_gaussian_in_eight_dimensions() {
    let genz = Genz::new(GenzKind::Gaussian, (0..8).map(|i| 2f64.powi(-i)).collect());
    let row = genz_row(&genz, TARGET, 1_000_000).unwrap();
    let tensor = row.tensor_gauss.unwrap() as f64;
    let gauss = row.gauss_smolyak.unwrap() as f64;
    let nested = row.nested_smolyak.unwrap() as f64;
    let adaptive = row.adaptive.unwrap() as f64;
    assert!(nested * 3.0 <= tensor, "{row:?}");
    assert!(nested * 1.5 <= gauss, "{row:?}");
    assert!(adaptive < nested, "{row:?}");
}

/// The README's full table (minutes in a debug build): run with `--ignored`, or see
/// `cargo run --release -p gpcsim --example genz`.
#[test]
#[ignore]
fn genz_targets_in_eight_dimensions() {
    for kind in [GenzKind::ProductPeak, GenzKind::Gaussian] {
        let genz = Genz::new(kind, vec![1.0; 8]);
        let row = genz_row(&genz, TARGET, 2_000_000).unwrap();
        let nested = row.nested_smolyak.unwrap() as f64;
        assert!(nested * 3.0 <= row.tensor_gauss.unwrap() as f64, "{row:?}");
        assert!(nested * 1.5 <= row.gauss_smolyak.unwrap() as f64, "{row:?}");
    }
}

#[test]
fn bad_input_is_refused_with_one_line_errors() {
    let err = "simpson".parse::<RuleKind>().unwrap_err();
    assert_eq!(
        err.to_string(),
        "unknown rule 'simpson': use gauss, clenshaw-curtis, fejer, genz-keister or leja"
    );
    assert_eq!(
        "genz-keister".parse::<RuleKind>().unwrap(),
        RuleKind::GenzKeister
    );
    let err = sparse_rule(
        &[Family::Legendre, Family::Hermite],
        RuleKind::ClenshawCurtis,
        2,
        1000,
    )
    .unwrap_err();
    assert!(matches!(err, SparseGridError::Unsupported { .. }));
    assert_eq!(
        err.to_string(),
        "the clenshaw-curtis rule is for uniform (Legendre) inputs, not for Hermite"
    );
    assert!(matches!(
        rule_1d(RuleKind::GenzKeister, &Family::Legendre, 1),
        Err(SparseGridError::Unsupported { .. })
    ));
    assert!(matches!(
        rule_1d(RuleKind::GenzKeister, &Family::Hermite, 6),
        Err(SparseGridError::LevelTooHigh { max: 5, .. })
    ));
    assert!(matches!(
        sparse_rule(&[Family::Hermite; 2], RuleKind::GenzKeister, 5, 1000),
        Err(SparseGridError::LevelTooHigh { .. })
    ));
    for tolerance in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            AdaptiveOptions::new(tolerance, 10),
            Err(SparseGridError::BadTolerance { .. })
        ));
    }
    assert_eq!(
        AdaptiveOptions::new(1e-3, 0).unwrap_err(),
        SparseGridError::ZeroBudget
    );
    // Too many nodes: refused before building.
    assert!(matches!(
        sparse_rule(&[Family::Legendre; 10], RuleKind::ClenshawCurtis, 8, 1000),
        Err(SparseGridError::Quadrature(_))
    ));
}

#[test]
fn collocation_on_nested_grids() {
    use gpcsim::collocation::{Collocation, CollocationError};
    use gpcsim::integrate::SolverSettings;
    use gpcsim::system::Problem;
    let settings = SolverSettings::default().with_record_every(1000).unwrap();
    // E[y(1)] of the Euler solution of dy/dt = −k y, k ~ U(0, 1) (see test_models).
    let problem = gpcsim::test_models::decay_uniform();
    let dt: f64 = 1e-3;
    let exact = (1.0 - (1.0 - dt).powf(1.0 / dt + 1.0)) / (dt * (1.0 / dt + 1.0));
    for rule in [RuleKind::ClenshawCurtis, RuleKind::Fejer, RuleKind::Leja] {
        let level = if rule == RuleKind::Leja { 12 } else { 5 };
        let run = Collocation::sparse(4, rule, level)
            .with_settings(settings)
            .run(&problem)
            .unwrap();
        let last = run.pce.len() - 1;
        assert_eq!(run.nodes, rule.points(level + 1));
        // The 1-D rule of ≥ 12 points resolves (1 − k dt)^1000 (≈ e^(−k)) to 1e-9.
        assert!((run.pce.mean(last, 0) - exact).abs() < 1e-9, "{rule}");
    }
    // Too low a level for the degree is refused, as for Gauss Smolyak.
    let err = Collocation::sparse(4, RuleKind::ClenshawCurtis, 3)
        .run(&problem)
        .unwrap_err();
    assert!(
        matches!(err, CollocationError::SparseLevelTooLow { needed: 4, .. }),
        "{err}"
    );
    // A normal input has no Clenshaw–Curtis rule; Genz–Keister works.
    let normal = Problem::new(gpcsim::test_models::decay_normal(1.0, 1e-2)).unwrap();
    let err = Collocation::sparse(2, RuleKind::ClenshawCurtis, 3)
        .run(&normal)
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "the clenshaw-curtis rule is for uniform (Legendre) inputs, not for Hermite"
    );
    let gk = Collocation::sparse(2, RuleKind::GenzKeister, 3)
        .with_settings(SolverSettings::default().with_record_every(200).unwrap())
        .run(&normal)
        .unwrap();
    let gauss = Collocation::tensor(2, 10)
        .with_settings(SolverSettings::default().with_record_every(200).unwrap())
        .run(&normal)
        .unwrap();
    let last = gk.pce.len() - 1;
    assert_eq!(gk.nodes, 19);
    assert!((gk.pce.mean(last, 0) - gauss.pce.mean(last, 0)).abs() < 1e-12);
}

#[test]
fn nested_sparse_designs() {
    use gpcsim::design::{DesignError, DesignKind, DesignSize, generate};
    use gpcsim::distribution::{Distribution, Normal, Uniform};
    let uniform: Vec<Distribution> = vec![
        Uniform::new(0.0, 2.0).unwrap().into(),
        Uniform::new(-1.0, 1.0).unwrap().into(),
    ];
    let kind = DesignKind::NestedSmolyak(RuleKind::ClenshawCurtis);
    let design = generate(&uniform, kind, DesignSize::Level(2), 0).unwrap();
    assert_eq!(design.len(), 13);
    let w = design.weights().unwrap();
    // Exact to total degree 5: E[x₀² x₁²] = (4/3)(1/3) for x₀ ~ U(0, 2), x₁ ~ U(−1, 1).
    let e: f64 = (0..design.len())
        .map(|i| w[i] * design.point(i)[0].powi(2) * design.point(i)[1].powi(2))
        .sum();
    assert!((e - 4.0 / 9.0).abs() < 1e-14, "{e}");
    assert_eq!(kind.to_string(), "smolyak-clenshaw-curtis");
    let normal: Vec<Distribution> = vec![Normal::new(1.0, 0.1).unwrap().into()];
    assert!(matches!(
        generate(&normal, kind, DesignSize::Level(2), 0),
        Err(DesignError::SparseGrid(SparseGridError::Unsupported { .. }))
    ));
    let gk = DesignKind::NestedSmolyak(RuleKind::GenzKeister);
    assert_eq!(
        generate(&normal, gk, DesignSize::Level(2), 0)
            .unwrap()
            .len(),
        9
    );
    assert!(matches!(
        generate(&normal, gk, DesignSize::Samples(9), 0),
        Err(DesignError::WrongSize { .. })
    ));
}

#[test]
fn adaptive_collocation_of_an_ode_model() {
    use gpcsim::collocation::Collocation;
    use gpcsim::integrate::SolverSettings;
    use gpcsim::system::Problem;
    let settings = SolverSettings::default().with_record_every(1000).unwrap();
    let problem = gpcsim::test_models::decay_uniform();
    let dt: f64 = 1e-3;
    let exact = (1.0 - (1.0 - dt).powf(1.0 / dt + 1.0)) / (dt * (1.0 / dt + 1.0));
    let options = AdaptiveOptions::new(1e-11, 200).unwrap();
    let run = Collocation::new(4)
        .with_settings(settings)
        .run_adaptive(&problem, RuleKind::ClenshawCurtis, &options)
        .unwrap();
    assert_eq!(run.stop, Stop::Converged);
    let last = run.result.pce.len() - 1;
    assert!((run.result.pce.mean(last, 0) - exact).abs() < 1e-9);
    // Normal input on Genz–Keister against a 10-point tensor Gauss–Hermite projection.
    let normal = Problem::new(gpcsim::test_models::decay_normal(1.0, 1e-2)).unwrap();
    let settings = SolverSettings::default().with_record_every(200).unwrap();
    let options = AdaptiveOptions::new(1e-12, 100).unwrap();
    let gk = Collocation::new(2)
        .with_settings(settings)
        .run_adaptive(&normal, RuleKind::GenzKeister, &options)
        .unwrap();
    let gauss = Collocation::tensor(2, 19)
        .with_settings(settings)
        .run(&normal)
        .unwrap();
    let last = gk.result.pce.len() - 1;
    assert!((gk.result.pce.mean(last, 0) - gauss.pce.mean(last, 0)).abs() < 1e-12);
    assert!(gk.result.nodes <= 35);
    // A budget of 3 stops before the 5-point level.
    let tight = AdaptiveOptions::new(1e-12, 3).unwrap();
    let cut = Collocation::new(2)
        .run_adaptive(&problem, RuleKind::ClenshawCurtis, &tight)
        .unwrap();
    assert_eq!((cut.stop, cut.result.nodes), (Stop::Budget, 3));
}
