//! `run.mcap`: read back with the `mcap` crate and with the independent Python reader
//! (`pip install mcap`), and checked value by value against `timeseries.csv`.
//!
//! Two runs: the library (`InProcessSwarm` driven here, `RunRecorder` and `McapRecorder` fed
//! the same frames) on a 3 s paper5-calm, and the real binary on the full scenario.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::Command;

use quadswarm::Scenario;
use quadswarm_orchestrator::frame::SwarmFrame;
use quadswarm_orchestrator::inproc::InProcessSwarm;
use quadswarm_orchestrator::monitor::SwarmMonitor;
use quadswarm_orchestrator::output::RunRecorder;
use quadswarm_orchestrator::recording::McapRecorder;
use quadswarm_orchestrator::runtime::{FrameBuffers, SwarmRuntime};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_quadswarm");
const CONFIG: &str = "configs/paper5-calm.toml";

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn out_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qs-mcap-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// paper5-calm cut to 3 s (settling at 2 s).
fn short_scenario() -> Scenario {
    let path = repo().join(CONFIG);
    let text = std::fs::read_to_string(&path).expect("the config");
    for needle in ["duration = 120.0", "settle_time = 110.0"] {
        assert!(text.contains(needle), "{CONFIG} no longer has `{needle}`");
    }
    let text = text
        .replace("duration = 120.0", "duration = 3.0")
        .replace("settle_time = 110.0", "settle_time = 2.0");
    let s = Scenario::from_toml(&text, &path).expect("a valid scenario");
    assert_eq!(s.ticks, 3000);
    s
}

/// Runs `scenario` in process, writing `timeseries.csv` and `run.mcap` from the same frames.
fn run_library(scenario: &Scenario, out: &Path) {
    let mut swarm = InProcessSwarm::new(scenario);
    let mut monitor = SwarmMonitor::new(scenario);
    let mut csv = RunRecorder::create(out, scenario).expect("timeseries.csv");
    let mut mcap = McapRecorder::create(out, scenario).expect("run.mcap");
    let mut buf = FrameBuffers::default();
    for tick in 0..scenario.ticks {
        swarm.tick(tick, &mut buf).expect("a tick");
        let frame = SwarmFrame {
            tick,
            t: scenario.time(tick),
            states: &buf.states,
            reference: &buf.reference,
            commands: &buf.commands,
            telemetry: &buf.telemetry,
        };
        csv.record(&frame, &monitor).expect("a CSV row");
        mcap.record(&frame).expect("MCAP messages");
        assert!(monitor.observe(&frame).is_none(), "diverged at tick {tick}");
    }
    csv.finish(&monitor.finish(true)).expect("summary.json");
    mcap.finish().expect("run.mcap finished");
}

/// `timeseries.csv` as strings, with its header.
struct Table {
    columns: HashMap<String, usize>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn read(path: &Path) -> Self {
        let mut r = csv::Reader::from_path(path).expect("timeseries.csv");
        let columns = r
            .headers()
            .expect("a header")
            .iter()
            .enumerate()
            .map(|(k, h)| (h.to_string(), k))
            .collect();
        let rows = r
            .records()
            .map(|rec| rec.expect("a row").iter().map(String::from).collect())
            .collect();
        Self { columns, rows }
    }

    fn get(&self, row: usize, column: &str) -> f64 {
        let k = *self
            .columns
            .get(column)
            .unwrap_or_else(|| panic!("no column {column}"));
        self.rows[row][k]
            .parse()
            .unwrap_or_else(|e| panic!("{column} row {row}: {e}"))
    }
}

/// One message read back: its JSON and its times.
struct Msg {
    json: Value,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
}

fn topics(uavs: usize) -> Vec<String> {
    let mut t = vec!["/reference".to_string()];
    for i in 1..=uavs {
        for kind in ["state", "command", "controller"] {
            t.push(format!("/uav{i}/{kind}"));
        }
    }
    t
}

fn number(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"))
}

fn element(msg: &Value, field: &str, k: usize, what: &str) -> f64 {
    number(&msg[field][k], &format!("{what}.{field}[{k}]"))
}

/// Reads `run.mcap` with the mcap crate and checks it against `timeseries.csv`.
fn check_against_csv(out: &Path, uavs: usize, dt: f64) {
    let bytes = std::fs::read(out.join("run.mcap")).unwrap_or_else(|e| {
        panic!(
            "{}/run.mcap: {e} (is McapRecorder wired into the run?)",
            out.display()
        )
    });
    let table = Table::read(&out.join("timeseries.csv"));
    let n = table.rows.len();
    assert!(n > 10, "only {n} rows in timeseries.csv");
    let expected_topics = topics(uavs);

    // Channels and schemas.
    let mut by_topic: BTreeMap<String, Vec<Msg>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("a readable MCAP") {
        let m = m.expect("a message");
        let ch = &m.channel;
        assert_eq!(ch.message_encoding, "json", "{}", ch.topic);
        let schema = ch
            .schema
            .as_ref()
            .unwrap_or_else(|| panic!("{} has no schema", ch.topic));
        assert_eq!(schema.encoding, "jsonschema", "{}", ch.topic);
        let msgs = by_topic.entry(ch.topic.clone()).or_default();
        if msgs.is_empty() {
            let s: Value = serde_json::from_slice(&schema.data)
                .unwrap_or_else(|e| panic!("schema {} of {}: {e}", schema.name, ch.topic));
            assert_eq!(s["type"], "object", "{}", schema.name);
            let props = s["properties"].as_object().expect("properties");
            let json: Value = serde_json::from_slice(&m.data).expect("a JSON message");
            let mut keys: Vec<&String> = json.as_object().expect("an object").keys().collect();
            let mut fields: Vec<&String> = props.keys().collect();
            keys.sort();
            fields.sort();
            assert_eq!(keys, fields, "{}: message fields vs schema", ch.topic);
        }
        msgs.push(Msg {
            json: serde_json::from_slice(&m.data).expect("a JSON message"),
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        });
    }
    let got: Vec<&String> = by_topic.keys().collect();
    let mut want: Vec<&String> = expected_topics.iter().collect();
    want.sort();
    assert_eq!(got, want, "topics");

    // Summary and indexes, for seeking.
    let summary = mcap::Summary::read(&bytes)
        .expect("a summary")
        .expect("a summary section");
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, (n * expected_topics.len()) as u64);
    assert_eq!(stats.channel_count as usize, expected_topics.len());
    assert_eq!(stats.schema_count, 4);
    assert!(!summary.chunk_indexes.is_empty(), "chunked");
    for ci in &summary.chunk_indexes {
        assert!(!ci.message_index_offsets.is_empty(), "message indexes");
    }

    // Values, tick by tick.
    for (topic, msgs) in &by_topic {
        assert_eq!(msgs.len(), n, "{topic}: messages vs CSV rows");
        for (row, m) in msgs.iter().enumerate() {
            let t = table.get(row, "t");
            let what = format!("{topic} row {row}");
            assert_eq!(number(&m.json["t"], &what), t, "{what}: t");
            let tick = m.json["tick"].as_u64().expect("tick");
            assert_eq!(tick as f64 * dt, t, "{what}: tick");
            assert_eq!(m.log_time, (t * 1e9).round() as u64, "{what}: log time");
            assert_eq!(m.publish_time, m.log_time, "{what}: publish time");
            assert_eq!(m.sequence as usize, row, "{what}: sequence");
            if row > 0 {
                assert!(m.log_time > msgs[row - 1].log_time, "{what}: log time");
            }
        }
    }
    let reference = &by_topic["/reference"];
    for (row, m) in reference.iter().enumerate() {
        for (k, c) in ["nx", "ny", "nz"].iter().enumerate() {
            assert_eq!(
                element(&m.json, "n", k, "/reference"),
                table.get(row, c),
                "{c} row {row}"
            );
        }
    }
    for i in 1..=uavs {
        let state = &by_topic[&format!("/uav{i}/state")];
        let command = &by_topic[&format!("/uav{i}/command")];
        let controller = &by_topic[&format!("/uav{i}/controller")];
        for row in 0..n {
            let checks: [(&Value, &str, &[&str]); 7] = [
                (&state[row].json, "position", &["x", "y", "z"]),
                (&state[row].json, "velocity", &["vx", "vy", "vz"]),
                (&state[row].json, "attitude", &["phi", "theta", "psi"]),
                (&state[row].json, "rotor_speeds", &["W1", "W2", "W3", "W4"]),
                (&command[row].json, "torque", &["Up", "Uq", "Ur"]),
                (
                    &controller[row].json,
                    "eps",
                    &["eps_phi", "eps_theta", "eps_psi"],
                ),
                (&command[row].json, "thrust", &["Us"]),
            ];
            for (msg, field, columns) in checks {
                assert_eq!(msg["uav"].as_u64(), Some(i as u64), "uav {i} row {row}");
                for (k, c) in columns.iter().enumerate() {
                    let got = if msg[field].is_array() {
                        element(msg, field, k, field)
                    } else {
                        number(&msg[field], field)
                    };
                    let want = table.get(row, &format!("{c}_{i}"));
                    assert_eq!(got, want, "{c}_{i} row {row} ({field})");
                }
            }
        }
    }
}

const PYTHON_CHECK: &str = r#"
import json, sys
from mcap.reader import make_reader

counts, last = {}, {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None, "no summary"
    for schema, channel, message in reader.iter_messages():
        assert channel.message_encoding == "json", channel.topic
        assert schema.encoding == "jsonschema", channel.topic
        json.loads(schema.data)
        body = json.loads(message.data)
        assert message.log_time == round(body["t"] * 1e9), (channel.topic, message.log_time)
        assert message.log_time >= last.get(channel.topic, -1), channel.topic
        last[channel.topic] = message.log_time
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
print(json.dumps({"counts": counts, "messages": summary.statistics.message_count}))
"#;

/// Reads `run.mcap` with the Python reader; fails (not skips) if it is missing.
fn check_with_python(out: &Path, uavs: usize) {
    let import = Command::new("python3").args(["-c", "import mcap"]).output();
    match import {
        Ok(o) if o.status.success() => {}
        Ok(o) => panic!(
            "the Python MCAP reader is missing: run `pip install mcap` ({})",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => panic!("python3 does not run ({e}): install it and `pip install mcap`"),
    }
    let path = out.join("run.mcap");
    let o = Command::new("python3")
        .arg("-c")
        .arg(PYTHON_CHECK)
        .arg(&path)
        .output()
        .expect("python3 runs");
    assert!(
        o.status.success(),
        "the Python reader failed on {}: {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    let report: Value = serde_json::from_str(stdout.trim()).expect("the script's JSON");
    let rows = Table::read(&out.join("timeseries.csv")).rows.len() as u64;
    let counts = report["counts"].as_object().expect("counts");
    let topics = topics(uavs);
    assert_eq!(
        counts.len(),
        topics.len(),
        "topics seen by Python: {stdout}"
    );
    for t in &topics {
        assert_eq!(counts.get(t).and_then(Value::as_u64), Some(rows), "{t}");
    }
    assert_eq!(
        report["messages"].as_u64(),
        Some(rows * topics.len() as u64),
        "message count in the summary"
    );
}

#[test]
fn library_run_mcap_matches_csv() {
    let scenario = short_scenario();
    let out = out_dir("lib");
    run_library(&scenario, &out);
    let rows = Table::read(&out.join("timeseries.csv")).rows.len() as u64;
    assert_eq!(rows, scenario.ticks.div_ceil(scenario.spec.output.every));
    check_against_csv(&out, scenario.uavs(), scenario.dt());
    check_with_python(&out, scenario.uavs());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn binary_run_writes_mcap() {
    let out = out_dir("bin");
    let out_s = out.display().to_string();
    let r = Command::new(BIN)
        .args(["run", "--inproc", CONFIG, "--out", &out_s, "--quiet"])
        .current_dir(repo())
        .output()
        .expect("the quadswarm binary runs");
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let scenario = Scenario::load(&repo().join(CONFIG)).expect("the config");
    check_against_csv(&out, scenario.uavs(), scenario.dt());
    check_with_python(&out, scenario.uavs());
    let _ = std::fs::remove_dir_all(&out);
}
