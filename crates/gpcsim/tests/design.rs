//! Designs against their defining properties: LHS strata, Sobol' dyadic balance, Gauss
//! exactness, reproducibility by seed, and the refusals.

use gpcsim::design::{DesignError, DesignKind, DesignSize, MAX_VALUES, generate};
use gpcsim::distribution::{Beta, Distribution, Gamma, Normal, Uniform};
use gpcsim::tolerance::EXACT_RELATIVE;

fn inputs() -> Vec<Distribution> {
    vec![
        Normal::new(1.0, 0.5).unwrap().into(),
        Uniform::new(-2.0, 4.0).unwrap().into(),
        Gamma::new(2.0, 3.0).unwrap().into(),
        Beta::new(2.0, 5.0, 0.0, 10.0).unwrap().into(),
    ]
}

/// The stratum `⌊N F(x)⌋` of every coordinate of input `j`, sorted.
fn strata(design: &gpcsim::design::Design, j: usize, d: &Distribution, n: usize) -> Vec<usize> {
    let mut s: Vec<usize> = (0..design.len())
        .map(|i| ((d.cdf(design.point(i)[j]) * n as f64).floor() as usize).min(n - 1))
        .collect();
    s.sort_unstable();
    s
}

#[test]
fn latin_hypercube_has_one_point_per_stratum_per_input() {
    let inputs = inputs();
    for n in [1, 7, 100, 1000] {
        let design = generate(
            &inputs,
            DesignKind::LatinHypercube,
            DesignSize::Samples(n),
            42,
        )
        .unwrap();
        assert_eq!((design.len(), design.dims()), (n, 4));
        assert!(design.weights().is_none());
        for (j, d) in inputs.iter().enumerate() {
            // The CDF round trip of the quantile may land a point a few ulps across a stratum
            // boundary; the uniform input has an exact CDF, the others are checked by counts.
            let s = strata(&design, j, d, n);
            let distinct = {
                let mut t = s.clone();
                t.dedup();
                t.len()
            };
            assert!(distinct + 1 >= n, "input {j}, n {n}: {distinct} strata");
        }
        assert_eq!(
            strata(&design, 1, &inputs[1], n),
            (0..n).collect::<Vec<_>>()
        );
    }
}

#[test]
fn sobol_first_power_of_two_points_fill_every_dyadic_interval_once() {
    let u: Vec<Distribution> = vec![Uniform::new(0.0, 1.0).unwrap().into(); 6];
    for seed in [0, 1, 99] {
        let design = generate(&u, DesignKind::Sobol, DesignSize::Samples(1 << 12), seed).unwrap();
        for k in [1usize, 4, 8, 12] {
            let n = 1 << k;
            for j in 0..6 {
                let mut cells: Vec<usize> = (0..n)
                    .map(|i| (design.point(i)[j] * n as f64).floor() as usize)
                    .collect();
                cells.sort_unstable();
                assert_eq!(
                    cells,
                    (0..n).collect::<Vec<_>>(),
                    "seed {seed}, 2^{k}, dim {j}"
                );
            }
        }
    }
}

#[test]
fn same_seed_same_design_other_seed_other_design() {
    let inputs = inputs();
    for kind in [
        DesignKind::Random,
        DesignKind::LatinHypercube,
        DesignKind::Sobol,
    ] {
        let a = generate(&inputs, kind, DesignSize::Samples(64), 5).unwrap();
        let b = generate(&inputs, kind, DesignSize::Samples(64), 5).unwrap();
        let c = generate(&inputs, kind, DesignSize::Samples(64), 6).unwrap();
        assert_eq!(a, b, "{kind}");
        assert_ne!(a.points(), c.points(), "{kind}");
        assert_eq!(a.kind(), kind);
    }
}

#[test]
fn sobol_beyond_one_sequence_stays_in_the_support() {
    let u: Vec<Distribution> = vec![Uniform::new(0.0, 1.0).unwrap().into(); 2];
    let design = generate(
        &u,
        DesignKind::Sobol,
        DesignSize::Samples((1 << 16) + 10),
        3,
    )
    .unwrap();
    assert!(design.points().iter().all(|&x| x > 0.0 && x < 1.0));
    // The second block is an independent scramble, not a copy of the first.
    assert_ne!(design.point(1 << 16), design.point(0));
}

#[test]
fn random_design_mean_is_within_standard_errors() {
    let inputs = inputs();
    let n = 20_000;
    let design = generate(&inputs, DesignKind::Random, DesignSize::Samples(n), 11).unwrap();
    for (j, d) in inputs.iter().enumerate() {
        let mean = (0..n).map(|i| design.point(i)[j]).sum::<f64>() / n as f64;
        let se = (d.variance() / n as f64).sqrt();
        assert!(
            (mean - d.mean()).abs() < gpcsim::tolerance::MC_STANDARD_ERRORS * se,
            "input {j}: {mean} vs {}",
            d.mean()
        );
    }
}

/// E[x^k] of each input in closed form, for k ≤ 4.
fn raw_moment(d: &Distribution, k: i32) -> f64 {
    match d {
        Distribution::Normal(n) => {
            let (m, s) = (n.mean(), n.std());
            match k {
                1 => m,
                2 => m * m + s * s,
                3 => m.powi(3) + 3.0 * m * s * s,
                _ => m.powi(4) + 6.0 * m * m * s * s + 3.0 * s.powi(4),
            }
        }
        Distribution::Uniform(u) => {
            (u.high().powi(k + 1) - u.low().powi(k + 1)) / ((k + 1) as f64 * (u.high() - u.low()))
        }
        Distribution::Gamma(g) => {
            // θ^k Γ(k + s)/Γ(s) = θ^k s (s+1) … (s+k−1)
            (0..k).fold(1.0, |acc, i| acc * (g.shape() + i as f64)) * g.scale().powi(k)
        }
        Distribution::Beta(b) => {
            // On [0, 10] with low = 0: 10^k Π (α + i)/(α + β + i).
            let (a, bb) = (b.alpha(), b.beta());
            (0..k).fold(1.0, |acc, i| acc * (a + i as f64) / (a + bb + i as f64))
                * (b.high() - b.low()).powi(k)
        }
        other => unreachable!("inputs() holds only Askey inputs, not {}", other.describe()),
    }
}

#[test]
fn gauss_design_integrates_degree_two_n_minus_one_exactly() {
    let inputs = inputs();
    let n = 2; // exact up to degree 3 per input
    let design = generate(&inputs, DesignKind::Gauss, DesignSize::PointsPerInput(n), 0).unwrap();
    assert_eq!(design.len(), 16);
    let w = design.weights().unwrap();
    assert!((w.iter().sum::<f64>() - 1.0).abs() < EXACT_RELATIVE);
    // E[x₀³ x₁² x₂³ x₃] = product of the one-dimensional moments (independent inputs).
    let powers = [3, 2, 3, 1];
    let exact: f64 = inputs
        .iter()
        .zip(powers)
        .map(|(d, k)| raw_moment(d, k))
        .product();
    let quad: f64 = (0..design.len())
        .map(|i| {
            let x = design.point(i);
            w[i] * powers
                .iter()
                .enumerate()
                .map(|(j, &k)| x[j].powi(k))
                .product::<f64>()
        })
        .sum();
    assert!(
        (quad - exact).abs() < 1e3 * EXACT_RELATIVE * exact.abs(),
        "{quad} vs {exact}"
    );
    // Degree 2n = 4 in the normal input is not integrated exactly by 2 points.
    let quad4: f64 = (0..design.len())
        .map(|i| w[i] * design.point(i)[0].powi(4))
        .sum();
    assert!((quad4 - raw_moment(&inputs[0], 4)).abs() > 1e-3);
}

#[test]
fn smolyak_design_has_weights_summing_to_one_and_integrates_total_degree_three() {
    let inputs = inputs();
    let design = generate(&inputs, DesignKind::Smolyak, DesignSize::Level(1), 0).unwrap();
    let w = design.weights().unwrap();
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e3 * EXACT_RELATIVE);
    // Level 1: exact for total degree ≤ 3, e.g. x₀ x₁ x₃ and x₂³.
    let e = |f: &dyn Fn(&[f64]) -> f64| -> f64 {
        (0..design.len()).map(|i| w[i] * f(design.point(i))).sum()
    };
    let exact = raw_moment(&inputs[0], 1) * raw_moment(&inputs[1], 1) * raw_moment(&inputs[3], 1);
    assert!((e(&|x| x[0] * x[1] * x[3]) - exact).abs() < 1e-9 * exact.abs());
    let exact3 = raw_moment(&inputs[2], 3);
    assert!((e(&|x| x[2].powi(3)) - exact3).abs() < 1e-9 * exact3);
}

#[test]
fn wrong_sizes_zero_points_and_huge_designs_are_refused() {
    let inputs = inputs();
    let cases = [
        (DesignKind::Gauss, DesignSize::Samples(10)),
        (DesignKind::Smolyak, DesignSize::PointsPerInput(3)),
        (DesignKind::Random, DesignSize::Level(2)),
        (DesignKind::Sobol, DesignSize::PointsPerInput(2)),
        (DesignKind::LatinHypercube, DesignSize::Level(1)),
    ];
    for (kind, size) in cases {
        let e = generate(&inputs, kind, size, 0).unwrap_err();
        assert!(
            matches!(e, DesignError::WrongSize { .. }),
            "{kind} {size}: {e}"
        );
        assert!(e.to_string().contains(kind.name()), "{e}");
    }
    for (kind, size) in [
        (DesignKind::Random, DesignSize::Samples(0)),
        (DesignKind::Gauss, DesignSize::PointsPerInput(0)),
    ] {
        let e = generate(&inputs, kind, size, 0).unwrap_err();
        assert!(matches!(e, DesignError::Empty { .. }), "{e}");
    }
    let e = generate(&[], DesignKind::Random, DesignSize::Samples(3), 0).unwrap_err();
    assert!(matches!(e, DesignError::NoInputs));
    // Sizes that do not fit memory are refused from the closed form, instantly.
    let many: Vec<Distribution> = vec![Normal::new(0.0, 1.0).unwrap().into(); 40];
    for (kind, size) in [
        (DesignKind::Gauss, DesignSize::PointsPerInput(20)),
        (DesignKind::Smolyak, DesignSize::Level(1000)),
        (DesignKind::LatinHypercube, DesignSize::Samples(MAX_VALUES)),
    ] {
        let e = generate(&many, kind, size, 0).unwrap_err();
        assert!(matches!(e, DesignError::TooLarge { .. }), "{kind}: {e}");
    }
    let e = generate(
        &vec![inputs[0]; 300],
        DesignKind::Sobol,
        DesignSize::Samples(4),
        0,
    )
    .unwrap_err();
    assert!(matches!(e, DesignError::SobolDimensions { .. }), "{e}");
}
