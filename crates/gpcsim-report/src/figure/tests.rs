use super::*;
use crate::atomic::tests::{dir_entries, scratch_dir};
use crate::error::Axis;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

fn sample_panel() -> Panel {
    let t = linspace(0.0, 10.0, 200);
    let mean: Vec<f64> = t.iter().map(|t| (-0.3 * t).exp()).collect();
    let lower: Vec<f64> = mean.iter().map(|m| m - 0.1).collect();
    let upper: Vec<f64> = mean.iter().map(|m| m + 0.1).collect();
    Panel::new("Decay panel", "time [s]", "concentration [mol/L]")
        .with_series(Series::band(
            "mean ± 2σ",
            t.clone(),
            lower,
            upper,
            Color::palette(0),
        ))
        .with_series(Series::line(
            "mean",
            t.clone(),
            mean.clone(),
            Color::palette(0),
        ))
        .with_series(Series::dashed(
            "reference",
            t.clone(),
            mean.iter().map(|m| m * 0.9).collect(),
            Color::palette(1),
        ))
        .with_series(Series::points(
            "observed",
            t.iter().step_by(20).copied().collect(),
            mean.iter().step_by(20).copied().collect(),
            Color::palette(2),
        ))
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 24, "PNG too short");
    assert_eq!(&bytes[..8], &PNG_SIGNATURE, "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR", "first chunk must be IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn save_writes_svg_with_text_and_png_with_right_size() {
    let dir = scratch_dir("figure-save");
    let figure = Figure::new("Model <A> & friends", 400, 300).with_panel(sample_panel());
    let written = figure.save(&dir.join("plots/fig1")).expect("save");
    let svg_path = dir.join("plots/fig1.svg");
    let png_path = dir.join("plots/fig1.png");
    assert_eq!(written, vec![svg_path.clone(), png_path.clone()]);

    let svg = std::fs::read_to_string(&svg_path).expect("read svg");
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);
    assert!(svg.trim_end().ends_with("</svg>"));
    for text in [
        "Model &lt;A&gt; &amp; friends",
        "Decay panel",
        "time [s]",
        "concentration [mol/L]",
        "mean ± 2σ",
        "reference",
    ] {
        assert!(svg.contains(text), "SVG lacks {text:?}");
    }
    assert!(svg.contains("<text"));
    assert!(
        svg.contains("<polygon") || svg.contains("<path"),
        "band missing"
    );

    let png = std::fs::read(&png_path).expect("read png");
    assert_eq!(png_size(&png), (400, 300));
    assert!(png.len() > 1000);

    assert_eq!(
        dir_entries(&dir.join("plots")),
        vec!["fig1.png", "fig1.svg"]
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn stem_with_dot_keeps_full_name() {
    let dir = scratch_dir("figure-stem");
    let figure = Figure::new("", 300, 200).with_panel(sample_panel());
    let written = figure.save(&dir.join("run.v2")).expect("save");
    assert_eq!(
        written,
        vec![dir.join("run.v2.svg"), dir.join("run.v2.png")]
    );
    assert_eq!(dir_entries(&dir), vec!["run.v2.png", "run.v2.svg"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn log_panel_with_only_non_positive_data_is_an_error() {
    let dir = scratch_dir("figure-log");
    let mut panel = Panel::new("log", "t", "y");
    panel.y_scale = Scale::Log;
    panel.series.push(Series::line(
        "neg",
        vec![0.0, 1.0, 2.0],
        vec![0.0, -1.0, -2.0],
        Color::BLACK,
    ));
    let figure = Figure::new("bad", 400, 300).with_panel(panel);
    let err = figure.save(&dir.join("bad")).expect_err("must fail");
    assert!(
        matches!(
            err,
            ReportError::NonPositiveOnLogAxis {
                panel: 0,
                axis: Axis::Y,
                ..
            }
        ),
        "{err}"
    );
    assert!(dir_entries(&dir).is_empty(), "nothing may be written");

    let mut panel = Panel::new("logx", "t", "y").with_scales(Scale::Log, Scale::Linear);
    panel.series.push(Series::points(
        "p",
        vec![-1.0, 0.0],
        vec![1.0, 2.0],
        Color::BLACK,
    ));
    let err = Figure::new("", 400, 300)
        .with_panel(panel)
        .validate()
        .expect_err("x");
    assert!(
        matches!(err, ReportError::NonPositiveOnLogAxis { axis: Axis::X, .. }),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn log_axes_skip_non_positive_points_and_clamp_bands() {
    let t = linspace(0.0, 5.0, 100);
    let mean: Vec<f64> = t.iter().map(|t| (-t).exp()).collect();
    // Lower edge goes negative: must be clamped, not dropped or a panic.
    let lower: Vec<f64> = mean.iter().map(|m| m - 0.2).collect();
    let upper: Vec<f64> = mean.iter().map(|m| m + 0.2).collect();
    let panel = Panel::new("log-log", "t [s]", "y [-]")
        .with_scales(Scale::Log, Scale::Log)
        .with_series(Series::band(
            "band",
            t.clone(),
            lower,
            upper,
            Color::palette(3),
        ))
        .with_series(Series::line("mean", t, mean, Color::palette(3)));
    let svg = Figure::new("", 400, 300)
        .with_panel(panel)
        .render_svg()
        .expect("render");
    assert!(svg.contains("log-log"));
}

#[test]
fn mismatched_lengths_are_errors() {
    let line = Panel::new("p", "x", "y").with_series(Series::line(
        "short",
        vec![1.0, 2.0, 3.0],
        vec![1.0, 2.0],
        Color::BLACK,
    ));
    let err = Figure::new("", 400, 300)
        .with_panel(line)
        .validate()
        .expect_err("len");
    match err {
        ReportError::LengthMismatch {
            panel,
            series,
            field,
            expected,
            found,
        } => {
            assert_eq!(
                (panel, series.as_str(), field, expected, found),
                (0, "short", "y", 3, 2)
            );
        }
        other => panic!("unexpected error {other}"),
    }

    let band = Panel::new("p", "x", "y").with_series(Series::band(
        "b",
        vec![1.0, 2.0],
        vec![0.0, 0.0],
        vec![1.0],
        Color::BLACK,
    ));
    let figure = Figure::new("", 400, 300)
        .with_panel(sample_panel())
        .with_panel(band);
    let err = figure.validate().expect_err("len");
    assert!(
        matches!(
            err,
            ReportError::LengthMismatch {
                panel: 1,
                field: "upper",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn nan_points_are_skipped_and_all_nan_is_an_error() {
    let x = vec![0.0, 1.0, f64::NAN, 3.0, 4.0, 5.0, f64::INFINITY];
    let y = vec![1.0, f64::NAN, 2.0, 3.0, f64::NEG_INFINITY, 5.0, 6.0];
    let panel = Panel::new("gaps", "x", "y")
        .with_series(Series::line(
            "gappy",
            x.clone(),
            y.clone(),
            Color::palette(0),
        ))
        .with_series(Series::band(
            "b",
            x.clone(),
            y.clone(),
            y.clone(),
            Color::palette(1),
        ))
        .with_series(Series::points("p", x, y, Color::palette(2)));
    let svg = Figure::new("", 400, 300)
        .with_panel(panel)
        .render_svg()
        .expect("render");
    assert!(!svg.contains("NaN"));

    let panel = Panel::new("all nan", "x", "y").with_series(Series::line(
        "nan",
        vec![f64::NAN; 3],
        vec![1.0; 3],
        Color::BLACK,
    ));
    let err = Figure::new("", 400, 300)
        .with_panel(panel)
        .validate()
        .expect_err("empty");
    assert!(
        matches!(err, ReportError::EmptySeries { panel: 0, .. }),
        "{err}"
    );

    let err = Figure::new("", 400, 300)
        .with_panel(Panel::new("no series", "x", "y"))
        .validate()
        .expect_err("empty");
    assert!(matches!(err, ReportError::EmptySeries { .. }), "{err}");
}

#[test]
fn constant_and_single_point_data_render() {
    let panel = Panel::new("flat", "x", "y")
        .with_series(Series::line(
            "flat",
            vec![1.0, 1.0, 1.0],
            vec![2.0; 3],
            Color::BLACK,
        ))
        .with_series(Series::points(
            "one",
            vec![1.0],
            vec![2.0],
            Color::palette(1),
        ));
    let log = Panel::new("flat log", "x", "y")
        .with_scales(Scale::Log, Scale::Log)
        .with_series(Series::line("zero", vec![3.0], vec![3.0], Color::BLACK));
    let zero = Panel::new("zeros", "x", "y").with_series(Series::line(
        "z",
        vec![0.0, 0.0],
        vec![0.0, 0.0],
        Color::BLACK,
    ));
    let figure = Figure::new("degenerate", 600, 300)
        .with_columns(3)
        .with_panel(panel)
        .with_panel(log)
        .with_panel(zero);
    figure.render_svg().expect("svg");
    let dir = scratch_dir("figure-degenerate");
    figure.save(&dir.join("d")).expect("save");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn invalid_figure_descriptions_are_errors() {
    let ok_panel = sample_panel();
    let err = Figure::new("", 10, 300)
        .with_panel(ok_panel.clone())
        .validate()
        .expect_err("size");
    assert!(
        matches!(err, ReportError::InvalidSize { width: 10, .. }),
        "{err}"
    );

    let err = Figure::new("t", 400, 300)
        .validate()
        .expect_err("no panels");
    assert!(matches!(err, ReportError::NoPanels { .. }), "{err}");

    let err = Figure::new("t", 400, 300)
        .with_panel(ok_panel.clone())
        .with_columns(0)
        .validate()
        .expect_err("columns");
    assert!(matches!(err, ReportError::ZeroColumns { .. }), "{err}");

    let mut crowded = Figure::new("t", 400, 300).with_columns(10);
    crowded.panels = vec![ok_panel.clone(); 10];
    let err = crowded.validate().expect_err("too small");
    assert!(matches!(err, ReportError::PanelTooSmall { .. }), "{err}");

    let mut band = Series::band(
        "b",
        vec![0.0, 1.0],
        vec![0.0; 2],
        vec![1.0; 2],
        Color::BLACK,
    );
    if let Series::Band { opacity, .. } = &mut band {
        *opacity = f64::NAN;
    }
    let err = Figure::new("", 400, 300)
        .with_panel(Panel::new("", "", "").with_series(band))
        .validate()
        .expect_err("opacity");
    assert!(matches!(err, ReportError::InvalidStyle { .. }), "{err}");

    let mut points = Series::points("big", vec![1.0, 2.0], vec![1.0, 2.0], Color::BLACK);
    if let Series::Points { size, .. } = &mut points {
        *size = u32::MAX;
    }
    let err = Figure::new("", 400, 300)
        .with_panel(Panel::new("", "", "").with_series(points))
        .validate()
        .expect_err("marker");
    assert!(matches!(err, ReportError::InvalidStyle { .. }), "{err}");

    let huge = Panel::new("", "", "").with_series(Series::line(
        "h",
        vec![-f64::MAX, f64::MAX],
        vec![0.0, 1.0],
        Color::BLACK,
    ));
    let err = Figure::new("", 400, 300)
        .with_panel(huge)
        .validate()
        .expect_err("overflow");
    assert!(
        matches!(err, ReportError::AxisRangeOverflow { axis: Axis::X, .. }),
        "{err}"
    );

    let err = Figure::new("", 400, 300)
        .with_panel(sample_panel())
        .save(Path::new("/"))
        .expect_err("no file name");
    assert!(matches!(err, ReportError::NoFileName { .. }), "{err}");
}

#[test]
fn smallest_cells_and_extreme_values_do_not_panic() {
    // 2x2 grid at the minimum cell size, with empty texts and extreme data.
    let extreme = Panel::new("", "", "").with_series(Series::line(
        "",
        vec![1e-300, 1e300],
        vec![-1e300, 1e300],
        Color::BLACK,
    ));
    let tiny = Panel::new(
        "a very long panel title that does not fit",
        "x label",
        "y label",
    )
    .with_scales(Scale::Log, Scale::Log)
    .with_series(Series::points(
        "p",
        vec![1e-300, 1e300],
        vec![5e-324, 1e308],
        Color::BLACK,
    ));
    let narrow = Panel::new("narrow", "x", "y").with_series(Series::line(
        "n",
        vec![1.0, 1.0 + 1e-12],
        vec![1e6, 1e6 + 1e-6],
        Color::BLACK,
    ));
    let figure = Figure {
        title: String::new(),
        panels: vec![extreme, tiny, narrow, sample_panel()],
        columns: 2,
        width: 2 * super::prepare::MIN_CELL_WIDTH,
        height: 2 * super::prepare::MIN_CELL_HEIGHT,
    };
    figure.render_svg().expect("svg");
    let dir = scratch_dir("figure-tiny");
    let written = figure.save(&dir.join("tiny")).expect("save");
    let png = std::fs::read(&written[1]).expect("png");
    assert_eq!(png_size(&png), (figure.width, figure.height));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn long_series_are_thinned_but_render() {
    let n = 50_000;
    let t = linspace(0.0, 1.0, n);
    let y: Vec<f64> = t.iter().map(|t| (20.0 * t).sin()).collect();
    let figure = Figure::new("long", 400, 300).with_panel(
        Panel::new("long", "t", "y").with_series(Series::line("sin", t, y, Color::palette(0))),
    );
    let prepared = prepare::prepare(&figure).expect("prepare");
    match &prepared.panels[0].series[0].kind {
        prepare::GeometryKind::Line { runs, .. } => {
            let drawn: usize = runs.iter().map(Vec::len).sum();
            assert!(drawn <= MAX_DRAWN_POINTS + 1, "{drawn}");
            assert_eq!(runs[0].last().map(|p| p.0), Some(1.0));
        }
        other => panic!("unexpected geometry {other:?}"),
    }
    figure.render_svg().expect("svg");
}

#[test]
fn palette_colors_are_distinct_and_cycle() {
    let colors: Vec<Color> = (0..8).map(Color::palette).collect();
    for (i, a) in colors.iter().enumerate() {
        for b in &colors[i + 1..] {
            assert_ne!(a, b);
        }
    }
    assert_eq!(Color::palette(8), Color::palette(0));
}
