//! Intrusive stochastic Galerkin projection of a [`System`], with an offline phase (bases,
//! sparse tensors, compiled terms: built once) and an allocation-free online phase.
//!
//! Every state is expanded as `x_e(t, ξ) ≈ Σ_{i<M} x_{e,i}(t) Φ_i(ξ)` over the total-degree
//! basis of degree p of the inputs' own Askey families. Projecting the ODE onto each `Φ_i` gives
//! the coefficient system
//!
//! ```text
//! ẋ_{e,i} = ⟨ f_e(t, x(t, ξ), u(ξ)) Φ_i ⟩ .
//! ```
//!
//! **Exactness.** A right-hand side is a sum of terms `c g(t) U(ξ) S(x)` with U a product of
//! inputs and S a product of states. Terms are grouped by equation and by U:
//! `f_e = Σ_U U (Σ_S κ_{e,U,S}(t) S)`. Each input is affine in its standard variable, so U is a
//! polynomial of degree `δ_U`, represented exactly. A product of states of degree-p expansions
//! is projected onto degree `q_U = p + δ_U` (not p) before it is multiplied by U: a component
//! of degree `> p + δ_U` times U has no component of degree ≤ p, so
//!
//! ```text
//! ⟨U S Φ_i⟩ = Σ_{γ ∈ B_{q_U}} ⟨U Φ_γ Φ_i⟩ ⟨S Φ_γ⟩        (i < M)
//! ```
//!
//! is exact: it is the fourth-order tensor ⟨Φᵢ Φⱼ Φₖ Φₗ⟩ factored through third-order ones.
//! Only the rows γ that the multiplier `A_U[i, γ] = ⟨U Φ_γ Φ_i⟩` touches are computed. Products
//! of more than two states are chained the same way, each partial product projected onto the
//! degree its remaining factors need.
//!
//! **Non-polynomial terms** (exp, division by an uncertain quantity, ...) are projected
//! pseudo-spectrally at each evaluation on a tensor Gauss rule of 2p + 1 points per input (or
//! p + 1 where that rule would exceed [`Galerkin::PROJECTION_PREFERRED`] nodes): this is
//! approximate (aliasing and truncation), unlike everything above. Either rule meets the
//! exactness the projection needs — `p + 1` Gauss points integrate the product of two degree-`p`
//! expansions exactly (degree `2p + 1` per input), as collocation's minimum — so no rule below
//! it is ever used; rules above [`Galerkin::PROJECTION_LIMIT`] nodes are refused. The error of
//! the approximation is what the error estimate of
//! [`StochasticGalerkin`](crate::method::StochasticGalerkin) measures.
//!
//! The [crate-level example](crate) shows the offline/online use; [`Galerkin::run`] is the
//! whole simulation in one call.
//!
//! ## Reference
//! R. G. Ghanem, P. D. Spanos, *Stochastic Finite Elements: A Spectral Approach*, 1991;
//! D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton 2010, ch. 6.

/// Entries stored four to a word (`$word`, a pointer advanced past each word read), `$n` of
/// them: `$entry!(lo, hi, word, e)` for entry `e` of each word into the accumulator pair `e`
/// of the four given, the last word partly used. Shared by the paired AVX2 kernels.
macro_rules! four_per_word {
    ($entry:ident, $n:expr, $word:ident, [$l0:ident $h0:ident] [$l1:ident $h1:ident]
     [$l2:ident $h2:ident] [$l3:ident $h3:ident]) => {{
        let n = $n;
        for _ in 0..n / 4 {
            let w = *$word;
            $word = $word.add(1);
            $entry!($l0, $h0, w, 0);
            $entry!($l1, $h1, w, 1);
            $entry!($l2, $h2, w, 2);
            $entry!($l3, $h3, w, 3);
        }
        let left = n % 4;
        if left > 0 {
            let w = *$word;
            $word = $word.add(1);
            $entry!($l0, $h0, w, 0);
            if left > 1 {
                $entry!($l1, $h1, w, 1);
            }
            if left > 2 {
                $entry!($l2, $h2, w, 2);
            }
        }
    }};
}

mod batch;
mod dispatch;
mod kernels;
mod offline;
mod sparse;

pub use batch::Batch;
pub use dispatch::KernelPath;

use crate::basis::{Basis, BasisError};
use crate::family::Family;
use crate::integrate::{Diverged, Run, SolverSettings, Stages, explicit_step};
use crate::pce::{BasisEvaluator, PceTrajectory};
use crate::quadrature::{QuadratureError, TensorRule};
use crate::system::{Monomial, Problem, System};
use crate::tensor::{TensorBuilder, TensorError, TensorLimits};
use offline::{ChainProduct, Group, Projection, QuadraticBlock};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Instant;

/// Why a Galerkin problem could not be prepared or solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GalerkinError {
    /// The basis could not be built.
    #[error(transparent)]
    Basis(#[from] BasisError),
    /// A tensor could not be built (e.g. it would exceed the size limit).
    #[error(transparent)]
    Tensor(#[from] TensorError),
    /// A quadrature rule could not be built.
    #[error(transparent)]
    Quadrature(#[from] QuadratureError),
    /// The system has no uncertain inputs.
    #[error("the system has no uncertain inputs: nothing to expand")]
    NoInputs,
    /// A coefficient became non-finite.
    #[error(transparent)]
    Diverged(#[from] Diverged),
    /// The pseudo-spectral rule for non-polynomial terms would be too large.
    #[error(
        "non-polynomial terms need a {points}-point projection rule per evaluation (limit {limit}); use collocation"
    )]
    ProjectionRuleTooLarge {
        /// Nodes the rule would have.
        points: u128,
        /// The largest rule allowed.
        limit: usize,
    },
    /// A caller's buffer has the wrong length.
    #[error("buffer {what} has length {got}, expected {expected}")]
    BufferLength {
        /// Which buffer.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length needed.
        expected: usize,
    },
    /// A batch of no scenarios was asked for.
    #[error("a batch needs at least one scenario")]
    EmptyBatch,
    /// A scenario index past the batch.
    #[error("scenario {scenario} is past the batch of {scenarios}")]
    ScenarioOutOfRange {
        /// The index asked for.
        scenario: usize,
        /// Scenarios in the batch.
        scenarios: usize,
    },
    /// A coefficient of one scenario of a batch became non-finite.
    #[error("scenario {scenario}: {source}")]
    ScenarioDiverged {
        /// The lowest diverged scenario.
        scenario: usize,
        /// Where it diverged.
        #[source]
        source: Diverged,
    },
    /// A kernel path this CPU cannot run was asked for.
    #[error("this CPU cannot run the {} kernels", path.name())]
    UnsupportedKernelPath {
        /// The path asked for.
        path: KernelPath,
    },
    /// The prediction would run past the grid.
    #[error("start step {start} plus horizon {horizon} is past the last step {last}")]
    HorizonPastEnd {
        /// First step.
        start: usize,
        /// Steps asked for.
        horizon: usize,
        /// The grid's last step.
        last: usize,
    },
}

/// Counts floating-point operations as the kernel executes them (zero-cost when `()`).
pub trait FlopCounter {
    /// Adds `flops` operations to the count.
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

/// One tensor built in the offline phase, as reported after it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TensorReport {
    /// What the tensor is, e.g. `<Phi_i Phi_j Phi_k>, i<=5, j,k<=4 (state products)`.
    pub name: String,
    /// Its nonzeros that the online phase reads.
    pub nonzeros: usize,
}

/// The offline phase: everything needed to step the coefficient ODE. Build with
/// [`Galerkin::new`]; the coefficient state is `states × M` values, state `e`'s coefficients at
/// `x[e*M..(e+1)*M]`.
#[derive(Debug, Clone)]
pub struct Galerkin {
    system: System,
    /// How the inputs are reached from the germ ([`crate::input_map`]).
    input_map: crate::input_map::InputMap,
    settings: SolverSettings,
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
    /// The compiled variant the online kernels run, resolved once (see [`KernelPath`]).
    path: KernelPath,
}

/// Preallocated buffers for the online phase, from [`Galerkin::workspace`]; one per thread.
#[derive(Debug, Clone)]
pub struct Workspace {
    stages: Stages<f64>,
    eval: Evaluation,
}

/// The buffers of one right-hand-side evaluation.
#[derive(Debug, Clone)]
struct Evaluation {
    products: Vec<Vec<f64>>,
    /// One chunk's coefficient records (see [`QuadraticBlock`]), plus room to align them to
    /// 64 bytes.
    interleaved: Vec<f64>,
    /// Where the quadratic kernels write the lanes of a chunk that has fewer than `LANES`
    /// products (one product's length).
    scratch: Vec<f64>,
    inner: Vec<f64>,
    time_values: Vec<f64>,
    node_states: Vec<f64>,
    node_inputs: Vec<f64>,
}

impl Galerkin {
    /// Refuse non-polynomial projection rules larger than this many nodes
    /// ([`GalerkinError::ProjectionRuleTooLarge`]).
    pub const PROJECTION_LIMIT: usize = 200_000;
    /// Use the finer (2p + 1)-point projection rule while it has at most this many nodes.
    pub const PROJECTION_PREFERRED: usize = 10_000;
    /// Refuse any offline tensor estimated above this many bytes (2 GiB) before it is built
    /// (building takes about twice that for a moment).
    pub const TENSOR_BYTE_LIMIT: u64 = 2 << 30;

    /// The limits of every offline tensor: [`Galerkin::TENSOR_BYTE_LIMIT`] bytes and the
    /// default enumeration work ([`TensorLimits::DEFAULT`]), checked before it is built.
    pub fn tensor_limits() -> TensorLimits {
        TensorLimits {
            bytes: Self::TENSOR_BYTE_LIMIT as f64,
            ..TensorLimits::DEFAULT
        }
    }

    /// The problem's system.
    pub fn system(&self) -> &System {
        &self.system
    }
    /// The integration settings.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }
    /// Total degree `p` of the basis.
    pub fn degree(&self) -> usize {
        self.degree
    }
    /// The total-degree basis.
    pub fn basis(&self) -> &Arc<Basis> {
        &self.basis
    }
    /// The family of each input's standard variable.
    pub fn families(&self) -> &[Family] {
        &self.families
    }
    /// Basis size `M`.
    pub fn terms(&self) -> usize {
        self.m
    }
    /// Length of a full coefficient state: states × M.
    pub fn state_len(&self) -> usize {
        self.states * self.m
    }
    /// Whether every term was projected exactly (no non-polynomial terms, and inputs affine
    /// in the germ).
    pub fn is_exact(&self) -> bool {
        self.projection.is_none() && self.input_map.is_linear()
    }
    /// The tensors built in the offline phase and their nonzeros.
    pub fn tensors(&self) -> &[TensorReport] {
        &self.tensors
    }
    /// Wall time of the offline phase, in seconds.
    pub fn offline_seconds(&self) -> f64 {
        self.offline_seconds
    }
    /// Initial coefficients (states × M).
    pub fn initial(&self) -> &[f64] {
        &self.initial
    }
    /// The compiled variant of the online kernels this Galerkin runs.
    pub fn kernel_path(&self) -> KernelPath {
        self.path
    }

    /// The same Galerkin running the kernels of `path` (e.g. [`KernelPath::Portable`], to
    /// compare it with the detected one).
    ///
    /// # Errors
    ///
    /// [`GalerkinError::UnsupportedKernelPath`] if this CPU cannot run `path`.
    ///
    /// ```
    /// use gpcsim::galerkin::{Galerkin, KernelPath};
    /// use gpcsim::{integrate::SolverSettings, test_models};
    /// let fast = Galerkin::new(&test_models::truck(), 2, SolverSettings::default()).unwrap();
    /// let portable = fast.clone().with_kernel_path(KernelPath::Portable).unwrap();
    /// let (mut a, mut b) = (fast.initial().to_vec(), fast.initial().to_vec());
    /// fast.predict(0, 100, &mut a, &mut fast.workspace(), None).unwrap();
    /// portable.predict(0, 100, &mut b, &mut portable.workspace(), None).unwrap();
    /// // The paths differ only in where a multiply-add is fused.
    /// for (x, y) in a.iter().zip(&b) {
    ///     assert!((x - y).abs() <= 1e-9 * (1.0 + x.abs()), "{x} vs {y}");
    /// }
    /// ```
    pub fn with_kernel_path(mut self, path: KernelPath) -> Result<Self, GalerkinError> {
        if !path.is_supported() {
            return Err(GalerkinError::UnsupportedKernelPath { path });
        }
        self.path = path;
        Ok(self)
    }

    /// Buffers for the online phase; create once and reuse.
    pub fn workspace(&self) -> Workspace {
        let max_inner = self.groups.iter().map(|g| g.inner_len).max().unwrap_or(0);
        let (node_states, node_inputs) = match &self.projection {
            Some(p) => (vec![0.0; self.states], vec![0.0; p.rule.dims]),
            None => (Vec::new(), Vec::new()),
        };
        Workspace {
            stages: Stages::new(self.settings.integrator.tableau(), self.state_len()),
            eval: Evaluation {
                products: self.product_lens.iter().map(|&l| vec![0.0; l]).collect(),
                interleaved: vec![
                    0.0;
                    self.quadratic
                        .as_ref()
                        .map_or(0, |_| self.m * QuadraticBlock::RECORD + 8)
                ],
                scratch: vec![0.0; self.quadratic.as_ref().map_or(0, |b| b.product_len)],
                inner: vec![0.0; max_inner.max(self.m)],
                time_values: vec![0.0; self.system.time_functions.len()],
                node_states,
                node_inputs,
            },
        }
    }

    /// Tensor and multiplier entries one right-hand-side evaluation reads: the state-product
    /// rows once per chunk of products, every chained product's entries, every multiplier's
    /// padded rows (or its one precomputed column). The ideal cost of an evaluation is
    /// proportional to this number.
    ///
    /// ```
    /// use gpcsim::{galerkin::Galerkin, integrate::SolverSettings, test_models};
    /// // dy/dt = −k y, k ~ U(0, 1) = (1 + ξ)/2: ⟨k Φ_γ Φ_i⟩ is tridiagonal (the three-term
    /// // recurrence), each of the p + 1 rows padded to width 3.
    /// let gpc = Galerkin::new(&test_models::decay_uniform(), 4, SolverSettings::default()).unwrap();
    /// assert_eq!(gpc.nonzeros_per_rhs(), 3 * 5);
    /// ```
    pub fn nonzeros_per_rhs(&self) -> u64 {
        let quadratic = self
            .quadratic
            .as_ref()
            .map_or(0, |b| b.tensor.entries.nnz() as u64 * b.chunks.len() as u64);
        let chains: u64 = self.chains.iter().map(|c| c.entries.nnz() as u64).sum();
        let groups: u64 = self
            .groups
            .iter()
            .map(|g| match (&g.one_column, &g.ell) {
                (Some(col), _) => col.len() as u64,
                (None, Some(ell)) => ell.index.len() as u64,
                (None, None) => 0,
            })
            .sum();
        quadratic + chains + groups
    }

    /// Floating-point operations of one right-hand-side evaluation, counted by running the
    /// kernel with an operation counter.
    pub fn flops_per_rhs(&self) -> u64 {
        let mut count = 0u64;
        let x = vec![0.0; self.state_len()];
        let mut dx = vec![0.0; self.state_len()];
        let mut ws = self.workspace();
        self.rhs_counted(0.0, 0, &x, &mut ws.eval, &mut dx, &mut count);
        count
    }

    /// Floating-point operations of one time step of the configured integrator: its stages'
    /// right-hand sides plus its update of the `states × M` coefficients
    /// ([`ButcherTableau::flops_per_step`](crate::integrate::ButcherTableau::flops_per_step)).
    pub fn flops_per_step(&self) -> u64 {
        self.settings
            .integrator
            .tableau()
            .flops_per_step(self.flops_per_rhs(), self.state_len() as u64)
    }

    /// `dx = F(t, x)`, the coefficient system's right-hand side at time `t` and step index
    /// `step` (allocation-free); `x` and `dx` hold `states × M` values.
    pub fn rhs(&self, t: f64, step: usize, x: &[f64], ws: &mut Workspace, dx: &mut [f64]) {
        self.rhs_counted(t, step, x, &mut ws.eval, dx, &mut ());
    }

    /// Advances `x` (states × M) by one step from step index `k` (time `t_k`), allocation-free.
    ///
    /// # Errors
    ///
    /// [`GalerkinError::Diverged`] if a coefficient became non-finite (`x` then holds the
    /// non-finite step).
    ///
    /// `x` must hold `states × M` values; [`Galerkin::predict`] checks that.
    pub fn step(&self, k: usize, x: &mut [f64], ws: &mut Workspace) -> Result<(), GalerkinError> {
        let grid = &self.system.grid;
        let Workspace { stages, eval } = ws;
        let diverged = explicit_step(
            self.settings.integrator.tableau(),
            grid.time(k),
            grid.dt(),
            x,
            stages,
            |_, t, y, out| self.rhs_counted(t, k, y, eval, out, &mut ()),
        );
        if diverged {
            return self.check_finite(k + 1, x);
        }
        Ok(())
    }

    /// Checks every coefficient for NaN/inf after step `k`.
    fn check_finite(&self, k: usize, x: &[f64]) -> Result<(), GalerkinError> {
        if let Some(pos) = x.iter().position(|v| !v.is_finite()) {
            let s = pos / self.m;
            return Err(Diverged {
                step: k,
                time: self.system.grid.time(k),
                state: self.system.states[s].name.clone(),
                run: Run::GalerkinCoefficients,
            }
            .into());
        }
        Ok(())
    }

    /// The online phase: from coefficients `x` at step `start`, advance `horizon` steps in place,
    /// writing the coefficients after each step into `trajectory` (horizon × states × M) when
    /// given. Allocates nothing. See the [crate-level example](crate).
    ///
    /// # Errors
    ///
    /// [`GalerkinError::BufferLength`] if `x` or `trajectory` has the wrong length;
    /// [`GalerkinError::HorizonPastEnd`] if `start + horizon` is past the grid's last step;
    /// [`GalerkinError::Diverged`] if a coefficient becomes non-finite.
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
            self.step(start + h, x, ws)?;
            if let Some(tr) = trajectory.as_deref_mut() {
                tr[h * len..(h + 1) * len].copy_from_slice(x);
            }
        }
        Ok(())
    }

    /// Sets `x` to a deterministic state (mean only) — e.g. a measured state without
    /// uncertainty: coefficient 0 of state `s` is `values[s]`, every other coefficient 0.
    /// `x` must hold `states × M` values.
    pub fn set_deterministic(&self, values: &[f64], x: &mut [f64]) {
        x.fill(0.0);
        for (s, v) in values.iter().enumerate().take(self.states) {
            x[s * self.m] = *v;
        }
    }

    /// The whole simulation from the initial values, recording the steps the settings record.
    ///
    /// # Errors
    ///
    /// [`GalerkinError::Diverged`] if a coefficient is or becomes non-finite.
    ///
    /// ```
    /// use gpcsim::{galerkin::Galerkin, integrate::SolverSettings, test_models};
    /// // dy/dt = −k y, y(0) = 1, k ~ U(0, 1): y is a polynomial in k at every step.
    /// let problem = test_models::decay_uniform();
    /// let settings = SolverSettings::default().with_record_every(500).unwrap();
    /// let gpc = Galerkin::new(&problem, 4, settings).unwrap();
    /// assert!(gpc.is_exact());
    /// let run = gpc.run().unwrap();
    /// assert_eq!(run.trajectory.len(), 3); // t = 0, 0.5, 1
    /// let mean = run.trajectory.mean(2, 0);
    /// assert!((mean - (1.0 - (-1.0f64).exp())).abs() < 1e-3, "{mean}");
    /// ```
    pub fn run(&self) -> Result<GalerkinRun, GalerkinError> {
        let grid = self.system.grid;
        let steps = grid.steps();
        let mut ws = self.workspace();
        let mut x = self.initial.clone();
        self.check_finite(0, &x)?;
        let mut trajectory = PceTrajectory::with_capacity(
            self.basis.clone(),
            self.families.clone(),
            self.states,
            self.settings.recorded_len(steps),
        );
        trajectory.push(0.0, &x);
        let started = Instant::now();
        for k in 0..steps {
            self.step(k, &mut x, &mut ws)?;
            if self.settings.is_recorded(k + 1, steps) {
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
    /// The coefficients of every state at every recorded step.
    pub trajectory: PceTrajectory,
    /// Wall time of the time loop, in seconds.
    pub online_seconds: f64,
}
