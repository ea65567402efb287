//! Leaders at the speeds people fly: a generated swarm follows a fast circle and a fast
//! figure-eight over processes, within the battery's calm target, bit for bit as in process;
//! `check` says what a path needs before the run, and a path past the acceleration limit is
//! named in the verdict instead of a bare "not converged".

mod common;

use std::path::Path;

use common::{assert_cleaned_up, generated, out_dir, quadswarm, run, summary, text};

/// The largest window max of any UAV in a run's summary.json.
fn worst_window_max(out: &Path) -> f64 {
    summary(out)["uavs"]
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
        let config_s = config.display().to_string();
        let (p, i) = (
            out_dir(&format!("{name}-proc")),
            out_dir(&format!("{name}-inproc")),
        );
        let rp = run(&config_s, &p, false);
        assert_eq!(rp.status.code(), Some(0), "{name}: {}", text(&rp.stderr));
        let worst = worst_window_max(&p);
        assert!(worst < 0.05, "{name}: window max {worst} m");
        let ri = run(&config_s, &i, true);
        assert_eq!(ri.status.code(), Some(0), "{name} in process");
        let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
        assert!(
            csv(&p) == csv(&i),
            "{name}: processes and in process differ"
        );
        assert_cleaned_up(&p);
        for d in [&p, &i] {
            let _ = std::fs::remove_dir_all(d);
        }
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
    assert_eq!(r.status.code(), Some(3), "{said}");
    assert!(
        said.contains("NOT CONVERGED") && said.contains("(an infeasible path)"),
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
