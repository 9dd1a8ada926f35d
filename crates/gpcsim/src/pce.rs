//! Polynomial chaos expansions and their statistics.
//!
//! A PCE of K outputs over an orthonormal basis `{Φ_α}` is
//!
//! ```text
//! y_o(ξ) = Σ_α c_{o,α} Φ_α(ξ).
//! ```
//!
//! Because Φ₀ = 1 and the basis is orthonormal,
//!
//! ```text
//! E[y_o] = c_{o,0},        Var[y_o] = Σ_{α ≠ 0} c_{o,α}² .
//! ```
//!
//! **Sobol' indices straight from the coefficients** (Sudret 2008): for a set of inputs u, with
//! supp α = {d : `α_d` > 0} the inputs a term depends on,
//!
//! ```text
//! partial   S_u     = Σ_{supp α = u}       c_α² / Var    (terms depending on exactly the inputs u)
//! closed    S_u^clo = Σ_{∅ ≠ supp α ⊆ u}   c_α² / Var    (terms depending on inputs of u only)
//! total     S_u^T   = Σ_{supp α ∩ u ≠ ∅}   c_α² / Var    (terms depending on any input of u)
//!
//! first-order  S_j = S_{{j}},     total-effect  S_j^T = S_{{j}}^T
//! ```
//!
//! ## Reference
//! B. Sudret, *Global sensitivity analysis using polynomial chaos expansions*, Reliab. Eng. Syst.
//! Saf. 93 (2008) 964–979.

use crate::basis::Basis;
use crate::family::Family;
use crate::quadrature::TensorRule;
use std::sync::Arc;

/// Why a PCE operation was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PceError {
    /// [`Pce::new`] was given a coefficient vector of the wrong length.
    #[error("{got} coefficients given, expected {expected} ({outputs} outputs x {terms} terms)")]
    CoefficientCount {
        /// Number of coefficients given.
        got: usize,
        /// The number needed, `outputs * terms`.
        expected: usize,
        /// Number of outputs.
        outputs: usize,
        /// Number of basis terms M.
        terms: usize,
    },
    /// The number of families differs from the dimension of the basis.
    #[error("{families} families given for a basis of {dims} dimensions")]
    FamilyCount {
        /// Number of families given.
        families: usize,
        /// Dimension of the basis.
        dims: usize,
    },
    /// An input (dimension) index is out of range.
    #[error("input {index} is out of range (there are {dims} inputs)")]
    InputOutOfRange {
        /// The index given.
        index: usize,
        /// Number of inputs (basis dimensions).
        dims: usize,
    },
    /// [`Pce::project`] was given the wrong number of values.
    #[error("{got} values given for {expected} quadrature nodes x outputs")]
    ValueCount {
        /// Number of values given.
        got: usize,
        /// The number needed, `rule.len() * outputs`.
        expected: usize,
    },
}

/// A polynomial chaos expansion of several outputs over one basis, with one family per input
/// dimension; output `o` has the coefficients `coefficients[o*M..(o+1)*M]`, M = `basis.len()`.
///
/// ```
/// use gpcsim::{basis::Basis, family::Family, pce::Pce};
/// use std::sync::Arc;
/// let basis = Arc::new(Basis::total_degree(2, 1).unwrap()); // 1, ξ₀, ξ₁
/// // y = 5 + 3 ξ₀ + 4 ξ₁
/// let pce = Pce::new(basis, vec![Family::Hermite; 2], 1, vec![5.0, 3.0, 4.0]).unwrap();
/// assert_eq!((pce.mean(0), pce.variance(0), pce.std(0)), (5.0, 25.0, 5.0));
/// assert_eq!(pce.evaluate(&[1.0, -1.0]), [4.0]);
/// assert!((pce.sobol(0).first(0) - 9.0 / 25.0).abs() < 1e-15);
/// ```
#[derive(Debug, Clone)]
pub struct Pce {
    basis: Arc<Basis>,
    families: Vec<Family>,
    outputs: usize,
    coefficients: Vec<f64>,
}

impl Pce {
    /// A PCE from given coefficients, output-major: `coefficients[o*M + i]` is coefficient `i` of
    /// output `o`; `families[d]` is the family of dimension `d`.
    ///
    /// # Errors
    ///
    /// [`PceError::FamilyCount`] unless there is one family per basis dimension;
    /// [`PceError::CoefficientCount`] unless there are `outputs * basis.len()` coefficients.
    pub fn new(
        basis: Arc<Basis>,
        families: Vec<Family>,
        outputs: usize,
        coefficients: Vec<f64>,
    ) -> Result<Self, PceError> {
        if families.len() != basis.dims() {
            return Err(PceError::FamilyCount {
                families: families.len(),
                dims: basis.dims(),
            });
        }
        let expected = outputs * basis.len();
        if coefficients.len() != expected {
            return Err(PceError::CoefficientCount {
                got: coefficients.len(),
                expected,
                outputs,
                terms: basis.len(),
            });
        }
        Ok(Self {
            basis,
            families,
            outputs,
            coefficients,
        })
    }

    /// Pseudo-spectral projection `c_{o,α} = Σ_q w_q y_o(ξ_q) Φ_α(ξ_q)` of values at the nodes
    /// of `rule`: `values[q*outputs + o]` is output `o` at node `q`. The rule's nodes are values
    /// of the standard variables of `families` (build it for the same families).
    ///
    /// The projection is exact when the rule integrates every `y_o Φ_α` exactly, e.g. for `y_o`
    /// a polynomial of degree q and a Gauss rule of
    /// [`GaussRule::points_for_degree`](crate::quadrature::GaussRule::points_for_degree)`(q + p)`
    /// points per dimension; otherwise it carries quadrature (aliasing) error.
    ///
    /// # Errors
    ///
    /// [`PceError::FamilyCount`] unless there is one family per basis dimension;
    /// [`PceError::ValueCount`] unless there are `rule.len() * outputs` values.
    ///
    /// # Panics
    ///
    /// If the rule has fewer dimensions than the basis.
    ///
    /// ```
    /// use gpcsim::{basis::Basis, family::Family, pce::Pce, quadrature::TensorRule};
    /// use std::sync::Arc;
    /// let basis = Arc::new(Basis::total_degree(1, 2).unwrap());
    /// let families = vec![Family::Hermite];
    /// let rule = TensorRule::isotropic(&families, 3).unwrap();
    /// let values: Vec<f64> = (0..rule.len()).map(|q| rule.node(q)[0].powi(2)).collect();
    /// let pce = Pce::project(basis, families, &rule, 1, &values).unwrap();
    /// // ξ² = Φ₀ + √2 Φ₂: mean 1, variance 2
    /// assert!((pce.mean(0) - 1.0).abs() < 1e-14);
    /// assert!((pce.variance(0) - 2.0).abs() < 1e-13);
    /// assert!((pce.evaluate(&[0.5])[0] - 0.25).abs() < 1e-13);
    /// ```
    pub fn project(
        basis: Arc<Basis>,
        families: Vec<Family>,
        rule: &TensorRule,
        outputs: usize,
        values: &[f64],
    ) -> Result<Self, PceError> {
        if families.len() != basis.dims() {
            return Err(PceError::FamilyCount {
                families: families.len(),
                dims: basis.dims(),
            });
        }
        if values.len() != rule.len() * outputs {
            return Err(PceError::ValueCount {
                got: values.len(),
                expected: rule.len() * outputs,
            });
        }
        let m = basis.len();
        let mut coefficients = vec![0.0; outputs * m];
        let mut phi = vec![0.0; m];
        let evaluator = BasisEvaluator::new(&basis, &families);
        let mut scratch = evaluator.scratch();
        for q in 0..rule.len() {
            evaluator.eval_into(rule.node(q), &mut scratch, &mut phi);
            let w = rule.weights[q];
            for o in 0..outputs {
                let y = values[q * outputs + o] * w;
                let c = &mut coefficients[o * m..(o + 1) * m];
                for (ci, p) in c.iter_mut().zip(&phi) {
                    *ci += y * p;
                }
            }
        }
        Ok(Self {
            basis,
            families,
            outputs,
            coefficients,
        })
    }

    /// The basis.
    pub fn basis(&self) -> &Arc<Basis> {
        &self.basis
    }
    /// The family of each input dimension.
    pub fn families(&self) -> &[Family] {
        &self.families
    }
    /// Number of outputs K.
    pub fn outputs(&self) -> usize {
        self.outputs
    }
    /// Coefficients of output `o`, in basis order.
    ///
    /// # Panics
    ///
    /// If `o >= self.outputs()`.
    pub fn coefficients(&self, o: usize) -> &[f64] {
        let m = self.basis.len();
        &self.coefficients[o * m..(o + 1) * m]
    }
    /// All coefficients, output-major (`outputs * M` values).
    pub fn all_coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// The mean `E[y_o] = c_{o,0}`.
    pub fn mean(&self, o: usize) -> f64 {
        self.coefficients(o)[0]
    }
    /// The variance `Var[y_o] = Σ_{α ≠ 0} c_{o,α}²`.
    pub fn variance(&self, o: usize) -> f64 {
        variance(self.coefficients(o))
    }
    /// The standard deviation √`Var[y_o]`.
    pub fn std(&self, o: usize) -> f64 {
        self.variance(o).sqrt()
    }

    /// Value of every output at the standard-variable point `xi` (one coordinate per dimension).
    ///
    /// # Panics
    ///
    /// If `xi` has fewer coordinates than the basis has dimensions.
    pub fn evaluate(&self, xi: &[f64]) -> Vec<f64> {
        let evaluator = BasisEvaluator::new(&self.basis, &self.families);
        let mut phi = vec![0.0; self.basis.len()];
        evaluator.eval_into(xi, &mut evaluator.scratch(), &mut phi);
        (0..self.outputs)
            .map(|o| {
                self.coefficients(o)
                    .iter()
                    .zip(&phi)
                    .map(|(c, p)| c * p)
                    .sum()
            })
            .collect()
    }

    /// Sobol' indices of output `o`.
    ///
    /// # Panics
    ///
    /// If `o >= self.outputs()`.
    pub fn sobol(&self, o: usize) -> Sobol<'_> {
        Sobol::new(&self.basis, self.coefficients(o))
    }
}

/// `Σ_{α ≠ 0} c_α²`, the variance of an expansion over an orthonormal basis whose term 0 is the
/// constant.
///
/// ```
/// assert_eq!(gpcsim::pce::variance(&[10.0, 3.0, 4.0]), 25.0);
/// ```
pub fn variance(coefficients: &[f64]) -> f64 {
    coefficients.iter().skip(1).map(|c| c * c).sum()
}

/// Evaluates all basis functions at a point (allocation-free after construction).
///
/// ```
/// use gpcsim::{basis::Basis, family::Family, pce::BasisEvaluator};
/// let basis = Basis::total_degree(1, 2).unwrap();
/// let families = [Family::Hermite];
/// let evaluator = BasisEvaluator::new(&basis, &families);
/// let mut scratch = evaluator.scratch();
/// let mut phi = vec![0.0; basis.len()];
/// evaluator.eval_into(&[2.0], &mut scratch, &mut phi);
/// // 1, ξ, (ξ² − 1)/√2 at ξ = 2
/// assert_eq!(phi[..2], [1.0, 2.0]);
/// assert!((phi[2] - 3.0 / 2f64.sqrt()).abs() < 1e-15);
/// ```
#[derive(Debug, Clone)]
pub struct BasisEvaluator<'a> {
    basis: &'a Basis,
    families: &'a [Family],
    max_degree: usize,
}

impl<'a> BasisEvaluator<'a> {
    /// An evaluator of `basis`, with `families[d]` the family of dimension `d`.
    pub fn new(basis: &'a Basis, families: &'a [Family]) -> Self {
        Self {
            basis,
            families,
            max_degree: basis.degree(),
        }
    }
    /// Scratch space for the 1-D values, `families.len() * (degree + 1)` of them; reuse it
    /// across calls to [`BasisEvaluator::eval_into`].
    pub fn scratch(&self) -> Vec<f64> {
        vec![0.0; self.families.len() * (self.max_degree + 1)]
    }
    /// `Φ_α(ξ)` for every term into `out`, in basis order (a shorter `out` gets the first
    /// terms only).
    ///
    /// # Panics
    ///
    /// If `xi` has fewer coordinates than there are families, or `scratch` is shorter than
    /// [`BasisEvaluator::scratch`] makes it.
    pub fn eval_into(&self, xi: &[f64], scratch: &mut [f64], out: &mut [f64]) {
        let stride = self.max_degree + 1;
        for (d, f) in self.families.iter().enumerate() {
            f.orthonormal_into(xi[d], &mut scratch[d * stride..(d + 1) * stride]);
        }
        for (o, alpha) in out.iter_mut().zip(self.basis.iter()) {
            let mut v = 1.0;
            for (d, &a) in alpha.iter().enumerate() {
                v *= scratch[d * stride + a as usize];
            }
            *o = v;
        }
    }
}

/// Sobol' indices of one output, computed from its coefficients (see the
/// [module documentation](self)). Every index is 0 when the variance is 0.
///
/// ```
/// use gpcsim::{basis::Basis, pce::Sobol};
/// let basis = Basis::total_degree(2, 2).unwrap(); // [0,0] [1,0] [0,1] [2,0] [1,1] [0,2]
/// // y = ξ₀ + ξ₀ ξ₁: variance 2, half of it from ξ₀ alone, half from the interaction
/// let c = [0.0, 1.0, 0.0, 0.0, 1.0, 0.0];
/// let s = Sobol::new(&basis, &c);
/// assert_eq!(s.variance(), 2.0);
/// assert_eq!((s.first(0), s.total(0)), (0.5, 1.0));
/// assert_eq!((s.first(1), s.total(1)), (0.0, 0.5));
/// assert_eq!(s.partial(&[0, 1]), 0.5);
/// assert_eq!(s.closed(&[0]), 0.5);
/// assert_eq!(s.first_and_total(), [(0.5, 1.0), (0.0, 0.5)]);
/// ```
#[derive(Debug, Clone)]
pub struct Sobol<'a> {
    basis: &'a Basis,
    coefficients: &'a [f64],
    variance: f64,
}

impl<'a> Sobol<'a> {
    /// The indices of the expansion with `coefficients` over `basis` (term 0 the constant, one
    /// coefficient per term).
    pub fn new(basis: &'a Basis, coefficients: &'a [f64]) -> Self {
        Self {
            basis,
            coefficients,
            variance: variance(coefficients),
        }
    }

    /// Total variance; indices are 0 when it is 0 (a deterministic output).
    pub fn variance(&self) -> f64 {
        self.variance
    }

    fn sum_where(&self, keep: impl Fn(&[u16]) -> bool) -> f64 {
        if self.variance == 0.0 {
            return 0.0;
        }
        let s: f64 = self
            .basis
            .iter()
            .zip(self.coefficients)
            .skip(1)
            .filter(|(a, _)| keep(a))
            .map(|(_, c)| c * c)
            .sum();
        s / self.variance
    }

    /// First-order index Sⱼ: terms in ξⱼ alone.
    ///
    /// # Panics
    ///
    /// If `j` is not a dimension of the basis.
    pub fn first(&self, j: usize) -> f64 {
        self.sum_where(|a| a[j] > 0 && a.iter().enumerate().all(|(d, &v)| d == j || v == 0))
    }

    /// Total-effect index Sᵀⱼ: every term involving ξⱼ.
    ///
    /// # Panics
    ///
    /// If `j` is not a dimension of the basis.
    pub fn total(&self, j: usize) -> f64 {
        self.sum_where(|a| a[j] > 0)
    }

    /// Partial index Sᵤ of exactly the inputs in `subset` (terms whose support is `subset`).
    pub fn partial(&self, subset: &[usize]) -> f64 {
        self.sum_where(|a| (0..a.len()).all(|d| (a[d] > 0) == subset.contains(&d)))
    }

    /// Closed index Sᵤᶜˡᵒ: terms depending only on inputs in `subset`.
    pub fn closed(&self, subset: &[usize]) -> f64 {
        self.sum_where(|a| (0..a.len()).all(|d| a[d] == 0 || subset.contains(&d)))
    }

    /// Total index Sᵤᵀ of a set: terms involving any input of `subset`.
    ///
    /// # Panics
    ///
    /// If an element of `subset` is not a dimension of the basis.
    pub fn total_of(&self, subset: &[usize]) -> f64 {
        self.sum_where(|a| subset.iter().any(|&d| a[d] > 0))
    }

    /// First-order and total indices `(Sⱼ, Sᵀⱼ)` of every input `j`, in one pass over the
    /// coefficients.
    pub fn first_and_total(&self) -> Vec<(f64, f64)> {
        let n = self.basis.dims();
        let mut first = vec![0.0; n];
        let mut total = vec![0.0; n];
        if self.variance > 0.0 {
            for (a, c) in self.basis.iter().zip(self.coefficients).skip(1) {
                let c2 = c * c;
                let mut support = a
                    .iter()
                    .enumerate()
                    .filter(|&(_, &v)| v > 0)
                    .map(|(d, _)| d);
                let d0 = support.next();
                let alone = support.next().is_none();
                for (d, &v) in a.iter().enumerate() {
                    if v > 0 {
                        total[d] += c2;
                    }
                }
                if alone && let Some(d) = d0 {
                    first[d] += c2;
                }
            }
            for d in 0..n {
                first[d] /= self.variance;
                total[d] /= self.variance;
            }
        }
        first.into_iter().zip(total).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::GaussRule;
    use std::f64::consts::PI;

    /// Ishigami f = sin x₁ + a sin² x₂ + b x₃⁴ sin x₁, xᵢ ~ U(−π, π).
    fn ishigami_pce(degree: usize, points: usize) -> Pce {
        let (a, b) = (7.0, 0.1);
        let fams = vec![Family::Legendre; 3];
        let basis = Arc::new(Basis::total_degree(3, degree).unwrap());
        let rule = TensorRule::isotropic(&fams, points).unwrap();
        let values: Vec<f64> = (0..rule.len())
            .map(|q| {
                let x: Vec<f64> = rule.node(q).iter().map(|&xi| PI * xi).collect();
                x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
            })
            .collect();
        Pce::project(basis, fams, &rule, 1, &values).unwrap()
    }

    #[test]
    fn ishigami_sobol_indices_match_closed_form() {
        // Closed forms (Ishigami & Homma 1990; Sudret 2008, Table 1) for a = 7, b = 0.1.
        let (a, b) = (7.0f64, 0.1f64);
        let pi4 = PI.powi(4);
        let v1 = 0.5 * (1.0 + b * pi4 / 5.0).powi(2);
        let v2 = a * a / 8.0;
        let v13 = b * b * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
        let var = v1 + v2 + v13;
        let pce = ishigami_pce(12, 20);
        let mean = a / 2.0;
        assert!((pce.mean(0) - mean).abs() < 1e-3);
        assert!((pce.variance(0) / var - 1.0).abs() < 1e-3);
        let s = pce.sobol(0);
        let expected_first = [v1 / var, v2 / var, 0.0];
        let expected_total = [(v1 + v13) / var, v2 / var, v13 / var];
        // The issue's rounded figures: S1 = 0.3139, S2 = 0.4424, ST1 = 0.5576, ST3 = 0.2437.
        assert!((expected_first[0] - 0.3139).abs() < 1e-4);
        assert!((expected_total[2] - 0.2437).abs() < 1e-4);
        for j in 0..3 {
            assert!((s.first(j) - expected_first[j]).abs() < 1e-3, "S{j}");
            assert!((s.total(j) - expected_total[j]).abs() < 1e-3, "ST{j}");
        }
        let ft = s.first_and_total();
        for (j, (first, total)) in ft.iter().enumerate() {
            assert!((first - s.first(j)).abs() < 1e-15);
            assert!((total - s.total(j)).abs() < 1e-15);
        }
        assert!((s.partial(&[0, 2]) - v13 / var).abs() < 1e-3);
    }

    #[test]
    fn partial_indices_sum_to_one_and_bounds_hold() {
        let pce = ishigami_pce(8, 12);
        let s = pce.sobol(0);
        let subsets: [&[usize]; 7] = [&[0], &[1], &[2], &[0, 1], &[0, 2], &[1, 2], &[0, 1, 2]];
        let sum: f64 = subsets.iter().map(|u| s.partial(u)).sum();
        assert!((sum - 1.0).abs() < 1e-12);
        for j in 0..3 {
            let (f, t) = (s.first(j), s.total(j));
            assert!((0.0..=1.0).contains(&f) && (0.0..=1.0).contains(&t) && f <= t + 1e-15);
        }
        assert!((s.closed(&[0, 1, 2]) - 1.0).abs() < 1e-12);
        assert!((s.total_of(&[0, 2]) - (1.0 - s.closed(&[1]))).abs() < 1e-12);
    }

    #[test]
    fn evaluate_reproduces_a_polynomial() {
        // y = 1 + 2 xi0 + 3 (xi0^2 - 1)/sqrt 2 xi1 in Hermite x Legendre.
        let fams = vec![Family::Hermite, Family::Legendre];
        let basis = Arc::new(Basis::total_degree(2, 3).unwrap());
        let rule = TensorRule::new(&[
            GaussRule::new(Family::Hermite, 4).unwrap(),
            GaussRule::new(Family::Legendre, 4).unwrap(),
        ])
        .unwrap();
        let f = |x: &[f64]| 1.0 + 2.0 * x[0] + 3.0 * x[0] * x[0] * x[1];
        let values: Vec<f64> = (0..rule.len()).map(|q| f(rule.node(q))).collect();
        let pce = Pce::project(basis, fams, &rule, 1, &values).unwrap();
        for x in [[0.3, -0.2], [-1.5, 0.9]] {
            assert!((pce.evaluate(&x)[0] - f(&x)).abs() < 1e-13);
        }
        // E = 1 + 3 E[x0^2] E[x1] = 1; Var = 4 + 9 E[x0^4] E[x1^2] = 4 + 9 * 3 / 3
        assert!((pce.mean(0) - 1.0).abs() < 1e-14);
        assert!((pce.variance(0) - 13.0).abs() < 1e-12);
    }

    #[test]
    fn wrong_sizes_are_refused() {
        let basis = Arc::new(Basis::total_degree(2, 2).unwrap());
        assert!(matches!(
            Pce::new(basis.clone(), vec![Family::Hermite; 2], 1, vec![0.0; 5]),
            Err(PceError::CoefficientCount { .. })
        ));
        assert!(matches!(
            Pce::new(basis, vec![Family::Hermite], 1, vec![0.0; 6]),
            Err(PceError::FamilyCount { .. })
        ));
    }
}

/// A PCE of every state at every recorded time: what Galerkin and collocation both return.
///
/// Coefficient `i` of state `s` at recorded time `r` is `coefficients[(r*states + s)*M + i]`.
///
/// ```
/// use gpcsim::{basis::Basis, family::Family, pce::PceTrajectory};
/// use std::sync::Arc;
/// let basis = Arc::new(Basis::total_degree(1, 1).unwrap()); // 1, ξ
/// let mut trajectory = PceTrajectory::with_capacity(basis, vec![Family::Hermite], 2, 2);
/// trajectory.push(0.0, &[1.0, 0.0, 2.0, 0.5]); // state 0: 1 + 0 ξ, state 1: 2 + 0.5 ξ
/// trajectory.push(0.1, &[1.5, 0.25, 2.0, 2.0]);
/// assert_eq!(trajectory.len(), 2);
/// assert_eq!((trajectory.mean(1, 0), trajectory.std(1, 0)), (1.5, 0.25));
/// let stats = trajectory.statistics();
/// assert_eq!(stats.std(0, 1), 0.5);
/// let sobol = trajectory.sobol_trajectory();
/// assert_eq!(sobol.first(1, 1, 0), 1.0); // one input explains everything
/// assert_eq!(sobol.first(0, 0, 0), 0.0); // zero variance: all indices 0
/// ```
#[derive(Debug, Clone)]
pub struct PceTrajectory {
    /// Recorded times.
    pub times: Vec<f64>,
    /// The basis, shared by all states and times.
    pub basis: Arc<Basis>,
    /// The family of each input dimension.
    pub families: Vec<Family>,
    /// Number of states.
    pub states: usize,
    /// Coefficients, `times.len() * states * M` values, laid out as above.
    pub coefficients: Vec<f64>,
}

impl PceTrajectory {
    /// An empty trajectory with room for `capacity` recorded times.
    pub fn with_capacity(
        basis: Arc<Basis>,
        families: Vec<Family>,
        states: usize,
        capacity: usize,
    ) -> Self {
        let m = basis.len();
        Self {
            times: Vec::with_capacity(capacity),
            basis,
            families,
            states,
            coefficients: Vec::with_capacity(capacity * states * m),
        }
    }
    /// Appends the coefficients of all states at time `t` (`states * M` values, state-major).
    ///
    /// # Panics
    ///
    /// In debug builds, if `coefficients` does not have `states * M` values.
    pub fn push(&mut self, t: f64, coefficients: &[f64]) {
        debug_assert_eq!(coefficients.len(), self.states * self.basis.len());
        self.times.push(t);
        self.coefficients.extend_from_slice(coefficients);
    }
    /// Number of recorded times.
    pub fn len(&self) -> usize {
        self.times.len()
    }
    /// Whether no time has been recorded.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
    /// Coefficients of state `s` at recorded time `r`.
    ///
    /// # Panics
    ///
    /// If the entry is out of range.
    pub fn coefficients(&self, r: usize, s: usize) -> &[f64] {
        let m = self.basis.len();
        let start = (r * self.states + s) * m;
        &self.coefficients[start..start + m]
    }
    /// Mean of state `s` at recorded time `r`: its coefficient 0.
    pub fn mean(&self, r: usize, s: usize) -> f64 {
        self.coefficients(r, s)[0]
    }
    /// Standard deviation of state `s` at recorded time `r`: `√(Σ_{i ≥ 1} c_i²)`.
    pub fn std(&self, r: usize, s: usize) -> f64 {
        variance(self.coefficients(r, s)).sqrt()
    }
    /// Sobol' indices of state `s` at recorded time `r`.
    pub fn sobol(&self, r: usize, s: usize) -> Sobol<'_> {
        Sobol::new(&self.basis, self.coefficients(r, s))
    }
    /// The PCE of all states at recorded time `r` (one output per state; copies the
    /// coefficients).
    pub fn at(&self, r: usize) -> Pce {
        let m = self.basis.len();
        let start = r * self.states * m;
        Pce {
            basis: self.basis.clone(),
            families: self.families.clone(),
            outputs: self.states,
            coefficients: self.coefficients[start..start + self.states * m].to_vec(),
        }
    }
    /// Means and standard deviations of every state at every recorded time.
    pub fn statistics(&self) -> crate::stats::Statistics {
        let mut stats = crate::stats::Statistics::with_capacity(self.states, self.len());
        let mut mean = vec![0.0; self.states];
        let mut std = vec![0.0; self.states];
        for r in 0..self.len() {
            for s in 0..self.states {
                mean[s] = self.mean(r, s);
                std[s] = self.std(r, s);
            }
            stats.push(self.times[r], &mean, &std);
        }
        stats
    }
    /// First-order and total Sobol' indices of every state and input at every recorded time.
    pub fn sobol_trajectory(&self) -> crate::stats::SobolTrajectory {
        let inputs = self.basis.dims();
        let mut out = crate::stats::SobolTrajectory {
            times: self.times.clone(),
            states: self.states,
            inputs,
            first: Vec::with_capacity(self.len() * self.states * inputs),
            total: Vec::with_capacity(self.len() * self.states * inputs),
        };
        for r in 0..self.len() {
            for s in 0..self.states {
                for (f, t) in self.sobol(r, s).first_and_total() {
                    out.first.push(f);
                    out.total.push(t);
                }
            }
        }
        out
    }
}
