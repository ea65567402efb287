//! The messages of a recording, tick by tick, whatever carries them: `run.mcap`
//! ([`super::McapRecorder`]) and the live view (`crate::live`) are given the same channels
//! ([`declarations`]) and the same bytes ([`FrameEncoder`]).

use anyhow::Result;
use quadswarm::Scenario;
use serde::Serialize;

use super::channels::{
    COMMAND, CONTROLLER, Channel, Message, REFERENCE, SAFETY, STATE, SafetySample, Stamp,
};
use super::foxglove::{
    FRAME_TRANSFORM, FRAME_TRANSFORM_SCHEMA, SCENE_UPDATE, SCENE_UPDATE_SCHEMA, Time,
};
use super::links;
use super::scene::Scene;
use crate::frame::SwarmFrame;

/// Topic of UAV `i`'s transform (1-based).
pub fn transform_topic(i: usize) -> String {
    format!("/uav{i}/transform")
}

/// Topic of the leader's transform.
pub const LEADER_TRANSFORM_TOPIC: &str = "/leader/transform";

/// Topic of the scene updates.
pub const SCENE_TOPIC: &str = "/scene";

/// Topic of the closest approach, every recorded tick (two UAVs or more).
pub const SAFETY_TOPIC: &str = "/safety";

/// A channel of the recording; UAVs are 0-based here (`State(0)` is `/uav1/state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    Reference,
    State(usize),
    Command(usize),
    Controller(usize),
    Transform(usize),
    LeaderTransform,
    Scene,
    Links,
    Safety,
}

/// A schema: its name and JSON Schema text.
pub struct SchemaSpec {
    pub name: &'static str,
    pub data: Vec<u8>,
}

/// A channel: which, its topic name, and its schema (an index into its group's schemas).
pub struct ChannelSpec {
    pub topic: Topic,
    pub name: String,
    pub schema: usize,
}

/// Schemas and the channels that use them. `run.mcap` adds each group's schemas, then its
/// channels, group after group, so that the ids of the quadswarm channels are those they had
/// before the 3-D view, and each group's are those they had before the groups after it.
pub struct Group {
    pub schemas: Vec<SchemaSpec>,
    pub channels: Vec<ChannelSpec>,
}

fn schema<S: Default>(channel: &Channel<S>) -> Result<SchemaSpec> {
    Ok(SchemaSpec {
        name: channel.schema,
        data: serde_json::to_vec_pretty(&channel.schema_json())?,
    })
}

/// Every channel of a recording of `scenario`, in groups: the quadswarm channels, the 3-D view,
/// (with `[links]`) `/links`, and (with two UAVs or more: one has no pair) `/safety`.
pub fn declarations(scenario: &Scenario) -> Result<Vec<Group>> {
    let n = scenario.uavs();
    let channel = |topic, name: String, schema| ChannelSpec {
        topic,
        name,
        schema,
    };
    let mut quadswarm = vec![channel(Topic::Reference, "/reference".into(), 0)];
    for i in 0..n {
        quadswarm.push(channel(Topic::State(i), format!("/uav{}/state", i + 1), 1));
        quadswarm.push(channel(
            Topic::Command(i),
            format!("/uav{}/command", i + 1),
            2,
        ));
        quadswarm.push(channel(
            Topic::Controller(i),
            format!("/uav{}/controller", i + 1),
            3,
        ));
    }
    let mut view: Vec<ChannelSpec> = (0..n)
        .map(|i| channel(Topic::Transform(i), transform_topic(i + 1), 0))
        .collect();
    view.push(channel(
        Topic::LeaderTransform,
        LEADER_TRANSFORM_TOPIC.into(),
        0,
    ));
    view.push(channel(Topic::Scene, SCENE_TOPIC.into(), 1));
    let mut groups = vec![
        Group {
            schemas: vec![
                schema(&REFERENCE)?,
                schema(&STATE)?,
                schema(&COMMAND)?,
                schema(&CONTROLLER)?,
            ],
            channels: quadswarm,
        },
        Group {
            schemas: vec![
                SchemaSpec {
                    name: FRAME_TRANSFORM,
                    data: FRAME_TRANSFORM_SCHEMA.to_vec(),
                },
                SchemaSpec {
                    name: SCENE_UPDATE,
                    data: SCENE_UPDATE_SCHEMA.to_vec(),
                },
            ],
            channels: view,
        },
    ];
    if scenario.spec.links.is_active() {
        groups.push(Group {
            schemas: vec![SchemaSpec {
                name: links::SCHEMA,
                data: serde_json::to_vec_pretty(&links::schema())?,
            }],
            channels: vec![channel(Topic::Links, links::TOPIC.into(), 0)],
        });
    }
    if has_pairs(scenario) {
        groups.push(Group {
            schemas: vec![schema(&SAFETY)?],
            channels: vec![channel(Topic::Safety, SAFETY_TOPIC.into(), 0)],
        });
    }
    Ok(groups)
}

/// Whether the swarm has a closest pair, hence `/safety`.
fn has_pairs(scenario: &Scenario) -> bool {
    scenario.uavs() >= 2
}

/// Where the encoder's messages go: the channel, the channel's sequence number, the log time
/// (Unix ns) and the JSON.
pub type Emit<'a> = dyn FnMut(Topic, u32, u64, &[u8]) -> Result<()> + 'a;

/// Turns frames into the recording's messages: one per quadswarm channel (and `/links`,
/// `/safety`) on every recorded tick (`output.every`), the 3-D view at its lower rates
/// ([`super::scene`]).
pub struct FrameEncoder {
    every: u64,
    dt: f64,
    /// Unix time (ns) of tick 0.
    start_ns: u64,
    /// Per-channel sequence numbers: the quadswarm channels share one per recorded tick, the
    /// transforms one per transform tick, the scene its own.
    sequence: u32,
    transform_sequence: u32,
    scene_sequence: u32,
    /// Serialisation buffer, reused for every message.
    buf: Vec<u8>,
    scene: Scene,
    safety: bool,
}

impl FrameEncoder {
    pub fn new(scenario: &Scenario, start_ns: u64) -> Self {
        Self {
            every: scenario.spec.output.every,
            dt: scenario.dt(),
            start_ns,
            sequence: 0,
            transform_sequence: 0,
            scene_sequence: 0,
            buf: Vec::with_capacity(4096),
            scene: Scene::new(scenario),
            safety: has_pairs(scenario),
        }
    }

    /// Unix time (ns) of tick 0.
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// Log time of `tick`: the Unix time in nanoseconds, `start_ns` plus the simulated time.
    pub fn log_time(&self, tick: u64) -> u64 {
        self.start_ns + (tick as f64 * self.dt * 1e9).round() as u64
    }

    /// Whether `tick` is a recorded one.
    pub fn records(&self, tick: u64) -> bool {
        tick.is_multiple_of(self.every)
    }

    /// Takes every frame of the run, in order, and gives `emit` the messages of the recorded
    /// ones (`/links` from the frames' link state, which the driver follows tick by tick).
    pub fn encode(&mut self, frame: &SwarmFrame, emit: &mut Emit) -> Result<()> {
        if !self.records(frame.tick) {
            return Ok(());
        }
        let time = self.log_time(frame.tick);
        let stamp = Stamp {
            tick: frame.tick,
            t: frame.t,
        };
        let seq = self.sequence;
        let buf = &mut self.buf;
        let mut put = |topic, seq, msg: &dyn erased::Json| -> Result<()> {
            buf.clear();
            msg.write(buf)?;
            emit(topic, seq, time, buf)
        };
        put(
            Topic::Reference,
            seq,
            &message(stamp, &REFERENCE, frame.reference),
        )?;
        for i in 0..frame.states.len() {
            put(
                Topic::State(i),
                seq,
                &message(stamp, &STATE, &frame.states[i]),
            )?;
            put(
                Topic::Command(i),
                seq,
                &message(stamp, &COMMAND, &frame.commands[i]),
            )?;
            put(
                Topic::Controller(i),
                seq,
                &message(stamp, &CONTROLLER, &frame.telemetry[i]),
            )?;
        }
        // A frame carries the links' state exactly when the scenario has `[links]`, the runs
        // whose recording has the `/links` channel.
        let link_state = match frame.links {
            Some(tracker) => {
                let state = tracker.state();
                put(
                    Topic::Links,
                    seq,
                    &links::LinksMessage::new(tracker, state, frame.t),
                )?;
                Some(state)
            }
            None => None,
        };
        if self.safety {
            let sample = SafetySample {
                closest: frame.closest,
                overlapping: frame.overlapping.iter().filter(|&&o| o).count() as u64,
            };
            put(Topic::Safety, seq, &message(stamp, &SAFETY, &sample))?;
        }
        self.sequence = seq.wrapping_add(1);
        let stamp = Time::from_ns(time);
        if let Some((uavs, leader)) = self.scene.transforms(frame, stamp) {
            let seq = self.transform_sequence;
            for (i, t) in uavs.iter().enumerate() {
                if let Some(t) = t {
                    put(Topic::Transform(i), seq, t)?;
                }
            }
            if let Some(t) = &leader {
                put(Topic::LeaderTransform, seq, t)?;
            }
            self.transform_sequence = seq.wrapping_add(1);
        }
        if let Some(update) = self.scene.update(frame, link_state, stamp) {
            let seq = self.scene_sequence;
            put(Topic::Scene, seq, &update)?;
            self.scene_sequence = seq.wrapping_add(1);
        }
        Ok(())
    }
}

fn message<'a, S>(stamp: Stamp, channel: &'a Channel<S>, source: &'a S) -> Message<'a, S> {
    Message {
        stamp,
        channel,
        source,
    }
}

/// Messages of different types behind one reference: serialised as JSON into a buffer.
mod erased {
    pub trait Json {
        fn write(&self, buf: &mut Vec<u8>) -> serde_json::Result<()>;
    }

    impl<T: super::Serialize> Json for T {
        fn write(&self, buf: &mut Vec<u8>) -> serde_json::Result<()> {
            serde_json::to_writer(buf, self)
        }
    }
}
