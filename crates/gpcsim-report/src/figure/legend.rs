//! Legend placement: a legend goes where it covers no drawn data.
//!
//! Everything here works in backend pixels (y down). The renderer maps the
//! drawn geometry of a panel to pixels ([`Occupied`]), then asks
//! [`place`] for a free rectangle of the legend's size inside the plot area:
//! the four corners first, then the four edge midpoints, then the positions
//! of a grid over the whole area.

/// An axis-aligned rectangle in pixels, `x0 ≤ x1`, `y0 ≤ y1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    pub(crate) fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Self {
            x0: x0.min(x1),
            y0: y0.min(y1),
            x1: x0.max(x1),
            y1: y0.max(y1),
        }
    }

    /// The smallest rectangle holding all `points` (`None` if there are none).
    pub(crate) fn bounding(points: &[(f64, f64)]) -> Option<Self> {
        let (&(x, y), rest) = points.split_first()?;
        let mut r = Rect::new(x, y, x, y);
        for &(x, y) in rest {
            r.x0 = r.x0.min(x);
            r.y0 = r.y0.min(y);
            r.x1 = r.x1.max(x);
            r.y1 = r.y1.max(y);
        }
        Some(r)
    }

    pub(crate) fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    pub(crate) fn height(&self) -> f64 {
        self.y1 - self.y0
    }

    pub(crate) fn contains(&self, (x, y): (f64, f64)) -> bool {
        (self.x0..=self.x1).contains(&x) && (self.y0..=self.y1).contains(&y)
    }

    pub(crate) fn intersects(&self, other: &Rect) -> bool {
        self.x0 <= other.x1 && other.x0 <= self.x1 && self.y0 <= other.y1 && other.y0 <= self.y1
    }

    /// Grown by `d` on every side.
    pub(crate) fn inflate(&self, d: f64) -> Rect {
        Rect {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }

    fn centre(&self) -> (f64, f64) {
        ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)
    }
}

/// Whether the segment `a`–`b` meets the rectangle (Liang–Barsky clipping).
pub(crate) fn segment_hits_rect(a: (f64, f64), b: (f64, f64), r: &Rect) -> bool {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - r.x0),
        (dx, r.x1 - a.0),
        (-dy, a.1 - r.y0),
        (dy, r.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Even-odd point-in-polygon test.
pub(crate) fn point_in_polygon(p: (f64, f64), polygon: &[(f64, f64)]) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if (a.1 > p.1) != (b.1 > p.1) {
            let x = a.0 + (p.1 - a.1) / (b.1 - a.1) * (b.0 - a.0);
            if p.0 < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// A polyline or polygon with its bounding box.
#[derive(Debug, Clone)]
pub(crate) struct Shape {
    pub bounds: Rect,
    pub points: Vec<(f64, f64)>,
}

impl Shape {
    pub(crate) fn new(points: Vec<(f64, f64)>) -> Option<Self> {
        Some(Self {
            bounds: Rect::bounding(&points)?,
            points,
        })
    }
}

/// What the drawn series of a panel cover, in pixels.
#[derive(Debug, Clone, Default)]
pub(crate) struct Occupied {
    /// Polylines (line series, error bars), as thin as their stroke.
    pub lines: Vec<Shape>,
    /// Filled areas (bands).
    pub areas: Vec<Shape>,
    /// Filled boxes (markers, bars).
    pub boxes: Vec<Rect>,
    /// Half the widest stroke: how far lines reach beyond their points.
    pub reach: f64,
}

impl Occupied {
    /// Whether anything drawn meets `r`.
    pub(crate) fn covers(&self, r: &Rect) -> bool {
        let grown = r.inflate(self.reach);
        self.boxes.iter().any(|b| b.intersects(r))
            || self.lines.iter().any(|line| {
                line.bounds.intersects(&grown)
                    && match line.points.as_slice() {
                        [p] => grown.contains(*p),
                        points => points
                            .windows(2)
                            .any(|w| segment_hits_rect(w[0], w[1], &grown)),
                    }
            })
            || self.areas.iter().any(|area| {
                area.bounds.intersects(r)
                    && (point_in_polygon(r.centre(), &area.points)
                        || area.points.iter().enumerate().any(|(i, &a)| {
                            let b = area.points[(i + 1) % area.points.len()];
                            segment_hits_rect(a, b, r)
                        }))
            })
    }
}

/// Grid steps per direction for the positions tried after the corners and
/// edge midpoints.
const GRID: usize = 8;

/// The positions tried for a `size` legend inside `area`, `margin` from its
/// edges, in order of preference: upper right, upper left, lower right,
/// lower left, top, bottom, right and left midpoints, then a grid.
pub(crate) fn candidates(area: &Rect, size: (f64, f64), margin: f64) -> Vec<Rect> {
    let (w, h) = size;
    let (left, right) = (area.x0 + margin, area.x1 - margin - w);
    let (top, bottom) = (area.y0 + margin, area.y1 - margin - h);
    if right < left || bottom < top {
        return Vec::new();
    }
    let (mid_x, mid_y) = ((left + right) / 2.0, (top + bottom) / 2.0);
    let mut out: Vec<(f64, f64)> = vec![
        (right, top),
        (left, top),
        (right, bottom),
        (left, bottom),
        (mid_x, top),
        (mid_x, bottom),
        (right, mid_y),
        (left, mid_y),
    ];
    for j in 0..=GRID {
        for i in (0..=GRID).rev() {
            let x = left + (right - left) * i as f64 / GRID as f64;
            let y = top + (bottom - top) * j as f64 / GRID as f64;
            out.push((x, y));
        }
    }
    out.into_iter()
        .map(|(x, y)| {
            let (x, y) = (x.round(), y.round());
            Rect::new(x, y, x + w, y + h)
        })
        .collect()
}

/// The first candidate position that covers nothing, if any.
pub(crate) fn place(
    area: &Rect,
    size: (f64, f64),
    margin: f64,
    occupied: &Occupied,
) -> Option<Rect> {
    candidates(area, size, margin)
        .into_iter()
        .find(|r| !occupied.covers(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_and_rectangles() {
        let r = Rect::new(10.0, 10.0, 20.0, 20.0);
        assert!(segment_hits_rect((0.0, 15.0), (30.0, 15.0), &r));
        assert!(segment_hits_rect((12.0, 12.0), (13.0, 13.0), &r));
        assert!(!segment_hits_rect((0.0, 0.0), (30.0, 5.0), &r));
        assert!(!segment_hits_rect((0.0, 25.0), (9.0, 0.0), &r));
        assert!(segment_hits_rect((0.0, 30.0), (30.0, 0.0), &r));
        assert!(!segment_hits_rect((21.0, 0.0), (21.0, 30.0), &r));
    }

    #[test]
    fn polygons() {
        let square = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];
        assert!(point_in_polygon((5.0, 5.0), &square));
        assert!(!point_in_polygon((15.0, 5.0), &square));
        let occupied = Occupied {
            areas: vec![Shape::new(square.to_vec()).expect("shape")],
            ..Occupied::default()
        };
        // Inside the area, across an edge, outside.
        assert!(occupied.covers(&Rect::new(2.0, 2.0, 3.0, 3.0)));
        assert!(occupied.covers(&Rect::new(8.0, 2.0, 13.0, 3.0)));
        assert!(!occupied.covers(&Rect::new(12.0, 2.0, 13.0, 3.0)));
    }

    #[test]
    fn place_avoids_a_diagonal_line_and_prefers_corners() {
        let area = Rect::new(0.0, 0.0, 400.0, 300.0);
        // A line from the lower left to the upper right: the upper right
        // corner is taken, the upper left is free.
        let line = Shape::new(vec![(0.0, 300.0), (400.0, 0.0)]).expect("line");
        let occupied = Occupied {
            lines: vec![line],
            reach: 1.0,
            ..Occupied::default()
        };
        let spot = place(&area, (100.0, 40.0), 8.0, &occupied).expect("free");
        assert_eq!((spot.x0, spot.y0), (8.0, 8.0));
        assert!(!occupied.covers(&spot));
        // Nothing free when the legend is as large as the area.
        assert!(place(&area, (390.0, 290.0), 8.0, &occupied).is_none());
    }

    #[test]
    fn place_uses_the_grid_when_corners_and_midpoints_are_taken() {
        let area = Rect::new(0.0, 0.0, 400.0, 300.0);
        // Data along all four edges, a free hole in the middle.
        let occupied = Occupied {
            boxes: vec![
                Rect::new(0.0, 0.0, 400.0, 60.0),
                Rect::new(0.0, 240.0, 400.0, 300.0),
                Rect::new(0.0, 0.0, 60.0, 300.0),
                Rect::new(340.0, 0.0, 400.0, 300.0),
                // Block the exact centre (the midpoints' crossing).
                Rect::new(195.0, 145.0, 205.0, 155.0),
            ],
            ..Occupied::default()
        };
        let spot = place(&area, (80.0, 40.0), 8.0, &occupied).expect("free");
        assert!(!occupied.covers(&spot), "{spot:?}");
        assert!(spot.x0 >= 60.0 && spot.x1 <= 340.0 && spot.y0 >= 60.0 && spot.y1 <= 240.0);
    }
}
