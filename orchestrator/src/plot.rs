//! Figures of a run, from its output folder: PNG and SVG files in `<out>/plots/`.
//!
//! [`plot_run`] reads `timeseries.csv` (the number of UAVs comes from its header) and, if
//! present, `summary.json` (scenario name, outcome, check window and tolerance), and writes
//!
//! - `trajectories`: the 3-D paths of all UAVs and of the leader's `n(t)` (the paper's Fig. 2),
//!   with start and end markers;
//! - `formation`: the UAVs' x-y positions at about six times, each snapshot's polygon closed in
//!   UAV order, with the leader's point; beside it each snapshot relative to the leader, against
//!   the desired formation `F_i = h_i - n - e_i`;
//! - `formation_error`: `e_i = |h_i - F_i - n|` against time (Fig. 3), on a log axis when it
//!   spans more than two decades, with the check's tolerance and window;
//! - `attitude_error`: `eps_phi`, `eps_theta`, `eps_psi`;
//! - `commands`: `U_s`, `U_p`, `U_q`, `U_r`;
//! - `rotor_speeds`: one panel per rotor, one line per UAV.
//!
//! Each line is cut to at most about [`MAX_POINTS`] points (keeping each bucket's minimum and
//! maximum, so peaks survive) and split where a value is NaN or infinite. When 1 % of a linear
//! panel's values (a start-up spike) would squash the rest into a tenth of its height, the axis
//! covers the bulk and the panel says so, with the full range. Text uses the embedded DejaVu Sans
//! (`orchestrator/assets/`), so no system font is needed.

mod data;
mod draw;
mod figures;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use plotters::style::FontStyle;

use data::RunData;
use draw::FONT;
use figures::{Cx, Figure};

/// The plots' colour of UAV `i` (1-based), so that the 3-D view of `run.mcap` matches them.
pub(crate) fn palette_rgb(i: usize) -> (u8, u8, u8) {
    let c = draw::palette(i);
    (c.0, c.1, c.2)
}

/// At most about this many points per line.
pub const MAX_POINTS: usize = 4000;

/// The figures [`plot_run`] writes, as file names without extension; each is written as
/// `<name>.png` and `<name>.svg`.
pub const FIGURES: [&str; 6] = [
    "trajectories",
    "formation",
    "formation_error",
    "attitude_error",
    "commands",
    "rotor_speeds",
];

/// DejaVu Sans, under the Bitstream Vera licence (`assets/DejaVuSans-LICENSE.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters, once.
pub(crate) fn register_font() -> Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS)
            .map_err(|_| "the embedded DejaVu Sans is not a usable font".to_owned())
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Writes the figures of the run in `out_dir` into `<out_dir>/plots/` and returns the files
/// written (PNG then SVG for each of [`FIGURES`]).
pub fn plot_run(out_dir: &Path) -> Result<Vec<PathBuf>> {
    let data = RunData::load(out_dir)?;
    register_font()?;
    let dir = out_dir.join("plots");
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create the folder {}", dir.display()))?;
    // One thread per figure: they only share the (read-only) data.
    let (data, dir_ref) = (&data, dir.as_path());
    let results: Vec<Result<Vec<PathBuf>>> = std::thread::scope(|s| {
        let handles: Vec<_> = Figure::ALL
            .iter()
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
        let root = BitMapBackend::new(&png, fig.size()).into_drawing_area();
        fig.draw(&Cx { data, png: true }, &root)
            .with_context(|| format!("cannot draw {}", png.display()))?;
        root.present()
            .with_context(|| format!("cannot write {}", png.display()))?;
    }
    {
        let root = SVGBackend::new(&svg, fig.size()).into_drawing_area();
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
