//! Panels of curves against time.

use std::ops::Range;

use anyhow::Result;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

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
    /// `(values, colour)`, one line each, against `t`.
    pub series: Vec<(&'a [f64], RGBColor)>,
    /// A dashed horizontal reference line (e.g. a tolerance).
    pub hline: Option<f64>,
    /// A shaded interval of time (e.g. a check window).
    pub band: Option<(f64, f64)>,
    /// Use a log axis if the values span more than two decades.
    pub log_allowed: bool,
    pub caption: Option<String>,
}

impl<'a> Panel<'a> {
    pub fn new(
        t: &'a [f64],
        y_desc: impl Into<String>,
        series: Vec<(&'a [f64], RGBColor)>,
    ) -> Self {
        Self {
            t,
            y_desc: y_desc.into(),
            x_desc: false,
            series,
            hline: None,
            band: None,
            log_allowed: false,
            caption: None,
        }
    }
}

/// The x range of a time axis: the times covered (a margin around a single time).
pub fn time_range(t: &[f64]) -> Range<f64> {
    match extent(t.iter().copied()) {
        Some((a, b)) if b > a => a..b,
        e => linear_range(e, 0.0),
    }
}

/// The lines of a panel, split at missing values and downsampled; on a clipped axis only the
/// parts inside `clip`.
fn lines(
    t: &[f64],
    panel: &Panel,
    log: bool,
    clip: Option<&Range<f64>>,
) -> Vec<(Polyline, RGBColor)> {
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
        panel
            .series
            .iter()
            .flat_map(|(y, _)| y.iter().copied())
            .chain(panel.hline)
    };
    let x = time_range(t);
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
    match robust_range(all()) {
        Some(bulk) => {
            let r = linear_range(Some(bulk), 0.05);
            let lines = lines(t, panel, false, Some(&r));
            let note = full.map(|(lo, hi)| {
                format!(
                    "axis cut to the bulk of the data; full range {} … {}",
                    fmt_num(lo),
                    fmt_num(hi)
                )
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

#[allow(clippy::too_many_arguments)]
fn time_chart<DB, YC>(
    png: bool,
    area: &Area<DB>,
    panel: &Panel,
    x: Range<f64>,
    y: YC,
    y_lims: Range<f64>,
    y_fmt: &dyn Fn(&f64) -> String,
    lines: &[(Polyline, RGBColor)],
    note: Option<String>,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    YC: AsRangedCoord<Value = f64>,
    YC::CoordDescType: ValueFormatter<f64>,
{
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_top(8)
        .margin_bottom(4)
        .margin_left(10)
        .margin_right(24)
        .x_label_area_size(if panel.x_desc { 58 } else { 34 })
        .y_label_area_size(100);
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
        .x_labels(12)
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
    for (line, color) in lines {
        chart.draw_series(
            line.segments
                .iter()
                .map(|seg| Stroke::new(png, seg.clone(), *color, 2)),
        )?;
        chart.draw_series(
            line.isolated
                .iter()
                .map(|&p| Circle::new(p, 4, color.filled())),
        )?;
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
