//! Limits every service of a run is created with.

/// The capacity limits of every service of a run. iceoryx2 fixes them when the first process
/// creates a service; a process that opens it later with larger requirements fails. So every
/// process of a run must use the same `ServiceSizing` for every service (the transport does
/// exactly that), and the values must be large enough for the widest service of the run.
///
/// Pub-sub services use `max_publishers`, `max_subscribers`, `max_nodes` and `buffer_size`
/// (queue depth of each publisher→subscriber connection); event (wake-up) services use
/// `max_listeners`, `max_notifiers` and `max_nodes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSizing {
    pub max_publishers: usize,
    pub max_subscribers: usize,
    /// Processes (nodes) that may open one service.
    pub max_nodes: usize,
    /// Samples a subscriber may have queued per publisher: how many ticks a sender may run
    /// ahead of a receiver. With safe overflow off, one more is a
    /// [`TransportError::BufferFull`](crate::transport::TransportError::BufferFull).
    pub buffer_size: usize,
    /// Listeners per inbox. 1: a second process with the same name fails instead of
    /// silently stealing wake-ups.
    pub max_listeners: usize,
    /// Notifiers per inbox. An [`Endpoint`](super::Endpoint) creates at most one notifier per
    /// receiver inbox, shared by all its outlets, so this is bounded by the number of processes.
    pub max_notifiers: usize,
}

/// Head-room over the processes and ports the swarm itself needs: the orchestrator, a
/// recorder, a monitoring tool or a test probe may open the same services.
const SPARE: usize = 4;

impl ServiceSizing {
    /// Limits for a swarm of `uavs` vehicles where a sender may be at most `window` ticks
    /// ahead of a receiver (`window` is clamped to at least 1).
    ///
    /// Reasoning, with N = `uavs` and 2N + 1 simulation processes (N agents, N plants, one
    /// leader) plus the orchestrator:
    /// * `max_subscribers = N + SPARE`: the widest fan-out is the leader's reference read by
    ///   all N agents (iceoryx2's default of 8 breaks at N > 8);
    /// * `max_publishers = N + SPARE`: an all-to-all topic written by every agent needs N
    ///   (default 2);
    /// * `max_nodes = 2N + 2 + SPARE`: a service is never opened by more than every process
    ///   of the run (default 20 breaks at N > 9);
    /// * `max_notifiers = max_nodes`: one notifier per sending process per inbox;
    /// * `max_listeners = 1`: one inbox listener per process;
    /// * `buffer_size = window`.
    ///
    /// None of the values is below iceoryx2's defaults (8 subscribers, 2 publishers,
    /// 20 nodes). The cost is memory, linear in the limits: a publisher's data segment holds
    /// about `max_subscribers * (buffer_size + 2)` samples, a few hundred kB at N = 100.
    pub fn for_swarm(uavs: usize, window: usize) -> Self {
        let processes = 2 * uavs + 2;
        let max_nodes = (processes + SPARE).max(20);
        Self {
            max_publishers: (uavs + SPARE).max(2),
            max_subscribers: (uavs + SPARE).max(8),
            max_nodes,
            buffer_size: window.max(1),
            max_listeners: 1,
            max_notifiers: max_nodes,
        }
    }
}

/// The port limits of one pub-sub service, for a service whose readers and writers are known
/// (see [`Endpoint::with_limits`](super::Endpoint::with_limits)). Per-port bookkeeping in
/// every process grows with these, so a run sized by its widest service pays that width on
/// every port.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PortLimits {
    pub publishers: usize,
    pub subscribers: usize,
}

impl PortLimits {
    /// Processes that may open the service: one per port at most.
    pub fn nodes(&self) -> usize {
        self.publishers + self.subscribers
    }
}

/// Limits of the services of a run whose wiring is known, per service: pub-sub services by
/// name, inboxes (wake-up event services) by the name of the process that owns them, as the
/// number of processes that may wake it. Services not named use [`ServiceSizing`]'s limits.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunLimits {
    pub services: std::collections::HashMap<String, PortLimits>,
    pub inboxes: std::collections::HashMap<String, usize>,
    /// Per process that has a doorbell (doorbell.rs): the services it awaits, in its groups
    /// (`Wiring::awaited`). A send on one of them rings the receiver's doorbell instead of
    /// notifying its inbox.
    pub doorbells: std::collections::HashMap<String, Vec<Vec<String>>>,
}

impl RunLimits {
    /// Where `service` is in `process`'s doorbell: its slot and group.
    pub fn doorbell_slot(&self, process: &str, service: &str) -> Option<(usize, usize)> {
        let groups = self.doorbells.get(process)?;
        let mut slot = 0;
        for (g, services) in groups.iter().enumerate() {
            if let Some(i) = services.iter().position(|s| s == service) {
                return Some((slot + i, g));
            }
            slot += services.len();
        }
        None
    }

    /// The sizes of `process`'s groups, if it has a doorbell.
    pub fn doorbell_groups(&self, process: &str) -> Option<Vec<usize>> {
        Some(self.doorbells.get(process)?.iter().map(Vec::len).collect())
    }
}
