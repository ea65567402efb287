//! summary.json against its documented schema (docs/summary.schema.json): every field written
//! is documented with its type, every documented required field is written, and a figure the
//! run did not reach is null.

mod common;
mod schema;

use common::{out_dir, quadswarm, text};
use schema::{check, schema};
use serde_json::Value;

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
    assert!(s["reason"].is_null());
    let files: Vec<(&str, &str)> = s["outputs"]
        .as_array()
        .expect("outputs")
        .iter()
        .map(|k| {
            (
                k["file"].as_str().unwrap_or(""),
                k["state"].as_str().unwrap_or(""),
            )
        })
        .collect();
    assert_eq!(
        files,
        [("timeseries.csv", "complete"), ("run.mcap", "complete")]
    );
    assert_eq!(s["outputs"][0]["last_tick"], 3990);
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
