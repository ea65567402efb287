//! One wiring for a run: which topics exist, who publishes each, who reads it and whom a send
//! wakes, derived once from the communication graph.
//!
//! The roles open their publishers and subscribers from it, the orchestrator its own, both
//! runtimes (processes and in process) feed their roles by it, and every transport backend
//! names, sizes and wakes from it, so that they can never disagree (the graph's edges decide
//! the `shared/j` readers of every agent, and the leader links who reads `reference`).
//!
//! [`Port`] pairs a topic with the message it carries, so a subscriber of `state/3` cannot be
//! opened for the wrong type.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::marker::PhantomData;

use crate::CommGraph;
use crate::fault::Fault;
use crate::messages::{
    Command, ControllerTelemetry, Message, PlantState, Ready, Reference, RunControl, SharedData,
    Traffic,
};

pub const ORCHESTRATOR: &str = "orchestrator";
pub const LEADER: &str = "leader";
pub const REFERENCE: &str = "reference";
pub const CONTROL: &str = "control";

/// One process of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ProcessId {
    Leader,
    /// The plant of UAV `i` (1-based).
    Plant(usize),
    /// The agent of UAV `i` (1-based).
    Agent(usize),
}

impl ProcessId {
    /// Every role process of a swarm of `uavs`, in spawn order.
    pub fn all(uavs: usize) -> Vec<ProcessId> {
        std::iter::once(ProcessId::Leader)
            .chain((1..=uavs).flat_map(|i| [ProcessId::Plant(i), ProcessId::Agent(i)]))
            .collect()
    }

    /// The subcommand that runs this role.
    pub fn role(self) -> &'static str {
        match self {
            ProcessId::Leader => LEADER,
            ProcessId::Plant(_) => "plant",
            ProcessId::Agent(_) => "agent",
        }
    }

    /// The UAV of a plant or agent.
    pub fn uav(self) -> Option<usize> {
        match self {
            ProcessId::Leader => None,
            ProcessId::Plant(i) | ProcessId::Agent(i) => Some(i),
        }
    }

    /// The user's spelling, as the command line takes it: `agent:3`, `plant:2`, `leader`.
    pub fn spec(self) -> String {
        match self {
            ProcessId::Leader => LEADER.to_string(),
            ProcessId::Plant(i) => format!("plant:{i}"),
            ProcessId::Agent(i) => format!("agent:{i}"),
        }
    }

    /// Whether this process exists in a swarm of `uavs`.
    pub fn exists_in(self, uavs: usize) -> bool {
        self.uav().is_none_or(|i| (1..=uavs).contains(&i))
    }
}

/// Process names (`agent-3`) are node, inbox and log names.
impl fmt::Display for ProcessId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProcessId::Leader => f.write_str(LEADER),
            ProcessId::Plant(i) => write!(f, "plant-{i}"),
            ProcessId::Agent(i) => write!(f, "agent-{i}"),
        }
    }
}

/// The user's spelling: `agent:3`, `plant:2` or `leader`.
impl std::str::FromStr for ProcessId {
    type Err = String;

    fn from_str(spec: &str) -> Result<Self, String> {
        let bad = || format!("`{spec}`: expected agent:<id>, plant:<id> or leader");
        if spec == LEADER {
            return Ok(ProcessId::Leader);
        }
        let (role, id) = spec.split_once(':').ok_or_else(bad)?;
        let uav = id
            .parse::<usize>()
            .ok()
            .filter(|&i| i > 0)
            .ok_or_else(bad)?;
        match role {
            "agent" => Ok(ProcessId::Agent(uav)),
            "plant" => Ok(ProcessId::Plant(uav)),
            _ => Err(bad()),
        }
    }
}

/// A fault for one process, as the orchestrator's hidden `--inject KIND:ROLE@TICK` takes it.
pub fn parse_targeted_fault(spec: &str) -> Result<(ProcessId, Fault), String> {
    let usage = || format!("`{spec}`: expected KIND:ROLE@TICK, e.g. kill:agent:3@500");
    let (kind, rest) = spec.split_once(':').ok_or_else(usage)?;
    let (role, tick) = rest.rsplit_once('@').ok_or_else(usage)?;
    let fault: Fault = format!("{kind}@{tick}")
        .parse()
        .map_err(|e| format!("{e}"))?;
    Ok((role.parse()?, fault))
}

/// A node of the run: the orchestrator or one role process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Node {
    Orchestrator,
    Role(ProcessId),
}

impl fmt::Display for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Node::Orchestrator => f.write_str(ORCHESTRATOR),
            Node::Role(p) => p.fmt(f),
        }
    }
}

/// A topic of the lockstep protocol (module docs of [`crate::lockstep`]); its `Display` is the
/// service name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// The orchestrator's grants and stop message, to every role.
    Control,
    /// A role process's start-up message to the orchestrator.
    Ready(ProcessId),
    /// The leader's reference of each tick.
    Reference,
    /// Plant `i`'s state.
    State(usize),
    /// Agent `i`'s shared data for its neighbours.
    Shared(usize),
    /// Agent `i`'s command to its plant.
    Command(usize),
    /// Agent `i`'s controller telemetry.
    Telemetry(usize),
    /// What vehicle `i` senses of the others, from the leader's process (only with
    /// `remedies.safety_filter`).
    Traffic(usize),
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Topic::Control => f.write_str(CONTROL),
            Topic::Ready(p) => write!(f, "ready/{p}"),
            Topic::Reference => f.write_str(REFERENCE),
            Topic::State(i) => write!(f, "state/{i}"),
            Topic::Shared(i) => write!(f, "shared/{i}"),
            Topic::Command(i) => write!(f, "command/{i}"),
            Topic::Telemetry(i) => write!(f, "telemetry/{i}"),
            Topic::Traffic(i) => write!(f, "traffic/{i}"),
        }
    }
}

/// A topic and the message type it carries.
#[derive(Debug)]
pub struct Port<T> {
    topic: Topic,
    _message: PhantomData<fn() -> T>,
}

impl<T> Clone for Port<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Port<T> {}

impl<T: Message> Port<T> {
    const fn new(topic: Topic) -> Self {
        Self {
            topic,
            _message: PhantomData,
        }
    }

    pub fn topic(self) -> Topic {
        self.topic
    }
}

/// The typed topics: the only way to make a [`Port`].
impl Topic {
    pub const fn control() -> Port<RunControl> {
        Port::new(Topic::Control)
    }
    pub const fn ready(p: ProcessId) -> Port<Ready> {
        Port::new(Topic::Ready(p))
    }
    pub const fn reference() -> Port<Reference> {
        Port::new(Topic::Reference)
    }
    pub const fn state(i: usize) -> Port<PlantState> {
        Port::new(Topic::State(i))
    }
    pub const fn shared(i: usize) -> Port<SharedData> {
        Port::new(Topic::Shared(i))
    }
    pub const fn command(i: usize) -> Port<Command> {
        Port::new(Topic::Command(i))
    }
    pub const fn telemetry(i: usize) -> Port<ControllerTelemetry> {
        Port::new(Topic::Telemetry(i))
    }
    pub const fn traffic(i: usize) -> Port<Traffic> {
        Port::new(Topic::Traffic(i))
    }
}

/// The groups of inputs a role waits for together within a tick, in this order
/// ([`Wiring::awaited`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputGroup {
    /// What a role needs before it sends anything of the tick: the agent's own state, the
    /// reference and its traffic; the plant's command; the leader's states of the tick before.
    Own = 0,
    /// The agent's neighbours' shared data, which each sends once its own inputs came.
    Neighbours = 1,
    /// The orchestrator's grant of the tick (the lockstep bound): a role that waits for
    /// something else is not woken by grants, only by a stop.
    Grant = 2,
}

/// The wiring of a run over one graph.
#[derive(Debug, Clone, Copy)]
pub struct Wiring<'g> {
    graph: &'g CommGraph,
}

impl<'g> Wiring<'g> {
    pub fn new(graph: &'g CommGraph) -> Self {
        Self { graph }
    }

    pub fn uavs(&self) -> usize {
        self.graph.len()
    }

    /// Every node of the run: the orchestrator, then the roles in spawn order.
    pub fn nodes(&self) -> Vec<Node> {
        std::iter::once(Node::Orchestrator)
            .chain(ProcessId::all(self.uavs()).into_iter().map(Node::Role))
            .collect()
    }

    /// The agents (1-based) that see the leader.
    fn leader_linked(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.uavs())
            .filter(|&i| self.graph.sees_leader(i))
            .map(|i| i + 1)
    }

    /// Whether agent `i` (1-based) reads the leader's reference (`d_i > 0`).
    pub fn sees_leader(&self, i: usize) -> bool {
        self.graph.sees_leader(i - 1)
    }

    /// The neighbours (1-based, sorted) of UAV `i` (1-based), whose shared data agent `i`
    /// reads, in the order the control law takes them (`AgentConfig::neighbours`).
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.graph.neighbours(i - 1).iter().map(|&j| j + 1)
    }

    /// Every topic of the run.
    pub fn topics(&self) -> Vec<Topic> {
        let n = self.uavs();
        let mut t = vec![Topic::Control, Topic::Reference];
        t.extend(ProcessId::all(n).into_iter().map(Topic::Ready));
        for i in 1..=n {
            t.extend([
                Topic::State(i),
                Topic::Shared(i),
                Topic::Command(i),
                Topic::Telemetry(i),
            ]);
        }
        if self.graph.has_traffic() {
            t.extend((1..=n).map(Topic::Traffic));
        }
        t
    }

    /// Whether the leader's process sends each agent its traffic (`traffic/i`).
    pub fn has_traffic(&self) -> bool {
        self.graph.has_traffic()
    }

    /// Who publishes `topic`.
    pub fn publisher(&self, topic: Topic) -> Node {
        match topic {
            Topic::Control => Node::Orchestrator,
            Topic::Ready(p) => Node::Role(p),
            Topic::Reference | Topic::Traffic(_) => Node::Role(ProcessId::Leader),
            Topic::State(i) => Node::Role(ProcessId::Plant(i)),
            Topic::Shared(i) | Topic::Command(i) | Topic::Telemetry(i) => {
                Node::Role(ProcessId::Agent(i))
            }
        }
    }

    /// Whom a send on `topic` wakes, in the order the publisher's notifiers are made.
    pub fn wakes(&self, topic: Topic) -> Vec<Node> {
        let agent = |i| Node::Role(ProcessId::Agent(i));
        match topic {
            Topic::Control => ProcessId::all(self.uavs())
                .into_iter()
                .map(Node::Role)
                .collect(),
            Topic::Ready(_) => vec![Node::Orchestrator],
            // The orchestrator is woken by the agents' telemetry alone, and only on the last
            // tick of each grant stride (`lockstep::wakes_orchestrator`): agent i sends its
            // telemetry of tick k last, after state k of plant i, the reference k (if
            // d_i > 0), its shared data and its command k reached it, so once every
            // telemetry of k is in, so is the rest of the tick (some agent sees the leader).
            // A wake-up is a context switch (notes §9): waking it for every state, the
            // reference and every command cost 2N + 1 a tick, and as many polls of its 4N
            // inputs.
            Topic::Reference => self.leader_linked().map(agent).collect(),
            // The leader's process builds each tick's traffic from every state of the tick
            // before.
            Topic::State(i) if self.graph.has_traffic() => {
                vec![agent(i), Node::Role(ProcessId::Leader)]
            }
            Topic::State(i) => vec![agent(i)],
            Topic::Traffic(i) => vec![agent(i)],
            Topic::Shared(i) => self.neighbours(i).map(agent).collect(),
            Topic::Command(i) => vec![Node::Role(ProcessId::Plant(i))],
            Topic::Telemetry(_) => vec![Node::Orchestrator],
        }
    }

    /// What role `reader` waits for within a tick, in the groups it waits for together, indexed
    /// by [`InputGroup`]: the agent first its own state, the reference (iff
    /// `d_i > 0`) and its traffic, then its neighbours' shared data (which they send once their
    /// own state came); the plant its command; the leader, with traffic, every state of the
    /// tick before; every role the grants. A group's messages all carry the same tick, and a backend may wake the
    /// reader only once the last of them has come (`Endpoint::expect`).
    pub fn awaited(&self, reader: ProcessId) -> Vec<Vec<Topic>> {
        let (own, neighbours) = match reader {
            ProcessId::Agent(i) => {
                let mut own = vec![Topic::State(i)];
                if self.sees_leader(i) {
                    own.push(Topic::Reference);
                }
                if self.has_traffic() {
                    own.push(Topic::Traffic(i));
                }
                (own, self.neighbours(i).map(Topic::Shared).collect())
            }
            ProcessId::Plant(i) => (vec![Topic::Command(i)], vec![]),
            ProcessId::Leader if self.has_traffic() => {
                ((1..=self.uavs()).map(Topic::State).collect(), vec![])
            }
            ProcessId::Leader => (vec![], vec![]),
        };
        vec![own, neighbours, vec![Topic::Control]]
    }

    /// Who reads `topic`: everyone it wakes, and the orchestrator, which reads every topic but
    /// its own and the traffic (a function of the states it reads).
    pub fn readers(&self, topic: Topic) -> Vec<Node> {
        let mut r = self.wakes(topic);
        let by_orchestrator = !matches!(topic, Topic::Control | Topic::Traffic(_));
        if by_orchestrator && !r.contains(&Node::Orchestrator) {
            r.push(Node::Orchestrator);
        }
        r
    }

    /// For every node, the distinct nodes whose sends may wake it, in one pass over the topics
    /// (each process computes this at start-up, so it stays linear in the run's size).
    pub fn wakers(&self) -> BTreeMap<Node, BTreeSet<Node>> {
        let mut w: BTreeMap<Node, BTreeSet<Node>> = BTreeMap::new();
        for t in self.topics() {
            let publisher = self.publisher(t);
            for woken in self.wakes(t) {
                w.entry(woken).or_default().insert(publisher);
            }
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    fn agent_name(i: usize) -> String {
        ProcessId::Agent(i).to_string()
    }
    fn plant_name(i: usize) -> String {
        ProcessId::Plant(i).to_string()
    }

    fn path3() -> CommGraph {
        // 1 - 2 - 3, UAV 1 sees the leader.
        CommGraph::new(3, &[[1, 2], [2, 3]], &[1]).expect("a valid graph")
    }

    #[test]
    fn topic_names_are_the_service_names() {
        assert_eq!(Topic::State(3).to_string(), "state/3");
        assert_eq!(Topic::Shared(2).to_string(), "shared/2");
        assert_eq!(Topic::Command(1).to_string(), "command/1");
        assert_eq!(Topic::Telemetry(4).to_string(), "telemetry/4");
        assert_eq!(
            Topic::Ready(ProcessId::Agent(3)).to_string(),
            format!("ready/{}", agent_name(3))
        );
        assert_eq!(
            Topic::Ready(ProcessId::Plant(2)).to_string(),
            format!("ready/{}", plant_name(2))
        );
        assert_eq!(Topic::Control.to_string(), "control");
        assert_eq!(Topic::Reference.to_string(), "reference");
    }

    #[test]
    fn the_graph_decides_who_reads_shared_data_and_the_reference() {
        let g = path3();
        let w = Wiring::new(&g);
        let agent = |i| Node::Role(ProcessId::Agent(i));
        assert_eq!(w.wakes(Topic::Shared(2)), [agent(1), agent(3)]);
        assert_eq!(w.wakes(Topic::Shared(1)), [agent(2)]);
        assert_eq!(w.readers(Topic::Shared(1)), [agent(2), Node::Orchestrator]);
        assert_eq!(w.readers(Topic::Reference), [agent(1), Node::Orchestrator]);
        assert_eq!(w.readers(Topic::Control).len(), 7, "all 2N + 1 roles");
        assert!(w.readers(Topic::Telemetry(3)) == [Node::Orchestrator]);
    }

    #[test]
    fn a_role_awaits_only_topics_that_wake_it_each_once() {
        let g = path3();
        let w = Wiring::new(&g);
        for p in ProcessId::all(3) {
            let awaited: Vec<Topic> = w.awaited(p).concat();
            for t in &awaited {
                assert!(w.wakes(*t).contains(&Node::Role(p)), "{p} awaits {t}");
            }
            let distinct: BTreeSet<String> = awaited.iter().map(Topic::to_string).collect();
            assert_eq!(distinct.len(), awaited.len(), "{p}");
        }
        assert_eq!(
            w.awaited(ProcessId::Agent(1)),
            [
                vec![Topic::State(1), Topic::Reference],
                vec![Topic::Shared(2)],
                vec![Topic::Control]
            ]
        );
        assert_eq!(
            w.awaited(ProcessId::Agent(2))[InputGroup::Neighbours as usize],
            [Topic::Shared(1), Topic::Shared(3)]
        );
        let leader = w.awaited(ProcessId::Leader);
        assert!(leader[InputGroup::Own as usize].is_empty(), "no traffic");
    }

    #[test]
    fn wakers_are_the_distinct_publishers_that_wake_a_node() {
        let g = path3();
        let w = Wiring::new(&g);
        let agent = |i| Node::Role(ProcessId::Agent(i));
        // Agent 2: the orchestrator (grants), its plant (state), agents 1 and 3 (shared).
        let wakers = w.wakers();
        let of = |node: Node| wakers[&node].iter().copied().collect::<Vec<_>>();
        assert_eq!(
            of(agent(2)),
            [
                Node::Orchestrator,
                Node::Role(ProcessId::Plant(2)),
                agent(1),
                agent(3)
            ]
        );
        // Agent 1 also hears the leader.
        assert_eq!(of(agent(1)).len(), 4);
        assert_eq!(of(Node::Orchestrator).len(), 7, "every role");
        assert_eq!(of(Node::Role(ProcessId::Leader)), [Node::Orchestrator]);
    }

    #[test]
    fn process_ids_round_trip_and_reject_bad_specs() {
        for (spec, id) in [
            ("leader", ProcessId::Leader),
            ("agent:3", ProcessId::Agent(3)),
            ("plant:12", ProcessId::Plant(12)),
        ] {
            assert_eq!(spec.parse::<ProcessId>().unwrap(), id);
        }
        assert_eq!(ProcessId::Agent(3).to_string(), "agent-3");
        for bad in ["agent:0", "plant", "agent:x", "boss:1"] {
            assert!(bad.parse::<ProcessId>().is_err(), "{bad}");
        }
        let (id, f) = parse_targeted_fault("kill:agent:3@500").unwrap();
        assert_eq!((id, f.tick), (ProcessId::Agent(3), 500));
        assert!(parse_targeted_fault("kill:agent:3").is_err());
        assert_eq!(ProcessId::all(2).len(), 5);
    }
}
