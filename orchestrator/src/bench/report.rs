//! The bench's report: one struct, printed as a table or written as JSON (`--json`).

use std::collections::BTreeMap;
use std::fmt;
use std::time::Duration;

use hdrhistogram::Histogram;
use quadswarm::Scenario;
use serde::Serialize;

use super::floor::FloorRow;
use super::{BenchOptions, ProcessRun};

/// Quantiles of a histogram of nanoseconds, in microseconds.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Quantiles {
    pub samples: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Quantiles {
    pub fn of(h: &Histogram<u64>) -> Self {
        let us = |ns: u64| ns as f64 / 1e3;
        Self {
            samples: h.len(),
            mean_us: h.mean() / 1e3,
            p50_us: us(h.value_at_quantile(0.5)),
            p90_us: us(h.value_at_quantile(0.9)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
        }
    }
}

/// One process's cost over the bench's ticks.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessCost {
    pub process: String,
    pub cpu_s: f64,
    pub user_s: f64,
    pub system_s: f64,
    pub cpu_us_per_tick: f64,
    pub voluntary_switches: u64,
    pub involuntary_switches: u64,
    pub switches_per_tick: f64,
}

/// The in-process floor: the math alone.
#[derive(Debug, Clone, Serialize)]
pub struct InprocFloor {
    pub wall_s: f64,
    pub ticks_per_s: f64,
    pub us_per_tick: f64,
    /// Process tick over in-process tick.
    pub ratio: f64,
}

/// Everything `quadswarm bench` measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub scenario: String,
    pub uavs: usize,
    /// Role processes (2N + 1); the orchestrator comes on top.
    pub processes: usize,
    pub ticks: u64,
    pub dt_s: f64,
    pub wait: String,
    /// Starting the processes, until every one had joined the swarm.
    pub startup_s: f64,
    pub wall_s: f64,
    pub ticks_per_s: f64,
    /// Wall time per tick over the UAVs: flat if a tick's cost is linear in N.
    pub us_per_uav_tick: f64,
    pub real_time_factor: f64,
    /// Wall time per tick at the orchestrator, each grant stride's shared out over its ticks.
    pub tick: Quantiles,
    /// Send to receive, per kind of hop (empty with `--no-hops`).
    pub hops: BTreeMap<String, Quantiles>,
    pub costs: Vec<ProcessCost>,
    pub total_cpu_us_per_tick: f64,
    pub total_switches_per_tick: f64,
    pub inproc: InprocFloor,
    /// The process run gave the in-process numbers bit for bit.
    pub identical_to_inproc: bool,
    /// The transport's ping-pong, per wait strategy (empty with `--rounds 0`).
    pub transport_floor: Vec<FloorRow>,
}

pub(super) fn build(
    scenario: &Scenario,
    opts: &BenchOptions,
    run: &ProcessRun,
    inproc_wall: Duration,
    identical: bool,
    floor: Vec<FloorRow>,
) -> BenchReport {
    let ticks = opts.ticks as f64;
    let wall = run.wall.as_secs_f64().max(1e-9);
    let per_tick = |x: f64| x / ticks;
    let costs: Vec<ProcessCost> = run
        .usage
        .iter()
        .map(|(name, u)| ProcessCost {
            process: name.clone(),
            cpu_s: u.cpu_s(),
            user_s: u.user_s,
            system_s: u.system_s,
            cpu_us_per_tick: per_tick(u.cpu_s() * 1e6),
            voluntary_switches: u.voluntary_switches,
            involuntary_switches: u.involuntary_switches,
            switches_per_tick: per_tick(u.switches() as f64),
        })
        .collect();
    let inproc_s = inproc_wall.as_secs_f64().max(1e-9);
    BenchReport {
        scenario: scenario.spec.name.clone(),
        uavs: scenario.uavs(),
        processes: 2 * scenario.uavs() + 1,
        ticks: opts.ticks,
        dt_s: scenario.dt(),
        wait: opts.wait.to_string(),
        startup_s: run.startup.as_secs_f64(),
        wall_s: wall,
        ticks_per_s: ticks / wall,
        us_per_uav_tick: wall * 1e6 / ticks / scenario.uavs() as f64,
        real_time_factor: ticks * scenario.dt() / wall,
        tick: Quantiles::of(&run.tick_ns),
        hops: run
            .hops
            .hops
            .iter()
            .map(|(hop, h)| (hop.key().to_string(), Quantiles::of(h)))
            .collect(),
        total_cpu_us_per_tick: costs.iter().map(|c| c.cpu_us_per_tick).sum(),
        total_switches_per_tick: costs.iter().map(|c| c.switches_per_tick).sum(),
        costs,
        inproc: InprocFloor {
            wall_s: inproc_s,
            ticks_per_s: ticks / inproc_s,
            us_per_tick: per_tick(inproc_s * 1e6),
            ratio: wall / inproc_s,
        },
        identical_to_inproc: identical,
        transport_floor: floor,
    }
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "bench `{}`: {} UAVs, {} role processes, {} ticks, --wait {}",
            self.scenario, self.uavs, self.processes, self.ticks, self.wait
        )?;
        writeln!(
            f,
            "  {:.0} ticks/s ({:.1}x real time, {:.2} us per UAV-tick), {:.3} s wall after {:.2} s \
             of start-up; identical to in process: {}",
            self.ticks_per_s,
            self.real_time_factor,
            self.us_per_uav_tick,
            self.wall_s,
            self.startup_s,
            if self.identical_to_inproc {
                "yes"
            } else {
                "NO"
            }
        )?;
        writeln!(
            f,
            "\n  {:<22} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "(us)", "mean", "p50", "p90", "p99", "p99.9", "max"
        )?;
        let row = |f: &mut fmt::Formatter<'_>, name: &str, q: &Quantiles| {
            writeln!(
                f,
                "  {:<22} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
                name, q.mean_us, q.p50_us, q.p90_us, q.p99_us, q.p999_us, q.max_us
            )
        };
        row(f, "tick", &self.tick)?;
        for (hop, q) in &self.hops {
            row(f, &format!("hop {hop}"), q)?;
        }
        writeln!(
            f,
            "\n  {:<14} {:>10} {:>10} {:>10} {:>12} {:>12}",
            "process", "cpu s", "user s", "sys s", "cpu us/tick", "switch/tick"
        )?;
        for c in &self.costs {
            writeln!(
                f,
                "  {:<14} {:>10.3} {:>10.3} {:>10.3} {:>12.1} {:>12.2}",
                c.process, c.cpu_s, c.user_s, c.system_s, c.cpu_us_per_tick, c.switches_per_tick
            )?;
        }
        writeln!(
            f,
            "  {:<14} {:>10} {:>10} {:>10} {:>12.1} {:>12.2}",
            "all", "", "", "", self.total_cpu_us_per_tick, self.total_switches_per_tick
        )?;
        writeln!(
            f,
            "\n  in process: {:.0} ticks/s ({:.2} us/tick); the process run takes {:.1}x as long",
            self.inproc.ticks_per_s, self.inproc.us_per_tick, self.inproc.ratio
        )?;
        for r in &self.transport_floor {
            let floor_us = r.hop_us * self.processes as f64 + self.inproc.us_per_tick;
            writeln!(
                f,
                "  transport floor, --wait {}: round trip p50 {:.2} us, p99 {:.2} us; one hop {:.2} us; \
                 {} processes x hop + math = {:.1} us/tick, the tick is {:.2}x that",
                r.wait,
                r.rtt_p50_us,
                r.rtt_p99_us,
                r.hop_us,
                self.processes,
                floor_us,
                self.tick.p50_us / floor_us.max(1e-9)
            )?;
        }
        Ok(())
    }
}
