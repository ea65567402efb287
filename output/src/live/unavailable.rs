//! The live view in a build without the `live` feature: `start` says how to build it, and
//! no value of the type exists.

use std::convert::Infallible;
use std::net::SocketAddr;

use anyhow::{Result, anyhow};
use quadswarm::Scenario;

use super::PacerControls;
use crate::frame::SwarmFrame;

/// The live server of one run: never started in this build.
pub struct LiveView(Infallible);

impl LiveView {
    pub fn start(_scenario: &Scenario, _addr: SocketAddr, _start_ns: u64) -> Result<Self> {
        Err(anyhow!(quadswarm::features::not_built("`--live`", "live")))
    }

    pub fn port(&self) -> u16 {
        match self.0 {}
    }

    pub fn publish(&mut self, _frame: &SwarmFrame) -> Result<()> {
        match self.0 {}
    }

    pub fn pacer_controls(&self) -> PacerControls {
        match self.0 {}
    }
}
