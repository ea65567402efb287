//! `quadswarm bench --sweep 5,10,20 [--waits auto,block,spin]`: the bench over generated
//! swarms of growing size, on a ring and on a random connected graph, with each wait strategy
//! in turn, as a table and a figure: how the cost of a tick grows with N and with the edges.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use quadswarm::Scenario;
use quadswarm::generate::{GenerateSpec, GraphKind, generate};
use serde::Serialize;

use quadswarm_runtime::transport::WaitStrategy;

use super::{BenchOptions, bench};
use crate::plot::sweep::{SweepPoint, draw_sweep};

/// One swarm of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub graph: String,
    pub uavs: usize,
    pub wait: String,
    pub processes: usize,
    pub edges: usize,
    /// Starting the processes, until every one had joined.
    pub startup_s: f64,
    pub ticks_per_s: f64,
    /// Wall time per tick over the UAVs: flat if a tick's cost is linear in N.
    pub us_per_uav_tick: f64,
    pub tick_p50_us: f64,
    pub tick_p99_us: f64,
    /// Median tick over the role processes: flat if the cost is linear in N.
    pub p50_us_per_process: f64,
    pub switches_per_tick: f64,
    pub identical_to_inproc: bool,
}

/// The graphs of the sweep.
const GRAPHS: [GraphKind; 2] = [GraphKind::Ring, GraphKind::Random];

/// Benches every size in `sizes` on every graph of [`GRAPHS`] with every strategy of `waits`
/// (one after the other for each swarm, so that a noisy minute hits them alike), `opts.ticks`
/// ticks each; scenarios, logs, `sweep.md`, `sweep.json` and `sweep.png` go into `out`.
pub fn sweep(
    sizes: &[usize],
    waits: &[WaitStrategy],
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
            for &wait in waits {
                let opts = BenchOptions {
                    ticks: opts.ticks,
                    wait,
                    pingpong_rounds: opts.pingpong_rounds,
                    hops: opts.hops,
                    interrupted: opts.interrupted.clone(),
                    deploy: None,
                    pin_by_cut: opts.pin_by_cut,
                };
                let r = bench(&scenario, &file, &dir, &opts, false)
                    .with_context(|| format!("bench of {} --wait {wait}", file.display()))?;
                let row = SweepRow {
                    graph: graph.to_string(),
                    uavs,
                    wait: wait.to_string(),
                    processes: r.processes,
                    edges: scenario.graph.edge_count(),
                    startup_s: r.startup_s,
                    ticks_per_s: r.ticks_per_s,
                    us_per_uav_tick: r.us_per_uav_tick,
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
        "| graph | UAVs | wait | processes | edges | start-up (s) | ticks/s | us per UAV-tick | tick p50 (us) | tick p99 (us) | p50 per process (us) | switches/tick | identical |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.2} | {:.0} | {:.1} | {:.1} | {:.1} | {:.2} | {:.1} | {} |",
            r.graph,
            r.uavs,
            r.wait,
            r.processes,
            r.edges,
            r.startup_s,
            r.ticks_per_s,
            r.us_per_uav_tick,
            r.tick_p50_us,
            r.tick_p99_us,
            r.p50_us_per_process,
            r.switches_per_tick,
            if r.identical_to_inproc { "yes" } else { "NO" }
        );
    }
    s
}

/// The cost per UAV-tick against N, one line per graph and wait strategy.
fn figure(rows: &[SweepRow], path: &Path) -> Result<()> {
    let points: Vec<SweepPoint> = rows
        .iter()
        .map(|r| SweepPoint {
            graph: &r.graph,
            wait: &r.wait,
            uavs: r.uavs,
            us_per_uav_tick: r.us_per_uav_tick,
        })
        .collect();
    draw_sweep(&points, path)
}
