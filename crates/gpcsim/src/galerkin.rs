//! Intrusive stochastic Galerkin projection of a [`System`], with an offline phase (bases,
//! sparse tensors, compiled terms: built once) and an allocation-free online phase.
//!
//! Every state is expanded as $x_e(t,\xi) \approx \sum_{i<M} x_{e,i}(t)\Phi_i(\xi)$ over the
//! total-degree basis of degree $p$ of the inputs' own Askey families. Projecting the ODE onto
//! each $\Phi_i$ gives the coefficient system
//! $$ \dot x_{e,i} = \big\langle f_e(t, x(t,\xi), u(\xi))\, \Phi_i \big\rangle .$$
//!
//! **Exactness.** A right-hand side is a sum of terms $c\,g(t)\,U(\xi)\,S(x)$ with $U$ a product of
//! inputs and $S$ a product of states. Terms are grouped by equation and by $U$:
//! $f_e = \sum_U U\,\big(\sum_S \kappa_{e,U,S}(t)\,S\big)$. Each input is affine in its standard
//! variable, so $U$ is a polynomial of degree $\delta_U$, represented exactly. A product of states
//! of degree-$p$ expansions is projected onto degree $q_U = p + \delta_U$ (not $p$) before it is
//! multiplied by $U$: a component of degree $> p + \delta_U$ times $U$ has no component of
//! degree $\le p$, so
//! $$ \langle U\,S\,\Phi_i\rangle = \sum_{\gamma \in B_{q_U}} \langle U\,\Phi_\gamma\,\Phi_i\rangle\,
//!    \langle S\,\Phi_\gamma\rangle \qquad (i < M) $$
//! is exact: it is the fourth-order tensor $\langle\Phi_i\Phi_j\Phi_k\Phi_l\rangle$ factored through
//! third-order ones. Only the rows $\gamma$ that the multiplier $A_U[i,\gamma] = \langle U\Phi_\gamma\Phi_i\rangle$
//! touches are computed. Products of more than two states are chained the same way, each
//! partial product projected onto the degree its remaining factors need.
//!
//! **Non-polynomial terms** ($\exp$, division by an uncertain quantity, ...) are projected
//! pseudo-spectrally at each evaluation on a tensor Gauss rule of $2p+1$ points per input (or
//! $p+1$ where that rule would exceed [`Galerkin::PROJECTION_PREFERRED`] nodes): this is
//! approximate (aliasing and truncation), unlike everything above.
//!
//! ## Reference
//! R. G. Ghanem, P. D. Spanos, *Stochastic Finite Elements: A Spectral Approach*, 1991;
//! D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton 2010, ch. 6.

use crate::basis::{Basis, BasisError};
use crate::family::Family;
use crate::pce::{BasisEvaluator, PceTrajectory};
use crate::quadrature::{QuadratureError, TensorRule};
use crate::system::{Integrator, Monomial, System, SystemError};
use crate::tensor::{TensorBuilder, TensorError};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Instant;

/// Why a Galerkin problem could not be prepared or solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GalerkinError {
    #[error(transparent)]
    System(#[from] SystemError),
    #[error(transparent)]
    Basis(#[from] BasisError),
    #[error(transparent)]
    Tensor(#[from] TensorError),
    #[error(transparent)]
    Quadrature(#[from] QuadratureError),
    #[error("the system has no uncertain inputs: nothing to expand")]
    NoInputs,
    #[error(
        "simulation diverged at step {step} (t = {time}): state {state} has a non-finite coefficient"
    )]
    Diverged {
        step: usize,
        time: f64,
        state: String,
    },
    #[error(
        "non-polynomial terms need a {points}-point projection rule per evaluation (limit {limit}); use collocation"
    )]
    ProjectionRuleTooLarge { points: u128, limit: usize },
    #[error("buffer {what} has length {got}, expected {expected}")]
    BufferLength {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("start step {start} plus horizon {horizon} is past the last step {last}")]
    HorizonPastEnd {
        start: usize,
        horizon: usize,
        last: usize,
    },
}

/// Counts floating-point operations as the kernel executes them (zero-cost when `()`).
pub trait FlopCounter {
    fn add(&mut self, flops: u64);
}
impl FlopCounter for () {
    #[inline(always)]
    fn add(&mut self, _: u64) {}
}
impl FlopCounter for u64 {
    #[inline(always)]
    fn add(&mut self, flops: u64) {
        *self += flops;
    }
}

/// Where a state monomial's expansion lives during an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Source {
    /// The constant 1: the unit vector $e_0$.
    One,
    /// A state's own coefficients (degree $p$).
    State(usize),
    /// A computed product, slot in the workspace.
    Product(usize),
}

/// A term's contribution to $\kappa(t)$: coefficient times an optional time function.
#[derive(Debug, Clone, Copy)]
struct KappaPart {
    coefficient: f64,
    time_function: Option<usize>,
}

#[derive(Debug, Clone)]
struct Member {
    source: Source,
    kappa: Vec<KappaPart>,
}

/// Sparse matrix with rows over $B_p$ and columns over a larger basis.
#[derive(Debug, Clone)]
struct Csr {
    row_start: Vec<u32>,
    cols: Vec<u32>,
    values: Vec<f64>,
}

impl Csr {
    fn nnz(&self) -> usize {
        self.values.len()
    }
}

/// Terms of one equation sharing one input monomial $U$.
#[derive(Debug, Clone)]
struct Group {
    equation: usize,
    /// `None` when $U = 1$.
    multiplier: Option<Csr>,
    /// Length of the inner sum (size of $B_{q_U}$).
    inner_len: usize,
    members: Vec<Member>,
}

/// All products of two states, fused into one pass over a symmetric third-order tensor.
#[derive(Debug, Clone)]
struct QuadraticBlock {
    /// Output rows (indices in the product basis).
    rows: Vec<u32>,
    /// Per row: diagonal entries (j, j) ...
    diag_start: Vec<u32>,
    /// Offsets `j * involved.len()` into the interleaved coefficients.
    diag_j: Vec<u32>,
    diag_v: Vec<f64>,
    /// ... and strictly upper entries (j < k), each standing for (j,k) and (k,j).
    off_start: Vec<u32>,
    off_jk: Vec<(u32, u32)>,
    off_v: Vec<f64>,
    /// States that appear in some product; their coefficients are interleaved per step as
    /// `X[j*involved.len() + a]` so that one entry's operands share cache lines.
    involved: Vec<usize>,
    /// (product slot, offset of state a, offset of state b) into an interleaved row; squares
    /// (a == b) and cross products are kept apart for their kernels.
    squares: Vec<(usize, usize, usize)>,
    crosses: Vec<(usize, usize, usize)>,
}

/// A product `left * state` for monomials of degree >= 3.
#[derive(Debug, Clone)]
struct ChainProduct {
    slot: usize,
    left: usize,
    state: usize,
    rows: Vec<u32>,
    row_start: Vec<u32>,
    jk: Vec<(u32, u32)>,
    values: Vec<f64>,
}

/// Pseudo-spectral projection of non-polynomial terms.
#[derive(Debug, Clone)]
struct Projection {
    rule: TensorRule,
    /// $\Phi_i(\xi_q)$, node-major.
    phi: Vec<f64>,
    /// Input values at each node, node-major.
    inputs: Vec<f64>,
}

/// Sizes reported after the offline phase.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TensorReport {
    pub name: String,
    pub nonzeros: usize,
}

/// The offline phase: everything needed to step the coefficient ODE.
#[derive(Debug, Clone)]
pub struct Galerkin {
    system: System,
    degree: usize,
    basis: Arc<Basis>,
    families: Vec<Family>,
    states: usize,
    m: usize,
    /// Product slots: length of each dense product buffer.
    product_lens: Vec<usize>,
    quadratic: Option<QuadraticBlock>,
    chains: Vec<ChainProduct>,
    groups: Vec<Group>,
    projection: Option<Projection>,
    initial: Vec<f64>,
    tensors: Vec<TensorReport>,
    offline_seconds: f64,
}

/// Preallocated buffers for the online phase.
#[derive(Debug, Clone)]
pub struct Workspace {
    products: Vec<Vec<f64>>,
    interleaved: Vec<f64>,
    inner: Vec<f64>,
    time_values: Vec<f64>,
    stages: [Vec<f64>; 4],
    stage_state: Vec<f64>,
    node_states: Vec<f64>,
    node_inputs: Vec<f64>,
}

impl Galerkin {
    /// Refuse non-polynomial projection rules larger than this many nodes.
    pub const PROJECTION_LIMIT: usize = 200_000;
    /// Use the finer 2p+1-point projection rule while it has at most this many nodes.
    pub const PROJECTION_PREFERRED: usize = 10_000;
    /// Refuse any offline tensor estimated above this size
    /// before it is built (building takes about twice that for a moment).
    pub const TENSOR_BYTE_LIMIT: u64 = 2 << 30;

    /// The offline phase for degree `degree`.
    pub fn new(system: &System, degree: usize) -> Result<Self, GalerkinError> {
        let started = Instant::now();
        system.validate()?;
        let n = system.inputs.len();
        if n == 0 {
            return Err(GalerkinError::NoInputs);
        }
        let families: Vec<Family> = system
            .inputs
            .iter()
            .map(|i| i.distribution.family())
            .collect();
        let basis = Arc::new(Basis::total_degree(n, degree)?);
        let m = basis.len();
        let states = system.states.len();
        let mut bases: BTreeMap<usize, Basis> = BTreeMap::new();
        let mut basis_of = |q: usize| -> Result<Basis, GalerkinError> {
            if let Some(b) = bases.get(&q) {
                return Ok(b.clone());
            }
            let b = Basis::total_degree(n, q)?;
            bases.insert(q, b.clone());
            Ok(b)
        };
        let mut tensors = Vec::new();

        // Input monomials as exact PCEs.
        let mut input_pces: BTreeMap<Monomial, (usize, Vec<f64>)> = BTreeMap::new();
        let mut ensure_input = |u: &Monomial,
                                input_pces: &mut BTreeMap<Monomial, (usize, Vec<f64>)>|
         -> Result<(), GalerkinError> {
            if input_pces.contains_key(u) {
                return Ok(());
            }
            let pce = input_monomial_pce(system, &families, u, &mut basis_of)?;
            input_pces.insert(u.clone(), pce);
            Ok(())
        };

        // Group terms: equation -> input monomial -> state monomial -> kappa parts.
        type Grouped = BTreeMap<(usize, Monomial), BTreeMap<Monomial, Vec<KappaPart>>>;
        let mut grouped: Grouped = BTreeMap::new();
        for (e, rate) in system.rates.iter().enumerate() {
            for term in &rate.terms {
                ensure_input(&term.inputs, &mut input_pces)?;
                grouped
                    .entry((e, term.inputs.clone()))
                    .or_default()
                    .entry(term.states.clone())
                    .or_default()
                    .push(KappaPart {
                        coefficient: term.coefficient,
                        time_function: term.time_function,
                    });
            }
        }

        // Rows each state monomial must provide: union over the groups that use it.
        let mut needed: BTreeMap<Monomial, (usize, BTreeSet<u32>)> = BTreeMap::new();
        let mut multipliers: BTreeMap<(usize, Monomial), (Option<Csr>, usize)> = BTreeMap::new();
        for ((e, u), members) in &grouped {
            let max_state_degree = members
                .keys()
                .map(|s| s.degree() as usize)
                .max()
                .unwrap_or(0);
            let delta = u.degree() as usize;
            let q = (degree + delta).min(degree * max_state_degree.max(1));
            let (multiplier, inner_len, cols) = if u.is_one() {
                (None, m, (0..m as u32).collect::<BTreeSet<u32>>())
            } else {
                let (du, w) = &input_pces[u];
                let bq = basis_of(q)?;
                let bu = basis_of(*du)?;
                let csr = multiplier_matrix(&families, &basis, &bu, &bq, w)?;
                tensors.push(TensorReport {
                    name: format!("<Phi_i Phi_j Phi_k>, i<={degree}, j<={du}, k<={q} (multiplier of equation {e})"),
                    nonzeros: csr.nnz(),
                });
                let cols: BTreeSet<u32> = csr.cols.iter().copied().collect();
                (Some(csr), bq.len(), cols)
            };
            for s in members.keys() {
                if s.degree() >= 2 {
                    let entry = needed.entry(s.clone()).or_insert((0, BTreeSet::new()));
                    entry.0 = entry.0.max(q);
                    entry.1.extend(cols.iter().copied());
                }
            }
            multipliers.insert((*e, u.clone()), (multiplier, inner_len));
        }

        // Chains: monomials of degree >= 3 are (monomial without its last factor) * last state.
        // Process by decreasing degree so that needs propagate to sub-monomials.
        let mut product_slots: BTreeMap<Monomial, usize> = BTreeMap::new();
        let mut product_lens: Vec<usize> = Vec::new();
        let mut chains: Vec<ChainProduct> = Vec::new();
        let mut chain_lefts: Vec<Monomial> = Vec::new();
        while let Some((mono, _)) = needed
            .iter()
            .filter(|(k, _)| k.degree() >= 3 && !product_slots.contains_key(*k))
            .max_by_key(|(k, _)| k.degree())
            .map(|(k, v)| (k.clone(), v.clone()))
        {
            let (q_out, rows) = needed[&mono].clone();
            let factors = mono.factors();
            let last = *factors.last().expect("degree >= 3");
            let left = Monomial::from_powers(factors[..factors.len() - 1].iter().map(|&v| (v, 1)));
            let q_left = (q_out + degree).min(degree * left.degree() as usize);
            let b_out = basis_of(q_out)?;
            let b_left = basis_of(q_left)?;
            let t = TensorBuilder::new(&families, &[&b_out, &b_left, &basis])?
                .build_with_limit(Self::TENSOR_BYTE_LIMIT)?;
            tensors.push(TensorReport {
                name: format!(
                    "<Phi_i Phi_j Phi_k>, i<={q_out}, j<={q_left}, k<={degree} (chained product)"
                ),
                nonzeros: t.nnz(),
            });
            let mut row_start = vec![0u32];
            let mut jk = Vec::new();
            let mut values = Vec::new();
            let mut left_rows = BTreeSet::new();
            for &r in &rows {
                for (idx, v) in t.row(r as usize) {
                    jk.push((idx[0], idx[1]));
                    values.push(v);
                    left_rows.insert(idx[0]);
                }
                row_start.push(values.len() as u32);
            }
            let slot = product_lens.len();
            product_lens.push(b_out.len());
            product_slots.insert(mono.clone(), slot);
            let entry = needed.entry(left.clone()).or_insert((0, BTreeSet::new()));
            entry.0 = entry.0.max(q_left);
            entry.1.extend(left_rows);
            chains.push(ChainProduct {
                slot,
                left: usize::MAX, // resolved once every product has a slot
                state: last,
                rows: rows.into_iter().collect(),
                row_start,
                jk,
                values,
            });
            chain_lefts.push(left);
        }

        // Quadratic monomials: one fused block.
        let quad: Vec<(Monomial, usize, BTreeSet<u32>)> = needed
            .iter()
            .filter(|(k, _)| k.degree() == 2)
            .map(|(k, (q, rows))| (k.clone(), *q, rows.clone()))
            .collect();
        let quadratic = if quad.is_empty() {
            None
        } else {
            let q_max = quad.iter().map(|x| x.1).max().unwrap_or(degree);
            let rows: BTreeSet<u32> = quad.iter().flat_map(|x| x.2.iter().copied()).collect();
            let b_out = basis_of(q_max)?;
            let t = TensorBuilder::new(&families, &[&b_out, &basis, &basis])?
                .build_with_limit(Self::TENSOR_BYTE_LIMIT)?;
            let mut block = QuadraticBlock {
                rows: rows.iter().copied().collect(),
                diag_start: vec![0],
                diag_j: Vec::new(),
                diag_v: Vec::new(),
                off_start: vec![0],
                off_jk: Vec::new(),
                off_v: Vec::new(),
                involved: Vec::new(),
                squares: Vec::new(),
                crosses: Vec::new(),
            };
            let mut used = 0usize;
            for &r in &rows {
                for (idx, v) in t.row(r as usize) {
                    let (j, k) = (idx[0], idx[1]);
                    used += 1;
                    if j == k {
                        block.diag_j.push(j);
                        block.diag_v.push(v);
                    } else if j < k {
                        block.off_jk.push((j, k));
                        block.off_v.push(v);
                    }
                }
                block.diag_start.push(block.diag_j.len() as u32);
                block.off_start.push(block.off_jk.len() as u32);
            }
            tensors.push(TensorReport {
                name: format!(
                    "<Phi_i Phi_j Phi_k>, i<={q_max} ({} rows used), j,k<={degree} (state products)",
                    rows.len()
                ),
                nonzeros: used,
            });
            // Squared states first, in order, so that square p reads lane p of an interleaved row.
            for (mono, _, _) in &quad {
                let f = mono.factors();
                if f[0] == f[1] && !block.involved.contains(&f[0]) {
                    block.involved.push(f[0]);
                }
            }
            for (mono, _, _) in &quad {
                let f = mono.factors();
                for &v in &f {
                    if !block.involved.contains(&v) {
                        block.involved.push(v);
                    }
                }
            }
            for (mono, _, _) in &quad {
                let f = mono.factors();
                let slot = product_lens.len();
                product_lens.push(b_out.len());
                product_slots.insert(mono.clone(), slot);
                let local = |state: usize| {
                    block
                        .involved
                        .iter()
                        .position(|&v| v == state)
                        .expect("every factor is involved")
                };
                let (a, b) = (local(f[0]), local(f[1]));
                if a == b {
                    block.squares.push((slot, a, b));
                } else {
                    block.crosses.push((slot, a, b));
                }
            }
            // Square p of the block is the square of local state p.
            block.squares.sort_by_key(|&(_, a, _)| a);
            // Entries address the interleaved coefficients X[j*ns + a]: store j*ns.
            let ns = block.involved.len() as u32;
            assert!(
                (m as u64) * (ns as u64) < u32::MAX as u64,
                "interleaved offsets fit u32"
            );
            for j in &mut block.diag_j {
                *j *= ns;
            }
            for (j, k) in &mut block.off_jk {
                *j *= ns;
                *k *= ns;
            }
            Some(block)
        };
        // Resolve chain left operands (all are products of degree >= 2 by now).
        for (chain, left) in chains.iter_mut().zip(&chain_lefts) {
            chain.left = product_slots[left];
        }
        // Chains are evaluated in increasing degree order.
        chains.reverse();

        let source_of = |s: &Monomial| -> Source {
            match s.degree() {
                0 => Source::One,
                1 => Source::State(s.powers()[0].0),
                _ => Source::Product(product_slots[s]),
            }
        };
        let mut groups = Vec::new();
        for ((e, u), members) in grouped {
            let (multiplier, inner_len) = multipliers
                .remove(&(e, u.clone()))
                .expect("multiplier built for every group");
            let members: Vec<Member> = members
                .into_iter()
                .map(|(s, kappa)| Member {
                    source: source_of(&s),
                    kappa,
                })
                .collect();
            groups.push(Group {
                equation: e,
                multiplier,
                inner_len,
                members,
            });
        }

        let projection = if system.is_polynomial() {
            None
        } else {
            Some(projection_rule(system, &families, &basis, degree)?)
        };
        let mut me = Self {
            system: system.clone(),
            degree,
            basis,
            families,
            states,
            m,
            product_lens,
            quadratic,
            chains,
            groups,
            projection,
            initial: Vec::new(),
            tensors,
            offline_seconds: 0.0,
        };
        me.initial = me.initial_coefficients(&input_pces)?;
        me.offline_seconds = started.elapsed().as_secs_f64();
        Ok(me)
    }

    fn initial_coefficients(
        &self,
        input_pces: &BTreeMap<Monomial, (usize, Vec<f64>)>,
    ) -> Result<Vec<f64>, GalerkinError> {
        let m = self.m;
        let mut x0 = vec![0.0; self.states * m];
        let mut extra = BTreeMap::new();
        for (s, e) in self.system.initial.iter().enumerate() {
            for term in &e.terms {
                let pce = match input_pces.get(&term.inputs) {
                    Some(p) => p.clone(),
                    None => {
                        if !extra.contains_key(&term.inputs) {
                            let mut basis_of = |q: usize| {
                                Basis::total_degree(self.families.len(), q)
                                    .map_err(GalerkinError::from)
                            };
                            let p = input_monomial_pce(
                                &self.system,
                                &self.families,
                                &term.inputs,
                                &mut basis_of,
                            )?;
                            extra.insert(term.inputs.clone(), p);
                        }
                        extra[&term.inputs].clone()
                    }
                };
                let g = term
                    .time_function
                    .map_or(1.0, |f| self.system.time_functions[f].eval(0.0, 0));
                for (i, w) in pce.1.iter().take(m).enumerate() {
                    x0[s * m + i] += term.coefficient * g * w;
                }
            }
            if !e.nonpolynomial.is_empty() {
                let p = self
                    .projection
                    .as_ref()
                    .expect("projection rule exists for non-polynomial systems");
                let dims = self.families.len();
                for q in 0..p.rule.len() {
                    let u = &p.inputs[q * dims..(q + 1) * dims];
                    let v: f64 = e.nonpolynomial.iter().map(|h| h.eval(0.0, 0, u, &[])).sum();
                    let w = p.rule.weights[q] * v;
                    for i in 0..m {
                        x0[s * m + i] += w * p.phi[q * m + i];
                    }
                }
            }
        }
        Ok(x0)
    }

    pub fn system(&self) -> &System {
        &self.system
    }
    pub fn degree(&self) -> usize {
        self.degree
    }
    pub fn basis(&self) -> &Arc<Basis> {
        &self.basis
    }
    pub fn families(&self) -> &[Family] {
        &self.families
    }
    /// Basis size $M$.
    pub fn terms(&self) -> usize {
        self.m
    }
    /// Length of a full coefficient state: states × M.
    pub fn state_len(&self) -> usize {
        self.states * self.m
    }
    /// Whether every term was projected exactly (no non-polynomial terms).
    pub fn is_exact(&self) -> bool {
        self.projection.is_none()
    }
    /// The tensors built in the offline phase and their nonzeros.
    pub fn tensors(&self) -> &[TensorReport] {
        &self.tensors
    }
    /// Wall time of the offline phase.
    pub fn offline_seconds(&self) -> f64 {
        self.offline_seconds
    }
    /// Initial coefficients (states × M).
    pub fn initial(&self) -> &[f64] {
        &self.initial
    }

    /// Buffers for the online phase; create once and reuse.
    pub fn workspace(&self) -> Workspace {
        let max_inner = self.groups.iter().map(|g| g.inner_len).max().unwrap_or(0);
        let (node_states, node_inputs) = match &self.projection {
            Some(p) => (vec![0.0; self.states], vec![0.0; p.rule.dims]),
            None => (Vec::new(), Vec::new()),
        };
        let len = self.state_len();
        Workspace {
            products: self.product_lens.iter().map(|&l| vec![0.0; l]).collect(),
            interleaved: vec![
                0.0;
                self.quadratic
                    .as_ref()
                    .map_or(0, |b| b.involved.len() * self.m)
            ],
            inner: vec![0.0; max_inner.max(self.m)],
            time_values: vec![0.0; self.system.time_functions.len()],
            stages: [
                vec![0.0; len],
                vec![0.0; len],
                vec![0.0; len],
                vec![0.0; len],
            ],
            stage_state: vec![0.0; len],
            node_states,
            node_inputs,
        }
    }

    /// Floating-point operations of one right-hand-side evaluation, counted from the plan.
    pub fn flops_per_rhs(&self) -> u64 {
        let mut count = 0u64;
        let x = vec![0.0; self.state_len()];
        let mut dx = vec![0.0; self.state_len()];
        let mut ws = self.workspace();
        self.rhs_counted(0.0, 0, &x, &mut ws, &mut dx, &mut count);
        count
    }

    /// Floating-point operations of one time step of the configured integrator.
    pub fn flops_per_step(&self) -> u64 {
        let len = self.state_len() as u64;
        match self.system.grid.integrator {
            // x += dt * f
            Integrator::Euler => self.flops_per_rhs() + 2 * len,
            // three stage states (2 each), final combination (7 per entry)
            Integrator::Rk4 => 4 * self.flops_per_rhs() + 3 * 2 * len + 7 * len,
        }
    }

    /// $\dot x = F(t, x)$ of the coefficient system into `dx` (allocation-free).
    pub fn rhs(&self, t: f64, step: usize, x: &[f64], ws: &mut Workspace, dx: &mut [f64]) {
        self.rhs_counted(t, step, x, ws, dx, &mut ());
    }

    fn rhs_counted<C: FlopCounter>(
        &self,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut Workspace,
        dx: &mut [f64],
        counter: &mut C,
    ) {
        let m = self.m;
        for (v, f) in ws.time_values.iter_mut().zip(&self.system.time_functions) {
            *v = f.eval(t, step);
        }
        if let Some(block) = &self.quadratic {
            quadratic_products(block, x, m, &mut ws.interleaved, &mut ws.products, counter);
        }
        for chain in &self.chains {
            chain_product(chain, x, m, &mut ws.products, counter);
        }
        dx.fill(0.0);
        for group in &self.groups {
            let out = &mut dx[group.equation * m..(group.equation + 1) * m];
            // U = 1: the inner sum goes straight into the output.
            let Some(a) = &group.multiplier else {
                for member in &group.members {
                    let kappa = kappa(&member.kappa, &ws.time_values, counter);
                    add_scaled(out, member.source, kappa, x, m, &ws.products, counter);
                }
                continue;
            };
            let inner = &mut ws.inner[..group.inner_len];
            inner.fill(0.0);
            for member in &group.members {
                let kappa = kappa(&member.kappa, &ws.time_values, counter);
                add_scaled(inner, member.source, kappa, x, m, &ws.products, counter);
            }
            for (i, o) in out.iter_mut().enumerate() {
                let (s, e) = (a.row_start[i] as usize, a.row_start[i + 1] as usize);
                let mut acc = 0.0;
                for (c, v) in a.cols[s..e].iter().zip(&a.values[s..e]) {
                    acc += v * inner[*c as usize];
                }
                *o += acc;
                counter.add(2 * (e - s) as u64 + 1);
            }
        }
        if let Some(p) = &self.projection {
            self.project_nonpolynomial(p, t, step, x, ws, dx);
        }
    }

    fn project_nonpolynomial(
        &self,
        p: &Projection,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut Workspace,
        dx: &mut [f64],
    ) {
        let m = self.m;
        let dims = p.rule.dims;
        for q in 0..p.rule.len() {
            let phi = &p.phi[q * m..(q + 1) * m];
            for s in 0..self.states {
                ws.node_states[s] = x[s * m..(s + 1) * m]
                    .iter()
                    .zip(phi)
                    .map(|(a, b)| a * b)
                    .sum();
            }
            ws.node_inputs
                .copy_from_slice(&p.inputs[q * dims..(q + 1) * dims]);
            for (e, rate) in self.system.rates.iter().enumerate() {
                if rate.nonpolynomial.is_empty() {
                    continue;
                }
                let v: f64 = rate
                    .nonpolynomial
                    .iter()
                    .map(|h| h.eval(t, step, &ws.node_inputs, &ws.node_states))
                    .sum();
                let w = p.rule.weights[q] * v;
                for (o, b) in dx[e * m..(e + 1) * m].iter_mut().zip(phi) {
                    *o += w * b;
                }
            }
        }
    }

    /// Advances `x` (states × M) by one step from step index `k`.
    pub fn step(&self, k: usize, x: &mut [f64], ws: &mut Workspace) {
        let dt = self.system.grid.dt();
        let t = self.system.grid.time(k);
        match self.system.grid.integrator {
            Integrator::Euler => {
                let mut k1 = std::mem::take(&mut ws.stages[0]);
                self.rhs(t, k, x, ws, &mut k1);
                for (xi, d) in x.iter_mut().zip(&k1) {
                    *xi += dt * d;
                }
                ws.stages[0] = k1;
            }
            Integrator::Rk4 => {
                let mut stages = std::mem::take(&mut ws.stages);
                let mut y = std::mem::take(&mut ws.stage_state);
                self.rhs(t, k, x, ws, &mut stages[0]);
                let half = (0.5 * dt, t + 0.5 * dt);
                for (s, (c, ts)) in [half, half, (dt, t + dt)].into_iter().enumerate() {
                    for ((yv, xv), d) in y.iter_mut().zip(x.iter()).zip(&stages[s]) {
                        *yv = xv + c * d;
                    }
                    let (_, next) = stages.split_at_mut(s + 1);
                    self.rhs(ts, k, &y, ws, &mut next[0]);
                }
                for (i, xv) in x.iter_mut().enumerate() {
                    *xv += dt / 6.0
                        * (stages[0][i] + 2.0 * stages[1][i] + 2.0 * stages[2][i] + stages[3][i]);
                }
                ws.stages = stages;
                ws.stage_state = y;
            }
        }
    }

    /// Checks every coefficient for NaN/inf after step `k`.
    fn check_finite(&self, k: usize, x: &[f64]) -> Result<(), GalerkinError> {
        if let Some(pos) = x.iter().position(|v| !v.is_finite()) {
            let s = pos / self.m;
            return Err(GalerkinError::Diverged {
                step: k,
                time: self.system.grid.time(k),
                state: self.system.states[s].name.clone(),
            });
        }
        Ok(())
    }

    /// The online phase: from coefficients `x` at step `start`, advance `horizon` steps in place,
    /// writing the coefficients after each step into `trajectory` (horizon × states × M) when
    /// given. Allocates nothing.
    pub fn predict(
        &self,
        start: usize,
        horizon: usize,
        x: &mut [f64],
        ws: &mut Workspace,
        mut trajectory: Option<&mut [f64]>,
    ) -> Result<(), GalerkinError> {
        let len = self.state_len();
        if x.len() != len {
            return Err(GalerkinError::BufferLength {
                what: "state",
                got: x.len(),
                expected: len,
            });
        }
        if let Some(tr) = trajectory.as_deref()
            && tr.len() != horizon * len
        {
            return Err(GalerkinError::BufferLength {
                what: "trajectory",
                got: tr.len(),
                expected: horizon * len,
            });
        }
        let last = self.system.grid.steps();
        if start + horizon > last {
            return Err(GalerkinError::HorizonPastEnd {
                start,
                horizon,
                last,
            });
        }
        for h in 0..horizon {
            let k = start + h;
            self.step(k, x, ws);
            self.check_finite(k + 1, x)?;
            if let Some(tr) = trajectory.as_deref_mut() {
                tr[h * len..(h + 1) * len].copy_from_slice(x);
            }
        }
        Ok(())
    }

    /// Sets `x` to a deterministic state (mean only) — e.g. a measured state without uncertainty.
    pub fn set_deterministic(&self, values: &[f64], x: &mut [f64]) {
        x.fill(0.0);
        for (s, v) in values.iter().enumerate().take(self.states) {
            x[s * self.m] = *v;
        }
    }

    /// The whole simulation from the initial values, recording at the grid's recorded steps.
    pub fn run(&self) -> Result<GalerkinRun, GalerkinError> {
        let grid = self.system.grid;
        let mut ws = self.workspace();
        let mut x = self.initial.clone();
        self.check_finite(0, &x)?;
        let recorded = grid.recorded_steps();
        let mut trajectory = PceTrajectory::with_capacity(
            self.basis.clone(),
            self.families.clone(),
            self.states,
            recorded.len(),
        );
        trajectory.push(0.0, &x);
        let started = Instant::now();
        for k in 0..grid.steps() {
            self.step(k, &mut x, &mut ws);
            self.check_finite(k + 1, &x)?;
            if grid.is_recorded(k + 1) {
                trajectory.push(grid.time(k + 1), &x);
            }
        }
        Ok(GalerkinRun {
            trajectory,
            online_seconds: started.elapsed().as_secs_f64(),
        })
    }
}

/// Result of [`Galerkin::run`].
#[derive(Debug, Clone)]
pub struct GalerkinRun {
    pub trajectory: PceTrajectory,
    pub online_seconds: f64,
}

#[inline]
fn kappa<C: FlopCounter>(parts: &[KappaPart], time_values: &[f64], counter: &mut C) -> f64 {
    let mut k = 0.0;
    for p in parts {
        k += match p.time_function {
            Some(f) => {
                counter.add(2);
                p.coefficient * time_values[f]
            }
            None => {
                counter.add(1);
                p.coefficient
            }
        };
    }
    k
}

#[inline]
fn add_scaled<C: FlopCounter>(
    out: &mut [f64],
    source: Source,
    kappa: f64,
    x: &[f64],
    m: usize,
    products: &[Vec<f64>],
    counter: &mut C,
) {
    match source {
        Source::One => {
            out[0] += kappa;
            counter.add(1);
        }
        Source::State(s) => {
            for (o, v) in out.iter_mut().zip(&x[s * m..(s + 1) * m]) {
                *o += kappa * v;
            }
            counter.add(2 * m as u64);
        }
        Source::Product(slot) => {
            let p = &products[slot];
            let n = out.len().min(p.len());
            for (o, v) in out[..n].iter_mut().zip(&p[..n]) {
                *o += kappa * v;
            }
            counter.add(2 * n as u64);
        }
    }
}

/// All state products of the block in one pass over the symmetric tensor.
fn quadratic_products<C: FlopCounter>(
    block: &QuadraticBlock,
    x: &[f64],
    m: usize,
    interleaved: &mut [f64],
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    const MAX_FUSED: usize = 4;
    let ns = block.involved.len();
    assert_eq!(
        interleaved.len(),
        ns * m,
        "interleaved buffer sized for the block"
    );
    for (a, &state) in block.involved.iter().enumerate() {
        for (j, v) in x[state * m..(state + 1) * m].iter().enumerate() {
            interleaved[j * ns + a] = *v;
        }
    }
    let xi = &*interleaved;
    // Squares and cross products have different kernels; both kinds are fused in one pass.
    let (mut sq, mut cr) = (block.squares.as_slice(), block.crosses.as_slice());
    while !sq.is_empty() || !cr.is_empty() {
        let (s_now, s_rest) = sq.split_at(sq.len().min(MAX_FUSED));
        let (c_now, c_rest) = cr.split_at(cr.len().min(MAX_FUSED));
        sq = s_rest;
        cr = c_rest;
        dispatch_fused(block, s_now, c_now, xi, products, counter);
    }
}

/// Calls the kernel specialised for the number of squares and of cross products.
fn dispatch_fused<C: FlopCounter>(
    block: &QuadraticBlock,
    squares: &[(usize, usize, usize)],
    crosses: &[(usize, usize, usize)],
    xi: &[f64],
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    macro_rules! arms {
        ($(($s:literal, $c:literal)),*) => {
            match (squares.len(), crosses.len()) {
                $(($s, $c) => fused_rows::<$s, $c, C>(block, squares, crosses, xi, products, counter),)*
                _ => unreachable!("chunks are at most MAX_FUSED long"),
            }
        };
    }
    arms!(
        (0, 1),
        (0, 2),
        (0, 3),
        (0, 4),
        (1, 0),
        (1, 1),
        (1, 2),
        (1, 3),
        (1, 4),
        (2, 0),
        (2, 1),
        (2, 2),
        (2, 3),
        (2, 4),
        (3, 0),
        (3, 1),
        (3, 2),
        (3, 3),
        (3, 4),
        (4, 0),
        (4, 1),
        (4, 2),
        (4, 3),
        (4, 4)
    )
}

// Index loops over the const-sized accumulators are what lets them unroll into registers.
#[allow(clippy::needless_range_loop)]
/// `S` squares and `X` cross products at once, so that the accumulators stay in registers and
/// the loops over products unroll.
fn fused_rows<const S: usize, const X: usize, C: FlopCounter>(
    block: &QuadraticBlock,
    squares: &[(usize, usize, usize)],
    crosses: &[(usize, usize, usize)],
    xi: &[f64],
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    // Squares are of local states 0, 1, .. in order (see the block's construction): square p
    // reads lane (chunk offset + p), contiguous, so the loop over p vectorises.
    let s0 = squares.first().map_or(0, |s| s.1);
    debug_assert!(squares.iter().enumerate().all(|(p, s)| s.1 == s0 + p));
    let ca: [usize; X] = std::array::from_fn(|p| crosses[p].1);
    let cb: [usize; X] = std::array::from_fn(|p| crosses[p].2);
    for (r, &row) in block.rows.iter().enumerate() {
        let mut sd = [0.0f64; S];
        let mut so = [0.0f64; S];
        let mut cd = [0.0f64; X];
        let mut co = [0.0f64; X];
        let (ds, de) = (
            block.diag_start[r] as usize,
            block.diag_start[r + 1] as usize,
        );
        let (os, oe) = (block.off_start[r] as usize, block.off_start[r + 1] as usize);
        for (&j, &v) in block.diag_j[ds..de].iter().zip(&block.diag_v[ds..de]) {
            let j = j as usize;
            // SAFETY: offsets are j*ns with j < M and every local state index < ns (checked
            // when the block was built), and `xi` holds M*ns entries.
            unsafe {
                for p in 0..S {
                    let xa = *xi.get_unchecked(j + s0 + p);
                    sd[p] += v * xa * xa;
                }
                for p in 0..X {
                    cd[p] += v * xi.get_unchecked(j + ca[p]) * xi.get_unchecked(j + cb[p]);
                }
            }
        }
        for (&(j, k), &v) in block.off_jk[os..oe].iter().zip(&block.off_v[os..oe]) {
            let (j, k) = (j as usize, k as usize);
            // SAFETY: as above. (j,k) stands for (k,j) too: squares double at the end.
            unsafe {
                for p in 0..S {
                    so[p] += v * xi.get_unchecked(j + s0 + p) * xi.get_unchecked(k + s0 + p);
                }
                for p in 0..X {
                    co[p] += v
                        * (xi.get_unchecked(j + ca[p]) * xi.get_unchecked(k + cb[p])
                            + xi.get_unchecked(k + ca[p]) * xi.get_unchecked(j + cb[p]));
                }
            }
        }
        let (nd, no) = ((de - ds) as u64, (oe - os) as u64);
        counter.add(S as u64 * (3 * nd + 3 * no + 2) + X as u64 * (3 * nd + 5 * no + 1));
        for p in 0..S {
            products[squares[p].0][row as usize] = sd[p] + 2.0 * so[p];
        }
        for p in 0..X {
            products[crosses[p].0][row as usize] = cd[p] + co[p];
        }
    }
}

fn chain_product<C: FlopCounter>(
    chain: &ChainProduct,
    x: &[f64],
    m: usize,
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    let xs = &x[chain.state * m..(chain.state + 1) * m];
    let mut out = std::mem::take(&mut products[chain.slot]);
    {
        let left = &products[chain.left];
        for (r, &row) in chain.rows.iter().enumerate() {
            let (s, e) = (chain.row_start[r] as usize, chain.row_start[r + 1] as usize);
            let mut acc = 0.0;
            for (&(j, k), &v) in chain.jk[s..e].iter().zip(&chain.values[s..e]) {
                acc += v * left[j as usize] * xs[k as usize];
            }
            out[row as usize] = acc;
            counter.add(3 * (e - s) as u64);
        }
    }
    products[chain.slot] = out;
}

/// Exact PCE of an input monomial $\prod_j u_j^{a_j}$ over the basis of its degree.
fn input_monomial_pce(
    system: &System,
    families: &[Family],
    u: &Monomial,
    basis_of: &mut impl FnMut(usize) -> Result<Basis, GalerkinError>,
) -> Result<(usize, Vec<f64>), GalerkinError> {
    let n = families.len();
    let mut degree = 0usize;
    let mut coefficients = vec![1.0];
    let b1 = basis_of(1)?;
    for j in u.factors() {
        let (shift, scale) = system.inputs[j].distribution.affine_map();
        let (c0, c1) = families[j].xi_coefficients();
        let mut linear = vec![0.0; n + 1];
        linear[0] = shift + scale * c0;
        linear[1 + j] = scale * c1;
        let b_in = basis_of(degree)?;
        let b_out = basis_of(degree + 1)?;
        let t = TensorBuilder::new(families, &[&b_out, &b_in, &b1])?.build();
        let mut next = vec![0.0; b_out.len()];
        t.contract3_into(&coefficients, &linear, &mut next);
        coefficients = next;
        degree += 1;
    }
    Ok((degree, coefficients))
}

/// $A[i,\gamma] = \sum_j w_j \langle \Phi_i \Phi_j \Phi_\gamma\rangle$, rows over $B_p$, columns over $B_q$.
fn multiplier_matrix(
    families: &[Family],
    bp: &Basis,
    bu: &Basis,
    bq: &Basis,
    w: &[f64],
) -> Result<Csr, GalerkinError> {
    let t = TensorBuilder::new(families, &[bp, bu, bq])?
        .build_with_limit(Galerkin::TENSOR_BYTE_LIMIT)?;
    let mut row_start = vec![0u32];
    let mut cols = Vec::new();
    let mut values = Vec::new();
    for i in 0..bp.len() {
        let mut row: BTreeMap<u32, f64> = BTreeMap::new();
        for (idx, v) in t.row(i) {
            let wj = w[idx[0] as usize];
            // An exactly zero coefficient of U (e.g. a zero mean) contributes exactly nothing.
            if wj != 0.0 {
                *row.entry(idx[1]).or_insert(0.0) += wj * v;
            }
        }
        for (c, v) in row {
            cols.push(c);
            values.push(v);
        }
        row_start.push(values.len() as u32);
    }
    Ok(Csr {
        row_start,
        cols,
        values,
    })
}

fn projection_rule(
    system: &System,
    families: &[Family],
    basis: &Basis,
    degree: usize,
) -> Result<Projection, GalerkinError> {
    // 2p+1 points per input integrate h * Phi_i exactly when h is a polynomial of degree 3p+1,
    // which keeps aliasing small; p+1 (exact to degree p+1 for h) when that rule is too large.
    let dims = families.len() as u32;
    let per_dim = if (2 * degree as u128 + 1).pow(dims) <= Galerkin::PROJECTION_PREFERRED as u128 {
        2 * degree + 1
    } else {
        degree + 1
    };
    let points: u128 = (per_dim as u128).pow(dims);
    if points > Galerkin::PROJECTION_LIMIT as u128 {
        return Err(GalerkinError::ProjectionRuleTooLarge {
            points,
            limit: Galerkin::PROJECTION_LIMIT,
        });
    }
    let rule = TensorRule::isotropic(families, per_dim)?;
    let m = basis.len();
    let evaluator = BasisEvaluator::new(basis, families);
    let mut scratch = evaluator.scratch();
    let mut phi = vec![0.0; rule.len() * m];
    let mut inputs = vec![0.0; rule.len() * families.len()];
    for q in 0..rule.len() {
        let xi = rule.node(q);
        evaluator.eval_into(xi, &mut scratch, &mut phi[q * m..(q + 1) * m]);
        for (j, input) in system.inputs.iter().enumerate() {
            inputs[q * families.len() + j] = input.distribution.from_standard(xi[j]);
        }
    }
    Ok(Projection { rule, phi, inputs })
}
