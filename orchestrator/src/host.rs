//! `quadswarm host`: one host of a deployment. It takes jobs from an orchestrator over Zenoh,
//! starts the roles the deployment places here with this host's bridge, supervises them,
//! reports their exits, and cleans up when the run ends, when the orchestrator goes (killed,
//! or its link cut) and when anything fails.

//!
//! The serving itself needs the `hosts` feature; built without it, `quadswarm host` says how to
//! build it.

use std::path::PathBuf;

use anyhow::Result;

#[cfg(feature = "hosts")]
mod serve;

#[derive(Debug, Clone, clap::Args)]
pub struct HostArgs {
    /// Where to listen for the orchestrator and the other hosts (a Zenoh endpoint): the
    /// `endpoint` of this host in the deployment. `quic/<address>:<port>` with `--keys`;
    /// plain `tcp/` only on loopback (127.0.0.1, ::1), where nobody else can reach it.
    #[arg(long)]
    pub listen: String,
    /// This host's name in the deployment (default: the machine's host name).
    #[arg(long)]
    pub name: Option<String>,
    /// This host's credentials: the folder `quadswarm keys` wrote for it (ca.crt, cert.pem,
    /// key.pem). Only the orchestrator holding the same deployment's credentials can then
    /// open a session with this host and hand it a run.
    #[arg(long, value_name = "DIR")]
    pub keys: Option<PathBuf>,
    /// Serve one run, then exit (its exit code says whether the host's part went well).
    #[arg(long)]
    pub once: bool,
    /// Where to keep each run's files and role logs (default: /tmp/quadswarm-host/<name>).
    /// Nothing is written outside it; its folders are owner-only (0700).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

/// Serves as the host `args` say, until the run (or every run) ends.
pub fn run(args: HostArgs) -> Result<()> {
    #[cfg(feature = "hosts")]
    return serve::run(args);
    #[cfg(not(feature = "hosts"))]
    {
        let _ = args;
        Err(anyhow::anyhow!(quadswarm::features::not_built(
            "`quadswarm host`",
            "hosts"
        )))
    }
}
