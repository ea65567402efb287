//! How a process waits for its inbox.

use std::fmt;
use std::str::FromStr;
use std::time::{Duration, Instant};

/// How [`Endpoint::wait`](crate::transport::Endpoint::wait) waits. Parsed from and printed as
/// `auto`, `block`, `spin` or `spin:<duration>` (e.g. `spin:20us`; units `ns`, `us`/`µs`,
/// `ms`, `s`), for a CLI flag like `--wait auto|block|spin|spin:20us`.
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
    /// Spin (as [`Spin`](Self::Spin)) while a wait has lasted less than what this process's
    /// waits usually last, several times over, then block; and do not spin at all where the
    /// waits usually last long: [`SpinBudget`]. A small swarm that flies spins; a large one,
    /// and one that waits (for a debugger, a stalled process), sleeps. Only the lockstep's wait loops, which know when a wait started, adapt; an
    /// endpoint told `Auto` directly spins for [`SpinBudget::MIN`], then blocks.
    Auto,
}

/// [`SpinBudget::LONG`], in microseconds.
const SPIN_UNTIL_US: u64 = 250;

/// What [`WaitStrategy::Auto`] measures in one process: how long its waits for an input
/// usually last (a running mean), and so how long a wait may spin before it blocks.
///
/// Measured on 2 vCPUs (BENCHMARKS.md, "One wake-up per group of inputs"): spinning (polling
/// and yielding the CPU) beats sleeping where a process's inputs come within a couple of
/// hundred microseconds (paper5: 1.5-2x), and loses where they come after a round of the run
/// queue (ring 64, 129 processes), since a sleeping role is woken once per group of its
/// inputs. So waits that usually last longer than [`SpinBudget::LONG`] sleep at once.
///
/// Spinning only pays while this process's CPU is free for it and for its senders. A spinning
/// process yields the CPU between polls; beside a process that computes (a browser, a
/// parallel job), each yield hands it a whole scheduler slice, and paper5 took 45 s instead of
/// 4 s. So when [`SpinBudget::CONTENDED`] of the last eight turns of spinning each took longer
/// than [`SpinBudget::PREEMPTED`] (another task held this CPU, for slices no role of a flying
/// swarm computes for; one such turn now and then is the swarm's own), the waits block for
/// [`SpinBudget::BACK_OFF`]; then they spin again, and the next long turns send them back.
#[derive(Debug, Clone, Copy, Default)]
pub struct SpinBudget {
    /// Running mean of the waits' lengths (ns), each capped at [`SpinBudget::MAX`].
    typical_ns: f64,
    /// Until when the waits block because another task took this CPU.
    blocked_until: Option<Instant>,
    /// The last eight turns of spinning, newest in the lowest bit: 1 if it was long.
    long_turns: u8,
}

impl SpinBudget {
    /// The shortest spin: a small swarm's inputs come within tens of microseconds.
    pub const MIN: Duration = Duration::from_millis(1);
    /// The longest: a process that waits longer is waiting for something that is not
    /// flying (a debugger), and sleeps.
    pub const MAX: Duration = Duration::from_millis(20);
    /// A wait spins up to this many times the typical wait.
    const MARGIN: f64 = 16.0;
    /// Weight of the newest wait in the running mean.
    const WEIGHT: f64 = 1.0 / 16.0;
    /// A turn of spinning longer than this was another task's scheduler slice.
    pub const PREEMPTED: Duration = Duration::from_millis(1);
    /// This many long turns of the last eight mean another task wants this CPU.
    pub const CONTENDED: u32 = 3;
    /// How long the waits block after such a turn before they try spinning again.
    pub const BACK_OFF: Duration = Duration::from_secs(2);

    /// Waits that usually last longer than this do not spin at all: their inputs come after
    /// a round of the run queue, so a spinning wait yields to one spinner after another that
    /// finds nothing, while a sleeping one costs a single wake-up from the doorbell of its
    /// inputs (measured in BENCHMARKS.md, "One wake-up per group of inputs").
    pub const LONG: Duration = Duration::from_micros(SPIN_UNTIL_US);

    /// How long a wait may spin before it blocks.
    pub fn budget(&self) -> Duration {
        if self.typical_ns > Self::LONG.as_nanos() as f64 {
            return Duration::ZERO;
        }
        let ns = (self.typical_ns * Self::MARGIN).min(Self::MAX.as_nanos() as f64);
        Duration::from_nanos(ns as u64).max(Self::MIN)
    }

    /// The strategy of the next wait of an episode that has lasted `waited` so far, under
    /// the process's strategy `s`: for [`WaitStrategy::Auto`], spin within the budget and
    /// block after it; any other strategy as it is.
    pub fn strategy(&self, s: WaitStrategy, waited: Duration) -> WaitStrategy {
        match s {
            WaitStrategy::Auto if waited < self.budget() && !self.contended() => WaitStrategy::Spin,
            WaitStrategy::Auto => WaitStrategy::Block,
            s => s,
        }
    }

    /// Whether the waits block now because another task took this CPU.
    fn contended(&self) -> bool {
        self.blocked_until.is_some_and(|t| Instant::now() < t)
    }

    /// A turn of a wait loop (poll, then wait with `strategy`) took `took`.
    pub fn turn(&mut self, strategy: WaitStrategy, took: Duration) {
        if strategy != WaitStrategy::Spin {
            return;
        }
        self.long_turns = (self.long_turns << 1) | u8::from(took > Self::PREEMPTED);
        if self.long_turns.count_ones() >= Self::CONTENDED {
            self.blocked_until = Some(Instant::now() + Self::BACK_OFF);
            self.long_turns = 0;
        }
    }

    /// An episode of waiting ended after `waited`: its input arrived.
    pub fn observe(&mut self, waited: Duration) {
        let w = waited.min(Self::MAX).as_nanos() as f64;
        self.typical_ns += (w - self.typical_ns) * Self::WEIGHT;
    }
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
#[error(
    "invalid wait strategy {input:?}: {reason} (expected auto, block, spin or spin:<n>ns|us|ms|s)"
)]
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
            "auto" => Ok(WaitStrategy::Auto),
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
            WaitStrategy::Auto => f.write_str("auto"),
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

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn a_fresh_process_spins_for_the_shortest_budget_then_blocks() {
        let b = SpinBudget::default();
        assert_eq!(b.budget(), SpinBudget::MIN);
        let auto = WaitStrategy::Auto;
        assert_eq!(b.strategy(auto, Duration::ZERO), WaitStrategy::Spin);
        assert_eq!(b.strategy(auto, SpinBudget::MIN / 2), WaitStrategy::Spin);
        assert_eq!(b.strategy(auto, SpinBudget::MIN), WaitStrategy::Block);
        // Other strategies are left as they are.
        for s in [WaitStrategy::Block, WaitStrategy::Spin] {
            assert_eq!(b.strategy(s, 10 * SpinBudget::MAX), s);
        }
    }

    #[test]
    fn a_spin_another_task_preempted_makes_the_waits_block_for_a_while() {
        let mut b = SpinBudget::default();
        let auto = WaitStrategy::Auto;
        // Turns as short as a flying swarm's, or of blocking however long, change nothing.
        b.turn(WaitStrategy::Spin, SpinBudget::PREEMPTED / 2);
        b.turn(WaitStrategy::Block, 100 * MS);
        assert_eq!(b.strategy(auto, Duration::ZERO), WaitStrategy::Spin);
        // One turn of spinning that lasted a scheduler slice is the swarm's own; a few of
        // the last eight are another task's: block.
        b.turn(WaitStrategy::Spin, 2 * SpinBudget::PREEMPTED);
        assert_eq!(b.strategy(auto, Duration::ZERO), WaitStrategy::Spin);
        for _ in 1..SpinBudget::CONTENDED {
            b.turn(WaitStrategy::Spin, SpinBudget::PREEMPTED / 4);
            b.turn(WaitStrategy::Spin, 2 * SpinBudget::PREEMPTED);
        }
        assert_eq!(b.strategy(auto, Duration::ZERO), WaitStrategy::Block);
        // Other strategies are still left as they are.
        assert_eq!(
            b.strategy(WaitStrategy::Spin, Duration::ZERO),
            WaitStrategy::Spin
        );
        // Once the back-off is over, spin again.
        b.blocked_until = Some(Instant::now() - MS);
        assert_eq!(b.strategy(auto, Duration::ZERO), WaitStrategy::Spin);
    }

    #[test]
    fn the_budget_follows_the_waits_and_stays_within_its_bounds() {
        // Waits of 2 ms (a large swarm): longer than `LONG`, so they sleep at once.
        let mut b = SpinBudget::default();
        for _ in 0..500 {
            b.observe(2 * MS);
        }
        assert_eq!(b.budget(), Duration::ZERO);
        assert_eq!(
            b.strategy(WaitStrategy::Auto, Duration::ZERO),
            WaitStrategy::Block
        );
        // Waits of 0.2 ms: spin for 16 times that, 3.2 ms.
        let mut b = SpinBudget::default();
        for _ in 0..500 {
            b.observe(Duration::from_micros(200));
        }
        let budget = b.budget().as_secs_f64();
        assert!((budget - 3.2e-3).abs() < 1e-5, "{budget}");
        assert_eq!(b.strategy(WaitStrategy::Auto, 3 * MS), WaitStrategy::Spin);
        // Short waits (a small swarm): back to the shortest.
        for _ in 0..500 {
            b.observe(Duration::from_micros(10));
        }
        assert_eq!(b.budget(), SpinBudget::MIN);
        // A stall of an hour counts as the longest wait (20 ms): the next waits sleep at
        // once, until the short ones bring the mean back under `LONG`.
        b.observe(Duration::from_secs(3600));
        assert_eq!(b.budget(), Duration::ZERO);
        for _ in 0..100 {
            b.observe(Duration::from_micros(10));
        }
        assert_eq!(b.budget(), SpinBudget::MIN);
    }
}
