use serde::{Deserialize, Serialize};

use super::{ConfigError, GraphSection, Validator};

/// `[links]`: what the radio between two vehicles does to their messages (and the leader's):
/// a delay, drops, a range, and which edges exist when. Every draw is seeded (`seed`), so a
/// scenario gives the same links, hence the same bits, in every runtime. Without the section
/// every message arrives at its own tick and every edge of `[graph]` exists for the whole run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinksSection {
    /// Seed of the link models' draws (delays, drops, random switching).
    #[serde(default)]
    pub seed: u64,
    /// Delay of every message between neighbours, in ticks: `3`, or drawn per message
    /// uniformly from a range, `{ min = 0, max = 20 }`.
    #[serde(default)]
    pub delay: Delay,
    /// Probability that a message between neighbours never arrives.
    #[serde(default)]
    pub drop: f64,
    /// An edge carries a message only while the two vehicles are closer than this (m), their
    /// true positions at the send.
    #[serde(default)]
    pub range: Option<f64>,
    /// What an agent does with a neighbour whose message of this tick is late or missing.
    #[serde(default)]
    pub missing: MissingPolicy,
    /// With `missing = "drop"`: a neighbour (or the leader) whose newest message arrived at
    /// most this long ago (s, beyond the longest delay) is still taken, held; only a longer
    /// silence leaves it out. A lost message or two then no longer changes who is in (8) from
    /// tick to tick, which the attitude loop felt as torque chatter.
    #[serde(default)]
    pub hold_for: Option<f64>,
    /// The leader links (`d_i > 0`): their own delay, drops, range and random switching
    /// (default: none); a schedule step may also name which of them carry.
    #[serde(default)]
    pub leader: LeaderLinks,
    /// Per-edge delay, drops and range, overriding the above for that edge (both directions).
    #[serde(default)]
    pub edge: Vec<EdgeLink>,
    /// Switching by a schedule: from each time `at` (s) on, only these edges of `[graph]`
    /// carry; before the first, all do.
    #[serde(default)]
    pub schedule: Vec<ScheduleStep>,
    /// Seeded random switching: each edge up and down in turn, for dwell times drawn uniformly
    /// in `dwell = [min, max]` (s); every edge starts up.
    #[serde(default)]
    pub switching: Option<RandomSwitching>,
    /// Loss that grows with the distance between the two vehicles (every edge).
    #[serde(default)]
    pub path_loss: Option<PathLoss>,
    /// Bursts of loss: a Gilbert-Elliott channel on each direction of every edge.
    #[serde(default)]
    pub burst: Option<Burst>,
}

/// Loss that grows with distance, as a radio's does: log-distance path loss with log-normal
/// shadowing, against the receiver's threshold. A message sent `d` m is lost with probability
/// `Phi(10 n log10(d / half_range) / shadowing)` (`Phi` the standard normal distribution):
/// one half at `half_range`, where the mean received power meets the threshold, falling
/// closer and rising farther, the faster the larger the exponent and the smaller the
/// shadowing. Without shadowing, `half_range` is a hard range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathLoss {
    /// The distance (m) at which half the messages are lost.
    pub half_range: f64,
    /// The path-loss exponent `n`: 2 in free space, 2.7 to 3.5 among obstacles.
    #[serde(default = "PathLoss::free_space")]
    pub exponent: f64,
    /// The standard deviation (dB) of the shadowing.
    #[serde(default = "PathLoss::typical_shadowing")]
    pub shadowing: f64,
}

impl PathLoss {
    fn free_space() -> f64 {
        2.0
    }

    fn typical_shadowing() -> f64 {
        4.0
    }

    /// The probability that a message sent `distance` m is lost.
    pub fn loss(&self, distance: f64) -> f64 {
        if distance <= 0.0 {
            return 0.0;
        }
        let db = 10.0 * self.exponent * (distance / self.half_range).log10();
        if self.shadowing == 0.0 {
            return if db >= 0.0 { 1.0 } else { 0.0 };
        }
        // Phi(x) = erfc(-x / sqrt 2) / 2; libm's is the same on every machine.
        0.5 * libm::erfc(-db / self.shadowing / std::f64::consts::SQRT_2)
    }

    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.half_range))?;
        v.positive(field!(self.exponent))?;
        v.non_negative(field!(self.shadowing))
    }
}

/// Bursts of loss: a two-state (Gilbert-Elliott) channel on each directed link. It stays in
/// its good state for a time drawn from a geometric distribution of mean `good` (s), then in
/// its bad state for one of mean `bad` (the mean burst), and so on; each message is lost with
/// the probability of the state it is sent in. Every channel starts good; over a long run it
/// is bad a share `bad / (good + bad)` of the time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Burst {
    /// The mean time (s) between bursts.
    pub good: f64,
    /// The mean length (s) of a burst.
    pub bad: f64,
    /// The probability that a message sent in a burst is lost.
    #[serde(default = "Burst::all")]
    pub loss_bad: f64,
    /// The probability that a message sent between bursts is lost.
    #[serde(default)]
    pub loss_good: f64,
}

impl Burst {
    fn all() -> f64 {
        1.0
    }

    /// The share of the messages lost over a long run.
    pub fn mean_loss(&self) -> f64 {
        (self.good * self.loss_good + self.bad * self.loss_bad) / (self.good + self.bad)
    }

    fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        v.positive(field!(self.good))?;
        v.positive(field!(self.bad))?;
        LinksSection::probability(v, "loss_bad", self.loss_bad)?;
        LinksSection::probability(v, "loss_good", self.loss_good)
    }
}

/// A message's delay in ticks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Delay {
    Fixed(i64),
    Uniform { min: i64, max: i64 },
}

impl Default for Delay {
    fn default() -> Self {
        Delay::Fixed(0)
    }
}

impl Delay {
    /// The longest delay it can draw.
    pub fn max(&self) -> u64 {
        match *self {
            Delay::Fixed(d) => d.max(0) as u64,
            Delay::Uniform { max, .. } => max.max(0) as u64,
        }
    }

    fn validate(&self, v: &Validator, name: &str) -> Result<(), ConfigError> {
        match *self {
            Delay::Fixed(d) if d < 0 => {
                Err(v.invalid(name, format!("must be >= 0 ticks, got {d}")))
            }
            Delay::Uniform { min, max } if min < 0 || max < min => Err(v.invalid(
                name,
                format!("needs 0 <= min <= max (ticks), got min = {min}, max = {max}"),
            )),
            _ => Ok(()),
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingPolicy {
    /// Use the neighbour's freshest message that has arrived, however old (before its first,
    /// the neighbour is left out of (8)).
    #[default]
    Hold,
    /// Leave the neighbour out of (8) in every tick in which no new message of it arrived.
    Drop,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderLinks {
    #[serde(default)]
    pub delay: Delay,
    #[serde(default)]
    pub drop: f64,
    /// A leader link carries the reference only while the UAV is closer than this (m) to the
    /// leader's position `n`, the UAV's true position at the send.
    #[serde(default)]
    pub range: Option<f64>,
    /// Seeded random switching of each leader link, as `switching` is for the edges.
    #[serde(default)]
    pub switching: Option<RandomSwitching>,
    /// Loss that grows with the UAV's distance from the leader's position `n`.
    #[serde(default)]
    pub path_loss: Option<PathLoss>,
    /// Bursts of loss on each leader link.
    #[serde(default)]
    pub burst: Option<Burst>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeLink {
    /// The edge, two UAV ids of an edge of `[graph]`.
    pub between: [usize; 2],
    #[serde(default)]
    pub delay: Option<Delay>,
    #[serde(default)]
    pub drop: Option<f64>,
    #[serde(default)]
    pub range: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleStep {
    /// From this time (s) on.
    pub at: f64,
    /// The edges that carry, each an edge of `[graph]`.
    pub edges: Vec<[usize; 2]>,
    /// The UAVs whose leader link carries, each in `[graph] leader` (default: all of them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leader: Option<Vec<usize>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomSwitching {
    /// Shortest and longest time (s) an edge stays up or down.
    pub dwell: [f64; 2],
    /// The time (s) after which the switching stops and every link stays up (default: it goes
    /// on to the end): a run that ends with the links settled shows how the swarm recovers.
    #[serde(default)]
    pub until: Option<f64>,
}

/// Whether `[i, j]` is an edge of the graph (either order).
fn in_graph(graph: &GraphSection, e: [usize; 2]) -> bool {
    graph.edges.iter().any(|g| *g == e || *g == [e[1], e[0]])
}

impl LinksSection {
    /// Whether the section changes anything: without it (or with everything at its default)
    /// the run is the one without links, bit for bit.
    pub fn is_active(&self) -> bool {
        *self != LinksSection::default()
    }

    pub fn is_inactive(&self) -> bool {
        !self.is_active()
    }

    /// The longest delay (ticks) of any neighbour, edge or leader link.
    pub fn max_delay_ticks(&self) -> u64 {
        self.edge
            .iter()
            .filter_map(|e| e.delay.as_ref().map(Delay::max))
            .chain([self.delay.max(), self.leader.delay.max()])
            .max()
            .unwrap_or(0)
    }

    /// The edges that carry at some time: with a schedule, those of its steps (and every edge
    /// of `[graph]` if the first step comes after time 0); otherwise all of `[graph]`.
    pub fn union_edges(&self, graph: &GraphSection) -> Vec<[usize; 2]> {
        if self.schedule.first().is_none_or(|s| s.at > 0.0) {
            return graph.edges.clone();
        }
        let mut union: Vec<[usize; 2]> = Vec::new();
        for e in self.schedule.iter().flat_map(|s| &s.edges) {
            let e = [e[0].min(e[1]), e[0].max(e[1])];
            if !union.contains(&e) {
                union.push(e);
            }
        }
        union
    }

    /// The UAVs whose leader link carries at some time: with a schedule whose every step names
    /// them (from time 0 on), those it names; otherwise all of `[graph] leader`.
    pub fn union_leaders(&self, graph: &GraphSection) -> Vec<usize> {
        let named = self.schedule.first().is_some_and(|s| s.at <= 0.0)
            && self.schedule.iter().all(|s| s.leader.is_some());
        if !named {
            return graph.leader.clone();
        }
        let mut union: Vec<usize> = self
            .schedule
            .iter()
            .flat_map(|s| s.leader.iter().flatten().copied())
            .collect();
        union.sort_unstable();
        union.dedup();
        union
    }

    /// One paragraph for `check`: every model, with the delays also in seconds.
    pub fn describe(&self, dt: f64) -> String {
        let delay = |d: &Delay| match *d {
            Delay::Fixed(0) => "none".to_string(),
            Delay::Fixed(k) => format!("{k} ticks ({:.0} ms)", k as f64 * dt * 1e3),
            Delay::Uniform { min, max } => format!(
                "{min}-{max} ticks ({:.0}-{:.0} ms), uniform per message",
                min as f64 * dt * 1e3,
                max as f64 * dt * 1e3
            ),
        };
        let radio = |pl: &Option<PathLoss>, b: &Option<Burst>| {
            let mut s = String::new();
            if let Some(pl) = pl {
                s.push_str(&format!(
                    ", path loss: half lost at {} m (exponent {}, shadowing {} dB)",
                    pl.half_range, pl.exponent, pl.shadowing
                ));
            }
            if let Some(b) = b {
                s.push_str(&format!(
                    ", bursts: {} s between, {} s long, {:.0} % lost in one and {:.0} % between \
                     ({:.1} % in all)",
                    b.good,
                    b.bad,
                    b.loss_bad * 100.0,
                    b.loss_good * 100.0,
                    b.mean_loss() * 100.0
                ));
            }
            s
        };
        let mut s = format!(
            "links (seed {}): delay {}, drop {:.1} %, range {}{}; late or missing messages: {}",
            self.seed,
            delay(&self.delay),
            self.drop * 100.0,
            self.range.map_or("none".into(), |r| format!("{r} m")),
            radio(&self.path_loss, &self.burst),
            match (self.missing, self.hold_for) {
                (MissingPolicy::Hold, _) => "the freshest received is held".to_string(),
                (MissingPolicy::Drop, None) =>
                    "the neighbour is left out of (8) that tick".to_string(),
                (MissingPolicy::Drop, Some(h)) => format!(
                    "the freshest received is held for {h} s, then the neighbour is left out of (8)"
                ),
            }
        );
        s.push_str(&format!(
            "\nleader links: delay {}, drop {:.1} %, range {}",
            delay(&self.leader.delay),
            self.leader.drop * 100.0,
            self.leader
                .range
                .map_or("none".into(), |r| format!("{r} m")),
        ));
        s.push_str(&radio(&self.leader.path_loss, &self.leader.burst));
        if let Some(sw) = &self.leader.switching {
            s.push_str(&format!(
                ", switching: random, every leader link up and down for {}-{} s in turn",
                sw.dwell[0], sw.dwell[1]
            ));
        }
        for e in &self.edge {
            s.push_str(&format!(
                "\nedge {}-{}: delay {}, drop {}, range {}",
                e.between[0],
                e.between[1],
                e.delay.as_ref().map_or("as above".into(), delay),
                e.drop
                    .map_or("as above".into(), |p| format!("{:.1} %", p * 100.0)),
                e.range.map_or("as above".into(), |r| format!("{r} m"))
            ));
        }
        if let Some(sw) = &self.switching {
            s.push_str(&format!(
                "\nswitching: random, every edge up and down for {}-{} s in turn{}",
                sw.dwell[0],
                sw.dwell[1],
                sw.until.map_or_else(String::new, |t| format!(
                    ", until {t} s (then every edge up)"
                ))
            ));
        }
        for st in &self.schedule {
            let edges: Vec<String> = st
                .edges
                .iter()
                .map(|e| format!("{}-{}", e[0], e[1]))
                .collect();
            s.push_str(&format!("\nfrom {} s: edges {}", st.at, edges.join(", ")));
            if let Some(leader) = &st.leader {
                let ids: Vec<String> = leader.iter().map(|i| i.to_string()).collect();
                s.push_str(&format!("; leader links of UAVs {}", ids.join(", ")));
            }
        }
        s
    }

    fn probability(v: &Validator, name: &str, p: f64) -> Result<(), ConfigError> {
        if (0.0..=1.0).contains(&p) {
            Ok(())
        } else {
            Err(v.invalid(name, format!("is a probability: 0 <= {name} <= 1, got {p}")))
        }
    }

    fn dwell(v: &Validator, s: &RandomSwitching) -> Result<(), ConfigError> {
        v.all_positive(field!(s.dwell))?;
        v.positive_if_set(field!(s.until))?;
        if s.dwell[1] < s.dwell[0] {
            return Err(v.invalid("dwell", "needs [min, max] with min <= max"));
        }
        Ok(())
    }

    pub(super) fn validate(&self, v: &Validator, graph: &GraphSection) -> Result<(), ConfigError> {
        self.delay.validate(v, "delay")?;
        Self::probability(v, "drop", self.drop)?;
        v.positive_if_set(field!(self.range))?;
        v.positive_if_set(field!(self.hold_for))?;
        if self.hold_for.is_some() && self.missing != MissingPolicy::Drop {
            return Err(v.invalid(
                "hold_for",
                "applies to `missing = \"drop\"` (with \"hold\" every message is held)",
            ));
        }
        let leader = v.at("leader");
        self.leader.delay.validate(&leader, "delay")?;
        Self::probability(&leader, "drop", self.leader.drop)?;
        let own = &self.leader;
        leader.positive_if_set(field!(own.range))?;
        if let Some(s) = &own.switching {
            let v = leader.at("switching");
            Self::dwell(&v, s)?;
            if self.schedule.iter().any(|st| st.leader.is_some()) {
                return Err(v.invalid_here(
                    "is random switching of the leader links: drop `leader` from `schedule` or this",
                ));
            }
        }
        section!(v, optional self.path_loss)?;
        section!(v, optional self.burst)?;
        section!(leader, optional own.path_loss)?;
        section!(leader, optional own.burst)?;
        let uavs = graph.uavs;
        let check_edge = |v: &Validator, name: &str, e: [usize; 2]| {
            if let Some(&bad) = e.iter().find(|&&i| i == 0 || i > uavs) {
                return Err(v.invalid(
                    name,
                    format!("names UAV {bad}, but the swarm has UAVs 1..={uavs}"),
                ));
            }
            if !in_graph(graph, e) {
                return Err(v.invalid(
                    name,
                    format!("[{}, {}] is not an edge of [graph]", e[0], e[1]),
                ));
            }
            Ok(())
        };
        for (k, e) in self.edge.iter().enumerate() {
            let v = v.at(format!("edge[{k}]"));
            check_edge(&v, "between", e.between)?;
            if let Some(d) = &e.delay {
                d.validate(&v, "delay")?;
            }
            if let Some(p) = e.drop {
                Self::probability(&v, "drop", p)?;
            }
            v.positive_if_set(field!(e.range))?;
        }
        let mut last = f64::NEG_INFINITY;
        for (k, step) in self.schedule.iter().enumerate() {
            let v = v.at(format!("schedule[{k}]"));
            v.non_negative(field!(step.at))?;
            if step.at <= last {
                return Err(v.invalid("at", "must be later than the step before"));
            }
            last = step.at;
            for e in &step.edges {
                check_edge(&v, "edges", *e)?;
            }
            for &i in step.leader.iter().flatten() {
                if !graph.leader.contains(&i) {
                    return Err(v.invalid(
                        "leader",
                        format!(
                            "names UAV {i}, which has no leader link (`[graph] leader` is {:?})",
                            graph.leader
                        ),
                    ));
                }
            }
        }
        if let Some(s) = &self.switching {
            let v = v.at("switching");
            Self::dwell(&v, s)?;
            if !self.schedule.is_empty() {
                return Err(v.invalid_here("is random switching: drop `schedule` or this"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::Scenario;
    use std::path::Path;

    /// paper5 with `links` as its `[links]` section: the error, if it is refused.
    fn with_links(links: &str) -> Result<Scenario, String> {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper5.toml");
        let text = std::fs::read_to_string(&file).expect("paper5") + "\n[links]\n" + links;
        Scenario::from_toml(&text, &file).map_err(|e| e.to_string())
    }

    #[test]
    fn links_are_read_and_bad_values_are_refused_naming_the_key() {
        let s = with_links(
            "seed = 4\ndelay = { min = 0, max = 20 }\ndrop = 0.1\nmissing = \"drop\"\n\
             leader = { delay = 2 }\nswitching = { dwell = [1.0, 10.0] }\n\
             [[links.edge]]\nbetween = [2, 1]\ndrop = 0.5\n",
        )
        .expect("accepted");
        assert!(s.spec.links.is_active());
        for (links, key, says) in [
            ("delay = -1\n", "links.delay", "must be >= 0 ticks"),
            (
                "delay = { min = 5, max = 2 }\n",
                "links.delay",
                "min <= max",
            ),
            ("drop = 1.5\n", "links.drop", "is a probability"),
            (
                "leader = { drop = -0.1 }\n",
                "links.leader.drop",
                "is a probability",
            ),
            ("range = 0.0\n", "links.range", "must be > 0"),
            (
                "[[links.schedule]]\nat = 1.0\nedges = [[1, 7]]\n",
                "links.schedule[0].edges",
                "names UAV 7",
            ),
            (
                "[[links.schedule]]\nat = 1.0\nedges = [[1, 3]]\n",
                "links.schedule[0].edges",
                "not an edge of [graph]",
            ),
            (
                "[[links.edge]]\nbetween = [2, 4]\n",
                "links.edge[0].between",
                "not an edge of [graph]",
            ),
            (
                "switching = { dwell = [3.0, 1.0] }\n",
                "links.switching.dwell",
                "min <= max",
            ),
            (
                "leader = { range = -2.0 }\n",
                "links.leader.range",
                "must be > 0",
            ),
            (
                "leader = { switching = { dwell = [0.0, 1.0] } }\n",
                "links.leader.switching.dwell",
                "must be > 0",
            ),
            (
                "[[links.schedule]]\nat = 1.0\nedges = [[1, 2]]\nleader = [3]\n",
                "links.schedule[0].leader",
                "names UAV 3, which has no leader link",
            ),
            (
                "path_loss = { half_range = 0.0 }\n",
                "links.path_loss.half_range",
                "must be > 0",
            ),
            (
                "path_loss = { half_range = 10.0, shadowing = -1.0 }\n",
                "links.path_loss.shadowing",
                ">= 0",
            ),
            (
                "path_loss = { half_range = 10.0, exponent = 0.0 }\n",
                "links.path_loss.exponent",
                "must be > 0",
            ),
            (
                "burst = { good = 1.0, bad = 0.1, loss_bad = 2.0 }\n",
                "links.burst.loss_bad",
                "is a probability",
            ),
            (
                "leader = { burst = { good = 0.0, bad = 0.1 } }\n",
                "links.leader.burst.good",
                "must be > 0",
            ),
            (
                "burst = { good = 1.0 }\n",
                "burst = { good = 1.0 }",
                "missing field `bad`",
            ),
        ] {
            let e = with_links(links).expect_err(links);
            assert!(e.contains(key) && e.contains(says), "{links}: {e}");
            assert!(e.contains("paper5.toml"), "{e}");
        }
    }
}
