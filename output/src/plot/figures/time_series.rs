//! The figures of panels against time: `formation_error` and `formation_error_xyz` (the
//! paper's Fig. 3), `attitude_error`, `commands` and `rotor_speeds`. Lines of different UAVs
//! differ in colour, dash and marker (`Look`), so that equal errors of symmetric UAVs still show
//! every UAV; where a swarm's lines are bands of noise (commands, rotor speeds) each UAV gets
//! its own panel.

use anyhow::Result;
use plotters::prelude::*;

use super::{Cx, uav_entries, uav_look};
use crate::plot::data::{RunData, q};
use crate::plot::draw::{Area, Look, Panel, Swatch, draw_time_panel, fmt_num, header, legend};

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

/// A panel of `series` against the run's time, on the run's time axis.
fn time_panel<'a>(
    data: &'a RunData,
    y_desc: impl Into<String>,
    series: Vec<(&'a [f64], Look)>,
) -> Panel<'a> {
    let mut p = Panel::new(&data.lines.t, y_desc, series);
    p.x = Some(data.time_axis());
    p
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
    let t = data.time_axis();
    if let Some((a, b)) = data.window.filter(|&(a, b)| a < t.end && b > t.start) {
        entries.push((
            format!("check [{}, {}] s", fmt_num(a), fmt_num(b)),
            Swatch::Patch(RGBColor(120, 120, 120)),
        ));
    }
    let plot = legend(&body, &entries)?;
    let mut panel = time_panel(
        data,
        "e_i (m)",
        (1..=data.uavs)
            .map(|i| (data.lines.uav(i, q::E), uav_look(i)))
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
            let mut p = time_panel(
                data,
                *name,
                (1..=data.uavs)
                    .map(|i| (data.lines.uav(i, first + k), uav_look(i)))
                    .collect(),
            );
            p.x_desc = k + 1 == n;
            p
        })
        .collect()
}

/// The formation error per axis, `h_i − F_i − n` in x, y and z (the paper's Fig. 3).
pub fn formation_error_axes<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let mut panels = per_uav_panels(cx.data, q::EX, &["x (m)", "y (m)", "z (m)"]);
    for p in &mut panels {
        p.band = cx.data.window;
    }
    panels_figure(
        cx,
        root,
        &format!(
            "{}: formation error per axis h_i − F_i − n (Fig. 3)",
            cx.data.scenario
        ),
        (3, 1),
        &panels,
    )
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

/// At most this many UAVs side by side in the small multiples of `commands`.
pub const COMMAND_COLUMNS: usize = 6;

/// The grid of `commands`: (columns, blocks of four rows).
pub fn command_grid(uavs: usize) -> (usize, usize) {
    (
        uavs.clamp(1, COMMAND_COLUMNS),
        uavs.div_ceil(COMMAND_COLUMNS).max(1),
    )
}

/// The four commands of every UAV as small multiples: a column per UAV (wrapping after
/// [`COMMAND_COLUMNS`]), a row per command, one axis per command for all UAVs. Overlaid, the
/// commands of a swarm are bands of noise on top of each other.
pub fn commands<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    const NAMES: [&str; 4] = ["U_s (m/s²)", "U_p (rad/s²)", "U_q (rad/s²)", "U_r (rad/s²)"];
    let body = header(
        root,
        &format!("{}: commands U_s, U_p, U_q, U_r", data.scenario),
        &data.status,
    )?;
    let (cols, blocks) = command_grid(data.uavs);
    let areas = body.split_evenly((4 * blocks, cols));
    for i in 1..=data.uavs {
        let (block, col) = ((i - 1) / cols, (i - 1) % cols);
        for (k, name) in NAMES.iter().enumerate() {
            let mut p = time_panel(
                data,
                if col == 0 { *name } else { "" },
                // Alone in its panel, the line needs no dash (on noise, dashes are stripes).
                vec![(
                    data.lines.uav(i, q::US + k),
                    Look {
                        dash: &[],
                        ..uav_look(i)
                    },
                )],
            );
            p.shared = (1..=data.uavs)
                .map(|j| data.lines.uav(j, q::US + k))
                .collect();
            p.x_desc = k == 3;
            if k == 0 {
                p.caption = Some(format!("UAV {i}"));
            }
            draw_time_panel(cx.png, &areas[(4 * block + k) * cols + col], &p)?;
        }
    }
    Ok(())
}

/// The grid of `rotor_speeds`: (columns, rows), about square.
pub fn rotor_grid(uavs: usize) -> (usize, usize) {
    let cols = (uavs.max(1) as f64).sqrt().ceil() as usize;
    (cols, uavs.max(1).div_ceil(cols))
}

/// The rotors' colours, apart from the UAVs' (rotors 1 and 3 turn one way, 2 and 4 the other).
const ROTOR_COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
];

/// One panel per UAV with its four rotor speeds, one axis for all.
pub fn rotor_speeds<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let body = header(
        root,
        &format!("{}: rotor speeds", data.scenario),
        &data.status,
    )?;
    let rotor_look = |r: usize| Look::nth(r, ROTOR_COLORS[r - 1]);
    let entries: Vec<(String, Swatch)> = (1..=4)
        .map(|r| (format!("rotor {r}"), Swatch::Look(rotor_look(r))))
        .collect();
    let plots = legend(&body, &entries)?;
    let (cols, rows) = rotor_grid(data.uavs);
    let areas = plots.split_evenly((rows, cols));
    let all: Vec<&[f64]> = (1..=data.uavs)
        .flat_map(|i| (0..4).map(move |r| (i, r)))
        .map(|(i, r)| data.lines.uav(i, q::W1 + r))
        .collect();
    for (i, area) in (1..=data.uavs).zip(&areas) {
        let mut p = time_panel(
            data,
            if (i - 1) % cols == 0 {
                "ω (rad/s)"
            } else {
                ""
            },
            (1..=4)
                .map(|r| (data.lines.uav(i, q::W1 + r - 1), rotor_look(r)))
                .collect(),
        );
        p.shared = all.clone();
        p.caption = Some(format!("UAV {i}"));
        p.x_desc = (i - 1) / cols + 1 == rows || i + cols > data.uavs;
        draw_time_panel(cx.png, area, &p)?;
    }
    Ok(())
}
