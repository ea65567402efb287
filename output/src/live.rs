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

//! Built without the `live` feature (the WebSocket server and its tokio), `--live` says how to
//! build it; the pacing (`--realtime`) is always here.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

#[cfg(feature = "live")]
mod server;
#[cfg(feature = "live")]
pub use server::LiveView;
#[cfg(not(feature = "live"))]
mod unavailable;
#[cfg(not(feature = "live"))]
pub use unavailable::LiveView;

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

/// What the viewers asked for, read by the run's [`Pacer`].
#[derive(Default)]
struct Controls {
    paused: AtomicBool,
    /// The speed (f32 bits), 0 while none was asked for.
    speed: AtomicU32,
    /// The simulated time of the newest frame, as a log time (Unix ns), for the viewers.
    #[cfg_attr(not(feature = "live"), expect(dead_code))]
    now_ns: AtomicU64,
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
