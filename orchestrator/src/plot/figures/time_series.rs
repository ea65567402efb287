//! The figures of panels against time: `formation_error` (the paper's Fig. 3),
//! `attitude_error`, `commands` and `rotor_speeds`.

use anyhow::Result;
use plotters::prelude::*;

use super::{Cx, uav_color, uav_entries};
use crate::plot::data::{RunData, q};
use crate::plot::draw::{
    Area, Panel, Swatch, draw_time_panel, fmt_num, header, legend, time_range,
};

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
        draw_time_panel(cx.png, area, panel)?;
    }
    Ok(())
}

/// `e_i = |h_i - F_i - n|` of every UAV in one panel, with the check's tolerance and window.
pub fn formation_error<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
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
    let t = time_range(&data.lines.t);
    if let Some((a, b)) = data.window.filter(|&(a, b)| a < t.end && b > t.start) {
        entries.push((
            format!("check [{}, {}] s", fmt_num(a), fmt_num(b)),
            Swatch::Patch(RGBColor(120, 120, 120)),
        ));
    }
    let plot = legend(&body, &entries)?;
    let mut panel = Panel::new(
        &data.lines.t,
        "e_i (m)",
        (1..=data.uavs)
            .map(|i| (data.lines.uav(i, q::E), uav_color(i)))
            .collect(),
    );
    panel.x_desc = true;
    panel.log_allowed = true;
    panel.hline = data.tolerance;
    panel.band = data.window;
    draw_time_panel(cx.png, &plot, &panel)
}

/// One panel per quantity `first, first + 1, ...`, one line per UAV in each.
fn per_uav_panels<'a>(data: &'a RunData, first: usize, names: &[&str]) -> Vec<Panel<'a>> {
    let n = names.len();
    names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let mut p = Panel::new(
                &data.lines.t,
                *name,
                (1..=data.uavs)
                    .map(|i| (data.lines.uav(i, first + k), uav_color(i)))
                    .collect(),
            );
            p.x_desc = k + 1 == n;
            p
        })
        .collect()
}

/// The attitude errors, one panel per angle.
pub fn attitude_error<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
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

/// The four commands, one panel each.
pub fn commands<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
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

/// One panel per rotor.
pub fn rotor_speeds<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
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
