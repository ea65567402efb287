//! Before a run across hosts: the deployment's credentials (`quadswarm keys`) and the
//! deployment file of `run --deploy`, checked.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow};
use quadswarm::Scenario;
use quadswarm_runtime::zenoh::credentials::{Identity, endpoint_address, issue};
use quadswarm_runtime::zenoh::{Credentials, session};

use crate::cli::KeysArgs;
use crate::processes::DeployOptions;
use crate::stdout::say;

/// `quadswarm keys`: a deployment's certificate authority and one certificate per host, and
/// what to do with each folder.
pub fn keys(args: &KeysArgs) -> Result<ExitCode> {
    let d = quadswarm::deploy::Deployment::load(&args.deploy)?;
    let who: Vec<Identity> = d
        .host
        .iter()
        .enumerate()
        .map(|(h, spec)| Identity {
            name: spec.name.clone(),
            orchestrator: h == 0,
            address: spec
                .endpoint
                .as_deref()
                .and_then(endpoint_address)
                .map(str::to_owned),
        })
        .collect();
    let folders = issue(&args.out, &who)?;
    say(format_args!(
        "{}: the deployment's authority (ca.key never leaves this machine)",
        args.out.display()
    ));
    for ((h, spec), folder) in d.host.iter().enumerate().zip(&folders) {
        match &spec.endpoint {
            None => say(format_args!(
                "{}: the orchestrator's (here): quadswarm run <scenario> --deploy {} --keys {}",
                folder.display(),
                args.deploy.display(),
                folder.display()
            )),
            Some(e) => say(format_args!(
                "{}: copy to host `{}` (host[{h}]), then there: quadswarm host --listen {} --name {} --keys <that folder>",
                folder.display(),
                spec.name,
                e.replacen("tcp/", "quic/", 1),
                spec.name
            )),
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The deployment file of `--deploy`, checked against the scenario, and the credentials of
/// `--keys`, checked against its endpoints (TLS with them, plain TCP only on loopback).
pub fn load_deploy(file: &Path, scenario: &Scenario, keys: Option<&Path>) -> Result<DeployOptions> {
    let placement = quadswarm::deploy::Deployment::load_placement(file, scenario.uavs())?;
    let credentials = match keys {
        Some(dir) => Some(Credentials::load(dir).context("--keys")?),
        None => None,
    };
    for h in 1..placement.hosts().len() {
        if let Some(e) = placement.endpoint(h) {
            session::check_endpoint(e, credentials.is_some()).map_err(|reason| {
                anyhow!(
                    "{}: key `host[{h}].endpoint`: `{e}`: {reason}",
                    file.display()
                )
            })?;
        }
    }
    Ok(DeployOptions {
        file: std::fs::canonicalize(file).unwrap_or_else(|_| file.to_owned()),
        placement,
        credentials,
    })
}
