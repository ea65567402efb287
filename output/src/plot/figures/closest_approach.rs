//! `closest_approach`: the normalised separation of the closest two collision envelopes
//! (`[safety]`) at each recorded tick, against the line at 1 where they touch.
//!
//! The values are reduced as every line is (`plot::decimate`: each bucket keeps its minimum),
//! so a dip of one recorded tick is still drawn. A dip between two recorded ticks is not in
//! the rows, so a red dot marks the least separation over every tick, from `summary.json`,
//! and the legend gives its pair and time.
//!
//! The y axis is linear, from just below the nearest approach (or the line at 1, whichever is
//! lower) to at most [`REACH`] times it: a swarm that keeps between 1.1 and 3 fills the panel,
//! and the far values of a start spread out or of a diverged run are cut off (the panel says
//! so).

use std::ops::Range;

use anyhow::Result;
use plotters::prelude::*;

use super::Cx;
use crate::plot::data::RunData;
use crate::plot::draw::{
    Area, Look, MARK, Panel, Swatch, draw_time_panel, fmt_num, header, legend,
};

/// The envelopes touch at this normalised separation; below it they overlap.
pub const TOUCHING: f64 = 1.0;

/// The y axis reaches at most this many times the nearest approach (or [`TOUCHING`]).
pub const REACH: f64 = 4.0;

/// The colour of the closest pair's line: no UAV's, since the pair changes.
const LINE: RGBColor = RGBColor(40, 40, 40);

/// The y axis of `separation`: from a little below its least value (or [`TOUCHING`]) to a
/// little above its largest, but at most [`REACH`] times its least (or [`TOUCHING`]); `None`
/// without a finite value.
pub fn axis(separation: &[f64]) -> Option<Range<f64>> {
    let finite = separation.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold(None, |acc: Option<(f64, f64)>, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })?;
    let bottom = lo.min(TOUCHING);
    let top = hi.max(TOUCHING).min(REACH * lo.max(TOUCHING));
    let pad = (0.05 * (top - bottom)).max(0.02);
    Some((bottom - pad).max(0.0)..top + pad)
}

/// The panel of `data`'s closest approach; `None` when there is none to draw (one UAV, or a
/// CSV written before the column).
pub fn panel(data: &RunData) -> Option<Panel<'_>> {
    let y = axis(&data.lines.closest)?;
    let look = Look {
        dash: &[],
        ..Look::nth(1, LINE)
    };
    let mut p = Panel::new(
        &data.lines.t,
        "normalised separation of the closest pair",
        vec![(data.lines.closest.as_slice(), look)],
    );
    p.x = Some(data.time_axis());
    p.x_desc = true;
    p.hline = Some(TOUCHING);
    p.y = Some(y);
    p.mark = data.least.map(|l| (l.t, l.separation));
    Some(p)
}

pub fn draw<DB>(cx: &Cx, root: &Area<DB>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let data = cx.data;
    let body = header(
        root,
        &format!(
            "{}: closest approach of two collision envelopes (below 1 they overlap)",
            data.scenario
        ),
        &data.status,
    )?;
    let Some(panel) = panel(data) else {
        anyhow::bail!("the run has no closest approach to draw");
    };
    let mut entries = vec![
        ("closest pair".to_owned(), Swatch::Look(panel.series[0].1)),
        ("1: envelopes touch".to_owned(), Swatch::Dashed(BLACK)),
    ];
    if let Some(l) = data.least {
        entries.push((
            format!(
                "least of all ticks: {} (UAVs {}, {}; {} s)",
                fmt_num(l.separation),
                l.pair[0],
                l.pair[1],
                fmt_num(l.t)
            ),
            Swatch::Dot(MARK),
        ));
    }
    let plot = legend(&body, &entries)?;
    draw_time_panel(cx.png, &plot, &panel)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::columns::{LEADING, PER_UAV, width};
    use crate::plot::decimate::{BUCKETS, Decimator};

    /// Two UAVs' rows whose closest separation swings between 1.5 and 2.5, with a single row
    /// at 0.93 (an overlap of one recorded tick) among 100 000.
    fn rows() -> Decimator {
        let mut d = Decimator::new(width(2));
        let mut row = vec![0.0; width(2)];
        let sep = LEADING.len() + 2 * PER_UAV.len();
        for k in 0..100_000 {
            row[0] = k as f64 * 0.01;
            row[sep] = if k == 61_337 {
                0.93
            } else {
                2.0 + 0.5 * (k as f64 * 1e-3).sin()
            };
            (row[sep + 1], row[sep + 2]) = (1.0, 2.0);
            d.push(&row);
        }
        d
    }

    #[test]
    fn a_dip_of_one_tick_survives_the_reduction_and_the_touching_line_is_drawn() {
        let d = rows();
        assert!(d.width() > 64, "reduced: {} rows a bucket", d.width());
        let dir = std::env::temp_dir().join("qs-closest-approach-no-such-run");
        let data = RunData::from_rows(&dir, 2, &d).expect("the data");
        let p = panel(&data).expect("a panel");
        let (line, _) = p.series[0];
        assert!(line.len() <= 2 * BUCKETS, "{} points", line.len());
        let least = line.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(least, 0.93);
        // The dip stays at its time: its bucket's first row is within a bucket of it.
        let k = line.iter().position(|&v| v == 0.93).expect("the dip");
        assert!(
            (p.t[k] - 613.37).abs() <= d.width() as f64 * 0.01,
            "{}",
            p.t[k]
        );
        assert_eq!(p.hline, Some(TOUCHING));
        // 0.93 .. 2.5 and a twentieth of that either side: every value and the touching line.
        let y = p.y.clone().expect("a fixed axis");
        let pad = 0.05 * (2.5 - 0.93);
        assert!((y.start - (0.93 - pad)).abs() < 1e-6, "{y:?}");
        assert!((y.end - (2.5 + pad)).abs() < 1e-6, "{y:?}");
    }

    #[test]
    fn the_axis_keeps_the_near_values_readable() {
        let near = |got: Option<Range<f64>>, want: Range<f64>| {
            let got = got.expect("an axis");
            assert!(
                (got.start - want.start).abs() < 1e-9 && (got.end - want.end).abs() < 1e-9,
                "{got:?}, not {want:?}"
            );
        };
        // A swarm between 1.1 and 3: all of it, with the touching line.
        near(axis(&[1.1, 3.0, 2.0]), 0.9..3.1);
        // Far values (a start spread out, a run that diverged) are cut at 4 x the least ...
        near(axis(&[40.0, 1.5, f64::NAN, 1e12]), 0.75..6.25);
        // ... or at 4 when they overlap, never below 0.
        near(axis(&[0.2, 30.0]), 0.01..4.19);
        near(axis(&[0.01, 30.0]), 0.0..4.1995);
        near(axis(&[0.5, 0.7]), 0.475..1.025);
        near(axis(&[1.0]), 0.98..1.02);
        // One UAV: nothing to draw.
        assert_eq!(axis(&[f64::INFINITY, f64::INFINITY]), None);
        assert_eq!(axis(&[]), None);
    }
}
