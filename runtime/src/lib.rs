//! quadswarm's runtime: how the roles of a run (agents, plants, the leader, the orchestrator)
//! exchange their per-tick messages, and the lockstep loop they run.
//!
//! * [`transport`]: the seam, three traits a backend implements;
//! * [`iceoryx`]: the shared-memory backend (processes on one machine);
//! * [`local`]: the in-process backend (threads of one process);
//! * [`lockstep`]: the tick-checked inputs, the grants, the watchdog and the one role loop,
//!   generic over the backend;
//! * [`latency`]: the hop latencies `quadswarm bench` measures from the messages' send stamps.
//!
//! The control law, the vehicle and the leader know none of this: their crates depend on the
//! core (`quadswarm`) alone.

mod error;
pub mod iceoryx;
pub mod latency;
pub mod local;
pub mod lockstep;
pub mod transport;
mod wait;
#[cfg(feature = "hosts")]
pub mod zenoh;
