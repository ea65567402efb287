//! The leader: publishes the reference of every tick the orchestrator grants.

use anyhow::Result;
use quadswarm::Scenario;
use quadswarm::messages::Reference;
use quadswarm::wiring::Topic;
use quadswarm_leader::VirtualLeader;
use quadswarm_runtime::lockstep::{Flow, Outbox, RoleLink, RoleStep};
use quadswarm_runtime::transport::Endpoint;

/// quadswarm's virtual leader process (started by `quadswarm run`, or by hand from the
/// command line it prints).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    #[command(flatten)]
    pub role: super::RoleArgs,
}

pub struct LeaderRole<E: Endpoint> {
    leader: VirtualLeader,
    reference: Outbox<E, Reference>,
}

impl<E: Endpoint> LeaderRole<E> {
    pub fn wire(endpoint: &E, scenario: &Scenario) -> Result<Self> {
        Ok(Self {
            leader: VirtualLeader::new(scenario),
            reference: Outbox::open(endpoint, Topic::reference())?,
        })
    }
}

impl<E: Endpoint> RoleStep<E> for LeaderRole<E> {
    type Error = anyhow::Error;

    fn tick(&mut self, _link: &mut RoleLink<E>, k: u64) -> Result<Flow> {
        self.reference.send(self.leader.reference(k))?;
        tracing::trace!(tick = k, "reference sent");
        Ok(Flow::Continue)
    }
}

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    super::run_process(&args.role, quadswarm::wiring::ProcessId::Leader)
}
