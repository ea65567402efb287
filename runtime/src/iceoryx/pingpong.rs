//! The transport floor: round trips between two processes over the same iceoryx2 setup the
//! swarm uses (the bench's transport floor).
//!
//! A lockstep tick is a chain of sequential hops (plants report, the leader publishes,
//! agents share, agents command, the orchestrator grants, ...); each hop is one message plus
//! one wake-up of the receiving process. So `sequential hops per tick × one hop` is the floor
//! a measured tick is compared with: what a tick would cost if the roles computed nothing.
//! This module measures that hop, with nothing of the swarm around it.
//!
//! Two processes, `ping` ([`ping`], measures) and `pong` ([`pong`], echoes), each an
//! [`Endpoint`] with its inbox, exactly as a role process has (same sizing rules, same event
//! service, same [`Outlet`] / [`Inlet`] ports, the same [`Endpoint::wait`]). One round trip,
//! timed by `ping` from before its send to the receipt of the echo, is:
//!
//! 1. ping: `send_copy` of a [`Command`] into shared memory, then `notify` pong's inbox;
//! 2. pong: wake-up from [`Endpoint::wait`], `receive` of the copy;
//! 3. pong: `send_copy` of it back, `notify` ping's inbox;
//! 4. ping: wake-up, `receive`.
//!
//! so one hop is half a round trip. The message is a [`Command`] whose `tick` is the sequence
//! number; both sides check it, so a lost, doubled or reordered message is an error, not a
//! fast round.
//!
//! The caller owns the namespace: it claims a fresh [`RunNamespace`] for the measurement
//! (never one of a running swarm), starts [`pong`] in a second process (or thread) and
//! [`ping`] in its own, and calls [`RunNamespace::cleanup`] once both are done. Either side
//! may start first.

use std::io;
use std::time::{Duration, Instant};

use quadswarm::lockstep::QUEUE_DEPTH;
use quadswarm::messages::Command;

use super::endpoint::{Endpoint, Inlet, Outlet};
use super::namespace::RunNamespace;
use super::sizing::ServiceSizing;
use crate::error::{Result, TransportError, service_error};
use crate::wait::WaitStrategy;

/// Process (endpoint) name of the measuring side.
pub const PING: &str = "ping";
/// Process (endpoint) name of the echo side.
pub const PONG: &str = "pong";
/// Service ping → pong.
const PING_SERVICE: &str = "pingpong/ping";
/// Service pong → ping.
const PONG_SERVICE: &str = "pingpong/pong";

/// Longest either side waits for the other: for its ports at start-up, and for each message.
/// A healthy round trip takes microseconds to a few milliseconds; past this the peer is dead
/// or was never started, and the side fails instead of hanging.
pub const STALL_TIMEOUT: Duration = Duration::from_secs(10);

/// How often the start-up and shut-down barriers look at the port counts (they are not on
/// the measured path).
const POLL: Duration = Duration::from_micros(100);

/// Round-trip times reserved for at most (80 MB); more rounds still work.
const MAX_RESERVE: u64 = 10_000_000;

/// Both sides size their services alike (iceoryx2 fixes the limits when the first opens
/// them): the sizing of a one-UAV swarm, with the swarm's queue depth.
fn sizing() -> ServiceSizing {
    ServiceSizing::for_swarm(1, QUEUE_DEPTH)
}

/// The echo side, process name [`PONG`]: answers `rounds` pings (the pinger's
/// `warmup + rounds`), each with a copy of itself, waiting between them with `strategy`.
///
/// After the last answer it stays until the pinger has closed its ports (at most
/// [`STALL_TIMEOUT`]), so that its last reply is not taken away with its publisher while
/// still unread.
///
/// Fails if no ping arrives within [`STALL_TIMEOUT`], if a ping carries the wrong sequence
/// number, or on any transport error.
pub fn pong(ns: &RunNamespace, rounds: u64, strategy: WaitStrategy) -> Result<()> {
    let ep = Endpoint::new(ns, PONG, sizing())?;
    let inlet = ep.subscriber::<Command>(PING_SERVICE)?;
    let outlet = ep.publisher::<Command>(PONG_SERVICE, &[PING])?;
    for seq in 0..rounds {
        let msg = recv(&ep, &inlet, strategy, seq)?;
        deliver(&ep, &outlet, msg)?;
    }
    barrier(|| inlet.publisher_count() == 0);
    Ok(())
}

/// The measuring side, process name [`PING`]: waits (at most [`STALL_TIMEOUT`]) until
/// [`pong`]'s ports exist, runs `warmup` round trips it does not keep (caches, page faults,
/// lazy connections), then `rounds` round trips, and returns each one's duration, in order.
///
/// Fails if pong does not appear or stops answering within [`STALL_TIMEOUT`], if a reply
/// carries the wrong sequence number, or on any transport error.
pub fn ping(
    ns: &RunNamespace,
    rounds: u64,
    warmup: u64,
    strategy: WaitStrategy,
) -> Result<Vec<Duration>> {
    let ep = Endpoint::new(ns, PING, sizing())?;
    // Our inlet first: pong's replies may only be sent once our pings arrive, by then it
    // exists. History is 0, so nothing may be sent before pong's inlet exists either.
    let inlet = ep.subscriber::<Command>(PONG_SERVICE)?;
    let outlet = ep.publisher::<Command>(PING_SERVICE, &[PONG])?;
    let ready = barrier(|| outlet.subscriber_count() >= 1 && inlet.publisher_count() >= 1);
    if !ready {
        return Err(stalled(
            PING,
            PING_SERVICE,
            "wait for pong's ports (start-up)",
        ));
    }
    // Reserved up front so that no reallocation happens between two rounds; capped, as
    // `rounds` comes from the command line.
    let mut rtts = Vec::with_capacity(usize::try_from(rounds.min(MAX_RESERVE)).unwrap_or(0));
    for seq in 0..warmup.saturating_add(rounds) {
        let start = Instant::now();
        deliver(
            &ep,
            &outlet,
            Command {
                tick: seq,
                ..Command::default()
            },
        )?;
        recv(&ep, &inlet, strategy, seq)?;
        let rtt = start.elapsed();
        if seq >= warmup {
            rtts.push(rtt);
        }
    }
    Ok(rtts)
}

/// Sends `msg`; reaching no subscriber means the peer is gone.
fn deliver(ep: &Endpoint, outlet: &Outlet<Command>, msg: Command) -> Result<()> {
    if outlet.send(msg)? == 0 {
        return Err(service_error(
            ep.name(),
            outlet.service(),
            "ping-pong send",
            io::Error::new(io::ErrorKind::NotConnected, "the peer's subscriber is gone"),
        ));
    }
    Ok(())
}

/// Waits with `strategy` until the message with sequence number `seq` arrives.
fn recv(
    ep: &Endpoint,
    inlet: &Inlet<Command>,
    strategy: WaitStrategy,
    seq: u64,
) -> Result<Command> {
    let deadline = Instant::now() + STALL_TIMEOUT;
    loop {
        if let Some(msg) = inlet.try_recv()? {
            if msg.tick != seq {
                return Err(service_error(
                    ep.name(),
                    inlet.service(),
                    "ping-pong receive",
                    io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!("expected sequence number {seq}, got {}", msg.tick),
                    ),
                ));
            }
            return Ok(msg);
        }
        let now = Instant::now();
        if now >= deadline {
            return Err(stalled(ep.name(), inlet.service(), "ping-pong receive"));
        }
        ep.wait(strategy, deadline - now)?;
    }
}

/// Polls `cond` until it holds (`true`) or [`STALL_TIMEOUT`] passes (`false`).
fn barrier(mut cond: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + STALL_TIMEOUT;
    loop {
        if cond() {
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(POLL);
    }
}

fn stalled(process: &str, service: &str, op: &'static str) -> TransportError {
    service_error(
        process,
        service,
        op,
        io::Error::new(
            io::ErrorKind::TimedOut,
            format!("no peer within {STALL_TIMEOUT:?}"),
        ),
    )
}
