//! The message types of `run.mcap`: one table of fields per channel, from which both the
//! channel's JSON Schema and each of its JSON messages are generated, so that the two cannot
//! disagree. A new field is one line in its table.
//!
//! Every message starts with the fields of [`STAMP`] (`tick`, `t`: the recorded frame's tick
//! and time), then its channel's fields in table order. Field names are the Rust field names
//! of [`quadswarm::messages`]; vectors are JSON arrays.

use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Reference};
use quadswarm::safety::Closest;
use serde::ser::{Serialize, SerializeStruct, Serializer};
use serde_json::{Map, Value, json};

/// When a message was recorded: the frame's tick and simulated time.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stamp {
    pub tick: u64,
    pub t: f64,
}

/// How a field is read from its source, which also gives its JSON type.
pub enum Get<S> {
    Integer(fn(&S) -> u64),
    Number(fn(&S) -> f64),
    /// An array of numbers. Its length in the schema is that of the source's (fixed-size)
    /// array, read off a default source, so it cannot disagree with the data.
    Vector(fn(&S) -> &[f64]),
}

/// One field of a message: its name, what it means (with its unit) and how it is read.
pub struct Field<S> {
    pub name: &'static str,
    pub description: &'static str,
    pub get: Get<S>,
}

const fn integer<S>(name: &'static str, description: &'static str, get: fn(&S) -> u64) -> Field<S> {
    Field {
        name,
        description,
        get: Get::Integer(get),
    }
}

const fn number<S>(name: &'static str, description: &'static str, get: fn(&S) -> f64) -> Field<S> {
    Field {
        name,
        description,
        get: Get::Number(get),
    }
}

const fn vector<S>(
    name: &'static str,
    description: &'static str,
    get: fn(&S) -> &[f64],
) -> Field<S> {
    Field {
        name,
        description,
        get: Get::Vector(get),
    }
}

/// A message type: its schema's name and description, and its fields after [`STAMP`].
pub struct Channel<S: 'static> {
    pub schema: &'static str,
    pub description: &'static str,
    pub fields: &'static [Field<S>],
}

/// The fields every message starts with.
pub const STAMP: [Field<Stamp>; 2] = [
    integer("tick", "tick k", |s| s.tick),
    number("t", "simulated time t_k = k dt (s)", |s| s.t),
];

/// The messages that belong to one UAV, whose first field is its id.
pub trait PerUav {
    fn uav(&self) -> u32;
}

impl PerUav for PlantState {
    fn uav(&self) -> u32 {
        self.uav
    }
}

impl PerUav for Command {
    fn uav(&self) -> u32 {
        self.uav
    }
}

impl PerUav for ControllerTelemetry {
    fn uav(&self) -> u32 {
        self.uav
    }
}

fn uav_of<S: PerUav>(s: &S) -> u64 {
    u64::from(s.uav())
}

/// The `uav` field of a per-UAV message.
const fn uav<S: PerUav>() -> Field<S> {
    integer("uav", "UAV id i (1-based)", uav_of::<S>)
}

/// `/reference`.
pub const REFERENCE: Channel<Reference> = Channel {
    schema: "quadswarm.Reference",
    description: "The virtual leader's reference at tick k: desired trajectory n(t) and desired yaw",
    fields: &[
        vector("n", "desired trajectory n (m), earth frame", |r| &r.n),
        vector("n_dot", "n' (m/s)", |r| &r.n_dot),
        vector("n_ddot", "n'' (m/s^2)", |r| &r.n_ddot),
        number("psi0", "desired yaw psi_0 (rad)", |r| r.psi0),
        number("psi0_dot", "psi_0' (rad/s)", |r| r.psi0_dot),
    ],
};

/// `/uav<i>/state`.
pub const STATE: Channel<PlantState> = Channel {
    schema: "quadswarm.PlantState",
    description: "What vehicle i reports at tick k: its measured state and the rotor speeds it applied over the previous step",
    fields: &[
        uav(),
        vector("position", "position h_i (m), earth frame", |s| &s.position),
        vector("velocity", "velocity v_i (m/s), earth frame", |s| {
            &s.velocity
        }),
        vector(
            "attitude",
            "Euler angles [phi, theta, psi] (rad), not wrapped",
            |s| &s.attitude,
        ),
        vector("body_rates", "body rates [p, q, r] (rad/s)", |s| {
            &s.body_rates
        }),
        vector(
            "rotor_speeds",
            "rotor speeds W_1..W_4 (rad/s) applied over the step that ended at this tick",
            |s| &s.rotor_speeds,
        ),
        integer(
            "saturated_ticks",
            "number of ticks so far in which at least one rotor hit its speed limit",
            |s| u64::from(s.saturated_ticks),
        ),
    ],
};

/// `/uav<i>/command`.
pub const COMMAND: Channel<Command> = Channel {
    schema: "quadswarm.Command",
    description: "Agent i's command to its own vehicle for tick k: (U_s, U_p, U_q, U_r)",
    fields: &[
        uav(),
        number("thrust", "specific thrust U_s (m/s^2)", |c| c.thrust),
        vector(
            "torque",
            "angular accelerations [U_p, U_q, U_r] (rad/s^2)",
            |c| &c.torque,
        ),
    ],
};

/// `/uav<i>/controller`: every field of [`ControllerTelemetry`].
pub const CONTROLLER: Channel<ControllerTelemetry> = Channel {
    schema: "quadswarm.ControllerTelemetry",
    description: "Controller internals of agent i at tick k",
    fields: &[
        uav(),
        vector("chi", "formation error chi_i (8)", |c| &c.chi),
        vector("eta", "velocity error eta_i (9)", |c| &c.eta),
        vector(
            "accel_command",
            "commanded acceleration u_i (16), after any limit",
            |c| &c.accel_command,
        ),
        vector(
            "attitude_reference",
            "desired attitude [phi_i0, theta_i0, psi_i0] (22), (31)",
            |c| &c.attitude_reference,
        ),
        vector("eps", "attitude error eps_i (32)", |c| &c.eps),
        vector("rho", "body-rate error rho_i (33)", |c| &c.rho),
        vector("mu_h", "adaptive robust gain mu_h (position loop)", |c| {
            &c.mu_h
        }),
        vector("mu_v", "adaptive robust gain mu_v (velocity loop)", |c| {
            &c.mu_v
        }),
        vector(
            "theta_hat",
            "adaptive estimate Thetahat (velocity-proportional term, drag)",
            |c| &c.theta_hat,
        ),
        vector("mu_m", "adaptive robust gain mu_m (attitude loop)", |c| {
            &c.mu_m
        }),
        vector("mu_n", "adaptive robust gain mu_n (body-rate loop)", |c| {
            &c.mu_n
        }),
        vector(
            "phi_hat",
            "adaptive estimates Phihat_1 (3), Phihat_2 (3), Phihat_3 (2)",
            |c| &c.phi_hat,
        ),
    ],
};

/// What `/safety` is read from at a tick: the frame's closest pair, and how many UAVs are in
/// overlap.
#[derive(Debug, Clone, Copy, Default)]
pub struct SafetySample {
    pub closest: Closest,
    pub overlapping: u64,
}

/// `/safety` (two UAVs or more): the closest two collision envelopes of the tick (`[safety]`).
/// With fewer than two finite positions (a diverged run's last tick) there is no pair:
/// `pair_a` and `pair_b` are 0, `separation` and `distance` `null` (JSON has no infinity).
pub const SAFETY: Channel<SafetySample> = Channel {
    schema: "quadswarm.Safety",
    description: "The closest two collision envelopes at tick k ([safety]), and how many UAVs are in overlap",
    fields: &[
        integer(
            "pair_a",
            "the closest pair's first UAV (1-based, the smaller id)",
            |s| u64::from(s.closest.pair[0]),
        ),
        integer("pair_b", "the closest pair's second UAV (1-based)", |s| {
            u64::from(s.closest.pair[1])
        }),
        number(
            "separation",
            "normalised separation |(h_a - h_b) ./ (r_a + r_b)| of their envelopes: below 1 they overlap",
            |s| s.closest.separation,
        ),
        number("distance", "distance of their centres (m)", |s| {
            s.closest.distance
        }),
        number(
            "depth",
            "how deep their envelopes overlap along the line of their centres (m), 0 if they do not",
            |s| s.closest.depth,
        ),
        integer(
            "overlapping",
            "number of UAVs whose envelope overlaps another's",
            |s| s.overlapping,
        ),
    ],
};

/// The JSON Schema property of one field.
fn property<S: Default>(field: &Field<S>) -> Value {
    let description = field.description;
    match field.get {
        Get::Integer(_) => json!({ "type": "integer", "description": description }),
        Get::Number(_) => json!({ "type": "number", "description": description }),
        Get::Vector(get) => {
            let n = get(&S::default()).len();
            json!({
                "type": "array",
                "description": description,
                "items": { "type": "number" },
                "minItems": n,
                "maxItems": n,
            })
        }
    }
}

impl<S: Default> Channel<S> {
    /// The channel's JSON Schema (draft 2020-12): exactly the fields of [`STAMP`] and the
    /// table, all required.
    pub fn schema_json(&self) -> Value {
        let mut properties = Map::new();
        let mut required = Vec::with_capacity(STAMP.len() + self.fields.len());
        for (name, p) in STAMP
            .iter()
            .map(|f| (f.name, property(f)))
            .chain(self.fields.iter().map(|f| (f.name, property(f))))
        {
            properties.insert(name.into(), p);
            required.push(name);
        }
        json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": self.schema,
            "description": self.description,
            "type": "object",
            "properties": properties,
            "required": required,
            "additionalProperties": false,
        })
    }
}

/// One message of a channel, serialised as a JSON object: the stamp's fields, then the
/// table's, in order.
pub struct Message<'a, S: 'static> {
    pub stamp: Stamp,
    pub channel: &'a Channel<S>,
    pub source: &'a S,
}

/// A field's value, serialised as its JSON type.
enum FieldValue<'a> {
    Integer(u64),
    Number(f64),
    Vector(&'a [f64]),
}

impl<S> Get<S> {
    fn read<'a>(&self, source: &'a S) -> FieldValue<'a> {
        match self {
            Get::Integer(get) => FieldValue::Integer(get(source)),
            Get::Number(get) => FieldValue::Number(get(source)),
            Get::Vector(get) => FieldValue::Vector(get(source)),
        }
    }
}

impl Serialize for FieldValue<'_> {
    fn serialize<Ser: Serializer>(&self, serializer: Ser) -> Result<Ser::Ok, Ser::Error> {
        match *self {
            FieldValue::Integer(v) => serializer.serialize_u64(v),
            FieldValue::Number(v) => serializer.serialize_f64(v),
            FieldValue::Vector(v) => v.serialize(serializer),
        }
    }
}

impl<S> Serialize for Message<'_, S> {
    fn serialize<Ser: Serializer>(&self, serializer: Ser) -> Result<Ser::Ok, Ser::Error> {
        let fields = self.channel.fields;
        let mut m = serializer.serialize_struct(self.channel.schema, STAMP.len() + fields.len())?;
        for f in &STAMP {
            m.serialize_field(f.name, &f.get.read(&self.stamp))?;
        }
        for f in fields {
            m.serialize_field(f.name, &f.get.read(self.source))?;
        }
        m.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A field as the check below sees it: its name and JSON type.
    #[derive(Clone, Copy)]
    enum Kind {
        Integer,
        Number,
        /// An array of exactly this many numbers.
        Vector(usize),
    }

    /// The schema's name and its properties' names and types, in order, read back from the
    /// generated schema JSON.
    fn schema_fields(schema: &Value) -> (String, Vec<(String, Kind)>) {
        let props = &schema["properties"];
        let fields = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|name| {
                let name = name.as_str().unwrap().to_owned();
                let p = &props[&name];
                let kind = match p["type"].as_str().unwrap() {
                    "integer" => Kind::Integer,
                    "number" => Kind::Number,
                    _ => Kind::Vector(p["maxItems"].as_u64().unwrap() as usize),
                };
                (name, kind)
            })
            .collect();
        (schema["title"].as_str().unwrap().to_owned(), fields)
    }

    fn message<S: Default>(channel: &Channel<S>) -> (Value, Value) {
        let source = S::default();
        let msg = Message {
            stamp: Stamp::default(),
            channel,
            source: &source,
        };
        (channel.schema_json(), serde_json::to_value(msg).unwrap())
    }

    /// The schemas list exactly the fields the messages carry, with their types.
    #[test]
    fn schemas_match_messages() {
        let msgs: [(Value, Value); 5] = [
            message(&REFERENCE),
            message(&STATE),
            message(&COMMAND),
            message(&CONTROLLER),
            message(&SAFETY),
        ];
        for (schema, msg) in msgs {
            let (name, def_fields) = schema_fields(&schema);
            let obj = msg.as_object().unwrap();
            let keys: Vec<&str> = obj.keys().map(String::as_str).collect();
            let mut fields: Vec<&str> = def_fields.iter().map(|f| f.0.as_str()).collect();
            fields.sort_unstable();
            let mut sorted = keys.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, fields, "{}", name);
            for (name_k, kind) in &def_fields {
                let v = &obj[name_k.as_str()];
                let field = name_k;
                match *kind {
                    Kind::Integer => assert!(v.is_u64(), "{name}.{field}"),
                    Kind::Number => assert!(v.is_number(), "{name}.{field}"),
                    Kind::Vector(n) => {
                        assert_eq!(v.as_array().unwrap().len(), n, "{name}.{field}")
                    }
                }
            }
        }
    }

    /// A message is the stamp, then the table, in order (what Foxglove lists first).
    #[test]
    fn messages_keep_table_order() {
        let state = PlantState {
            uav: 3,
            saturated_ticks: 7,
            position: [1.0, 2.0, 3.5],
            ..Default::default()
        };
        let msg = Message {
            stamp: Stamp { tick: 42, t: 0.42 },
            channel: &STATE,
            source: &state,
        };
        let text = serde_json::to_string(&msg).unwrap();
        assert_eq!(
            text,
            "{\"tick\":42,\"t\":0.42,\"uav\":3,\"position\":[1.0,2.0,3.5],\
             \"velocity\":[0.0,0.0,0.0],\"attitude\":[0.0,0.0,0.0],\
             \"body_rates\":[0.0,0.0,0.0],\"rotor_speeds\":[0.0,0.0,0.0,0.0],\
             \"saturated_ticks\":7}"
        );
    }
}
