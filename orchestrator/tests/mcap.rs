//! `run.mcap`: read back with the `mcap` crate and with the independent Python reader
//! (`tests/mcap_check.py`, on the `mcap` and `jsonschema` packages), and checked value by value
//! against `timeseries.csv`; the Foxglove 3-D topics against the states they come from, and
//! every one of their messages against its schema (in Python).
//!
//! Two runs: the library (`InProcessSwarm` driven here, `RunRecorder` and `McapRecorder` fed
//! the same frames, with a fixed start time) on a 3 s paper5-calm whose collision envelopes are
//! made wide enough to overlap in the row the UAVs start in, and the real binary on the full
//! scenario (no overlap). `/safety` and the scene's envelopes are checked against the closest
//! pair recomputed here from the recorded states.
//!
//! Python: `python3` if it has both packages; otherwise a virtual environment this test makes
//! under `target/tmp/` and installs them into with pip (once; later runs reuse it). Without
//! `python3`, or without its `venv` module, the Python checks are skipped with the reason
//! printed, unless `QS_PYTHON=1` (as `.ci/run` sets) makes that a failure.

mod common;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use quadswarm::Scenario;
use quadswarm::safety::SeparationScan;
use quadswarm::scenario::Formation;
use quadswarm_orchestrator::inproc::InProcessSwarm;
use quadswarm_orchestrator::monitor::SwarmMonitor;
use quadswarm_orchestrator::output::RunRecorder;
use quadswarm_orchestrator::recording::McapRecorder;
use quadswarm_orchestrator::recording::attitude::quaternion_zyx;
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

/// Envelope radii of the library run: 1.1 m summed across, so that the start row (1 m apart)
/// overlaps and the slots (1.18 m apart on the 1 m circle) do not.
const WIDE: &str = "\n[safety]\nradii = [0.55, 0.55, 0.3]\n";

/// paper5-calm cut to 3 s (settling at 2 s), with the [`WIDE`] envelopes.
fn short_scenario() -> Scenario {
    let path = repo().join(CONFIG);
    let text = std::fs::read_to_string(&path).expect("the config");
    for needle in ["duration = 120.0", "settle_time = 110.0"] {
        assert!(text.contains(needle), "{CONFIG} no longer has `{needle}`");
    }
    let text = text
        .replace("duration = 120.0", "duration = 3.0")
        .replace("settle_time = 110.0", "settle_time = 2.0")
        + WIDE;
    let s = Scenario::from_toml(&text, &path).expect("a valid scenario");
    assert_eq!(s.ticks, 3000);
    assert_eq!(s.envelopes[0], [0.55, 0.55, 0.3]);
    s
}

/// The library run's start: 2024-01-02 03:04:05.678901234 UTC.
const LIBRARY_START_NS: u64 = 1_704_164_645_678_901_234;

/// Runs `scenario` in process, writing `timeseries.csv` and `run.mcap` from the same frames,
/// tick 0 at [`LIBRARY_START_NS`].
fn run_library(scenario: &Scenario, out: &Path) {
    let mut swarm = InProcessSwarm::new(scenario);
    let mut monitor = SwarmMonitor::new(scenario);
    let mut csv = RunRecorder::create(out, scenario).expect("timeseries.csv");
    let start = UNIX_EPOCH + Duration::from_nanos(LIBRARY_START_NS);
    let mut mcap = McapRecorder::create_at(out, scenario, start).expect("run.mcap");
    let mut buf = FrameBuffers::default();
    let mut scan = SeparationScan::new(scenario.envelopes.clone());
    for tick in 0..scenario.ticks {
        swarm.tick(tick, &mut buf).expect("a tick");
        buf.scan_separation(&mut scan);
        let frame = buf.frame(tick, scenario.time(tick));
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

/// The quadswarm topics (one message per recorded tick each).
fn topics(uavs: usize) -> Vec<String> {
    let mut t = vec!["/reference".to_string()];
    for i in 1..=uavs {
        for kind in ["state", "command", "controller"] {
            t.push(format!("/uav{i}/{kind}"));
        }
    }
    if uavs >= 2 {
        t.push(SAFETY.into());
    }
    t
}

const SAFETY: &str = "/safety";

/// The Foxglove transform topics, the UAVs' then the leader's.
fn transform_topics(uavs: usize) -> Vec<String> {
    let mut t: Vec<String> = (1..=uavs).map(|i| format!("/uav{i}/transform")).collect();
    t.push("/leader/transform".into());
    t
}

const SCENE: &str = "/scene";

/// Of the recorded rows (100 Hz in paper5-calm: dt 1 ms, `every` 10), every 5th has the
/// transforms (20 Hz) and every 10th a scene update (10 Hz).
const TRANSFORM_ROWS: usize = 5;
const SCENE_ROWS: usize = 10;

/// Every topic of the file, with how many messages `rows` recorded rows give.
fn all_topics(uavs: usize, rows: usize) -> BTreeMap<String, usize> {
    let mut t: BTreeMap<String, usize> = topics(uavs).into_iter().map(|t| (t, rows)).collect();
    for topic in transform_topics(uavs) {
        t.insert(topic, rows.div_ceil(TRANSFORM_ROWS));
    }
    t.insert(SCENE.into(), rows.div_ceil(SCENE_ROWS));
    t
}

fn number(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"))
}

fn element(msg: &Value, field: &str, k: usize, what: &str) -> f64 {
    number(&msg[field][k], &format!("{what}.{field}[{k}]"))
}

/// Reads `run.mcap` with the mcap crate and checks it against `timeseries.csv`; its start time
/// must lie in `start` (Unix ns).
fn check_against_csv(out: &Path, scenario: &Scenario, start: std::ops::RangeInclusive<u64>) {
    let (uavs, dt) = (scenario.uavs(), scenario.dt());
    let bytes = std::fs::read(out.join("run.mcap")).unwrap_or_else(|e| {
        panic!(
            "{}/run.mcap: {e} (is McapRecorder wired into the run?)",
            out.display()
        )
    });
    let table = Table::read(&out.join("timeseries.csv"));
    let n = table.rows.len();
    assert!(n > 10, "only {n} rows in timeseries.csv");
    let expected_topics = all_topics(uavs, n);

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
    let want: Vec<&String> = expected_topics.keys().collect();
    assert_eq!(got, want, "topics");
    for (topic, count) in &expected_topics {
        assert_eq!(by_topic[topic].len(), *count, "{topic}: messages");
    }

    // Summary and indexes, for seeking.
    let summary = mcap::Summary::read(&bytes)
        .expect("a summary")
        .expect("a summary section");
    let stats = summary.stats.as_ref().expect("statistics");
    let messages: usize = expected_topics.values().sum();
    assert_eq!(stats.message_count, messages as u64);
    assert_eq!(stats.channel_count as usize, expected_topics.len());
    assert_eq!(stats.schema_count, 7, "5 quadswarm, 2 Foxglove");
    assert!(!summary.chunk_indexes.is_empty(), "chunked");
    for ci in &summary.chunk_indexes {
        assert!(!ci.message_index_offsets.is_empty(), "message indexes");
    }
    let [index] = summary.metadata_indexes.as_slice() else {
        panic!(
            "one metadata record, not {}",
            summary.metadata_indexes.len()
        );
    };
    let metadata = mcap::read::metadata(&bytes, index).expect("the metadata record");
    assert_eq!(metadata.name, "quadswarm");
    let start_ns: u64 = metadata.metadata["start_ns"].parse().expect("start_ns");
    assert!(
        start.contains(&start_ns),
        "start_ns {start_ns} not in {start:?}"
    );

    // Values, tick by tick. Log times are wall-clock: the run's start plus the simulated time.
    for topic in topics(uavs) {
        let msgs = &by_topic[&topic];
        for (row, m) in msgs.iter().enumerate() {
            let t = table.get(row, "t");
            let what = format!("{topic} row {row}");
            assert_eq!(number(&m.json["t"], &what), t, "{what}: t");
            let tick = m.json["tick"].as_u64().expect("tick");
            assert_eq!(tick as f64 * dt, t, "{what}: tick");
            assert_eq!(
                m.log_time,
                start_ns + (t * 1e9).round() as u64,
                "{what}: log time"
            );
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
    let summary: Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary.json"))
            .expect("summary.json is JSON");
    check_safety(&by_topic, &table, scenario, &summary["safety"]);
    check_view(&by_topic, scenario);
}

/// The closest pair at one recorded tick, worked out here from the states' positions.
struct Approach {
    separation: f64,
    pair: [usize; 2],
    distance: f64,
    /// Per UAV (0-based), whether its envelope overlaps another's.
    overlapping: Vec<bool>,
}

/// The closest pair of envelopes `radii` at `positions`, over every pair: the normalised
/// separation is `|d ./ (a + b)|` (`[safety]`).
fn approach(positions: &[[f64; 3]], radii: &[[f64; 3]]) -> Approach {
    let mut best = Approach {
        separation: f64::INFINITY,
        pair: [0, 0],
        distance: f64::INFINITY,
        overlapping: vec![false; positions.len()],
    };
    for i in 0..positions.len() {
        for j in i + 1..positions.len() {
            let d: [f64; 3] = std::array::from_fn(|l| positions[i][l] - positions[j][l]);
            let q: [f64; 3] = std::array::from_fn(|l| d[l] / (radii[i][l] + radii[j][l]));
            let s = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            if s < 1.0 {
                (best.overlapping[i], best.overlapping[j]) = (true, true);
            }
            if s < best.separation {
                best.separation = s;
                best.pair = [i + 1, j + 1];
                best.distance = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            }
        }
    }
    best
}

/// The recorded positions of every UAV at row `row`.
fn positions_at(by_topic: &BTreeMap<String, Vec<Msg>>, uavs: usize, row: usize) -> Vec<[f64; 3]> {
    (1..=uavs)
        .map(|i| {
            array3(
                &by_topic[&format!("/uav{i}/state")][row].json["position"],
                "h",
            )
        })
        .collect()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

/// `/safety` at every recorded tick: the CSV's closest pair, and the pair worked out from the
/// recorded states, with its distance, depth and the UAVs in overlap; over the run, within what
/// `summary.json` says of every tick.
fn check_safety(
    by_topic: &BTreeMap<String, Vec<Msg>>,
    table: &Table,
    scenario: &Scenario,
    summary: &Value,
) {
    let uavs = scenario.uavs();
    let safety = &by_topic[SAFETY];
    let mut overlapped = 0;
    for (row, m) in safety.iter().enumerate() {
        let what = format!("{SAFETY} row {row}");
        let j = &m.json;
        let s = number(&j["separation"], &what);
        assert_eq!(s, table.get(row, "closest_separation"), "{what}");
        let pair = [j["pair_a"].as_u64(), j["pair_b"].as_u64()].map(|v| v.expect("a UAV id"));
        let csv_pair = ["closest_a", "closest_b"].map(|c| table.get(row, c) as u64);
        assert_eq!(pair, csv_pair, "{what}");
        let want = approach(&positions_at(by_topic, uavs, row), &scenario.envelopes);
        assert!(
            close(s, want.separation, 1e-12),
            "{what}: {s} vs {}",
            want.separation
        );
        assert_eq!(pair.map(|v| v as usize), want.pair, "{what}");
        let distance = number(&j["distance"], &what);
        assert!(close(distance, want.distance, 1e-12), "{what}: distance");
        let depth = number(&j["depth"], &what);
        if s < 1.0 {
            let reach = distance / s;
            assert!(
                close(depth, reach - distance, 1e-9),
                "{what}: depth {depth}"
            );
            assert!(depth > 0.0, "{what}: depth {depth}");
            overlapped += 1;
        } else {
            assert_eq!(depth, 0.0, "{what}");
        }
        let count = want.overlapping.iter().filter(|&&o| o).count() as u64;
        assert_eq!(j["overlapping"].as_u64(), Some(count), "{what}");
    }
    // The recorded ticks (every 10 ms) are some of the run's: no closer than its least, nor
    // much further (the envelopes close at a few m/s), and overlapping in no more ticks than
    // it counted.
    let least = safety
        .iter()
        .map(|m| number(&m.json["separation"], SAFETY))
        .fold(f64::INFINITY, f64::min);
    let every = number(&summary["min_separation"], "min_separation");
    assert!(least >= every && least <= every + 0.1, "{least} vs {every}");
    let ticks = summary["collision_ticks"]
        .as_u64()
        .expect("collision_ticks");
    assert!(
        overlapped <= ticks && (ticks > 0 || overlapped == 0),
        "{overlapped} vs {ticks}"
    );
    // The library run's wide envelopes: every UAV overlaps in the start row.
    if scenario.envelopes[0] == [0.55, 0.55, 0.3] {
        assert_eq!(safety[0].json["overlapping"].as_u64(), Some(uavs as u64));
    }
}

/// A Foxglove `time` in nanoseconds.
fn time_ns(v: &Value, what: &str) -> u64 {
    let sec = v["sec"].as_u64().unwrap_or_else(|| panic!("{what}: sec"));
    let nsec = v["nsec"].as_u64().unwrap_or_else(|| panic!("{what}: nsec"));
    assert!(nsec < 1_000_000_000, "{what}: nsec {nsec}");
    sec * 1_000_000_000 + nsec
}

fn xyz(v: &Value, what: &str) -> [f64; 3] {
    ["x", "y", "z"].map(|k| number(&v[k], &format!("{what}.{k}")))
}

fn array3(v: &Value, what: &str) -> [f64; 3] {
    std::array::from_fn(|k| number(&v[k], &format!("{what}[{k}]")))
}

/// Within half a millimetre: the scene's coordinates are rounded to the millimetre.
fn near_mm(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|l| (a[l] - b[l]).abs() <= 5e-4 + 1e-12)
}

/// The Foxglove topics against the quadswarm messages of the same tick.
fn check_view(by_topic: &BTreeMap<String, Vec<Msg>>, scenario: &Scenario) {
    let uavs = scenario.uavs();
    let reference = &by_topic["/reference"];
    let leader = &by_topic["/leader/transform"];
    for (k, m) in leader.iter().enumerate() {
        let row = k * TRANSFORM_ROWS;
        let what = format!("/leader/transform #{k}");
        assert_eq!(m.log_time, reference[row].log_time, "{what}: tick");
        assert_eq!(time_ns(&m.json["timestamp"], &what), m.log_time, "{what}");
        assert_eq!(m.json["parent_frame_id"], "world", "{what}");
        assert_eq!(m.json["child_frame_id"], "leader", "{what}");
        let n = array3(&reference[row].json["n"], "n");
        assert_eq!(xyz(&m.json["translation"], &what), n, "{what}: n");
    }
    for i in 1..=uavs {
        let state = &by_topic[&format!("/uav{i}/state")];
        let topic = format!("/uav{i}/transform");
        for (k, m) in by_topic[&topic].iter().enumerate() {
            let row = k * TRANSFORM_ROWS;
            let what = format!("{topic} #{k}");
            let s = &state[row].json;
            assert_eq!(m.log_time, state[row].log_time, "{what}: tick");
            assert_eq!(m.sequence as usize, k, "{what}: sequence");
            assert_eq!(time_ns(&m.json["timestamp"], &what), m.log_time, "{what}");
            assert_eq!(m.json["parent_frame_id"], "world", "{what}");
            assert_eq!(m.json["child_frame_id"], format!("uav{i}"), "{what}");
            let position = array3(&s["position"], "position");
            assert_eq!(xyz(&m.json["translation"], &what), position, "{what}");
            let q = quaternion_zyx(array3(&s["attitude"], "attitude"));
            let r = &m.json["rotation"];
            let got = ["x", "y", "z", "w"].map(|c| number(&r[c], &what));
            assert_eq!(got, [q.x, q.y, q.z, q.w], "{what}: rotation");
        }
    }
    let formation = Formation::new(&scenario.spec.formation, uavs);
    let edges = scenario.graph.edge_count();
    for (k, m) in by_topic[SCENE].iter().enumerate() {
        let row = k * SCENE_ROWS;
        let what = format!("/scene #{k}");
        assert_eq!(m.log_time, reference[row].log_time, "{what}: tick");
        let entities = m.json["entities"].as_array().expect("entities");
        let by_id: HashMap<&str, &Value> = entities
            .iter()
            .map(|e| (e["id"].as_str().expect("an id"), e))
            .collect();
        assert_eq!(by_id.len(), 3 + 3 * uavs, "{what}: entities");
        let n = array3(&reference[row].json["n"], "n");
        let overlapping =
            approach(&positions_at(by_topic, uavs, row), &scenario.envelopes).overlapping;
        let t = number(&reference[row].json["t"], "t");
        let slots = &by_id["slots"]["spheres"];
        for i in 1..=uavs {
            let h = array3(
                &by_topic[&format!("/uav{i}/state")][row].json["position"],
                "h",
            );
            let vehicle = by_id[format!("vehicle/uav{i}").as_str()];
            assert_eq!(vehicle["frame_id"], format!("uav{i}"), "{what}");
            assert_eq!(vehicle["frame_locked"], true, "{what}");
            assert_eq!(
                vehicle["cylinders"].as_array().map(Vec::len),
                Some(4),
                "rotors"
            );
            let f = formation.at(i - 1, t).f;
            let slot = xyz(&slots[i - 1]["pose"]["position"], &what);
            assert!(
                near_mm(slot, std::array::from_fn(|l| n[l] + f[l])),
                "{what}: slot {i} at {slot:?}, n + F_i = {n:?} + {f:?}"
            );
            check_envelope(
                by_id[format!("envelope/uav{i}").as_str()],
                scenario.envelopes[i - 1],
                &by_topic[&format!("/uav{i}/transform")][k * SCENE_ROWS / TRANSFORM_ROWS].json,
                overlapping[i - 1],
                &format!("{what}: envelope {i}"),
            );
            let trail = by_id[format!("trail/uav{i}").as_str()]["lines"][0]["points"]
                .as_array()
                .expect("trail points");
            let end = xyz(trail.last().expect("a trail point"), &what);
            assert!(
                near_mm(end, h),
                "{what}: trail {i} ends at {end:?}, h = {h:?}"
            );
        }
        let graph = &by_id["graph"]["lines"];
        assert_eq!(
            graph[0]["points"].as_array().map(Vec::len),
            Some(2 * edges),
            "{what}: a line per edge"
        );
    }
}

/// UAV `i`'s envelope in a scene update: one sphere of its radii about the vehicle, upright in
/// `world` (its pose undoes the transform's rotation), red exactly while it overlaps.
fn check_envelope(e: &Value, radii: [f64; 3], transform: &Value, overlaps: bool, what: &str) {
    assert_eq!(e["frame_id"], transform["child_frame_id"], "{what}");
    assert_eq!(e["frame_locked"], true, "{what}");
    let spheres = e["spheres"].as_array().expect("spheres");
    assert_eq!(spheres.len(), 1, "{what}");
    let sphere = &spheres[0];
    let size = xyz(&sphere["size"], what);
    assert!(
        near_mm(size, radii.map(|r| 2.0 * r)),
        "{what}: size {size:?}"
    );
    assert_eq!(xyz(&sphere["pose"]["position"], what), [0.0; 3], "{what}");
    let (p, q) = (&sphere["pose"]["orientation"], &transform["rotation"]);
    let [pw, qw] = [p, q].map(|v| number(&v["w"], what));
    let [pv, qv] = [p, q].map(|v| xyz(v, what));
    // The real part of q p: 1 (up to sign) for the identity.
    let w = qw * pw - (0..3).map(|l| qv[l] * pv[l]).sum::<f64>();
    assert!(
        (w.abs() - 1.0).abs() < 1e-12,
        "{what}: world orientation w = {w}"
    );
    let c = &sphere["color"];
    let [r, g, a] = ["r", "g", "a"].map(|k| number(&c[k], what));
    assert_eq!(r > 0.8 && g < 0.2, overlaps, "{what}: colour {c}");
    assert!(a > 0.0 && a < 0.5, "{what}: translucent, alpha {a}");
}

/// A Python 3 that has the `mcap` and `jsonschema` packages, made once per test binary; `Err`
/// says why there is none (the Python checks are then skipped, unless `QS_PYTHON=1`).
fn python() -> Result<&'static Path, &'static str> {
    static PYTHON: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    common::python_or_skip(PYTHON.get_or_init(|| {
        common::python_with(
            "python",
            &["mcap>=1.1,<2", "jsonschema>=4.18,<5"],
            "import mcap.reader, jsonschema.validators; jsonschema.Draft202012Validator",
        )
    }))
}

/// Reads `run.mcap` with the Python reader (`tests/mcap_check.py`), which also validates every
/// Foxglove message against its schema, and compares what it counted with the CSV.
fn check_with_python(out: &Path, uavs: usize, links: bool) {
    let python = match python() {
        Ok(p) => p,
        Err(why) => {
            eprintln!("skipped: the Python reader's checks: {why}");
            return;
        }
    };
    let path = out.join("run.mcap");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mcap_check.py");
    let o = Command::new(python)
        .arg(&script)
        .arg(&path)
        .output()
        .expect("python runs");
    assert!(
        o.status.success(),
        "the Python reader failed on {}: {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    let report: Value = serde_json::from_str(stdout.trim()).expect("the script's JSON");
    let rows = Table::read(&out.join("timeseries.csv")).rows.len();
    let counts = report["counts"].as_object().expect("counts");
    let mut topics = all_topics(uavs, rows);
    if links {
        topics.insert("/links".into(), rows);
    }
    assert_eq!(
        counts.len(),
        topics.len(),
        "topics seen by Python: {stdout}"
    );
    for (t, n) in &topics {
        assert_eq!(
            counts.get(t).and_then(Value::as_u64),
            Some(*n as u64),
            "{t}"
        );
    }
    assert_eq!(
        report["messages"].as_u64(),
        Some(topics.values().sum::<usize>() as u64),
        "message count in the summary"
    );
    // `/safety` against the states and the scene's envelopes, independently of the crate.
    let py = &report["safety"];
    assert_eq!(py["messages"].as_u64(), Some(rows as u64), "{stdout}");
    assert_eq!(py["checked"].as_u64(), Some(rows as u64), "{stdout}");
    let csv = Table::read(&out.join("timeseries.csv"));
    let least = (0..rows)
        .map(|r| csv.get(r, "closest_separation"))
        .fold(f64::INFINITY, f64::min);
    assert_eq!(py["min_separation"].as_f64(), Some(least), "{stdout}");
    assert!(least > 0.5 && least < 3.0, "the least separation {least}");
    // Every message of every Foxglove topic went through the schema check.
    let validated = report["validated"].as_object().expect("validated");
    let mut foxglove = transform_topics(uavs);
    foxglove.push(SCENE.into());
    assert_eq!(validated.len(), foxglove.len(), "validated: {stdout}");
    for t in &foxglove {
        assert_eq!(
            validated.get(t).and_then(Value::as_u64),
            Some(topics[t] as u64),
            "{t} validated"
        );
    }
}

#[test]
fn library_run_mcap_matches_csv() {
    let scenario = short_scenario();
    let out = out_dir("lib");
    run_library(&scenario, &out);
    let rows = Table::read(&out.join("timeseries.csv")).rows.len() as u64;
    assert_eq!(rows, scenario.ticks.div_ceil(scenario.spec.output.every));
    check_against_csv(&out, &scenario, LIBRARY_START_NS..=LIBRARY_START_NS);
    check_with_python(&out, scenario.uavs(), false);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn binary_run_writes_mcap() {
    let out = out_dir("bin");
    let out_s = out.display().to_string();
    let before = unix_ns();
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
    // The run stamps its start with the clock, between our two readings.
    check_against_csv(&out, &scenario, before..=unix_ns());
    check_with_python(&out, scenario.uavs(), false);
    let _ = std::fs::remove_dir_all(&out);
}

fn unix_ns() -> u64 {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("a clock after 1970");
    u64::try_from(d.as_nanos()).expect("before 2554")
}

/// A run over processes whose edge 2-3 is down from 1 s to 2 s and whose messages are 20 ms
/// late: `/links` says so tick by tick (read with the `mcap` crate, and validated by the Python
/// reader), the 3-D scene draws that edge dashed only while it is down, and the run draws
/// `plots/links.png`.
#[test]
fn a_run_with_links_records_their_state_and_draws_it() {
    let path = repo().join(CONFIG);
    let text = std::fs::read_to_string(&path).expect("the config");
    let text = text
        .replace("duration = 120.0", "duration = 3.0")
        .replace("settle_time = 110.0", "settle_time = 2.0");
    let all = "[[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]]";
    let text = format!(
        "{text}\n[links]\ndelay = 20\n\
         [[links.schedule]]\nat = 1.0\nedges = [[1, 2], [3, 4], [4, 5], [5, 1]]\n\
         [[links.schedule]]\nat = 2.0\nedges = {all}\n"
    );
    let out = out_dir("links");
    std::fs::create_dir_all(&out).expect("the folder");
    let file = out.join("links.toml");
    std::fs::write(&file, text).expect("the scenario");
    let run_dir = out.join("run");
    let r = Command::new(BIN)
        .args(["run", "--quiet", "--out"])
        .arg(&run_dir)
        .arg(&file)
        .output()
        .expect("the quadswarm binary runs");
    assert!(
        matches!(r.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let bytes = std::fs::read(run_dir.join("run.mcap")).expect("run.mcap");
    let (mut links, mut scenes) = (0, 0);
    let start = first_scene_ns(&bytes);
    for m in mcap::MessageStream::new(&bytes).expect("a readable MCAP") {
        let m = m.expect("a message");
        let json: Value = serde_json::from_slice(&m.data).expect("JSON");
        match m.channel.topic.as_str() {
            "/links" => {
                let k = json["tick"].as_u64().expect("tick");
                let down = (1000..2000).contains(&k);
                for e in json["edges"].as_array().expect("edges") {
                    let between = (e["between"][0].as_u64(), e["between"][1].as_u64());
                    let expected = !(down && between == (Some(2), Some(3)));
                    assert_eq!(e["up"].as_bool(), Some(expected), "tick {k}: {e}");
                }
                for l in json["links"].as_array().expect("links") {
                    let pair = (l["from"].as_u64(), l["to"].as_u64());
                    let across = matches!(pair, (Some(2), Some(3)) | (Some(3), Some(2)));
                    // The last message over 2-3 before it went down was sent at tick 999.
                    let expected = match k {
                        0..20 => None,
                        1020..2020 if across => Some(k - 999),
                        _ => Some(20),
                    };
                    assert_eq!(l["age"].as_u64(), expected, "tick {k}: {l}");
                }
                // The leader link has its own delay, none here.
                assert_eq!(json["leader"][0]["age"].as_u64(), Some(0));
                links += 1;
            }
            "/scene" => {
                let t = json["entities"]
                    .as_array()
                    .and_then(|e| e.iter().find(|e| e["id"] == "graph"))
                    .expect("the graph entity");
                let dashed = t["lines"][1]["points"].as_array().expect("dashed").len();
                // Log times are tick 0's plus the simulated time (1 ms ticks).
                let tick = (m.log_time - start) / 1_000_000;
                let down = (1000..2000).contains(&tick);
                assert_eq!(
                    dashed > 0,
                    down,
                    "scene at tick {tick}: {dashed} dashed points"
                );
                scenes += 1;
            }
            _ => {}
        }
    }
    assert_eq!((links, scenes), (300, 30));
    for f in ["links.png", "links.svg"] {
        assert!(run_dir.join("plots").join(f).is_file(), "plots/{f}");
    }
    check_with_python(&run_dir, 5, true);
    let _ = std::fs::remove_dir_all(&out);
}

/// The log time (Unix ns) of the first scene update: tick 0's.
fn first_scene_ns(bytes: &[u8]) -> u64 {
    mcap::MessageStream::new(bytes)
        .expect("a readable MCAP")
        .map(|m| m.expect("a message"))
        .find(|m| m.channel.topic == "/scene")
        .map(|m| m.log_time)
        .expect("a scene update")
}
