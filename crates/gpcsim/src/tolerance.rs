//! Numerical tolerances, in one place, each with the reason for its size.
//!
//! Exact quantities (Gauss rules on polynomials of degree ≤ 2n − 1, Galerkin tensors, PCE
//! moments) are compared at a few hundred ulps; statistical ones at a number of standard errors.

/// `t_end / Δt` must be within this relative distance of an integer: a few ulps of the
/// quotient, so that 2.4/1e-3 (= 2399.9999999999995) counts as 2400 steps.
pub const WHOLE_STEPS: f64 = 1e-9;

/// Relative accuracy of an exact computation done in floating point with sums of O(100) terms:
/// ≈ 100 ε (ε = `f64::EPSILON` ≈ 2.2 · 10⁻¹⁶, so ≈ 2 · 10⁻¹⁴) with room for conditioning.
pub const EXACT_RELATIVE: f64 = 1e-12;

/// An exact projection computed two ways (sparse Galerkin sums against brute-force tensor
/// quadrature over O(10³) nodes) agrees to this, relative to the largest entry: the quadrature
/// sums have cancellation of a few hundred ulps of their largest term.
pub const PROJECTION_ROUNDING: f64 = 1e-11;

/// Published Gauss–Hermite and Gauss–Legendre tables are given to 1e-13 relative or better.
pub const QUADRATURE_TABLE: f64 = 1e-13;

/// Weights of an n-point rule sum to 1 within this, for n ≤ 200.
pub const WEIGHT_SUM: f64 = 1e-13;

/// Monte Carlo estimates agree with the truth within this many standard errors.
pub const MC_STANDARD_ERRORS: f64 = 4.0;

/// A computed Gauss rule checks itself against its measure (weights sum to 1, mean and variance
/// of the nodes equal the recurrence's closed forms, relative to the standard deviation) to
/// this, and is refused beyond it. Within the families' documented parameter ranges and up to
/// 2000 points the worst measured error is 10⁻¹⁰ (Jacobi exponents near −1 + 10⁻⁶); rules
/// outside lose far more (10⁻⁸ for Laguerre α = 10¹⁶, 100 % for Jacobi a = 10²⁰).
pub const GAUSS_SELF_CHECK: f64 = 1e-9;
