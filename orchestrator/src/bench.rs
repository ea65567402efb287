//! `quadswarm bench`: what a tick costs over processes, and where the time goes.
//!
//! One bench runs the swarm over processes for K ticks with every output off and measures:
//! the ticks per second; the wall time of each tick at the orchestrator (a histogram); the
//! latency of each kind of hop, from the send stamps the messages carry
//! (`quadswarm_runtime::latency`); the CPU time and context switches of every process over the
//! K ticks. Then the same K ticks in process (the floor of the math alone) and a ping-pong
//! between two processes over the same iceoryx2 set-up (the floor of the transport). Both
//! runs are digested bit for bit, so the report also says whether the process run gave
//! exactly the in-process numbers.

mod digest;
mod floor;
mod report;
pub mod sweep;
pub mod usage;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use quadswarm::Scenario;
use quadswarm::wiring::ProcessId;
use quadswarm_runtime::latency::{self, HopLatencies};
use quadswarm_runtime::transport::WaitStrategy;

use crate::inproc::InProcessSwarm;
use crate::processes::{ProcessOptions, ProcessSwarm};
use crate::runtime::{FrameBuffers, SwarmRuntime};

pub use report::{BenchReport, Quantiles};
use usage::ProcUsage;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Ticks to run (at most the scenario's).
    pub ticks: u64,
    pub wait: WaitStrategy,
    /// Round trips of the transport floor (0: no floor).
    pub pingpong_rounds: u64,
    /// Hop latencies (costs a clock read per message received).
    pub hops: bool,
    /// Set by Ctrl-C: the run stops at its next look at the children, cleaning up.
    pub interrupted: Arc<AtomicBool>,
    /// Across hosts (`bench --deploy`).
    pub deploy: Option<crate::processes::DeployOptions>,
    /// Each UAV's processes pinned to a CPU by a cut of the graph (`--pin-by-cut`).
    pub pin_by_cut: bool,
}

/// A process run of the bench.
struct ProcessRun {
    /// From the first spawn until every process had joined the swarm.
    startup: Duration,
    wall: Duration,
    tick_ns: hdrhistogram::Histogram<u64>,
    usage: Vec<(String, ProcUsage)>,
    hops: HopLatencies,
    digest: u64,
}

/// Runs the whole bench of `scenario` (loaded from `config`), writing logs and latency files
/// under `out`.
pub fn bench(
    scenario: &Scenario,
    config: &Path,
    out: &Path,
    opts: &BenchOptions,
    show_progress: bool,
) -> Result<BenchReport> {
    if opts.ticks == 0 || opts.ticks > scenario.ticks {
        bail!(
            "--ticks {}: the scenario has {} ticks (1 to {} allowed)",
            opts.ticks,
            scenario.ticks,
            scenario.ticks
        );
    }
    let run = process_run(scenario, config, out, opts, show_progress)?;
    let (inproc_wall, inproc_digest) = inproc_run(scenario, opts.ticks)?;
    let floor = if opts.pingpong_rounds > 0 {
        floor::measure(out, opts.pingpong_rounds, opts.wait)?
    } else {
        Vec::new()
    };
    Ok(report::build(
        scenario,
        opts,
        &run,
        inproc_wall,
        run.digest == inproc_digest,
        floor,
    ))
}

fn progress(ticks: u64, show: bool) -> ProgressBar {
    let bar = if show {
        ProgressBar::new(ticks)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(crate::progress::style(
        "{spinner} bench [{bar:30}] tick {pos}/{len} {rate}",
        "ticks",
    ));
    bar
}

fn process_run(
    scenario: &Scenario,
    config: &Path,
    out: &Path,
    opts: &BenchOptions,
    show_progress: bool,
) -> Result<ProcessRun> {
    let latency_dir = out.join("hops");
    if opts.hops {
        std::fs::create_dir_all(&latency_dir)
            .with_context(|| format!("cannot create {}", latency_dir.display()))?;
    }
    let popts = ProcessOptions {
        wait: opts.wait,
        watchdog: Duration::from_secs(10),
        executable: None,
        external: Vec::new(),
        wrap: Vec::new(),
        inject: Vec::new(),
        latency_dir: opts.hops.then(|| latency_dir.clone()),
        // The roles stop, alive, after the bench's ticks: their CPU time is read then.
        grant_cap: Some(opts.ticks),
        deploy: opts.deploy.clone(),
        pin_by_cut: opts.pin_by_cut,
    };
    let started = Instant::now();
    let mut swarm = ProcessSwarm::start(scenario, config, out, popts, opts.interrupted.clone())?;
    let startup = started.elapsed();
    if opts.hops {
        latency::enable();
    }
    let pids = swarm.pids();
    let before = usage_of(&pids);
    let bar = progress(opts.ticks, show_progress);
    let mut buf = FrameBuffers::default();
    let mut digest = digest::Digest::default();
    let mut tick_ns = latency::histogram();
    let start = Instant::now();
    let mut last = start;
    for k in 0..opts.ticks {
        swarm.tick(k, &mut buf)?;
        // The orchestrator is woken once per grant stride and then takes the stride's ticks at
        // once: a tick's wall time is its stride's, shared out.
        if quadswarm::lockstep::wakes_orchestrator(k) || k + 1 == opts.ticks {
            let now = Instant::now();
            let ticks = k % quadswarm::lockstep::GRANT_STRIDE + 1;
            let per_tick = ((now - last).as_nanos() as u64 / ticks).max(1);
            tick_ns.saturating_record_n(per_tick, ticks);
            last = now;
        }
        digest.frame(&buf);
        if k % 1000 == 0 {
            bar.set_position(k);
        }
    }
    let wall = start.elapsed();
    bar.finish_and_clear();
    let after = usage_of(&pids);
    swarm.shutdown();
    let mut hops = latency::take().unwrap_or_default();
    if opts.hops {
        for (id, _) in &pids {
            let file = latency_dir.join(format!("{id}.hops"));
            let h = HopLatencies::read(&file)
                .with_context(|| format!("{id} wrote no hop latencies ({})", file.display()))?;
            hops.merge(&h);
        }
    }
    let usage = after
        .into_iter()
        .zip(before)
        .map(|((name, a), (_, b))| (name, a.since(&b)))
        .collect();
    Ok(ProcessRun {
        startup,
        wall,
        tick_ns,
        usage,
        hops,
        digest: digest.finish(),
    })
}

/// The usage of the orchestrator and of every role so far (a role that is gone counts zero).
fn usage_of(pids: &[(ProcessId, u32)]) -> Vec<(String, ProcUsage)> {
    std::iter::once(("orchestrator".to_string(), "self".to_string()))
        .chain(
            pids.iter()
                .map(|(id, pid)| (id.to_string(), pid.to_string())),
        )
        .map(|(name, pid)| (name, ProcUsage::read(&pid).unwrap_or_default()))
        .collect()
}

/// The same ticks in process: the wall time of the math alone, and the digest.
fn inproc_run(scenario: &Scenario, ticks: u64) -> Result<(Duration, u64)> {
    let mut swarm = InProcessSwarm::new(scenario);
    let mut buf = FrameBuffers::default();
    let mut digest = digest::Digest::default();
    let start = Instant::now();
    for k in 0..ticks {
        swarm.tick(k, &mut buf)?;
        digest.frame(&buf);
    }
    Ok((start.elapsed(), digest.finish()))
}

/// Restricts this process, and every process it starts from now on, to `cpus`.
pub fn pin_to(cpus: &[usize]) -> Result<()> {
    crate::processes::set_affinity(0, cpus)
        .map_err(|e| anyhow::anyhow!("--pin {cpus:?}: cannot pin to these CPUs: {e}"))
}

/// The CPUs of `--pin`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CpuList(pub Vec<usize>);

impl std::str::FromStr for CpuList {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        parse_cpus(s).map(CpuList)
    }
}

/// `0`, `0,1` or `0-3`: the CPUs of `--pin`.
pub fn parse_cpus(s: &str) -> Result<Vec<usize>, String> {
    let mut cpus = Vec::new();
    for part in s.split(',') {
        let bad = || format!("`{s}`: expected CPUs like 0, 0,1 or 0-3");
        let (lo, hi) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part.trim(), part.trim()),
        };
        let lo: usize = lo.parse().map_err(|_| bad())?;
        let hi: usize = hi.parse().map_err(|_| bad())?;
        if hi < lo || hi >= libc::CPU_SETSIZE as usize {
            return Err(bad());
        }
        cpus.extend(lo..=hi);
    }
    Ok(cpus)
}

/// The default output folder of a bench.
pub fn default_out_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from(format!("runs/bench-{secs}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_parse() {
        assert_eq!(parse_cpus("0").unwrap(), [0]);
        assert_eq!(parse_cpus("0,1").unwrap(), [0, 1]);
        assert_eq!(parse_cpus("1-3").unwrap(), [1, 2, 3]);
        assert!(parse_cpus("3-1").is_err());
        assert!(parse_cpus("x").is_err());
    }
}
