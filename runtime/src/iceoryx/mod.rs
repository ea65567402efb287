//! The shared-memory backend: iceoryx2 0.10, the processes of a run on one machine.
//!
//! This module is the only place that uses iceoryx2; everything else sees the seam
//! ([`crate::transport`]). What is iceoryx2's own idea stays here:
//!
//! * [`RunNamespace`]: isolates one run (file prefix + root directory) and cleans it up.
//! * [`Endpoint`]: one per process; owns the process's inbox (an event service
//!   `wake/<process>`) and creates ports by service name: [`Outlet`] (publish, then notify the
//!   receivers' inboxes) and [`Inlet`] (receive copies).
//! * [`ServiceSizing`] / [`RunLimits`]: iceoryx2 fixes a service's limits when the first
//!   process creates it, so every process opens every service with the same limits, computed
//!   from the run's wiring ([`run_limits`]).
//! * [`pingpong`]: the round trip between two processes over these same ports, the transport
//!   floor a tick is compared with.
//! * [`IceoryxTransport`] / [`IceoryxEndpoint`]: the seam on top: service names are the
//!   topics' names, and whom a send wakes comes from the wiring, never from the caller.

mod doorbell;
mod endpoint;
mod namespace;
pub mod pingpong;
mod service;
mod sizing;
mod timer;

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use quadswarm::CommGraph;
use quadswarm::deploy::Placement;
use quadswarm::lockstep::QUEUE_DEPTH;
use quadswarm::messages::Message;
use quadswarm::wiring::{InputGroup, Node, Port, ProcessId, Topic, Wiring};

pub use endpoint::{Endpoint, Inlet, Outlet};
pub use service::SemaphoreIpc;

/// The iceoryx2 service variant of every process of a run (service.rs).
pub(crate) type Svc = SemaphoreIpc;
pub use namespace::{
    CleanupReport, MAX_RUN_ID_LEN, ROOT_BASE, RunNamespace, RunOwner, check_run_id,
};
pub use sizing::{PortLimits, RunLimits, ServiceSizing};

use crate::transport::{self, Publish, Result, Subscribe, WaitOutcome, WaitStrategy};

/// One run over shared memory: its namespace, and the limits and wake lists of its wiring.
#[derive(Debug, Clone)]
pub struct IceoryxTransport {
    ns: RunNamespace,
    sizing: ServiceSizing,
    limits: RunLimits,
    /// Per topic, the inboxes a send wakes.
    wakes: Arc<HashMap<Topic, Vec<String>>>,
}

impl IceoryxTransport {
    /// The run `ns` over `graph`. Every process of the run builds the same one.
    pub fn new(ns: RunNamespace, graph: &CommGraph) -> Self {
        Self::on_host(ns, graph, &Placement::single(graph.len()), 0)
    }

    /// The part of the run `ns` over `graph` on host `host` of `placement`: a send wakes the
    /// readers on this host, and the host's bridge if a reader is elsewhere.
    pub fn on_host(
        ns: RunNamespace,
        graph: &CommGraph,
        placement: &Placement,
        host: usize,
    ) -> Self {
        let wiring = Wiring::new(graph);
        let wakes = wiring
            .topics()
            .into_iter()
            .map(|t| (t, placement.wakes_on(&wiring, t, host)))
            .collect();
        Self {
            ns,
            sizing: sizing(graph.len()),
            limits: run_limits(graph),
            wakes: Arc::new(wakes),
        }
    }

    pub fn namespace(&self) -> &RunNamespace {
        &self.ns
    }
}

impl transport::Transport for IceoryxTransport {
    type Endpoint = IceoryxEndpoint;

    fn endpoint(&self, node: Node) -> Result<IceoryxEndpoint> {
        let raw = Endpoint::with_limits(
            &self.ns,
            &node.to_string(),
            self.sizing,
            self.limits.clone(),
        )?;
        Ok(IceoryxEndpoint {
            raw,
            node,
            wakes: Arc::clone(&self.wakes),
        })
    }
}

/// A node's [`Endpoint`], opening ports by typed topic.
#[derive(Debug)]
pub struct IceoryxEndpoint {
    raw: Endpoint,
    node: Node,
    wakes: Arc<HashMap<Topic, Vec<String>>>,
}

impl transport::Endpoint for IceoryxEndpoint {
    type Publisher<T: Message> = Outlet<T>;
    type Subscriber<T: Message> = Inlet<T>;

    fn name(&self) -> &str {
        self.raw.name()
    }

    fn node(&self) -> Node {
        self.node
    }

    fn publisher<T: Message>(&self, port: Port<T>) -> Result<Outlet<T>> {
        let topic = port.topic();
        let wake: Vec<&str> = self
            .wakes
            .get(&topic)
            .map(|w| w.iter().map(String::as_str).collect())
            .unwrap_or_default();
        self.raw.publisher(&topic.to_string(), &wake)
    }

    fn subscriber<T: Message>(&self, port: Port<T>) -> Result<Inlet<T>> {
        self.raw.subscriber(&port.topic().to_string())
    }

    fn wait(&self, strategy: WaitStrategy, timeout: Duration) -> Result<WaitOutcome> {
        self.raw.wait(strategy, timeout)
    }

    fn expect(&self, tick: u64, group: InputGroup) -> bool {
        self.raw.expect(tick, group as usize)
    }
}

impl<T: Message> Publish<T> for Outlet<T> {
    fn send(&self, value: T) -> Result<usize> {
        Outlet::send(self, value)
    }

    fn deliver(&self, value: T) -> Result<usize> {
        Outlet::deliver(self, value)
    }

    fn subscriber_count(&self) -> usize {
        Outlet::subscriber_count(self)
    }
}

impl<T: Message> Subscribe<T> for Inlet<T> {
    fn try_recv(&self) -> Result<Option<T>> {
        Inlet::try_recv(self)
    }

    fn publisher_count(&self) -> usize {
        Inlet::publisher_count(self)
    }
}

/// The sizing of every service of a run of `uavs` vehicles: queues of [`QUEUE_DEPTH`] (the
/// lockstep bound). The widest fan-out is the orchestrator's `control`, read by all `2N + 1`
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

/// How many processes may wake each process's inbox (the wake lists of the wiring): every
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
        doorbells: ProcessId::all(graph.len())
            .into_iter()
            .map(|p| {
                let groups = wiring.awaited(p);
                let names = groups
                    .iter()
                    .map(|g| g.iter().map(Topic::to_string).collect())
                    .collect();
                (p.to_string(), names)
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::wiring::{CONTROL, LEADER, ORCHESTRATOR, REFERENCE};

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
}
