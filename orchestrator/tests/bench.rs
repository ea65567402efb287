//! `quadswarm bench`, briefly: the report is complete (every section a user of the bench needs, with
//! numbers that hang together) and the process run gave the in-process numbers bit for bit.
//! No timing thresholds: speed is claimed in BENCHMARKS.md, never asserted here.

mod common;

use common::{assert_cleaned_up, out_dir, quadswarm, text};
use serde_json::Value;

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

fn assert_quantiles(q: &Value, what: &str) {
    let keys = ["p50_us", "p90_us", "p99_us", "p999_us", "max_us"];
    let vals: Vec<f64> = keys.iter().map(|k| num(q, k)).collect();
    assert!(vals[0] > 0.0, "{what}: p50 {q}");
    assert!(
        vals.windows(2).all(|w| w[0] <= w[1]),
        "{what}: not ordered: {q}"
    );
    assert!(num(q, "samples") >= 1.0, "{what}: no samples");
}

#[test]
fn bench_reports_every_section_and_matches_inproc() {
    let out = out_dir("bench-p5");
    let out_s = out.display().to_string();
    let r = quadswarm(&[
        "bench",
        "configs/paper5.toml",
        "--ticks",
        "600",
        "--rounds",
        "300",
        "--json",
        "--quiet",
        "--out",
        &out_s,
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
    let v: Value = serde_json::from_slice(&r.stdout).expect("--json prints one JSON object");
    assert_eq!(v["ticks"], 600);
    assert_eq!(
        v["identical_to_inproc"], true,
        "process run differs from in process"
    );
    let tps = num(&v, "ticks_per_s");
    assert!(tps > 0.0 && tps.is_finite());
    let rtf = num(&v, "real_time_factor");
    assert!((rtf - tps * num(&v, "dt_s")).abs() <= 1e-9 * rtf.max(1.0));
    assert_quantiles(&v["tick"], "tick");
    assert_eq!(v["tick"]["samples"], 600, "one wall time per tick");
    for hop in [
        "plant_to_agent",
        "leader_to_agent",
        "agent_to_neighbour",
        "agent_to_plant",
        "to_orchestrator",
    ] {
        assert_quantiles(&v["hops"][hop], hop);
    }
    // Every state reaches its agent once per tick, with paper5's 5 UAVs.
    assert!(num(&v["hops"]["plant_to_agent"], "samples") >= 5.0 * 600.0);
    let costs = v["costs"].as_array().expect("costs");
    assert_eq!(costs.len(), 12, "the orchestrator and 11 roles");
    for c in costs {
        assert!(num(c, "cpu_s") >= 0.0, "{c}");
        assert!(c["voluntary_switches"].as_u64().is_some(), "{c}");
    }
    // Agents wait for their inputs every tick: they switch at least once a tick.
    let agent = costs
        .iter()
        .find(|c| c["process"] == "agent-1")
        .expect("agent-1");
    assert!(num(agent, "switches_per_tick") >= 0.5, "{agent}");
    assert!(num(&v["inproc"], "ratio") > 0.0);
    let floor = v["transport_floor"].as_array().expect("transport_floor");
    assert_eq!(floor.len(), 2, "block and spin");
    for f in floor {
        assert_eq!(f["round_trips"], 300);
        assert!(num(f, "rtt_p50_us") > 0.0 && num(f, "rtt_p50_us") <= num(f, "rtt_p99_us"));
        assert!((num(f, "hop_us") - num(f, "rtt_p50_us") / 2.0).abs() < 1e-9);
    }
    assert!(out.join("bench.json").exists());
    assert_cleaned_up(&out);
}

#[test]
fn sweep_writes_a_row_per_size_graph_and_wait_and_a_figure() {
    let out = out_dir("bench-sweep");
    let out_s = out.display().to_string();
    let r = quadswarm(&[
        "bench",
        "--sweep",
        "3,4",
        "--waits",
        "auto,block",
        "--ticks",
        "300",
        "--quiet",
        "--out",
        &out_s,
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
    let rows: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).expect("json"))
            .expect("sweep.json");
    let rows = rows.as_array().expect("rows");
    assert_eq!(
        rows.len(),
        8,
        "ring and random, 3 and 4 UAVs, auto and block"
    );
    for row in rows {
        assert_eq!(row["identical_to_inproc"], true, "{row}");
        assert_eq!(
            row["processes"].as_u64(),
            row["uavs"].as_u64().map(|n| 2 * n + 1)
        );
        let per_uav_tick = 1e6 / num(row, "ticks_per_s") / num(row, "uavs");
        assert!(
            (num(row, "us_per_uav_tick") - per_uav_tick).abs() < 1e-6 * per_uav_tick,
            "{row}"
        );
        assert!(num(row, "startup_s") > 0.0);
    }
    let waits: Vec<&str> = rows.iter().filter_map(|r| r["wait"].as_str()).collect();
    assert_eq!(waits.iter().filter(|&&w| w == "auto").count(), 4);
    assert_eq!(waits.iter().filter(|&&w| w == "block").count(), 4);
    let table = std::fs::read_to_string(out.join("sweep.md")).expect("sweep.md");
    assert_eq!(table.lines().count(), 2 + 8, "{table}");
    let png = std::fs::read(out.join("sweep.png")).expect("sweep.png");
    assert!(png.starts_with(b"\x89PNG"), "not a PNG");
    assert_cleaned_up(&out.join("ring3"));
}

#[test]
fn bench_refuses_more_ticks_than_the_scenario_has() {
    let out = out_dir("bench-bad");
    let out_s = out.display().to_string();
    let r = quadswarm(&[
        "bench",
        "configs/paper5.toml",
        "--ticks",
        "999999999",
        "--out",
        &out_s,
    ]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("--ticks 999999999"), "{err}");
}
