//! Overrides: set a model's constants, input distribution parameters and `[time]` values by
//! name, from code or from a params file, checked against the model.

use crate::compile::Symbol;
use crate::error::{Location, ModelError, ModelErrorKind, NameRole, Table};
use std::collections::HashMap;
use std::path::Path;

/// What one override sets.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    /// A top-level key of a params file: a constant, or else `t_end`, `dt` or `record_every`.
    Name(String),
    Constant(String),
    Input {
        name: String,
        key: String,
    },
    Time(String),
}

impl Target {
    /// The name in records and errors: `I_e`, `u1.std`, `dt`.
    fn label(&self) -> String {
        match self {
            Target::Name(n) | Target::Constant(n) | Target::Time(n) => n.clone(),
            Target::Input { name, key } => format!("{name}.{key}"),
        }
    }
}

/// Values to set in a model by name, checked when the model is compiled with them
/// ([`crate::parse_with`], [`crate::load_with`], [`crate::embedded_with`]).
///
/// * a **constant**, by its name, derived ones included: the number replaces the constant's
///   expression, and the constants, distribution parameters and `[time]` values defined from it
///   are computed from the new value;
/// * a **distribution parameter** of an input, by the input's name and the parameter's key in
///   the model file (`mean`, `std`; `low`, `high`; `shape`, `scale`; `alpha`, `beta`, `low`,
///   `high`), replacing what the file gives;
/// * the **`[time]` values** `t_end`, `dt` and `record_every` (a positive integer). Expressions
///   that use `dt` (such as `round(t_shift/dt)`) use the new time step.
///
/// Every name must exist in the model: an unknown constant, input, parameter or `[time]` key is
/// an error, never ignored. Setting the same thing again from code replaces the earlier value.
///
/// ```
/// use gpcsim_model::{Overrides, embedded_with};
/// let overrides = Overrides::new()
///     .constant("I_e", 0.32)
///     .input("u1", "std", 30.0)
///     .time("dt", 5e-4);
/// let model = embedded_with("truck-launch", &overrides).unwrap();
/// assert_eq!(model.constant("k12"), Some(-4.367e-3 / 0.32));
/// assert_eq!(model.system.grid.steps(), 4800);
/// assert_eq!(model.overrides[0].name, "I_e");
/// assert_eq!(model.overrides[0].old, 0.30);
/// ```
///
/// A params file (the format of `gpcsim launch --params`) gives constants and `[time]` values
/// at the top level and each input's parameters in a table named after the input; integers are
/// numbers too:
///
/// ```
/// let text = "I_e = 0.32\ndt = 5e-4\n[u1]\nmean = 150\nstd = 30.0\n";
/// let overrides = gpcsim_model::Overrides::from_toml_str(text, "params.toml").unwrap();
/// let model = gpcsim_model::embedded_with("truck-launch", &overrides).unwrap();
/// assert_eq!(model.system.inputs[2].distribution.describe(), "normal(mean=150, std=30)");
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Overrides {
    origin: String,
    settings: Vec<(Target, f64)>,
    /// Input tables of a params file that set nothing: their names are still checked.
    empty_tables: Vec<String>,
}

impl Default for Overrides {
    fn default() -> Self {
        Self::new()
    }
}

/// The `[time]` values that can be overridden.
pub const TIME_OVERRIDES: &[&str] = &["t_end", "dt", "record_every"];

impl Overrides {
    /// No overrides; errors name their origin `overrides` (see [`Overrides::with_origin`]).
    pub fn new() -> Self {
        Self {
            origin: "overrides".to_string(),
            settings: Vec::new(),
            empty_tables: Vec::new(),
        }
    }

    /// Names the origin of these overrides in errors (e.g. a params file's path, or
    /// `command line`).
    pub fn with_origin(mut self, origin: impl Into<String>) -> Self {
        self.origin = origin.into();
        self
    }

    /// Where these overrides come from, as errors name it.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Whether there is nothing to override.
    pub fn is_empty(&self) -> bool {
        self.settings.is_empty()
    }

    /// Number of overrides.
    pub fn len(&self) -> usize {
        self.settings.len()
    }

    fn set(mut self, target: Target, value: f64) -> Self {
        match self.settings.iter_mut().find(|(t, _)| *t == target) {
            Some(slot) => slot.1 = value,
            None => self.settings.push((target, value)),
        }
        self
    }

    /// Sets the constant `name` (of `[constants]`) to `value`.
    pub fn constant(self, name: impl Into<String>, value: f64) -> Self {
        self.set(Target::Constant(name.into()), value)
    }

    /// Sets the distribution parameter `key` (e.g. `mean`, `std`, `low`) of the input `name`.
    pub fn input(self, name: impl Into<String>, key: impl Into<String>, value: f64) -> Self {
        self.set(
            Target::Input {
                name: name.into(),
                key: key.into(),
            },
            value,
        )
    }

    /// Sets the `[time]` value `key`: `t_end`, `dt` or `record_every`.
    pub fn time(self, key: impl Into<String>, value: f64) -> Self {
        self.set(Target::Time(key.into()), value)
    }

    /// Reads overrides from the text of a params file; `origin` names it in errors.
    ///
    /// Top-level `NAME = number` sets a constant, or, if the model has no constant of that
    /// name, the `[time]` value `t_end`, `dt` or `record_every`; a table `[NAME]` sets the
    /// distribution parameters of the input `NAME`. Values must be numbers (integers or
    /// floats, finite); names are checked against the model when it is compiled.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ModelError> {
        let error = |location: Location, kind: ModelErrorKind| ModelError {
            file: origin.to_string(),
            location,
            kind,
        };
        let root: toml::Table = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map_or((1, 1), |s| crate::model::line_column(text, s.start));
            error(
                Location::table(Table::File),
                ModelErrorKind::TomlSyntax {
                    line,
                    column,
                    message: e.message().to_string(),
                },
            )
        })?;
        let number = |value: &toml::Value, label: String, expected: &'static str| {
            let location = Location::key(Table::Overrides, label);
            match value {
                toml::Value::Integer(i) => Ok(*i as f64),
                toml::Value::Float(f) if f.is_finite() => Ok(*f),
                toml::Value::Float(f) => {
                    Err(error(location, ModelErrorKind::NotFinite { value: *f }))
                }
                other => Err(error(
                    location,
                    ModelErrorKind::WrongType {
                        expected,
                        found: crate::model::type_name(other),
                    },
                )),
            }
        };
        let mut out = Overrides::new().with_origin(origin);
        for (name, value) in &root {
            match value {
                toml::Value::Table(table) => {
                    if table.is_empty() {
                        out.empty_tables.push(name.clone());
                    }
                    for (key, value) in table {
                        let target = Target::Input {
                            name: name.clone(),
                            key: key.clone(),
                        };
                        let v = number(value, target.label(), "a number")?;
                        out = out.set(target, v);
                    }
                }
                other => {
                    let v = number(
                        other,
                        name.clone(),
                        "a number (a constant or a [time] value) or a table (an input's \
                         distribution parameters)",
                    )?;
                    out = out.set(Target::Name(name.clone()), v);
                }
            }
        }
        Ok(out)
    }

    /// Reads overrides from a params file (see [`Overrides::from_toml_str`]); errors name the
    /// file by its path.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let label = path.as_ref().display().to_string();
        // Regular files of at most 16 MiB, read through a limit (as model files).
        let text = crate::read_file(path.as_ref())?;
        Self::from_toml_str(&text, &label)
    }
}

/// What kind of value an override set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum OverrideKind {
    /// A `[constants]` entry.
    Constant,
    /// A distribution parameter of an `[[input]]`.
    Input,
    /// A `[time]` value.
    Time,
}

/// One override as applied to a model: what was set, the value the model file gave and the
/// new value. Serializes (e.g. into a run's `summary.json`) as
/// `{"kind": "constant", "name": "I_e", "old": 0.3, "new": 0.32}`, with `old_expression` when
/// the file gave an expression.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AppliedOverride {
    /// Constant, input parameter or `[time]` value.
    pub kind: OverrideKind,
    /// The constant's name, `input.key` (e.g. `u1.std`), or the `[time]` key.
    pub name: String,
    /// The value in the model file, without any overrides.
    pub old: f64,
    /// The file's expression for it, where it gave one rather than a number.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub old_expression: Option<String>,
    /// The value set.
    pub new: f64,
}

/// A `[time]` value that can be overridden.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum TimeKey {
    TEnd,
    Dt,
    RecordEvery,
}

impl TimeKey {
    fn from_name(name: &str) -> Option<TimeKey> {
        match name {
            "t_end" => Some(TimeKey::TEnd),
            "dt" => Some(TimeKey::Dt),
            "record_every" => Some(TimeKey::RecordEvery),
            _ => None,
        }
    }
}

/// What an override was resolved to in the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Resolved {
    /// The constant of that index.
    Constant(usize),
    /// Input index, parameter index.
    Input(usize, usize),
    Time(TimeKey),
}

/// Overrides resolved against a model: the values to use, in the order given.
pub(crate) struct Plan {
    pub origin: String,
    pub entries: Vec<(Resolved, f64, String)>,
}

impl Plan {
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    pub fn get(&self, what: Resolved) -> Option<f64> {
        self.entries
            .iter()
            .find(|(r, _, _)| *r == what)
            .map(|&(_, v, _)| v)
    }

    /// The label (`u1.std`) of an override, for errors.
    pub fn label(&self, what: Resolved) -> Option<&str> {
        self.entries
            .iter()
            .find(|(r, _, _)| *r == what)
            .map(|(_, _, l)| l.as_str())
    }

    /// An error located at override `label`, naming the overrides' origin.
    pub fn error(&self, label: &str, kind: ModelErrorKind) -> ModelError {
        ModelError {
            file: self.origin.clone(),
            location: Location::key(Table::Overrides, label),
            kind,
        }
    }
}

/// What the model offers to override.
pub(crate) struct ModelNames<'a> {
    /// The model file's label.
    pub file: &'a str,
    pub symbols: &'a HashMap<String, Symbol>,
    /// Per input: name, distribution name, parameter keys in file order.
    pub inputs: Vec<(&'a str, &'a str, &'static [&'static str])>,
}

/// Edit distance of two short names, for suggestions.
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut previous = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitute = previous + usize::from(ca != cb);
            previous = row[j + 1];
            row[j + 1] = substitute.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

impl ModelNames<'_> {
    fn role(&self, name: &str) -> Option<Symbol> {
        self.symbols.get(name).copied()
    }

    /// ` (did you mean "I_e"?)` for the closest name of that role, if close.
    fn suggestion(&self, name: &str, role: NameRole) -> String {
        let best = self
            .symbols
            .iter()
            .filter(|(_, s)| s.role == role)
            .map(|(n, _)| (distance(name, n), n))
            .min();
        match best {
            Some((d, n)) if d <= 2 && d < name.chars().count() => {
                format!(" (did you mean \"{n}\"?)")
            }
            _ => String::new(),
        }
    }

    /// Why `name` is not a constant, where the model knows it otherwise.
    fn not_a_constant_note(&self, name: &str) -> String {
        match self.role(name).map(|s| s.role) {
            Some(NameRole::Input) => format!(
                " (it is an input: set its distribution parameters, as in a table [{name}])"
            ),
            Some(role) => format!(
                " (it is {}: only constants, input distribution parameters and [time] values \
                 can be overridden)",
                role.with_article()
            ),
            None if TimeKey::from_name(name).is_some() => {
                " (it is a [time] value: set it as one)".to_string()
            }
            None if crate::expr::RESERVED_NAMES.contains(&name) => {
                " (it is a predefined name)".to_string()
            }
            None => self.suggestion(name, NameRole::Constant),
        }
    }

    fn unknown_constant(&self, name: &str, or_time: bool) -> ModelErrorKind {
        let mut note = String::new();
        if or_time {
            note.push_str(", nor a [time] value (");
            note.push_str(&TIME_OVERRIDES.join(", "));
            note.push(')');
        }
        note.push_str(&self.not_a_constant_note(name));
        ModelErrorKind::UnknownConstant {
            name: name.to_string(),
            model: self.file.to_string(),
            note,
        }
    }

    /// The index of the input `name`, or why there is none.
    fn input(&self, name: &str) -> Result<usize, ModelErrorKind> {
        match self.role(name) {
            Some(Symbol {
                role: NameRole::Input,
                index,
            }) => Ok(index),
            other => Err(ModelErrorKind::UnknownInput {
                name: name.to_string(),
                model: self.file.to_string(),
                note: match other.map(|s| s.role) {
                    Some(NameRole::Constant) => {
                        format!(" (it is a constant: set it as {name} = number)")
                    }
                    Some(role) => format!(" (it is {})", role.with_article()),
                    None => self.suggestion(name, NameRole::Input),
                },
            }),
        }
    }

    fn constant(&self, name: &str) -> Option<usize> {
        self.role(name)
            .filter(|s| s.role == NameRole::Constant)
            .map(|s| s.index)
    }
}

/// Resolves every override against the model, or the first that names nothing in it.
pub(crate) fn resolve(overrides: &Overrides, names: &ModelNames) -> Result<Plan, ModelError> {
    let mut plan = Plan {
        origin: overrides.origin.clone(),
        entries: Vec::with_capacity(overrides.settings.len()),
    };
    for (target, value) in &overrides.settings {
        let label = target.label();
        let value = *value;
        if !value.is_finite() {
            return Err(plan.error(&label, ModelErrorKind::NotFinite { value }));
        }
        let resolved = match target {
            Target::Name(name) => match (names.constant(name), TimeKey::from_name(name)) {
                (Some(_), Some(_)) => {
                    return Err(plan.error(
                        &label,
                        ModelErrorKind::AmbiguousOverride {
                            name: name.clone(),
                            model: names.file.to_string(),
                        },
                    ));
                }
                (Some(i), None) => Resolved::Constant(i),
                (None, Some(key)) => Resolved::Time(key),
                (None, None) => return Err(plan.error(&label, names.unknown_constant(name, true))),
            },
            Target::Constant(name) => match names.constant(name) {
                Some(i) => Resolved::Constant(i),
                None => return Err(plan.error(&label, names.unknown_constant(name, false))),
            },
            Target::Input { name, key } => {
                let index = names.input(name).map_err(|kind| plan.error(&label, kind))?;
                let (_, distribution, keys) = names.inputs[index];
                match keys.iter().position(|k| k == key) {
                    Some(j) => Resolved::Input(index, j),
                    None => {
                        return Err(plan.error(
                            &label,
                            ModelErrorKind::UnknownParameter {
                                input: name.clone(),
                                distribution: distribution.to_string(),
                                key: key.clone(),
                                allowed: keys,
                            },
                        ));
                    }
                }
            }
            Target::Time(key) => match TimeKey::from_name(key) {
                Some(k) => Resolved::Time(k),
                None => {
                    return Err(plan.error(
                        &label,
                        ModelErrorKind::UnknownTimeValue {
                            key: key.clone(),
                            allowed: TIME_OVERRIDES,
                        },
                    ));
                }
            },
        };
        if resolved == Resolved::Time(TimeKey::RecordEvery)
            && !(value >= 1.0 && value.fract() == 0.0 && value <= u32::MAX as f64)
        {
            return Err(plan.error(&label, ModelErrorKind::NotAPositiveInteger { value }));
        }
        if let Some(first) = plan.label(resolved) {
            return Err(plan.error(
                &label,
                ModelErrorKind::DuplicateOverride {
                    first: first.to_string(),
                },
            ));
        }
        plan.entries.push((resolved, value, label));
    }
    for name in &overrides.empty_tables {
        names.input(name).map_err(|kind| plan.error(name, kind))?;
    }
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::distance;

    #[test]
    fn edit_distance() {
        assert_eq!(distance("I_e", "I_e"), 0);
        assert_eq!(distance("I_ee", "I_e"), 1);
        assert_eq!(distance("Ie", "I_e"), 1);
        assert_eq!(distance("u2", "u1"), 1);
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("kitten", "sitting"), 3);
    }
}
