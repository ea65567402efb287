//! The agent process of one UAV: its distributed controller, fed over shared memory.

use anyhow::{Context, Result};
use quadswarm::lockstep::{self, ProcessId, RoleLink, TickInlet};
use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Reference, SharedData};
use quadswarm::transport::Outlet;
use quadswarm::wiring::{Topic, Wiring};
use quadswarm_agent::{Agent, AgentConfig, AgentInputs};

use super::{Flow, RoleStep, run_role};

/// The command line of quadswarm's controller process for one UAV: `--id` and the common role arguments.
pub type ProcessArgs = lockstep::UavRoleArgs;

struct AgentRole {
    agent: Agent,
    plant: String,
    state: TickInlet<PlantState>,
    /// Only if `d_i > 0`.
    reference: Option<TickInlet<Reference>>,
    neighbours: Vec<TickInlet<SharedData>>,
    neighbour_names: Vec<String>,
    /// This tick's shared data, per neighbour, as it arrives.
    got: Vec<Option<SharedData>>,
    shared: Outlet<SharedData>,
    command: Outlet<Command>,
    telemetry: Outlet<ControllerTelemetry>,
}

impl RoleStep for AgentRole {
    /// Own state (and the reference iff `d_i > 0`), then the shared data out and the
    /// neighbours' in, then the step; telemetry goes before the command, which wakes the
    /// orchestrator for both.
    fn tick(&mut self, link: &mut RoleLink, k: u64) -> Result<Flow> {
        if link.nan_at(k) {
            self.agent.inject_nan();
        }
        let (plant, state) = (&self.plant, &mut self.state);
        let Some(own) = link.wait_for(|| format!("state {k} from {plant}"), |_| state.take(k))?
        else {
            return Ok(Flow::Stopped);
        };
        let leader = match self.reference.as_mut() {
            Some(r) => match link.wait_for(|| format!("reference {k}"), |_| r.take(k))? {
                Some(x) => Some(x),
                None => return Ok(Flow::Stopped),
            },
            None => None,
        };
        self.shared.send(self.agent.shared_data(&own))?;
        self.got.iter_mut().for_each(|g| *g = None);
        let Some(all) = self.gather_neighbours(link, k)? else {
            return Ok(Flow::Stopped);
        };
        let out = self.agent.step(&AgentInputs {
            own: &own,
            neighbours: &all,
            leader: leader.as_ref(),
        })?;
        self.telemetry.send(out.telemetry)?;
        self.command.send(out.command)?;
        Ok(Flow::Continue)
    }
}

impl AgentRole {
    /// Every neighbour's shared data of tick `k`; the watchdog's message names who is missing.
    fn gather_neighbours(
        &mut self,
        link: &mut RoleLink,
        k: u64,
    ) -> Result<Option<Vec<SharedData>>> {
        let got = std::cell::RefCell::new(&mut self.got);
        let (names, inlets) = (&self.neighbour_names, &mut self.neighbours);
        Ok(link.wait_for(
            || {
                let got = got.borrow();
                let missing: Vec<&str> = got
                    .iter()
                    .zip(names)
                    .filter(|(g, _)| g.is_none())
                    .map(|(_, n)| n.as_str())
                    .collect();
                format!("shared data {k} from {missing:?}")
            },
            |_| {
                let mut got = got.borrow_mut();
                for (slot, inlet) in got.iter_mut().zip(inlets.iter_mut()) {
                    if slot.is_none() {
                        *slot = inlet.take(k)?;
                    }
                }
                Ok(got.iter().copied().collect::<Option<Vec<SharedData>>>())
            },
        )?)
    }
}

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    let scenario = args.load()?;
    let i = args.id;
    let name = lockstep::agent_name(i);
    let _span = tracing::info_span!("agent", id = i).entered();
    let link = RoleLink::new(&args.role, ProcessId::Agent(i), &scenario.graph)
        .with_context(|| format!("{name}: connecting"))?;
    let cfg = AgentConfig::from_scenario(&scenario, i - 1);
    let wiring = Wiring::new(&scenario.graph);
    let ep = &link.endpoint;
    // Only the subscriptions the graph allows: own plant, neighbours, leader iff d_i > 0.
    let reference = if cfg.d_i > 0.0 {
        Some(lockstep::inlet(ep, Topic::Reference, &name)?)
    } else {
        None
    };
    let neighbours = cfg
        .neighbours
        .iter()
        .map(|&j| lockstep::inlet(ep, Topic::Shared(j + 1), &name))
        .collect::<Result<Vec<_>, _>>()?;
    let role = AgentRole {
        plant: lockstep::plant_name(i),
        state: lockstep::inlet(ep, Topic::State(i), &name)?,
        reference,
        got: vec![None; neighbours.len()],
        neighbours,
        neighbour_names: cfg
            .neighbours
            .iter()
            .map(|&j| lockstep::agent_name(j + 1))
            .collect(),
        shared: lockstep::outlet(ep, &wiring, Topic::Shared(i))?,
        command: lockstep::outlet(ep, &wiring, Topic::Command(i))?,
        telemetry: lockstep::outlet(ep, &wiring, Topic::Telemetry(i))?,
        agent: Agent::new(cfg),
    };
    run_role(link, scenario.ticks, role)
}
