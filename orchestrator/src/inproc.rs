//! The whole swarm in one process, tick by tick, in the order the processes use
//! (docs/model.md §9.1): plants report, the leader publishes, agents share, agents command,
//! plants integrate. Each agent reads what the run's wiring gives it, as over a transport.

use anyhow::{Result, bail};
use quadswarm::Scenario;
use quadswarm::fault::{Fault, FaultKind};
use quadswarm::messages::{Reference, SharedData};
use quadswarm::wiring::{ProcessId, Wiring};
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
    /// Per agent (0-based), the agents whose shared data it reads (0-based) and whether it
    /// reads the reference, from the wiring.
    inputs: Vec<(Vec<usize>, bool)>,
    /// NaN faults (tests), per UAV: of the plant's state, of the agent's estimates.
    plant_nan: Vec<Option<Fault>>,
    agent_nan: Vec<Option<Fault>>,
}

impl InProcessSwarm {
    pub fn new(s: &Scenario) -> Self {
        let n = s.uavs();
        let wiring = Wiring::new(&s.graph);
        let inputs = (1..=n)
            .map(|i| {
                let neighbours = wiring.neighbours(i).map(|j| j - 1).collect();
                (neighbours, wiring.sees_leader(i))
            })
            .collect();
        Self {
            inputs,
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
            plant_nan: vec![None; n],
            agent_nan: vec![None; n],
        }
    }

    /// The agents, UAV `i + 1` at `i` (for tests that look inside them).
    #[cfg(test)]
    pub(crate) fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// With injected faults: only NaN faults mean anything in one process, and they act at
    /// the same tick as in the process runtime.
    pub fn with_faults(s: &Scenario, faults: &[(ProcessId, Fault)]) -> Result<Self> {
        let mut swarm = Self::new(s);
        for &(id, f) in faults {
            let slot = match id {
                ProcessId::Plant(i) if i <= s.uavs() => &mut swarm.plant_nan[i - 1],
                ProcessId::Agent(i) if i <= s.uavs() => &mut swarm.agent_nan[i - 1],
                _ => bail!("--inject {f} for {id}: no such UAV process in this scenario"),
            };
            if f.kind != FaultKind::Nan {
                bail!("--inject {f} for {id}: only nan faults exist in process");
            }
            *slot = Some(f);
        }
        Ok(swarm)
    }
}

impl SwarmRuntime for InProcessSwarm {
    fn mode(&self) -> &'static str {
        "inproc"
    }

    fn tick(&mut self, tick: u64, out: &mut FrameBuffers) -> Result<()> {
        let t = tick as f64 * self.dt;
        for (plant, &f) in self.plants.iter_mut().zip(&self.plant_nan) {
            if Fault::nan_at(f, tick) {
                plant.inject_nan();
            }
        }
        for (agent, &f) in self.agents.iter_mut().zip(&self.agent_nan) {
            if Fault::nan_at(f, tick) {
                agent.inject_nan();
            }
        }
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
        out.shared.clear();
        out.shared.extend_from_slice(&self.shared);
        out.commands.clear();
        out.telemetry.clear();
        let agents = self.agents.iter_mut().zip(&out.states).zip(&self.inputs);
        for ((agent, state), (neighbours, sees_leader)) in agents {
            self.neighbour_buf.clear();
            self.neighbour_buf
                .extend(neighbours.iter().map(|&j| self.shared[j]));
            let leader: Option<&Reference> = sees_leader.then_some(&out.reference);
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

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::links::LinkTracker;

    /// What `/links` of run.mcap says each receiver holds (the link tracker's state) is what the agents' own link receivers hold, tick
    /// by tick, on a run whose links delay (randomly), drop, switch and reach only so far.
    #[test]
    fn the_recorded_link_state_is_what_the_agents_received() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5-calm.toml");
        let text = std::fs::read_to_string(&path).expect("paper5-calm");
        let links = "[links]\nseed = 4\ndelay = { min = 0, max = 30 }\ndrop = 0.2\n\
                     range = 6.0\nmissing = \"drop\"\nswitching = { dwell = [0.2, 1.0] }\n\
                     leader = { delay = { min = 5, max = 15 }, drop = 0.3 }\n";
        let text = format!("{text}\n{links}");
        let sets = ["duration=4".to_owned(), "check.settle_time=3".to_owned()];
        let text = quadswarm::config::overrides::apply(&text, &path, &sets).expect("--set");
        let s = Scenario::from_toml(&text, &path).expect("a scenario");
        let mut swarm = InProcessSwarm::new(&s);
        let mut out = FrameBuffers::default();
        let mut tracker = LinkTracker::new(s.link_models().expect("links"), &s.graph);
        let (mut checked, mut down, mut old) = (0, 0, 0);
        for k in 0..s.ticks {
            swarm.tick(k, &mut out).expect("a tick");
            let positions: Vec<[f64; 3]> = out.states.iter().map(|st| st.position).collect();
            let state = tracker.step(k, &positions).clone();
            for (agent_index, agent) in swarm.agents().iter().enumerate() {
                let rx = agent.link_receiver().expect("a link receiver");
                let (neighbours, leader) = rx.newest_received();
                for (j, newest) in neighbours {
                    let l = tracker
                        .links()
                        .iter()
                        .position(|l| l.to == agent_index && l.from == j)
                        .expect("the link");
                    assert_eq!(
                        state.age[l],
                        newest.map(|n| k - n),
                        "tick {k}: {j} -> {agent_index}"
                    );
                    checked += 1;
                    old += usize::from(state.age[l].is_some_and(|a| a > 30));
                }
                if let Some(l) = tracker
                    .leader_links()
                    .iter()
                    .position(|&i| i == agent_index)
                {
                    assert_eq!(
                        state.leader_age[l],
                        leader.map(|n| k - n),
                        "tick {k}: leader"
                    );
                }
            }
            down += state.up.iter().filter(|u| !**u).count();
        }
        assert!(
            checked > 10_000 && down > 1000 && old > 100,
            "{checked} {down} {old}"
        );
    }
}
