//! What the 3-D topics of `run.mcap` would cost in the Foxglove SDK's typed schemas
//! (protobuf, the `foxglove` crate's `messages`) against the JSON written now: flies a scenario in
//! process, builds every transform and scene update `run.mcap` gets, encodes each both ways, and
//! prints the bytes (raw, and as one zstd level-1 stream, as run.mcap's chunks are) and the
//! encoding time.
//!
//! ```text
//! cargo run --release -p quadswarm-orchestrator --example foxglove_encodings [SCENARIO]
//! ```
//!
//! The default scenario is `configs/paper5.toml` (120 s, 5 UAVs).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use foxglove::Encode;
use foxglove::messages as sdk;
use quadswarm::Scenario;
use quadswarm_orchestrator::inproc::InProcessSwarm;
use quadswarm_orchestrator::recording::foxglove as ours;
use quadswarm_orchestrator::recording::scene::Scene;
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

fn main() -> Result<()> {
    let path = std::env::args().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5.toml"),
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
    for tick in 0..scenario.ticks {
        swarm.tick(tick, &mut buf)?;
        if !tick.is_multiple_of(every) {
            continue;
        }
        let frame = buf.frame(tick, scenario.time(tick));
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
    Ok(())
}
