//! The figures, drawn on any plotters backend (PNG and SVG).

use std::ops::Range;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian3d;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{BackendCoord, DrawingErrorKind};

use super::MAX_POINTS;
use super::data::{
    Polyline, RunData, clip_y, extent, fmt_num, linear_range, log_range, path3, q, robust_range,
    snapshot_rows, time_polyline, wants_log,
};

type Area<DB> = DrawingArea<DB, Shift>;

/// The family the embedded font is registered under.
pub const FONT: &str = "sans-serif";

const GREY_TEXT: RGBColor = RGBColor(80, 80, 80);
const LEADER: RGBColor = RGBColor(0, 0, 0);
/// The leader's path under the formation snapshots.
const PATH_GREY: RGBColor = RGBColor(170, 170, 170);
const TAB10: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// The colour of UAV `i` (1-based), the same in every figure.
fn uav_color(i: usize) -> RGBColor {
    match TAB10.get(i.wrapping_sub(1)) {
        Some(&(r, g, b)) => RGBColor(r, g, b),
        None => {
            let (r, g, b) = HSLColor((i as f64 * 0.618_034) % 1.0, 0.65, 0.42).rgb();
            RGBColor(r, g, b)
        }
    }
}

/// A colour for snapshot `k` of `n`: along viridis, stopping short of its pale yellow.
fn snapshot_color(k: usize, n: usize) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (80.0, 185.0, 85.0),
        (150.0, 200.0, 30.0),
    ];
    let s = if n <= 1 {
        0.0
    } else {
        k as f64 / (n - 1) as f64
    };
    let f = s * (STOPS.len() - 1) as f64;
    let j = (f.floor() as usize).min(STOPS.len() - 2);
    let u = f - j as f64;
    let (a, b) = (STOPS[j], STOPS[j + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * u).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn style(size: f64, color: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    TextStyle {
        font: (FONT, size).into_font(),
        color: color.to_backend_color(),
        pos: Pos::new(h, v),
    }
}

/// What a figure is drawn from, and for which kind of file.
pub struct Cx<'a> {
    pub data: &'a RunData,
    /// Drawing a bitmap (rather than SVG): see [`Stroke`].
    pub png: bool,
}

/// A polyline `width` px wide. plotters turns a wide line on a bitmap into a polygon whose inner
/// corners shoot far out at sharp reversals (which min/max-decimated noise is full of), so on a
/// bitmap this draws 1-px lines shifted by a pixel instead; in SVG it is one wide polyline.
struct Stroke<C> {
    points: Vec<C>,
    color: RGBAColor,
    width: u32,
    png: bool,
}

impl<C> Stroke<C> {
    fn new(cx: &Cx, points: Vec<C>, color: impl Color, width: u32) -> Self {
        Self {
            points,
            color: color.to_rgba(),
            width,
            png: cx.png,
        }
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

/// The six figures of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Figure {
    Trajectories,
    Formation,
    FormationError,
    AttitudeError,
    Commands,
    RotorSpeeds,
}

impl Figure {
    pub const ALL: [Figure; 6] = [
        Figure::Trajectories,
        Figure::Formation,
        Figure::FormationError,
        Figure::AttitudeError,
        Figure::Commands,
        Figure::RotorSpeeds,
    ];

    /// The file name without extension.
    pub fn stem(self) -> &'static str {
        match self {
            Figure::Trajectories => "trajectories",
            Figure::Formation => "formation",
            Figure::FormationError => "formation_error",
            Figure::AttitudeError => "attitude_error",
            Figure::Commands => "commands",
            Figure::RotorSpeeds => "rotor_speeds",
        }
    }

    /// Size in pixels.
    pub fn size(self) -> (u32, u32) {
        match self {
            Figure::Trajectories => (1400, 1100),
            Figure::Formation => (1800, 1000),
            Figure::FormationError => (1400, 850),
            Figure::AttitudeError => (1400, 1100),
            Figure::Commands => (1400, 1300),
            Figure::RotorSpeeds => (1600, 1050),
        }
    }

    pub fn draw<DB>(self, cx: &Cx, root: &Area<DB>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        match self {
            Figure::Trajectories => trajectories(cx, root),
            Figure::Formation => formation(cx, root),
            Figure::FormationError => formation_error(cx, root),
            Figure::AttitudeError => attitude_error(cx, root),
            Figure::Commands => commands(cx, root),
            Figure::RotorSpeeds => rotor_speeds(cx, root),
        }
    }
}

/// Fills the background, writes the title and the run's status line; returns the rest.
fn header<DB>(root: &Area<DB>, title: &str, status: &str) -> Result<Area<DB>>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let cx = (w / 2) as i32;
    let height = if status.is_empty() { 52 } else { 84 };
    let (top, body) = root.split_vertically(height);
    top.draw(&Text::new(
        title.to_owned(),
        (cx, 12),
        style(28.0, BLACK, HPos::Center, VPos::Top),
    ))?;
    if !status.is_empty() {
        top.draw(&Text::new(
            status.to_owned(),
            (cx, 52),
            style(18.0, GREY_TEXT, HPos::Center, VPos::Top),
        ))?;
    }
    Ok(body)
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Swatch {
    Line(RGBColor),
    Faint(RGBColor),
    Dashed(RGBColor),
    Dot(RGBColor),
    Cross(RGBColor),
    Patch(RGBColor),
}

const LEGEND_FONT: f64 = 17.0;

/// Splits a legend strip wide enough for `entries` off the right of `body`, draws the legend
/// there and returns the rest: the legend never covers data.
fn legend<DB>(body: &Area<DB>, entries: &[(String, Swatch)]) -> Result<Area<DB>>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let label_style = style(LEGEND_FONT, BLACK, HPos::Left, VPos::Center);
    let mut text_w = 60;
    for (label, _) in entries {
        let (w, _) = body.estimate_text_size(label, &label_style)?;
        text_w = text_w.max(w);
    }
    let (w, _) = body.dim_in_pixel();
    let strip = (56 + text_w + 20).min(w / 3);
    let (rest, area) = body.split_horizontally(w - strip);
    let mut y = 24;
    for (label, swatch) in entries {
        match *swatch {
            Swatch::Line(c) => {
                area.draw(&PathElement::new(vec![(10, y), (46, y)], c.stroke_width(3)))?
            }
            Swatch::Faint(c) => {
                area.draw(&PathElement::new(vec![(10, y), (46, y)], c.stroke_width(2)))?
            }
            Swatch::Dashed(c) => {
                for k in 0..3 {
                    let x0 = 10 + 13 * k;
                    area.draw(&PathElement::new(
                        vec![(x0, y), (x0 + 8, y)],
                        c.stroke_width(2),
                    ))?;
                }
            }
            Swatch::Dot(c) => area.draw(&Circle::new((28, y), 6, c.filled()))?,
            Swatch::Cross(c) => area.draw(&Cross::new((28, y), 7, c.stroke_width(2)))?,
            Swatch::Patch(c) => area.draw(&Rectangle::new(
                [(10, y - 9), (46, y + 9)],
                c.mix(0.18).filled(),
            ))?,
        }
        area.draw(&Text::new(label.clone(), (56, y), label_style.clone()))?;
        y += 30;
    }
    Ok(rest)
}

fn uav_entries(data: &RunData) -> Vec<(String, Swatch)> {
    (1..=data.uavs)
        .map(|i| (format!("UAV {i}"), Swatch::Line(uav_color(i))))
        .collect()
}

/// A tick label formatter that shows values within `1e-9 * span` of zero as 0.
fn tick_fmt(span: f64) -> impl Fn(&f64) -> String {
    move |v: &f64| {
        if v.abs() <= 1e-9 * span {
            "0".to_owned()
        } else {
            fmt_num(*v)
        }
    }
}

/// One panel of curves against time.
struct Panel<'a> {
    y_desc: String,
    x_desc: bool,
    /// `(values, colour)`, one line each, against `RunData::t`.
    series: Vec<(&'a [f64], RGBColor)>,
    /// A dashed horizontal reference line (the tolerance).
    hline: Option<f64>,
    /// A shaded interval of time (the check window).
    band: Option<(f64, f64)>,
    /// Use a log axis if the values span more than two decades.
    log_allowed: bool,
    caption: Option<String>,
}

impl<'a> Panel<'a> {
    fn new(y_desc: impl Into<String>, series: Vec<(&'a [f64], RGBColor)>) -> Self {
        Self {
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

fn time_range(data: &RunData) -> Range<f64> {
    match extent(data.t.iter().copied()) {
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

fn draw_time_panel<DB>(cx: &Cx, area: &Area<DB>, panel: &Panel) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let t = &data.t;
    let all = || {
        panel
            .series
            .iter()
            .flat_map(|(y, _)| y.iter().copied())
            .chain(panel.hline)
    };
    let x = time_range(data);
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
            cx,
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
            time_chart(cx, area, panel, x, r.clone(), r, &fmt, &lines, note)
        }
        None => {
            let r = linear_range(full, 0.05);
            let lines = lines(t, panel, false, None);
            let fmt = tick_fmt(r.end - r.start);
            time_chart(cx, area, panel, x, r.clone(), r, &fmt, &lines, None)
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn time_chart<DB, YC>(
    cx: &Cx,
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
                .map(|seg| Stroke::new(cx, seg.clone(), *color, 2)),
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

/// A figure of panels against time in a `rows x cols` grid, with a UAV legend.
fn panels_figure<DB>(
    cx: &Cx,
    root: &Area<DB>,
    title: &str,
    grid: (usize, usize),
    panels: &[Panel],
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let body = header(root, title, &cx.data.status)?;
    let plots = legend(&body, &uav_entries(cx.data))?;
    let areas = plots.split_evenly(grid);
    for (area, panel) in areas.iter().zip(panels) {
        draw_time_panel(cx, area, panel)?;
    }
    Ok(())
}

fn formation_error<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let body = header(
        root,
        &format!(
            "{}: formation tracking error e_i = |h_i − F_i − n|",
            data.scenario
        ),
        &data.status,
    )?;
    let mut entries = uav_entries(data);
    if let Some(tol) = data.tolerance {
        entries.push((
            format!("tolerance {} m", fmt_num(tol)),
            Swatch::Dashed(BLACK),
        ));
    }
    let t = time_range(data);
    if let Some((a, b)) = data.window.filter(|&(a, b)| a < t.end && b > t.start) {
        entries.push((
            format!("check [{}, {}] s", fmt_num(a), fmt_num(b)),
            Swatch::Patch(RGBColor(120, 120, 120)),
        ));
    }
    let plot = legend(&body, &entries)?;
    let mut panel = Panel::new(
        "e_i (m)",
        (1..=data.uavs)
            .map(|i| (data.uav(i, q::E), uav_color(i)))
            .collect(),
    );
    panel.x_desc = true;
    panel.log_allowed = true;
    panel.hline = data.tolerance;
    panel.band = data.window;
    draw_time_panel(cx, &plot, &panel)
}

/// One panel per quantity `first, first + 1, ...`, one line per UAV in each.
fn per_uav_panels<'a>(data: &'a RunData, first: usize, names: &[&str]) -> Vec<Panel<'a>> {
    let n = names.len();
    names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let mut p = Panel::new(
                *name,
                (1..=data.uavs)
                    .map(|i| (data.uav(i, first + k), uav_color(i)))
                    .collect(),
            );
            p.x_desc = k + 1 == n;
            p
        })
        .collect()
}

fn attitude_error<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let panels = per_uav_panels(
        cx.data,
        q::EPS_PHI,
        &["ε_φ (rad)", "ε_θ (rad)", "ε_ψ (rad)"],
    );
    panels_figure(
        cx,
        root,
        &format!("{}: attitude errors ε_i = m_i − ϑ_i (32)", cx.data.scenario),
        (3, 1),
        &panels,
    )
}

fn commands<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let panels = per_uav_panels(
        cx.data,
        q::US,
        &["U_s (m/s²)", "U_p (rad/s²)", "U_q (rad/s²)", "U_r (rad/s²)"],
    );
    panels_figure(
        cx,
        root,
        &format!("{}: commands U_s, U_p, U_q, U_r", cx.data.scenario),
        (4, 1),
        &panels,
    )
}

fn rotor_speeds<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let mut panels = per_uav_panels(
        cx.data,
        q::W1,
        &["ω_1 (rad/s)", "ω_2 (rad/s)", "ω_3 (rad/s)", "ω_4 (rad/s)"],
    );
    for (k, p) in panels.iter_mut().enumerate() {
        p.caption = Some(format!("rotor {}", k + 1));
        p.x_desc = true;
    }
    panels_figure(
        cx,
        root,
        &format!("{}: rotor speeds", cx.data.scenario),
        (2, 2),
        &panels,
    )
}

fn trajectories<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let body = header(
        root,
        &format!(
            "{}: 3-D trajectories of the UAVs and the leader n(t)",
            data.scenario
        ),
        &data.status,
    )?;
    let mut entries = uav_entries(data);
    entries.push(("leader n(t)".to_owned(), Swatch::Line(LEADER)));
    entries.push(("start".to_owned(), Swatch::Dot(RGBColor(90, 90, 90))));
    entries.push(("end".to_owned(), Swatch::Cross(RGBColor(90, 90, 90))));
    let plot = legend(&body, &entries)?;

    let uav_paths: Vec<_> = (1..=data.uavs)
        .map(|i| {
            path3(
                data.uav(i, q::X),
                data.uav(i, q::Y),
                data.uav(i, q::Z),
                MAX_POINTS,
            )
        })
        .collect();
    let [nx, ny, nz] = &data.leader;
    let leader_path = path3(nx, ny, nz, MAX_POINTS);
    let all = || {
        uav_paths
            .iter()
            .chain(std::iter::once(&leader_path))
            .flatten()
            .flatten()
    };
    let xr = linear_range(extent(all().map(|p| p.0)), 0.03);
    let yr = linear_range(extent(all().map(|p| p.1)), 0.03);
    let zr = linear_range(extent(all().map(|p| p.2)), 0.03);

    // plotters' vertical axis is its second one: draw (x, z, y).
    let mut chart = ChartBuilder::on(&plot).margin(40).build_cartesian_3d(
        xr.clone(),
        zr.clone(),
        yr.clone(),
    )?;
    // A finer 3-D grid than the default (0.8 x the smaller side, in whole pixels), so that
    // paths are not stepped; the projection scales it back.
    let (pw, ph) = plot.dim_in_pixel();
    let cube = (pw.min(ph) as i32) * 4 * 4 / 5;
    chart.set_3d_pixel_range((cube, cube, cube));
    chart.with_projection(|mut p| {
        p.yaw = -0.8;
        p.pitch = 0.35;
        p.scale = 0.8 / 4.0;
        p.into_matrix()
    });
    let fx = tick_fmt(xr.end - xr.start);
    let fy = tick_fmt(zr.end - zr.start);
    let fz = tick_fmt(yr.end - yr.start);
    chart
        .configure_axes()
        .label_style((FONT, 15))
        .tick_size(8)
        .max_light_lines(3)
        .x_formatter(&fx)
        .y_formatter(&fy)
        .z_formatter(&fz)
        .bold_grid_style(BLACK.mix(0.15))
        .light_grid_style(BLACK.mix(0.05))
        .draw()?;
    axis_names_3d(&plot, &chart, [&xr, &zr, &yr], ["x (m)", "z (m)", "y (m)"])?;

    let swap = |&(x, y, z): &(f64, f64, f64)| (x, z, y);
    chart.draw_series(
        leader_path
            .iter()
            .map(|seg| Stroke::new(cx, seg.iter().map(swap).collect(), LEADER, 3)),
    )?;
    for (k, segs) in uav_paths.iter().enumerate() {
        let c = uav_color(k + 1);
        chart.draw_series(
            segs.iter()
                .map(|seg| Stroke::new(cx, seg.iter().map(swap).collect(), c, 2)),
        )?;
    }
    for (k, segs) in uav_paths
        .iter()
        .chain(std::iter::once(&leader_path))
        .enumerate()
    {
        let c = if k < data.uavs {
            uav_color(k + 1)
        } else {
            LEADER
        };
        if let Some(first) = segs.first().and_then(|s| s.first()) {
            chart.draw_series(std::iter::once(Circle::new(swap(first), 7, c.filled())))?;
        }
        if let Some(last) = segs.last().and_then(|s| s.last()) {
            chart.draw_series(std::iter::once(Cross::new(
                swap(last),
                8,
                c.stroke_width(3),
            )))?;
        }
    }
    Ok(())
}

/// Writes the axis names of a 3-D chart beside the edges that carry the tick labels: for the
/// horizontal axes the lowest edge on screen, for the vertical one the leftmost, pushed away from
/// the box's centre so they clear the labels. `ranges` and `names` are in plotters' axis order.
fn axis_names_3d<DB>(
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

type XyChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// An x-y chart with equal units on both axes around `pts`, filling `area`, its mesh drawn.
fn xy_chart<'a, DB>(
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

fn formation<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let rows = snapshot_rows(&data.t, 6);
    let n = rows.len();
    let body = header(
        root,
        &format!(
            "{}: formation shape at {n} time{}",
            data.scenario,
            if n == 1 { "" } else { "s" }
        ),
        &data.status,
    )?;
    let mut entries: Vec<(String, Swatch)> = (1..=data.uavs)
        .map(|i| (format!("UAV {i}"), Swatch::Dot(uav_color(i))))
        .collect();
    entries.push(("leader n(t)".to_owned(), Swatch::Cross(LEADER)));
    entries.push(("path of n(t)".to_owned(), Swatch::Faint(PATH_GREY)));
    entries.push((
        "desired F_i".to_owned(),
        Swatch::Dashed(RGBColor(90, 90, 90)),
    ));
    for (k, &r) in rows.iter().enumerate() {
        entries.push((
            format!("t = {} s", fmt_num(data.t[r])),
            Swatch::Line(snapshot_color(k, n)),
        ));
    }
    let main = legend(&body, &entries)?;

    let (mw, _) = main.dim_in_pixel();
    let (left, right) = main.split_horizontally(mw * 48 / 100);
    let [nx, ny, _] = &data.leader;
    let pos = |i: usize, r: usize| (data.uav(i, q::X)[r], data.uav(i, q::Y)[r]);
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    // A snapshot's polygon through the finite points, closed.
    let polygon = |f: &dyn Fn(usize) -> (f64, f64)| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = (1..=data.uavs).map(f).filter(finite).collect();
        if v.len() > 2 {
            v.push(v[0]);
        }
        v
    };
    let markers = |f: &dyn Fn(usize) -> (f64, f64)| -> Vec<Circle<(f64, f64), i32>> {
        (1..=data.uavs)
            .map(|i| (i, f(i)))
            .filter(|(_, p)| finite(p))
            .map(|(i, p)| Circle::new(p, 5, uav_color(i).filled()))
            .collect()
    };

    // Left: absolute positions, on the leader's path.
    let leader_line = time_polyline(nx, ny, false, MAX_POINTS);
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .flat_map(|&r| {
            (1..=data.uavs)
                .map(move |i| pos(i, r))
                .chain(std::iter::once((nx[r], ny[r])))
        })
        .chain(leader_line.points())
        .filter(finite)
        .collect();
    let mut chart = xy_chart(&left, "positions in the x-y plane", &pts, 0.5, false)?;
    chart.draw_series(
        leader_line
            .segments
            .iter()
            .map(|seg| Stroke::new(cx, seg.clone(), PATH_GREY, 2)),
    )?;
    let mut placed: Vec<(i32, i32, i32, i32)> = Vec::new();
    for (k, &r) in rows.iter().enumerate() {
        let c = snapshot_color(k, n);
        let poly = polygon(&|i| pos(i, r));
        chart.draw_series(std::iter::once(Stroke::new(cx, poly.clone(), c, 2)))?;
        chart.draw_series(markers(&|i| pos(i, r)))?;
        let lp = (nx[r], ny[r]);
        if finite(&lp) {
            chart.draw_series(std::iter::once(Cross::new(lp, 7, LEADER.stroke_width(2))))?;
        }
        // The time, above the snapshot's highest UAV, unless it would overlap another label.
        let top = (1..=data.uavs).map(|i| pos(i, r)).filter(finite).fold(
            None,
            |best: Option<(f64, f64)>, p| match best {
                Some(b) if b.1 >= p.1 => Some(b),
                _ => Some(p),
            },
        );
        if let Some(top) = top {
            let text = format!("{} s", fmt_num(data.t[r]));
            let label_style = style(16.0, c, HPos::Center, VPos::Bottom);
            let (w, h) = left.estimate_text_size(&text, &label_style)?;
            let (px, py) = chart.backend_coord(&top);
            let rect = (
                px - w as i32 / 2,
                py - 9 - h as i32,
                px + w as i32 / 2,
                py - 9,
            );
            let overlaps = |o: &(i32, i32, i32, i32)| {
                rect.0 < o.2 && o.0 < rect.2 && rect.1 < o.3 && o.1 < rect.3
            };
            if !placed.iter().any(overlaps) {
                placed.push(rect);
                chart.draw_series(std::iter::once(
                    EmptyElement::at(top) + Text::new(text, (0, -9), label_style),
                ))?;
            }
        }
    }

    // Right: each snapshot relative to the leader, against the desired formation.
    let grid_rows = n.div_ceil(3).max(1);
    let cells = right.split_evenly((grid_rows, 3));
    for (k, (&r, cell)) in rows.iter().zip(&cells).enumerate() {
        let c = snapshot_color(k, n);
        let rel = |i: usize| (pos(i, r).0 - nx[r], pos(i, r).1 - ny[r]);
        let want = |i: usize| {
            let (x, y) = rel(i);
            (x - data.uav(i, q::EX)[r], y - data.uav(i, q::EY)[r])
        };
        let actual = polygon(&rel);
        let desired = polygon(&want);
        let pts: Vec<(f64, f64)> = actual
            .iter()
            .chain(&desired)
            .copied()
            .chain(std::iter::once((0.0, 0.0)))
            .collect();
        let caption = format!("t = {} s: h_i − n", fmt_num(data.t[r]));
        let mut chart = xy_chart(cell, &caption, &pts, 0.3, true)?;
        if desired.len() > 1 {
            chart.draw_series(DashedLineSeries::new(
                desired,
                7,
                5,
                RGBColor(90, 90, 90).stroke_width(2),
            ))?;
        }
        chart.draw_series(std::iter::once(Stroke::new(cx, actual, c, 2)))?;
        chart.draw_series(markers(&rel))?;
        chart.draw_series(std::iter::once(Cross::new(
            (0.0, 0.0),
            7,
            LEADER.stroke_width(2),
        )))?;
    }
    Ok(())
}
