//! The threads runtime: every role in a thread of the orchestrator, in the same lockstep as
//! the processes, over the in-process transport backend. Same bytes as the other runtimes
//! (the seam carries the protocol, whatever the backend), and a failing role is named.

mod common;

use common::{out_dir, quadswarm, text};

fn run_threads(
    config: &str,
    tag: &str,
    extra: &[&str],
) -> (std::path::PathBuf, std::process::Output) {
    let out = out_dir(tag);
    let out_s = out.display().to_string();
    let mut args = vec!["run", config, "--out", &out_s, "--quiet", "--threads"];
    args.extend_from_slice(extra);
    (out.clone(), quadswarm(&args))
}

fn timeseries(out: &std::path::Path) -> Vec<u8> {
    std::fs::read(out.join("timeseries.csv")).expect("timeseries.csv")
}

/// A path of 8 UAVs (the deepest bundled graph: 7 hops from the leader) over threads, with the
/// busiest wait strategy, is byte-identical to the in-process run.
#[test]
fn threads_are_byte_identical_to_inproc_on_a_deep_graph() {
    let (th, r) = run_threads("configs/line8.toml", "th-line8", &["--wait", "spin"]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
    let inproc = out_dir("th-line8-inproc");
    let out_s = inproc.display().to_string();
    let r = quadswarm(&[
        "run",
        "configs/line8.toml",
        "--out",
        &out_s,
        "--quiet",
        "--inproc",
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
    assert!(
        timeseries(&th) == timeseries(&inproc),
        "threads and inproc differ: {} vs {}",
        th.display(),
        inproc.display()
    );
}

/// A role that fails is named, with its tick, and the run ends with an error.
#[test]
fn a_failing_role_thread_is_named() {
    let (_, r) = run_threads(
        "configs/paper5.toml",
        "th-fail",
        &["--inject", "fail:agent:3@40"],
    );
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("agent-3 failed"), "{err}");
    assert!(err.contains("tick 40"), "{err}");
    // A fault only a process can carry out is refused up front.
    let (_, r) = run_threads(
        "configs/paper5.toml",
        "th-kill",
        &["--inject", "kill:agent:3@40"],
    );
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("only nan and fail faults exist in threads"),
        "{err}"
    );
}
