//! One test per error kind: the message is one line and names the file, the table or key, and
//! for an expression the column.

use gpcsim::distribution::DistributionError;
use gpcsim::system::TimeGridError;
use gpcsim_model::expr::ExprErrorKind;
use gpcsim_model::{
    Context, ExpressionProblem, ModelError, ModelErrorKind, NameRole, Table, parse,
};

const FILE: &str = "models/bad.toml";

const BASE: &str = r#"
name = "decay"

[time]
t_end = 1.0
dt = 0.1
method = "euler"

[constants]
y0 = 1.0

[[input]]
name = "k"
distribution = "uniform"
low = 0.0
high = 1.0

[let]
s = "1.0"

[[state]]
name = "y"
initial = "y0"
rate = "-k*y*s"
"#;

/// `BASE` with `from` replaced by `to` (which must occur).
fn with(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "{from:?} not in the base model");
    BASE.replacen(from, to, 1)
}

fn error(text: &str) -> ModelError {
    let e = match parse(text, FILE) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    };
    let message = e.to_string();
    assert!(!message.contains('\n'), "one line: {message}");
    assert!(message.starts_with("models/bad.toml: "), "{message}");
    e
}

/// Asserts the message contains every part.
fn mentions(e: &ModelError, parts: &[&str]) {
    let message = e.to_string();
    for part in parts {
        assert!(message.contains(part), "{message:?} lacks {part:?}");
    }
}

fn problem(e: &ModelError) -> (&ExpressionProblem, usize) {
    match &e.kind {
        ModelErrorKind::Expression {
            problem, column, ..
        } => (problem, *column),
        other => panic!("not an expression error: {other:?}"),
    }
}

#[test]
fn base_model_compiles() {
    let model = parse(BASE, FILE).unwrap();
    assert_eq!(model.name, "decay");
    assert_eq!(model.system.rates[0].terms.len(), 1);
}

#[test]
fn unknown_name() {
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "-kk*y""#));
    assert_eq!(
        e.to_string(),
        r#"models/bad.toml: [[state]] "y" key rate: unknown name "kk" at column 2 of "-kk*y""#
    );
    assert_eq!(
        problem(&e),
        (&ExpressionProblem::UnknownName { name: "kk".into() }, 2)
    );
    // In a let, the error names the let.
    let e = error(&with(r#"s = "1.0""#, r#"s = "2*(1 + zz)""#));
    mentions(
        &e,
        &[
            "[let] key s",
            "unknown name \"zz\"",
            "column 8",
            "\"2*(1 + zz)\"",
        ],
    );
}

#[test]
fn syntax_errors() {
    let cases: [(&str, ExprErrorKind, usize); 5] = [
        (
            "-k*/y",
            ExprErrorKind::UnexpectedToken {
                found: "'/'".into(),
                expected: "a number, a name or '('",
            },
            4,
        ),
        ("(-k*y", ExprErrorKind::UnclosedParenthesis, 1),
        ("-k*y)", ExprErrorKind::UnmatchedParenthesis, 5),
        (
            "-k*y y",
            ExprErrorKind::TrailingInput {
                found: "name \"y\"".into(),
            },
            6,
        ),
        ("", ExprErrorKind::Empty, 1),
    ];
    for (text, kind, column) in cases {
        let e = error(&with(r#"rate = "-k*y*s""#, &format!("rate = \"{text}\"")));
        assert_eq!(
            problem(&e),
            (&ExpressionProblem::Syntax(kind), column),
            "{e}"
        );
        mentions(
            &e,
            &[
                "[[state]] \"y\" key rate",
                &format!("at column {column} of \"{text}\""),
            ],
        );
    }
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "-k*y)""#));
    mentions(&e, &["unbalanced parentheses"]);
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "-k*y y""#));
    mentions(&e, &["trailing input"]);
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "  ""#));
    mentions(&e, &["empty expression"]);
}

#[test]
fn let_cycle_names_the_cycle() {
    let e = error(&with(
        r#"s = "1.0""#,
        "s = \"a\"\na = \"2*b + y\"\nb = \"exp(s)\"",
    ));
    assert_eq!(
        e.kind,
        ModelErrorKind::LetCycle {
            cycle: vec!["s".into(), "a".into(), "b".into(), "s".into()]
        }
    );
    mentions(&e, &["[let] key s", "s -> a -> b -> s"]);
    let e = error(&with(r#"s = "1.0""#, r#"s = "s + 1""#));
    mentions(&e, &["s -> s"]);
}

#[test]
fn lets_may_come_in_any_order() {
    let model = parse(&with(r#"s = "1.0""#, "s = \"a*2\"\na = \"k\""), FILE).unwrap();
    let rate = &model.system.rates[0];
    // -k*y*(2k) = -2 k^2 y.
    assert_eq!(
        rate.eval(&model.system.time_functions, 0.0, 0, &[3.0], &[2.0]),
        -36.0
    );
}

#[test]
fn state_without_rate() {
    let e = error(&with("rate = \"-k*y*s\"\n", ""));
    assert_eq!(e.kind, ModelErrorKind::MissingKey { key: "rate" });
    assert_eq!(
        e.to_string(),
        r#"models/bad.toml: [[state]] "y": missing key rate"#
    );
}

#[test]
fn non_integer_exponent_of_uncertain_quantity() {
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "-k*y^0.5""#));
    assert_eq!(
        problem(&e),
        (
            &ExpressionProblem::NonIntegerExponent {
                exponent: Some(0.5)
            },
            5
        )
    );
    mentions(&e, &["key rate", "constant integer", "column 5"]);
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "y^k""#));
    assert_eq!(
        problem(&e),
        (&ExpressionProblem::NonIntegerExponent { exponent: None }, 2)
    );
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "(y + 1)^t""#));
    assert_eq!(problem(&e).1, 8);
    // Allowed: deterministic bases with any exponent, constant integer exponents.
    for ok in ["t^0.5*y", "2^k*y", "y^(1+1)", "y^-2", "(k*y)^3", "s^0.5*y"] {
        parse(
            &with(r#"rate = "-k*y*s""#, &format!("rate = \"{ok}\"")),
            FILE,
        )
        .unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
}

#[test]
fn exponent_too_large() {
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "y^101""#));
    assert!(matches!(
        problem(&e),
        (ExpressionProblem::ExponentTooLarge { limit: 100, .. }, 2)
    ));
}

#[test]
fn expansion_limits() {
    let e = error(&with(
        r#"rate = "-k*y*s""#,
        r#"rate = "(y + k + t + 1)^60""#,
    ));
    assert!(
        matches!(problem(&e), (ExpressionProblem::TooManyTerms { .. }, 16)),
        "{e}"
    );
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "((y + 1)^100)^100""#));
    assert!(
        matches!(problem(&e), (ExpressionProblem::DegreeTooHigh { .. }, 14)),
        "{e}"
    );
}

#[test]
fn invalid_distribution_parameters() {
    let e = error(&with("low = 0.0", "low = 2.0"));
    assert_eq!(
        e.kind,
        ModelErrorKind::Distribution {
            error: DistributionError::EmptyInterval {
                low: 2.0,
                high: 1.0
            }
        }
    );
    mentions(&e, &["[[input]] \"k\"", "low must be < high"]);
    let e = error(&with(
        "distribution = \"uniform\"\nlow = 0.0\nhigh = 1.0",
        "distribution = \"normal\"\nmean = \"y0\"\nstd = \"y0 - 1\"",
    ));
    mentions(&e, &["standard deviation must be > 0"]);
}

#[test]
fn distribution_parameters_may_use_constants() {
    let model = parse(&with("high = 1.0", "high = \"2*y0 + 1\""), FILE).unwrap();
    assert_eq!(
        model.system.inputs[0].distribution.describe(),
        "uniform(low=0, high=3)"
    );
    let e = error(&with("high = 1.0", "high = \"k\""));
    assert_eq!(
        problem(&e),
        (
            &ExpressionProblem::NotAllowed {
                name: "k".into(),
                role: NameRole::Input,
                context: Context::Parameter
            },
            1
        )
    );
    mentions(
        &e,
        &["[[input]] \"k\" key high", "input \"k\" is not allowed"],
    );
}

#[test]
fn unknown_distribution() {
    let e = error(&with(
        r#"distribution = "uniform""#,
        r#"distribution = "cauchy""#,
    ));
    assert_eq!(
        e.kind,
        ModelErrorKind::UnknownDistribution {
            name: "cauchy".into()
        }
    );
    mentions(&e, &["[[input]] \"k\" key distribution", "cauchy"]);
}

#[test]
fn method_defaults_to_euler() {
    let m = gpcsim_model::parse(&with("method = \"euler\"\n", ""), "m.toml").unwrap();
    assert_eq!(m.settings.integrator, gpcsim::integrate::Integrator::Euler);
    // Every integrator of the engine is selectable by its name.
    for integrator in gpcsim::integrate::Integrator::ALL {
        let text = with(
            "method = \"euler\"",
            &format!("method = \"{}\"", integrator.name()),
        );
        let m = gpcsim_model::parse(&text, "m.toml").unwrap();
        assert_eq!(m.settings.integrator, integrator);
    }
}

#[test]
fn missing_keys() {
    let cases = [
        ("high = 1.0\n", "", "[[input]] \"k\": missing key high"),
        ("name = \"k\"\n", "", "[[input]] #1: missing key name"),
        (
            "initial = \"y0\"\n",
            "",
            "[[state]] \"y\": missing key initial",
        ),
        ("dt = 0.1\n", "", "[time]: missing key dt"),
        ("name = \"decay\"\n", "", "top level: missing key name"),
        (
            "[time]\n",
            "[timing]\n",
            "top level: unknown key \"timing\"",
        ),
    ];
    for (from, to, expected) in cases {
        let e = error(&with(from, to));
        mentions(&e, &[expected]);
    }
}

#[test]
fn unknown_keys_in_every_table() {
    let cases = [
        (
            "name = \"decay\"",
            "name = \"decay\"\nnmae = 1",
            Table::Root,
            "nmae",
        ),
        ("dt = 0.1", "dt = 0.1\ndtt = 0.1", Table::Time, "dtt"),
        (
            "high = 1.0",
            "high = 1.0\nmean = 0.5",
            Table::Input {
                index: 0,
                name: Some("k".into()),
            },
            "mean",
        ),
        (
            "rate = \"-k*y*s\"",
            "rate = \"-k*y*s\"\nrat = \"1\"",
            Table::State {
                index: 0,
                name: Some("y".into()),
            },
            "rat",
        ),
    ];
    for (from, to, table, key) in cases {
        let e = error(&with(from, to));
        assert_eq!(e.location.table, table);
        assert!(
            matches!(&e.kind, ModelErrorKind::UnknownKey { key: k, .. } if k == key),
            "{e}"
        );
        mentions(&e, &[&format!("unknown key \"{key}\""), "allowed:"]);
    }
}

#[test]
fn wrong_types() {
    let e = error(&with(r#"rate = "-k*y*s""#, "rate = true"));
    assert_eq!(
        e.kind,
        ModelErrorKind::WrongType {
            expected: "a number or a string expression",
            found: "a boolean"
        }
    );
    mentions(&e, &["[[state]] \"y\" key rate"]);
    let text = BASE.replacen("[constants]\ny0 = 1.0\n", "", 1).replacen(
        "name = \"decay\"",
        "name = \"decay\"\nconstants = 3",
        1,
    );
    let e = error(&text);
    mentions(&e, &["top level key constants", "expected a table"]);
    let e = error(&with(r#"name = "decay""#, "name = 3"));
    mentions(
        &e,
        &["top level key name", "expected a string, found an integer"],
    );
    let e = error(&with("y0 = 1.0", "y0 = nan"));
    assert_eq!(e.kind.to_string(), "value NaN is not a finite number");
    mentions(&e, &["[constants] key y0"]);
}

#[test]
fn duplicate_names() {
    let e = error(&with("y0 = 1.0", "y0 = 1.0\nk = 2.0"));
    assert_eq!(
        e.kind,
        ModelErrorKind::DuplicateName {
            name: "k".into(),
            first: NameRole::Constant
        }
    );
    mentions(
        &e,
        &["[[input]] \"k\" key name", "already used by a constant"],
    );
    let e = error(&with(r#"s = "1.0""#, "s = \"1.0\"\ny = \"2\""));
    mentions(&e, &["[[state]] \"y\" key name", "already used by a let"]);
    let e = error(&with(
        "[let]",
        "[[input]]\nname = \"k\"\ndistribution = \"normal\"\nmean = 0\nstd = 1\n[let]",
    ));
    mentions(
        &e,
        &["[[input]] \"k\" key name", "already used by an input"],
    );
}

#[test]
fn reserved_and_invalid_names() {
    for (from, to, name) in [
        ("y0 = 1.0", "t = 1.0", "t"),
        (r#"s = "1.0""#, r#"exp = "1.0""#, "exp"),
        (r#"name = "y""#, r#"name = "step""#, "step"),
        (r#"name = "k""#, r#"name = "t""#, "t"),
    ] {
        let e = error(&with(from, to));
        assert_eq!(e.kind, ModelErrorKind::ReservedName { name: name.into() });
        mentions(&e, &[&format!("name \"{name}\" is reserved")]);
    }
    let e = error(&with("y0 = 1.0", "\"y 0\" = 1.0"));
    assert_eq!(e.kind, ModelErrorKind::InvalidName { name: "y 0".into() });
    mentions(&e, &["[constants] key y 0"]);
    let e = error(&with(r#"name = "decay""#, r#"name = "../decay""#));
    assert!(matches!(e.kind, ModelErrorKind::InvalidModelName { .. }));
}

#[test]
fn wrong_number_of_function_arguments() {
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "-k*max(y)""#));
    assert!(matches!(
        problem(&e),
        (
            ExpressionProblem::Syntax(ExprErrorKind::WrongArgumentCount {
                expected: 2,
                found: 1,
                ..
            }),
            4
        )
    ));
    mentions(&e, &["function max takes 2 argument(s), got 1", "column 4"]);
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "sin(y, k)""#));
    mentions(&e, &["function sin takes 1 argument(s), got 2", "column 1"]);
}

#[test]
fn initial_value_may_not_use_states_or_time() {
    let e = error(&with(r#"initial = "y0""#, r#"initial = "2*y""#));
    assert_eq!(
        problem(&e),
        (
            &ExpressionProblem::NotAllowed {
                name: "y".into(),
                role: NameRole::State,
                context: Context::Initial
            },
            3
        )
    );
    mentions(
        &e,
        &[
            "[[state]] \"y\" key initial",
            "state \"y\" is not allowed in an initial value",
            "column 3",
        ],
    );
    let e = error(&with(r#"initial = "y0""#, r#"initial = "y0 + t""#));
    mentions(
        &e,
        &["time \"t\" is not allowed in an initial value", "column 6"],
    );
    let e = error(&with(r#"initial = "y0""#, r#"initial = "s""#));
    mentions(&e, &["let \"s\" is not allowed in an initial value"]);
    // Inputs are fine.
    let model = parse(
        &with(r#"initial = "y0""#, r#"initial = "y0 + exp(k)""#),
        FILE,
    )
    .unwrap();
    assert_eq!(gpcsim_model::Model::constant(&model, "y0"), Some(1.0));
    let mut y = [0.0];
    model.system.initial_values(&[0.5], &mut y);
    assert_eq!(y[0], 1.0 + 0.5f64.exp());
}

#[test]
fn constants_use_earlier_constants_only() {
    let e = error(&with("y0 = 1.0", "y0 = \"z + 1\"\nz = 2.0"));
    assert_eq!(
        problem(&e),
        (
            &ExpressionProblem::UsedBeforeDefinition { name: "z".into() },
            1
        )
    );
    mentions(&e, &["[constants] key y0", "used before its definition"]);
    let e = error(&with("y0 = 1.0", "y0 = \"2*k\""));
    mentions(
        &e,
        &["input \"k\" is not allowed in a constant", "column 3"],
    );
    let e = error(&with("y0 = 1.0", "y0 = \"log(0)\""));
    assert_eq!(
        problem(&e),
        (
            &ExpressionProblem::NotFinite {
                value: f64::NEG_INFINITY
            },
            1
        )
    );
    let e = error(&with("y0 = 1.0", "y0 = \"1/(2 - 2)\""));
    assert_eq!(problem(&e), (&ExpressionProblem::DivisionByZero, 2));
}

#[test]
fn bad_time_grid() {
    let e = error(&with("dt = 0.1", "dt = 0.3"));
    assert!(matches!(
        e.kind,
        ModelErrorKind::TimeGrid {
            error: TimeGridError::NotWholeSteps { .. }
        }
    ));
    mentions(&e, &["[time] key dt", "whole number of steps"]);
    let e = error(&with("dt = 0.1", "dt = -0.1"));
    mentions(&e, &["[time] key dt", "must be finite and > 0"]);
    let e = error(&with("t_end = 1.0", "t_end = 0"));
    mentions(&e, &["[time] key t_end"]);
    let e = error(&with("dt = 0.1", "dt = 0.1\nrecord_every = 0"));
    mentions(
        &e,
        &[
            "[time] key record_every",
            "record_every must be a positive integer, got 0",
        ],
    );
    let e = error(&with("dt = 0.1", "dt = 0.1\nrecord_every = -3"));
    assert_eq!(e.kind, ModelErrorKind::InvalidRecordEvery { value: -3 });
    let e = error(&with(r#"method = "euler""#, r#"method = "rk5""#));
    mentions(
        &e,
        &[
            "[time] key method",
            "unknown method \"rk5\"",
            "euler, heun, rk4",
        ],
    );
    // Expressions of constants are allowed in [time].
    let model = parse(&with("dt = 0.1", "dt = \"y0/20\""), FILE).unwrap();
    assert_eq!(model.system.grid.steps(), 20);
}

#[test]
fn no_states() {
    let i = BASE.find("[[state]]").unwrap();
    let e = error(&BASE[..i]);
    assert_eq!(e.kind, ModelErrorKind::NoStates);
    mentions(&e, &["no states"]);
}

#[test]
fn toml_syntax_error() {
    let e = error(&with("dt = 0.1", "dt = = 0.1"));
    let ModelErrorKind::TomlSyntax { line, .. } = e.kind else {
        panic!("{e}")
    };
    assert_eq!(line, 6);
    mentions(&e, &["TOML syntax error at line 6"]);
    let e = error(&with("y0 = 1.0", "y0 = 1.0\ny0 = 2.0"));
    assert!(matches!(e.kind, ModelErrorKind::TomlSyntax { .. }), "{e}");
}

#[test]
fn division_by_constant_zero() {
    let e = error(&with(r#"rate = "-k*y*s""#, r#"rate = "k*y/(y0 - 1)""#));
    assert_eq!(problem(&e), (&ExpressionProblem::DivisionByZero, 4));
}

#[test]
fn unreadable_file() {
    let e = gpcsim_model::load(std::path::Path::new("/nonexistent/model.toml")).unwrap_err();
    assert!(matches!(e.kind, ModelErrorKind::Io { .. }));
    assert!(
        e.to_string()
            .starts_with("/nonexistent/model.toml: cannot read file"),
        "{e}"
    );
}
