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
    up: bool,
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
                .zip(state.leader_age.iter().zip(&state.leader_up))
                .map(|(&to, (&age, &up))| Leader {
                    to: to + 1,
                    up,
                    age,
                })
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
                    "up": {"type": "boolean", "description": "whether the leader link carries \
                           a reference sent now (switching and range; drops are per message)"},
                    "age": age
                }), &["to", "up", "age"])
            }
        },
        "required": ["tick", "t", "edges", "links", "leader"]
    })
}
