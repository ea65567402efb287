//! The swarm as OS processes: one per agent, one per plant, one leader, spawned and supervised
//! here, talking over the transport seam in lockstep (see `quadswarm::lockstep`).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use quadswarm::Scenario;
use quadswarm::lockstep::{self, LockstepError, ORCHESTRATOR, TickInlet, WINDOW};
use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Ready, Reference, RunControl};
use quadswarm::transport::{Endpoint, Inlet, Outlet, RunNamespace, WaitStrategy};

use crate::runtime::{FrameBuffers, SwarmRuntime};

/// Options of a process run.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    pub wait: WaitStrategy,
    /// Give up when no progress was made for this long.
    pub watchdog: Duration,
    /// The executable to start the role processes with (default: this one, which has the
    /// `agent`, `plant` and `leader` subcommands).
    pub executable: Option<PathBuf>,
    /// Processes (by name, e.g. `agent-3`) the user starts by hand: not spawned; their command
    /// lines are printed.
    pub external: Vec<String>,
    /// Processes spawned under a tool: name and the command prefix (e.g. `valgrind ...`).
    pub wrap: Vec<(String, Vec<String>)>,
}

impl ProcessOptions {
    /// With an external or wrapped process the run may pause for any time (a breakpoint, a
    /// slow tool): watchdogs then report whom they wait for instead of failing.
    fn patient(&self) -> bool {
        !self.external.is_empty() || !self.wrap.is_empty()
    }
}

/// A process name from the user's `agent:3`, `plant:2` or `leader`.
pub fn process_name(spec: &str) -> Result<String, String> {
    match spec.split_once(':') {
        None if spec == lockstep::LEADER => Ok(spec.to_string()),
        Some((role @ ("agent" | "plant"), id)) if id.parse::<usize>().is_ok_and(|i| i > 0) => {
            Ok(format!("{role}-{id}"))
        }
        _ => Err(format!(
            "`{spec}`: expected agent:<id>, plant:<id> or leader"
        )),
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
        let waited = self.start.elapsed();
        if self.patient {
            if self.last_report.elapsed() >= PATIENT_REPORT {
                self.last_report = Instant::now();
                eprintln!(
                    "still waiting ({:.0} s) for {}",
                    waited.as_secs_f64(),
                    what()
                );
            }
            return Ok(());
        }
        if waited > self.limit {
            bail!(
                "no progress for {:.0} s: waiting for {}",
                waited.as_secs_f64(),
                what()
            );
        }
        Ok(())
    }
}

/// How often a patient watchdog says whom it waits for.
const PATIENT_REPORT: Duration = Duration::from_secs(3);

/// One spawned role process.
struct Role {
    name: String,
    child: Option<Child>,
    log: PathBuf,
}

/// The orchestrator's own ports (dropped before the run's shared memory is removed).
struct Ports {
    states: Vec<TickInlet<PlantState>>,
    commands: Vec<TickInlet<Command>>,
    telemetry: Vec<TickInlet<ControllerTelemetry>>,
    reference: TickInlet<Reference>,
    control: Outlet<RunControl>,
    endpoint: Endpoint,
}

/// The running swarm. Dropping it stops every child and removes the run's shared memory.
pub struct ProcessSwarm {
    ns: RunNamespace,
    roles: Vec<Role>,
    ports: Option<Ports>,
    opts: ProcessOptions,
    interrupted: Arc<AtomicBool>,
    last_tick_reached: Option<u64>,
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
        // Runs that crashed before cleaning up leave namespaces nobody uses.
        if let Ok(stale) = RunNamespace::cleanup_stale(Duration::from_secs(60)) {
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
        let endpoint = Endpoint::new(&ns, ORCHESTRATOR, lockstep::sizing(n))?;
        let mut names: Vec<String> = vec![lockstep::LEADER.to_string()];
        for i in 1..=n {
            names.push(lockstep::plant_name(i));
            names.push(lockstep::agent_name(i));
        }
        let wake: Vec<&str> = names.iter().map(String::as_str).collect();
        let control = endpoint.publisher(lockstep::CONTROL, &wake)?;
        let states = (1..=n)
            .map(|i| tick_inlet(&endpoint, lockstep::state_service(i)))
            .collect::<Result<_>>()?;
        let commands = (1..=n)
            .map(|i| tick_inlet(&endpoint, lockstep::command_service(i)))
            .collect::<Result<_>>()?;
        let telemetry = (1..=n)
            .map(|i| tick_inlet(&endpoint, lockstep::telemetry_service(i)))
            .collect::<Result<_>>()?;
        let reference = tick_inlet(&endpoint, lockstep::REFERENCE.to_string())?;
        let ready: Vec<Inlet<Ready>> = names
            .iter()
            .map(|p| endpoint.subscriber(&lockstep::ready_service(p)))
            .collect::<Result<_, _>>()?;

        let logs = out_dir.join("logs");
        std::fs::create_dir_all(&logs)
            .with_context(|| format!("cannot create {}", logs.display()))?;
        let mut swarm = Self {
            ns,
            roles: Vec::new(),
            ports: Some(Ports {
                states,
                commands,
                telemetry,
                reference,
                control,
                endpoint,
            }),
            opts,
            interrupted,
            last_tick_reached: None,
        };
        let exe = match &swarm.opts.executable {
            Some(p) => p.clone(),
            None => std::env::current_exe().context("cannot locate the running executable")?,
        };
        for name in swarm
            .opts
            .external
            .iter()
            .chain(swarm.opts.wrap.iter().map(|(n, _)| n))
        {
            if !names.contains(name) {
                bail!("there is no process `{name}` in this scenario ({n} UAVs)");
            }
        }
        // With a process paused in a debugger the others must wait for ever.
        let watchdog = if swarm.opts.patient() {
            0.0
        } else {
            swarm.opts.watchdog.as_secs_f64()
        };
        let mut commands = String::new();
        for name in &names {
            let (role, id) = match name.split_once('-') {
                Some((role, id)) => (role.to_string(), Some(id.to_string())),
                None => (name.clone(), None),
            };
            let mut args = vec![
                role,
                "--config".to_string(),
                config.display().to_string(),
                "--run-id".to_string(),
                swarm.ns.run_id().to_string(),
                "--wait".to_string(),
                swarm.opts.wait.to_string(),
                "--watchdog".to_string(),
                watchdog.to_string(),
            ];
            if let Some(id) = id {
                args.splice(1..1, ["--id".to_string(), id]);
            }
            let prefix: &[String] = swarm
                .opts
                .wrap
                .iter()
                .find(|(n, _)| n == name)
                .map_or(&[], |(_, p)| p.as_slice());
            let mut words: Vec<String> = prefix.to_vec();
            words.push(exe.display().to_string());
            words.extend(args);
            let line = shlex::try_join(words.iter().map(String::as_str))
                .unwrap_or_else(|_| words.join(" "));
            commands.push_str(&line);
            commands.push('\n');
            let log = logs.join(format!("{name}.log"));
            if swarm.opts.external.contains(name) {
                println!(
                    "external process {name}: start it yourself (the swarm waits for it):\n  {line}"
                );
                swarm.roles.push(Role {
                    name: name.clone(),
                    child: None,
                    log,
                });
                continue;
            }
            tracing::info!("spawn {line}");
            let file =
                File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
            let child = Process::new(&words[0])
                .args(&words[1..])
                .stdin(Stdio::null())
                .stdout(file.try_clone()?)
                .stderr(file)
                .spawn()
                .with_context(|| format!("cannot start {name} ({})", words[0]))?;
            swarm.roles.push(Role {
                name: name.clone(),
                child: Some(child),
                log,
            });
        }
        // Every command line, complete: any process can be started by hand from it.
        let _ = std::fs::write(out_dir.join("commands.txt"), commands);
        swarm.join(&ready, &names)?;
        swarm.ports()?.control.send(RunControl {
            tick_limit: WINDOW,
            stop: 0,
            _pad: 0,
        })?;
        Ok(swarm)
    }

    fn ports(&mut self) -> Result<&mut Ports> {
        self.ports.as_mut().context("the run was shut down")
    }

    /// The start-up barrier: every process has created all its ports.
    fn join(&mut self, ready: &[Inlet<Ready>], names: &[String]) -> Result<()> {
        let mut joined = vec![false; ready.len()];
        let mut watchdog = Watchdog::new(&self.opts);
        while !joined.iter().all(|&j| j) {
            for (j, inlet) in joined.iter_mut().zip(ready) {
                if inlet.try_recv()?.is_some() {
                    *j = true;
                }
            }
            self.check_children()?;
            let missing = || {
                let m: Vec<String> = joined
                    .iter()
                    .zip(names)
                    .filter(|(j, _)| !**j)
                    .map(|(_, n)| self.describe(n))
                    .collect();
                format!("start-up: {} to join", m.join(", "))
            };
            watchdog.check(&missing)?;
            if !joined.iter().all(|&j| j) {
                let ep = &self.ports()?.endpoint;
                lockstep::wait(ep, WaitStrategy::Block, Duration::from_millis(100))?;
            }
        }
        Ok(())
    }

    /// Fails if a child has exited before the end of the run, naming it.
    fn check_children(&mut self) -> Result<()> {
        if self.interrupted.load(Ordering::Relaxed) {
            bail!("interrupted");
        }
        for role in &mut self.roles {
            if let Some(child) = role.child.as_mut()
                && let Some(status) = child.try_wait()?
            {
                role.child = None;
                // A role exits with success only once it has published its last tick.
                if status.success() {
                    continue;
                }
                let tail = log_tail(&role.log, 10);
                bail!(
                    "{} exited early ({status}) at tick {}; last lines of {}:\n{tail}",
                    role.name,
                    self.last_tick_reached.map_or("-".into(), |t| t.to_string()),
                    role.log.display()
                );
            }
        }
        Ok(())
    }

    /// Stops every child (politely, then by force), reports their exits and removes the
    /// run's shared memory.
    pub fn shutdown(&mut self) {
        let Some(ports) = self.ports.take() else {
            return;
        };
        let _ = ports.control.send(RunControl {
            tick_limit: 0,
            stop: 1,
            _pad: 0,
        });
        drop(ports);
        let deadline = Instant::now() + Duration::from_secs(3);
        for role in &mut self.roles {
            let Some(mut child) = role.child.take() else {
                continue;
            };
            let status = loop {
                match child.try_wait() {
                    Ok(Some(s)) => break Some(s),
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                    _ => {
                        let _ = child.kill();
                        break child.wait().ok();
                    }
                }
            };
            match status {
                Some(s) if s.success() => tracing::debug!(process = %role.name, "exited"),
                Some(s) => tracing::warn!(process = %role.name, "exited: {s}"),
                None => tracing::warn!(process = %role.name, "could not be reaped"),
            }
        }
        match self.ns.cleanup() {
            Ok(r) => tracing::debug!(files = r.files(), "removed the run's shared memory"),
            Err(e) => tracing::warn!("cleanup of run {}: {e}", self.ns.run_id()),
        }
    }

    /// A process name, marked if the user runs it by hand.
    fn describe(&self, name: &str) -> String {
        if self.opts.external.iter().any(|e| e == name) {
            format!("{name} (external)")
        } else {
            name.to_string()
        }
    }

    fn wait_round(&mut self, what: &dyn Fn() -> String, watchdog: &mut Watchdog) -> Result<()> {
        self.check_children()?;
        watchdog.check(what)?;
        let wait = self.opts.wait;
        lockstep::wait(&self.ports()?.endpoint, wait, Duration::from_millis(200))?;
        Ok(())
    }
}

impl Drop for ProcessSwarm {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn tick_inlet<T: quadswarm::transport::Message + quadswarm::messages::Ticked>(
    endpoint: &Endpoint,
    service: String,
) -> Result<TickInlet<T>> {
    Ok(TickInlet::new(endpoint.subscriber(&service)?, ORCHESTRATOR))
}

fn log_tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

/// Fills `slots` from `inlets` with tick `k`; true when all are there.
fn gather<T: quadswarm::transport::Message + quadswarm::messages::Ticked>(
    inlets: &mut [TickInlet<T>],
    slots: &mut [Option<T>],
    k: u64,
) -> Result<bool, LockstepError> {
    for (slot, inlet) in slots.iter_mut().zip(inlets.iter_mut()) {
        if slot.is_none() {
            *slot = inlet.take(k)?;
        }
    }
    Ok(slots.iter().all(Option::is_some))
}

impl SwarmRuntime for ProcessSwarm {
    fn tick(&mut self, k: u64, out: &mut FrameBuffers) -> Result<()> {
        let n = self.ports()?.states.len();
        let mut states = vec![None; n];
        let mut commands = vec![None; n];
        let mut telemetry = vec![None; n];
        let mut reference = None;
        let mut watchdog = Watchdog::new(&self.opts);
        let external = self.opts.external.clone();
        loop {
            let p = self.ports()?;
            let a = gather(&mut p.states, &mut states, k)?;
            let b = gather(&mut p.commands, &mut commands, k)?;
            let c = gather(&mut p.telemetry, &mut telemetry, k)?;
            if reference.is_none() {
                reference = p.reference.take(k)?;
            }
            if a && b && c && reference.is_some() {
                break;
            }
            let external = &external;
            let missing = || {
                let mut m: Vec<String> = Vec::new();
                let mut add =
                    |slots: Vec<usize>, service: fn(usize) -> String, from: fn(usize) -> String| {
                        m.extend(slots.into_iter().map(|i| {
                            let p = from(i + 1);
                            let ext = if external.contains(&p) {
                                " (external)"
                            } else {
                                ""
                            };
                            format!("{} from {p}{ext}", service(i + 1))
                        }));
                    };
                add(
                    missing_ids(&states),
                    lockstep::state_service,
                    lockstep::plant_name,
                );
                add(
                    missing_ids(&commands),
                    lockstep::command_service,
                    lockstep::agent_name,
                );
                add(
                    missing_ids(&telemetry),
                    lockstep::telemetry_service,
                    lockstep::agent_name,
                );
                if reference.is_none() {
                    m.push(format!("{} from {}", lockstep::REFERENCE, lockstep::LEADER));
                }
                format!("tick {k}: {}", m.join(", "))
            };
            self.wait_round(&missing, &mut watchdog)?;
        }
        self.last_tick_reached = Some(k);
        if let Some(tick_limit) = lockstep::grant_after(k + 1) {
            self.ports()?.control.send(RunControl {
                tick_limit,
                stop: 0,
                _pad: 0,
            })?;
        }
        out.states.clear();
        out.states.extend(states.into_iter().flatten());
        out.commands.clear();
        out.commands.extend(commands.into_iter().flatten());
        out.telemetry.clear();
        out.telemetry.extend(telemetry.into_iter().flatten());
        out.reference = reference.unwrap_or_default();
        Ok(())
    }
}

fn missing_ids<T>(slots: &[Option<T>]) -> Vec<usize> {
    slots
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| i)
        .collect()
}
