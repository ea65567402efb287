//! Runs across hosts (`run --deploy`, `quadswarm keys`), the orchestrator's side: with the
//! `hosts` feature its Zenoh session and bridge ([`Remote`]) and the deployment's checks and
//! credentials; without it, each says how to build it.

#[cfg(feature = "hosts")]
mod remote;
#[cfg(feature = "hosts")]
mod setup;
#[cfg(feature = "hosts")]
pub use quadswarm_runtime::zenoh::Credentials;
#[cfg(feature = "hosts")]
pub use remote::Remote;
#[cfg(feature = "hosts")]
pub use setup::{keys, load_deploy};

#[cfg(not(feature = "hosts"))]
mod unavailable;
#[cfg(not(feature = "hosts"))]
pub use unavailable::{Credentials, Remote, keys, load_deploy};
