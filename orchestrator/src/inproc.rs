//! The whole swarm in one process, tick by tick, in the order the processes use
//! (MODEL.md §9.1): plants report, the leader publishes, agents share, agents command,
//! plants integrate.

use anyhow::Result;
use quadswarm::Scenario;
use quadswarm::messages::{Reference, SharedData};
use quadswarm_agent::{Agent, AgentConfig, AgentInputs};
use quadswarm_leader::VirtualLeader;
use quadswarm_plant::QuadrotorPlant;

use crate::runtime::{FrameBuffers, SwarmRuntime};

pub struct InProcessSwarm {
    plants: Vec<QuadrotorPlant>,
    agents: Vec<Agent>,
    leader: VirtualLeader,
    dt: f64,
    shared: Vec<SharedData>,
    neighbour_buf: Vec<SharedData>,
}

impl InProcessSwarm {
    pub fn new(s: &Scenario) -> Self {
        let n = s.uavs();
        Self {
            plants: (0..n)
                .map(|i| QuadrotorPlant::from_scenario(s, i))
                .collect(),
            agents: (0..n)
                .map(|i| Agent::new(AgentConfig::from_scenario(s, i)))
                .collect(),
            leader: VirtualLeader::new(s),
            dt: s.dt(),
            shared: Vec::with_capacity(n),
            neighbour_buf: Vec::new(),
        }
    }
}

impl SwarmRuntime for InProcessSwarm {
    fn tick(&mut self, tick: u64, out: &mut FrameBuffers) -> Result<()> {
        let t = tick as f64 * self.dt;
        out.states.clear();
        out.states
            .extend(self.plants.iter().map(QuadrotorPlant::report));
        out.reference = self.leader.reference(tick);
        self.shared.clear();
        self.shared.extend(
            self.agents
                .iter()
                .zip(&out.states)
                .map(|(a, s)| a.shared_data(s)),
        );
        out.commands.clear();
        out.telemetry.clear();
        for (agent, state) in self.agents.iter_mut().zip(&out.states) {
            self.neighbour_buf.clear();
            let cfg = agent.config();
            self.neighbour_buf
                .extend(cfg.neighbours.iter().map(|&j| self.shared[j]));
            let leader: Option<&Reference> = (cfg.d_i > 0.0).then_some(&out.reference);
            let o = agent.step(&AgentInputs {
                own: state,
                neighbours: &self.neighbour_buf,
                leader,
            })?;
            out.commands.push(o.command);
            out.telemetry.push(o.telemetry);
        }
        for (plant, cmd) in self.plants.iter_mut().zip(&out.commands) {
            plant.step(cmd, t, self.dt);
        }
        Ok(())
    }
}
