//! One wiring for a run: which topics exist, who publishes each, who reads it and whom a send
//! wakes, derived once from the communication graph.
//!
//! The role processes open their outlets and inlets from it, the orchestrator its own, and
//! [`crate::lockstep::run_limits`] sizes every service and inbox from it, so that the three
//! can never disagree (the graph's edges decide the `shared/j` readers of every agent, and
//! the leader links who reads `reference`).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use crate::CommGraph;
use crate::lockstep::ProcessId;

/// A node of the run: the orchestrator or one role process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Node {
    Orchestrator,
    Role(ProcessId),
}

impl fmt::Display for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Node::Orchestrator => f.write_str(crate::lockstep::ORCHESTRATOR),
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
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Topic::Control => f.write_str(crate::lockstep::CONTROL),
            Topic::Ready(p) => write!(f, "ready/{p}"),
            Topic::Reference => f.write_str(crate::lockstep::REFERENCE),
            Topic::State(i) => write!(f, "state/{i}"),
            Topic::Shared(i) => write!(f, "shared/{i}"),
            Topic::Command(i) => write!(f, "command/{i}"),
            Topic::Telemetry(i) => write!(f, "telemetry/{i}"),
        }
    }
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

    fn uavs(&self) -> usize {
        self.graph.len()
    }

    /// The agents (1-based) that see the leader.
    fn leader_linked(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.uavs())
            .filter(|&i| self.graph.sees_leader(i))
            .map(|i| i + 1)
    }

    /// The neighbours (1-based, sorted) of UAV `i` (1-based).
    fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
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
        t
    }

    /// Who publishes `topic`.
    pub fn publisher(&self, topic: Topic) -> Node {
        match topic {
            Topic::Control => Node::Orchestrator,
            Topic::Ready(p) => Node::Role(p),
            Topic::Reference => Node::Role(ProcessId::Leader),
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
            Topic::Reference => self
                .leader_linked()
                .map(agent)
                .chain([Node::Orchestrator])
                .collect(),
            Topic::State(i) => vec![agent(i), Node::Orchestrator],
            // The orchestrator reads shared data only to name a stall, so it is not woken.
            Topic::Shared(i) => self.neighbours(i).map(agent).collect(),
            Topic::Command(i) => vec![Node::Role(ProcessId::Plant(i)), Node::Orchestrator],
            // Sent just before the command, which wakes the orchestrator for both.
            Topic::Telemetry(_) => Vec::new(),
        }
    }

    /// Who reads `topic`: everyone it wakes, and the orchestrator, which reads every topic but
    /// its own.
    pub fn readers(&self, topic: Topic) -> Vec<Node> {
        let mut r = self.wakes(topic);
        if topic != Topic::Control && !r.contains(&Node::Orchestrator) {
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
    use crate::lockstep::{agent_name, plant_name};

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
}
