//! `formation`: the UAVs' x-y positions at about six times, and each snapshot relative to the
//! leader against the desired formation `F_i = h_i - n - e_i`.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::{Cx, LEADER, uav_color};
use crate::plot::MAX_POINTS;
use crate::plot::data::q;
use crate::plot::draw::{
    Area, Stroke, Swatch, fmt_num, header, legend, ramp, snapshot_rows, style, time_polyline,
    xy_chart,
};

/// The leader's path under the formation snapshots.
const PATH_GREY: RGBColor = RGBColor(170, 170, 170);

/// The formation's shape at a few round times: in the plane, and relative to the leader
/// against the desired one.
pub fn draw<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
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
            Swatch::Line(ramp(k, n)),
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
            .map(|seg| Stroke::new(cx.png, seg.clone(), PATH_GREY, 2)),
    )?;
    let mut placed: Vec<(i32, i32, i32, i32)> = Vec::new();
    for (k, &r) in rows.iter().enumerate() {
        let c = ramp(k, n);
        let poly = polygon(&|i| pos(i, r));
        chart.draw_series(std::iter::once(Stroke::new(cx.png, poly.clone(), c, 2)))?;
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
        let c = ramp(k, n);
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
        chart.draw_series(std::iter::once(Stroke::new(cx.png, actual, c, 2)))?;
        chart.draw_series(markers(&rel))?;
        chart.draw_series(std::iter::once(Cross::new(
            (0.0, 0.0),
            7,
            LEADER.stroke_width(2),
        )))?;
    }
    Ok(())
}
