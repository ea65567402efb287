//! One host's bridge: forwards the topics a deployment sends to other hosts (out) and
//! republishes what other hosts send here (in), with the wake-ups a local send would make.
//!
//! Out: an iceoryx2 endpoint named [`BRIDGE`] subscribes to every local topic read elsewhere;
//! local publishers of those topics wake it (`Placement::wakes_on`), and at each wake-up it
//! forwards every pending sample, so a send that woke nobody goes with the next one that did.
//! One Zenoh publisher per (topic, reading host): each key has exactly one subscriber, so
//! "matched" ([`Bridge::wait_matched`]) means the reading host is ready for it.
//! In: one Zenoh subscriber per topic read here; its callback queues the bytes for a thread
//! that republishes them on iceoryx2. Samples of one publisher stay in order on every leg
//! (one TCP link, one queue, one iceoryx2 publisher), which is all the lockstep needs.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use quadswarm::CommGraph;
use quadswarm::deploy::{BRIDGE, Placement};
use quadswarm::messages::{
    Command, ControllerTelemetry, Message, PlantState, Ready, Reference, RunControl, SharedData,
    Traffic,
};
use quadswarm::wiring::{Topic, Wiring};
use serde::Serialize;
use serde::de::DeserializeOwned;
use zenoh::Wait;
use zenoh::qos::CongestionControl;

use crate::iceoryx::{self, Endpoint, Inlet, Outlet, RunNamespace};
use crate::transport::{TransportError, WaitStrategy};

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("bridge of host `{host}`")]
    Transport {
        host: String,
        #[source]
        source: TransportError,
    },
    #[error("bridge of host `{host}`: zenoh: {message}")]
    Zenoh { host: String, message: String },
    #[error("bridge of host `{host}`: `{topic}`: undecodable sample: {message}")]
    Decode {
        host: String,
        topic: Topic,
        message: String,
    },
    /// A bridge thread failed (the message says which host and why).
    #[error("{0}")]
    Failed(String),
    #[error("bridge of host `{host}`: the bridge of host `{to}` did not answer in {seconds:.1} s")]
    Unmatched {
        host: String,
        to: String,
        seconds: f64,
    },
}

/// The key a topic crosses on to host `to`.
pub fn key(run_id: &str, to: &str, topic: Topic) -> String {
    super::control::run_key(run_id, &format!("to/{to}/{topic}"))
}

/// Where the bridge of host `host` answers once its subscribers are declared.
pub fn bridge_key(run_id: &str, host: &str) -> String {
    super::control::run_key(run_id, &format!("bridge/{host}"))
}

/// How often the bridge's threads look at the stop flag.
const POLL: Duration = Duration::from_millis(50);

/// A running bridge; stopped (and its threads joined) on drop.
pub struct Bridge {
    host: String,
    stop: Arc<AtomicBool>,
    failure: Arc<Mutex<Option<String>>>,
    threads: Vec<JoinHandle<()>>,
    matched: mpsc::Receiver<Result<(), BridgeError>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _queryable: zenoh::query::Queryable<()>,
}

impl Bridge {
    /// Starts the bridge of host `host` of `placement` for run `run_id` (the orchestrator's;
    /// the key space all hosts share) over `graph`, on this host's shared memory `ns`. Its
    /// iceoryx2 subscribers exist when this returns: start the host's roles after it.
    pub fn start(
        session: &zenoh::Session,
        run_id: &str,
        ns: &RunNamespace,
        graph: &CommGraph,
        placement: &Placement,
        host: usize,
    ) -> Result<Self, BridgeError> {
        let name = placement.hosts()[host].clone();
        let wiring = Wiring::new(graph);
        let crossings = placement.crossings(&wiring);
        let run_id = run_id.to_owned();
        let stop = Arc::new(AtomicBool::new(false));
        let failure = Arc::new(Mutex::new(None));
        let zerr = |e: zenoh::Error| BridgeError::Zenoh {
            host: name.clone(),
            message: e.to_string(),
        };

        // In: subscribers first, so that other hosts' publishers match as soon as possible.
        let incoming: Vec<Topic> = crossings
            .iter()
            .filter(|c| c.to == host)
            .map(|c| c.topic)
            .collect();
        let (tx, rx) = mpsc::channel::<(usize, Vec<u8>)>();
        let mut subscribers = Vec::new();
        for (idx, &topic) in incoming.iter().enumerate() {
            let tx = tx.clone();
            let s = session
                .declare_subscriber(key(&run_id, &name, topic))
                .callback(move |sample| {
                    let _ = tx.send((idx, sample.payload().to_bytes().into_owned()));
                })
                .wait()
                .map_err(zerr)?;
            subscribers.push(s);
        }
        drop(tx);
        let queryable = session
            .declare_queryable(bridge_key(&run_id, &name))
            .callback(|q| {
                let _ = q.reply(q.key_expr().clone(), "ready").wait();
            })
            .wait()
            .map_err(zerr)?;
        let sizing = iceoryx::sizing(graph.len());
        let limits = iceoryx::run_limits(graph);
        let wakes: Vec<Vec<String>> = incoming
            .iter()
            .map(|&t| placement.wakes_on(&wiring, t, host))
            .collect();
        let (ns_in, name_in, stop_in, fail_in) =
            (ns.clone(), name.clone(), stop.clone(), failure.clone());
        let (limits_in, ready_tx) = (limits.clone(), mpsc::channel::<Result<(), BridgeError>>());
        let ready_in = ready_tx.0.clone();
        let inbound = std::thread::Builder::new()
            .name("bridge-in".into())
            .spawn(move || {
                let run = || -> Result<(), BridgeError> {
                    let t = |source| BridgeError::Transport {
                        host: name_in.clone(),
                        source,
                    };
                    let ep =
                        Endpoint::with_limits(&ns_in, "bridge-in", sizing, limits_in).map_err(t)?;
                    let sinks = incoming
                        .iter()
                        .zip(&wakes)
                        .map(|(&topic, w)| sink(&ep, topic, w).map_err(t))
                        .collect::<Result<Vec<_>, _>>()?;
                    let _ = ready_in.send(Ok(()));
                    while !stop_in.load(Ordering::Relaxed) {
                        match rx.recv_timeout(POLL) {
                            Ok((idx, bytes)) => sinks[idx].put(&bytes).map_err(|e| match e {
                                SinkError::Transport(s) => t(s),
                                SinkError::Decode(m) => BridgeError::Decode {
                                    host: name_in.clone(),
                                    topic: incoming[idx],
                                    message: m,
                                },
                            })?,
                            Err(mpsc::RecvTimeoutError::Timeout) => {}
                            Err(mpsc::RecvTimeoutError::Disconnected) => break,
                        }
                    }
                    Ok(())
                };
                if let Err(e) = run() {
                    fail(&fail_in, &e, &ready_in);
                }
            })
            .map_err(|e| BridgeError::Zenoh {
                host: name.clone(),
                message: format!("cannot start a thread: {e}"),
            })?;

        // Out: one subscriber per topic leaving the host, one publisher per reading host.
        let mut outgoing: Vec<(Topic, Vec<String>)> = Vec::new();
        for c in crossings.iter().filter(|c| c.from == host) {
            let to = placement.hosts()[c.to].clone();
            match outgoing.iter_mut().find(|(t, _)| *t == c.topic) {
                Some((_, tos)) => tos.push(to),
                None => outgoing.push((c.topic, vec![to])),
            }
        }
        let mut publishers: Vec<Vec<zenoh::pubsub::Publisher<'static>>> = Vec::new();
        for (topic, tos) in &outgoing {
            let mut p = Vec::new();
            for to in tos {
                p.push(
                    session
                        .declare_publisher(key(&run_id, to, *topic))
                        // Never drop a sample (the default drops under load); express: a
                        // lockstep tick waits for every sample, batching only delays it.
                        .congestion_control(CongestionControl::Block)
                        .express(true)
                        .wait()
                        .map_err(zerr)?,
                );
            }
            publishers.push(p);
        }
        let (ns_out, name_out, stop_out, fail_out) =
            (ns.clone(), name.clone(), stop.clone(), failure.clone());
        let (created_tx, created_rx) = mpsc::channel::<Result<(), BridgeError>>();
        let ready_out = ready_tx.0.clone();
        let (session_out, run_out) = (session.clone(), run_id.clone());
        let hosts: Vec<Vec<String>> = outgoing.iter().map(|(_, t)| t.clone()).collect();
        let outbound = std::thread::Builder::new()
            .name("bridge-out".into())
            .spawn(move || {
                let run = || -> Result<(), BridgeError> {
                    let t = |source| BridgeError::Transport {
                        host: name_out.clone(),
                        source,
                    };
                    let ep = Endpoint::with_limits(&ns_out, BRIDGE, sizing, limits).map_err(t)?;
                    let mut pumps = outgoing
                        .iter()
                        .map(|(topic, _)| pump(&ep, *topic).map_err(t))
                        .collect::<Result<Vec<_>, _>>()?;
                    let _ = created_tx.send(Ok(()));
                    // Matched: every reading host has declared its subscribers. A host
                    // answers on its bridge's key only after declaring them, and on one link
                    // its declarations travel before its answer.
                    let start = Instant::now();
                    let mut tos: Vec<&String> = hosts.iter().flatten().collect();
                    tos.sort();
                    tos.dedup();
                    for to in tos {
                        loop {
                            let replies = session_out
                                .get(bridge_key(&run_out, to))
                                .timeout(Duration::from_millis(200))
                                .wait()
                                .map_err(|e| BridgeError::Zenoh {
                                    host: name_out.clone(),
                                    message: e.to_string(),
                                })?;
                            if replies.recv().is_ok_and(|r| r.result().is_ok()) {
                                break;
                            }
                            if stop_out.load(Ordering::Relaxed) {
                                return Ok(());
                            }
                            if start.elapsed() > MATCH_TIMEOUT {
                                return Err(BridgeError::Unmatched {
                                    host: name_out.clone(),
                                    to: to.clone(),
                                    seconds: start.elapsed().as_secs_f64(),
                                });
                            }
                        }
                    }
                    let _ = ready_out.send(Ok(()));
                    while !stop_out.load(Ordering::Relaxed) {
                        ep.wait(WaitStrategy::Block, POLL).map_err(t)?;
                        for (pump, pubs) in pumps.iter_mut().zip(&publishers) {
                            pump.forward(pubs).map_err(|e| match e {
                                PumpError::Transport(s) => t(s),
                                PumpError::Zenoh(m) => BridgeError::Zenoh {
                                    host: name_out.clone(),
                                    message: m,
                                },
                            })?;
                        }
                    }
                    Ok(())
                };
                if let Err(e) = run() {
                    let _ = created_tx.send(Err(BridgeError::Failed(crate::error::chain(&e))));
                    fail(&fail_out, &e, &ready_out);
                }
            })
            .map_err(|e| BridgeError::Zenoh {
                host: name.clone(),
                message: format!("cannot start a thread: {e}"),
            })?;
        // The outbound subscribers must exist before any local role sends.
        match created_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(e),
            Err(_) => {
                return Err(BridgeError::Zenoh {
                    host: name,
                    message: "the outbound thread ended at start-up".into(),
                });
            }
        }
        Ok(Self {
            host: name,
            stop,
            failure,
            threads: vec![inbound, outbound],
            matched: ready_tx.1,
            _subscribers: subscribers,
            _queryable: queryable,
        })
    }

    /// Waits until both halves are up and every key this host sends on has its reader on
    /// the receiving host (the start-up barrier across hosts).
    pub fn wait_matched(&self) -> Result<(), BridgeError> {
        for _ in 0..2 {
            match self.matched.recv() {
                Ok(r) => r?,
                Err(_) => {
                    return Err(BridgeError::Zenoh {
                        host: self.host.clone(),
                        message: "a bridge thread ended at start-up".into(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Why the bridge stopped working, if it did.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|f| f.clone())
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// How long the bridges of a run may take to see each other.
const MATCH_TIMEOUT: Duration = Duration::from_secs(20);

fn fail(
    slot: &Mutex<Option<String>>,
    e: &BridgeError,
    ready: &mpsc::Sender<Result<(), BridgeError>>,
) {
    let message = crate::error::chain(e);
    tracing::error!("{message}");
    if let Ok(mut s) = slot.lock() {
        s.get_or_insert_with(|| message.clone());
    }
    let _ = ready.send(Err(BridgeError::Failed(message)));
}

enum PumpError {
    Transport(TransportError),
    Zenoh(String),
}

/// A local topic's subscriber, forwarding what it holds.
trait Pump {
    fn forward(&mut self, to: &[zenoh::pubsub::Publisher<'static>]) -> Result<(), PumpError>;
}

struct Out<T: Message> {
    inlet: Inlet<T>,
    buf: Vec<u8>,
}

impl<T: Message + Serialize> Pump for Out<T> {
    fn forward(&mut self, to: &[zenoh::pubsub::Publisher<'static>]) -> Result<(), PumpError> {
        while let Some(v) = self.inlet.try_recv().map_err(PumpError::Transport)? {
            self.buf.clear();
            let bytes = postcard::to_extend(&v, std::mem::take(&mut self.buf))
                .map_err(|e| PumpError::Zenoh(format!("encode: {e}")))?;
            for p in to {
                p.put(bytes.as_slice())
                    .wait()
                    .map_err(|e| PumpError::Zenoh(e.to_string()))?;
            }
            self.buf = bytes;
        }
        Ok(())
    }
}

enum SinkError {
    Transport(TransportError),
    Decode(String),
}

/// A remote topic's local publisher.
trait Sink {
    fn put(&self, bytes: &[u8]) -> Result<(), SinkError>;
}

struct In<T: Message> {
    outlet: Outlet<T>,
}

impl<T: Message + DeserializeOwned> Sink for In<T> {
    fn put(&self, bytes: &[u8]) -> Result<(), SinkError> {
        let v: T = postcard::from_bytes(bytes).map_err(|e| SinkError::Decode(e.to_string()))?;
        self.outlet.send(v).map_err(SinkError::Transport)?;
        Ok(())
    }
}

/// Calls `$f::<T>($args)` with `T` the message type of `$topic`.
macro_rules! by_type {
    ($topic:expr, $f:ident ( $($args:expr),* )) => {
        match $topic {
            Topic::Control => $f::<RunControl>($($args),*),
            Topic::Ready(_) => $f::<Ready>($($args),*),
            Topic::Reference => $f::<Reference>($($args),*),
            Topic::State(_) => $f::<PlantState>($($args),*),
            Topic::Shared(_) => $f::<SharedData>($($args),*),
            Topic::Command(_) => $f::<Command>($($args),*),
            Topic::Telemetry(_) => $f::<ControllerTelemetry>($($args),*),
            Topic::Traffic(_) => $f::<Traffic>($($args),*),
        }
    };
}

fn pump(ep: &Endpoint, topic: Topic) -> Result<Box<dyn Pump + '_>, TransportError> {
    fn make<T: Message + Serialize + 'static>(
        ep: &Endpoint,
        topic: Topic,
    ) -> Result<Box<dyn Pump + 'static>, TransportError> {
        Ok(Box::new(Out {
            inlet: ep.subscriber::<T>(&topic.to_string())?,
            buf: Vec::new(),
        }))
    }
    by_type!(topic, make(ep, topic))
}

fn sink(ep: &Endpoint, topic: Topic, wake: &[String]) -> Result<Box<dyn Sink>, TransportError> {
    fn make<T: Message + DeserializeOwned + 'static>(
        ep: &Endpoint,
        topic: Topic,
        wake: &[String],
    ) -> Result<Box<dyn Sink>, TransportError> {
        let w: Vec<&str> = wake.iter().map(String::as_str).collect();
        Ok(Box::new(In {
            outlet: ep.publisher::<T>(&topic.to_string(), &w)?,
        }))
    }
    by_type!(topic, make(ep, topic, wake))
}
