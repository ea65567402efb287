//! Hop latencies for `quadswarm bench`: every tick message carries the CLOCK_MONOTONIC time it
//! was sent at ([`Stamped`](quadswarm::messages::Stamped)), and the receiving role records
//! `received - sent` per kind of hop into a histogram. CLOCK_MONOTONIC is one clock for every
//! process of the machine, so the difference is the hop's latency: the send, the wake-up and
//! the wait until the receiver drained it.
//!
//! Recording is per thread (each role is one thread, in a process or in the threads runtime)
//! and off unless [`enable`]d, so a run that does not measure pays one branch per message.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fmt;
use std::io;
use std::path::Path;

use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
use quadswarm::wiring::{Node, ProcessId, Topic};

/// The kinds of hop of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Hop {
    PlantToAgent,
    LeaderToAgent,
    AgentToNeighbour,
    AgentToPlant,
    /// Any state, reference, command or telemetry reaching the orchestrator.
    ToOrchestrator,
}

impl Hop {
    pub const ALL: [Hop; 5] = [
        Hop::PlantToAgent,
        Hop::LeaderToAgent,
        Hop::AgentToNeighbour,
        Hop::AgentToPlant,
        Hop::ToOrchestrator,
    ];

    /// The hop a message of `topic` makes to `receiver`; `None` for what is not a hop of a
    /// tick (grants, start-up) or is read without a wake-up (shared data at the orchestrator).
    pub fn of(topic: Topic, receiver: Node) -> Option<Hop> {
        match (topic, receiver) {
            (Topic::Shared(_), Node::Orchestrator) => None,
            (
                Topic::State(_) | Topic::Reference | Topic::Command(_) | Topic::Telemetry(_),
                Node::Orchestrator,
            ) => Some(Hop::ToOrchestrator),
            // The leader's process reads the states for the traffic a tick later: not a hop
            // of the tick.
            (Topic::State(_), Node::Role(ProcessId::Leader)) => None,
            (Topic::State(_), _) => Some(Hop::PlantToAgent),
            (Topic::Reference | Topic::Traffic(_), _) => Some(Hop::LeaderToAgent),
            (Topic::Shared(_), _) => Some(Hop::AgentToNeighbour),
            (Topic::Command(_), _) => Some(Hop::AgentToPlant),
            _ => None,
        }
    }

    /// A stable name (file names, JSON keys).
    pub fn key(self) -> &'static str {
        match self {
            Hop::PlantToAgent => "plant_to_agent",
            Hop::LeaderToAgent => "leader_to_agent",
            Hop::AgentToNeighbour => "agent_to_neighbour",
            Hop::AgentToPlant => "agent_to_plant",
            Hop::ToOrchestrator => "to_orchestrator",
        }
    }

    fn from_index(i: u8) -> Option<Hop> {
        Hop::ALL.get(usize::from(i)).copied()
    }
}

impl fmt::Display for Hop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Hop::PlantToAgent => "plant -> agent",
            Hop::LeaderToAgent => "leader -> agent",
            Hop::AgentToNeighbour => "agent -> neighbour",
            Hop::AgentToPlant => "agent -> plant",
            Hop::ToOrchestrator => "-> orchestrator",
        })
    }
}

/// A latency histogram in nanoseconds: 1 ns to 100 s, 3 significant digits.
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid histogram bounds")
}

/// The latencies of every hop a thread (or a whole run) received.
#[derive(Debug, Clone, Default)]
pub struct HopLatencies {
    pub hops: BTreeMap<Hop, Histogram<u64>>,
}

impl HopLatencies {
    fn record(&mut self, hop: Hop, ns: u64) {
        let h = self.hops.entry(hop).or_insert_with(histogram);
        // Saturates at the upper bound instead of failing: a 100 s hop is a stall anyway.
        h.saturating_record(ns.max(1));
    }

    /// Adds another's samples to these.
    pub fn merge(&mut self, other: &HopLatencies) {
        for (hop, h) in &other.hops {
            let mine = self.hops.entry(*hop).or_insert_with(histogram);
            // Same bounds by construction: adding cannot fail.
            let _ = mine.add(h);
        }
    }

    /// Writes every histogram (hop index, then the V2 encoding) to `path`.
    pub fn write(&self, path: &Path) -> io::Result<()> {
        let mut bytes = Vec::new();
        for (hop, h) in &self.hops {
            let mut buf = Vec::new();
            V2Serializer::new()
                .serialize(h, &mut buf)
                .map_err(|e| io::Error::other(format!("{e:?}")))?;
            bytes.push(*hop as u8);
            bytes.extend_from_slice(&(buf.len() as u64).to_le_bytes());
            bytes.extend_from_slice(&buf);
        }
        std::fs::write(path, bytes)
    }

    /// Reads what [`write`](Self::write) wrote.
    pub fn read(path: &Path) -> io::Result<Self> {
        let bytes = std::fs::read(path)?;
        let bad = |what: &str| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}: {what}", path.display()),
            )
        };
        let mut out = HopLatencies::default();
        let mut rest = &bytes[..];
        while let Some((&index, tail)) = rest.split_first() {
            let hop = Hop::from_index(index).ok_or_else(|| bad("unknown hop"))?;
            let (len, tail) = tail.split_at_checked(8).ok_or_else(|| bad("truncated"))?;
            let len = u64::from_le_bytes(len.try_into().map_err(|_| bad("truncated"))?);
            let len = usize::try_from(len).map_err(|_| bad("length"))?;
            let (mut body, tail) = tail.split_at_checked(len).ok_or_else(|| bad("truncated"))?;
            let h: Histogram<u64> = Deserializer::new()
                .deserialize(&mut body)
                .map_err(|e| bad(&format!("{e:?}")))?;
            out.hops.insert(hop, h);
            rest = tail;
        }
        Ok(out)
    }
}

thread_local! {
    static RECORDER: RefCell<Option<HopLatencies>> = const { RefCell::new(None) };
}

/// Starts recording this thread's hop latencies.
pub fn enable() {
    RECORDER.with(|r| *r.borrow_mut() = Some(HopLatencies::default()));
}

/// Whether this thread records (then its sends are stamped: the roles of a run record
/// together or not at all).
pub fn enabled() -> bool {
    RECORDER.with(|r| r.borrow().is_some())
}

/// Records one received message, if this thread records.
pub fn record(hop: Option<Hop>, sent_ns: u64) {
    let Some(hop) = hop else { return };
    RECORDER.with(|r| {
        if let Some(rec) = r.borrow_mut().as_mut() {
            rec.record(hop, now_ns().saturating_sub(sent_ns));
        }
    });
}

/// What this thread recorded, and stops recording; `None` if it did not record.
pub fn take() -> Option<HopLatencies> {
    RECORDER.with(|r| r.borrow_mut().take())
}

/// CLOCK_MONOTONIC in nanoseconds: the same clock in every process of the machine.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::wiring::ProcessId;

    #[test]
    fn histograms_survive_the_file_and_merge() {
        let mut a = HopLatencies::default();
        for ns in [1_000, 2_000, 3_000] {
            a.record(Hop::PlantToAgent, ns);
        }
        a.record(Hop::ToOrchestrator, 50_000);
        let path = std::env::temp_dir().join(format!("qs-hops-{}.bin", std::process::id()));
        a.write(&path).unwrap();
        let b = HopLatencies::read(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        assert_eq!(b.hops[&Hop::PlantToAgent].len(), 3);
        assert_eq!(b.hops[&Hop::ToOrchestrator].len(), 1);
        let mut m = a.clone();
        m.merge(&b);
        assert_eq!(m.hops[&Hop::PlantToAgent].len(), 6);
        let p50 = m.hops[&Hop::PlantToAgent].value_at_quantile(0.5);
        assert!((1_990..=2_010).contains(&p50), "{p50}");
    }

    #[test]
    fn the_hop_follows_topic_and_receiver() {
        let agent = Node::Role(ProcessId::Agent(2));
        assert_eq!(Hop::of(Topic::State(2), agent), Some(Hop::PlantToAgent));
        assert_eq!(
            Hop::of(Topic::Shared(1), agent),
            Some(Hop::AgentToNeighbour)
        );
        assert_eq!(Hop::of(Topic::Shared(1), Node::Orchestrator), None);
        assert_eq!(
            Hop::of(Topic::Command(2), Node::Role(ProcessId::Plant(2))),
            Some(Hop::AgentToPlant)
        );
        assert_eq!(Hop::of(Topic::Control, agent), None);
    }
}
