//! What an agent receives over its links when the scenario has `[links]`: its neighbours' and
//! the leader's messages as the link models ([`LinkModels`]) deliver them, late or never,
//! from the messages the transport brought at their own tick.

use std::collections::VecDeque;

use quadswarm::config::MissingPolicy;
use quadswarm::links::LinkModels;
use quadswarm::messages::{Reference, SharedData};
use serde::{Deserialize, Serialize};

use crate::AgentInputs;

/// The receiving side of agent `me`'s links.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinkReceiver {
    models: LinkModels,
    /// 0-based ids: this agent, and its neighbours in the order of its inputs.
    me: usize,
    neighbours: Vec<usize>,
    /// The messages of the last `max_delay + 1` ticks, oldest first: per neighbour, the
    /// leader's, and this vehicle's own positions (for the range at each send).
    sent: Vec<VecDeque<SharedData>>,
    leader_sent: VecDeque<Reference>,
    own: VecDeque<[f64; 3]>,
    /// The freshest message received so far, per neighbour and from the leader.
    freshest: Vec<Option<SharedData>>,
    leader_freshest: Option<Reference>,
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|l| (a[l] - b[l]).powi(2)).sum::<f64>().sqrt()
}

fn keep<T>(q: &mut VecDeque<T>, x: T, len: usize) {
    q.push_back(x);
    while q.len() > len {
        q.pop_front();
    }
}

impl LinkReceiver {
    pub fn new(models: LinkModels, me: usize, neighbours: Vec<usize>) -> Self {
        let n = neighbours.len();
        Self {
            models,
            me,
            neighbours,
            sent: vec![VecDeque::new(); n],
            leader_sent: VecDeque::new(),
            own: VecDeque::new(),
            freshest: vec![None; n],
            leader_freshest: None,
        }
    }

    /// Tick `k`: takes the messages sent in it (`inp`, every neighbour's and the leader's),
    /// and puts into `out` the neighbours' messages the agent has received, in input order:
    /// with [`MissingPolicy::Hold`] each neighbour's freshest so far, with
    /// [`MissingPolicy::Drop`] only those of which a new one arrived in this tick. Returns the
    /// leader's reference received the same way (`None`: none yet, or none new).
    pub fn deliver(
        &mut self,
        k: u64,
        inp: &AgentInputs,
        out: &mut Vec<SharedData>,
    ) -> Option<Reference> {
        let len = self.models.max_delay() as usize + 1;
        keep(&mut self.own, inp.own.position, len);
        let hold = self.models.missing == MissingPolicy::Hold;
        out.clear();
        for (slot, msg) in inp
            .neighbours
            .iter()
            .enumerate()
            .take(self.neighbours.len())
        {
            keep(&mut self.sent[slot], *msg, len);
            let j = self.neighbours[slot];
            // The newest message sent that has arrived by now.
            let newest = self.sent[slot]
                .iter()
                .rev()
                .zip(self.own.iter().rev())
                .find(|(m, own)| {
                    let d = distance(m.position, **own);
                    self.models
                        .arrival(j, self.me, m.tick, d)
                        .is_some_and(|at| at <= k)
                })
                .map(|(m, _)| *m);
            let new = newest.filter(|n| self.freshest[slot].is_none_or(|f| n.tick > f.tick));
            if new.is_some() {
                self.freshest[slot] = new;
            }
            let received = if hold { self.freshest[slot] } else { new };
            out.extend(received);
        }
        let r = inp.leader?;
        keep(&mut self.leader_sent, *r, len);
        let newest = self
            .leader_sent
            .iter()
            .rev()
            .find(|m| {
                self.models
                    .leader_arrival(self.me, m.tick)
                    .is_some_and(|at| at <= k)
            })
            .copied();
        let new = newest.filter(|n| self.leader_freshest.is_none_or(|f| n.tick > f.tick));
        if new.is_some() {
            self.leader_freshest = new;
        }
        if hold { self.leader_freshest } else { new }
    }
}
