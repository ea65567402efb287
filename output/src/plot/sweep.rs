//! The figure of `quadswarm bench --sweep`: the wall time per UAV-tick against the swarm's
//! size, one line per graph and wait strategy, flat where a tick's cost is linear in N.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::prelude::*;

/// One swarm of the sweep, as the figure draws it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint<'a> {
    pub graph: &'a str,
    pub wait: &'a str,
    pub uavs: usize,
    pub us_per_uav_tick: f64,
}

/// The colours of the wait strategies, in the order they first appear.
const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

/// The distinct values of `key` over `points`, in the order they first appear.
fn in_order<'a>(
    points: &[SweepPoint<'a>],
    key: impl Fn(&SweepPoint<'a>) -> &'a str,
) -> Vec<&'a str> {
    let mut seen: Vec<&str> = Vec::new();
    for p in points {
        let k = key(p);
        if !seen.contains(&k) {
            seen.push(k);
        }
    }
    seen
}

/// Draws the sweep into the PNG at `path`. A wait strategy keeps its colour on every graph;
/// the graphs after the first are drawn half-transparent.
pub fn draw_sweep(points: &[SweepPoint], path: &Path) -> Result<()> {
    super::register_font()?;
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let n_max = points.iter().map(|r| r.uavs).max().unwrap_or(1) as f64;
    let y_max = points.iter().map(|r| r.us_per_uav_tick).fold(1.0, f64::max) * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "quadswarm bench --sweep: wall time per UAV-tick against swarm size",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n_max * 1.05, 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("UAVs (2N + 1 role processes)")
        .y_desc("us per UAV-tick")
        .label_style(("sans-serif", 14))
        .draw()?;
    let graphs = in_order(points, |p| p.graph);
    for (w, colour) in in_order(points, |p| p.wait)
        .iter()
        .zip(COLOURS.iter().cycle())
    {
        for (k, g) in graphs.iter().enumerate() {
            let pts: Vec<(f64, f64)> = points
                .iter()
                .filter(|r| r.graph == *g && r.wait == *w)
                .map(|r| (r.uavs as f64, r.us_per_uav_tick))
                .collect();
            let style = if k > 0 {
                colour.mix(0.5).stroke_width(2)
            } else {
                colour.stroke_width(2)
            };
            chart
                .draw_series(LineSeries::new(pts.clone(), style))?
                .label(format!("{g}, --wait {w}"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_wait_keeps_its_colour_on_every_graph() {
        let p = |graph, wait, uavs, us| SweepPoint {
            graph,
            wait,
            uavs,
            us_per_uav_tick: us,
        };
        let points = [
            p("ring", "auto", 5, 20.0),
            p("ring", "block", 5, 40.0),
            p("ring", "auto", 10, 22.0),
            p("random", "auto", 5, 25.0),
            p("random", "block", 5, 45.0),
        ];
        assert_eq!(in_order(&points, |p| p.graph), ["ring", "random"]);
        assert_eq!(in_order(&points, |p| p.wait), ["auto", "block"]);
        let dir = std::env::temp_dir().join(format!("qs-sweep-figure-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a folder");
        let path = dir.join("sweep.png");
        draw_sweep(&points, &path).expect("drawn");
        let img = image::open(&path).expect("a PNG").to_rgb8();
        assert_eq!((img.width(), img.height()), (900, 560));
        // The first wait's markers are drawn in its colour, opaque.
        let blue = img.pixels().filter(|px| px.0 == [31, 119, 180]).count();
        let red = img.pixels().filter(|px| px.0 == [214, 39, 40]).count();
        assert!(blue > 50 && red > 50, "{blue} blue and {red} red pixels");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
