//! What the 3-D topics of `run.mcap` would cost in the Foxglove SDK's typed schemas
//! (protobuf, the `foxglove` crate's `messages`) against the JSON written now. Flies a scenario
//! in process and, from the same frames:
//!
//! - builds every transform and scene update `run.mcap` gets, encodes each both ways, and prints
//!   the bytes (raw, and as one zstd level-1 stream per topic kind) and the encoding time;
//! - writes two whole files: `run.mcap` as the run writes it (the project's recorder), and the
//!   same file with the 3-D topics in the SDK's protobuf schemas (the same chunking and zstd
//!   level 1, every other channel's bytes unchanged), and prints their sizes and the time spent
//!   recording.
//!
//! ```text
//! cargo run --release -p quadswarm-orchestrator --example foxglove_encodings [SCENARIO [DIR]]
//! ```
//!
//! The default scenario is `configs/paper5.toml` (120 s, 5 UAVs); the two files go to DIR
//! (default: a new folder under the system's temporary folder), which is left in place.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use foxglove::Encode;
use foxglove::messages as sdk;
use quadswarm::Scenario;
use quadswarm_orchestrator::inproc::InProcessSwarm;
use quadswarm_orchestrator::recording::encoder::{FrameEncoder, Topic, declarations};
use quadswarm_orchestrator::recording::foxglove as ours;
use quadswarm_orchestrator::recording::scene::Scene;
use quadswarm_orchestrator::recording::{MESSAGE_ENCODING, McapRecorder, SCHEMA_ENCODING};
use quadswarm_orchestrator::runtime::{FrameBuffers, SwarmRuntime};

fn v3(v: ours::Vector3) -> Option<sdk::Vector3> {
    Some(sdk::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    })
}

fn quaternion(q: ours::Quaternion) -> Option<sdk::Quaternion> {
    Some(sdk::Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    })
}

fn pose(p: ours::Pose) -> Option<sdk::Pose> {
    Some(sdk::Pose {
        position: v3(p.position),
        orientation: quaternion(p.orientation),
    })
}

fn color(c: ours::Color) -> Option<sdk::Color> {
    Some(sdk::Color {
        r: c.r,
        g: c.g,
        b: c.b,
        a: c.a,
    })
}

fn time(t: ours::Time) -> Option<sdk::Timestamp> {
    Some(sdk::Timestamp::new(t.sec as u32, t.nsec))
}

fn transform(t: &ours::FrameTransform) -> sdk::FrameTransform {
    sdk::FrameTransform {
        timestamp: time(t.timestamp),
        parent_frame_id: t.parent_frame_id.to_owned(),
        child_frame_id: t.child_frame_id.to_owned(),
        translation: v3(t.translation),
        rotation: quaternion(t.rotation),
    }
}

fn entity(e: &ours::SceneEntity) -> sdk::SceneEntity {
    sdk::SceneEntity {
        timestamp: time(e.timestamp),
        frame_id: e.frame_id.clone(),
        id: e.id.clone(),
        frame_locked: e.frame_locked,
        cubes: e
            .cubes
            .iter()
            .map(|c| sdk::CubePrimitive {
                pose: pose(c.pose),
                size: v3(c.size),
                color: color(c.color),
            })
            .collect(),
        spheres: e
            .spheres
            .iter()
            .map(|s| sdk::SpherePrimitive {
                pose: pose(s.pose),
                size: v3(s.size),
                color: color(s.color),
            })
            .collect(),
        cylinders: e
            .cylinders
            .iter()
            .map(|c| sdk::CylinderPrimitive {
                pose: pose(c.pose),
                size: v3(c.size),
                bottom_scale: c.bottom_scale,
                top_scale: c.top_scale,
                color: color(c.color),
            })
            .collect(),
        lines: e
            .lines
            .iter()
            .map(|l| sdk::LinePrimitive {
                r#type: l.kind as i32,
                pose: pose(l.pose),
                thickness: l.thickness,
                scale_invariant: l.scale_invariant,
                points: l
                    .points
                    .iter()
                    .map(|p| sdk::Point3 {
                        x: p.x,
                        y: p.y,
                        z: p.z,
                    })
                    .collect(),
                color: color(l.color),
                ..Default::default()
            })
            .collect(),
        texts: e
            .texts
            .iter()
            .map(|t| sdk::TextPrimitive {
                pose: pose(t.pose),
                billboard: t.billboard,
                font_size: t.font_size,
                scale_invariant: t.scale_invariant,
                color: color(t.color),
                text: t.text.clone(),
            })
            .collect(),
        ..Default::default()
    }
}

/// Bytes and encoding time of one encoding of one topic kind.
#[derive(Default)]
struct Tally {
    messages: u64,
    bytes: u64,
    stream: Vec<u8>,
    encoding: Duration,
}

impl Tally {
    fn take(&mut self, started: Instant, bytes: &[u8]) {
        self.encoding += started.elapsed();
        self.messages += 1;
        self.bytes += bytes.len() as u64;
        self.stream.extend_from_slice(bytes);
    }

    fn line(&self, what: &str) -> Result<String> {
        let zstd = zstd::encode_all(self.stream.as_slice(), 1).context("zstd")?;
        Ok(format!(
            "| {what} | {} | {:.2} | {:.2} | {:.1} |",
            self.messages,
            self.bytes as f64 / 1e6,
            zstd.len() as f64 / 1e6,
            self.encoding.as_secs_f64() * 1e3
        ))
    }
}

/// `run.mcap` with its 3-D topics in the SDK's protobuf schemas: every other channel as the
/// recorder writes it (the same schemas, ids in the same order, the same bytes), the same
/// writer options.
struct ProtobufFile {
    writer: mcap::Writer<BufWriter<File>>,
    encoder: FrameEncoder,
    ids: BTreeMap<Topic, u16>,
    bytes: Vec<u8>,
}

impl ProtobufFile {
    fn create(path: &Path, scenario: &Scenario) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("{}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .create(BufWriter::with_capacity(1 << 20, file))?;
        let proto = |schema: Option<foxglove::Schema>| schema.context("an SDK schema");
        let transform = proto(sdk::FrameTransform::get_schema())?;
        let scene = proto(sdk::SceneUpdate::get_schema())?;
        let transform = writer.add_schema(&transform.name, &transform.encoding, &transform.data)?;
        let scene = writer.add_schema(&scene.name, &scene.encoding, &scene.data)?;
        let none = BTreeMap::new();
        let mut ids = BTreeMap::new();
        for group in declarations(scenario)? {
            let mut schemas = Vec::new();
            for s in &group.schemas {
                schemas.push(writer.add_schema(s.name, SCHEMA_ENCODING, &s.data)?);
            }
            for c in &group.channels {
                let id = match c.topic {
                    Topic::Transform(_) | Topic::LeaderTransform => {
                        writer.add_channel(transform, &c.name, "protobuf", &none)?
                    }
                    Topic::Scene => writer.add_channel(scene, &c.name, "protobuf", &none)?,
                    _ => writer.add_channel(schemas[c.schema], &c.name, MESSAGE_ENCODING, &none)?,
                };
                ids.insert(c.topic, id);
            }
        }
        Ok(Self {
            writer,
            encoder: FrameEncoder::new(scenario, 0),
            ids,
            bytes: Vec::with_capacity(1 << 16),
        })
    }

    fn write(&mut self, topic: Topic, sequence: u32, time: u64, data: &[u8]) -> Result<()> {
        let channel_id = *self.ids.get(&topic).context("a channel")?;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: time,
            publish_time: time,
        };
        self.writer.write_to_known_channel(&header, data)?;
        Ok(())
    }

    /// One frame: the quadswarm channels and `/links` as the recorder's encoder gives them,
    /// the 3-D topics from `scene` in protobuf at the same ticks.
    fn record(
        &mut self,
        frame: &quadswarm_orchestrator::frame::SwarmFrame,
        scene: &mut Scene,
    ) -> Result<()> {
        let mut kept: Vec<(Topic, u32, u64, Vec<u8>)> = Vec::new();
        self.encoder.encode(frame, &mut |topic, seq, time, data| {
            if !matches!(
                topic,
                Topic::Transform(_) | Topic::LeaderTransform | Topic::Scene
            ) {
                kept.push((topic, seq, time, data.to_vec()));
            }
            Ok(())
        })?;
        for (topic, seq, time, data) in &kept {
            self.write(*topic, *seq, *time, data)?;
        }
        if !self.encoder.records(frame.tick) {
            return Ok(());
        }
        let time = self.encoder.log_time(frame.tick);
        let stamp = ours::Time::from_ns(time);
        if let Some((uavs, leader)) = scene.transforms(frame, stamp) {
            for (i, t) in uavs.iter().enumerate() {
                if let Some(t) = t {
                    self.bytes.clear();
                    transform(t).encode(&mut self.bytes)?;
                    let bytes = std::mem::take(&mut self.bytes);
                    self.write(Topic::Transform(i), 0, time, &bytes)?;
                    self.bytes = bytes;
                }
            }
            if let Some(t) = &leader {
                self.bytes.clear();
                transform(t).encode(&mut self.bytes)?;
                let bytes = std::mem::take(&mut self.bytes);
                self.write(Topic::LeaderTransform, 0, time, &bytes)?;
                self.bytes = bytes;
            }
        }
        if let Some(update) = scene.update(frame, None, stamp) {
            self.bytes.clear();
            sdk::SceneUpdate {
                deletions: Vec::new(),
                entities: update.entities.iter().map(entity).collect(),
            }
            .encode(&mut self.bytes)?;
            let bytes = std::mem::take(&mut self.bytes);
            self.write(Topic::Scene, 0, time, &bytes)?;
            self.bytes = bytes;
        }
        Ok(())
    }

    fn finish(mut self) -> Result<()> {
        self.writer.finish()?;
        Ok(())
    }
}

fn megabytes(path: &Path) -> Result<f64> {
    Ok(std::fs::metadata(path)?.len() as f64 / 1e6)
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args.next().map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5.toml"),
        PathBuf::from,
    );
    let dir = args.next().map_or_else(
        || std::env::temp_dir().join(format!("foxglove-encodings-{}", std::process::id())),
        PathBuf::from,
    );
    let scenario = Scenario::load(&path).with_context(|| format!("{}", path.display()))?;
    let mut swarm = InProcessSwarm::new(&scenario);
    let mut scene = Scene::new(&scenario);
    let mut buf = FrameBuffers::default();
    let every = scenario.spec.output.every;
    let [mut tf_json, mut tf_proto, mut sc_json, mut sc_proto] =
        std::array::from_fn(|_| Tally::default());
    let mut bytes = Vec::with_capacity(1 << 16);
    let (json_dir, proto_path) = (dir.join("json"), dir.join("protobuf.mcap"));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
    let mut json_file = McapRecorder::create(&json_dir, &scenario)?;
    let mut proto_file = ProtobufFile::create(&proto_path, &scenario)?;
    let mut proto_scene = Scene::new(&scenario);
    let (mut json_time, mut proto_time) = (Duration::ZERO, Duration::ZERO);
    for tick in 0..scenario.ticks {
        swarm.tick(tick, &mut buf)?;
        let frame = buf.frame(tick, scenario.time(tick));
        // The two files take turns going first, so that neither always finds the caches warm.
        for first in [tick % 2 == 0, tick % 2 == 1] {
            let s = Instant::now();
            if first {
                json_file.record(&frame)?;
                json_time += s.elapsed();
            } else {
                proto_file.record(&frame, &mut proto_scene)?;
                proto_time += s.elapsed();
            }
        }
        if !tick.is_multiple_of(every) {
            continue;
        }
        let stamp = ours::Time::from_ns((frame.t * 1e9).round() as u64);
        if let Some((uavs, leader)) = scene.transforms(&frame, stamp) {
            for t in uavs.iter().flatten().chain(leader.as_ref()) {
                let s = Instant::now();
                bytes.clear();
                serde_json::to_writer(&mut bytes, t)?;
                tf_json.take(s, &bytes);
                let s = Instant::now();
                bytes.clear();
                transform(t).encode(&mut bytes)?;
                tf_proto.take(s, &bytes);
            }
        }
        if let Some(update) = scene.update(&frame, None, stamp) {
            let s = Instant::now();
            bytes.clear();
            serde_json::to_writer(&mut bytes, &update)?;
            sc_json.take(s, &bytes);
            let s = Instant::now();
            bytes.clear();
            sdk::SceneUpdate {
                deletions: Vec::new(),
                entities: update.entities.iter().map(entity).collect(),
            }
            .encode(&mut bytes)?;
            sc_proto.take(s, &bytes);
        }
    }
    let s = Instant::now();
    json_file.finish()?;
    json_time += s.elapsed();
    let s = Instant::now();
    proto_file.finish()?;
    proto_time += s.elapsed();
    println!(
        "{}: the 3-D topics of run.mcap, {} s\n",
        scenario.spec.name,
        scenario.time(scenario.ticks)
    );
    println!("| topics, encoding | messages | raw (MB) | zstd 1 (MB) | encoding (ms) |");
    println!("|---|---:|---:|---:|---:|");
    println!("{}", tf_json.line("transforms, JSON (now)")?);
    println!("{}", tf_proto.line("transforms, SDK protobuf")?);
    println!("{}", sc_json.line("scene, JSON (now)")?);
    println!("{}", sc_proto.line("scene, SDK protobuf")?);
    println!("\nthe whole file, in {}:\n", dir.display());
    println!("| file | size (MB) | recording time (s) |");
    println!("|---|---:|---:|");
    let json_path = json_dir.join(quadswarm_orchestrator::recording::FILE_NAME);
    println!(
        "| run.mcap as written (3-D topics in JSON) | {:.2} | {:.2} |",
        megabytes(&json_path)?,
        json_time.as_secs_f64()
    );
    println!(
        "| run.mcap with the 3-D topics in SDK protobuf | {:.2} | {:.2} |",
        megabytes(&proto_path)?,
        proto_time.as_secs_f64()
    );
    Ok(())
}
