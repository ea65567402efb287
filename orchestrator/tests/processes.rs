//! End-to-end tests of the real `quadswarm` binary over processes (iceoryx2, lockstep).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{
    BIN, assert_cleaned_up, out_dir, quadswarm, repo, run, run_expecting, run_id, summary,
};

fn uav_errors(s: &serde_json::Value, key: &str) -> Vec<f64> {
    s["uavs"]
        .as_array()
        .expect("uavs")
        .iter()
        .map(|u| u[key].as_f64().expect("number"))
        .collect()
}

/// Two process runs started at the same time, and an in-process run, of paper5: the same
/// bytes, the verdict "within bound", and nothing left behind.
#[test]
fn process_runs_are_byte_identical_to_inproc_and_to_each_other() {
    let (a, b, c) = (out_dir("p5-a"), out_dir("p5-b"), out_dir("p5-inproc"));
    let (ra, rb) = std::thread::scope(|s| {
        let ha = s.spawn(|| run("configs/paper5.toml", &a, false));
        let hb = s.spawn(|| run("configs/paper5.toml", &b, false));
        (ha.join().expect("thread"), hb.join().expect("thread"))
    });
    for (r, d) in [(&ra, &a), (&rb, &b)] {
        assert_eq!(
            r.status.code(),
            Some(0),
            "{}: {}",
            d.display(),
            String::from_utf8_lossy(&r.stderr)
        );
        assert_cleaned_up(d);
    }
    assert_ne!(run_id(&a), run_id(&b), "concurrent runs must be isolated");
    let rc = run("configs/paper5.toml", &c, true);
    assert_eq!(rc.status.code(), Some(0));
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    let (ca, cb, cc) = (csv(&a), csv(&b), csv(&c));
    assert!(ca.len() > 1_000_000, "a full 120 s series");
    assert!(ca == cc, "process run differs from the in-process run");
    assert!(ca == cb, "two process runs differ");
    // The disturbed swarm stays within its bound for the whole run.
    let s = summary(&a);
    assert_eq!(s["outcome"], "converged");
    assert_eq!(s["ticks_run"], 120_000);
    for e in uav_errors(&s, "window_max") {
        assert!(e < 0.3, "window max {e} m");
    }
    for d in [&a, &b, &c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The CI convergence test: the calm swarm over processes converges below 5 cm.
#[test]
fn calm_swarm_converges_over_processes() {
    let d = out_dir("calm");
    let r = run_expecting("configs/paper5-calm.toml", &d, 0);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(stdout.contains("CONVERGED"), "{stdout}");
    let s = summary(&d);
    for (w, f) in uav_errors(&s, "window_max")
        .into_iter()
        .zip(uav_errors(&s, "final_error"))
    {
        assert!(w < 0.05, "window max {w} m");
        assert!(f < 0.01, "final error {f} m");
    }
    assert_cleaned_up(&d);
    let _ = std::fs::remove_dir_all(&d);
}

/// The printed law over processes: diverged, exit code 3, outputs written.
#[test]
fn printed_law_diverges_over_processes() {
    let d = out_dir("printed");
    let r = run_expecting("configs/paper5-printed.toml", &d, 4);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(stdout.contains("DIVERGED: UAV"), "{stdout}");
    assert!(d.join("timeseries.csv").is_file());
    assert_eq!(summary(&d)["outcome"], "diverged");
    assert_cleaned_up(&d);
    let _ = std::fs::remove_dir_all(&d);
}

/// A child killed mid-run is named, the run fails, every other child is stopped and the
/// shared memory removed.
#[test]
fn killed_agent_is_reported_and_cleaned_up() {
    let d = out_dir("kill");
    let out_s = d.display().to_string();
    let child = Command::new(BIN)
        .args(["run", "configs/paper5.toml", "--out", &out_s, "--quiet"])
        .current_dir(repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // Wait until the run is under way, then kill agent 2.
    let log = d.join("logs").join("agent-2.log");
    let mut killed = false;
    for _ in 0..200 {
        std::thread::sleep(std::time::Duration::from_millis(50));
        if log.exists() && d.join("commands.txt").exists() {
            std::thread::sleep(std::time::Duration::from_millis(500));
            let pattern = format!(
                "agent --id 2 --config {}",
                d.join("scenario.toml")
                    .canonicalize()
                    .expect("path")
                    .display()
            );
            let st = Command::new("pkill")
                .args(["-KILL", "-f", &pattern])
                .status()
                .expect("pkill");
            killed = st.success();
            break;
        }
    }
    assert!(killed, "could not kill agent 2");
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("agent-2 exited early"), "{err}");
    assert_cleaned_up(&d);
    let _ = std::fs::remove_dir_all(&d);
}

/// A bad config is refused before anything starts, naming the file and the key.
#[test]
fn bad_config_names_file_and_key() {
    let d = out_dir("bad");
    std::fs::create_dir_all(&d).expect("mkdir");
    let text = std::fs::read_to_string(repo().join("configs/paper5.toml"))
        .expect("config")
        .replace("dt = 0.001", "dt = -0.001");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, text).expect("write");
    let r = quadswarm(&[
        "run",
        &bad.display().to_string(),
        "--out",
        &d.join("o").display().to_string(),
    ]);
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("`dt`") && err.contains("> 0"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Debugging one process: with `--external agent:2` the orchestrator prints the agent's
/// command line and waits; we start it after a delay, pause it (SIGSTOP, as a breakpoint
/// would), and the results are byte-identical to a normal run (the in-process run, which the
/// first test shows equal to a process run).
#[test]
fn external_agent_started_by_hand_gives_identical_results() {
    use std::io::{BufRead, BufReader};
    let (d, reference) = (out_dir("external"), out_dir("external-ref"));
    let out_s = d.display().to_string();
    let mut orchestrator = Command::new(BIN)
        .args([
            "run",
            "configs/paper5-calm.toml",
            "--out",
            &out_s,
            "--quiet",
            "--external",
            "agent:2",
        ])
        .current_dir(repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut stdout = BufReader::new(orchestrator.stdout.take().expect("stdout"));
    let mut line = String::new();
    let mut printed = None;
    while stdout.read_line(&mut line).expect("read") > 0 {
        if line.starts_with("external process agent-2") {
            let mut cmd = String::new();
            stdout.read_line(&mut cmd).expect("read");
            printed = Some(cmd.trim().to_string());
            break;
        }
        line.clear();
    }
    let printed = printed.expect("the orchestrator printed the agent's command line");
    assert!(printed.contains(" agent --id 2 "), "{printed}");
    // The swarm waits for the missing agent.
    std::thread::sleep(std::time::Duration::from_secs(2));
    let mut agent = Command::new("sh")
        .args(["-c", &format!("exec {printed}")])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start the agent by hand");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let pid = agent.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-STOP", &pid])
            .status()
            .expect("kill")
            .success()
    );
    std::thread::sleep(std::time::Duration::from_secs(7));
    assert!(
        Command::new("kill")
            .args(["-CONT", &pid])
            .status()
            .expect("kill")
            .success()
    );
    assert!(agent.wait().expect("agent").success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).expect("read");
    let out = orchestrator.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(rest.contains("CONVERGED"), "{rest}");
    // While paused, the orchestrator said whom it waits for instead of giving up.
    assert!(
        err.contains("still waiting") && err.contains("agent-2"),
        "{err}"
    );
    let r = run("configs/paper5-calm.toml", &reference, true);
    assert_eq!(r.status.code(), Some(0));
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    assert!(csv(&d) == csv(&reference), "the external run differs");
    assert_cleaned_up(&d);
    for x in [&d, &reference] {
        let _ = std::fs::remove_dir_all(x);
    }
}

/// `--wrap` spawns one process under a prefix; `env` is a prefix every machine has.
#[test]
fn wrapped_process_runs_under_its_prefix() {
    let d = out_dir("wrap");
    let out_s = d.display().to_string();
    let r = quadswarm(&[
        "run",
        "configs/paper5-printed.toml",
        "--out",
        &out_s,
        "--quiet",
        "--wrap",
        "plant:3=env QUADSWARM_WRAPPED=1",
    ]);
    assert_eq!(
        r.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let cmds = std::fs::read_to_string(d.join("commands.txt")).expect("commands.txt");
    let plant3 = cmds
        .lines()
        .find(|l| l.contains(" plant --id 3 "))
        .expect("plant 3's command line");
    assert!(
        plant3.starts_with("env ") && plant3.contains("QUADSWARM_WRAPPED=1"),
        "{plant3}"
    );
    assert_cleaned_up(&d);
    let _ = std::fs::remove_dir_all(&d);
}

/// A wrapper script (`sh -c`): starts the role in the background, stops it a second later as
/// a debugger at a breakpoint would, then `then` (`exit 0`: the wrapper ends, `wait`: stays).
fn stopping_wrapper(dir: &Path, then: &str) -> PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    let p = dir.join("wrapper.sh");
    std::fs::write(
        &p,
        format!("#!/bin/sh\n\"$@\" &\nsleep 1\nkill -STOP $!\n{then}\n"),
    )
    .expect("write");
    std::fs::set_permissions(&p, std::os::unix::fs::PermissionsExt::from_mode(0o755))
        .expect("chmod");
    p
}

/// Under `--wrap`, the stall report names the role's own process and its state (here
/// stopped), not the wrapper's.
#[test]
fn a_wrapped_role_that_stops_is_named_with_its_own_state() {
    let d = out_dir("wrap-stopped");
    let wrapper = stopping_wrapper(&d, "wait");
    let run = std::process::Command::new(common::BIN)
        .current_dir(common::repo())
        .args([
            "run",
            "configs/paper5.toml",
            "--quiet",
            "--outputs",
            "none",
            "--out",
        ])
        .arg(d.join("out"))
        .arg("--wrap")
        .arg(format!("agent:3={}", wrapper.display()))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run");
    // Patient under a wrapper: it reports every few seconds instead of failing.
    std::thread::sleep(std::time::Duration::from_secs(6));
    // SAFETY: kill has no memory preconditions.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    let r = run.wait_with_output().expect("the run ends");
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("agent-3 holds tick") && err.contains("stopped (SIGSTOP"),
        "{err}"
    );
    assert!(!err.contains("its state is unknown"), "{err}");
    assert_eq!(r.status.code(), Some(130), "{err}");
    assert_cleaned_up(&d.join("out"));
}

/// A wrapper that exits (gdb's batch commands done) ends the run at once, naming it; what it
/// left of the role goes too.
#[test]
fn a_wrapper_that_exits_ends_the_run_naming_it() {
    let d = out_dir("wrap-exits");
    let wrapper = stopping_wrapper(&d, "exit 0");
    let r = quadswarm(&[
        "run",
        "configs/paper5.toml",
        "--quiet",
        "--outputs",
        "none",
        "--out",
        &d.join("out").display().to_string(),
        "--wrap",
        &format!("agent:3={}", wrapper.display()),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the wrapper of agent-3") && err.contains("exited with code 0"),
        "{err}"
    );
    // The role is either still there, stopped, or gone: when the wrapper exits, its process
    // group is orphaned, and the kernel sends a stopped member SIGHUP and SIGCONT (which ends
    // the agent), but only if the agent had stopped by then, a race with the wrapper's exit.
    assert!(
        err.contains("agent-3 is still there (stopped") || err.contains("agent-3 is gone"),
        "{err}"
    );
    assert_cleaned_up(&d.join("out"));
    let id = common::run_id(&d.join("out"));
    let pg = std::process::Command::new("pgrep")
        .args(["-f", "--", &format!("--run-id {id} ")])
        .output()
        .expect("pgrep");
    assert!(
        pg.stdout.is_empty(),
        "left: {}",
        String::from_utf8_lossy(&pg.stdout)
    );
    // A wrapper that never runs the role: refused at start-up.
    let r = quadswarm(&[
        "run",
        "configs/paper5.toml",
        "--quiet",
        "--out",
        &d.join("out2").display().to_string(),
        "--wrap",
        "agent:3=true",
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("before agent-3 joined"), "{err}");
}
