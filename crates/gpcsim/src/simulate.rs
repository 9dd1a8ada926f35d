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
//! $$ f_e(t, x, u) = \sum_{u} U_u \Big( \sum_{s} \kappa_{e,u,s}(t)\, S_s(x) \Big)
//!   + \sum h_e(t, u, x), \qquad \kappa_{e,u,s}(t) = \sum_{\text{terms}} c\, g(t, k), $$
//! where $S_s$ are the distinct state monomials of the whole system. So per evaluation:
//!
//! * each distinct state monomial of degree $\ge 2$ costs one multiply per lane (it is the product
//!   of a lower-degree monomial, itself shared, and one state); degree-1 monomials are the states;
//! * each $\kappa$ is a scalar, evaluated once per stage for all lanes;
//! * the input monomials $U_u$ are fixed over time and computed once per batch;
//! * terms without inputs are summed straight into the rate, skipping the $U$ multiply;
//! * non-polynomial terms $h$ are evaluated lane by lane through [`NonPolynomialTerm::eval`].
//!
//! ## Integrators
//! Forward Euler $x_{k+1} = x_k + \Delta t\, f(t_k, x_k)$, and classical RK4
//! $$ x_{k+1} = x_k + \tfrac{\Delta t}{6}\,(k_1 + 2k_2 + 2k_3 + k_4) $$
//! with $k_1 = f(t_k, x_k)$, $k_2 = f(t_k + \tfrac{\Delta t}{2}, x_k + \tfrac{\Delta t}{2}k_1)$,
//! $k_3 = f(t_k + \tfrac{\Delta t}{2}, x_k + \tfrac{\Delta t}{2}k_2)$,
//! $k_4 = f(t_k + \Delta t, x_k + \Delta t\, k_3)$; time functions see the index $k$ of the step
//! being taken at every stage. A batch stops with [`SimulateError::Diverged`] as soon as any
//! state of any lane is NaN or infinite.
//!
//! ## FLOP count
//! [`BatchPlan::flops_per_sample_step`] counts by construction the floating-point adds and
//! multiplies the kernel executes per lane in one time step (a unit test counts them by
//! executing the kernel with an instrumented number type). It excludes the per-stage scalar work
//! ($\kappa$, time functions: amortised over the lanes), the once-per-batch input monomials, the
//! insides of non-polynomial functions (each costs one add) and the divergence check.
//!
//! ## Reference
//! E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! Springer 1993, §II.1 (the classical Runge–Kutta method).

use crate::system::{
    Expression, Integrator, Monomial, NonPolynomialTerm, System, SystemError, TimeFunction,
    TimeGrid,
};
use std::collections::BTreeMap;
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

/// Where a state monomial's lane values come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Src {
    /// The constant monomial 1.
    One,
    /// A state (degree-1 monomial).
    State(usize),
    /// Entry of the monomial table (degree >= 2).
    Mono(usize),
}

/// A table monomial as (lower monomial) x (one state).
#[derive(Debug, Clone, Copy)]
struct MonoStep {
    parent: Src,
    var: usize,
}

/// $\kappa \cdot S$ inside a group.
#[derive(Debug, Clone, Copy)]
struct Entry {
    kappa: usize,
    src: Src,
}

/// Terms of one equation sharing an input monomial (`None`: no inputs).
#[derive(Debug, Clone)]
struct Group {
    input: Option<usize>,
    entries: Vec<Entry>,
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
    monomials: usize,
    input_monomials: usize,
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
    /// Distinct state monomials of degree >= 2, parents before children.
    monomials: Vec<MonoStep>,
    /// Distinct non-constant input monomials.
    input_monomials: Vec<Monomial>,
    /// Sum of the constant coefficients of each kappa.
    kappa_const: Vec<f64>,
    kappa_timed: Vec<TimedCoefficient>,
    used_time_functions: Vec<usize>,
    /// Groups of each equation; the no-input group first.
    equations: Vec<Vec<Group>>,
    /// `(equation, term)`.
    nonpolynomial: Vec<(usize, NonPolynomialTerm)>,
}

impl BatchPlan {
    /// Compiles `system` (validating it first).
    pub fn new(system: &System) -> Result<Self, SimulateError> {
        system.validate()?;
        let n = system.states.len();

        // Distinct state monomials of degree >= 2, closed under "drop one power of the last
        // variable", so that each is one multiply of a table entry (or a state) by a state.
        let mut table: std::collections::BTreeSet<Monomial> = Default::default();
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
        let src_of = |m: &Monomial| -> Src {
            match m.degree() {
                0 => Src::One,
                1 => Src::State(m.powers()[0].0),
                _ => Src::Mono(index[m]),
            }
        };
        let monomials: Vec<MonoStep> = ordered
            .iter()
            .map(|m| {
                let var = m.powers().last().map_or(0, |&(v, _)| v);
                MonoStep {
                    parent: src_of(&parent_of(m)),
                    var,
                }
            })
            .collect();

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
        let mut used = vec![false; system.time_functions.len()];
        let mut equations = Vec::with_capacity(n);
        let mut nonpolynomial = Vec::new();
        for (e, rate) in system.rates.iter().enumerate() {
            // None sorts before Some: the no-input group comes first.
            let mut groups: BTreeMap<Option<usize>, BTreeMap<Monomial, usize>> = BTreeMap::new();
            for term in &rate.terms {
                let u = (!term.inputs.is_one()).then(|| input_index[&term.inputs]);
                let entries = groups.entry(u).or_default();
                let kappa = *entries.entry(term.states.clone()).or_insert_with(|| {
                    kappa_const.push(0.0);
                    kappa_const.len() - 1
                });
                match term.time_function {
                    None => kappa_const[kappa] += term.coefficient,
                    Some(m) => {
                        used[m] = true;
                        kappa_timed.push(TimedCoefficient {
                            kappa,
                            coefficient: term.coefficient,
                            time_function: m,
                        });
                    }
                }
            }
            equations.push(
                groups
                    .into_iter()
                    .map(|(input, entries)| Group {
                        input,
                        entries: entries
                            .into_iter()
                            .map(|(m, kappa)| Entry {
                                kappa,
                                src: src_of(&m),
                            })
                            .collect(),
                    })
                    .collect(),
            );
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
            monomials,
            input_monomials,
            kappa_const,
            kappa_timed,
            used_time_functions: (0..used.len()).filter(|&m| used[m]).collect(),
            equations,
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
        steps / self.grid.record_every() + 1 + usize::from(steps % self.grid.record_every() != 0)
    }
    /// Distinct state monomials of degree $\ge 2$ computed per evaluation (intermediates included).
    pub fn state_monomials(&self) -> usize {
        self.monomials.len()
    }
    /// Distinct non-constant input monomials.
    pub fn input_monomials(&self) -> usize {
        self.input_monomials.len()
    }

    fn shape(&self) -> Shape {
        Shape {
            states: self.states(),
            inputs: self.inputs,
            monomials: self.monomials.len(),
            input_monomials: self.input_monomials.len(),
            kappas: self.kappa_const.len(),
            time_functions: self.time_functions.len(),
        }
    }

    /// Adds and multiplies per lane in one right-hand-side evaluation, by walking the plan the
    /// way the kernel does.
    pub fn flops_per_rhs(&self) -> u64 {
        let mut flops = self.monomials.len() as u64;
        for groups in &self.equations {
            let mut out_init = false;
            for g in groups {
                let mut init = g.input.is_none() && out_init;
                for en in &g.entries {
                    flops += match (en.src, init) {
                        (Src::One, false) => 0,
                        (Src::One, true) => 1,
                        (_, false) => 1,
                        (_, true) => 2,
                    };
                    init = true;
                }
                if g.input.is_some() {
                    flops += if out_init { 2 } else { 1 };
                }
                out_init = true;
            }
        }
        flops + self.nonpolynomial.len() as u64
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

/// `m` with one power of its last variable removed.
fn parent_of(m: &Monomial) -> Monomial {
    let mut p = m.powers().to_vec();
    if let Some(last) = p.last_mut() {
        last.1 -= 1;
    }
    Monomial::from_powers(p)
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

/// Per-evaluation scratch.
#[derive(Debug, Clone)]
struct Scratch<T> {
    mono: Vec<T>,
    tmp: Vec<T>,
    kappa: Vec<f64>,
    tf: Vec<f64>,
    np_inputs: Vec<f64>,
    np_states: Vec<f64>,
}

/// All buffers of a batch of up to `capacity` lanes.
#[derive(Debug, Clone)]
struct Buffers<T> {
    x: Vec<T>,
    stage: Vec<T>,
    acc: Vec<T>,
    rate: Vec<T>,
    u: Vec<T>,
    scratch: Scratch<T>,
}

impl<T: Real> Buffers<T> {
    fn new(plan: &BatchPlan, capacity: usize) -> Self {
        let z = T::from_f64(0.0);
        let n = plan.states() * capacity;
        let rk4 = plan.grid.integrator == Integrator::Rk4;
        Self {
            x: vec![z; n],
            stage: vec![z; if rk4 { n } else { 0 }],
            acc: vec![z; if rk4 { n } else { 0 }],
            rate: vec![z; n],
            u: vec![z; plan.input_monomials.len() * capacity],
            scratch: Scratch {
                mono: vec![z; plan.monomials.len() * capacity],
                tmp: vec![z; capacity],
                kappa: vec![0.0; plan.kappa_const.len()],
                tf: vec![0.0; plan.time_functions.len()],
                np_inputs: vec![0.0; plan.inputs],
                np_states: vec![0.0; plan.states()],
            },
        }
    }
}

#[inline(always)]
fn lane_slice<T>(v: &[T], i: usize, lanes: usize) -> &[T] {
    &v[i * lanes..(i + 1) * lanes]
}

#[inline(always)]
fn src_slice<'a, T>(src: Src, x: &'a [T], mono: &'a [T], lanes: usize) -> Option<&'a [T]> {
    match src {
        Src::One => None,
        Src::State(s) => Some(lane_slice(x, s, lanes)),
        Src::Mono(m) => Some(lane_slice(mono, m, lanes)),
    }
}

/// `out = a * b`
#[inline(always)]
fn mul_into<T: Real>(out: &mut [T], a: &[T], b: &[T]) {
    for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
        *o = a * b;
    }
}

/// `out += a * b`
#[inline(always)]
fn mul_add_into<T: Real>(out: &mut [T], a: &[T], b: &[T]) {
    for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
        *o = *o + a * b;
    }
}

/// `out = k * s`
#[inline(always)]
fn scale_into<T: Real>(out: &mut [T], k: T, s: &[T]) {
    for (o, &v) in out.iter_mut().zip(s) {
        *o = k * v;
    }
}

/// `out += k * s`
#[inline(always)]
fn axpy<T: Real>(out: &mut [T], k: T, s: &[T]) {
    for (o, &v) in out.iter_mut().zip(s) {
        *o = *o + k * v;
    }
}

/// `out += k`
#[inline(always)]
fn add_scalar<T: Real>(out: &mut [T], k: T) {
    for o in out.iter_mut() {
        *o = *o + k;
    }
}

/// `out = base + k * s`
#[inline(always)]
fn base_axpy<T: Real>(out: &mut [T], base: &[T], k: T, s: &[T]) {
    for ((o, &b), &v) in out.iter_mut().zip(base).zip(s) {
        *o = b + k * v;
    }
}

/// Accumulates a group's $\sum \kappa S$ into `target` (assigning first when `!*init`).
#[inline(always)]
fn accumulate<T: Real>(
    target: &mut [T],
    init: &mut bool,
    entries: &[Entry],
    kappa: &[f64],
    x: &[T],
    mono: &[T],
    lanes: usize,
) {
    for en in entries {
        let k = T::from_f64(kappa[en.kappa]);
        match (src_slice(en.src, x, mono, lanes), *init) {
            (None, false) => target.fill(k),
            (None, true) => add_scalar(target, k),
            (Some(s), false) => scale_into(target, k, s),
            (Some(s), true) => axpy(target, k, s),
        }
        *init = true;
    }
}

/// $f(t, x)$ of every lane into `out` (`states * lanes`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rhs<T: Real>(
    plan: &BatchPlan,
    lanes: usize,
    t: f64,
    k: usize,
    x: &[T],
    u: &[T],
    raw_inputs: &[f64],
    scratch: &mut Scratch<T>,
    out: &mut [T],
) {
    let Scratch {
        mono,
        tmp,
        kappa,
        tf,
        np_inputs,
        np_states,
    } = scratch;
    for &m in &plan.used_time_functions {
        tf[m] = plan.time_functions[m].eval(t, k);
    }
    kappa.copy_from_slice(&plan.kappa_const);
    for tc in &plan.kappa_timed {
        kappa[tc.kappa] += tc.coefficient * tf[tc.time_function];
    }
    for (m, step) in plan.monomials.iter().enumerate() {
        let (done, rest) = mono.split_at_mut(m * lanes);
        let dst = &mut rest[..lanes];
        let b = lane_slice(x, step.var, lanes);
        match step.parent {
            Src::State(v) => mul_into(dst, lane_slice(x, v, lanes), b),
            Src::Mono(p) => mul_into(dst, lane_slice(done, p, lanes), b),
            // Never built: a table monomial has degree >= 2, so its parent degree >= 1.
            Src::One => dst.copy_from_slice(b),
        }
    }
    let mono = &mono[..];
    let tmp = &mut tmp[..lanes];
    for (e, groups) in plan.equations.iter().enumerate() {
        let out_e = &mut out[e * lanes..(e + 1) * lanes];
        let mut out_init = false;
        for g in groups {
            match g.input {
                None => accumulate(out_e, &mut out_init, &g.entries, kappa, x, mono, lanes),
                Some(ui) => {
                    let mut tmp_init = false;
                    accumulate(tmp, &mut tmp_init, &g.entries, kappa, x, mono, lanes);
                    let uu = lane_slice(u, ui, lanes);
                    if out_init {
                        mul_add_into(out_e, uu, tmp);
                    } else {
                        mul_into(out_e, uu, tmp);
                        out_init = true;
                    }
                }
            }
        }
        if !out_init {
            out_e.fill(T::from_f64(0.0));
        }
    }
    if !plan.nonpolynomial.is_empty() {
        let n = plan.states();
        for l in 0..lanes {
            for (j, v) in np_inputs.iter_mut().enumerate() {
                *v = raw_inputs[j * lanes + l];
            }
            for (s, v) in np_states.iter_mut().enumerate().take(n) {
                *v = x[s * lanes + l].to_f64();
            }
            for (e, h) in &plan.nonpolynomial {
                let o = &mut out[e * lanes + l];
                *o = *o + T::from_f64(h.eval(t, k, np_inputs, np_states));
            }
        }
    }
}

/// One time step from $t_k$ of every lane, in place in `b.x`.
#[inline(always)]
fn step<T: Real>(plan: &BatchPlan, lanes: usize, k: usize, b: &mut Buffers<T>, raw: &[f64]) {
    let len = plan.states() * lanes;
    let dt = plan.grid.dt();
    let t = plan.grid.time(k);
    let Buffers {
        x,
        stage,
        acc,
        rate,
        u,
        scratch,
    } = b;
    let x = &mut x[..len];
    let rate = &mut rate[..len];
    let u = &u[..plan.input_monomials.len() * lanes];
    match plan.grid.integrator {
        Integrator::Euler => {
            rhs(plan, lanes, t, k, x, u, raw, scratch, rate);
            axpy(x, T::from_f64(dt), rate);
        }
        Integrator::Rk4 => {
            let stage = &mut stage[..len];
            let acc = &mut acc[..len];
            let half = 0.5 * dt;
            let (h, h2, h6) = (T::from_f64(dt), T::from_f64(half), T::from_f64(dt / 6.0));
            let two = T::from_f64(2.0);
            rhs(plan, lanes, t, k, x, u, raw, scratch, acc);
            base_axpy(stage, x, h2, acc);
            rhs(plan, lanes, t + half, k, stage, u, raw, scratch, rate);
            axpy(acc, two, rate);
            base_axpy(stage, x, h2, rate);
            rhs(plan, lanes, t + half, k, stage, u, raw, scratch, rate);
            axpy(acc, two, rate);
            base_axpy(stage, x, h, rate);
            rhs(plan, lanes, t + dt, k, stage, u, raw, scratch, rate);
            for (a, &r) in acc.iter_mut().zip(rate.iter()) {
                *a = *a + r;
            }
            axpy(x, h6, acc);
        }
    }
}

/// Index of the first non-finite value, if any (a vectorisable scan first).
#[inline]
fn first_non_finite(x: &[f64]) -> Option<usize> {
    let mut bad = false;
    for &v in x {
        bad |= !v.is_finite();
    }
    if bad {
        x.iter().position(|v| !v.is_finite())
    } else {
        None
    }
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
    /// `states[s*lanes + l]`.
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
        let n = plan.states();
        let len = n * lanes;
        let b = &mut self.buffers;
        {
            let lane_inputs = &mut b.scratch.np_inputs;
            for l in 0..lanes {
                for (j, v) in lane_inputs.iter_mut().enumerate() {
                    *v = inputs[j * lanes + l];
                }
                for (s, e) in plan.initial.iter().enumerate() {
                    b.x[s * lanes + l] = e.eval(&plan.time_functions, 0.0, 0, lane_inputs, &[]);
                }
                for (i, m) in plan.input_monomials.iter().enumerate() {
                    b.u[i * lanes + l] = m.eval(lane_inputs);
                }
            }
        }
        let diverged = |x: &[f64], k: usize| -> Result<(), SimulateError> {
            match first_non_finite(&x[..len]) {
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
        let steps = plan.grid.steps();
        for k in 0..steps {
            step(plan, lanes, k, b, inputs);
            diverged(&b.x, k + 1)?;
            if plan.grid.is_recorded(k + 1) {
                observer(k + 1, plan.grid.time(k + 1), &b.x[..len]);
            }
        }
        Ok(())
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
            poly(vec![term(1.0, None, &[], &[]), term(0.1, None, &[(0, 1)], &[])]),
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
            assert!(plan.state_monomials() >= 4, "x0^2, x0^3, x1^2, x1^2 x2, ...");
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
        let err = sim.run(&plan, &[0.0, 1.0], 2, &mut |_, _, _| {}).unwrap_err();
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

    /// A number that counts every add and multiply done on it.
    #[derive(Debug, Clone, Copy)]
    struct Counted(f64);

    impl Add for Counted {
        type Output = Counted;
        fn add(self, o: Counted) -> Counted {
            OPS.with(|c| c.set(c.get() + 1));
            Counted(self.0 + o.0)
        }
    }
    impl Mul for Counted {
        type Output = Counted;
        fn mul(self, o: Counted) -> Counted {
            OPS.with(|c| c.set(c.get() + 1));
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
            // Run the f64 kernel and the counting kernel for a few steps from the same state.
            let mut sim = BatchSimulator::new(&plan, lanes);
            let mut b = Buffers::<Counted>::new(&plan, lanes);
            sim.run(&plan, &inputs, lanes, &mut |_, _, _| {}).unwrap();
            let start: Vec<f64> = sim.buffers.x[..3 * lanes].to_vec();
            for (c, &v) in b.x.iter_mut().zip(&start) {
                *c = Counted(v);
            }
            for (c, &v) in b.u.iter_mut().zip(&sim.buffers.u) {
                *c = Counted(v);
            }
            let mut f = Buffers::<f64>::new(&plan, lanes);
            f.x.copy_from_slice(&start);
            f.u.copy_from_slice(&sim.buffers.u);
            for k in 10..13 {
                OPS.with(|c| c.set(0));
                step(&plan, lanes, k, &mut b, &inputs);
                let executed = OPS.with(Cell::get);
                assert_eq!(executed, lanes as u64 * plan.flops_per_sample_step());
                step(&plan, lanes, k, &mut f, &inputs);
                for (c, v) in b.x.iter().zip(&f.x) {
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

    /// Release timing of the kernel: `cargo test --release -p gpcsim --lib kernel_speed -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn kernel_speed() {
        let system = truck_shaped(2400);
        let plan = BatchPlan::new(&system).unwrap();
        println!(
            "terms 25, state monomials {}, input monomials {}, flops/sample-step {}",
            plan.state_monomials(),
            plan.input_monomials(),
            plan.flops_per_sample_step()
        );
        for lanes in [32, 64, 128, 256, 512] {
            let mut sim = BatchSimulator::new(&plan, lanes);
            let inputs: Vec<f64> = (0..4 * lanes).map(|i| 1.0 + 1e-3 * i as f64).collect();
            let reps = (20_000 / lanes).max(1);
            let start = std::time::Instant::now();
            let mut sink = 0.0;
            for _ in 0..reps {
                sim.run(&plan, &inputs, lanes, &mut |_, _, x| sink += x[0])
                    .unwrap();
            }
            let ns = start.elapsed().as_secs_f64() * 1e9 / (reps * lanes * 2400) as f64;
            println!("lanes {lanes}: {ns:.2} ns per sample-step ({sink:.3})");
        }
    }
}
