//! The agent of one UAV: its distributed controller, fed by the topics the wiring gives it.

use anyhow::Result;
use quadswarm::Scenario;
use quadswarm::lockstep;
use quadswarm::messages::{
    Command, ControllerTelemetry, PlantState, Reference, SharedData, Traffic,
};
use quadswarm::wiring::{InputGroup, ProcessId, Topic, Wiring};
use quadswarm_agent::{Agent, AgentConfig, AgentInputs};
use quadswarm_runtime::lockstep::{Flow, Outbox, RoleLink, RoleStep, TickInlet};
use quadswarm_runtime::transport::Endpoint;

/// The command line of quadswarm's controller process for one UAV: `--id` and the common role arguments.
pub type ProcessArgs = super::UavRoleArgs;

pub struct AgentRole<E: Endpoint> {
    agent: Agent,
    /// The run's ticks: the last one wakes the orchestrator too.
    ticks: u64,
    plant: ProcessId,
    state: TickInlet<E, PlantState>,
    /// Only if `d_i > 0`.
    reference: Option<TickInlet<E, Reference>>,
    /// Only with the safety layer.
    traffic: Option<TickInlet<E, Traffic>>,
    neighbours: Vec<TickInlet<E, SharedData>>,
    neighbour_ids: Vec<ProcessId>,
    /// This tick's shared data, per neighbour, as it arrives.
    got: Vec<Option<SharedData>>,
    shared: Outbox<E, SharedData>,
    command: Outbox<E, Command>,
    telemetry: Outbox<E, ControllerTelemetry>,
}

impl<E: Endpoint> AgentRole<E> {
    /// Only the subscriptions the graph allows: own plant, neighbours, the leader iff
    /// `d_i > 0`.
    pub fn wire(endpoint: &E, scenario: &Scenario, i: usize) -> Result<Self> {
        let wiring = Wiring::new(&scenario.graph);
        let reference = if wiring.sees_leader(i) {
            Some(TickInlet::open(endpoint, Topic::reference())?)
        } else {
            None
        };
        let traffic = if wiring.has_traffic() {
            Some(TickInlet::open(endpoint, Topic::traffic(i))?)
        } else {
            None
        };
        let ids: Vec<usize> = wiring.neighbours(i).collect();
        let neighbours = ids
            .iter()
            .map(|&j| TickInlet::open(endpoint, Topic::shared(j)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            agent: Agent::new(AgentConfig::from_scenario(scenario, i - 1)),
            ticks: scenario.ticks,
            plant: ProcessId::Plant(i),
            state: TickInlet::open(endpoint, Topic::state(i))?,
            reference,
            traffic,
            got: vec![None; ids.len()],
            neighbours,
            neighbour_ids: ids.into_iter().map(ProcessId::Agent).collect(),
            shared: Outbox::open(endpoint, Topic::shared(i))?,
            command: Outbox::open(endpoint, Topic::command(i))?,
            telemetry: Outbox::open(endpoint, Topic::telemetry(i))?,
        })
    }

    /// Every neighbour's shared data of tick `k`; the watchdog's message names who is missing.
    fn gather_neighbours(
        &mut self,
        link: &mut RoleLink<E>,
        k: u64,
    ) -> Result<Option<Vec<SharedData>>> {
        let got = std::cell::RefCell::new(&mut self.got);
        let (ids, inlets) = (&self.neighbour_ids, &mut self.neighbours);
        Ok(link.wait_for_inputs(
            k,
            InputGroup::Neighbours,
            || {
                let got = got.borrow();
                let missing: Vec<String> = got
                    .iter()
                    .zip(ids)
                    .filter(|(g, _)| g.is_none())
                    .map(|(_, n)| n.to_string())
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

impl<E: Endpoint> RoleStep<E> for AgentRole<E> {
    type Error = anyhow::Error;

    /// Own state (and the reference iff `d_i > 0`), then the shared data out and the
    /// neighbours' in, then the step; the command out, then the telemetry.
    fn tick(&mut self, link: &mut RoleLink<E>, k: u64) -> Result<Flow> {
        if link.nan_at(k) {
            self.agent.inject_nan();
        }
        let (plant, state) = (self.plant, &mut self.state);
        // Own state, reference and traffic are one group: a sleeping wait ends when all came.
        let Some(own) = link.wait_for_inputs(
            k,
            InputGroup::Own,
            || format!("state {k} from {plant}"),
            |_| state.take(k),
        )?
        else {
            return Ok(Flow::Stopped);
        };
        let leader = match self.reference.as_mut() {
            Some(r) => match link.wait_for_inputs(
                k,
                InputGroup::Own,
                || format!("reference {k}"),
                |_| r.take(k),
            )? {
                Some(x) => Some(x),
                None => return Ok(Flow::Stopped),
            },
            None => None,
        };
        let traffic = match self.traffic.as_mut() {
            Some(r) => match link.wait_for_inputs(
                k,
                InputGroup::Own,
                || format!("traffic {k} from leader"),
                |_| r.take(k),
            )? {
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
            traffic: traffic.as_ref(),
        })?;
        // The command first: the telemetry is the tick's last send, and the only one that
        // may wake the orchestrator (wiring.rs).
        self.command.send(out.command)?;
        let wake = lockstep::wakes_orchestrator(k) || k + 1 == self.ticks;
        self.telemetry.send_waking(out.telemetry, wake)?;
        Ok(Flow::Continue)
    }
}

/// Runs the process until the run ends or the orchestrator stops it.
pub fn run(args: ProcessArgs) -> Result<()> {
    super::run_process(&args.role, ProcessId::Agent(args.id))
}
