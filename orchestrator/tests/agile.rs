//! Leaders at the speeds people fly: a generated swarm follows a fast circle and a fast
//! figure-eight over processes, within the battery's calm target, bit for bit as in process;
//! `check` says what a path needs before the run, and a path past the acceleration limit is
//! named in the verdict instead of a bare "not converged".

mod common;

use common::{assert_process_equals_inproc, generated, out_dir, quadswarm, summary, text};

/// The largest window max of any UAV in a run's summary.json.
fn worst_window_max(summary: &serde_json::Value) -> f64 {
    summary["uavs"]
        .as_array()
        .expect("uavs")
        .iter()
        .map(|u| u["window_max"].as_f64().expect("a window max"))
        .fold(0.0, f64::max)
}

/// 7 UAVs on a star around a 3 m circle at 2.4 m/s (0.8 rad/s, 1.92 m/s^2), and 9 on a ring
/// along a figure-eight at 3 m/s: both converge over processes to within the calm target
/// (0.05 m over the check window) and give the in-process run's bytes.
#[test]
fn fast_leaders_are_tracked_over_processes_as_in_process() {
    let dir = out_dir("agile");
    let cases: [(&str, &[&str]); 2] = [
        (
            "star7-fast-circle",
            &[
                "--uavs",
                "7",
                "--graph",
                "star",
                "--trajectory",
                "circle",
                "--speed",
                "2.4",
            ],
        ),
        (
            "ring9-fast-eight",
            &[
                "--uavs",
                "9",
                "--graph",
                "ring",
                "--leader-count",
                "2",
                "--trajectory",
                "lemniscate",
                "--speed",
                "3",
                "--radius",
                "6",
            ],
        ),
    ];
    for (name, args) in cases {
        let mut all = args.to_vec();
        // The full 120 s: the check window's halves must not be shorter than the path's
        // period (17.8 s for the figure-eight) for "not growing" to compare like with like.
        all.extend(["--seed", "5", "--offset", "2"]);
        let config = generated(&dir, name, &all);
        let summary = assert_process_equals_inproc(&config, name, 120_000);
        assert_eq!(summary["outcome"], "converged", "{name}: {summary}");
        let worst = worst_window_max(&summary);
        assert!(worst < 0.05, "{name}: window max {worst} m");
    }
}

/// `check` prints the leader's peaks against the accel limit and the thrust, and flags a path
/// the vehicles cannot fly; the run of that path names the reason in its verdict and in
/// summary.json.
#[test]
fn an_infeasible_path_is_named_by_check_and_by_the_verdict() {
    let dir = out_dir("infeasible");
    let config = generated(
        &dir,
        "star5",
        &[
            "--uavs",
            "5",
            "--graph",
            "star",
            "--trajectory",
            "circle",
            "--duration",
            "6",
        ],
    );
    let config_s = config.display().to_string();
    let ok = quadswarm(&["check", &config_s]);
    assert!(ok.status.success(), "{}", text(&ok.stderr));
    let said = text(&ok.stdout) + &text(&ok.stderr);
    assert!(
        said.contains("peak speed 0.300 m/s, peak acceleration 0.030 m/s^2"),
        "{said}"
    );
    assert!(said.contains(": feasible"), "{said}");

    // 1.2 rad/s on 3 m: 4.32 m/s^2 on x and y, past the 3 m/s^2 accel limit.
    let fast = ["--set", "trajectory.omega=1.2"];
    let bad = quadswarm(&[&["check", &config_s][..], &fast[..]].concat());
    let said = text(&bad.stdout) + &text(&bad.stderr);
    assert!(bad.status.success(), "the file is valid: {said}");
    assert!(
        said.contains("INFEASIBLE: the path needs 4.320 m/s^2 on x, above the controller's accel_limit of 3 m/s^2"),
        "{said}"
    );

    let out = dir.join("run");
    let out_s = out.display().to_string();
    let r = quadswarm(
        &[
            &["run", "--inproc", &config_s, "--out", &out_s][..],
            &fast[..],
        ]
        .concat(),
    );
    let said = text(&r.stdout) + &text(&r.stderr);
    // A swarm that cannot keep up bunches: whether its envelopes touch or not, the check fails
    // (3, or 6 for a collision, which outranks it) and the verdict says why.
    assert!(matches!(r.status.code(), Some(3 | 6)), "{said}");
    assert!(
        (said.contains("NOT CONVERGED") && said.contains("(an infeasible path)"))
            || said.contains("COLLISION: "),
        "{said}"
    );
    assert!(
        said.contains("the path is infeasible for this swarm: the path needs 4.320 m/s^2 on x"),
        "{said}"
    );
    let reasons = summary(&out)["infeasible"].clone();
    assert_eq!(
        reasons.as_array().map(Vec::len),
        Some(2),
        "x and y: {reasons}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
