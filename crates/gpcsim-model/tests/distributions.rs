//! The model language's distributions beyond Askey: each parses into its validated
//! distribution, bad parameters are one-line errors naming the input, and the lognormal decay
//! model's Galerkin solution converges exponentially in the degree to its closed form.

use gpcsim::distribution::Distribution;
use gpcsim::family::Family;
use gpcsim::galerkin::Galerkin;
use gpcsim::quadrature::GaussRule;

/// A one-input decay model with the input table's body `input`.
fn model_with(input: &str) -> String {
    format!(
        "name = \"d\"\n[time]\nt_end = 1.0\ndt = 0.01\n[[input]]\nname = \"k\"\n{input}\n\
         [[state]]\nname = \"y\"\ninitial = \"1\"\nrate = \"-k*y\"\n"
    )
}

fn parse(input: &str) -> Result<Distribution, String> {
    gpcsim_model::parse(&model_with(input), "test.toml")
        .map(|m| m.system.inputs[0].distribution)
        .map_err(|e| e.to_string())
}

#[test]
fn accepted_distributions_parse() {
    let cases = [
        (
            "distribution = \"lognormal\"\nmu = 0.1\nsigma = 0.5",
            "lognormal(mu=0.1, sigma=0.5)",
        ),
        (
            "distribution = \"truncated_normal\"\nmean = 1\nstd = 0.5\nlow = 0",
            "truncated_normal(mean=1, std=0.5, low=0, high=inf)",
        ),
        (
            "distribution = \"truncated_normal\"\nmean = 1\nstd = 0.5\nlow = -inf\nhigh = 2",
            "truncated_normal(mean=1, std=0.5, low=-inf, high=2)",
        ),
        (
            "distribution = \"exponential\"\nrate = 2",
            "exponential(rate=2)",
        ),
        (
            "distribution = \"weibull\"\nshape = 2\nscale = 3",
            "weibull(shape=2, scale=3)",
        ),
        (
            "distribution = \"triangular\"\nlow = 0\nmode = 1\nhigh = 4",
            "triangular(low=0, mode=1, high=4)",
        ),
    ];
    for (input, described) in cases {
        let d = parse(input).unwrap_or_else(|e| panic!("{input}: {e}"));
        assert_eq!(d.describe(), described);
    }
}

#[test]
fn bad_parameters_are_one_line_errors_naming_the_input() {
    let cases = [
        (
            "distribution = \"lognormal\"\nmu = 0\nsigma = 0",
            "lognormal sigma must be > 0",
        ),
        (
            "distribution = \"lognormal\"\nmu = 0\nsigma = -1",
            "lognormal sigma must be > 0",
        ),
        (
            "distribution = \"truncated_normal\"\nmean = 0\nstd = 1\nlow = 2\nhigh = 1",
            "low must be < high",
        ),
        (
            "distribution = \"truncated_normal\"\nmean = 0\nstd = 1\nlow = 40",
            "leaves no probability",
        ),
        (
            "distribution = \"weibull\"\nshape = 0\nscale = 1",
            "weibull shape must be > 0",
        ),
        (
            "distribution = \"weibull\"\nshape = -2\nscale = 1",
            "weibull shape must be > 0",
        ),
        (
            "distribution = \"triangular\"\nlow = 0\nmode = 5\nhigh = 4",
            "triangular mode must lie in [low, high]",
        ),
        (
            "distribution = \"exponential\"\nrate = 0",
            "exponential rate must be > 0",
        ),
        ("distribution = \"lognormal\"\nmu = 0", "sigma"),
        (
            "distribution = \"weibul\"\nshape = 1",
            "unknown distribution \"weibul\"",
        ),
    ];
    for (input, expected) in cases {
        let e = parse(input).unwrap_err();
        assert!(e.contains(expected), "{input}: {e}");
        assert!(
            e.contains("\"k\"") || e.contains(" k"),
            "names the input: {e}"
        );
        assert!(!e.contains('\n'), "one line: {e}");
    }
}

/// E[exp(−k t)] for k = exp(σ U), U ~ N(0, 1), by a 200-point Gauss–Hermite rule in U (the
/// integrand is entire in U: exact to rounding), independent of the lognormal's computed family.
fn decay_mean(sigma: f64, t: f64) -> f64 {
    GaussRule::new(Family::Hermite, 200)
        .unwrap()
        .integrate(|u| (-(sigma * u).exp() * t).exp())
}

#[test]
fn lognormal_decay_converges_exponentially_in_the_degree() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/decay-lognormal.toml"
    );
    let model = gpcsim_model::load(path).unwrap();
    let problem = model.problem();
    let truth = decay_mean(0.25, 1.0);
    let mut errors = vec![];
    for degree in 1..=6 {
        let run = Galerkin::new(&problem, degree, model.settings)
            .unwrap()
            .run()
            .unwrap();
        let stats = run.trajectory.statistics();
        let last = stats.len() - 1;
        let error = (stats.mean(last, 0) - truth).abs();
        println!(
            "degree {degree}: mean {:.15}, error {error:.2e}",
            stats.mean(last, 0)
        );
        errors.push(error);
    }
    println!("truth {truth:.15}");
    // Exponential: every degree gains at least a factor 5, and degree 6 is within 1e-10
    // (rk4 at dt = 1e-3 adds below 1e-12).
    for w in errors.windows(2) {
        assert!(w[1] < w[0] / 5.0, "{errors:?}");
    }
    assert!(errors[5] < 1e-10, "{errors:?}");
}

#[test]
fn empirical_inputs_read_values_or_a_csv_column() {
    let d = parse("distribution = \"empirical\"\nvalues = [1, 2.5, 2.5, 4]").unwrap();
    assert_eq!(d.describe(), "empirical(4 values, smoothing=none)");
    assert_eq!(d.mean(), 2.5);
    let d =
        parse("distribution = \"empirical\"\nvalues = [1, 2.5, 4]\nsmoothing = \"kde\"").unwrap();
    assert_eq!(d.describe(), "empirical(3 values, smoothing=kde)");
    // A file relative to the model file.
    let dir = std::env::temp_dir().join(format!("gpcsim-empirical-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("data.csv"), "id,k\n1,0.5\n2,0.75\n3,1.5\n").unwrap();
    std::fs::write(dir.join("bad.csv"), "k\n0.5\nabc\n").unwrap();
    let model = |input: &str| {
        let path = dir.join("m.toml");
        std::fs::write(&path, model_with(input)).unwrap();
        gpcsim_model::load(&path).map_err(|e| e.to_string())
    };
    let m = model("distribution = \"empirical\"\nfile = \"data.csv\"\ncolumn = \"k\"").unwrap();
    let d = m.system.inputs[0].distribution;
    assert!((d.mean() - 2.75 / 3.0).abs() < 1e-15);
    let e = model("distribution = \"empirical\"\nfile = \"data.csv\"\ncolumn = \"x\"").unwrap_err();
    assert!(e.contains("no column \"x\""), "{e}");
    let e = model("distribution = \"empirical\"\nfile = \"bad.csv\"\ncolumn = \"k\"").unwrap_err();
    assert!(e.contains("\"abc\"") && e.contains("\"k\""), "{e}");
    let e = model("distribution = \"empirical\"\nfile = \"none.csv\"\ncolumn = \"k\"").unwrap_err();
    assert!(e.contains("none.csv"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_empirical_data_are_one_line_errors_naming_the_input() {
    let cases = [
        (
            "distribution = \"empirical\"\nvalues = [2, 2, 2]",
            "at least 2 distinct values, got 1",
        ),
        (
            "distribution = \"empirical\"\nvalues = [1, \"x\"]",
            "empirical value 2 is not a number",
        ),
        (
            "distribution = \"empirical\"\nvalues = [1, 2]\nfile = \"a.csv\"\ncolumn = \"k\"",
            "either",
        ),
        ("distribution = \"empirical\"", "either"),
        (
            "distribution = \"empirical\"\nvalues = [1, 2]\nsmoothing = \"box\"",
            "unknown smoothing",
        ),
    ];
    for (input, expected) in cases {
        let e = parse(input).unwrap_err();
        assert!(e.contains(expected), "{input}: {e}");
        assert!(e.contains("\"k\""), "names the input: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
}
