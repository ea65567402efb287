//! The layout of `replay.mcap`: one channel per topic of the lockstep protocol, every message
//! of every tick, postcard-encoded, plus keyframes of every role (the module docs of
//! [`crate::replay`] list them).

use quadswarm::fault::{Fault, FaultKind};
use quadswarm::messages::{
    Command, ControllerTelemetry, Message, PlantState, Reference, SharedData, Stamped, Ticked,
};
use quadswarm::wiring::{ProcessId, Topic};

/// The file name inside the output folder.
pub const FILE_NAME: &str = "replay.mcap";

/// Message encoding of every channel: the message's Rust fields in declaration order, as
/// postcard writes them (integers as varints, every `f64` as its 8 bytes, so NaNs keep their
/// bits).
pub const MESSAGE_ENCODING: &str = "postcard";

/// The metadata record written first (scenario, faults, keyframe interval) and the one written
/// last (how far the recording goes, and the recorder's own replay of every role).
pub const START: &str = "quadswarm.replay";
pub const END: &str = "quadswarm.replay.end";

/// The version of this layout; a reader refuses another.
pub const VERSION: &str = "1";

/// Keyframes are written every this many ticks: one second of simulated time.
pub fn keyframe_interval(dt: f64) -> u64 {
    ((1.0 / dt).round() as u64).max(1)
}

/// The channel of a role's keyframes, e.g. `keyframe/agent-3`.
pub fn keyframe_topic(id: ProcessId) -> String {
    format!("keyframe/{id}")
}

/// A topic from its channel name (the service name, e.g. `state/3`).
pub fn parse_topic(name: &str) -> Option<Topic> {
    if name == "reference" {
        return Some(Topic::Reference);
    }
    let (kind, uav) = name.split_once('/')?;
    let i: usize = uav.parse().ok().filter(|&i| i > 0)?;
    match kind {
        "state" => Some(Topic::State(i)),
        "shared" => Some(Topic::Shared(i)),
        "command" => Some(Topic::Command(i)),
        "telemetry" => Some(Topic::Telemetry(i)),
        _ => None,
    }
}

/// A role's keyframe channel from its name.
pub fn parse_keyframe_topic(name: &str) -> Option<ProcessId> {
    let role = name.strip_prefix("keyframe/")?;
    if role == "leader" {
        return Some(ProcessId::Leader);
    }
    let (kind, i) = role.split_once('-')?;
    format!("{kind}:{i}").parse().ok()
}

/// The recorded topics of a swarm of `uavs`, in the order each tick writes them.
pub fn topics(uavs: usize) -> Vec<Topic> {
    let mut t = vec![Topic::Reference];
    for i in 1..=uavs {
        t.extend([
            Topic::State(i),
            Topic::Shared(i),
            Topic::Command(i),
            Topic::Telemetry(i),
        ]);
    }
    t
}

/// NaN faults as the metadata keeps them: `agent:3@500,plant:2@300`.
pub fn faults_text(faults: &[(ProcessId, Fault)]) -> String {
    faults
        .iter()
        .filter(|(_, f)| f.kind == FaultKind::Nan)
        .map(|(id, f)| format!("{}@{}", id.spec(), f.tick))
        .collect::<Vec<_>>()
        .join(",")
}

/// The NaN faults of [`faults_text`].
pub fn parse_faults(text: &str) -> Result<Vec<(ProcessId, Fault)>, String> {
    text.split(',')
        .filter(|s| !s.is_empty())
        .map(|s| {
            let (role, tick) = s.rsplit_once('@').ok_or_else(|| format!("`{s}`"))?;
            let tick = tick.parse().map_err(|_| format!("`{s}`"))?;
            Ok((
                role.parse()?,
                Fault {
                    kind: FaultKind::Nan,
                    tick,
                },
            ))
        })
        .collect()
}

/// Bytes enough for the postcard encoding of any message (the largest, the telemetry, is
/// under 400: its fields are at most 8 bytes each).
pub const MAX_ENCODED: usize = 512;

/// One message of one topic, as sent in the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sent {
    Reference(Reference),
    State(PlantState),
    Shared(SharedData),
    Command(Command),
    Telemetry(ControllerTelemetry),
}

/// A value without its send time: that stamp is the wall clock (for `quadswarm bench`), not
/// a result, so it is neither recorded nor compared.
pub fn unstamped<T: Stamped>(mut m: T) -> T {
    m.set_sent_ns(0);
    m
}

impl Sent {
    pub fn reference(m: &Reference) -> Self {
        Sent::Reference(unstamped(*m))
    }
    pub fn state(m: &PlantState) -> Self {
        Sent::State(unstamped(*m))
    }
    pub fn shared(m: &SharedData) -> Self {
        Sent::Shared(unstamped(*m))
    }
    pub fn command(m: &Command) -> Self {
        Sent::Command(unstamped(*m))
    }
    pub fn telemetry(m: &ControllerTelemetry) -> Self {
        Sent::Telemetry(unstamped(*m))
    }

    pub fn tick(&self) -> u64 {
        match self {
            Sent::Reference(m) => m.tick(),
            Sent::State(m) => m.tick(),
            Sent::Shared(m) => m.tick(),
            Sent::Command(m) => m.tick(),
            Sent::Telemetry(m) => m.tick(),
        }
    }

    /// The type's name across processes (`quadswarm::PlantState`).
    pub fn type_name(topic: Topic) -> &'static str {
        match topic {
            Topic::Reference => Reference::TYPE_NAME,
            Topic::State(_) => PlantState::TYPE_NAME,
            Topic::Shared(_) => SharedData::TYPE_NAME,
            Topic::Command(_) => Command::TYPE_NAME,
            Topic::Telemetry(_) => ControllerTelemetry::TYPE_NAME,
            Topic::Control | Topic::Ready(_) | Topic::Traffic(_) => "",
        }
    }

    /// The postcard encoding, in `buf` (large enough for every message type); its bytes.
    pub fn encode<'b>(&self, buf: &'b mut [u8; MAX_ENCODED]) -> Result<&'b [u8], postcard::Error> {
        let out: &[u8] = match self {
            Sent::Reference(m) => postcard::to_slice(m, buf)?,
            Sent::State(m) => postcard::to_slice(m, buf)?,
            Sent::Shared(m) => postcard::to_slice(m, buf)?,
            Sent::Command(m) => postcard::to_slice(m, buf)?,
            Sent::Telemetry(m) => postcard::to_slice(m, buf)?,
        };
        Ok(out)
    }

    /// The message of `topic` in `bytes`; every byte must be used.
    pub fn decode(topic: Topic, bytes: &[u8]) -> Result<Self, postcard::Error> {
        fn take<'a, T: serde::Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, postcard::Error> {
            let (m, rest) = postcard::take_from_bytes(bytes)?;
            if rest.is_empty() {
                Ok(m)
            } else {
                Err(postcard::Error::DeserializeBadEncoding)
            }
        }
        Ok(match topic {
            Topic::Reference => Sent::Reference(take(bytes)?),
            Topic::State(_) => Sent::State(take(bytes)?),
            Topic::Shared(_) => Sent::Shared(take(bytes)?),
            Topic::Command(_) => Sent::Command(take(bytes)?),
            Topic::Telemetry(_) => Sent::Telemetry(take(bytes)?),
            Topic::Control | Topic::Ready(_) | Topic::Traffic(_) => {
                return Err(postcard::Error::DeserializeBadEncoding);
            }
        })
    }

    /// Whether the two are the same bits (NaNs included, which `==` never is).
    pub fn same_bits(&self, other: &Sent) -> bool {
        let (mut a, mut b) = ([0u8; MAX_ENCODED], [0u8; MAX_ENCODED]);
        match (self.encode(&mut a), other.encode(&mut b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
    }

    /// The fields by name, for saying which one differs.
    pub fn fields(&self) -> serde_json::Value {
        let v = match self {
            Sent::Reference(m) => serde_json::to_value(m),
            Sent::State(m) => serde_json::to_value(m),
            Sent::Shared(m) => serde_json::to_value(m),
            Sent::Command(m) => serde_json::to_value(m),
            Sent::Telemetry(m) => serde_json::to_value(m),
        };
        v.unwrap_or(serde_json::Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_and_keyframe_channels_round_trip_through_their_names() {
        for t in topics(3) {
            assert_eq!(parse_topic(&t.to_string()), Some(t));
        }
        assert_eq!(parse_topic("control"), None);
        assert_eq!(parse_topic("state/0"), None);
        for id in ProcessId::all(3) {
            assert_eq!(parse_keyframe_topic(&keyframe_topic(id)), Some(id));
        }
        let faults = parse_faults("agent:3@500,plant:2@7").expect("faults");
        assert_eq!(faults_text(&faults), "agent:3@500,plant:2@7");
        assert!(parse_faults("agent:3").is_err());
    }

    #[test]
    fn a_message_round_trips_bit_for_bit_even_as_nan() {
        let mut s = PlantState {
            tick: 7,
            uav: 2,
            ..Default::default()
        };
        s.position = [f64::NAN, -0.0, 1e-300];
        s.sent_ns = 99;
        let sent = Sent::state(&s);
        let mut space = [0u8; MAX_ENCODED];
        let buf = sent.encode(&mut space).expect("encoded").to_vec();
        let back = Sent::decode(Topic::State(2), &buf).expect("decoded");
        assert!(back.same_bits(&sent));
        assert_ne!(back, sent, "NaN is not equal to itself, but its bits are");
        let Sent::State(b) = back else { panic!() };
        assert_eq!(b.sent_ns, 0, "the send time is not recorded");
        assert_eq!(b.position[1].to_bits(), (-0.0f64).to_bits());
        assert!(Sent::decode(Topic::Command(2), &buf).is_err());
        assert!(Sent::decode(Topic::State(2), &buf[..buf.len() - 1]).is_err());
    }
}
