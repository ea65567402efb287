//! x-y charts with equal units on both axes (positions in a plane).

use std::ops::Range;

use anyhow::Result;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::{Area, FONT, extent, linear_range, style, tick_fmt};

/// Widens one of the ranges so that a unit is as long on both axes of a `w x h` px area.
fn equal_aspect(x: Range<f64>, y: Range<f64>, w: f64, h: f64) -> (Range<f64>, Range<f64>) {
    let (dx, dy) = (x.end - x.start, y.end - y.start);
    if !(dx > 0.0 && dy > 0.0 && w > 0.0 && h > 0.0) {
        return (x, y);
    }
    let s = (dx / w).max(dy / h);
    let (cx, cy) = ((x.start + x.end) / 2.0, (y.start + y.end) / 2.0);
    let (hx, hy) = (s * w / 2.0, s * h / 2.0);
    ((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))
}

pub type XyChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// An x-y chart with equal units on both axes around `pts`, filling `area`, its mesh drawn.
pub fn xy_chart<'a, DB>(
    area: &'a Area<DB>,
    caption: &str,
    pts: &[(f64, f64)],
    min_half_width: f64,
    small: bool,
) -> Result<XyChart<'a, DB>>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    const MARGIN: u32 = 12;
    let (x_labels, y_labels) = if small { (30, 50) } else { (50, 70) };
    let caption_h = 34;
    let (w, h) = area.dim_in_pixel();
    let pw = w.saturating_sub(2 * MARGIN + y_labels) as f64;
    let ph = h.saturating_sub(2 * MARGIN + x_labels + caption_h) as f64;
    let widen = |e: Option<(f64, f64)>| {
        e.map(|(lo, hi)| {
            let c = (lo + hi) / 2.0;
            let half = ((hi - lo) / 2.0).max(min_half_width);
            (c - half, c + half)
        })
    };
    let xr = linear_range(widen(extent(pts.iter().map(|p| p.0))), 0.08);
    let yr = linear_range(widen(extent(pts.iter().map(|p| p.1))), 0.08);
    let (xr, yr) = equal_aspect(xr, yr, pw, ph);
    let (fx, fy) = (tick_fmt(xr.end - xr.start), tick_fmt(yr.end - yr.start));
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(x_labels)
        .y_label_area_size(y_labels)
        .caption(caption, (FONT, 18))
        .build_cartesian_2d(xr, yr)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04));
    if small {
        mesh.label_style((FONT, 13))
            .x_labels(5)
            .y_labels(5)
            .light_line_style(TRANSPARENT);
    } else {
        mesh.label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_desc("x (m)")
            .y_desc("y (m)");
    }
    mesh.draw()?;
    Ok(chart)
}

/// Text labels on a chart that skip a label rather than draw it over one already placed.
#[derive(Default)]
pub struct Labels {
    /// The placed labels' boxes in pixels: left, top, right, bottom.
    placed: Vec<(i32, i32, i32, i32)>,
}

impl Labels {
    /// Writes `text` in `color` centred 9 px above `at`, unless it would overlap a label
    /// placed before.
    pub fn place_above<DB>(
        &mut self,
        area: &Area<DB>,
        chart: &mut XyChart<'_, DB>,
        at: (f64, f64),
        text: String,
        color: RGBColor,
    ) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let label_style = style(16.0, color, HPos::Center, VPos::Bottom);
        let (w, h) = area.estimate_text_size(&text, &label_style)?;
        let (px, py) = chart.backend_coord(&at);
        let rect = (
            px - w as i32 / 2,
            py - 9 - h as i32,
            px + w as i32 / 2,
            py - 9,
        );
        let overlaps =
            |o: &(i32, i32, i32, i32)| rect.0 < o.2 && o.0 < rect.2 && rect.1 < o.3 && o.1 < rect.3;
        if !self.placed.iter().any(overlaps) {
            self.placed.push(rect);
            chart.draw_series(std::iter::once(
                EmptyElement::at(at) + Text::new(text, (0, -9), label_style),
            ))?;
        }
        Ok(())
    }
}
