//! The compiled form of an ODE system with uncertain inputs: the one `Problem` that Galerkin,
//! collocation and Monte Carlo all consume.
//!
//! Each state `x_e` obeys `ẋ_e = f_e(t, x, u)` where the right-hand side is a sum of
//! *polynomial terms* plus, optionally, *non-polynomial terms*:
//!
//! ```text
//! f_e = Σ_terms c · g(t) · Π_j u_j^(a_j) · Π_i x_i^(b_i)  +  Σ h(t, u, x)
//! ```
//!
//! c is a constant, g an optional deterministic function of time (and step index), u the
//! uncertain inputs and x the states. Polynomial terms are what stochastic Galerkin projects
//! exactly; non-polynomial terms are projected pseudo-spectrally (approximately).
//!
//! Initial values are the same kind of sum, with no states and evaluated at t = 0.

pub mod grouping;

use crate::distribution::Distribution;
use crate::input_map::InputMap;
use std::fmt;
use std::sync::Arc;

/// A product `Π_v v^(e_v)` over variables (states or inputs) by index; sorted, no zero powers.
///
/// ```
/// use gpcsim::system::Monomial;
/// let m = Monomial::from_powers([(3, 1), (0, 1), (0, 1), (2, 0)]); // x₀² x₃
/// assert_eq!(m.powers(), &[(0, 2), (3, 1)]);
/// assert_eq!(m.degree(), 3);
/// assert_eq!(m.factors(), [0, 0, 3]);
/// assert_eq!(m.eval(&[2.0, 7.0, 7.0, 5.0]), 20.0);
/// assert_eq!(m.times(&Monomial::var(3)), Monomial::from_powers([(0, 2), (3, 2)]));
/// assert!(Monomial::one().is_one());
/// ```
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
    /// Whether this is the constant monomial 1 (no variables).
    pub fn is_one(&self) -> bool {
        self.0.is_empty()
    }
    /// The variables, each repeated by its power, e.g. `x₀² x₃ → [0, 0, 3]`.
    pub fn factors(&self) -> Vec<usize> {
        self.0
            .iter()
            .flat_map(|&(v, p)| std::iter::repeat_n(v, p as usize))
            .collect()
    }
    /// Value at `values`, indexed by variable.
    ///
    /// # Panics
    ///
    /// If a variable is out of range of `values`.
    #[inline]
    pub fn eval(&self, values: &[f64]) -> f64 {
        let mut r = 1.0;
        for &(v, p) in &self.0 {
            r *= values[v].powi(p as i32);
        }
        r
    }
}

/// A deterministic function of time, `g(t, k)` with t the time and k the index of the
/// current step (`t_k = k Δt`; within a Runge–Kutta step t moves and k stays).
///
/// ```
/// use gpcsim::system::TimeFunction;
/// let ramp = TimeFunction::new("on from step 10", |t, k| if k >= 10 { t } else { 0.0 });
/// assert_eq!(ramp.eval(0.5, 9), 0.0);
/// assert_eq!(ramp.eval(0.5, 10), 0.5);
/// ```
#[derive(Clone)]
pub struct TimeFunction {
    /// What it is, for reports (e.g. the expression it came from).
    pub description: String,
    function: Arc<dyn Fn(f64, usize) -> f64 + Send + Sync>,
}

impl TimeFunction {
    /// `function(t, k)`, described by `description` in reports and messages.
    pub fn new(
        description: impl Into<String>,
        function: impl Fn(f64, usize) -> f64 + Send + Sync + 'static,
    ) -> Self {
        Self {
            description: description.into(),
            function: Arc::new(function),
        }
    }
    /// `g(t, k)` at time `t` (in the grid's time unit) and step index `step`.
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

/// A polynomial term `c · g(t) · uᵃ · xᵇ`: a constant, an optional time function, a monomial
/// of the inputs and one of the states.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// The constant coefficient c (finite, see [`System::validate`]).
    pub coefficient: f64,
    /// Index into [`System::time_functions`]; `None` means g ≡ 1.
    pub time_function: Option<usize>,
    /// Monomial over the uncertain inputs.
    pub inputs: Monomial,
    /// Monomial over the states (empty in initial values).
    pub states: Monomial,
}

/// A non-polynomial part `h(t, k, u, x)` of a right-hand side, e.g. `exp(-k*y)`.
///
/// ```
/// use gpcsim::system::NonPolynomialTerm;
/// // exp(−u₁ x₀), depending on input 1 and state 0 only
/// let h = NonPolynomialTerm::new("exp(-b*x0)", vec![1], vec![0], |_, _, u, x| {
///     (-u[1] * x[0]).exp()
/// });
/// assert_eq!(h.eval(0.0, 0, &[9.0, 2.0], &[0.5]), (-1.0f64).exp());
/// ```
#[derive(Clone)]
pub struct NonPolynomialTerm {
    /// What it is, for reports and messages (e.g. the expression it came from).
    pub description: String,
    /// Inputs it depends on (indices), so projections can skip the others.
    pub inputs: Vec<usize>,
    /// States it depends on (indices).
    pub states: Vec<usize>,
    /// `h(t, k, u, x)` with all inputs and all states.
    function: Arc<NonPolynomialFn>,
}

/// The signature of a non-polynomial term, `h(t, k, u, x) →` value, with `u` all the inputs
/// and `x` all the states by index.
pub type NonPolynomialFn = dyn Fn(f64, usize, &[f64], &[f64]) -> f64 + Send + Sync;

impl NonPolynomialTerm {
    /// `function(t, k, u, x)`, described by `description`; `inputs` and `states` list the
    /// indices it depends on (it must read no others: projections skip them).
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
    /// `h(t, k, u, x)` at time `t`, step index `step`, with all `inputs` and all `states`.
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
///
/// ```
/// use gpcsim::system::NonPolynomialTerm;
/// use gpcsim::test_models::{poly, term};
/// // 2 u₀ x₀² + exp(−x₀)
/// let mut e = poly(vec![term(2.0, None, &[(0, 1)], &[(0, 2)])]);
/// assert!(e.is_polynomial());
/// e.nonpolynomial.push(NonPolynomialTerm::new("exp(-x0)", vec![], vec![0], |_, _, _, x| {
///     (-x[0]).exp()
/// }));
/// let v = e.eval(&[], 0.0, 0, &[3.0], &[1.0]);
/// assert!((v - (6.0 + (-1.0f64).exp())).abs() < 1e-15);
/// assert!(!e.is_polynomial());
/// ```
#[derive(Debug, Clone, Default)]
pub struct Expression {
    /// The polynomial terms.
    pub terms: Vec<Term>,
    /// The non-polynomial terms.
    pub nonpolynomial: Vec<NonPolynomialTerm>,
}

impl Expression {
    /// Whether it has no non-polynomial terms.
    pub fn is_polynomial(&self) -> bool {
        self.nonpolynomial.is_empty()
    }
    /// Value at `(t, k, u, x)`, the reference evaluation every method agrees with: the
    /// polynomial terms in order, then the non-polynomial ones.
    ///
    /// # Panics
    ///
    /// If a term refers to a time function, input or state out of range (never for the
    /// expressions of a validated [`Problem`] called with all inputs and states).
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
#[non_exhaustive]
pub enum TimeGridError {
    /// The time step is not a finite positive number.
    #[error("time step dt = {dt} must be finite and > 0")]
    NonPositiveStep {
        /// The step given.
        dt: f64,
    },
    /// The end time is not a finite positive number.
    #[error("t_end = {t_end} must be finite and > 0")]
    NonPositiveEnd {
        /// The end time given.
        t_end: f64,
    },
    /// `t_end / dt` is not a whole number of steps (to
    /// [`WHOLE_STEPS`](crate::tolerance::WHOLE_STEPS) relative), or is below 1.
    #[error("dt = {dt} does not give a whole number of steps to t_end = {t_end} ({ratio} steps)")]
    NotWholeSteps {
        /// The step given.
        dt: f64,
        /// The end time given.
        t_end: f64,
        /// `t_end / dt`.
        ratio: f64,
    },
    /// More steps than any run may take.
    #[error("t_end / dt = {steps:.3e} steps, above the limit of {max} steps: use a larger dt")]
    TooManySteps {
        /// The number of steps asked for.
        steps: f64,
        /// The limit, [`TimeGrid::MAX_STEPS`].
        max: usize,
    },
}

/// A fixed time grid `t_k = k Δt`, k = 0, 1, …, n (n steps).
///
/// ```
/// use gpcsim::system::TimeGrid;
/// let grid = TimeGrid::new(2.4, 1e-3).unwrap(); // 2.4/1e-3 = 2399.9999999999995: 2400 steps
/// assert_eq!(grid.steps(), 2400);
/// assert!((grid.time(1000) - 1.0).abs() < 1e-15);
/// assert!((grid.t_end() - 2.4).abs() < 1e-12);
/// assert!(TimeGrid::new(1.0, 0.3).is_err()); // 3.33… steps
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    dt: f64,
    steps: usize,
}

impl TimeGrid {
    /// The most steps a grid may have (10⁸: minutes of the cheapest kernel).
    pub const MAX_STEPS: usize = 100_000_000;

    /// A grid from `t_end` and `dt` (in the same time unit); `t_end/dt` must be a whole number
    /// (to [`WHOLE_STEPS`](crate::tolerance::WHOLE_STEPS) = 1e-9 relative).
    ///
    /// # Errors
    ///
    /// [`TimeGridError::NonPositiveStep`] unless `dt` is finite and positive;
    /// [`TimeGridError::NonPositiveEnd`] unless `t_end` is; [`TimeGridError::NotWholeSteps`]
    /// unless `t_end/dt` is a whole number of at least 1.
    pub fn new(t_end: f64, dt: f64) -> Result<Self, TimeGridError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TimeGridError::NonPositiveStep { dt });
        }
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(TimeGridError::NonPositiveEnd { t_end });
        }
        let ratio = t_end / dt;
        if ratio.is_nan() || ratio > Self::MAX_STEPS as f64 {
            return Err(TimeGridError::TooManySteps {
                steps: ratio,
                max: Self::MAX_STEPS,
            });
        }
        let steps = ratio.round();
        if (ratio - steps).abs() > crate::tolerance::WHOLE_STEPS * ratio.max(1.0) || steps < 1.0 {
            return Err(TimeGridError::NotWholeSteps { dt, t_end, ratio });
        }
        Ok(Self {
            dt,
            steps: steps as usize,
        })
    }
    /// The time step Δt.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Number of steps n.
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// The end time `t_n = n Δt`.
    pub fn t_end(&self) -> f64 {
        self.steps as f64 * self.dt
    }
    /// `t_k = k Δt`.
    #[inline]
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.dt
    }
}

/// A named quantity: a state of a [`System`].
#[derive(Debug, Clone, PartialEq)]
pub struct StateInfo {
    /// Name, as in model files, tables and messages.
    pub name: String,
    /// Unit for axis labels, e.g. `rad/s`; may be empty.
    pub unit: String,
}

/// A named uncertain input.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Name, as in model files, tables and messages.
    pub name: String,
    /// Its distribution; the inputs of a system are independent.
    pub distribution: Distribution,
}

/// Why a system was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SystemError {
    /// The system has no states.
    #[error("system has no states")]
    NoStates,
    /// [`System::initial`] or [`System::rates`] does not have one entry per state.
    #[error("{what} has {got} entries, expected {expected} (one per state)")]
    WrongLength {
        /// Which list: `initial` or `rates`.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The number of states.
        expected: usize,
    },
    /// A term refers to a state, input or time function that does not exist.
    #[error("a term of {place} refers to {kind} {index}, but there are only {count}")]
    IndexOutOfRange {
        /// Where the term is, e.g. `rate of omega_e` or `initial value of y`.
        place: String,
        /// What it refers to: `state`, `input` or `time function`.
        kind: &'static str,
        /// The index it refers to.
        index: usize,
        /// How many of that kind there are.
        count: usize,
    },
    /// A polynomial term's coefficient is NaN or infinite.
    #[error("a term of {place} has a non-finite coefficient {value}")]
    NonFiniteCoefficient {
        /// Where the term is, as in [`SystemError::IndexOutOfRange::place`].
        place: String,
        /// The coefficient.
        value: f64,
    },
    /// An input map built over other inputs (names or distributions) than the system's.
    #[error(
        "the input map was built over other inputs than the system's ({map} and {inputs} inputs)"
    )]
    InputMapMismatch {
        /// Inputs of the map.
        map: usize,
        /// Inputs of the system.
        inputs: usize,
    },
    /// An initial value has a term (polynomial or not) that depends on the states.
    #[error("the initial value of state {state} depends on the states")]
    InitialDependsOnStates {
        /// The state's name.
        state: String,
    },
}

/// An ODE system with independent uncertain inputs on a fixed time grid.
///
/// ```
/// use gpcsim::distribution::Uniform;
/// use gpcsim::system::{Input, Problem, System, TimeGrid};
/// use gpcsim::test_models::{poly, states, term};
/// // dy/dt = −k y, y(0) = 1, k ~ U(0.5, 1.5)
/// let system = System {
///     name: "decay".into(),
///     states: states(&["y"]),
///     inputs: vec![Input {
///         name: "k".into(),
///         distribution: Uniform::new(0.5, 1.5).unwrap().into(),
///     }],
///     time_functions: vec![],
///     initial: vec![poly(vec![term(1.0, None, &[], &[])])],
///     rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
///     grid: TimeGrid::new(1.0, 1e-3).unwrap(),
/// };
/// assert!(system.is_polynomial());
/// let mut y0 = [0.0];
/// system.initial_values(&[1.2], &mut y0);
/// assert_eq!(y0, [1.0]);
/// let problem = Problem::new(system).unwrap();
/// assert_eq!(problem.input_names(), ["k"]);
/// ```
#[derive(Debug, Clone)]
pub struct System {
    /// Name, for reports.
    pub name: String,
    /// The states, in order: state `i` is `x_i` of the terms.
    pub states: Vec<StateInfo>,
    /// The uncertain inputs, independent, in order: input `j` is `u_j` of the terms.
    pub inputs: Vec<Input>,
    /// The time functions that terms refer to by index ([`Term::time_function`]).
    pub time_functions: Vec<TimeFunction>,
    /// Initial value of each state: terms with no states, no time functions needed (t = 0).
    pub initial: Vec<Expression>,
    /// Right-hand side of each state.
    pub rates: Vec<Expression>,
    /// The time grid every method steps on.
    pub grid: TimeGrid,
}

impl System {
    /// Checks lengths, indices and coefficients, and that initial values do not depend on the
    /// states; [`Problem::new`] calls it, so every method runs on a checked system.
    ///
    /// # Errors
    ///
    /// [`SystemError::NoStates`]; [`SystemError::WrongLength`] unless there is one initial
    /// value and one rate per state; [`SystemError::NonFiniteCoefficient`];
    /// [`SystemError::IndexOutOfRange`] for a reference to a missing state, input or time
    /// function; [`SystemError::InitialDependsOnStates`].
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

    /// The states' names, in order.
    pub fn state_names(&self) -> Vec<&str> {
        self.states.iter().map(|s| s.name.as_str()).collect()
    }
    /// The inputs' names, in order.
    pub fn input_names(&self) -> Vec<&str> {
        self.inputs.iter().map(|s| s.name.as_str()).collect()
    }
    /// The inputs' distributions, in order.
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
    /// Initial states for given input values (`inputs[j]` is `u_j`), into `out`, one per state
    /// (at most `out.len()` of them).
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
pub struct Problem {
    system: System,
    input_map: InputMap,
}

impl Problem {
    /// Validates `system`; its inputs are independent, each on its own family's germ.
    ///
    /// # Errors
    ///
    /// Those of [`System::validate`].
    pub fn new(system: System) -> Result<Self, SystemError> {
        system.validate()?;
        let input_map = InputMap::independent(&system.inputs);
        Ok(Self { system, input_map })
    }
    /// Validates `system` with the inputs reached from the germ through `input_map`
    /// (dependent inputs, isoprobabilistic germs: see [`crate::input_map`]).
    ///
    /// # Errors
    ///
    /// Those of [`System::validate`]; [`SystemError::InputMapMismatch`] if the map was not
    /// built over the system's inputs (names and distributions, in order).
    pub fn with_input_map(system: System, input_map: InputMap) -> Result<Self, SystemError> {
        system.validate()?;
        if !input_map.is_over(&system.inputs) {
            return Err(SystemError::InputMapMismatch {
                map: input_map.len(),
                inputs: system.inputs.len(),
            });
        }
        Ok(Self { system, input_map })
    }
    /// The validated system.
    pub fn system(&self) -> &System {
        &self.system
    }
    /// How the inputs are reached from the independent germ.
    pub fn input_map(&self) -> &InputMap {
        &self.input_map
    }
    /// Gives the system back (the input map is dropped).
    pub fn into_system(self) -> System {
        self.system
    }
}

impl std::ops::Deref for Problem {
    type Target = System;
    fn deref(&self) -> &System {
        &self.system
    }
}

impl TryFrom<System> for Problem {
    type Error = SystemError;
    fn try_from(system: System) -> Result<Self, SystemError> {
        Self::new(system)
    }
}
