//! `/links` of `run.mcap` (only with `[links]`): every recorded tick, the state of every link
//! as [`LinkTracker`] follows it, one message for the whole swarm.
//!
//! ```json
//! {"tick": 1200, "t": 1.2,
//!  "edges": [{"between": [1, 2], "up": true}, ...],
//!  "links": [{"from": 2, "to": 1, "age": 20}, ...],
//!  "leader": [{"to": 1, "age": 20}]}
//! ```
//!
//! `edges`: each edge of `[graph]` and whether it carries a message sent now (switching, range).
//! `links`: for each UAV `to` and each neighbour `from`, the age in ticks of the newest message
//! of `from` that `to` has received (`null` before the first); `leader`: the same for each
//! UAV that sees the leader. UAV ids are the paper's, 1-based. In Foxglove, plot for example
//! `/links.links[:]{from==2}{to==1}.age`.

use quadswarm::links::{LinkState, LinkTracker};
use serde::Serialize;
use serde_json::{Value, json};

/// The topic.
pub const TOPIC: &str = "/links";

/// The schema's name.
pub const SCHEMA: &str = "quadswarm.Links";

#[derive(Serialize)]
struct Edge {
    between: [usize; 2],
    up: bool,
}

#[derive(Serialize)]
struct Link {
    from: usize,
    to: usize,
    age: Option<u64>,
}

#[derive(Serialize)]
struct Leader {
    to: usize,
    age: Option<u64>,
}

/// One message of `/links`.
#[derive(Serialize)]
pub struct LinksMessage {
    tick: u64,
    t: f64,
    edges: Vec<Edge>,
    links: Vec<Link>,
    leader: Vec<Leader>,
}

impl LinksMessage {
    /// The message of `state` (at simulated time `t`), named by `tracker`'s edges and links.
    pub fn new(tracker: &LinkTracker, state: &LinkState, t: f64) -> Self {
        Self {
            tick: state.tick,
            t,
            edges: tracker
                .edges()
                .iter()
                .zip(&state.up)
                .map(|(&(a, b), &up)| Edge {
                    between: [a + 1, b + 1],
                    up,
                })
                .collect(),
            links: tracker
                .links()
                .iter()
                .zip(&state.age)
                .map(|(l, &age)| Link {
                    from: l.from + 1,
                    to: l.to + 1,
                    age,
                })
                .collect(),
            leader: tracker
                .leader_links()
                .iter()
                .zip(&state.leader_age)
                .map(|(&to, &age)| Leader { to: to + 1, age })
                .collect(),
        }
    }
}

/// The JSON Schema of [`LinksMessage`].
pub fn schema() -> Value {
    let id = |what: &str| json!({"type": "integer", "minimum": 1, "description": what});
    let age = json!({
        "type": ["integer", "null"],
        "minimum": 0,
        "description": "ticks since the newest message received was sent; null before the first"
    });
    let object = |properties: Value, required: &[&str]| json!({"type": "object", "properties": properties, "required": required});
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA,
        "description": "The state of every link at tick k: which edges carry, and how old the \
                        newest message each receiver has is",
        "type": "object",
        "properties": {
            "tick": {"type": "integer", "description": "tick k"},
            "t": {"type": "number", "description": "simulated time t_k = k dt (s)"},
            "edges": {
                "type": "array",
                "description": "each edge of [graph]: whether it carries a message sent now \
                                (switching and range; drops are per message)",
                "items": object(json!({
                    "between": {"type": "array", "items": id("UAV id (1-based)"),
                                "minItems": 2, "maxItems": 2},
                    "up": {"type": "boolean"}
                }), &["between", "up"])
            },
            "links": {
                "type": "array",
                "description": "each UAV `to` and each of its neighbours `from`",
                "items": object(json!({
                    "from": id("the sending UAV (1-based)"),
                    "to": id("the receiving UAV (1-based)"),
                    "age": age.clone()
                }), &["from", "to", "age"])
            },
            "leader": {
                "type": "array",
                "description": "each UAV that sees the leader (d_i > 0)",
                "items": object(json!({
                    "to": id("the receiving UAV (1-based)"),
                    "age": age
                }), &["to", "age"])
            }
        },
        "required": ["tick", "t", "edges", "links", "leader"]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inproc::InProcessSwarm;
    use crate::runtime::{FrameBuffers, SwarmRuntime};
    use quadswarm::Scenario;

    /// What `/links` says each receiver holds is what the agents' own link receivers hold, tick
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
