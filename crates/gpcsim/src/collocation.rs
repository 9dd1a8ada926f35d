//! Non-intrusive polynomial chaos by pseudo-spectral projection (stochastic collocation).
//!
//! Each input $u_j = a_j + b_j\,\xi_j$ is an affine image of a standard variable $\xi_j$ of its
//! Askey family ([`Distribution::family`](crate::distribution::Distribution::family)). The
//! states are expanded over the total-degree-$p$ orthonormal basis
//! $\{\Phi_\alpha\}_{|\alpha| \le p}$ of those families, and the coefficients are computed by a
//! quadrature rule $\{(\xi_q, w_q)\}$ of the joint measure:
//! $$ c_{s,\alpha}(t_r) = E\big[x_s(t_r)\,\Phi_\alpha\big]
//!    \approx \sum_q w_q\, x_s(t_r; u(\xi_q))\, \Phi_\alpha(\xi_q), $$
//! the semantics of [`Pce::project`](crate::pce::Pce::project). Every node is one deterministic
//! run of the [batch simulator](crate::simulate); nodes run in parallel chunks and each chunk
//! accumulates its share of the coefficients as the trajectories are produced (no trajectory is
//! stored); chunk shares are added in chunk order, so the result does not depend on the number of
//! threads.
//!
//! ## Grids
//! **Tensor** Gauss: $n$ points per input, $n^d$ nodes. A Gauss rule of $n$ points integrates
//! polynomials of degree $\le 2n - 1$ exactly in each variable, so with $n \ge p + 1$ the
//! projection is *exact* whenever the model output is a polynomial of degree $\le p$ in each
//! $\xi_j$ ($\Phi_\alpha\, x$ then has degree $\le 2p$ per variable). For other outputs the
//! projection is approximate (*aliasing* of the unresolved high-degree part onto the basis).
//!
//! **Smolyak** sparse grid by the combination technique (Smolyak 1963; Gerstner & Griebel 1998):
//! with $Q^{(n)}$ the $n$-point Gauss rule of each input's family, $n(l) = l$ points at 1-D
//! level $l \ge 1$ (linear growth; Gauss rules are not nested) and $q = d + \ell$ for the grid
//! level $\ell \ge 0$,
//! $$ A(q, d) = \sum_{\max(d,\, q-d+1) \le |l| \le q} (-1)^{q-|l|}\binom{d-1}{q-|l|}\;
//!    Q^{(l_1)} \otimes \cdots \otimes Q^{(l_d)} .$$
//! Nodes with exactly equal coordinates (e.g. the 0 of every odd symmetric rule) are merged by
//! adding their weights (some weights are negative). $A(d + \ell, d)$ integrates every
//! polynomial of *total* degree $\le 2\ell + 1$ exactly (Novak & Ritter 1999), so with
//! $\ell \ge p$ the projection of an output of total degree $\le p$ is exact; otherwise it is
//! approximate (aliasing, and the negative weights can amplify it). Level 0 is the single node
//! at the means' standard points; in one dimension level $\ell$ is the $(\ell+1)$-point rule.
//! With linear growth the sparse grid only saves nodes from about four inputs on (in 3-D, level
//! 3 has ~80 nodes against the 64 of the $4^3$ tensor grid; in 6-D, level 2 has at most 91
//! against $3^6 = 729$).
//!
//! Grids whose node count (an upper bound for Smolyak, before merging) exceeds
//! [`Collocation::NODE_LIMIT`] are refused before anything is built.
//!
//! ## References
//! D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton 2010, ch. 7;
//! T. Gerstner, M. Griebel, *Numerical integration using sparse grids*, Numer. Algorithms 18
//! (1998) 209–232; E. Novak, K. Ritter, *Simple cubature formulas with high polynomial exactness*,
//! Constr. Approx. 15 (1999) 499–522.

use crate::basis::{Basis, BasisError};
use crate::family::Family;
use crate::pce::{BasisEvaluator, PceTrajectory};
use crate::quadrature::{GaussRule, QuadratureError, TensorRule};
use crate::simulate::{BatchPlan, BatchSimulator, SimulateError};
use crate::system::System;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// Which quadrature grid the projection uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Grid {
    /// Tensor product of Gauss rules with `points_per_dim` points each.
    Tensor { points_per_dim: usize },
    /// Smolyak combination of Gauss rules, linear growth, grid level `level` (see the module).
    Smolyak { level: usize },
}

/// Why a collocation run was refused or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CollocationError {
    #[error("collocation needs at least one uncertain input")]
    NoInputs,
    #[error("a tensor grid needs at least one point per input")]
    ZeroPoints,
    #[error(
        "the {grid:?} grid over {dims} inputs has about {estimated} nodes, above the limit of {limit}"
    )]
    TooManyNodes {
        grid: Grid,
        dims: usize,
        estimated: u128,
        limit: usize,
    },
    #[error(transparent)]
    Basis(#[from] BasisError),
    #[error(transparent)]
    Quadrature(#[from] QuadratureError),
    #[error(transparent)]
    Simulate(#[from] SimulateError),
    #[error(
        "node {node} (inputs {inputs:?}) diverged: state {state} became non-finite at step {step} (t = {time})"
    )]
    NodeDiverged {
        node: usize,
        inputs: Vec<f64>,
        step: usize,
        time: f64,
        state: String,
    },
}

/// A collocation configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Collocation {
    /// Total degree $p$ of the basis.
    pub degree: usize,
    pub grid: Grid,
}

/// What a run returns.
#[derive(Debug, Clone)]
pub struct CollocationResult {
    /// Coefficients of every state at every recorded time.
    pub pce: PceTrajectory,
    /// Quadrature nodes simulated (after merging, for Smolyak).
    pub nodes: usize,
    pub wall_seconds: f64,
    /// Adds and multiplies per node per time step of the simulation
    /// ([`BatchPlan::flops_per_sample_step`]).
    pub flops_per_step: u64,
}

/// Nodes per simulated batch; fixed, so that results do not depend on the thread count.
const CHUNK: usize = 64;

/// $\binom{n}{k}$ in floating point (small arguments: exact).
fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Upper bound on the Smolyak grid's nodes (before merging): $\sum_l \prod_i l_i$ over the
/// combination's multi-indices, by a convolution over dimensions (no enumeration).
pub fn smolyak_size_bound(dims: usize, level: usize) -> u128 {
    if dims == 0 {
        return 0;
    }
    let q = dims + level;
    // ways[m] = sum over l in N_{>=1}^k with |l| = m of prod l_i, for k dims so far.
    let mut ways: Vec<u128> = (0..=q).map(|m| m as u128).collect();
    ways[0] = 0;
    for _ in 1..dims {
        let mut next = vec![0u128; q + 1];
        for (m, &w) in ways.iter().enumerate() {
            if w == 0 {
                continue;
            }
            for (l, slot) in next.iter_mut().enumerate().take(q + 1).skip(m + 1) {
                *slot = slot.saturating_add(w.saturating_mul((l - m) as u128));
            }
        }
        ways = next;
    }
    let low = dims.max((q + 1).saturating_sub(dims));
    ways[low..=q]
        .iter()
        .fold(0u128, |acc, &w| acc.saturating_add(w))
}

/// Smolyak rule of grid level `level` over `families` (see the module); refuses grids whose
/// bound exceeds `limit` before building anything.
pub fn smolyak_rule(
    families: &[Family],
    level: usize,
    limit: usize,
) -> Result<TensorRule, CollocationError> {
    let d = families.len();
    if d == 0 {
        return Err(CollocationError::NoInputs);
    }
    let estimated = smolyak_size_bound(d, level);
    if estimated > limit as u128 {
        return Err(CollocationError::TooManyNodes {
            grid: Grid::Smolyak { level },
            dims: d,
            estimated,
            limit,
        });
    }
    let q = d + level;
    let max_points = level + 1;
    let rules: Vec<Vec<GaussRule>> = families
        .iter()
        .map(|&f| (1..=max_points).map(|n| GaussRule::new(f, n)).collect())
        .collect::<Result<_, _>>()?;
    let low = d.max((q + 1).saturating_sub(d));
    let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut nodes: Vec<f64> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    let mut l = vec![1usize; d];
    let mut key = vec![0u64; d];
    let mut point = vec![0.0f64; d];
    let mut counter = vec![0usize; d];
    loop {
        let norm: usize = l.iter().sum();
        if (low..=q).contains(&norm) {
            let j = q - norm;
            let sign = if j.is_multiple_of(2) { 1.0 } else { -1.0 };
            let coefficient = sign * binomial(d - 1, j);
            // Tensor product of rules[i][l_i - 1] (odometer, dimension d-1 fastest).
            counter.iter_mut().for_each(|c| *c = 0);
            loop {
                let mut w = coefficient;
                for i in 0..d {
                    let r = &rules[i][l[i] - 1];
                    // -0.0 and 0.0 are the same node.
                    let x = r.nodes[counter[i]] + 0.0;
                    point[i] = x;
                    key[i] = x.to_bits();
                    w *= r.weights[counter[i]];
                }
                match index.get(&key) {
                    Some(&at) => weights[at] += w,
                    None => {
                        index.insert(key.clone(), weights.len());
                        nodes.extend_from_slice(&point);
                        weights.push(w);
                    }
                }
                let mut finished = true;
                for i in (0..d).rev() {
                    counter[i] += 1;
                    if counter[i] < l[i] {
                        finished = false;
                        break;
                    }
                    counter[i] = 0;
                }
                if finished {
                    break;
                }
            }
        }
        // Next multi-index with all l_i >= 1 and |l| <= q (odometer, dimension d-1 fastest;
        // after a carry at i every later entry is 1, so none is skipped).
        let mut finished = true;
        for i in (0..d).rev() {
            l[i] += 1;
            if l.iter().sum::<usize>() <= q {
                finished = false;
                break;
            }
            l[i] = 1;
        }
        if finished {
            break;
        }
    }
    // Drop nodes whose merged weight cancelled exactly.
    let mut rule = TensorRule {
        nodes: Vec::with_capacity(nodes.len()),
        weights: Vec::with_capacity(weights.len()),
        dims: d,
    };
    for (qn, &w) in weights.iter().enumerate() {
        if w != 0.0 {
            rule.nodes.extend_from_slice(&nodes[qn * d..(qn + 1) * d]);
            rule.weights.push(w);
        }
    }
    Ok(rule)
}

/// One chunk's share of the coefficients, `(r*states + s)*M + alpha`.
type Share = Vec<f64>;

impl Collocation {
    /// Refuses grids with more nodes than this.
    pub const NODE_LIMIT: usize = 10_000_000;

    /// Degree `degree` on the tensor grid of `degree + 1` Gauss points per input.
    pub fn new(degree: usize) -> Self {
        Self::tensor(degree, degree + 1)
    }
    pub fn tensor(degree: usize, points_per_dim: usize) -> Self {
        Self {
            degree,
            grid: Grid::Tensor { points_per_dim },
        }
    }
    pub fn smolyak(degree: usize, level: usize) -> Self {
        Self {
            degree,
            grid: Grid::Smolyak { level },
        }
    }

    /// Node count over `dims` inputs: exact for tensor grids, an upper bound (before merging)
    /// for Smolyak grids.
    pub fn estimated_nodes(&self, dims: usize) -> u128 {
        match self.grid {
            Grid::Tensor { points_per_dim } => {
                (0..dims).fold(1u128, |acc, _| acc.saturating_mul(points_per_dim as u128))
            }
            Grid::Smolyak { level } => smolyak_size_bound(dims, level),
        }
    }

    /// The quadrature rule over the standard variables of `families`.
    pub fn rule(&self, families: &[Family]) -> Result<TensorRule, CollocationError> {
        let dims = families.len();
        if dims == 0 {
            return Err(CollocationError::NoInputs);
        }
        let estimated = self.estimated_nodes(dims);
        if estimated > Self::NODE_LIMIT as u128 {
            return Err(CollocationError::TooManyNodes {
                grid: self.grid,
                dims,
                estimated,
                limit: Self::NODE_LIMIT,
            });
        }
        match self.grid {
            Grid::Tensor { points_per_dim } => {
                if points_per_dim == 0 {
                    return Err(CollocationError::ZeroPoints);
                }
                let rules = families
                    .iter()
                    .map(|&f| GaussRule::new(f, points_per_dim))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(TensorRule::with_limit(&rules, Self::NODE_LIMIT)?)
            }
            Grid::Smolyak { level } => smolyak_rule(families, level, Self::NODE_LIMIT),
        }
    }

    /// Projects every state of `system` at every recorded time onto the basis.
    pub fn run(&self, system: &System) -> Result<CollocationResult, CollocationError> {
        let start = Instant::now();
        let plan = BatchPlan::new(system)?;
        let dims = system.inputs.len();
        if dims == 0 {
            return Err(CollocationError::NoInputs);
        }
        let families: Vec<Family> = system
            .inputs
            .iter()
            .map(|i| i.distribution.family())
            .collect();
        let basis = Arc::new(Basis::total_degree(dims, self.degree)?);
        let rule = self.rule(&families)?;
        let nodes = rule.len();
        let m = basis.len();
        let n = plan.states();
        let recorded = plan.recorded_len();
        let entries = recorded * n * m;

        let chunks = nodes.div_ceil(CHUNK);
        let wave = 2 * rayon::current_num_threads().max(1);
        let mut total = vec![0.0; entries];
        let mut first = 0;
        while first < chunks {
            let last = (first + wave).min(chunks);
            let shares: Vec<Result<Share, CollocationError>> = (first..last)
                .into_par_iter()
                .map(|c| self.run_chunk(system, &plan, &basis, &families, &rule, c))
                .collect();
            // Chunk order: the same sums whatever the threads.
            for share in shares {
                for (t, v) in total.iter_mut().zip(&share?) {
                    *t += v;
                }
            }
            first = last;
        }

        let mut pce = PceTrajectory::with_capacity(basis.clone(), families, n, recorded);
        let grid = plan.grid();
        for (r, k) in (0..=grid.steps())
            .filter(|&k| grid.is_recorded(k))
            .enumerate()
        {
            pce.push(grid.time(k), &total[r * n * m..(r + 1) * n * m]);
        }
        Ok(CollocationResult {
            pce,
            nodes,
            wall_seconds: start.elapsed().as_secs_f64(),
            flops_per_step: plan.flops_per_sample_step(),
        })
    }

    /// Simulates nodes `c*CHUNK..` and returns their share of the coefficients.
    fn run_chunk(
        &self,
        system: &System,
        plan: &BatchPlan,
        basis: &Basis,
        families: &[Family],
        rule: &TensorRule,
        c: usize,
    ) -> Result<Share, CollocationError> {
        let first = c * CHUNK;
        let lanes = (rule.len() - first).min(CHUNK);
        let dims = rule.dims;
        let m = basis.len();
        let n = plan.states();
        // Inputs of the nodes, and w_q * Phi(xi_q) once per node.
        let mut inputs = vec![0.0; dims * lanes];
        let mut wphi = vec![0.0; lanes * m];
        let evaluator = BasisEvaluator::new(basis, families);
        let mut scratch = evaluator.scratch();
        for l in 0..lanes {
            let q = first + l;
            let xi = rule.node(q);
            for (j, input) in system.inputs.iter().enumerate() {
                inputs[j * lanes + l] = input.distribution.from_standard(xi[j]);
            }
            let row = &mut wphi[l * m..(l + 1) * m];
            evaluator.eval_into(xi, &mut scratch, row);
            let w = rule.weights[q];
            for v in row.iter_mut() {
                *v *= w;
            }
        }
        let mut share = vec![0.0; plan.recorded_len() * n * m];
        let mut sim = BatchSimulator::new(plan, lanes);
        let mut r = 0;
        let result = sim.run(plan, &inputs, lanes, &mut |_, _, x| {
            let block = &mut share[r * n * m..(r + 1) * n * m];
            for s in 0..n {
                let coefficients = &mut block[s * m..(s + 1) * m];
                for l in 0..lanes {
                    let y = x[s * lanes + l];
                    let phi = &wphi[l * m..(l + 1) * m];
                    for (cf, &p) in coefficients.iter_mut().zip(phi) {
                        *cf += y * p;
                    }
                }
            }
            r += 1;
        });
        match result {
            Ok(()) => Ok(share),
            Err(SimulateError::Diverged {
                step,
                time,
                state,
                lane,
            }) => Err(CollocationError::NodeDiverged {
                node: first + lane,
                inputs: (0..dims).map(|j| inputs[j * lanes + lane]).collect(),
                step,
                time,
                state,
            }),
            Err(e) => Err(e.into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::{Beta, Distribution, Gamma, Normal, Uniform};
    use crate::simulate::tests::{poly, states, term};
    use crate::system::{Expression, Input, Integrator, NonPolynomialTerm, Term, TimeGrid};
    use std::f64::consts::PI;

    /// One Euler step of dt = 1 from y = 0: y(1) = f(u) exactly.
    fn static_model(dists: &[Distribution], f: Expression) -> System {
        System {
            name: "static".into(),
            states: states(&["y"]),
            inputs: dists
                .iter()
                .enumerate()
                .map(|(j, &distribution)| Input {
                    name: format!("u{j}"),
                    distribution,
                })
                .collect(),
            time_functions: vec![],
            initial: vec![poly(vec![])],
            rates: vec![f],
            grid: TimeGrid::new(1.0, 1.0, Integrator::Euler).unwrap(),
        }
    }

    fn input_term(c: f64, powers: &[(usize, u32)]) -> Term {
        term(c, None, powers, &[])
    }

    /// Raw moments $E[u^k]$, $k = 0..=4$, by a 10-point Gauss rule of the family (exact).
    fn moments(d: Distribution) -> [f64; 7] {
        let rule = GaussRule::new(d.family(), 10).unwrap();
        std::array::from_fn(|k| rule.integrate(|xi| d.from_standard(xi).powi(k as i32)))
    }

    #[test]
    fn polynomial_outputs_are_projected_exactly() {
        let dists: [Distribution; 2] = [
            Normal::new(1.0, 0.5).unwrap().into(),
            Uniform::new(0.0, 2.0).unwrap().into(),
        ];
        // f = 1 + 2 u0 + 3 u0^2 u1: degree 3.
        let f = poly(vec![
            input_term(1.0, &[]),
            input_term(2.0, &[(0, 1)]),
            input_term(3.0, &[(0, 2), (1, 1)]),
        ]);
        let res = Collocation::new(3).run(&static_model(&dists, f)).unwrap();
        assert_eq!(res.nodes, 16);
        let pce = &res.pce;
        assert_eq!(pce.len(), 2);
        // Closed forms: E[u0] = 1, E[u0^2] = 1.25, E[u0^3] = 1.75, E[u0^4] = 2.6875,
        // E[u1] = 1, E[u1^2] = 4/3.
        let mean = 1.0 + 2.0 + 3.0 * 1.25;
        let second = 1.0 + 4.0 * 1.25 + 9.0 * 2.6875 * (4.0 / 3.0) + 4.0 + 6.0 * 1.25 + 12.0 * 1.75;
        assert!((pce.mean(1, 0) - mean).abs() < 1e-13 * mean);
        let var = second - mean * mean;
        assert!((pce.std(1, 0).powi(2) - var).abs() < 1e-12 * var);
        assert!((var - 25.1875).abs() < 1e-12);
        // At t = 0 everything is zero.
        assert!(pce.coefficients(0, 0).iter().all(|&c| c == 0.0));
        // The expansion reproduces f everywhere.
        let at = pce.at(1);
        for xi in [[0.3, -0.7], [-2.1, 0.95], [1.7, 0.0]] {
            let u0 = dists[0].from_standard(xi[0]);
            let u1 = dists[1].from_standard(xi[1]);
            let exact = 1.0 + 2.0 * u0 + 3.0 * u0 * u0 * u1;
            assert!((at.evaluate(&xi)[0] - exact).abs() < 1e-12 * exact.abs().max(1.0));
        }
        // Degree-4 terms vanish when projecting with a degree-4 basis and 5 points.
        let f = poly(vec![input_term(3.0, &[(0, 2), (1, 1)])]);
        let res = Collocation::new(4).run(&static_model(&dists, f)).unwrap();
        let basis = res.pce.basis.clone();
        for i in 0..basis.len() {
            if basis.term_degree(i) == 4 {
                assert!(res.pce.coefficients(1, 0)[i].abs() < 1e-12);
            }
        }
    }

    #[test]
    fn smolyak_reproduces_polynomial_moments_exactly() {
        let dists: [Distribution; 3] = [
            Normal::new(0.5, 0.2).unwrap().into(),
            Beta::new(2.0, 3.0, -1.0, 2.0).unwrap().into(),
            Gamma::new(2.0, 0.5).unwrap().into(),
        ];
        // f = 0.5 + u0 u1 + u2^2 - u0 u2 + u1^3: total degree 3.
        let f = poly(vec![
            input_term(0.5, &[]),
            input_term(1.0, &[(0, 1), (1, 1)]),
            input_term(1.0, &[(2, 2)]),
            input_term(-1.0, &[(0, 1), (2, 1)]),
            input_term(1.0, &[(1, 3)]),
        ]);
        let system = static_model(&dists, f);
        let [m0, m1, m2] = [moments(dists[0]), moments(dists[1]), moments(dists[2])];
        let mean = 0.5 + m0[1] * m1[1] + m2[2] - m0[1] * m2[1] + m1[3];
        let tensor = Collocation::new(3).run(&system).unwrap();
        let sparse = Collocation::smolyak(3, 3).run(&system).unwrap();
        for res in [&tensor, &sparse] {
            assert!((res.pce.mean(1, 0) - mean).abs() < 1e-12 * mean.abs());
        }
        let scale = tensor.pce.std(1, 0);
        for (a, b) in tensor
            .pce
            .coefficients(1, 0)
            .iter()
            .zip(sparse.pce.coefficients(1, 0))
        {
            assert!((a - b).abs() < 1e-11 * scale, "{a} vs {b}");
        }
        // A lower level is exact only for lower degrees: level 1 integrates total degree 3,
        // not the degree-6 products behind the variance.
        let low = Collocation::smolyak(3, 1).run(&system).unwrap();
        assert!((low.pce.std(1, 0) - scale).abs() > 1e-6 * scale);
    }

    #[test]
    fn smolyak_rule_structure() {
        let fams = [Family::Hermite, Family::Legendre, Family::Legendre];
        for level in 0..5 {
            let rule = smolyak_rule(&fams, level, usize::MAX).unwrap();
            let sum: f64 = rule.weights.iter().sum();
            assert!((sum - 1.0).abs() < 1e-13, "level {level}: {sum}");
            assert!(rule.len() as u128 <= smolyak_size_bound(3, level));
            // Exact for total degree 2 level + 1: E[xi0^2 xi1^2 xi2^(2l-3)] etc.
            let exact = |a: i32, b: i32, c: i32| -> f64 {
                let h = |k: i32| {
                    if k % 2 == 1 {
                        0.0
                    } else {
                        (1..k).step_by(2).map(f64::from).product::<f64>()
                    }
                };
                let lg = |k: i32| {
                    if k % 2 == 1 {
                        0.0
                    } else {
                        1.0 / f64::from(k + 1)
                    }
                };
                h(a) * lg(b) * lg(c)
            };
            let deg = 2 * level as i32 + 1;
            for (a, b) in [(0, 0), (deg - 1, 1), (2, deg - 2), (deg, 0)] {
                let c = deg - a - b;
                if a < 0 || b < 0 || c < 0 {
                    continue;
                }
                let approx: f64 = (0..rule.len())
                    .map(|q| {
                        let x = rule.node(q);
                        rule.weights[q] * x[0].powi(a) * x[1].powi(b) * x[2].powi(c)
                    })
                    .sum();
                assert!(
                    (approx - exact(a, b, c)).abs() < 1e-12 * exact(a, b, c).abs().max(1.0),
                    "level {level}: {a} {b} {c}: {approx}"
                );
            }
        }
        // Level 0 is the single node at the standard means; 1-D level l is the (l+1)-point rule.
        let zero = smolyak_rule(&fams, 0, 10).unwrap();
        assert_eq!((zero.len(), zero.node(0)), (1, &[0.0, 0.0, 0.0][..]));
        let one_d = smolyak_rule(&[Family::Hermite], 4, 10).unwrap();
        assert_eq!(
            one_d,
            TensorRule::new(&[GaussRule::new(Family::Hermite, 5).unwrap()]).unwrap()
        );
        // Merging: without it, level 2 in 3-D would have the bound's node count.
        let two = smolyak_rule(&fams, 2, usize::MAX).unwrap();
        assert!((two.len() as u128) < smolyak_size_bound(3, 2));
        // Sparse pays off in more dimensions: 6-D level 2 (exact to total degree 5) vs 3^6.
        let six = smolyak_rule(&[Family::Legendre; 6], 2, usize::MAX).unwrap();
        assert!(six.len() < 729 / 5, "{}", six.len());
        // Bound by enumeration for small cases: level 1 in 2-D is 2x1 + 1x2 + 1x1 = 5 nodes.
        assert_eq!(smolyak_size_bound(2, 1), 5);
    }

    #[test]
    fn ishigami_sobol_indices_from_a_tensor_grid() {
        let (a, b) = (7.0, 0.1);
        let u: Distribution = Uniform::new(-PI, PI).unwrap().into();
        let h = NonPolynomialTerm::new("ishigami", vec![0, 1, 2], vec![], move |_, _, u, _| {
            u[0].sin() + a * u[1].sin().powi(2) + b * u[2].powi(4) * u[0].sin()
        });
        let f = Expression {
            terms: vec![],
            nonpolynomial: vec![h],
        };
        let res = Collocation::tensor(12, 20)
            .run(&static_model(&[u, u, u], f))
            .unwrap();
        assert_eq!(res.nodes, 8000);
        let pi4 = PI.powi(4);
        let v1 = 0.5 * (1.0 + b * pi4 / 5.0).powi(2);
        let v2 = a * a / 8.0;
        let v13 = b * b * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
        let var = v1 + v2 + v13;
        assert!((res.pce.mean(1, 0) - a / 2.0).abs() < 1e-3);
        assert!((res.pce.std(1, 0).powi(2) / var - 1.0).abs() < 1e-3);
        let s = res.pce.sobol(1, 0);
        let first = [v1 / var, v2 / var, 0.0];
        let total = [(v1 + v13) / var, v2 / var, v13 / var];
        for j in 0..3 {
            assert!((s.first(j) - first[j]).abs() < 1e-3, "S{j} {}", s.first(j));
            assert!((s.total(j) - total[j]).abs() < 1e-3, "ST{j} {}", s.total(j));
        }
    }

    fn decay_uniform() -> System {
        System {
            name: "decay".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "k".into(),
                distribution: Uniform::new(0.5, 1.5).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
            grid: TimeGrid::new(1.0, 1e-3, Integrator::Euler)
                .unwrap()
                .with_record_every(100)
                .unwrap(),
        }
    }

    #[test]
    fn decay_mean_matches_the_exact_euler_solution() {
        let res = Collocation::tensor(8, 16).run(&decay_uniform()).unwrap();
        assert_eq!(res.pce.len(), 11);
        // E[(1 - k dt)^n], k = 1 + 0.5 xi, by 600-point Gauss–Legendre: exact (degree <= 1199).
        let fine = GaussRule::new(Family::Legendre, 600).unwrap();
        for r in 0..res.pce.len() {
            let steps = (100 * r) as i32;
            let y = |xi: f64| (1.0 - (1.0 + 0.5 * xi) * 1e-3).powi(steps);
            let mean = fine.integrate(y);
            let var = fine.integrate(|xi| y(xi).powi(2)) - mean * mean;
            assert!((res.pce.mean(r, 0) / mean - 1.0).abs() < 1e-10, "r {r}");
            if r > 0 {
                assert!((res.pce.std(r, 0) / var.sqrt() - 1.0).abs() < 1e-8, "r {r}");
            }
        }
        assert_eq!(res.flops_per_step, 3);
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        // 3 inputs x 6 points = 216 nodes: 4 chunks.
        let mut system = decay_uniform();
        system.inputs.push(Input {
            name: "a".into(),
            distribution: Normal::new(0.1, 0.02).unwrap().into(),
        });
        system.inputs.push(Input {
            name: "b".into(),
            distribution: Gamma::new(3.0, 0.1).unwrap().into(),
        });
        system.rates[0]
            .terms
            .push(term(1.0, None, &[(1, 1), (2, 1)], &[]));
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| Collocation::tensor(4, 6).run(&system).unwrap())
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one.nodes, 216);
        for (a, b) in one.pce.coefficients.iter().zip(&two.pce.coefficients) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }

    #[test]
    fn oversized_grids_and_bad_inputs_are_refused() {
        let mut system = decay_uniform();
        let extra = system.inputs[0].clone();
        system.inputs = vec![extra; 4];
        let err = Collocation::tensor(2, 100).run(&system).unwrap_err();
        assert_eq!(
            err,
            CollocationError::TooManyNodes {
                grid: Grid::Tensor {
                    points_per_dim: 100
                },
                dims: 4,
                estimated: 100_000_000,
                limit: Collocation::NODE_LIMIT,
            }
        );
        assert!(err.to_string().contains("100000000"));
        assert!(matches!(
            Collocation::smolyak(2, 60).run(&system),
            Err(CollocationError::TooManyNodes { .. })
        ));
        assert_eq!(
            Collocation::tensor(2, 0).run(&system).unwrap_err(),
            CollocationError::ZeroPoints
        );
        system.inputs.clear();
        system.rates = vec![poly(vec![term(-1.0, None, &[], &[(0, 1)])])];
        assert_eq!(
            Collocation::new(2).run(&system).unwrap_err(),
            CollocationError::NoInputs
        );
    }

    #[test]
    fn divergence_names_the_node() {
        // dy/dt = k y^2 from y = 1 blows up at t = 1/k for the larger nodes.
        let mut system = decay_uniform();
        system.rates = vec![poly(vec![term(1.0, None, &[(0, 1)], &[(0, 2)])])];
        system.grid = TimeGrid::new(2.0, 1e-3, Integrator::Euler).unwrap();
        match Collocation::new(3).run(&system).unwrap_err() {
            CollocationError::NodeDiverged {
                node,
                inputs,
                state,
                ..
            } => {
                assert_eq!(state, "y");
                assert!(node < 4);
                assert!(inputs[0] > 0.5);
            }
            other => panic!("{other:?}"),
        }
    }
}
