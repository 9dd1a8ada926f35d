//! The example models through every method, against closed forms and against each other:
//! Galerkin, collocation and Monte Carlo on the same file.

use gpcsim::collocation::Collocation;
use gpcsim::family::Family;
use gpcsim::galerkin::Galerkin;
use gpcsim::montecarlo::{MonteCarlo, Sampling};
use gpcsim::quadrature::GaussRule;
use gpcsim::tolerance::MC_STANDARD_ERRORS;

fn model(name: &str) -> gpcsim_model::Model {
    gpcsim_model::parse(gpcsim_model::embedded(name).unwrap(), name).unwrap()
}

/// $E[(1 - k\,dt)^n]$ and its variance by Gauss quadrature of the input's own family: the exact
/// moments of the Euler solution of $\dot y = -k y$, $y_0 = 1$ (a polynomial of degree n in k).
fn euler_decay_moments(family: Family, map: impl Fn(f64) -> f64, dt: f64, n: usize) -> (f64, f64) {
    let rule = GaussRule::new(family, n + 2).unwrap();
    let m1 = rule.integrate(|xi| (1.0 - map(xi) * dt).powi(n as i32));
    let m2 = rule.integrate(|xi| (1.0 - map(xi) * dt).powi(2 * n as i32));
    (m1, m2 - m1 * m1)
}

#[test]
fn decay_uniform_by_all_methods_matches_closed_form() {
    let m = model("decay-uniform");
    let sys = &m.system;
    let n = sys.grid.steps();
    let last = n;
    // k ~ U(0.5, 1.5) = 1 + 0.5 xi.
    let (mean, var) = euler_decay_moments(Family::Legendre, |xi| 1.0 + 0.5 * xi, sys.grid.dt(), n);
    // Continuous closed form E[e^{-k}] = (e^{-0.5} - e^{-1.5}) / 1, within the Euler error O(dt).
    let continuous = (-0.5f64).exp() - (-1.5f64).exp();
    assert!((mean - continuous).abs() < 1e-3 * continuous);

    let g = Galerkin::new(&m.problem(), 6, m.settings)
        .unwrap()
        .run()
        .unwrap()
        .trajectory
        .statistics();
    assert!(
        (g.mean(last, 0) - mean).abs() < 1e-9 * mean,
        "galerkin mean {} vs {mean}",
        g.mean(last, 0)
    );
    assert!((g.std(last, 0) - var.sqrt()).abs() < 1e-6 * var.sqrt());

    let c = Collocation::tensor(6, 12)
        .with_settings(m.settings)
        .run(&m.problem())
        .unwrap();
    let cs = c.pce.statistics();
    assert!((cs.mean(last, 0) - mean).abs() < 1e-9 * mean);
    assert!((cs.mean(last, 0) - g.mean(last, 0)).abs() < 1e-9 * mean);

    let mc = MonteCarlo::new(20_000, 7)
        .unwrap()
        .with_settings(m.settings)
        .run(&m.problem(), &mut |_, _| {})
        .unwrap();
    let se = mc.stats.std(last, 0) / (mc.samples as f64).sqrt();
    assert!((mc.stats.mean(last, 0) - mean).abs() < MC_STANDARD_ERRORS * se);
}

#[test]
fn decay_gamma_by_all_methods_matches_closed_form() {
    let m = model("decay-gamma");
    let sys = &m.system;
    let n = sys.grid.steps();
    let last = n;
    // k ~ Gamma(2, 0.25) = 0.25 xi with xi ~ Gamma(2, 1) (Laguerre alpha = 1).
    let fam = Family::laguerre(1.0).unwrap();
    let (mean, var) = euler_decay_moments(fam, |xi| 0.25 * xi, sys.grid.dt(), n);
    // E[e^{-k t}] = (1 + scale t)^{-shape} = 1.25^-2.
    assert!((mean - 1.25f64.powi(-2)).abs() < 1e-3);

    let g = Galerkin::new(&m.problem(), 6, m.settings)
        .unwrap()
        .run()
        .unwrap()
        .trajectory
        .statistics();
    assert!(
        (g.mean(last, 0) - mean).abs() < 1e-6 * mean,
        "galerkin {} vs {mean}",
        g.mean(last, 0)
    );
    assert!((g.std(last, 0) - var.sqrt()).abs() < 1e-3 * var.sqrt());

    let c = Collocation::tensor(6, 14)
        .with_settings(m.settings)
        .run(&m.problem())
        .unwrap();
    assert!((c.pce.statistics().mean(last, 0) - mean).abs() < 1e-6 * mean);

    let mc = MonteCarlo::new(20_000, 3)
        .unwrap()
        .with_sampling(Sampling::Qmc)
        .with_settings(m.settings)
        .run(&m.problem(), &mut |_, _| {})
        .unwrap();
    let se = mc.stats.std(last, 0) / (mc.samples as f64).sqrt();
    assert!((mc.stats.mean(last, 0) - mean).abs() < MC_STANDARD_ERRORS * se);
}

#[test]
fn ishigami_sobol_indices_by_collocation_through_the_model_path() {
    let m = model("ishigami");
    let c = Collocation::tensor(12, 20)
        .with_settings(m.settings)
        .run(&m.problem())
        .unwrap();
    let last = c.pce.len() - 1;
    assert_ishigami_indices(&c.pce.sobol(last, 0));
}

#[test]
fn ishigami_by_galerkin_projects_the_non_polynomial_terms() {
    let m = model("ishigami");
    let g = Galerkin::new(&m.problem(), 8, m.settings).unwrap();
    assert!(!g.is_exact());
    let run = g.run().unwrap();
    let last = run.trajectory.len() - 1;
    assert_ishigami_indices(&run.trajectory.sobol(last, 0));
    assert!((run.trajectory.mean(last, 0) - 3.5).abs() < 1e-3);
}

/// Closed-form Sobol' indices of Ishigami for a = 7, b = 0.1 (Sudret 2008), to 1e-3.
fn assert_ishigami_indices(s: &gpcsim::pce::Sobol) {
    let expected_first = [0.3139, 0.4424, 0.0];
    let expected_total = [0.5576, 0.4424, 0.2437];
    for j in 0..3 {
        let (first, total) = (s.first(j), s.total(j));
        assert!((first - expected_first[j]).abs() < 1e-3, "S{j} = {first}");
        assert!((total - expected_total[j]).abs() < 1e-3, "ST{j} = {total}");
    }
}

#[test]
fn oscillator_galerkin_agrees_with_collocation() {
    let m = model("oscillator-beta");
    let g = Galerkin::new(&m.problem(), 4, m.settings)
        .unwrap()
        .run()
        .unwrap()
        .trajectory
        .statistics();
    let c = Collocation::tensor(4, 8)
        .with_settings(m.settings)
        .run(&m.problem())
        .unwrap()
        .pce
        .statistics();
    assert_eq!(g.len(), c.len());
    for r in 0..g.len() {
        for s in 0..2 {
            let scale = c.std(r, s).max(1e-3);
            assert!(
                (g.mean(r, s) - c.mean(r, s)).abs() < 2e-3 * scale.max(c.mean(r, s).abs()),
                "r={r} s={s}"
            );
        }
    }
}
