//! Every fault of a process run ends with one message that names what failed first, a
//! non-zero exit code, no stray process and no file of the run left behind; each is injected
//! with the hidden `--inject KIND:ROLE@TICK` (the process carries the fault out itself, so the
//! orchestrator detects it as it would a real one).

mod common;

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

use common::{
    BIN, assert_cleaned_up, leftovers, live_processes, log_time, out_dir, quadswarm, repo, run_id,
    shortened, summary,
};

/// How a faulty run ended, and when.
struct Ended {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    /// When the first `error:` (or `interrupted`) line reached us.
    headline_at: Option<SystemTime>,
    exited_at: SystemTime,
}

impl Ended {
    fn headline(&self) -> &str {
        self.stderr
            .lines()
            .find(|l| l.starts_with("error:") || l.starts_with("interrupted"))
            .unwrap_or("")
    }
}

fn spawn_run(config: &Path, out: &Path, extra: &[&str]) -> Child {
    let out_s = out.display().to_string();
    let config_s = config.display().to_string();
    let mut args = vec!["run", config_s.as_str(), "--out", &out_s, "--quiet"];
    args.extend_from_slice(extra);
    Command::new(BIN)
        .args(&args)
        .current_dir(repo())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn quadswarm")
}

/// Waits for `child`, noting when its headline arrives.
fn finish(mut child: Child) -> Ended {
    let mut stdout = child.stdout.take().expect("stdout");
    let out_thread = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stdout.read_to_string(&mut s);
        s
    });
    let mut stderr = BufReader::new(child.stderr.take().expect("stderr"));
    let mut text = String::new();
    let mut headline_at = None;
    let mut line = String::new();
    while stderr.read_line(&mut line).unwrap_or(0) > 0 {
        if headline_at.is_none() && (line.starts_with("error:") || line.starts_with("interrupted"))
        {
            headline_at = Some(SystemTime::now());
        }
        text.push_str(&line);
        line.clear();
    }
    let status = child.wait().expect("wait");
    Ended {
        code: status.code(),
        stdout: out_thread.join().expect("stdout thread"),
        stderr: text,
        headline_at,
        exited_at: SystemTime::now(),
    }
}

fn run_with(config: &Path, out: &Path, extra: &[&str]) -> Ended {
    finish(spawn_run(config, out, extra))
}

fn since(later: SystemTime, earlier: SystemTime) -> Duration {
    later.duration_since(earlier).unwrap_or_default()
}

/// The fault's own log line: when the process carried it out.
fn fault_time(out: &Path, process: &str) -> SystemTime {
    let log = out.join("logs").join(format!("{process}.log"));
    log_time(&log, "injected fault").unwrap_or_else(|| panic!("no fault in {}", log.display()))
}

/// A 3 s paper5 (3000 ticks): long enough for every fault tick used here.
fn short_paper5(tag: &str) -> (PathBuf, PathBuf) {
    let dir = out_dir(tag);
    let config = shortened("configs/paper5.toml", 3.0, &dir.join("cfg"));
    (config, dir.join("out"))
}

/// Exit code, headline, time bound from the fault to the headline, no process and no file
/// left behind.
fn assert_fault_reported(
    out: &Path,
    ended: &Ended,
    process: &str,
    expected: &[&str],
    bound: Duration,
) {
    assert_eq!(ended.code, Some(1), "{}", ended.stderr);
    let head = ended.headline();
    for e in expected {
        assert!(head.contains(e), "expected `{e}` in the headline: {head}");
    }
    let at = fault_time(out, process);
    let took = since(ended.headline_at.expect("a headline"), at);
    assert!(
        took < bound,
        "{process}: reported {took:?} after the fault (bound {bound:?})"
    );
    // Every other process was stopped before the orchestrator exited.
    let id = run_id(out);
    assert_eq!(live_processes(&id), 0, "processes of run {id} outlived it");
    assert!(since(ended.exited_at, at) < bound + Duration::from_secs(1));
    assert_cleaned_up(out);
}

fn kill_cases(tag: &str) {
    let (config, base) = short_paper5(tag);
    for (fault, process) in [
        ("kill:agent:3@500", "agent-3"),
        ("kill:plant:2@800", "plant-2"),
        ("kill:leader@300", "leader"),
    ] {
        let out = base.join(process);
        let ended = run_with(&config, &out, &["--inject", fault]);
        assert_fault_reported(
            &out,
            &ended,
            process,
            &[&format!("{process} exited early"), "SIGKILL"],
            Duration::from_secs(1),
        );
    }
    let _ = std::fs::remove_dir_all(base.parent().expect("parent"));
}

fn stop_cases(tag: &str) {
    let (config, base) = short_paper5(tag);
    // Agent 3 stops before its shared data of tick 500: its ring neighbours 2 and 4 wait.
    let out = base.join("agent");
    let ended = run_with(&config, &out, &["--inject", "stop:agent:3@500"]);
    assert_fault_reported(
        &out,
        &ended,
        "agent-3",
        &[
            "agent-3 holds tick 500",
            "has not sent shared/3",
            "stopped",
            "waiting on it: agent-2, agent-4",
        ],
        Duration::from_secs(2),
    );
    // Plant 2 stops before integrating tick 800: the state of 801 never comes.
    let out = base.join("plant");
    let ended = run_with(&config, &out, &["--inject", "stop:plant:2@800"]);
    assert_fault_reported(
        &out,
        &ended,
        "plant-2",
        &["plant-2 holds tick 801", "state/2", "stopped"],
        Duration::from_secs(2),
    );
    let _ = std::fs::remove_dir_all(base.parent().expect("parent"));
}

#[test]
fn a_killed_role_is_named_within_a_second() {
    kill_cases("kill");
}

#[test]
fn a_stopped_role_is_named_as_the_one_everyone_waits_for() {
    stop_cases("stop");
}

/// The kill and stop cases again while a second swarm loads both cores.
#[test]
fn kill_and_stop_are_detected_on_a_loaded_machine() {
    let dir = out_dir("load");
    let load = spawn_run(
        &repo().join("configs/paper5.toml"),
        &dir.join("load"),
        &["--watchdog", "60"],
    );
    std::thread::sleep(Duration::from_secs(1));
    kill_cases("load-kill");
    stop_cases("load-stop");
    let _ = Command::new("kill")
        .args(["-INT", &load.id().to_string()])
        .status();
    let ended = finish(load);
    assert!(
        matches!(ended.code, Some(0) | Some(130)),
        "the loading run: {}",
        ended.stderr
    );
    assert_cleaned_up(&dir.join("load"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A process in a busy loop is found by the watchdog, which says it is running.
#[test]
fn a_hung_role_is_named_by_the_watchdog() {
    let (config, out) = short_paper5("hang");
    let ended = run_with(
        &config,
        &out,
        &["--inject", "hang:plant:2@800", "--watchdog", "2"],
    );
    assert_fault_reported(
        &out,
        &ended,
        "plant-2",
        &["plant-2 holds tick 801", "running", "busy loop"],
        Duration::from_secs(4),
    );
    let _ = std::fs::remove_dir_all(out.parent().expect("parent"));
}

/// A child's own error is the headline, not the watchdog.
#[test]
fn a_failing_role_error_is_the_headline() {
    let (config, out) = short_paper5("fail");
    let ended = run_with(&config, &out, &["--inject", "fail:agent:2@300"]);
    assert_fault_reported(
        &out,
        &ended,
        "agent-2",
        &["agent-2 exited early", "exited with code 1"],
        Duration::from_secs(1),
    );
    assert!(
        ended
            .stderr
            .contains("agent-2: injected failure at tick 300"),
        "{}",
        ended.stderr
    );
    assert!(
        !ended.headline().contains("no tick completed"),
        "{}",
        ended.stderr
    );
    let _ = std::fs::remove_dir_all(out.parent().expect("parent"));
}

/// A NaN stops the run naming UAV, tick and signal; the outputs so far are kept; both
/// runtimes agree byte for byte.
#[test]
fn a_nan_stops_the_run_naming_uav_tick_and_signal_in_both_runtimes() {
    let (config, base) = short_paper5("nan");
    for (fault, uav, signal) in [
        ("nan:plant:4@300", 4, "velocity"),
        ("nan:agent:2@300", 2, "adaptive estimate theta_hat"),
    ] {
        let mut csv = Vec::new();
        for inproc in [false, true] {
            let out = base.join(format!("{uav}-{inproc}"));
            let mut extra = vec!["--inject", fault];
            if inproc {
                extra.push("--inproc");
            }
            let ended = run_with(&config, &out, &extra);
            assert_eq!(ended.code, Some(4), "diverged: {}", ended.stderr);
            let line = format!("UAV {uav} diverged at t = 0.300 s (tick 300): {signal} is NaN");
            assert!(ended.stdout.contains(&line), "{}", ended.stdout);
            let s = summary(&out);
            assert_eq!(s["outcome"], "diverged");
            assert_eq!(s["divergence"]["uav"], uav);
            assert_eq!(s["divergence"]["tick"], 300);
            assert_eq!(s["divergence"]["signal"], signal);
            assert_eq!(s["ticks_run"], 301);
            for f in ["timeseries.csv", "run.mcap", "plots/formation_error.png"] {
                assert!(out.join(f).is_file(), "{f} missing");
            }
            if !inproc {
                assert_cleaned_up(&out);
            }
            csv.push(std::fs::read(out.join("timeseries.csv")).expect("csv"));
        }
        assert!(csv[0] == csv[1], "{fault}: the runtimes differ");
    }
    let _ = std::fs::remove_dir_all(base.parent().expect("parent"));
}

/// Ctrl-C: everything stops within a second, the outputs so far are kept, exit 130.
#[test]
fn ctrl_c_stops_within_a_second_and_keeps_the_outputs() {
    let dir = out_dir("int");
    // Long enough that the in-process run is still going after a second.
    let config = shortened("configs/paper5.toml", 2000.0, &dir.join("cfg"));
    for inproc in [false, true] {
        let out = dir.join(format!("out-{inproc}"));
        let extra: &[&str] = if inproc { &["--inproc"] } else { &[] };
        let child = spawn_run(&config, &out, extra);
        // Interrupt once some rows are written (start-up takes longer on a loaded machine).
        let rows_now = || {
            std::fs::read_to_string(out.join("timeseries.csv"))
                .map(|t| t.lines().count())
                .unwrap_or(0)
        };
        let start = Instant::now();
        while rows_now() <= 20 && start.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(50));
        }
        let sent = SystemTime::now();
        assert!(
            Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .expect("kill")
                .success()
        );
        let ended = finish(child);
        assert_eq!(ended.code, Some(130), "{}", ended.stderr);
        assert!(
            ended.headline().starts_with("interrupted"),
            "{}",
            ended.stderr
        );
        let took = since(ended.exited_at, sent);
        assert!(took < Duration::from_secs(1), "exit {took:?} after Ctrl-C");
        let rows = std::fs::read_to_string(out.join("timeseries.csv"))
            .expect("timeseries.csv")
            .lines()
            .count();
        assert!(rows > 10, "only {rows} rows kept");
        assert_eq!(summary(&out)["outcome"], "incomplete");
        if !inproc {
            assert_eq!(live_processes(&run_id(&out)), 0);
            assert_cleaned_up(&out);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The orchestrator killed: its children follow within a second; `quadswarm clean` removes
/// the dead run's files and leaves a live run alone; the next run removes what dead runs left.
#[test]
fn a_killed_orchestrator_takes_its_children_and_clean_removes_its_files() {
    let dir = out_dir("orch");
    let config = shortened("configs/paper5.toml", 2000.0, &dir.join("cfg"));
    let kill_orchestrator = |tag: &str| -> String {
        let out = dir.join(tag);
        let mut child = spawn_run(&config, &out, &[]);
        wait_until_running(&out);
        let id = run_id(&out);
        assert!(live_processes(&id) > 0);
        child.kill().expect("SIGKILL the orchestrator");
        let killed = Instant::now();
        let _ = child.wait();
        while live_processes(&id) > 0 {
            assert!(
                killed.elapsed() < Duration::from_secs(1),
                "children of run {id} alive {:?} after the orchestrator died",
                killed.elapsed()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(!leftovers(&id).is_empty(), "a killed run leaves files");
        id
    };
    // A live run is never touched (it starts first: a starting run removes dead ones).
    let live_out = dir.join("live");
    let live = spawn_run(&config, &live_out, &[]);
    wait_until_running(&live_out);
    let live_id = run_id(&live_out);
    let dead = kill_orchestrator("dead");
    let cleaned = quadswarm(&["clean"]);
    let said = String::from_utf8_lossy(&cleaned.stdout);
    assert!(cleaned.status.success());
    assert!(said.contains(&format!("removed run {dead}:")), "{said}");
    assert!(!said.contains(&live_id), "{said}");
    assert!(leftovers(&dead).is_empty());
    assert!(!leftovers(&live_id).is_empty());
    let _ = Command::new("kill")
        .args(["-INT", &live.id().to_string()])
        .status();
    assert_eq!(finish(live).code, Some(130));
    assert_cleaned_up(&live_out);
    // The next run cleans up after a dead one by itself.
    let dead = kill_orchestrator("dead2");
    let next = dir.join("next");
    let short = shortened("configs/paper5.toml", 0.2, &dir.join("cfg-short"));
    let ended = run_with(&short, &next, &[]);
    assert!(matches!(ended.code, Some(0) | Some(3)), "{}", ended.stderr);
    assert!(leftovers(&dead).is_empty(), "{:?}", leftovers(&dead));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A pipe into `head`: the run goes on quietly (no panic), writes its files, keeps its code.
#[test]
fn a_closed_stdout_is_quiet() {
    let dir = out_dir("pipe");
    let config = shortened("configs/paper5-calm.toml", 2.0, &dir.join("cfg"));
    for inproc in [true, false] {
        let out = dir.join(format!("out-{inproc}"));
        let extra: &[&str] = if inproc { &["--inproc"] } else { &[] };
        let mut child = spawn_run(&config, &out, extra);
        let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
        let mut first = String::new();
        stdout.read_line(&mut first).expect("a first line");
        drop(stdout);
        let mut stderr = String::new();
        let _ = child
            .stderr
            .take()
            .expect("stderr")
            .read_to_string(&mut stderr);
        let status = child.wait().expect("wait");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!stderr.contains("Broken pipe"), "{stderr}");
        assert!(
            matches!(status.code(), Some(0) | Some(3)),
            "{status}: {stderr}"
        );
        assert!(out.join("summary.json").is_file());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Waits until run `out` has completed ticks (its progress is in timeseries.csv).
fn wait_until_running(out: &Path) {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(30) {
        let rows = std::fs::metadata(out.join("timeseries.csv")).map_or(0, |m| m.len());
        if rows > 1000 && out.join("commands.txt").exists() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("run {} did not start", out.display());
}
