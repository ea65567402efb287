//! Runs across hosts in a build without the `hosts` feature: the commands say how to build
//! it, and no deployment is ever made (no value of these types exists).

use std::convert::Infallible;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Result, anyhow};
use quadswarm::CommGraph;
use quadswarm::Scenario;
use quadswarm::deploy::Placement;
use quadswarm_runtime::iceoryx::RunNamespace;

use crate::cli::KeysArgs;
use crate::processes::DeployOptions;

/// A deployment's credentials: none in this build.
#[derive(Debug, Clone)]
pub enum Credentials {}

/// The orchestrator's link to the other hosts: never made in this build.
pub struct Remote(Infallible);

impl Remote {
    pub fn connect(
        _placement: &Placement,
        _run_id: &str,
        _credentials: Option<&Credentials>,
    ) -> Result<Self> {
        Err(anyhow!(quadswarm::features::not_built(
            "a run across hosts",
            "hosts"
        )))
    }

    pub fn start(
        &mut self,
        _ns: &RunNamespace,
        _graph: &CommGraph,
        _scenario: &str,
        _deployment: &str,
        _wait: &str,
    ) -> Result<()> {
        match self.0 {}
    }

    pub fn check(&mut self, _tick: u64) -> Result<()> {
        match self.0 {}
    }

    pub fn finish(&mut self) {
        match self.0 {}
    }
}

/// `quadswarm keys`.
pub fn keys(_args: &KeysArgs) -> Result<ExitCode> {
    Err(anyhow!(quadswarm::features::not_built(
        "`quadswarm keys`",
        "hosts"
    )))
}

/// `run --deploy`.
pub fn load_deploy(
    _file: &Path,
    _scenario: &Scenario,
    _keys: Option<&Path>,
) -> Result<DeployOptions> {
    Err(anyhow!(quadswarm::features::not_built(
        "`--deploy`",
        "hosts"
    )))
}
