//! The figure of a what-if: each signal of the role, as replayed with the changed settings and
//! as recorded, against time.
//!
//! One panel per signal, two columns, drawn with the plots' toolkit ([`super::draw`]): the
//! what-if solid, the recording dashed over it (so where they agree both still show), each panel
//! captioned with the largest difference between them. Missing values (a tick without the
//! message) are gaps, as in the run's figures.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

use super::draw::{Area, Look, Panel, Swatch, draw_time_panel, fmt_num, header, legend, palette};

/// The figure's file name in its folder.
pub const FILE: &str = "whatif.png";

/// The figure's width (px).
const WIDTH: u32 = 1600;

/// Panels side by side.
const COLUMNS: usize = 2;

/// The height of the title and status line (px), and of a row of panels.
const HEADER: u32 = 100;
const ROW: u32 = 330;

/// The status line: what the figure cannot show.
const STATUS: &str = "open loop: the recorded inputs did not react to the change";

/// The what-if's line: solid, with circles.
fn whatif_look() -> Look {
    Look::nth(1, palette(1))
}

/// The recording's line: long dashes, with triangles, in a second colour.
fn recorded_look() -> Look {
    Look::nth(2, palette(2))
}

/// One signal's panel: its name, unit and two lines against the figure's time (NaN where a
/// tick lacks the message).
pub struct WhatIfSignal<'a> {
    pub name: &'a str,
    pub unit: &'a str,
    pub replayed: &'a [f64],
    pub recorded: &'a [f64],
}

/// `(rows, columns)` of the panels of `n` signals.
fn grid(n: usize) -> (usize, usize) {
    let cols = n.clamp(1, COLUMNS);
    (n.div_ceil(cols).max(1), cols)
}

/// The largest `|replayed - recorded|` over the ticks where both are known, and its time.
fn largest_difference(t: &[f64], a: &[f64], b: &[f64]) -> Option<(f64, f64)> {
    t.iter()
        .zip(a.iter().zip(b))
        .map(|(&t, (&a, &b))| ((a - b).abs(), t))
        .filter(|(d, _)| d.is_finite())
        .max_by(|x, y| x.0.total_cmp(&y.0))
}

/// Draws the panels of `lines` against `t` into `<dir>/whatif.png`; the files written.
pub fn draw_whatif(
    dir: &Path,
    title: &str,
    t: &[f64],
    lines: &[WhatIfSignal],
) -> Result<Vec<PathBuf>> {
    super::register_font()?;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the folder {}", dir.display()))?;
    let png = dir.join(FILE);
    let (rows, _) = grid(lines.len());
    let size = (WIDTH, HEADER + ROW * rows as u32);
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        panels(&root, title, t, lines).with_context(|| format!("cannot draw {}", png.display()))?;
        root.present()
            .with_context(|| format!("cannot write {}", png.display()))?;
    }
    Ok(vec![png])
}

/// The header, the legend, and a panel per signal in a grid.
fn panels<DB>(root: &Area<DB>, title: &str, t: &[f64], lines: &[WhatIfSignal]) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (mine, theirs) = (whatif_look(), recorded_look());
    let body = header(root, title, STATUS)?;
    let plots = legend(
        &body,
        &[
            ("what-if".to_owned(), Swatch::Look(mine)),
            ("recorded".to_owned(), Swatch::Look(theirs)),
        ],
    )?;
    let (rows, cols) = grid(lines.len());
    let areas = plots.split_evenly((rows, cols));
    for (k, (area, l)) in areas.iter().zip(lines).enumerate() {
        let mut p = Panel::new(
            t,
            format!("{} ({})", l.name, l.unit),
            vec![(l.replayed, mine), (l.recorded, theirs)],
        );
        // The time axis named under the lowest panel of each column.
        p.x_desc = k + cols >= lines.len();
        p.caption = Some(match largest_difference(t, l.replayed, l.recorded) {
            Some((0.0, _)) => "what-if = recorded wherever both are known".to_owned(),
            Some((d, at)) => format!(
                "largest |what-if − recorded| {} {} at t = {} s",
                fmt_num(d),
                l.unit,
                fmt_num(at)
            ),
            None => "no tick with both a what-if and a recorded value".to_owned(),
        });
        draw_time_panel(true, area, &p)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figure_draws_both_lines_of_every_signal() {
        let t: Vec<f64> = (0..2000).map(|k| f64::from(k) * 0.01).collect();
        let wave = |a: f64, w: f64| -> Vec<f64> { t.iter().map(|t| a * (w * t).sin()).collect() };
        let (mut x_new, x_old) = (wave(1.0, 1.0), wave(0.8, 1.0));
        // Ticks without the message, and a what-if that stopped early.
        x_new[500..520].fill(f64::NAN);
        x_new[1900..].fill(f64::NAN);
        let same = wave(2.0, 0.3);
        let missing = vec![f64::NAN; t.len()];
        let lines = [
            WhatIfSignal {
                name: "x",
                unit: "m",
                replayed: &x_new,
                recorded: &x_old,
            },
            WhatIfSignal {
                name: "psi",
                unit: "rad",
                replayed: &same,
                recorded: &same,
            },
            WhatIfSignal {
                name: "thrust U_s",
                unit: "m/s^2",
                replayed: &missing,
                recorded: &x_old,
            },
        ];
        let dir = std::env::temp_dir().join(format!("qs-whatif-figure-{}", std::process::id()));
        let written = draw_whatif(&dir, "What-if, open loop: test", &t, &lines).expect("drawn");
        assert_eq!(written, vec![dir.join(FILE)]);
        let img = image::open(&written[0]).expect("a PNG").to_rgb8();
        assert_eq!(img.width(), WIDTH);
        assert_eq!(img.height(), HEADER + 2 * ROW);
        // Both lines in the panels (left of the legend strip, below the header).
        let count = |c: RGBColor| {
            img.enumerate_pixels()
                .filter(|(x, y, _)| *x < 2 * WIDTH / 3 && *y > HEADER)
                .filter(|(_, _, p)| p.0 == [c.0, c.1, c.2])
                .count()
        };
        let (mine, theirs) = (count(whatif_look().color), count(recorded_look().color));
        assert!(mine > 500 && theirs > 500, "{mine} and {theirs} pixels");
        let _ = std::fs::remove_dir_all(&dir);

        assert_eq!(grid(7), (4, 2));
        assert_eq!(grid(1), (1, 1));
        assert_eq!(grid(0), (1, 1));
        assert_eq!(
            largest_difference(&[0.0, 1.0, 2.0], &[1.0, 5.0, f64::NAN], &[1.0, 2.0, 9.0]),
            Some((3.0, 1.0))
        );
    }
}
