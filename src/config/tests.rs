//! The keys an error names are where the bad value is written: each number of a scenario that
//! uses most sections, made NaN in turn, is refused under its own key. This is what `field!`
//! and `section!` promise; a serde rename the validator does not follow would fail here.

use std::path::Path;

use toml::Value;

use super::{ConfigError, Scenario};

/// Eight UAVs with vehicle overrides and most remedies on.
const FULL: &str = include_str!("../../configs/line8.toml");

/// The path of every float in `v`: table keys, and `None` for an array index.
fn float_paths(v: &Value, path: &mut Vec<Option<String>>, out: &mut Vec<Vec<Option<String>>>) {
    match v {
        Value::Float(_) => out.push(path.clone()),
        Value::Table(t) => t.iter().for_each(|(k, x)| {
            path.push(Some(k.clone()));
            float_paths(x, path, out);
            path.pop();
        }),
        Value::Array(a) => a.iter().for_each(|x| {
            path.push(None);
            float_paths(x, path, out);
            path.pop();
        }),
        _ => {}
    }
}

#[test]
fn every_number_is_refused_under_its_own_key() {
    let full: Value = toml::from_str(FULL).expect("line8.toml parses");
    let mut paths = Vec::new();
    float_paths(&full, &mut Vec::new(), &mut paths);
    assert!(paths.len() > 50, "only {} numbers", paths.len());
    for path in paths {
        // The same walk as `float_paths`, taking the first array entry at each index (every
        // entry of an array is checked alike).
        let mut bad = full.clone();
        let mut at = &mut bad;
        let mut override_of = None;
        for segment in &path {
            at = match segment {
                Some(k) => &mut at[k.as_str()],
                None => &mut at[0],
            };
            if let Some(uav) = at.get("uav").and_then(Value::as_integer) {
                override_of = Some(uav);
            }
        }
        *at = Value::Float(f64::NAN);
        let names: Vec<&str> = path.iter().flatten().map(String::as_str).collect();
        // An override is checked on the vehicle it makes, which the key names.
        let expected = match (override_of, names.as_slice()) {
            (Some(uav), [_, "overrides", field]) => format!("vehicle (UAV {uav}).{field}"),
            _ => names.join("."),
        };
        let spec = bad.try_into().expect("a NaN is still a number");
        match Scenario::from_spec(spec, Path::new("line8.toml")) {
            Err(ConfigError::Invalid { key, reason, .. }) => {
                assert_eq!(key, expected, "{reason}");
                assert!(reason.contains("finite"), "{key}: {reason}");
            }
            other => panic!("{expected} = NaN: {other:?}"),
        }
    }
}
