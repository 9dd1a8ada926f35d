//! Distributions beyond Askey (aPC): Gauss rules of their computed families integrate the
//! physical moments E[Xᵏ], k ≤ 2n − 1, against closed forms; the Lanczos/Stieltjes path
//! recovers the Askey recurrences from their discretised measures; the inputs' pdf, cdf,
//! quantiles and samples agree with one another.

use gpcsim::distribution::{
    Distribution, DistributionError, Empirical, Exponential, LogNormal, Smoothing, Triangular,
    TruncatedNormal, Weibull,
};
use gpcsim::family::stieltjes::{lanczos, stieltjes};
use gpcsim::family::{Family, FamilyError};
use gpcsim::quadrature::{GaussRule, QuadratureError};
use rand::SeedableRng;

/// The accuracy target for moments of the computed rules (relative).
const MOMENT_RELATIVE: f64 = 1e-10;
/// The Askey recurrences recovered from their discretised measures (relative).
const RECOVERY: f64 = 1e-12;

/// Largest relative error of Σ wᵢ x(zᵢ)ᵏ against `truth(k)`, k ≤ 2n − 1, over n in `points`.
/// Relative to E[|X|ᵏ] (the rule's own) or (E[X²])^{k/2}, the larger, so that sign changes
/// (odd moments of a symmetric law are 0) do not divide by zero.
fn worst_moment_error(
    d: &Distribution,
    points: std::ops::RangeInclusive<usize>,
    truth: impl Fn(i32) -> f64,
) -> f64 {
    let mut worst = 0.0f64;
    for n in points {
        let rule =
            GaussRule::new(d.family(), n).unwrap_or_else(|e| panic!("{}: {e}", d.describe()));
        for k in 0..(2 * n as i32) {
            let value = rule.integrate(|z| d.from_standard(z).powi(k));
            // (E[X²])^{k/2} too: a one-point rule's |x| is no scale for a zero mean.
            let rms = (d.mean().powi(2) + d.variance()).sqrt();
            let scale = rule
                .integrate(|z| d.from_standard(z).abs().powi(k))
                .max(rms.powi(k));
            let err = (value - truth(k)).abs() / scale;
            worst = worst.max(err);
        }
    }
    worst
}

#[test]
fn lognormal_rules_integrate_moments() {
    for sigma in [0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0] {
        let mu = 0.3;
        let d: Distribution = LogNormal::new(mu, sigma).unwrap().into();
        let max = LogNormal::max_points(sigma);
        let truth = |k: i32| (k as f64 * mu + 0.5 * (k * k) as f64 * sigma * sigma).exp();
        let err = worst_moment_error(&d, 1..=max, truth);
        println!("lognormal sigma {sigma}: max points {max}, worst {err:e}");
        assert!(err < MOMENT_RELATIVE, "sigma {sigma}: {err:e}");
        // One point more is refused, naming the measure.
        let e = GaussRule::new(d.family(), max + 1).unwrap_err();
        assert!(
            matches!(
                e,
                QuadratureError::Family(FamilyError::TooManyPoints { .. })
            ),
            "{e}"
        );
        assert!(e.to_string().contains("lognormal"), "{e}");
    }
}

#[test]
fn exponential_rules_integrate_factorial_moments() {
    let rate = 2.5;
    let d: Distribution = Exponential::new(rate).unwrap().into();
    let truth = |k: i32| (1..=k).map(f64::from).product::<f64>() / rate.powi(k);
    let err = worst_moment_error(&d, 1..=40, truth);
    assert!(err < MOMENT_RELATIVE, "{err:e}");
}

#[test]
fn weibull_rules_integrate_gamma_moments() {
    for shape in [0.5, 0.8, 1.5, 2.0, 5.0] {
        let scale = 1.7;
        let d: Distribution = Weibull::new(shape, scale).unwrap().into();
        let max = Weibull::max_points(shape);
        let truth =
            |k: i32| scale.powi(k) * statrs::function::gamma::gamma(1.0 + f64::from(k) / shape);
        let err = worst_moment_error(&d, 1..=max, truth);
        println!("weibull shape {shape}: max points {max}, worst {err:e}");
        assert!(err < MOMENT_RELATIVE, "shape {shape}: {err:e}");
    }
}

#[test]
fn triangular_rules_integrate_moments() {
    // low = 0 keeps every term of the closed form positive.
    for (l, c, h) in [
        (0.0, 1.0, 4.0),
        (0.0, 0.0, 2.0),
        (0.0, 3.0, 3.0),
        (0.0, 1.5, 3.0),
    ] {
        let d: Distribution = Triangular::new(l, c, h).unwrap().into();
        let truth = |k: i32| {
            // E[Xᵏ] = 2/((k+1)(k+2)(h−l)) [(h^{k+2} − c^{k+2})/(h − c) − (c^{k+2} − l^{k+2})/(c − l)],
            // each quotient replaced by its limit (k + 2) c^{k+1} when the ends meet.
            let q = |a: f64, b: f64| {
                if a == b {
                    f64::from(k + 2) * a.powi(k + 1)
                } else {
                    (a.powi(k + 2) - b.powi(k + 2)) / (a - b)
                }
            };
            2.0 / (f64::from(k + 1) * f64::from(k + 2) * (h - l)) * (q(h, c) - q(c, l))
        };
        let err = worst_moment_error(&d, 1..=Triangular::MAX_POINTS, truth);
        println!("triangular ({l}, {c}, {h}): worst {err:e}");
        assert!(err < MOMENT_RELATIVE, "({l}, {c}, {h}): {err:e}");
    }
}

/// Moments of N(0, 1) truncated to `[a, b]`, a or b infinite, by the closed-form recursion
/// mₖ = (k − 1) mₖ₋₂ − (b^{k−1} φ(b) − a^{k−1} φ(a)) / Z: stable here (no cancellation with
/// one end at infinity; with two finite ends it loses digits as k!!, so those are integrated).
fn truncated_moments(a: f64, b: f64, count: usize) -> Vec<f64> {
    if a.is_finite() && b.is_finite() {
        return bounded_truncated_moments(a, b, count);
    }
    let phi = |u: f64| {
        if u.is_finite() {
            (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt()
        } else {
            0.0
        }
    };
    let cdf = |u: f64| 0.5 * statrs::function::erf::erfc(-u / std::f64::consts::SQRT_2);
    let z = cdf(b) - cdf(a);
    let edge = |u: f64, k: i32| {
        if u.is_finite() {
            u.powi(k) * phi(u)
        } else {
            0.0
        }
    };
    let mut m = vec![1.0, -(phi(b) - phi(a)) / z];
    for k in 2..count {
        let next =
            (k as f64 - 1.0) * m[k - 2] - (edge(b, k as i32 - 1) - edge(a, k as i32 - 1)) / z;
        m.push(next);
    }
    m
}

/// Moments of N(0, 1) truncated to a bounded `[a, b]` by one 200-point Gauss–Legendre rule on
/// the whole interval (φ is entire: exact to rounding for these degrees), a different rule from
/// the library's composite one.
fn bounded_truncated_moments(a: f64, b: f64, count: usize) -> Vec<f64> {
    let gl = GaussRule::new(Family::Legendre, 200).unwrap();
    let (mid, half) = ((a + b) / 2.0, (b - a) / 2.0);
    let x: Vec<f64> = gl.nodes.iter().map(|t| mid + half * t).collect();
    let w: Vec<f64> = x
        .iter()
        .zip(&gl.weights)
        .map(|(x, v)| v * (-0.5 * x * x).exp())
        .collect();
    let z: f64 = w.iter().sum();
    (0..count)
        .map(|k| {
            x.iter()
                .zip(&w)
                .map(|(x, w)| w * x.powi(k as i32))
                .sum::<f64>()
                / z
        })
        .collect()
}

#[test]
fn truncated_normal_rules_integrate_moments() {
    for (a, b, points) in [
        (-1.0, 2.0, 50),
        (0.0, f64::INFINITY, 50),
        (f64::NEG_INFINITY, 0.5, 50),
        (-3.0, 3.0, 50),
        (2.0, f64::INFINITY, 50),
    ] {
        // N(0, 1) truncated, so x = u and the recursion's moments apply directly.
        let d: Distribution = TruncatedNormal::new(0.0, 1.0, a, b).unwrap().into();
        let m = truncated_moments(a, b, 2 * points);
        let err = worst_moment_error(&d, 1..=points, |k| m[k as usize]);
        println!("truncated [{a}, {b}]: worst {err:e}");
        assert!(err < MOMENT_RELATIVE, "[{a}, {b}]: {err:e}");
    }
    // Half-normal mean and variance in closed form: √(2/π), 1 − 2/π.
    let d: Distribution = TruncatedNormal::new(1.0, 2.0, 1.0, f64::INFINITY)
        .unwrap()
        .into();
    let pi = std::f64::consts::PI;
    assert!((d.mean() - (1.0 + 2.0 * (2.0 / pi).sqrt())).abs() < 1e-13);
    assert!((d.variance() - 4.0 * (1.0 - 2.0 / pi)).abs() < 1e-13);
    // Far in a tail (30 std): mean ≈ a + 1/a − 2/a³, the Mills-ratio expansion.
    let d: Distribution = TruncatedNormal::new(0.0, 1.0, 30.0, f64::INFINITY)
        .unwrap()
        .into();
    let expansion = 30.0 + 1.0 / 30.0 - 2.0 / 27000.0;
    assert!((d.mean() - expansion).abs() < 1e-6, "{}", d.mean());
    assert!(GaussRule::new(d.family(), 10).is_ok());
}

/// Composite Gauss–Legendre on the pieces between `breaks`, times `density`.
fn discretise(breaks: &[f64], density: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
    let gl = GaussRule::new(Family::Legendre, 40).unwrap();
    let (mut x, mut w) = (vec![], vec![]);
    for p in breaks.windows(2) {
        let (mid, half) = ((p[0] + p[1]) / 2.0, (p[1] - p[0]) / 2.0);
        for (t, v) in gl.nodes.iter().zip(&gl.weights) {
            let node = mid + half * t;
            x.push(node);
            w.push(2.0 * half * v * density(node));
        }
    }
    (x, w)
}

/// Breakpoints from `a` to `b`, graded geometrically toward `a` (for an endpoint singularity).
fn graded(a: f64, b: f64, uniform: usize) -> Vec<f64> {
    let mut breaks = vec![a];
    breaks.extend(
        (1..=40)
            .rev()
            .map(|i| a + (b - a) / uniform as f64 * 0.5f64.powi(i)),
    );
    breaks.extend((1..=uniform).map(|i| a + (b - a) * i as f64 / uniform as f64));
    breaks
}

fn assert_recovers(name: &str, family: Family, nodes: &[f64], weights: &[f64]) {
    let n = 51;
    for (method, r) in [
        ("lanczos", lanczos(nodes, weights, n).unwrap()),
        ("stieltjes", stieltjes(nodes, weights, n).unwrap()),
    ] {
        for k in 0..n {
            let sb = family.beta(k.max(1)).sqrt();
            let da = (r.alpha[k] - family.alpha(k)).abs() / sb;
            let db = (r.beta[k] - family.beta(k)).abs() / family.beta(k);
            assert!(
                da < RECOVERY && db < RECOVERY,
                "{name} {method} k={k}: {da:e} {db:e}"
            );
        }
    }
}

#[test]
fn discretised_measures_give_back_the_askey_recurrences() {
    let pi = std::f64::consts::PI;
    // Hermite: N(0, 1) on [−40, 40], pieces of width 1/2.
    let breaks: Vec<f64> = (0..=160).map(|i| -40.0 + 0.5 * i as f64).collect();
    let (x, w) = discretise(&breaks, |u| (-0.5 * u * u).exp() / (2.0 * pi).sqrt());
    assert_recovers("hermite", Family::Hermite, &x, &w);
    // Legendre: U(−1, 1).
    let breaks: Vec<f64> = (0..=8).map(|i| -1.0 + 0.25 * i as f64).collect();
    let (x, w) = discretise(&breaks, |_| 0.5);
    assert_recovers("legendre", Family::Legendre, &x, &w);
    // Laguerre α = 0.5: x^α e^{−x}/Γ(α + 1) on [0, 300], graded toward the singular end 0.
    let alpha = 0.5;
    let g = statrs::function::gamma::gamma(alpha + 1.0);
    let (x, w) = discretise(&graded(0.0, 300.0, 300), |x| x.powf(alpha) * (-x).exp() / g);
    assert_recovers("laguerre", Family::laguerre(alpha).unwrap(), &x, &w);
    // Jacobi a = 0.5, b = −0.5: (1 − x)^½ (1 + x)^−½ dx is (1 − cos θ) dθ on [0, π] with
    // x = cos θ, a smooth weight.
    let breaks: Vec<f64> = (0..=16).map(|i| pi * i as f64 / 16.0).collect();
    let (theta, w) = discretise(&breaks, |t| 1.0 - t.cos());
    let x: Vec<f64> = theta.iter().map(|t| t.cos()).collect();
    assert_recovers("jacobi", Family::jacobi(0.5, -0.5).unwrap(), &x, &w);
    // Jacobi a = 2, b = 1.5: graded toward both ends, where (1 + x)^1.5 is not smooth.
    let (a, b) = (2.0, 1.5);
    let mut breaks = graded(-1.0, 0.0, 8);
    let right: Vec<f64> = graded(1.0, 0.0, 8).into_iter().rev().skip(1).collect();
    breaks.extend(right);
    let (x, w) = discretise(&breaks, |x| (1.0 - x).powf(a) * (1.0 + x).powf(b));
    assert_recovers("jacobi", Family::jacobi(a, b).unwrap(), &x, &w);
}

#[test]
fn cdf_quantile_pdf_and_samples_agree() {
    let cases: Vec<Distribution> = vec![
        LogNormal::new(0.2, 0.6).unwrap().into(),
        TruncatedNormal::new(1.0, 2.0, -1.0, 4.0).unwrap().into(),
        TruncatedNormal::new(0.0, 1.0, 5.0, f64::INFINITY)
            .unwrap()
            .into(),
        Exponential::new(3.0).unwrap().into(),
        Weibull::new(1.5, 2.0).unwrap().into(),
        Triangular::new(-1.0, 0.5, 2.0).unwrap().into(),
        Empirical::new(&data(), Smoothing::Kde).unwrap().into(),
    ];
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
    for d in cases {
        for p in [0.001, 0.1, 0.5, 0.9, 0.999] {
            let x = d.inverse_cdf(p).unwrap();
            assert!(
                (d.cdf(x) - p).abs() < 1e-9 * p.max(1e-3) * 1e3,
                "{} p={p}: {}",
                d.describe(),
                d.cdf(x)
            );
            // The pdf is the cdf's derivative (central difference, step relative to the std).
            let h = 1e-5 * d.variance().sqrt();
            let slope = (d.cdf(x + h) - d.cdf(x - h)) / (2.0 * h);
            assert!(
                (slope - d.pdf(x)).abs() < 1e-5 * d.pdf(x).max(1e-3),
                "{} pdf at {x}",
                d.describe()
            );
        }
        let n = 100_000;
        let draws: Vec<f64> = (0..n).map(|_| d.sample(&mut rng)).collect();
        let mean = draws.iter().sum::<f64>() / n as f64;
        let se = (d.variance() / n as f64).sqrt();
        assert!(
            (mean - d.mean()).abs() < gpcsim::tolerance::MC_STANDARD_ERRORS * se,
            "{}",
            d.describe()
        );
        let (lo, hi) = d.support();
        assert!(draws.iter().all(|x| (lo..=hi).contains(x)));
    }
}

#[test]
fn equal_parameters_share_one_family() {
    let a: Distribution = LogNormal::new(0.0, 0.4).unwrap().into();
    let b: Distribution = LogNormal::new(5.0, 0.4).unwrap().into(); // same σ: same standardised law
    let c: Distribution = LogNormal::new(0.0, 0.41).unwrap().into();
    assert_eq!(a.family(), b.family());
    assert_ne!(a.family(), c.family());
    assert!(!a.family().is_symmetric());
}

/// A fixed positive data set (deterministic, with one tie).
fn data() -> Vec<f64> {
    let mut v: Vec<f64> = (0..40)
        .map(|i| 1.0 + ((i as f64 * 0.618_034).fract() * 3.0).powi(2))
        .collect();
    v.push(v[3]);
    v
}

#[test]
fn empirical_rules_integrate_the_data_moments() {
    let x = data();
    let n = x.len() as f64;
    let d: Distribution = Empirical::new(&x, Smoothing::None).unwrap().into();
    // 40 distinct values: at most 30 points (the cap); with 6 distinct values, 5.
    assert_eq!(d.family().max_points(), Some(30));
    let truth = |k: i32| x.iter().map(|v| v.powi(k)).sum::<f64>() / n;
    let err = worst_moment_error(&d, 1..=30, truth);
    println!("empirical none: worst {err:e}");
    assert!(err < MOMENT_RELATIVE, "{err:e}");
    let few: Distribution = Empirical::new(&x[..6], Smoothing::None).unwrap().into();
    assert_eq!(few.family().max_points(), Some(5));
    let truth6 = |k: i32| x[..6].iter().map(|v| v.powi(k)).sum::<f64>() / 6.0;
    assert!(worst_moment_error(&few, 1..=5, truth6) < MOMENT_RELATIVE);
    assert!(GaussRule::new(few.family(), 6).is_err());
}

#[test]
fn kde_rules_integrate_the_mixture_moments() {
    let x = data();
    let e = Empirical::new(&x, Smoothing::Kde).unwrap();
    let h = e.bandwidth();
    let d: Distribution = e.into();
    // E[(xᵢ + hZ)ᵏ] = Σⱼ C(k, j) xᵢ^{k−j} hʲ E[Zʲ], E[Zʲ] = (j − 1)!! for even j: all terms ≥ 0.
    let truth = |k: i32| {
        let mut total = 0.0;
        for &xi in &x {
            let mut binom = 1.0;
            for j in 0..=k {
                if j > 0 {
                    binom *= f64::from(k - j + 1) / f64::from(j);
                }
                if j % 2 == 0 {
                    let zj: f64 = (1..j).step_by(2).map(f64::from).product();
                    total += binom * xi.powi(k - j) * h.powi(j) * zj;
                }
            }
        }
        total / x.len() as f64
    };
    let err = worst_moment_error(&d, 1..=Empirical::MAX_POINTS, truth);
    println!("empirical kde (h = {h}): worst {err:e}");
    assert!(err < MOMENT_RELATIVE, "{err:e}");
    // Silverman: 0.9 min(s, IQR/1.34) N^(-1/5), computed here from its definition (quartiles
    // interpolated between order statistics).
    let mut sorted = x.clone();
    sorted.sort_by(f64::total_cmp);
    let m = sorted.len() as f64;
    let mean = sorted.iter().sum::<f64>() / m;
    let sd = (sorted.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1.0)).sqrt();
    let q = |p: f64| {
        let pos = p * (m - 1.0);
        let i = pos.floor() as usize;
        sorted[i] + pos.fract() * (sorted[i + 1] - sorted[i])
    };
    let silverman = 0.9 * sd.min((q(0.75) - q(0.25)) / 1.34) * m.powf(-0.2);
    assert!(
        (h - silverman).abs() < 1e-14 * silverman,
        "{h} vs {silverman}"
    );
    // Its variance is the data's population variance plus h².
    let population = sorted.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / m;
    assert!((d.variance() - population - h * h).abs() < 1e-12 * d.variance());
}

#[test]
fn empirical_refuses_bad_data() {
    assert_eq!(
        Empirical::new(&[1.0, 1.0, 1.0], Smoothing::Kde).unwrap_err(),
        DistributionError::TooFewDistinct { distinct: 1 }
    );
    assert!(matches!(
        Empirical::new(&[1.0, f64::NAN], Smoothing::None),
        Err(DistributionError::NotFinite { name: "values", .. })
    ));
    // Equal data share one family, in any order.
    let a = Empirical::new(&[1.0, 2.0, 4.0], Smoothing::None).unwrap();
    let b = Empirical::new(&[4.0, 1.0, 2.0], Smoothing::None).unwrap();
    assert_eq!(
        Distribution::from(a).family(),
        Distribution::from(b).family()
    );
    // The step cdf and its quantile.
    let d: Distribution = a.into();
    assert_eq!(d.cdf(2.0), 2.0 / 3.0);
    assert_eq!(d.inverse_cdf(0.5).unwrap(), 2.0);
    assert_eq!(d.inverse_cdf(0.0).unwrap(), 1.0);
}

#[test]
fn galerkin_triple_products_of_custom_families_claim_no_false_zeros() {
    use gpcsim::basis::Basis;
    use gpcsim::tensor::TensorBuilder;
    // Skewed (lognormal) and symmetric-looking (triangular with central mode) custom families:
    // neither may have its odd-sum entries dropped by a parity rule.
    for d in [
        Distribution::from(LogNormal::new(0.0, 0.5).unwrap()),
        Triangular::new(-1.0, 0.0, 1.0).unwrap().into(),
    ] {
        let family = d.family();
        let p = 3;
        let basis = Basis::total_degree(1, p).unwrap();
        let tensor = TensorBuilder::new(&[family], &[&basis, &basis, &basis])
            .unwrap()
            .build();
        // Brute force with more points than the builder's.
        let rule = GaussRule::new(family, 8).unwrap();
        let mut nonzero_odd = 0;
        for i in 0..=p {
            for j in 0..=p {
                for k in 0..=p {
                    let exact = rule.integrate(|z| {
                        let phi = family.orthonormal(z, p);
                        phi[i] * phi[j] * phi[k]
                    });
                    let got = tensor.get(i, &[j as u32, k as u32]);
                    assert!(
                        (got - exact).abs() < 1e-12,
                        "{} ({i},{j},{k}): {got} vs {exact}",
                        d.describe()
                    );
                    if (i + j + k) % 2 == 1 && exact.abs() > 1e-3 {
                        nonzero_odd += 1;
                    }
                }
            }
        }
        if matches!(d, Distribution::LogNormal(_)) {
            assert!(
                nonzero_odd > 0,
                "the lognormal's odd-sum entries are not zero"
            );
        }
    }
}
