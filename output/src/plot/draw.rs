//! A small drawing toolkit on plotters, for the figures (`super::figures`): text and colours
//! here; the page header and legend, lines that look the same on PNG and SVG, panels against
//! time, x-y and 3-D charts, and the numbers behind them (splitting and downsampling series,
//! axis ranges, labels) in the submodules. Nothing in it knows what a UAV or a run is, so a
//! figure reads as what it shows, and a drawing fix is made once for every figure.

mod axes3d;
mod look;
mod page;
mod scale;
mod series;
mod stroke;
mod time_chart;
mod xy_chart;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub use axes3d::axis_names_3d;
pub use look::Look;
pub use page::{Swatch, header, legend};
pub use scale::{extent, fmt_num, linear_range, log_range, robust_range, snapshot_rows, wants_log};
pub use series::{Polyline, clip_y, path3, time_polyline};
pub use stroke::Stroke;
pub use time_chart::{MARK, Panel, draw_time_panel, time_range};
pub use xy_chart::{Labels, xy_chart};

pub type Area<DB> = DrawingArea<DB, Shift>;

/// The family the embedded font is registered under.
pub const FONT: &str = "sans-serif";

/// Secondary text: status lines, notes, axis names.
pub const GREY_TEXT: RGBColor = RGBColor(80, 80, 80);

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

/// Colour `i` (1-based) of a categorical palette: tab10, then golden-ratio hues.
pub fn palette(i: usize) -> RGBColor {
    match TAB10.get(i.wrapping_sub(1)) {
        Some(&(r, g, b)) => RGBColor(r, g, b),
        None => {
            let (r, g, b) = HSLColor((i as f64 * 0.618_034) % 1.0, 0.65, 0.42).rgb();
            RGBColor(r, g, b)
        }
    }
}

/// Colour `k` of `n` along viridis, stopping short of its pale yellow (for ordered things:
/// snapshots in time).
pub fn ramp(k: usize, n: usize) -> RGBColor {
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

/// A text style in the embedded font.
pub fn style(size: f64, color: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    TextStyle {
        font: (FONT, size).into_font(),
        color: color.to_backend_color(),
        pos: Pos::new(h, v),
    }
}

/// A tick label formatter that shows values within `1e-9 * span` of zero as 0.
pub fn tick_fmt(span: f64) -> impl Fn(&f64) -> String {
    move |v: &f64| {
        if v.abs() <= 1e-9 * span {
            "0".to_owned()
        } else {
            fmt_num(*v)
        }
    }
}
