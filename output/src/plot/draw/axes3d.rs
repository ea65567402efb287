//! Axis names of 3-D charts, which plotters does not place.

use std::ops::Range;

use anyhow::Result;
use plotters::coord::cartesian::Cartesian3d;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::{Area, GREY_TEXT, style};

/// Writes the axis names of a 3-D chart beside the edges that carry the tick labels: for the
/// horizontal axes the lowest edge on screen, for the vertical one the leftmost, pushed away from
/// the box's centre so they clear the labels. `ranges` and `names` are in plotters' axis order.
pub fn axis_names_3d<DB>(
    area: &Area<DB>,
    chart: &ChartContext<'_, DB, Cartesian3d<RangedCoordf64, RangedCoordf64, RangedCoordf64>>,
    ranges: [&Range<f64>; 3],
    names: [&str; 3],
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let coord = chart.as_coord_spec();
    let (bx, by) = area.get_base_pixel();
    let px = |p: [f64; 3]| {
        let (x, y) = coord.translate(&(p[0], p[1], p[2]));
        ((x - bx) as f64, (y - by) as f64)
    };
    let mid = |r: &Range<f64>| (r.start + r.end) / 2.0;
    let center = px([mid(ranges[0]), mid(ranges[1]), mid(ranges[2])]);
    for axis in 0..3 {
        let others: Vec<usize> = (0..3).filter(|&k| k != axis).collect();
        let mut best: Option<(f64, (f64, f64))> = None;
        for corner in 0..4 {
            let mut p = [0.0; 3];
            p[axis] = mid(ranges[axis]);
            for (bit, &k) in others.iter().enumerate() {
                let r = ranges[k];
                p[k] = if corner >> bit & 1 == 0 {
                    r.start
                } else {
                    r.end
                };
            }
            let m = px(p);
            // Vertical axis: leftmost edge; horizontal ones: lowest edge.
            let score = if axis == 1 { -m.0 } else { m.1 };
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, m));
            }
        }
        let Some((_, m)) = best else { continue };
        let (dx, dy) = (m.0 - center.0, m.1 - center.1);
        let len = (dx * dx + dy * dy).sqrt().max(1.0);
        let at = (m.0 + 62.0 * dx / len, m.1 + 62.0 * dy / len);
        area.draw(&Text::new(
            names[axis].to_owned(),
            (at.0 as i32, at.1 as i32),
            style(19.0, GREY_TEXT, HPos::Center, VPos::Center),
        ))?;
    }
    Ok(())
}
