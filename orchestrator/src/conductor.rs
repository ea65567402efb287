//! The orchestrator's side of the lockstep protocol, on any transport backend: its ports, the
//! start-up barrier, the gathering of each tick, the grants and the stop. The process runtime
//! (processes.rs) and the threads runtime (threads.rs) differ only in how they start and
//! supervise their roles.

use std::time::{Duration, Instant};

use anyhow::Result;
use quadswarm::lockstep;
use quadswarm::messages::{
    Command, ControllerTelemetry, Message, PlantState, Ready, Reference, RunControl, SharedData,
    Stamped,
};
use quadswarm::wiring::{Port, ProcessId, Topic};
use quadswarm_runtime::lockstep::{LockstepError, TickInlet, wait};
use quadswarm_runtime::transport::SpinBudget;
use quadswarm_runtime::transport::{Endpoint, Publish, Subscribe, WaitStrategy};

use crate::runtime::FrameBuffers;
use crate::stall::TickProgress;

/// The orchestrator's ports. Drop it before the run's resources are removed.
pub struct Conductor<E: Endpoint> {
    states: Vec<TickInlet<E, PlantState>>,
    /// To find who holds a stalled tick (stall.rs) and for `replay.mcap`; sends to it wake
    /// nobody.
    shared: Vec<TickInlet<E, SharedData>>,
    commands: Vec<TickInlet<E, Command>>,
    telemetry: Vec<TickInlet<E, ControllerTelemetry>>,
    reference: TickInlet<E, Reference>,
    control: E::Publisher<RunControl>,
    /// Per role, in [`ProcessId::all`] order.
    ready: Vec<E::Subscriber<Ready>>,
    endpoint: E,
    /// No grant beyond this tick: the roles then wait, alive, after it (`quadswarm bench`
    /// reads their CPU time before it stops them).
    grant_cap: u64,
    /// What has arrived of the tick being gathered; empty between ticks (kept, not
    /// reallocated, since `gather` runs every tick).
    got: Gathered,
    /// How long the orchestrator's waits for a tick last (`--wait auto`).
    budget: SpinBudget,
}

/// What has arrived of one tick.
struct Gathered {
    states: Vec<Option<PlantState>>,
    shared: Vec<Option<SharedData>>,
    commands: Vec<Option<Command>>,
    telemetry: Vec<Option<ControllerTelemetry>>,
    reference: Option<Reference>,
}

impl Gathered {
    fn new(n: usize) -> Self {
        Self {
            states: vec![None; n],
            shared: vec![None; n],
            commands: vec![None; n],
            telemetry: vec![None; n],
            reference: None,
        }
    }

    fn progress(&self) -> TickProgress {
        fn has<T>(v: &[Option<T>]) -> Vec<bool> {
            v.iter().map(Option::is_some).collect()
        }
        TickProgress {
            state: has(&self.states),
            shared: has(&self.shared),
            command: has(&self.commands),
            telemetry: has(&self.telemetry),
            reference: self.reference.is_some(),
        }
    }
}

/// The orchestrator's subscribers of one per-UAV topic, UAVs `1..=n` in order.
fn per_uav<E: Endpoint, T: Message + Stamped>(
    endpoint: &E,
    n: usize,
    port: fn(usize) -> Port<T>,
) -> Result<Vec<TickInlet<E, T>>> {
    (1..=n)
        .map(|i| Ok(TickInlet::open(endpoint, port(i))?))
        .collect()
}

/// Fills `slots` from `inlets` with tick `k`; true when all are there.
fn fill<E: Endpoint, T: Message + Stamped>(
    inlets: &mut [TickInlet<E, T>],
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

impl<E: Endpoint> Conductor<E> {
    /// Opens every port of the orchestrator of a swarm of `uavs` on `endpoint`.
    pub fn open(endpoint: E, uavs: usize) -> Result<Self> {
        let ready = ProcessId::all(uavs)
            .into_iter()
            .map(|p| endpoint.subscriber(Topic::ready(p)))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            control: endpoint.publisher(Topic::control())?,
            states: per_uav(&endpoint, uavs, Topic::state)?,
            shared: per_uav(&endpoint, uavs, Topic::shared)?,
            commands: per_uav(&endpoint, uavs, Topic::command)?,
            telemetry: per_uav(&endpoint, uavs, Topic::telemetry)?,
            reference: TickInlet::open(&endpoint, Topic::reference())?,
            ready,
            endpoint,
            grant_cap: u64::MAX,
            got: Gathered::new(uavs),
            budget: SpinBudget::default(),
        })
    }

    /// Grants no tick at or beyond `ticks`.
    pub fn cap_grants(&mut self, ticks: u64) {
        self.grant_cap = ticks;
    }

    /// Records the pid of every role whose `ready` message has arrived (slots in
    /// [`ProcessId::all`] order).
    pub fn collect_ready(&self, pids: &mut [Option<u32>]) -> Result<()> {
        for (pid, inlet) in pids.iter_mut().zip(&self.ready) {
            if let Some(r) = inlet.try_recv()? {
                *pid = Some(r.pid);
            }
        }
        Ok(())
    }

    /// Sleeps until a role sends something, at most `timeout`.
    pub fn wait(&self, strategy: WaitStrategy, timeout: Duration) -> Result<()> {
        Ok(wait(&self.endpoint, strategy, timeout)?)
    }

    /// Sends the grant due once `received` ticks are complete, if one is (the lockstep bound).
    pub fn grant_after(&self, received: u64) -> Result<()> {
        if let Some(tick_limit) = lockstep::grant_after(received) {
            self.control.send(RunControl {
                tick_limit: tick_limit.min(self.grant_cap),
                stop: 0,
                _pad: 0,
            })?;
        }
        Ok(())
    }

    /// Tells every role to stop (best effort: a role that is gone cannot hear it).
    pub fn stop(&self) {
        let _ = self.control.send(RunControl {
            tick_limit: 0,
            stop: 1,
            _pad: 0,
        });
    }

    /// Waits until every state, shared datum, command and telemetry and the reference of tick
    /// `k` have arrived, into `out`, then grants what is due. Between two waits of at most
    /// `slice` it calls `supervise`, which may fail the tick, with a way to see what has
    /// arrived so far (built only when asked: a tick has many wake-ups).
    pub fn gather(
        &mut self,
        k: u64,
        strategy: WaitStrategy,
        slice: Duration,
        out: &mut FrameBuffers,
        mut supervise: impl FnMut(&dyn Fn() -> TickProgress) -> Result<()>,
    ) -> Result<()> {
        let got = &mut self.got;
        let start = Instant::now();
        loop {
            let a = fill(&mut self.states, &mut got.states, k)?;
            let b = fill(&mut self.shared, &mut got.shared, k)?;
            let c = fill(&mut self.commands, &mut got.commands, k)?;
            let d = fill(&mut self.telemetry, &mut got.telemetry, k)?;
            if got.reference.is_none() {
                got.reference = self.reference.take(k)?;
            }
            if a && b && c && d && got.reference.is_some() {
                break;
            }
            supervise(&|| got.progress())?;
            let turn_strategy = self.budget.strategy(strategy, start.elapsed());
            let turn = Instant::now();
            wait(&self.endpoint, turn_strategy, slice)?;
            self.budget.turn(turn_strategy, turn.elapsed());
        }
        self.budget.observe(start.elapsed());
        self.grant_after(k + 1)?;
        // Taking empties the slots for the next tick.
        let got = &mut self.got;
        out.states.clear();
        out.states
            .extend(got.states.iter_mut().filter_map(Option::take));
        out.shared.clear();
        out.shared
            .extend(got.shared.iter_mut().filter_map(Option::take));
        out.commands.clear();
        out.commands
            .extend(got.commands.iter_mut().filter_map(Option::take));
        out.telemetry.clear();
        out.telemetry
            .extend(got.telemetry.iter_mut().filter_map(Option::take));
        out.reference = got.reference.take().unwrap_or_default();
        Ok(())
    }
}
