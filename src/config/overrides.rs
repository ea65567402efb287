//! `--set key=value`: one value of a scenario changed from the command line, by its dotted key
//! (`check.settle_time=5`), before the scenario is checked as a file is.

use std::path::Path;

use super::ConfigError;

/// `text` (the scenario file `file`) with each `key=value` of `sets` applied. A value is read
/// as TOML (`10`, `2.5`, `true`, `[1, 2]`, `"quoted"`), else taken as a string. Keys the
/// schema does not have are refused when the result is checked, like a typo in the file.
pub fn apply(text: &str, file: &Path, sets: &[String]) -> Result<String, ConfigError> {
    if sets.is_empty() {
        return Ok(text.to_owned());
    }
    let mut doc: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
        file: file.to_owned(),
        message: e.message().to_owned(),
    })?;
    for set in sets {
        let bad = |key: &str, reason: String| ConfigError::Invalid {
            file: file.to_owned(),
            key: key.to_owned(),
            reason: format!("--set {set}: {reason}"),
        };
        let (key, value) = set
            .split_once('=')
            .ok_or_else(|| bad(set, "expected key=value".into()))?;
        let key = key.trim();
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(bad(key, "an empty part in the dotted key".into()));
        }
        let value = parse_value(value.trim());
        let (last, path) = parts
            .split_last()
            .ok_or_else(|| bad(key, "no key".into()))?;
        let mut table = &mut doc;
        for (i, part) in path.iter().enumerate() {
            let entry = table
                .entry((*part).to_owned())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| {
                bad(
                    key,
                    format!("`{}` is a value, not a section", parts[..=i].join(".")),
                )
            })?;
        }
        if table.get(*last).is_some_and(toml::Value::is_table) {
            return Err(bad(
                key,
                "a section, not a value: set one of its keys".into(),
            ));
        }
        table.insert((*last).to_owned(), value);
    }
    toml::to_string(&doc).map_err(|e| ConfigError::Parse {
        file: file.to_owned(),
        message: format!("--set: {e}"),
    })
}

fn parse_value(v: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {v}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(v.to_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    const PAPER5: &str = include_str!("../../configs/paper5.toml");

    fn set(sets: &[&str]) -> Result<Scenario, ConfigError> {
        let f = Path::new("paper5.toml");
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml(&apply(PAPER5, f, &sets)?, f)
    }

    #[test]
    fn a_dotted_key_changes_that_value_only() {
        let base = Scenario::from_toml(PAPER5, Path::new("paper5.toml")).unwrap();
        let s = set(&["duration=10", "check.settle_time=8.5"]).unwrap();
        assert_eq!(s.ticks, 10_000);
        assert_ne!(base.ticks, s.ticks);
        assert_eq!(s.spec.check.settle_time, 8.5);
        assert_eq!(s.spec.name, base.spec.name);
    }

    #[test]
    fn a_bad_value_or_key_is_refused_as_in_a_file() {
        let e = set(&["duration=-1"]).unwrap_err().to_string();
        assert!(e.contains("duration"), "{e}");
        let e = set(&["check.settle_tim=3"]).unwrap_err().to_string();
        assert!(e.contains("settle_tim"), "{e}");
        let e = set(&["duration"]).unwrap_err().to_string();
        assert!(e.contains("key=value"), "{e}");
        let e = set(&["check=3"]).unwrap_err().to_string();
        assert!(e.contains("section"), "{e}");
    }
}
