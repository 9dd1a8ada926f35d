//! The `[correlation]` table and the `germ` key: a correct model reaches the closed form
//! E[ab] = ρσ_aσ_b + μ_aμ_b, and every bad matrix gets a one-line error naming the inputs.

use gpcsim::collocation::Collocation;
use gpcsim::input_map::Germ;
use gpcsim::tolerance::EXACT_RELATIVE;

const HEAD: &str = r#"
name = "corr"
[time]
t_end = 1.0
dt = 0.25
[[input]]
name = "a"
distribution = "normal"
mean = 1.0
std = 2.0
[[input]]
name = "b"
distribution = "normal"
mean = -0.5
std = 0.5
[[input]]
name = "g"
distribution = "gamma"
shape = 2.0
scale = 1.0
[[state]]
name = "y"
initial = "0"
rate = "a*b + g"
"#;

fn with(table: &str) -> Result<gpcsim_model::Model, String> {
    gpcsim_model::parse(&format!("{HEAD}\n[correlation]\n{table}"), "models/c.toml")
        .map_err(|e| e.to_string())
}

fn error(table: &str) -> String {
    let message = with(table).expect_err("must be refused");
    assert!(!message.contains('\n'), "one line: {message}");
    assert!(
        message.starts_with("models/c.toml: [correlation]"),
        "{message}"
    );
    message
}

#[test]
fn the_example_model_reaches_the_closed_form() {
    let model = gpcsim_model::load("../../models/correlated-normals.toml").unwrap();
    let problem = model.problem();
    assert!(!problem.input_map().is_independent());
    let c = Collocation::new(2).run(&problem).unwrap();
    let stats = c.pce.statistics();
    let last = stats.len() - 1;
    let mean = 0.6 * 2.0 * 0.5 + 1.0 * -0.5;
    assert!((stats.mean(last, 2) - mean).abs() < EXACT_RELATIVE);
    assert!((stats.std(last, 2) - 2.01f64.sqrt()).abs() < EXACT_RELATIVE);
}

#[test]
fn spearman_on_non_normal_inputs_and_germ_keys_compile() {
    let model = with(
        r#"inputs = ["g", "a"]
matrix = [[1, -0.3], [-0.3, 1]]
kind = "spearman""#,
    )
    .unwrap();
    let map = &model.input_map;
    assert!(!map.is_linear());
    assert_eq!(map.germs(), &[Germ::Hermite, Germ::Native, Germ::Hermite]);
    // Cholesky order is the table's: g first, then a.
    assert_eq!(map.cholesky().unwrap().0, vec![2, 0]);
    let text = HEAD.replace(
        "distribution = \"gamma\"",
        "distribution = \"gamma\"\ngerm = \"hermite\"",
    );
    let model = gpcsim_model::parse(&text, "m.toml").unwrap();
    assert_eq!(
        model.input_map.germs(),
        &[Germ::Native, Germ::Native, Germ::Hermite]
    );
    let bad = HEAD.replace(
        "distribution = \"gamma\"",
        "distribution = \"gamma\"\ngerm = \"laguerre\"",
    );
    let e = gpcsim_model::parse(&bad, "m.toml").unwrap_err().to_string();
    assert!(
        e.contains("[[input]] \"g\" key germ") && e.contains("unknown germ"),
        "{e}"
    );
}

#[test]
fn every_bad_matrix_names_the_inputs() {
    let cases: [(&str, &[&str]); 11] = [
        (
            "inputs = [\"a\", \"b\"]\nmatrix = [[1, 0.5], [0.4, 1]]\nkind = \"pearson\"",
            &["not symmetric", "`a`", "`b`"],
        ),
        (
            "inputs = [\"a\", \"b\"]\nmatrix = [[1, 1], [1, 1]]\nkind = \"pearson\"",
            &["not positive definite", "a, b", "`b`"],
        ),
        (
            "inputs = [\"a\", \"b\"]\nmatrix = [[1, 0.5], [0.5, 2]]\nkind = \"pearson\"",
            &["`b` with itself is 2", "must be 1"],
        ),
        (
            "inputs = [\"a\", \"b\"]\nmatrix = [[1, 0.5, 0], [0.5, 1, 0]]\nkind = \"pearson\"",
            &["row of `a` has 3 entries, expected 2"],
        ),
        (
            "inputs = [\"a\", \"b\"]\nmatrix = [[1, 0.5]]\nkind = \"pearson\"",
            &["1 rows, expected 2", "a, b"],
        ),
        (
            "inputs = [\"a\", \"c\"]\nmatrix = [[1, 0.5], [0.5, 1]]\nkind = \"pearson\"",
            &["unknown input `c`"],
        ),
        (
            "inputs = [\"a\", \"b\"]\nmatrix = [[1, 1.5], [1.5, 1]]\nkind = \"pearson\"",
            &["`a` and `b` is 1.5", "outside [-1, 1]"],
        ),
        (
            "inputs = [\"a\", \"g\"]\nmatrix = [[1, 0.5], [0.5, 1]]\nkind = \"pearson\"",
            &["Pearson correlation needs normal inputs", "`g`", "spearman"],
        ),
        (
            "inputs = [\"a\", \"a\"]\nmatrix = [[1, 0.5], [0.5, 1]]\nkind = \"pearson\"",
            &["`a` is listed twice"],
        ),
        (
            "inputs = [\"a\", \"b\"]\nmatrix = [[1, 0.5], [0.5, 1]]\nkind = \"kendall\"",
            &["key kind", "unknown correlation kind \"kendall\""],
        ),
        (
            // Positive definite as given (determinant 1.875e-3), not after 2 sin(π ρ / 6)
            // (determinant −2.1e-3): the conversion can leave the positive-definite cone.
            "inputs = [\"a\", \"b\", \"g\"]\nmatrix = [[1, 0.9, 0.9], [0.9, 1, 0.625], [0.9, 0.625, 1]]\nkind = \"spearman\"",
            &["not positive definite", "a, b, g", "Spearman-to-normal"],
        ),
    ];
    for (table, needles) in cases {
        let message = error(table);
        for needle in needles {
            assert!(
                message.contains(needle),
                "{needle:?} missing from: {message}"
            );
        }
    }
}
