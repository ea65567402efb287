//! Reads `replay.mcap`: its metadata, its index (to start at a keyframe) and its messages in
//! the order they were written, checking every chunk's CRC, every message's encoding and tick,
//! so that a damaged file is named where it is damaged rather than replayed wrongly.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader};
use quadswarm::Scenario;
use quadswarm::fault::Fault;
use quadswarm::wiring::{ProcessId, Topic};

use super::format::{self, FILE_NAME, Sent};

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "{path}: not a quadswarm recording for replay ({why}); `quadswarm run --replayable` \
         writes one"
    )]
    NotARecording { path: PathBuf, why: String },
    #[error("{path}: the recorded scenario: {source}")]
    Scenario {
        path: PathBuf,
        source: quadswarm::ConfigError,
    },
    #[error("{path}: {what}, {after} ({error}{})", error_cause(error))]
    Damaged {
        path: PathBuf,
        what: String,
        after: String,
        error: mcap::McapError,
    },
    #[error("{path}: channel `{channel}`, tick {tick}: {why}")]
    BadMessage {
        path: PathBuf,
        channel: String,
        tick: u64,
        why: String,
    },
}

/// `: <cause>` of an MCAP error that has one (an I/O error's own words), or nothing.
fn error_cause(e: &mcap::McapError) -> String {
    std::error::Error::source(e).map_or_else(String::new, |c| format!(": {c}"))
}

/// What a channel of the file carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    Topic(Topic),
    Keyframe(ProcessId),
}

/// One message read: a topic's message or a role's keyframe, at its tick.
#[allow(clippy::large_enum_variant)] // handed over once per message, never stored
pub enum Item<'a> {
    Message(Sent),
    Keyframe(ProcessId, u64, &'a [u8]),
}

/// The last whole message read so far, for saying where a damaged file stops making sense.
#[derive(Debug, Clone, Default)]
struct Position {
    last: Option<(String, u64)>,
}

impl Position {
    fn after(&self) -> String {
        match &self.last {
            Some((channel, tick)) => {
                format!("after the message of `{channel}` at tick {tick}")
            }
            None => "before its first message".to_string(),
        }
    }
}

/// What the closing metadata says.
#[derive(Debug, Clone)]
pub struct End {
    pub last_tick: Option<u64>,
    /// What the recorder's own replay of every role found: `identical`, or who differed.
    pub replayed: String,
    /// Why the run stopped early (its divergence), or empty.
    pub stopped: String,
}

/// An opened `replay.mcap`.
pub struct Recording {
    pub path: PathBuf,
    pub scenario_text: String,
    pub scenario: Scenario,
    pub faults: Vec<(ProcessId, Fault)>,
    pub interval: u64,
    /// The closing metadata (`None` in a file cut short).
    pub end: Option<End>,
    /// The index, if the file has its summary section (one cut short by a full disk has not).
    summary: Option<mcap::Summary>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> RecordingError + '_ {
    move |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl Recording {
    /// Opens the recording at `path`: a run's folder or its `replay.mcap`.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let path = if path.is_dir() {
            path.join(FILE_NAME)
        } else {
            path.to_path_buf()
        };
        let not = |why: &str| RecordingError::NotARecording {
            path: path.clone(),
            why: why.to_string(),
        };
        if !path.exists() {
            return Err(not("no such file"));
        }
        let mut magic = [0u8; 8];
        let opened = File::open(&path).and_then(|mut f| f.read_exact(&mut magic));
        if opened.is_err() || magic != mcap::MAGIC {
            return Err(not("not an MCAP file"));
        }
        let summary = read_summary(&path);
        // The opening metadata is the file's first record.
        let mut start = None;
        stream::<RecordingError>(&path, None, |_, record| {
            if let Record::Metadata(m) = record {
                if m.name == format::START {
                    start = Some(m.metadata);
                }
                return Ok(false);
            }
            Ok(start.is_none())
        })?;
        let start = start.ok_or_else(|| not("no `quadswarm.replay` metadata at its start"))?;
        let get = |key: &str| {
            start
                .get(key)
                .cloned()
                .ok_or_else(|| not(&format!("its metadata has no `{key}`")))
        };
        if get("version")? != format::VERSION {
            return Err(not(&format!(
                "layout version {}, this build reads {}",
                get("version")?,
                format::VERSION
            )));
        }
        let scenario_text = get("scenario")?;
        let scenario = Scenario::from_toml(&scenario_text, &path).map_err(|source| {
            RecordingError::Scenario {
                path: path.clone(),
                source,
            }
        })?;
        let faults = format::parse_faults(&get("faults")?)
            .map_err(|f| not(&format!("a fault it cannot read: {f}")))?;
        let interval = get("keyframe_interval")?
            .parse()
            .ok()
            .filter(|&i| i > 0)
            .ok_or_else(|| not("a keyframe interval that is not a positive number"))?;
        let end = summary.as_ref().and_then(|s| read_end(&path, s));
        Ok(Self {
            path,
            scenario_text,
            scenario,
            faults,
            interval,
            end,
            summary,
        })
    }

    /// Whether the file has its index (then a replay can start at a keyframe without reading
    /// what comes before it).
    pub fn indexed(&self) -> bool {
        self.summary.is_some()
    }

    /// Calls `each` with every message and keyframe on `channels` (topic names and keyframe
    /// channel names) in file order, from the first chunk that holds tick `from` on (from the
    /// start without an index), until `each` returns false. Every message is decoded and its
    /// tick checked against its log time.
    pub fn read<E: From<RecordingError>>(
        &self,
        channels: &[String],
        from: u64,
        mut each: impl FnMut(Item) -> Result<bool, E>,
    ) -> Result<(), E> {
        let offset = self.summary.as_ref().and_then(|s| {
            let mut chunks: Vec<_> = s.chunk_indexes.iter().collect();
            chunks.sort_by_key(|c| c.chunk_start_offset);
            chunks
                .into_iter()
                .find(|c| c.message_end_time >= from)
                .map(|c| c.chunk_start_offset)
        });
        if self.summary.is_some() && offset.is_none() {
            return Ok(());
        }
        // Every channel by name; the wanted ones with what they carry.
        let mut known: HashMap<u16, (String, Option<Channel>)> = HashMap::new();
        if let Some(s) = &self.summary {
            for (&id, c) in &s.channels {
                known.insert(id, classify(&c.topic, channels));
            }
        }
        let path = self.path.clone();
        stream(&self.path, offset, |position, record| match record {
            Record::Channel(c) => {
                known.insert(c.id, classify(&c.topic, channels));
                Ok(true)
            }
            Record::Message { header, data } => {
                let Some(entry) = known.get(&header.channel_id) else {
                    return Err(E::from(RecordingError::BadMessage {
                        path: path.clone(),
                        channel: format!("#{}", header.channel_id),
                        tick: header.log_time,
                        why: "a message on a channel the file never declared".into(),
                    }));
                };
                let tick = header.log_time;
                position.last = Some((entry.0.clone(), tick));
                let (name, Some(channel)) = entry else {
                    return Ok(true);
                };
                if tick < from {
                    return Ok(true);
                }
                let bad = |why: String| RecordingError::BadMessage {
                    path: path.clone(),
                    channel: name.clone(),
                    tick,
                    why,
                };
                match *channel {
                    Channel::Keyframe(id) => each(Item::Keyframe(id, tick, &data)),
                    Channel::Topic(topic) => {
                        let m = Sent::decode(topic, &data).map_err(|e| {
                            E::from(bad(format!(
                                "does not decode as {}: {e}",
                                Sent::type_name(topic)
                            )))
                        })?;
                        if m.tick() != tick {
                            return Err(E::from(bad(format!(
                                "the message says tick {}, its log time {tick}",
                                m.tick()
                            ))));
                        }
                        each(Item::Message(m))
                    }
                }
            }
            _ => Ok(true),
        })
    }
}

/// A channel's name, and what it carries if it is one of `wanted`.
fn classify(topic: &str, wanted: &[String]) -> (String, Option<Channel>) {
    let channel = wanted
        .iter()
        .any(|w| w == topic)
        .then(|| match format::parse_topic(topic) {
            Some(t) => Some(Channel::Topic(t)),
            None => format::parse_keyframe_topic(topic).map(Channel::Keyframe),
        })
        .flatten();
    (topic.to_string(), channel)
}

/// The file's summary section, if it has one that reads.
fn read_summary(path: &Path) -> Option<mcap::Summary> {
    let mut file = File::open(path).ok()?;
    let mut reader = SummaryReader::new();
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).ok()?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                reader.notify_seeked(file.seek(to).ok()?);
            }
        }
    }
    reader.finish()
}

/// The closing metadata: the last tick, and the recorder's replay of every role.
fn read_end(path: &Path, summary: &mcap::Summary) -> Option<End> {
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == format::END)?;
    let mut file = File::open(path).ok()?;
    file.seek(SeekFrom::Start(index.offset)).ok()?;
    let mut bytes = vec![0u8; usize::try_from(index.length).ok()?];
    file.read_exact(&mut bytes).ok()?;
    let body = bytes.get(9..)?;
    let Record::Metadata(m) = mcap::parse_record(bytes[0], body).ok()? else {
        return None;
    };
    let map: BTreeMap<String, String> = m.metadata;
    Some(End {
        last_tick: map.get("last_tick")?.parse().ok(),
        replayed: map.get("replayed")?.clone(),
        stopped: map.get("stopped").cloned().unwrap_or_default(),
    })
}

/// Streams the records of the file at `path` from `offset` (a record's start; `None`: the
/// file's start, after its magic), CRC-checking each chunk before any of its records, until
/// `each` returns false or the file ends. A record that does not read (a cut file, a bad CRC)
/// is an error that says after which message it came.
fn stream<E: From<RecordingError>>(
    path: &Path,
    offset: Option<u64>,
    mut each: impl FnMut(&mut Position, Record) -> Result<bool, E>,
) -> Result<(), E> {
    let mut file = File::open(path).map_err(io(path))?;
    if let Some(at) = offset {
        file.seek(SeekFrom::Start(at)).map_err(io(path))?;
    }
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(offset.is_some())
        .with_prevalidate_chunk_crcs(true);
    let mut reader = LinearReader::new_with_options(options);
    let mut position = Position::default();
    let damaged = |position: &Position, what: &str, error| RecordingError::Damaged {
        path: path.to_path_buf(),
        what: what.to_string(),
        after: position.after(),
        error,
    };
    while let Some(event) = reader.next_event() {
        let event = event.map_err(|e| {
            // Inside the reader an I/O error is its decompressor's: the bytes are ours to read.
            let what = match e {
                mcap::McapError::UnexpectedEof => "the file is cut short",
                mcap::McapError::BadChunkCrc { .. } => {
                    "a chunk is corrupt (its CRC does not match)"
                }
                mcap::McapError::Io(_)
                | mcap::McapError::DecompressionError(_)
                | mcap::McapError::UnexpectedEoc => "a chunk is corrupt (it does not decompress)",
                _ => "the file does not read",
            };
            E::from(damaged(&position, what, e))
        })?;
        match event {
            LinearReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).map_err(io(path))?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { data, opcode } => {
                let record = mcap::parse_record(opcode, data)
                    .map_err(|e| E::from(damaged(&position, "a record does not read", e)))?;
                if !each(&mut position, record)? {
                    return Ok(());
                }
            }
        }
    }
    Ok(())
}
