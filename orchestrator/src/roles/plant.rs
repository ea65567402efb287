//! The plant process of one UAV: integrates its vehicle with the commands of its agent.

use anyhow::{Context, Result};
use quadswarm::Scenario;
use quadswarm::lockstep::{self, ProcessId, RoleLink, TickInlet};
use quadswarm::messages::{Command, PlantState};
use quadswarm::transport::Outlet;
use quadswarm::wiring::{Topic, Wiring};
use quadswarm_plant::QuadrotorPlant;

use super::{Flow, RoleStep, run_role};

/// The command line of quadswarm's vehicle process for one UAV: `--id` and the common role arguments.
pub type ProcessArgs = lockstep::UavRoleArgs;

struct PlantRole<'s> {
    scenario: &'s Scenario,
    plant: QuadrotorPlant,
    agent: String,
    state: Outlet<PlantState>,
    command: TickInlet<Command>,
}

impl RoleStep for PlantRole<'_> {
    /// The state of tick 0 goes out once tick 0 is granted.
    fn start(&mut self, link: &mut RoleLink) -> Result<Flow> {
        if !link.wait_for_grant(0)? {
            return Ok(Flow::Stopped);
        }
        if link.nan_at(0) {
            self.plant.inject_nan();
        }
        self.state.send(self.plant.report())?;
        Ok(Flow::Continue)
    }

    /// Integrates tick `k` with its command, then publishes the state of `k + 1`.
    fn tick(&mut self, link: &mut RoleLink, k: u64) -> Result<Flow> {
        let agent = &self.agent;
        let command = &mut self.command;
        let Some(cmd) =
            link.wait_for(|| format!("command {k} from {agent}"), |_| command.take(k))?
        else {
            return Ok(Flow::Stopped);
        };
        let s = self.scenario;
        self.plant.step(&cmd, s.time(k), s.dt());
        if link.nan_at(k + 1) {
            self.plant.inject_nan();
        }
        if k + 1 < s.ticks {
            self.state.send(self.plant.report())?;
        }
        Ok(Flow::Continue)
    }
}

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    let scenario = args.load()?;
    let i = args.id;
    let name = lockstep::plant_name(i);
    let _span = tracing::info_span!("plant", id = i).entered();
    let link = RoleLink::new(&args.role, ProcessId::Plant(i), &scenario.graph)
        .with_context(|| format!("{name}: connecting"))?;
    let wiring = Wiring::new(&scenario.graph);
    let role = PlantRole {
        scenario: &scenario,
        plant: QuadrotorPlant::from_scenario(&scenario, i - 1),
        agent: lockstep::agent_name(i),
        state: lockstep::outlet(&link.endpoint, &wiring, Topic::State(i))?,
        command: lockstep::inlet(&link.endpoint, Topic::Command(i), &name)?,
    };
    run_role(link, scenario.ticks, role)
}
