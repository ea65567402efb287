//! The Foxglove 3-D topics of `run.mcap` ([`super::scene`] says what they show): their
//! schemas, channels and sequence numbers.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;

use anyhow::{Context, Result};
use quadswarm::Scenario;
use quadswarm::links::LinkState;

use super::foxglove::{
    FRAME_TRANSFORM, FRAME_TRANSFORM_SCHEMA, SCENE_UPDATE, SCENE_UPDATE_SCHEMA, Time,
};
use super::scene::Scene;
use super::{MESSAGE_ENCODING, SCHEMA_ENCODING, write_json};
use crate::frame::SwarmFrame;

/// Topic of UAV `i`'s transform (1-based).
pub fn transform_topic(i: usize) -> String {
    format!("/uav{i}/transform")
}

/// Topic of the leader's transform.
pub const LEADER_TRANSFORM_TOPIC: &str = "/leader/transform";

/// Topic of the scene updates.
pub const SCENE_TOPIC: &str = "/scene";

/// The 3-D topics of one recording.
pub struct View {
    scene: Scene,
    /// Channel of UAV `i + 1`'s transform.
    uavs: Vec<u16>,
    leader: u16,
    scene_channel: u16,
    /// One per transform tick, shared by the transform channels (as the quadswarm channels
    /// share one per recorded tick).
    transform_sequence: u32,
    scene_sequence: u32,
}

type Writer = mcap::Writer<BufWriter<File>>;

impl View {
    /// Adds the two Foxglove schemas and the channels.
    pub fn create(writer: &mut Writer, scenario: &Scenario) -> Result<Self> {
        let schema = |writer: &mut Writer, name: &str, data: &[u8]| {
            writer
                .add_schema(name, SCHEMA_ENCODING, data)
                .with_context(|| format!("cannot add the schema {name}"))
        };
        let transform = schema(writer, FRAME_TRANSFORM, FRAME_TRANSFORM_SCHEMA)?;
        let scene = schema(writer, SCENE_UPDATE, SCENE_UPDATE_SCHEMA)?;
        let no_metadata = BTreeMap::new();
        let mut channel = |schema: u16, topic: &str| {
            writer
                .add_channel(schema, topic, MESSAGE_ENCODING, &no_metadata)
                .with_context(|| format!("cannot add the channel {topic}"))
        };
        let uavs = (1..=scenario.uavs())
            .map(|i| channel(transform, &transform_topic(i)))
            .collect::<Result<_>>()?;
        let leader = channel(transform, LEADER_TRANSFORM_TOPIC)?;
        let scene_channel = channel(scene, SCENE_TOPIC)?;
        Ok(Self {
            scene: Scene::new(scenario),
            uavs,
            leader,
            scene_channel,
            transform_sequence: 0,
            scene_sequence: 0,
        })
    }

    /// Writes the transforms and the scene update of `frame`, on their ticks, the graph drawn
    /// with the state of `links` if the run has them; `time` is the frame's log time (Unix
    /// ns), which is also the messages' own timestamp.
    pub fn record(
        &mut self,
        writer: &mut Writer,
        buf: &mut Vec<u8>,
        frame: &SwarmFrame,
        links: Option<&LinkState>,
        time: u64,
    ) -> Result<()> {
        let stamp = Time::from_ns(time);
        if let Some((uavs, leader)) = self.scene.transforms(frame, stamp) {
            let seq = self.transform_sequence;
            for (&channel, t) in self.uavs.iter().zip(&uavs) {
                if let Some(t) = t {
                    write_json(writer, buf, channel, seq, time, t)?;
                }
            }
            if let Some(t) = &leader {
                write_json(writer, buf, self.leader, seq, time, t)?;
            }
            self.transform_sequence = seq.wrapping_add(1);
        }
        if let Some(update) = self.scene.update(frame, links, stamp) {
            let seq = self.scene_sequence;
            write_json(writer, buf, self.scene_channel, seq, time, &update)?;
            self.scene_sequence = seq.wrapping_add(1);
        }
        Ok(())
    }
}
