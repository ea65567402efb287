//! How a process waits for its inbox.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

/// How [`Endpoint::wait`](crate::transport::Endpoint::wait) waits. Parsed from and printed as
/// `block`, `spin` or `spin:<duration>` (e.g. `spin:20us`; units `ns`, `us`/`µs`, `ms`, `s`),
/// for a CLI flag like `--wait block|spin|spin:20us`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WaitStrategy {
    /// Sleep in the kernel until a sender notifies the inbox or the timeout expires. The
    /// cheapest in CPU, and on an oversubscribed host the fastest.
    #[default]
    Block,
    /// Do not look at the inbox at all: return at once after a spin-loop hint and a
    /// `yield_now`; the caller polls its inlets. Costs a full core per process.
    Spin,
    /// Poll the inbox for up to `spin`, yielding the CPU between polls (a sender on the same
    /// CPU runs, and its send needs no wake-up), then block for the rest of the timeout.
    SpinThenBlock { spin: Duration },
}

/// What [`Endpoint::wait`](crate::transport::Endpoint::wait) saw. Whatever it is, the caller drains all
/// its inlets afterwards: wake-ups are coalesced, one wake-up may stand for many samples, and
/// a wake-up can be spurious.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// The inbox was notified (`events` notifications were collected; 0 for a spurious or
    /// already-collected wake-up).
    Woken { events: u64 },
    /// The timeout expired without a notification.
    TimedOut,
    /// [`WaitStrategy::Spin`]: the inbox was not looked at.
    Polled,
}

impl WaitOutcome {
    /// `true` if the timeout expired without a notification.
    pub fn is_timeout(&self) -> bool {
        matches!(self, WaitOutcome::TimedOut)
    }
}

/// Error of [`WaitStrategy::from_str`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid wait strategy {input:?}: {reason} (expected block, spin or spin:<n>ns|us|ms|s)")]
pub struct ParseWaitStrategyError {
    input: String,
    reason: &'static str,
}

impl FromStr for WaitStrategy {
    type Err = ParseWaitStrategyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason| ParseWaitStrategyError {
            input: s.to_owned(),
            reason,
        };
        match s.trim() {
            "block" => Ok(WaitStrategy::Block),
            "spin" => Ok(WaitStrategy::Spin),
            other => {
                let Some(d) = other.strip_prefix("spin:") else {
                    return Err(err("unknown strategy"));
                };
                let d = d.trim();
                let split = d
                    .find(|c: char| !c.is_ascii_digit())
                    .ok_or_else(|| err("missing unit"))?;
                let (num, unit) = d.split_at(split);
                let n: u64 = num.parse().map_err(|_| err("missing number"))?;
                let spin = match unit.trim() {
                    "ns" => Duration::from_nanos(n),
                    "us" | "µs" => Duration::from_micros(n),
                    "ms" => Duration::from_millis(n),
                    "s" => Duration::from_secs(n),
                    _ => return Err(err("unknown unit")),
                };
                Ok(WaitStrategy::SpinThenBlock { spin })
            }
        }
    }
}

impl fmt::Display for WaitStrategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WaitStrategy::Block => f.write_str("block"),
            WaitStrategy::Spin => f.write_str("spin"),
            WaitStrategy::SpinThenBlock { spin } => {
                let ns = spin.as_nanos();
                if ns % 1_000_000_000 == 0 && ns > 0 {
                    write!(f, "spin:{}s", ns / 1_000_000_000)
                } else if ns % 1_000_000 == 0 && ns > 0 {
                    write!(f, "spin:{}ms", ns / 1_000_000)
                } else if ns % 1_000 == 0 && ns > 0 {
                    write!(f, "spin:{}us", ns / 1_000)
                } else {
                    write!(f, "spin:{ns}ns")
                }
            }
        }
    }
}
