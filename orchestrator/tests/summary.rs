//! summary.json against its documented schema (docs/summary.schema.json): every field written
//! is documented with its type, every documented required field is written, and a figure the
//! run did not reach is null.

mod common;

use common::{out_dir, quadswarm, repo, text};
use serde_json::Value;

/// The subset of JSON Schema the file uses: type (with "null"), const, enum, required,
/// properties with additionalProperties false, items, minItems, maxItems, minimum, oneOf.
fn check(schema: &Value, v: &Value, at: &str) -> Result<(), String> {
    if let Some(alts) = schema["oneOf"].as_array() {
        let ok = alts.iter().filter(|s| check(s, v, at).is_ok()).count();
        return if ok == 1 {
            Ok(())
        } else {
            Err(format!("{at}: matches {ok} of oneOf"))
        };
    }
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
            _ => vec![],
        };
        let is = |ty: &str| match ty {
            "null" => v.is_null(),
            "boolean" => v.is_boolean(),
            "integer" => v.is_u64() || v.is_i64(),
            "number" => v.is_number(),
            "string" => v.is_string(),
            "array" => v.is_array(),
            "object" => v.is_object(),
            _ => false,
        };
        if !types.iter().any(|ty| is(ty)) {
            return Err(format!("{at}: {v} is not of type {types:?}"));
        }
    }
    if let Some(c) = schema.get("const")
        && c != v
    {
        return Err(format!("{at}: {v} is not {c}"));
    }
    if let Some(e) = schema["enum"].as_array()
        && !e.contains(v)
    {
        return Err(format!("{at}: {v} is not one of {e:?}"));
    }
    if let (Some(min), Some(x)) = (schema["minimum"].as_f64(), v.as_f64())
        && x < min
    {
        return Err(format!("{at}: {x} < {min}"));
    }
    if let Some(obj) = v.as_object() {
        let props = schema["properties"].as_object();
        for r in schema["required"].as_array().into_iter().flatten() {
            let r = r.as_str().unwrap_or("");
            if !obj.contains_key(r) {
                return Err(format!("{at}: required `{r}` missing"));
            }
        }
        for (k, x) in obj {
            match props.and_then(|p| p.get(k)) {
                Some(s) => check(s, x, &format!("{at}.{k}"))?,
                None if schema["additionalProperties"] == Value::Bool(false) => {
                    return Err(format!("{at}: `{k}` is not documented"));
                }
                None => {}
            }
        }
    }
    if let Some(a) = v.as_array() {
        if let Some(n) = schema["minItems"].as_u64()
            && (a.len() as u64) < n
        {
            return Err(format!("{at}: fewer than {n} items"));
        }
        if let Some(n) = schema["maxItems"].as_u64()
            && (a.len() as u64) > n
        {
            return Err(format!("{at}: more than {n} items"));
        }
        if schema.get("items").is_some() {
            for (i, x) in a.iter().enumerate() {
                check(&schema["items"], x, &format!("{at}[{i}]"))?;
            }
        }
    }
    Ok(())
}

fn schema() -> Value {
    let t = std::fs::read_to_string(repo().join("docs/summary.schema.json")).expect("schema");
    serde_json::from_str(&t).expect("the schema is JSON")
}

fn summary_of(args: &[&str], tag: &str) -> Value {
    let out = out_dir(tag);
    let o = out.display().to_string();
    let mut a = vec!["run", "--inproc", "-q", "--out", &o];
    a.extend_from_slice(args);
    let r = quadswarm(&a);
    assert!(r.status.code().is_some(), "{}", text(&r.stderr));
    let t = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&t).expect("summary.json is JSON")
}

#[test]
fn a_converged_run_matches_the_schema() {
    let s = summary_of(
        &[
            "configs/paper5-calm.toml",
            "--set",
            "duration=4",
            "--set",
            "check.settle_time=2",
        ],
        "summary-calm",
    );
    check(&schema(), &s, "summary").unwrap();
    assert_eq!(s["mode"], "inproc");
    assert_eq!(s["ticks_run"], 4000);
    let rate = s["ticks_per_s"].as_f64().expect("ticks_per_s");
    let wall = s["wall_time_s"].as_f64().expect("wall_time_s");
    assert!(
        (rate * wall - 4000.0).abs() < 1.0,
        "{rate} ticks/s over {wall} s"
    );
    assert!(s["uavs"][0]["window_max"].is_number());
}

#[test]
fn a_run_that_diverged_before_its_window_says_null_not_zero() {
    let s = summary_of(&["configs/paper5-printed.toml"], "summary-printed");
    check(&schema(), &s, "summary").unwrap();
    assert_eq!(s["outcome"], "diverged");
    for u in s["uavs"].as_array().expect("uavs") {
        assert!(u["window_max"].is_null(), "{u}");
        assert!(u["window_second_half_max"].is_null(), "{u}");
        assert!(u["final_error"].is_number(), "{u}");
    }
}

#[test]
fn the_check_refuses_what_the_schema_does_not_say() {
    let s = summary_of(&["configs/paper5-printed.toml"], "summary-mutated");
    let schema = schema();
    let mut extra = s.clone();
    extra["uavs"][0]["undocumented"] = Value::from(1);
    assert!(check(&schema, &extra, "summary").is_err());
    let mut wrong = s.clone();
    wrong["ticks_run"] = Value::from("many");
    assert!(check(&schema, &wrong, "summary").is_err());
    let mut missing = s;
    missing.as_object_mut().expect("object").remove("mode");
    assert!(check(&schema, &missing, "summary").is_err());
}
