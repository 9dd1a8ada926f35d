//! Errors of model files: where (file, table, key) and what, displayed on one line.

use crate::expr::{ExprErrorKind, Function, RESERVED_NAMES};
use gpcsim::distribution::DistributionError;
use gpcsim::input_map::InputMapError;
use gpcsim::system::{SystemError, TimeGridError};
use std::fmt;

/// A model file was refused. Displays as one line: file, table and key, then the problem, e.g.
/// `models/x.toml: [[state]] "y" key rate: unknown name "kk" at column 2 of "-kk*y"`, or for
/// an override, its origin and name, e.g.
/// `params.toml: I_ee: "I_ee" is not a constant of models/x.toml, ... (did you mean "I_e"?)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError {
    /// The file label given to [`crate::parse`] (the path for [`crate::load`]). For an error in
    /// the overrides, their origin ([`crate::Overrides::origin`]); for an error in the model
    /// file that may come from the overrides (a derived value that became invalid), the file
    /// label followed by ` (with overrides from ORIGIN)`.
    pub file: String,
    /// Where in the file (or which override).
    pub location: Location,
    /// What is wrong.
    pub kind: ModelErrorKind,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.location.table == Table::File {
            write!(f, "{}: {}", self.file, self.kind)
        } else {
            write!(f, "{}: {}: {}", self.file, self.location, self.kind)
        }
    }
}

impl std::error::Error for ModelError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            ModelErrorKind::Distribution { error }
            | ModelErrorKind::OverriddenDistribution { error, .. } => Some(error),
            ModelErrorKind::TimeGrid { error } => Some(error),
            ModelErrorKind::System { error } => Some(error),
            ModelErrorKind::Correlation { error } => Some(error),
            _ => None,
        }
    }
}

/// A table of a model file.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Table {
    /// The file as a whole (reading it, TOML syntax).
    File,
    /// The top-level keys (`name`, ...).
    Root,
    /// `[time]`.
    Time,
    /// `[constants]`.
    Constants,
    /// `[let]`.
    Let,
    /// The `index`-th (0-based) `[[input]]`, with its name once known.
    Input {
        /// Position among the inputs, from 0.
        index: usize,
        /// The input's name, once read.
        name: Option<String>,
    },
    /// The `index`-th (0-based) `[[state]]`, with its name once known.
    State {
        /// Position among the states, from 0.
        index: usize,
        /// The state's name, once read.
        name: Option<String>,
    },
    /// The overrides ([`crate::Overrides`]); the key is the override's name (`I_e`, `u1.std`).
    Overrides,
    /// `[correlation]`.
    Correlation,
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let entry =
            |f: &mut fmt::Formatter<'_>, table: &str, index: usize, name: &Option<String>| {
                match name {
                    Some(name) => write!(f, "[[{table}]] \"{name}\""),
                    None => write!(f, "[[{table}]] #{}", index + 1),
                }
            };
        match self {
            Table::File => f.write_str("file"),
            Table::Root => f.write_str("top level"),
            Table::Time => f.write_str("[time]"),
            Table::Constants => f.write_str("[constants]"),
            Table::Let => f.write_str("[let]"),
            Table::Input { index, name } => entry(f, "input", *index, name),
            Table::State { index, name } => entry(f, "state", *index, name),
            Table::Overrides => f.write_str("overrides"),
            Table::Correlation => f.write_str("[correlation]"),
        }
    }
}

/// A table and, where the problem is in one value, its key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The table.
    pub table: Table,
    /// The key in it, where the problem is in one value.
    pub key: Option<String>,
}

impl Location {
    /// A whole table.
    pub fn table(table: Table) -> Self {
        Self { table, key: None }
    }
    /// One key of a table.
    pub fn key(table: Table, key: impl Into<String>) -> Self {
        Self {
            table,
            key: Some(key.into()),
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.table, &self.key) {
            (Table::Overrides, Some(key)) => f.write_str(key),
            (table, Some(key)) => write!(f, "{table} key {key}"),
            (table, None) => write!(f, "{table}"),
        }
    }
}

/// What a name stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum NameRole {
    /// The time `t`.
    Time,
    /// The step index `k_step`.
    StepIndex,
    /// The time step `dt`.
    TimeStep,
    /// A `[constants]` entry.
    Constant,
    /// An `[[input]]`.
    Input,
    /// A `[let]` entry.
    Let,
    /// A `[[state]]`.
    State,
}

impl NameRole {
    /// "a constant", "an input", ...
    pub fn with_article(self) -> String {
        match self {
            NameRole::Input => format!("an {self}"),
            _ => format!("a {self}"),
        }
    }
}

impl fmt::Display for NameRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            NameRole::Time => "time",
            NameRole::StepIndex => "step index",
            NameRole::TimeStep => "time step",
            NameRole::Constant => "constant",
            NameRole::Input => "input",
            NameRole::Let => "let",
            NameRole::State => "state",
        })
    }
}

/// Where an expression stands, which decides the names it may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Context {
    /// A `[constants]` value: numbers and earlier constants.
    Constant,
    /// A distribution parameter or a `[time]` value: constants.
    Parameter,
    /// A state's `initial`: constants, inputs and `dt`.
    Initial,
    /// A `[let]` value or a state's `rate`: everything.
    Rate,
}

impl fmt::Display for Context {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Context::Constant => "a constant (allowed: numbers and earlier constants)",
            Context::Parameter => "a parameter (allowed: numbers and constants)",
            Context::Initial => "an initial value (allowed: numbers, constants, inputs and dt)",
            Context::Rate => "a rate",
        })
    }
}

/// What is wrong in an expression, beyond its syntax.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExpressionProblem {
    /// The text does not parse.
    #[error("{0}")]
    Syntax(ExprErrorKind),
    /// A name that is not defined.
    #[error("unknown name \"{name}\"")]
    UnknownName {
        /// The name.
        name: String,
    },
    /// A defined name used where its role is not allowed (a state in an initial value, `dt` in
    /// a constant, ...).
    #[error(
        "{role} \"{name}\" is not allowed in {context}{}",
        not_allowed_note(*role, *context)
    )]
    NotAllowed {
        /// The name.
        name: String,
        /// What it stands for.
        role: NameRole,
        /// Where it was used.
        context: Context,
    },
    /// A constant used by an earlier constant.
    #[error(
        "constant \"{name}\" is used before its definition (constants are evaluated in file order)"
    )]
    UsedBeforeDefinition {
        /// The constant.
        name: String,
    },
    /// An uncertain quantity raised to a power that is not a constant integer.
    #[error(
        "the exponent of an uncertain quantity must be a constant integer, got {}",
        exponent.map_or_else(|| "a non-constant exponent".to_string(), |e| e.to_string())
    )]
    NonIntegerExponent {
        /// The exponent, if constant.
        exponent: Option<f64>,
    },
    /// An exponent beyond what is multiplied out.
    #[error("exponent {exponent} of an uncertain quantity exceeds the limit {limit}")]
    ExponentTooLarge {
        /// The exponent.
        exponent: f64,
        /// The largest allowed.
        limit: u32,
    },
    /// A division by a constant zero.
    #[error("division by zero")]
    DivisionByZero,
    /// A constant subexpression that is infinite or NaN.
    #[error("constant subexpression evaluates to {value}")]
    NotFinite {
        /// Its value.
        value: f64,
    },
    /// Multiplying out gives more than [`crate::MAX_TERMS`] products.
    #[error("expanding gives more than {limit} terms")]
    TooManyTerms {
        /// The limit.
        limit: usize,
    },
    /// Multiplying out gives a degree above [`crate::MAX_DEGREE`].
    #[error("expanding gives a polynomial degree above {limit}")]
    DegreeTooHigh {
        /// The limit.
        limit: u32,
    },
    /// The expression, or the work of multiplying out the model, is beyond a size limit.
    #[error("expression (with its lets substituted) is too large: {what} above {limit}")]
    TooLarge {
        /// What is counted.
        what: &'static str,
        /// The limit.
        limit: u64,
    },
}

impl From<ExprErrorKind> for ExpressionProblem {
    fn from(kind: ExprErrorKind) -> Self {
        match kind {
            ExprErrorKind::UnknownName { name } => ExpressionProblem::UnknownName { name },
            other => ExpressionProblem::Syntax(other),
        }
    }
}

/// Why a name is refused where it stands, where the reason is not obvious.
fn not_allowed_note(role: NameRole, context: Context) -> &'static str {
    match (role, context) {
        (NameRole::TimeStep, Context::Constant | Context::Parameter) => {
            "; dt is set by [time], whose values may be expressions of constants, so only \
             initial values, lets and rates may use it"
        }
        _ => "",
    }
}

/// Quotes an expression's text on one line.
fn quoted(text: &str) -> String {
    format!("\"{}\"", text.escape_debug())
}

/// One line: no line breaks from a wrapped message.
fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// What is wrong with a model file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelErrorKind {
    /// The file cannot be read.
    #[error("cannot read file: {}", one_line(message))]
    Io {
        /// The system's message.
        message: String,
    },
    /// The text is not TOML.
    #[error(
        "TOML syntax error at line {line}, column {column}: {}",
        one_line(message)
    )]
    TomlSyntax {
        /// 1-based line.
        line: usize,
        /// 1-based column, in characters.
        column: usize,
        /// The TOML parser's message.
        message: String,
    },
    /// A problem located in an expression: `column` is 1-based, in characters of `text`.
    #[error("{problem} at column {column} of {}", quoted(text))]
    Expression {
        /// The expression as written.
        text: String,
        /// 1-based column, in characters of `text`.
        column: usize,
        /// What is wrong.
        problem: ExpressionProblem,
    },
    /// Lets that use each other in a circle.
    #[error("lets form a cycle: {}", cycle.join(" -> "))]
    LetCycle {
        /// The lets of the cycle, the first repeated at the end.
        cycle: Vec<String>,
    },
    /// A required key is missing.
    #[error("missing key {key}")]
    MissingKey {
        /// The key.
        key: &'static str,
    },
    /// A key the table does not have.
    #[error("unknown key \"{key}\" (allowed: {})", allowed.join(", "))]
    UnknownKey {
        /// The key.
        key: String,
        /// The table's keys.
        allowed: &'static [&'static str],
    },
    /// A value of the wrong TOML type.
    #[error("expected {expected}, found {found}")]
    WrongType {
        /// What is expected.
        expected: &'static str,
        /// What was found ("a string", ...).
        found: &'static str,
    },
    /// An infinite or NaN number.
    #[error("value {value} is not a finite number")]
    NotFinite {
        /// The value.
        value: f64,
    },
    /// A name defined twice.
    #[error("name \"{name}\" is already used by {}", first.with_article())]
    DuplicateName {
        /// The name.
        name: String,
        /// What it was first.
        first: NameRole,
    },
    /// A predefined name or a function name used as a name.
    #[error(
        "name \"{name}\" is reserved ({}; reserved: {} and the function names)",
        reserved_reason(name),
        RESERVED_NAMES.join(", ")
    )]
    ReservedName {
        /// The name.
        name: String,
    },
    /// A name that is not an identifier.
    #[error("\"{name}\" is not a valid name (letters, digits and '_', not starting with a digit)")]
    InvalidName {
        /// The name.
        name: String,
    },
    /// A model `name` unfit for paths.
    #[error(
        "model name \"{name}\" must be non-empty and use only letters, digits, '-', '_' and '.' (not first)"
    )]
    InvalidModelName {
        /// The name.
        name: String,
    },
    /// A distribution this crate does not know.
    #[error(
        "unknown distribution \"{name}\" (known: normal, uniform, gamma, beta, lognormal, truncated_normal, exponential, weibull, triangular, empirical)"
    )]
    UnknownDistribution {
        /// The name.
        name: String,
    },
    /// A `germ` this crate does not know.
    #[error("unknown germ \"{name}\" (known: native, hermite)")]
    UnknownGerm {
        /// The name.
        name: String,
    },
    /// A correlation `kind` this crate does not know.
    #[error("unknown correlation kind \"{name}\" (known: pearson, spearman)")]
    UnknownCorrelationKind {
        /// The name.
        name: String,
    },
    /// A `[correlation]` that makes no input map (names the inputs concerned).
    #[error("{error}")]
    Correlation {
        /// Why.
        error: InputMapError,
    },
    /// An empirical input's `smoothing` is neither `none` nor `kde`.
    #[error("unknown smoothing \"{name}\" (known: none, kde)")]
    UnknownSmoothing {
        /// The name given.
        name: String,
    },
    /// An empirical input without exactly one source of data.
    #[error("empirical data need either `values = [...]` or both `file` and `column`")]
    EmpiricalSource,
    /// An empirical data value that is not a number.
    #[error("empirical value {row} is not a number: {}", quoted(text))]
    EmpiricalValue {
        /// 1-based position in `values`, or data row of the file.
        row: usize,
        /// The value as written.
        text: String,
    },
    /// The data file has no such column.
    #[error("data file {file} has no column \"{column}\"")]
    MissingColumn {
        /// The column asked for.
        column: String,
        /// The file.
        file: String,
    },
    /// Distribution parameters that do not make a distribution.
    #[error("invalid distribution parameters: {error}")]
    Distribution {
        /// Why.
        error: DistributionError,
    },
    /// An integration method this crate does not know.
    #[error("unknown method \"{name}\" (known: euler, heun, rk4)")]
    UnknownMethod {
        /// The name.
        name: String,
    },
    /// A `record_every` below 1.
    #[error("record_every must be a positive integer, got {value}")]
    InvalidRecordEvery {
        /// The value.
        value: i64,
    },
    /// `t_end`, `dt` and `record_every` do not make a time grid.
    #[error("bad time grid: {error}")]
    TimeGrid {
        /// Why.
        error: TimeGridError,
    },
    /// No `[[state]]`.
    #[error("the model has no states (add at least one [[state]])")]
    NoStates,
    /// The compiled system failed its own validation (a bug of this crate if ever seen).
    #[error("compiled system is invalid: {error}")]
    System {
        /// Why.
        error: SystemError,
    },
    /// An override names no constant of the model; `note` says what the name is instead, or
    /// suggests a close name.
    #[error("\"{name}\" is not a constant of {model}{note}")]
    UnknownConstant {
        /// The name given.
        name: String,
        /// The model file's label.
        model: String,
        /// Empty, or a remark starting with `,` or ` (`.
        note: String,
    },
    /// An override names no input of the model.
    #[error("\"{name}\" is not an input of {model}{note}")]
    UnknownInput {
        /// The name given.
        name: String,
        /// The model file's label.
        model: String,
        /// Empty, or a remark starting with ` (`.
        note: String,
    },
    /// An override names a parameter the input's distribution does not have.
    #[error(
        "input \"{input}\" ({distribution}) has no parameter \"{key}\" (parameters: {})",
        allowed.join(", ")
    )]
    UnknownParameter {
        /// The input's name.
        input: String,
        /// Its distribution: `normal`, `uniform`, `gamma` or `beta`.
        distribution: String,
        /// The key given.
        key: String,
        /// The distribution's parameters.
        allowed: &'static [&'static str],
    },
    /// An override names a `[time]` value that cannot be overridden.
    #[error("\"{key}\" is not a [time] value that can be overridden (allowed: {})", allowed.join(", "))]
    UnknownTimeValue {
        /// The key given.
        key: String,
        /// The keys that can be overridden.
        allowed: &'static [&'static str],
    },
    /// A params file's top-level name is both a constant and a `[time]` key.
    #[error(
        "\"{name}\" is both a constant of {model} and a [time] value: set one of them from code, \
         with Overrides::constant or Overrides::time"
    )]
    AmbiguousOverride {
        /// The name given.
        name: String,
        /// The model file's label.
        model: String,
    },
    /// Two overrides set the same value.
    #[error("set twice (first as {first})")]
    DuplicateOverride {
        /// The name of the first of them.
        first: String,
    },
    /// An input's overridden parameters do not make a distribution.
    #[error("invalid distribution for input \"{input}\" after the override: {error}")]
    OverriddenDistribution {
        /// The input's name.
        input: String,
        /// Why the parameters were refused.
        error: DistributionError,
    },
    /// `record_every` was overridden by a number that is not a positive integer.
    #[error("expected a positive integer, got {value}")]
    NotAPositiveInteger {
        /// The value given.
        value: f64,
    },
    /// [`crate::embedded_with`] was given a name that is not an embedded model.
    #[error("no embedded model \"{name}\" (embedded: {})", known.join(", "))]
    UnknownEmbedded {
        /// The name given.
        name: String,
        /// The embedded models.
        known: &'static [&'static str],
    },
}

fn reserved_reason(name: &str) -> &'static str {
    match name {
        "t" => "the time variable",
        "k_step" => "the step index",
        "dt" => "the time step",
        _ if Function::from_name(name).is_some() => "a function name",
        _ => "a predefined name",
    }
}
