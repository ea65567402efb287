//! The swarm as threads of this process: every role runs the same code as its process
//! (`roles::run_on`), in the same lockstep, over the in-process transport backend instead of
//! shared memory. It shows what the protocol does without IPC (a stall, a failing role) and
//! gives the same bytes as the other runtimes, which a test checks.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use quadswarm::Scenario;
use quadswarm::fault::{Fault, FaultKind};
use quadswarm::wiring::{Node, ProcessId};
use quadswarm_runtime::local::{LocalEndpoint, LocalTransport};
use quadswarm_runtime::lockstep::RoleOptions;
use quadswarm_runtime::transport::{Transport, WaitStrategy};

use crate::conductor::Conductor;
use crate::runtime::{FrameBuffers, Interrupted, SwarmRuntime};

/// How long the orchestrator sleeps between looks at its threads.
const SLICE: Duration = Duration::from_millis(20);

/// The running swarm. Dropping it stops and joins every role thread.
pub struct ThreadSwarm {
    conductor: Option<Conductor<LocalEndpoint>>,
    roles: Vec<(ProcessId, Option<JoinHandle<Result<()>>>)>,
    scenario: Arc<Scenario>,
    wait: WaitStrategy,
    watchdog: Duration,
    interrupted: Arc<AtomicBool>,
}

impl ThreadSwarm {
    /// Starts a thread per role and waits until every one has joined. Only faults a thread
    /// can carry out alone are accepted (nan, fail): kill, stop and hang would take the whole
    /// process with them.
    pub fn start(
        scenario: &Scenario,
        wait: WaitStrategy,
        watchdog: Duration,
        inject: &[(ProcessId, Fault)],
        interrupted: Arc<AtomicBool>,
    ) -> Result<Self> {
        let n = scenario.uavs();
        for &(id, f) in inject {
            if !id.exists_in(n) {
                bail!("--inject {f}: there is no process `{id}` in this scenario ({n} UAVs)");
            }
            if !matches!(f.kind, FaultKind::Nan | FaultKind::Fail) {
                bail!("--inject {f} for {id}: only nan and fail faults exist in threads");
            }
        }
        let transport = LocalTransport::new(&scenario.graph);
        let conductor = Conductor::open(transport.endpoint(Node::Orchestrator)?, n)?;
        let scenario = Arc::new(scenario.clone());
        let mut swarm = Self {
            conductor: Some(conductor),
            roles: Vec::new(),
            scenario: Arc::clone(&scenario),
            wait,
            watchdog,
            interrupted,
        };
        for id in ProcessId::all(n) {
            let endpoint = transport.endpoint(Node::Role(id))?;
            let opts = RoleOptions {
                wait,
                // The orchestrator supervises, as it does the processes.
                watchdog: None,
                inject: inject.iter().find(|(p, _)| *p == id).map(|&(_, f)| f),
                latency_out: None,
            };
            let scenario = Arc::clone(&scenario);
            let handle = std::thread::Builder::new()
                .name(id.to_string())
                .spawn(move || crate::roles::run_on(endpoint, id, &scenario, opts))
                .with_context(|| format!("cannot start the thread of {id}"))?;
            swarm.roles.push((id, Some(handle)));
        }
        swarm.join()?;
        swarm.conductor()?.grant_after(0)?;
        Ok(swarm)
    }

    fn conductor(&mut self) -> Result<&mut Conductor<LocalEndpoint>> {
        self.conductor.as_mut().context("the run was shut down")
    }

    /// The start-up barrier.
    fn join(&mut self) -> Result<()> {
        let start = Instant::now();
        let mut pids = vec![None; self.roles.len()];
        while pids.iter().any(Option::is_none) {
            let conductor = self.conductor.as_ref().context("the run was shut down")?;
            conductor.collect_ready(&mut pids)?;
            check_threads(&mut self.roles, &self.interrupted, 0)?;
            if start.elapsed() > self.watchdog.max(Duration::from_secs(20)) {
                let missing: Vec<String> = self
                    .roles
                    .iter()
                    .zip(&pids)
                    .filter(|(_, p)| p.is_none())
                    .map(|((id, _), _)| id.to_string())
                    .collect();
                bail!("start-up: waiting for {} to join", missing.join(", "));
            }
            if pids.iter().any(Option::is_none) {
                conductor.wait(WaitStrategy::Block, SLICE)?;
            }
        }
        Ok(())
    }

    /// Stops every role and joins its thread.
    pub fn shutdown(&mut self) {
        let Some(conductor) = self.conductor.take() else {
            return;
        };
        conductor.stop();
        for (id, handle) in &mut self.roles {
            if let Some(h) = handle.take() {
                match h.join() {
                    Ok(Ok(())) => tracing::debug!(process = %id, "ended"),
                    Ok(Err(e)) => tracing::info!(process = %id, "ended: {e:#}"),
                    Err(_) => tracing::warn!(process = %id, "panicked"),
                }
            }
        }
        drop(conductor);
    }
}

/// Fails if a role's thread has ended before the run did, naming it and its error.
fn check_threads(
    roles: &mut [(ProcessId, Option<JoinHandle<Result<()>>>)],
    interrupted: &AtomicBool,
    tick: u64,
) -> Result<()> {
    if interrupted.load(Ordering::Relaxed) {
        return Err(Interrupted.into());
    }
    for (id, handle) in roles.iter_mut() {
        if !handle.as_ref().is_some_and(JoinHandle::is_finished) {
            continue;
        }
        let Some(h) = handle.take() else { continue };
        match h.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => bail!("{id} failed while the swarm was at tick {tick}: {e:#}"),
            Err(_) => bail!("{id} panicked while the swarm was at tick {tick}"),
        }
    }
    Ok(())
}

impl SwarmRuntime for ThreadSwarm {
    fn mode(&self) -> &'static str {
        "threads"
    }

    fn tick(&mut self, k: u64, out: &mut FrameBuffers) -> Result<()> {
        let conductor = self.conductor.as_mut().context("the run was shut down")?;
        let (roles, interrupted) = (&mut self.roles, &self.interrupted);
        let (graph, limit) = (&self.scenario.graph, self.watchdog);
        let start = Instant::now();
        let mut last_look = start;
        conductor.gather(k, self.wait, SLICE, out, |progress| {
            if last_look.elapsed() < SLICE {
                return Ok(());
            }
            last_look = Instant::now();
            check_threads(roles, interrupted, k)?;
            if start.elapsed() > limit {
                let report = crate::stall::analyse(graph, &progress());
                let roots: Vec<String> = report
                    .roots
                    .iter()
                    .map(|r| {
                        format!(
                            "{} holds tick {k}: it has not sent {}",
                            r.process, r.missing
                        )
                    })
                    .collect();
                bail!(
                    "no tick completed for {:.1} s: {}",
                    start.elapsed().as_secs_f64(),
                    roots.join("; ")
                );
            }
            Ok(())
        })
    }
}

impl Drop for ThreadSwarm {
    fn drop(&mut self) {
        self.shutdown();
    }
}
