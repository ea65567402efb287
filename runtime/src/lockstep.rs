//! The lockstep runtime over any transport backend: tick-checked inputs, the orchestrator's
//! grants (the bound of `quadswarm::lockstep`), the watchdog, injected faults, and the one
//! role loop the agent, plant and leader plug their step into ([`run_role`]).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use quadswarm::fault::{Fault, FaultKind};
use quadswarm::messages::{Message, Ready, RunControl, Stamped};
use quadswarm::wiring::{InputGroup, Port, ProcessId, Topic};

use crate::latency::{self, Hop};
use crate::transport::SpinBudget;
use crate::transport::{Endpoint, Publish, Subscribe, TransportError, WaitStrategy};

#[derive(Debug, thiserror::Error)]
pub enum LockstepError {
    #[error(transparent)]
    Transport(#[from] TransportError),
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

/// One tick output: stamps each message with its send time (for the hop latencies) and
/// publishes it.
pub struct Outbox<E: Endpoint, T: Message + Stamped> {
    publisher: E::Publisher<T>,
}

impl<E: Endpoint, T: Message + Stamped> Outbox<E, T> {
    /// A publisher of `endpoint` on `port`.
    pub fn open(endpoint: &E, port: Port<T>) -> Result<Self, TransportError> {
        Ok(Self {
            publisher: endpoint.publisher(port)?,
        })
    }

    /// Sends `value`, stamped now; the number of subscribers reached.
    pub fn send(&self, value: T) -> Result<usize, TransportError> {
        self.send_waking(value, true)
    }

    /// Sends `value`, stamped now if this thread records hop latencies (a clock read per
    /// message otherwise spent for nothing), waking its readers only if `wake`.
    pub fn send_waking(&self, mut value: T, wake: bool) -> Result<usize, TransportError> {
        if latency::enabled() {
            value.set_sent_ns(latency::now_ns());
        }
        if wake {
            self.publisher.send(value)
        } else {
            self.publisher.deliver(value)
        }
    }
}

/// One tick-checked input: keeps one message of lookahead, refuses stale ticks, and records
/// its hop's latency when the thread records.
pub struct TickInlet<E: Endpoint, T: Message + Stamped> {
    inlet: E::Subscriber<T>,
    slot: Option<T>,
    topic: Topic,
    hop: Option<Hop>,
    process: String,
}

impl<E: Endpoint, T: Message + Stamped> TickInlet<E, T> {
    /// Subscribes `endpoint` to `port`.
    pub fn open(endpoint: &E, port: Port<T>) -> Result<Self, TransportError> {
        Ok(Self {
            inlet: endpoint.subscriber(port)?,
            slot: None,
            topic: port.topic(),
            hop: Hop::of(port.topic(), endpoint.node()),
            process: endpoint.name().to_string(),
        })
    }

    /// The message of tick `k` if it has arrived. Samples of one publisher arrive in order,
    /// so a message of an earlier tick means a lockstep violation.
    pub fn take(&mut self, k: u64) -> Result<Option<T>, LockstepError> {
        if self.slot.is_none() {
            self.slot = self.inlet.try_recv()?;
            if let Some(m) = &self.slot {
                latency::record(self.hop, m.sent_ns());
            }
        }
        match self.slot {
            Some(m) if m.tick() == k => Ok(self.slot.take()),
            Some(m) if m.tick() < k => Err(LockstepError::WrongTick {
                process: self.process.clone(),
                service: self.topic.to_string(),
                expected: k,
                got: m.tick(),
            }),
            _ => Ok(None),
        }
    }
}

/// How a role process waits, what it is told to do wrong (tests) and what it measures.
#[derive(Debug, Clone, Default)]
pub struct RoleOptions {
    pub wait: WaitStrategy,
    /// Give up after waiting this long for one input; `None` waits for ever.
    pub watchdog: Option<Duration>,
    /// A fault to carry out (tests). Kill and stop act on the whole OS process.
    pub inject: Option<Fault>,
    /// Record the latency of every hop into this role and write it here when the role ends
    /// (`quadswarm bench`).
    pub latency_out: Option<PathBuf>,
}

/// A role's connection to the run: its endpoint, the orchestrator's grants, and the wait loop.
pub struct RoleLink<E: Endpoint> {
    endpoint: E,
    control: E::Subscriber<RunControl>,
    ready: E::Publisher<Ready>,
    opts: RoleOptions,
    granted: u64,
    stopped: bool,
    /// How long this role's waits last (`--wait auto`).
    budget: SpinBudget,
}

impl<E: Endpoint> RoleLink<E> {
    /// Subscribes `endpoint` (the endpoint of `process`) to the grants.
    pub fn new(endpoint: E, process: ProcessId, opts: RoleOptions) -> Result<Self, LockstepError> {
        let control = endpoint.subscriber(Topic::control())?;
        let ready = endpoint.publisher(Topic::ready(process))?;
        Ok(Self {
            endpoint,
            control,
            ready,
            opts,
            granted: 0,
            stopped: false,
            budget: SpinBudget::default(),
        })
    }

    /// Call once every port exists: the orchestrator starts tick 0 when all roles did.
    pub fn announce_ready(&self) -> Result<(), LockstepError> {
        self.ready.send(Ready {
            pid: std::process::id(),
            _pad: 0,
        })?;
        Ok(())
    }

    /// Takes the orchestrator's queued grants; whether there were any.
    fn drain_control(&mut self) -> Result<bool, LockstepError> {
        let mut any = false;
        while let Some(c) = self.control.try_recv()? {
            self.granted = self.granted.max(c.tick_limit);
            self.stopped |= c.stop != 0;
            any = true;
        }
        Ok(any)
    }

    /// Waits until `poll` yields a value, an input of `group` of tick `tick` (the wiring's
    /// `Wiring::awaited`); `None` if the orchestrator stopped the run. `what` names the awaited
    /// input for the watchdog's message. A sleeping wait is woken once the whole group has
    /// come, and not by each of its messages.
    pub fn wait_for_inputs<T>(
        &mut self,
        tick: u64,
        group: InputGroup,
        what: impl Fn() -> String,
        mut poll: impl FnMut(&Self) -> Result<Option<T>, LockstepError>,
    ) -> Result<Option<T>, LockstepError> {
        // The input first: it has usually come, and then neither the grants (a receive) nor
        // the clock (a system call on some machines) are looked at. A stop takes effect at the
        // first input that has not come, or when the grants run out.
        let mut start = None;
        loop {
            if let Some(x) = poll(self)? {
                self.budget
                    .observe(start.map_or(Duration::ZERO, |s: Instant| s.elapsed()));
                return Ok(Some(x));
            }
            let start = *start.get_or_insert_with(Instant::now);
            // A grant that came since the poll may be what it waits for: poll again.
            if self.drain_control()? && !self.stopped {
                continue;
            }
            if self.stopped {
                return Ok(None);
            }
            if let Some(limit) = self.opts.watchdog
                && start.elapsed() > limit
            {
                return Err(LockstepError::Timeout {
                    process: self.endpoint.name().to_string(),
                    waiting_for: what(),
                    seconds: start.elapsed().as_secs_f64(),
                });
            }
            // With a watchdog, look at the clock twice a second; without one (the roles the
            // orchestrator supervises), block: a finite wait costs a timer on some backends.
            let slice = match self.opts.watchdog {
                Some(_) => Duration::from_millis(500),
                None => Duration::MAX,
            };
            let strategy = self.budget.strategy(self.opts.wait, start.elapsed());
            let spin = strategy == WaitStrategy::Spin;
            if !spin && !self.endpoint.expect(tick, group) {
                // Everything came between the poll and now: poll again.
                continue;
            }
            // Only a spinning turn's length says anything (`SpinBudget::turn`).
            let turn = spin.then(Instant::now);
            wait(&self.endpoint, strategy, slice)?;
            if let Some(turn) = turn {
                self.budget.turn(strategy, turn.elapsed());
            }
        }
    }

    /// Starts tick `k`: waits for the orchestrator's grant (the lockstep bound) and carries out
    /// a fault injected at `k`. False if the run was stopped.
    pub fn begin_tick(&mut self, k: u64) -> Result<bool, LockstepError> {
        if !self.wait_for_grant(k)? {
            return Ok(false);
        }
        match self.opts.inject {
            Some(f) if f.tick == k => self.carry_out(f.kind, k)?,
            _ => {}
        }
        Ok(true)
    }

    /// Whether a NaN fault is due at tick `k` (the role corrupts its own numbers).
    pub fn nan_at(&self, k: u64) -> bool {
        Fault::nan_at(self.opts.inject, k)
    }

    fn carry_out(&self, kind: FaultKind, k: u64) -> Result<(), LockstepError> {
        tracing::warn!(tick = k, "injected fault: {kind:?}");
        match kind {
            FaultKind::Kill => raise(libc::SIGKILL),
            FaultKind::Stop => raise(libc::SIGSTOP),
            FaultKind::Hang => loop {
                std::hint::spin_loop();
            },
            FaultKind::Fail => {
                return Err(LockstepError::InjectedFailure {
                    process: self.endpoint.name().to_string(),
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
            .wait_for_inputs(
                k,
                InputGroup::Grant,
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

/// One wait on the endpoint. A wait interrupted by a signal (a process stopped by a debugger
/// or SIGSTOP and continued sees `EINTR`) is a spurious wake-up: the caller drains its inputs
/// and checks again, as after any wake-up. Terminating signals keep their default action, so
/// they never get here.
pub fn wait<E: Endpoint>(
    endpoint: &E,
    strategy: WaitStrategy,
    timeout: Duration,
) -> Result<(), LockstepError> {
    match endpoint.wait(strategy, timeout) {
        Ok(_) | Err(TransportError::Interrupted { .. }) => Ok(()),
        Err(e) => Err(e.into()),
    }
}

/// Whether a role goes on after its step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// The orchestrator stopped the run while the role waited for an input.
    Stopped,
}

/// One role's part of each tick, on any backend `E`.
pub trait RoleStep<E: Endpoint> {
    type Error: From<LockstepError>;

    /// Before tick 0, once the start-up barrier is passed (the plant publishes its first
    /// state here).
    fn start(&mut self, _link: &mut RoleLink<E>) -> Result<Flow, Self::Error> {
        Ok(Flow::Continue)
    }

    /// Tick `k`, once the orchestrator has granted it.
    fn tick(&mut self, link: &mut RoleLink<E>, k: u64) -> Result<Flow, Self::Error>;
}

/// The one role loop: announce readiness, then for every tick wait for the orchestrator's
/// grant (the lockstep bound) and carry out any injected fault, then the role's step.
pub fn run_role<E: Endpoint, R: RoleStep<E>>(
    link: RoleLink<E>,
    ticks: u64,
    role: R,
) -> Result<(), R::Error> {
    let latency_out = link.opts.latency_out.clone();
    if latency_out.is_some() {
        latency::enable();
    }
    let result = role_loop(link, ticks, role);
    if let (Some(path), Some(hops)) = (latency_out, latency::take())
        && let Err(e) = hops.write(&path)
    {
        tracing::warn!("cannot write the hop latencies to {}: {e}", path.display());
    }
    result
}

fn role_loop<E: Endpoint, R: RoleStep<E>>(
    mut link: RoleLink<E>,
    ticks: u64,
    mut role: R,
) -> Result<(), R::Error> {
    link.announce_ready()?;
    if role.start(&mut link)? == Flow::Stopped {
        tracing::info!("stopped by the orchestrator before tick 0");
        return Ok(());
    }
    for k in 0..ticks {
        let _tick = tracing::debug_span!("tick", k).entered();
        if !link.begin_tick(k)? || role.tick(&mut link, k)? == Flow::Stopped {
            tracing::info!(tick = k, "stopped by the orchestrator");
            return Ok(());
        }
    }
    tracing::info!(ticks, "done");
    Ok(())
}
