//! The truck written as a model file (models/truck-launch.toml) and the truck written by hand in
//! Rust (`gpcsim::test_models::truck::TruckParams`) are the same system: the same right-hand side at any
//! `(t, k, inputs, states)`, the same trajectories under Euler and RK4 at several time steps
//! (also where t_shift/dt is not whole), and the same Galerkin statistics.

use crate::Rng;
use gpcsim::galerkin::Galerkin;
use gpcsim::integrate::{Integrator, SolverSettings};
use gpcsim::simulate::simulate_one;
use gpcsim::system::{Problem, System};
use gpcsim::test_models::truck::TruckParams;
use gpcsim::tolerance::EXACT_RELATIVE;
use gpcsim_model::{Overrides, embedded, embedded_with, parse_with};

/// The grids compared: the default, a finer one, and one where t_shift/dt = 1333.3 is not whole
/// (t_end = 2.4015 so that t_end/dt is).
const GRIDS: [(f64, f64); 3] = [(1e-3, 2.4), (5e-4, 2.4), (1.5e-3, 2.4015)];

fn grid_overrides(dt: f64, t_end: f64) -> Overrides {
    Overrides::new().time("dt", dt).time("t_end", t_end)
}

/// The model file's truck on the grid.
fn model_truck(dt: f64, t_end: f64) -> System {
    embedded_with("truck-launch", &grid_overrides(dt, t_end))
        .unwrap_or_else(|e| panic!("{e}"))
        .system
}

fn problem(system: System) -> Problem {
    Problem::new(system).unwrap()
}

fn oracle(dt: f64, t_end: f64) -> TruckParams {
    TruckParams {
        dt,
        t_end,
        ..TruckParams::default()
    }
}

/// The inputs at their means and at the 16 corners mean ± 2 std.
fn input_points(p: &TruckParams) -> Vec<[f64; 4]> {
    let g = [p.c, p.d, p.u1, p.lambda_c];
    let mut points = vec![g.map(|i| i.mean)];
    for corner in 0..16 {
        points.push(std::array::from_fn(|j| {
            let sign = if corner >> j & 1 == 1 { 2.0 } else { -2.0 };
            g[j].mean + sign * g[j].std
        }));
    }
    points
}

fn scientific(v: &[f64; 4]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.2e}")).collect();
    parts.join(" ")
}

/// Per state, the largest difference over every recorded step and input point, relative to
/// that state's largest |value| along the oracle's trajectory.
fn trajectory_differences(
    a: &System,
    b: &System,
    integrator: Integrator,
    points: &[[f64; 4]],
) -> [f64; 4] {
    assert_eq!(a.grid.steps(), b.grid.steps());
    assert_eq!(a.grid.dt(), b.grid.dt());
    let settings = SolverSettings::new(integrator);
    let (a, b) = (problem(a.clone()), problem(b.clone()));
    let mut worst = [0.0f64; 4];
    for u in points {
        let xa = simulate_one(&a, &settings, u).unwrap();
        let xb = simulate_one(&b, &settings, u).unwrap();
        assert_eq!(xa.len(), b.grid.steps() + 1);
        assert_eq!(xa.len(), xb.len());
        for (s, w) in worst.iter_mut().enumerate() {
            let scale = xb.iter().map(|x| x[s].abs()).fold(0.0, f64::max);
            let diff = xa
                .iter()
                .zip(&xb)
                .map(|(p, q)| (p[s] - q[s]).abs())
                .fold(0.0, f64::max);
            *w = w.max(diff / scale);
        }
    }
    worst
}

#[test]
fn model_file_truck_trajectories_match_the_hand_written_truck() {
    let names = ["omega_e", "omega_s", "omega_r", "tau_s"];
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        for (dt, t_end) in GRIDS {
            let p = oracle(dt, t_end);
            let a = model_truck(dt, t_end);
            let b = p.system().unwrap();
            let worst = trajectory_differences(&a, &b, integrator, &input_points(&p));
            eprintln!(
                "{:<5} dt = {dt:<6} steps = {}: max relative difference per state {}",
                integrator.name(),
                b.grid.steps(),
                scientific(&worst)
            );
            for (name, w) in names.iter().zip(worst) {
                assert!(
                    w <= EXACT_RELATIVE,
                    "{integrator:?} dt = {dt}: {name} differs by {w:e} relative"
                );
            }
        }
    }
}

/// The clutch switched by the stage time, `step(t - t_shift)`, is a different system: under RK4
/// it turns on at the last stage of the step before the shift (t + dt = t_shift), and where
/// t_shift/dt is not whole it turns on at another step (Euler, dt = 1.5e-3: step 1334, not
/// round(1333.3) = 1333). The comparison above tells them apart.
#[test]
fn a_stage_time_clutch_would_be_seen() {
    let text = embedded("truck-launch")
        .unwrap()
        .replace("step(k_step - round(t_shift/dt))", "step(t - t_shift)");
    for (integrator, (dt, t_end)) in [(Integrator::Rk4, GRIDS[0]), (Integrator::Euler, GRIDS[2])] {
        let a = parse_with(&text, "stage-time.toml", &grid_overrides(dt, t_end))
            .unwrap()
            .system;
        let p = oracle(dt, t_end);
        let b = p.system().unwrap();
        // Away from lambda_c = 0, where the clutch torque at t = t_shift is 0 either way.
        let worst = trajectory_differences(&a, &b, integrator, &input_points(&p)[1..]);
        eprintln!(
            "stage-time clutch, {} dt = {dt}: {}",
            integrator.name(),
            scientific(&worst)
        );
        assert!(
            worst[3] > 100.0 * EXACT_RELATIVE,
            "{integrator:?} dt = {dt}: {worst:?}"
        );
    }
}

#[test]
fn model_file_truck_right_hand_side_matches_the_hand_written_one() {
    let mut rng = Rng::new(77);
    for (dt, t_end) in GRIDS {
        let system = model_truck(dt, t_end);
        let p = oracle(dt, t_end);
        let k_shift = p.shift_step();
        let steps = system.grid.steps();
        for i in 0..400 {
            // The step index apart from t (as at RK4 stages, and beyond), often near the shift.
            let k = match i % 4 {
                0 => (rng.uniform(0.0, steps as f64) as usize).min(steps),
                1 => k_shift - 1,
                2 => k_shift,
                _ => k_shift + (rng.uniform(0.0, 3.0) as usize),
            };
            let t = if i % 2 == 0 {
                rng.uniform(0.0, t_end)
            } else {
                system.grid.time(k) + dt * [0.0, 0.5, 1.0][i % 3]
            };
            let u = [
                rng.uniform(14_000.0, 26_000.0),
                rng.uniform(100.0, 200.0),
                rng.uniform(50.0, 200.0),
                rng.uniform(-60.0, 60.0),
            ];
            let x = [
                rng.uniform(60.0, 300.0),
                rng.uniform(0.0, 40.0),
                rng.uniform(0.0, 40.0),
                rng.uniform(-500.0, 4000.0),
            ];
            let want = p.rhs(t, k, &u, &x);
            for (s, rate) in system.rates.iter().enumerate() {
                let got = rate.eval(&system.time_functions, t, k, &u, &x);
                // Rounding is relative to the terms summed (the two sides group them apart).
                let scale: f64 = want[s].abs()
                    + rate
                        .terms
                        .iter()
                        .map(|term| {
                            let g = term
                                .time_function
                                .map_or(1.0, |f| system.time_functions[f].eval(t, k));
                            (term.coefficient * g * term.inputs.eval(&u) * term.states.eval(&x))
                                .abs()
                        })
                        .sum::<f64>();
                assert!(
                    (got - want[s]).abs() <= EXACT_RELATIVE * scale,
                    "dt = {dt}, state {s}, t = {t}, k = {k}: {got} vs {}",
                    want[s]
                );
            }
        }
    }
}

#[test]
fn model_file_truck_reproduces_the_built_in_launch_by_galerkin() {
    let degree = 3;
    for (integrator, (dt, t_end)) in [(Integrator::Euler, GRIDS[0]), (Integrator::Rk4, GRIDS[2])] {
        let settings = SolverSettings::new(integrator);
        let model = problem(model_truck(dt, t_end));
        let built = problem(oracle(dt, t_end).system().unwrap());
        let a = Galerkin::new(&model, degree, settings)
            .unwrap()
            .run()
            .unwrap()
            .trajectory
            .statistics();
        let b = Galerkin::new(&built, degree, settings)
            .unwrap()
            .run()
            .unwrap()
            .trajectory
            .statistics();
        assert_eq!(a.len(), b.len());
        for r in 0..a.len() {
            for s in 0..4 {
                let (ma, mb) = (a.mean(r, s), b.mean(r, s));
                let (sa, sb) = (a.std(r, s), b.std(r, s));
                assert!(
                    (ma - mb).abs() <= EXACT_RELATIVE * mb.abs().max(1e-300),
                    "{integrator:?} mean r={r} s={s}: {ma} vs {mb}"
                );
                assert!(
                    (sa - sb).abs() <= EXACT_RELATIVE * sb.abs().max(1e-300),
                    "{integrator:?} std r={r} s={s}: {sa} vs {sb}"
                );
            }
        }
    }
}
