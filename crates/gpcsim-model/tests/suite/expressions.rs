//! The expression parser and evaluator against Rust arithmetic.

use gpcsim_model::expr::{self, Ast, BinaryOp, ExprErrorKind, Function, evaluate, parse};

fn eval(text: &str) -> f64 {
    evaluate(
        text,
        &[("a", 5.0), ("b", 3.0), ("c", 1.5), ("x", 0.7), ("y", -1.25)],
    )
    .unwrap_or_else(|e| panic!("{text}: {e}"))
}

#[test]
fn precedence_and_associativity_follow_mathematics() {
    assert_eq!(eval("-2^2"), -4.0);
    assert_eq!(eval("(-2)^2"), 4.0);
    assert_eq!(eval("2^3^2"), 512.0);
    assert_eq!(eval("(2^3)^2"), 64.0);
    assert_eq!(eval("a-b-c"), (5.0 - 3.0) - 1.5);
    assert_eq!(eval("a/b/c"), (5.0 / 3.0) / 1.5);
    assert_eq!(eval("a-b*c"), 5.0 - 3.0 * 1.5);
    assert_eq!(eval("a*b^2"), 5.0 * 9.0);
    assert_eq!(eval("-a*b"), -15.0);
    assert_eq!(eval("2^-1"), 0.5);
    assert_eq!(eval("--a"), 5.0);
    assert_eq!(eval("a - -b"), 8.0);
    assert_eq!(eval("1e-3*1000"), 1.0);
    assert_eq!(eval("1.5E+2 + .5 + 2."), 152.5);
    assert_eq!(eval("x*y + a/(b - c)"), 0.7 * -1.25 + 5.0 / (3.0 - 1.5));
}

#[test]
fn functions_match_std() {
    let x: f64 = 0.7;
    let y: f64 = -1.25;
    assert_eq!(eval("exp(x)"), x.exp());
    assert_eq!(eval("log(x)"), x.ln());
    assert_eq!(eval("sqrt(x)"), x.sqrt());
    assert_eq!(eval("sin(x)"), x.sin());
    assert_eq!(eval("cos(x)"), x.cos());
    assert_eq!(eval("tanh(y)"), y.tanh());
    assert_eq!(eval("abs(y)"), 1.25);
    assert_eq!(eval("min(x, y)"), y);
    assert_eq!(eval("max(x, y)"), x);
    assert_eq!(eval("step(x)"), 1.0);
    assert_eq!(eval("step(y)"), 0.0);
    assert_eq!(eval("step(0)"), 1.0, "step is 1 at 0");
    assert_eq!(eval("step(-0)"), 1.0, "-0 >= 0");
    assert_eq!(eval("step(-1e-300)"), 0.0);
    assert_eq!(
        eval("max(sin(x)^2 + cos(x)^2, 0)"),
        x.sin().powi(2) + x.cos().powi(2)
    );
    assert_eq!(Function::from_name("tanh"), Some(Function::Tanh));
    assert_eq!(Function::from_name("tan"), None);
}

#[test]
fn tree_shape_and_columns() {
    let ast = parse("a - b*c").unwrap();
    let Ast::Binary {
        op: BinaryOp::Sub,
        rhs,
        column: 3,
        ..
    } = ast
    else {
        panic!("{ast:?}")
    };
    assert!(matches!(
        *rhs,
        Ast::Binary {
            op: BinaryOp::Mul,
            column: 6,
            ..
        }
    ));
    let names = parse("foo + bär").err().unwrap();
    assert_eq!(names.column, 8, "columns count characters: {names}");
    assert_eq!(
        parse(" x+ y1*_z").unwrap().names(),
        vec![("x", 2), ("y1", 5), ("_z", 8)]
    );
}

fn error(text: &str) -> (ExprErrorKind, usize) {
    let e = parse(text).expect_err(text);
    (e.kind, e.column)
}

#[test]
fn syntax_errors_have_kind_and_column() {
    assert_eq!(error(""), (ExprErrorKind::Empty, 1));
    assert_eq!(error("  \t"), (ExprErrorKind::Empty, 1));
    assert_eq!(error("(a*b"), (ExprErrorKind::UnclosedParenthesis, 1));
    assert_eq!(error("a*(b+(c)"), (ExprErrorKind::UnclosedParenthesis, 3));
    assert_eq!(error("a*b)"), (ExprErrorKind::UnmatchedParenthesis, 4));
    assert_eq!(error(")"), (ExprErrorKind::UnmatchedParenthesis, 1));
    assert!(matches!(
        error("a b"),
        (ExprErrorKind::TrailingInput { .. }, 3)
    ));
    assert!(matches!(
        error("2x"),
        (ExprErrorKind::TrailingInput { .. }, 2)
    ));
    assert!(matches!(
        error("a*/b"),
        (ExprErrorKind::UnexpectedToken { .. }, 3)
    ));
    assert!(matches!(
        error("()"),
        (ExprErrorKind::UnexpectedToken { .. }, 2)
    ));
    assert!(matches!(
        error("a+"),
        (ExprErrorKind::UnexpectedEnd { .. }, 3)
    ));
    assert!(matches!(
        error("(a b)"),
        (ExprErrorKind::UnexpectedToken { .. }, 4)
    ));
    assert!(matches!(
        error("a $ b"),
        (ExprErrorKind::UnexpectedCharacter { character: '$' }, 3)
    ));
    assert!(matches!(
        error("+a"),
        (ExprErrorKind::UnexpectedToken { .. }, 1)
    ));
    assert!(matches!(
        error("1.2.3"),
        (ExprErrorKind::MalformedNumber { .. }, 1)
    ));
    assert!(matches!(
        error("1e999"),
        (ExprErrorKind::NumberOutOfRange { .. }, 1)
    ));
    assert!(matches!(
        error("x + foo(1)"),
        (ExprErrorKind::UnknownFunction { .. }, 5)
    ));
    assert_eq!(
        error("1 + max(a)"),
        (
            ExprErrorKind::WrongArgumentCount {
                function: Function::Max,
                expected: 2,
                found: 1
            },
            5
        )
    );
    assert!(matches!(
        error("sin(a, b)"),
        (ExprErrorKind::WrongArgumentCount { found: 2, .. }, 1)
    ));
    assert!(matches!(
        error("exp()"),
        (ExprErrorKind::WrongArgumentCount { found: 0, .. }, 1)
    ));
    assert!(matches!(
        error("exp + 1"),
        (ExprErrorKind::FunctionWithoutArguments { .. }, 1)
    ));
    assert!(matches!(
        error("min(a,)"),
        (ExprErrorKind::UnexpectedToken { .. }, 7)
    ));
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let deep = |open: &str, inner: &str, close: &str| {
        format!("{}{}{}", open.repeat(10_000), inner, close.repeat(10_000))
    };
    for text in [
        deep("(", "1", ")"),
        deep("(", "", ""),
        deep("-", "1", ""),
        deep("2^", "2", ""),
        deep("1+", "1", ""),
        deep("a*", "a", ""),
        deep("sin(", "1", ")"),
        deep("max(1,", "1", ")"),
    ] {
        let e = parse(&text).expect_err("too deep");
        assert!(
            matches!(
                e.kind,
                ExprErrorKind::TooDeep {
                    limit: expr::MAX_DEPTH
                }
            ),
            "{e}"
        );
    }
    // Just below the limit is fine.
    let ok = format!("{}1{}", "(".repeat(200), ")".repeat(200));
    assert_eq!(evaluate(&ok, &[]).unwrap(), 1.0);
    let long_sum = vec!["1"; 200].join("+");
    assert_eq!(evaluate(&long_sum, &[]).unwrap(), 200.0);
}

#[test]
fn unknown_names_in_evaluation() {
    let e = evaluate("a + zz", &[("a", 1.0)]).unwrap_err();
    assert_eq!(e.kind, ExprErrorKind::UnknownName { name: "zz".into() });
    assert_eq!(e.column, 5);
    assert_eq!(e.to_string(), "unknown name \"zz\" at column 5");
}

#[test]
fn identifiers() {
    assert!(expr::is_identifier("omega_e"));
    assert!(expr::is_identifier("_x1"));
    assert!(!expr::is_identifier("1x"));
    assert!(!expr::is_identifier("a b"));
    assert!(!expr::is_identifier(""));
    assert!(!expr::is_identifier("é"));
}
