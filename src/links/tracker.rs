//! The state of every link tick by tick, as the receivers see it: for the recording, the 3-D
//! view and the figures, which show what the link models did to a run.
//!
//! It follows each message forward (where it is sent, [`LinkModels::arrival`] says when it
//! arrives), so a tick costs one draw per link, whatever the delay. The agents' link receivers
//! search their buffers backward instead; both give, per link and tick, the newest message
//! sent that has arrived, and a test holds them to the same ticks.

use super::LinkModels;
use crate::graph::CommGraph;

/// One directed link: UAV `to` hears UAV `from` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DirectedLink {
    pub from: usize,
    pub to: usize,
}

/// Every link's state at one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkState {
    pub tick: u64,
    /// Per edge of [`LinkTracker::edges`]: whether it carries a message sent now (switching,
    /// and the range at the two vehicles' true positions); drops are per message, in `age`.
    pub up: Vec<bool>,
    /// Per link of [`LinkTracker::links`]: ticks since the newest message the receiver has
    /// was sent (`None`: none has arrived yet).
    pub age: Vec<Option<u64>>,
    /// Per UAV of [`LinkTracker::leader_links`]: the same for the leader's reference.
    pub leader_age: Vec<Option<u64>>,
    /// Per UAV of [`LinkTracker::leader_links`]: whether its leader link carries a reference
    /// sent now (switching, and the range to the leader's position).
    pub leader_up: Vec<bool>,
}

/// Follows every message of a run through the link models.
#[derive(Debug, Clone)]
pub struct LinkTracker {
    models: LinkModels,
    edges: Vec<(usize, usize)>,
    links: Vec<DirectedLink>,
    leader_links: Vec<usize>,
    /// Per link, per arrival tick modulo `max_delay + 1`: the newest send tick arriving then.
    pending: Vec<Vec<Option<u64>>>,
    leader_pending: Vec<Vec<Option<u64>>>,
    newest: Vec<Option<u64>>,
    leader_newest: Vec<Option<u64>>,
    state: LinkState,
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|l| (a[l] - b[l]).powi(2)).sum::<f64>().sqrt()
}

/// Keeps the newer of a pending send tick and `sent`.
fn note(slot: &mut Option<u64>, sent: u64) {
    if slot.is_none_or(|s| sent > s) {
        *slot = Some(sent);
    }
}

impl LinkTracker {
    pub fn new(models: LinkModels, graph: &CommGraph) -> Self {
        let n = graph.len();
        let edges: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| {
                graph
                    .neighbours(i)
                    .iter()
                    .filter(move |&&j| j > i)
                    .map(move |&j| (i, j))
            })
            .collect();
        let links: Vec<DirectedLink> = (0..n)
            .flat_map(|to| {
                graph
                    .neighbours(to)
                    .iter()
                    .map(move |&from| DirectedLink { from, to })
            })
            .collect();
        let leader_links: Vec<usize> = (0..n).filter(|&i| graph.sees_leader(i)).collect();
        let slots = models.max_delay() as usize + 1;
        Self {
            pending: vec![vec![None; slots]; links.len()],
            leader_pending: vec![vec![None; slots]; leader_links.len()],
            newest: vec![None; links.len()],
            leader_newest: vec![None; leader_links.len()],
            state: LinkState {
                tick: 0,
                up: vec![true; edges.len()],
                age: vec![None; links.len()],
                leader_age: vec![None; leader_links.len()],
                leader_up: vec![true; leader_links.len()],
            },
            models,
            edges,
            links,
            leader_links,
        }
    }

    /// The undirected edges, smaller id first, in the order of [`LinkState::up`].
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// The directed links, by receiver then in its neighbours' order (as its inputs).
    pub fn links(&self) -> &[DirectedLink] {
        &self.links
    }

    /// The state after the last [`LinkTracker::step`].
    pub fn state(&self) -> &LinkState {
        &self.state
    }

    /// The UAVs that see the leader.
    pub fn leader_links(&self) -> &[usize] {
        &self.leader_links
    }

    /// Tick `k`, every UAV's true position then (`positions[i]` for UAV `i + 1`) and the
    /// leader's (`n`): sends this tick's messages, delivers those arriving now, and returns the
    /// state. Ticks must come in order, every one.
    pub fn step(&mut self, k: u64, positions: &[[f64; 3]], leader: [f64; 3]) -> &LinkState {
        let slots = self.models.max_delay() + 1;
        let slot = (k % slots) as usize;
        for (l, link) in self.links.iter().enumerate() {
            let d = distance(positions[link.from], positions[link.to]);
            if let Some(at) = self.models.arrival(link.from, link.to, k, d) {
                note(&mut self.pending[l][(at % slots) as usize], k);
            }
            if let Some(sent) = self.pending[l][slot].take() {
                note(&mut self.newest[l], sent);
            }
            self.state.age[l] = self.newest[l].map(|s| k - s);
        }
        for (l, &to) in self.leader_links.iter().enumerate() {
            let d = distance(positions[to], leader);
            if let Some(at) = self.models.leader_arrival(to, k, d) {
                note(&mut self.leader_pending[l][(at % slots) as usize], k);
            }
            if let Some(sent) = self.leader_pending[l][slot].take() {
                note(&mut self.leader_newest[l], sent);
            }
            self.state.leader_age[l] = self.leader_newest[l].map(|s| k - s);
            self.state.leader_up[l] =
                self.models.leader_up(to, k) && self.models.leader_range().is_none_or(|r| d < r);
        }
        for (e, &(a, b)) in self.edges.iter().enumerate() {
            let in_range = self
                .models
                .range_of(a, b)
                .is_none_or(|r| distance(positions[a], positions[b]) < r);
            self.state.up[e] = self.models.edge_up(a, b, k) && in_range;
        }
        self.state.tick = k;
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Delay, LinksSection, RandomSwitching};

    const RING: [[usize; 2]; 4] = [[1, 2], [2, 3], [3, 4], [4, 1]];

    fn tracker(spec: LinksSection) -> LinkTracker {
        let graph = CommGraph::new(4, &RING, &[1]).expect("a ring");
        let models = LinkModels::new(&spec, &RING, &[1], 0.001, 20_000).expect("active");
        LinkTracker::new(models, &graph)
    }

    #[test]
    fn a_fixed_delay_is_the_age_of_every_link_once_its_first_message_arrived() {
        let mut t = tracker(LinksSection {
            delay: Delay::Fixed(7),
            leader: crate::config::LeaderLinks {
                delay: Delay::Fixed(3),
                ..Default::default()
            },
            ..Default::default()
        });
        assert_eq!(t.links().len(), 8);
        let at = [[0.0; 3]; 4];
        for k in 0..100 {
            let s = t.step(k, &at, [0.0; 3]);
            let expected = (k >= 7).then_some(7);
            assert!(s.age.iter().all(|&a| a == expected), "tick {k}: {s:?}");
            assert_eq!(s.leader_age, [(k >= 3).then_some(3)], "tick {k}");
            assert!(s.up.iter().all(|&u| u));
        }
    }

    #[test]
    fn the_age_follows_the_newest_arrival_under_drops_and_random_delays() {
        let spec = LinksSection {
            seed: 9,
            drop: 0.3,
            delay: Delay::Uniform { min: 0, max: 12 },
            ..Default::default()
        };
        let mut t = tracker(spec.clone());
        let models = LinkModels::new(&spec, &RING, &[1], 0.001, 20_000).expect("active");
        let at = [[0.0; 3]; 4];
        for k in 0..5000 {
            let s = t.step(k, &at, [0.0; 3]).clone();
            for (l, link) in t.links().iter().enumerate() {
                // Independently: the newest send tick s <= k whose arrival is at most k.
                let newest = (0..=k).rev().take(13).find(|&sent| {
                    models
                        .arrival(link.from, link.to, sent, 0.0)
                        .is_some_and(|a| a <= k)
                });
                match newest {
                    Some(sent) => assert_eq!(s.age[l], Some(k - sent), "tick {k} link {l}"),
                    // Nothing in the window: the age only grows from the tick before.
                    None if k > 0 => assert!(s.age[l].is_none_or(|a| a > 12), "tick {k}"),
                    None => assert_eq!(s.age[l], None),
                }
            }
        }
    }

    #[test]
    fn an_edge_is_down_when_switched_off_or_out_of_range() {
        let mut t = tracker(LinksSection {
            range: Some(5.0),
            switching: Some(RandomSwitching {
                dwell: [0.5, 1.0],
                until: None,
            }),
            leader: crate::config::LeaderLinks {
                range: Some(3.0),
                switching: Some(RandomSwitching {
                    dwell: [0.2, 0.4],
                    until: None,
                }),
                ..Default::default()
            },
            ..Default::default()
        });
        let near = [[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let mut far = near;
        far[2] = [100.0, 0.0, 0.0];
        let models = t.models.clone();
        let mut downs = 0;
        let mut leader_downs = 0;
        for k in 0..20_000 {
            let positions = if k % 2 == 0 { near } else { far };
            // UAV 1, the one that sees the leader, is 2 m from it, and 4 m every third tick.
            let leader = [0.0, if k % 3 == 0 { 4.0 } else { 2.0 }, 0.0];
            let s = t.step(k, &positions, leader).clone();
            for (e, &(a, b)) in t.edges().iter().enumerate() {
                let out = k % 2 == 1 && (a == 2 || b == 2);
                assert_eq!(s.up[e], models.edge_up(a, b, k) && !out, "tick {k} {a}-{b}");
                downs += usize::from(!s.up[e]);
            }
            let up = models.leader_up(0, k) && k % 3 != 0;
            assert_eq!(s.leader_up, [up], "tick {k}: the leader link");
            leader_downs += usize::from(!up);
            // A reference sent while the link was down never arrives.
            if !up {
                assert_eq!(models.leader_arrival(0, k, leader[1]), None, "tick {k}");
            }
        }
        assert!(downs > 20_000, "{downs} edge-ticks down");
        assert!(
            leader_downs > 8_000,
            "{leader_downs} leader-link ticks down"
        );
    }
}
