//! The transport seam: what a backend provides so that the processes (or threads) of one run
//! exchange their per-tick messages.
//!
//! A backend implements three traits and owns everything that is its own idea:
//!
//! * [`Transport`]: one run of one swarm. Built from the run's [`Wiring`], so the backend
//!   knows every topic, its readers and whom a send wakes, and names, sizes and wakes
//!   accordingly. Each process (or thread) asks it for its [`Endpoint`].
//! * [`Endpoint`]: one node's attachment to the run: opens the node's [`Publish`] and
//!   [`Subscribe`] ports by typed topic ([`Port`]) and sleeps until a port may have data
//!   ([`Endpoint::wait`]).
//! * [`Publish`] / [`Subscribe`]: send a copy to every reader and wake those the wiring says;
//!   take the oldest queued sample.
//!
//! The contract every backend keeps, and the lockstep runtime relies on:
//! * samples of one publisher arrive in order; across publishers the order is not defined
//!   (the runtime aggregates by `(tick, sender)`, so results never depend on it);
//! * a subscriber sees only what is sent after it exists (start-up is a barrier on
//!   [`Publish::subscriber_count`] / [`Subscribe::publisher_count`]);
//! * a queue holds at least [`quadswarm::lockstep::QUEUE_DEPTH`] samples per connection; a
//!   send that finds one full fails with [`TransportError::BufferFull`] (a lockstep
//!   violation), never blocks and never drops silently;
//! * wake-ups may be coalesced or spurious: after [`Endpoint::wait`] the caller drains every
//!   port.
//!
//! Backends: [`crate::iceoryx`] (shared memory between processes, one machine) and
//! [`crate::local`] (threads of one process). Across machines the roles keep iceoryx2 and each
//! host's bridge ([`crate::zenoh`]) carries the topics read elsewhere: naming from [`Topic`]'s
//! `Display`, postcard on the wire.
//!
//! [`Wiring`]: quadswarm::wiring::Wiring
//! [`Topic`]: quadswarm::wiring::Topic

use std::time::Duration;

use quadswarm::messages::Message;
use quadswarm::wiring::{InputGroup, Node, Port};

pub use crate::error::{BackendError, Result, TransportError};
pub use crate::wait::{ParseWaitStrategyError, SpinBudget, WaitOutcome, WaitStrategy};

/// One run of one swarm on one backend.
pub trait Transport {
    type Endpoint: Endpoint;

    /// The endpoint of `node`. Each node of a run opens exactly one.
    fn endpoint(&self, node: Node) -> Result<Self::Endpoint>;
}

/// One node's attachment to a run.
pub trait Endpoint {
    type Publisher<T: Message>: Publish<T>;
    type Subscriber<T: Message>: Subscribe<T>;

    /// The node's name (process names such as `agent-3`, or `orchestrator`).
    fn name(&self) -> &str;

    /// The node this endpoint belongs to.
    fn node(&self) -> Node;

    /// A publisher on `port`'s topic, waking its readers as the run's wiring says.
    fn publisher<T: Message>(&self, port: Port<T>) -> Result<Self::Publisher<T>>;

    /// A subscriber on `port`'s topic; it receives what is sent after it exists.
    fn subscriber<T: Message>(&self, port: Port<T>) -> Result<Self::Subscriber<T>>;

    /// Sleeps until a sender wakes this node or `timeout` passes (a timeout of 9 hours or more
    /// waits for ever), as `strategy` says. Drain every subscriber afterwards, whatever the
    /// outcome.
    fn wait(&self, strategy: WaitStrategy, timeout: Duration) -> Result<WaitOutcome>;

    /// Before a [`wait`](Self::wait) for the inputs of `group` of tick `tick` (the wiring's
    /// `Wiring::awaited`): asks to be woken once the last of them has come rather than by
    /// each; false if they all have already (then the wait would sleep for nothing). A backend
    /// without the means wakes on every send and returns true.
    fn expect(&self, _tick: u64, _group: InputGroup) -> bool {
        true
    }
}

/// The sending side of one topic.
pub trait Publish<T: Message> {
    /// Delivers a copy of `value` to every subscriber, then wakes the readers the wiring
    /// names. Returns the number of subscribers reached.
    fn send(&self, value: T) -> Result<usize>;

    /// Delivers like [`send`](Self::send) but wakes nobody: for readers that a later send of
    /// the same sender wakes (the wiring says which).
    fn deliver(&self, value: T) -> Result<usize>;

    /// Subscribers attached to the topic now (in any process).
    fn subscriber_count(&self) -> usize;
}

/// The receiving side of one topic.
pub trait Subscribe<T: Message> {
    /// The oldest queued sample, or `None` if nothing is queued.
    fn try_recv(&self) -> Result<Option<T>>;

    /// Publishers attached to the topic now (in any process).
    fn publisher_count(&self) -> usize;
}
