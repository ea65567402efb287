//! The lockstep protocol between the processes of one run, and the bound on running ahead
//! that holds on every graph: pure numbers, no transport (the runtime, `quadswarm-runtime`,
//! carries it out over any backend).
//!
//! One tick `k`: each plant publishes `state/i` for `k`; the leader publishes `reference` for
//! `k`; each agent, once it has its own state (and the reference iff `d_i > 0`), publishes
//! `shared/i`; once it has every neighbour's shared data it publishes `telemetry/i` and
//! `command/i`; each plant integrates and publishes `k + 1`. The orchestrator reads states,
//! reference, commands and telemetry.
//!
//! # The bound on running ahead, for every graph
//!
//! The data flow alone does not bound how far a process runs ahead: an agent that does not see
//! the leader waits only for its own state and its neighbours' shared data, so an agent `h`
//! hops from the nearest leader-linked agent can be `h` ticks ahead of the reference, and on
//! a path of 8 UAVs its queues to the orchestrator overflow. So the bound is enforced, the
//! same for every process and every graph, by the orchestrator's **grant**:
//!
//! * Let `r` be the number of ticks the orchestrator has received completely (every state,
//!   command, telemetry and the reference of ticks `0..r`). It sends a grant `G = r + WINDOW`
//!   on `control` whenever `r` reaches a multiple of [`GRANT_STRIDE`] (and `G = WINDOW` at the
//!   start), so at any time the latest grant satisfies `G <= r + WINDOW`.
//! * The leader and every agent act on tick `k` only once they hold a grant `G > k`; a plant
//!   integrates tick `k` only with `command k`, so it publishes states up to `state G` at most.
//!
//! Queue depths follow, for one publisher-to-subscriber connection, from who has consumed
//! what: every agent's `command r-1` has reached the orchestrator, so each agent has consumed
//! its state and all its neighbours' shared data up to tick `r - 1`, and the orchestrator has
//! consumed everything of ticks `< r`. Hence a queue holds at most the ticks `r ..= r + WINDOW`
//! of `state/i` (`WINDOW + 1` samples: states run one tick ahead of commands), the ticks
//! `r - 1 .. r + WINDOW` of `command/i` at its plant (`WINDOW + 1`), and at most `WINDOW` of
//! `reference`, `shared/j`, `telemetry/i`. `control` holds grants: a role process drains it at
//! every tick, and between two of its drains `r` advances by at most `WINDOW + 2` ticks, so at
//! most `(WINDOW + 2) / GRANT_STRIDE + 1` grants plus the stop message queue up. Every service
//! is sized with [`QUEUE_DEPTH`], the largest of these, whatever the graph, and for its own
//! readers and wakers (from the wiring), so the memory of a run grows linearly with its size.
//!
//! # Delayed messages
//!
//! Links that delay messages (`[links]`, [`crate::links`]) by up to `D = max_delay` ticks
//! change none of the above, and the bound for them follows from it:
//!
//! * The transport still carries every message at its own tick: `shared/j` of tick `s` is
//!   published and read in tick `s`, as without links. What the link model says arrives at
//!   `s + d` (`0 <= d <= D`) is a decision of the receiving agent's link receiver, not a
//!   message in flight.
//! * So the agent acting on tick `k` needs the messages sent in ticks `k - D ..= k`. Those of
//!   `k` it waits for exactly as without links; the older ones it read in earlier ticks. No
//!   process ever waits for a tick other than its own, the grant bound `G <= r + WINDOW` and
//!   the queue depths hold as derived, and `D` may exceed `WINDOW` (a 30-tick delay with a
//!   window of 8 is flown over processes in `orchestrator/tests/links.rs`).
//! * The receiver's memory is `D + 1` messages per neighbour and for the leader: the messages
//!   of ticks `k - D ..= k`. A message delayed by exactly `D` is the oldest of them at the
//!   tick it arrives and is read then; a tick later it is pushed out. That edge is tested
//!   (`quadswarm_agent`'s `a_message_delayed_by_the_longest_delay_arrives_exactly_then`).
//!
//! Granting in strides keeps the cost of the bound low: the grant wakes every process, but only
//! once per [`GRANT_STRIDE`] ticks, and `WINDOW = 2 * GRANT_STRIDE` lets everyone run
//! `GRANT_STRIDE` ticks past the last grant before anyone waits for the next.

/// Ticks any process may run ahead of what the orchestrator has fully received.
pub const WINDOW: u64 = 2 * GRANT_STRIDE;

/// The orchestrator grants new ticks when it has received this many more.
pub const GRANT_STRIDE: u64 = 4;

/// Samples a connection may hold (module docs: `WINDOW + 1` for states and commands, fewer
/// for the grants).
pub const QUEUE_DEPTH: usize = {
    let data = WINDOW + 1;
    let grants = (WINDOW + 2) / GRANT_STRIDE + 2;
    (if data > grants { data } else { grants }) as usize
};

/// Whether an agent's telemetry of tick `k` wakes the orchestrator: only on the last tick of
/// each grant stride, the one whose completion makes the next grant due. The orchestrator
/// then wakes once per stride and drains every input of its ticks, so its cost per tick stays
/// linear in the swarm (woken by every command, it polled its `4N` inputs up to `N` times a
/// tick). The telemetry is an agent's last send of a tick, after its command: once all of a
/// tick's telemetry is in, so is the rest of the tick.
pub fn wakes_orchestrator(k: u64) -> bool {
    (k + 1).is_multiple_of(GRANT_STRIDE)
}

/// The grant sent after the orchestrator has received `received` ticks completely, if one
/// is due (module docs).
pub fn grant_after(received: u64) -> Option<u64> {
    received
        .is_multiple_of(GRANT_STRIDE)
        .then_some(received + WINDOW)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_queue_depth_covers_the_window_and_the_grants() {
        assert_eq!(QUEUE_DEPTH as u64, WINDOW + 1);
        assert!((WINDOW + 2) / GRANT_STRIDE + 2 <= QUEUE_DEPTH as u64);
        assert_eq!(grant_after(0), Some(WINDOW));
        assert_eq!(grant_after(GRANT_STRIDE), Some(GRANT_STRIDE + WINDOW));
        assert_eq!(grant_after(GRANT_STRIDE + 1), None);
    }

    /// The orchestrator sleeps between the telemetry wake-ups, so every grant that falls due
    /// must come with one: the tick whose completion makes a grant due wakes it, and no other.
    #[test]
    fn the_orchestrator_is_woken_exactly_when_a_grant_falls_due() {
        for k in 0..10 * GRANT_STRIDE {
            assert_eq!(
                wakes_orchestrator(k),
                grant_after(k + 1).is_some(),
                "tick {k}"
            );
        }
    }
}
