//! The compiled form of an ODE system with uncertain inputs: the one `Problem` that Galerkin,
//! collocation and Monte Carlo all consume.
//!
//! Each state $x_e$ obeys $\dot x_e = f_e(t, x, u)$ where the right-hand side is a sum of
//! *polynomial terms* plus, optionally, *non-polynomial terms*:
//! $$ f_e = \sum_{\text{terms}} c\; g(t)\; \prod_j u_j^{a_j} \prod_i x_i^{b_i} \;+\; \sum h(t, u, x). $$
//! $c$ is a constant, $g$ an optional deterministic function of time (and step index), $u$ the
//! uncertain inputs and $x$ the states. Polynomial terms are what stochastic Galerkin projects
//! exactly; non-polynomial terms are projected pseudo-spectrally (approximately).
//!
//! Initial values are the same kind of sum, with no states and evaluated at $t = 0$.

pub mod grouping;

use crate::distribution::Distribution;
use std::fmt;
use std::sync::Arc;

/// A product $\prod_v v^{e_v}$ over variables (states or inputs) by index; sorted, no zero powers.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Monomial(Vec<(usize, u32)>);

impl Monomial {
    /// The constant monomial 1.
    pub fn one() -> Self {
        Monomial(Vec::new())
    }
    /// A single variable.
    pub fn var(index: usize) -> Self {
        Monomial(vec![(index, 1)])
    }
    /// From `(variable, power)` pairs in any order; repeated variables add their powers.
    pub fn from_powers(powers: impl IntoIterator<Item = (usize, u32)>) -> Self {
        let mut v: Vec<(usize, u32)> = powers.into_iter().filter(|&(_, p)| p > 0).collect();
        v.sort_unstable();
        let mut out: Vec<(usize, u32)> = Vec::with_capacity(v.len());
        for (var, p) in v {
            match out.last_mut() {
                Some(last) if last.0 == var => last.1 += p,
                _ => out.push((var, p)),
            }
        }
        Monomial(out)
    }
    /// The product of two monomials.
    pub fn times(&self, other: &Monomial) -> Monomial {
        Monomial::from_powers(self.0.iter().chain(other.0.iter()).copied())
    }
    /// `(variable, power)` pairs, sorted by variable.
    pub fn powers(&self) -> &[(usize, u32)] {
        &self.0
    }
    /// Total degree.
    pub fn degree(&self) -> u32 {
        self.0.iter().map(|&(_, p)| p).sum()
    }
    pub fn is_one(&self) -> bool {
        self.0.is_empty()
    }
    /// The variables, each repeated by its power, e.g. $x_0^2 x_3 \to [0, 0, 3]$.
    pub fn factors(&self) -> Vec<usize> {
        self.0
            .iter()
            .flat_map(|&(v, p)| std::iter::repeat_n(v, p as usize))
            .collect()
    }
    /// Value at `values`.
    #[inline]
    pub fn eval(&self, values: &[f64]) -> f64 {
        let mut r = 1.0;
        for &(v, p) in &self.0 {
            r *= values[v].powi(p as i32);
        }
        r
    }
}

/// A deterministic function of time, $g(t, k)$ with $t$ the time and $k$ the index of the
/// current step ($t_k = k\,\Delta t$; within a Runge–Kutta step $t$ moves and $k$ stays).
#[derive(Clone)]
pub struct TimeFunction {
    /// What it is, for reports (e.g. the expression it came from).
    pub description: String,
    function: Arc<dyn Fn(f64, usize) -> f64 + Send + Sync>,
}

impl TimeFunction {
    pub fn new(
        description: impl Into<String>,
        function: impl Fn(f64, usize) -> f64 + Send + Sync + 'static,
    ) -> Self {
        Self {
            description: description.into(),
            function: Arc::new(function),
        }
    }
    #[inline]
    pub fn eval(&self, t: f64, step: usize) -> f64 {
        (self.function)(t, step)
    }
}

impl fmt::Debug for TimeFunction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "TimeFunction({})", self.description)
    }
}

/// $c\; g(t)\; u^{a}\; x^{b}$.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    pub coefficient: f64,
    /// Index into [`System::time_functions`]; `None` means $g \equiv 1$.
    pub time_function: Option<usize>,
    /// Monomial over the uncertain inputs.
    pub inputs: Monomial,
    /// Monomial over the states (empty in initial values).
    pub states: Monomial,
}

/// A non-polynomial part $h(t, k, u, x)$ of a right-hand side, e.g. `exp(-k*y)`.
#[derive(Clone)]
pub struct NonPolynomialTerm {
    pub description: String,
    /// Inputs it depends on (indices), so projections can skip the others.
    pub inputs: Vec<usize>,
    /// States it depends on (indices).
    pub states: Vec<usize>,
    /// $h(t, k, u, x)$ with all inputs and all states.
    function: Arc<NonPolynomialFn>,
}

/// $h(t, k, u, x) \to$ value.
pub type NonPolynomialFn = dyn Fn(f64, usize, &[f64], &[f64]) -> f64 + Send + Sync;

impl NonPolynomialTerm {
    pub fn new(
        description: impl Into<String>,
        inputs: Vec<usize>,
        states: Vec<usize>,
        function: impl Fn(f64, usize, &[f64], &[f64]) -> f64 + Send + Sync + 'static,
    ) -> Self {
        Self {
            description: description.into(),
            inputs,
            states,
            function: Arc::new(function),
        }
    }
    #[inline]
    pub fn eval(&self, t: f64, step: usize, inputs: &[f64], states: &[f64]) -> f64 {
        (self.function)(t, step, inputs, states)
    }
}

impl fmt::Debug for NonPolynomialTerm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "NonPolynomialTerm({})", self.description)
    }
}

/// A right-hand side (or an initial value): polynomial terms plus non-polynomial terms.
#[derive(Debug, Clone, Default)]
pub struct Expression {
    pub terms: Vec<Term>,
    pub nonpolynomial: Vec<NonPolynomialTerm>,
}

impl Expression {
    pub fn is_polynomial(&self) -> bool {
        self.nonpolynomial.is_empty()
    }
    /// Value at `(t, k, u, x)`, the reference evaluation every method agrees with.
    pub fn eval(
        &self,
        time_functions: &[TimeFunction],
        t: f64,
        step: usize,
        inputs: &[f64],
        states: &[f64],
    ) -> f64 {
        let mut acc = 0.0;
        for term in &self.terms {
            let g = term
                .time_function
                .map_or(1.0, |m| time_functions[m].eval(t, step));
            acc += term.coefficient * g * term.inputs.eval(inputs) * term.states.eval(states);
        }
        for h in &self.nonpolynomial {
            acc += h.eval(t, step, inputs, states);
        }
        acc
    }
}

/// Why a time grid was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimeGridError {
    #[error("time step dt = {dt} must be finite and > 0")]
    NonPositiveStep { dt: f64 },
    #[error("t_end = {t_end} must be finite and > 0")]
    NonPositiveEnd { t_end: f64 },
    #[error("dt = {dt} does not give a whole number of steps to t_end = {t_end} ({ratio} steps)")]
    NotWholeSteps { dt: f64, t_end: f64, ratio: f64 },
}

/// A fixed time grid $t_k = k\,\Delta t$, $k = 0..n$.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    dt: f64,
    steps: usize,
}

impl TimeGrid {
    /// A grid from `t_end` and `dt`; `t_end/dt` must be a whole number (to 1e-9 relative).
    pub fn new(t_end: f64, dt: f64) -> Result<Self, TimeGridError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TimeGridError::NonPositiveStep { dt });
        }
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(TimeGridError::NonPositiveEnd { t_end });
        }
        let ratio = t_end / dt;
        let steps = ratio.round();
        if (ratio - steps).abs() > crate::tolerance::WHOLE_STEPS * ratio.max(1.0) || steps < 1.0 {
            return Err(TimeGridError::NotWholeSteps { dt, t_end, ratio });
        }
        Ok(Self {
            dt,
            steps: steps as usize,
        })
    }
    pub fn dt(&self) -> f64 {
        self.dt
    }
    pub fn steps(&self) -> usize {
        self.steps
    }
    pub fn t_end(&self) -> f64 {
        self.steps as f64 * self.dt
    }
    /// $t_k = k\,\Delta t$.
    #[inline]
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.dt
    }
}

/// A named quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct StateInfo {
    pub name: String,
    /// Unit for axis labels, e.g. `rad/s`; may be empty.
    pub unit: String,
}

/// A named uncertain input.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    pub name: String,
    pub distribution: Distribution,
}

/// Why a system was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SystemError {
    #[error("system has no states")]
    NoStates,
    #[error("{what} has {got} entries, expected {expected} (one per state)")]
    WrongLength {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("a term of {place} refers to {kind} {index}, but there are only {count}")]
    IndexOutOfRange {
        place: String,
        kind: &'static str,
        index: usize,
        count: usize,
    },
    #[error("a term of {place} has a non-finite coefficient {value}")]
    NonFiniteCoefficient { place: String, value: f64 },
    #[error("the initial value of state {state} depends on the states")]
    InitialDependsOnStates { state: String },
}

/// An ODE system with independent uncertain inputs on a fixed time grid.
#[derive(Debug, Clone)]
pub struct System {
    pub name: String,
    pub states: Vec<StateInfo>,
    pub inputs: Vec<Input>,
    pub time_functions: Vec<TimeFunction>,
    /// Initial value of each state: terms with no states, no time functions needed (t = 0).
    pub initial: Vec<Expression>,
    /// Right-hand side of each state.
    pub rates: Vec<Expression>,
    pub grid: TimeGrid,
}

impl System {
    /// Checks indices and lengths; every method calls this before running.
    pub fn validate(&self) -> Result<(), SystemError> {
        let n = self.states.len();
        if n == 0 {
            return Err(SystemError::NoStates);
        }
        if self.initial.len() != n {
            return Err(SystemError::WrongLength {
                what: "initial",
                got: self.initial.len(),
                expected: n,
            });
        }
        if self.rates.len() != n {
            return Err(SystemError::WrongLength {
                what: "rates",
                got: self.rates.len(),
                expected: n,
            });
        }
        let check = |place: String, e: &Expression| -> Result<(), SystemError> {
            for term in &e.terms {
                if !term.coefficient.is_finite() {
                    return Err(SystemError::NonFiniteCoefficient {
                        place,
                        value: term.coefficient,
                    });
                }
                if let Some(m) = term.time_function
                    && m >= self.time_functions.len()
                {
                    return Err(SystemError::IndexOutOfRange {
                        place,
                        kind: "time function",
                        index: m,
                        count: self.time_functions.len(),
                    });
                }
                for &(v, _) in term.inputs.powers() {
                    if v >= self.inputs.len() {
                        return Err(SystemError::IndexOutOfRange {
                            place,
                            kind: "input",
                            index: v,
                            count: self.inputs.len(),
                        });
                    }
                }
                for &(v, _) in term.states.powers() {
                    if v >= n {
                        return Err(SystemError::IndexOutOfRange {
                            place,
                            kind: "state",
                            index: v,
                            count: n,
                        });
                    }
                }
            }
            for h in &e.nonpolynomial {
                if let Some(&v) = h.inputs.iter().find(|&&v| v >= self.inputs.len()) {
                    return Err(SystemError::IndexOutOfRange {
                        place,
                        kind: "input",
                        index: v,
                        count: self.inputs.len(),
                    });
                }
                if let Some(&v) = h.states.iter().find(|&&v| v >= n) {
                    return Err(SystemError::IndexOutOfRange {
                        place,
                        kind: "state",
                        index: v,
                        count: n,
                    });
                }
            }
            Ok(())
        };
        for (i, e) in self.initial.iter().enumerate() {
            check(format!("initial value of {}", self.states[i].name), e)?;
            if e.terms.iter().any(|t| !t.states.is_one())
                || e.nonpolynomial.iter().any(|h| !h.states.is_empty())
            {
                return Err(SystemError::InitialDependsOnStates {
                    state: self.states[i].name.clone(),
                });
            }
        }
        for (i, e) in self.rates.iter().enumerate() {
            check(format!("rate of {}", self.states[i].name), e)?;
        }
        Ok(())
    }

    pub fn state_names(&self) -> Vec<&str> {
        self.states.iter().map(|s| s.name.as_str()).collect()
    }
    pub fn input_names(&self) -> Vec<&str> {
        self.inputs.iter().map(|s| s.name.as_str()).collect()
    }
    pub fn distributions(&self) -> Vec<Distribution> {
        self.inputs.iter().map(|i| i.distribution).collect()
    }
    /// Whether every initial value and rate is polynomial (Galerkin is then exact).
    pub fn is_polynomial(&self) -> bool {
        self.initial
            .iter()
            .chain(&self.rates)
            .all(Expression::is_polynomial)
    }
    /// Initial states for given input values.
    pub fn initial_values(&self, inputs: &[f64], out: &mut [f64]) {
        for (o, e) in out.iter_mut().zip(&self.initial) {
            *o = e.eval(&self.time_functions, 0.0, 0, inputs, &[]);
        }
    }
}

/// A [`System`] that has passed [`System::validate`]: every method takes one, so none of them
/// validates again.
///
/// ```
/// use gpcsim::system::{Problem, System, TimeGrid};
/// let empty = System {
///     name: "empty".into(),
///     states: vec![],
///     inputs: vec![],
///     time_functions: vec![],
///     initial: vec![],
///     rates: vec![],
///     grid: TimeGrid::new(1.0, 0.5).unwrap(),
/// };
/// assert!(Problem::new(empty).is_err()); // no states
/// ```
#[derive(Debug, Clone)]
pub struct Problem(System);

impl Problem {
    /// Validates `system`.
    pub fn new(system: System) -> Result<Self, SystemError> {
        system.validate()?;
        Ok(Self(system))
    }
    /// The validated system.
    pub fn system(&self) -> &System {
        &self.0
    }
    /// Gives the system back.
    pub fn into_system(self) -> System {
        self.0
    }
}

impl std::ops::Deref for Problem {
    type Target = System;
    fn deref(&self) -> &System {
        &self.0
    }
}

impl TryFrom<System> for Problem {
    type Error = SystemError;
    fn try_from(system: System) -> Result<Self, SystemError> {
        Self::new(system)
    }
}
