//! One process's attachment to the run: [`Endpoint`], and its ports [`Outlet`] and [`Inlet`],
//! by service name. [`super::IceoryxEndpoint`] puts the seam's typed topics on top.

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt::{self, Debug};
use std::rc::Rc;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, SendError};
use iceoryx2::prelude::{
    BackpressureStrategy, Node, NodeBuilder, NodeName, PortFactory as _, ServiceName,
    SignalHandlingMode, ZeroCopySend,
};
use iceoryx2::service::port_factory::{event, publish_subscribe};
use quadswarm::messages::Message;

use super::doorbell::Doorbell;
use super::namespace::RunNamespace;
use super::sizing::{PortLimits, RunLimits, ServiceSizing};
use crate::error::{Result, TransportError, service_error};
use crate::wait::{WaitOutcome, WaitStrategy};

use super::Svc;
use super::timer::{TIMER_EVENT, Timer};

/// A message as iceoryx2 places it in shared memory. The core's messages know no transport,
/// so the shared-memory promise is made here, from theirs.
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
struct Wire<T>(T);

// SAFETY: `Message` promises a `#[repr(C)]` type of plain data, the same layout in every
// process, named by `TYPE_NAME`; `Wire` is transparent over it.
unsafe impl<T: Message> ZeroCopySend for Wire<T> {
    unsafe fn type_name() -> &'static str {
        T::TYPE_NAME
    }
}

/// Timeouts at least this long block without a timeout. iceoryx2 passes a timeout to the
/// kernel as `SO_RCVTIMEO`, whose seconds field would overflow for `Duration::MAX`; its own
/// "blocking" receive uses this value too.
const FOREVER: Duration = Duration::from_secs(i16::MAX as u64);
/// `SO_RCVTIMEO` has microsecond resolution and 0 means "no timeout": a shorter non-zero
/// timeout is rounded up to this.
const MIN_TIMEOUT: Duration = Duration::from_micros(1);

/// The doorbell file of process `process` in the run's root directory (doorbell.rs).
fn doorbell_path(ns: &RunNamespace, process: &str) -> std::path::PathBuf {
    ns.root_path().join(format!("bell-{process}"))
}

/// The name of the inbox (event service) of process `process`.
fn inbox_name(process: &str) -> String {
    format!("wake/{process}")
}

/// One process of a run: an iceoryx2 node plus the process's inbox, an event service named
/// `wake/<process_name>` with exactly one listener.
///
/// Senders write into shared memory ([`Outlet::send`]) and then notify the inbox of every
/// receiver; a receiver sleeps in [`Endpoint::wait`] on its inbox and, after every wake-up,
/// drains all its [`Inlet`]s. A receiver with a doorbell (a role: [`RunLimits::doorbells`])
/// says what it sleeps for ([`Endpoint::expect`]), and its inputs' senders notify it only when
/// the last of those has come (doorbell.rs). One inbox per process (a semaphore event, service.rs), waited
/// on with the listener's own blocking wait, a finite wait ended by the endpoint's timer
/// (timer.rs): iceoryx2 0.10's WaitSet can lose wake-ups and is not used.
///
/// An `Endpoint` and its ports belong to one thread (iceoryx2's `ipc` ports are not `Sync`).
/// No signal handler is installed, so SIGTERM and SIGINT keep their default action and kill
/// the process; if some other code installs handlers, a wait interrupted by a signal returns
/// [`TransportError::Interrupted`].
pub struct Endpoint {
    // Ports first: fields drop in declaration order.
    listener: Listener<Svc>,
    notifiers: RefCell<HashMap<String, Rc<Wake>>>,
    /// This process's own doorbell, if it has one.
    bell: Option<Rc<Doorbell>>,
    /// The doorbells of the receivers this process's outlets ring.
    bells: RefCell<HashMap<String, Rc<Doorbell>>>,
    _inbox: event::PortFactory<Svc>,
    node: Node<Svc>,
    /// Started by the first finite wait (timer.rs).
    timer: std::cell::OnceCell<Timer>,
    ns: RunNamespace,
    name: String,
    inbox: String,
    run_id: String,
    sizing: ServiceSizing,
    /// Limits of named services; others get `sizing`'s.
    limits: RunLimits,
}

/// A notifier into one receiver's inbox, shared by all outlets of an endpoint.
struct Wake {
    notifier: Notifier<Svc>,
    _service: event::PortFactory<Svc>,
    inbox: String,
}

impl Debug for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Endpoint")
            .field("name", &self.name)
            .field("run_id", &self.run_id)
            .field("sizing", &self.sizing)
            .finish_non_exhaustive()
    }
}

impl Endpoint {
    /// Creates the node of process `process_name` in namespace `ns` and its inbox
    /// `wake/<process_name>`. Process names must be unique within a run: a second endpoint
    /// with the same name fails (the inbox allows one listener).
    pub fn new(ns: &RunNamespace, process_name: &str, sizing: ServiceSizing) -> Result<Self> {
        Self::with_limits(ns, process_name, sizing, RunLimits::default())
    }

    /// [`new`](Self::new), with named services sized by `limits` instead of `sizing` (a
    /// service's memory, and every port's bookkeeping, grow with its limits). Every process of
    /// a run must open a service with the same limits: build them from the run's description.
    pub fn with_limits(
        ns: &RunNamespace,
        process_name: &str,
        sizing: ServiceSizing,
        limits: RunLimits,
    ) -> Result<Self> {
        let invalid = |reason: String| TransportError::InvalidName {
            process: process_name.to_owned(),
            name: process_name.to_owned(),
            reason,
        };
        if process_name.is_empty() {
            return Err(invalid("empty process name".into()));
        }
        let node_name = NodeName::new(process_name).map_err(|e| invalid(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&ns.iceoryx_config())
            // Only `Node::wait` (which we never call) looks at this; keep SIGTERM fatal anyway.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| TransportError::Node {
                process: process_name.to_owned(),
                run_id: ns.run_id().to_owned(),
                source: Box::new(e),
            })?;
        // Another user's process may not even read the run's node counter.
        if let Err(e) = ns.restrict_shared_memory() {
            tracing::warn!(
                process = process_name,
                "cannot make the run's shared memory owner-only: {e}"
            );
        }
        let inbox = inbox_name(process_name);
        let (inbox_service, listener) = after_dead_processes(&node, || {
            let service = open_event(&node, process_name, &inbox, &sizing, &limits, process_name)?;
            let listener = service.listener_builder().create().map_err(|e| {
                service_error(
                    process_name,
                    &inbox,
                    "create inbox listener (is the process name used twice?)",
                    e,
                )
            })?;
            Ok((service, listener))
        })?;
        let bell = match limits.doorbell_groups(process_name) {
            Some(sizes) => Some(Rc::new(open_doorbell(
                ns,
                process_name,
                process_name,
                &sizes,
            )?)),
            None => None,
        };
        Ok(Self {
            listener,
            notifiers: RefCell::new(HashMap::new()),
            bell,
            bells: RefCell::new(HashMap::new()),
            _inbox: inbox_service,
            node,
            timer: std::cell::OnceCell::new(),
            ns: ns.clone(),
            name: process_name.to_owned(),
            inbox,
            run_id: ns.run_id().to_owned(),
            sizing,
            limits,
        })
    }

    /// The process name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The run id of the namespace.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The sizing every service is opened with.
    pub fn sizing(&self) -> ServiceSizing {
        self.sizing
    }

    /// Opens (or creates) pub-sub service `service` and a publisher on it. Every
    /// [`Outlet::send`] then notifies the inboxes of the processes named in `wake`
    /// (their [`Endpoint`] names; they need not exist yet).
    pub fn publisher<T: Message>(&self, service: &str, wake: &[&str]) -> Result<Outlet<T>> {
        let (factory, publisher) = after_dead_processes(&self.node, || {
            let factory = self.open_pubsub::<T>(service)?;
            let publisher = factory
                .publisher_builder()
                // With safe overflow off, a full subscriber buffer means a receiver is more
                // than `buffer_size` ticks behind (or dead): a lockstep violation. Do not block
                // (the receiver may be waiting for us) and do not drop silently: deliver to
                // everyone else and report it (`SendError::UnableToDeliver`).
                .backpressure_strategy(BackpressureStrategy::DiscardData)
                .set_backpressure_handler(|_| BackpressureAction::DiscardDataAndFail)
                .create()
                .map_err(|e| service_error(&self.name, service, "create publisher", e))?;
            Ok((factory, publisher))
        })?;
        let mut targets: Vec<Rc<Wake>> = Vec::with_capacity(wake.len());
        let mut rings = Vec::new();
        for receiver in wake {
            let w = self.wake_for(receiver)?;
            if let Some((slot, group)) = self.limits.doorbell_slot(receiver, service) {
                let bell = self.doorbell_of(receiver)?;
                rings.push(Ring {
                    bell,
                    slot,
                    group,
                    wake: w,
                });
            } else if !targets.iter().any(|t| Rc::ptr_eq(t, &w)) {
                targets.push(w);
            }
        }
        Ok(Outlet {
            publisher,
            wake: targets,
            rings,
            factory,
            process: self.name.clone(),
            service: service.to_owned(),
        })
    }

    /// Opens (or creates) pub-sub service `service` and a subscriber on it. It receives what
    /// publishers send after it was created (no history); use
    /// [`Outlet::subscriber_count`] as a start-up barrier.
    pub fn subscriber<T: Message>(&self, service: &str) -> Result<Inlet<T>> {
        let (factory, subscriber) = after_dead_processes(&self.node, || {
            let factory = self.open_pubsub::<T>(service)?;
            let subscriber = factory
                .subscriber_builder()
                .create()
                .map_err(|e| service_error(&self.name, service, "create subscriber", e))?;
            Ok((factory, subscriber))
        })?;
        let bell = match (&self.bell, self.limits.doorbell_slot(&self.name, service)) {
            (Some(b), Some((slot, _))) => Some((Rc::clone(b), slot)),
            _ => None,
        };
        Ok(Inlet {
            subscriber,
            bell,
            factory,
            process: self.name.clone(),
            service: service.to_owned(),
        })
    }

    /// Asks the senders of group `group` of this process's awaited inputs (its doorbell) to
    /// notify its inbox once the last of them of tick `tick` has come, and no earlier; false
    /// if they all have already (then do not wait). Without a doorbell: true, every send
    /// notifies.
    pub fn expect(&self, tick: u64, group: usize) -> bool {
        self.bell.as_ref().is_none_or(|b| b.expect(tick, group))
    }

    /// Waits for a notification of this process's inbox, at most `timeout` (a timeout of
    /// 9 hours or more, e.g. `Duration::MAX`, waits for ever). Afterwards, drain every inlet,
    /// whatever the outcome: notifications are coalesced and carry no data.
    ///
    /// * [`WaitStrategy::Block`]: sleeps in the kernel;
    /// * [`WaitStrategy::Spin`]: does not look at the inbox, returns
    ///   [`WaitOutcome::Polled`] at once (after a spin hint and `yield_now`);
    /// * [`WaitStrategy::SpinThenBlock`]: polls the inbox, yielding the CPU between polls, for
    ///   up to `spin`, then sleeps for the rest of `timeout`.
    ///
    /// Fails with [`TransportError::Interrupted`] if a signal with an installed handler
    /// interrupted the wait.
    pub fn wait(&self, strategy: WaitStrategy, timeout: Duration) -> Result<WaitOutcome> {
        match strategy {
            WaitStrategy::Spin => {
                std::hint::spin_loop();
                std::thread::yield_now();
                Ok(WaitOutcome::Polled)
            }
            WaitStrategy::Block => self.block(timeout),
            WaitStrategy::Auto => {
                let spin = crate::wait::SpinBudget::MIN;
                self.wait(WaitStrategy::SpinThenBlock { spin }, timeout)
            }
            WaitStrategy::SpinThenBlock { spin } => {
                let start = Instant::now();
                let spin = spin.min(timeout);
                loop {
                    let events = self.poll()?;
                    if events > 0 {
                        return Ok(WaitOutcome::Woken { events });
                    }
                    if start.elapsed() >= spin {
                        break;
                    }
                    // Yield, not spin: on a CPU shared with the sender, spinning keeps it from
                    // running; a yield hands it the CPU and costs no wake-up.
                    std::thread::yield_now();
                }
                self.block(timeout.saturating_sub(start.elapsed()))
            }
        }
    }

    /// The data notifications collected without blocking (a stale timer event is dropped).
    fn poll(&self) -> Result<u64> {
        let mut data = 0;
        self.listener_result(self.listener.try_wait(|a| {
            if a.id != TIMER_EVENT {
                data += a.count;
            }
        }))?;
        Ok(data)
    }

    fn block(&self, timeout: Duration) -> Result<WaitOutcome> {
        if timeout.is_zero() {
            let events = self.poll()?;
            return Ok(if events > 0 {
                WaitOutcome::Woken { events }
            } else {
                WaitOutcome::TimedOut
            });
        }
        let start = Instant::now();
        loop {
            let left = timeout.saturating_sub(start.elapsed());
            if timeout < FOREVER {
                if left.is_zero() {
                    return Ok(WaitOutcome::TimedOut);
                }
                self.timer()?.arm(left.max(MIN_TIMEOUT));
            }
            let (mut data, mut timer) = (0, false);
            self.listener_result(self.listener.blocking_wait(|a| {
                if a.id == TIMER_EVENT {
                    timer = true;
                } else {
                    data += a.count;
                }
            }))?;
            if data > 0 || (!timer && timeout >= FOREVER) {
                // Without data: a wake-up whose events an earlier wait collected; harmless,
                // the caller drains its inlets and waits again.
                return Ok(WaitOutcome::Woken { events: data });
            }
            // A timer event: this wait's deadline, or a stale one of an earlier wait.
        }
    }

    /// The timer of finite waits, started on first use.
    fn timer(&self) -> Result<&Timer> {
        if let Some(t) = self.timer.get() {
            return Ok(t);
        }
        let (process, inbox) = (self.name.clone(), self.inbox.clone());
        let (sizing, limits) = (self.sizing, self.limits.clone());
        let timer = Timer::start(
            self.name.clone(),
            move |node| {
                let service =
                    open_event(node, &process, &inbox, &sizing, &limits, &process).ok()?;
                let notifier = service.notifier_builder().create().ok()?;
                Some(move || {
                    let _service = &service;
                    let _ = notifier.notify_with_custom_event_id(TIMER_EVENT);
                })
            },
            self.ns.iceoryx_config(),
        )
        .map_err(|e| service_error(&self.name, &self.inbox, "start the wait timer", e))?;
        Ok(self.timer.get_or_init(|| timer))
    }

    fn listener_result(&self, r: std::result::Result<u64, ListenerWaitError>) -> Result<u64> {
        r.map_err(|e| match e {
            ListenerWaitError::InterruptSignal => TransportError::Interrupted {
                process: self.name.clone(),
                service: self.inbox.clone(),
            },
            e => service_error(&self.name, &self.inbox, "wait on inbox", e),
        })
    }

    fn open_pubsub<T: Message>(
        &self,
        service: &str,
    ) -> Result<publish_subscribe::PortFactory<Svc, Wire<T>, ()>> {
        let s = &self.sizing;
        let limits = self
            .limits
            .services
            .get(service)
            .copied()
            .unwrap_or(PortLimits {
                publishers: s.max_publishers,
                subscribers: s.max_subscribers,
            });
        let nodes = self
            .limits
            .services
            .get(service)
            .map_or(s.max_nodes, PortLimits::nodes);
        self.node
            .service_builder(&self.service_name(service)?)
            .publish_subscribe::<Wire<T>>()
            .history_size(0)
            .subscriber_max_buffer_size(s.buffer_size)
            .enable_safe_overflow(false)
            .max_publishers(limits.publishers)
            .max_subscribers(limits.subscribers)
            .max_nodes(nodes)
            .open_or_create()
            .map_err(|e| service_error(&self.name, service, "open or create pub-sub service", e))
    }

    fn wake_for(&self, receiver: &str) -> Result<Rc<Wake>> {
        if let Some(w) = self.notifiers.borrow().get(receiver) {
            return Ok(Rc::clone(w));
        }
        let inbox = inbox_name(receiver);
        let (service, notifier) = after_dead_processes(&self.node, || {
            let service = open_event(
                &self.node,
                &self.name,
                &inbox,
                &self.sizing,
                &self.limits,
                receiver,
            )?;
            let notifier = service
                .notifier_builder()
                .create()
                .map_err(|e| service_error(&self.name, &inbox, "create notifier", e))?;
            Ok((service, notifier))
        })?;
        let w = Rc::new(Wake {
            notifier,
            _service: service,
            inbox,
        });
        self.notifiers
            .borrow_mut()
            .insert(receiver.to_owned(), Rc::clone(&w));
        Ok(w)
    }

    fn doorbell_of(&self, receiver: &str) -> Result<Rc<Doorbell>> {
        if let Some(b) = self.bells.borrow().get(receiver) {
            return Ok(Rc::clone(b));
        }
        let sizes = self.limits.doorbell_groups(receiver).unwrap_or_default();
        let b = Rc::new(open_doorbell(&self.ns, &self.name, receiver, &sizes)?);
        self.bells
            .borrow_mut()
            .insert(receiver.to_owned(), Rc::clone(&b));
        Ok(b)
    }

    fn service_name(&self, service: &str) -> Result<ServiceName> {
        ServiceName::new(service).map_err(|e| TransportError::InvalidName {
            process: self.name.clone(),
            name: service.to_owned(),
            reason: format!("not a valid service name: {e:?}"),
        })
    }
}

/// Runs `open` (a service and a port on it), and once more if it failed and a dead process of
/// the run held a place in it: a process killed and started again (by hand, under a
/// debugger) takes its dead predecessor's ports.
///
/// iceoryx2 can look for dead processes at every node creation and service opening; each
/// look opens the files of every node of the run, so a swarm of 2N + 1 processes made
/// O(N^2) file operations to start (a ring of 256 UAVs spent 40 of its 59 s of start-up on
/// them). The namespace turns those looks off (`RunNamespace::iceoryx_config`); this is the
/// one left, where it is needed.
fn after_dead_processes<T>(node: &Node<Svc>, mut open: impl FnMut() -> Result<T>) -> Result<T> {
    match open() {
        Ok(v) => Ok(v),
        Err(e) => {
            let cleaned = node.try_cleanup_dead_nodes();
            if cleaned.cleanups == 0 {
                return Err(e);
            }
            tracing::info!(
                processes = cleaned.cleanups,
                "removed what dead processes of this run held, and tried again: {e}"
            );
            open()
        }
    }
}

/// Maps the doorbell of process `owner` (from process `process`).
fn open_doorbell(
    ns: &RunNamespace,
    process: &str,
    owner: &str,
    sizes: &[usize],
) -> Result<Doorbell> {
    let path = doorbell_path(ns, owner);
    std::fs::create_dir_all(ns.root_path())
        .and_then(|()| Doorbell::open(&path, sizes))
        .map_err(|e| service_error(process, &path.display().to_string(), "map doorbell", e))
}

/// Opens the inbox of process `owner` (from process `process`).
fn open_event(
    node: &Node<Svc>,
    process: &str,
    inbox: &str,
    s: &ServiceSizing,
    limits: &RunLimits,
    owner: &str,
) -> Result<event::PortFactory<Svc>> {
    let name = ServiceName::new(inbox).map_err(|e| TransportError::InvalidName {
        process: process.to_owned(),
        name: inbox.to_owned(),
        reason: format!("not a valid service name: {e:?}"),
    })?;
    let notifiers = limits
        .inboxes
        .get(owner)
        .copied()
        .unwrap_or(s.max_notifiers);
    let nodes = limits
        .inboxes
        .get(owner)
        .map_or(s.max_nodes, |n| n + s.max_listeners);
    node.service_builder(&name)
        .event()
        // Two event ids: data (0, `notify()`) and the wait timer's (1). With the default range
        // of 256 every wake-up drains 256 counters, about 1.3 us each time (notes §9.2). Every
        // process sets it: the creator's value wins, and a different one fails to open.
        .event_id_max_value(TIMER_EVENT.as_value())
        .max_listeners(s.max_listeners)
        .max_notifiers(notifiers)
        .max_nodes(nodes)
        .open_or_create()
        .map_err(|e| service_error(process, inbox, "open or create inbox event service", e))
}

/// Sending side of one pub-sub service, plus the inboxes to wake after each send.
pub struct Outlet<T: Message> {
    publisher: Publisher<Svc, Wire<T>, ()>,
    /// The inboxes every send notifies.
    wake: Vec<Rc<Wake>>,
    /// The doorbells every send rings (those receivers await the samples in a group).
    rings: Vec<Ring>,
    factory: publish_subscribe::PortFactory<Svc, Wire<T>, ()>,
    process: String,
    service: String,
}

/// One receiver's doorbell as an outlet rings it: the outlet's slot and group there, and the
/// receiver's inbox to notify when a sample completes the group it sleeps for.
struct Ring {
    bell: Rc<Doorbell>,
    slot: usize,
    group: usize,
    wake: Rc<Wake>,
}

impl<T: Message> Debug for Outlet<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Outlet")
            .field("process", &self.process)
            .field("service", &self.service)
            .field(
                "wake",
                &self.wake.iter().map(|w| &w.inbox).collect::<Vec<_>>(),
            )
            .finish_non_exhaustive()
    }
}

impl<T: Message> Outlet<T> {
    /// Copies `value` into shared memory, delivers it to every subscriber, then notifies every
    /// inbox named at creation (for a receiver with a doorbell: if `value` completed what it
    /// sleeps for). Returns the number of subscribers it was delivered to.
    ///
    /// Fails with [`TransportError::BufferFull`] if a subscriber's buffer was full (the others
    /// got the sample and every inbox was still notified).
    pub fn send(&self, value: T) -> Result<usize> {
        let sent = self.deliver(value);
        for w in &self.wake {
            w.notifier
                .notify()
                .map_err(|e| service_error(&self.process, &w.inbox, "notify", e))?;
        }
        sent
    }

    /// [`send`](Self::send) without notifying the inboxes: for readers a later send wakes.
    /// The doorbells are still rung: a receiver that sleeps for this sample wakes.
    pub fn deliver(&self, value: T) -> Result<usize> {
        let sent = self.publisher.send_copy(Wire(value)).map_err(|e| match e {
            SendError::UnableToDeliver => TransportError::BufferFull {
                process: self.process.clone(),
                service: self.service.clone(),
            },
            e => service_error(&self.process, &self.service, "send", e),
        });
        for r in &self.rings {
            let complete = value
                .tick_of()
                .is_none_or(|k| r.bell.ring(r.slot, r.group, k));
            if complete {
                r.wake
                    .notifier
                    .notify()
                    .map_err(|e| service_error(&self.process, &r.wake.inbox, "notify", e))?;
            }
        }
        sent
    }

    /// Subscribers currently attached to the service (in any process).
    pub fn subscriber_count(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// Receiving side of one pub-sub service.
pub struct Inlet<T: Message> {
    subscriber: Subscriber<Svc, Wire<T>, ()>,
    /// This process's doorbell and the inlet's slot there, if the process awaits it.
    bell: Option<(Rc<Doorbell>, usize)>,
    factory: publish_subscribe::PortFactory<Svc, Wire<T>, ()>,
    process: String,
    service: String,
}

impl<T: Message> Debug for Inlet<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Inlet")
            .field("process", &self.process)
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl<T: Message> Inlet<T> {
    /// Takes the oldest queued sample, as a copy, or `None` if nothing is queued. Samples of
    /// one publisher arrive in order; across publishers the order is not defined.
    pub fn try_recv(&self) -> Result<Option<T>> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                let value = sample.payload().0;
                if let (Some((bell, slot)), Some(k)) = (&self.bell, value.tick_of()) {
                    bell.took(*slot, k);
                }
                Ok(Some(value))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(service_error(&self.process, &self.service, "receive", e)),
        }
    }

    /// Publishers currently attached to the service (in any process).
    pub fn publisher_count(&self) -> usize {
        self.factory.dynamic_config().number_of_publishers()
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}
