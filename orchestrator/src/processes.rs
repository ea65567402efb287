//! The swarm as OS processes: one per agent, one per plant, one leader, spawned and supervised
//! here, talking over the transport seam in lockstep (see `quadswarm::lockstep`).

use std::fs::File;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use quadswarm::deploy::Placement;
use quadswarm::fault::Fault;
use quadswarm::wiring::{Node, ProcessId};
use quadswarm::{CommGraph, Scenario};
use quadswarm_runtime::iceoryx::{IceoryxEndpoint, IceoryxTransport, RunNamespace, RunOwner};
use quadswarm_runtime::transport::{Transport, WaitStrategy};

use crate::conductor::Conductor;
use crate::hosts::Remote;
use crate::runtime::{FrameBuffers, Interrupted, SwarmRuntime};
use crate::stall::{self, ProcState, TickProgress};

/// Options of a process run.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    pub wait: WaitStrategy,
    /// Give up when no progress was made for this long.
    pub watchdog: Duration,
    /// The executable to start the role processes with (default: this one, which has the
    /// `agent`, `plant` and `leader` subcommands).
    pub executable: Option<PathBuf>,
    /// Processes the user starts by hand: not spawned; their command lines are printed.
    pub external: Vec<ProcessId>,
    /// Processes spawned under a tool, with the command prefix (e.g. `valgrind ...`).
    pub wrap: Vec<(ProcessId, Vec<String>)>,
    /// Faults to inject (tests): each process carries out its own.
    pub inject: Vec<(ProcessId, Fault)>,
    /// Each role records its hop latencies into `<dir>/<process>.hops` (`quadswarm bench`).
    pub latency_dir: Option<PathBuf>,
    /// Grant no tick at or beyond this one: the roles wait there, alive (`quadswarm bench`).
    pub grant_cap: Option<u64>,
    /// Run across the hosts of this deployment (`run --deploy`).
    pub deploy: Option<DeployOptions>,
    /// Pin each UAV's agent and plant to a CPU by a cut of the graph, neighbours together
    /// ([`cores_by_cut`]; `quadswarm bench --pin-by-cut`).
    pub pin_by_cut: bool,
}

/// Per UAV (0-based), the CPU (an index into `cpus`) of a cut of `graph` into as many parts:
/// the UAVs in order of their hops from the leader, in equal runs. A ring falls into arcs, a
/// tree into subtrees near each other; each part's edges to the others are few, so most
/// messages stay on one CPU.
pub fn cores_by_cut(graph: &quadswarm::CommGraph, cpus: usize) -> Vec<usize> {
    let hops = graph.hops_from_leader();
    let mut order: Vec<usize> = (0..graph.len()).collect();
    order.sort_by_key(|&i| (hops[i], i));
    let mut part = vec![0; graph.len()];
    let cpus = cpus.max(1);
    for (rank, &i) in order.iter().enumerate() {
        part[i] = rank * cpus / graph.len().max(1);
    }
    part
}

/// Pins process `pid` to CPU `cpu`; a failure is logged, not fatal (a measurement option).
fn pin_process(pid: u32, cpu: usize) {
    if let Err(e) = set_affinity(pid as libc::pid_t, &[cpu]) {
        tracing::warn!(pid, cpu, "cannot pin: {e}");
    }
}

/// Restricts process `pid` (0: this one, and every process it starts from now on) to `cpus`.
pub fn set_affinity(pid: libc::pid_t, cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET and sched_setaffinity get a valid
    // pointer to it and its size.
    let ok = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    };
    if ok {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// A run across hosts: the deployment file (sent to every host) and where each role runs.
#[derive(Debug, Clone)]
pub struct DeployOptions {
    pub file: PathBuf,
    pub placement: Placement,
    /// The orchestrator's credentials (`--keys`); None on loopback.
    pub credentials: Option<crate::hosts::Credentials>,
}

impl ProcessOptions {
    /// With an external or wrapped process the run may pause for any time (a breakpoint, a
    /// slow tool): watchdogs then report whom they wait for instead of failing.
    fn patient(&self) -> bool {
        !self.external.is_empty() || !self.wrap.is_empty()
    }
}

/// Fails (or, when patient, reports every few seconds) once no progress was made for the
/// watchdog's time.
struct Watchdog {
    start: Instant,
    last_report: Instant,
    limit: Duration,
    patient: bool,
}

impl Watchdog {
    fn new(opts: &ProcessOptions) -> Self {
        let now = Instant::now();
        Self {
            start: now,
            last_report: now,
            limit: opts.watchdog,
            patient: opts.patient(),
        }
    }

    fn check(&mut self, what: &dyn Fn() -> String) -> Result<()> {
        self.check_for(self.limit, what)
    }

    fn check_for(&mut self, limit: Duration, what: &dyn Fn() -> String) -> Result<()> {
        let waited = self.start.elapsed();
        if self.patient {
            if self.last_report.elapsed() >= PATIENT_REPORT {
                self.last_report = Instant::now();
                eprintln!("still waiting ({:.0} s): {}", waited.as_secs_f64(), what());
            }
            return Ok(());
        }
        if waited > limit {
            bail!(
                "no tick completed for {:.1} s: {}",
                waited.as_secs_f64(),
                what()
            );
        }
        Ok(())
    }
}

/// How often a patient watchdog says whom it waits for.
const PATIENT_REPORT: Duration = Duration::from_secs(3);

/// The longest the orchestrator sleeps without looking at its children: a child's exit wakes
/// nobody, so this bounds how late it is seen.
const SUPERVISION_SLICE: Duration = Duration::from_millis(20);

/// A tick that has not completed after this long is checked for a stopped process.
const STOPPED_AFTER: Duration = Duration::from_millis(500);

/// How long a role may take to stop after the stop message before it is killed.
const STOP_GRACE: Duration = Duration::from_millis(400);
/// How long the swarm may still wait on a tick after a role's process exited with success
/// before that exit is the reason: a role that published its last tick is never waited for
/// this long.
const EXITED_GRACE: Duration = Duration::from_secs(2);

/// The start-up barrier's patience: spawning and joining 2N + 1 processes on a loaded
/// machine takes far longer than any tick.
fn startup_limit(watchdog: Duration, uavs: usize) -> Duration {
    watchdog.max(Duration::from_secs(20)) + Duration::from_millis(200) * uavs as u32
}

/// One role process.
struct Role {
    id: ProcessId,
    child: Option<Child>,
    /// From its `ready` message (also for a process started by hand): the role's own process,
    /// which under `--wrap` is not `child` (the wrapper) but one of its descendants.
    pid: Option<u32>,
    log: PathBuf,
    /// The host it runs on, if not this one (its pid is not ours to look at).
    host: Option<String>,
    /// The process group of what was spawned (the wrapper and the role under it).
    group: Option<u32>,
    /// When its spawned process exited with success, and how.
    exited: Option<(Instant, String)>,
}

/// The running swarm. Dropping it stops every child and removes the run's shared memory.
pub struct ProcessSwarm {
    ns: RunNamespace,
    /// Held for the whole run: a run whose owner lock nobody holds is stale.
    owner: Option<RunOwner>,
    /// The orchestrator's ports (dropped before the run's shared memory is removed).
    conductor: Option<Conductor<IceoryxEndpoint>>,
    sup: Supervisor,
}

/// The children of a run and what the orchestrator knows of them.
struct Supervisor {
    graph: CommGraph,
    roles: Vec<Role>,
    opts: ProcessOptions,
    interrupted: Arc<AtomicBool>,
    last_tick_reached: Option<u64>,
    /// When the children and the stall were last checked.
    last_supervision: Instant,
    /// The other hosts of a run across hosts.
    remote: Option<Remote>,
}

static RUN_COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// A run id unique on this machine: pid, a counter and the clock (short: socket paths).
fn new_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let k = RUN_COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("{}-{k}-{:x}", std::process::id(), nanos % 0xfffff)
}

impl ProcessSwarm {
    /// Creates the orchestrator's ports, spawns every role process with the scenario file
    /// `config` (already validated), and waits until all have joined.
    pub fn start(
        scenario: &Scenario,
        config: &Path,
        out_dir: &Path,
        opts: ProcessOptions,
        interrupted: Arc<AtomicBool>,
    ) -> Result<Self> {
        // Runs whose orchestrator died leave namespaces nobody uses.
        if let Ok(stale) = RunNamespace::cleanup_stale() {
            for (ns, report) in stale {
                tracing::info!(
                    run = ns.run_id(),
                    files = report.files(),
                    "removed a stale run"
                );
            }
        }
        let n = scenario.uavs();
        let ns = RunNamespace::new(new_run_id())?;
        let owner = ns
            .claim()
            .with_context(|| format!("cannot claim run {}", ns.run_id()))?;
        let placement = match &opts.deploy {
            Some(d) => d.placement.clone(),
            None => Placement::single(n),
        };
        let transport = IceoryxTransport::on_host(ns.clone(), &scenario.graph, &placement, 0);
        let mut conductor = Conductor::open(transport.endpoint(Node::Orchestrator)?, n)?;
        if let Some(cap) = opts.grant_cap {
            conductor.cap_grants(cap);
        }
        let ids = ProcessId::all(n);

        let logs = out_dir.join("logs");
        std::fs::create_dir_all(&logs)
            .with_context(|| format!("cannot create {}", logs.display()))?;
        let mut swarm = Self {
            ns,
            owner: Some(owner),
            conductor: Some(conductor),
            sup: Supervisor {
                graph: scenario.graph.clone(),
                roles: Vec::new(),
                opts,
                interrupted,
                last_tick_reached: None,
                last_supervision: Instant::now(),
                remote: None,
            },
        };
        if let Some(d) = &swarm.sup.opts.deploy {
            let text = |p: &Path| {
                std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))
            };
            let mut remote =
                Remote::connect(&d.placement, swarm.ns.run_id(), d.credentials.as_ref())?;
            remote.start(
                &swarm.ns,
                &scenario.graph,
                &text(config)?,
                &text(&d.file)?,
                &swarm.sup.opts.wait.to_string(),
            )?;
            swarm.sup.remote = Some(remote);
        }
        let exe = match &swarm.sup.opts.executable {
            Some(p) => p.clone(),
            None => std::env::current_exe().context("cannot locate the running executable")?,
        };
        let opts = &swarm.sup.opts;
        for id in opts
            .external
            .iter()
            .chain(opts.wrap.iter().map(|(id, _)| id))
            .chain(opts.inject.iter().map(|(id, _)| id))
        {
            if !id.exists_in(n) {
                bail!("there is no process `{id}` in this scenario ({n} UAVs)");
            }
        }
        let mut commands = String::new();
        for &id in &ids {
            let words = swarm.command_line(id, &exe, config);
            let line = shlex::try_join(words.iter().map(String::as_str))
                .unwrap_or_else(|_| words.join(" "));
            commands.push_str(&line);
            commands.push('\n');
            let log = logs.join(format!("{id}.log"));
            let host = placement.host_of(Node::Role(id));
            if host != 0 {
                swarm.sup.roles.push(Role {
                    id,
                    child: None,
                    pid: None,
                    log,
                    host: Some(placement.hosts()[host].clone()),
                    group: None,
                    exited: None,
                });
                continue;
            }
            let child = if swarm.sup.opts.external.contains(&id) {
                crate::stdout::say(format_args!(
                    "external process {id}: start it yourself (the swarm waits for it):\n  {line}"
                ));
                None
            } else {
                tracing::info!("spawn {line}");
                let wrapped = swarm.sup.opts.wrap.iter().any(|(w, _)| *w == id);
                let spawn = if wrapped { spawn_wrapped } else { spawn };
                Some(
                    spawn(&words, &log)
                        .with_context(|| format!("cannot start {id} ({})", words[0]))?,
                )
            };
            swarm.sup.roles.push(Role {
                id,
                group: child.as_ref().map(Child::id),
                child,
                pid: None,
                log,
                host: None,
                exited: None,
            });
        }
        if swarm.sup.opts.pin_by_cut {
            let cpus = std::thread::available_parallelism().map_or(1, usize::from);
            let part = cores_by_cut(&scenario.graph, cpus);
            for role in &swarm.sup.roles {
                let Some(pid) = role.child.as_ref().map(Child::id) else {
                    continue;
                };
                // The leader beside the UAVs that see it (the first of the order).
                pin_process(pid, role.id.uav().map_or(0, |i| part[i - 1]));
            }
        }
        // Every command line, complete: any process can be started by hand from it.
        let _ = std::fs::write(out_dir.join("commands.txt"), commands);
        swarm.join()?;
        swarm.conductor()?.grant_after(0)?;
        Ok(swarm)
    }

    /// The pid of every role, in spawn order.
    pub fn pids(&self) -> Vec<(ProcessId, u32)> {
        self.sup
            .roles
            .iter()
            .filter_map(|r| Some((r.id, self.sup.pid_of(r.id)?)))
            .collect()
    }

    fn conductor(&mut self) -> Result<&mut Conductor<IceoryxEndpoint>> {
        self.conductor.as_mut().context("the run was shut down")
    }

    /// The complete command line of role `id` (with any `--wrap` prefix).
    fn command_line(&self, id: ProcessId, exe: &Path, config: &Path) -> Vec<String> {
        let mut words: Vec<String> = self
            .sup
            .opts
            .wrap
            .iter()
            .find(|(w, _)| *w == id)
            .map_or_else(Vec::new, |(_, p)| p.clone());
        words.push(exe.display().to_string());
        words.push(id.role().to_string());
        if let Some(uav) = id.uav() {
            words.extend(["--id".to_string(), uav.to_string()]);
        }
        words.extend([
            "--config".to_string(),
            config.display().to_string(),
            "--run-id".to_string(),
            self.ns.run_id().to_string(),
            "--wait".to_string(),
            self.sup.opts.wait.to_string(),
            // The orchestrator supervises: it names the process a stall waits for, and a
            // child dies with it (PR_SET_PDEATHSIG), so the roles need no watchdog of their own.
            "--watchdog".to_string(),
            "0".to_string(),
        ]);
        if let Some(d) = &self.sup.opts.deploy {
            words.extend([
                "--deploy".to_string(),
                d.file.display().to_string(),
                "--host".to_string(),
                d.placement.hosts()[0].clone(),
            ]);
        }
        if let Some(dir) = &self.sup.opts.latency_dir {
            let file = dir.join(format!("{id}.hops"));
            words.extend(["--latency-out".to_string(), file.display().to_string()]);
        }
        if let Some((_, f)) = self.sup.opts.inject.iter().find(|(p, _)| *p == id) {
            words.extend(["--inject".to_string(), f.to_string()]);
        }
        words
    }

    /// The start-up barrier: every process has created all its ports.
    fn join(&mut self) -> Result<()> {
        let sup = &mut self.sup;
        let conductor = self.conductor.as_ref().context("the run was shut down")?;
        let mut watchdog = Watchdog::new(&sup.opts);
        let limit = startup_limit(sup.opts.watchdog, sup.graph.len());
        let mut pids: Vec<Option<u32>> = sup.roles.iter().map(|r| r.pid).collect();
        while pids.iter().any(Option::is_none) {
            conductor.collect_ready(&mut pids)?;
            for (role, pid) in sup.roles.iter_mut().zip(&pids) {
                role.pid = *pid;
            }
            sup.check_children()?;
            if let Some(role) = sup
                .roles
                .iter()
                .find(|r| r.pid.is_none() && r.exited.is_some())
            {
                let status = role.exited.as_ref().map_or("", |(_, s)| s.as_str());
                let what = match sup.opts.wrap.iter().find(|(id, _)| *id == role.id) {
                    Some((_, words)) => {
                        format!("the wrapper of {} (`{}`)", role.id, words.join(" "))
                    }
                    None => role.id.to_string(),
                };
                bail!(
                    "start-up: {what} {status} before {} joined the swarm",
                    role.id
                );
            }
            let missing = || {
                let m: Vec<String> = sup
                    .roles
                    .iter()
                    .filter(|r| r.pid.is_none())
                    .map(|r| sup.describe(r.id))
                    .collect();
                format!("start-up: waiting for {} to join", m.join(", "))
            };
            watchdog.check_for(limit, &missing)?;
            if pids.iter().any(Option::is_none) {
                conductor.wait(WaitStrategy::Block, SUPERVISION_SLICE)?;
            }
        }
        Ok(())
    }

    /// Stops every child (politely, then by force), reports their exits and removes the
    /// run's shared memory.
    pub fn shutdown(&mut self) {
        let Some(conductor) = self.conductor.take() else {
            return;
        };
        conductor.stop();
        drop(conductor);
        if let Some(mut remote) = self.sup.remote.take() {
            remote.finish();
        }
        self.sup.stop_children();
        match self.ns.cleanup() {
            Ok(r) => tracing::debug!(files = r.files(), "removed the run's shared memory"),
            Err(e) => tracing::warn!("cleanup of run {}: {e}", self.ns.run_id()),
        }
        self.owner = None;
    }
}

impl Supervisor {
    /// Fails if a child has exited before the end of the run, naming it.
    fn check_children(&mut self) -> Result<()> {
        if self.interrupted.load(Ordering::Relaxed) {
            return Err(Interrupted.into());
        }
        let tick = self.last_tick_reached.map_or(0, |t| t + 1);
        if let Some(remote) = self.remote.as_mut() {
            remote.check(tick)?;
        }
        for role in &mut self.roles {
            if let Some(child) = role.child.as_mut()
                && let Some(status) = child.try_wait()?
            {
                role.child = None;
                // A role exits with success only once it has published its last tick; a
                // wrapper (a debugger's batch commands ending) may exit so at any time, which
                // `check_exited` tells apart.
                if status.success() {
                    role.exited = Some((Instant::now(), describe_exit(status)));
                    continue;
                }
                let tail = log_tail(&role.log, 10);
                bail!(
                    "{} exited early: it {} while the swarm was at tick {tick}; last lines of {}:\n{tail}",
                    role.id,
                    describe_exit(status),
                    role.log.display()
                );
            }
        }
        Ok(())
    }

    /// Fails if a role's spawned process exited with success but the swarm still waits: it
    /// has been waiting `waited` on one tick, for longer than [`EXITED_GRACE`] after the exit
    /// (a role that has published its last tick is not waited for). Under `--wrap` that is the
    /// wrapper ending (gdb's batch commands done), which takes the role with it.
    fn check_exited(&self, tick: u64, waited: Duration) -> Result<()> {
        if waited < EXITED_GRACE {
            return Ok(());
        }
        for role in &self.roles {
            let Some((when, status)) = &role.exited else {
                continue;
            };
            if when.elapsed() < EXITED_GRACE {
                continue;
            }
            let alive = role.pid.and_then(ProcState::read);
            let it = match alive {
                Some(s) => format!("{} is still there ({s})", role.id),
                None => format!("{} is gone", role.id),
            };
            match self.opts.wrap.iter().find(|(id, _)| *id == role.id) {
                Some((_, words)) => bail!(
                    "the wrapper of {} (`{}`) {status} while the swarm was at tick {tick}, and \
                     {it}: the swarm cannot go on without it",
                    role.id,
                    words.join(" ")
                ),
                None => bail!(
                    "{} {status} while the swarm was at tick {tick}, before the run's end",
                    role.id
                ),
            }
        }
        Ok(())
    }

    /// Stops every child (after the stop message, politely, then by force) and reports their
    /// exits.
    fn stop_children(&mut self) {
        let deadline = Instant::now() + STOP_GRACE;
        for role in &mut self.roles {
            let Some(mut child) = role.child.take() else {
                continue;
            };
            let status = loop {
                // A stopped process cannot read the stop message: no point waiting for it.
                let stopped = ProcState::read(child.id()).is_some_and(|s| s.is_stopped());
                match child.try_wait() {
                    Ok(Some(s)) => break Some(s),
                    Ok(None) if !stopped && Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                    _ => {
                        let _ = child.kill();
                        break child.wait().ok();
                    }
                }
            };
            match status {
                Some(s) if s.success() => tracing::debug!(process = %role.id, "exited"),
                Some(s) => tracing::info!(process = %role.id, "exited: {s}"),
                None => tracing::warn!(process = %role.id, "could not be reaped"),
            }
        }
        // What a wrapper left behind (the role under a debugger that exited): its group goes.
        for role in &self.roles {
            if let Some(group) = role.group
                && self.opts.wrap.iter().any(|(id, _)| *id == role.id)
                && let Ok(group) = i32::try_from(group)
            {
                // SAFETY: kill has no memory preconditions; the group is the one we spawned.
                unsafe { libc::kill(-group, libc::SIGKILL) };
            }
        }
    }

    /// A process name, marked if the user runs it by hand.
    fn describe(&self, id: ProcessId) -> String {
        if let Some(host) = self
            .roles
            .iter()
            .find(|r| r.id == id)
            .and_then(|r| r.host.as_ref())
        {
            format!("{id} (on host `{host}`)")
        } else if self.opts.external.contains(&id) {
            format!("{id} (external)")
        } else {
            id.to_string()
        }
    }

    /// Whether a process the swarm waits for is stopped (SIGSTOP, a tracer).
    fn a_root_is_stopped(&self, progress: &TickProgress) -> bool {
        stall::analyse(&self.graph, progress)
            .roots
            .iter()
            .any(|root| {
                self.pid_of(root.process)
                    .and_then(ProcState::read)
                    .is_some_and(|s| s.is_stopped())
            })
    }

    /// The role's own process: the one that said it is ready (under `--wrap` not the
    /// wrapper), else what was spawned.
    fn pid_of(&self, id: ProcessId) -> Option<u32> {
        let role = self.roles.iter().find(|r| r.id == id && r.host.is_none())?;
        role.pid.or(role.child.as_ref().map(Child::id))
    }

    /// Who holds tick `k`: the roots of the wait (stall.rs), what `/proc` says of each, and
    /// who waits on them.
    fn stall_report(&self, k: u64, progress: &TickProgress) -> String {
        let report = stall::analyse(&self.graph, progress);
        let mut parts: Vec<String> = report
            .roots
            .iter()
            .map(|root| {
                let state = self
                    .pid_of(root.process)
                    .and_then(ProcState::read)
                    .map_or_else(|| "its state is unknown".to_string(), |s| s.to_string());
                format!(
                    "{} holds tick {k}: it has all its inputs but has not sent {} ({state})",
                    self.describe(root.process),
                    root.missing
                )
            })
            .collect();
        if !report.waiting.is_empty() {
            let w: Vec<String> = report.waiting.iter().map(ToString::to_string).collect();
            parts.push(format!("waiting on it: {}", w.join(", ")));
        }
        parts.join("; ")
    }
}

/// The variable that tells a spawned role the orchestrator's pid, so that it dies with it
/// ([`die_with_parent`]).
const PARENT_PID_VAR: &str = "QUADSWARM_PARENT_PID";

/// Spawns one role with its output into `log`. The child gets SIGKILL when the orchestrator
/// dies (PR_SET_PDEATHSIG), however it dies, so no role outlives its run.
///
/// A role sets that up itself, first thing ([`die_with_parent`]): a spawn without code to run
/// between fork and exec is a `posix_spawn` (a vfork), where a fork would copy the page
/// tables of every shared memory segment the orchestrator has mapped, once per child, and
/// unmap them again at the exec: that was most of the start-up of a large swarm. A role under
/// a wrapper (`--wrap`) is not the spawned process; there the wrapper gets the signal, set
/// between fork and exec as before.
pub(crate) fn spawn(words: &[String], log: &Path) -> Result<Child> {
    spawn_as(words, log, false)
}

/// [`spawn`] for a command that is a wrapper around the role (`--wrap`).
pub(crate) fn spawn_wrapped(words: &[String], log: &Path) -> Result<Child> {
    spawn_as(words, log, true)
}

fn spawn_as(words: &[String], log: &Path, wrapped: bool) -> Result<Child> {
    let file = File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    let parent = std::process::id() as libc::pid_t;
    let mut cmd = Process::new(&words[0]);
    // Its own process group: a Ctrl-C at the terminal reaches only the orchestrator, which
    // then stops the roles in order and keeps the outputs.
    cmd.args(&words[1..])
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(file.try_clone()?)
        .stderr(file);
    if !wrapped {
        cmd.env(PARENT_PID_VAR, parent.to_string());
        return Ok(cmd.spawn()?);
    }
    cmd.env_remove(PARENT_PID_VAR);
    // SAFETY: between fork and exec only async-signal-safe calls (prctl, getppid, kill).
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent died before the prctl: nobody will send the signal.
            if libc::getppid() != parent {
                libc::kill(libc::getpid(), libc::SIGKILL);
            }
            Ok(())
        });
    }
    Ok(cmd.spawn()?)
}

/// In a role spawned by an orchestrator or a host ([`spawn`]): asks for SIGKILL when that
/// parent dies, and exits at once if it is gone already. A role started by hand has no such
/// parent and is left alone.
pub(crate) fn die_with_parent() -> Result<()> {
    let Some(value) = std::env::var_os(PARENT_PID_VAR) else {
        return Ok(());
    };
    let parent: libc::pid_t = value
        .to_str()
        .and_then(|v| v.parse().ok())
        .with_context(|| format!("{PARENT_PID_VAR} is not a process id: {value:?}"))?;
    // SAFETY: prctl and getppid have no memory preconditions.
    unsafe {
        if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) != 0 {
            return Err(std::io::Error::last_os_error()).context("cannot set PR_SET_PDEATHSIG");
        }
        if libc::getppid() != parent {
            bail!("the process that started this role (pid {parent}) is gone");
        }
    }
    Ok(())
}

/// "was killed by SIGKILL", "exited with code 1".
pub(crate) fn describe_exit(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig} ({})", signal_name(sig)),
        _ => format!("ended ({status})"),
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGILL => "SIGILL",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGHUP => "SIGHUP",
        _ => "another signal",
    }
}

impl Drop for ProcessSwarm {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn log_tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

impl Supervisor {
    /// Between two waits of tick `k`: once a slice (supervision costs system calls, a waitpid
    /// per child and /proc reads), checks the children and, once the tick is late, who holds
    /// it.
    fn supervise(
        &mut self,
        k: u64,
        watchdog: &mut Watchdog,
        progress: &dyn Fn() -> TickProgress,
    ) -> Result<()> {
        if self.last_supervision.elapsed() < SUPERVISION_SLICE {
            return Ok(());
        }
        self.last_supervision = Instant::now();
        self.check_children()?;
        self.check_exited(k, watchdog.start.elapsed())?;
        if watchdog.start.elapsed() >= STOPPED_AFTER.min(watchdog.limit) {
            let progress = progress();
            let what = || self.stall_report(k, &progress);
            // A stopped process will not go on by itself: say so without waiting for the
            // watchdog (a stall of a running process may be a loaded machine).
            if !self.opts.patient() && self.a_root_is_stopped(&progress) {
                bail!(
                    "stalled for {:.1} s: {}",
                    watchdog.start.elapsed().as_secs_f64(),
                    what()
                );
            }
            watchdog.check(&what)?;
        }
        Ok(())
    }
}

impl SwarmRuntime for ProcessSwarm {
    fn mode(&self) -> &'static str {
        if self.sup.opts.deploy.is_some() {
            "hosts"
        } else {
            "processes"
        }
    }

    fn tick(&mut self, k: u64, out: &mut FrameBuffers) -> Result<()> {
        let sup = &mut self.sup;
        let conductor = self.conductor.as_mut().context("the run was shut down")?;
        let mut watchdog = Watchdog::new(&sup.opts);
        let wait = sup.opts.wait;
        conductor.gather(k, wait, SUPERVISION_SLICE, out, |progress| {
            sup.supervise(k, &mut watchdog, progress)
        })?;
        sup.last_tick_reached = Some(k);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::cores_by_cut;

    /// A ring of 8 cut for 2 CPUs falls into two arcs of 4: two of its eight edges cross.
    #[test]
    fn a_ring_is_cut_into_arcs_of_equal_size() {
        let n = 8;
        let edges: Vec<[usize; 2]> = (1..=n).map(|i| [i, i % n + 1]).collect();
        let g = quadswarm::CommGraph::new(n, &edges, &[1]).expect("a ring");
        let part = cores_by_cut(&g, 2);
        assert_eq!(part.iter().filter(|&&p| p == 0).count(), 4, "{part:?}");
        let crossing = edges
            .iter()
            .filter(|&&[a, b]| part[a - 1] != part[b - 1])
            .count();
        assert_eq!(crossing, 2, "{part:?}");
        // The leader's UAV in the first part.
        assert_eq!(part[0], 0);
    }
}
