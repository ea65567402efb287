//! `run.mcap`: every recorded tick of a run as an [MCAP](https://mcap.dev) file, so that any
//! signal can be plotted in Foxglove (open the file, add a Plot panel, type e.g.
//! `/uav1/controller.chi[0]`).
//!
//! One channel per service the orchestrator subscribes to, each with message encoding `json`
//! and a JSON Schema (schema encoding `jsonschema`) per message type. Each message type is one
//! table of fields in [`channels`] (name, description with unit, accessor), from which both
//! its schema and its messages are generated:
//!
//! | topic | schema | table |
//! |---|---|---|
//! | `/reference` | `quadswarm.Reference` | [`channels::REFERENCE`] |
//! | `/uav<i>/state` | `quadswarm.PlantState` | [`channels::STATE`] |
//! | `/uav<i>/command` | `quadswarm.Command` | [`channels::COMMAND`] |
//! | `/uav<i>/controller` | `quadswarm.ControllerTelemetry` | [`channels::CONTROLLER`] |
//!
//! `i` is the paper's 1-based UAV id, as in `timeseries.csv`. Every message also carries
//! `tick` and `t` (s), and the per-UAV ones `uav`. Field names are the Rust field names,
//! vectors are JSON arrays, numbers are written in shortest round-trip form. The kept ticks
//! are those of `timeseries.csv` (every `output.every`-th).
//!
//! For Foxglove's 3-D panel, [`view`] adds `foxglove.FrameTransform` topics (`/uav<i>/transform`,
//! `/leader/transform`) and a `foxglove.SceneUpdate` topic (`/scene`) with Foxglove's own schemas
//! ([`foxglove`]), at the lower rates of [`scene`].
//!
//! Log and publish times are wall-clock: `start_ns + round(tick * dt * 1e9)`, where `start_ns`
//! is the Unix time (ns) at which the recorder was created (the metadata record's `start_ns`),
//! so Foxglove shows the day of the run rather than 1970-01-01; the simulated time is still
//! every message's `t`, and `log_time - start_ns` in nanoseconds.
//!
//! Not recorded: the agents' shared data (`SharedData`), which the orchestrator does not
//! subscribe to, the formation error `h_i - F_i - n` (derived by the monitor; it is in
//! `timeseries.csv`), and controller state that is not in `ControllerTelemetry` (the
//! leader-velocity estimate and the disturbance observers of the remedies).
//!
//! The file is chunked (zstd level 1; 38.5 MB for the 120 s paper5 run, 3.2 MB of it the 3-D
//! view) with message and
//! chunk indexes and a summary, so Foxglove can seek in it; a metadata record `quadswarm` holds
//! the scenario name, `dt`, `every`, the number of UAVs and `start_ns`.

pub mod attitude;
pub mod channels;
pub mod foxglove;
pub mod scene;
pub mod view;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata};
use quadswarm::Scenario;
use serde::Serialize;

use crate::frame::SwarmFrame;
use channels::{COMMAND, CONTROLLER, Channel, Message, REFERENCE, STATE, Stamp};
use view::View;

/// The file name inside the output folder.
pub const FILE_NAME: &str = "run.mcap";

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

/// Schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Writes `run.mcap` tick by tick.
pub struct McapRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    every: u64,
    dt: f64,
    /// Unix time (ns) of tick 0.
    start_ns: u64,
    reference: u16,
    uavs: Vec<UavChannels>,
    /// Serialisation buffer, reused for every message.
    buf: Vec<u8>,
    /// Per-channel sequence number: every channel gets one message per recorded tick.
    sequence: u32,
    /// The Foxglove 3-D topics.
    view: View,
}

/// Channel ids of one UAV.
struct UavChannels {
    state: u16,
    command: u16,
    controller: u16,
}

impl McapRecorder {
    /// Creates `<dir>/run.mcap` (and `dir`), with its schemas and channels, tick 0 at the
    /// current time. Ticks are kept every `scenario.spec.output.every` ticks, the same
    /// decimation as `timeseries.csv`.
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self> {
        Self::create_at(dir, scenario, SystemTime::now())
    }

    /// [`McapRecorder::create`] with tick 0 at `start` (a test's fixed clock).
    pub fn create_at(dir: &Path, scenario: &Scenario, start: SystemTime) -> Result<Self> {
        let start_ns = start
            .duration_since(UNIX_EPOCH)
            .ok()
            .and_then(|d| u64::try_from(d.as_nanos()).ok())
            .context("the system clock is not between 1970 and 2554: cannot stamp run.mcap")?;
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        let path = dir.join(FILE_NAME);
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        // zstd level 1 in the calling thread: on paper5 (12 000 kept ticks, 101 MB of JSON)
        // level 1 was both faster and smaller than the default level 3 (35 MB vs 39 MB), and a
        // worker thread gained nothing on a 2-vCPU machine. No worker also means the bytes do
        // not depend on the machine's CPU count (the crate's default).
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .create(BufWriter::with_capacity(1 << 20, file))
            .with_context(|| format!("cannot write {}", path.display()))?;

        // Before the first schema: metadata records end the current chunk.
        writer.write_metadata(&Metadata {
            name: "quadswarm".into(),
            metadata: BTreeMap::from([
                ("scenario".into(), scenario.spec.name.clone()),
                ("dt".into(), scenario.dt().to_string()),
                ("every".into(), scenario.spec.output.every.to_string()),
                ("uavs".into(), scenario.uavs().to_string()),
                ("start_ns".into(), start_ns.to_string()),
            ]),
        })?;

        let no_metadata = BTreeMap::new();
        let channel = |writer: &mut mcap::Writer<_>, schema: u16, topic: &str| {
            writer
                .add_channel(schema, topic, MESSAGE_ENCODING, &no_metadata)
                .with_context(|| format!("cannot add the channel {topic}"))
        };
        let reference_schema = add_schema(&mut writer, &REFERENCE)?;
        let state_schema = add_schema(&mut writer, &STATE)?;
        let command_schema = add_schema(&mut writer, &COMMAND)?;
        let controller_schema = add_schema(&mut writer, &CONTROLLER)?;

        let reference = channel(&mut writer, reference_schema, "/reference")?;
        let mut uavs = Vec::with_capacity(scenario.uavs());
        for i in 1..=scenario.uavs() {
            uavs.push(UavChannels {
                state: channel(&mut writer, state_schema, &format!("/uav{i}/state"))?,
                command: channel(&mut writer, command_schema, &format!("/uav{i}/command"))?,
                controller: channel(
                    &mut writer,
                    controller_schema,
                    &format!("/uav{i}/controller"),
                )?,
            });
        }
        // After the quadswarm channels, so that these keep the schema and channel ids they
        // had before the 3-D view.
        let view = View::create(&mut writer, scenario)?;
        Ok(Self {
            writer,
            every: scenario.spec.output.every,
            dt: scenario.dt(),
            start_ns,
            reference,
            uavs,
            buf: Vec::with_capacity(4096),
            sequence: 0,
            view,
        })
    }

    /// Log time of `tick`: the Unix time in nanoseconds, `start_ns` plus the simulated time.
    pub fn log_time(&self, tick: u64) -> u64 {
        self.start_ns + (tick as f64 * self.dt * 1e9).round() as u64
    }

    /// Records the frame if it is one of the kept ticks.
    pub fn record(&mut self, frame: &SwarmFrame) -> Result<()> {
        if !frame.tick.is_multiple_of(self.every) {
            return Ok(());
        }
        let time = self.log_time(frame.tick);
        let stamp = Stamp {
            tick: frame.tick,
            t: frame.t,
        };
        let mut out = Out {
            writer: &mut self.writer,
            buf: &mut self.buf,
            sequence: self.sequence,
            time,
            stamp,
        };
        out.write(self.reference, &REFERENCE, frame.reference)?;
        for (i, ids) in self.uavs.iter().enumerate() {
            out.write(ids.state, &STATE, &frame.states[i])?;
            out.write(ids.command, &COMMAND, &frame.commands[i])?;
            out.write(ids.controller, &CONTROLLER, &frame.telemetry[i])?;
        }
        self.sequence = self.sequence.wrapping_add(1);
        self.view
            .record(&mut self.writer, &mut self.buf, frame, time)
    }

    /// Writes the last chunk, the indexes and the summary, and flushes the file.
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().context("cannot finish run.mcap")?;
        self.writer
            .into_inner()
            .into_inner()
            .map_err(|e| e.into_error())
            .context("cannot write run.mcap")?;
        Ok(())
    }
}

/// Writes `msg` as JSON on the channel `channel_id`, logged and published at `time`.
fn write_json<T: Serialize>(
    writer: &mut mcap::Writer<BufWriter<File>>,
    buf: &mut Vec<u8>,
    channel_id: u16,
    sequence: u32,
    time: u64,
    msg: &T,
) -> Result<()> {
    buf.clear();
    serde_json::to_writer(&mut *buf, msg)?;
    writer.write_to_known_channel(
        &MessageHeader {
            channel_id,
            sequence,
            log_time: time,
            publish_time: time,
        },
        buf,
    )?;
    Ok(())
}

/// Adds the schema of `channel`, pretty-printed JSON.
fn add_schema<S: Default>(
    writer: &mut mcap::Writer<BufWriter<File>>,
    channel: &Channel<S>,
) -> Result<u16> {
    let data = serde_json::to_vec_pretty(&channel.schema_json())?;
    writer
        .add_schema(channel.schema, SCHEMA_ENCODING, &data)
        .with_context(|| format!("cannot add the schema {}", channel.schema))
}

/// Where the messages of one recorded tick go: they share its sequence number and time.
struct Out<'a> {
    writer: &'a mut mcap::Writer<BufWriter<File>>,
    /// Serialisation buffer, reused for every message.
    buf: &'a mut Vec<u8>,
    sequence: u32,
    time: u64,
    stamp: Stamp,
}

impl Out<'_> {
    /// Writes `source` as a message of `channel` on the channel `channel_id`.
    fn write<S>(&mut self, channel_id: u16, channel: &Channel<S>, source: &S) -> Result<()> {
        let msg = Message {
            stamp: self.stamp,
            channel,
            source,
        };
        write_json(
            self.writer,
            self.buf,
            channel_id,
            self.sequence,
            self.time,
            &msg,
        )
    }
}
