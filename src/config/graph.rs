use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};
use crate::graph::{CommGraph, GraphError};

/// The communication graph of section 2.1: who talks to whom, and who sees the leader.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSection {
    /// Number of UAVs; ids are `1..=uavs`.
    pub uavs: usize,
    /// Undirected edges `[i, j]` between UAV ids.
    pub edges: Vec<[usize; 2]>,
    /// UAV ids that receive the leader's reference (`d_i = 1`).
    pub leader: Vec<usize>,
    /// Free text: where the topology comes from.
    #[serde(default)]
    pub note: String,
}

impl GraphSection {
    /// The swarm size, which every per-UAV list is checked against. The edges and leader links
    /// are checked by [`GraphSection::comm_graph`], once the rest of the file is known good.
    pub(super) fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        if self.uavs == 0 {
            return Err(v.invalid(field!(self.uavs).0, "must be at least 1"));
        }
        Ok(())
    }

    /// The graph with Lemma 1's preconditions checked; a refusal names the key it is about
    /// (the graph as a whole when it is disconnected or has no leader link).
    pub(super) fn comm_graph(&self, v: &Validator) -> Result<CommGraph, ConfigError> {
        CommGraph::new(self.uavs, &self.edges, &self.leader).map_err(|e| {
            let reason = e.to_string();
            match e {
                GraphError::NoUavs => v.invalid(field!(self.uavs).0, reason),
                GraphError::LeaderIdOutOfRange { .. } | GraphError::DuplicateLeader { .. } => {
                    v.invalid(field!(self.leader).0, reason)
                }
                GraphError::NoLeaderLink | GraphError::Unreachable { .. } => v.invalid_here(reason),
                GraphError::EdgeIdOutOfRange { .. }
                | GraphError::SelfLoop { .. }
                | GraphError::DuplicateEdge { .. } => v.invalid(field!(self.edges).0, reason),
            }
        })
    }
}
