//! The leader process: publishes the reference of every tick the orchestrator grants.

use anyhow::{Context, Result};
use quadswarm::Scenario;
use quadswarm::lockstep::{self, ProcessId, RoleArgs, RoleLink};
use quadswarm::wiring::{Topic, Wiring};
use quadswarm_leader::VirtualLeader;

/// quadswarm's virtual leader process (started by `quadswarm run`, or by hand from the
/// command line it prints).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    #[command(flatten)]
    pub role: RoleArgs,
}

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    let scenario = Scenario::load(&args.role.config)?;
    let _span = tracing::info_span!("leader").entered();
    let mut link = RoleLink::new(&args.role, ProcessId::Leader, &scenario.graph)
        .context("leader: connecting to the run")?;
    let wiring = Wiring::new(&scenario.graph);
    let reference = lockstep::outlet(&link.endpoint, &wiring, Topic::Reference)?;
    link.announce_ready()?;
    let leader = VirtualLeader::new(&scenario);
    for k in 0..scenario.ticks {
        let _tick = tracing::debug_span!("tick", k).entered();
        if !link.begin_tick(k)? {
            tracing::info!(tick = k, "stopped by the orchestrator");
            return Ok(());
        }
        reference.send(leader.reference(k))?;
        tracing::trace!(tick = k, "reference sent");
    }
    tracing::info!(ticks = scenario.ticks, "done");
    Ok(())
}
