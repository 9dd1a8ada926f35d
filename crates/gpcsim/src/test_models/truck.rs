//! The truck launch model written out by hand: an independent oracle for the model file
//! `models/truck-launch.toml` (the one truck that `gpcsim launch` runs; the model is described
//! in `docs/launch-model.md`), for tests and benchmarks. A four-state reduced-order model of a
//! pickup truck's propulsion system during a launch in first gear and the torque phase of the
//! 1-2 upshift, with four Gaussian uncertain inputs (c, d, u₁, `λ_C`).
//!
//! ```text
//! ω̇_e = k11 τ_e + k12 ω_e² + k13 ω_e ω_s + k14 ω_s²
//! ω̇_s = k21 ω_e² + k22 ω_e ω_s + k23 ω_s² + k24 τ_C + k25 τ_s
//! ω̇_r = k31 τ_s + k32 ω_r² + k33
//! τ̇_s = c (ω_s − ω_r) + d (ω̇_s − ω̇_r)
//! ```
//!
//! with `τ_e = u₁ t + u₂` and `τ_C = r_C (t − t_shift) + λ_C` from step
//! `k_shift = round(t_shift / Δt)` on, 0 before. The lumped coefficients `k_ij` follow from the
//! physical parameters as the spec derives them ([`TruckParams::coefficients`]).
//!
//! States in rad/s (`ω_e` engine, `ω_s` axle shaft, `ω_r` drive wheel) and N·m (`τ_s` axle
//! shaft torque); every parameter in SI units.
//!
//! ```
//! use gpcsim::test_models::truck::{STATES, TruckParams};
//!
//! let params = TruckParams::default();
//! let system = params.system().unwrap();
//! assert_eq!(system.state_names(), STATES);
//! assert_eq!(system.grid.steps(), 2400);
//! assert_eq!(params.shift_step(), 2000);
//! // The compiled rates equal the spec's right-hand side written out by hand.
//! let (u, x) = ([20_000.0, 150.0, 120.0, 0.0], [80.0, 10.0, 9.0, 300.0]);
//! let by_hand = params.rhs(1.0, 1000, &u, &x);
//! for (rate, want) in system.rates.iter().zip(by_hand) {
//!     let got = rate.eval(&system.time_functions, 1.0, 1000, &u, &x);
//!     assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0));
//! }
//! ```
//!
//! ## Reference
//! The spec follows the structure of a stochastic Galerkin study of a truck launch with a torque
//! converter and a step-ratio automatic transmission; its numbers are the project's default truck.

use crate::distribution::{Distribution, DistributionError, Normal};
use crate::system::{
    Expression, Input, Monomial, StateInfo, System, Term, TimeFunction, TimeGrid, TimeGridError,
};

/// State names, in order.
pub const STATES: [&str; 4] = ["omega_e", "omega_s", "omega_r", "tau_s"];
/// State units, for axis labels.
pub const UNITS: [&str; 4] = ["rad/s", "rad/s", "rad/s", "N·m"];
/// Uncertain input names, in order.
pub const INPUTS: [&str; 4] = ["c", "d", "u1", "lambda_c"];

/// Mean and standard deviation of one Gaussian input.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianInput {
    /// Mean, in the input's unit.
    pub mean: f64,
    /// Standard deviation (finite, positive), in the input's unit.
    pub std: f64,
}

/// Every parameter of the spec, with the spec's names and the default truck's values.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
#[allow(non_snake_case)]
pub struct TruckParams {
    /// Engine plus impeller inertia `I_e`, kg·m².
    pub I_e: f64,
    /// Turbine plus transmission input inertia `I_t`, kg·m² (reflected to the axle through
    /// G = `R_1 R_fd`).
    pub I_t: f64,
    /// Output-side inertia at the axle `I_out` (propshaft and differential), kg·m².
    pub I_out: f64,
    /// First gear ratio `R_1`.
    pub R_1: f64,
    /// Second gear ratio `R_2`.
    pub R_2: f64,
    /// Final drive ratio `R_fd`.
    pub R_fd: f64,
    /// Converter impeller coefficient of `ω_e²` in `τ_im = a0 ω_e² + a1 ω_e ω_t + a2 ω_t²`
    /// (Kotwicki), N·m·s².
    pub a0: f64,
    /// Converter impeller coefficient of `ω_e ω_t`, N·m·s².
    pub a1: f64,
    /// Converter impeller coefficient of `ω_t²`, N·m·s².
    pub a2: f64,
    /// Converter turbine coefficient of `ω_e²` in `τ_t = b0 ω_e² + b1 ω_e ω_t + b2 ω_t²`, N·m·s².
    pub b0: f64,
    /// Converter turbine coefficient of `ω_e ω_t`, N·m·s².
    pub b1: f64,
    /// Converter turbine coefficient of `ω_t²`, N·m·s².
    pub b2: f64,
    /// Vehicle mass m, kg.
    pub m: f64,
    /// Loaded tire radius `r_t`, m.
    pub r_t: f64,
    /// Inertia of the four wheels `I_w`, kg·m².
    pub I_w: f64,
    /// Air density ρ, kg/m³.
    pub rho: f64,
    /// Drag coefficient `C_d` (dimensionless).
    pub C_d: f64,
    /// Frontal area `A_f`, m².
    pub A_f: f64,
    /// Rolling resistance coefficient μ (dimensionless).
    pub mu: f64,
    /// Gravitational acceleration g, m/s².
    pub g: f64,
    /// Road grade θ, rad.
    pub theta: f64,
    /// Engine torque reduction ratio `α_e` (dimensionless; 0 for no reduction).
    pub alpha_e: f64,
    /// Initial engine torque demand u₂ in `τ_e = u₁ t + u₂`, N·m.
    pub u2: f64,
    /// Start of the shift, when clutch C begins to ramp, s.
    pub t_shift: f64,
    /// Clutch C capacity ramp rate `r_C`, N·m/s.
    pub r_C: f64,
    /// End of the simulation, s.
    pub t_end: f64,
    /// Time step Δt, s; must divide `t_end` into whole steps.
    pub dt: f64,
    /// Initial engine speed `ω_e(0)` (idle), rad/s.
    pub omega_e0: f64,
    /// Lumped shaft stiffness c (uncertain), N·m/rad.
    pub c: GaussianInput,
    /// Lumped shaft damping d (uncertain), N·m·s/rad.
    pub d: GaussianInput,
    /// Engine torque ramp rate u₁ in `τ_e` (uncertain), N·m/s.
    pub u1: GaussianInput,
    /// Clutch C capacity offset `λ_C` (uncertain), N·m.
    pub lambda_c: GaussianInput,
}

impl Default for TruckParams {
    fn default() -> Self {
        Self {
            I_e: 0.30,
            I_t: 0.09,
            I_out: 1.0,
            R_1: 4.696,
            R_2: 2.985,
            R_fd: 3.55,
            a0: 4.367e-3,
            a1: -0.903e-3,
            a2: -2.085e-3,
            b0: 8.769e-3,
            b1: -7.670e-3,
            b2: -0.183e-3,
            m: 2700.0,
            r_t: 0.39,
            I_w: 6.0,
            rho: 1.2,
            C_d: 0.43,
            A_f: 3.54,
            mu: 0.012,
            g: 9.81,
            theta: 0.0,
            alpha_e: 0.0,
            u2: 60.0,
            t_shift: 2.0,
            r_C: 700.0,
            t_end: 2.4,
            dt: 1e-3,
            omega_e0: 75.0,
            c: GaussianInput {
                mean: 20_000.0,
                std: 2_000.0,
            },
            d: GaussianInput {
                mean: 150.0,
                std: 15.0,
            },
            u1: GaussianInput {
                mean: 120.0,
                std: 24.0,
            },
            lambda_c: GaussianInput {
                mean: 0.0,
                std: 20.0,
            },
        }
    }
}

/// Why truck parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TruckError {
    /// A parameter is NaN or infinite.
    #[error("parameter {name} = {value} is not a finite number")]
    NotFinite {
        /// The parameter's name, as the field of [`TruckParams`].
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter that must be positive (`I_e`, `I_t`, `I_out`, `R_fd`, `m`, `r_t`, `t_end`,
    /// `dt`) is not.
    #[error("parameter {name} = {value} must be > 0")]
    NotPositive {
        /// The parameter's name, as the field of [`TruckParams`].
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// An uncertain input's mean and standard deviation do not make a normal distribution.
    #[error("uncertain input {name}: {source}")]
    Input {
        /// The input's name (one of [`INPUTS`]).
        name: &'static str,
        /// Why the distribution was refused.
        source: DistributionError,
    },
    /// `t_end` and `dt` do not make a time grid.
    #[error(transparent)]
    Grid(#[from] TimeGridError),
}

/// The lumped coefficients `k_ij` of the spec (equation i, term j), with G = `R_1 R_fd`,
/// `I_eq = I_t G² + I_out` and `I_v = m r_t² + I_w`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Coefficients {
    /// `(1 − α_e) / I_e`, of `τ_e` in `ω̇_e`.
    pub k11: f64,
    /// `−a0 / I_e`, of `ω_e²` in `ω̇_e`.
    pub k12: f64,
    /// `−a1 G / I_e`, of `ω_e ω_s` in `ω̇_e`.
    pub k13: f64,
    /// `−a2 G² / I_e`, of `ω_s²` in `ω̇_e`.
    pub k14: f64,
    /// `G b0 / I_eq`, of `ω_e²` in `ω̇_s`.
    pub k21: f64,
    /// `G² b1 / I_eq`, of `ω_e ω_s` in `ω̇_s`.
    pub k22: f64,
    /// `G³ b2 / I_eq`, of `ω_s²` in `ω̇_s`.
    pub k23: f64,
    /// `−(R_1 − R_2) R_fd / I_eq`, of `τ_C` in `ω̇_s`.
    pub k24: f64,
    /// `−1 / I_eq`, of `τ_s` in `ω̇_s`.
    pub k25: f64,
    /// `1 / I_v`, of `τ_s` in `ω̇_r`.
    pub k31: f64,
    /// `−½ ρ C_d A_f r_t³ / I_v`, of `ω_r²` in `ω̇_r` (aerodynamic drag).
    pub k32: f64,
    /// `−m g r_t (sin θ + μ cos θ) / I_v`, the constant of `ω̇_r` (grade and rolling resistance).
    pub k33: f64,
}

impl TruckParams {
    /// Checks every number: finite, and positive where the physics requires it.
    ///
    /// # Errors
    ///
    /// [`TruckError::NotFinite`], [`TruckError::NotPositive`], [`TruckError::Input`] for an
    /// invalid uncertain input, [`TruckError::Grid`] unless `dt` divides `t_end` into whole
    /// steps.
    pub fn validate(&self) -> Result<(), TruckError> {
        let all = [
            ("I_e", self.I_e),
            ("I_t", self.I_t),
            ("I_out", self.I_out),
            ("R_1", self.R_1),
            ("R_2", self.R_2),
            ("R_fd", self.R_fd),
            ("a0", self.a0),
            ("a1", self.a1),
            ("a2", self.a2),
            ("b0", self.b0),
            ("b1", self.b1),
            ("b2", self.b2),
            ("m", self.m),
            ("r_t", self.r_t),
            ("I_w", self.I_w),
            ("rho", self.rho),
            ("C_d", self.C_d),
            ("A_f", self.A_f),
            ("mu", self.mu),
            ("g", self.g),
            ("theta", self.theta),
            ("alpha_e", self.alpha_e),
            ("u2", self.u2),
            ("t_shift", self.t_shift),
            ("r_C", self.r_C),
            ("t_end", self.t_end),
            ("dt", self.dt),
            ("omega_e0", self.omega_e0),
        ];
        for (name, value) in all {
            if !value.is_finite() {
                return Err(TruckError::NotFinite { name, value });
            }
        }
        for (name, value) in [
            ("I_e", self.I_e),
            ("I_t", self.I_t),
            ("I_out", self.I_out),
            ("R_fd", self.R_fd),
            ("m", self.m),
            ("r_t", self.r_t),
            ("t_end", self.t_end),
            ("dt", self.dt),
        ] {
            if value <= 0.0 {
                return Err(TruckError::NotPositive { name, value });
            }
        }
        for (name, input) in self.inputs() {
            Normal::new(input.mean, input.std)
                .map_err(|source| TruckError::Input { name, source })?;
        }
        TimeGrid::new(self.t_end, self.dt)?;
        Ok(())
    }

    fn inputs(&self) -> [(&'static str, GaussianInput); 4] {
        [
            ("c", self.c),
            ("d", self.d),
            ("u1", self.u1),
            ("lambda_c", self.lambda_c),
        ]
    }

    /// The step index from which clutch C's ramp is on: `round(t_shift / dt)`.
    pub fn shift_step(&self) -> usize {
        (self.t_shift / self.dt).round().max(0.0) as usize
    }

    /// The spec's lumped coefficients, from the physical parameters.
    pub fn coefficients(&self) -> Coefficients {
        let g_ratio = self.R_1 * self.R_fd;
        let i_eq = self.I_t * g_ratio * g_ratio + self.I_out;
        let i_v = self.m * self.r_t * self.r_t + self.I_w;
        Coefficients {
            k11: (1.0 - self.alpha_e) / self.I_e,
            k12: -self.a0 / self.I_e,
            k13: -self.a1 * g_ratio / self.I_e,
            k14: -self.a2 * g_ratio * g_ratio / self.I_e,
            k21: g_ratio * self.b0 / i_eq,
            k22: g_ratio * g_ratio * self.b1 / i_eq,
            k23: g_ratio.powi(3) * self.b2 / i_eq,
            k24: -(self.R_1 - self.R_2) * self.R_fd / i_eq,
            k25: -1.0 / i_eq,
            k31: 1.0 / i_v,
            k32: -0.5 * self.rho * self.C_d * self.A_f * self.r_t.powi(3) / i_v,
            k33: -self.m * self.g * self.r_t * (self.theta.sin() + self.mu * self.theta.cos())
                / i_v,
        }
    }

    /// The system on the truck's grid: states [`STATES`] (units [`UNITS`]), inputs
    /// [`INPUTS`], every term polynomial.
    ///
    /// # Errors
    ///
    /// Those of [`TruckParams::validate`].
    pub fn system(&self) -> Result<System, TruckError> {
        self.validate()?;
        let k = self.coefficients();
        let grid = TimeGrid::new(self.t_end, self.dt)?;
        let k_shift = self.shift_step();
        let (t_shift, r_c) = (self.t_shift, self.r_C);
        let time_functions = vec![
            TimeFunction::new("t", |t, _| t),
            TimeFunction::new(
                "r_C (t - t_shift) for k >= round(t_shift/dt)",
                move |t, step| {
                    if step >= k_shift {
                        r_c * (t - t_shift)
                    } else {
                        0.0
                    }
                },
            ),
            TimeFunction::new("1 for k >= round(t_shift/dt)", move |_, step| {
                if step >= k_shift { 1.0 } else { 0.0 }
            }),
        ];
        const T: usize = 0;
        const RAMP: usize = 1;
        const ON: usize = 2;
        let (we, ws, wr, ts) = (0usize, 1usize, 2usize, 3usize);
        let (c, d, u1, lam) = (0usize, 1usize, 2usize, 3usize);
        let one = Monomial::one;
        let st = |powers: &[(usize, u32)]| Monomial::from_powers(powers.iter().copied());
        let term = |coefficient: f64,
                    time_function: Option<usize>,
                    inputs: Monomial,
                    states: Monomial| Term {
            coefficient,
            time_function,
            inputs,
            states,
        };
        let omega_e_rate = vec![
            term(k.k11, Some(T), Monomial::var(u1), one()),
            term(k.k11 * self.u2, None, one(), one()),
            term(k.k12, None, one(), st(&[(we, 2)])),
            term(k.k13, None, one(), st(&[(we, 1), (ws, 1)])),
            term(k.k14, None, one(), st(&[(ws, 2)])),
        ];
        let omega_s_rate = vec![
            term(k.k21, None, one(), st(&[(we, 2)])),
            term(k.k22, None, one(), st(&[(we, 1), (ws, 1)])),
            term(k.k23, None, one(), st(&[(ws, 2)])),
            term(k.k24, Some(RAMP), one(), one()),
            term(k.k24, Some(ON), Monomial::var(lam), one()),
            term(k.k25, None, one(), Monomial::var(ts)),
        ];
        let omega_r_rate = vec![
            term(k.k31, None, one(), Monomial::var(ts)),
            term(k.k32, None, one(), st(&[(wr, 2)])),
            term(k.k33, None, one(), one()),
        ];
        let mut tau_s_rate = vec![
            term(1.0, None, Monomial::var(c), Monomial::var(ws)),
            term(-1.0, None, Monomial::var(c), Monomial::var(wr)),
        ];
        let times_d = |t: &Term, sign: f64| Term {
            coefficient: sign * t.coefficient,
            time_function: t.time_function,
            inputs: t.inputs.times(&Monomial::var(d)),
            states: t.states.clone(),
        };
        tau_s_rate.extend(omega_s_rate.iter().map(|t| times_d(t, 1.0)));
        tau_s_rate.extend(omega_r_rate.iter().map(|t| times_d(t, -1.0)));
        let poly = |terms: Vec<Term>| Expression {
            terms,
            nonpolynomial: Vec::new(),
        };
        let inputs = self
            .inputs()
            .into_iter()
            .map(|(name, g)| {
                Ok(Input {
                    name: name.to_string(),
                    distribution: Distribution::Normal(
                        Normal::new(g.mean, g.std)
                            .map_err(|source| TruckError::Input { name, source })?,
                    ),
                })
            })
            .collect::<Result<Vec<_>, TruckError>>()?;
        let system = System {
            name: "truck-launch".to_string(),
            states: STATES
                .iter()
                .zip(UNITS)
                .map(|(n, u)| StateInfo {
                    name: n.to_string(),
                    unit: u.to_string(),
                })
                .collect(),
            inputs,
            time_functions,
            initial: vec![
                poly(vec![term(self.omega_e0, None, one(), one())]),
                poly(Vec::new()),
                poly(Vec::new()),
                poly(Vec::new()),
            ],
            rates: vec![
                poly(omega_e_rate),
                poly(omega_s_rate),
                poly(omega_r_rate),
                poly(tau_s_rate),
            ],
            grid,
        };
        Ok(system)
    }

    /// The spec's right-hand side written out by hand, for cross-checks and benchmarks:
    /// `inputs` are (c, d, u₁, `λ_C`), `x` the states in the order of [`STATES`], `step` the step
    /// index k that switches the clutch.
    pub fn rhs(&self, t: f64, step: usize, inputs: &[f64; 4], x: &[f64; 4]) -> [f64; 4] {
        let k = self.coefficients();
        let [c, d, u1, lam] = *inputs;
        let [we, ws, wr, ts] = *x;
        let tau_e = u1 * t + self.u2;
        let tau_c = if step >= self.shift_step() {
            self.r_C * (t - self.t_shift) + lam
        } else {
            0.0
        };
        let dwe = k.k11 * tau_e + k.k12 * we * we + k.k13 * we * ws + k.k14 * ws * ws;
        let dws = k.k21 * we * we + k.k22 * we * ws + k.k23 * ws * ws + k.k24 * tau_c + k.k25 * ts;
        let dwr = k.k31 * ts + k.k32 * wr * wr + k.k33;
        let dts = c * (ws - wr) + d * (dws - dwr);
        [dwe, dws, dwr, dts]
    }
}

/// The truck's Galerkin right-hand side written out by hand: the four equations of the spec with
/// the products of states projected onto degree p + 1 by one third-order tensor, and the
/// multiplications by the Gaussian inputs done with the Hermite recurrence
///
/// ```text
/// ξ φₙ = √(n+1) φₙ₊₁ + √n φₙ₋₁
/// ```
///
/// An independent second implementation: the compiled [`crate::galerkin::Galerkin`] must agree
/// with it to rounding, and the benchmark compares their speed.
#[derive(Debug, Clone)]
pub struct HandGalerkin {
    params: TruckParams,
    k: Coefficients,
    m: usize,
    m_ext: usize,
    /// Products over `B_{p+1}` rows: (j, k, value) by row.
    row_start: Vec<u32>,
    jk: Vec<(u16, u16)>,
    values: Vec<f64>,
    /// For each row i of `B_p` and input dimension d: index of `i + e_d` in `B_{p+1}` and of
    /// `i − e_d` in `B_p` (`u32::MAX` if absent), with `√(i_d + 1)` and `√i_d`.
    up: Vec<[(u32, f64); 4]>,
    down: Vec<[(u32, f64); 4]>,
    products: [Vec<f64>; 4],
    q: Vec<f64>,
    lin: Vec<f64>,
}

impl HandGalerkin {
    /// The hand-written Galerkin system of total degree `degree` over the Hermite basis of the
    /// four inputs, for `params`.
    ///
    /// # Errors
    ///
    /// [`GalerkinError::Basis`](crate::galerkin::GalerkinError::Basis) or
    /// [`GalerkinError::Tensor`](crate::galerkin::GalerkinError::Tensor) if the bases or the
    /// tensor cannot be built.
    pub fn new(
        params: &TruckParams,
        degree: usize,
    ) -> Result<Self, crate::galerkin::GalerkinError> {
        use crate::basis::Basis;
        use crate::family::Family;
        use crate::tensor::TensorBuilder;
        let bp = Basis::total_degree(4, degree)?;
        let be = Basis::total_degree(4, degree + 1)?;
        let t = TensorBuilder::new(&[Family::Hermite; 4], &[&be, &bp, &bp])?.build();
        let mut row_start = vec![0u32];
        let mut jk = Vec::with_capacity(t.nnz());
        let mut values = Vec::with_capacity(t.nnz());
        for i in 0..be.len() {
            for (idx, v) in t.row(i) {
                jk.push((idx[0] as u16, idx[1] as u16));
                values.push(v);
            }
            row_start.push(values.len() as u32);
        }
        let mut up = Vec::with_capacity(bp.len());
        let mut down = Vec::with_capacity(bp.len());
        for i in 0..bp.len() {
            let alpha = bp.multi_index(i).to_vec();
            let mut u = [(u32::MAX, 0.0); 4];
            let mut dn = [(u32::MAX, 0.0); 4];
            for d in 0..4 {
                let mut a = alpha.clone();
                a[d] += 1;
                if let Some(j) = be.index_of(&a) {
                    u[d] = (j as u32, f64::from(alpha[d] + 1).sqrt());
                }
                if alpha[d] > 0 {
                    let mut a = alpha.clone();
                    a[d] -= 1;
                    if let Some(j) = bp.index_of(&a) {
                        dn[d] = (j as u32, f64::from(alpha[d]).sqrt());
                    }
                }
            }
            up.push(u);
            down.push(dn);
        }
        let m_ext = be.len();
        Ok(Self {
            params: params.clone(),
            k: params.coefficients(),
            m: bp.len(),
            m_ext,
            row_start,
            jk,
            values,
            up,
            down,
            products: std::array::from_fn(|_| vec![0.0; m_ext]),
            q: vec![0.0; m_ext],
            lin: vec![0.0; m_ext],
        })
    }

    /// Basis size M.
    pub fn terms(&self) -> usize {
        self.m
    }

    /// `(μ + σ ξ_d) v` projected onto `B_p`, added into `out` times `scale`.
    fn add_times_input(
        &self,
        d: usize,
        input: GaussianInput,
        v: &[f64],
        scale: f64,
        out: &mut [f64],
    ) {
        for i in 0..self.m {
            let mut acc = input.mean * v[i];
            let (j, s) = self.up[i][d];
            if j != u32::MAX {
                acc += input.std * s * v[j as usize];
            }
            let (j, s) = self.down[i][d];
            if j != u32::MAX {
                acc += input.std * s * v[j as usize];
            }
            out[i] += scale * acc;
        }
    }

    /// The coefficient right-hand side, `x` and `dx` as states × M.
    pub fn rhs(&mut self, t: f64, step: usize, x: &[f64], dx: &mut [f64]) {
        let (m, me) = (self.m, self.m_ext);
        let k = self.k;
        let p = &self.params;
        let (we, ws, wr, ts) = (&x[0..m], &x[m..2 * m], &x[2 * m..3 * m], &x[3 * m..4 * m]);
        let pairs = [(we, we), (we, ws), (ws, ws), (wr, wr)];
        for (prod, (a, b)) in self.products.iter_mut().zip(pairs) {
            for (r, out) in prod.iter_mut().enumerate() {
                let (s, e) = (self.row_start[r] as usize, self.row_start[r + 1] as usize);
                let mut acc = 0.0;
                for (&(j, kk), &v) in self.jk[s..e].iter().zip(&self.values[s..e]) {
                    acc += v * a[j as usize] * b[kk as usize];
                }
                *out = acc;
            }
        }
        let [p1, p2, p3, p4] = &self.products;
        let on = step >= p.shift_step();
        let ramp = if on { p.r_C * (t - p.t_shift) } else { 0.0 };
        // u1 = mean + std xi_3: the PCE of u1 t + u2 has entries 0 and 1 + 3.
        let (dwe, rest) = dx.split_at_mut(m);
        let (dws, rest) = rest.split_at_mut(m);
        let (dwr, dts) = rest.split_at_mut(m);
        for i in 0..m {
            dwe[i] = k.k12 * p1[i] + k.k13 * p2[i] + k.k14 * p3[i];
            dws[i] = k.k21 * p1[i] + k.k22 * p2[i] + k.k23 * p3[i] + k.k25 * ts[i];
            dwr[i] = k.k31 * ts[i] + k.k32 * p4[i];
        }
        dwe[0] += k.k11 * (p.u1.mean * t + p.u2);
        dwe[1 + 2] += k.k11 * p.u1.std * t;
        dws[0] += k.k24 * (ramp + if on { p.lambda_c.mean } else { 0.0 });
        if on {
            dws[1 + 3] += k.k24 * p.lambda_c.std;
        }
        dwr[0] += k.k33;
        // q = dws - dwr on B_{p+1} (linear terms vanish above degree p).
        for (i, q) in self.q.iter_mut().enumerate().take(me) {
            *q = k.k21 * p1[i] + k.k22 * p2[i] + k.k23 * p3[i] - k.k32 * p4[i];
        }
        for (q, t) in self.q.iter_mut().zip(ts) {
            *q += (k.k25 - k.k31) * t;
        }
        self.q[0] += k.k24 * ramp - k.k33;
        if on {
            self.q[0] += k.k24 * p.lambda_c.mean;
            self.q[1 + 3] += k.k24 * p.lambda_c.std;
        }
        self.lin[..m].copy_from_slice(&ws[..m]);
        for (l, r) in self.lin.iter_mut().zip(wr) {
            *l -= r;
        }
        self.lin[m..].fill(0.0);
        dts.fill(0.0);
        let (q, lin) = (std::mem::take(&mut self.q), std::mem::take(&mut self.lin));
        self.add_times_input(0, p.c, &lin, 1.0, dts);
        self.add_times_input(1, p.d, &q, 1.0, dts);
        self.q = q;
        self.lin = lin;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compiled_system_matches_the_hand_written_rhs() {
        let p = TruckParams::default();
        let sys = p.system().unwrap();
        sys.validate().unwrap();
        let samples = [
            (
                [19_000.0, 140.0, 100.0, 5.0],
                [80.0, 10.0, 9.0, 300.0],
                1.0,
                1000,
            ),
            (
                [21_000.0, 160.0, 150.0, -15.0],
                [200.0, 40.0, 39.0, 900.0],
                2.1,
                2100,
            ),
            (
                [20_000.0, 150.0, 120.0, 0.0],
                [75.0, 0.0, 0.0, 0.0],
                2.0,
                2000,
            ),
        ];
        for (u, x, t, k) in samples {
            let expected = p.rhs(t, k, &u, &x);
            for (s, (rate, want)) in sys.rates.iter().zip(expected).enumerate() {
                let got = rate.eval(&sys.time_functions, t, k, &u, &x);
                assert!(
                    (got - want).abs() <= crate::tolerance::EXACT_RELATIVE * want.abs().max(1.0),
                    "state {s}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn shift_switches_at_the_spec_step() {
        let p = TruckParams::default();
        assert_eq!(p.shift_step(), 2000);
        assert_eq!(TimeGrid::new(p.t_end, p.dt).unwrap().steps(), 2400);
    }

    #[test]
    fn invalid_parameters_are_refused_by_name() {
        let p = TruckParams {
            d: GaussianInput {
                mean: 150.0,
                std: -1.0,
            },
            ..TruckParams::default()
        };
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("uncertain input d"), "{e}");
        let p = TruckParams {
            dt: 7e-4,
            ..TruckParams::default()
        };
        assert!(matches!(p.validate(), Err(TruckError::Grid(_))));
        let p = TruckParams {
            m: f64::NAN,
            ..TruckParams::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "parameter m = NaN is not a finite number"
        );
    }
}
