//! Deterministic batch simulation: one compiled right-hand side integrated for many input
//! vectors ("lanes") at once. Monte Carlo and collocation both run their samples/nodes through it.
//!
//! ## Layout
//! A batch of L lanes is stored *structure of arrays*: state s of lane l is at
//! `x[s*L + l]`, input j of lane l at `inputs[j*L + l]`. Every inner loop is a plain loop over
//! the L lanes of a few slices, which LLVM vectorises. The buffers start on a cache line
//! (`simulate/aligned.rs`), so with L a multiple of 8 (Monte Carlo's chunks of 128) every
//! row of eight doubles is one aligned AVX-512 access.
//!
//! ## Compiled right-hand side
//! [`BatchPlan::new`] groups the polynomial terms `c g(t) uᵃ xᵇ` of each rate by their input
//! monomial `U_u = uᵃ` (the one grouping of [`crate::system::grouping`]):
//!
//! ```text
//! f_e(t, x, u) = Σ_u U_u · ( Σ_s κ_{e,u,s}(t) · S_s(x) )  +  Σ h_e(t, u, x)
//!
//! κ_{e,u,s}(t) = Σ_terms c · g(t, k)
//! ```
//!
//! where `S_s` are the distinct state monomials of the whole system. So per evaluation:
//!
//! * each distinct state monomial of degree ≥ 2 costs one multiply per lane: it is the
//!   product of a lower-degree monomial (itself in the table, shared by all equations) and one
//!   state; degree-1 monomials are the states; the constant monomial is a row of ones;
//! * each κ is a scalar, the same for all lanes: the time-dependent ones are tabulated once
//!   per plan for every step and stage (`simulate/kappa.rs`), so a batch only copies its
//!   step's values;
//! * the input monomials `U_u` are fixed over time and computed once per batch; so is the
//!   weight `W = κ U_u` of every single-term input group whose κ does not depend on
//!   time (the common case: a coefficient times a parameter product times a state monomial),
//!   which then costs one multiply and one add per lane;
//! * terms without inputs are summed straight into the rate, skipping the U multiply;
//! * non-polynomial terms h are evaluated lane by lane through
//!   [`NonPolynomialTerm::eval`](crate::system::NonPolynomialTerm::eval).
//!
//! The sums are compiled into *passes* over the lanes that fuse up to [`FUSE`] terms
//! (`r[l] = r[l] + κ₀S₀[l] + κ₁S₁[l] + …`, `r[l] + W₀[l]S₀[l] + …`, or
//! `r[l] + U₀[l](κ₀S₀[l]) + …`), and up to [`FUSE`] independent monomials. Fusing keeps the
//! order of the operations, hence the rounding, of the plain term-by-term sum.
//!
//! ## Blocks of lanes
//! The passes are lowered once per plan into one instruction list (`simulate/block.rs`) that
//! the kernel runs on a *block* of 64 lanes at a time, each instruction (a run of terms of one
//! sum, a monomial, a store) decoded once per block and run over the block's register tiles
//! (16 lanes with AVX2, 64 with AVX-512, 8 portable), a tile's partial sum in registers over
//! the run's terms; the block's state monomials, states and partial sums go through a small
//! scratch buffer that stays in L1. Each instruction is its passes' operation on its terms, in
//! the passes' order, so a lane sees exactly the operations of the passes. The last block of a batch ends at its last lane
//! (overlapping the one before, whose lanes it recomputes to the same values); a batch
//! narrower than a block runs lane by lane. For forward Euler with a purely polynomial
//! right-hand side the step is one pass: each rate goes from the registers into
//! `x_next = x + Δt·rate` (the same `x + h·k₁` as the stepper), which is flagged for finiteness
//! there and becomes the state; no rate row is stored or reloaded.
//!
//! ## Integration
//! Every lane is advanced by the one explicit Runge–Kutta stepper of [`crate::integrate`], with
//! the method of the [`SolverSettings`] the plan was compiled for (forward Euler by the fused
//! pass above, the same operations); time functions see the index `k` of the step being taken
//! at every stage. A batch stops with [`SimulateError::Diverged`] as soon as any state of any
//! lane is NaN or infinite (checked after every step, while the new values are in registers).
//!
//! ## FLOP count
//! [`BatchPlan::flops_per_sample_step`] counts by construction the floating-point adds and
//! multiplies the kernel executes per lane in one time step (a unit test counts them by
//! executing the kernel with an instrumented number type). It excludes the per-stage scalar work
//! (κ, time functions: amortised over the lanes), the once-per-batch input monomials and
//! weights, the insides of non-polynomial functions (each costs one add) and the divergence check.
//!
//! ## Reproducibility
//! Lanes are independent and every lane sees the same IEEE operations in the same order,
//! whatever the batch size, lane position, block width or instruction set (an AVX-512 or AVX2
//! build of the kernel is picked at run time where available, `simulate/dispatch.rs`; Rust
//! never contracts `a*b + c` into an FMA and no path uses FMA instructions), so a sample's
//! trajectory is bit-identical however the samples are batched and on whichever path (a test
//! runs every path the CPU has, on batches of whole blocks, an overlapping last block and
//! lanes alone, and compares the bits).
//!
//! ```
//! use gpcsim::integrate::SolverSettings;
//! use gpcsim::simulate::{BatchPlan, BatchSimulator, simulate_one};
//! use gpcsim::test_models;
//!
//! // dy/dt = −k y, y(0) = 1, for k = 0.25, 0.5, 0.75 in one batch of 3 lanes.
//! let problem = test_models::decay_uniform();
//! let settings = SolverSettings::default();
//! let plan = BatchPlan::new(&problem, settings);
//! let mut simulator = BatchSimulator::new(&plan, 8);
//! let inputs = [0.25, 0.5, 0.75]; // inputs[j*lanes + l]: one input
//! let mut last = Vec::new();
//! simulator
//!     .run(&plan, &inputs, 3, &mut |k, _, x| {
//!         if k == plan.grid().steps() {
//!             last = x.to_vec(); // states[s*lanes + l]
//!         }
//!     })
//!     .unwrap();
//! for (l, &k) in inputs.iter().enumerate() {
//!     let exact_euler = (1.0 - k * 1e-3f64).powi(1000);
//!     assert!((last[l] - exact_euler).abs() < 1e-12);
//!     // The scalar reference gives the same states.
//!     let reference = simulate_one(&problem, &settings, &[k]).unwrap();
//!     assert!((reference.last().unwrap()[0] - last[l]).abs() < 1e-13);
//! }
//! assert_eq!(plan.flops_per_sample_step(), 3); // k·y, then y + h·(−k y)
//! ```
//!
//! ## Reference
//! E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! Springer 1993, §II.1 (the classical Runge–Kutta method).

mod aligned;
mod block;
pub(crate) mod dispatch;
mod kappa;
mod kernel;
mod pack;
mod plan;

pub use plan::{BatchPlan, FUSE};

use crate::integrate::{Diverged, Run, SolverSettings, Stages, explicit_step};
use crate::system::Problem;
use dispatch::Isa;
use kernel::{Buffers, integrate_on};
use plan::Shape;

/// Why a batch could not be run or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimulateError {
    /// A state of a lane became non-finite.
    #[error(transparent)]
    Diverged(#[from] Diverged),
    /// The input buffer does not hold `inputs × lanes` values.
    #[error("{got} input values given, expected {expected} ({inputs} inputs x {lanes} lanes)")]
    InputCount {
        /// Values given.
        got: usize,
        /// Values expected.
        expected: usize,
        /// Inputs of the plan.
        inputs: usize,
        /// Lanes asked for.
        lanes: usize,
    },
    /// The batch asked for no lanes, or more than the simulator holds.
    #[error("a batch needs between 1 and {capacity} lanes, got {lanes}")]
    LaneCount {
        /// Lanes asked for.
        lanes: usize,
        /// The simulator's capacity.
        capacity: usize,
    },
    /// The simulator was built for another plan.
    #[error("the simulator's buffers were sized for a different plan")]
    PlanMismatch,
}

/// The lane a divergence of a batch happened in (0 when it is not a lane's), and that lane's
/// inputs by name from a batch's `inputs[j*lanes + l]`: what collocation and Monte Carlo name
/// in their errors.
pub fn diverged_lane(
    diverged: &Diverged,
    system: &crate::system::System,
    inputs: &[f64],
    lanes: usize,
) -> (usize, Vec<(String, f64)>) {
    let lane = match diverged.run {
        Run::Lane { lane } => lane,
        _ => 0,
    };
    let values = system
        .inputs
        .iter()
        .enumerate()
        .map(|(j, input)| (input.name.clone(), inputs[j * lanes + lane]))
        .collect();
    (lane, values)
}

/// Preallocated buffers for batches of up to `capacity` lanes of one plan; one per thread.
#[derive(Debug, Clone)]
pub struct BatchSimulator {
    capacity: usize,
    /// The instruction set the lane loops run in.
    isa: Isa,
    shape: Shape,
    buffers: Buffers<f64>,
}

impl BatchSimulator {
    /// Buffers for batches of at most `capacity` lanes (at least 1) of `plan`.
    pub fn new(plan: &BatchPlan, capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            capacity,
            isa: Isa::detected(),
            shape: plan.shape(),
            buffers: Buffers::new(plan, capacity),
        }
    }

    /// The most lanes a batch may have.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The same simulator running its lane loops in `isa` (one the CPU supports), for tests
    /// that compare the dispatch paths.
    #[cfg(test)]
    pub(crate) fn on(mut self, isa: Isa) -> Self {
        self.isa = isa;
        self
    }

    /// Integrates `lanes` lanes with inputs `inputs[j*lanes + l]`, calling
    /// `observer(k, t_k, states)` at every recorded step (including k = 0 and the last) with
    /// `states[s*lanes + l]`. Allocation-free. See the module for an example.
    ///
    /// # Errors
    ///
    /// [`SimulateError::PlanMismatch`] if the simulator was built for another plan;
    /// [`SimulateError::LaneCount`] unless `1 ≤ lanes ≤ capacity`;
    /// [`SimulateError::InputCount`] unless `inputs` holds `inputs × lanes` values;
    /// [`SimulateError::Diverged`] (with [`Run::Lane`]) as soon as a state of a lane is NaN or
    /// infinite (checked after every step).
    pub fn run(
        &mut self,
        plan: &BatchPlan,
        inputs: &[f64],
        lanes: usize,
        observer: &mut impl FnMut(usize, f64, &[f64]),
    ) -> Result<(), SimulateError> {
        if plan.shape() != self.shape {
            return Err(SimulateError::PlanMismatch);
        }
        if lanes == 0 || lanes > self.capacity {
            return Err(SimulateError::LaneCount {
                lanes,
                capacity: self.capacity,
            });
        }
        let expected = plan.inputs * lanes;
        if inputs.len() != expected {
            return Err(SimulateError::InputCount {
                got: inputs.len(),
                expected,
                inputs: plan.inputs,
                lanes,
            });
        }
        let b = &mut self.buffers;
        b.load(plan, inputs, lanes);
        let len = plan.states() * lanes;
        let diverged = |x: &[f64], k: usize| -> Result<(), SimulateError> {
            match x[..len].iter().position(|v| !v.is_finite()) {
                None => Ok(()),
                Some(i) => Err(Diverged {
                    step: k,
                    time: plan.grid.time(k),
                    state: plan.state_names[i / lanes].clone(),
                    run: Run::Lane { lane: i % lanes },
                }
                .into()),
            }
        };
        diverged(&b.x, 0)?;
        observer(0, 0.0, &b.x[..len]);
        match integrate_on(self.isa, plan, lanes, b, inputs, observer) {
            Ok(()) => Ok(()),
            Err(k) => diverged(&b.x, k),
        }
    }
}

/// Reference simulation of one input vector with [`Expression::eval`](crate::system::Expression::eval)
/// only: the states at every recorded step, `out[r][s]`. Same stepper and divergence rule as
/// [`BatchSimulator::run`].
///
/// # Errors
///
/// [`SimulateError::InputCount`] unless there is one value per input;
/// [`SimulateError::Diverged`] (with [`Run::Lane`] 0) if a state becomes non-finite.
pub fn simulate_one(
    problem: &Problem,
    settings: &SolverSettings,
    inputs: &[f64],
) -> Result<Vec<Vec<f64>>, SimulateError> {
    let system = problem.system();
    if inputs.len() != system.inputs.len() {
        return Err(SimulateError::InputCount {
            got: inputs.len(),
            expected: system.inputs.len(),
            inputs: system.inputs.len(),
            lanes: 1,
        });
    }
    let n = system.states.len();
    let grid = system.grid;
    let tfs = &system.time_functions;
    let check = |x: &[f64], k: usize| -> Result<(), SimulateError> {
        match x.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(s) => Err(Diverged {
                step: k,
                time: grid.time(k),
                state: system.states[s].name.clone(),
                run: Run::Lane { lane: 0 },
            }
            .into()),
        }
    };
    let mut x = vec![0.0; n];
    system.initial_values(inputs, &mut x);
    check(&x, 0)?;
    let mut out = vec![x.clone()];
    let tableau = settings.integrator.tableau();
    let mut stages = Stages::new(tableau, n);
    let steps = grid.steps();
    for k in 0..steps {
        explicit_step(
            tableau,
            grid.time(k),
            grid.dt(),
            &mut x,
            &mut stages,
            |_, t, y, o| {
                for (o, e) in o.iter_mut().zip(&system.rates) {
                    *o = e.eval(tfs, t, k, inputs, y);
                }
            },
        );
        check(&x, k + 1)?;
        if settings.is_recorded(k + 1, steps) {
            out.push(x.clone());
        }
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::block::Packs;
    use super::kernel::step;
    use super::*;
    use crate::integrate::{Integrator, Real, axpy_check};
    use crate::test_models::{blow_up, decay_normal, mixed, truck_shaped};
    use std::cell::Cell;
    use std::ops::{Add, Mul};

    fn problem(system: crate::system::System) -> Problem {
        Problem::new(system).unwrap()
    }

    /// The mixed test system with every 7th step recorded.
    fn mixed_settings(integrator: Integrator) -> SolverSettings {
        SolverSettings::new(integrator)
            .with_record_every(7)
            .unwrap()
    }

    fn lane_inputs(lanes: usize) -> Vec<f64> {
        // input j of lane l at j*lanes + l
        let mut v = vec![0.0; 3 * lanes];
        for l in 0..lanes {
            let f = l as f64 / lanes as f64;
            v[l] = 0.8 + 0.4 * f;
            v[lanes + l] = 0.5 + f;
            v[2 * lanes + l] = 0.2 + 0.2 * (1.0 - f);
        }
        v
    }

    #[test]
    fn batch_agrees_with_scalar_reference() {
        for integrator in Integrator::ALL {
            let system = problem(mixed());
            let settings = mixed_settings(integrator);
            let plan = BatchPlan::new(&system, settings);
            assert!(
                plan.state_monomials() >= 4,
                "x0^2, x0^3, x1^2, x1^2 x2, ..."
            );
            let lanes = 7;
            let inputs = lane_inputs(lanes);
            let mut sim = BatchSimulator::new(&plan, 16);
            let mut recorded = Vec::new();
            let mut steps = Vec::new();
            sim.run(&plan, &inputs, lanes, &mut |k, t, x| {
                assert_eq!(t, plan.grid().time(k));
                steps.push(k);
                recorded.push(x.to_vec());
            })
            .unwrap();
            assert_eq!(steps, settings.recorded_steps(system.grid.steps()));
            assert_eq!(steps.len(), plan.recorded_len());
            assert_eq!(*steps.last().unwrap(), 300);
            for l in 0..lanes {
                let u: Vec<f64> = (0..3).map(|j| inputs[j * lanes + l]).collect();
                // Alone in a batch of one, the lane gives the same bits.
                let mut alone = Vec::new();
                sim.run(&plan, &u, 1, &mut |_, _, x| alone.push(x.to_vec()))
                    .unwrap();
                for (a, b) in alone.iter().zip(&recorded) {
                    for s in 0..3 {
                        assert_eq!(a[s].to_bits(), b[s * lanes + l].to_bits());
                    }
                }
                let reference = simulate_one(&system, &settings, &u).unwrap();
                assert_eq!(reference.len(), recorded.len());
                for (r, (xr, xb)) in reference.iter().zip(&recorded).enumerate() {
                    for s in 0..3 {
                        let (a, b) = (xb[s * lanes + l], xr[s]);
                        assert!(
                            (a - b).abs() <= 1e-13 * b.abs(),
                            "{integrator:?} lane {l} r {r} s {s}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }

    /// Every recorded state of `lanes` lanes of `plan` on `isa`, as bits.
    fn trajectory_bits(plan: &BatchPlan, isa: Isa, inputs: &[f64], lanes: usize) -> Vec<u64> {
        let mut sim = BatchSimulator::new(plan, lanes).on(isa);
        let mut bits = Vec::new();
        sim.run(plan, inputs, lanes, &mut |_, _, x| {
            bits.extend(x.iter().map(|v| v.to_bits()))
        })
        .unwrap();
        bits
    }

    #[test]
    fn every_dispatch_path_and_the_kappa_table_give_the_same_bits() {
        // Blocks are 8 lanes (portable), 16 (AVX2) and 64 (AVX-512), a batch narrower than a
        // block runs lane by lane, and the last block of a batch overlaps the one before:
        // 13 lanes: portable blocks at 0 and 5, the others lane by lane; 45: AVX2 blocks at 0,
        // 16 and 29; 100: AVX-512 blocks at 0 and 36.
        for lanes in [13, 45, 100] {
            dispatch_case(lanes);
        }
    }

    fn dispatch_case(lanes: usize) {
        let truck = crate::test_models::truck();
        let truck_inputs: Vec<f64> = (0..4 * lanes)
            .map(|i| {
                let (j, l) = (i / lanes, i % lanes);
                [20000.0, 150.0, 120.0, 0.0][j] * (1.0 + 0.01 * l as f64) + 2.0 * l as f64
            })
            .collect();
        for integrator in Integrator::ALL {
            let cases = [
                (
                    problem(mixed()),
                    mixed_settings(integrator),
                    lane_inputs(lanes),
                ),
                (
                    truck.clone(),
                    SolverSettings::new(integrator),
                    truck_inputs.clone(),
                ),
            ];
            for (system, settings, inputs) in cases {
                let plan = BatchPlan::new(&system, settings);
                assert!(plan.kappa_table.is_tabulated(), "both have timed terms");
                let reference = trajectory_bits(&plan, Isa::Portable, &inputs, lanes);
                assert_eq!(reference.len(), plan.recorded_len() * plan.states() * lanes);
                for isa in Isa::available() {
                    let bits = trajectory_bits(&plan, isa, &inputs, lanes);
                    assert!(bits == reference, "{integrator:?} {isa:?}");
                }
                // The time functions evaluated per batch and step, as for a grid too long to
                // tabulate, give the table's bits.
                let mut evaluated = plan.clone();
                evaluated.kappa_table = plan.kappa_table.untabulated();
                let bits = trajectory_bits(&evaluated, Isa::detected(), &inputs, lanes);
                assert!(bits == reference, "{integrator:?} untabulated");
                // Every lane alone (the one-lane kernel) gives its bits in the batch.
                for l in [0, lanes / 2, lanes - 1] {
                    let one: Vec<f64> = (0..plan.inputs()).map(|j| inputs[j * lanes + l]).collect();
                    let alone = trajectory_bits(&plan, Isa::detected(), &one, 1);
                    let n = plan.states();
                    for (r, a) in alone.chunks_exact(n).enumerate() {
                        for (s, &a) in a.iter().enumerate() {
                            let b = reference[(r * n + s) * lanes + l];
                            assert_eq!(a, b, "{integrator:?} lane {l} alone");
                        }
                    }
                }
            }
        }
    }

    fn final_value(system: crate::system::System, integrator: Integrator, inputs: &[f64]) -> f64 {
        let plan = BatchPlan::new(&problem(system), SolverSettings::new(integrator));
        let mut sim = BatchSimulator::new(&plan, 1);
        let mut last = f64::NAN;
        sim.run(&plan, inputs, 1, &mut |_, _, x| last = x[0])
            .unwrap();
        last
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        let k = 1.3;
        let exact = (-k * 2.0f64).exp();
        let e1 = (final_value(decay_normal(k, 0.1), Integrator::Rk4, &[k]) - exact).abs();
        let e2 = (final_value(decay_normal(k, 0.05), Integrator::Rk4, &[k]) - exact).abs();
        let ratio = e1 / e2;
        assert!((15.0..17.0).contains(&ratio), "ratio {ratio}");
        // Euler: first order.
        let e1 = (final_value(decay_normal(k, 0.01), Integrator::Euler, &[k]) - exact).abs();
        let e2 = (final_value(decay_normal(k, 0.005), Integrator::Euler, &[k]) - exact).abs();
        assert!((1.9..2.1).contains(&(e1 / e2)));
    }

    #[test]
    fn divergence_is_reported_with_state_and_lane() {
        let system = problem(blow_up());
        let plan = BatchPlan::new(&system, SolverSettings::default());
        let mut sim = BatchSimulator::new(&plan, 4);
        // Lane 0 has a = 0 (y stays 1), lane 1 has a = 1: dy/dt = y^2 blows up near t = 1.
        let err = sim
            .run(&plan, &[0.0, 1.0], 2, &mut |_, _, _| {})
            .unwrap_err();
        match &err {
            SimulateError::Diverged(Diverged {
                step,
                time,
                state,
                run: Run::Lane { lane },
            }) => {
                let (step, time, lane) = (*step, *time, *lane);
                assert_eq!(state, "y");
                assert_eq!(lane, 1);
                assert!(step > 900 && step < 2000, "step {step}");
                assert!((time - step as f64 * 1e-3).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        assert!(err.to_string().contains("state y"));
        let reference = simulate_one(&system, &SolverSettings::default(), &[1.0]).unwrap_err();
        assert!(matches!(
            reference,
            SimulateError::Diverged(Diverged {
                run: Run::Lane { lane: 0 },
                ..
            })
        ));
    }

    #[test]
    fn every_dispatch_path_reports_the_same_divergence() {
        // 100 lanes (blocks on every path); only lane 70 has a = 1 and blows up.
        let system = problem(blow_up());
        let plan = BatchPlan::new(&system, SolverSettings::default());
        let mut inputs = vec![0.0; 100];
        inputs[70] = 1.0;
        let alone = BatchSimulator::new(&plan, 1)
            .run(&plan, &[1.0], 1, &mut |_, _, _| {})
            .unwrap_err();
        let SimulateError::Diverged(Diverged { step, .. }) = alone else {
            panic!("{alone:?}")
        };
        for isa in Isa::available() {
            let err = BatchSimulator::new(&plan, 100)
                .on(isa)
                .run(&plan, &inputs, 100, &mut |_, _, _| {})
                .unwrap_err();
            match err {
                SimulateError::Diverged(d) => {
                    assert_eq!((d.step, d.run), (step, Run::Lane { lane: 70 }), "{isa:?}")
                }
                other => panic!("{isa:?}: {other:?}"),
            }
        }
    }

    /// Finite values at the edges of the range (zeros, extremes, subnormals) and the
    /// non-finite ones: what every finiteness check must tell apart.
    pub(crate) const EDGE_VALUES: [f64; 12] = [
        0.0,
        -0.0,
        1.0,
        -3.5e300,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        5e-324,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        -f64::NAN,
    ];

    #[test]
    fn the_finiteness_check_flags_exactly_inf_and_nan() {
        for v in EDGE_VALUES {
            let mut x = [v, 1.0, 2.0];
            assert_eq!(axpy_check(&mut x, 0.0, &[0.0; 3]), !v.is_finite(), "{v}");
        }
    }

    #[test]
    fn bad_calls_are_refused() {
        let system = problem(blow_up());
        let plan = BatchPlan::new(&system, SolverSettings::default());
        let mut sim = BatchSimulator::new(&plan, 2);
        assert!(matches!(
            sim.run(&plan, &[0.0; 3], 3, &mut |_, _, _| {}),
            Err(SimulateError::LaneCount { .. })
        ));
        assert!(matches!(
            sim.run(&plan, &[0.0; 3], 2, &mut |_, _, _| {}),
            Err(SimulateError::InputCount { .. })
        ));
        let other = BatchPlan::new(&problem(mixed()), SolverSettings::default());
        assert_eq!(
            sim.run(&other, &[0.0; 3], 1, &mut |_, _, _| {}),
            Err(SimulateError::PlanMismatch)
        );
    }

    thread_local! {
        static OPS: Cell<u64> = const { Cell::new(0) };
    }

    fn count_op() {
        OPS.with(|c| c.set(c.get() + 1));
    }

    /// A number that counts every add and multiply done on it.
    #[derive(Debug, Clone, Copy)]
    struct Counted(f64);

    impl Add for Counted {
        type Output = Counted;
        fn add(self, o: Counted) -> Counted {
            count_op();
            Counted(self.0 + o.0)
        }
    }
    impl Mul for Counted {
        type Output = Counted;
        fn mul(self, o: Counted) -> Counted {
            count_op();
            Counted(self.0 * o.0)
        }
    }
    impl Real for Counted {
        fn from_f64(v: f64) -> Self {
            Counted(v)
        }
        fn to_f64(self) -> f64 {
            self.0
        }
    }

    #[test]
    fn flop_count_matches_executed_operations() {
        // The mixed system (a non-polynomial term: the stepper of `integrate`), and without
        // it under Euler (the fused step).
        let mut polynomial = mixed();
        for rate in &mut polynomial.rates {
            rate.nonpolynomial.clear();
        }
        let mut cases: Vec<_> = Integrator::ALL
            .into_iter()
            .map(|i| (problem(mixed()), mixed_settings(i)))
            .collect();
        cases.push((problem(polynomial), mixed_settings(Integrator::Euler)));
        // 3 lanes: narrower than a block of 4, lane by lane; 8: two blocks. (Where a batch is
        // not a multiple of the block, the last block overlaps the one before and computes
        // some lanes twice, which the count per lane leaves out.)
        for ((system, settings), lanes) in cases.into_iter().flat_map(|c| [(c.clone(), 3), (c, 8)])
        {
            let plan = BatchPlan::new(&system, settings);
            let inputs = lane_inputs(lanes);
            let mut counted = Buffers::<Counted>::new(&plan, lanes);
            let mut plain = Buffers::<f64>::new(&plan, lanes);
            counted.load(&plan, &inputs, lanes);
            plain.load(&plan, &inputs, lanes);
            for k in 0..4 {
                counted.kappas(&plan, k);
                plain.kappas(&plan, k);
                OPS.with(|c| c.set(0));
                step::<_, Packs<[Counted; 2], 2>>(&plan, lanes, k, &mut counted, &inputs);
                let executed = OPS.with(Cell::get);
                assert_eq!(executed, lanes as u64 * plan.flops_per_sample_step());
                step::<_, Packs<[f64; 2], 2>>(&plan, lanes, k, &mut plain, &inputs);
                for (c, v) in counted.x.iter().zip(plain.x.iter()) {
                    assert_eq!(c.0.to_bits(), v.to_bits());
                }
            }
            assert!(plan.flops_per_rhs() > 20);
        }
    }

    /// CPU time of this thread in ns (Linux; 0 elsewhere), for timings on a shared machine.
    pub(crate) fn thread_cpu_ns() -> u64 {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| s.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    }

    /// Release timing of the kernel: `cargo test --release -p gpcsim --lib kernel_speed -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn kernel_speed() {
        let which = std::env::var("GPCSIM_KERNEL_MODEL").unwrap_or_default();
        let system = if which == "truck" {
            crate::test_models::truck()
        } else {
            problem(truck_shaped(2400))
        };
        let plan = BatchPlan::new(&system, SolverSettings::default());
        println!(
            "terms 25, state monomials {}, input monomials {}, passes {}, flops/sample-step {}",
            plan.state_monomials(),
            plan.input_monomials(),
            plan.passes(),
            plan.flops_per_sample_step()
        );
        let all = [32, 64, 96, 120, 128, 136, 256, 384, 512];
        let only: Option<usize> = std::env::var("GPCSIM_KERNEL_LANES")
            .ok()
            .and_then(|v| v.parse().ok());
        for lanes in all.into_iter().filter(|&l| only.is_none_or(|o| o == l)) {
            let mut sim = BatchSimulator::new(&plan, lanes);
            let inputs: Vec<f64> = (0..4 * lanes).map(|i| 1.0 + 1e-3 * i as f64).collect();
            let reps = (20_000 / lanes).max(1);
            let start = std::time::Instant::now();
            let cpu = thread_cpu_ns();
            let mut sink = 0.0;
            for _ in 0..reps {
                sim.run(&plan, &inputs, lanes, &mut |_, _, x| sink += x[0])
                    .unwrap();
            }
            let per = (reps * lanes * 2400) as f64;
            let ns = start.elapsed().as_secs_f64() * 1e9 / per;
            let cpu_ns = (thread_cpu_ns() - cpu) as f64 / per;
            println!(
                "lanes {lanes}: {ns:.2} ns wall, {cpu_ns:.2} ns CPU per sample-step ({sink:.3})"
            );
        }
    }
}
