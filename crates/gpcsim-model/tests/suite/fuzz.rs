//! Never panic, whatever the input; and compiled expressions agree with direct evaluation.

use gpcsim_model::expr::{self, ExprErrorKind};
use gpcsim_model::{ExpressionProblem, ModelErrorKind, embedded, parse};
use proptest::prelude::*;

const ALPHABET: &str = "[0-9a-z_+\\-*/^().,e ]{0,60}";

/// A model whose rate of `y` (or another slot) is `rate`; names y, z (states), k, u (inputs),
/// a, b (constants), l (let).
fn model_with(rate: &str, initial: &str, let_text: &str) -> String {
    format!(
        r#"
name = "fuzz"
[time]
t_end = 1
dt = 0.5
method = "euler"
[constants]
a = 1.7
b = "a^2"
[[input]]
name = "k"
distribution = "normal"
mean = 1
std = 0.1
[[input]]
name = "u"
distribution = "uniform"
low = 0.5
high = 1.5
[let]
l = {let_text}
[[state]]
name = "y"
initial = {initial}
rate = {rate}
[[state]]
name = "z"
initial = 1
rate = "y"
"#
    )
}

/// A TOML string literal.
fn quoted(text: &str) -> String {
    toml::Value::String(text.to_string()).to_string()
}

fn eval_any_names(text: &str) {
    if let Ok(ast) = expr::parse(text) {
        let _ = ast.eval(&|_| Some(1.3));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(384))]

    #[test]
    fn expression_parser_never_panics_on_arbitrary_text(text in any::<String>()) {
        eval_any_names(&text);
    }

    #[test]
    fn expression_parser_never_panics_on_expression_alphabet(text in ALPHABET) {
        eval_any_names(&text);
    }

    #[test]
    fn loader_never_panics_on_arbitrary_files(text in any::<String>()) {
        let _ = parse(&text, "fuzz.toml");
    }

    #[test]
    fn loader_never_panics_on_expression_alphabet(
        rate in ALPHABET,
        initial in ALPHABET,
        let_text in ALPHABET,
    ) {
        let _ = parse(&model_with(&quoted(&rate), "1", "\"y\""), "fuzz.toml");
        let _ = parse(&model_with("\"y\"", &quoted(&initial), "\"y\""), "fuzz.toml");
        let _ = parse(&model_with("\"l\"", "1", &quoted(&let_text)), "fuzz.toml");
        let _ = parse(&model_with(&quoted(&rate), "1", &quoted(&let_text)), "fuzz.toml");
    }

    #[test]
    fn loader_never_panics_on_arbitrary_expressions(text in any::<String>()) {
        let _ = parse(&model_with(&quoted(&text), "1", "\"y\""), "fuzz.toml");
    }

    #[test]
    fn loader_never_panics_on_mutated_model_files(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<char>(), any::<bool>()), 1..6),
    ) {
        let mut chars: Vec<char> = embedded("truck-launch").unwrap().chars().collect();
        for (at, c, insert) in edits {
            let i = at.index(chars.len());
            if insert {
                chars.insert(i, c);
            } else {
                chars.remove(i);
            }
        }
        let text: String = chars.into_iter().collect();
        if let Err(e) = parse(&text, "mutated.toml") {
            prop_assert!(!e.to_string().contains('\n'), "{}", e);
        }
    }
}

#[test]
fn deep_nesting_in_files_is_an_error() {
    let deep = format!("{}y{}", "(".repeat(10_000), ")".repeat(10_000));
    let e = parse(&model_with(&quoted(&deep), "1", "\"y\""), "deep.toml").unwrap_err();
    assert!(
        matches!(
            e.kind,
            ModelErrorKind::Expression {
                problem: ExpressionProblem::Syntax(ExprErrorKind::TooDeep { .. }),
                ..
            }
        ),
        "{e}"
    );
    // TOML's own nesting (arrays, inline tables) is bounded by the toml crate.
    for text in [
        format!("a = {}", "[".repeat(10_000)),
        format!("a = {}1{}", "[".repeat(10_000), "]".repeat(10_000)),
        format!("a = {}", "{b = ".repeat(10_000)),
    ] {
        assert!(parse(&text, "deep.toml").is_err());
    }
}

#[test]
fn lets_chained_deeply_are_bounded() {
    // A chain of lets, each twice the previous: evaluation work doubles per level, so the
    // size limit must stop it, not the stack or the clock.
    let mut lets = String::from("l0 = \"sin(t)\"\n");
    for i in 1..40 {
        lets.push_str(&format!(
            "l{i} = \"l{}*l{} + sin(l{})\"\n",
            i - 1,
            i - 1,
            i - 1
        ));
    }
    let text = format!(
        "name = \"chain\"\n[time]\nt_end = 1\ndt = 1\nmethod = \"euler\"\n[let]\n{lets}[[state]]\nname = \"y\"\ninitial = 0\nrate = \"l39*y\"\n"
    );
    let e = parse(&text, "chain.toml").unwrap_err();
    assert!(
        matches!(
            &e.kind,
            ModelErrorKind::Expression {
                problem: ExpressionProblem::TooLarge { .. },
                ..
            }
        ),
        "{e}"
    );
}

/// Random well-formed expressions over y, z (states), k, u (inputs), t, k_step, dt and a
/// (constant).
fn expression() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        Just("y".to_string()),
        Just("z".to_string()),
        Just("k".to_string()),
        Just("u".to_string()),
        Just("t".to_string()),
        Just("k_step".to_string()),
        Just("dt".to_string()),
        Just("a".to_string()),
        (1u32..40).prop_map(|n| format!("{}", f64::from(n) / 16.0)),
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("{a} + {b}")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a}) - ({b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("{a} - {b}")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a})*({b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("{a}*{b}")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a})/(2 + ({b})^2)")),
            (inner.clone(), 0u32..4).prop_map(|(a, n)| format!("({a})^{n}")),
            (inner.clone(), 0u32..4).prop_map(|(a, n)| format!("{a}^{n}")),
            inner.clone().prop_map(|a| format!("-({a})")),
            inner.clone().prop_map(|a| format!("-{a}")),
            inner.clone().prop_map(|a| format!("sin({a})")),
            inner.clone().prop_map(|a| format!("tanh({a})")),
            inner.clone().prop_map(|a| format!("exp(cos({a}))")),
            inner.clone().prop_map(|a| format!("step({a} - 1)")),
            inner.clone().prop_map(|a| format!("sqrt(1 + ({a})^2)")),
            inner.clone().prop_map(|a| format!("round(2*({a}))")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("max({a}, {b})")),
            (inner.clone(), inner).prop_map(|(a, b)| format!("min({a}, abs({b}))")),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn compiled_rates_agree_with_direct_evaluation(
        text in expression(),
        y in 0.5f64..1.5,
        z in 0.5f64..1.5,
        k in 0.5f64..1.5,
        u in 0.5f64..1.5,
        t in 0.0f64..1.0,
        step in 0usize..6,
        through_let in any::<bool>(),
    ) {
        let file = if through_let {
            model_with("\"l\"", "1", &quoted(&text))
        } else {
            model_with(&quoted(&text), "1", "\"y\"")
        };
        let model = match parse(&file, "prop.toml") {
            Ok(m) => m,
            Err(e) => {
                let limit = matches!(
                    &e.kind,
                    ModelErrorKind::Expression {
                        problem: ExpressionProblem::TooManyTerms { .. }
                            | ExpressionProblem::DegreeTooHigh { .. },
                        ..
                    }
                );
                prop_assume!(limit, "{}", e);
                return Ok(());
            }
        };
        let s = &model.system;
        // The step index is drawn apart from t: time functions must get it, not t/dt.
        let kf = step as f64;
        let want = expr::evaluate(
            &text,
            &[("y", y), ("z", z), ("k", k), ("u", u), ("t", t), ("k_step", kf), ("dt", 0.5), ("a", 1.7)],
        )
        .unwrap();
        let rate = &s.rates[0];
        let got = rate.eval(&s.time_functions, t, step, &[k, u], &[y, z]);
        // Expansion reorders sums: compare at the scale of the expanded terms.
        let scale: f64 = 1.0 + want.abs()
            + rate.terms.iter().map(|term| {
                let g = term.time_function.map_or(1.0, |i| s.time_functions[i].eval(t, step));
                (term.coefficient * g * term.inputs.eval(&[k, u]) * term.states.eval(&[y, z])).abs()
            }).sum::<f64>()
            + rate.nonpolynomial.iter().map(|h| h.eval(t, step, &[k, u], &[y, z]).abs()).sum::<f64>();
        prop_assert!(
            (got - want).abs() <= 1e-11 * scale,
            "{}: compiled {} direct {} (scale {})", text, got, want, scale
        );
    }
}

#[test]
fn multiplying_out_has_a_total_budget() {
    // Each product below is well within the per-expression limits; together they are not.
    let mut lets = String::from("p = \"(y + z + k + u + 1)^6\"\n");
    // 60 products of 210 x 210 terms: 2.6 million, above the budget of 2 million.
    let product = vec!["p*p"; 60].join(" + ");
    for i in 0..2 {
        lets.push_str(&format!("q{i} = \"{product}\"\n"));
    }
    let text = format!(
        "name = \"budget\"\n[time]\nt_end = 1\ndt = 1\nmethod = \"euler\"\n\
         [[input]]\nname = \"k\"\ndistribution = \"normal\"\nmean = 0\nstd = 1\n\
         [[input]]\nname = \"u\"\ndistribution = \"normal\"\nmean = 0\nstd = 1\n\
         [let]\n{lets}[[state]]\nname = \"y\"\ninitial = 0\nrate = \"q0\"\n\
         [[state]]\nname = \"z\"\ninitial = 0\nrate = \"y\"\n"
    );
    let start = std::time::Instant::now();
    let e = parse(&text, "budget.toml").unwrap_err();
    assert!(
        matches!(
            &e.kind,
            ModelErrorKind::Expression {
                problem: ExpressionProblem::TooLarge { .. },
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("[let] key q0"), "{e}");
    eprintln!("budget exhausted after {:?}", start.elapsed());
}
