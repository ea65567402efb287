//! The leader process: publishes the reference of every tick the orchestrator grants.

use anyhow::{Context, Result};
use quadswarm::Scenario;
use quadswarm::lockstep::{self, LEADER, REFERENCE, RoleArgs, RoleLink};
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
    let mut link = RoleLink::new(&args.role, LEADER, &scenario.graph)
        .context("leader: connecting to the run")?;
    let mut wake: Vec<String> = (0..scenario.uavs())
        .filter(|&i| scenario.graph.sees_leader(i))
        .map(|i| lockstep::agent_name(i + 1))
        .collect();
    wake.push(lockstep::ORCHESTRATOR.to_string());
    let wake: Vec<&str> = wake.iter().map(String::as_str).collect();
    let reference = link.endpoint.publisher(REFERENCE, &wake)?;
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
