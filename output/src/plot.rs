//! Figures of a run, from its output folder: PNG and SVG files in `<out>/plots/`.
//!
//! [`plot_run`] reads `timeseries.csv` (the number of UAVs comes from its header) and, if
//! present, `summary.json` (scenario name, outcome, check window and tolerance); during a run,
//! [`FigureRecorder`] takes the same rows from the frames, so a run draws its figures without
//! a CSV. Either way the rows are reduced as they come ([`decimate`]), so memory stays flat
//! however long the run. The figures:
//!
//! - `trajectories`: the 3-D paths of all UAVs and of the leader's `n(t)` (the paper's Fig. 2),
//!   with start and end markers;
//! - `formation`: the UAVs' x-y positions at about six times, each snapshot's polygon closed in
//!   UAV order, with the leader's point; beside it each snapshot relative to the leader, against
//!   the desired formation `F_i = h_i - n - e_i`;
//! - `formation_error`: `e_i = |h_i - F_i - n|` against time (Fig. 3), on a log axis when it
//!   spans more than two decades, with the check's tolerance and window;
//! - `formation_error_xyz`: the same error per axis, signed;
//! - `attitude_error`: `eps_phi`, `eps_theta`, `eps_psi`;
//! - `commands`: `U_s`, `U_p`, `U_q`, `U_r`, a column of panels per UAV;
//! - `rotor_speeds`: a panel per UAV with its four rotors;
//! - `closest_approach`: the normalised separation of the closest two collision envelopes at
//!   each recorded tick, against the line at 1 where they touch, with the least of every tick
//!   from `summary.json` (only with two UAVs or more, and from a CSV that has the column);
//! - with `[links]`, `links` ([`links`]): when each edge carried and how old the received data
//!   was, from every tick, so only a run draws it (the CSV has the recorded rows only).
//!
//! Lines of different UAVs differ in colour, dash pattern and marker (staggered in time), so
//! UAVs with equal errors (a symmetric formation) are all seen; noise is drawn as its
//! translucent band (`draw::Stroke`), so that bands mix where they overlap.
//!
//! Each line is cut to at most about [`MAX_POINTS`] points (keeping each bucket's minimum and
//! maximum, so peaks survive) and split where a value is NaN or infinite. When 1 % of a linear
//! panel's values (a start-up spike) would squash the rest into a tenth of its height, the axis
//! covers the bulk and the panel says so, with the full range. Text uses the embedded DejaVu Sans
//! (`output/assets/`), so no system font is needed.

pub mod data;
pub mod decimate;
pub mod draw;
mod figures;
pub mod links;
pub mod sweep;
pub mod whatif;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use plotters::style::FontStyle;

use data::RunData;
use decimate::Decimator;
use quadswarm::Scenario;

use crate::frame::SwarmFrame;
use crate::monitor::SwarmMonitor;
use draw::FONT;
use figures::{Cx, Figure};

/// The plots' colour of UAV `i` (1-based), so that the 3-D view of `run.mcap` matches them.
pub fn palette_rgb(i: usize) -> (u8, u8, u8) {
    let c = draw::palette(i);
    (c.0, c.1, c.2)
}

/// At most about this many points per line.
pub const MAX_POINTS: usize = 4000;

/// The figures [`plot_run`] writes, as file names without extension; each is written as
/// `<name>.png` and `<name>.svg` (`closest_approach` only where there is one: two UAVs or
/// more, and from a CSV, one that has its column).
pub const FIGURES: [&str; 8] = [
    "trajectories",
    "formation",
    "formation_error",
    "formation_error_xyz",
    "attitude_error",
    "commands",
    "rotor_speeds",
    "closest_approach",
];

/// DejaVu Sans, under the Bitstream Vera licence (`assets/DejaVuSans-LICENSE.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters, once.
pub fn register_font() -> Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS)
            .map_err(|_| "the embedded DejaVu Sans is not a usable font".to_owned())
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Writes the figures of the run in `out_dir` (from its `timeseries.csv`) into
/// `<out_dir>/plots/` and returns the files written (PNG then SVG for each of [`FIGURES`]
/// that the run has).
pub fn plot_run(out_dir: &Path) -> Result<Vec<PathBuf>> {
    write_figures(&RunData::load(out_dir)?, out_dir)
}

/// Collects the figures' data of a run from its frames, at the kept ticks of
/// `timeseries.csv`, in bounded memory.
pub struct FigureRecorder {
    every: u64,
    uavs: usize,
    rows: Decimator,
    row: Vec<f64>,
    /// With `[links]`: `links.png`, from every tick.
    links: Option<links::LinkFigure>,
    name: String,
}

impl FigureRecorder {
    pub fn new(scenario: &Scenario) -> Self {
        let width = crate::columns::width(scenario.uavs());
        Self {
            every: scenario.spec.output.every,
            uavs: scenario.uavs(),
            rows: Decimator::new(width),
            row: Vec::with_capacity(width),
            links: links::LinkFigure::new(scenario),
            name: scenario.spec.name.clone(),
        }
    }

    pub fn record(&mut self, frame: &SwarmFrame, monitor: &SwarmMonitor) {
        if let Some(l) = &mut self.links {
            l.record(frame);
        }
        if frame.tick.is_multiple_of(self.every) {
            crate::columns::row(frame, monitor, &mut self.row);
            self.rows.push(&self.row);
        }
    }

    /// The rows taken so far, reduced.
    pub fn rows(&self) -> &Decimator {
        &self.rows
    }

    /// Draws the figures into `<out_dir>/plots/`, with the outcome from
    /// `<out_dir>/summary.json`; the files written, none if no tick was recorded.
    pub fn draw(&self, out_dir: &Path) -> Result<Vec<PathBuf>> {
        if self.rows.rows() == 0 {
            return Ok(Vec::new());
        }
        let mut written = write_figures(
            &RunData::from_rows(out_dir, self.uavs, &self.rows)?,
            out_dir,
        )?;
        if let Some(l) = &self.links {
            written.extend(l.draw(out_dir, &format!("Links: {}", self.name))?);
        }
        Ok(written)
    }
}

/// Writes the figures of `data` into `<out_dir>/plots/`.
fn write_figures(data: &RunData, out_dir: &Path) -> Result<Vec<PathBuf>> {
    register_font()?;
    let dir = out_dir.join("plots");
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create the folder {}", dir.display()))?;
    // One thread per figure: they only share the (read-only) data.
    let dir_ref = dir.as_path();
    let results: Vec<Result<Vec<PathBuf>>> = std::thread::scope(|s| {
        let handles: Vec<_> = Figure::ALL
            .iter()
            .filter(|fig| fig.drawable(data))
            .map(|&fig| (fig, s.spawn(move || render(fig, data, dir_ref))))
            .collect();
        handles
            .into_iter()
            .map(|(fig, h)| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow!("drawing {} panicked", fig.stem())))
            })
            .collect()
    });
    let mut written = Vec::with_capacity(2 * FIGURES.len());
    for r in results {
        written.extend(r?);
    }
    Ok(written)
}

/// Draws one figure as PNG and as SVG.
fn render(fig: Figure, data: &RunData, dir: &Path) -> Result<Vec<PathBuf>> {
    let png = dir.join(format!("{}.png", fig.stem()));
    let svg = dir.join(format!("{}.svg", fig.stem()));
    {
        let root = BitMapBackend::new(&png, fig.size(data.uavs)).into_drawing_area();
        fig.draw(&Cx { data, png: true }, &root)
            .with_context(|| format!("cannot draw {}", png.display()))?;
        root.present()
            .with_context(|| format!("cannot write {}", png.display()))?;
    }
    {
        let root = SVGBackend::new(&svg, fig.size(data.uavs)).into_drawing_area();
        fig.draw(&Cx { data, png: false }, &root)
            .with_context(|| format!("cannot draw {}", svg.display()))?;
        root.present()
            .with_context(|| format!("cannot write {}", svg.display()))?;
    }
    Ok(vec![png, svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figure_list_matches_what_is_drawn() {
        let stems: Vec<&str> = Figure::ALL.iter().map(|f| f.stem()).collect();
        assert_eq!(stems, FIGURES);
    }
}
