//! `run --live [ADDR]`: the run on Foxglove's WebSocket server while the swarm flies, the
//! server of Foxglove's own SDK (`foxglove` crate), speaking its published protocol.
//!
//! **What a viewer gets**: the channels of `run.mcap` with the same bytes (the same
//! [`FrameEncoder`]), so a layout made for a recording works live. Any number of viewers may
//! connect, at any time: each channel's newest message is kept and sent to a viewer the moment
//! it subscribes, so a late viewer sees the whole scene at once (every scene update carries the
//! whole scene), even while the run is paused.
//!
//! **A viewer never holds the swarm back**: the SDK queues each viewer's messages (a backlog of
//! [`BACKLOG`]; the oldest are dropped when a viewer does not read), and publishing only copies
//! bytes into those queues. The run's results do not depend on viewers: they only read frames.
//!
//! **Paced for people** ([`Pacer`]): `--realtime [FACTOR]` (1 with `--live` unless given)
//! keeps the simulated time at FACTOR x the wall-clock time. The viewer's playback controls
//! reach the run (the protocol's playback control): pause, play, and the speed, which replaces
//! FACTOR; a seek is answered with where the run is (a live run cannot go back).
//!
//! **Loopback only**: the protocol has no authentication, so the server is refused on any
//! address but the machine's own. To watch from another machine, forward the port over SSH
//! (`ssh -L 8765:127.0.0.1:8765 host`), whose login is the credential.

use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use foxglove::websocket::{
    Capability, ChannelView, Client, PlaybackCommand, PlaybackControlRequest, PlaybackState,
    PlaybackStatus, ServerListener,
};
use foxglove::{ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};
use quadswarm::Scenario;

use crate::frame::SwarmFrame;
use crate::recording::encoder::{FrameEncoder, Topic, declarations};
use crate::recording::{MESSAGE_ENCODING, SCHEMA_ENCODING};

/// Where `--live` listens unless told: Foxglove's default connection.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Messages queued per viewer before its oldest are dropped: a few seconds of paper5's
/// channels at 1x.
pub const BACKLOG: usize = 4096;

/// `--live ADDR`, checked: a loopback address (see the module's documentation).
pub fn parse_addr(text: &str) -> Result<SocketAddr, String> {
    let addr: SocketAddr = text
        .parse()
        .map_err(|e| format!("{text:?} is not an address HOST:PORT ({e})"))?;
    if !addr.ip().is_loopback() {
        return Err(format!(
            "{addr}: the live view only listens on this machine (127.0.0.1 or ::1), since the \
             Foxglove WebSocket protocol has no authentication; to watch from another machine, \
             forward the port over SSH: ssh -L 8765:127.0.0.1:8765 <this host>"
        ));
    }
    Ok(addr)
}

/// A channel's newest message: the channel, the JSON and its log time.
type Newest = (Arc<RawChannel>, Vec<u8>, u64);

/// The newest message of each channel, for viewers that subscribe later.
#[derive(Default)]
struct Latest {
    by_channel: Mutex<HashMap<ChannelId, Newest>>,
}

/// What the viewers asked for, read by the run's [`Pacer`].
struct Controls {
    paused: AtomicBool,
    /// The speed (f32 bits), 0 while none was asked for.
    speed: AtomicU32,
    /// The simulated time of the newest frame, as a log time (Unix ns).
    now_ns: AtomicU64,
    latest: Arc<Latest>,
}

impl Controls {
    fn state(&self, request_id: Option<String>) -> PlaybackState {
        let speed = f32::from_bits(self.speed.load(Ordering::Relaxed));
        PlaybackState {
            status: if self.paused.load(Ordering::Relaxed) {
                PlaybackStatus::Paused
            } else {
                PlaybackStatus::Playing
            },
            current_time: self.now_ns.load(Ordering::Relaxed),
            playback_speed: if speed > 0.0 { speed } else { 1.0 },
            did_seek: false,
            request_id,
        }
    }
}

impl ServerListener for Controls {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let latest = self
            .latest
            .by_channel
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        if let Some((raw, data, time)) = latest.get(&channel.id()) {
            let meta = PartialMetadata {
                log_time: Some(*time),
            };
            raw.log_with_meta_to_sink(data, meta, client.sink_id());
        }
    }

    fn on_playback_control_request(
        &self,
        request: PlaybackControlRequest,
    ) -> Option<PlaybackState> {
        let paused = matches!(request.playback_command, PlaybackCommand::Pause);
        self.paused.store(paused, Ordering::Relaxed);
        if request.playback_speed.is_finite() && request.playback_speed > 0.0 {
            self.speed
                .store(request.playback_speed.to_bits(), Ordering::Relaxed);
        }
        tracing::info!(
            paused,
            speed = request.playback_speed,
            "a viewer changed the playback"
        );
        Some(self.state(Some(request.request_id)))
    }
}

/// The live server of one run.
pub struct LiveView {
    server: Option<WebSocketServerHandle>,
    /// The channels' context: dropped, it would close them.
    _context: Arc<Context>,
    channels: BTreeMap<Topic, Arc<RawChannel>>,
    encoder: FrameEncoder,
    controls: Arc<Controls>,
    /// Wall-clock time of the last time broadcast.
    last_time: Option<Instant>,
}

impl LiveView {
    /// Starts the server on `addr` with the channels of `scenario`'s recording, tick 0 at the
    /// Unix time `start_ns`.
    pub fn start(scenario: &Scenario, addr: SocketAddr, start_ns: u64) -> Result<Self> {
        let ctx = Context::new();
        let mut channels = BTreeMap::new();
        for group in declarations(scenario)? {
            for c in &group.channels {
                let s = &group.schemas[c.schema];
                let raw = ctx
                    .channel_builder(c.name.clone())
                    .message_encoding(MESSAGE_ENCODING)
                    .schema(Schema::new(s.name, SCHEMA_ENCODING, s.data.clone()))
                    .build_raw()
                    .with_context(|| format!("cannot open the live channel {}", c.name))?;
                channels.insert(c.topic, raw);
            }
        }
        let latest = Arc::new(Latest::default());
        let controls = Arc::new(Controls {
            paused: AtomicBool::new(false),
            speed: AtomicU32::new(0),
            now_ns: AtomicU64::new(start_ns),
            latest,
        });
        let end_ns = start_ns + (scenario.ticks as f64 * scenario.dt() * 1e9).round() as u64;
        let server = foxglove::WebSocketServer::new()
            .name(format!("quadswarm {}", scenario.spec.name))
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .capabilities([Capability::Time, Capability::PlaybackControl])
            .playback_time_range(start_ns, end_ns)
            .message_backlog_size(BACKLOG)
            .listener(controls.clone())
            .start_blocking()
            .with_context(|| format!("cannot start the live view on {addr}"))?;
        tracing::info!(%addr, "live view listening");
        Ok(Self {
            server: Some(server),
            _context: ctx,
            channels,
            encoder: FrameEncoder::new(scenario, start_ns),
            controls,
            last_time: None,
        })
    }

    /// The port it listens on (the one asked for, or the one chosen for port 0).
    pub fn port(&self) -> u16 {
        self.server.as_ref().map_or(0, WebSocketServerHandle::port)
    }

    /// Publishes `frame`'s messages (every frame must come, in order).
    pub fn publish(&mut self, frame: &SwarmFrame) -> Result<()> {
        let (channels, latest) = (&self.channels, &self.controls.latest);
        self.encoder
            .encode(frame, &mut |topic, _sequence, time, data| {
                let Some(raw) = channels.get(&topic) else {
                    bail!("the live view has no channel for {topic:?}");
                };
                let meta = PartialMetadata {
                    log_time: Some(time),
                };
                raw.log_with_meta(data, meta);
                let mut kept = latest
                    .by_channel
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner);
                let slot = kept
                    .entry(raw.id())
                    .or_insert_with(|| (raw.clone(), Vec::new(), 0));
                slot.1.clear();
                slot.1.extend_from_slice(data);
                slot.2 = time;
                Ok(())
            })?;
        if self.encoder.records(frame.tick) {
            let now = self.encoder.log_time(frame.tick);
            self.controls.now_ns.store(now, Ordering::Relaxed);
            // The viewers' clock, ten times a second of wall-clock time.
            if self
                .last_time
                .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
                && let Some(server) = &self.server
            {
                server.broadcast_time(now);
                self.last_time = Some(Instant::now());
            }
        }
        Ok(())
    }

    /// The controls the viewers set, for the run's pacer.
    pub fn pacer_controls(&self) -> PacerControls {
        PacerControls(self.controls.clone())
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        // Stopped, not waited for: a viewer that does not read would hold the shutdown for
        // its close handshake's timeout (45 s measured), and the run is over.
        if let Some(server) = self.server.take() {
            let mut end = self.controls.state(None);
            end.status = PlaybackStatus::Ended;
            server.broadcast_playback_state(end);
            drop(server.stop());
        }
    }
}

/// What the viewers of a live run set: pause and speed.
#[derive(Clone)]
pub struct PacerControls(Arc<Controls>);

impl PacerControls {
    fn paused(&self) -> bool {
        self.0.paused.load(Ordering::Relaxed)
    }

    fn speed(&self) -> Option<f64> {
        let s = f32::from_bits(self.0.speed.load(Ordering::Relaxed));
        (s > 0.0).then_some(f64::from(s))
    }
}

/// Keeps the simulated time at `factor` x the wall-clock time (`--realtime`), and holds the run
/// while a viewer has paused it.
pub struct Pacer {
    factor: f64,
    controls: Option<PacerControls>,
    /// Wall-clock and simulated time at which the current pace began (after a pause or a
    /// change of speed it begins again, so the run does not race to catch up).
    origin: Option<(Instant, f64)>,
    speed: f64,
}

/// How often a paused run looks whether it may go on (and at Ctrl-C).
const PAUSE_POLL: Duration = Duration::from_millis(20);

impl Pacer {
    pub fn new(factor: f64, controls: Option<PacerControls>) -> Self {
        Self {
            factor,
            controls,
            origin: None,
            speed: factor,
        }
    }

    /// Waits until simulated time `t` is due; returns at once if `stop` is set.
    pub fn pace(&mut self, t: f64, stop: &AtomicBool) {
        if let Some(c) = &self.controls {
            if c.paused() {
                while c.paused() && !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(PAUSE_POLL);
                }
                self.origin = None;
            }
            let speed = c.speed().unwrap_or(self.factor);
            if speed != self.speed {
                self.speed = speed;
                self.origin = None;
            }
        }
        let (wall0, t0) = *self.origin.get_or_insert((Instant::now(), t));
        let due = wall0 + Duration::from_secs_f64(((t - t0) / self.speed).max(0.0));
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_loopback_addresses_are_accepted() {
        assert!(parse_addr("127.0.0.1:8765").is_ok());
        assert!(parse_addr("[::1]:9000").is_ok());
        let e = parse_addr("0.0.0.0:8765").expect_err("any address");
        assert!(e.contains("ssh -L"), "{e}");
        assert!(parse_addr("10.0.0.5:8765").is_err());
        assert!(parse_addr("localhost").is_err());
    }

    #[test]
    fn the_pacer_keeps_simulated_time_at_its_factor() {
        let never = AtomicBool::new(false);
        let mut p = Pacer::new(4.0, None);
        let start = Instant::now();
        for k in 0..=20 {
            p.pace(f64::from(k) * 0.02, &never);
        }
        // 0.4 s of simulated time at 4x: 0.1 s of wall-clock time, never less.
        let wall = start.elapsed().as_secs_f64();
        assert!(wall >= 0.1, "{wall} s");
    }
}
