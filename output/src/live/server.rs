//! The live view's server (feature `live`): Foxglove's SDK WebSocket server with the
//! recording's channels.

use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use foxglove::websocket::{
    Capability, ChannelView, Client, PlaybackCommand, PlaybackControlRequest, PlaybackState,
    PlaybackStatus, ServerListener,
};
use foxglove::{ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};
use quadswarm::Scenario;

use super::{BACKLOG, Controls, PacerControls};
use crate::frame::SwarmFrame;
use crate::recording::encoder::{FrameEncoder, Topic, declarations};
use crate::recording::{MESSAGE_ENCODING, SCHEMA_ENCODING};

/// A channel's newest message: the channel, the JSON and its log time.
type Newest = (Arc<RawChannel>, Vec<u8>, u64);

/// The newest message of each channel, for viewers that subscribe later.
#[derive(Default)]
struct Latest {
    by_channel: Mutex<HashMap<ChannelId, Newest>>,
}

/// The server's listener: the viewers' playback requests, and the newest message of a channel
/// for a viewer that subscribes to it.
struct Listener {
    controls: Arc<Controls>,
    latest: Arc<Latest>,
}

/// The playback state the viewers are told.
fn state(controls: &Controls, request_id: Option<String>) -> PlaybackState {
    let speed = f32::from_bits(controls.speed.load(Ordering::Relaxed));
    PlaybackState {
        status: if controls.paused.load(Ordering::Relaxed) {
            PlaybackStatus::Paused
        } else {
            PlaybackStatus::Playing
        },
        current_time: controls.now_ns.load(Ordering::Relaxed),
        playback_speed: if speed > 0.0 { speed } else { 1.0 },
        did_seek: false,
        request_id,
    }
}

impl ServerListener for Listener {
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
        self.controls.paused.store(paused, Ordering::Relaxed);
        if request.playback_speed.is_finite() && request.playback_speed > 0.0 {
            self.controls
                .speed
                .store(request.playback_speed.to_bits(), Ordering::Relaxed);
        }
        tracing::info!(
            paused,
            speed = request.playback_speed,
            "a viewer changed the playback"
        );
        Some(state(&self.controls, Some(request.request_id)))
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
    latest: Arc<Latest>,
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
            now_ns: AtomicU64::new(start_ns),
            ..Controls::default()
        });
        let end_ns = start_ns + (scenario.ticks as f64 * scenario.dt() * 1e9).round() as u64;
        let server = foxglove::WebSocketServer::new()
            .name(format!("quadswarm {}", scenario.spec.name))
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .capabilities([Capability::Time, Capability::PlaybackControl])
            .playback_time_range(start_ns, end_ns)
            .message_backlog_size(BACKLOG)
            .listener(Arc::new(Listener {
                controls: controls.clone(),
                latest: latest.clone(),
            }))
            .start_blocking()
            .with_context(|| format!("cannot start the live view on {addr}"))?;
        tracing::info!(%addr, "live view listening");
        Ok(Self {
            server: Some(server),
            _context: ctx,
            channels,
            encoder: FrameEncoder::new(scenario, start_ns),
            controls,
            latest,
            last_time: None,
        })
    }

    /// The port it listens on (the one asked for, or the one chosen for port 0).
    pub fn port(&self) -> u16 {
        self.server.as_ref().map_or(0, WebSocketServerHandle::port)
    }

    /// Publishes `frame`'s messages (every frame must come, in order).
    pub fn publish(&mut self, frame: &SwarmFrame) -> Result<()> {
        let (channels, latest) = (&self.channels, &self.latest);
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
            let mut end = state(&self.controls, None);
            end.status = PlaybackStatus::Ended;
            server.broadcast_playback_state(end);
            drop(server.stop());
        }
    }
}
