//! Panels of curves against time.

use std::ops::Range;

use anyhow::Result;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::look::{Look, MarkerAt, marker_times};
use super::{
    Area, FONT, GREY_TEXT, Polyline, Stroke, clip_y, extent, fmt_num, linear_range, log_range,
    robust_range, style, tick_fmt, time_polyline, wants_log,
};
use crate::plot::MAX_POINTS;

/// One panel of curves against time.
pub struct Panel<'a> {
    /// Time, the x values of every series.
    pub t: &'a [f64],
    pub y_desc: String,
    pub x_desc: bool,
    /// `(values, look)`, one line each, against `t`.
    pub series: Vec<(&'a [f64], Look)>,
    /// If not empty, the values the y axis is made for instead of the panel's own (which they
    /// must include): every panel of a row of small multiples gets the same axis.
    pub shared: Vec<&'a [f64]>,
    /// A dashed horizontal reference line (e.g. a tolerance).
    pub hline: Option<f64>,
    /// A shaded interval of time (e.g. a check window).
    pub band: Option<(f64, f64)>,
    /// Use a log axis if the values span more than two decades.
    pub log_allowed: bool,
    pub caption: Option<String>,
    /// The time axis, if not the times of `t` (a run that stopped between two kept ticks).
    pub x: Option<Range<f64>>,
    /// A linear y axis over exactly this range, whatever the values (a figure that knows which
    /// part of its values matters): the lines are cut to it, and a note gives the full range
    /// if some values lie outside.
    pub y: Option<Range<f64>>,
    /// A point `(t, y)` marked with a red dot over the lines (a value the lines may not hold,
    /// such as an extreme between two of their rows).
    pub mark: Option<(f64, f64)>,
}

impl<'a> Panel<'a> {
    pub fn new(t: &'a [f64], y_desc: impl Into<String>, series: Vec<(&'a [f64], Look)>) -> Self {
        Self {
            t,
            y_desc: y_desc.into(),
            x_desc: false,
            series,
            shared: Vec::new(),
            hline: None,
            band: None,
            log_allowed: false,
            caption: None,
            x: None,
            y: None,
            mark: None,
        }
    }
}

/// The x range of a time axis: the times covered; a second from a single time on (a run that
/// stopped at its first tick), never before 0 s.
pub fn time_range(t: &[f64]) -> Range<f64> {
    match extent(t.iter().copied()) {
        Some((a, b)) if b > a => a..b,
        Some((a, _)) => a..a + 1.0,
        None => 0.0..1.0,
    }
}

/// The lines of a panel, split at missing values and downsampled; on a clipped axis only the
/// parts inside `clip`.
fn lines(t: &[f64], panel: &Panel, log: bool, clip: Option<&Range<f64>>) -> Vec<(Polyline, Look)> {
    panel
        .series
        .iter()
        .map(|(y, c)| {
            let mut line = time_polyline(t, y, log, MAX_POINTS);
            if let Some(r) = clip {
                line.segments = line
                    .segments
                    .iter()
                    .flat_map(|s| clip_y(s, r.start, r.end))
                    .collect();
                line.isolated.retain(|p| r.contains(&p.1));
            }
            (line, *c)
        })
        .collect()
}

/// Draws `panel` on `area`: a log axis if allowed and called for, else a linear one, cut to the
/// bulk of the data when a few outliers would squash it (saying so).
pub fn draw_time_panel<DB>(png: bool, area: &Area<DB>, panel: &Panel) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let t = panel.t;
    let all = || {
        let own = panel.series.iter().map(|(y, _)| *y);
        let axis: Box<dyn Iterator<Item = &[f64]>> = if panel.shared.is_empty() {
            Box::new(own)
        } else {
            Box::new(panel.shared.iter().copied())
        };
        axis.flat_map(|y| y.iter().copied()).chain(panel.hline)
    };
    let x = panel.x.clone().unwrap_or_else(|| time_range(t));
    let positive = extent(all().filter(|v| *v > 0.0));
    if panel.log_allowed
        && let Some((lo, hi)) = positive.filter(|_| wants_log(positive))
    {
        let r = log_range(lo, hi);
        // Just beyond whole decades, so that rounding keeps both end labels.
        let r = (r.start * (1.0 - 1e-6))..(r.end * (1.0 + 1e-6));
        let lines = lines(t, panel, true, None);
        let fmt = |v: &f64| fmt_num(*v);
        return time_chart(
            png,
            area,
            panel,
            x,
            r.clone().log_scale(),
            r,
            &fmt,
            &lines,
            None,
        );
    }
    let full = extent(all());
    if let Some(r) = &panel.y {
        let lines = lines(t, panel, false, Some(r));
        let note = full
            .filter(|&(lo, hi)| lo < r.start || hi > r.end)
            .map(|(lo, hi)| format!("axis cut; full range {} … {}", fmt_num(lo), fmt_num(hi)));
        let fmt = tick_fmt(r.end - r.start);
        return time_chart(
            png,
            area,
            panel,
            x,
            r.clone(),
            r.clone(),
            &fmt,
            &lines,
            note,
        );
    }
    match robust_range(all()) {
        Some(bulk) => {
            let r = linear_range(Some(bulk), 0.05);
            let lines = lines(t, panel, false, Some(&r));
            let narrow = area.dim_in_pixel().0 < NARROW;
            let note = full.map(|(lo, hi)| {
                let what = if narrow {
                    "axis cut; full range"
                } else {
                    "axis cut to the bulk of the data; full range"
                };
                format!("{what} {} … {}", fmt_num(lo), fmt_num(hi))
            });
            let fmt = tick_fmt(r.end - r.start);
            time_chart(png, area, panel, x, r.clone(), r, &fmt, &lines, note)
        }
        None => {
            let r = linear_range(full, 0.05);
            let lines = lines(t, panel, false, None);
            let fmt = tick_fmt(r.end - r.start);
            time_chart(png, area, panel, x, r.clone(), r, &fmt, &lines, None)
        }
    }
}

/// Panels narrower than this (px) get shorter notes and a narrower label margin.
const NARROW: u32 = 600;

/// The colour of [`Panel::mark`].
pub const MARK: RGBColor = RGBColor(200, 40, 40);

/// Markers on each line of a panel.
const MARKERS_PER_LINE: usize = 8;

/// The point of `line` whose time is nearest `t`, if within `tol`.
fn nearest(line: &Polyline, t: f64, tol: f64) -> Option<(f64, f64)> {
    line.points()
        .filter(|p| (p.0 - t).abs() <= tol)
        .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
}

#[allow(clippy::too_many_arguments)]
fn time_chart<DB, YC>(
    png: bool,
    area: &Area<DB>,
    panel: &Panel,
    x: Range<f64>,
    y: YC,
    y_lims: Range<f64>,
    y_fmt: &dyn Fn(&f64) -> String,
    lines: &[(Polyline, Look)],
    note: Option<String>,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    YC: AsRangedCoord<Value = f64>,
    YC::CoordDescType: ValueFormatter<f64>,
{
    let width = area.dim_in_pixel().0;
    let narrow = width < NARROW;
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_top(8)
        .margin_bottom(4)
        .margin_left(10)
        .margin_right(24)
        .x_label_area_size(if panel.x_desc { 58 } else { 34 })
        .y_label_area_size(if narrow { 72 } else { 100 });
    if let Some(caption) = &panel.caption {
        builder.caption(caption, (FONT, 19));
    }
    let mut chart = builder.build_cartesian_2d(x.clone(), y)?;
    let x_fmt = tick_fmt(x.end - x.start);
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_desc.as_str())
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(y_fmt)
        .x_labels((width / 100).clamp(3, 12) as usize)
        .y_labels(8)
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04));
    if panel.x_desc {
        mesh.x_desc("t (s)");
    }
    mesh.draw()?;
    if let Some((a, b)) = panel.band {
        let (a, b) = (a.max(x.start), b.min(x.end));
        if a < b {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(a, y_lims.start), (b, y_lims.end)],
                RGBColor(120, 120, 120).mix(0.12).filled(),
            )))?;
        }
    }
    if let Some(h) = panel.hline
        && y_lims.contains(&h)
    {
        chart.draw_series(DashedLineSeries::new(
            vec![(x.start, h), (x.end, h)],
            10,
            7,
            BLACK.mix(0.7).stroke_width(2),
        ))?;
    }
    // Solid lines first: a dashed line drawn over an equal solid one leaves both seen, a solid
    // one drawn last would cover every line equal to it.
    let mut order: Vec<&(Polyline, Look)> = lines.iter().collect();
    order.sort_by_key(|(_, look)| !look.dash.is_empty());
    for (line, look) in order {
        chart.draw_series(
            line.segments
                .iter()
                .map(|seg| Stroke::new(png, seg.clone(), look.color, 2).dashed(look.dash)),
        )?;
        chart.draw_series(
            line.isolated
                .iter()
                .map(|&p| Circle::new(p, 4, look.color.filled())),
        )?;
    }
    // Markers after every line, so that none hides under a later line.
    for (j, (line, look)) in lines.iter().enumerate() {
        let at = marker_times(x.start, x.end, j, lines.len(), MARKERS_PER_LINE)
            .into_iter()
            .filter_map(|t| nearest(line, t, 0.02 * (x.end - x.start)));
        chart.draw_series(at.map(|p| MarkerAt::new(p, *look, 9)))?;
    }
    if let Some((t, y)) = panel.mark
        && x.contains(&t)
        && y_lims.contains(&y)
    {
        chart.draw_series(std::iter::once(Circle::new((t, y), 6, MARK.filled())))?;
    }
    if let Some(note) = note {
        chart.draw_series(std::iter::once(
            EmptyElement::at((x.end, y_lims.end))
                + Text::new(
                    note,
                    (-8, 4),
                    style(14.0, GREY_TEXT, HPos::Right, VPos::Top),
                ),
        ))?;
    }
    Ok(())
}
