//! Benches of the online kernels (`cargo bench -p gpcsim`): the stochastic Galerkin step of the
//! truck launch (one right-hand side, the whole online phase, the offline phase) and the Monte
//! Carlo batch simulator, on the built-in truck and on the truck-shaped synthetic system; and
//! eight launch scenarios at once (`Galerkin::predict_many`).

use gpcsim::galerkin::Galerkin;
use gpcsim::integrate::SolverSettings;
use gpcsim::montecarlo::MonteCarlo;
use gpcsim::system::Problem;
use gpcsim::test_models;

fn main() {
    divan::main();
}

/// The Galerkin right-hand side, one evaluation, degrees 2..4 of the truck.
#[divan::bench(args = [2, 3, 4])]
fn galerkin_rhs_truck(bencher: divan::Bencher, degree: usize) {
    let problem = test_models::truck();
    let g = Galerkin::new(&problem, degree, SolverSettings::default()).expect("truck builds");
    let mut ws = g.workspace();
    let x = g.initial().to_vec();
    let mut dx = vec![0.0; x.len()];
    bencher.bench_local(|| {
        g.rhs(0.5, 500, divan::black_box(&x), &mut ws, &mut dx);
        divan::black_box(&dx);
    });
}

/// The online phase of the launch study: degree 4, all 2,400 Euler steps, one core.
#[divan::bench(sample_count = 30)]
fn galerkin_online_truck_p4(bencher: divan::Bencher) {
    let problem = test_models::truck();
    let g = Galerkin::new(&problem, 4, SolverSettings::default()).expect("truck builds");
    let steps = problem.grid.steps();
    let mut ws = g.workspace();
    bencher.bench_local(|| {
        let mut x = g.initial().to_vec();
        g.predict(0, steps, &mut x, &mut ws, None)
            .expect("no divergence");
        x
    });
}

/// The offline phase of the launch study (degree 4).
#[divan::bench(sample_count = 30)]
fn galerkin_offline_truck_p4(bencher: divan::Bencher) {
    let problem = test_models::truck();
    bencher.bench_local(|| Galerkin::new(&problem, 4, SolverSettings::default()).expect("builds"));
}

/// The online phase on the truck-shaped synthetic system (4 states, 4 inputs), degree 4.
#[divan::bench(sample_count = 30)]
fn galerkin_online_truck_shaped_p4(bencher: divan::Bencher) {
    let problem = Problem::new(test_models::truck_shaped(500)).expect("valid");
    let g = Galerkin::new(&problem, 4, SolverSettings::default()).expect("builds");
    let steps = problem.grid.steps();
    let mut ws = g.workspace();
    bencher.bench_local(|| {
        let mut x = g.initial().to_vec();
        g.predict(0, steps, &mut x, &mut ws, None)
            .expect("no divergence");
        x
    });
}

/// Monte Carlo of the truck launch: 20,000 samples over all 2,400 steps, on the current pool.
#[divan::bench(sample_count = 10)]
fn montecarlo_truck_20k(bencher: divan::Bencher) {
    let problem = test_models::truck();
    let mc = MonteCarlo::new(20_000, 1).expect("valid");
    bencher.bench_local(|| mc.run(&problem, &mut |_, _| {}).expect("runs"));
}

/// Monte Carlo of the truck-shaped system: 20,000 samples.
#[divan::bench(sample_count = 10)]
fn montecarlo_truck_shaped_20k(bencher: divan::Bencher) {
    let problem = Problem::new(test_models::truck_shaped(500)).expect("valid");
    let mc = MonteCarlo::new(20_000, 1).expect("valid");
    bencher.bench_local(|| mc.run(&problem, &mut |_, _| {}).expect("runs"));
}

/// Eight scenarios of the launch at once (`predict_many`), degree 4, 300 steps, one core;
/// compare with `galerkin_online_truck_p4` per scenario-step.
#[divan::bench(sample_count = 30)]
fn galerkin_predict_many_truck_p4(bencher: divan::Bencher) {
    let problem = test_models::truck();
    let g = Galerkin::new(&problem, 4, SolverSettings::default()).expect("truck builds");
    let mut batch = g.batch(gpcsim::galerkin::Batch::LANES).expect("scenarios");
    bencher.bench_local(|| {
        g.predict_many(0, 300, &mut batch).expect("no divergence");
    });
}
