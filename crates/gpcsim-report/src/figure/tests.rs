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

/// The prepared geometry of the first page.
fn first_page(figure: &Figure) -> prepare::Prepared<'_> {
    figure.validate().expect("valid");
    let layout = prepare::page_layouts(figure).expect("layout").remove(0);
    prepare::prepare_page(figure, layout).expect("prepare")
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
        panels_per_page: None,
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
    let prepared = first_page(&figure);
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

// ---------------------------------------------------------------------------
// Pagination

fn numbered_panels(n: usize) -> Vec<Panel> {
    (0..n)
        .map(|i| {
            let t = linspace(0.0, 1.0, 20);
            let y: Vec<f64> = t.iter().map(|t| (i as f64 + 1.0) * t).collect();
            Panel::new(format!("state {i}"), "t [s]", "y [-]").with_series(Series::line(
                "y",
                t,
                y,
                Color::palette(i),
            ))
        })
        .collect()
}

#[test]
fn many_panels_paginate_and_every_page_renders() {
    // 37 panels in one 1200 x (450 per row) figure is 8550 px high: refused
    // up front, by the data-free check.
    let mut single = Figure::new("37 states", 1200, 450 * 19).with_columns(2);
    single.panels = numbered_panels(37);
    assert!(matches!(
        single.validate_layout(),
        Err(ReportError::InvalidSize { height: 8550, .. })
    ));
    assert!(matches!(
        single.validate(),
        Err(ReportError::InvalidSize { .. })
    ));

    let mut figure = Figure::new("37 states", 1200, 1800)
        .with_columns(2)
        .with_panels_per_page(8);
    figure.panels = numbered_panels(37);
    figure.validate_layout().expect("layout");
    figure.validate().expect("valid");
    assert_eq!(figure.page_count(), 5);
    let layouts = prepare::page_layouts(&figure).expect("layouts");
    assert_eq!(
        layouts.iter().map(|l| l.count).collect::<Vec<_>>(),
        [8, 8, 8, 8, 5]
    );
    // Full pages are the figure's size; the last (3 rows) is shorter, with
    // cells of the same size.
    assert!(layouts[..4].iter().all(|l| l.height == 1800 && l.rows == 4));
    let title = layouts[0].title_height;
    assert_eq!(layouts[4].rows, 3);
    assert_eq!(layouts[4].height - title, (1800 - title) / 4 * 3);
    assert_eq!(layouts[2].title, "37 states (page 3/5)");
    assert_eq!(layouts[4].first, 32);

    let dir = scratch_dir("figure-pages");
    let written = figure.save(&dir.join("stats")).expect("save");
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    let expected: Vec<String> = (1..=5)
        .flat_map(|i| [format!("stats-{i}.svg"), format!("stats-{i}.png")])
        .collect();
    assert_eq!(names, expected);
    for (path, layout) in written.iter().skip(1).step_by(2).zip(&layouts) {
        let png = std::fs::read(path).expect("png");
        assert_eq!(png_size(&png), (1200, layout.height));
    }
    // Every panel is on its page, in order.
    for (page, path) in written.iter().step_by(2).enumerate() {
        let svg = std::fs::read_to_string(path).expect("svg");
        for i in page * 8..(page * 8 + 8).min(37) {
            assert!(
                svg.contains(&format!("\nstate {i}\n")),
                "page {page} lacks {i}"
            );
        }
    }
    assert_eq!(figure.render_svg_pages().expect("pages").len(), 5);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn pagination_errors_name_panels_by_figure_index() {
    let mut figure = Figure::new("", 800, 900)
        .with_columns(2)
        .with_panels_per_page(4);
    figure.panels = numbered_panels(9);
    figure.panels[6]
        .series
        .push(Series::line("bad", vec![0.0, 1.0], vec![0.0], Color::BLACK));
    assert!(matches!(
        figure.validate(),
        Err(ReportError::LengthMismatch { panel: 6, .. })
    ));
    // Too many rows per page for the height: the layout check says so.
    let mut crowded = Figure::new("", 800, 300)
        .with_columns(1)
        .with_panels_per_page(8);
    crowded.panels = numbered_panels(9);
    assert!(matches!(
        crowded.validate_layout(),
        Err(ReportError::PanelTooSmall { .. })
    ));
}

#[test]
fn one_page_figures_keep_their_names() {
    let mut figure = Figure::new("", 800, 900)
        .with_columns(2)
        .with_panels_per_page(8);
    figure.panels = numbered_panels(8);
    assert_eq!(figure.page_count(), 1);
    assert_eq!(
        figure.page_stems(Path::new("out/stats")),
        [Path::new("out/stats")]
    );
    figure.panels = numbered_panels(12);
    figure.panels_per_page = std::num::NonZeroUsize::new(1);
    let stems = figure.page_stems(Path::new("out/stats"));
    assert_eq!(stems.len(), 12);
    assert_eq!(stems[0], Path::new("out/stats-01"));
    assert_eq!(stems[11], Path::new("out/stats-12"));
    assert_eq!(
        super::page_path(Path::new("out/fig.svg"), 1, 3),
        Path::new("out/fig-2.svg")
    );
    assert_eq!(
        super::page_path(Path::new("out/fig.svg"), 0, 1),
        Path::new("out/fig.svg")
    );
}

// ---------------------------------------------------------------------------
// Text on the baseline

/// Rows and columns of the dark pixels of an RGB buffer of width `w`.
fn ink(buffer: &[u8], w: usize, threshold: u8) -> Vec<(usize, usize)> {
    buffer
        .chunks(3)
        .enumerate()
        .filter(|(_, px)| px[0] < threshold)
        .map(|(i, _)| (i / w, i % w))
        .collect()
}

/// The column ranges of the glyphs (connected runs of inked columns).
fn glyph_columns(ink: &[(usize, usize)]) -> Vec<(usize, usize)> {
    let mut columns: Vec<usize> = ink.iter().map(|p| p.1).collect();
    columns.sort_unstable();
    columns.dedup();
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for c in columns {
        match runs.last_mut() {
            Some(run) if run.1 + 1 == c => run.1 = c,
            _ => runs.push((c, c)),
        }
    }
    runs
}

/// (top, bottom) rows of the ink within a column range.
fn rows_of(ink: &[(usize, usize)], (c0, c1): (usize, usize)) -> (usize, usize) {
    let rows = ink.iter().filter(|p| (c0..=c1).contains(&p.1)).map(|p| p.0);
    let (mut top, mut bottom) = (usize::MAX, 0);
    for r in rows {
        top = top.min(r);
        bottom = bottom.max(r);
    }
    (top, bottom)
}

#[test]
fn decimal_point_sits_on_the_digits_baseline() {
    use super::text::{HAlign, Placement, VAlign};
    let (w, h) = (80usize, 40usize);
    let baseline = 28usize;
    // Fractional sizes, as the panels derive them, and whole ones.
    for size in [9.0, 10.2, 11.0, 12.0, 12.5, 13.0, 13.6, 14.5, 15.3, 16.0] {
        let at = Placement::new((10, baseline as i32), HAlign::Left, VAlign::Baseline);
        let buffer =
            super::render::render_text_rgb("0.5", size, (w as u32, h as u32), at).expect("render");
        // Pixels at least ~40 % covered.
        let dark = ink(&buffer, w, 160);
        let glyphs = glyph_columns(&dark);
        assert_eq!(glyphs.len(), 3, "size {size}: glyphs {glyphs:?}");
        let (zero, dot, five) = (
            rows_of(&dark, glyphs[0]),
            rows_of(&dark, glyphs[1]),
            rows_of(&dark, glyphs[2]),
        );
        // The point's ink ends on the digits' bottom row, the baseline.
        assert_eq!(dot.1, five.1, "size {size}: dot {dot:?}, five {five:?}");
        assert!(zero.1.abs_diff(dot.1) <= 1, "size {size}");
        assert_eq!(dot.1, baseline - 1, "size {size}");
        // ... and stays in the lower third of the digits.
        let digit_height = five.1 - five.0 + 1;
        assert!(
            dot.0 > five.0 + 2 * digit_height / 3 - 1,
            "size {size}: dot {dot:?} five {five:?}"
        );
        // The point keeps its side bearings: similar gaps on both sides.
        let left_gap = glyphs[1].0 - glyphs[0].1;
        let right_gap = glyphs[2].0 - glyphs[1].1;
        assert!(left_gap >= 2 && right_gap >= 2, "size {size}: {glyphs:?}");
        assert!(left_gap <= 4 && right_gap <= 4, "size {size}: {glyphs:?}");
        assert!(left_gap.abs_diff(right_gap) <= 1, "size {size}: {glyphs:?}");
    }
}

#[test]
fn plotters_own_text_path_raises_the_point() {
    // The cause, for the record: plotters' ab_glyph path truncates each
    // glyph's offset toward zero and drops side bearings, so at some sizes
    // its "0.5" has the point above the digits' baseline.
    use plotters::prelude::*;
    super::render::render_text_rgb("", 10.0, (8, 8), {
        use super::text::{HAlign, Placement, VAlign};
        Placement::new((0, 0), HAlign::Left, VAlign::Top)
    })
    .expect("font registered");
    let (w, h) = (80usize, 40usize);
    let mut raised = 0;
    for size in [10.2, 11.0, 12.5, 13.0, 13.6, 14.5, 15.3] {
        let mut buffer = vec![255u8; w * h * 3];
        {
            let root =
                BitMapBackend::with_buffer(&mut buffer, (w as u32, h as u32)).into_drawing_area();
            let style = TextStyle::from((FontFamily::SansSerif, size)).color(&BLACK);
            root.draw_text("0.5", &style, (10, 5)).expect("draw");
            root.present().expect("present");
        }
        let dark = ink(&buffer, w, 160);
        let glyphs = glyph_columns(&dark);
        if glyphs.len() == 3 {
            let (dot, five) = (rows_of(&dark, glyphs[1]), rows_of(&dark, glyphs[2]));
            raised += usize::from(dot.1 < five.1);
        } else {
            // The point merged with the 0: drawn against it.
            raised += 1;
        }
    }
    assert!(raised > 0, "plotters' path no longer misplaces the point");
}

#[test]
fn tick_labels_render_through_the_painter() {
    // The PNG of a panel with decimal ticks has its text drawn (not empty
    // labels): dark pixels left of the plot area.
    let figure = Figure::new("", 400, 300).with_panel(sample_panel());
    let prepared = first_page(&figure);
    let buffer = super::render::render_rgb(&prepared).expect("render");
    let reports = super::render::render_report(&prepared).expect("report");
    let plot = reports[0].plot;
    let w = 400usize;
    let label_ink = ink(&buffer, w, 100)
        .into_iter()
        .filter(|&(r, c)| (c as f64) < plot.x0 - 8.0 && (r as f64) > plot.y0)
        .count();
    assert!(label_ink > 30, "{label_ink}");
}

// ---------------------------------------------------------------------------
// Legends

/// Maps a pixel of the plot area back to data coordinates (linear axes).
fn to_data(plot: &super::legend::Rect, x: AxisLike, y: AxisLike, p: (f64, f64)) -> (f64, f64) {
    (
        x.0 + (p.0 - plot.x0) / (plot.x1 - plot.x0) * (x.1 - x.0),
        y.1 - (p.1 - plot.y0) / (plot.y1 - plot.y0) * (y.1 - y.0),
    )
}

type AxisLike = (f64, f64);

/// Checks, independently of the placement code, that the legend of the
/// first panel covers no data point: no sampled point of any line, marker or
/// band area lies in its rectangle.
fn assert_legend_covers_no_data(figure: &Figure) -> super::render::LegendSpot {
    let prepared = first_page(figure);
    let report = super::render::render_report(&prepared).expect("report")[0].clone();
    let (rect, spot) = report.legend.expect("legend");
    let panel = &prepared.panels[0];
    let (x, y) = ((panel.x.lo, panel.x.hi), (panel.y.lo, panel.y.hi));
    let plot = report.plot;
    // The legend's corners in data coordinates.
    let (dx0, dy1) = to_data(&plot, x, y, (rect.x0, rect.y0));
    let (dx1, dy0) = to_data(&plot, x, y, (rect.x1, rect.y1));
    let inside = |(px, py): (f64, f64)| px >= dx0 && px <= dx1 && py >= dy0 && py <= dy1;
    for series in &figure.panels[0].series {
        match series {
            Series::Line { x: xs, y: ys, .. } | Series::Points { x: xs, y: ys, .. } => {
                for i in 0..xs.len() {
                    assert!(!inside((xs[i], ys[i])), "point {i} under the legend");
                    if i + 1 < xs.len() && matches!(series, Series::Line { .. }) {
                        for k in 1..20 {
                            let t = k as f64 / 20.0;
                            let p = (
                                xs[i] + t * (xs[i + 1] - xs[i]),
                                ys[i] + t * (ys[i + 1] - ys[i]),
                            );
                            assert!(!inside(p), "segment {i} under the legend");
                        }
                    }
                }
            }
            Series::Band {
                x: xs,
                lower,
                upper,
                ..
            } => {
                for i in 0..xs.len().saturating_sub(1) {
                    for k in 0..=20 {
                        let t = k as f64 / 20.0;
                        let xv = xs[i] + t * (xs[i + 1] - xs[i]);
                        let lo = lower[i] + t * (lower[i + 1] - lower[i]);
                        let hi = upper[i] + t * (upper[i + 1] - upper[i]);
                        let overlaps = xv >= dx0 && xv <= dx1 && hi >= dy0 && lo <= dy1;
                        assert!(!overlaps, "band at x = {xv} under the legend");
                    }
                }
            }
            Series::Bars { .. } => {}
        }
    }
    // The placement code agrees (its own test of the pixel geometry).
    assert!(!report.occupied.covers(&rect) || spot == super::render::LegendSpot::Below);
    if spot == super::render::LegendSpot::Below {
        assert!(rect.y0 > plot.y1, "below: {rect:?} vs plot {plot:?}");
    } else {
        assert!(rect.x0 >= plot.x0 && rect.x1 <= plot.x1);
        assert!(rect.y0 >= plot.y0 && rect.y1 <= plot.y1);
    }
    spot
}

#[test]
fn legend_covers_no_data_in_the_corner_case_of_the_old_heuristic() {
    use super::render::LegendSpot;
    // A curve through every corner region (the old "fewest points in a
    // 40 % x 30 % corner box" rule had to cover some of it), with free room
    // in the middle of the left and right edges.
    let t = linspace(0.0, 1.0, 400);
    let y: Vec<f64> = t
        .iter()
        .map(|t| 0.5 + 0.5 * (2.0 * std::f64::consts::PI * t).cos())
        .collect();
    let panel = Panel::new("corners", "t", "y")
        .with_series(Series::line("cos", t.clone(), y.clone(), Color::palette(0)))
        .with_series(Series::dashed(
            "cos, shifted",
            t.clone(),
            y.iter().map(|v| v * 0.98 + 0.01).collect(),
            Color::palette(1),
        ));
    let figure = Figure::new("", 600, 400).with_panel(panel);
    let spot = assert_legend_covers_no_data(&figure);
    assert_ne!(spot, LegendSpot::Below);

    // The sample panel (band, lines, markers).
    assert_legend_covers_no_data(&Figure::new("", 500, 360).with_panel(sample_panel()));
}

#[test]
fn legend_moves_below_when_no_free_spot_exists() {
    use super::render::LegendSpot;
    // A band filling the whole plot area: nowhere to go inside.
    let t = linspace(0.0, 1.0, 50);
    let panel = Panel::new("full", "t", "y")
        .with_series(Series::band(
            "everything",
            t.clone(),
            vec![-10.0; 50],
            vec![10.0; 50],
            Color::palette(2),
        ))
        .with_series(Series::line(
            "a line with a long legend label",
            t,
            vec![0.0; 50],
            Color::BLACK,
        ));
    let figure = Figure::new("", 500, 360).with_panel(panel);
    assert_eq!(assert_legend_covers_no_data(&figure), LegendSpot::Below);
    // And it still renders to both formats.
    let dir = scratch_dir("figure-legend-below");
    figure.save(&dir.join("below")).expect("save");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn legend_swatches_follow_the_series_styles() {
    use super::render::{Swatch, dash, dash_pattern};
    let t = linspace(0.0, 1.0, 30);
    let y: Vec<f64> = t.iter().map(|t| t * t).collect();
    let panel = Panel::new("", "t", "y")
        .with_series(Series::band(
            "band",
            t.clone(),
            y.iter().map(|v| v - 0.1).collect(),
            y.iter().map(|v| v + 0.1).collect(),
            Color::palette(1),
        ))
        .with_series(Series::line(
            "solid",
            t.clone(),
            y.clone(),
            Color::palette(1),
        ))
        .with_series(
            Series::styled(
                "dash-dot",
                t.clone(),
                y.clone(),
                Color::palette(1),
                LineStyle::DashDot,
            )
            .bold(),
        )
        .with_series(Series::dashed(
            "dashed",
            t.clone(),
            y.clone(),
            Color::palette(1),
        ))
        .with_series(Series::styled(
            "dotted",
            t.clone(),
            y.clone(),
            Color::palette(1),
            LineStyle::Dotted,
        ))
        .with_series(Series::points("points", t, y, Color::palette(1)));
    let figure = Figure::new("", 600, 400).with_panel(panel);
    let report = super::render::render_report(&first_page(&figure)).expect("report");
    let swatches = &report[0].swatches;
    assert_eq!(swatches.len(), 6);
    for (i, a) in swatches.iter().enumerate() {
        for b in &swatches[i + 1..] {
            assert_ne!(a, b, "two legend entries look alike");
        }
    }
    assert!(matches!(swatches[0], Swatch::Band { .. }));
    assert!(matches!(
        swatches[2],
        Swatch::Line {
            style: LineStyle::DashDot,
            bold: true,
            ..
        }
    ));
    // The patterns differ where it shows, in a swatch's length.
    let swatch = [(0.0, 0.0), (40.0, 0.0)];
    let pieces = |style| dash(&swatch, &dash_pattern(style, 2)).len();
    assert_eq!(pieces(LineStyle::Solid), 1);
    assert!(pieces(LineStyle::Dashed) >= 2);
    assert!(pieces(LineStyle::DashDot) > pieces(LineStyle::Dashed));
    assert!(pieces(LineStyle::Dotted) > pieces(LineStyle::DashDot));
    figure.render_svg().expect("svg");
}

#[test]
fn dash_keeps_the_pattern_across_vertices() {
    use super::render::dash;
    // 10 px of line in 1 px steps, pattern 3 on, 2 off.
    let points: Vec<(f64, f64)> = (0..=10).map(|i| (f64::from(i), 0.0)).collect();
    let pieces = dash(&points, &[3.0, 2.0]);
    let spans: Vec<(f64, f64)> = pieces.iter().map(|p| (p[0].0, p[p.len() - 1].0)).collect();
    assert_eq!(
        spans,
        [(0.0, 3.0), (5.0, 8.0), (10.0, 10.0)].map(|s| s)[..2]
    );
}

// ---------------------------------------------------------------------------
// Bars, categories and notes

#[test]
fn bars_with_error_bars_render_on_categories() {
    let panel = Panel::new("static", "", "y [m]")
        .with_categories(["gPC, degree 4", "Monte Carlo"])
        .with_series(Series::bars(
            "mean ± 2σ",
            vec![0.0, 1.0],
            vec![3.5, 3.6],
            vec![7.4, 7.5],
            Color::palette(0),
        ));
    let figure = Figure::new("", 500, 360).with_panel(panel);
    let prepared = first_page(&figure);
    let p = &prepared.panels[0];
    assert_eq!((p.x.lo, p.x.hi), (-0.5, 1.5));
    // The y range holds 0 and both error bars.
    assert!(p.y.lo <= 3.5 - 7.4 && p.y.hi >= 3.6 + 7.5);
    match &p.series[0].kind {
        prepare::GeometryKind::Bars { bars } => {
            assert_eq!(bars.len(), 2);
            assert_eq!(bars[0].base, 0.0);
            assert_eq!(bars[1].error, Some((3.6 - 7.5, 3.6 + 7.5)));
            assert!(bars[0].left < 0.0 && bars[0].right > 0.0);
        }
        other => panic!("unexpected geometry {other:?}"),
    }
    let svg = figure.render_svg().expect("svg");
    assert!(svg.contains("gPC, degree 4") && svg.contains("Monte Carlo"));
    assert_legend_covers_no_data(&figure);
    let dir = scratch_dir("figure-bars");
    figure.save(&dir.join("bars")).expect("save");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn grouped_bars_take_slots_side_by_side() {
    let x = vec![0.0, 1.0, 2.0];
    let panel = Panel::new("", "input", "index")
        .with_categories(["a", "b", "c"])
        .with_series(Series::bars(
            "first",
            x.clone(),
            vec![0.3, 0.4, 0.0],
            vec![],
            Color::palette(0),
        ))
        .with_series(Series::bars(
            "total",
            x,
            vec![0.5, 0.45, f64::NAN],
            vec![],
            Color::palette(1),
        ));
    let figure = Figure::new("", 500, 360).with_panel(panel);
    let prepared = first_page(&figure);
    let bars = |i: usize| match &prepared.panels[0].series[i].kind {
        prepare::GeometryKind::Bars { bars } => bars.clone(),
        other => panic!("unexpected geometry {other:?}"),
    };
    let (first, total) = (bars(0), bars(1));
    assert_eq!(first.len(), 3);
    // NaN: no bar.
    assert_eq!(total.len(), 2);
    for (f, t) in first.iter().zip(&total) {
        assert!(f.right <= t.left, "{f:?} overlaps {t:?}");
        assert!(f.left > -0.5 && t.right < 1.5 + 1.0);
    }
    figure.render_svg().expect("svg");
}

#[test]
fn a_note_stands_in_for_missing_data() {
    let t = linspace(0.0, 2.4, 10);
    let undefined = Panel::new("undefined", "t [s]", "S [-]").with_series(Series::line(
        "S",
        t,
        vec![f64::NAN; 10],
        Color::BLACK,
    ));
    let err = Figure::new("", 400, 300)
        .with_panel(undefined.clone())
        .validate()
        .expect_err("no data");
    assert!(matches!(err, ReportError::EmptySeries { .. }), "{err}");
    let figure = Figure::new("", 400, 300).with_panel(undefined.with_note("undefined: variance 0"));
    let prepared = first_page(&figure);
    // The time axis still spans the times.
    assert!(prepared.panels[0].x.lo <= 0.0 && prepared.panels[0].x.hi >= 2.4);
    let svg = figure.render_svg().expect("svg");
    assert!(svg.contains("undefined: variance 0"));
}

#[test]
fn category_axes_must_be_linear() {
    let panel = Panel::new("", "", "")
        .with_categories(["a"])
        .with_scales(Scale::Log, Scale::Linear)
        .with_series(Series::bars("", vec![0.0], vec![1.0], vec![], Color::BLACK));
    let err = Figure::new("", 400, 300)
        .with_panel(panel)
        .validate_layout()
        .expect_err("log categories");
    assert!(matches!(err, ReportError::InvalidStyle { .. }), "{err}");
}
