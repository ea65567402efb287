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

    /// Per neighbour (0-based id), the tick its newest message received was sent at (`None`:
    /// none yet); and the leader's (`None` also without a leader link).
    pub fn newest_received(&self) -> (Vec<(usize, Option<u64>)>, Option<u64>) {
        let neighbours = self
            .neighbours
            .iter()
            .zip(&self.freshest)
            .map(|(&j, m)| (j, m.map(|m| m.tick)))
            .collect();
        (neighbours, self.leader_freshest.map(|r| r.tick))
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
            .zip(self.own.iter().rev())
            .find(|(m, own)| {
                self.models
                    .leader_arrival(self.me, m.tick, distance(m.n, **own))
                    .is_some_and(|at| at <= k)
            })
            .map(|(m, _)| *m);
        let new = newest.filter(|n| self.leader_freshest.is_none_or(|f| n.tick > f.tick));
        if new.is_some() {
            self.leader_freshest = new;
        }
        if hold { self.leader_freshest } else { new }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::config::{Delay, LinksSection};
    use quadswarm::messages::PlantState;

    fn receiver(spec: LinksSection) -> LinkReceiver {
        let models =
            LinkModels::new(&spec, &[[1, 2], [1, 3]], &[1], 0.001, 10_000).expect("active");
        LinkReceiver::new(models, 0, vec![1, 2])
    }

    /// Ticks of the messages delivered at each tick `0..ticks`, per neighbour, and of the
    /// leader's.
    fn delivered(rx: &mut LinkReceiver, ticks: u64) -> Vec<(Vec<u64>, Option<u64>)> {
        let mut out = Vec::new();
        (0..ticks)
            .map(|k| {
                let own = PlantState {
                    tick: k,
                    uav: 1,
                    ..Default::default()
                };
                let sent: Vec<SharedData> = [2, 3]
                    .map(|uav| SharedData {
                        tick: k,
                        uav,
                        ..Default::default()
                    })
                    .to_vec();
                let reference = Reference {
                    tick: k,
                    ..Default::default()
                };
                let inp = AgentInputs {
                    own: &own,
                    neighbours: &sent,
                    leader: Some(&reference),
                };
                let leader = rx.deliver(k, &inp, &mut out);
                (out.iter().map(|s| s.tick).collect(), leader.map(|r| r.tick))
            })
            .collect()
    }

    /// The longest delay is the edge of what a receiver keeps (`max_delay + 1` ticks of
    /// messages): each message arrives exactly that late, none earlier, none lost.
    #[test]
    fn a_message_delayed_by_the_longest_delay_arrives_exactly_then() {
        let mut rx = receiver(LinksSection {
            delay: Delay::Fixed(7),
            leader: quadswarm::config::LeaderLinks {
                delay: Delay::Fixed(3),
                ..Default::default()
            },
            ..Default::default()
        });
        for (k, (neighbours, leader)) in delivered(&mut rx, 50).into_iter().enumerate() {
            let k = k as u64;
            let expected: Vec<u64> = if k >= 7 { vec![k - 7; 2] } else { vec![] };
            assert_eq!(neighbours, expected, "tick {k}");
            assert_eq!(leader, k.checked_sub(3), "tick {k}");
        }
    }

    /// Holding: a lost message leaves the freshest received in place; dropping: the
    /// neighbour is left out of the ticks without a new one.
    #[test]
    fn a_lost_message_is_held_or_left_out_as_the_policy_says() {
        let spec = LinksSection {
            drop: 0.4,
            seed: 9,
            ..Default::default()
        };
        let held = delivered(&mut receiver(spec.clone()), 400);
        let dropped = delivered(
            &mut receiver(LinksSection {
                missing: MissingPolicy::Drop,
                ..spec
            }),
            400,
        );
        let mut gaps = 0;
        for (k, ((h, _), (d, _))) in held.iter().zip(&dropped).enumerate() {
            let k = k as u64;
            // What was dropped is what arrived this tick; holding adds older messages.
            assert!(d.iter().all(|&m| m == k), "tick {k}: {d:?}");
            assert!(
                h.len() >= d.len() && h.iter().all(|&m| m <= k),
                "tick {k}: {h:?}"
            );
            gaps += h.iter().filter(|&&m| m < k).count();
        }
        assert!(gaps > 100, "only {gaps} held messages at 40 % loss");
    }
}
