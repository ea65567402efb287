//! The roles of a run: each wires its pure logic (`quadswarm_agent`, `quadswarm_plant`,
//! `quadswarm_leader`) to the topics the wiring gives it, on any transport backend, and plugs
//! its step into the one role loop (`quadswarm_runtime::lockstep::run_role`).
//!
//! [`run_on`] runs one role on an endpoint: a role process does it on iceoryx2 (the
//! `quadswarm agent|plant|leader` subcommands, [`run_process`]), the threads runtime on the
//! in-process backend. A new role is a module here with its `wire` and `RoleStep`, and one arm
//! in [`run_on`].

pub mod agent;
pub mod leader;
pub mod plant;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use quadswarm::Scenario;
use quadswarm::deploy::Deployment;
use quadswarm::fault::Fault;
use quadswarm::wiring::{Node, ProcessId};
use quadswarm_runtime::iceoryx::{IceoryxTransport, RunNamespace};
use quadswarm_runtime::lockstep::{RoleLink, RoleOptions, run_role};
use quadswarm_runtime::transport::{Endpoint, Transport, WaitStrategy};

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
    /// Record the latency of every hop into this process and write it to this file at the end
    /// (`quadswarm bench`).
    #[arg(long, hide = true)]
    pub latency_out: Option<PathBuf>,
    /// The run's deployment file (`run --deploy`): this process runs on host `--host` of it,
    /// and its sends read on other hosts go through that host's bridge.
    #[arg(long, requires = "host")]
    pub deploy: Option<PathBuf>,
    /// This process's host in `--deploy`.
    #[arg(long, requires = "deploy")]
    pub host: Option<String>,
}

impl RoleArgs {
    pub fn options(&self) -> RoleOptions {
        RoleOptions {
            wait: self.wait,
            watchdog: (self.watchdog > 0.0).then(|| Duration::from_secs_f64(self.watchdog)),
            inject: self.inject,
            latency_out: self.latency_out.clone(),
        }
    }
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

#[derive(Debug, thiserror::Error)]
pub enum RoleSetupError {
    #[error(transparent)]
    Config(#[from] quadswarm::ConfigError),
    #[error("--id {id}: the scenario has UAVs 1..={n}")]
    IdOutOfRange { id: usize, n: usize },
}

/// Loads the scenario of a role process and checks that `--id` names one of its UAVs.
fn load(args: &RoleArgs, uav: Option<usize>) -> Result<Scenario, RoleSetupError> {
    let scenario = Scenario::load(&args.config)?;
    let n = scenario.uavs();
    match uav {
        Some(id) if !(1..=n).contains(&id) => Err(RoleSetupError::IdOutOfRange { id, n }),
        _ => Ok(scenario),
    }
}

/// The process of role `id`: joins run `--run-id` over shared memory and runs the role until
/// the run ends or the orchestrator stops it.
pub fn run_process(args: &RoleArgs, id: ProcessId) -> Result<()> {
    name_process(id);
    let scenario = load(args, id.uav())?;
    let ns = RunNamespace::new(args.run_id.clone())?;
    let transport = match (&args.deploy, &args.host) {
        (Some(file), Some(host)) => {
            let placement = Deployment::load_placement(file, scenario.uavs())?;
            let h = placement
                .host_named(host)
                .with_context(|| format!("--host {host}: not a host of {}", file.display()))?;
            IceoryxTransport::on_host(ns, &scenario.graph, &placement, h)
        }
        _ => IceoryxTransport::new(ns, &scenario.graph),
    };
    let endpoint = transport
        .endpoint(Node::Role(id))
        .with_context(|| format!("{id}: connecting to the run"))?;
    run_on(endpoint, id, &scenario, args.options())
}

/// Names this process after its role (`agent-3`), as `top`, `ps -o comm` and `perf report
/// --sort comm` show it; every role is otherwise `quadswarm`. The kernel keeps 15 bytes:
/// `agent-1000` fits.
fn name_process(id: ProcessId) {
    let Ok(name) = std::ffi::CString::new(id.to_string()) else {
        return;
    };
    // SAFETY: PR_SET_NAME reads a NUL-terminated string of which it keeps 15 bytes; `name`
    // outlives the call.
    unsafe {
        libc::prctl(libc::PR_SET_NAME, name.as_ptr() as libc::c_ulong, 0, 0, 0);
    }
}

/// Wires role `id` on `endpoint` and runs it: the same code in a process and in a thread.
pub fn run_on<E: Endpoint>(
    endpoint: E,
    id: ProcessId,
    scenario: &Scenario,
    opts: RoleOptions,
) -> Result<()> {
    let ticks = scenario.ticks;
    match id {
        ProcessId::Agent(i) => {
            let _span = tracing::info_span!("agent", id = i).entered();
            let role = agent::AgentRole::wire(&endpoint, scenario, i)?;
            run_role(RoleLink::new(endpoint, id, opts)?, ticks, role)
        }
        ProcessId::Plant(i) => {
            let _span = tracing::info_span!("plant", id = i).entered();
            let role = plant::PlantRole::wire(&endpoint, scenario, i)?;
            run_role(RoleLink::new(endpoint, id, opts)?, ticks, role)
        }
        ProcessId::Leader => {
            let _span = tracing::info_span!("leader").entered();
            let role = leader::LeaderRole::wire(&endpoint, scenario)?;
            run_role(RoleLink::new(endpoint, id, opts)?, ticks, role)
        }
    }
}
