//! The lockstep protocol between the processes of one run: process and service names, the
//! command line every role process takes, and the wait loop with its watchdog.
//!
//! One tick `k`: each plant publishes `state/i` for `k`; the leader publishes `reference` for
//! `k`; each agent, once it has its own state (and the reference iff `d_i > 0`), publishes
//! `shared/i`; once it has every neighbour's shared data it publishes `telemetry/i` and
//! `command/i`; each plant integrates and publishes `k + 1`. The orchestrator reads states,
//! reference, commands and telemetry.
//!
//! # The bound on running ahead, for every graph
//!
//! The data flow alone does not bound how far a process runs ahead: an agent that does not see
//! the leader waits only for its own state and its neighbours' shared data, so an agent `h`
//! hops from the nearest leader-linked agent can be `h` ticks ahead of the reference, and on
//! a path of 8 UAVs its queues to the orchestrator overflow. So the bound is enforced, the
//! same for every process and every graph, by the orchestrator's **grant**:
//!
//! * Let `r` be the number of ticks the orchestrator has received completely (every state,
//!   command, telemetry and the reference of ticks `0..r`). It sends a grant `G = r + WINDOW`
//!   on `control` whenever `r` reaches a multiple of [`GRANT_STRIDE`] (and `G = WINDOW` at the
//!   start), so at any time the latest grant satisfies `G <= r + WINDOW`.
//! * The leader and every agent act on tick `k` only once they hold a grant `G > k`; a plant
//!   integrates tick `k` only with `command k`, so it publishes states up to `state G` at most.
//!
//! Queue depths follow, for one publisher-to-subscriber connection, from who has consumed
//! what: every agent's `command r-1` has reached the orchestrator, so each agent has consumed
//! its state and all its neighbours' shared data up to tick `r - 1`, and the orchestrator has
//! consumed everything of ticks `< r`. Hence a queue holds at most the ticks `r ..= r + WINDOW`
//! of `state/i` (`WINDOW + 1` samples: states run one tick ahead of commands), the ticks
//! `r - 1 .. r + WINDOW` of `command/i` at its plant (`WINDOW + 1`), and at most `WINDOW` of
//! `reference`, `shared/j`, `telemetry/i`. `control` holds grants: a role process drains it at
//! every tick, and between two of its drains `r` advances by at most `WINDOW + 2` ticks, so at
//! most `(WINDOW + 2) / GRANT_STRIDE + 1` grants plus the stop message queue up. Every service
//! is sized with [`QUEUE_DEPTH`], the largest of these, whatever the graph, and for its own
//! readers and wakers ([`run_limits`]), so the memory of a run grows linearly with its size.
//!
//! Granting in strides keeps the cost of the bound low: the grant wakes every process, but only
//! once per [`GRANT_STRIDE`] ticks, and `WINDOW = 2 * GRANT_STRIDE` lets everyone run
//! `GRANT_STRIDE` ticks past the last grant before anyone waits for the next.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::fault::{Fault, FaultKind};
use crate::messages::{Ready, RunControl, Ticked};
use crate::transport::{
    Endpoint, Inlet, Message, Outlet, PortLimits, RunLimits, RunNamespace, ServiceSizing,
    TransportError, WaitStrategy,
};
use crate::wiring::{Node, Topic, Wiring};
use crate::{CommGraph, Scenario};

pub const ORCHESTRATOR: &str = "orchestrator";
pub const LEADER: &str = "leader";
pub const REFERENCE: &str = "reference";
pub const CONTROL: &str = "control";

/// Ticks any process may run ahead of what the orchestrator has fully received.
pub const WINDOW: u64 = 2 * GRANT_STRIDE;

/// The orchestrator grants new ticks when it has received this many more.
pub const GRANT_STRIDE: u64 = 4;

/// Samples a connection may hold (module docs: `WINDOW + 1` for states and commands, fewer
/// for the grants).
pub const QUEUE_DEPTH: usize = {
    let data = WINDOW + 1;
    let grants = (WINDOW + 2) / GRANT_STRIDE + 2;
    (if data > grants { data } else { grants }) as usize
};

/// The grant sent after the orchestrator has received `received` ticks completely, if one
/// is due (module docs).
pub fn grant_after(received: u64) -> Option<u64> {
    received
        .is_multiple_of(GRANT_STRIDE)
        .then_some(received + WINDOW)
}

/// One process of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ProcessId {
    Leader,
    /// The plant of UAV `i` (1-based).
    Plant(usize),
    /// The agent of UAV `i` (1-based).
    Agent(usize),
}

impl ProcessId {
    /// Every role process of a swarm of `uavs`, in spawn order.
    pub fn all(uavs: usize) -> Vec<ProcessId> {
        std::iter::once(ProcessId::Leader)
            .chain((1..=uavs).flat_map(|i| [ProcessId::Plant(i), ProcessId::Agent(i)]))
            .collect()
    }

    /// The subcommand that runs this role.
    pub fn role(self) -> &'static str {
        match self {
            ProcessId::Leader => LEADER,
            ProcessId::Plant(_) => "plant",
            ProcessId::Agent(_) => "agent",
        }
    }

    /// The UAV of a plant or agent.
    pub fn uav(self) -> Option<usize> {
        match self {
            ProcessId::Leader => None,
            ProcessId::Plant(i) | ProcessId::Agent(i) => Some(i),
        }
    }

    /// Whether this process exists in a swarm of `uavs`.
    pub fn exists_in(self, uavs: usize) -> bool {
        self.uav().is_none_or(|i| (1..=uavs).contains(&i))
    }
}

/// Process names (`agent-3`) are node, inbox and log names.
impl std::fmt::Display for ProcessId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProcessId::Leader => f.write_str(LEADER),
            ProcessId::Plant(i) => write!(f, "plant-{i}"),
            ProcessId::Agent(i) => write!(f, "agent-{i}"),
        }
    }
}

/// The user's spelling: `agent:3`, `plant:2` or `leader`.
impl std::str::FromStr for ProcessId {
    type Err = String;

    fn from_str(spec: &str) -> Result<Self, String> {
        let bad = || format!("`{spec}`: expected agent:<id>, plant:<id> or leader");
        if spec == LEADER {
            return Ok(ProcessId::Leader);
        }
        let (role, id) = spec.split_once(':').ok_or_else(bad)?;
        let uav = id
            .parse::<usize>()
            .ok()
            .filter(|&i| i > 0)
            .ok_or_else(bad)?;
        match role {
            "agent" => Ok(ProcessId::Agent(uav)),
            "plant" => Ok(ProcessId::Plant(uav)),
            _ => Err(bad()),
        }
    }
}

/// A fault for one process, as the orchestrator's hidden `--inject KIND:ROLE@TICK` takes it.
pub fn parse_targeted_fault(spec: &str) -> Result<(ProcessId, Fault), String> {
    let (kind, rest) = spec
        .split_once(':')
        .ok_or_else(|| format!("`{spec}`: expected KIND:ROLE@TICK, e.g. kill:agent:3@500"))?;
    let (role, tick) = rest
        .rsplit_once('@')
        .ok_or_else(|| format!("`{spec}`: expected KIND:ROLE@TICK, e.g. kill:agent:3@500"))?;
    let fault: Fault = format!("{kind}@{tick}")
        .parse()
        .map_err(|e| format!("{e}"))?;
    Ok((role.parse()?, fault))
}

pub fn plant_name(uav: usize) -> String {
    format!("plant-{uav}")
}

pub fn agent_name(uav: usize) -> String {
    format!("agent-{uav}")
}

/// The sizing of every service of a run of `uavs` vehicles: queues of [`QUEUE_DEPTH`]
/// (module docs). The widest fan-out is the orchestrator's `control`, read by all `2N + 1`
/// role processes.
pub fn sizing(uavs: usize) -> ServiceSizing {
    let mut s = ServiceSizing::for_swarm(uavs, QUEUE_DEPTH);
    s.max_subscribers = s.max_subscribers.max(2 * uavs + 1 + 4);
    s
}

/// Room on every service for a process that is not a role (a test probe, a monitor).
const SPARE_PORTS: usize = 4;

/// The port limits of every pub-sub service of a run, from the wiring: one publisher each,
/// and its own readers. A service's shared memory grows with its subscriber limit (each
/// publisher holds `QUEUE_DEPTH` samples per possible subscriber) and every port's bookkeeping
/// with both limits, so sizing all services for the widest (`control`, read by all `2N + 1`
/// roles) made memory grow as N².
fn service_limits(wiring: &Wiring) -> HashMap<String, PortLimits> {
    wiring
        .topics()
        .into_iter()
        .map(|t| {
            let limits = PortLimits {
                publishers: 1 + SPARE_PORTS,
                subscribers: wiring.readers(t).len() + SPARE_PORTS,
            };
            (t.to_string(), limits)
        })
        .collect()
}

/// How many processes may wake each process's inbox (the `wake` lists of the wiring): every
/// process wakes the orchestrator, the orchestrator wakes everyone (grants), a plant wakes its
/// agent, an agent its plant and its neighbours, the leader the agents that see it.
fn inbox_limits(wiring: &Wiring, uavs: usize) -> HashMap<String, usize> {
    let wakers = wiring.wakers();
    std::iter::once(Node::Orchestrator)
        .chain(ProcessId::all(uavs).into_iter().map(Node::Role))
        .map(|node| {
            let n = wakers.get(&node).map_or(0, |w| w.len());
            (node.to_string(), n + SPARE_PORTS)
        })
        .collect()
}

/// The limits of every service of a run over `graph`, the same in every process.
pub fn run_limits(graph: &CommGraph) -> RunLimits {
    let wiring = Wiring::new(graph);
    RunLimits {
        services: service_limits(&wiring),
        inboxes: inbox_limits(&wiring, graph.len()),
    }
}

/// The inlet of `topic` on `endpoint`, for the process `reader` (named in its errors).
pub fn inlet<T: Message + Ticked>(
    endpoint: &Endpoint,
    topic: Topic,
    reader: &str,
) -> Result<TickInlet<T>, TransportError> {
    Ok(TickInlet::new(
        endpoint.subscriber(&topic.to_string())?,
        reader,
    ))
}

/// The outlet of `topic` on `endpoint`, waking whom the wiring says.
pub fn outlet<T: Message>(
    endpoint: &Endpoint,
    wiring: &Wiring,
    topic: Topic,
) -> Result<Outlet<T>, TransportError> {
    let wake: Vec<String> = wiring
        .wakes(topic)
        .iter()
        .map(ToString::to_string)
        .collect();
    let wake: Vec<&str> = wake.iter().map(String::as_str).collect();
    endpoint.publisher(&topic.to_string(), &wake)
}

/// The endpoint of process `process` in a run over `graph`, every service sized by
/// [`sizing`] and [`run_limits`].
pub fn endpoint(
    ns: &RunNamespace,
    process: &str,
    graph: &CommGraph,
) -> Result<Endpoint, TransportError> {
    Endpoint::with_limits(ns, process, sizing(graph.len()), run_limits(graph))
}

#[derive(Debug, thiserror::Error)]
pub enum LockstepError {
    #[error(transparent)]
    Transport(#[from] crate::transport::TransportError),
    #[error("{process}: waited {seconds:.1} s for {waiting_for}")]
    Timeout {
        process: String,
        waiting_for: String,
        seconds: f64,
    },
    #[error("{process}: injected failure at tick {tick}")]
    InjectedFailure { process: String, tick: u64 },
    #[error("{process}: on `{service}` got tick {got} while at tick {expected}")]
    WrongTick {
        process: String,
        service: String,
        expected: u64,
        got: u64,
    },
}

/// The command line every role process (agent, plant, leader) shares. The orchestrator
/// prints it in full, so a process can be started by hand.
#[derive(Debug, Clone, clap::Args)]
pub struct RoleArgs {
    /// Scenario file (the orchestrator writes the one of the run into its output folder).
    #[arg(long)]
    pub config: PathBuf,
    /// Run id: isolates this run's shared memory from every other run.
    #[arg(long)]
    pub run_id: String,
    /// How to wait for messages: block, spin, or spin:<duration> (e.g. spin:20us).
    #[arg(long, default_value = "block")]
    pub wait: WaitStrategy,
    /// Give up after waiting this long (s) for one input; 0 waits for ever.
    #[arg(long, default_value_t = 30.0)]
    pub watchdog: f64,
    /// A fault to carry out (tests only): KIND@TICK, KIND one of kill, stop, hang, fail, nan.
    #[arg(long, hide = true)]
    pub inject: Option<Fault>,
}

/// The command line of a per-UAV role process (agent, plant).
#[derive(Debug, Clone, clap::Args)]
pub struct UavRoleArgs {
    /// UAV id (1-based).
    #[arg(long)]
    pub id: usize,
    #[command(flatten)]
    pub role: RoleArgs,
}

impl UavRoleArgs {
    /// Loads the scenario and checks that `--id` names one of its UAVs.
    pub fn load(&self) -> Result<Scenario, RoleSetupError> {
        let scenario = Scenario::load(&self.role.config)?;
        let n = scenario.uavs();
        if !(1..=n).contains(&self.id) {
            return Err(RoleSetupError::IdOutOfRange { id: self.id, n });
        }
        Ok(scenario)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RoleSetupError {
    #[error(transparent)]
    Config(#[from] crate::ConfigError),
    #[error("--id {id}: the scenario has UAVs 1..={n}")]
    IdOutOfRange { id: usize, n: usize },
}

/// One tick-checked input: keeps one message of lookahead, refuses stale ticks.
pub struct TickInlet<T: Message + Ticked> {
    inlet: Inlet<T>,
    slot: Option<T>,
    process: String,
}

impl<T: Message + Ticked> TickInlet<T> {
    pub fn new(inlet: Inlet<T>, process: &str) -> Self {
        Self {
            inlet,
            slot: None,
            process: process.to_string(),
        }
    }

    /// The message of tick `k` if it has arrived. Samples of one publisher arrive in order,
    /// so a message of an earlier tick means a lockstep violation.
    pub fn take(&mut self, k: u64) -> Result<Option<T>, LockstepError> {
        if self.slot.is_none() {
            self.slot = self.inlet.try_recv()?;
        }
        match self.slot {
            Some(m) if m.tick() == k => Ok(self.slot.take()),
            Some(m) if m.tick() < k => Err(LockstepError::WrongTick {
                process: self.process.clone(),
                service: self.inlet.service().to_string(),
                expected: k,
                got: m.tick(),
            }),
            _ => Ok(None),
        }
    }

    pub fn service(&self) -> &str {
        self.inlet.service()
    }
}

/// A role process's connection to the run: its endpoint, the orchestrator's grants, and the
/// wait loop.
pub struct RoleLink {
    pub endpoint: Endpoint,
    control: Inlet<RunControl>,
    ready: Outlet<Ready>,
    wait: WaitStrategy,
    watchdog: Option<Duration>,
    granted: u64,
    stopped: bool,
    fault: Option<Fault>,
}

impl RoleLink {
    pub fn new(
        args: &RoleArgs,
        process: ProcessId,
        graph: &CommGraph,
    ) -> Result<Self, LockstepError> {
        let ns = RunNamespace::new(args.run_id.clone())?;
        let endpoint = endpoint(&ns, &process.to_string(), graph)?;
        let wiring = Wiring::new(graph);
        let control = endpoint.subscriber(&Topic::Control.to_string())?;
        let ready = outlet(&endpoint, &wiring, Topic::Ready(process))?;
        Ok(Self {
            endpoint,
            control,
            ready,
            wait: args.wait,
            watchdog: (args.watchdog > 0.0).then(|| Duration::from_secs_f64(args.watchdog)),
            granted: 0,
            stopped: false,
            fault: args.inject,
        })
    }

    /// Call once every port exists: the orchestrator starts tick 0 when all processes did.
    pub fn announce_ready(&self) -> Result<(), LockstepError> {
        self.ready.send(Ready {
            pid: std::process::id(),
            _pad: 0,
        })?;
        Ok(())
    }

    fn drain_control(&mut self) -> Result<(), LockstepError> {
        while let Some(c) = self.control.try_recv()? {
            self.granted = self.granted.max(c.tick_limit);
            self.stopped |= c.stop != 0;
        }
        Ok(())
    }

    /// Waits until `poll` yields a value; `None` if the orchestrator stopped the run.
    /// `what` names the awaited input for the watchdog's message.
    pub fn wait_for<T>(
        &mut self,
        what: impl Fn() -> String,
        mut poll: impl FnMut(&Self) -> Result<Option<T>, LockstepError>,
    ) -> Result<Option<T>, LockstepError> {
        let start = Instant::now();
        loop {
            self.drain_control()?;
            if self.stopped {
                return Ok(None);
            }
            if let Some(x) = poll(self)? {
                return Ok(Some(x));
            }
            if let Some(limit) = self.watchdog
                && start.elapsed() > limit
            {
                return Err(LockstepError::Timeout {
                    process: self.endpoint.name().to_string(),
                    waiting_for: what(),
                    seconds: start.elapsed().as_secs_f64(),
                });
            }
            wait(&self.endpoint, self.wait, Duration::from_millis(500))?;
        }
    }

    /// Starts tick `k`: waits for the orchestrator's grant (the lockstep bound, module docs)
    /// and carries out a process fault injected at `k`. False if the run was stopped.
    pub fn begin_tick(&mut self, k: u64) -> Result<bool, LockstepError> {
        if !self.wait_for_grant(k)? {
            return Ok(false);
        }
        match self.fault {
            Some(f) if f.tick == k => self.carry_out(f.kind, k)?,
            _ => {}
        }
        Ok(true)
    }

    /// Whether a NaN fault is due at tick `k` (the role corrupts its own numbers).
    pub fn nan_at(&self, k: u64) -> bool {
        Fault::nan_at(self.fault, k)
    }

    fn carry_out(&self, kind: FaultKind, k: u64) -> Result<(), LockstepError> {
        let name = self.endpoint.name();
        tracing::warn!(tick = k, "injected fault: {kind:?}");
        match kind {
            FaultKind::Kill => raise(libc::SIGKILL),
            FaultKind::Stop => raise(libc::SIGSTOP),
            FaultKind::Hang => loop {
                std::hint::spin_loop();
            },
            FaultKind::Fail => {
                return Err(LockstepError::InjectedFailure {
                    process: name.to_string(),
                    tick: k,
                });
            }
            FaultKind::Nan => {}
        }
        Ok(())
    }

    /// Waits until the orchestrator allows tick `k`; false if it stopped the run.
    pub fn wait_for_grant(&mut self, k: u64) -> Result<bool, LockstepError> {
        Ok(self
            .wait_for(
                || format!("the orchestrator's grant of tick {k}"),
                |link| Ok((link.granted > k).then_some(())),
            )?
            .is_some())
    }
}

fn raise(signal: libc::c_int) {
    // SAFETY: raise has no preconditions; the default actions of SIGKILL and SIGSTOP apply.
    unsafe {
        libc::raise(signal);
    }
}

/// One wait on the process's inbox. A wait interrupted by a signal (a process stopped by a
/// debugger or SIGSTOP and continued sees `EINTR`) is a spurious wake-up: the caller drains
/// its inlets and checks again, as after any wake-up. Terminating signals keep their default
/// action, so they never get here.
pub fn wait(
    endpoint: &Endpoint,
    strategy: WaitStrategy,
    timeout: Duration,
) -> Result<(), LockstepError> {
    match endpoint.wait(strategy, timeout) {
        Ok(_) | Err(TransportError::Interrupted { .. }) => Ok(()),
        Err(e) => Err(e.into()),
    }
}

/// iceoryx2's own log (its `tracing` target) is quieter than ours: its warnings about the
/// dead nodes of crashed runs it cleans up are not the user's business.
pub const DEFAULT_ROLE_LOG: &str = "info,iceoryx2_bb_loggers=error";
/// The orchestrator's default filter.
pub const DEFAULT_ORCHESTRATOR_LOG: &str = "warn,iceoryx2_bb_loggers=error";

/// Logs of a role process: `tracing` to stderr (the orchestrator sends it to the run's log
/// folder); `RUST_LOG` sets the level (default `info`).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(DEFAULT_ROLE_LOG));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A star around UAV 1 (4 leaves), UAVs 1 and 3 see the leader.
    fn star5() -> CommGraph {
        CommGraph::new(5, &[[1, 2], [1, 3], [1, 4], [1, 5]], &[1, 3]).unwrap()
    }

    #[test]
    fn every_service_is_sized_for_its_own_readers() {
        let l = run_limits(&star5());
        let subs = |s: &str| l.services[s].subscribers - SPARE_PORTS;
        assert_eq!(subs(CONTROL), 11, "all 2N + 1 roles");
        assert_eq!(subs(REFERENCE), 3, "agents 1 and 3, the orchestrator");
        assert_eq!(subs("shared/1"), 5, "the 4 leaves and the orchestrator");
        assert_eq!(subs("shared/4"), 2, "the hub and the orchestrator");
        assert_eq!(subs("state/2"), 2);
        assert_eq!(subs("command/2"), 2);
        assert_eq!(subs("telemetry/2"), 1);
        assert_eq!(subs("ready/agent-5"), 1);
        assert!(l.services.values().all(|p| p.publishers == 1 + SPARE_PORTS));
        // 3 services per UAV and ready per process, plus control and reference.
        assert_eq!(l.services.len(), 4 * 5 + 2 * 5 + 1 + 2);
        let wakers = |p: &str| l.inboxes[p] - SPARE_PORTS;
        assert_eq!(wakers(ORCHESTRATOR), 11);
        assert_eq!(
            wakers("agent-1"),
            4 + 1 + 2,
            "leaves, leader, plant, orchestrator"
        );
        assert_eq!(wakers("agent-2"), 1 + 2);
        assert_eq!(wakers("plant-3"), 2);
        assert_eq!(wakers(LEADER), 1);
    }

    #[test]
    fn the_queue_depth_covers_the_window_and_the_grants() {
        assert_eq!(QUEUE_DEPTH as u64, WINDOW + 1);
        assert!((WINDOW + 2) / GRANT_STRIDE + 2 <= QUEUE_DEPTH as u64);
        assert_eq!(grant_after(0), Some(WINDOW));
        assert_eq!(grant_after(GRANT_STRIDE), Some(GRANT_STRIDE + WINDOW));
        assert_eq!(grant_after(GRANT_STRIDE + 1), None);
    }

    #[test]
    fn process_ids_round_trip_and_reject_bad_specs() {
        for (spec, id) in [
            ("leader", ProcessId::Leader),
            ("agent:3", ProcessId::Agent(3)),
            ("plant:12", ProcessId::Plant(12)),
        ] {
            assert_eq!(spec.parse::<ProcessId>().unwrap(), id);
        }
        assert_eq!(ProcessId::Agent(3).to_string(), "agent-3");
        for bad in ["agent:0", "plant", "agent:x", "boss:1"] {
            assert!(bad.parse::<ProcessId>().is_err(), "{bad}");
        }
        let (id, f) = parse_targeted_fault("kill:agent:3@500").unwrap();
        assert_eq!((id, f.tick), (ProcessId::Agent(3), 500));
        assert!(parse_targeted_fault("kill:agent:3").is_err());
        assert_eq!(ProcessId::all(2).len(), 5);
    }
}
