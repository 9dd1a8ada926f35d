//! The study figures through the public API: any number of states
//! (pagination), static models as bars, undefined Sobol' indices as gaps,
//! distinct styles for the baseline.
//!
//! Set `GPCSIM_FIGURE_DIR` to keep the rendered figures for a look.

use std::path::{Path, PathBuf};

use gpcsim::distribution::Uniform;
use gpcsim::stats::{SobolTrajectory, Statistics};
use gpcsim::system::{Input, System, TimeGrid};
use gpcsim::test_models::states;
use gpcsim_report::figure::{Figure, LineStyle, Series};
use gpcsim_report::study::{self, Presentation, StudyResults};

/// A system of `n` states and `inputs` inputs (only names matter here).
fn system(n: usize, inputs: usize) -> System {
    let names: Vec<String> = (0..n).map(|s| format!("x{s}")).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut states = states(&names);
    for (s, state) in states.iter_mut().enumerate() {
        if s % 2 == 0 {
            state.unit = "m/s".into();
        }
    }
    System {
        name: "synthetic".into(),
        states,
        inputs: (0..inputs)
            .map(|j| Input {
                name: format!("u{j}"),
                distribution: Uniform::new(-1.0, 1.0).expect("valid").into(),
            })
            .collect(),
        time_functions: Vec::new(),
        initial: vec![Default::default(); n],
        rates: vec![Default::default(); n],
        grid: TimeGrid::new(1.0, 1.0).expect("grid"),
    }
}

/// Statistics at `times` times on [0, 1]; the std is 0 at t = 0 (a known
/// initial value), `scale` shifts the means (for a baseline).
fn statistics(n: usize, times: usize, scale: f64) -> Statistics {
    let mut stats = Statistics::with_capacity(n, times);
    for r in 0..times {
        let t = if times > 1 {
            r as f64 / (times - 1) as f64
        } else {
            0.0
        };
        let mean: Vec<f64> = (0..n)
            .map(|s| scale * (s as f64 + 1.0) * (1.0 - (-3.0 * t).exp()))
            .collect();
        let std: Vec<f64> = (0..n).map(|s| 0.1 * (s as f64 + 1.0) * t).collect();
        stats.push(t, &mean, &std);
    }
    stats
}

/// Sobol' indices as gpcsim reports them: 0 where the variance is 0 (t = 0).
fn sobol(n: usize, inputs: usize, times: usize) -> SobolTrajectory {
    let mut out = SobolTrajectory {
        times: (0..times)
            .map(|r| r as f64 / (times - 1).max(1) as f64)
            .collect(),
        states: n,
        inputs,
        first: Vec::new(),
        total: Vec::new(),
    };
    for r in 0..times {
        for _ in 0..n {
            for j in 0..inputs {
                let (f, t) = if r == 0 {
                    (0.0, 0.0)
                } else {
                    let w = (j + 1) as f64 / (inputs * (inputs + 1) / 2) as f64;
                    (0.9 * w, w)
                };
                out.first.push(f);
                out.total.push(t);
            }
        }
    }
    out
}

fn results<'a>(
    system: &'a System,
    primary: &'a Statistics,
    sobol: Option<&'a SobolTrajectory>,
    baseline: Option<&'a Statistics>,
) -> StudyResults<'a> {
    StudyResults {
        system,
        primary_label: "gPC, degree 4".into(),
        primary,
        sobol,
        baseline,
        baseline_label: "Monte Carlo".into(),
    }
}

/// A fresh directory for a test's files.
fn out_dir(name: &str) -> PathBuf {
    let dir = match std::env::var_os("GPCSIM_FIGURE_DIR") {
        Some(root) => PathBuf::from(root).join(name),
        None => std::env::temp_dir().join(format!(
            "gpcsim-report-study-figures-{}-{name}",
            std::process::id()
        )),
    };
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).expect("dir");
    dir
}

fn done(dir: &Path) {
    if std::env::var_os("GPCSIM_FIGURE_DIR").is_none() {
        std::fs::remove_dir_all(dir).ok();
    }
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("png");
    assert_eq!(&bytes[1..4], b"PNG");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

fn file_names(paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect()
}

#[test]
fn thirty_seven_states_paginate_and_every_page_renders() {
    let n = 37;
    let system = system(n, 3);
    let primary = statistics(n, 101, 1.0);
    let baseline = statistics(n, 101, 1.001);
    let indices = sobol(n, 3, 101);
    let results = results(&system, &primary, Some(&indices), Some(&baseline));

    // The check a caller makes before computing anything.
    study::validate_figures(&system, true, true).expect("figures fit");
    assert!(study::validate_figures(&self::system(0, 3), false, false).is_err());

    let dir = out_dir("thirty-seven");
    let figures: [(&str, Figure); 3] = [
        ("stats", study::stats_figure(&results)),
        (
            "discrepancy",
            study::discrepancy_figure(&results, &baseline),
        ),
        ("sobol_total", study::sobol_figure(&system, &indices)),
    ];
    for (stem, figure) in figures {
        assert_eq!(figure.panels.len(), n);
        assert_eq!(figure.page_count(), 5, "{stem}");
        figure.validate_layout().expect("layout");
        figure.validate().expect("valid");
        let written = figure.save(&dir.join(stem)).expect(stem);
        let expected: Vec<String> = (1..=5)
            .flat_map(|i| [format!("{stem}-{i}.svg"), format!("{stem}-{i}.png")])
            .collect();
        assert_eq!(file_names(&written), expected);
        for png in written
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "png"))
        {
            let (w, h) = png_size(png);
            assert_eq!(w, 1200);
            assert!((300..=1800).contains(&h), "{}: {h}", png.display());
        }
        // Each state's panel is on some page.
        let svgs: String = written
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "svg"))
            .map(|p| std::fs::read_to_string(p).expect("svg"))
            .collect();
        for s in 0..n {
            assert!(svgs.contains(&format!("\nx{s}\n")), "{stem}: x{s} missing");
        }
    }
    done(&dir);
}

#[test]
fn few_states_keep_single_file_names() {
    let system = system(4, 2);
    let primary = statistics(4, 50, 1.0);
    let results = results(&system, &primary, None, None);
    let figure = study::stats_figure(&results);
    assert_eq!(figure.page_count(), 1);
    let dir = out_dir("four");
    let written = figure.save(&dir.join("stats")).expect("save");
    assert_eq!(file_names(&written), ["stats.svg", "stats.png"]);
    assert_eq!(png_size(&written[1]), (1200, 900));
    done(&dir);
}

#[test]
fn baseline_mean_and_band_edges_have_distinct_styles() {
    let system = system(2, 2);
    let primary = statistics(2, 60, 1.0);
    let baseline = statistics(2, 60, 1.01);
    let results = results(&system, &primary, None, Some(&baseline));
    let figure = study::stats_figure(&results);
    let series = &figure.panels[0].series;
    let styles: Vec<(&str, Option<(LineStyle, bool)>)> = series
        .iter()
        .map(|s| match s {
            Series::Line { style, bold, .. } => (s.label(), Some((*style, *bold))),
            _ => (s.label(), None),
        })
        .collect();
    assert_eq!(
        styles,
        [
            ("gPC, degree 4 ± 2σ", None),
            ("gPC, degree 4 mean", Some((LineStyle::Solid, false))),
            ("Monte Carlo mean", Some((LineStyle::DashDot, true))),
            ("Monte Carlo ± 2σ", Some((LineStyle::Dashed, false))),
            ("", Some((LineStyle::Dashed, false))),
        ]
    );
    // Every labelled series looks different from every other.
    let labelled: Vec<_> = styles.iter().filter(|s| !s.0.is_empty()).collect();
    for (i, a) in labelled.iter().enumerate() {
        for b in &labelled[i + 1..] {
            assert_ne!(a.1, b.1, "{} and {} look alike", a.0, b.0);
        }
    }
    let dir = out_dir("styles");
    figure.save(&dir.join("stats")).expect("save");
    done(&dir);
}

#[test]
fn static_models_get_bar_charts() {
    // One Euler step: t = 0 and t = 1 only (as models/ishigami.toml).
    let system = system(3, 3);
    let primary = statistics(3, 2, 1.0);
    let baseline = statistics(3, 2, 1.02);
    let indices = sobol(3, 3, 2);
    let results = results(&system, &primary, Some(&indices), Some(&baseline));

    let stats = study::stats_figure(&results);
    for panel in &stats.panels {
        assert_eq!(panel.x_categories, ["t = 1 s"]);
        assert!(
            panel
                .series
                .iter()
                .all(|s| matches!(s, Series::Bars { .. }))
        );
        assert_eq!(panel.series.len(), 2, "primary and baseline side by side");
    }
    match &stats.panels[2].series[0] {
        Series::Bars { y, errors, .. } => {
            assert_eq!(y, &[primary.mean(1, 2)]);
            assert_eq!(errors, &[2.0 * primary.std(1, 2)]);
        }
        other => panic!("{other:?}"),
    }
    assert!(stats.title.contains("at t = 1 s"), "{}", stats.title);

    let sobol_fig = study::sobol_figure(&system, &indices);
    for panel in &sobol_fig.panels {
        assert_eq!(panel.x_categories, ["u0", "u1", "u2"]);
        let labels: Vec<&str> = panel.series.iter().map(Series::label).collect();
        assert_eq!(labels, ["first-order Sⱼ", "total Sᵀⱼ"]);
        match (&panel.series[0], &panel.series[1]) {
            (Series::Bars { y: first, .. }, Series::Bars { y: total, .. }) => {
                assert_eq!(
                    first,
                    &[
                        indices.first(1, 0, 0),
                        indices.first(1, 0, 1),
                        indices.first(1, 0, 2)
                    ]
                );
                assert_eq!(
                    total,
                    &[
                        indices.total(1, 0, 0),
                        indices.total(1, 0, 1),
                        indices.total(1, 0, 2)
                    ]
                );
            }
            other => panic!("{other:?}"),
        }
    }
    let discrepancy = study::discrepancy_figure(&results, &baseline);
    assert!(
        discrepancy
            .panels
            .iter()
            .all(|p| matches!(p.series[0], Series::Bars { .. }))
    );

    // The caller can ask for curves anyway, or for bars of a long run.
    let curves = study::stats_figure_with(&results, Presentation::Trajectories);
    assert!(matches!(curves.panels[0].series[0], Series::Band { .. }));
    let long = statistics(3, 50, 1.0);
    let long_results = self::results(&system, &long, None, None);
    assert!(matches!(
        study::stats_figure(&long_results).panels[0].series[0],
        Series::Band { .. }
    ));
    assert!(matches!(
        study::stats_figure_with(&long_results, Presentation::Bars).panels[0].series[0],
        Series::Bars { .. }
    ));

    let dir = out_dir("static");
    for (stem, figure) in [
        ("stats", stats),
        ("sobol", sobol_fig),
        ("discrepancy", discrepancy),
    ] {
        figure.validate().expect(stem);
        let written = figure.save(&dir.join(stem)).expect(stem);
        assert_eq!(written.len(), 2);
    }
    done(&dir);
}

#[test]
fn undefined_sobol_indices_are_gaps_not_zeros() {
    let n = 2;
    let system = system(n, 2);
    let times = 21;
    let mut primary = statistics(n, times, 1.0);
    // State 1 is deterministic again at r = 10 (variance 0 there).
    primary.std[10 * n + 1] = 0.0;
    let mut indices = sobol(n, 2, times);
    for j in 0..2 {
        indices.first[(10 * n + 1) * 2 + j] = 0.0;
        indices.total[(10 * n + 1) * 2 + j] = 0.0;
    }

    let with_stats =
        study::sobol_figure_with(&system, &indices, Some(&primary), Presentation::Auto);
    let inferred = study::sobol_figure(&system, &indices);
    for figure in [&with_stats, &inferred] {
        for (s, panel) in figure.panels.iter().enumerate() {
            for series in &panel.series {
                let Series::Line { y, .. } = series else {
                    panic!("{series:?}")
                };
                assert!(y[0].is_nan(), "t = 0 (variance 0) must be a gap");
                assert_eq!(y[10].is_nan(), s == 1, "state {s} at r = 10");
                assert!(y[1..10].iter().all(|v| v.is_finite() && *v > 0.0));
                assert!(y[11..].iter().all(|v| v.is_finite() && *v > 0.0));
            }
        }
    }
    // The statistics decide where they are given: a zero std at r = 5 is a
    // gap even though the indices there are not all 0.
    primary.std[5 * n] = 0.0;
    let figure = study::sobol_figure_with(&system, &indices, Some(&primary), Presentation::Auto);
    let Series::Line { y, .. } = &figure.panels[0].series[0] else {
        panic!()
    };
    assert!(y[5].is_nan());

    // A state with variance 0 everywhere: a panel with a note, and the
    // figure still renders.
    let flat = Statistics {
        std: vec![0.0; primary.std.len()],
        ..primary.clone()
    };
    let figure = study::sobol_figure_with(&system, &indices, Some(&flat), Presentation::Auto);
    assert!(figure.panels.iter().all(|p| p.note.contains("undefined")));
    figure.validate().expect("valid");
    let svg = figure.render_svg().expect("svg");
    assert!(svg.contains("undefined: the variance is 0 at every time"));

    let dir = out_dir("sobol-gaps");
    with_stats.save(&dir.join("sobol_total")).expect("save");
    figure.save(&dir.join("sobol_flat")).expect("save");
    // Static model whose output is deterministic at the end: bars undefined.
    let two = statistics(n, 2, 1.0);
    let two = Statistics {
        std: vec![0.0; two.std.len()],
        ..two
    };
    let static_fig =
        study::sobol_figure_with(&system, &sobol(n, 2, 2), Some(&two), Presentation::Auto);
    assert!(
        static_fig
            .panels
            .iter()
            .all(|p| p.note == "undefined: the variance is 0")
    );
    static_fig
        .save(&dir.join("sobol_static_flat"))
        .expect("save");
    done(&dir);
}

#[test]
fn convergence_figure_paginates_too() {
    use gpcsim::convergence::{ConvergenceResult, ConvergenceRow, Method};
    let system = system(20, 1);
    let mut rows = Vec::new();
    for state in &system.states {
        for (method, size, rmse, flops) in [
            (Method::Mc, 100, 1e-2, 1_000),
            (Method::Mc, 10_000, 1e-3, 100_000),
            (Method::Gpc, 2, 1e-4, 500),
            (Method::Gpc, 4, 1e-7, 2_000),
        ] {
            rows.push(ConvergenceRow {
                method,
                size,
                state: state.name.clone(),
                rmse_mean: rmse,
                rmse_std: rmse,
                flops_per_step: flops,
                wall_s_per_step: flops as f64 * 1e-9,
                equivalent_mc_samples: 1.0,
            });
        }
    }
    let result = ConvergenceResult {
        rows,
        equivalences: Vec::new(),
        reference: Statistics::with_capacity(20, 0),
        reference_degree: 8,
        steps: 10,
        mc_flops_per_sample_step: 10,
        mc_wall_s_per_sample_step: 1e-8,
    };
    let figure = study::convergence::figure(&system, &result, study::convergence::CostAxis::Flops);
    assert_eq!(figure.page_count(), 3);
    let dir = out_dir("convergence");
    let written = figure.save(&dir.join("rmse_vs_flops")).expect("save");
    assert_eq!(written.len(), 6);
    done(&dir);
}
