//! Fixed-step explicit Runge–Kutta integration: one stepper, written once, used by stochastic
//! Galerkin (on coefficient vectors), by the batch simulator (on lanes of samples or nodes) and
//! by the scalar reference solver.
//!
//! A method is its Butcher tableau `(A, b, c)`. One step from `t_k` with step `h` is
//!
//! ```text
//! kᵢ      = f(t_k + cᵢ h, x_k + h Σ_{j<i} a_ij k_j)        i = 1..s
//! x_{k+1} = x_k + (h / D) Σᵢ nᵢ kᵢ                         bᵢ = nᵢ / D
//! ```
//!
//! The weights are stored as integer numerators over a common denominator so that classical
//! RK4 evaluates `x + (h/6)(k₁ + 2k₂ + 2k₃ + k₄)` exactly as it is usually written; products by
//! a numerator of 1 are skipped (they are exact). Time functions of the right-hand side see the
//! index `k` of the step being taken at every stage (`StageFn` gets the stage index, its time
//! and `k`), so a switch at a grid step acts on the whole step.
//!
//! Adding a method is adding a tableau: see [`Integrator::tableau`].
//!
//! ## Reference
//! E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! Springer 1993, §II.1.

use std::ops::{Add, Mul};

/// A fixed-step explicit method, chosen by name in model files (`method = "rk4"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum Integrator {
    /// Forward Euler (order 1), as in the paper.
    #[default]
    Euler,
    /// Heun's method, the explicit trapezoidal rule (order 2).
    Heun,
    /// Classical fourth-order Runge–Kutta.
    Rk4,
}

impl Integrator {
    /// Every method, in the order of their names in messages.
    pub const ALL: [Integrator; 3] = [Integrator::Euler, Integrator::Heun, Integrator::Rk4];

    /// The name used in model files and on the command line.
    pub fn name(&self) -> &'static str {
        self.tableau().name
    }
    /// The method by its name (`euler`, `heun`, `rk4`).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|i| i.name() == name)
    }
    /// Right-hand-side evaluations per step.
    pub fn stages(&self) -> usize {
        self.tableau().stages()
    }
    /// The method's Butcher tableau.
    pub fn tableau(&self) -> &'static ButcherTableau {
        match self {
            Integrator::Euler => &EULER,
            Integrator::Heun => &HEUN,
            Integrator::Rk4 => &RK4,
        }
    }
}

impl std::fmt::Display for Integrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The coefficients of an explicit Runge–Kutta method.
#[derive(Debug, Clone, PartialEq)]
pub struct ButcherTableau {
    /// Name, as in [`Integrator::name`].
    pub name: &'static str,
    /// Order of accuracy.
    pub order: u32,
    /// Row `i` of the strictly lower triangular `A`: its nonzero entries `(j, a_ij)`, `j < i`.
    pub a: &'static [&'static [(usize, f64)]],
    /// Numerators `nᵢ` of the weights `bᵢ = nᵢ / D`.
    pub b_numerators: &'static [f64],
    /// The common denominator `D` of the weights.
    pub b_denominator: f64,
    /// The nodes `cᵢ` (stage times `t + cᵢ h`).
    pub c: &'static [f64],
}

/// Forward Euler.
pub const EULER: ButcherTableau = ButcherTableau {
    name: "euler",
    order: 1,
    a: &[&[]],
    b_numerators: &[1.0],
    b_denominator: 1.0,
    c: &[0.0],
};

/// Heun's method (explicit trapezoid).
pub const HEUN: ButcherTableau = ButcherTableau {
    name: "heun",
    order: 2,
    a: &[&[], &[(0, 1.0)]],
    b_numerators: &[1.0, 1.0],
    b_denominator: 2.0,
    c: &[0.0, 1.0],
};

/// Classical RK4.
pub const RK4: ButcherTableau = ButcherTableau {
    name: "rk4",
    order: 4,
    a: &[&[], &[(0, 0.5)], &[(1, 0.5)], &[(2, 1.0)]],
    b_numerators: &[1.0, 2.0, 2.0, 1.0],
    b_denominator: 6.0,
    c: &[0.0, 0.5, 0.5, 1.0],
};

impl ButcherTableau {
    /// Number of stages `s`.
    pub fn stages(&self) -> usize {
        self.c.len()
    }

    /// Floating-point adds and multiplies of one step, per entry of the state vector, besides
    /// the `s` right-hand-side evaluations: the stage states and the weighted sum, as the
    /// stepper executes them (products by a numerator of 1 skipped).
    ///
    /// ```
    /// use gpcsim::integrate::{EULER, RK4};
    /// assert_eq!(EULER.update_flops_per_entry(), 2); // x + h·k₁
    /// assert_eq!(RK4.update_flops_per_entry(), 13);
    /// ```
    pub fn update_flops_per_entry(&self) -> u64 {
        let stages: u64 = self.a.iter().map(|row| 2 * row.len() as u64).sum();
        if self.stages() == 1 && self.b_numerators[0] == 1.0 {
            // x += (h/D) k₁ directly.
            return stages + 2;
        }
        let mut sum = u64::from(self.b_numerators[0] != 1.0);
        for &n in &self.b_numerators[1..] {
            sum += match n {
                0.0 => 0,
                1.0 => 1,
                _ => 2,
            };
        }
        stages + sum + 2
    }

    /// Floating-point operations of one step on a state of `len` entries whose right-hand side
    /// costs `rhs_flops`.
    pub fn flops_per_step(&self, rhs_flops: u64, len: u64) -> u64 {
        self.stages() as u64 * rhs_flops + self.update_flops_per_entry() * len
    }
}

/// Why solver settings were refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SettingsError {
    /// `record_every` was 0.
    #[error("record_every must be at least 1, got {record_every}")]
    ZeroRecordEvery {
        /// The value given.
        record_every: usize,
    },
}

/// How a problem is integrated, kept apart from the problem itself: the method, and which steps
/// are kept in the outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct SolverSettings {
    /// The time-stepping method.
    pub integrator: Integrator,
    record_every: usize,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self::new(Integrator::Euler)
    }
}

impl SolverSettings {
    /// `integrator`, recording every step.
    pub fn new(integrator: Integrator) -> Self {
        Self {
            integrator,
            record_every: 1,
        }
    }
    /// Keep every `record_every`-th step (and always the first and the last) in the outputs.
    ///
    /// # Errors
    ///
    /// [`SettingsError::ZeroRecordEvery`] if `record_every` is 0.
    ///
    /// ```
    /// use gpcsim::integrate::{Integrator, SolverSettings};
    /// let settings = SolverSettings::new(Integrator::Rk4).with_record_every(4).unwrap();
    /// assert_eq!(settings.recorded_steps(10), [0, 4, 8, 10]);
    /// assert_eq!(settings.recorded_len(10), 4);
    /// assert!(SolverSettings::default().with_record_every(0).is_err());
    /// ```
    pub fn with_record_every(mut self, record_every: usize) -> Result<Self, SettingsError> {
        if record_every == 0 {
            return Err(SettingsError::ZeroRecordEvery { record_every });
        }
        self.record_every = record_every;
        Ok(self)
    }
    /// Every how many steps a state is recorded.
    pub fn record_every(&self) -> usize {
        self.record_every
    }
    /// Whether step index `k` of a grid of `steps` steps is recorded (0 and the last always are).
    #[inline]
    pub fn is_recorded(&self, k: usize, steps: usize) -> bool {
        k.is_multiple_of(self.record_every) || k == steps
    }
    /// The recorded step indices of a grid of `steps` steps.
    pub fn recorded_steps(&self, steps: usize) -> Vec<usize> {
        (0..=steps)
            .filter(|&k| self.is_recorded(k, steps))
            .collect()
    }
    /// How many steps of a grid of `steps` steps are recorded.
    pub fn recorded_len(&self, steps: usize) -> usize {
        let every = self.record_every;
        steps / every + 1 + usize::from(!steps.is_multiple_of(every))
    }
}

/// Which run a [`Diverged`] error is about.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Run {
    /// The stochastic Galerkin coefficient system.
    GalerkinCoefficients,
    /// Lane `lane` of a simulated batch.
    Lane {
        /// Position in the batch.
        lane: usize,
    },
    /// A collocation node, with its input values by name.
    Node {
        /// Index of the node in the rule.
        node: usize,
        /// `(input name, value)` at the node.
        inputs: Vec<(String, f64)>,
    },
    /// A Monte Carlo sample, with its input values by name.
    Sample {
        /// Index of the sample.
        sample: u64,
        /// `(input name, value)` of the sample.
        inputs: Vec<(String, f64)>,
    },
}

impl std::fmt::Display for Run {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let values = |f: &mut std::fmt::Formatter<'_>, inputs: &[(String, f64)]| {
            let list: Vec<String> = inputs.iter().map(|(n, v)| format!("{n} = {v}")).collect();
            write!(f, " ({})", list.join(", "))
        };
        match self {
            Run::GalerkinCoefficients => f.write_str("the Galerkin coefficient system"),
            Run::Lane { lane } => write!(f, "lane {lane}"),
            Run::Node { node, inputs } => {
                write!(f, "collocation node {node}")?;
                values(f, inputs)
            }
            Run::Sample { sample, inputs } => {
                write!(f, "Monte Carlo sample {sample}")?;
                values(f, inputs)
            }
        }
    }
}

/// A simulation stopped because a state became non-finite (NaN or ±∞): the one divergence
/// error of every method.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{run} diverged: state {state} became non-finite at step {step} (t = {time})")]
pub struct Diverged {
    /// Index `k` of the time `t_k` at which the state is non-finite (0: the initial value).
    pub step: usize,
    /// `t_k`.
    pub time: f64,
    /// The state's name.
    pub state: String,
    /// Which run diverged.
    pub run: Run,
}

impl Diverged {
    /// The same divergence, attributed to `run`.
    pub fn in_run(mut self, run: Run) -> Self {
        self.run = run;
        self
    }
}

/// The arithmetic the steppers need: `f64`, and an operation-counting number in tests.
pub(crate) trait Real: Copy + Add<Output = Self> + Mul<Output = Self> {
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

/// Stage buffers of one state vector: the `s` stage derivatives, the stage state and the sum.
#[derive(Debug, Clone)]
pub(crate) struct Stages<T> {
    k: Vec<Vec<T>>,
    y: Vec<T>,
    acc: Vec<T>,
}

impl<T: Real> Stages<T> {
    /// Buffers for `tableau` on vectors of `len` entries.
    pub(crate) fn new(tableau: &ButcherTableau, len: usize) -> Self {
        let z = T::from_f64(0.0);
        let single = tableau.stages() == 1;
        Self {
            k: (0..tableau.stages()).map(|_| vec![z; len]).collect(),
            y: vec![z; if single { 0 } else { len }],
            acc: vec![z; if single { 0 } else { len }],
        }
    }
}

/// `x = base + h r`
#[inline(always)]
pub(crate) fn base_axpy<T: Real>(x: &mut [T], base: &[T], h: T, r: &[T]) {
    for ((x, &b), &r) in x.iter_mut().zip(base).zip(r) {
        *x = b + h * r;
    }
}

/// `x += h r`
#[inline(always)]
pub(crate) fn axpy<T: Real>(x: &mut [T], h: T, r: &[T]) {
    for (x, &r) in x.iter_mut().zip(r) {
        *x = *x + h * r;
    }
}

/// `x += r`
#[inline(always)]
fn add_assign<T: Real>(x: &mut [T], r: &[T]) {
    for (x, &r) in x.iter_mut().zip(r) {
        *x = *x + r;
    }
}

/// `x += h r`; whether any new `x` is non-finite, checked while the values are in registers:
/// with `a` the bits of `|v|`, `a + 2⁵²` reaches the sign bit exactly when `a ≥` the bits of
/// `+∞` (`2⁶³ − 2⁵²`), i.e. when `v` is infinite or NaN; the sums are OR-ed (an integer
/// reduction, which vectorises).
#[inline(always)]
pub(crate) fn axpy_check<T: Real>(x: &mut [T], h: T, r: &[T]) -> bool {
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

/// One step of `tableau` from time `t` with step `h`, in place in `x`; returns whether any new
/// entry of `x` is non-finite. `f(stage, t_stage, x_stage, out)` evaluates the right-hand side.
#[inline(always)]
pub(crate) fn explicit_step<T: Real>(
    tableau: &ButcherTableau,
    t: f64,
    h: f64,
    x: &mut [T],
    stages: &mut Stages<T>,
    mut f: impl FnMut(usize, f64, &[T], &mut [T]),
) -> bool {
    let len = x.len();
    let Stages { k, y, acc } = stages;
    let scale = T::from_f64(h / tableau.b_denominator);
    if tableau.stages() == 1 {
        let k0 = &mut k[0][..len];
        f(0, t, x, k0);
        return axpy_check(x, scale, k0);
    }
    let y = &mut y[..len];
    for i in 0..tableau.stages() {
        let (done, rest) = k.split_at_mut(i);
        let out = &mut rest[0][..len];
        let row = tableau.a[i];
        if row.is_empty() {
            f(i, t + tableau.c[i] * h, x, out);
            continue;
        }
        let (j0, a0) = row[0];
        base_axpy(y, x, T::from_f64(a0 * h), &done[j0][..len]);
        for &(j, a) in &row[1..] {
            axpy(y, T::from_f64(a * h), &done[j][..len]);
        }
        f(i, t + tableau.c[i] * h, y, out);
    }
    let acc = &mut acc[..len];
    let n0 = tableau.b_numerators[0];
    if n0 == 1.0 {
        acc.copy_from_slice(&k[0][..len]);
    } else {
        for (a, &v) in acc.iter_mut().zip(&k[0][..len]) {
            *a = T::from_f64(n0) * v;
        }
    }
    for (i, &n) in tableau.b_numerators.iter().enumerate().skip(1) {
        match n {
            0.0 => {}
            1.0 => add_assign(acc, &k[i][..len]),
            _ => axpy(acc, T::from_f64(n), &k[i][..len]),
        }
    }
    axpy_check(x, scale, acc)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `dy/dt = λ y` from `y = 1` to `t = 1` with `n` steps.
    fn decay(integrator: Integrator, n: usize) -> f64 {
        let lambda = -1.3;
        let h = 1.0 / n as f64;
        let mut x = [1.0];
        let mut stages = Stages::new(integrator.tableau(), 1);
        for k in 0..n {
            let t = k as f64 * h;
            let bad = explicit_step(
                integrator.tableau(),
                t,
                h,
                &mut x,
                &mut stages,
                |_, _, y, o| {
                    o[0] = lambda * y[0];
                },
            );
            assert!(!bad);
        }
        x[0]
    }

    #[test]
    fn every_method_converges_at_its_order() {
        let exact = (-1.3f64).exp();
        for integrator in Integrator::ALL {
            let order = integrator.tableau().order as i32;
            let e1 = (decay(integrator, 40) - exact).abs();
            let e2 = (decay(integrator, 80) - exact).abs();
            let ratio = e1 / e2;
            let expected = 2f64.powi(order);
            assert!(
                (ratio / expected - 1.0).abs() < 0.1,
                "{integrator}: error ratio {ratio}, expected {expected}"
            );
        }
    }

    #[test]
    fn tableaus_are_consistent() {
        for integrator in Integrator::ALL {
            let t = integrator.tableau();
            let s = t.stages();
            assert_eq!(t.a.len(), s);
            assert_eq!(t.b_numerators.len(), s);
            // Σ bᵢ = 1 and cᵢ = Σ_j a_ij (exact in binary for these tables).
            assert_eq!(t.b_numerators.iter().sum::<f64>(), t.b_denominator);
            for (i, row) in t.a.iter().enumerate() {
                assert!(row.iter().all(|&(j, _)| j < i));
                assert_eq!(row.iter().map(|&(_, a)| a).sum::<f64>(), t.c[i]);
            }
            assert_eq!(Integrator::from_name(integrator.name()), Some(integrator));
        }
        assert_eq!(Integrator::from_name("rk45"), None);
    }

    #[test]
    fn rk4_is_the_textbook_formula_bit_for_bit() {
        // x + h/6 (k1 + 2k2 + 2k3 + k4) with the stage states written out.
        let f = |t: f64, y: f64| -0.7 * y + t.sin();
        let (t, h, x0) = (0.3, 0.05, 1.7);
        let k1 = f(t, x0);
        let k2 = f(t + 0.5 * h, x0 + 0.5 * h * k1);
        let k3 = f(t + 0.5 * h, x0 + 0.5 * h * k2);
        let k4 = f(t + h, x0 + h * k3);
        let expected = x0 + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        let mut x = [x0];
        let mut stages = Stages::new(&RK4, 1);
        explicit_step(&RK4, t, h, &mut x, &mut stages, |_, ts, y, o| {
            o[0] = f(ts, y[0])
        });
        assert_eq!(x[0].to_bits(), expected.to_bits());
    }

    #[test]
    fn update_flops_match_the_known_counts() {
        assert_eq!(EULER.update_flops_per_entry(), 2);
        assert_eq!(HEUN.update_flops_per_entry(), 2 + 1 + 2);
        assert_eq!(RK4.update_flops_per_entry(), 13);
    }

    #[test]
    fn settings_record_the_right_steps() {
        let s = SolverSettings::new(Integrator::Euler)
            .with_record_every(3)
            .unwrap();
        assert_eq!(s.recorded_steps(7), vec![0, 3, 6, 7]);
        assert_eq!(s.recorded_len(7), 4);
        assert_eq!(s.recorded_len(6), 3);
        assert_eq!(
            SolverSettings::default().with_record_every(0),
            Err(SettingsError::ZeroRecordEvery { record_every: 0 })
        );
    }
}
