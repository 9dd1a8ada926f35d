//! Deterministic batch simulation: one compiled right-hand side integrated for many input
//! vectors ("lanes") at once. Monte Carlo and collocation both run their samples/nodes through it.
//!
//! ## Layout
//! A batch of $L$ lanes is stored *structure of arrays*: state $s$ of lane $l$ is at
//! `x[s*L + l]`, input $j$ of lane $l$ at `inputs[j*L + l]`. Every inner loop is a plain loop over
//! the $L$ lanes of a few slices, which LLVM vectorises.
//!
//! ## Compiled right-hand side
//! [`BatchPlan::new`] groups the polynomial terms $c\,g(t)\,u^a x^b$ of each rate by their input
//! monomial $U_u = u^a$:
//! $$ f_e(t, x, u) = \sum_{u} U_u \Big( \sum_{s} \kappa_{e,u,s}(t)\, S_s(x) \Big) + \sum h_e(t, u, x),
//! \qquad \kappa_{e,u,s}(t) = \sum_{\text{terms}} c\, g(t, k), $$
//! where $S_s$ are the distinct state monomials of the whole system. So per evaluation:
//!
//! * each distinct state monomial of degree $\ge 2$ costs one multiply per lane: it is the
//!   product of a lower-degree monomial (itself in the table, shared by all equations) and one
//!   state; degree-1 monomials are the states; the constant monomial is a row of ones;
//! * each $\kappa$ is a scalar, evaluated once per stage for all lanes;
//! * the input monomials $U_u$ are fixed over time and computed once per batch; so is the
//!   weight $W = \kappa U_u$ of every single-term input group whose $\kappa$ does not depend on
//!   time (the common case: a coefficient times a parameter product times a state monomial),
//!   which then costs one multiply and one add per lane;
//! * terms without inputs are summed straight into the rate, skipping the $U$ multiply;
//! * non-polynomial terms $h$ are evaluated lane by lane through [`NonPolynomialTerm::eval`].
//!
//! The sums are compiled into *passes*, each one loop over the lanes that fuses up to
//! [`FUSE`] terms (`r[l] = r[l] + κ₀S₀[l] + κ₁S₁[l] + …`, `r[l] + W₀[l]S₀[l] + …`, or
//! `r[l] + U₀[l](κ₀S₀[l]) + …`), and up to [`FUSE`] independent monomials, so a rate costs a few
//! loads and one store per lane rather than one round trip through memory per term. Fusing keeps
//! the order of the operations, hence the rounding, of the plain term-by-term sum.
//!
//! ## Integrators
//! Forward Euler $x_{k+1} = x_k + \Delta t\, f(t_k, x_k)$, and classical RK4
//! $$ x_{k+1} = x_k + \tfrac{\Delta t}{6}\,(k_1 + 2k_2 + 2k_3 + k_4) $$
//! with $k_1 = f(t_k, x_k)$, $k_2 = f(t_k + \tfrac{\Delta t}{2}, x_k + \tfrac{\Delta t}{2}k_1)$,
//! $k_3 = f(t_k + \tfrac{\Delta t}{2}, x_k + \tfrac{\Delta t}{2}k_2)$,
//! $k_4 = f(t_k + \Delta t, x_k + \Delta t\, k_3)$; time functions see the index $k$ of the step
//! being taken at every stage. A batch stops with [`SimulateError::Diverged`] as soon as any
//! state of any lane is NaN or infinite (checked after every step).
//!
//! ## FLOP count
//! [`BatchPlan::flops_per_sample_step`] counts by construction the floating-point adds and
//! multiplies the kernel executes per lane in one time step (a unit test counts them by
//! executing the kernel with an instrumented number type). It excludes the per-stage scalar work
//! ($\kappa$, time functions: amortised over the lanes), the once-per-batch input monomials and
//! weights, the insides of non-polynomial functions (each costs one add) and the divergence check.
//!
//! ## Reproducibility
//! Lanes are independent and every lane sees the same IEEE operations in the same order,
//! whatever the batch size, lane position or instruction set (an AVX2 build of the kernel is
//! picked at run time where available; Rust never contracts `a*b + c` into an FMA), so a sample's
//! trajectory is bit-identical however the samples are batched.
//!
//! ## Reference
//! E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! Springer 1993, §II.1 (the classical Runge–Kutta method).

use crate::system::{
    Expression, Integrator, Monomial, NonPolynomialTerm, System, SystemError, TimeFunction,
    TimeGrid,
};
use std::collections::{BTreeMap, BTreeSet};
use std::ops::{Add, Mul};

/// Why a simulation could not be run or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulateError {
    #[error("invalid system: {0}")]
    System(#[from] SystemError),
    #[error("state {state} (lane {lane}) became non-finite at step {step} (t = {time})")]
    Diverged {
        /// Index $k$ of the time $t_k$ at which the state is non-finite (0: initial value).
        step: usize,
        time: f64,
        state: String,
        lane: usize,
    },
    #[error("{got} input values given, expected {expected} ({inputs} inputs x {lanes} lanes)")]
    InputCount {
        got: usize,
        expected: usize,
        inputs: usize,
        lanes: usize,
    },
    #[error("a batch needs between 1 and {capacity} lanes, got {lanes}")]
    LaneCount { lanes: usize, capacity: usize },
    #[error("the simulator's buffers were sized for a different plan")]
    PlanMismatch,
}

/// Most terms fused into one pass over the lanes.
pub const FUSE: usize = 4;

/// A row of lane values a term reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Row {
    /// A state (degree-1 monomial) of the state being differentiated at (x or an RK4 stage).
    State(usize),
    /// Row of the monomial buffer: the table monomials, then one row of ones.
    Mono(usize),
}

/// Where a pass writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    /// Rate of an equation.
    Rate(usize),
    /// The scratch row of a multi-term input group.
    Tmp,
}

/// One pass over the lanes.
#[derive(Debug, Clone, PartialEq)]
enum Op {
    /// `mono[dst + i] = a_i * x[var_i]` for the (at most [`FUSE`]) steps `(a_i, var_i)`; every
    /// `a_i` is a state or a monomial row below `dst`.
    Mono {
        dst: usize,
        steps: Vec<(Row, usize)>,
    },
    /// `target (=|+=) Σ κ_i S_i`, left to right.
    Sum {
        target: Target,
        add: bool,
        terms: Vec<(usize, Row)>,
    },
    /// `rate[e] (=|+=) Σ W_i S_i`, left to right, with `W_i = κ_i U_i` precomputed per batch
    /// (single-term input groups with a constant `κ`).
    Weighted {
        equation: usize,
        add: bool,
        terms: Vec<(usize, Row)>,
    },
    /// `rate[e] (=|+=) Σ U_i (κ_i S_i)`, left to right (single-term input groups with a
    /// time-dependent `κ`).
    Scaled {
        equation: usize,
        add: bool,
        terms: Vec<(usize, usize, Row)>,
    },
    /// `rate[e] (=|+=) U * tmp` (multi-term input groups).
    Apply {
        equation: usize,
        add: bool,
        input: usize,
    },
    /// `rate[e] = 0` (no polynomial terms).
    Zero { equation: usize },
}

impl Op {
    /// Adds and multiplies per lane.
    fn flops(&self) -> u64 {
        let n = |len: usize| len as u64;
        match self {
            Op::Mono { steps, .. } => n(steps.len()),
            Op::Sum { add, terms, .. } | Op::Weighted { add, terms, .. } => {
                2 * n(terms.len()) - u64::from(!add)
            }
            Op::Scaled { add, terms, .. } => 3 * n(terms.len()) - u64::from(!add),
            Op::Apply { add, .. } => 1 + u64::from(*add),
            Op::Zero { .. } => 0,
        }
    }
}

/// A time-dependent contribution `coefficient * g_m(t)` to `kappa`.
#[derive(Debug, Clone, Copy)]
struct TimedCoefficient {
    kappa: usize,
    coefficient: f64,
    time_function: usize,
}

/// Buffer sizes a [`BatchSimulator`] must match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Shape {
    states: usize,
    inputs: usize,
    mono_rows: usize,
    input_monomials: usize,
    weights: usize,
    kappas: usize,
    time_functions: usize,
}

/// A system compiled for batch evaluation; immutable, shared by all threads.
#[derive(Debug, Clone)]
pub struct BatchPlan {
    state_names: Vec<String>,
    inputs: usize,
    grid: TimeGrid,
    time_functions: Vec<TimeFunction>,
    initial: Vec<Expression>,
    /// Distinct state monomials of degree >= 2 (intermediates included).
    monomials: usize,
    /// Distinct non-constant input monomials.
    input_monomials: Vec<Monomial>,
    /// Sum of the constant coefficients of each kappa.
    kappa_const: Vec<f64>,
    kappa_timed: Vec<TimedCoefficient>,
    /// `(kappa, input monomial)` of each per-batch weight row $W = \kappa U$.
    weights: Vec<(usize, usize)>,
    used_time_functions: Vec<usize>,
    /// The polynomial part of the right-hand side, pass by pass.
    program: Vec<Op>,
    /// `(equation, term)`.
    nonpolynomial: Vec<(usize, NonPolynomialTerm)>,
}

/// `m` with one power of its last variable removed.
fn parent_of(m: &Monomial) -> Monomial {
    let mut p = m.powers().to_vec();
    if let Some(last) = p.last_mut() {
        last.1 -= 1;
    }
    Monomial::from_powers(p)
}

/// Terms of one equation sharing an input monomial (`None`: no inputs): `(kappa, row)`.
type Group = (Option<usize>, Vec<(usize, Row)>);

/// Appends the passes of one equation's groups (the no-input group first).
/// Pending fused single-term input groups (one kind at a time, to keep the order).
#[derive(Default)]
struct Pending {
    scaled: Vec<(usize, usize, Row)>,
    weighted: Vec<(usize, Row)>,
}

impl Pending {
    fn flush(&mut self, e: usize, out_init: &mut bool, program: &mut Vec<Op>) {
        if !self.scaled.is_empty() {
            program.push(Op::Scaled {
                equation: e,
                add: *out_init,
                terms: std::mem::take(&mut self.scaled),
            });
            *out_init = true;
        }
        if !self.weighted.is_empty() {
            program.push(Op::Weighted {
                equation: e,
                add: *out_init,
                terms: std::mem::take(&mut self.weighted),
            });
            *out_init = true;
        }
    }
}

/// Appends the passes of one equation's groups (the no-input group first). `timed[k]`: whether
/// kappa `k` depends on time; `weights` collects the `(kappa, input monomial)` of each
/// precomputed weight row.
fn compile_equation(
    e: usize,
    groups: &[Group],
    timed: &[bool],
    weights: &mut Vec<(usize, usize)>,
    program: &mut Vec<Op>,
) {
    let mut out_init = false;
    let mut pending = Pending::default();
    for (input, entries) in groups {
        match input {
            None => {
                for chunk in entries.chunks(FUSE) {
                    program.push(Op::Sum {
                        target: Target::Rate(e),
                        add: out_init,
                        terms: chunk.to_vec(),
                    });
                    out_init = true;
                }
            }
            Some(u) if entries.len() == 1 => {
                let (kappa, row) = entries[0];
                if timed[kappa] {
                    if !pending.weighted.is_empty() {
                        pending.flush(e, &mut out_init, program);
                    }
                    pending.scaled.push((*u, kappa, row));
                } else {
                    if !pending.scaled.is_empty() {
                        pending.flush(e, &mut out_init, program);
                    }
                    weights.push((kappa, *u));
                    pending.weighted.push((weights.len() - 1, row));
                }
                if pending.scaled.len() == FUSE || pending.weighted.len() == FUSE {
                    pending.flush(e, &mut out_init, program);
                }
            }
            Some(u) => {
                pending.flush(e, &mut out_init, program);
                for (i, chunk) in entries.chunks(FUSE).enumerate() {
                    program.push(Op::Sum {
                        target: Target::Tmp,
                        add: i > 0,
                        terms: chunk.to_vec(),
                    });
                }
                program.push(Op::Apply {
                    equation: e,
                    add: out_init,
                    input: *u,
                });
                out_init = true;
            }
        }
    }
    pending.flush(e, &mut out_init, program);
    if !out_init {
        program.push(Op::Zero { equation: e });
    }
}

impl BatchPlan {
    /// Compiles `system` (validating it first).
    pub fn new(system: &System) -> Result<Self, SimulateError> {
        system.validate()?;

        // Distinct state monomials of degree >= 2, closed under "drop one power of the last
        // variable", so that each is one multiply of a table entry (or a state) by a state.
        let mut table: BTreeSet<Monomial> = BTreeSet::new();
        for rate in &system.rates {
            for term in &rate.terms {
                let mut m = term.states.clone();
                while m.degree() >= 2 && table.insert(m.clone()) {
                    m = parent_of(&m);
                }
            }
        }
        let mut ordered: Vec<Monomial> = table.into_iter().collect();
        ordered.sort_by_key(Monomial::degree);
        let index: BTreeMap<Monomial, usize> = ordered
            .iter()
            .enumerate()
            .map(|(i, m)| (m.clone(), i))
            .collect();
        let ones = ordered.len();
        let row_of = |m: &Monomial| -> Row {
            match m.degree() {
                0 => Row::Mono(ones),
                1 => Row::State(m.powers()[0].0),
                _ => Row::Mono(index[m]),
            }
        };
        // Monomials in passes of up to FUSE whose parents are all computed before the pass.
        let mut program: Vec<Op> = Vec::new();
        for (i, m) in ordered.iter().enumerate() {
            let a = row_of(&parent_of(m));
            let var = m.powers().last().map_or(0, |&(v, _)| v);
            match program.last_mut() {
                Some(Op::Mono { dst, steps })
                    if steps.len() < FUSE && !matches!(a, Row::Mono(p) if p >= *dst) =>
                {
                    steps.push((a, var));
                }
                _ => program.push(Op::Mono {
                    dst: i,
                    steps: vec![(a, var)],
                }),
            }
        }

        // Input monomials.
        let mut input_index: BTreeMap<Monomial, usize> = BTreeMap::new();
        for rate in &system.rates {
            for term in &rate.terms {
                if !term.inputs.is_one() {
                    let next = input_index.len();
                    input_index.entry(term.inputs.clone()).or_insert(next);
                }
            }
        }
        let mut input_monomials = vec![Monomial::one(); input_index.len()];
        for (m, &i) in &input_index {
            input_monomials[i] = m.clone();
        }

        // Group each equation's terms by (input monomial, state monomial) into kappas.
        let mut kappa_const = Vec::new();
        let mut kappa_timed = Vec::new();
        let mut timed: Vec<bool> = Vec::new();
        let mut weights: Vec<(usize, usize)> = Vec::new();
        let mut used = vec![false; system.time_functions.len()];
        let mut nonpolynomial = Vec::new();
        for (e, rate) in system.rates.iter().enumerate() {
            // None sorts before Some: the no-input group comes first.
            let mut groups: BTreeMap<Option<usize>, BTreeMap<Monomial, usize>> = BTreeMap::new();
            for term in &rate.terms {
                let u = (!term.inputs.is_one()).then(|| input_index[&term.inputs]);
                let entries = groups.entry(u).or_default();
                let kappa = *entries.entry(term.states.clone()).or_insert_with(|| {
                    kappa_const.push(0.0);
                    timed.push(false);
                    kappa_const.len() - 1
                });
                match term.time_function {
                    None => kappa_const[kappa] += term.coefficient,
                    Some(m) => {
                        used[m] = true;
                        timed[kappa] = true;
                        kappa_timed.push(TimedCoefficient {
                            kappa,
                            coefficient: term.coefficient,
                            time_function: m,
                        });
                    }
                }
            }
            let groups: Vec<Group> = groups
                .into_iter()
                .map(|(input, entries)| {
                    let entries = entries
                        .into_iter()
                        .map(|(m, kappa)| (kappa, row_of(&m)))
                        .collect();
                    (input, entries)
                })
                .collect();
            compile_equation(e, &groups, &timed, &mut weights, &mut program);
            for h in &rate.nonpolynomial {
                nonpolynomial.push((e, h.clone()));
            }
        }

        Ok(Self {
            state_names: system.states.iter().map(|s| s.name.clone()).collect(),
            inputs: system.inputs.len(),
            grid: system.grid,
            time_functions: system.time_functions.clone(),
            initial: system.initial.clone(),
            monomials: ordered.len(),
            input_monomials,
            kappa_const,
            kappa_timed,
            weights,
            used_time_functions: (0..used.len()).filter(|&m| used[m]).collect(),
            program,
            nonpolynomial,
        })
    }

    pub fn states(&self) -> usize {
        self.state_names.len()
    }
    pub fn inputs(&self) -> usize {
        self.inputs
    }
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }
    pub fn grid(&self) -> &TimeGrid {
        &self.grid
    }
    /// Number of recorded steps (observer calls per run).
    pub fn recorded_len(&self) -> usize {
        let steps = self.grid.steps();
        let every = self.grid.record_every();
        steps / every + 1 + usize::from(!steps.is_multiple_of(every))
    }
    /// Distinct state monomials of degree $\ge 2$ computed per evaluation (intermediates included).
    pub fn state_monomials(&self) -> usize {
        self.monomials
    }
    /// Distinct non-constant input monomials.
    pub fn input_monomials(&self) -> usize {
        self.input_monomials.len()
    }
    /// Passes over the lanes per right-hand-side evaluation (polynomial part).
    pub fn passes(&self) -> usize {
        self.program.len()
    }

    fn shape(&self) -> Shape {
        Shape {
            states: self.states(),
            inputs: self.inputs,
            mono_rows: self.monomials + 1,
            input_monomials: self.input_monomials.len(),
            weights: self.weights.len(),
            kappas: self.kappa_const.len(),
            time_functions: self.time_functions.len(),
        }
    }

    /// Adds and multiplies per lane in one right-hand-side evaluation: the compiled passes plus
    /// one add per non-polynomial term.
    pub fn flops_per_rhs(&self) -> u64 {
        self.program.iter().map(Op::flops).sum::<u64>() + self.nonpolynomial.len() as u64
    }

    /// Adds and multiplies per lane in one time step: Euler $F + 2n$, RK4 $4F + 13n$ with $F$
    /// [`BatchPlan::flops_per_rhs`] and $n$ the number of states.
    pub fn flops_per_sample_step(&self) -> u64 {
        let n = self.states() as u64;
        let f = self.flops_per_rhs();
        match self.grid.integrator {
            Integrator::Euler => f + 2 * n,
            Integrator::Rk4 => 4 * f + 13 * n,
        }
    }
}

/// The arithmetic the kernel needs; `f64`, and a counting type in tests.
trait Real: Copy + Add<Output = Self> + Mul<Output = Self> {
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

/// All buffers of a batch of up to `capacity` lanes; rows of `lanes` values.
#[derive(Debug, Clone)]
struct Buffers<T> {
    x: Vec<T>,
    stage: Vec<T>,
    acc: Vec<T>,
    rate: Vec<T>,
    /// Input monomials $U_u$.
    u: Vec<T>,
    /// Weight rows $W = \kappa U$.
    w: Vec<T>,
    /// Table monomials, then a row of ones.
    mono: Vec<T>,
    tmp: Vec<T>,
    /// Kappas at $t_k$, $t_k + \Delta t/2$, $t_k + \Delta t$.
    kappa: [Vec<f64>; 3],
    tf: Vec<f64>,
    np_inputs: Vec<f64>,
    np_states: Vec<f64>,
}

impl<T: Real> Buffers<T> {
    fn new(plan: &BatchPlan, capacity: usize) -> Self {
        let z = T::from_f64(0.0);
        let n = plan.states() * capacity;
        let rk4 = plan.grid.integrator == Integrator::Rk4;
        let kappas = plan.kappa_const.len();
        Self {
            x: vec![z; n],
            stage: vec![z; if rk4 { n } else { 0 }],
            acc: vec![z; if rk4 { n } else { 0 }],
            rate: vec![z; n],
            u: vec![z; plan.input_monomials.len() * capacity],
            w: vec![z; plan.weights.len() * capacity],
            mono: vec![z; (plan.monomials + 1) * capacity],
            tmp: vec![z; capacity],
            kappa: [vec![0.0; kappas], vec![0.0; kappas], vec![0.0; kappas]],
            tf: vec![0.0; plan.time_functions.len()],
            np_inputs: vec![0.0; plan.inputs],
            np_states: vec![0.0; plan.states()],
        }
    }

    /// Initial states, input monomials and the row of ones of `lanes` lanes.
    fn load(&mut self, plan: &BatchPlan, inputs: &[f64], lanes: usize) {
        for l in 0..lanes {
            for (j, v) in self.np_inputs.iter_mut().enumerate() {
                *v = inputs[j * lanes + l];
            }
            for (s, e) in plan.initial.iter().enumerate() {
                let v = e.eval(&plan.time_functions, 0.0, 0, &self.np_inputs, &[]);
                self.x[s * lanes + l] = T::from_f64(v);
            }
            for (i, m) in plan.input_monomials.iter().enumerate() {
                self.u[i * lanes + l] = T::from_f64(m.eval(&self.np_inputs));
            }
            for (i, &(kappa, u)) in plan.weights.iter().enumerate() {
                let v = plan.kappa_const[kappa] * plan.input_monomials[u].eval(&self.np_inputs);
                self.w[i * lanes + l] = T::from_f64(v);
            }
        }
        let ones = plan.monomials * lanes;
        self.mono[ones..ones + lanes].fill(T::from_f64(1.0));
    }

    /// The kappas at the times of step `k` (one set for Euler, three for RK4).
    fn kappas(&mut self, plan: &BatchPlan, k: usize) {
        let t = plan.grid.time(k);
        let dt = plan.grid.dt();
        let times: &[f64] = match plan.grid.integrator {
            Integrator::Euler => &[t],
            Integrator::Rk4 => &[t, t + 0.5 * dt, t + dt],
        };
        for (kappa, &tt) in self.kappa.iter_mut().zip(times) {
            for &m in &plan.used_time_functions {
                self.tf[m] = plan.time_functions[m].eval(tt, k);
            }
            kappa.copy_from_slice(&plan.kappa_const);
            for tc in &plan.kappa_timed {
                kappa[tc.kappa] += tc.coefficient * self.tf[tc.time_function];
            }
        }
    }
}

#[inline(always)]
fn row<T>(v: &[T], r: usize, lanes: usize) -> &[T] {
    &v[r * lanes..(r + 1) * lanes]
}

#[inline(always)]
fn row_mut<T>(v: &mut [T], r: usize, lanes: usize) -> &mut [T] {
    &mut v[r * lanes..(r + 1) * lanes]
}

#[inline(always)]
fn src<'a, T>(r: Row, x: &'a [T], mono: &'a [T], lanes: usize) -> &'a [T] {
    match r {
        Row::State(s) => row(x, s, lanes),
        Row::Mono(m) => row(mono, m, lanes),
    }
}

/// Rows `i < N` of `d` (`N` rows of equal length) `= a_i * v_i`.
#[inline(always)]
fn mono_n<T: Real, const N: usize>(d: &mut [T], a: [&[T]; N], v: [&[T]; N]) {
    let len = d.len() / N;
    let a = a.map(|r| &r[..len]);
    let v = v.map(|r| &r[..len]);
    let mut rows = d.chunks_exact_mut(len);
    let mut out: [&mut [T]; N] = std::array::from_fn(|_| rows.next().unwrap_or_default());
    for r in out.iter_mut() {
        *r = &mut std::mem::take(r)[..len];
    }
    for l in 0..len {
        for i in 0..N {
            out[i][l] = a[i][l] * v[i][l];
        }
    }
}

/// `t (=|+=) Σ_{i<N} k_i s_i`, left to right.
#[inline(always)]
fn sum_n<T: Real, const N: usize>(t: &mut [T], add: bool, k: [T; N], s: [&[T]; N]) {
    let len = t.len();
    let s = s.map(|r| &r[..len]);
    if add {
        for l in 0..len {
            let mut v = t[l];
            for i in 0..N {
                v = v + k[i] * s[i][l];
            }
            t[l] = v;
        }
    } else {
        for l in 0..len {
            let mut v = k[0] * s[0][l];
            for i in 1..N {
                v = v + k[i] * s[i][l];
            }
            t[l] = v;
        }
    }
}

/// `t (=|+=) Σ_{i<N} w_i s_i`, left to right.
#[inline(always)]
fn wsum_n<T: Real, const N: usize>(t: &mut [T], add: bool, w: [&[T]; N], s: [&[T]; N]) {
    let len = t.len();
    let s = s.map(|r| &r[..len]);
    let w = w.map(|r| &r[..len]);
    if add {
        for l in 0..len {
            let mut v = t[l];
            for i in 0..N {
                v = v + w[i][l] * s[i][l];
            }
            t[l] = v;
        }
    } else {
        for l in 0..len {
            let mut v = w[0][l] * s[0][l];
            for i in 1..N {
                v = v + w[i][l] * s[i][l];
            }
            t[l] = v;
        }
    }
}

/// `t (=|+=) Σ_{i<N} u_i (k_i s_i)`, left to right.
#[inline(always)]
fn scaled_n<T: Real, const N: usize>(
    t: &mut [T],
    add: bool,
    u: [&[T]; N],
    k: [T; N],
    s: [&[T]; N],
) {
    let len = t.len();
    let s = s.map(|r| &r[..len]);
    let u = u.map(|r| &r[..len]);
    if add {
        for l in 0..len {
            let mut v = t[l];
            for i in 0..N {
                v = v + u[i][l] * (k[i] * s[i][l]);
            }
            t[l] = v;
        }
    } else {
        for l in 0..len {
            let mut v = u[0][l] * (k[0] * s[0][l]);
            for i in 1..N {
                v = v + u[i][l] * (k[i] * s[i][l]);
            }
            t[l] = v;
        }
    }
}

/// The polynomial part of $f(t, x)$ of every lane into `out`, then the non-polynomial terms.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rhs<T: Real>(
    plan: &BatchPlan,
    lanes: usize,
    t: f64,
    k: usize,
    kappa: &[f64],
    x: &[T],
    inputs: &[f64],
    b: &mut Kernel<'_, T>,
    out: &mut [T],
) {
    let kv = |i: usize| T::from_f64(kappa[i]);
    for op in &plan.program {
        match op {
            Op::Mono { dst, steps } => {
                let (done, rest) = b.mono.split_at_mut(dst * lanes);
                let d = &mut rest[..steps.len() * lanes];
                let a = |i: usize| match steps[i].0 {
                    Row::State(s) => row(x, s, lanes),
                    Row::Mono(m) => row(done, m, lanes),
                };
                let v = |i: usize| row(x, steps[i].1, lanes);
                match steps.len() {
                    1 => mono_n::<T, 1>(d, [a(0)], [v(0)]),
                    2 => mono_n::<T, 2>(d, [a(0), a(1)], [v(0), v(1)]),
                    3 => mono_n::<T, 3>(d, [a(0), a(1), a(2)], [v(0), v(1), v(2)]),
                    _ => mono_n::<T, 4>(d, [a(0), a(1), a(2), a(3)], [v(0), v(1), v(2), v(3)]),
                }
            }
            Op::Sum { target, add, terms } => {
                let mono = &*b.mono;
                let t = match *target {
                    Target::Rate(e) => row_mut(out, e, lanes),
                    Target::Tmp => &mut b.tmp[..lanes],
                };
                let ks = |n: usize| terms[n].0;
                let ss = |n: usize| src(terms[n].1, x, mono, lanes);
                match terms.len() {
                    1 => sum_n::<T, 1>(t, *add, [kv(ks(0))], [ss(0)]),
                    2 => sum_n::<T, 2>(t, *add, [kv(ks(0)), kv(ks(1))], [ss(0), ss(1)]),
                    3 => sum_n::<T, 3>(
                        t,
                        *add,
                        [kv(ks(0)), kv(ks(1)), kv(ks(2))],
                        [ss(0), ss(1), ss(2)],
                    ),
                    _ => sum_n::<T, 4>(
                        t,
                        *add,
                        [kv(ks(0)), kv(ks(1)), kv(ks(2)), kv(ks(3))],
                        [ss(0), ss(1), ss(2), ss(3)],
                    ),
                }
            }
            Op::Weighted {
                equation,
                add,
                terms,
            } => {
                let mono = &*b.mono;
                let t = row_mut(out, *equation, lanes);
                let ws = |n: usize| row(b.w, terms[n].0, lanes);
                let ss = |n: usize| src(terms[n].1, x, mono, lanes);
                match terms.len() {
                    1 => wsum_n::<T, 1>(t, *add, [ws(0)], [ss(0)]),
                    2 => wsum_n::<T, 2>(t, *add, [ws(0), ws(1)], [ss(0), ss(1)]),
                    3 => wsum_n::<T, 3>(t, *add, [ws(0), ws(1), ws(2)], [ss(0), ss(1), ss(2)]),
                    _ => wsum_n::<T, 4>(
                        t,
                        *add,
                        [ws(0), ws(1), ws(2), ws(3)],
                        [ss(0), ss(1), ss(2), ss(3)],
                    ),
                }
            }
            Op::Scaled {
                equation,
                add,
                terms,
            } => {
                let mono = &*b.mono;
                let t = row_mut(out, *equation, lanes);
                let us = |n: usize| row(b.u, terms[n].0, lanes);
                let ks = |n: usize| kv(terms[n].1);
                let ss = |n: usize| src(terms[n].2, x, mono, lanes);
                match terms.len() {
                    1 => scaled_n::<T, 1>(t, *add, [us(0)], [ks(0)], [ss(0)]),
                    2 => scaled_n::<T, 2>(t, *add, [us(0), us(1)], [ks(0), ks(1)], [ss(0), ss(1)]),
                    3 => scaled_n::<T, 3>(
                        t,
                        *add,
                        [us(0), us(1), us(2)],
                        [ks(0), ks(1), ks(2)],
                        [ss(0), ss(1), ss(2)],
                    ),
                    _ => scaled_n::<T, 4>(
                        t,
                        *add,
                        [us(0), us(1), us(2), us(3)],
                        [ks(0), ks(1), ks(2), ks(3)],
                        [ss(0), ss(1), ss(2), ss(3)],
                    ),
                }
            }
            Op::Apply {
                equation,
                add,
                input,
            } => {
                let t = row_mut(out, *equation, lanes);
                let u = row(b.u, *input, lanes);
                let tmp = &b.tmp[..lanes];
                if *add {
                    for ((o, &u), &v) in t.iter_mut().zip(u).zip(tmp) {
                        *o = *o + u * v;
                    }
                } else {
                    for ((o, &u), &v) in t.iter_mut().zip(u).zip(tmp) {
                        *o = u * v;
                    }
                }
            }
            Op::Zero { equation } => row_mut(out, *equation, lanes).fill(T::from_f64(0.0)),
        }
    }
    if !plan.nonpolynomial.is_empty() {
        for l in 0..lanes {
            for (j, v) in b.np_inputs.iter_mut().enumerate() {
                *v = inputs[j * lanes + l];
            }
            for (s, v) in b.np_states.iter_mut().enumerate() {
                *v = x[s * lanes + l].to_f64();
            }
            for (e, h) in &plan.nonpolynomial {
                let r = &mut out[e * lanes + l];
                *r = *r + T::from_f64(h.eval(t, k, b.np_inputs, b.np_states));
            }
        }
    }
}

/// The buffers [`rhs`] works in, borrowed apart from the state and rate buffers.
struct Kernel<'a, T> {
    u: &'a [T],
    w: &'a [T],
    mono: &'a mut [T],
    tmp: &'a mut [T],
    np_inputs: &'a mut [f64],
    np_states: &'a mut [f64],
}

/// `x = base + h * r`
#[inline(always)]
fn base_axpy<T: Real>(x: &mut [T], base: &[T], h: T, r: &[T]) {
    for ((x, &b), &r) in x.iter_mut().zip(base).zip(r) {
        *x = b + h * r;
    }
}

/// `x += h * r`
#[inline(always)]
fn axpy<T: Real>(x: &mut [T], h: T, r: &[T]) {
    for (x, &r) in x.iter_mut().zip(r) {
        *x = *x + h * r;
    }
}

/// `x += h * r`; whether any new `x` is non-finite, checked while the values are in registers:
/// with $a$ the bits of $|v|$, $a + 2^{52}$ reaches the sign bit exactly when $a \ge$ the bits
/// of $+\infty$ ($2^{63} - 2^{52}$), i.e. when $v$ is infinite or NaN; the sums are OR-ed (an
/// integer reduction, which vectorises).
#[inline(always)]
fn axpy_check<T: Real>(x: &mut [T], h: T, r: &[T]) -> bool {
    const ABS: u64 = !(1 << 63);
    const LIFT: u64 = 1 << 52;
    let mut acc = 0u64;
    for (x, &r) in x.iter_mut().zip(r) {
        let v = *x + h * r;
        acc |= (v.to_f64().to_bits() & ABS) + LIFT;
        *x = v;
    }
    acc >> 63 != 0
}

/// One time step from $t_k$ of `lanes` lanes, in place in `b.x`; the kappas of step `k` must be
/// in `b.kappa`. Returns whether any new state is non-finite.
#[inline(always)]
fn step<T: Real>(
    plan: &BatchPlan,
    lanes: usize,
    k: usize,
    b: &mut Buffers<T>,
    inputs: &[f64],
) -> bool {
    let len = plan.states() * lanes;
    let dt = plan.grid.dt();
    let t = plan.grid.time(k);
    let Buffers {
        x,
        stage,
        acc,
        rate,
        u,
        w,
        mono,
        tmp,
        kappa,
        np_inputs,
        np_states,
        ..
    } = b;
    let mut kern = Kernel {
        u: &u[..],
        w: &w[..],
        mono: &mut mono[..],
        tmp: &mut tmp[..],
        np_inputs: &mut np_inputs[..],
        np_states: &mut np_states[..],
    };
    let x = &mut x[..len];
    let rate = &mut rate[..len];
    let [ka, kb, kc] = kappa;
    match plan.grid.integrator {
        Integrator::Euler => {
            rhs(plan, lanes, t, k, ka, x, inputs, &mut kern, rate);
            axpy_check(x, T::from_f64(dt), rate)
        }
        Integrator::Rk4 => {
            let stage = &mut stage[..len];
            let acc = &mut acc[..len];
            let half = 0.5 * dt;
            let (h, h2, h6) = (T::from_f64(dt), T::from_f64(half), T::from_f64(dt / 6.0));
            let two = T::from_f64(2.0);
            rhs(plan, lanes, t, k, ka, x, inputs, &mut kern, acc);
            base_axpy(stage, x, h2, acc);
            rhs(plan, lanes, t + half, k, kb, stage, inputs, &mut kern, rate);
            axpy(acc, two, rate);
            base_axpy(stage, x, h2, rate);
            rhs(plan, lanes, t + half, k, kb, stage, inputs, &mut kern, rate);
            axpy(acc, two, rate);
            base_axpy(stage, x, h, rate);
            rhs(plan, lanes, t + dt, k, kc, stage, inputs, &mut kern, rate);
            for (a, &r) in acc.iter_mut().zip(rate.iter()) {
                *a = *a + r;
            }
            axpy_check(x, h6, acc)
        }
    }
}

/// Steps `1..=steps`, observing recorded ones; `Err(k)` at the first step with a non-finite state.
#[inline(always)]
fn integrate(
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    let len = plan.states() * lanes;
    for k in 0..plan.grid.steps() {
        b.kappas(plan, k);
        if step(plan, lanes, k, b, inputs) {
            return Err(k + 1);
        }
        if plan.grid.is_recorded(k + 1) {
            observer(k + 1, plan.grid.time(k + 1), &b.x[..len]);
        }
    }
    Ok(())
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn integrate_avx2(
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    integrate(plan, lanes, b, inputs, observer)
}

/// [`integrate`] compiled for AVX2 where the CPU has it: the same IEEE operations in the same
/// order (no FMA contraction), so results are bit-identical to the baseline build.
fn integrate_dispatch(
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { integrate_avx2(plan, lanes, b, inputs, observer) };
    }
    integrate(plan, lanes, b, inputs, observer)
}

/// Preallocated buffers for batches of up to `capacity` lanes of one plan; one per thread.
#[derive(Debug, Clone)]
pub struct BatchSimulator {
    capacity: usize,
    shape: Shape,
    buffers: Buffers<f64>,
}

impl BatchSimulator {
    /// Buffers for batches of at most `capacity` lanes (at least 1) of `plan`.
    pub fn new(plan: &BatchPlan, capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            capacity,
            shape: plan.shape(),
            buffers: Buffers::new(plan, capacity),
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Integrates `lanes` lanes with inputs `inputs[j*lanes + l]`, calling
    /// `observer(k, t_k, states)` at every recorded step (including $k = 0$ and the last) with
    /// `states[s*lanes + l]`. Allocation-free.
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
                Some(i) => Err(SimulateError::Diverged {
                    step: k,
                    time: plan.grid.time(k),
                    state: plan.state_names[i / lanes].clone(),
                    lane: i % lanes,
                }),
            }
        };
        diverged(&b.x, 0)?;
        observer(0, 0.0, &b.x[..len]);
        match integrate_dispatch(plan, lanes, b, inputs, observer) {
            Ok(()) => Ok(()),
            Err(k) => diverged(&b.x, k),
        }
    }
}

/// Reference simulation of one input vector with [`Expression::eval`] only: the states at every
/// recorded step, `out[r][s]`. Same integrators and divergence rule as [`BatchSimulator::run`].
pub fn simulate_one(system: &System, inputs: &[f64]) -> Result<Vec<Vec<f64>>, SimulateError> {
    system.validate()?;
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
    let f = |t: f64, k: usize, x: &[f64], out: &mut [f64]| {
        for (o, e) in out.iter_mut().zip(&system.rates) {
            *o = e.eval(tfs, t, k, inputs, x);
        }
    };
    let check = |x: &[f64], k: usize| -> Result<(), SimulateError> {
        match x.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(s) => Err(SimulateError::Diverged {
                step: k,
                time: grid.time(k),
                state: system.states[s].name.clone(),
                lane: 0,
            }),
        }
    };
    let mut x = vec![0.0; n];
    system.initial_values(inputs, &mut x);
    check(&x, 0)?;
    let mut out = vec![x.clone()];
    let (mut k1, mut k2, mut k3, mut k4, mut stage) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    let dt = grid.dt();
    for k in 0..grid.steps() {
        let t = grid.time(k);
        match grid.integrator {
            Integrator::Euler => {
                f(t, k, &x, &mut k1);
                for (xi, fi) in x.iter_mut().zip(&k1) {
                    *xi += dt * fi;
                }
            }
            Integrator::Rk4 => {
                let half = 0.5 * dt;
                f(t, k, &x, &mut k1);
                for i in 0..n {
                    stage[i] = x[i] + half * k1[i];
                }
                f(t + half, k, &stage, &mut k2);
                for i in 0..n {
                    stage[i] = x[i] + half * k2[i];
                }
                f(t + half, k, &stage, &mut k3);
                for i in 0..n {
                    stage[i] = x[i] + dt * k3[i];
                }
                f(t + dt, k, &stage, &mut k4);
                for i in 0..n {
                    x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
        check(&x, k + 1)?;
        if grid.is_recorded(k + 1) {
            out.push(x.clone());
        }
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::distribution::{Normal, Uniform};
    use crate::system::{Input, StateInfo, Term};
    use std::cell::Cell;

    pub(crate) fn term(
        coefficient: f64,
        time_function: Option<usize>,
        inputs: &[(usize, u32)],
        states: &[(usize, u32)],
    ) -> Term {
        Term {
            coefficient,
            time_function,
            inputs: Monomial::from_powers(inputs.iter().copied()),
            states: Monomial::from_powers(states.iter().copied()),
        }
    }

    pub(crate) fn poly(terms: Vec<Term>) -> Expression {
        Expression {
            terms,
            nonpolynomial: Vec::new(),
        }
    }

    pub(crate) fn states(names: &[&str]) -> Vec<StateInfo> {
        names
            .iter()
            .map(|n| StateInfo {
                name: n.to_string(),
                unit: String::new(),
            })
            .collect()
    }

    /// Three states, three inputs: quadratic and cubic state monomials, input products, time
    /// functions (one using the step index), repeated terms, constants, one non-polynomial term.
    fn test_system(integrator: Integrator) -> System {
        let inputs = vec![
            Input {
                name: "a".into(),
                distribution: Normal::new(1.0, 0.1).unwrap().into(),
            },
            Input {
                name: "b".into(),
                distribution: Uniform::new(0.5, 1.5).unwrap().into(),
            },
            Input {
                name: "c".into(),
                distribution: Uniform::new(0.2, 0.4).unwrap().into(),
            },
        ];
        let time_functions = vec![
            TimeFunction::new("cos t", |t, _| t.cos()),
            TimeFunction::new("1 + 0.1 k mod 3", |_, k| 1.0 + 0.1 * (k % 3) as f64),
        ];
        let h = NonPolynomialTerm::new("0.1 sin(x0) exp(-b)", vec![1], vec![0], |_, _, u, x| {
            0.1 * x[0].sin() * (-u[1]).exp()
        });
        let rates = vec![
            poly(vec![
                term(-0.8, None, &[(0, 1)], &[(0, 1)]),
                term(0.1, None, &[], &[(0, 1), (1, 1)]),
                term(-0.05, None, &[], &[(0, 3)]),
                term(0.3, Some(0), &[(0, 1), (1, 1)], &[]),
                term(0.2, None, &[], &[]),
                term(0.05, None, &[], &[(0, 3)]), // repeated monomial
            ]),
            Expression {
                terms: vec![
                    term(-0.5, None, &[], &[(1, 1)]),
                    term(0.2, Some(1), &[(2, 2)], &[(0, 2)]),
                    term(-0.01, None, &[(1, 1)], &[(1, 2), (2, 1)]),
                    term(0.3, None, &[(2, 1)], &[]),
                    term(0.1, Some(0), &[(2, 1)], &[]),
                ],
                nonpolynomial: vec![h],
            },
            poly(vec![
                term(0.3, None, &[(0, 1)], &[(0, 1), (1, 1)]),
                term(-0.4, None, &[], &[(2, 1)]),
                term(0.2, Some(1), &[(1, 2)], &[(2, 1)]),
                term(-0.02, Some(0), &[(0, 1), (2, 1)], &[(0, 1), (1, 1), (2, 1)]),
            ]),
        ];
        let initial = vec![
            poly(vec![
                term(1.0, None, &[], &[]),
                term(0.1, None, &[(0, 1)], &[]),
            ]),
            Expression {
                terms: vec![term(0.5, None, &[], &[])],
                nonpolynomial: vec![NonPolynomialTerm::new(
                    "sqrt(b)",
                    vec![1],
                    vec![],
                    |_, _, u, _| u[1].sqrt(),
                )],
            },
            poly(vec![term(2.0, None, &[(2, 1)], &[])]),
        ];
        System {
            name: "test".into(),
            states: states(&["x0", "x1", "x2"]),
            inputs,
            time_functions,
            initial,
            rates,
            grid: TimeGrid::new(3.0, 0.01, integrator)
                .unwrap()
                .with_record_every(7)
                .unwrap(),
        }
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
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let system = test_system(integrator);
            let plan = BatchPlan::new(&system).unwrap();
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
            assert_eq!(steps, system.grid.recorded_steps());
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
                let reference = simulate_one(&system, &u).unwrap();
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

    fn decay(k: f64, dt: f64, integrator: Integrator) -> System {
        System {
            name: "decay".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "k".into(),
                distribution: Normal::new(k, 0.1).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
            grid: TimeGrid::new(2.0, dt, integrator).unwrap(),
        }
    }

    fn final_value(system: &System, inputs: &[f64]) -> f64 {
        let plan = BatchPlan::new(system).unwrap();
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
        let e1 = (final_value(&decay(k, 0.1, Integrator::Rk4), &[k]) - exact).abs();
        let e2 = (final_value(&decay(k, 0.05, Integrator::Rk4), &[k]) - exact).abs();
        let ratio = e1 / e2;
        assert!((15.0..17.0).contains(&ratio), "ratio {ratio}");
        // Euler: first order.
        let e1 = (final_value(&decay(k, 0.01, Integrator::Euler), &[k]) - exact).abs();
        let e2 = (final_value(&decay(k, 0.005, Integrator::Euler), &[k]) - exact).abs();
        assert!((1.9..2.1).contains(&(e1 / e2)));
    }

    fn blow_up() -> System {
        System {
            name: "blow-up".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "a".into(),
                distribution: Uniform::new(0.0, 1.0).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![poly(vec![term(1.0, None, &[(0, 1)], &[(0, 2)])])],
            grid: TimeGrid::new(2.0, 1e-3, Integrator::Euler).unwrap(),
        }
    }

    #[test]
    fn divergence_is_reported_with_state_and_lane() {
        let system = blow_up();
        let plan = BatchPlan::new(&system).unwrap();
        let mut sim = BatchSimulator::new(&plan, 4);
        // Lane 0 has a = 0 (y stays 1), lane 1 has a = 1: dy/dt = y^2 blows up near t = 1.
        let err = sim
            .run(&plan, &[0.0, 1.0], 2, &mut |_, _, _| {})
            .unwrap_err();
        match err {
            SimulateError::Diverged {
                step,
                time,
                ref state,
                lane,
            } => {
                assert_eq!(state, "y");
                assert_eq!(lane, 1);
                assert!(step > 900 && step < 2000, "step {step}");
                assert!((time - step as f64 * 1e-3).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        assert!(err.to_string().contains("state y"));
        let reference = simulate_one(&system, &[1.0]).unwrap_err();
        assert!(matches!(reference, SimulateError::Diverged { lane: 0, .. }));
    }

    #[test]
    fn the_finiteness_check_flags_exactly_inf_and_nan() {
        for v in [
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
        ] {
            let mut x = [v, 1.0, 2.0];
            assert_eq!(axpy_check(&mut x, 0.0, &[0.0; 3]), !v.is_finite(), "{v}");
        }
    }

    #[test]
    fn bad_calls_are_refused() {
        let system = blow_up();
        let plan = BatchPlan::new(&system).unwrap();
        let mut sim = BatchSimulator::new(&plan, 2);
        assert!(matches!(
            sim.run(&plan, &[0.0; 3], 3, &mut |_, _, _| {}),
            Err(SimulateError::LaneCount { .. })
        ));
        assert!(matches!(
            sim.run(&plan, &[0.0; 3], 2, &mut |_, _, _| {}),
            Err(SimulateError::InputCount { .. })
        ));
        let other = BatchPlan::new(&test_system(Integrator::Euler)).unwrap();
        assert_eq!(
            sim.run(&other, &[0.0; 3], 1, &mut |_, _, _| {}),
            Err(SimulateError::PlanMismatch)
        );
        let mut broken = blow_up();
        broken.rates.clear();
        assert!(matches!(
            BatchPlan::new(&broken),
            Err(SimulateError::System(_))
        ));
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
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let system = test_system(integrator);
            let plan = BatchPlan::new(&system).unwrap();
            let lanes = 5;
            let inputs = lane_inputs(lanes);
            let mut counted = Buffers::<Counted>::new(&plan, lanes);
            let mut plain = Buffers::<f64>::new(&plan, lanes);
            counted.load(&plan, &inputs, lanes);
            plain.load(&plan, &inputs, lanes);
            for k in 0..4 {
                counted.kappas(&plan, k);
                plain.kappas(&plan, k);
                OPS.with(|c| c.set(0));
                step(&plan, lanes, k, &mut counted, &inputs);
                let executed = OPS.with(Cell::get);
                assert_eq!(executed, lanes as u64 * plan.flops_per_sample_step());
                step(&plan, lanes, k, &mut plain, &inputs);
                for (c, v) in counted.x.iter().zip(&plain.x) {
                    assert_eq!(c.0.to_bits(), v.to_bits());
                }
            }
            assert!(plan.flops_per_rhs() > 20);
        }
    }

    /// A system shaped like the truck launch: 4 states, 4 inputs, 25 polynomial terms.
    pub(crate) fn truck_shaped(steps: usize) -> System {
        let dist = |m: f64| -> crate::distribution::Distribution {
            Normal::new(m, 0.05 * m).unwrap().into()
        };
        let inputs = (0..4)
            .map(|j| Input {
                name: format!("u{j}"),
                distribution: dist(1.0 + 0.1 * j as f64),
            })
            .collect();
        let rates = vec![
            poly(vec![
                term(0.5, None, &[(0, 1)], &[]),
                term(-0.1, None, &[(1, 1)], &[(0, 1)]),
                term(-0.02, None, &[(2, 1)], &[(0, 2)]),
                term(0.01, None, &[], &[(1, 1)]),
                term(-0.003, None, &[(0, 1), (3, 1)], &[(0, 1), (1, 1)]),
                term(0.2, Some(0), &[], &[]),
            ]),
            poly(vec![
                term(0.2, None, &[], &[(0, 1)]),
                term(-0.05, None, &[(3, 1)], &[(1, 1)]),
                term(-0.01, None, &[(1, 1)], &[(1, 2)]),
                term(0.003, None, &[(2, 1)], &[(0, 1), (2, 1)]),
                term(-0.001, None, &[], &[(1, 3)]),
                term(0.01, None, &[(0, 1), (1, 1)], &[]),
            ]),
            poly(vec![
                term(0.3, None, &[], &[(1, 1)]),
                term(-0.2, None, &[(0, 1)], &[(2, 1)]),
                term(0.01, None, &[(2, 1), (3, 1)], &[(0, 1)]),
                term(-0.002, None, &[], &[(2, 1), (3, 1)]),
                term(0.001, None, &[(1, 1)], &[(0, 2)]),
                term(-0.01, None, &[(3, 1)], &[(2, 2)]),
                term(0.05, None, &[], &[]),
            ]),
            poly(vec![
                term(0.1, None, &[], &[(2, 1)]),
                term(-0.1, None, &[(1, 1)], &[(3, 1)]),
                term(0.002, None, &[(0, 1)], &[(1, 1), (2, 1)]),
                term(-0.001, None, &[], &[(3, 2)]),
                term(0.02, None, &[(2, 1)], &[]),
                term(0.001, Some(0), &[(3, 1)], &[(0, 1)]),
            ]),
        ];
        System {
            name: "truck-shaped".into(),
            states: states(&["v", "w", "z", "q"]),
            inputs,
            time_functions: vec![TimeFunction::new("ramp", |t, _| (t * 0.1).min(1.0))],
            initial: (0..4)
                .map(|_| poly(vec![term(0.1, None, &[], &[])]))
                .collect(),
            rates,
            grid: TimeGrid::new(steps as f64 * 1e-3, 1e-3, Integrator::Euler).unwrap(),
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
        let system = truck_shaped(2400);
        let plan = BatchPlan::new(&system).unwrap();
        println!(
            "terms 25, state monomials {}, input monomials {}, passes {}, flops/sample-step {}",
            plan.state_monomials(),
            plan.input_monomials(),
            plan.passes(),
            plan.flops_per_sample_step()
        );
        for lanes in [32, 64, 128, 256, 512] {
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
