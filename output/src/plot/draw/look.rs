//! How a line tells itself apart when lines lie on top of each other (symmetric UAVs of a
//! formation have equal errors): a colour, a dash pattern and a marker shape, cycling at
//! different periods, and markers at staggered times so that even identical lines show every
//! marker.

use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};

/// Lengths in pixels, on and off alternately; empty is solid.
pub type Dash = &'static [f64];

/// Solid, long dashes, short dashes, dash-dot: the dashed ones drawn over a solid line leave
/// its colour showing between their dashes.
pub const DASHES: [Dash; 4] = [&[], &[14.0, 6.0], &[5.0, 5.0], &[12.0, 4.0, 2.0, 4.0]];

/// A marker drawn on a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Triangle,
    Square,
    Diamond,
    Cross,
}

/// Five shapes: with four dashes, the (dash, marker) pair repeats only every 20 lines.
pub const MARKERS: [Marker; 5] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Diamond,
    Marker::Cross,
];

/// The look of one line.
#[derive(Clone, Copy, Debug)]
pub struct Look {
    pub color: RGBColor,
    pub dash: Dash,
    pub marker: Marker,
}

impl Look {
    /// Line `k` (1-based) of colour `color`.
    pub fn nth(k: usize, color: RGBColor) -> Self {
        let j = k.saturating_sub(1);
        Self {
            color,
            dash: DASHES[j % DASHES.len()],
            marker: MARKERS[j % MARKERS.len()],
        }
    }
}

/// A marker of `look` at a point, `size` px across; filled shapes have a white rim, so they
/// stand out on lines of any colour.
pub struct MarkerAt<C> {
    at: C,
    look: Look,
    size: i32,
}

impl<C> MarkerAt<C> {
    pub fn new(at: C, look: Look, size: i32) -> Self {
        Self { at, look, size }
    }
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a MarkerAt<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for MarkerAt<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else {
            return Ok(());
        };
        draw_marker(backend, (x, y), self.look, self.size)
    }
}

/// Draws the marker of `look` centred at `(x, y)` in backend pixels.
pub fn draw_marker<DB: DrawingBackend>(
    backend: &mut DB,
    (x, y): BackendCoord,
    look: Look,
    size: i32,
) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
    let r = size / 2;
    let fill = look.color.filled();
    let rim = WHITE.stroke_width(1);
    let shape: Vec<BackendCoord> = match look.marker {
        Marker::Circle => {
            backend.draw_circle((x, y), r as u32 + 1, &WHITE.filled(), true)?;
            return backend.draw_circle((x, y), r as u32, &fill, true);
        }
        Marker::Cross => {
            // A white cross under it: the rim of the filled shapes.
            let under = WHITE.stroke_width(6);
            backend.draw_line((x - r, y - r), (x + r, y + r), &under)?;
            backend.draw_line((x - r, y + r), (x + r, y - r), &under)?;
            let w = look.color.stroke_width(3);
            backend.draw_line((x - r, y - r), (x + r, y + r), &w)?;
            return backend.draw_line((x - r, y + r), (x + r, y - r), &w);
        }
        Marker::Triangle => vec![(x, y - r - 1), (x + r + 1, y + r), (x - r - 1, y + r)],
        Marker::Square => vec![
            (x - r, y - r),
            (x + r, y - r),
            (x + r, y + r),
            (x - r, y + r),
        ],
        Marker::Diamond => vec![
            (x, y - r - 2),
            (x + r + 1, y),
            (x, y + r + 2),
            (x - r - 1, y),
        ],
    };
    backend.fill_polygon(shape.iter().copied(), &fill)?;
    let mut closed = shape.clone();
    closed.push(shape[0]);
    backend.draw_path(closed, &rim)
}

/// The times of line `j` of `lines`' markers over `[t0, t1]`: `per_line` of them, each line's
/// shifted by a fraction of the spacing, so that markers of equal lines never coincide.
pub fn marker_times(t0: f64, t1: f64, j: usize, lines: usize, per_line: usize) -> Vec<f64> {
    let span = t1 - t0;
    let step = span / per_line.max(1) as f64;
    let shift = (j as f64 + 0.5) / lines.max(1) as f64;
    (0..per_line)
        .map(|k| t0 + step * (k as f64 + shift))
        .filter(|t| *t <= t1)
        .collect()
}

/// The parts of a pixel path that `dash` draws, walking its length; the whole path if solid.
pub fn dash_path(points: &[BackendCoord], dash: Dash) -> Vec<Vec<BackendCoord>> {
    if dash.is_empty() || points.len() < 2 {
        return vec![points.to_vec()];
    }
    let mut out = Vec::new();
    let mut cur: Vec<BackendCoord> = vec![points[0]];
    let (mut k, mut left) = (0, dash[0]);
    let round = |x: f64, y: f64| (x.round() as i32, y.round() as i32);
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
        let len = dx.hypot(dy);
        let mut done = 0.0;
        while len - done > left {
            done += left;
            let p = round(a.0 as f64 + dx * done / len, a.1 as f64 + dy * done / len);
            if k % 2 == 0 {
                cur.push(p);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![p];
            }
            k = (k + 1) % dash.len();
            left = dash[k];
        }
        left -= len - done;
        if k % 2 == 0 {
            cur.push(b);
        }
    }
    if k % 2 == 0 && cur.len() > 1 {
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dashed_line_is_on_and_off_in_turn() {
        let parts = dash_path(&[(0, 0), (100, 0)], &[10.0, 5.0]);
        // 0-10 on, 10-15 off, ... : 7 dashes, the last 90-100.
        assert_eq!(parts.len(), 7);
        assert_eq!(parts[0], vec![(0, 0), (10, 0)]);
        assert_eq!(parts[1], vec![(15, 0), (25, 0)]);
        assert_eq!(parts[6], vec![(90, 0), (100, 0)]);
        // The pattern carries across corners.
        let bent = dash_path(&[(0, 0), (8, 0), (8, 8)], &[10.0, 5.0]);
        assert_eq!(bent[0], vec![(0, 0), (8, 0), (8, 2)]);
        assert_eq!(bent[1], vec![(8, 7), (8, 8)]);
        assert_eq!(dash_path(&[(0, 0), (9, 9)], &[]).len(), 1);
    }

    #[test]
    fn equal_lines_get_different_looks_and_markers_apart() {
        let (a, b) = (Look::nth(2, BLACK), Look::nth(5, BLACK));
        assert!(a.dash != b.dash || a.marker != b.marker);
        for j in 0..20 {
            for k in (j + 1)..20 {
                let (p, q) = (Look::nth(j + 1, BLACK), Look::nth(k + 1, BLACK));
                assert!(p.dash != q.dash || p.marker != q.marker, "{j} {k}");
            }
        }
        let t2 = marker_times(0.0, 60.0, 1, 5, 8);
        let t5 = marker_times(0.0, 60.0, 4, 5, 8);
        assert_eq!(t2.len(), 8);
        assert!(t2.iter().zip(&t5).all(|(x, y)| (x - y).abs() > 1.0));
    }
}
