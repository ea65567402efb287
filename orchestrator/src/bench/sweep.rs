//! `quadswarm bench --sweep 5,10,20`: the bench over generated swarms of growing size, on a
//! ring and on a random connected graph, as a table and a figure: how the cost of a tick grows
//! with N and with the edges.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;
use quadswarm::Scenario;
use quadswarm::generate::{GenerateSpec, GraphKind, generate};
use serde::Serialize;

use super::{BenchOptions, bench};

/// One swarm of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub graph: String,
    pub uavs: usize,
    pub processes: usize,
    pub edges: usize,
    pub ticks_per_s: f64,
    pub tick_p50_us: f64,
    pub tick_p99_us: f64,
    /// Median tick over the role processes: flat if the cost is linear in N.
    pub p50_us_per_process: f64,
    pub switches_per_tick: f64,
    pub identical_to_inproc: bool,
}

/// The graphs of the sweep.
const GRAPHS: [GraphKind; 2] = [GraphKind::Ring, GraphKind::Random];

/// Benches every size in `sizes` on every graph of [`GRAPHS`], `opts.ticks` ticks each;
/// scenarios, logs, `sweep.md`, `sweep.json` and `sweep.png` go into `out`.
pub fn sweep(
    sizes: &[usize],
    out: &Path,
    opts: &BenchOptions,
    mut progress: impl FnMut(&SweepRow),
) -> Result<Vec<SweepRow>> {
    let mut rows = Vec::new();
    for &graph in &GRAPHS {
        for &uavs in sizes {
            let spec = GenerateSpec {
                uavs,
                graph,
                // Long enough for the ticks, and for the check's window.
                duration: (opts.ticks as f64 * 0.001).max(10.0) + 1.0,
                ..GenerateSpec::default()
            };
            let text = generate(&spec).with_context(|| spec.command_line())?;
            let dir = out.join(format!("{graph}{uavs}"));
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let file = dir.join("scenario.toml");
            std::fs::write(&file, text)
                .with_context(|| format!("cannot write {}", file.display()))?;
            let scenario = Scenario::load(&file)?;
            let file = std::fs::canonicalize(&file).unwrap_or(file);
            let r = bench(&scenario, &file, &dir, opts, false)
                .with_context(|| format!("bench of {}", file.display()))?;
            let row = SweepRow {
                graph: graph.to_string(),
                uavs,
                processes: r.processes,
                edges: scenario.graph.edge_count(),
                ticks_per_s: r.ticks_per_s,
                tick_p50_us: r.tick.p50_us,
                tick_p99_us: r.tick.p99_us,
                p50_us_per_process: r.tick.p50_us / r.processes as f64,
                switches_per_tick: r.total_switches_per_tick,
                identical_to_inproc: r.identical_to_inproc,
            };
            progress(&row);
            rows.push(row);
        }
    }
    let table = table(&rows);
    write(out.join("sweep.md"), &table)?;
    write(
        out.join("sweep.json"),
        &serde_json::to_string_pretty(&rows).context("sweep rows as JSON")?,
    )?;
    figure(&rows, &out.join("sweep.png"))?;
    Ok(rows)
}

fn write(path: PathBuf, text: &str) -> Result<()> {
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// The sweep as a Markdown table.
pub fn table(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "| graph | UAVs | processes | edges | ticks/s | tick p50 (us) | tick p99 (us) | p50 per process (us) | switches/tick | identical |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.0} | {:.1} | {:.1} | {:.2} | {:.1} | {} |",
            r.graph,
            r.uavs,
            r.processes,
            r.edges,
            r.ticks_per_s,
            r.tick_p50_us,
            r.tick_p99_us,
            r.p50_us_per_process,
            r.switches_per_tick,
            if r.identical_to_inproc { "yes" } else { "NO" }
        );
    }
    s
}

/// Median and p99 tick against N, one line per graph and quantile.
fn figure(rows: &[SweepRow], path: &Path) -> Result<()> {
    crate::plot::register_font()?;
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let n_max = rows.iter().map(|r| r.uavs).max().unwrap_or(1) as f64;
    let y_max = rows.iter().map(|r| r.tick_p99_us).fold(1.0, f64::max) * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "quadswarm bench --sweep: tick wall time against swarm size",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n_max * 1.05, 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("UAVs (2N + 1 role processes)")
        .y_desc("tick (us)")
        .label_style(("sans-serif", 14))
        .draw()?;
    let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];
    for (g, colour) in GRAPHS.iter().zip(colours) {
        let of: Vec<&SweepRow> = rows.iter().filter(|r| r.graph == g.to_string()).collect();
        for (q, dashed) in [("p50", false), ("p99", true)] {
            let pts: Vec<(f64, f64)> = of
                .iter()
                .map(|r| {
                    let y = if dashed { r.tick_p99_us } else { r.tick_p50_us };
                    (r.uavs as f64, y)
                })
                .collect();
            let style = if dashed {
                colour.mix(0.5).stroke_width(2)
            } else {
                colour.stroke_width(2)
            };
            chart
                .draw_series(LineSeries::new(pts.clone(), style))?
                .label(format!("{g} {q}"))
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
