//! The one error type of the transport seam.

use std::error::Error as StdError;

/// A boxed backend error (an iceoryx2 error enum today, something else for another backend).
pub type BackendError = Box<dyn StdError + Send + Sync + 'static>;

/// Everything that can go wrong in [`crate::transport`] and its backends. Every variant names the process
/// (the endpoint's name) and, where there is one, the service that failed.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The run id cannot be used to build an isolated namespace.
    #[error("invalid run id {run_id:?}: {reason}")]
    InvalidRunId { run_id: String, reason: String },

    /// A process or service name is not acceptable to the backend.
    #[error("process `{process}`: invalid name {name:?}: {reason}")]
    InvalidName {
        process: String,
        name: String,
        reason: String,
    },

    /// The per-process node could not be created.
    #[error("process `{process}` (run `{run_id}`): creating the node failed")]
    Node {
        process: String,
        run_id: String,
        #[source]
        source: BackendError,
    },

    /// Opening/creating a service or one of its ports, sending, receiving or waiting failed.
    #[error("process `{process}`: {op} on service `{service}` failed")]
    Service {
        process: String,
        service: String,
        op: &'static str,
        #[source]
        source: BackendError,
    },

    /// A receiver's buffer was full, so the sample was not delivered to it (it was delivered
    /// to every other subscriber). In lockstep this never happens unless a receiver is more
    /// than `buffer_size` ticks behind or has stopped consuming: a protocol violation.
    #[error(
        "process `{process}`: sample on service `{service}` not delivered to every subscriber: \
         a subscriber buffer is full (receiver stalled, dead or more than `buffer_size` ticks behind)"
    )]
    BufferFull { process: String, service: String },

    /// A blocking wait was interrupted by a signal (SIGINT/SIGTERM) for which a handler is
    /// installed. Treat it as a termination request.
    #[error("process `{process}`: wait on service `{service}` interrupted by a signal")]
    Interrupted { process: String, service: String },
}

/// Shorthand result type of the transport module.
pub type Result<T, E = TransportError> = std::result::Result<T, E>;

pub(crate) fn service_error<E: StdError + Send + Sync + 'static>(
    process: &str,
    service: &str,
    op: &'static str,
    source: E,
) -> TransportError {
    TransportError::Service {
        process: process.to_owned(),
        service: service.to_owned(),
        op,
        source: Box::new(source),
    }
}

/// `e` and its sources, `: `-separated (as anyhow's `{:#}`): the errors here name their cause
/// as a source and not again in their message, so a message is said once.
#[cfg(feature = "hosts")]
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}
