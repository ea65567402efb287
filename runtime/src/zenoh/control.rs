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

/// Under it every host takes its jobs (access control: the orchestrator's alone).
pub const JOB_PREFIX: &str = "qs/job";
/// Under it every key of a run (its topics, events, liveliness), `<RUN_PREFIX>/<run id>/..`.
pub const RUN_PREFIX: &str = "qs/run";

/// Where host `host` takes jobs.
pub fn job_key(host: &str) -> String {
    format!("{JOB_PREFIX}/{host}")
}

/// The key of `rest` in run `run_id`.
pub fn run_key(run_id: &str, rest: &str) -> String {
    format!("{RUN_PREFIX}/{run_id}/{rest}")
}

/// Where the hosts of run `run_id` report.
pub fn event_key(run_id: &str) -> String {
    run_key(run_id, "event")
}

/// The liveliness token of `who` (a host name, or `orchestrator`) in run `run_id`.
pub fn alive_key(run_id: &str, who: &str) -> String {
    run_key(run_id, &format!("alive/{who}"))
}

/// Where the orchestrator says the run is over (the hosts then stop and clean up).
pub fn end_key(run_id: &str) -> String {
    run_key(run_id, "end")
}

/// The most a scenario text may weigh in a job (the largest bundled scenario is a few kB).
pub const MAX_SCENARIO_BYTES: usize = 256 * 1024;
/// The most a deployment text may weigh in a job.
pub const MAX_DEPLOYMENT_BYTES: usize = 64 * 1024;
/// The most a job's JSON may weigh: both texts, escaped (at most doubled), and the rest.
pub const MAX_JOB_BYTES: usize = 2 * (MAX_SCENARIO_BYTES + MAX_DEPLOYMENT_BYTES) + 4096;
/// Why a host refused a job, before anything was written or started.
#[derive(Debug, thiserror::Error)]
pub enum JobRefusal {
    #[error("the job is {0} bytes, more than the {MAX_JOB_BYTES} a job may be")]
    TooLarge(usize),
    #[error("not a job: {0}")]
    Malformed(String),
    #[error("run id {run_id:?}: {reason}")]
    RunId { run_id: String, reason: String },
    #[error("host name {name:?}: {reason}")]
    HostName { name: String, reason: String },
    #[error("this is host `{this}`, the job is for host `{to}`")]
    WrongHost { this: String, to: String },
    #[error("the {what} is {len} bytes, more than the {max} it may be")]
    TextTooLarge {
        what: &'static str,
        len: usize,
        max: usize,
    },
    #[error("the scenario does not check: {0}")]
    Scenario(String),
    #[error("the deployment does not check: {0}")]
    Deployment(String),
    #[error("`--wait {wait}`: {reason}")]
    Wait { wait: String, reason: String },
}

/// A job that passed every check of [`Job::check`]: what the host runs.
#[derive(Debug)]
pub struct CheckedJob {
    pub job: Job,
    pub scenario: quadswarm::Scenario,
    pub placement: quadswarm::deploy::Placement,
    /// This host's index in the placement.
    pub host: usize,
    /// The namespace of this host's part (the run id marked with the host).
    pub namespace: crate::iceoryx::RunNamespace,
}

impl Job {
    /// Reads and checks a job's bytes as host `this` received them: size first, then the
    /// JSON, the run id and host name (a fixed alphabet and length, so a run's folder is
    /// always a plain child of the host's own), the texts' sizes, the scenario, the
    /// deployment and the wait strategy. Nothing is written; the first failed check is
    /// the answer.
    pub fn check(bytes: &[u8], this: &str) -> Result<CheckedJob, JobRefusal> {
        if bytes.len() > MAX_JOB_BYTES {
            return Err(JobRefusal::TooLarge(bytes.len()));
        }
        let job: Job =
            serde_json::from_slice(bytes).map_err(|e| JobRefusal::Malformed(e.to_string()))?;
        let run_id = |reason: String| JobRefusal::RunId {
            run_id: shortened(&job.run_id),
            reason,
        };
        crate::iceoryx::check_run_id(&job.run_id).map_err(run_id)?;
        quadswarm::deploy::check_host_name(&job.host).map_err(|reason| JobRefusal::HostName {
            name: shortened(&job.host),
            reason,
        })?;
        if job.host != this {
            return Err(JobRefusal::WrongHost {
                this: this.to_owned(),
                to: job.host.clone(),
            });
        }
        for (what, len, max) in [
            ("scenario", job.scenario.len(), MAX_SCENARIO_BYTES),
            ("deployment", job.deployment.len(), MAX_DEPLOYMENT_BYTES),
        ] {
            if len > max {
                return Err(JobRefusal::TextTooLarge { what, len, max });
            }
        }
        let scenario =
            quadswarm::Scenario::from_toml(&job.scenario, std::path::Path::new("scenario.toml"))
                .map_err(|e| JobRefusal::Scenario(e.to_string()))?;
        let placement = quadswarm::deploy::Deployment::place(
            &job.deployment,
            std::path::Path::new("deploy.toml"),
            scenario.uavs(),
        )
        .map_err(|e| JobRefusal::Deployment(e.to_string()))?;
        let host = placement
            .host_named(this)
            .ok_or_else(|| JobRefusal::Deployment(format!("it has no host `{this}`")))?;
        if host == 0 {
            return Err(JobRefusal::Deployment(format!(
                "`{this}` is its first host, the orchestrator's own"
            )));
        }
        let marked = host_run_id(&job.run_id, host);
        crate::iceoryx::check_run_id(&marked)
            .map_err(|reason| run_id(format!("marked with the host, `{marked}`: {reason}")))?;
        let namespace =
            crate::iceoryx::RunNamespace::new(marked).map_err(|e| run_id(e.to_string()))?;
        job.wait
            .parse::<crate::wait::WaitStrategy>()
            .map_err(|reason| JobRefusal::Wait {
                wait: shortened(&job.wait),
                reason: reason.to_string(),
            })?;
        Ok(CheckedJob {
            job,
            scenario,
            placement,
            host,
            namespace,
        })
    }
}

/// At most 40 characters of `text`, for a refusal that quotes what it was sent.
fn shortened(text: &str) -> String {
    if text.chars().count() <= 40 {
        text.to_owned()
    } else {
        format!("{}…", text.chars().take(40).collect::<String>())
    }
}

/// The run id of the role processes host `host` runs: the orchestrator's, marked with the
/// host (the orchestrator's own host, 0, keeps it).
pub fn host_run_id(run_id: &str, host: usize) -> String {
    if host == 0 {
        run_id.to_owned()
    } else {
        format!("{run_id}-h{host}")
    }
}
