//! # gpcsim
//!
//! Generalized polynomial chaos (gPC) for uncertainty quantification of ODE systems:
//! Askey families and their Gauss rules, multi-index bases, exact sparse Galerkin tensors, PCE
//! statistics and Sobol' indices, intrusive stochastic Galerkin with an allocation-free online
//! step, non-intrusive collocation, and a reproducible parallel Monte Carlo baseline.
//!
//! The data flow: a [`system::System`] (compiled polynomial ODE with uncertain inputs) is solved by
//! [`galerkin`], [`collocation`] or [`montecarlo`]; the first two give a [`pce::Pce`] trajectory,
//! whose statistics and Sobol' indices come from [`pce`].

pub mod basis;
pub mod collocation;
pub mod convergence;
pub mod distribution;
pub mod family;
pub mod galerkin;
pub mod launch;
pub mod montecarlo;
pub mod pce;
pub mod quadrature;
pub mod simulate;
pub mod stats;
pub mod system;
pub mod tensor;
pub mod tolerance;
