//! The plant of one UAV: integrates its vehicle with the commands of its agent.

use anyhow::Result;
use quadswarm::Scenario;
use quadswarm::messages::{Command, PlantState};
use quadswarm::wiring::{InputGroup, ProcessId, Topic};
use quadswarm_plant::QuadrotorPlant;
use quadswarm_runtime::lockstep::{Flow, Outbox, RoleLink, RoleStep, TickInlet};
use quadswarm_runtime::transport::Endpoint;

/// The command line of quadswarm's vehicle process for one UAV: `--id` and the common role arguments.
pub type ProcessArgs = super::UavRoleArgs;

pub struct PlantRole<'s, E: Endpoint> {
    scenario: &'s Scenario,
    plant: QuadrotorPlant,
    agent: ProcessId,
    state: Outbox<E, PlantState>,
    command: TickInlet<E, Command>,
}

impl<'s, E: Endpoint> PlantRole<'s, E> {
    pub fn wire(endpoint: &E, scenario: &'s Scenario, i: usize) -> Result<Self> {
        Ok(Self {
            scenario,
            plant: QuadrotorPlant::from_scenario(scenario, i - 1),
            agent: ProcessId::Agent(i),
            state: Outbox::open(endpoint, Topic::state(i))?,
            command: TickInlet::open(endpoint, Topic::command(i))?,
        })
    }
}

impl<E: Endpoint> RoleStep<E> for PlantRole<'_, E> {
    type Error = anyhow::Error;

    /// The state of tick 0 goes out once tick 0 is granted.
    fn start(&mut self, link: &mut RoleLink<E>) -> Result<Flow> {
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
    fn tick(&mut self, link: &mut RoleLink<E>, k: u64) -> Result<Flow> {
        let agent = self.agent;
        let command = &mut self.command;
        let Some(cmd) = link.wait_for_inputs(
            k,
            InputGroup::Own,
            || format!("command {k} from {agent}"),
            |_| command.take(k),
        )?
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
    super::run_process(&args.role, ProcessId::Plant(args.id))
}
