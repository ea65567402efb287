//! The in-process backend: every node of a run is a thread of one process, and a topic is a
//! queue per subscriber behind a mutex. Same contract as shared memory (ordered per
//! publisher, bounded queues that fail when full, coalesced wake-ups), none of its set-up:
//! the lockstep protocol and the roles run unchanged, without IPC, for tests and for
//! debugging the protocol in one process.

use std::any::Any;
use std::collections::{BTreeSet, HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use quadswarm::CommGraph;
use quadswarm::lockstep::QUEUE_DEPTH;
use quadswarm::messages::Message;
use quadswarm::wiring::{Node, Port, Topic, Wiring};

use crate::transport::{
    self, Publish, Result, Subscribe, TransportError, WaitOutcome, WaitStrategy,
};

/// One run whose nodes are threads of this process. Cheap to clone: every clone is the
/// same run.
#[derive(Clone)]
pub struct LocalTransport {
    bus: Arc<Bus>,
}

struct Bus {
    /// Per topic, the inboxes a send wakes.
    wakes: HashMap<Topic, Vec<Arc<Inbox>>>,
    inboxes: HashMap<Node, Arc<Inbox>>,
    /// Per topic, a `Channel<T>` of its message type, made by whoever opens it first.
    channels: Mutex<HashMap<Topic, Arc<dyn Any + Send + Sync>>>,
    /// Nodes whose endpoint exists: a second one would steal the first one's wake-ups.
    claimed: Mutex<BTreeSet<Node>>,
}

/// A node's wake-ups: a count of notifications not yet collected.
#[derive(Default)]
struct Inbox {
    pending: Mutex<u64>,
    signal: Condvar,
}

/// The queues of one topic's subscribers.
struct Channel<T> {
    queues: Mutex<Vec<Arc<Queue<T>>>>,
    publishers: AtomicUsize,
}

type Queue<T> = Mutex<VecDeque<T>>;

/// A poisoned lock means a thread of the run panicked while holding it; the data (queues and
/// counters) stays consistent, so go on and let the panic be reported where it happened.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl LocalTransport {
    /// A run over `graph`: the inbox of every node and the wake lists of every topic, from
    /// the wiring.
    pub fn new(graph: &CommGraph) -> Self {
        let wiring = Wiring::new(graph);
        let inboxes: HashMap<Node, Arc<Inbox>> = wiring
            .nodes()
            .into_iter()
            .map(|n| (n, Arc::new(Inbox::default())))
            .collect();
        let wakes = wiring
            .topics()
            .into_iter()
            .map(|t| {
                let woken = wiring
                    .wakes(t)
                    .iter()
                    .map(|n| Arc::clone(&inboxes[n]))
                    .collect();
                (t, woken)
            })
            .collect();
        Self {
            bus: Arc::new(Bus {
                wakes,
                inboxes,
                channels: Mutex::new(HashMap::new()),
                claimed: Mutex::new(BTreeSet::new()),
            }),
        }
    }
}

impl transport::Transport for LocalTransport {
    type Endpoint = LocalEndpoint;

    fn endpoint(&self, node: Node) -> Result<LocalEndpoint> {
        let name = node.to_string();
        let Some(inbox) = self.bus.inboxes.get(&node) else {
            return Err(TransportError::InvalidName {
                process: name.clone(),
                name,
                reason: "not a node of this run".into(),
            });
        };
        if !lock(&self.bus.claimed).insert(node) {
            return Err(TransportError::InvalidName {
                process: name.clone(),
                name,
                reason: "this node has an endpoint already".into(),
            });
        }
        Ok(LocalEndpoint {
            node,
            name,
            inbox: Arc::clone(inbox),
            bus: Arc::clone(&self.bus),
        })
    }
}

/// One node's attachment to a [`LocalTransport`]. It may move to the node's thread.
pub struct LocalEndpoint {
    node: Node,
    name: String,
    inbox: Arc<Inbox>,
    bus: Arc<Bus>,
}

impl Drop for LocalEndpoint {
    fn drop(&mut self) {
        lock(&self.bus.claimed).remove(&self.node);
    }
}

impl LocalEndpoint {
    fn channel<T: Message>(&self, topic: Topic) -> Result<Arc<Channel<T>>> {
        let mut channels = lock(&self.bus.channels);
        let any = channels.entry(topic).or_insert_with(|| {
            Arc::new(Channel::<T> {
                queues: Mutex::new(Vec::new()),
                publishers: AtomicUsize::new(0),
            })
        });
        Arc::clone(any)
            .downcast::<Channel<T>>()
            .map_err(|_| TransportError::InvalidName {
                process: self.name.clone(),
                name: topic.to_string(),
                reason: format!("the topic carries another type than {}", T::TYPE_NAME),
            })
    }

    /// Takes the inbox's notifications, waiting at most until `deadline` (`None`: for ever).
    fn collect(&self, deadline: Option<Instant>) -> WaitOutcome {
        let mut pending = lock(&self.inbox.pending);
        loop {
            if *pending > 0 {
                let events = std::mem::take(&mut *pending);
                return WaitOutcome::Woken { events };
            }
            match deadline {
                None => {
                    pending = self
                        .inbox
                        .signal
                        .wait(pending)
                        .unwrap_or_else(std::sync::PoisonError::into_inner);
                }
                Some(d) => {
                    let left = d.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return WaitOutcome::TimedOut;
                    }
                    pending = self
                        .inbox
                        .signal
                        .wait_timeout(pending, left)
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .0;
                }
            }
        }
    }
}

/// Timeouts at least this long wait for ever (as on the shared-memory backend).
const FOREVER: Duration = Duration::from_secs(i16::MAX as u64);

impl transport::Endpoint for LocalEndpoint {
    type Publisher<T: Message> = LocalPublisher<T>;
    type Subscriber<T: Message> = LocalSubscriber<T>;

    fn name(&self) -> &str {
        &self.name
    }

    fn node(&self) -> Node {
        self.node
    }

    fn publisher<T: Message>(&self, port: Port<T>) -> Result<LocalPublisher<T>> {
        let topic = port.topic();
        let channel = self.channel::<T>(topic)?;
        channel.publishers.fetch_add(1, Ordering::SeqCst);
        Ok(LocalPublisher {
            channel,
            wake: self.bus.wakes.get(&topic).cloned().unwrap_or_default(),
            process: self.name.clone(),
            topic,
        })
    }

    fn subscriber<T: Message>(&self, port: Port<T>) -> Result<LocalSubscriber<T>> {
        let channel = self.channel::<T>(port.topic())?;
        let queue = Arc::new(Mutex::new(VecDeque::with_capacity(QUEUE_DEPTH)));
        lock(&channel.queues).push(Arc::clone(&queue));
        Ok(LocalSubscriber { channel, queue })
    }

    fn wait(&self, strategy: WaitStrategy, timeout: Duration) -> Result<WaitOutcome> {
        let deadline = |t: Duration| (t < FOREVER).then(|| Instant::now() + t);
        Ok(match strategy {
            WaitStrategy::Spin => {
                std::hint::spin_loop();
                std::thread::yield_now();
                WaitOutcome::Polled
            }
            WaitStrategy::Block => self.collect(deadline(timeout)),
            WaitStrategy::Auto => {
                let spin = crate::wait::SpinBudget::MIN;
                return self.wait(WaitStrategy::SpinThenBlock { spin }, timeout);
            }
            WaitStrategy::SpinThenBlock { spin } => {
                let start = Instant::now();
                loop {
                    if let WaitOutcome::Woken { events } = self.collect(Some(start)) {
                        break WaitOutcome::Woken { events };
                    }
                    if start.elapsed() >= spin.min(timeout) {
                        break self.collect(deadline(timeout.saturating_sub(start.elapsed())));
                    }
                    // Yield, not spin: on a CPU shared with the sender, spinning keeps it from
                    // running; a yield hands it the CPU and costs no wake-up.
                    std::thread::yield_now();
                }
            }
        })
    }
}

/// The sending side of one topic of a [`LocalTransport`].
pub struct LocalPublisher<T: Message> {
    channel: Arc<Channel<T>>,
    wake: Vec<Arc<Inbox>>,
    process: String,
    topic: Topic,
}

impl<T: Message> Drop for LocalPublisher<T> {
    fn drop(&mut self) {
        self.channel.publishers.fetch_sub(1, Ordering::SeqCst);
    }
}

impl<T: Message> Publish<T> for LocalPublisher<T> {
    /// Fails with [`TransportError::BufferFull`] if a queue held [`QUEUE_DEPTH`] samples (the
    /// others got it, and every reader was still woken).
    fn send(&self, value: T) -> Result<usize> {
        let delivered = self.deliver(value);
        for inbox in &self.wake {
            *lock(&inbox.pending) += 1;
            inbox.signal.notify_one();
        }
        delivered
    }

    fn deliver(&self, value: T) -> Result<usize> {
        let mut delivered = 0;
        let mut full = false;
        for queue in lock(&self.channel.queues).iter() {
            let mut q = lock(queue);
            if q.len() >= QUEUE_DEPTH {
                full = true;
            } else {
                q.push_back(value);
                delivered += 1;
            }
        }
        if full {
            return Err(TransportError::BufferFull {
                process: self.process.clone(),
                service: self.topic.to_string(),
            });
        }
        Ok(delivered)
    }

    fn subscriber_count(&self) -> usize {
        lock(&self.channel.queues).len()
    }
}

/// The receiving side of one topic of a [`LocalTransport`].
pub struct LocalSubscriber<T: Message> {
    channel: Arc<Channel<T>>,
    queue: Arc<Queue<T>>,
}

impl<T: Message> Drop for LocalSubscriber<T> {
    fn drop(&mut self) {
        lock(&self.channel.queues).retain(|q| !Arc::ptr_eq(q, &self.queue));
    }
}

impl<T: Message> Subscribe<T> for LocalSubscriber<T> {
    fn try_recv(&self) -> Result<Option<T>> {
        Ok(lock(&self.queue).pop_front())
    }

    fn publisher_count(&self) -> usize {
        self.channel.publishers.load(Ordering::SeqCst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::{Endpoint as _, Transport as _};
    use quadswarm::messages::PlantState;
    use quadswarm::wiring::ProcessId;

    fn pair() -> CommGraph {
        CommGraph::new(2, &[[1, 2]], &[1]).expect("a valid graph")
    }

    fn state(tick: u64) -> PlantState {
        PlantState {
            tick,
            ..PlantState::default()
        }
    }

    #[test]
    fn a_send_reaches_every_subscriber_in_order_and_wakes_the_reader() {
        let t = LocalTransport::new(&pair());
        let plant = t.endpoint(Node::Role(ProcessId::Plant(1))).unwrap();
        let agent = t.endpoint(Node::Role(ProcessId::Agent(1))).unwrap();
        let orch = t.endpoint(Node::Orchestrator).unwrap();
        let out = plant.publisher(Topic::state(1)).unwrap();
        let a = agent.subscriber(Topic::state(1)).unwrap();
        let o = orch.subscriber(Topic::state(1)).unwrap();
        assert_eq!((out.subscriber_count(), a.publisher_count()), (2, 1));
        assert_eq!(out.send(state(0)).unwrap(), 2);
        assert_eq!(out.send(state(1)).unwrap(), 2);
        let woken = agent
            .wait(WaitStrategy::Block, Duration::from_secs(5))
            .unwrap();
        assert_eq!(woken, WaitOutcome::Woken { events: 2 });
        assert_eq!(a.try_recv().unwrap().map(|s| s.tick), Some(0));
        assert_eq!(a.try_recv().unwrap().map(|s| s.tick), Some(1));
        assert_eq!(a.try_recv().unwrap(), None);
        assert_eq!(o.try_recv().unwrap().map(|s| s.tick), Some(0));
        // The leader is not woken by a state, and times out.
        let leader = t.endpoint(Node::Role(ProcessId::Leader)).unwrap();
        let idle = leader
            .wait(WaitStrategy::Block, Duration::from_millis(5))
            .unwrap();
        assert!(idle.is_timeout());
    }

    #[test]
    fn a_full_queue_fails_the_send_and_a_node_has_one_endpoint() {
        let t = LocalTransport::new(&pair());
        let plant = t.endpoint(Node::Role(ProcessId::Plant(2))).unwrap();
        let agent = t.endpoint(Node::Role(ProcessId::Agent(2))).unwrap();
        let out = plant.publisher(Topic::state(2)).unwrap();
        let _slow = agent.subscriber(Topic::state(2)).unwrap();
        for k in 0..QUEUE_DEPTH as u64 {
            out.send(state(k)).unwrap();
        }
        assert!(matches!(
            out.send(state(99)),
            Err(TransportError::BufferFull { .. })
        ));
        assert!(t.endpoint(Node::Role(ProcessId::Agent(2))).is_err());
        drop(agent);
        assert!(t.endpoint(Node::Role(ProcessId::Agent(2))).is_ok());
    }
}
