//! # gpcsim
//!
//! Generalized polynomial chaos (gPC) for uncertainty quantification of ODE systems:
//! Askey families and their Gauss rules, multi-index bases, exact sparse Galerkin tensors, PCE
//! statistics and Sobol' indices, intrusive stochastic Galerkin with an allocation-free online
//! step, non-intrusive collocation, and a reproducible parallel Monte Carlo baseline.
//!
//! The data flow: a [`system::System`] (compiled polynomial ODE with uncertain inputs) is
//! validated once into a [`system::Problem`]; any [`method::Method`] — stochastic Galerkin,
//! collocation, Monte Carlo — solves it into one [`method::Solution`] (statistics over time, the
//! PCE trajectory where there is one, cost, exactness, error estimate). Every method integrates
//! time with the one stepper of [`integrate`] under [`integrate::SolverSettings`] kept apart
//! from the problem; [`simulate`] is the deterministic batch simulator behind collocation and
//! Monte Carlo, [`galerkin`] the on-board offline/online object.
//!
//! ## On-board prediction
//!
//! Prepare once (offline), then predict from the current coefficient state over a horizon,
//! repeatedly, into caller-owned buffers; nothing is allocated per step.
//!
//! ```
//! use gpcsim::{galerkin::Galerkin, integrate::SolverSettings, test_models};
//!
//! let problem = test_models::truck();                     // the hand-written truck oracle
//! let gpc = Galerkin::new(&problem, 3, SolverSettings::default()).unwrap(); // offline
//! let mut workspace = gpc.workspace();
//! let mut x = gpc.initial().to_vec();                      // states × M coefficients
//! let horizon = 500;                                        // 0.5 s ahead
//! let mut trajectory = vec![0.0; horizon * gpc.state_len()];
//! gpc.predict(0, horizon, &mut x, &mut workspace, Some(&mut trajectory)).unwrap();
//! // Mean engine speed after 0.5 s (coefficient 0 of state 0), and its standard deviation.
//! let m = gpc.terms();
//! let mean = x[0];
//! let std = x[1..m].iter().map(|c| c * c).sum::<f64>().sqrt();
//! assert!(mean > 140.0 && mean < 150.0, "{mean}");
//! assert!(std > 1.0 && std < 10.0, "{std}");
//! // Continue from there (e.g. after updating x from a new state estimate).
//! gpc.predict(horizon, horizon, &mut x, &mut workspace, None).unwrap();
//! ```

#![warn(missing_docs)]

pub mod basis;
pub mod collocation;
pub mod convergence;
pub mod design;
pub mod diagnose;
pub mod distribution;
pub mod estimate;
pub mod family;
pub mod galerkin;
pub mod input_map;
pub mod integrate;
pub mod method;
pub mod montecarlo;
pub mod pce;
pub mod quadrature;
pub mod regression;
pub mod simulate;
pub mod stability;
pub mod stats;
pub mod surrogate;
pub mod system;
pub mod tensor;
pub mod test_models;
pub mod tolerance;
