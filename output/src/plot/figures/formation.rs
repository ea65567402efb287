//! `formation`: the UAVs' x-y positions at about six times, and each snapshot relative to the
//! leader against the desired formation `F_i = h_i - n - e_i`.

use anyhow::Result;
use plotters::prelude::*;

use super::{Cx, LEADER, uav_color};
use crate::plot::MAX_POINTS;
use crate::plot::data::{RunData, q};
use crate::plot::draw::{
    Area, Labels, Stroke, Swatch, fmt_num, header, legend, ramp, snapshot_rows, time_polyline,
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
    let rows = snapshot_rows(&data.rows.t, 6);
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
            format!("t = {} s", fmt_num(data.rows.t[r])),
            Swatch::Line(ramp(k, n)),
        ));
    }
    let main = legend(&body, &entries)?;

    let (mw, _) = main.dim_in_pixel();
    let (left, right) = main.split_horizontally(mw * 48 / 100);
    positions(cx, &left, &rows)?;
    relative(cx, &right, &rows)
}

/// Where UAV `i` is in the x-y plane at row `r`.
fn pos(data: &RunData, i: usize, r: usize) -> (f64, f64) {
    (data.rows.uav(i, q::X)[r], data.rows.uav(i, q::Y)[r])
}

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// A snapshot's polygon through the finite points `f(i)` of the UAVs, closed.
fn polygon(data: &RunData, f: &dyn Fn(usize) -> (f64, f64)) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = (1..=data.uavs).map(f).filter(finite).collect();
    if v.len() > 2 {
        v.push(v[0]);
    }
    v
}

/// A dot in its colour at each UAV's finite point `f(i)`.
fn markers(data: &RunData, f: &dyn Fn(usize) -> (f64, f64)) -> Vec<Circle<(f64, f64), i32>> {
    (1..=data.uavs)
        .map(|i| (i, f(i)))
        .filter(|(_, p)| finite(p))
        .map(|(i, p)| Circle::new(p, 5, uav_color(i).filled()))
        .collect()
}

/// Left: the snapshots' absolute positions, on the leader's path, each labelled with its time.
fn positions<DB>(cx: &Cx, area: &Area<DB>, rows: &[usize]) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let n = rows.len();
    let [nx, ny, _] = &data.rows.leader;
    let leader_line = time_polyline(nx, ny, false, MAX_POINTS);
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .flat_map(|&r| {
            (1..=data.uavs)
                .map(move |i| pos(data, i, r))
                .chain(std::iter::once((nx[r], ny[r])))
        })
        .chain(leader_line.points())
        .filter(finite)
        .collect();
    let mut chart = xy_chart(area, "positions in the x-y plane", &pts, 0.5, false)?;
    chart.draw_series(
        leader_line
            .segments
            .iter()
            .map(|seg| Stroke::new(cx.png, seg.clone(), PATH_GREY, 2)),
    )?;
    let mut labels = Labels::default();
    for (k, &r) in rows.iter().enumerate() {
        let c = ramp(k, n);
        let poly = polygon(data, &|i| pos(data, i, r));
        chart.draw_series(std::iter::once(Stroke::new(cx.png, poly.clone(), c, 2)))?;
        chart.draw_series(markers(data, &|i| pos(data, i, r)))?;
        let lp = (nx[r], ny[r]);
        if finite(&lp) {
            chart.draw_series(std::iter::once(Cross::new(lp, 7, LEADER.stroke_width(2))))?;
        }
        // The time, above the snapshot's highest UAV.
        let top = (1..=data.uavs)
            .map(|i| pos(data, i, r))
            .filter(finite)
            .fold(None, |best: Option<(f64, f64)>, p| match best {
                Some(b) if b.1 >= p.1 => Some(b),
                _ => Some(p),
            });
        if let Some(top) = top {
            let text = format!("{} s", fmt_num(data.rows.t[r]));
            labels.place_above(area, &mut chart, top, text, c)?;
        }
    }
    Ok(())
}

/// Right: each snapshot relative to the leader, against the desired formation.
fn relative<DB>(cx: &Cx, area: &Area<DB>, rows: &[usize]) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let n = rows.len();
    let [nx, ny, _] = &data.rows.leader;
    let grid_rows = n.div_ceil(3).max(1);
    let cells = area.split_evenly((grid_rows, 3));
    for (k, (&r, cell)) in rows.iter().zip(&cells).enumerate() {
        let c = ramp(k, n);
        let rel = |i: usize| (pos(data, i, r).0 - nx[r], pos(data, i, r).1 - ny[r]);
        let want = |i: usize| {
            let (x, y) = rel(i);
            (
                x - data.rows.uav(i, q::EX)[r],
                y - data.rows.uav(i, q::EY)[r],
            )
        };
        let actual = polygon(data, &rel);
        let desired = polygon(data, &want);
        let pts: Vec<(f64, f64)> = actual
            .iter()
            .chain(&desired)
            .copied()
            .chain(std::iter::once((0.0, 0.0)))
            .collect();
        let caption = format!("t = {} s: h_i − n", fmt_num(data.rows.t[r]));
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
        chart.draw_series(markers(data, &rel))?;
        chart.draw_series(std::iter::once(Cross::new(
            (0.0, 0.0),
            7,
            LEADER.stroke_width(2),
        )))?;
    }
    Ok(())
}
