//! Saying where two messages differ: the first field, by name, with both values.

use std::fmt;

use quadswarm::wiring::Topic;
use serde_json::Value;

use super::format::Sent;

/// The first difference between what a replayed role sent and what the run recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub tick: u64,
    pub topic: Topic,
    /// The field, e.g. `torque[1]` (empty if only a NaN's bits differ).
    pub field: String,
    pub replayed: String,
    pub recorded: String,
}

impl Difference {
    pub fn between(tick: u64, topic: Topic, replayed: &Sent, recorded: &Sent) -> Self {
        let (a, b) = (replayed.fields(), recorded.fields());
        let (field, x, y) = first_difference(&a, &b, String::new()).unwrap_or_else(|| {
            (
                "(a NaN's bits)".to_string(),
                "NaN".to_string(),
                "NaN".to_string(),
            )
        });
        Self {
            tick,
            topic,
            field,
            replayed: x,
            recorded: y,
        }
    }
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "tick {}, `{}` field {}: replayed {}, recorded {}",
            self.tick, self.topic, self.field, self.replayed, self.recorded
        )
    }
}

fn show(v: &Value) -> String {
    match v {
        // serde_json writes a non-finite float as null.
        Value::Null => "NaN or infinite".to_string(),
        Value::Number(n) => n
            .as_f64()
            .map_or_else(|| n.to_string(), |x| format!("{x:e}")),
        other => other.to_string(),
    }
}

fn same(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

/// The first leaf where `a` and `b` differ, in field order: its path and both values.
fn first_difference(a: &Value, b: &Value, path: String) -> Option<(String, String, String)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => x.iter().find_map(|(k, va)| {
            let vb = y.get(k).unwrap_or(&Value::Null);
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            first_difference(va, vb, p)
        }),
        (Value::Array(x), Value::Array(y)) => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (va, vb))| first_difference(va, vb, format!("{path}[{i}]"))),
        _ if same(a, b) => None,
        _ => Some((path, show(a), show(b))),
    }
}

/// The first field of `m` that is not a finite number, e.g. `theta_hat[0]`.
pub fn first_non_finite(m: &Sent) -> Option<String> {
    fn walk(v: &Value, path: String) -> Option<String> {
        match v {
            Value::Null => Some(path),
            Value::Object(x) => x.iter().find_map(|(k, v)| {
                walk(
                    v,
                    if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    },
                )
            }),
            Value::Array(x) => x
                .iter()
                .enumerate()
                .find_map(|(i, v)| walk(v, format!("{path}[{i}]"))),
            _ => None,
        }
    }
    walk(&m.fields(), String::new())
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::messages::Command;

    #[test]
    fn the_first_differing_field_is_named_with_both_values() {
        let a = Command {
            tick: 4,
            uav: 2,
            thrust: 9.8,
            torque: [0.0, 0.25, -1.0],
            ..Default::default()
        };
        let mut b = a;
        b.torque[1] = 0.5;
        b.torque[2] = 3.0;
        let d = Difference::between(4, Topic::Command(2), &Sent::command(&a), &Sent::command(&b));
        assert_eq!(d.field, "torque[1]");
        assert_eq!(
            (d.replayed.as_str(), d.recorded.as_str()),
            ("2.5e-1", "5e-1")
        );
        assert_eq!(first_non_finite(&Sent::command(&a)), None);
        b.thrust = f64::NAN;
        assert_eq!(
            first_non_finite(&Sent::command(&b)).as_deref(),
            Some("thrust")
        );
    }
}
