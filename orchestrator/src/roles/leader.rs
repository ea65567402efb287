//! The leader process: publishes the reference of every tick the orchestrator grants.

use anyhow::{Context, Result};
use quadswarm::Scenario;
use quadswarm::lockstep::{self, ProcessId, RoleArgs, RoleLink};
use quadswarm::messages::Reference;
use quadswarm::transport::Outlet;
use quadswarm::wiring::{Topic, Wiring};
use quadswarm_leader::VirtualLeader;

use super::{Flow, RoleStep, run_role};

/// quadswarm's virtual leader process (started by `quadswarm run`, or by hand from the
/// command line it prints).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    #[command(flatten)]
    pub role: RoleArgs,
}

struct LeaderRole {
    leader: VirtualLeader,
    reference: Outlet<Reference>,
}

impl RoleStep for LeaderRole {
    fn tick(&mut self, _link: &mut RoleLink, k: u64) -> Result<Flow> {
        self.reference.send(self.leader.reference(k))?;
        tracing::trace!(tick = k, "reference sent");
        Ok(Flow::Continue)
    }
}

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    let scenario = Scenario::load(&args.role.config)?;
    let _span = tracing::info_span!("leader").entered();
    let link = RoleLink::new(&args.role, ProcessId::Leader, &scenario.graph)
        .context("leader: connecting to the run")?;
    let wiring = Wiring::new(&scenario.graph);
    let role = LeaderRole {
        leader: VirtualLeader::new(&scenario),
        reference: lockstep::outlet(&link.endpoint, &wiring, Topic::Reference)?,
    };
    run_role(link, scenario.ticks, role)
}
