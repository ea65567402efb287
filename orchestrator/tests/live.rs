//! `run --live`: a viewer written from the published Foxglove WebSocket protocol
//! (`tests/live_client.py`, on the Python `websockets` package in a venv of its own) watches a
//! run over processes: the channels of run.mcap are advertised, a transform and a scene update
//! decode to the tick they belong to, the viewer pauses and resumes the run, a late viewer gets
//! the scene at once while it is paused, the player's speed sets the pace, and a viewer that
//! never reads or one that vanishes mid-run does not hold the swarm back. The run (line8, as a
//! user would watch it) prints its verdict as without a viewer, and its results equal those of
//! a run in process without any viewer, bit for bit.
//!
//! Without `python3` or its `venv` module the viewer's checks are skipped with the reason,
//! unless `QS_PYTHON=1` (as `.ci/run` sets) makes that a failure; the bits are compared anyway.
#![cfg(feature = "live")]

mod common;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;

use common::{BIN, out_dir, quadswarm, repo, shortened, text};
use serde_json::Value;

/// A Python with `websockets`, or why there is none.
fn python() -> Result<&'static Path, &'static str> {
    static PYTHON: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    common::python_or_skip(PYTHON.get_or_init(|| {
        common::python_with(
            "python-websockets",
            &["websockets>=13,<16"],
            "import websockets.sync.client",
        )
    }))
}

/// A port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A child killed when the test ends, however it ends.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn viewer(python: &Path, mode: &str, port: u16) -> Command {
    let mut c = Command::new(python);
    c.arg(repo().join("orchestrator/tests/live_client.py"))
        .arg(mode)
        .arg(port.to_string());
    c
}

#[test]
fn a_viewer_we_did_not_write_watches_pauses_and_resumes_without_changing_a_bit() {
    let dir = out_dir("live");
    let config = shortened("configs/line8.toml", 12.0, &dir);
    let config_s = config.display().to_string();
    let port = free_port();
    let live_dir = dir.join("live");
    let python = python();
    // The run at 2x real time over processes: 6 s of wall-clock time at most, plus the pause.
    let run = Command::new(BIN)
        .args(["run", "--realtime", "2", "--live"])
        .arg(format!("127.0.0.1:{port}"))
        .arg("--out")
        .arg(&live_dir)
        .arg(&config)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the run starts");
    let stuck = python.ok().map(|p| {
        Killed(
            viewer(p, "stuck", port)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("the stuck viewer starts"),
        )
    });
    let vanished = python.ok().map(|p| {
        viewer(p, "vanish", port)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the vanishing viewer starts")
    });
    let report = match python {
        Ok(p) => {
            let o = viewer(p, "watch", port).output().expect("the viewer runs");
            let out = text(&o.stdout);
            Some(
                serde_json::from_str::<Value>(out.trim()).unwrap_or_else(|e| {
                    panic!(
                        "the viewer's report {out:?} is not JSON ({e}); stderr: {}",
                        text(&o.stderr)
                    )
                }),
            )
        }
        Err(why) => {
            eprintln!("skipped: the independent viewer's checks: {why}");
            None
        }
    };
    let done = run.wait_with_output().expect("the run ends");
    drop(stuck);
    if let Some(mut v) = vanished {
        assert!(v.wait().expect("the vanishing viewer ends").success());
    }
    assert!(
        matches!(done.status.code(), Some(0 | 3)),
        "{}",
        text(&done.stderr)
    );
    // The verdict and the summary table as without a viewer.
    let said = text(&done.stdout);
    assert!(said.contains("CONVERGED"), "{said}");
    assert!(said.contains("window max"), "{said}");

    // The same scenario in process, no viewer: the same bits.
    let plain = dir.join("plain");
    let plain_s = plain.display().to_string();
    let r = quadswarm(&["run", "--inproc", "--quiet", "--out", &plain_s, &config_s]);
    assert_eq!(r.status.code(), done.status.code(), "{}", text(&r.stderr));
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    assert!(
        csv(&live_dir) == csv(&plain),
        "watched over processes and unwatched in process differ"
    );

    let Some(report) = report else { return };
    eprintln!("the viewer's report: {report}");
    let caps: Vec<&str> = report["capabilities"]
        .as_array()
        .expect("capabilities")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(
        caps.contains(&"playbackControl") && caps.contains(&"time"),
        "{caps:?}"
    );
    let topics: Vec<&str> = report["topics"]
        .as_array()
        .expect("topics")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    let mut expected = vec!["/leader/transform", "/reference", "/safety", "/scene"];
    let per_uav: Vec<String> = (1..=8)
        .flat_map(|i| {
            ["command", "controller", "state", "transform"].map(|k| format!("/uav{i}/{k}"))
        })
        .collect();
    expected.extend(per_uav.iter().map(String::as_str));
    expected.sort_unstable();
    assert_eq!(topics, expected, "the channels of run.mcap");
    assert_eq!(report["encodings"], serde_json::json!(["json"]));
    assert_eq!(report["schemas"]["/scene"], "foxglove.SceneUpdate");
    assert_eq!(report["schemas"]["/uav1/state"], "quadswarm.PlantState");

    // A transform of the tick of the state with its log time: its translation is that state's
    // position, exactly; a scene update on a scene tick (10 Hz: every 100th), every entity
    // stamped with it.
    let tr = &report["transform"];
    assert_eq!(tr["timestamp_is_log_time"], true, "{report}");
    assert_eq!(tr["translation_is_position"], true, "{report}");
    assert_eq!(tr["tick"].as_u64().map(|k| k % 50), Some(0), "{report}");
    let scene = &report["scene"];
    assert_eq!(scene["tick"].as_u64().map(|k| k % 100), Some(0), "{report}");
    assert_eq!(scene["stamps_are_log_time"], true, "{report}");
    let ids: Vec<&str> = scene["ids"]
        .as_array()
        .expect("ids")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(
        ids.contains(&"graph") && ids.contains(&"vehicle/uav1"),
        "{ids:?}"
    );

    // Paused: the run answers paused, and no tick beyond the one it stood at comes for 1.5 s;
    // a late viewer gets the scene at once; resumed, the ticks go on.
    assert_eq!(report["paused_state"]["status"], 1, "{report}");
    let at = report["tick_at_pause"]
        .as_u64()
        .expect("a tick at the pause");
    let held: Vec<u64> = report["ticks_while_paused"]
        .as_array()
        .expect("ticks")
        .iter()
        .filter_map(Value::as_u64)
        .collect();
    assert!(
        held.iter().all(|&k| k <= at),
        "ticks {held:?} after the pause at {at}"
    );
    assert_eq!(report["late_viewer_scene"], true, "{report}");
    assert_eq!(report["resumed_state"]["status"], 0, "{report}");
    let after = report["tick_after_resume"].as_u64().expect("ticks after");
    assert!(after > at, "no tick after resuming: {after} <= {at}");

    // The player's speed is the run's: the state reports it, 1x is paced to real time, and
    // 4x is not held to 1x's pace (1 000 and 4 000 ticks/s when the pacing holds; on a loaded
    // machine 4x has measured 1 800-2 000, so the bound is well below that: this checks that
    // the speed is applied, not how fast the machine is).
    let speeds = &report["speeds"];
    let rate = |s: &str| speeds[s]["ticks_per_s"].as_f64().expect("a tick rate");
    assert_eq!(speeds["4.0"]["state_speed"], 4.0, "{report}");
    assert!(rate("1.0") < 1500.0, "{report}");
    assert!(rate("4.0") > 1.25 * rate("1.0"), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_live_view_off_this_machine_is_refused() {
    let r = quadswarm(&["run", "--live", "0.0.0.0:8765", "--inproc"]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r.stderr));
    let e = text(&r.stderr);
    assert!(
        e.contains("no authentication") && e.contains("ssh -L"),
        "{e}"
    );
    let r = quadswarm(&["run", "--realtime", "0", "--inproc"]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r.stderr));
}
