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
//! | `/links` (with `[links]`) | `quadswarm.Links` | [`links`]: every edge and link's state |
//! | `/safety` (two UAVs or more) | `quadswarm.Safety` | [`channels::SAFETY`]: the closest pair of envelopes |
//!
//! `i` is the paper's 1-based UAV id, as in `timeseries.csv`. Every message also carries
//! `tick` and `t` (s), and the per-UAV ones `uav`. Field names are the Rust field names,
//! vectors are JSON arrays, numbers are written in shortest round-trip form. The kept ticks
//! are those of `timeseries.csv` (every `output.every`-th).
//!
//! For Foxglove's 3-D panel, `foxglove.FrameTransform` topics (`/uav<i>/transform`,
//! `/leader/transform`) and a `foxglove.SceneUpdate` topic (`/scene`) with Foxglove's own schemas
//! ([`foxglove`]), at the lower rates of [`scene`]; the scene draws each UAV's collision
//! envelope, red while it overlaps another.
//!
//! Which channels there are and what each frame's messages are is [`encoder`]'s, so the live
//! view (`run --live`, [`crate::live`]) carries the same channels and the same bytes.
//!
//! Log and publish times are wall-clock: `start_ns + round(tick * dt * 1e9)`, where `start_ns`
//! is the Unix time (ns) at which the recorder was created (the metadata record's `start_ns`),
//! so Foxglove shows the day of the run rather than 1970-01-01; the simulated time is still
//! every message's `t`, and `log_time - start_ns` in nanoseconds.
//!
//! Not recorded here: the agents' shared data (`SharedData`; `run --replayable` writes it, with
//! every other message of every tick and keyframes of every role's state, into `replay.mcap`:
//! [`crate::replay`]), the formation error `h_i - F_i - n` (derived by the monitor; it is in
//! `timeseries.csv`), and controller state that is not in `ControllerTelemetry` (the
//! leader-velocity estimate and the disturbance observers of the remedies).
//!
//! The file is chunked (zstd level 1; 37.5 MB for the 120 s paper5 run) with message and
//! chunk indexes and a summary, so Foxglove can seek in it; a metadata record `quadswarm` holds
//! the scenario name, `dt`, `every`, the number of UAVs and `start_ns`.
//!
//! A file whose writing fails (a full disk) is cut after its last whole record, which frees
//! the part-written chunk's room, and closed there with a data end and a footer: an MCAP file
//! without summary section or index, which readers read from the start, holding every message
//! of the chunks written whole ([`McapRecorder::close`]).

pub mod attitude;
pub mod channels;
pub mod encoder;
pub mod foxglove;
pub mod links;
pub mod scene;

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata, op};
use quadswarm::Scenario;

use crate::frame::SwarmFrame;
use crate::kept::{Kept, State, TickFile, When, WriteFailed, up_to};
use encoder::{FrameEncoder, Topic};

/// The file name inside the output folder.
pub const FILE_NAME: &str = "run.mcap";

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

/// Schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Writes `run.mcap` tick by tick.
pub struct McapRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    /// Where it is, whether a write has failed (then it is cut at [`Self::close`]), and the
    /// last tick recorded.
    file: TickFile,
    every: u64,
    dt: f64,
    /// Unix time (ns) of tick 0.
    start_ns: u64,
    /// The messages of each frame.
    encoder: FrameEncoder,
    /// The file's channel id of each topic.
    ids: BTreeMap<Topic, u16>,
}

/// `time` as Unix nanoseconds, the log times' origin.
pub fn unix_ns(time: SystemTime) -> Result<u64> {
    time.duration_since(UNIX_EPOCH)
        .ok()
        .and_then(|d| u64::try_from(d.as_nanos()).ok())
        .context("the system clock is not between 1970 and 2554: cannot stamp the recording")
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
        let start_ns = unix_ns(start)?;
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
        let mut ids = BTreeMap::new();
        for group in encoder::declarations(scenario)? {
            let mut schemas = Vec::with_capacity(group.schemas.len());
            for schema in &group.schemas {
                schemas.push(
                    writer
                        .add_schema(schema.name, SCHEMA_ENCODING, &schema.data)
                        .with_context(|| format!("cannot add the schema {}", schema.name))?,
                );
            }
            for c in &group.channels {
                let id = writer
                    .add_channel(schemas[c.schema], &c.name, MESSAGE_ENCODING, &no_metadata)
                    .with_context(|| format!("cannot add the channel {}", c.name))?;
                ids.insert(c.topic, id);
            }
        }
        Ok(Self {
            writer,
            file: TickFile::new(path),
            every: scenario.spec.output.every,
            dt: scenario.dt(),
            start_ns,
            encoder: FrameEncoder::new(scenario, start_ns),
            ids,
        })
    }

    /// Log time of `tick`: the Unix time in nanoseconds, `start_ns` plus the simulated time.
    pub fn log_time(&self, tick: u64) -> u64 {
        self.encoder.log_time(tick)
    }

    /// Takes every frame; records those of the kept ticks.
    pub fn record(&mut self, frame: &SwarmFrame) -> Result<(), WriteFailed> {
        if self.file.failed {
            return Ok(());
        }
        let kept = self.encoder.records(frame.tick);
        let (writer, ids) = (&mut self.writer, &self.ids);
        let written = self
            .encoder
            .encode(frame, &mut |topic, sequence, time, data| {
                let channel_id = *ids
                    .get(&topic)
                    .with_context(|| format!("run.mcap has no channel for {topic:?}"))?;
                writer.write_to_known_channel(
                    &MessageHeader {
                        channel_id,
                        sequence,
                        log_time: time,
                        publish_time: time,
                    },
                    data,
                )?;
                Ok(())
            });
        if kept {
            self.file.took(frame.tick, frame.t, written)
        } else {
            // Nothing is written between the kept ticks (the links are only followed).
            written.map_err(|e| {
                let when = When::Tick {
                    tick: frame.tick,
                    t: frame.t,
                };
                WriteFailed::new(&self.file.path, when, e.as_ref())
            })
        }
    }

    /// Writes the last chunk, the indexes and the summary, and flushes the file.
    pub fn finish(self) -> Result<()> {
        match self.close(None) {
            (_, Some(failed)) => Err(failed.into()),
            (kept, None) if kept.state == State::Complete => Ok(()),
            (kept, None) => anyhow::bail!("{kept}"),
        }
    }

    /// Finishes the file if no write has failed and it can; otherwise cuts it after its last
    /// whole record and closes it there (see the module's docs). Says what the file holds; the
    /// error is a failure while finishing it (one while recording was told at its tick).
    pub fn close(self, after_tick: Option<u64>) -> (Kept, Option<WriteFailed>) {
        let Self {
            writer,
            file: TickFile { path, failed, last },
            every,
            dt,
            start_ns,
            ..
        } = self;
        let when = When::Closing { after_tick };
        let file = TickFile { path, failed, last };
        let failure = match finish_file(writer, &file, when) {
            Ok(()) => {
                let detail = format!(
                    "every recorded tick{}, with its summary section and index",
                    up_to(last)
                );
                return (Kept::new(FILE_NAME, State::Complete, last, detail), None);
            }
            Err(failure) => failure,
        };
        let path = file.path;
        let tick_of = |log_time: u64| {
            let k = (log_time.saturating_sub(start_ns) as f64 / (dt * 1e9)).round() as u64;
            (k, k as f64 * dt)
        };
        let detail_and_last = match cut_and_close(&path) {
            Ok(cut) => {
                // The last whole chunk may end inside the messages of its last tick.
                let kept = if cut.data_end {
                    last
                } else {
                    cut.last_chunk_end
                        .map(tick_of)
                        .and_then(|(k, _)| k.checked_sub(every))
                        .map(|k| (k, k as f64 * dt))
                };
                let detail = match (kept, cut.closed) {
                    (None, _) if cut.magic => {
                        "no message reached the disk in a whole chunk".to_string()
                    }
                    (None, _) => "empty: not even its header reached the disk".to_string(),
                    (Some(_), true) => format!(
                        "every message{} (the part-written chunk after them was cut off); \
                         closed without its summary section and index, so readers read it \
                         from the start",
                        up_to(kept)
                    ),
                    (Some(_), false) => format!(
                        "every message{} in whole chunks, but there was no room to close the \
                         file: readers that stream it from the start read them, then fail at \
                         its end",
                        up_to(kept)
                    ),
                };
                (detail, kept)
            }
            Err(e) => (
                format!("it ends in a part-written chunk, and could not be cut there: {e}"),
                None,
            ),
        };
        let (detail, kept) = detail_and_last;
        (
            Kept::new(FILE_NAME, State::Truncated, kept, detail),
            failure,
        )
    }
}

/// Finishes the MCAP file of `writer` (its last chunk, indexes and summary, flushed) unless a
/// write to it has failed. `Err` when it is to be cut instead ([`cut_and_close`]), with the
/// failure to finish it if that is why; what is still buffered would land after the cut, so it
/// is dropped unwritten.
pub fn finish_file(
    mut writer: mcap::Writer<BufWriter<File>>,
    file: &TickFile,
    when: When,
) -> Result<(), Option<WriteFailed>> {
    if file.failed {
        drop(writer.into_inner().into_parts());
        return Err(None);
    }
    if let Err(e) = writer.finish() {
        let failed = WriteFailed::new(&file.path, when, &e);
        drop(writer.into_inner().into_parts());
        return Err(Some(failed));
    }
    match writer.into_inner().into_inner() {
        Ok(_) => Ok(()),
        Err(e) => {
            let (error, buffered) = e.into_parts();
            let failed = WriteFailed::new(&file.path, when, &error);
            drop(buffered.into_parts());
            Err(Some(failed))
        }
    }
}

/// What [`cut_and_close`] left.
pub struct Cut {
    /// The file starts with the MCAP magic (else it is now empty).
    pub magic: bool,
    /// The log time of the last message of the last whole chunk.
    pub last_chunk_end: Option<u64>,
    /// The data section was whole (the failure came in the summary section).
    pub data_end: bool,
    /// A data end (if missing), a footer and the closing magic were written after the cut.
    pub closed: bool,
}

/// Cuts the MCAP file at `path` after its last whole record and closes it there with a data
/// end record (CRC 0: not computed, as the specification allows), a footer that says there is
/// no summary section, and the magic. The records are walked by their headers (opcode and
/// length), reading only the times at the start of each chunk, so this is quick however large
/// the file. A chunk still being written has the writer's placeholder length (all ones).
pub fn cut_and_close(path: &Path) -> io::Result<Cut> {
    let mut file = OpenOptions::new().read(true).write(true).open(path)?;
    let len = file.metadata()?.len();
    let mut r = BufReader::new(&file);
    let mut magic = [0u8; 8];
    if len < magic.len() as u64 || r.read_exact(&mut magic).is_err() || magic != mcap::MAGIC {
        drop(r);
        file.set_len(0)?;
        return Ok(Cut {
            magic: false,
            last_chunk_end: None,
            data_end: false,
            closed: false,
        });
    }
    let mut pos = magic.len() as u64;
    let mut last_chunk_end = None;
    let mut data_end = false;
    let mut head = [0u8; 9];
    while pos + head.len() as u64 <= len {
        r.read_exact(&mut head)?;
        let body = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        let Some(end) = (pos + head.len() as u64)
            .checked_add(body)
            .filter(|&end| end <= len)
        else {
            break;
        };
        let mut skip = body;
        if head[0] == op::CHUNK {
            // message_start_time, message_end_time.
            let mut times = [0u8; 16];
            if body < times.len() as u64 {
                break;
            }
            r.read_exact(&mut times)?;
            last_chunk_end = Some(u64::from_le_bytes(times[8..].try_into().expect("8 bytes")));
            skip -= times.len() as u64;
        }
        // `end <= len`, so it fits.
        r.seek_relative(skip as i64)?;
        pos = end;
        if head[0] == op::DATA_END {
            data_end = true;
            break;
        }
    }
    drop(r);
    file.set_len(pos)?;
    let mut tail = Vec::with_capacity(64);
    if !data_end {
        tail.push(op::DATA_END);
        tail.extend(4u64.to_le_bytes());
        tail.extend(0u32.to_le_bytes());
    }
    // summary_start, summary_offset_start (0: none), summary_crc.
    tail.push(op::FOOTER);
    tail.extend(20u64.to_le_bytes());
    tail.extend([0u8; 20]);
    tail.extend(mcap::MAGIC);
    file.seek(SeekFrom::Start(pos))?;
    let closed = match file.write_all(&tail).and_then(|()| file.flush()) {
        Ok(()) => true,
        Err(_) => {
            // A part of the close would be a record cut short: ends at a whole one instead.
            file.set_len(pos)?;
            false
        }
    };
    Ok(Cut {
        magic: true,
        last_chunk_end,
        data_end,
        closed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Reference};

    /// The tick of every message `bytes` holds, read as a stream from the start; the error,
    /// if the stream does not end cleanly.
    fn ticks_in(bytes: &[u8]) -> (Vec<u64>, Option<String>) {
        let mut ticks = Vec::new();
        let stream = match mcap::MessageStream::new(bytes) {
            Ok(s) => s,
            Err(e) => return (ticks, Some(e.to_string())),
        };
        for m in stream {
            match m {
                Ok(m) => {
                    let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
                    if let Some(k) = v["tick"].as_u64() {
                        ticks.push(k);
                    }
                }
                Err(e) => return (ticks, Some(e.to_string())),
            }
        }
        (ticks, None)
    }

    /// A file cut anywhere in its data section (as by a full disk) is cut back after its last
    /// whole chunk and closed: a stream reader then reads it to its end without an error, and
    /// it holds every message up to the tick `close` would report.
    #[test]
    fn a_file_cut_short_is_closed_after_its_last_whole_chunk() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5.toml");
        let text = std::fs::read_to_string(&file).expect("paper5");
        let sets = ["duration=3".to_owned(), "check.settle_time=2".to_owned()];
        let text = quadswarm::config::overrides::apply(&text, &file, &sets).expect("--set");
        let scenario = Scenario::from_toml(&text, &file).expect("a scenario");
        let dir = std::env::temp_dir().join(format!("qs-mcap-cut-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut mcap = McapRecorder::create(&dir, &scenario).expect("run.mcap");
        let (start_ns, every) = (mcap.start_ns, scenario.spec.output.every);
        // Frames whose values change every tick, as a flight's do (what a chunk holds depends
        // on their length, not on the physics).
        let n = scenario.uavs();
        let mut states = vec![PlantState::default(); n];
        let mut commands = vec![Command::default(); n];
        let mut telemetry = vec![ControllerTelemetry::default(); n];
        let reference = Reference::default();
        // Full-length numbers that differ everywhere: a multiplicative congruential stream.
        let mut x = 0x9E37_79B9_7F4A_7C15_u64;
        let mut next = || {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for tick in 0..scenario.ticks {
            for i in 0..n {
                let s = &mut states[i];
                s.tick = tick;
                s.uav = i as u32 + 1;
                s.position = std::array::from_fn(|_| next());
                s.velocity = std::array::from_fn(|_| next());
                s.attitude = std::array::from_fn(|_| next());
                s.rotor_speeds = std::array::from_fn(|_| next());
                commands[i].thrust = next();
                commands[i].torque = std::array::from_fn(|_| next());
                telemetry[i].chi = std::array::from_fn(|_| next());
                telemetry[i].theta_hat = std::array::from_fn(|_| next());
            }
            let frame = SwarmFrame {
                tick,
                t: scenario.time(tick),
                states: &states,
                reference: &reference,
                shared: &[],
                commands: &commands,
                telemetry: &telemetry,
                closest: quadswarm::safety::Closest::NONE,
                overlapping: &[],
                links: None,
            };
            mcap.record(&frame).expect("recorded");
        }
        mcap.finish().expect("finished");
        let whole = std::fs::read(dir.join(FILE_NAME)).expect("run.mcap");
        let (all, end) = ticks_in(&whole);
        assert_eq!(end, None);
        assert_eq!(all.last(), Some(&2990));
        let cut_path = dir.join("cut.mcap");
        let mut chunks_seen = 0;
        for fraction in [0.001, 0.2, 0.45, 0.7, 0.9] {
            let at = (whole.len() as f64 * fraction) as usize;
            std::fs::write(&cut_path, &whole[..at]).expect("a cut copy");
            let cut = cut_and_close(&cut_path).expect("cut and closed");
            assert!(cut.magic && cut.closed && !cut.data_end, "cut at {at}");
            let closed = std::fs::read(&cut_path).expect("the closed copy");
            assert!(
                closed.len() <= at + 64,
                "cut at {at}: grew to {}",
                closed.len()
            );
            assert!(closed.ends_with(mcap::MAGIC));
            let (ticks, end) = ticks_in(&closed);
            assert_eq!(
                end, None,
                "cut at {at}: the closed file does not end cleanly"
            );
            assert!(all.starts_with(&ticks), "cut at {at}: not a prefix");
            let Some(chunk_end) = cut.last_chunk_end else {
                assert!(ticks.is_empty(), "cut at {at}");
                continue;
            };
            chunks_seen += 1;
            // What close() reports: the chunk's last tick less one recorded tick.
            let last = ((chunk_end - start_ns) as f64 / 1e6).round() as u64;
            let whole_up_to = last - every;
            let count = |k: u64, v: &[u64]| v.iter().filter(|&&x| x == k).count();
            assert_eq!(ticks.iter().max(), Some(&last), "cut at {at}");
            for k in (0..=whole_up_to).step_by(every as usize) {
                assert_eq!(count(k, &ticks), count(k, &all), "cut at {at}: tick {k}");
            }
        }
        assert!(
            chunks_seen >= 3,
            "only {chunks_seen} cuts after a whole chunk"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
