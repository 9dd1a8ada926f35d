//! Threshold conditions on one output: `"y > 3.2"`, `"tau_s >= 5000"`, `"T < -4e2"`.
//!
//! The text is `NAME OP NUMBER` with OP one of `>`, `>=`, `<`, `<=` (spaces optional). For a
//! continuous output P(y ≥ c) = P(y > c), so `>=` reads as [`Relation::Greater`] and `<=` as
//! [`Relation::Less`]; on sampled values `Greater` counts y > c and `Less` counts y < c.
//!
//! ```
//! use gpcsim::surrogate::{Condition, Relation};
//! let c: Condition = "tau_s >= 5000".parse().unwrap();
//! assert_eq!((c.output.as_str(), c.relation, c.threshold), ("tau_s", Relation::Greater, 5000.0));
//! assert!(c.holds(5000.5) && !c.holds(4999.0));
//! assert_eq!(c.to_string(), "tau_s > 5000");
//! assert!("y = 3".parse::<Condition>().is_err());
//! ```

use std::str::FromStr;

/// Which side of the threshold counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// y > c (also written `>=`).
    Greater,
    /// y < c (also written `<=`).
    Less,
}

/// An event `output relation threshold`, e.g. y > 3.2.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// The output (or state) name.
    pub output: String,
    /// Which side counts.
    pub relation: Relation,
    /// The threshold c.
    pub threshold: f64,
}

impl Condition {
    /// Whether the value `y` satisfies the condition.
    pub fn holds(&self, y: f64) -> bool {
        match self.relation {
            Relation::Greater => y > self.threshold,
            Relation::Less => y < self.threshold,
        }
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let op = match self.relation {
            Relation::Greater => ">",
            Relation::Less => "<",
        };
        write!(f, "{} {op} {}", self.output, self.threshold)
    }
}

impl serde::Serialize for Condition {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

/// Why a condition text was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConditionError {
    /// No comparison operator.
    #[error("condition \"{text}\" has no comparison: write e.g. \"y > 3.2\" (>, >=, <, <=)")]
    NoOperator {
        /// The text given.
        text: String,
    },
    /// Nothing before the operator, or a name that is not one word.
    #[error("condition \"{text}\": \"{name}\" is not an output name")]
    BadName {
        /// The text given.
        text: String,
        /// What stood before the operator.
        name: String,
    },
    /// The threshold is not a finite number.
    #[error("condition \"{text}\": threshold \"{threshold}\" is not a finite number")]
    BadThreshold {
        /// The text given.
        text: String,
        /// What stood after the operator.
        threshold: String,
    },
}

impl FromStr for Condition {
    type Err = ConditionError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let at = text
            .find(['<', '>'])
            .ok_or_else(|| ConditionError::NoOperator {
                text: text.to_string(),
            })?;
        let relation = if text[at..].starts_with('>') {
            Relation::Greater
        } else {
            Relation::Less
        };
        let rest = &text[at + 1..];
        let rest = rest.strip_prefix('=').unwrap_or(rest);
        let name = text[..at].trim();
        if name.is_empty() || name.contains(char::is_whitespace) || name.contains(['<', '>', '=']) {
            return Err(ConditionError::BadName {
                text: text.to_string(),
                name: name.to_string(),
            });
        }
        let threshold_text = rest.trim();
        let threshold = threshold_text
            .parse::<f64>()
            .ok()
            .filter(|t| t.is_finite())
            .ok_or_else(|| ConditionError::BadThreshold {
                text: text.to_string(),
                threshold: threshold_text.to_string(),
            })?;
        Ok(Self {
            output: name.to_string(),
            relation,
            threshold,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_all_operators() {
        for (text, relation, c) in [
            ("y>3.2", Relation::Greater, 3.2),
            ("y >= -1e3", Relation::Greater, -1000.0),
            ("  y< 0 ", Relation::Less, 0.0),
            ("y <= 7", Relation::Less, 7.0),
        ] {
            let cond: Condition = text.parse().unwrap();
            assert_eq!(
                (cond.output.as_str(), cond.relation, cond.threshold),
                ("y", relation, c)
            );
        }
    }

    #[test]
    fn refuses_bad_text() {
        for text in [
            "y = 3", "> 3", "a b > 3", "y > x", "y > inf", "y >> 3", "y > 3 4", "y <> 3",
        ] {
            assert!(text.parse::<Condition>().is_err(), "{text}");
        }
    }
}
