//! `gpcsim bench --scaling`: how the cost of each method grows with the problem.
//!
//! ```text
//! Galerkin online:  seconds per Euler step against M = C(n + p, p) and against the nonzeros
//!                   one right-hand side reads (Galerkin::nonzeros_per_rhs), for
//!                   n = 4, p = 1..8 and p = 3, n = 2..12;
//! collocation:      the whole run, n = 4, p = 1..7 ((p + 1)⁴ Gauss nodes);
//! Monte Carlo:      the whole run against N;
//! every case:       peak heap bytes above what was live before it (a counting allocator).
//! ```
//!
//! The growth exponent is the least-squares slope of `log(time)` against `log(size)`; the
//! ideal of a sparse kernel is time ∝ nonzeros read (slope 1 against them), and the column
//! `ns_per_nonzero` shows where a case leaves it.
//!
//! **The model family** ("truck family, n inputs"): the truck launch of
//! `models/truck-launch.toml`, whose term structure it keeps (quadratic state products, inputs
//! times linear states, additive inputs), with its four Gaussian inputs `c, u1, d, lambda_c`
//! taken in that order as uncertain (the rest at their means) for n ≤ 4, and for n > 4
//! `n − 4` further zero-mean Gaussian shaft-stiffness parts `c_5 … c_n` (std 2 % of `c`'s
//! mean) adding to `c` in the shaft-torque rate: each new input adds its own multiplier group.
//! n = 4 is the truck itself.
//!
//! ## Reference
//! S. Williams, A. Waterman, D. Patterson, "Roofline: an insightful visual performance model
//! for multicore architectures", Commun. ACM 52(4), 2009 (cost against data touched).

use super::peak::Peak;
use gpcsim::collocation::Collocation;
use gpcsim::galerkin::Galerkin;
use gpcsim::method::Checks;
use gpcsim::montecarlo::MonteCarlo;
use gpcsim_report::csv::{CsvOut, Field};
use gpcsim_report::{Color, Figure, Panel, Scale, Series};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Degrees of the n = 4 sweep.
const DEGREES: std::ops::RangeInclusive<usize> = 1..=8;
/// Degrees of the collocation sweep (n = 4): its cost grows as nodes × M (it projects every
/// recorded step), so p = 8 alone would take half the study's minute.
const COLLOCATION_DEGREES: std::ops::RangeInclusive<usize> = 1..=7;
/// Input counts of the p = 3 sweep.
const INPUTS: std::ops::RangeInclusive<usize> = 2..=12;
/// Degree of the input sweep.
const INPUT_SWEEP_DEGREE: usize = 3;
/// Monte Carlo sizes.
const SAMPLES: [u64; 5] = [1_000, 3_000, 10_000, 30_000, 100_000];
/// Each online measurement runs about this long (enough steps to swamp the timer's
/// resolution, few enough to keep the study under a minute).
const ONLINE_SECONDS: f64 = 0.04;
/// Repetitions of each online measurement (best and median reported).
const ONLINE_REPEAT: usize = 9;

/// The truck's uncertain inputs in the order the family makes them uncertain: name, mean, std.
const TRUCK_INPUTS: [(&str, f64, f64); 4] = [
    ("c", 20000.0, 2000.0),
    ("u1", 120.0, 24.0),
    ("d", 150.0, 15.0),
    ("lambda_c", 0.0, 20.0),
];
/// The same inputs in the order of `models/truck-launch.toml`.
const TRUCK_ORDER: [(&str, f64, f64); 4] = [
    TRUCK_INPUTS[0],
    TRUCK_INPUTS[2],
    TRUCK_INPUTS[1],
    TRUCK_INPUTS[3],
];
/// Std of each further stiffness part, N·m/rad: 2 % of `c`'s mean.
const EXTRA_STIFFNESS_STD: f64 = 400.0;

/// The truck family's model with `n` uncertain inputs (see the module docs).
pub fn truck_family(n: usize) -> anyhow::Result<gpcsim_model::Model> {
    anyhow::ensure!(n >= 1, "the truck family needs at least one input, got {n}");
    let text = gpcsim_model::embedded("truck-launch")
        .ok_or_else(|| anyhow::anyhow!("embedded truck model missing"))?;
    let (head, rest) = text
        .split_once("[[input]]")
        .ok_or_else(|| anyhow::anyhow!("the embedded truck has no [[input]]"))?;
    let tail = &rest[rest
        .find("[let]")
        .ok_or_else(|| anyhow::anyhow!("the embedded truck has no [let]"))?..];
    let mut s = head.replace(
        "name = \"truck-launch\"",
        &format!("name = \"truck-family-n{n}\""),
    );
    // Inputs beyond n stay constants at their means ([constants] is the table open here).
    for (name, mean, _) in TRUCK_INPUTS.iter().skip(n) {
        s += &format!("{name} = {mean:?}\n");
    }
    s += "\n";
    // The uncertain ones in the truck's own order, so that n = 4 is the truck.
    let uncertain = |name: &str| TRUCK_INPUTS[..n.min(4)].iter().any(|i| i.0 == name);
    for (name, mean, std) in TRUCK_ORDER.iter().filter(|i| uncertain(i.0)) {
        s += &format!(
            "[[input]]\nname = \"{name}\"\ndistribution = \"normal\"\nmean = {mean:?}\nstd = {std:?}\n\n"
        );
    }
    let extra: Vec<String> = (5..=n).map(|j| format!("c_{j}")).collect();
    for name in &extra {
        s += &format!(
            "[[input]]\nname = \"{name}\"\ndistribution = \"normal\"\nmean = 0.0\nstd = {EXTRA_STIFFNESS_STD:?}\n\n"
        );
    }
    let stiffness = std::iter::once("c".to_string())
        .chain(extra)
        .collect::<Vec<_>>()
        .join(" + ");
    let old_rate = "rate = \"c*(omega_s - omega_r)";
    anyhow::ensure!(
        tail.contains(old_rate),
        "the embedded truck's shaft-torque rate changed"
    );
    s += &tail.replace(
        old_rate,
        &format!("rate = \"({stiffness})*(omega_s - omega_r)"),
    );
    Ok(gpcsim_model::parse(&s, &format!("truck-family-n{n}.toml"))?)
}

/// One measured case.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Case {
    /// `galerkin`, `collocation` or `montecarlo`.
    pub method: &'static str,
    /// Which sweep: `n=4` or `p=3` (Galerkin), or the method's own.
    pub sweep: &'static str,
    /// Uncertain inputs.
    pub inputs: usize,
    /// Degree (0 for Monte Carlo).
    pub degree: usize,
    /// Basis size M (0 for Monte Carlo).
    pub terms: usize,
    /// Samples or nodes (0 for Galerkin).
    pub samples: u64,
    /// Tensor and multiplier entries per right-hand side (Galerkin).
    pub nonzeros: u64,
    /// FLOPs per time step (whole method).
    pub flops_per_step: u64,
    /// Offline phase (Galerkin), seconds.
    pub offline_s: f64,
    /// Best seconds per time step (Galerkin online, one core) or of the whole run (others).
    pub seconds: f64,
    /// Median of the repetitions, same unit: the spread says how far to trust `seconds`.
    pub seconds_median: f64,
    /// Peak heap bytes of the case (offline and online for Galerkin).
    pub peak_bytes: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Galerkin of degree `p` on the family with `n` inputs: offline once, then the online step
/// timed on one core.
fn galerkin_case(sweep: &'static str, n: usize, p: usize) -> anyhow::Result<Case> {
    let model = truck_family(n)?;
    let problem = model.problem();
    let peak = Peak::start();
    let t = Instant::now();
    let g = Galerkin::new(&problem, p, model.settings)?;
    let offline_s = t.elapsed().as_secs_f64();
    let mut ws = g.workspace();
    let steps_max = problem.grid.steps();
    let one_core = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut run = |steps: usize| -> anyhow::Result<f64> {
        let mut x = g.initial().to_vec();
        let t = Instant::now();
        one_core.install(|| g.predict(0, steps, &mut x, &mut ws, None))?;
        Ok(t.elapsed().as_secs_f64() / steps as f64)
    };
    let estimate = run(10.min(steps_max))?;
    let steps = ((ONLINE_SECONDS / estimate) as usize).clamp(10, steps_max);
    let times = (0..ONLINE_REPEAT)
        .map(|_| run(steps))
        .collect::<anyhow::Result<Vec<f64>>>()?;
    Ok(Case {
        method: "galerkin",
        sweep,
        inputs: n,
        degree: p,
        terms: g.terms(),
        samples: 0,
        nonzeros: g.nonzeros_per_rhs(),
        flops_per_step: g.flops_per_step(),
        offline_s,
        seconds: times.iter().copied().fold(f64::INFINITY, f64::min),
        seconds_median: median(times),
        peak_bytes: peak.bytes(),
    })
}

/// Checks off: the method alone is measured (the error estimate would run a second degree).
fn bare_checks() -> Checks {
    Checks {
        estimate: false,
        stability: false,
        ..Checks::default()
    }
}

fn collocation_case(p: usize) -> anyhow::Result<Case> {
    let model = truck_family(4)?;
    let problem = model.problem();
    let peak = Peak::start();
    let t = Instant::now();
    let r = Collocation::new(p)
        .with_settings(model.settings)
        .with_checks(bare_checks())
        .run(&problem)?;
    let s = t.elapsed().as_secs_f64();
    Ok(Case {
        method: "collocation",
        sweep: "n=4",
        inputs: 4,
        degree: p,
        terms: r.pce.basis.len(),
        samples: r.nodes as u64,
        nonzeros: 0,
        flops_per_step: r.flops_per_node_step * r.nodes as u64,
        offline_s: 0.0,
        seconds: s,
        seconds_median: s,
        peak_bytes: peak.bytes(),
    })
}

fn montecarlo_case(samples: u64) -> anyhow::Result<Case> {
    let model = truck_family(4)?;
    let problem = model.problem();
    let peak = Peak::start();
    let t = Instant::now();
    let r = MonteCarlo::new(samples, 1)?
        .with_settings(model.settings)
        .with_checks(bare_checks())
        .run(&problem, &mut |_, _| {})?;
    let s = t.elapsed().as_secs_f64();
    Ok(Case {
        method: "montecarlo",
        sweep: "N",
        inputs: 4,
        degree: 0,
        terms: 0,
        samples,
        nonzeros: 0,
        flops_per_step: r.flops_per_step,
        offline_s: 0.0,
        seconds: s,
        seconds_median: s,
        peak_bytes: peak.bytes(),
    })
}

/// Least-squares slope of `log y` against `log x`: the growth exponent.
///
/// ```text
/// slope = Σ (u − ū)(v − v̄) / Σ (u − ū)²,   u = ln x, v = ln y
/// ```
pub fn loglog_slope(x: &[f64], y: &[f64]) -> f64 {
    let u: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let v: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = u.len() as f64;
    let (mu, mv) = (u.iter().sum::<f64>() / n, v.iter().sum::<f64>() / n);
    let sxy: f64 = u.iter().zip(&v).map(|(a, b)| (a - mu) * (b - mv)).sum();
    let sxx: f64 = u.iter().map(|a| (a - mu) * (a - mu)).sum();
    sxy / sxx
}

/// The fitted exponents of a study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Exponents {
    /// Galerkin seconds per step against M, n = 4 sweep.
    pub galerkin_n4_vs_terms: f64,
    /// Galerkin seconds per step against M, p = 3 sweep.
    pub galerkin_p3_vs_terms: f64,
    /// Galerkin seconds per step against nonzeros read, both sweeps (ideal: 1).
    pub galerkin_vs_nonzeros: f64,
    /// Nonzeros read against M, n = 4 sweep.
    pub nonzeros_n4_vs_terms: f64,
    /// Nonzeros read against M, p = 3 sweep.
    pub nonzeros_p3_vs_terms: f64,
    /// Monte Carlo seconds against N (ideal: 1).
    pub montecarlo_vs_samples: f64,
    /// Collocation seconds against nodes (ideal: 1).
    pub collocation_vs_nodes: f64,
}

/// Runs every case, in order, reporting each as it completes.
pub fn run_study(report: &mut dyn FnMut(&Case)) -> anyhow::Result<(Vec<Case>, Exponents)> {
    let mut cases = Vec::new();
    let mut push = |c: Case, cases: &mut Vec<Case>| {
        report(&c);
        cases.push(c);
    };
    for p in DEGREES {
        push(galerkin_case("n=4", 4, p)?, &mut cases);
    }
    for n in INPUTS {
        push(galerkin_case("p=3", n, INPUT_SWEEP_DEGREE)?, &mut cases);
    }
    for p in COLLOCATION_DEGREES {
        push(collocation_case(p)?, &mut cases);
    }
    for n in SAMPLES {
        push(montecarlo_case(n)?, &mut cases);
    }
    let pick = |method: &str, sweep: &str, x: fn(&Case) -> f64, y: fn(&Case) -> f64| {
        let sel: Vec<&Case> = cases
            .iter()
            .filter(|c| c.method == method && (sweep.is_empty() || c.sweep == sweep))
            .collect();
        loglog_slope(
            &sel.iter().map(|c| x(c)).collect::<Vec<_>>(),
            &sel.iter().map(|c| y(c)).collect::<Vec<_>>(),
        )
    };
    let exponents = Exponents {
        galerkin_n4_vs_terms: pick("galerkin", "n=4", |c| c.terms as f64, |c| c.seconds),
        galerkin_p3_vs_terms: pick("galerkin", "p=3", |c| c.terms as f64, |c| c.seconds),
        galerkin_vs_nonzeros: pick("galerkin", "", |c| c.nonzeros as f64, |c| c.seconds),
        nonzeros_n4_vs_terms: pick("galerkin", "n=4", |c| c.terms as f64, |c| c.nonzeros as f64),
        nonzeros_p3_vs_terms: pick("galerkin", "p=3", |c| c.terms as f64, |c| c.nonzeros as f64),
        montecarlo_vs_samples: pick("montecarlo", "", |c| c.samples as f64, |c| c.seconds),
        collocation_vs_nodes: pick("collocation", "", |c| c.samples as f64, |c| c.seconds),
    };
    Ok((cases, exponents))
}

/// Writes `scaling.csv`, `scaling.json` and the figure `scaling.{svg,png}` into `dir`;
/// returns the written paths.
pub fn write(
    dir: &Path,
    cases: &[Case],
    exponents: &Exponents,
    summary: &serde_json::Value,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut csv = CsvOut::create(
        &dir.join("scaling.csv"),
        &[
            "method",
            "sweep",
            "inputs",
            "degree",
            "terms",
            "samples",
            "nonzeros_per_rhs",
            "flops_per_step",
            "offline_s",
            "seconds",
            "seconds_median",
            "ns_per_nonzero",
            "peak_bytes",
        ],
    )?;
    for c in cases {
        csv.row(&[
            Field::from(c.method),
            Field::from(c.sweep),
            Field::UInt(c.inputs as u64),
            Field::UInt(c.degree as u64),
            Field::UInt(c.terms as u64),
            Field::UInt(c.samples),
            Field::UInt(c.nonzeros),
            Field::UInt(c.flops_per_step),
            Field::Num(c.offline_s),
            Field::Num(c.seconds),
            Field::Num(c.seconds_median),
            Field::Num(ns_per_nonzero(c)),
            Field::UInt(c.peak_bytes as u64),
        ])?;
    }
    let mut written = vec![csv.finish()?];
    gpcsim_report::json::write_json_atomic(&dir.join("scaling.json"), summary)?;
    written.push(dir.join("scaling.json"));
    written.extend(figure(cases, exponents).save(&dir.join("scaling"))?);
    Ok(written)
}

/// Nanoseconds per nonzero read (Galerkin; NaN for the others).
pub fn ns_per_nonzero(c: &Case) -> f64 {
    if c.nonzeros == 0 {
        f64::NAN
    } else {
        c.seconds * 1e9 / c.nonzeros as f64
    }
}

fn series(
    cases: &[Case],
    method: &str,
    sweep: &str,
    x: fn(&Case) -> f64,
    y: fn(&Case) -> f64,
) -> (Vec<f64>, Vec<f64>) {
    cases
        .iter()
        .filter(|c| c.method == method && (sweep.is_empty() || c.sweep == sweep))
        .map(|c| (x(c), y(c)))
        .unzip()
}

fn figure(cases: &[Case], e: &Exponents) -> Figure {
    let (c0, c1, c2, grey) = (
        Color::palette(0),
        Color::palette(1),
        Color::palette(2),
        Color::GREY,
    );
    let terms = |c: &Case| c.terms as f64;
    let secs = |c: &Case| c.seconds;
    let (x4, y4) = series(cases, "galerkin", "n=4", terms, secs);
    let (x3, y3) = series(cases, "galerkin", "p=3", terms, secs);
    let online = Panel::new(
        "Galerkin online, one core",
        "basis size M",
        "seconds per Euler step",
    )
    .with_scales(Scale::Log, Scale::Log)
    .with_series(Series::line(
        format!("n = 4, p = 1..8 (slope {:.2})", e.galerkin_n4_vs_terms),
        x4,
        y4,
        c0,
    ))
    .with_series(Series::line(
        format!("p = 3, n = 2..12 (slope {:.2})", e.galerkin_p3_vs_terms),
        x3,
        y3,
        c1,
    ));
    let nnz = |c: &Case| c.nonzeros as f64;
    let (xa, ya) = series(cases, "galerkin", "n=4", nnz, secs);
    let (xb, yb) = series(cases, "galerkin", "p=3", nnz, secs);
    // The ideal through the cheapest-per-nonzero case: time ∝ nonzeros.
    let best_rate = cases
        .iter()
        .filter(|c| c.method == "galerkin")
        .map(|c| c.seconds / c.nonzeros as f64)
        .fold(f64::INFINITY, f64::min);
    let (lo, hi) = xa
        .iter()
        .chain(&xb)
        .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    let nonzeros = Panel::new(
        "Galerkin online against the data it reads",
        "tensor and multiplier nonzeros per right-hand side",
        "seconds per Euler step",
    )
    .with_scales(Scale::Log, Scale::Log)
    .with_series(Series::dashed(
        "ideal: time ∝ nonzeros",
        vec![lo, hi],
        vec![lo * best_rate, hi * best_rate],
        grey,
    ))
    .with_series(Series::points("n = 4, p = 1..8", xa, ya, c0))
    .with_series(Series::points("p = 3, n = 2..12", xb, yb, c1));
    let samples = |c: &Case| c.samples as f64;
    let (xm, ym) = series(cases, "montecarlo", "", samples, secs);
    let (xc, yc) = series(cases, "collocation", "", samples, secs);
    let sampling = Panel::new(
        "Sampling methods, all cores",
        "samples N / collocation nodes",
        "seconds, whole run",
    )
    .with_scales(Scale::Log, Scale::Log)
    .with_series(Series::line(
        format!("Monte Carlo (slope {:.2})", e.montecarlo_vs_samples),
        xm,
        ym,
        c2,
    ))
    .with_series(Series::line(
        format!(
            "collocation n = 4, p = 1..7 (slope {:.2})",
            e.collocation_vs_nodes
        ),
        xc,
        yc,
        c1,
    ));
    let mib = |c: &Case| c.peak_bytes as f64 / (1 << 20) as f64;
    let (gm, gy) = series(cases, "galerkin", "", terms, mib);
    let (mm, my) = series(cases, "montecarlo", "", samples, mib);
    let (cm, cy) = series(cases, "collocation", "", samples, mib);
    let memory = Panel::new(
        "Peak heap memory of each case",
        "M (Galerkin) / nodes / samples N",
        "MiB",
    )
    .with_scales(Scale::Log, Scale::Log)
    .with_series(Series::points("Galerkin, both sweeps", gm, gy, c0))
    .with_series(Series::line("collocation", cm, cy, c1))
    .with_series(Series::line("Monte Carlo", mm, my, c2));
    Figure::new("gpcsim bench --scaling", 1400, 1000)
        .with_columns(2)
        .with_panel(online)
        .with_panel(nonzeros)
        .with_panel(sampling)
        .with_panel(memory)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The slope of an exact power law is its exponent.
    #[test]
    fn slope_of_a_power_law() {
        let x = [1.0, 2.0, 5.0, 40.0];
        let y: Vec<f64> = x.iter().map(|v: &f64| 3.0 * v.powf(1.7)).collect();
        assert!((loglog_slope(&x, &y) - 1.7).abs() < 1e-12);
    }

    /// The family's n = 4 member is the truck itself; the others have n inputs and the same
    /// states.
    #[test]
    fn family_members() {
        let truck = gpcsim_model::parse(
            gpcsim_model::embedded("truck-launch").unwrap(),
            "truck-launch.toml",
        )
        .unwrap();
        let four = truck_family(4).unwrap();
        assert_eq!(four.system.inputs.len(), 4);
        assert_eq!(
            format!("{:?}", four.system.rates),
            format!("{:?}", truck.system.rates)
        );
        for n in [2, 3, 7, 12] {
            let m = truck_family(n).unwrap();
            assert_eq!(m.system.inputs.len(), n, "n = {n}");
            assert_eq!(m.system.states.len(), 4);
        }
    }
}
