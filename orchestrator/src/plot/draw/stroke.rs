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
        // thousands of pieces, so noise is drawn solid.
        let length: f64 = pts
            .windows(2)
            .map(|w| f64::from(w[1].0 - w[0].0).hypot(f64::from(w[1].1 - w[0].1)))
            .sum();
        let (x0, x1) = pts
            .iter()
            .fold((i32::MAX, i32::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let dash = if length > NOISE * f64::from((x1 - x0).max(1)) {
            &[]
        } else {
            self.dash
        };
        for part in dash_path(&pts, dash) {
            self.draw_part(part, backend)?;
        }
        Ok(())
    }
}

/// A path longer than this many times its width is noise, drawn solid.
const NOISE: f64 = 6.0;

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
