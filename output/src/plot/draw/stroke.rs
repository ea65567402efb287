//! Lines that look alike on PNG and SVG.

use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};

use super::look::{Dash, dash_path};

/// A polyline `width` px wide. plotters turns a wide line on a bitmap into a polygon whose inner
/// corners shoot far out at sharp reversals (which min/max-decimated noise is full of), so on a
/// bitmap this draws 1-px lines shifted by a pixel instead; in SVG it is one wide polyline.
pub struct Stroke<C> {
    points: Vec<C>,
    color: RGBAColor,
    width: u32,
    png: bool,
    dash: Dash,
}

impl<C> Stroke<C> {
    pub fn new(png: bool, points: Vec<C>, color: impl Color, width: u32) -> Self {
        Self {
            points,
            color: color.to_rgba(),
            width,
            png,
            dash: &[],
        }
    }

    /// Drawn with `dash` (pixel lengths on and off; empty is solid).
    pub fn dashed(mut self, dash: Dash) -> Self {
        self.dash = dash;
        self
    }
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a Stroke<C> {
    type Point = &'a C;
    type IntoIter = &'a [C];
    fn point_iter(self) -> &'a [C] {
        &self.points
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for Stroke<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let pts: Vec<BackendCoord> = pos.collect();
        if pts.len() < 2 {
            return Ok(());
        }
        // A dash pattern shows on a line that goes somewhere; on noise (a path many times
        // longer than it is wide) it only cuts stripes into the band and splits the SVG into
        // thousands of pieces, and one line's band covers another's.
        let length: f64 = pts
            .windows(2)
            .map(|w| f64::from(w[1].0 - w[0].0).hypot(f64::from(w[1].1 - w[0].1)))
            .sum();
        let (x0, x1) = pts
            .iter()
            .fold((i32::MAX, i32::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
        if length > NOISE * f64::from((x1 - x0).max(1)) {
            // Noise: its band, translucent, so that the bands of several lines mix where they
            // overlap instead of the last one covering the rest.
            let band = envelope(&pts);
            return backend.fill_polygon(band, &self.color.mix(NOISE_OPACITY).filled());
        }
        for part in dash_path(&pts, self.dash) {
            self.draw_part(part, backend)?;
        }
        Ok(())
    }
}

/// A path longer than this many times its width is noise, drawn as its band.
const NOISE: f64 = 25.0;

/// The opacity of a noise band.
const NOISE_OPACITY: f64 = 0.5;

/// The band a pixel path covers: per pixel column the lowest and highest point of the path
/// within it (the segments crossing it, not only the points in it), as a polygon along the top
/// and back along the bottom, at least a pixel thick.
fn envelope(pts: &[BackendCoord]) -> Vec<BackendCoord> {
    let mut columns: std::collections::BTreeMap<i32, (f64, f64)> = Default::default();
    let mut cover = |x: i32, y: f64| {
        let c = columns.entry(x).or_insert((y, y));
        *c = (c.0.min(y), c.1.max(y));
    };
    for w in pts.windows(2) {
        let ((xa, ya), (xb, yb)) = (w[0], w[1]);
        let (xa, ya, xb, yb) = (f64::from(xa), f64::from(ya), f64::from(xb), f64::from(yb));
        let at = |x: f64| {
            if xb == xa {
                ya
            } else {
                ya + (yb - ya) * ((x - xa) / (xb - xa)).clamp(0.0, 1.0)
            }
        };
        let (lo, hi) = (xa.min(xb) as i32, xa.max(xb) as i32);
        for x in lo..=hi {
            let (l, r) = (f64::from(x) - 0.5, f64::from(x) + 0.5);
            cover(x, at(l.max(xa.min(xb))));
            cover(x, at(r.min(xa.max(xb))));
        }
        cover(xa as i32, ya);
        cover(xb as i32, yb);
    }
    let top = columns.iter().map(|(&x, &(lo, _))| (x, lo.floor() as i32));
    let bottom = columns
        .iter()
        .rev()
        .map(|(&x, &(lo, hi))| (x, (hi.ceil() as i32).max(lo.floor() as i32 + 1)));
    top.chain(bottom).collect()
}

impl<C> Stroke<C> {
    fn draw_part<DB: DrawingBackend>(
        &self,
        pts: Vec<BackendCoord>,
        backend: &mut DB,
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        if !self.png {
            return backend.draw_path(pts, &self.color.stroke_width(self.width));
        }
        let offsets: &[(i32, i32)] = match self.width {
            0 | 1 => &[(0, 0)],
            2 => &[(0, 0), (1, 0), (0, 1)],
            _ => &[(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)],
        };
        let style = self.color.stroke_width(1);
        for &(dx, dy) in offsets {
            backend.draw_path(pts.iter().map(|&(x, y)| (x + dx, y + dy)), &style)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::envelope;

    /// Min/max-decimated noise puts a minimum in one pixel column and the maximum in the next:
    /// each column's band still spans both, so the band has no slivers.
    #[test]
    fn the_band_of_a_zigzag_covers_every_column_it_crosses() {
        let zigzag: Vec<(i32, i32)> = (0..10)
            .map(|x| (x, if x % 2 == 0 { 10 } else { 30 }))
            .collect();
        let band = envelope(&zigzag);
        assert_eq!(band.len(), 20);
        for x in 1..9 {
            let top = band.iter().find(|p| p.0 == x).expect("a top point").1;
            let bottom = band
                .iter()
                .rev()
                .find(|p| p.0 == x)
                .expect("a bottom point")
                .1;
            assert!(top <= 20 && bottom >= 20, "column {x}: {top}..{bottom}");
        }
        // A flat line is a band one pixel thick.
        let flat = envelope(&[(0, 5), (4, 5)]);
        assert_eq!(flat.first(), Some(&(0, 5)));
        assert_eq!(flat.last(), Some(&(0, 6)));
    }
}
