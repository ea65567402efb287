//! Process runs equal in-process runs on any graph: the lockstep bound (quadswarm::lockstep)
//! holds however deep the graph is, so no queue overflows and no process stalls, and the
//! outputs are the same bytes.

mod common;

use std::path::Path;

use common::{assert_cleaned_up, assert_process_equals_inproc, generated, out_dir, run};

/// The path of 8 UAVs (7 hops from the leader) for its full 120 s: it stalled at tick 4
/// before the lockstep bound held for every graph.
#[test]
fn line8_over_processes_equals_inproc_for_its_full_length() {
    let config = common::repo().join("configs/line8.toml");
    assert_process_equals_inproc(&config, "line8", 120_000);
}

#[test]
fn generated_star_complete_and_random_graphs_over_processes_equal_inproc() {
    let dir = out_dir("graphs");
    let cases: [(&str, &[&str]); 4] = [
        (
            "star7",
            &[
                "--uavs",
                "7",
                "--graph",
                "star",
                "--hub",
                "4",
                "--trajectory",
                "helix",
            ],
        ),
        (
            "complete6",
            &[
                "--uavs",
                "6",
                "--graph",
                "complete",
                "--leader-count",
                "2",
                "--trajectory",
                "circle",
            ],
        ),
        (
            "random12",
            &[
                "--uavs",
                "12",
                "--graph",
                "random",
                "--seed",
                "7",
                "--disturbance",
                "paper",
            ],
        ),
        // Directed reach: a path is the deepest graph of its size.
        (
            "path10",
            &["--uavs", "10", "--graph", "path", "--trajectory", "circle"],
        ),
    ];
    for (name, args) in cases {
        let mut all = args.to_vec();
        // Close to the formation: the controller is not yet robust far from it (the battery's envelope),
        // and a diverged run would stop before the lockstep has been exercised.
        all.extend_from_slice(&["--duration", "8", "--offset", "0.3"]);
        let config = generated(&dir, name, &all);
        assert_process_equals_inproc(&config, name, 8_000);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// 40 UAVs on a random graph: 81 processes for a short run.
#[test]
fn a_swarm_of_40_over_processes_equals_inproc() {
    let dir = out_dir("swarm40");
    let config = generated(
        &dir,
        "random40",
        &[
            "--uavs",
            "40",
            "--graph",
            "random",
            "--seed",
            "11",
            "--duration",
            "2",
            "--offset",
            "0.3",
        ],
    );
    assert_process_equals_inproc(&config, "random40", 2_000);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The in-process runtime steps a tick's UAVs on several threads: the same bytes on one
/// core, on two, and on more threads than the machine has cores, on a disturbed swarm whose
/// links delay, drop and switch (the links' draws are each agent's own).
#[test]
fn in_process_on_every_core_gives_the_bytes_of_one_core() {
    let dir = out_dir("cores");
    let config = generated(
        &dir,
        "random30",
        &[
            "--uavs",
            "30",
            "--graph",
            "random",
            "--seed",
            "5",
            "--disturbance",
            "paper",
            "--delay",
            "5",
            "--drop",
            "0.1",
            "--switching",
            "0.5,1",
            "--duration",
            "3",
            "--offset",
            "0.3",
        ],
    );
    let config_s = config.display().to_string();
    let csv = |cores: &str| {
        let out = dir.join(format!("cores{cores}"));
        let out_s = out.display().to_string();
        let r = common::quadswarm(&[
            "run", &config_s, "--inproc", "--cores", cores, "--out", &out_s, "--quiet",
        ]);
        assert_ne!(r.status.code(), Some(1), "{}", common::text(&r.stderr));
        assert_eq!(common::summary(&out)["ticks_run"].as_u64(), Some(3000));
        std::fs::read(out.join("timeseries.csv")).expect("timeseries.csv")
    };
    let one = csv("1");
    for cores in ["2", "5"] {
        assert!(csv(cores) == one, "--cores {cores} differs from --cores 1");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// However the processes are scheduled, the same bytes: pinned to one core, spinning instead
/// of blocking, and with every process niced differently, a deep graph gives the in-process
/// series.
#[test]
fn scheduling_does_not_change_a_single_byte() {
    let dir = out_dir("sched");
    let config = common::shortened("configs/line8.toml", 3.0, &dir.join("cfg"));
    let config_s = config.display().to_string();
    let reference = dir.join("inproc");
    let r = run(&config_s, &reference, true);
    let code = r.status.code();
    assert!(code.is_some_and(|c| c != 1));
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    let expected = csv(&reference);
    let variants: [(&str, &[&str]); 3] = [
        ("one-core", &["taskset", "-c", "0"]),
        ("spin", &[]),
        ("nice", &["nice", "-n", "10"]),
    ];
    for (tag, prefix) in variants {
        let out = dir.join(tag);
        let out_s = out.display().to_string();
        let mut args: Vec<&str> = prefix.to_vec();
        args.extend([common::BIN, "run", &config_s, "--out", &out_s, "--quiet"]);
        match tag {
            "spin" => args.extend(["--wait", "spin:20us"]),
            // One role slowed down against the others.
            "nice" => args.extend(["--wrap", "agent:5=nice -n 5"]),
            _ => {}
        }
        let r = std::process::Command::new(args[0])
            .args(&args[1..])
            .current_dir(common::repo())
            .output()
            .expect("run");
        assert_eq!(
            r.status.code(),
            code,
            "{tag}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        assert!(
            csv(&out) == expected,
            "{tag}: differs from the in-process run"
        );
        assert_cleaned_up(&out);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
