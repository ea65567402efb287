//! Across hosts: Zenoh 1.10 between the hosts of a deployment (`quadswarm::deploy`).
//!
//! Roles on one host talk over iceoryx2 as on a single machine; each host runs one
//! [`Bridge`] that forwards, over one Zenoh session per host, exactly the topics read on
//! another host. Why a bridge per host rather than Zenoh in every role: a Zenoh session brings
//! its own thread pools and a TCP connection per peer, and a hop over it costs hundreds of
//! microseconds against a few for iceoryx2 (BENCHMARKS.md, "Across hosts"); with the bridge a
//! cross-host sample takes one Zenoh hop plus two shared-memory hops, the roles stay
//! unchanged, and a host has one connection to the orchestrator.
//!
//! * [`session`]: the one way a session is configured here (explicit endpoints, no
//!   scouting, blocking congestion control, a short lease so that a cut link is seen).
//! * [`bridge`]: the forwarder (postcard on the wire).
//! * [`control`]: how the orchestrator hands a host its part of a run, and how hosts say
//!   they are alive and what went wrong.

pub mod bridge;
pub mod control;
pub mod credentials;
pub mod session;

pub use bridge::{Bridge, BridgeError};
pub use credentials::{CredentialError, Credentials};
pub use session::Security;
