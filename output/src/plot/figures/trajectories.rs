//! `trajectories`: the 3-D paths of all UAVs and of the leader's `n(t)` (the paper's Fig. 2).

use anyhow::Result;
use plotters::prelude::*;

use super::{Cx, LEADER, uav_color};
use crate::plot::MAX_POINTS;
use crate::plot::data::q;
use crate::plot::draw::{
    Area, FONT, Stroke, Swatch, axis_names_3d, extent, header, legend, linear_range, path3,
    tick_fmt,
};

/// The 3-D paths of the UAVs and the leader, with start and end markers.
pub fn draw<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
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
    // Paths in 3-D rarely lie on top of each other: colour alone, as drawn.
    let mut entries: Vec<(String, Swatch)> = (1..=data.uavs)
        .map(|i| (format!("UAV {i}"), Swatch::Line(uav_color(i))))
        .collect();
    entries.push(("leader n(t)".to_owned(), Swatch::Line(LEADER)));
    entries.push(("start".to_owned(), Swatch::Dot(RGBColor(90, 90, 90))));
    entries.push(("end".to_owned(), Swatch::Cross(RGBColor(90, 90, 90))));
    let plot = legend(&body, &entries)?;

    let uav_paths: Vec<_> = (1..=data.uavs)
        .map(|i| {
            path3(
                data.rows.uav(i, q::X),
                data.rows.uav(i, q::Y),
                data.rows.uav(i, q::Z),
                MAX_POINTS,
            )
        })
        .collect();
    let [nx, ny, nz] = &data.rows.leader;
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
            .map(|seg| Stroke::new(cx.png, seg.iter().map(swap).collect(), LEADER, 3)),
    )?;
    for (k, segs) in uav_paths.iter().enumerate() {
        let c = uav_color(k + 1);
        chart.draw_series(
            segs.iter()
                .map(|seg| Stroke::new(cx.png, seg.iter().map(swap).collect(), c, 2)),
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
