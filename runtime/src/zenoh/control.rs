//! The orchestrator's word with its hosts, over the same Zenoh sessions as the bridges.
//!
//! * A [`Job`]: the orchestrator asks host `h` (a query on [`job_key`]) to run its part of a
//!   run; the host answers once it has accepted it.
//! * Liveliness: the orchestrator and every host hold a token under [`alive_key`]; a killed
//!   process or a cut link (after [`super::session::LEASE`]) removes it, and the other side
//!   stops.
//! * [`HostEvent`]s: a host says on [`event_key`] that its part is up, that a role exited, or
//!   that it has cleaned up.

use serde::{Deserialize, Serialize};

/// The part of a run one host carries out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    pub run_id: String,
    /// The host's name in the deployment.
    pub host: String,
    /// The scenario file's text and the deployment file's text (the host has neither).
    pub scenario: String,
    pub deployment: String,
    /// The role processes' `--wait`.
    pub wait: String,
}

/// What a host reports about its part of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum HostEvent {
    /// Its bridge is matched and its roles are started.
    Started { host: String },
    /// A role exited before the run ended (`status` as the OS reported it).
    RoleExited {
        host: String,
        role: String,
        status: String,
    },
    /// The host could not carry out its part.
    Failed { host: String, message: String },
    /// Its roles are gone and its shared memory removed.
    CleanedUp { host: String, files: usize },
}

/// Where host `host` takes jobs.
pub fn job_key(host: &str) -> String {
    format!("qs/host/{host}/job")
}

/// Where the hosts of run `run_id` report.
pub fn event_key(run_id: &str) -> String {
    format!("qs/{run_id}/event")
}

/// The liveliness token of `who` (a host name, or `orchestrator`) in run `run_id`.
pub fn alive_key(run_id: &str, who: &str) -> String {
    format!("qs/{run_id}/alive/{who}")
}

/// Where the orchestrator says the run is over (the hosts then stop and clean up).
pub fn end_key(run_id: &str) -> String {
    format!("qs/{run_id}/end")
}
