//! The example models compile to exactly the systems recorded in `golden/` (coefficients to the
//! bit, time functions and non-polynomial terms by description and by their values at a few
//! points): changes to the compiler must not change what existing files compile to.
//!
//! To re-record after an intended change: `GPCSIM_BLESS=1 cargo test -p gpcsim-model golden`.

use gpcsim::system::{Expression, System};
use gpcsim_model::{embedded, parse};
use std::fmt::Write as _;

/// Sample points `(t, k)` for time functions: before, at and after the truck's shift, and at
/// RK4 stage times.
const TIMES: [(f64, usize); 6] = [
    (0.0, 0),
    (0.35, 700),
    (1.9995, 1999),
    (2.0, 2000),
    (2.0005, 2000),
    (2.3, 2300),
];

fn expression(out: &mut String, what: &str, e: &Expression, system: &System) {
    let _ = writeln!(out, "{what}:");
    for term in &e.terms {
        let _ = writeln!(
            out,
            "  term {:016x} tf={:?} u={:?} x={:?}",
            term.coefficient.to_bits(),
            term.time_function,
            term.inputs.powers(),
            term.states.powers()
        );
    }
    let u: Vec<f64> = (0..system.inputs.len())
        .map(|i| 0.3 + 0.1 * i as f64)
        .collect();
    let x: Vec<f64> = (0..system.states.len())
        .map(|i| 0.5 + 0.2 * i as f64)
        .collect();
    for h in &e.nonpolynomial {
        let values: Vec<String> = TIMES
            .iter()
            .map(|&(t, k)| format!("{:016x}", h.eval(t, k, &u, &x).to_bits()))
            .collect();
        let _ = writeln!(
            out,
            "  nonpolynomial {:?} u={:?} x={:?} values={}",
            h.description,
            h.inputs,
            h.states,
            values.join(",")
        );
    }
}

/// Everything a method sees of a system, as text.
pub fn dump(model: &gpcsim_model::Model) -> String {
    let system = &model.system;
    let mut out = String::new();
    let g = &system.grid;
    let _ = writeln!(
        out,
        "name {} steps {} dt {:016x} {:?} record_every {}",
        system.name,
        g.steps(),
        g.dt().to_bits(),
        model.settings.integrator,
        model.settings.record_every()
    );
    for s in &system.states {
        let _ = writeln!(out, "state {} [{}]", s.name, s.unit);
    }
    for i in &system.inputs {
        let _ = writeln!(out, "input {} {}", i.name, i.distribution.describe());
    }
    for (i, f) in system.time_functions.iter().enumerate() {
        let values: Vec<String> = TIMES
            .iter()
            .map(|&(t, k)| format!("{:016x}", f.eval(t, k).to_bits()))
            .collect();
        let _ = writeln!(
            out,
            "time function {i} {:?} values={}",
            f.description,
            values.join(",")
        );
    }
    for (s, e) in system.initial.iter().enumerate() {
        expression(&mut out, &format!("initial {s}"), e, system);
    }
    for (s, e) in system.rates.iter().enumerate() {
        expression(&mut out, &format!("rate {s}"), e, system);
    }
    out
}

fn check(name: &str, text: &str) {
    let model = parse(text, name).unwrap_or_else(|e| panic!("{e}"));
    let got = dump(&model);
    let path = format!(
        "{}/tests/suite/golden/{name}.txt",
        env!("CARGO_MANIFEST_DIR")
    );
    if std::env::var_os("GPCSIM_BLESS").is_some() {
        std::fs::write(&path, &got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    if got != want {
        for (i, (a, b)) in got.lines().zip(want.lines()).enumerate() {
            assert_eq!(a, b, "{name}: line {} differs from {path}", i + 1);
        }
        assert_eq!(got.lines().count(), want.lines().count(), "{name}: length");
    }
}

#[test]
fn example_models_compile_to_the_recorded_systems() {
    for name in [
        "decay-uniform",
        "decay-gamma",
        "ishigami",
        "oscillator-beta",
    ] {
        check(name, embedded(name).unwrap());
    }
    // The truck with its clutch switched by the stage time, as the file had it before the
    // step-index rule: the same text otherwise, so the same system as recorded then.
    let truck = embedded("truck-launch")
        .unwrap()
        .replace("step(k_step - round(t_shift/dt))", "step(t - t_shift)");
    check("truck-launch-stage-time-clutch", &truck);
}
