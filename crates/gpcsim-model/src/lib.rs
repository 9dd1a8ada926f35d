//! # gpcsim-model
//!
//! Model files in TOML, compiled into the engine's [`gpcsim::system::System`].
//!
//! ## File format
//!
//! ```toml
//! name = "decay"                  # used in output paths and titles: letters, digits, - _ .
//!
//! [time]
//! t_end = 1.0
//! dt = 1e-3                        # must give a whole number of steps
//! method = "euler"                 # or "heun", "rk4"
//! record_every = 1                 # optional: keep every n-th step in the outputs
//!
//! [constants]                      # numbers, or expressions of earlier constants
//! y0 = 1.0
//!
//! [[input]]                        # independent uncertain inputs, in this order
//! name = "k"
//! distribution = "uniform"         # normal: mean, std | uniform: low, high
//! low = 0.0                        # gamma: shape, scale | beta: alpha, beta, low, high
//! high = 1.0
//!
//! [let]                            # named expressions, substituted where used; may use t,
//! rate_scale = "1.0"               # k_step, dt, constants, inputs, states and other lets
//!                                  # (no cycles)
//!
//! [[state]]                        # states, in this order
//! name = "y"
//! initial = "y0"                   # number, or expression of constants, inputs and dt
//! rate = "-k*y*rate_scale"         # expression of t, k_step, dt, constants, inputs, states, lets
//! unit = "m"                       # optional, for axis labels
//! ```
//!
//! Required: `name`, `[time]` with `t_end`, `dt` and `method`, and at least one `[[state]]`
//! with `name`, `initial` and `rate`; each input needs `name`, `distribution` and that
//! distribution's parameters. Every table refuses unknown keys. Distribution parameters and
//! `[time]` values may be numbers or expressions of constants. Constants, inputs, lets and
//! states share one namespace; the predefined names `t`, `k_step` and `dt`
//! ([`expr::RESERVED_NAMES`]) and the function names are reserved. Lets may refer to each other
//! in any order as long as they form no cycle.
//!
//! ## Time, step index and time step
//!
//! * `t` is the time at which the right-hand side is evaluated: $t_k = k\,\Delta t$ under
//!   Euler, and the stage times $t_k$, $t_k + \Delta t/2$, $t_k + \Delta t$ under RK4.
//! * `k_step` is the index $k$ of the step being taken, the same at every stage of the step
//!   (0 in the first step). Switching on `k_step` rather than on `t` keeps a switch at one place
//!   in the step whatever the integrator: `step(k_step - round(t_shift/dt))` is on from step
//!   $\operatorname{round}(t_\text{shift}/\Delta t)$ at all its stages, while
//!   `step(t - t_shift)` may switch between the stages of a step.
//! * `dt` is the time step of `[time]`, a number. Initial values, lets and rates may use it;
//!   constants, distribution parameters and `[time]` values may not (`[time]` values may be
//!   expressions of constants, so a constant of `dt` could be circular).
//!
//! ## Expressions
//!
//! The grammar is in [`expr`]: numbers, names, `+ - * /`, `^`, unary minus, parentheses and the
//! functions `exp log sqrt sin cos tanh abs min max step round`.
//!
//! ## Compilation into a [`System`]
//!
//! A quantity is *uncertain* when it depends on an input or a state (directly or through a
//! let), *deterministic* otherwise; a deterministic quantity is *constant* unless it uses `t`.
//!
//! 1. **Folding.** Every constant subexpression is evaluated to a number (`sin(theta)`,
//!    `R_1*R_fd`, `2^3`, `round(t_shift/dt)`). A constant that is not finite (`log(0)`, `1e200^2`) and a division by
//!    a constant zero are errors.
//! 2. **Expansion.** Each rate and initial value is multiplied out into a sum of products
//!    $c \cdot g(t) \cdot u^a \cdot x^b \cdot h$: `+`, `-`, `*`, unary minus and
//!    `(...)^n` for a constant integer $0 \le n \le 100$ are expanded; lets are expanded once
//!    and substituted. Products of any number of uncertain factors stay polynomial
//!    (`d*omega_e*omega_s` is input monomial $d$ times state monomial $\omega_e\omega_s$).
//! 3. **Time factors.** A deterministic subexpression that uses `t` or `k_step` is kept whole,
//!    except that products, quotients and integer powers of such factors are taken apart:
//!    `700*(t - 2)` becomes coefficient 700 times the factor `t - 2`, `1/t` the factor `t^(-1)`.
//!    The product of the factors of a term is its
//!    [`TimeFunction`](gpcsim::system::TimeFunction) $g(t, k)$, shared by every term with the
//!    same factors (so `step(k_step - 2000)` is one function however often it appears). Time
//!    functions receive the stage time `t` and the step index `k_step` from the integrator;
//!    so do the non-polynomial terms below.
//! 4. **Non-polynomial factors.** A function of an uncertain argument (`sin(x1)`, `exp(-k*y)`,
//!    `step(y)`, `round(k)`), a division by an uncertain quantity (`1/y`) or a negative integer power of one
//!    (`y^-2`) is an opaque factor $h$; a product that contains one becomes a
//!    [`NonPolynomialTerm`](gpcsim::system::NonPolynomialTerm) evaluating the whole product,
//!    coefficient included, and listing the inputs and states it depends on. A deterministic base may have any exponent (`t^0.5`,
//!    `2^k` is an opaque factor); an uncertain base must have a constant integer exponent.
//! 5. **Merging.** Products with the same time function, monomials and opaque factors are
//!    merged by adding coefficients; a product whose coefficient is exactly 0 is dropped (so a
//!    constant `alpha_e = 0` removes the terms it multiplies).
//!
//! Initial values may use numbers, constants, inputs and `dt` only (no `t`, `k_step`, states or
//! lets). Limits
//! that keep hostile files cheap: [`expr::MAX_DEPTH`] levels per expression, at most
//! [`MAX_TERMS`] products per expansion, total degree [`MAX_DEGREE`] per monomial, and
//! [`MAX_TOTAL_PAIRS`] products formed while multiplying out the whole model.
//!
//! ## Overrides
//!
//! [`Overrides`] set constants (derived ones included: the constants defined from them are
//! recomputed), input distribution parameters and the `[time]` values `t_end`, `dt` and
//! `record_every` by name, from code or from a params file
//! ([`Overrides::from_toml_str`], [`Overrides::load`]); [`parse_with`], [`load_with`] and
//! [`embedded_with`] compile a model with them and list what they changed in
//! [`Model::overrides`]. A name the model does not have is an error.
//!
//! ## Errors
//!
//! A [`ModelError`] displays on one line with the file, the table and key, and for an
//! expression the 1-based column, e.g.
//! `models/x.toml: [[state]] "y" key rate: unknown name "kk" at column 2 of "-kk*y"`.
//!
//! ## Example
//!
//! ```
//! let model = gpcsim_model::parse(gpcsim_model::embedded("decay-uniform").unwrap(), "decay")
//!     .unwrap();
//! let system = &model.system;
//! // dy/dt = -k*y at k = 1, y = 2:
//! let rate = system.rates[0].eval(&system.time_functions, 0.0, 0, &[1.0], &[2.0]);
//! assert_eq!(rate, -2.0);
//! ```
//!
//! ## The truck, on board and through the method interface (the README's example)
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use gpcsim::galerkin::Galerkin;
//! use gpcsim::method::{Method, StochasticGalerkin};
//! use gpcsim_model::Overrides;
//!
//! let truck = gpcsim_model::embedded_with("truck-launch", &Overrides::new().input("u1", "std", 30.0))?;
//! let problem = truck.problem();                   // validated once
//! // On board: offline once, then predict from any coefficient state, allocation-free.
//! let gpc = Galerkin::new(&problem, 4, truck.settings)?;
//! let mut ws = gpc.workspace();
//! let mut x = gpc.initial().to_vec();              // or a current state estimate's coefficients
//! gpc.predict(0, 500, &mut x, &mut ws, None)?;     // 0.5 s ahead
//! // Any method through one interface: statistics, PCE, cost, exactness, error estimate.
//! let solution = StochasticGalerkin::new(4)
//!     .with_settings(truck.settings)
//!     .solve(&problem, &mut |_| {})?;
//! let pce = solution.pce.as_ref().expect("Galerkin has a PCE");
//! let sobol = pce.sobol(pce.len() - 1, 3);         // tau_s at t_end
//! println!("S_T(u1) = {:.3}, {} FLOPs/step", sobol.total(2), solution.cost.flops_per_step);
//! // The driver dominates the shaft torque's variance at t_end; the overridden std is applied.
//! assert!(sobol.total(2) > 0.5);
//! assert_eq!(truck.overrides.len(), 1);
//! assert!(x[0] > 140.0 && x[0] < 150.0);           // mean engine speed after 0.5 s
//! # Ok(()) }
//! ```

#![allow(
    clippy::result_large_err,
    reason = "a ModelError (file, location, kind with the expression text) is returned at most \
              once per file load, off any hot path; keeping its fields public and unboxed makes \
              it easy to match on"
)]
#![warn(missing_docs)]

pub mod expr;
pub mod inputs;

mod compile;
mod error;
mod model;
mod overrides;

pub use compile::{MAX_DEGREE, MAX_TERMS, MAX_TOTAL_PAIRS, MAX_UNCERTAIN_EXPONENT};
pub use error::{
    Context, ExpressionProblem, Location, ModelError, ModelErrorKind, NameRole, Table,
};
pub use inputs::{InputSet, load_inputs, parse_inputs};
pub use overrides::{AppliedOverride, OverrideKind, Overrides, TIME_OVERRIDES};

use gpcsim::integrate::SolverSettings;
use gpcsim::system::{Problem, System};
use std::path::Path;

/// A compiled model file.
#[derive(Debug, Clone)]
pub struct Model {
    /// The model's `name`.
    pub name: String,
    /// The compiled system (its `name` is the model's).
    pub system: System,
    /// The `[time]` table's integration settings (`method`, `record_every`), kept apart from
    /// the system.
    pub settings: SolverSettings,
    /// Constants in file order, with their values.
    pub constants: Vec<(String, f64)>,
    /// Lets in file order, with their text.
    pub lets: Vec<(String, String)>,
    /// Each state's `initial` as written (numbers formatted).
    pub initial_texts: Vec<String>,
    /// Each state's `rate` as written (numbers formatted).
    pub rate_texts: Vec<String>,
    /// The overrides applied, in the order given (empty without overrides).
    pub overrides: Vec<AppliedOverride>,
    /// How the inputs are reached from the germ: per-input `germ` keys and `[correlation]`.
    pub input_map: gpcsim::input_map::InputMap,
}

impl Model {
    /// The compiled system as a validated [`Problem`] (a compiled model always validates).
    pub fn problem(&self) -> Problem {
        Problem::with_input_map(self.system.clone(), self.input_map.clone())
            .expect("the compiler emits only valid systems and maps")
    }

    /// The value of a constant.
    pub fn constant(&self, name: &str) -> Option<f64> {
        self.constants
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, v)| v)
    }
}

/// Largest model file read: 16 MiB (the largest example is 7 KiB).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Reads and compiles the model file at `path`; errors name the file by its path.
///
/// Only regular files of at most [`MAX_FILE_BYTES`] are read: directories, devices (such as
/// `/dev/zero`), FIFOs and sockets are refused from their metadata, before anything is opened,
/// and the file is read through a limit, so one that grows while it is read is refused too.
pub fn load(path: impl AsRef<Path>) -> Result<Model, ModelError> {
    load_with(path, &Overrides::new())
}

/// Reads the model file at `path` and compiles it with `overrides` applied (see [`Overrides`]);
/// errors name the file by its path, or the overrides by their origin. Reads as [`load`].
pub fn load_with(path: impl AsRef<Path>, overrides: &Overrides) -> Result<Model, ModelError> {
    let path = path.as_ref();
    let label = path.display().to_string();
    let text = read_file(path)?;
    parse_with(&text, &label, overrides)
}

/// The text of a model (or overrides) file, read as [`load`] describes; errors name the file.
pub(crate) fn read_file(path: &Path) -> Result<String, ModelError> {
    use std::io::Read;
    let error = |message: String| ModelError {
        file: path.display().to_string(),
        location: Location::table(Table::File),
        kind: ModelErrorKind::Io { message },
    };
    let limit = || format!("{} MiB", MAX_FILE_BYTES >> 20);
    let meta = std::fs::metadata(path).map_err(|e| error(e.to_string()))?;
    if meta.is_dir() {
        return Err(error("it is a directory".to_string()));
    }
    if !meta.is_file() {
        return Err(error(format!(
            "it is {}, not a regular file",
            special_file_kind(&meta.file_type())
        )));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(error(format!(
            "it has {} bytes, above the limit of {} for model files",
            meta.len(),
            limit()
        )));
    }
    let file = std::fs::File::open(path).map_err(|e| error(e.to_string()))?;
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| error(e.to_string()))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(error(format!(
            "it grew above the limit of {} for model files while being read",
            limit()
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        error(format!(
            "it is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

/// What a file that is neither a directory nor a regular file is, for messages.
fn special_file_kind(file_type: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return "a FIFO";
        }
        if file_type.is_char_device() {
            return "a character device";
        }
        if file_type.is_block_device() {
            return "a block device";
        }
        if file_type.is_socket() {
            return "a socket";
        }
    }
    let _ = file_type;
    "a special file"
}

/// Compiles the text of a model file; `file_label` names it in errors.
pub fn parse(text: &str, file_label: &str) -> Result<Model, ModelError> {
    parse_with(text, file_label, &Overrides::new())
}

/// Compiles the text of a model file with `overrides` applied (see [`Overrides`]);
/// `file_label` names the file in errors, [`Overrides::origin`] the overrides. The applied
/// overrides are listed in [`Model::overrides`].
pub fn parse_with(
    text: &str,
    file_label: &str,
    overrides: &Overrides,
) -> Result<Model, ModelError> {
    model::compile(text, file_label, overrides)
}

/// Compiles an embedded model file, by name as for [`embedded`], with `overrides` applied;
/// errors name it `NAME.toml (embedded)`.
pub fn embedded_with(name: &str, overrides: &Overrides) -> Result<Model, ModelError> {
    let stem = name.strip_suffix(".toml").unwrap_or(name);
    let Some(text) = embedded(stem) else {
        return Err(ModelError {
            file: name.to_string(),
            location: Location::table(Table::File),
            kind: ModelErrorKind::UnknownEmbedded {
                name: name.to_string(),
                known: EMBEDDED_NAMES,
            },
        });
    };
    parse_with(text, &format!("{stem}.toml (embedded)"), overrides)
}

const EMBEDDED: &[(&str, &str)] = &[
    (
        "truck-launch",
        include_str!("../../../models/truck-launch.toml"),
    ),
    (
        "decay-uniform",
        include_str!("../../../models/decay-uniform.toml"),
    ),
    (
        "decay-gamma",
        include_str!("../../../models/decay-gamma.toml"),
    ),
    ("ishigami", include_str!("../../../models/ishigami.toml")),
    (
        "oscillator-beta",
        include_str!("../../../models/oscillator-beta.toml"),
    ),
];

const EMBEDDED_NAMES: &[&str] = &[
    "truck-launch",
    "decay-uniform",
    "decay-gamma",
    "ishigami",
    "oscillator-beta",
];

/// The text of an embedded model file, by name (`truck-launch` or `truck-launch.toml`).
pub fn embedded(name: &str) -> Option<&'static str> {
    let name = name.strip_suffix(".toml").unwrap_or(name);
    EMBEDDED
        .iter()
        .find(|(n, _)| *n == name)
        .map(|&(_, text)| text)
}

/// The names of the embedded model files.
pub fn embedded_names() -> &'static [&'static str] {
    EMBEDDED_NAMES
}
