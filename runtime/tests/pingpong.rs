//! The transport floor (`quadswarm_runtime::iceoryx::pingpong`) between two real processes:
//! this test binary runs `ping` and re-executes itself as the `pong` child (the ignored test
//! [`pong_child`]).
//!
//! It checks that every round trip completed and that each time is a positive, finite
//! duration; it never asserts a speed. It prints p50 / p99 / max (`--nocapture`);
//! `QUADSWARM_PINGPONG_ROUNDS=<n>` changes the number of measured rounds, e.g. to measure
//! pinned and unpinned (the child inherits the CPU affinity of `taskset -c 0 cargo test …`).

mod common;

use common::NsGuard;

use std::process::{Command as Process, Stdio};
use std::time::Duration;

use quadswarm_runtime::iceoryx::RunNamespace;
use quadswarm_runtime::iceoryx::pingpong::{STALL_TIMEOUT, ping, pong};
use quadswarm_runtime::transport::WaitStrategy;

/// Run id, strategy and number of pings of the child.
const RUN_ENV: &str = "QUADSWARM_PINGPONG_CHILD_RUN";
const STRATEGY_ENV: &str = "QUADSWARM_PINGPONG_CHILD_STRATEGY";
const PINGS_ENV: &str = "QUADSWARM_PINGPONG_CHILD_PINGS";
/// Measured rounds per test (default [`ROUNDS`]).
const ROUNDS_ENV: &str = "QUADSWARM_PINGPONG_ROUNDS";
const ROUNDS: u64 = 2_000;
const WARMUP: u64 = 200;

/// Not a test: the `pong` process that [`round_trips`] starts.
#[test]
#[ignore = "helper process of the ping-pong tests"]
fn pong_child() {
    let Ok(run_id) = std::env::var(RUN_ENV) else {
        return;
    };
    let ns = RunNamespace::new(run_id).unwrap();
    let strategy: WaitStrategy = std::env::var(STRATEGY_ENV).unwrap().parse().unwrap();
    let pings: u64 = std::env::var(PINGS_ENV).unwrap().parse().unwrap();
    pong(&ns, pings, strategy).unwrap();
}

/// Kills the child if the test fails before it has been waited for.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn percentile(sorted: &[Duration], q: f64) -> Duration {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

/// `ping` here, `pong` in a child process, both with `strategy`.
fn round_trips(tag: &str, strategy: &str) {
    let ns = NsGuard::new(tag);
    let rounds: u64 = std::env::var(ROUNDS_ENV).map_or(ROUNDS, |r| r.parse().unwrap());
    let strategy: WaitStrategy = strategy.parse().unwrap();
    let mut child = Child(
        Process::new(std::env::current_exe().unwrap())
            .args(["pong_child", "--exact", "--ignored", "--nocapture"])
            .env(RUN_ENV, ns.0.run_id())
            .env(STRATEGY_ENV, strategy.to_string())
            .env(PINGS_ENV, (WARMUP + rounds).to_string())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    );
    let rtts = ping(&ns.0, rounds, WARMUP, strategy).unwrap();
    let status = child.0.wait().unwrap();
    assert!(status.success(), "pong child: {status:?}");

    assert_eq!(rtts.len() as u64, rounds, "every round trip completed");
    for (k, rtt) in rtts.iter().enumerate() {
        let s = rtt.as_secs_f64();
        assert!(s > 0.0 && s.is_finite(), "round {k}: {rtt:?}");
        assert!(*rtt < STALL_TIMEOUT, "round {k}: {rtt:?}");
    }
    let mut sorted = rtts;
    sorted.sort_unstable();
    eprintln!(
        "ping-pong {strategy}, {rounds} round trips after {WARMUP}: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        percentile(&sorted, 0.5).as_secs_f64() * 1e6,
        percentile(&sorted, 0.99).as_secs_f64() * 1e6,
        percentile(&sorted, 1.0).as_secs_f64() * 1e6,
    );
    drop(child);
    ns.0.cleanup().unwrap();
    assert!(ns.0.leftovers().is_empty(), "{:?}", ns.0.leftovers());
}

#[test]
fn round_trips_block() {
    round_trips("ppx-block", "block");
}

#[test]
fn round_trips_spin_then_block() {
    round_trips("ppx-stb", "spin:20us");
}
