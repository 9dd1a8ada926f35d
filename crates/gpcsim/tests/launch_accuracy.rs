//! Degree-4 Galerkin of the truck launch against a high-accuracy quadrature solution of the same
//! model (tensor Gauss–Hermite, 6 points per input, through the deterministic batch simulator,
//! same Euler steps), and Monte Carlo against both.

use gpcsim::collocation::Collocation;
use gpcsim::galerkin::Galerkin;
use gpcsim::integrate::SolverSettings;
use gpcsim::montecarlo::MonteCarlo;
use gpcsim::stats::Statistics;
use gpcsim::system::Problem;
use gpcsim::test_models;

fn truck() -> Problem {
    test_models::truck()
}

fn galerkin_degree_4(system: &Problem) -> Statistics {
    Galerkin::new(system, 4, SolverSettings::default())
        .unwrap()
        .run()
        .unwrap()
        .trajectory
        .statistics()
}
use gpcsim::tolerance::MC_STANDARD_ERRORS;

/// Relative difference, with the state's own scale (its largest |mean| or std over time) as the
/// floor, so that instants where a state passes through zero are judged against its magnitude.
fn rel(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / b.abs().max(floor)
}

#[test]
fn galerkin_degree_4_matches_gauss_hermite_quadrature_at_every_step() {
    let system = truck();
    let g = galerkin_degree_4(&system);
    let q = Collocation::tensor(4, 6)
        .run(&system)
        .unwrap()
        .pce
        .statistics();
    assert_eq!(g.len(), q.len());
    assert_eq!(g.len(), 2401);
    let mut worst = [(0.0f64, 0.0f64); 4];
    for (s, worst) in worst.iter_mut().enumerate() {
        let mean_scale = (0..q.len()).map(|r| q.mean(r, s).abs()).fold(0.0, f64::max);
        let std_scale = (0..q.len()).map(|r| q.std(r, s)).fold(0.0, f64::max);
        for r in 0..g.len() {
            let em = rel(g.mean(r, s), q.mean(r, s), 1e-3 * mean_scale);
            let es = rel(g.std(r, s), q.std(r, s), 1e-3 * std_scale);
            worst.0 = worst.0.max(em);
            worst.1 = worst.1.max(es);
        }
    }
    eprintln!("worst relative errors (mean, std) per state: {worst:?}");
    for (s, (em, es)) in worst.iter().enumerate() {
        assert!(
            *em < 1e-6,
            "state {s}: worst relative error of the mean {em:e}"
        );
        assert!(
            *es < 1e-4,
            "state {s}: worst relative error of the std {es:e}"
        );
    }
}

#[test]
fn monte_carlo_agrees_within_four_standard_errors() {
    let system = truck();
    let g = galerkin_degree_4(&system);
    let mc = MonteCarlo::new(100_000, 11)
        .unwrap()
        .run(&system, &mut |_, _| {})
        .unwrap();
    let last = g.len() - 1;
    for r in [600, 1200, 2000, last] {
        for s in 0..4 {
            let se = mc.stats.std(r, s) / (mc.samples as f64).sqrt();
            let d = (mc.stats.mean(r, s) - g.mean(r, s)).abs();
            assert!(
                d < MC_STANDARD_ERRORS * se,
                "r={r} s={s}: |mc - gpc| = {d}, se = {se}"
            );
        }
    }
}
