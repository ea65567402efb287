//! The transport seam: how the processes of one run exchange per-tick messages.
//!
//! This module is the only place that uses iceoryx2 (0.10, shared memory, one machine); the
//! rest of quadswarm sees only the types below, so another backend (e.g. Zenoh, across
//! machines) can replace it.
//!
//! * [`RunNamespace`]: isolates one run (file prefix + root directory) and cleans it up.
//! * [`Endpoint`]: one per process; owns the process's inbox and creates ports:
//!   [`Outlet`] (publish + wake the receivers) and [`Inlet`] (receive copies).
//! * [`ServiceSizing`]: limits every service of the run is created with, identical in every
//!   process ([`ServiceSizing::for_swarm`]).
//! * [`WaitStrategy`] / [`WaitOutcome`]: how [`Endpoint::wait`] waits for the inbox.
//!
//! A process's loop: `wait` on its endpoint, drain every inlet (`try_recv` until `None`),
//! act once it has every input of tick `k`, send its outputs, repeat. Every message carries
//! its tick; aggregate by `(tick, sender)`, since arrival order across publishers is not
//! defined. Subscribers see only what is sent after they exist, so a run starts with a
//! barrier on [`Outlet::subscriber_count`] / [`Inlet::publisher_count`].

mod endpoint;
mod error;
mod namespace;
mod sizing;
mod wait;

pub use endpoint::{Endpoint, Inlet, Message, Outlet};
pub use error::{BackendError, Result, TransportError};
pub use namespace::{CleanupReport, MAX_RUN_ID_LEN, ROOT_BASE, RunNamespace, RunOwner};
pub use sizing::{PortLimits, RunLimits, ServiceSizing};
pub use wait::{ParseWaitStrategyError, WaitOutcome, WaitStrategy};
