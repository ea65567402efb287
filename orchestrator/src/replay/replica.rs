//! One role stepped outside any transport, on the messages of its ticks: the same calls on the
//! same pure logic, in the same order, as the role's step in a run (`roles/agent.rs`,
//! `roles/plant.rs`, `roles/leader.rs`), so that what it sends can be compared with what the
//! role sent, bit for bit.

use quadswarm::Scenario;
use quadswarm::fault::Fault;
use quadswarm::messages::{SharedData, Traffic};
use quadswarm::safety::TrafficRadar;
use quadswarm::wiring::{ProcessId, Topic, Wiring};
use quadswarm_agent::{Agent, AgentConfig, AgentInputs};
use quadswarm_leader::VirtualLeader;
use quadswarm_plant::QuadrotorPlant;

use super::format::Sent;
use super::tick::TickMessages;

#[derive(Debug, thiserror::Error)]
pub enum ReplicaError {
    #[error("{role}: no message on `{topic}` at tick {tick} in the recording")]
    Missing {
        role: ProcessId,
        topic: Topic,
        tick: u64,
    },
    #[error("{role} at tick {tick}: {source}")]
    Agent {
        role: ProcessId,
        tick: u64,
        source: quadswarm_agent::AgentError,
    },
    #[error("keyframe of {role}: {source}")]
    Keyframe {
        role: ProcessId,
        source: postcard::Error,
    },
}

/// The role's own logic and what it needs to run it.
#[derive(Debug, Clone)]
enum Logic {
    Leader(VirtualLeader),
    Plant(Box<QuadrotorPlant>),
    Agent {
        agent: Box<Agent>,
        neighbours: Vec<usize>,
        sees_leader: bool,
        /// With the safety layer: the traffic the leader's process sent it, rebuilt from the
        /// recorded states of the tick before, as that process builds it.
        radar: Option<Box<TrafficRadar>>,
        traffic: Vec<Traffic>,
    },
}

/// One role of a run, replayed.
#[derive(Debug, Clone)]
pub struct Replica {
    id: ProcessId,
    logic: Logic,
    /// The run's NaN fault of this role, carried out at the same point of the same tick.
    nan: Option<Fault>,
    dt: f64,
    uavs: usize,
    /// Reused for the neighbours' shared data of a tick.
    neighbour_buf: Vec<SharedData>,
}

/// Tells `radar` every recorded state of tick `k`.
fn track_states(
    radar: &mut TrafficRadar,
    uavs: usize,
    got: &TickMessages,
    role: ProcessId,
    k: u64,
) -> Result<(), ReplicaError> {
    for j in 1..=uavs {
        let st = got.state(j).ok_or(ReplicaError::Missing {
            role,
            topic: Topic::State(j),
            tick: k,
        })?;
        radar.track(j - 1, st.position, st.velocity);
    }
    Ok(())
}

impl Replica {
    /// Role `id` of `scenario` as it starts a run (tick 0), with the run's NaN faults.
    pub fn new(scenario: &Scenario, id: ProcessId, faults: &[(ProcessId, Fault)]) -> Self {
        let wiring = Wiring::new(&scenario.graph);
        let logic = match id {
            ProcessId::Leader => Logic::Leader(VirtualLeader::new(scenario)),
            ProcessId::Plant(i) => {
                Logic::Plant(Box::new(QuadrotorPlant::from_scenario(scenario, i - 1)))
            }
            ProcessId::Agent(i) => Logic::Agent {
                agent: Box::new(Agent::new(AgentConfig::from_scenario(scenario, i - 1))),
                neighbours: wiring.neighbours(i).collect(),
                sees_leader: wiring.sees_leader(i),
                radar: TrafficRadar::of(scenario).map(Box::new),
                traffic: vec![Traffic::default(); scenario.uavs()],
            },
        };
        Self {
            id,
            logic,
            nan: faults.iter().find(|(p, _)| *p == id).map(|(_, f)| *f),
            dt: scenario.dt(),
            uavs: scenario.uavs(),
            neighbour_buf: Vec::new(),
        }
    }

    /// Whether a replay from tick `k > 0` needs the messages of tick `k - 1` first
    /// ([`Self::prime`]): an agent with the safety layer senses the states of the tick
    /// before.
    pub fn needs_tick_before(&self) -> bool {
        matches!(&self.logic, Logic::Agent { radar: Some(_), .. })
    }

    /// Takes in what the tick before the first replayed one holds (see
    /// [`Self::needs_tick_before`]).
    pub fn prime(&mut self, k: u64, got: &TickMessages) -> Result<(), ReplicaError> {
        let (id, uavs) = (self.id, self.uavs);
        if let Logic::Agent {
            radar: Some(radar), ..
        } = &mut self.logic
        {
            track_states(radar, uavs, got, id, k)?;
        }
        Ok(())
    }

    pub fn id(&self) -> ProcessId {
        self.id
    }

    /// The topics this role reads (its inputs), as the wiring gives them.
    pub fn inputs(&self) -> Vec<Topic> {
        match (&self.logic, self.id) {
            (Logic::Leader(_), _) => Vec::new(),
            (Logic::Plant(_), ProcessId::Plant(i)) => vec![Topic::Command(i)],
            (
                Logic::Agent {
                    neighbours,
                    sees_leader,
                    radar,
                    ..
                },
                ProcessId::Agent(i),
            ) => {
                let mut t = match radar {
                    Some(_) => (1..=self.uavs).map(Topic::State).collect(),
                    None => vec![Topic::State(i)],
                };
                if *sees_leader {
                    t.push(Topic::Reference);
                }
                t.extend(neighbours.iter().map(|&j| Topic::Shared(j)));
                t
            }
            _ => Vec::new(),
        }
    }

    /// The topics this role sends, in the order it sends them in a tick.
    pub fn outputs(&self) -> Vec<Topic> {
        match self.id {
            ProcessId::Leader => vec![Topic::Reference],
            ProcessId::Plant(i) => vec![Topic::State(i)],
            ProcessId::Agent(i) => vec![Topic::Shared(i), Topic::Command(i), Topic::Telemetry(i)],
        }
    }

    /// Tick `k`: what the role sends in it (in [`Self::outputs`] order), from the tick's
    /// recorded inputs. A plant sends the state of tick `k` and then integrates with command
    /// `k` (the run sends state 0 before tick 0 and state `k + 1` after integrating `k`: the
    /// same messages, each in the tick it belongs to), so its last tick may lack its command:
    /// it then only reports.
    pub fn tick(
        &mut self,
        k: u64,
        got: &TickMessages,
        out: &mut Vec<Sent>,
    ) -> Result<(), ReplicaError> {
        out.clear();
        let nan = Fault::nan_at(self.nan, k);
        let id = self.id;
        let missing = |topic| ReplicaError::Missing {
            role: id,
            topic,
            tick: k,
        };
        match &mut self.logic {
            Logic::Leader(leader) => out.push(Sent::reference(&leader.reference(k))),
            Logic::Plant(plant) => {
                if nan {
                    plant.inject_nan();
                }
                out.push(Sent::state(&plant.report()));
                let i = id.uav().unwrap_or(0);
                if let Some(cmd) = got.command(i) {
                    plant.step(cmd, k as f64 * self.dt, self.dt);
                }
            }
            Logic::Agent {
                agent,
                neighbours,
                sees_leader,
                radar,
                traffic,
            } => {
                if nan {
                    agent.inject_nan();
                }
                let i = id.uav().unwrap_or(0);
                let own = got.state(i).ok_or_else(|| missing(Topic::State(i)))?;
                let leader = if *sees_leader {
                    Some(got.reference().ok_or_else(|| missing(Topic::Reference))?)
                } else {
                    None
                };
                out.push(Sent::shared(&agent.shared_data(own)));
                self.neighbour_buf.clear();
                for &j in neighbours.iter() {
                    let s = got.shared(j).ok_or_else(|| missing(Topic::Shared(j)))?;
                    self.neighbour_buf.push(*s);
                }
                if let Some(radar) = radar.as_mut() {
                    radar.picture(k, traffic);
                    track_states(radar, self.uavs, got, id, k)?;
                }
                let o = agent
                    .step(&AgentInputs {
                        own,
                        neighbours: &self.neighbour_buf,
                        leader,
                        traffic: radar.as_ref().map(|_| &traffic[i - 1]),
                    })
                    .map_err(|source| ReplicaError::Agent {
                        role: id,
                        tick: k,
                        source,
                    })?;
                out.push(Sent::command(&o.command));
                out.push(Sent::telemetry(&o.telemetry));
            }
        }
        Ok(())
    }

    /// The role's whole state, postcard-encoded: what a keyframe holds.
    pub fn snapshot(&self) -> Result<Vec<u8>, ReplicaError> {
        let keyframe = |source| ReplicaError::Keyframe {
            role: self.id,
            source,
        };
        match &self.logic {
            Logic::Leader(l) => postcard::to_allocvec(l),
            Logic::Plant(p) => postcard::to_allocvec(p.as_ref()),
            Logic::Agent { agent, .. } => postcard::to_allocvec(agent.as_ref()),
        }
        .map_err(keyframe)
    }

    /// Takes the state of a keyframe (of this role, made by [`Self::snapshot`]).
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), ReplicaError> {
        let keyframe = |source| ReplicaError::Keyframe {
            role: self.id,
            source,
        };
        match &mut self.logic {
            Logic::Leader(l) => *l = postcard::from_bytes(bytes).map_err(keyframe)?,
            Logic::Plant(p) => **p = postcard::from_bytes(bytes).map_err(keyframe)?,
            Logic::Agent { agent, .. } => {
                **agent = postcard::from_bytes(bytes).map_err(keyframe)?;
            }
        }
        Ok(())
    }
}
