//! Overrides: every kind accepted, with the compiled system checked; every rejection with its
//! message.

use gpcsim::system::{Monomial, System};
use gpcsim_model::{
    AppliedOverride, Model, ModelError, ModelErrorKind, OverrideKind, Overrides, Table,
    embedded_with, parse_with,
};

fn truck(overrides: &Overrides) -> Model {
    embedded_with("truck-launch", overrides).unwrap_or_else(|e| panic!("{e}"))
}

fn params(text: &str) -> Overrides {
    Overrides::from_toml_str(text, "params.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// The coefficient of the polynomial term of `rate` with no time function or inputs and state
/// monomial `states`.
fn coefficient(system: &System, rate: usize, states: &[(usize, u32)]) -> f64 {
    let states = Monomial::from_powers(states.iter().copied());
    let matching: Vec<f64> = system.rates[rate]
        .terms
        .iter()
        .filter(|t| t.time_function.is_none() && t.inputs.is_one() && t.states == states)
        .map(|t| t.coefficient)
        .collect();
    assert_eq!(matching.len(), 1, "rate {rate}, states {states:?}");
    matching[0]
}

fn applied(
    kind: OverrideKind,
    name: &str,
    old: f64,
    old_expression: Option<&str>,
    new: f64,
) -> AppliedOverride {
    AppliedOverride {
        kind,
        name: name.to_string(),
        old,
        old_expression: old_expression.map(str::to_string),
        new,
    }
}

const WE: usize = 0;
const WS: usize = 1;

#[test]
fn without_overrides_the_model_is_the_file() {
    let a = truck(&Overrides::new());
    let b = gpcsim_model::parse(
        gpcsim_model::embedded("truck-launch").unwrap(),
        "truck-launch.toml",
    )
    .unwrap();
    assert!(a.overrides.is_empty());
    assert_eq!(a.constants, b.constants);
    assert_eq!(crate::golden::dump(&a), crate::golden::dump(&b));
}

#[test]
fn a_constant_override_recomputes_the_constants_defined_from_it() {
    let base = truck(&Overrides::new());
    let m = truck(&Overrides::new().constant("I_e", 0.32));
    assert_eq!(m.constant("I_e"), Some(0.32));
    let a0 = m.constant("a0").unwrap();
    // k12 = -a0/I_e, k11 = (1 - alpha_e)/I_e, as the file folds them.
    assert_eq!(m.constant("k12"), Some(-a0 / 0.32));
    assert_eq!(m.constant("k11"), Some(1.0 / 0.32));
    assert_eq!(coefficient(&m.system, WE, &[(WE, 2)]), -a0 / 0.32);
    assert_ne!(
        coefficient(&m.system, WE, &[(WE, 2)]),
        coefficient(&base.system, WE, &[(WE, 2)])
    );
    // Constants that do not depend on I_e are unchanged.
    assert_eq!(m.constant("k21"), base.constant("k21"));
    assert_eq!(
        m.overrides,
        [applied(OverrideKind::Constant, "I_e", 0.30, None, 0.32)]
    );
}

#[test]
fn a_derived_constant_override_replaces_its_expression() {
    let base = truck(&Overrides::new());
    let m = truck(&Overrides::new().constant("k12", -0.02).constant("G", 17.0));
    assert_eq!(m.constant("k12"), Some(-0.02));
    assert_eq!(coefficient(&m.system, WE, &[(WE, 2)]), -0.02);
    // G = R_1*R_fd is replaced; I_eq, k13, k21 ... follow from the new G.
    assert_eq!(m.constant("G"), Some(17.0));
    let k = |name: &str| m.constant(name).unwrap();
    let i_eq = k("I_t") * 17.0f64.powi(2) + k("I_out");
    assert_eq!(k("I_eq"), i_eq);
    assert_eq!(k("k21"), 17.0 * k("b0") / i_eq);
    assert_eq!(coefficient(&m.system, WS, &[(WE, 2)]), k("k21"));
    assert_eq!(k("k13"), -k("a1") * 17.0 / k("I_e"));
    // Constants not defined from them keep their values.
    assert_eq!(m.constant("I_v"), base.constant("I_v"));
    assert_eq!(
        m.overrides,
        [
            applied(
                OverrideKind::Constant,
                "k12",
                base.constant("k12").unwrap(),
                Some("-a0/I_e"),
                -0.02
            ),
            applied(
                OverrideKind::Constant,
                "G",
                4.696 * 3.55,
                Some("R_1*R_fd"),
                17.0
            ),
        ]
    );
}

#[test]
fn input_parameters_are_overridden_by_key() {
    let m = truck(
        &Overrides::new()
            .input("u1", "mean", 150.0)
            .input("u1", "std", 30.0),
    );
    let u1 = &m.system.inputs[2];
    assert_eq!(u1.name, "u1");
    assert_eq!(u1.distribution.describe(), "normal(mean=150, std=30)");
    assert_eq!(
        m.system.inputs[3].distribution.describe(),
        "normal(mean=0, std=20)"
    );
    assert_eq!(
        m.overrides,
        [
            applied(OverrideKind::Input, "u1.mean", 120.0, None, 150.0),
            applied(OverrideKind::Input, "u1.std", 24.0, None, 30.0),
        ]
    );
    // Every distribution's keys, and parameters given as expressions of constants.
    let text = r#"
name = "all"
[time]
t_end = 1
dt = "h/10"
[constants]
h = 1.0
top = "2*h"
[[input]]
name = "n"
distribution = "normal"
mean = 0
std = 1
[[input]]
name = "u"
distribution = "uniform"
low = 0
high = "top"
[[input]]
name = "g"
distribution = "gamma"
shape = 2
scale = 1
[[input]]
name = "b"
distribution = "beta"
alpha = 2
beta = 3
low = 0
high = 1
[[state]]
name = "y"
initial = 0
rate = "n + u + g + b"
"#;
    let o = Overrides::new()
        .input("u", "low", -1.0)
        .input("g", "shape", 3.0)
        .input("g", "scale", 0.5)
        .input("b", "alpha", 1.5)
        .input("b", "high", 4.0)
        .input("n", "std", 2.0);
    let m = parse_with(text, "all.toml", &o).unwrap();
    let d: Vec<String> = m
        .system
        .inputs
        .iter()
        .map(|i| i.distribution.describe())
        .collect();
    assert_eq!(
        d,
        [
            "normal(mean=0, std=2)",
            "uniform(low=-1, high=2)",
            "gamma(shape=3, scale=0.5)",
            "beta(alpha=1.5, beta=3, low=0, high=4)"
        ]
    );
    // A constant override reaches the parameters and [time] values defined from it.
    let m = parse_with(text, "all.toml", &Overrides::new().constant("h", 2.0)).unwrap();
    assert_eq!(
        m.system.inputs[1].distribution.describe(),
        "uniform(low=0, high=4)"
    );
    assert_eq!(m.system.grid.dt(), 0.2);
    assert_eq!(m.system.grid.steps(), 5);
    let m = parse_with(text, "all.toml", &Overrides::new().input("u", "high", 3.0)).unwrap();
    assert_eq!(
        m.overrides,
        [applied(
            OverrideKind::Input,
            "u.high",
            2.0,
            Some("top"),
            3.0
        )]
    );
    let m = parse_with(text, "all.toml", &Overrides::new().time("dt", 0.25)).unwrap();
    assert_eq!(
        m.overrides,
        [applied(OverrideKind::Time, "dt", 0.1, Some("h/10"), 0.25)]
    );
}

#[test]
fn time_step_end_and_recording_are_overridden() {
    let m = truck(&Overrides::new().time("dt", 5e-4));
    assert_eq!(m.system.grid.dt(), 5e-4);
    assert_eq!(m.system.grid.steps(), 4800);
    // round(t_shift/dt) is computed with the new dt.
    let descriptions: Vec<&str> = m
        .system
        .time_functions
        .iter()
        .map(|f| f.description.as_str())
        .collect();
    assert_eq!(
        descriptions,
        ["t", "(t - 2)*step(k_step - 4000)", "step(k_step - 4000)"]
    );
    let m = truck(
        &Overrides::new()
            .time("dt", 1.5e-3)
            .time("t_end", 2.4015)
            .time("record_every", 10.0),
    );
    assert_eq!(m.system.grid.steps(), 1601);
    assert_eq!(m.settings.record_every(), 10);
    assert!(
        m.system
            .time_functions
            .iter()
            .any(|f| f.description == "step(k_step - 1333)")
    );
    assert_eq!(
        m.overrides,
        [
            applied(OverrideKind::Time, "dt", 1e-3, None, 1.5e-3),
            applied(OverrideKind::Time, "t_end", 2.4, None, 2.4015),
            applied(OverrideKind::Time, "record_every", 1.0, None, 10.0),
        ]
    );
    // The initial engine speed is a constant.
    let m = truck(&Overrides::new().constant("omega_e0", 80.0));
    let mut x0 = [f64::NAN; 4];
    m.system
        .initial_values(&[20000.0, 150.0, 120.0, 0.0], &mut x0);
    assert_eq!(x0, [80.0, 0.0, 0.0, 0.0]);
}

#[test]
fn params_files_in_the_launch_format() {
    let o = params(
        "I_e = 0.32          # a constant\ndt = 5e-4\nt_end = 3\nomega_e0 = 80\n[u1]\nmean = 150\nstd = 30.0\n[c]\nmean = 21000\n",
    );
    assert_eq!(o.origin(), "params.toml");
    assert_eq!(o.len(), 7);
    let m = truck(&o);
    assert_eq!(m.constant("I_e"), Some(0.32));
    assert_eq!(m.constant("omega_e0"), Some(80.0));
    assert_eq!(m.system.grid.steps(), 6000);
    assert_eq!(
        m.system.inputs[2].distribution.describe(),
        "normal(mean=150, std=30)"
    );
    assert_eq!(
        m.system.inputs[0].distribution.describe(),
        "normal(mean=21000, std=2000)"
    );
    let names: Vec<(&str, OverrideKind)> = m
        .overrides
        .iter()
        .map(|a| (a.name.as_str(), a.kind))
        .collect();
    assert_eq!(
        names,
        [
            ("I_e", OverrideKind::Constant),
            ("dt", OverrideKind::Time),
            ("t_end", OverrideKind::Time),
            ("omega_e0", OverrideKind::Constant),
            ("u1.mean", OverrideKind::Input),
            ("u1.std", OverrideKind::Input),
            ("c.mean", OverrideKind::Input),
        ]
    );
    // The record serializes, e.g. into a summary.
    #[derive(serde::Serialize)]
    struct Summary<'a> {
        overrides: &'a [AppliedOverride],
    }
    let m = truck(&params("k12 = -0.02\n[u1]\nstd = 30"));
    let text = toml::to_string(&Summary {
        overrides: &m.overrides,
    })
    .unwrap();
    assert_eq!(
        text,
        format!(
            "[[overrides]]\nkind = \"constant\"\nname = \"k12\"\nold = {:?}\nold_expression = \"-a0/I_e\"\nnew = -0.02\n\n\
             [[overrides]]\nkind = \"input\"\nname = \"u1.std\"\nold = 24.0\nnew = 30.0\n",
            -4.367e-3 / 0.30
        )
    );
}

#[test]
fn params_from_files_and_models_from_paths() {
    let dir = std::env::temp_dir().join(format!("gpcsim-model-overrides-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("params.toml");
    std::fs::write(&path, "I_e = 0.32\n[u1]\nstd = 30\n").unwrap();
    let o = Overrides::load(&path).unwrap();
    assert_eq!(o.origin(), path.display().to_string());
    let model_path = format!(
        "{}/../../models/truck-launch.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    // load and load_with take any AsRef<Path>: &str, String, PathBuf.
    let m = gpcsim_model::load_with(&model_path, &o).unwrap();
    assert_eq!(m.constant("I_e"), Some(0.32));
    assert_eq!(
        gpcsim_model::load(model_path.clone())
            .unwrap()
            .constant("I_e"),
        Some(0.30)
    );
    assert!(gpcsim_model::load(std::path::PathBuf::from(&model_path)).is_ok());
    std::fs::write(&path, "I_ee = 0.32\n").unwrap();
    let o = Overrides::load(&path).unwrap();
    let e = gpcsim_model::load_with(&model_path, &o).unwrap_err();
    assert!(
        e.to_string()
            .starts_with(&format!("{}: I_ee: ", path.display())),
        "{e}"
    );
    assert!(e.to_string().contains(&format!("of {model_path}")), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
    let e = Overrides::load(dir.join("none.toml")).unwrap_err();
    assert!(matches!(e.kind, ModelErrorKind::Io { .. }), "{e}");
    assert!(e.to_string().contains("none.toml: cannot read file"), "{e}");
}

/// The error of compiling the truck with `overrides`: one line.
fn rejected(overrides: &Overrides) -> ModelError {
    let e = match embedded_with("truck-launch", overrides) {
        Ok(_) => panic!("accepted: {overrides:?}"),
        Err(e) => e,
    };
    assert!(!e.to_string().contains('\n'), "one line: {e}");
    e
}

fn rejected_params(text: &str) -> String {
    let e = match Overrides::from_toml_str(text, "params.toml") {
        Ok(o) => rejected(&o),
        Err(e) => e,
    };
    let message = e.to_string();
    assert!(!message.contains('\n'), "one line: {message}");
    message
}

#[test]
fn unknown_names_are_errors() {
    let model = "truck-launch.toml (embedded)";
    assert_eq!(
        rejected_params("I_ee = 0.5"),
        format!(
            "params.toml: I_ee: \"I_ee\" is not a constant of {model}, nor a [time] value \
             (t_end, dt, record_every) (did you mean \"I_e\"?)"
        )
    );
    let e = rejected(&Overrides::new().constant("I_ee", 0.5));
    assert_eq!(e.location.table, Table::Overrides);
    assert_eq!(e.location.key.as_deref(), Some("I_ee"));
    assert_eq!(
        e.to_string(),
        format!("overrides: I_ee: \"I_ee\" is not a constant of {model} (did you mean \"I_e\"?)")
    );
    assert_eq!(
        rejected_params("zzz = 1"),
        format!(
            "params.toml: zzz: \"zzz\" is not a constant of {model}, nor a [time] value \
             (t_end, dt, record_every)"
        )
    );
    assert_eq!(
        rejected_params("tau_e = 1"),
        format!(
            "params.toml: tau_e: \"tau_e\" is not a constant of {model}, nor a [time] value \
             (t_end, dt, record_every) (it is a let: only constants, input distribution \
             parameters and [time] values can be overridden)"
        )
    );
    assert!(
        rejected_params("omega_s = 1").contains("(it is a state: only constants"),
        "states"
    );
    assert_eq!(
        rejected_params("u1 = 3"),
        format!(
            "params.toml: u1: \"u1\" is not a constant of {model}, nor a [time] value \
             (t_end, dt, record_every) (it is an input: set its distribution parameters, as in \
             a table [u1])"
        )
    );
    assert!(
        rejected(&Overrides::new().constant("dt", 1e-3))
            .to_string()
            .ends_with("\"dt\" is not a constant of truck-launch.toml (embedded) (it is a [time] value: set it as one)")
    );
    assert_eq!(
        rejected_params("[u3]\nmean = 1"),
        format!("params.toml: u3.mean: \"u3\" is not an input of {model} (did you mean \"u1\"?)")
    );
    // An empty table still names an input.
    assert_eq!(
        rejected_params("[u3]"),
        format!("params.toml: u3: \"u3\" is not an input of {model} (did you mean \"u1\"?)")
    );
    assert!(truck(&params("[u1]")).overrides.is_empty());
    assert_eq!(
        rejected_params("[I_e]\nmean = 1"),
        format!(
            "params.toml: I_e.mean: \"I_e\" is not an input of {model} (it is a constant: set \
             it as I_e = number)"
        )
    );
    let e = rejected(&params("[u1]\nsigma = 2"));
    assert_eq!(
        e.kind,
        ModelErrorKind::UnknownParameter {
            input: "u1".into(),
            distribution: "normal".into(),
            key: "sigma".into(),
            allowed: &["mean", "std"],
        }
    );
    assert_eq!(
        e.to_string(),
        "params.toml: u1.sigma: input \"u1\" (normal) has no parameter \"sigma\" (parameters: \
         mean, std)"
    );
    assert_eq!(
        rejected(&Overrides::new().time("method", 1.0)).to_string(),
        "overrides: method: \"method\" is not a [time] value that can be overridden (allowed: \
         t_end, dt, record_every)"
    );
    let e = embedded_with("truck", &Overrides::new()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "truck: no embedded model \"truck\" (embedded: truck-launch, decay-uniform, \
         decay-gamma, ishigami, oscillator-beta)"
    );
}

#[test]
fn values_must_be_numbers() {
    assert_eq!(
        rejected_params("m = \"heavy\""),
        "params.toml: m: expected a number (a constant or a [time] value) or a table (an \
         input's distribution parameters), found a string"
    );
    assert_eq!(
        rejected_params("[u1]\nmean = \"x\""),
        "params.toml: u1.mean: expected a number, found a string"
    );
    assert_eq!(
        rejected_params("[u1]\nmean = [1]"),
        "params.toml: u1.mean: expected a number, found an array"
    );
    assert_eq!(
        rejected_params("[u1.x]\nmean = 1"),
        "params.toml: u1.x: expected a number, found a table"
    );
    assert_eq!(
        rejected_params("I_e = nan"),
        "params.toml: I_e: value NaN is not a finite number"
    );
    assert!(
        rejected_params("I_e = = 1").starts_with("params.toml: TOML syntax error at line 1"),
        "syntax"
    );
    assert_eq!(
        rejected(&Overrides::new().constant("I_e", f64::INFINITY)).to_string(),
        "overrides: I_e: value inf is not a finite number"
    );
    assert_eq!(
        rejected_params("record_every = 2.5"),
        "params.toml: record_every: expected a positive integer, got 2.5"
    );
    assert!(rejected_params("record_every = 0").ends_with("expected a positive integer, got 0"));
}

#[test]
fn invalid_values_after_the_override_are_errors() {
    let e = rejected(&params("[u1]\nstd = -1"));
    assert!(
        matches!(&e.kind, ModelErrorKind::OverriddenDistribution { input, .. } if input == "u1"),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "params.toml: u1.std: invalid distribution for input \"u1\" after the override: \
         standard deviation must be > 0, got -1"
    );
    assert_eq!(
        rejected_params("dt = 7e-4"),
        "params.toml: dt: bad time grid: dt = 0.0007 does not give a whole number of steps to \
         t_end = 2.4 (3428.5714285714284 steps)"
    );
    assert!(
        rejected_params("t_end = 2.4005")
            .starts_with("params.toml: t_end: bad time grid: dt = 0.001 does not give"),
        "t_end"
    );
    assert!(
        rejected_params("dt = -1e-3")
            .starts_with("params.toml: dt: bad time grid: time step dt = -0.001 must be"),
        "dt"
    );
    // A derived constant that becomes invalid is reported where it is defined, naming both.
    assert_eq!(
        rejected_params("I_e = 0"),
        "truck-launch.toml (embedded) (with overrides from params.toml): [constants] key k11: \
         division by zero at column 14 of \"(1 - alpha_e)/I_e\""
    );
}

#[test]
fn ambiguous_and_repeated_overrides() {
    let text = r#"
name = "odd"
[time]
t_end = 1
dt = 0.5
[constants]
t_end = 2
[[state]]
name = "y"
initial = "t_end"
rate = "0"
"#;
    let o = params("t_end = 4");
    let e = parse_with(text, "odd.toml", &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "params.toml: t_end: \"t_end\" is both a constant of odd.toml and a [time] value: set \
         one of them from code, with Overrides::constant or Overrides::time"
    );
    let m = parse_with(text, "odd.toml", &Overrides::new().constant("t_end", 4.0)).unwrap();
    assert_eq!(m.constant("t_end"), Some(4.0));
    assert_eq!(m.system.grid.steps(), 2);
    let m = parse_with(text, "odd.toml", &Overrides::new().time("t_end", 4.0)).unwrap();
    assert_eq!(m.constant("t_end"), Some(2.0));
    assert_eq!(m.system.grid.steps(), 8);
    // From code, setting the same value again replaces it.
    let o = Overrides::new().constant("I_e", 0.4).constant("I_e", 0.5);
    assert_eq!(o.len(), 1);
    assert_eq!(truck(&o).constant("I_e"), Some(0.5));
    // A params file's name and a code override of the same constant clash.
    let o = params("I_e = 0.4").constant("I_e", 0.5);
    assert_eq!(
        rejected(&o).to_string(),
        "params.toml: I_e: set twice (first as I_e)"
    );
}
