//! Reading a model file's tables and compiling them into a [`System`].

use crate::Model;
use crate::compile::{Assembler, Expander, LetDef, Scope, Sum, Symbol, build, define_let};
use crate::error::{
    Context, ExpressionProblem, Location, ModelError, ModelErrorKind, NameRole, Table,
};
use crate::expr::{self, Ast, Function};
use crate::overrides::{
    self, AppliedOverride, ModelNames, OverrideKind, Overrides, Resolved, TimeKey,
};
use gpcsim::distribution::{
    Beta, Distribution, DistributionError, Empirical, Exponential, Gamma, LogNormal, Normal,
    Smoothing, Triangular, TruncatedNormal, Uniform, Weibull,
};
use gpcsim::input_map::{Correlation, CorrelationKind, Germ, InputMap};
use gpcsim::integrate::{Integrator, SolverSettings};
use gpcsim::system::{Input, StateInfo, System, TimeGrid, TimeGridError};
use std::collections::HashMap;
use std::sync::Arc;
use toml::{Table as TomlTable, Value};

const ROOT_KEYS: &[&str] = &[
    "name",
    "time",
    "constants",
    "input",
    "let",
    "state",
    "correlation",
];
const CORRELATION_KEYS: &[&str] = &["inputs", "matrix", "kind"];
const TIME_KEYS: &[&str] = &["t_end", "dt", "method", "record_every"];
const STATE_KEYS: &[&str] = &["name", "initial", "rate", "unit"];
const INPUT_KEYS: &[&str] = &["name", "distribution"];
const NORMAL_KEYS: &[&str] = &["name", "distribution", "mean", "std"];
const UNIFORM_KEYS: &[&str] = &["name", "distribution", "low", "high"];
const GAMMA_KEYS: &[&str] = &["name", "distribution", "shape", "scale"];
const BETA_KEYS: &[&str] = &["name", "distribution", "alpha", "beta", "low", "high"];
const LOGNORMAL_KEYS: &[&str] = &["name", "distribution", "mu", "sigma"];
/// `low` and `high` may be left out: an unbounded end (−∞, +∞).
const TRUNCATED_NORMAL_KEYS: &[&str] = &["name", "distribution", "mean", "std", "low", "high"];
const EXPONENTIAL_KEYS: &[&str] = &["name", "distribution", "rate"];
const WEIBULL_KEYS: &[&str] = &["name", "distribution", "shape", "scale"];
const TRIANGULAR_KEYS: &[&str] = &["name", "distribution", "low", "mode", "high"];
/// `values = [...]`, or `file` (relative to the model file) and `column`; `smoothing` is
/// `"none"` (the default: the data's own measure) or `"kde"`.
const EMPIRICAL_KEYS: &[&str] = &[
    "name",
    "distribution",
    "values",
    "file",
    "column",
    "smoothing",
];

/// Where errors go: the file label and a location.
struct Reporter<'a> {
    file: &'a str,
}

impl Reporter<'_> {
    fn error(&self, location: Location, kind: ModelErrorKind) -> ModelError {
        ModelError {
            file: self.file.to_string(),
            location,
            kind,
        }
    }
}

/// A number or the text of an expression, as a TOML value.
#[derive(Debug, Clone)]
enum NumberOrText {
    Number(f64),
    Text(String),
}

impl NumberOrText {
    fn text(&self) -> String {
        match self {
            NumberOrText::Number(v) => crate::compile::format_number(*v),
            NumberOrText::Text(s) => s.clone(),
        }
    }
}

pub(crate) fn type_name(value: &Value) -> &'static str {
    match value {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

struct RawInput {
    location: Table,
    name: String,
    distribution: String,
    /// The distribution's parameter keys, in order.
    parameter_keys: &'static [&'static str],
    parameters: Vec<(&'static str, NumberOrText)>,
    /// The `germ` key (native when absent).
    germ: Germ,
    /// An empirical input's data and smoothing.
    empirical: Option<(Vec<f64>, Smoothing)>,
}

struct RawState {
    location: Table,
    name: String,
    initial: NumberOrText,
    rate: NumberOrText,
    unit: String,
}

impl Reporter<'_> {
    fn check_keys(
        &self,
        table: &TomlTable,
        allowed: &'static [&'static str],
        location: &Table,
    ) -> Result<(), ModelError> {
        match table.keys().find(|k| !allowed.contains(&k.as_str())) {
            Some(key) => Err(self.error(
                Location::table(location.clone()),
                ModelErrorKind::UnknownKey {
                    key: key.clone(),
                    allowed,
                },
            )),
            None => Ok(()),
        }
    }

    fn wrong_type(&self, location: Location, expected: &'static str, value: &Value) -> ModelError {
        self.error(
            location,
            ModelErrorKind::WrongType {
                expected,
                found: type_name(value),
            },
        )
    }

    fn number_or_text(
        &self,
        value: &Value,
        location: Location,
    ) -> Result<NumberOrText, ModelError> {
        match value {
            Value::Integer(i) => Ok(NumberOrText::Number(*i as f64)),
            Value::Float(f) if f.is_finite() => Ok(NumberOrText::Number(*f)),
            Value::Float(f) => Err(self.error(location, ModelErrorKind::NotFinite { value: *f })),
            Value::String(s) => Ok(NumberOrText::Text(s.clone())),
            other => Err(self.wrong_type(location, "a number or a string expression", other)),
        }
    }

    fn string(&self, value: &Value, location: Location) -> Result<String, ModelError> {
        match value {
            Value::String(s) => Ok(s.clone()),
            other => Err(self.wrong_type(location, "a string", other)),
        }
    }

    fn required<'t>(
        &self,
        table: &'t TomlTable,
        key: &'static str,
        location: &Table,
    ) -> Result<&'t Value, ModelError> {
        table.get(key).ok_or_else(|| {
            self.error(
                Location::table(location.clone()),
                ModelErrorKind::MissingKey { key },
            )
        })
    }

    fn optional_table<'t>(
        &self,
        root: &'t TomlTable,
        key: &'static str,
    ) -> Result<Option<&'t TomlTable>, ModelError> {
        match root.get(key) {
            None => Ok(None),
            Some(Value::Table(t)) => Ok(Some(t)),
            Some(other) => Err(self.wrong_type(Location::key(Table::Root, key), "a table", other)),
        }
    }

    fn array_of_tables<'t>(
        &self,
        root: &'t TomlTable,
        key: &'static str,
    ) -> Result<Vec<&'t TomlTable>, ModelError> {
        let expected = "an array of tables ([[...]])";
        match root.get(key) {
            None => Ok(Vec::new()),
            Some(Value::Array(items)) => items
                .iter()
                .map(|item| match item {
                    Value::Table(t) => Ok(t),
                    other => Err(self.wrong_type(Location::key(Table::Root, key), expected, other)),
                })
                .collect(),
            Some(other) => Err(self.wrong_type(Location::key(Table::Root, key), expected, other)),
        }
    }

    fn read_input(&self, index: usize, table: &TomlTable) -> Result<RawInput, ModelError> {
        let mut location = Table::Input { index, name: None };
        let name = self.string(
            self.required(table, "name", &location)?,
            Location::key(location.clone(), "name"),
        )?;
        location = Table::Input {
            index,
            name: Some(name.clone()),
        };
        let distribution = self.string(
            self.required(table, "distribution", &location)?,
            Location::key(location.clone(), "distribution"),
        )?;
        let keys = match distribution.as_str() {
            "normal" => NORMAL_KEYS,
            "uniform" => UNIFORM_KEYS,
            "gamma" => GAMMA_KEYS,
            "beta" => BETA_KEYS,
            "lognormal" => LOGNORMAL_KEYS,
            "truncated_normal" => TRUNCATED_NORMAL_KEYS,
            "exponential" => EXPONENTIAL_KEYS,
            "weibull" => WEIBULL_KEYS,
            "triangular" => TRIANGULAR_KEYS,
            "empirical" => EMPIRICAL_KEYS,
            _ => {
                return Err(self.error(
                    Location::key(location, "distribution"),
                    ModelErrorKind::UnknownDistribution { name: distribution },
                ));
            }
        };
        // `germ` is allowed with every distribution.
        let mut rest = table.clone();
        let germ = match rest.remove("germ") {
            None => Germ::Native,
            Some(value) => {
                let at = Location::key(location.clone(), "germ");
                match self.string(&value, at.clone())?.as_str() {
                    "native" => Germ::Native,
                    "hermite" => Germ::Hermite,
                    other => {
                        return Err(
                            self.error(at, ModelErrorKind::UnknownGerm { name: other.into() })
                        );
                    }
                }
            }
        };
        self.check_keys(&rest, keys, &location)?;
        if distribution == "empirical" {
            let empirical = Some(self.read_empirical(table, &location)?);
            return Ok(RawInput {
                location,
                name,
                distribution,
                parameter_keys: &[],
                parameters: Vec::new(),
                germ,
                empirical,
            });
        }
        let mut parameters = Vec::new();
        for &key in &keys[INPUT_KEYS.len()..] {
            // A truncated normal's missing end is unbounded.
            let unbounded = match key {
                "low" => f64::NEG_INFINITY,
                _ => f64::INFINITY,
            };
            if distribution == "truncated_normal"
                && matches!(key, "low" | "high")
                && !table.contains_key(key)
            {
                parameters.push((key, NumberOrText::Number(unbounded)));
                continue;
            }
            let value = self.required(table, key, &location)?;
            // A truncated normal's end may also be written `-inf` / `inf`.
            if distribution == "truncated_normal"
                && matches!(value, Value::Float(v) if *v == unbounded)
            {
                parameters.push((key, NumberOrText::Number(unbounded)));
                continue;
            }
            parameters.push((
                key,
                self.number_or_text(value, Location::key(location.clone(), key))?,
            ));
        }
        Ok(RawInput {
            location,
            name,
            distribution,
            parameter_keys: &keys[INPUT_KEYS.len()..],
            parameters,
            germ,
            empirical: None,
        })
    }

    /// `[correlation]`: `inputs` (names), `matrix` (rows of numbers), `kind`.
    fn read_correlation(&self, table: &TomlTable) -> Result<Correlation, ModelError> {
        self.check_keys(table, CORRELATION_KEYS, &Table::Correlation)?;
        let at = |key: &str| Location::key(Table::Correlation, key);
        let inputs = match self.required(table, "inputs", &Table::Correlation)? {
            Value::Array(names) => names
                .iter()
                .map(|v| self.string(v, at("inputs")))
                .collect::<Result<Vec<_>, _>>()?,
            other => return Err(self.wrong_type(at("inputs"), "an array of input names", other)),
        };
        const MATRIX: &str = "an array of rows of numbers";
        let matrix = match self.required(table, "matrix", &Table::Correlation)? {
            Value::Array(rows) => rows
                .iter()
                .map(|row| match row {
                    Value::Array(entries) => entries
                        .iter()
                        .map(|v| match v {
                            Value::Integer(i) => Ok(*i as f64),
                            Value::Float(f) => Ok(*f),
                            other => Err(self.wrong_type(at("matrix"), MATRIX, other)),
                        })
                        .collect::<Result<Vec<f64>, _>>(),
                    other => Err(self.wrong_type(at("matrix"), MATRIX, other)),
                })
                .collect::<Result<Vec<_>, _>>()?,
            other => return Err(self.wrong_type(at("matrix"), MATRIX, other)),
        };
        let kind = match self
            .string(
                self.required(table, "kind", &Table::Correlation)?,
                at("kind"),
            )?
            .as_str()
        {
            "pearson" => CorrelationKind::Pearson,
            "spearman" => CorrelationKind::Spearman,
            other => {
                return Err(self.error(
                    at("kind"),
                    ModelErrorKind::UnknownCorrelationKind { name: other.into() },
                ));
            }
        };
        Ok(Correlation::new(inputs, matrix, kind))
    }

    /// An empirical input's data (`values`, or `file` and `column`) and `smoothing`.
    fn read_empirical(
        &self,
        table: &TomlTable,
        location: &Table,
    ) -> Result<(Vec<f64>, Smoothing), ModelError> {
        let at = |key| Location::key(location.clone(), key);
        let smoothing = match table.get("smoothing") {
            None => Smoothing::None,
            Some(v) => match self.string(v, at("smoothing"))?.as_str() {
                "none" => Smoothing::None,
                "kde" => Smoothing::Kde,
                other => {
                    return Err(self.error(
                        at("smoothing"),
                        ModelErrorKind::UnknownSmoothing {
                            name: other.to_string(),
                        },
                    ));
                }
            },
        };
        let values = match (table.get("values"), table.get("file"), table.get("column")) {
            (Some(values), None, None) => {
                let Value::Array(items) = values else {
                    return Err(self.wrong_type(at("values"), "an array of numbers", values));
                };
                let mut out = Vec::with_capacity(items.len());
                for (i, item) in items.iter().enumerate() {
                    match item {
                        Value::Integer(v) => out.push(*v as f64),
                        Value::Float(v) => out.push(*v),
                        other => {
                            return Err(self.error(
                                at("values"),
                                ModelErrorKind::EmpiricalValue {
                                    row: i + 1,
                                    text: other.to_string(),
                                },
                            ));
                        }
                    }
                }
                out
            }
            (None, Some(file), Some(column)) => {
                let file = self.string(file, at("file"))?;
                let column = self.string(column, at("column"))?;
                self.read_data_column(&file, &column, &at("file"))?
            }
            _ => return Err(self.error(at("values"), ModelErrorKind::EmpiricalSource)),
        };
        Ok((values, smoothing))
    }

    /// The numbers of column `column` of the CSV file `file` (relative to the model file).
    fn read_data_column(
        &self,
        file: &str,
        column: &str,
        location: &Location,
    ) -> Result<Vec<f64>, ModelError> {
        let base = std::path::Path::new(self.file).parent();
        let path = base.map_or_else(|| std::path::PathBuf::from(file), |b| b.join(file));
        let text = crate::read_file(&path)?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<&str> = lines
            .next()
            .unwrap_or("")
            .split(',')
            .map(str::trim)
            .collect();
        let Some(index) = header.iter().position(|h| h.trim_matches('"') == column) else {
            return Err(self.error(
                location.clone(),
                ModelErrorKind::MissingColumn {
                    column: column.to_string(),
                    file: path.display().to_string(),
                },
            ));
        };
        let mut values = Vec::new();
        for (row, line) in lines.enumerate() {
            let cell = line.split(',').nth(index).unwrap_or("").trim();
            match cell.parse::<f64>() {
                Ok(v) => values.push(v),
                Err(_) => {
                    return Err(self.error(
                        location.clone(),
                        ModelErrorKind::EmpiricalValue {
                            row: row + 1,
                            text: cell.to_string(),
                        },
                    ));
                }
            }
        }
        Ok(values)
    }

    fn read_state(&self, index: usize, table: &TomlTable) -> Result<RawState, ModelError> {
        let mut location = Table::State { index, name: None };
        let name = self.string(
            self.required(table, "name", &location)?,
            Location::key(location.clone(), "name"),
        )?;
        location = Table::State {
            index,
            name: Some(name.clone()),
        };
        self.check_keys(table, STATE_KEYS, &location)?;
        let initial = self.number_or_text(
            self.required(table, "initial", &location)?,
            Location::key(location.clone(), "initial"),
        )?;
        let rate = self.number_or_text(
            self.required(table, "rate", &location)?,
            Location::key(location.clone(), "rate"),
        )?;
        let unit = match table.get("unit") {
            Some(v) => self.string(v, Location::key(location.clone(), "unit"))?,
            None => String::new(),
        };
        Ok(RawState {
            location,
            name,
            initial,
            rate,
            unit,
        })
    }
}

fn is_valid_model_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// Line and column (1-based, in characters) of byte `offset` of `text`.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

/// Everything the compiler keeps while it goes through the file.
struct Compiler<'a> {
    report: Reporter<'a>,
    symbols: HashMap<String, Symbol>,
    constants: Vec<f64>,
    input_names: Vec<Arc<str>>,
    state_names: Vec<Arc<str>>,
    lets: Vec<Option<Arc<LetDef>>>,
    let_sums: Vec<Option<Sum>>,
    /// The time step, once the grid is read.
    dt: Option<f64>,
    assembler: Assembler,
}

impl Compiler<'_> {
    fn register(
        &mut self,
        name: &str,
        role: NameRole,
        index: usize,
        location: Location,
    ) -> Result<(), ModelError> {
        if !expr::is_identifier(name) {
            return Err(self.report.error(
                location,
                ModelErrorKind::InvalidName {
                    name: name.to_string(),
                },
            ));
        }
        if expr::RESERVED_NAMES.contains(&name) || Function::from_name(name).is_some() {
            return Err(self.report.error(
                location,
                ModelErrorKind::ReservedName {
                    name: name.to_string(),
                },
            ));
        }
        if let Some(first) = self.symbols.get(name) {
            return Err(self.report.error(
                location,
                ModelErrorKind::DuplicateName {
                    name: name.to_string(),
                    first: first.role,
                },
            ));
        }
        self.symbols
            .insert(name.to_string(), Symbol { role, index });
        Ok(())
    }

    fn scope(&self, context: Context) -> Scope<'_> {
        Scope {
            symbols: &self.symbols,
            constants: &self.constants,
            inputs: &self.input_names,
            states: &self.state_names,
            lets: &self.lets,
            dt: self.dt,
            context,
        }
    }

    fn expression_error(
        &self,
        location: &Location,
        text: &str,
        column: usize,
        problem: ExpressionProblem,
    ) -> ModelError {
        self.report.error(
            location.clone(),
            ModelErrorKind::Expression {
                text: text.to_string(),
                column,
                problem,
            },
        )
    }

    fn parse(&self, text: &str, location: &Location) -> Result<Ast, ModelError> {
        expr::parse(text)
            .map_err(|e| self.expression_error(location, text, e.column, e.kind.into()))
    }

    /// The value of a number or an expression of constants.
    fn constant_value(
        &self,
        value: &NumberOrText,
        context: Context,
        location: &Location,
    ) -> Result<f64, ModelError> {
        self.constant_value_with(&self.constants, value, context, location)
    }

    /// The value of a number or an expression of the given constant values.
    fn constant_value_with(
        &self,
        constants: &[f64],
        value: &NumberOrText,
        context: Context,
        location: &Location,
    ) -> Result<f64, ModelError> {
        let text = match value {
            NumberOrText::Number(v) => return Ok(*v),
            NumberOrText::Text(text) => text,
        };
        let ast = self.parse(text, location)?;
        let scope = Scope {
            constants,
            ..self.scope(context)
        };
        let node = build(&ast, &scope)
            .map_err(|(column, problem)| self.expression_error(location, text, column, problem))?;
        // Only constants are allowed here, so the node is folded to a number.
        Ok(node.eval(0.0, 0, &[], &[]))
    }

    /// The expansion of a number or an expression in `context`.
    fn expand(
        &mut self,
        value: &NumberOrText,
        context: Context,
        location: &Location,
    ) -> Result<Sum, ModelError> {
        let text = match value {
            NumberOrText::Number(v) => NumberOrText::Number(*v).text(),
            NumberOrText::Text(text) => text.clone(),
        };
        let ast = self.parse(&text, location)?;
        let node = build(&ast, &self.scope(context))
            .map_err(|(column, problem)| self.expression_error(location, &text, column, problem))?;
        let mut expander = Expander {
            interner: &mut self.assembler.interner,
            let_sums: &self.let_sums,
        };
        expander
            .expand(&node)
            .map_err(|(column, problem)| self.expression_error(location, &text, column, problem))
    }

    /// The distribution of the `index`-th input, with the parameters `plan` overrides; the
    /// file's values of those go into `old`.
    fn distribution(
        &self,
        index: usize,
        input: &RawInput,
        plan: &overrides::Plan,
        file_constants: &[f64],
        old: &mut HashMap<Resolved, f64>,
    ) -> Result<Distribution, ModelError> {
        let mut values = Vec::with_capacity(input.parameters.len());
        let mut overridden = None;
        for (j, (key, value)) in input.parameters.iter().enumerate() {
            let location = Location::key(input.location.clone(), *key);
            let what = Resolved::Input(index, j);
            match plan.get(what) {
                Some(new) => {
                    let file_value = self.constant_value_with(
                        file_constants,
                        value,
                        Context::Parameter,
                        &location,
                    )?;
                    old.insert(what, file_value);
                    overridden = overridden.or(plan.label(what));
                    values.push(new);
                }
                None => values.push(self.constant_value(value, Context::Parameter, &location)?),
            }
        }
        let p = |i: usize| values.get(i).copied().unwrap_or(f64::NAN);
        let result: Result<Distribution, DistributionError> = match input.distribution.as_str() {
            "normal" => Normal::new(p(0), p(1)).map(Into::into),
            "uniform" => Uniform::new(p(0), p(1)).map(Into::into),
            "gamma" => Gamma::new(p(0), p(1)).map(Into::into),
            "lognormal" => LogNormal::new(p(0), p(1)).map(Into::into),
            "truncated_normal" => TruncatedNormal::new(p(0), p(1), p(2), p(3)).map(Into::into),
            "exponential" => Exponential::new(p(0)).map(Into::into),
            "weibull" => Weibull::new(p(0), p(1)).map(Into::into),
            "triangular" => Triangular::new(p(0), p(1), p(2)).map(Into::into),
            "empirical" => match &input.empirical {
                Some((values, smoothing)) => Empirical::new(values, *smoothing).map(Into::into),
                None => Err(DistributionError::TooFewDistinct { distinct: 0 }),
            },
            _ => Beta::new(p(0), p(1), p(2), p(3)).map(Into::into),
        };
        result.map_err(|error| match overridden {
            Some(label) => plan.error(
                label,
                ModelErrorKind::OverriddenDistribution {
                    input: input.name.clone(),
                    error,
                },
            ),
            None => self.report.error(
                Location::table(input.location.clone()),
                ModelErrorKind::Distribution { error },
            ),
        })
    }
}

/// Order in which lets can be compiled (each after those it uses), or a cycle.
fn let_order(deps: &[Vec<usize>]) -> Result<Vec<usize>, Vec<usize>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    let mut mark = vec![Mark::New; deps.len()];
    let mut order = Vec::with_capacity(deps.len());
    for start in 0..deps.len() {
        if mark[start] != Mark::New {
            continue;
        }
        mark[start] = Mark::Open;
        let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
        while let Some(top) = stack.last_mut() {
            let (v, next) = *top;
            if let Some(&w) = deps[v].get(next) {
                top.1 += 1;
                match mark[w] {
                    Mark::New => {
                        mark[w] = Mark::Open;
                        stack.push((w, 0));
                    }
                    Mark::Open => {
                        let from = stack.iter().position(|&(u, _)| u == w).unwrap_or(0);
                        let mut cycle: Vec<usize> = stack[from..].iter().map(|&(u, _)| u).collect();
                        cycle.push(w);
                        return Err(cycle);
                    }
                    Mark::Done => {}
                }
            } else {
                mark[v] = Mark::Done;
                order.push(v);
                stack.pop();
            }
        }
    }
    Ok(order)
}

pub(crate) fn compile(text: &str, file: &str, overrides: &Overrides) -> Result<Model, ModelError> {
    let report = Reporter { file };
    let root: TomlTable = toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| line_column(text, s.start));
        report.error(
            Location::table(Table::File),
            ModelErrorKind::TomlSyntax {
                line,
                column,
                message: e.message().to_string(),
            },
        )
    })?;
    report.check_keys(&root, ROOT_KEYS, &Table::Root)?;

    // Structure: every table and key, before any expression.
    let name = report.string(
        report.required(&root, "name", &Table::Root)?,
        Location::key(Table::Root, "name"),
    )?;
    if !is_valid_model_name(&name) {
        return Err(report.error(
            Location::key(Table::Root, "name"),
            ModelErrorKind::InvalidModelName { name },
        ));
    }
    let time = match root.get("time") {
        Some(Value::Table(t)) => t,
        Some(other) => {
            return Err(report.wrong_type(Location::key(Table::Root, "time"), "a table", other));
        }
        None => {
            return Err(report.error(
                Location::table(Table::Root),
                ModelErrorKind::MissingKey { key: "time" },
            ));
        }
    };
    report.check_keys(time, TIME_KEYS, &Table::Time)?;
    let mut constants_raw = Vec::new();
    if let Some(table) = report.optional_table(&root, "constants")? {
        for (key, value) in table {
            let location = Location::key(Table::Constants, key.clone());
            constants_raw.push((key.clone(), report.number_or_text(value, location)?));
        }
    }
    let inputs_raw = report
        .array_of_tables(&root, "input")?
        .into_iter()
        .enumerate()
        .map(|(i, t)| report.read_input(i, t))
        .collect::<Result<Vec<_>, _>>()?;
    let correlation = report
        .optional_table(&root, "correlation")?
        .map(|t| report.read_correlation(t))
        .transpose()?;
    let mut lets_raw = Vec::new();
    if let Some(table) = report.optional_table(&root, "let")? {
        for (key, value) in table {
            let location = Location::key(Table::Let, key.clone());
            lets_raw.push((key.clone(), report.number_or_text(value, location)?.text()));
        }
    }
    let states_raw = report
        .array_of_tables(&root, "state")?
        .into_iter()
        .enumerate()
        .map(|(i, t)| report.read_state(i, t))
        .collect::<Result<Vec<_>, _>>()?;
    if states_raw.is_empty() {
        return Err(report.error(Location::table(Table::Root), ModelErrorKind::NoStates));
    }

    let mut c = Compiler {
        report,
        symbols: HashMap::new(),
        constants: Vec::new(),
        input_names: inputs_raw
            .iter()
            .map(|i| Arc::from(i.name.as_str()))
            .collect(),
        state_names: states_raw
            .iter()
            .map(|s| Arc::from(s.name.as_str()))
            .collect(),
        lets: vec![None; lets_raw.len()],
        let_sums: vec![None; lets_raw.len()],
        dt: None,
        assembler: Assembler::new(
            inputs_raw
                .iter()
                .map(|i| Arc::from(i.name.as_str()))
                .collect(),
            states_raw
                .iter()
                .map(|s| Arc::from(s.name.as_str()))
                .collect(),
        ),
    };

    // Names: one namespace for constants, inputs, lets and states.
    for (i, (key, _)) in constants_raw.iter().enumerate() {
        c.register(
            key,
            NameRole::Constant,
            i,
            Location::key(Table::Constants, key.clone()),
        )?;
    }
    for (i, input) in inputs_raw.iter().enumerate() {
        c.register(
            &input.name,
            NameRole::Input,
            i,
            Location::key(input.location.clone(), "name"),
        )?;
    }
    for (i, (key, _)) in lets_raw.iter().enumerate() {
        c.register(
            key,
            NameRole::Let,
            i,
            Location::key(Table::Let, key.clone()),
        )?;
    }
    for (i, state) in states_raw.iter().enumerate() {
        c.register(
            &state.name,
            NameRole::State,
            i,
            Location::key(state.location.clone(), "name"),
        )?;
    }

    // Overrides: every name must be in the model.
    let plan = overrides::resolve(
        overrides,
        &ModelNames {
            file,
            symbols: &c.symbols,
            inputs: inputs_raw
                .iter()
                .map(|i| (i.name.as_str(), i.distribution.as_str(), i.parameter_keys))
                .collect(),
        },
    )?;
    // Errors in the file that may come from overrides name both.
    let with_overrides = format!("{file} (with overrides from {})", overrides.origin());
    let relabel = |mut e: ModelError| {
        if !plan.is_empty() {
            e.file.clone_from(&with_overrides);
        }
        e
    };
    // The file's values of what is overridden.
    let mut old: HashMap<Resolved, f64> = HashMap::new();

    // Constants, in file order: as the file gives them, and with the overrides.
    let mut file_constants = Vec::with_capacity(constants_raw.len());
    for (i, (key, value)) in constants_raw.iter().enumerate() {
        let location = Location::key(Table::Constants, key.clone());
        let v = c.constant_value_with(&file_constants, value, Context::Constant, &location)?;
        file_constants.push(v);
        let what = Resolved::Constant(i);
        let w = match plan.get(what) {
            Some(new) => {
                old.insert(what, v);
                new
            }
            None if plan.is_empty() => v,
            None => c
                .constant_value(value, Context::Constant, &location)
                .map_err(relabel)?,
        };
        c.constants.push(w);
    }

    // Time grid.
    let mut time_texts: HashMap<Resolved, NumberOrText> = HashMap::new();
    // The time grid, and the solver settings kept apart from it.
    let (grid, settings) = {
        let mut number = |key: &'static str, which: TimeKey| -> Result<f64, ModelError> {
            let value = c.report.required(time, key, &Table::Time)?;
            let location = Location::key(Table::Time, key);
            let raw = c.report.number_or_text(value, location.clone())?;
            let what = Resolved::Time(which);
            if let Some(new) = plan.get(what) {
                let v =
                    c.constant_value_with(&file_constants, &raw, Context::Parameter, &location)?;
                old.insert(what, v);
                time_texts.insert(what, raw);
                return Ok(new);
            }
            c.constant_value(&raw, Context::Parameter, &location)
                .map_err(relabel)
        };
        let t_end = number("t_end", TimeKey::TEnd)?;
        let dt = number("dt", TimeKey::Dt)?;
        // Forward Euler when `method` is left out, as in the paper.
        let euler = Value::String("euler".to_string());
        let method = match time.get("method").unwrap_or(&euler) {
            Value::String(s) if Integrator::from_name(s).is_some() => {
                Integrator::from_name(s).expect("checked")
            }
            Value::String(s) => {
                return Err(c.report.error(
                    Location::key(Table::Time, "method"),
                    ModelErrorKind::UnknownMethod { name: s.clone() },
                ));
            }
            other => {
                return Err(c.report.wrong_type(
                    Location::key(Table::Time, "method"),
                    "a string",
                    other,
                ));
            }
        };
        let mut record_every =
            match time.get("record_every") {
                None => 1,
                Some(Value::Integer(n)) => usize::try_from(*n)
                    .ok()
                    .filter(|&n| n >= 1)
                    .ok_or_else(|| {
                        c.report.error(
                            Location::key(Table::Time, "record_every"),
                            ModelErrorKind::InvalidRecordEvery { value: *n },
                        )
                    })?,
                Some(other) => {
                    return Err(c.report.wrong_type(
                        Location::key(Table::Time, "record_every"),
                        "an integer",
                        other,
                    ));
                }
            };
        let what = Resolved::Time(TimeKey::RecordEvery);
        if let Some(new) = plan.get(what) {
            old.insert(what, record_every as f64);
            // A positive integer below 2^32, checked when resolved.
            record_every = new as usize;
        }
        let grid_error = |error: TimeGridError| {
            let (key, which): (&str, &[TimeKey]) = match error {
                TimeGridError::NonPositiveStep { .. } => ("dt", &[TimeKey::Dt]),
                TimeGridError::NotWholeSteps { .. } => ("dt", &[TimeKey::Dt, TimeKey::TEnd]),
                TimeGridError::NonPositiveEnd { .. } => ("t_end", &[TimeKey::TEnd]),
                _ => ("dt", &[TimeKey::Dt, TimeKey::TEnd]),
            };
            match which.iter().find_map(|&k| plan.label(Resolved::Time(k))) {
                Some(label) => plan.error(label, ModelErrorKind::TimeGrid { error }),
                None => relabel(c.report.error(
                    Location::key(Table::Time, key),
                    ModelErrorKind::TimeGrid { error },
                )),
            }
        };
        let settings = SolverSettings::new(method)
            .with_record_every(record_every)
            .expect("record_every checked >= 1");
        (TimeGrid::new(t_end, dt).map_err(grid_error)?, settings)
    };

    c.dt = Some(grid.dt());

    // Inputs.
    let mut inputs = Vec::with_capacity(inputs_raw.len());
    for (i, input) in inputs_raw.iter().enumerate() {
        inputs.push(Input {
            name: input.name.clone(),
            distribution: c
                .distribution(i, input, &plan, &file_constants, &mut old)
                .map_err(|e| if e.file == file { relabel(e) } else { e })?,
        });
    }

    // From here on, every error is in the model file, with the overrides applied.
    if !plan.is_empty() {
        c.report = Reporter {
            file: &with_overrides,
        };
    }

    // Lets: parse all, order by use, compile and expand each once.
    let mut let_asts = Vec::with_capacity(lets_raw.len());
    let mut deps = Vec::with_capacity(lets_raw.len());
    for (key, text) in &lets_raw {
        let ast = c.parse(text, &Location::key(Table::Let, key.clone()))?;
        let mut uses: Vec<usize> = ast
            .names()
            .into_iter()
            .filter_map(|(n, _)| match c.symbols.get(n) {
                Some(Symbol {
                    role: NameRole::Let,
                    index,
                }) => Some(*index),
                _ => None,
            })
            .collect();
        uses.dedup();
        deps.push(uses);
        let_asts.push(ast);
    }
    let order = let_order(&deps).map_err(|cycle| {
        let names: Vec<String> = cycle.iter().map(|&i| lets_raw[i].0.clone()).collect();
        c.report.error(
            Location::key(Table::Let, names[0].clone()),
            ModelErrorKind::LetCycle { cycle: names },
        )
    })?;
    for i in order {
        let (key, text) = &lets_raw[i];
        let location = Location::key(Table::Let, key.clone());
        let def = define_let(
            i,
            Arc::from(key.as_str()),
            &let_asts[i],
            &c.scope(Context::Rate),
        )
        .map_err(|(column, problem)| c.expression_error(&location, text, column, problem))?;
        let def = Arc::new(def);
        let mut expander = Expander {
            interner: &mut c.assembler.interner,
            let_sums: &c.let_sums,
        };
        let sum = expander
            .expand(&def.node)
            .map_err(|(column, problem)| c.expression_error(&location, text, column, problem))?;
        c.lets[i] = Some(def);
        c.let_sums[i] = Some(sum);
    }

    // States.
    let mut initial = Vec::with_capacity(states_raw.len());
    let mut rates = Vec::with_capacity(states_raw.len());
    for state in &states_raw {
        let location = Location::key(state.location.clone(), "initial");
        let sum = c.expand(&state.initial, Context::Initial, &location)?;
        initial.push(c.assembler.expression(&sum));
        let location = Location::key(state.location.clone(), "rate");
        let sum = c.expand(&state.rate, Context::Rate, &location)?;
        rates.push(c.assembler.expression(&sum));
    }

    let system = System {
        name: name.clone(),
        states: states_raw
            .iter()
            .map(|s| StateInfo {
                name: s.name.clone(),
                unit: s.unit.clone(),
            })
            .collect(),
        inputs,
        time_functions: std::mem::take(&mut c.assembler.time_functions),
        initial,
        rates,
        grid,
    };
    system.validate().map_err(|error| {
        c.report.error(
            Location::table(Table::Root),
            ModelErrorKind::System { error },
        )
    })?;
    let germs: Vec<Germ> = inputs_raw.iter().map(|i| i.germ).collect();
    let input_map =
        InputMap::new(&system.inputs, &germs, correlation.as_ref()).map_err(|error| {
            c.report.error(
                Location::table(Table::Correlation),
                ModelErrorKind::Correlation { error },
            )
        })?;
    let applied = plan
        .entries
        .iter()
        .map(|&(what, new, ref label)| {
            let (kind, text) = match what {
                Resolved::Constant(i) => (OverrideKind::Constant, Some(&constants_raw[i].1)),
                Resolved::Input(i, j) => {
                    (OverrideKind::Input, Some(&inputs_raw[i].parameters[j].1))
                }
                Resolved::Time(_) => (OverrideKind::Time, time_texts.get(&what)),
            };
            AppliedOverride {
                kind,
                name: label.clone(),
                old: old.get(&what).copied().unwrap_or(f64::NAN),
                old_expression: match text {
                    Some(NumberOrText::Text(t)) => Some(t.clone()),
                    _ => None,
                },
                new,
            }
        })
        .collect();
    Ok(Model {
        name,
        system,
        settings,
        overrides: applied,
        constants: constants_raw
            .iter()
            .map(|(k, _)| k.clone())
            .zip(c.constants.iter().copied())
            .collect(),
        lets: lets_raw,
        initial_texts: states_raw.iter().map(|s| s.initial.text()).collect(),
        rate_texts: states_raw.iter().map(|s| s.rate.text()).collect(),
        input_map,
    })
}
