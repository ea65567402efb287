//! Collision envelopes end to end: vehicles that swap places collide without the safety layer
//! (the verdict says COLLISION with the pair and the run exits 6) and pass each other with it,
//! over processes as in process; a formation whose slots overlap is refused before flying.

mod common;

use std::path::Path;

use common::{assert_process_equals_inproc, generated, out_dir, quadswarm, run, summary, text};

/// The generated scenario without its safety layer (the same file, that one line removed).
fn without_layer(config: &Path) -> std::path::PathBuf {
    let t = std::fs::read_to_string(config).expect("scenario");
    assert!(
        t.contains("safety_filter = "),
        "the recommended set has the layer"
    );
    let stripped: String = t
        .lines()
        .filter(|l| !l.starts_with("safety_filter"))
        .map(|l| format!("{l}\n"))
        .collect();
    let path = config.with_file_name("without-layer.toml");
    std::fs::write(&path, stripped).expect("write");
    path
}

/// Two UAVs that start each at the other's slot, head on, over processes.
#[test]
fn two_uavs_swapping_head_on_collide_without_the_layer_and_pass_with_it() {
    let dir = out_dir("safety-swap2");
    let with = generated(
        &dir,
        "swap2",
        &[
            "--uavs",
            "2",
            "--graph",
            "path",
            "--trajectory",
            "hover",
            "--offset",
            "0",
            "--crossing",
            "--duration",
            "20",
        ],
    );
    let without = without_layer(&with);

    let out = dir.join("without");
    let r = run(&without.display().to_string(), &out, false);
    let stdout = text(&r.stdout);
    assert_eq!(r.status.code(), Some(6), "{stdout}\n{}", text(&r.stderr));
    assert!(
        stdout.contains("COLLISION: ") && stdout.contains("UAVs 1 and 2"),
        "{stdout}"
    );
    let s = summary(&out);
    assert_eq!(s["outcome"], "collision");
    let first = &s["safety"]["first_collision"];
    assert_eq!(first["pair"], serde_json::json!([1, 2]));
    assert!(first["tick"].as_u64().is_some_and(|k| k > 0), "{first}");
    assert!(s["safety"]["min_separation"].as_f64().expect("min") < 0.5);
    for u in s["uavs"].as_array().expect("uavs") {
        assert!(u["overlap_ticks"].as_u64().expect("overlap") > 0, "{u}");
    }

    let out = dir.join("with");
    let r = run(&with.display().to_string(), &out, false);
    let stdout = text(&r.stdout);
    assert_eq!(r.status.code(), Some(0), "{stdout}\n{}", text(&r.stderr));
    assert!(stdout.contains("no envelopes overlapped"), "{stdout}");
    let s = summary(&out);
    assert_eq!(s["outcome"], "converged");
    assert!(s["safety"]["first_collision"].is_null());
    assert!(s["safety"]["min_separation"].as_f64().expect("min") >= 1.0);
    // Both reached the other's place: their formation errors are within the tolerance.
    for u in s["uavs"].as_array().expect("uavs") {
        assert!(u["final_error"].as_f64().expect("error") < 0.05, "{u}");
        assert_eq!(u["overlap_ticks"], 0);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Four UAVs that each start at the slot across the formation, all through its centre.
#[test]
fn four_uavs_swapping_through_the_centre_pass_with_the_layer() {
    let dir = out_dir("safety-swap4");
    let with = generated(
        &dir,
        "swap4",
        &[
            "--uavs",
            "4",
            "--graph",
            "complete",
            "--trajectory",
            "hover",
            "--offset",
            "0",
            "--crossing",
            "--duration",
            "20",
        ],
    );
    let without = without_layer(&with);
    let out = dir.join("without");
    let r = run(&without.display().to_string(), &out, true);
    assert_eq!(r.status.code(), Some(6), "{}", text(&r.stdout));
    // Stopping at the first overlap: the run ends there, and still says COLLISION.
    let out = dir.join("stop");
    let r = quadswarm(&[
        "run",
        &without.display().to_string(),
        "--inproc",
        "--quiet",
        "--out",
        &out.display().to_string(),
        "--set",
        "safety.on_collision=\"stop\"",
    ]);
    assert_eq!(r.status.code(), Some(6), "{}", text(&r.stderr));
    let s = summary(&out);
    let first = s["safety"]["first_collision"]["tick"]
        .as_u64()
        .expect("tick");
    assert_eq!(
        s["ticks_run"].as_u64(),
        Some(first + 1),
        "stopped at the first overlap"
    );

    let out = dir.join("with");
    let r = run(&with.display().to_string(), &out, true);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stdout));
    let s = summary(&out);
    assert!(s["safety"]["min_separation"].as_f64().expect("min") >= 1.0);
    assert!(
        s["safety"]["deadlocks"]
            .as_array()
            .expect("deadlocks")
            .is_empty()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The layer's sensing (the traffic the leader's process sends every agent) gives the same
/// bits over processes as in process, on a swarm whose layer acts.
#[test]
fn the_layer_flies_the_same_bits_over_processes_as_in_process() {
    let dir = out_dir("safety-bits");
    let config = generated(
        &dir,
        "cross6",
        &[
            "--uavs",
            "6",
            "--graph",
            "ring",
            "--trajectory",
            "hover",
            "--offset",
            "0.5",
            "--crossing",
            "--duration",
            "4",
        ],
    );
    let s = assert_process_equals_inproc(&config, "safety-bits", 4000);
    assert!(
        s["safety"]["min_separation"].as_f64().expect("min") < 2.0,
        "the layer acted"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `check` refuses a formation whose slots overlap, naming the key and the pair.
#[test]
fn check_refuses_a_formation_whose_slots_overlap() {
    let r = quadswarm(&[
        "check",
        "configs/paper5.toml",
        "--set",
        "formation.radius=0.3",
    ]);
    assert_eq!(r.status.code(), Some(1));
    let err = text(&r.stderr);
    assert!(
        err.contains("key `formation`") && err.contains("slots of UAVs") && err.contains("overlap"),
        "{err}"
    );
    // The shipped scenario loads, and check says where its paths cross.
    let r = quadswarm(&["check", "configs/paper5.toml"]);
    assert!(r.status.success());
    let out = text(&r.stdout);
    assert!(
        out.contains("clearance") && out.contains("cross within"),
        "{out}"
    );
}
