//! Links that delay, drop, switch, fade with distance and burst (`[links]`): the same bits in process, as threads and
//! over processes, every role replays identically, and what they do to the formation.

mod common;

use std::path::{Path, PathBuf};

use common::{out_dir, quadswarm, shortened, summary, text};

/// paper5 shortened to `seconds`, with `links` as its `[links]` section.
fn with_links(dir: &Path, seconds: f64, links: &str) -> PathBuf {
    let config = shortened("configs/paper5.toml", seconds, dir);
    let text = std::fs::read_to_string(&config).expect("config") + "\n[links]\n" + links;
    std::fs::write(&config, text).expect("write");
    config
}

fn run(config: &Path, out: &Path, extra: &[&str]) -> i32 {
    let (c, o) = (config.display().to_string(), out.display().to_string());
    let mut args = vec!["run", &c, "--quiet", "--outputs", "csv", "--out", &o];
    args.extend_from_slice(extra);
    let r = quadswarm(&args);
    let code = r.status.code().expect("an exit code");
    assert!(code != 1, "{}", text(&r.stderr));
    code
}

/// Flies `config` in process, as threads and over processes (recording for replay), into
/// `dir`: the same exit code and `timeseries.csv` in all three, and not those of paper5 of
/// `seconds` without links; the processes' run folder.
fn same_bits_in_every_runtime(config: &Path, dir: &Path, seconds: f64) -> PathBuf {
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    let (inproc, threads, processes) = (dir.join("inproc"), dir.join("threads"), dir.join("procs"));
    let code = run(config, &inproc, &["--inproc"]);
    assert_eq!(run(config, &threads, &["--threads"]), code);
    assert_eq!(run(config, &processes, &["--replayable"]), code);
    assert!(
        csv(&inproc) == csv(&threads),
        "threads differ from in process"
    );
    assert!(
        csv(&inproc) == csv(&processes),
        "processes differ from in process"
    );
    let plain = dir.join("plain");
    let paper5 = shortened("configs/paper5.toml", seconds, &dir.join("p"));
    run(&paper5, &plain, &["--inproc"]);
    assert!(csv(&plain) != csv(&inproc), "the links changed nothing");
    processes
}

/// Each agent's link state is part of the role: every role of the recorded run replays
/// identically from tick `from` (0, or a keyframe).
fn every_role_replays_identically(processes: &Path, from: &str) {
    let r = quadswarm(&[
        "replay",
        &processes.display().to_string(),
        "all",
        "--from-tick",
        from,
    ]);
    let lines = text(&r.stdout);
    assert_eq!(r.status.code(), Some(0), "{}{lines}", text(&r.stderr));
    assert_eq!(
        lines.lines().filter(|l| l.contains(": identical ")).count(),
        11,
        "{lines}"
    );
}

#[test]
fn delays_drops_and_switching_give_the_same_bits_in_every_runtime_and_replay() {
    let dir = out_dir("links-runtimes");
    let config = with_links(
        &dir,
        4.0,
        "seed = 11\ndelay = { min = 0, max = 15 }\ndrop = 0.1\nrange = 5.0\n\
         missing = \"drop\"\nleader = { delay = { min = 1, max = 4 }, drop = 0.05, range = 3.0, \
         switching = { dwell = [0.2, 0.6] } }\n\
         switching = { dwell = [0.3, 1.0] }\n\
         [[links.edge]]\nbetween = [3, 4]\ndelay = 30\n",
    );
    let check = quadswarm(&["check", &config.display().to_string()]);
    let said = text(&check.stdout) + &text(&check.stderr);
    assert!(
        said.contains("links (seed 11): delay 0-15 ticks (0-15 ms)"),
        "{said}"
    );
    assert!(said.contains("Lemma 1 holds"), "{said}");
    // The edge override's 30 ticks are the longest delay; switching cuts some UAV off.
    assert!(said.contains("longest delay 30 ms"), "{said}");
    assert!(said.contains("consensus delay bound"), "{said}");
    assert!(said.contains("off from the leader for up to"), "{said}");
    let processes = same_bits_in_every_runtime(&config, &dir, 4.0);
    assert_eq!(summary(&processes)["ticks_run"], 4000);
    for from in ["0", "2500"] {
        every_role_replays_identically(&processes, from);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn path_loss_and_bursts_give_the_same_bits_in_every_runtime_and_replay() {
    let dir = out_dir("links-radio");
    // paper5's vehicles fly 1-4 m apart and up to a few metres from the leader: half the
    // messages lost at 3 m, bursts of 0.1 s every 0.4 s on each direction.
    let config = with_links(
        &dir,
        3.0,
        "seed = 5\npath_loss = { half_range = 3.0, exponent = 3.0, shadowing = 3.0 }\n\
         burst = { good = 0.4, bad = 0.1, loss_bad = 0.9 }\n\
         leader = { path_loss = { half_range = 4.0 }, burst = { good = 0.5, bad = 0.05 } }\n",
    );
    let check = quadswarm(&["check", &config.display().to_string()]);
    let said = text(&check.stdout) + &text(&check.stderr);
    assert_eq!(check.status.code(), Some(0), "{said}");
    assert!(
        said.contains("path loss: half lost at 3 m (exponent 3, shadowing 3 dB)")
            && said.contains("bursts: 0.4 s between, 0.1 s long, 90 % lost in one"),
        "{said}"
    );
    let processes = same_bits_in_every_runtime(&config, &dir, 3.0);
    every_role_replays_identically(&processes, "1500");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_verdict_names_who_switching_cut_off_from_the_leader_and_when() {
    let dir = out_dir("links-cut-off");
    // From 1 s to 3 s UAV 3 has no edge: no path to UAV 1, the one that sees the leader.
    let config = with_links(
        &dir,
        4.0,
        "[[links.schedule]]\nat = 1.0\nedges = [[1, 2], [4, 5], [5, 1]]\n\
         [[links.schedule]]\nat = 3.0\nedges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]]\n",
    );
    let out = dir.join("procs");
    let (c, o) = (config.display().to_string(), out.display().to_string());
    let r = quadswarm(&["run", &c, "--outputs", "csv", "--out", &o]);
    let said = text(&r.stdout);
    assert!(
        said.contains(
            "cut off from the leader by switching: UAV 3 for 2.00 s (longest 1.00-3.00 s)\n"
        ),
        "{said}{}",
        text(&r.stderr)
    );
    let uavs = &summary(&out)["uavs"];
    assert_eq!(uavs[2]["cut_off_s"], 2.0);
    assert_eq!(uavs[2]["longest_cut_off_s"], serde_json::json!([1.0, 3.0]));
    for i in [0, 1, 3, 4] {
        assert_eq!(uavs[i]["cut_off_s"], 0.0, "UAV {}", i + 1);
        assert!(uavs[i]["longest_cut_off_s"].is_null(), "UAV {}", i + 1);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// paper5 for 40 s (its check over the last 10) under link models: the verdict and the
/// window's worst error.
fn verdict(tag: &str, links: &str) -> (i32, f64) {
    verdict_with(tag, links, &[])
}

/// [`verdict`] with more `--set`s.
fn verdict_with(tag: &str, links: &str, sets: &[&str]) -> (i32, f64) {
    let dir = out_dir(tag);
    let config = with_links(&dir, 40.0, links);
    let out = dir.join("run");
    let (c, o) = (config.display().to_string(), out.display().to_string());
    let mut args = vec![
        "run",
        &c,
        "--inproc",
        "--quiet",
        "--outputs",
        "none",
        "--set",
        "check.settle_time=30",
        "--out",
        &o,
    ];
    for set in sets {
        args.extend(["--set", set]);
    }
    let r = quadswarm(&args);
    let code = r.status.code().expect("an exit code");
    let worst = summary(&out)["uavs"]
        .as_array()
        .expect("uavs")
        .iter()
        .filter_map(|u| u["window_max"].as_f64())
        .fold(0.0, f64::max);
    let _ = std::fs::remove_dir_all(&dir);
    (code, worst)
}

#[test]
fn the_formation_holds_under_modest_delays_drops_and_switching_and_not_under_long_delays() {
    for (tag, links) in [
        ("links-delay20", "delay = 20\n"),
        ("links-drop30", "drop = 0.3\n"),
        (
            "links-mixed",
            "delay = { min = 0, max = 20 }\ndrop = 0.1\nleader = { delay = 20 }\n",
        ),
        (
            "links-switch",
            "missing = \"drop\"\nswitching = { dwell = [1.0, 10.0] }\n",
        ),
    ] {
        let (code, worst) = verdict(tag, links);
        assert_eq!(code, 0, "{links}: worst {worst} m");
        assert!(worst < 0.05, "{links}: {worst} m");
    }
    // 50 ms of delay on every neighbour link: the consensus no longer settles within 5 cm.
    let (code, worst) = verdict("links-delay50", "delay = 50\n");
    assert_ne!(code, 0, "50 ticks of delay: worst {worst} m");
}

/// Delay compensation: 50 ms on every neighbour and leader link leaves paper5 beyond its 5 cm;
/// with every message advanced by its age along the rates it carries, the same swarm holds
/// within 2 cm, and over processes it flies the bits it flies in process.
#[test]
fn messages_advanced_by_their_age_hold_the_formation_under_long_delays() {
    let links = "delay = 50\nleader = { delay = 50 }\n";
    let (code, late) = verdict("links-late50", links);
    assert_ne!(code, 0, "50 ms late, not advanced: worst {late} m");
    assert!(late > 0.05, "50 ms late, not advanced: {late} m");
    let on = "remedies.delay_compensation=true";
    let (code, advanced) = verdict_with("links-advanced50", links, &[on]);
    assert_eq!(code, 0, "50 ms late, advanced: worst {advanced} m");
    assert!(advanced < 0.02, "50 ms late, advanced: {advanced} m");

    let dir = out_dir("links-advanced-runtimes");
    let config = with_links(&dir, 3.0, links);
    let text = std::fs::read_to_string(&config).expect("config");
    assert!(text.contains("\n[remedies]\n"), "paper5 has remedies");
    let text = text.replacen(
        "\n[remedies]\n",
        "\n[remedies]\ndelay_compensation = true\n",
        1,
    );
    std::fs::write(&config, text).expect("write");
    common::assert_process_equals_inproc(&config, "links-advanced", 3000);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A `[links]` section whose models change nothing (a seed, no delay, no drops, every edge and
/// leader link up, in range) flies through every agent's link receiver, yet gives the bits of
/// the same scenario without the section, in process and over processes.
#[test]
fn links_that_change_nothing_give_the_bits_of_no_links() {
    let dir = out_dir("links-identity");
    let config = with_links(
        &dir,
        3.0,
        "seed = 7\nrange = 1000.0\nleader = { range = 1000.0 }\n\
         [[links.schedule]]\nat = 1.0\nedges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]]\n\
         leader = [1]\n",
    );
    let plain = shortened("configs/paper5.toml", 3.0, &dir.join("plain"));
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    let (with, without) = (dir.join("with"), dir.join("without"));
    let code = run(&plain, &without, &["--inproc"]);
    assert_eq!(run(&config, &with, &["--inproc"]), code);
    assert!(
        csv(&with) == csv(&without),
        "links that change nothing changed the flight"
    );
    let procs = dir.join("procs");
    assert_eq!(run(&config, &procs, &[]), code);
    assert!(csv(&procs) == csv(&without), "over processes, too");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `check` tells whether the union of the graphs a schedule switches between satisfies
/// Lemma 1, leader links included: a schedule that never joins UAV 3 to the rest, or never
/// lets the leader be heard, breaks it.
#[test]
fn check_says_when_the_union_of_the_switching_graphs_breaks_lemma_1() {
    let dir = out_dir("links-union");
    for (links, holds) in [
        (
            "[[links.schedule]]\nat = 0.0\nedges = [[1, 2], [4, 5]]\n\
             [[links.schedule]]\nat = 1.0\nedges = [[5, 1]]\n",
            false,
        ),
        (
            "[[links.schedule]]\nat = 0.0\nedges = [[1, 2], [3, 4]]\n\
             [[links.schedule]]\nat = 1.0\nedges = [[2, 3], [4, 5]]\n",
            true,
        ),
        (
            "[[links.schedule]]\nat = 0.0\nedges = [[1, 2], [2, 3], [3, 4], [4, 5]]\nleader = []\n",
            false,
        ),
    ] {
        let config = with_links(&dir, 2.0, links);
        let r = quadswarm(&["check", &config.display().to_string()]);
        let said = text(&r.stdout) + &text(&r.stderr);
        assert_eq!(r.status.code(), Some(0), "{said}");
        let verdict = if holds {
            "Lemma 1 holds"
        } else {
            "Lemma 1 does NOT hold"
        };
        assert!(said.contains(verdict), "{links}: {said}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A generated ring of 6 on a 1.5 m/s circle, its yaw turning, with 5 ms links; from 20 to 25 s
/// UAVs 3 and 4 have no edge to the rest of the swarm (a schedule), so no path to the leader.
fn cut_group_scenario(dir: &Path) -> PathBuf {
    let config = common::generated(
        dir,
        "cut",
        &[
            "--uavs",
            "6",
            "--graph",
            "ring",
            "--trajectory",
            "circle",
            "--speed",
            "1.5",
            "--radius",
            "3",
            "--yaw-rate",
            "0.5",
            "--delay",
            "5",
            "--duration",
            "45",
        ],
    );
    let text = std::fs::read_to_string(&config).expect("config")
        + "\n[[links.schedule]]\nat = 20.0\nedges = [[1, 2], [4, 3], [5, 6], [6, 1]]\n\
           [[links.schedule]]\nat = 25.0\nedges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 6], [6, 1]]\n";
    std::fs::write(&config, text).expect("write");
    config
}

#[test]
fn a_group_cut_off_for_five_seconds_stays_bounded_and_is_back_within_target_after_it_rejoins() {
    let dir = out_dir("links-cut-group");
    let config = cut_group_scenario(&dir);
    let (inproc, procs) = (dir.join("inproc"), dir.join("procs"));
    let code = run(&config, &inproc, &["--inproc"]);
    assert_eq!(run(&config, &procs, &[]), code, "the runtimes disagree");
    let csv = |d: &Path| std::fs::read_to_string(d.join("timeseries.csv")).expect("csv");
    let rows = csv(&procs);
    assert!(rows == csv(&inproc), "processes differ from in process");
    // The whole run converged: every UAV within 0.05 m over the check window (41.25-45 s).
    assert_eq!(code, 0, "{}", summary(&procs));

    // While cut off the group holds about where it last predicted the leader: its error is at
    // most what the leader travels in the 5 s (1.5 m/s), never a runaway extrapolation.
    let mut lines = rows.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (t, e3, e4) = (col("t"), col("e_3"), col("e_4"));
    let mut worst_in_cut: f64 = 0.0;
    for line in lines {
        let cells: Vec<f64> = line
            .split(',')
            .map(|c| c.parse().unwrap_or(f64::NAN))
            .collect();
        if (20.0..=25.0).contains(&cells[t]) {
            worst_in_cut = worst_in_cut.max(cells[e3]).max(cells[e4]);
        }
    }
    assert!(
        worst_in_cut.is_finite() && worst_in_cut < 1.5 * 5.0,
        "cut off, the group went {worst_in_cut} m off"
    );
    assert!(worst_in_cut > 1.0, "the cut did nothing ({worst_in_cut} m)");

    // After the rejoin: back within the tolerance within the time given for a 5 s cut of a
    // leader at 1.5 m/s (5 s + 5 x 1.5 / 1 s), and the verdict says so.
    let uavs = &summary(&procs)["uavs"];
    for i in [2, 3] {
        let r = &uavs[i]["rejoin"];
        assert_eq!(
            (r["rejoins"].as_u64(), r["met"].as_u64()),
            (Some(1), Some(1)),
            "{r}"
        );
        let w = &r["worst"];
        let (given, back) = (w["bound_s"].as_f64(), w["back_within_s"].as_f64());
        assert_eq!(w["at_s"].as_f64(), Some(25.0), "{w}");
        assert!((given.expect("bound") - 12.5).abs() < 0.01, "{w}");
        assert!(back.is_some_and(|b| b > 0.5 && b <= 12.5), "{w}");
    }
    for i in [0, 1, 4, 5] {
        assert_eq!(uavs[i]["rejoin"]["rejoins"].as_u64(), Some(0));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
