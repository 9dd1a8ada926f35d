//! Raster text with every glyph on the baseline.
//!
//! plotters' ab_glyph text path (plotters 0.3.7, `style/font/ab_glyph.rs`,
//! `FontDataInternal::draw`) places each glyph by its own ink box: the
//! vertical offset is `(size / 2 + ink_top) as i32`, *truncated toward zero*,
//! and the horizontal offset ignores the glyph's left side bearing. At a
//! fractional font size (ours are derived from the panel size) the offset of a
//! tall glyph such as a digit (negative before truncation) is rounded down the
//! page while that of a low glyph such as the period (positive) is rounded up
//! it, so the point of "0.5" sits one pixel above the digits' baseline; and as
//! its ink starts at the pen position instead of one side bearing further, it
//! is drawn against the preceding digit. At tick-label sizes (9–16 px) that
//! reads as a raised, centred dot: "0·5".
//!
//! So the renderer draws all text itself, through a [`Painter`]: plotters
//! draws axes, grid lines and tick marks with empty labels, and the painter
//! draws tick labels, axis descriptions, captions, titles and legends. In
//! raster mode it lays the text out glyph by glyph with the metrics of the
//! embedded font (advance widths, kerning, side bearings and ink boxes, read
//! here from its `cmap`, `hmtx`, `loca`, `glyf` and `kern` tables), lets
//! plotters rasterise each glyph alone and moves its pixels to where the
//! glyph belongs: its ink box relative to one common baseline and to its pen
//! position. In SVG mode it emits `<text>` elements through plotters, with
//! the same anchors (the viewer renders the glyphs). Text is anchored by its
//! baseline, ascent, descent or cap height ([`VAlign`]), not by plotters'
//! estimated box.

use std::convert::Infallible;
use std::sync::OnceLock;

use plotters::backend::DrawingBackend;
use plotters::coord::Shift;
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{
    Color as _, FontDesc, FontFamily, FontStyle, FontTransform, RGBColor, TextStyle,
};

type DrawResult<T, DB> =
    std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Font metrics read from a TrueType file (only what text layout needs).
#[derive(Debug)]
pub(crate) struct FontMetrics {
    data: &'static [u8],
    /// `ascender − descender` of `hhea`: ab_glyph scales a font of "size"
    /// `s` pixels by `s / height`.
    height: f32,
    ascender: i16,
    descender: i16,
    num_glyphs: u16,
    num_h_metrics: u16,
    hmtx: usize,
    loca: usize,
    long_loca: bool,
    glyf: usize,
    cmap4: Option<usize>,
    cmap12: Option<usize>,
    /// Offset and pair count of the horizontal format-0 `kern` subtables.
    kern: Vec<(usize, usize)>,
}

/// Ink box of a glyph in font units (y up).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct InkBox {
    pub x_min: i16,
    pub y_max: i16,
}

fn u16_at(d: &[u8], o: usize) -> Option<u16> {
    Some(u16::from_be_bytes([*d.get(o)?, *d.get(o + 1)?]))
}

fn i16_at(d: &[u8], o: usize) -> Option<i16> {
    u16_at(d, o).map(|v| v as i16)
}

fn u32_at(d: &[u8], o: usize) -> Option<u32> {
    Some(u32::from_be_bytes([
        *d.get(o)?,
        *d.get(o + 1)?,
        *d.get(o + 2)?,
        *d.get(o + 3)?,
    ]))
}

impl FontMetrics {
    /// Parses the tables of `data`; `None` if the font lacks one or is
    /// malformed (text is then drawn by plotters unchanged).
    pub(crate) fn parse(data: &'static [u8]) -> Option<Self> {
        let tables = usize::from(u16_at(data, 4)?);
        let table = |tag: &[u8; 4]| -> Option<usize> {
            (0..tables).find_map(|i| {
                let rec = 12 + 16 * i;
                (data.get(rec..rec + 4)? == tag).then_some(())?;
                Some(u32_at(data, rec + 8)? as usize)
            })
        };
        let head = table(b"head")?;
        let hhea = table(b"hhea")?;
        let maxp = table(b"maxp")?;
        let cmap = table(b"cmap")?;
        let ascender = i16_at(data, hhea + 4)?;
        let descender = i16_at(data, hhea + 6)?;
        let mut metrics = Self {
            data,
            height: f32::from(ascender) - f32::from(descender),
            ascender,
            descender,
            num_glyphs: u16_at(data, maxp + 4)?,
            num_h_metrics: u16_at(data, hhea + 34)?,
            hmtx: table(b"hmtx")?,
            loca: table(b"loca")?,
            long_loca: i16_at(data, head + 50)? != 0,
            glyf: table(b"glyf")?,
            cmap4: None,
            cmap12: None,
            kern: Vec::new(),
        };
        if metrics.height <= 0.0 || metrics.num_h_metrics == 0 {
            return None;
        }
        for i in 0..usize::from(u16_at(data, cmap + 2)?) {
            let rec = cmap + 4 + 8 * i;
            let (platform, encoding) = (u16_at(data, rec)?, u16_at(data, rec + 2)?);
            let sub = cmap + u32_at(data, rec + 4)? as usize;
            let unicode = platform == 0 || (platform == 3 && matches!(encoding, 1 | 10));
            match u16_at(data, sub)? {
                4 if unicode && metrics.cmap4.is_none() => metrics.cmap4 = Some(sub),
                12 if unicode && metrics.cmap12.is_none() => metrics.cmap12 = Some(sub),
                _ => {}
            }
        }
        if metrics.cmap4.is_none() && metrics.cmap12.is_none() {
            return None;
        }
        if let Some(kern) = table(b"kern")
            && u16_at(data, kern)? == 0
        {
            let mut sub = kern + 4;
            for _ in 0..u16_at(data, kern + 2)? {
                let length = usize::from(u16_at(data, sub + 2)?);
                let coverage = u16_at(data, sub + 4)?;
                if coverage & 1 == 1 && coverage >> 8 == 0 {
                    let pairs = usize::from(u16_at(data, sub + 6)?);
                    metrics.kern.push((sub + 14, pairs));
                }
                sub += length.max(6);
            }
        }
        Some(metrics)
    }

    /// The embedded font's metrics, parsed once.
    pub(crate) fn embedded() -> Option<&'static FontMetrics> {
        static METRICS: OnceLock<Option<FontMetrics>> = OnceLock::new();
        METRICS
            .get_or_init(|| FontMetrics::parse(super::render::FONT_BYTES))
            .as_ref()
    }

    /// Scale from font units to pixels for plotters' font size `size`.
    pub(crate) fn scale(&self, size: f64) -> f32 {
        size as f32 / self.height
    }

    /// The glyph of `c` (0, the missing-glyph box, when the font lacks it).
    pub(crate) fn glyph(&self, c: char) -> u16 {
        let code = u32::from(c);
        let found = if code <= 0xFFFF {
            self.cmap4.and_then(|sub| self.lookup4(sub, code as u16))
        } else {
            None
        };
        found
            .or_else(|| self.cmap12.and_then(|sub| self.lookup12(sub, code)))
            .unwrap_or(0)
    }

    fn lookup4(&self, sub: usize, code: u16) -> Option<u16> {
        let d = self.data;
        let segments = usize::from(u16_at(d, sub + 6)? / 2);
        let ends = sub + 14;
        let starts = ends + 2 * segments + 2;
        let deltas = starts + 2 * segments;
        let offsets = deltas + 2 * segments;
        // Binary search for the first segment whose end is ≥ code.
        let (mut lo, mut hi) = (0, segments);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if u16_at(d, ends + 2 * mid)? < code {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        let s = lo;
        if s >= segments || u16_at(d, starts + 2 * s)? > code {
            return None;
        }
        let start = u16_at(d, starts + 2 * s)?;
        let delta = u16_at(d, deltas + 2 * s)?;
        let range_offset = u16_at(d, offsets + 2 * s)?;
        let glyph = if range_offset == 0 {
            code.wrapping_add(delta)
        } else {
            let at = offsets + 2 * s + usize::from(range_offset) + 2 * usize::from(code - start);
            match u16_at(d, at)? {
                0 => 0,
                g => g.wrapping_add(delta),
            }
        };
        (glyph != 0).then_some(glyph)
    }

    fn lookup12(&self, sub: usize, code: u32) -> Option<u16> {
        let d = self.data;
        let groups = u32_at(d, sub + 12)? as usize;
        let (mut lo, mut hi) = (0, groups);
        while lo < hi {
            let mid = (lo + hi) / 2;
            let group = sub + 16 + 12 * mid;
            let (start, end) = (u32_at(d, group)?, u32_at(d, group + 4)?);
            if end < code {
                lo = mid + 1;
            } else if start > code {
                hi = mid;
            } else {
                let glyph = u32_at(d, group + 8)? + (code - start);
                return u16::try_from(glyph).ok().filter(|&g| g != 0);
            }
        }
        None
    }

    /// Advance width in font units.
    pub(crate) fn advance(&self, glyph: u16) -> f32 {
        let index = glyph.min(self.num_h_metrics - 1);
        f32::from(u16_at(self.data, self.hmtx + 4 * usize::from(index)).unwrap_or(0))
    }

    /// Kerning between two glyphs in font units (the first horizontal
    /// subtable holding the pair, as ab_glyph does).
    pub(crate) fn kern(&self, left: u16, right: u16) -> f32 {
        let key = (u32::from(left) << 16) | u32::from(right);
        for &(pairs_at, pairs) in &self.kern {
            let (mut lo, mut hi) = (0, pairs);
            while lo < hi {
                let mid = (lo + hi) / 2;
                let Some(pair) = u32_at(self.data, pairs_at + 6 * mid) else {
                    break;
                };
                match pair.cmp(&key) {
                    std::cmp::Ordering::Less => lo = mid + 1,
                    std::cmp::Ordering::Greater => hi = mid,
                    std::cmp::Ordering::Equal => {
                        return i16_at(self.data, pairs_at + 6 * mid + 4).map_or(0.0, f32::from);
                    }
                }
            }
        }
        0.0
    }

    /// The ink box of a glyph; `None` for glyphs without an outline (space).
    pub(crate) fn ink(&self, glyph: u16) -> Option<InkBox> {
        if glyph >= self.num_glyphs {
            return None;
        }
        let g = usize::from(glyph);
        let (start, end) = if self.long_loca {
            (
                u32_at(self.data, self.loca + 4 * g)? as usize,
                u32_at(self.data, self.loca + 4 * g + 4)? as usize,
            )
        } else {
            (
                2 * usize::from(u16_at(self.data, self.loca + 2 * g)?),
                2 * usize::from(u16_at(self.data, self.loca + 2 * g + 2)?),
            )
        };
        if end <= start {
            return None;
        }
        let header = self.glyf + start;
        Some(InkBox {
            x_min: i16_at(self.data, header + 2)?,
            y_max: i16_at(self.data, header + 8)?,
        })
    }
}

/// The top row of a glyph's ink box relative to the baseline, as ab_glyph
/// rasterises it, recovered from the row at which plotters drew it
/// (`observed = (half + top) as i32`), using `estimate` (from the font
/// tables) where two rows are possible.
fn ink_top(observed: i32, half: f32, estimate: i32) -> i32 {
    (estimate - 2..=estimate + 2)
        .filter(|&t| (half + t as f32) as i32 == observed)
        .min_by_key(|&t| (t - estimate).abs())
        .unwrap_or(estimate)
}

/// How text reaches the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TextMode {
    /// As `<text>` elements (the viewer renders the glyphs).
    Svg,
    /// Rasterised here, glyph by glyph.
    Raster,
}

/// Horizontal alignment of text at its anchor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum HAlign {
    Left,
    Center,
    Right,
}

/// Vertical alignment of text at its anchor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) enum VAlign {
    /// The top of the line (the font's ascent) at the anchor.
    Top,
    /// Capital letters and digits centred on the anchor.
    Center,
    /// The baseline at the anchor.
    Baseline,
    /// The bottom of the line (the font's descent) at the anchor.
    Bottom,
}

/// Where and how one piece of text goes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placement {
    /// Anchor, in pixels of the drawing area.
    pub anchor: (i32, i32),
    pub h: HAlign,
    pub v: VAlign,
    /// Turned a quarter counter-clockwise (reading upwards), as y-axis
    /// descriptions are; the alignments refer to the turned text.
    pub rotated: bool,
}

impl Placement {
    pub(crate) fn new(anchor: (i32, i32), h: HAlign, v: VAlign) -> Self {
        Self {
            anchor,
            h,
            v,
            rotated: false,
        }
    }
}

/// Draws all text of a figure, in one [`TextMode`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Painter {
    mode: TextMode,
    metrics: Option<&'static FontMetrics>,
}

/// plotters' SVG backend writes `font-size = size / 1.24` and, for text
/// anchored at its top, `dy = 0.76em`: the baseline lies this many font
/// sizes below the anchor.
const SVG_TOP_TO_BASELINE: f64 = 0.76 / 1.24;

impl Painter {
    pub(crate) fn new(mode: TextMode) -> Self {
        Self {
            mode,
            metrics: FontMetrics::embedded(),
        }
    }

    /// Width of `text` in pixels at font size `size`, as drawn in raster
    /// mode (and as plotters estimates it).
    pub(crate) fn width(&self, text: &str, size: f64) -> f64 {
        match self.metrics {
            Some(font) => {
                let scale = font.scale(size);
                let mut pen = 0f32;
                let mut previous = None;
                for c in text.chars() {
                    let glyph = font.glyph(c);
                    if let Some(p) = previous {
                        pen += font.kern(p, glyph) * scale;
                    }
                    previous = Some(glyph);
                    pen += font.advance(glyph) * scale;
                }
                f64::from(pen)
            }
            None => FontDesc::new(FontFamily::SansSerif, size, FontStyle::Normal)
                .box_size(text)
                .map_or(0.0, |(w, _)| f64::from(w)),
        }
    }

    /// Height of a line of text (ascent plus descent) at font size `size`:
    /// the size itself, as ab_glyph scales fonts.
    pub(crate) fn line_height(size: f64) -> f64 {
        size
    }

    /// (ascent, descent, cap height) at font size `size`, in pixels.
    fn vertical_metrics(&self, size: f64) -> (f64, f64, f64) {
        match self.metrics {
            Some(font) => {
                let scale = f64::from(font.scale(size));
                let cap = font
                    .ink(font.glyph('H'))
                    .map_or(0.7 * size, |ink| f64::from(ink.y_max) * scale);
                (
                    f64::from(font.ascender) * scale,
                    -f64::from(font.descender) * scale,
                    cap,
                )
            }
            None => (0.8 * size, 0.2 * size, 0.7 * size),
        }
    }

    /// Distance from the anchor down to the baseline, in the text's frame.
    fn baseline_offset(&self, size: f64, v: VAlign) -> f64 {
        let (ascent, descent, cap) = self.vertical_metrics(size);
        match v {
            VAlign::Top => ascent,
            VAlign::Center => cap / 2.0,
            VAlign::Baseline => 0.0,
            VAlign::Bottom => -descent,
        }
    }

    /// Draws `text` at font size `size` in `color` on `area`.
    pub(crate) fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        text: &str,
        size: f64,
        color: RGBColor,
        at: Placement,
    ) -> DrawResult<(), DB> {
        if text.is_empty() {
            return Ok(());
        }
        let baseline = self.baseline_offset(size, at.v);
        // Screen offset of a point of the text's own frame (x along the
        // text, y down from the anchor).
        let to_screen = |lx: i32, ly: i32| {
            if at.rotated {
                (at.anchor.0 + ly, at.anchor.1 - lx)
            } else {
                (at.anchor.0 + lx, at.anchor.1 + ly)
            }
        };
        if self.mode == TextMode::Raster
            && let Some(font) = self.metrics
            && self.raster(area, font, text, size, color, at, baseline, &to_screen)?
        {
            return Ok(());
        }
        let h_pos = match at.h {
            HAlign::Left => HPos::Left,
            HAlign::Center => HPos::Center,
            HAlign::Right => HPos::Right,
        };
        let mut style = TextStyle::from((FontFamily::SansSerif, size))
            .color(&color)
            .pos(Pos::new(h_pos, VPos::Top));
        if at.rotated {
            style = style.transform(FontTransform::Rotate270);
        }
        let shift = (baseline - SVG_TOP_TO_BASELINE * size).round() as i32;
        area.draw_text(text, &style, to_screen(0, shift))
    }

    /// Rasterises `text` glyph by glyph; `Ok(false)` if the font cannot
    /// draw it (plotters then draws it instead).
    #[allow(clippy::too_many_arguments)]
    fn raster<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        font: &FontMetrics,
        text: &str,
        size: f64,
        color: RGBColor,
        at: Placement,
        baseline: f64,
        to_screen: &dyn Fn(i32, i32) -> (i32, i32),
    ) -> DrawResult<bool, DB> {
        let desc = FontDesc::new(FontFamily::SansSerif, size, FontStyle::Normal);
        let width = self.width(text, size);
        let start = match at.h {
            HAlign::Left => 0.0,
            HAlign::Center => -width / 2.0,
            HAlign::Right => -width,
        } as f32;
        let scale = font.scale(size);
        let half = size as f32 / 2.0;
        let baseline = baseline.round() as i32;
        let mut pen = 0f32;
        let mut previous: Option<u16> = None;
        let mut one = String::with_capacity(4);
        let mut pixels: Vec<(i32, i32, f32)> = Vec::new();
        for c in text.chars() {
            let glyph = font.glyph(c);
            if let Some(p) = previous {
                pen += font.kern(p, glyph) * scale;
            }
            previous = Some(glyph);
            if let Some(ink) = font.ink(glyph) {
                one.clear();
                one.push(c);
                pixels.clear();
                let drawn = desc.draw(&one, (0, 0), |x, y, a| {
                    pixels.push((x, y, a));
                    Ok::<(), Infallible>(())
                });
                if drawn.is_err() {
                    return Ok(false);
                }
                // plotters emits every pixel of the glyph's ink box, so the
                // smallest coordinates are the box's corner as it drew it.
                if let (Some(x0), Some(y0), Some(x1), Some(y1)) = (
                    pixels.iter().map(|p| p.0).min(),
                    pixels.iter().map(|p| p.1).min(),
                    pixels.iter().map(|p| p.0).max(),
                    pixels.iter().map(|p| p.1).max(),
                ) {
                    let left = (f32::from(ink.x_min) * scale).floor() as i32;
                    let estimate = (f32::from(ink.y_max) * -scale).floor() as i32;
                    let top = ink_top(y0, half, estimate);
                    // plotters rasterises the glyph at pen position 0; ours
                    // is fractional: shift the coverage by the fraction
                    // (linear interpolation between neighbouring columns).
                    let position = start + pen;
                    let shift = position - position.floor();
                    let gx = position.floor() as i32 + left;
                    let gy = baseline + top;
                    let (w, h) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
                    let mut grid = vec![0f32; w * h];
                    for &(x, y, a) in &pixels {
                        grid[(y - y0) as usize * w + (x - x0) as usize] = a.clamp(0.0, 1.0);
                    }
                    for row in 0..h {
                        let line = &grid[row * w..(row + 1) * w];
                        for col in 0..=w {
                            let here = line.get(col).copied().unwrap_or(0.0);
                            let before = col.checked_sub(1).map_or(0.0, |c| line[c]);
                            let a = (1.0 - shift) * here + shift * before;
                            if a > 0.0 {
                                let point = to_screen(gx + col as i32, gy + row as i32);
                                area.draw_pixel(point, &color.mix(f64::from(a)))?;
                            }
                        }
                    }
                }
            }
            pen += font.advance(glyph) * scale;
        }
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_font_tables_parse() {
        let font = FontMetrics::embedded().expect("metrics");
        let zero = font.glyph('0');
        let dot = font.glyph('.');
        assert!(zero != 0 && dot != 0 && zero != dot);
        assert_eq!(font.glyph('σ'), font.glyph('\u{3c3}'));
        assert_ne!(font.glyph('σ'), 0);
        // DejaVu Sans: digits are tabular, the period is narrower; the period
        // sits on the baseline and its ink is inset by a side bearing.
        assert_eq!(font.advance(zero), font.advance(font.glyph('5')));
        assert!(font.advance(dot) < font.advance(zero));
        let ink = font.ink(dot).expect("ink");
        assert!(ink.x_min > 100, "{ink:?}");
        assert!(font.ink(font.glyph(' ')).is_none());
        assert!(font.ink(zero).expect("0").y_max > 1000);
        // "T" and "o" kern in DejaVu's `kern` table.
        assert!(font.kern(font.glyph('T'), font.glyph('o')) < 0.0);
        assert_eq!(font.kern(zero, dot), 0.0);
    }

    #[test]
    fn ink_top_inverts_truncation() {
        for half in [4.5f32, 5.0, 6.8, 7.3, 8.0] {
            for top in -20..=0 {
                let observed = (half + top as f32) as i32;
                let resolved = ink_top(observed, half, top);
                assert_eq!(resolved, top, "half {half}, top {top}");
                // A wrong estimate is corrected wherever the row is unique.
                let from_off = ink_top(observed, half, top + 1);
                if observed != 0 {
                    assert_eq!(from_off, top, "half {half}, top {top}");
                }
            }
        }
    }
}
