//! The role processes of a run over processes: each wires its role's pure logic
//! (`quadswarm_agent`, `quadswarm_plant`, `quadswarm_leader`) to the lockstep protocol through
//! the run's wiring, and plugs its step into the one role loop, [`run_role`]. The single
//! `quadswarm` binary runs them as its `agent`, `plant` and `leader` subcommands.

pub mod agent;
pub mod leader;
pub mod plant;

use anyhow::Result;
use quadswarm::lockstep::RoleLink;

/// Whether a role goes on after its step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// The orchestrator stopped the run while the role waited for an input.
    Stopped,
}

impl From<Option<()>> for Flow {
    fn from(got: Option<()>) -> Self {
        got.map_or(Flow::Stopped, |()| Flow::Continue)
    }
}

/// One role's part of each tick.
pub trait RoleStep {
    /// Before tick 0, once the start-up barrier is passed (the plant publishes its first
    /// state here).
    fn start(&mut self, _link: &mut RoleLink) -> Result<Flow> {
        Ok(Flow::Continue)
    }

    /// Tick `k`, once the orchestrator has granted it.
    fn tick(&mut self, link: &mut RoleLink, k: u64) -> Result<Flow>;
}

/// The one role loop: announce readiness, then for every tick wait for the orchestrator's
/// grant (the lockstep bound) and carry out any injected fault, then the role's step.
pub fn run_role(mut link: RoleLink, ticks: u64, mut role: impl RoleStep) -> Result<()> {
    link.announce_ready()?;
    if role.start(&mut link)? == Flow::Stopped {
        tracing::info!("stopped by the orchestrator before tick 0");
        return Ok(());
    }
    for k in 0..ticks {
        let _tick = tracing::debug_span!("tick", k).entered();
        if !link.begin_tick(k)? || role.tick(&mut link, k)? == Flow::Stopped {
            tracing::info!(tick = k, "stopped by the orchestrator");
            return Ok(());
        }
    }
    tracing::info!(ticks, "done");
    Ok(())
}
