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
//! is sized with [`QUEUE_DEPTH`], the largest of these, whatever the graph.
//!
//! Granting in strides keeps the cost of the bound low: the grant wakes every process, but only
//! once per [`GRANT_STRIDE`] ticks, and `WINDOW = 2 * GRANT_STRIDE` lets everyone run
//! `GRANT_STRIDE` ticks past the last grant before anyone waits for the next.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::Scenario;
use crate::fault::{Fault, FaultKind};
use crate::messages::{Ready, RunControl, Ticked};
use crate::transport::{
    Endpoint, Inlet, Message, Outlet, RunNamespace, ServiceSizing, TransportError, WaitStrategy,
};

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
        let uav = |id: &str| id.parse::<usize>().ok().filter(|&i| i > 0);
        match spec.split_once(':') {
            None if spec == LEADER => Ok(ProcessId::Leader),
            Some(("agent", id)) if uav(id).is_some() => Ok(ProcessId::Agent(uav(id).unwrap_or(1))),
            Some(("plant", id)) if uav(id).is_some() => Ok(ProcessId::Plant(uav(id).unwrap_or(1))),
            _ => Err(format!(
                "`{spec}`: expected agent:<id>, plant:<id> or leader"
            )),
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

pub fn state_service(uav: usize) -> String {
    format!("state/{uav}")
}

pub fn shared_service(uav: usize) -> String {
    format!("shared/{uav}")
}

pub fn command_service(uav: usize) -> String {
    format!("command/{uav}")
}

pub fn telemetry_service(uav: usize) -> String {
    format!("telemetry/{uav}")
}

pub fn ready_service(process: &str) -> String {
    format!("ready/{process}")
}

/// The sizing of every service of a run of `uavs` vehicles: queues of [`QUEUE_DEPTH`]
/// (module docs). The widest fan-out is the orchestrator's `control`, read by all `2N + 1`
/// role processes.
pub fn sizing(uavs: usize) -> ServiceSizing {
    let mut s = ServiceSizing::for_swarm(uavs, QUEUE_DEPTH);
    s.max_subscribers = s.max_subscribers.max(2 * uavs + 1 + 4);
    s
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
    pub fn new(args: &RoleArgs, process: &str, uavs: usize) -> Result<Self, LockstepError> {
        let ns = RunNamespace::new(args.run_id.clone())?;
        let endpoint = Endpoint::new(&ns, process, sizing(uavs))?;
        let control = endpoint.subscriber(CONTROL)?;
        let ready = endpoint.publisher(&ready_service(process), &[ORCHESTRATOR])?;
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
