//! `quadswarm replay`: every role of a recorded run, run alone from `replay.mcap`, sends what it
//! sent in the run, bit for bit, from tick 0 and from a keyframe; a run stopped by a NaN
//! replays to the tick it stopped at; a damaged recording is refused, naming where; a what-if
//! runs open loop against the recorded inputs.

mod common;

use std::path::{Path, PathBuf};

use common::{generated, out_dir, quadswarm, shortened, summary, text};

/// Runs `config` with `--replayable` (and `extra`) into `out`; asserts exit code `code` (3, not
/// converged, is also taken for 0: a short run's verdict is not what these tests look at).
fn record(config: &Path, out: &Path, extra: &[&str], code: i32) {
    let (c, o) = (config.display().to_string(), out.display().to_string());
    let mut args = vec!["run", &c, "--quiet", "--replayable", "--out", &o];
    args.extend_from_slice(extra);
    let r = quadswarm(&args);
    let got = r
        .status
        .code()
        .map(|c| if code == 0 && c == 3 { 0 } else { c });
    assert_eq!(got, Some(code), "{}", text(&r.stderr));
}

/// `quadswarm replay RUN ROLE... EXTRA...`: exit code and stdout (stderr shown on failure).
fn replay(run: &Path, roles: &[&str], extra: &[&str]) -> (Option<i32>, String, String) {
    let r = run.display().to_string();
    let mut args = vec!["replay", &r];
    args.extend_from_slice(roles);
    args.extend_from_slice(extra);
    let out = quadswarm(&args);
    (out.status.code(), text(&out.stdout), text(&out.stderr))
}

/// Every role's line says identical, from where it should start.
fn assert_every_role_identical(stdout: &str, roles: usize, from: &str) {
    let lines: Vec<&str> = stdout.lines().filter(|l| !l.starts_with(' ')).collect();
    assert_eq!(lines.len(), roles, "{stdout}");
    for l in lines {
        assert!(l.contains(": identical ") && l.contains(from), "{l}");
    }
}

#[test]
fn every_role_of_paper5_replays_identically_from_tick_0_and_from_a_keyframe() {
    let dir = out_dir("replay-paper5");
    let config = shortened("configs/paper5.toml", 6.0, &dir);
    let processes = dir.join("processes");
    record(&config, &processes, &[], 0);
    let (code, stdout, stderr) = replay(&processes, &["all"], &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_every_role_identical(&stdout, 11, "from tick 0 to tick 5999: 6000 ticks");
    // Tick 4321 starts at the keyframe of tick 4000 (one a second).
    let (code, stdout, stderr) = replay(&processes, &["all"], &["--from-tick", "4321"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_every_role_identical(&stdout, 11, "from its keyframe at tick 4000 to tick 5999");
    // The recording holds no wall-clock time: the same in process and as threads.
    let inproc = dir.join("inproc");
    record(&config, &inproc, &["--inproc"], 0);
    let threads = dir.join("threads");
    record(&config, &threads, &["--threads"], 0);
    let bytes = |d: &Path| std::fs::read(d.join("replay.mcap")).expect("replay.mcap");
    assert!(
        bytes(&processes) == bytes(&inproc),
        "processes vs in process"
    );
    assert!(bytes(&processes) == bytes(&threads), "processes vs threads");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_role_of_a_generated_random_graph_replays_identically() {
    let dir = out_dir("replay-random");
    let config = generated(
        &dir,
        "random7",
        &[
            "--uavs",
            "7",
            "--graph",
            "random",
            "--seed",
            "5",
            "--duration",
            "4",
        ],
    );
    let run = dir.join("run");
    record(&config, &run, &[], 0);
    let (code, stdout, stderr) = replay(&run, &["all"], &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_every_role_identical(&stdout, 15, "from tick 0");
    let (code, stdout, stderr) = replay(&run, &["all"], &["--from-tick", "2000"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_every_role_identical(&stdout, 15, "from its keyframe at tick 2000");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_stopped_by_an_injected_nan_replays_to_the_same_tick_and_message() {
    let dir = out_dir("replay-nan");
    let config = shortened("configs/paper5.toml", 2.0, &dir);
    let run = dir.join("run");
    record(&config, &run, &["--inject", "nan:agent:2@300"], 4);
    let s = summary(&run);
    let tick = s["divergence"]["tick"]
        .as_u64()
        .expect("the divergence's tick");
    assert_eq!(s["divergence"]["uav"], 2);
    let signal = s["divergence"]["signal"]
        .as_str()
        .expect("signal")
        .to_string();
    let (code, stdout, stderr) = replay(&run, &["agent:2", "plant:2", "agent:1"], &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_every_role_identical(&stdout, 3, &format!("from tick 0 to tick {tick}"));
    // The NaN reappears in the replay at the tick the run stopped, and the run's own verdict
    // is told.
    assert!(
        stdout.contains("first value not finite: telemetry/2."),
        "{stdout}"
    );
    assert!(stdout.contains(&format!("at tick {tick}\n")), "{stdout}");
    assert!(
        stdout.contains("where the run stopped: DIVERGED: UAV 2 diverged")
            && stdout.contains(&signal),
        "{stdout}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn damaged(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write");
    p
}

#[test]
fn a_truncated_or_corrupted_recording_is_refused_naming_the_channel_and_tick() {
    let dir = out_dir("replay-damaged");
    let config = shortened("configs/paper5.toml", 4.0, &dir);
    let run = dir.join("run");
    record(&config, &run, &["--inproc", "--outputs", "none"], 0);
    let whole = std::fs::read(run.join("replay.mcap")).expect("replay.mcap");
    let cut = damaged(&dir, "cut.mcap", &whole[..whole.len() * 6 / 10]);
    let mut flipped = whole.clone();
    let at = whole.len() * 4 / 10;
    flipped[at] ^= 0x5a;
    let flipped = damaged(&dir, "flipped.mcap", &flipped);
    let named = |stderr: &str| {
        // e.g. "after the message of `telemetry/5` at tick 2391"
        let (_, rest) = stderr.split_once("after the message of `")?;
        let (channel, rest) = rest.split_once("` at tick ")?;
        let tick: u64 = rest
            .split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()?;
        Some((channel.to_string(), tick))
    };
    for (file, what) in [
        (&cut, "the file is cut short"),
        // The CRC, or the decompressor before it, finds the flipped byte.
        (&flipped, "a chunk is corrupt ("),
    ] {
        for extra in [&[][..], &["--from-tick", "1000"][..]] {
            let (code, stdout, stderr) = replay(file, &["agent:3"], extra);
            assert_eq!(code, Some(1), "{}: {stdout}", file.display());
            assert!(stderr.contains(what), "{stderr}");
            let (channel, tick) = named(&stderr).unwrap_or_else(|| panic!("{stderr}"));
            assert!(
                quadswarm_orchestrator::replay::format::parse_topic(&channel).is_some(),
                "{channel}"
            );
            assert!((1..4000).contains(&tick), "{stderr}");
            assert!(!stdout.contains("identical"), "{stdout}");
        }
    }
    // Not a recording at all.
    let (code, _, stderr) = replay(&config, &["agent:1"], &[]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("not a quadswarm recording"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_what_if_runs_open_loop_and_without_a_change_equals_the_recording() {
    let dir = out_dir("replay-whatif");
    let config = shortened("configs/paper5.toml", 3.0, &dir);
    let run = dir.join("run");
    record(&config, &run, &["--inproc", "--outputs", "none"], 0);
    let read_csv = |d: &Path| -> Vec<Vec<f64>> {
        let text = std::fs::read_to_string(d.join("whatif.csv")).expect("whatif.csv");
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().expect("a number")).collect())
            .collect()
    };
    let (changed, same) = (dir.join("k_h"), dir.join("same"));
    let (code, stdout, stderr) = replay(
        &run,
        &["agent:3"],
        &[
            "--set",
            "gains.k_h=2",
            "--out",
            &changed.display().to_string(),
        ],
    );
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("open loop"), "{stdout}");
    assert!(changed.join("whatif.png").exists());
    let rows = read_csv(&changed);
    assert_eq!(rows.len(), 3000);
    // Columns: t, then (what-if, recorded) per signal; the thrust moves with k_h.
    assert!(rows.iter().any(|r| r[1] != r[2]), "k_h = 2 changed nothing");
    // The recorded gain again: exactly the recording.
    let k_h = std::fs::read_to_string(&config)
        .expect("config")
        .lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("k_h = ")?
                .split_whitespace()
                .next()
                .map(String::from)
        })
        .expect("k_h");
    let (code, _, stderr) = replay(
        &run,
        &["agent:3"],
        &[
            "--set",
            &format!("gains.k_h={k_h}"),
            "--out",
            &same.display().to_string(),
        ],
    );
    assert_eq!(code, Some(0), "{stderr}");
    for r in read_csv(&same) {
        for pair in r[1..].chunks(2) {
            assert_eq!(pair[0].to_bits(), pair[1].to_bits(), "{r:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_replay_runs_under_a_wrapper_tool() {
    let dir = out_dir("replay-wrap");
    let config = shortened("configs/paper5.toml", 2.0, &dir);
    let run = dir.join("run");
    record(&config, &run, &["--inproc", "--outputs", "none"], 0);
    let (code, stdout, stderr) = replay(
        &run,
        &["plant:4"],
        &[
            "--wrap",
            "sh -c 'echo wrapped by sh >&2; exec \"$@\"' sh",
            "--from-tick",
            "1000",
        ],
    );
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("wrapped by sh"), "{stderr}");
    assert_every_role_identical(&stdout, 1, "from its keyframe at tick 1000");
    let _ = std::fs::remove_dir_all(&dir);
}
