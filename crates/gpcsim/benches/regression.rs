//! Benches of the regression fits (`cargo bench -p gpcsim --bench regression`): hybrid LARS with
//! degree auto on Ishigami (a = 7, b = 0.1) at 100 and 200 Owen-scrambled Sobol' points, the
//! setting of issue 10's targets, and OLS at a fixed degree. The peer is
//! `peers/ishigami_lars_openturns.py`; with `GPCSIM_WRITE_ISHIGAMI=DIR` set, the bench first
//! writes the designs of the accuracy tests to `DIR/ishigami-N-seedS.csv` (N = 100, 200, scramble
//! S = 1..5, columns x1, x2, x3, y; it times S = 1) so that the peer can fit and time the same
//! points (`--data`).

use gpcsim::distribution::{Distribution, Uniform};
use gpcsim::regression::{self, RegressionDegree, RegressionMethod, RegressionSettings};
use std::f64::consts::PI;

fn main() {
    if let Ok(dir) = std::env::var("GPCSIM_WRITE_ISHIGAMI") {
        for (n, seed) in [100, 200]
            .into_iter()
            .flat_map(|n| (1..=5).map(move |s| (n, s)))
        {
            let (x, y) = ishigami_design(n, seed);
            let mut text = String::from("x1,x2,x3,y\n");
            for (p, v) in x.chunks(3).zip(&y) {
                text.push_str(&format!("{:e},{:e},{:e},{:e}\n", p[0], p[1], p[2], v));
            }
            let path = std::path::Path::new(&dir).join(format!("ishigami-{n}-seed{seed}.csv"));
            std::fs::write(&path, text).expect("the design file is writable");
        }
    }
    divan::main();
}

/// Ishigami at `n` Owen-scrambled Sobol' points of `[−π, π)³` (scramble `seed`).
fn ishigami_design(n: usize, seed: u32) -> (Vec<f64>, Vec<f64>) {
    let mut x = Vec::with_capacity(3 * n);
    for i in 0..n {
        for j in 0..3 {
            let u = f64::from(sobol_burley::sample(i as u32, j, seed));
            x.push(-PI + 2.0 * PI * u);
        }
    }
    let y = x
        .chunks(3)
        .map(|p| p[0].sin() + 7.0 * p[1].sin().powi(2) + 0.1 * p[2].powi(4) * p[0].sin())
        .collect();
    (x, y)
}

fn inputs() -> Vec<Distribution> {
    vec![Uniform::new(-PI, PI).unwrap().into(); 3]
}

/// The whole fit of issue 10's target: LARS, degree auto up to 12, one core.
#[divan::bench(args = [100, 200], sample_count = 20)]
fn ishigami_lars_auto(bencher: divan::Bencher, n: usize) {
    let (x, y) = ishigami_design(n, 1);
    let inputs = inputs();
    let settings = RegressionSettings::default();
    bencher.bench_local(|| regression::fit(&inputs, &x, &y, 1, None, &settings).unwrap());
}

/// LARS on one candidate basis, degree 10 (286 terms), 200 points.
#[divan::bench(sample_count = 20)]
fn ishigami_lars_degree_10(bencher: divan::Bencher) {
    let (x, y) = ishigami_design(200, 1);
    let inputs = inputs();
    let settings = RegressionSettings {
        method: RegressionMethod::Lars,
        degree: RegressionDegree::Fixed(10),
        q: 1.0,
    };
    bencher.bench_local(|| regression::fit(&inputs, &x, &y, 1, None, &settings).unwrap());
}

/// OLS at degree 8 (165 terms) on 200 points.
#[divan::bench(sample_count = 20)]
fn ishigami_ols_degree_8(bencher: divan::Bencher) {
    let (x, y) = ishigami_design(200, 1);
    let inputs = inputs();
    let settings = RegressionSettings {
        method: RegressionMethod::Ols,
        degree: RegressionDegree::Fixed(8),
        q: 1.0,
    };
    bencher.bench_local(|| regression::fit(&inputs, &x, &y, 1, None, &settings).unwrap());
}
