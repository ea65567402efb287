//! The link models of `[links]`: whether and when each message between two vehicles (and from
//! the leader) arrives. A pure function of the scenario's link seed, the edge, the tick the
//! message was sent at and the distance between the two vehicles then, so that every runtime
//! (and every process of a run) computes the same links, hence the same bits.
//!
//! The transport still carries every message at its own tick: the receiving agent keeps the
//! messages of the last [`LinkModels::max_delay`] ticks and lets the model decide which it has
//! received (`quadswarm_agent`'s link receiver). So the lockstep and its bound are unchanged by
//! links; a receiver holds `max_delay + 1` messages per neighbour.

mod tracker;

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use crate::config::{Burst, Delay, LinksSection, MissingPolicy, PathLoss, RandomSwitching};
use crate::graph::CommGraph;

pub use tracker::{DirectedLink, LinkState, LinkTracker};

/// One link's delay (ticks, drawn uniformly in `[min, max]`), drops, range, path loss and
/// bursts. Its own plain form, not the file's [`Delay`], so that a keyframe (postcard) can
/// hold it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Model {
    delay: [u64; 2],
    drop: f64,
    range: Option<f64>,
    path_loss: Option<PathLoss>,
    burst: Option<Burst>,
}

fn delay_ticks(d: Delay) -> [u64; 2] {
    match d {
        Delay::Fixed(k) => [k.max(0) as u64; 2],
        Delay::Uniform { min, max } => [min.max(0) as u64, max.max(0) as u64],
    }
}

/// What a draw is for: each kind has its own stream.
#[derive(Clone, Copy)]
enum Draw {
    Drop = 1,
    Delay = 2,
    Dwell = 3,
    PathLoss = 4,
    BurstDwell = 5,
    BurstLoss = 6,
}

/// The sender id of the leader's links in the draws.
const LEADER: u64 = u64::MAX;

/// Every link of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkModels {
    seed: u64,
    neighbours: Model,
    leader: Model,
    /// Per edge (0-based, smaller id first) that overrides the above.
    edges: BTreeMap<(usize, usize), Model>,
    /// The schedule's steps (before the first, every edge and leader link carries).
    schedule: Vec<Step>,
    /// Random switching: per edge, the ticks at which it goes down, up, down, ... in turn.
    toggles: BTreeMap<(usize, usize), Vec<u64>>,
    /// The same per leader link (0-based UAV).
    leader_toggles: BTreeMap<usize, Vec<u64>>,
    /// Bursts: per directed link (sender, receiver; the leader is [`LEADER`]), the ticks at
    /// which its channel turns bad, good, bad, ... in turn.
    bursts: BTreeMap<(u64, u64), Vec<u64>>,
    pub missing: MissingPolicy,
    /// With [`MissingPolicy::Drop`]: how long (ticks, beyond the longest delay) a message is
    /// still held (`links.hold_for`).
    pub hold_for: Option<u64>,
    max_delay: u64,
}

/// A step of a schedule: from tick `from` on, the edges that carry, and the UAVs whose leader
/// link carries (`None`: all).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Step {
    from: u64,
    edges: BTreeSet<(usize, usize)>,
    leader: Option<BTreeSet<usize>>,
}

/// A stretch of ticks in which one UAV has no path of up edges to the leader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CutOff {
    /// The UAV (0-based).
    pub uav: usize,
    /// The first tick of the stretch, and its length.
    pub from: u64,
    pub ticks: u64,
}

/// A uniform draw in `[0, 1)` from the key (SplitMix64 over the key's words): portable and the
/// same on every machine.
fn uniform(seed: u64, kind: Draw, a: u64, b: u64, n: u64) -> f64 {
    let mut x = seed;
    for w in [kind as u64, a, b, n] {
        x = x.wrapping_add(w).wrapping_add(0x9E37_79B9_7F4A_7C15);
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
    }
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// The ticks at which the Gilbert-Elliott channel of the directed link `from -> to` turns
/// bad, good, bad, ... over a run of `ticks` of `dt` s: each stay geometric, of mean `b.good`
/// or `b.bad` (s), drawn in turn; the channel starts good.
fn burst_toggles(seed: u64, b: &Burst, dt: f64, ticks: u64, from: u64, to: u64) -> Vec<u64> {
    let mut at = Vec::new();
    let mut k = 0u64;
    for n in 0.. {
        let mean = if n % 2 == 0 { b.good } else { b.bad };
        // The chance per tick of leaving the state: a stay of `l` ticks has probability
        // `(1 - p)^(l - 1) p`, of mean `1 / p` ticks.
        let p = (dt / mean).min(1.0);
        let u = uniform(seed, Draw::BurstDwell, from, to, n);
        let stay = if p >= 1.0 {
            1
        } else {
            1 + ((1.0 - u).ln() / (1.0 - p).ln()).floor() as u64
        };
        k = k.saturating_add(stay);
        if k >= ticks {
            break;
        }
        at.push(k);
    }
    at
}

fn edge(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

impl LinkModels {
    /// The links of `[links]` for a graph of 1-based `edges` and `leaders` (the UAVs that see
    /// the leader), ticks of `dt` s, a run of `ticks`; `None` when the section changes nothing.
    pub fn new(
        spec: &LinksSection,
        edges: &[[usize; 2]],
        leaders: &[usize],
        dt: f64,
        ticks: u64,
    ) -> Option<Self> {
        if !spec.is_active() {
            return None;
        }
        let zero = |e: [usize; 2]| edge(e[0] - 1, e[1] - 1);
        let neighbours = Model {
            delay: delay_ticks(spec.delay),
            drop: spec.drop,
            range: spec.range,
            path_loss: spec.path_loss,
            burst: spec.burst,
        };
        let overrides = spec
            .edge
            .iter()
            .map(|o| {
                let m = Model {
                    delay: o.delay.map_or(neighbours.delay, delay_ticks),
                    drop: o.drop.unwrap_or(neighbours.drop),
                    range: o.range.or(neighbours.range),
                    ..neighbours
                };
                (zero(o.between), m)
            })
            .collect::<BTreeMap<_, _>>();
        let tick_of = |t: f64| (t / dt).round() as u64;
        let schedule = spec
            .schedule
            .iter()
            .map(|s| Step {
                from: tick_of(s.at),
                edges: s.edges.iter().map(|&e| zero(e)).collect(),
                leader: s
                    .leader
                    .as_ref()
                    .map(|ids| ids.iter().map(|&i| i - 1).collect()),
            })
            .collect();
        // The ticks at which a link goes down, up, down, ... for dwell times drawn in turn; a
        // link down when the switching stops (`until`) comes up then.
        let toggles_of = |s: &RandomSwitching, a: u64, b: u64| {
            let dwell = s.dwell;
            let end = s.until.map_or(ticks, |u| tick_of(u).min(ticks));
            let mut at = Vec::new();
            let mut t = 0.0;
            for n in 0.. {
                let u = uniform(spec.seed, Draw::Dwell, a, b, n);
                t += dwell[0] + (dwell[1] - dwell[0]) * u;
                let k = tick_of(t);
                if k >= end {
                    break;
                }
                at.push(k);
            }
            if at.len() % 2 == 1 && end < ticks {
                at.push(end);
            }
            at
        };
        let toggles = spec.switching.as_ref().map_or_else(BTreeMap::new, |s| {
            edges
                .iter()
                .map(|&e| {
                    let key = zero(e);
                    (key, toggles_of(s, key.0 as u64, key.1 as u64))
                })
                .collect()
        });
        let leader_toggles = spec
            .leader
            .switching
            .as_ref()
            .map_or_else(BTreeMap::new, |s| {
                leaders
                    .iter()
                    .map(|&i| (i - 1, toggles_of(s, LEADER, (i - 1) as u64)))
                    .collect()
            });
        let mut bursts = BTreeMap::new();
        if let Some(b) = &spec.burst {
            for &[i, j] in edges {
                let (a, c) = ((i - 1) as u64, (j - 1) as u64);
                for (from, to) in [(a, c), (c, a)] {
                    bursts.insert((from, to), burst_toggles(spec.seed, b, dt, ticks, from, to));
                }
            }
        }
        if let Some(b) = &spec.leader.burst {
            for &i in leaders {
                let to = (i - 1) as u64;
                bursts.insert(
                    (LEADER, to),
                    burst_toggles(spec.seed, b, dt, ticks, LEADER, to),
                );
            }
        }
        let max_delay = std::iter::once(spec.delay.max())
            .chain(std::iter::once(spec.leader.delay.max()))
            .chain(overrides.values().map(|m| m.delay[1]))
            .max()
            .unwrap_or(0);
        Some(Self {
            seed: spec.seed,
            neighbours,
            leader: Model {
                delay: delay_ticks(spec.leader.delay),
                drop: spec.leader.drop,
                range: spec.leader.range,
                path_loss: spec.leader.path_loss,
                burst: spec.leader.burst,
            },
            edges: overrides,
            schedule,
            toggles,
            leader_toggles,
            bursts,
            missing: spec.missing,
            hold_for: spec.hold_for.map(tick_of),
            max_delay,
        })
    }

    /// The longest delay of any link (ticks): how many ticks of messages a receiver keeps.
    pub fn max_delay(&self) -> u64 {
        self.max_delay
    }

    /// Whether the edge between UAVs `a` and `b` (0-based) carries at tick `k` (switching).
    pub fn edge_up(&self, a: usize, b: usize, k: u64) -> bool {
        let key = edge(a, b);
        let scheduled = self.schedule_at(k).is_none_or(|s| s.edges.contains(&key));
        scheduled && Self::not_toggled(self.toggles.get(&key), k)
    }

    /// Whether UAV `i`'s (0-based) leader link carries at tick `k` (switching).
    pub fn leader_up(&self, i: usize, k: u64) -> bool {
        let scheduled = self
            .schedule_at(k)
            .and_then(|s| s.leader.as_ref())
            .is_none_or(|set| set.contains(&i));
        scheduled && Self::not_toggled(self.leader_toggles.get(&i), k)
    }

    /// The leader links' range (m), if they have one.
    pub fn leader_range(&self) -> Option<f64> {
        self.leader.range
    }

    fn schedule_at(&self, k: u64) -> Option<&Step> {
        self.schedule.iter().rev().find(|s| s.from <= k)
    }

    /// Up at tick `k` after toggling at `at` (down, up, down, ...); up without toggles.
    fn not_toggled(at: Option<&Vec<u64>>, k: u64) -> bool {
        at.is_none_or(|at| at.partition_point(|&t| t <= k).is_multiple_of(2))
    }

    /// The range (m) of the edge between UAVs `a` and `b`, if it has one.
    pub fn range_of(&self, a: usize, b: usize) -> Option<f64> {
        self.edges
            .get(&edge(a, b))
            .unwrap_or(&self.neighbours)
            .range
    }

    fn delay(&self, m: &Model, from: u64, to: u64, sent: u64) -> u64 {
        let [min, max] = m.delay;
        if min == max {
            return min;
        }
        let u = uniform(self.seed, Draw::Delay, from, to, sent);
        min + ((u * (max - min + 1) as f64) as u64).min(max - min)
    }

    fn dropped(&self, m: &Model, from: u64, to: u64, sent: u64) -> bool {
        m.drop > 0.0 && uniform(self.seed, Draw::Drop, from, to, sent) < m.drop
    }

    /// Whether the directed link `from -> to`'s burst channel is bad at tick `k`.
    pub fn in_burst(&self, from: u64, to: u64, k: u64) -> bool {
        !Self::not_toggled(self.bursts.get(&(from, to)), k)
    }

    /// Whether the radio loses the message: path loss at `distance` m, or the burst channel.
    fn lost_on_air(&self, m: &Model, from: u64, to: u64, sent: u64, distance: f64) -> bool {
        if let Some(pl) = &m.path_loss
            && uniform(self.seed, Draw::PathLoss, from, to, sent) < pl.loss(distance)
        {
            return true;
        }
        m.burst.is_some_and(|b| {
            let p = if self.in_burst(from, to, sent) {
                b.loss_bad
            } else {
                b.loss_good
            };
            p > 0.0 && uniform(self.seed, Draw::BurstLoss, from, to, sent) < p
        })
    }

    /// When the message UAV `from` sent UAV `to` (0-based) at tick `sent` arrives, the two
    /// `distance` m apart then; `None`: never (dropped, out of range, or the edge was down).
    pub fn arrival(&self, from: usize, to: usize, sent: u64, distance: f64) -> Option<u64> {
        if !self.edge_up(from, to, sent) {
            return None;
        }
        let m = self.edges.get(&edge(from, to)).unwrap_or(&self.neighbours);
        if m.range.is_some_and(|r| distance >= r) {
            return None;
        }
        let (a, b) = (from as u64, to as u64);
        if self.dropped(m, a, b, sent) || self.lost_on_air(m, a, b, sent, distance) {
            return None;
        }
        Some(sent + self.delay(m, a, b, sent))
    }

    /// The ticks from which on the switching may change which edges carry (schedule steps and
    /// random toggles), ascending, tick 0 first: between two of them the up edges are fixed.
    pub fn switch_ticks(&self) -> Vec<u64> {
        let mut at: BTreeSet<u64> = self.schedule.iter().map(|s| s.from).collect();
        at.extend(self.toggles.values().flatten());
        at.extend(self.leader_toggles.values().flatten());
        at.insert(0);
        at.into_iter().collect()
    }

    /// The longest time any UAV is cut off from the leader by switching over a run of `ticks`
    /// (the first of the longest, of [`LinkModels::cut_offs`]).
    pub fn longest_cut_off(&self, graph: &CommGraph, ticks: u64) -> Option<CutOff> {
        self.cut_offs(graph, ticks)
            .into_iter()
            .fold(None, |longest: Option<CutOff>, c| {
                if longest.is_none_or(|l| c.ticks > l.ticks) {
                    Some(c)
                } else {
                    longest
                }
            })
    }

    /// Every stretch over a run of `ticks` in which a UAV is cut off from the leader by
    /// switching: no path of up edges from it to a UAV that sees the leader (the ranges, which
    /// depend on where the vehicles fly, are not counted). Such a UAV hears nothing of where
    /// the leader goes, so it flies on its own estimate of the leader's motion until an edge
    /// returns. In the order they end; those the run's end cuts short last, by UAV.
    pub fn cut_offs(&self, graph: &CommGraph, ticks: u64) -> Vec<CutOff> {
        let n = graph.len();
        let mut since: Vec<Option<u64>> = vec![None; n];
        let mut stretches = Vec::new();
        for k in self.switch_ticks().into_iter().filter(|&k| k < ticks) {
            let reached = self.reaches_leader(graph, k);
            for i in 0..n {
                match (reached[i], since[i]) {
                    (false, None) => since[i] = Some(k),
                    (true, Some(from)) => {
                        stretches.push(CutOff {
                            uav: i,
                            from,
                            ticks: k - from,
                        });
                        since[i] = None;
                    }
                    _ => {}
                }
            }
        }
        for (i, from) in since.iter().enumerate() {
            if let Some(from) = *from {
                stretches.push(CutOff {
                    uav: i,
                    from,
                    ticks: ticks - from,
                });
            }
        }
        stretches
    }

    /// Per UAV, whether a path of edges up at tick `k` joins it to a UAV that sees the leader.
    fn reaches_leader(&self, graph: &CommGraph, k: u64) -> Vec<bool> {
        let n = graph.len();
        let mut reached: Vec<bool> = (0..n)
            .map(|i| graph.sees_leader(i) && self.leader_up(i, k))
            .collect();
        let mut queue: Vec<usize> = (0..n).filter(|&i| reached[i]).collect();
        while let Some(i) = queue.pop() {
            for &j in graph.neighbours(i) {
                if !reached[j] && self.edge_up(i, j, k) {
                    reached[j] = true;
                    queue.push(j);
                }
            }
        }
        reached
    }

    /// When the leader's reference of tick `sent` reaches UAV `to` (0-based), `distance` m from
    /// the leader's position then; `None`: never (dropped, out of range, or the link was down).
    pub fn leader_arrival(&self, to: usize, sent: u64, distance: f64) -> Option<u64> {
        if !self.leader_up(to, sent) || self.leader.range.is_some_and(|r| distance >= r) {
            return None;
        }
        let b = to as u64;
        if self.dropped(&self.leader, LEADER, b, sent)
            || self.lost_on_air(&self.leader, LEADER, b, sent, distance)
        {
            return None;
        }
        Some(sent + self.delay(&self.leader, LEADER, b, sent))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Burst, PathLoss, RandomSwitching, ScheduleStep};

    const EDGES: [[usize; 2]; 3] = [[1, 2], [2, 3], [3, 1]];

    /// The lengths (ticks) of the runs of equal states that a switch ends.
    fn dwells(states: &[bool]) -> Vec<usize> {
        let mut runs = Vec::new();
        let mut start = 0;
        for k in 1..states.len() {
            if states[k] != states[k - 1] {
                runs.push(k - start);
                start = k;
            }
        }
        runs
    }

    fn models(spec: LinksSection) -> LinkModels {
        LinkModels::new(&spec, &EDGES, &[1], 0.001, 100_000).expect("active")
    }

    #[test]
    fn no_section_is_no_model_and_the_draws_are_the_same_every_time() {
        assert!(LinkModels::new(&LinksSection::default(), &EDGES, &[1], 0.001, 10).is_none());
        let spec = LinksSection {
            seed: 3,
            drop: 0.3,
            delay: Delay::Uniform { min: 2, max: 9 },
            ..Default::default()
        };
        let (a, b) = (models(spec.clone()), models(spec));
        for m in 0..2000 {
            assert_eq!(a.arrival(0, 1, m, 0.0), b.arrival(0, 1, m, 0.0));
        }
        let other = models(LinksSection {
            seed: 4,
            drop: 0.3,
            ..Default::default()
        });
        assert!((0..200).any(|m| a.arrival(0, 1, m, 0.0).is_some() != other.arrival(0, 1, m, 0.0).is_some()));
    }

    #[test]
    fn drops_come_at_their_rate_and_delays_within_their_bounds() {
        let l = models(LinksSection {
            drop: 0.2,
            delay: Delay::Uniform { min: 3, max: 7 },
            ..Default::default()
        });
        let n = 50_000u64;
        let mut lost = 0;
        let mut seen = [0u32; 10];
        for m in 0..n {
            match l.arrival(1, 2, m, 0.0) {
                None => lost += 1,
                Some(at) => seen[(at - m) as usize] += 1,
            }
        }
        // Binomial: sd = sqrt(n p (1 - p)) ~ 89 messages; 5 sd either way.
        let expected = 0.2 * n as f64;
        assert!((lost as f64 - expected).abs() < 450.0, "{lost} lost of {n}");
        assert_eq!(l.max_delay(), 7);
        for (d, &count) in seen.iter().enumerate() {
            assert_eq!(count > 0, (3..=7).contains(&d), "delay {d}: {count}");
        }
        // Each direction draws on its own.
        assert!((0..500).any(|m| l.arrival(1, 2, m, 0.0) != l.arrival(2, 1, m, 0.0)));
        // A fixed delay and a range.
        let r = models(LinksSection {
            delay: Delay::Fixed(4),
            range: Some(5.0),
            ..Default::default()
        });
        assert_eq!(r.arrival(0, 2, 10, 4.9), Some(14));
        assert_eq!(r.arrival(0, 2, 10, 5.0), None);
    }

    #[test]
    fn random_switching_keeps_every_dwell_within_its_bounds() {
        let l = models(LinksSection {
            switching: Some(RandomSwitching {
                dwell: [1.0, 3.0],
                until: None,
            }),
            ..Default::default()
        });
        let states: Vec<bool> = (0..100_000).map(|k| l.edge_up(0, 1, k)).collect();
        assert!(states[0], "every edge starts up");
        let runs = dwells(&states);
        assert!(runs.len() >= 30, "{} switches in 100 s", runs.len());
        for r in &runs {
            assert!((999..=3001).contains(r), "a dwell of {r} ticks");
        }
        assert_eq!(
            l.edge_up(1, 0, 5000),
            l.edge_up(0, 1, 5000),
            "an edge, not a direction"
        );
        // Other edges switch at other times.
        assert!((0..100_000).any(|k| l.edge_up(0, 1, k) != l.edge_up(1, 2, k)));
    }

    #[test]
    fn random_switching_that_stops_leaves_every_edge_up_from_then_on() {
        let switching = |until| {
            models(LinksSection {
                switching: Some(RandomSwitching {
                    dwell: [1.0, 3.0],
                    until,
                }),
                ..Default::default()
            })
        };
        let (on, off) = (switching(None), switching(Some(40.0)));
        let edges = [(0, 1), (1, 2), (0, 2)];
        // The same draws up to 40 s, then every edge up for good.
        for &(a, b) in &edges {
            for k in (0..40_000).step_by(7) {
                assert_eq!(on.edge_up(a, b, k), off.edge_up(a, b, k), "tick {k}");
            }
            assert!((40_000..100_000).all(|k| off.edge_up(a, b, k)), "{a}-{b}");
        }
        assert!(
            edges
                .iter()
                .any(|&(a, b)| (40_000..100_000).any(|k| !on.edge_up(a, b, k))),
            "without `until` the switching goes on"
        );
    }

    /// A receiver's keyframe holds its links: they round-trip through postcard.
    #[test]
    fn the_models_round_trip_through_a_keyframe() {
        let l = models(LinksSection {
            delay: Delay::Uniform { min: 1, max: 5 },
            drop: 0.1,
            switching: Some(RandomSwitching {
                dwell: [1.0, 2.0],
                until: None,
            }),
            path_loss: Some(PathLoss {
                half_range: 8.0,
                exponent: 3.0,
                shadowing: 2.0,
            }),
            burst: Some(Burst {
                good: 1.0,
                bad: 0.2,
                loss_bad: 0.9,
                loss_good: 0.0,
            }),
            ..Default::default()
        });
        let bytes = postcard::to_allocvec(&l).expect("written");
        let back: LinkModels = postcard::from_bytes(&bytes).expect("read");
        assert_eq!(back, l);
    }

    #[test]
    fn a_schedule_switches_the_named_edges_at_its_times() {
        let l = models(LinksSection {
            schedule: vec![
                ScheduleStep {
                    at: 1.0,
                    edges: vec![[1, 2]],
                    leader: None,
                },
                ScheduleStep {
                    at: 2.0,
                    edges: vec![[2, 3], [3, 1]],
                    leader: None,
                },
            ],
            ..Default::default()
        });
        let up = |a, b, k| l.edge_up(a, b, k);
        assert!(
            up(1, 2, 999) && up(0, 1, 999),
            "before the first step, every edge"
        );
        assert!(up(0, 1, 1000) && !up(1, 2, 1000) && !up(2, 0, 1500));
        assert!(!up(0, 1, 2000) && up(2, 1, 2000) && up(0, 2, 5000));
        assert_eq!(l.arrival(1, 2, 1500, 0.0), None);
    }

    #[test]
    fn the_longest_cut_off_is_the_longest_stretch_without_a_path_to_the_leader() {
        // The path 1-2-3, UAV 1 sees the leader. From 1 s only 1-2 carries (3 cut off), from
        // 3 s every edge, from 5 s only 2-3 (2 and 3 cut off), from 5.5 s every edge again.
        let path = [[1, 2], [2, 3]];
        let graph = CommGraph::new(3, &path, &[1]).expect("a path");
        let step = |at: f64, edges: &[[usize; 2]]| ScheduleStep {
            at,
            edges: edges.to_vec(),
            leader: None,
        };
        let spec = LinksSection {
            schedule: vec![
                step(1.0, &[[1, 2]]),
                step(3.0, &path),
                step(5.0, &[[2, 3]]),
                step(5.5, &path),
            ],
            ..Default::default()
        };
        let l = LinkModels::new(&spec, &path, &[1], 0.001, 10_000).expect("active");
        assert_eq!(l.switch_ticks(), [0, 1000, 3000, 5000, 5500]);
        let cut = l.longest_cut_off(&graph, 10_000).expect("cut off");
        assert_eq!((cut.uav, cut.from, cut.ticks), (2, 1000, 2000));
        // Cut off until the end: counted to the end of the run.
        let spec = LinksSection {
            schedule: vec![step(9.0, &[[1, 2]])],
            ..Default::default()
        };
        let l = LinkModels::new(&spec, &path, &[1], 0.001, 10_000).expect("active");
        let cut = l.longest_cut_off(&graph, 12_000).expect("cut off");
        assert_eq!((cut.uav, cut.from, cut.ticks), (2, 9000, 3000));
        // Every edge always up: nobody is cut off.
        let l = models(LinksSection {
            drop: 0.5,
            ..Default::default()
        });
        let triangle = CommGraph::new(3, &EDGES, &[2]).expect("a triangle");
        assert_eq!(l.longest_cut_off(&triangle, 100_000), None);
    }
    /// The leader links take the same models as the edges: a range to the leader's position,
    /// seeded random switching with its own dwell times, and a schedule naming which carry.
    #[test]
    fn the_leader_links_switch_and_reach_as_far_as_their_range() {
        let path = [[1, 2], [2, 3]];
        let graph = CommGraph::new(3, &path, &[1, 3]).expect("a path");
        let spec = LinksSection {
            leader: crate::config::LeaderLinks {
                delay: Delay::Fixed(2),
                range: Some(4.0),
                switching: Some(RandomSwitching {
                    dwell: [1.0, 3.0],
                    until: None,
                }),
                ..Default::default()
            },
            ..Default::default()
        };
        let l = LinkModels::new(&spec, &path, &[1, 3], 0.001, 100_000).expect("active");
        assert_eq!(l.leader_range(), Some(4.0));
        let states: Vec<bool> = (0..100_000).map(|k| l.leader_up(0, k)).collect();
        assert!(states[0], "every leader link starts up");
        let runs = dwells(&states);
        assert!(runs.len() >= 30, "{} switches in 100 s", runs.len());
        assert!(runs.iter().all(|r| (999..=3001).contains(r)), "{runs:?}");
        // Each leader link on its own, and the edges stay up: they have no switching.
        assert!((0..100_000).any(|k| l.leader_up(0, k) != l.leader_up(2, k)));
        assert!((0..100_000).all(|k| l.edge_up(0, 1, k)));
        let up = (0..100_000)
            .find(|&k| l.leader_up(0, k) && k > 5000)
            .expect("up again");
        let down = (0..100_000)
            .find(|&k| !l.leader_up(0, k))
            .expect("down once");
        assert_eq!(l.leader_arrival(0, up, 3.9), Some(up + 2));
        assert_eq!(l.leader_arrival(0, up, 4.0), None, "out of range");
        assert_eq!(l.leader_arrival(0, down, 0.0), None, "switched off");
        // A UAV is cut off while both leader links are down; their toggles are switch ticks.
        assert!(l.switch_ticks().contains(&down));
        assert!(l.longest_cut_off(&graph, 100_000).is_some());

        // A schedule names the UAVs whose leader link carries from each step on.
        let spec = LinksSection {
            schedule: vec![
                ScheduleStep {
                    at: 1.0,
                    edges: path.to_vec(),
                    leader: Some(vec![3]),
                },
                ScheduleStep {
                    at: 2.0,
                    edges: path.to_vec(),
                    leader: None,
                },
            ],
            ..Default::default()
        };
        let l = LinkModels::new(&spec, &path, &[1, 3], 0.001, 10_000).expect("active");
        assert!(l.leader_up(0, 999) && !l.leader_up(0, 1000) && l.leader_up(2, 1000));
        assert!(
            l.leader_up(0, 2000),
            "a step without `leader`: every leader link"
        );
        assert_eq!(l.leader_arrival(0, 1500, 0.0), None);
        assert_eq!(l.leader_arrival(2, 1500, 0.0), Some(1500));
        assert_eq!(
            l.longest_cut_off(&graph, 10_000),
            None,
            "UAV 3 still sees the leader"
        );
    }

    #[test]
    fn a_burst_channel_keeps_the_statistics_of_its_parameters() {
        // 2 000 s of 1 ms ticks: bursts of 0.1 s every 0.5 s, 80 % lost in one, 2 % between.
        let ticks = 2_000_000;
        let burst = Burst {
            good: 0.5,
            bad: 0.1,
            loss_bad: 0.8,
            loss_good: 0.02,
        };
        let spec = LinksSection {
            seed: 9,
            burst: Some(burst),
            ..Default::default()
        };
        let l = LinkModels::new(&spec, &EDGES, &[1], 0.001, ticks).expect("active");
        let bad: Vec<bool> = (0..ticks).map(|k| l.in_burst(0, 1, k)).collect();
        assert!(!bad[0], "every channel starts good");
        let stays = dwells(&bad);
        // Alternating stays, good first; each geometric, so its mean is known to about
        // 1 / sqrt(count) of itself (about 2 % here): 4 standard errors either way.
        let mean = |v: Vec<usize>| v.iter().sum::<usize>() as f64 / v.len() as f64;
        let good: Vec<usize> = stays.iter().step_by(2).copied().collect();
        let bursts: Vec<usize> = stays.iter().skip(1).step_by(2).copied().collect();
        let (n_good, n_bad) = (good.len() as f64, bursts.len() as f64);
        let (mg, mb) = (mean(good), mean(bursts));
        assert!(
            (mg - 500.0).abs() < 4.0 * 500.0 / n_good.sqrt(),
            "good stays {mg}"
        );
        assert!(
            (mb - 100.0).abs() < 4.0 * 100.0 / n_bad.sqrt(),
            "bursts {mb}"
        );
        let share = bad.iter().filter(|&&b| b).count() as f64 / ticks as f64;
        assert!(
            (share - 1.0 / 6.0).abs() < 0.01,
            "in a burst {share} of the time"
        );
        // The losses: at the rate of the state each message is sent in, and in bursts (a loss
        // follows a loss far more often than the mean rate).
        let lost: Vec<bool> = (0..ticks)
            .map(|k| l.arrival(0, 1, k, 0.0).is_none())
            .collect();
        let rate = lost.iter().filter(|&&x| x).count() as f64 / ticks as f64;
        assert!((rate - burst.mean_loss()).abs() < 0.01, "{rate} lost");
        let in_burst = (0..ticks as usize).filter(|&k| bad[k]);
        let lost_in_burst = in_burst.clone().filter(|&k| lost[k]).count() as f64;
        let in_burst_rate = lost_in_burst / in_burst.count() as f64;
        assert!(
            (in_burst_rate - 0.8).abs() < 0.01,
            "{in_burst_rate} in bursts"
        );
        let pairs = lost.windows(2).filter(|w| w[0]).count() as f64;
        let after_a_loss = lost.windows(2).filter(|w| w[0] && w[1]).count() as f64 / pairs;
        assert!(
            after_a_loss > 3.0 * rate,
            "{after_a_loss} after a loss, {rate} in all"
        );
        // The other direction of the edge has its own channel, the leader links none.
        assert!((0..ticks).any(|k| l.in_burst(0, 1, k) != l.in_burst(1, 0, k)));
        assert!((0..ticks).all(|k| !l.in_burst(LEADER, 0, k)));
    }

    #[test]
    fn path_loss_grows_with_distance_as_its_curve_says() {
        let pl = PathLoss {
            half_range: 20.0,
            exponent: 2.5,
            shadowing: 4.0,
        };
        assert!((pl.loss(20.0) - 0.5).abs() < 1e-12);
        assert_eq!(pl.loss(0.0), 0.0);
        let mut last = 0.0;
        for d in [1.0, 5.0, 10.0, 19.0, 21.0, 40.0, 100.0] {
            let p = pl.loss(d);
            assert!(p > last && p < 1.0, "{d} m: {p}");
            last = p;
        }
        // One shadowing's worth of path loss past the half range: Phi(1).
        let d1 = 20.0 * 10f64.powf(4.0 / (10.0 * 2.5));
        assert!(
            (pl.loss(d1) - 0.841_344_746).abs() < 1e-6,
            "{}",
            pl.loss(d1)
        );
        let hard = PathLoss {
            shadowing: 0.0,
            ..pl
        };
        assert_eq!((hard.loss(19.9), hard.loss(20.0)), (0.0, 1.0));
        // The messages are lost at that rate, and the leader links have their own curve.
        let spec = LinksSection {
            seed: 2,
            path_loss: Some(pl),
            leader: crate::config::LeaderLinks {
                path_loss: Some(hard),
                ..Default::default()
            },
            ..Default::default()
        };
        let l = models(spec);
        let n = 50_000u64;
        let lost = (0..n).filter(|&k| l.arrival(0, 1, k, d1).is_none()).count() as f64;
        // Binomial: sd = sqrt(n p (1 - p)) ~ 82 messages; 5 sd either way.
        assert!(
            (lost - 0.841_344_746 * n as f64).abs() < 410.0,
            "{lost} of {n}"
        );
        assert!((0..n).all(|k| l.leader_arrival(0, k, 19.9).is_some()));
        assert!((0..n).all(|k| l.leader_arrival(0, k, 20.0).is_none()));
    }
}
