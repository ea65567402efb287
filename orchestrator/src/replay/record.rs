//! Writes `replay.mcap` during a run: every message of every tick, and keyframes of every
//! role, made by the recorder's own replica of each role stepped on the recorded messages
//! (which checks, at every tick, that each role replays identically).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata};
use quadswarm::Scenario;
use quadswarm::fault::Fault;
use quadswarm::wiring::{ProcessId, Topic};

use super::format::{self, FILE_NAME, MESSAGE_ENCODING, Sent};
use super::replica::Replica;
use super::tick::TickMessages;
use crate::frame::SwarmFrame;
use crate::kept::{Kept, State, TickFile, When, WriteFailed, up_to};
use crate::recording::{cut_and_close, finish_file};

/// What a recording needs besides the ticks: the run's scenario as its folder keeps it, and
/// its injected faults (a replay carries out the NaN ones again).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplaySource {
    pub scenario_text: String,
    pub faults: Vec<(ProcessId, Fault)>,
}

/// The recorder's replica of one role, and the first tick at which it did not send what the
/// role sent (after which it makes no keyframes).
struct Shadow {
    replica: Replica,
    keyframes: u16,
    differs: Option<String>,
}

/// Writes `replay.mcap` tick by tick.
pub struct ReplayRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    file: TickFile,
    interval: u64,
    dt: f64,
    channels: Vec<(Topic, u16)>,
    shadows: Vec<Shadow>,
    messages: TickMessages,
    sent: Vec<Sent>,
    buf: Box<[u8; format::MAX_ENCODED]>,
}

impl ReplayRecorder {
    /// Creates `<dir>/replay.mcap` with its metadata and channels.
    pub fn create(dir: &Path, scenario: &Scenario, source: &ReplaySource) -> Result<Self> {
        let path = dir.join(FILE_NAME);
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        // LZ4 in this thread (the same bytes on every machine): on paper5 it recorded in 3.98 s
        // against zstd level 1's 5.10 s, for 11 % more bytes (383 MB against 345 MB), and
        // reads back faster.
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .compression_threads(0)
            .create(BufWriter::with_capacity(1 << 20, file))
            .with_context(|| format!("cannot write {}", path.display()))?;
        let interval = format::keyframe_interval(scenario.dt());
        writer.write_metadata(&Metadata {
            name: format::START.into(),
            metadata: BTreeMap::from([
                ("version".into(), format::VERSION.into()),
                ("scenario".into(), source.scenario_text.clone()),
                ("faults".into(), format::faults_text(&source.faults)),
                ("keyframe_interval".into(), interval.to_string()),
                ("uavs".into(), scenario.uavs().to_string()),
                ("ticks".into(), scenario.ticks.to_string()),
            ]),
        })?;
        let mut channels = Vec::new();
        for topic in format::topics(scenario.uavs()) {
            let meta = BTreeMap::from([("type".into(), Sent::type_name(topic).into())]);
            let name = topic.to_string();
            let id = writer
                .add_channel(0, &name, MESSAGE_ENCODING, &meta)
                .with_context(|| format!("cannot add the channel {name}"))?;
            channels.push((topic, id));
        }
        let mut shadows = Vec::new();
        for id in ProcessId::all(scenario.uavs()) {
            let name = format::keyframe_topic(id);
            let meta = BTreeMap::from([("role".into(), id.spec())]);
            let keyframes = writer
                .add_channel(0, &name, MESSAGE_ENCODING, &meta)
                .with_context(|| format!("cannot add the channel {name}"))?;
            shadows.push(Shadow {
                replica: Replica::new(scenario, id, &source.faults),
                keyframes,
                differs: None,
            });
        }
        Ok(Self {
            writer,
            file: TickFile::new(path),
            interval,
            dt: scenario.dt(),
            channels,
            shadows,
            messages: TickMessages::new(scenario.uavs()),
            sent: Vec::new(),
            buf: Box::new([0; format::MAX_ENCODED]),
        })
    }

    /// Records every message of the frame (and the keyframes due at its tick), then steps the
    /// replicas through it.
    pub fn record(&mut self, frame: &SwarmFrame) -> Result<(), WriteFailed> {
        if self.file.failed {
            return Ok(());
        }
        let written = self.write_tick(frame);
        self.file.took(frame.tick, frame.t, written)
    }

    fn write_tick(&mut self, frame: &SwarmFrame) -> Result<()> {
        let k = frame.tick;
        self.messages.fill_from(frame);
        let header = |channel_id| MessageHeader {
            channel_id,
            sequence: k as u32,
            log_time: k,
            publish_time: k,
        };
        if k.is_multiple_of(self.interval) {
            for s in self.shadows.iter().filter(|s| s.differs.is_none()) {
                let snapshot = s.replica.snapshot()?;
                self.writer
                    .write_to_known_channel(&header(s.keyframes), &snapshot)?;
            }
        }
        for &(topic, channel) in &self.channels {
            let Some(m) = self.messages.get(topic) else {
                continue;
            };
            let bytes = m.encode(&mut self.buf)?;
            self.writer
                .write_to_known_channel(&header(channel), bytes)?;
        }
        for s in self.shadows.iter_mut().filter(|s| s.differs.is_none()) {
            let id = s.replica.id();
            let differs = match s.replica.tick(k, &self.messages, &mut self.sent) {
                Err(e) => Some(format!("{e}")),
                Ok(()) => s
                    .replica
                    .outputs()
                    .into_iter()
                    .zip(&self.sent)
                    .find(|(topic, sent)| {
                        self.messages
                            .get(*topic)
                            .is_none_or(|recorded| !recorded.same_bits(sent))
                    })
                    .map(|(topic, _)| format!("`{topic}` differs at tick {k}")),
            };
            if let Some(why) = differs {
                tracing::warn!(
                    "{id} does not replay identically ({why}): its keyframes stop at tick {k}"
                );
                s.differs = Some(why);
            }
        }
        Ok(())
    }

    /// Finishes the file (or cuts it after its last whole chunk, after a failed write) and says
    /// what it holds; the error is a failure while finishing it.
    /// `stopped` is why the run stopped early, if it did (a divergence).
    pub fn close(
        self,
        after_tick: Option<u64>,
        stopped: Option<&str>,
    ) -> (Kept, Option<WriteFailed>) {
        let Self {
            mut writer,
            file: TickFile { path, failed, last },
            shadows,
            dt,
            ..
        } = self;
        let when = When::Closing { after_tick };
        let differing: Vec<String> = shadows
            .iter()
            .filter_map(|s| Some(format!("{}: {}", s.replica.id(), s.differs.as_ref()?)))
            .collect();
        let verdict = if differing.is_empty() {
            "identical".to_string()
        } else {
            differing.join("; ")
        };
        let end = Metadata {
            name: format::END.into(),
            metadata: BTreeMap::from([
                (
                    "last_tick".into(),
                    last.map_or_else(String::new, |(k, _)| k.to_string()),
                ),
                ("replayed".into(), verdict.clone()),
                ("stopped".into(), stopped.unwrap_or_default().to_string()),
            ]),
        };
        let ended = if failed {
            None
        } else {
            writer
                .write_metadata(&end)
                .err()
                .map(|e| WriteFailed::new(&path, when, &e))
        };
        let file = TickFile {
            path,
            failed: failed || ended.is_some(),
            last,
        };
        let failure = match finish_file(writer, &file, when) {
            Ok(()) => {
                let detail = format!(
                    "every message of every tick{}, and keyframes; the recorder's replay of \
                     every role: {verdict}",
                    up_to(last)
                );
                return (Kept::new(FILE_NAME, State::Complete, last, detail), None);
            }
            Err(failure) => ended.or(failure),
        };
        let path = file.path;
        let (detail, kept) = match cut_and_close(&path) {
            Ok(cut) => {
                // Log times are ticks; the last whole chunk may end inside its last tick.
                let kept = if cut.data_end {
                    last
                } else {
                    cut.last_chunk_end
                        .and_then(|k| k.checked_sub(1))
                        .map(|k| (k, k as f64 * dt))
                };
                (
                    format!(
                        "every message{} (the part-written chunk after them was cut off); \
                         `quadswarm replay` reads it from the start",
                        up_to(kept)
                    ),
                    kept,
                )
            }
            Err(e) => (
                format!("it ends in a part-written chunk, and could not be cut there: {e}"),
                None,
            ),
        };
        (
            Kept::new(FILE_NAME, State::Truncated, kept, detail),
            failure,
        )
    }
}
