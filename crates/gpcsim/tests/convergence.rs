//! The convergence study's claims on the truck launch: gPC error falls with degree, Monte Carlo
//! error follows 1/√N, and the FLOP counters count what the kernels execute.

use gpcsim::convergence::equivalent_samples;
use gpcsim::galerkin::Galerkin;
use gpcsim::integrate::SolverSettings;
use gpcsim::montecarlo::MonteCarlo;
use gpcsim::stats::Statistics;
use gpcsim::system::Problem;
use gpcsim::test_models;

fn truck() -> Problem {
    test_models::truck()
}

/// Means and stds of the Galerkin solution of `degree` at every step.
fn gpc_statistics(system: &Problem, degree: usize) -> Statistics {
    Galerkin::new(system, degree, SolverSettings::default())
        .unwrap()
        .run()
        .unwrap()
        .trajectory
        .statistics()
}

#[test]
fn gpc_rmse_falls_monotonically_with_degree() {
    let system = truck();
    let reference = gpc_statistics(&system, 5);
    for s in 0..4 {
        let mut previous = (f64::INFINITY, f64::INFINITY);
        for degree in 1..=4 {
            let stats = gpc_statistics(&system, degree);
            let (rm, rs) = stats.rmse_against(&reference, s);
            assert!(
                rm < previous.0,
                "state {s}: mean RMSE of degree {degree} {rm} not below {}",
                previous.0
            );
            assert!(
                rs < previous.1,
                "state {s}: std RMSE of degree {degree} {rs} not below {}",
                previous.1
            );
            previous = (rm, rs);
        }
        // Degree 4 beats 10^6 Monte Carlo samples by far: N_eq well above 10^6.
        assert!(equivalent_samples(&reference, s, previous.0) > 1e6);
    }
}

#[test]
fn monte_carlo_rmse_follows_one_over_sqrt_n() {
    let system = truck();
    let reference = gpc_statistics(&system, 5);
    // One run's errors at all times and states come from the same samples, so one run is one
    // draw of |Z| sigma/sqrt(N): average the squared normalised error over six fixed seeds
    // (then within [1/2, 2] with probability > 99.9 %, a chi distribution with 24 degrees of
    // freedom at most, fewer as the states are correlated).
    let seeds = 1..=6u64;
    let variance = |s: usize| {
        (0..reference.len())
            .map(|r| reference.std(r, s).powi(2))
            .sum::<f64>()
            / reference.len() as f64
    };
    for n in [100u64, 1_000, 10_000, 100_000] {
        let mut sum = 0.0;
        let mut count = 0.0;
        for seed in seeds.clone() {
            let mc = MonteCarlo::new(n, seed)
                .unwrap()
                .run(&system, &mut |_, _| {})
                .unwrap();
            for s in 0..4 {
                let (rmse, _) = mc.stats.rmse_against(&reference, s);
                let standard_error = (variance(s) / n as f64).sqrt();
                sum += (rmse / standard_error).powi(2);
                count += 1.0;
            }
        }
        let ratio = (sum / count).sqrt();
        eprintln!("N = {n}: RMSE / predicted standard error = {ratio:.3}");
        assert!((0.5..=2.0).contains(&ratio), "N = {n}: ratio {ratio}");
    }
}

#[test]
fn flop_counts_are_what_the_kernels_execute() {
    let system = truck();
    for degree in [1, 2, 4] {
        let g = Galerkin::new(&system, degree, SolverSettings::default()).unwrap();
        let m = g.terms() as u64;
        // flops_per_rhs runs the real kernel with an operation counter (no number typed in);
        // check it against the count derived from the plan's sizes for the Euler step.
        assert_eq!(g.flops_per_step(), g.flops_per_rhs() + 2 * 4 * m);
        assert!(g.flops_per_rhs() > 0);
    }
    let plan = gpcsim::simulate::BatchPlan::new(&system, SolverSettings::default());
    let mc = MonteCarlo::new(200, 1)
        .unwrap()
        .run(&system, &mut |_, _| {})
        .unwrap();
    assert_eq!(mc.flops_per_sample_step, plan.flops_per_sample_step());
    assert_eq!(mc.flops_per_step, 200 * plan.flops_per_sample_step());
}
