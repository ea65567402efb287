//! gdb on one agent of a swarm, in the build a debugger can read (`cargo build --profile
//! debugger`): a breakpoint in the agent's step at a chosen tick shows the step's locals and the
//! controller's fields, and after `continue` the run is byte-identical to the in-process run
//! of the release build.
//!
//! It builds the debugger build itself (`target/debugger/quadswarm`, about 4 minutes on 2 cores
//! the first time, a second once built), so a change to the law is always what gdb sees; a
//! failed build fails the test. Without gdb on the machine it says why and passes (with
//! `QS_GDB` set, as CI sets it, it fails).

mod common;

use std::path::{Path, PathBuf};

use common::{out_dir, quadswarm, repo, shortened, text};

/// The debugger build's binary beside this test's release build, built (or brought up to
/// date) once for both tests by the cargo that runs them.
fn debugger_build() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let target = Path::new(common::BIN)
                .parent()
                .and_then(Path::parent)
                .expect("the release build's target folder");
            let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
            let started = std::time::Instant::now();
            let r = std::process::Command::new(cargo)
                .args([
                    "build",
                    "--profile",
                    "debugger",
                    "--bin",
                    "quadswarm",
                    "--manifest-path",
                ])
                .arg(repo().join("Cargo.toml"))
                .arg("--target-dir")
                .arg(target)
                .output()
                .expect("cargo runs");
            assert!(
                r.status.success(),
                "cargo build --profile debugger failed:\n{}",
                text(&r.stderr)
            );
            eprintln!(
                "the debugger build is up to date ({:.0} s)",
                started.elapsed().as_secs_f64()
            );
            target.join("debugger/quadswarm")
        })
        .clone()
}

/// The line of the agent's step to break on: where the step's time `t` is known.
fn step_line() -> usize {
    let src = std::fs::read_to_string(repo().join("agent/src/lib.rs")).expect("agent/src/lib.rs");
    src.lines()
        .position(|l| l.trim() == "let formation = cfg.formation.at(cfg.index, t);")
        .expect("the step's formation line")
        + 1
}

/// gdb's commands: break in agent 3's step at `tick`, show its locals, the tick and k_h,
/// then run on to the end.
fn gdb_script(dir: &Path, tick: u64) -> PathBuf {
    let script = dir.join("gdb.cmds");
    std::fs::write(
        &script,
        format!(
            "set pagination off\n\
             break agent/src/lib.rs:{} if self.tick == {tick}\n\
             run\n\
             info locals\n\
             print self.tick\n\
             print self.position.gains.k_h\n\
             delete\n\
             continue\n",
            step_line()
        ),
    )
    .expect("write");
    script
}

/// What gdb printed at the breakpoint: the step's time (a local), the tick and k_h (fields of
/// the controller).
fn assert_stopped_at(log: &str, config: &Path, tick: u64) {
    assert!(
        log.contains("Breakpoint 1, quadswarm_agent::Agent::law"),
        "{log}"
    );
    assert!(
        log.contains(&format!("\nt = {:?}\n", tick as f64 / 1000.0)),
        "{log}"
    );
    assert!(log.contains(&format!("$1 = {tick}")), "{log}");
    let k_h = std::fs::read_to_string(config)
        .expect("config")
        .lines()
        .find_map(|l| l.trim().strip_prefix("k_h = ")?.parse::<f64>().ok())
        .expect("k_h in the scenario");
    // gdb prints a double as Rust's Display does for these (1.0 as `1`).
    assert!(log.contains(&format!("$2 = {k_h}")), "k_h = {k_h}: {log}");
}

/// gdb, or why the test cannot run.
fn gdb() -> Result<(), String> {
    let gdb = std::process::Command::new("gdb").arg("--version").output();
    if !gdb.is_ok_and(|o| o.status.success()) {
        assert!(
            std::env::var_os("QS_GDB").is_none(),
            "QS_GDB is set and gdb is not on this machine"
        );
        return Err("gdb is not on this machine".into());
    }
    Ok(())
}

/// gdb and the debugger build, or why the test cannot run.
fn gdb_and_build() -> Result<PathBuf, String> {
    gdb()?;
    Ok(debugger_build())
}

#[test]
fn gdb_stops_a_replayed_agent_at_a_tick_from_its_keyframe_and_the_replay_is_identical() {
    let bin = match gdb_and_build() {
        Ok(b) => b,
        Err(why) => {
            eprintln!("skipped: {why}");
            return;
        }
    };
    let dir = out_dir("gdb-replay");
    let config = shortened("configs/paper5.toml", 4.0, &dir);
    let run = dir.join("run");
    let r = quadswarm(&[
        "run",
        &config.display().to_string(),
        "--inproc",
        "--quiet",
        "--replayable",
        "--outputs",
        "none",
        "--out",
        &run.display().to_string(),
    ]);
    assert!(
        matches!(r.status.code(), Some(0 | 3)),
        "{}",
        text(&r.stderr)
    );
    let script = gdb_script(&dir, 2500);
    let out = std::process::Command::new(&bin)
        .current_dir(repo())
        .arg("replay")
        .arg(&run)
        .args(["agent:3", "--from-tick", "2400", "--wrap"])
        .arg(format!("gdb -batch -x {} --args", script.display()))
        .output()
        .expect("replay");
    let log = text(&out.stdout) + &text(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{log}");
    assert_stopped_at(&log, &config, 2500);
    assert!(
        log.contains("agent-3: identical from its keyframe at tick 2000 to tick 3999"),
        "{log}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gdb_stops_an_agent_at_a_tick_shows_its_state_and_the_run_is_unchanged() {
    let bin = match gdb_and_build() {
        Ok(b) => b,
        Err(why) => {
            eprintln!("skipped: {why}");
            return;
        }
    };
    let dir = out_dir("gdb");
    let config = shortened("configs/paper5.toml", 20.0, &dir);
    let script = gdb_script(&dir, 500);
    let out = dir.join("under-gdb");
    let r = std::process::Command::new(&bin)
        .current_dir(repo())
        .arg("run")
        .arg(&config)
        .args(["--quiet", "--outputs", "csv", "--out"])
        .arg(&out)
        .arg("--wrap")
        .arg(format!("agent:3=gdb -batch -x {} --args", script.display()))
        .output()
        .expect("run");
    assert_eq!(r.status.code(), Some(0), "{}", text(&r.stderr));
    let log = std::fs::read_to_string(out.join("logs/agent-3.log")).expect("agent-3's log");
    assert_stopped_at(&log, &config, 500);
    let inproc = dir.join("inproc");
    let i = quadswarm(&[
        "run",
        &config.display().to_string(),
        "--inproc",
        "--quiet",
        "--outputs",
        "csv",
        "--out",
        &inproc.display().to_string(),
    ]);
    assert_eq!(i.status.code(), Some(0), "{}", text(&i.stderr));
    let a = std::fs::read(out.join("timeseries.csv")).expect("csv");
    let b = std::fs::read(inproc.join("timeseries.csv")).expect("csv");
    assert!(a == b, "the run under gdb differs from the in-process run");
}

/// A role held at a breakpoint is named by the stall report as stopped by a tracer, its own
/// process found under gdb, and the run goes on where it was once gdb lets it: the release
/// build, whose line tables suffice for a breakpoint by line.
#[test]
fn a_role_held_at_a_breakpoint_is_named_as_stopped_by_a_tracer() {
    if let Err(why) = gdb() {
        eprintln!("skipped: {why}");
        return;
    }
    let dir = out_dir("gdb-held");
    let config = shortened("configs/paper5.toml", 2.0, &dir);
    let script = dir.join("hold.cmds");
    std::fs::write(
        &script,
        format!(
            "set pagination off\n\
             break agent/src/lib.rs:{}\n\
             run\n\
             shell sleep 8\n\
             delete\n\
             continue\n",
            step_line()
        ),
    )
    .expect("write");
    let out = dir.join("held");
    let r = std::process::Command::new(common::BIN)
        .current_dir(repo())
        .arg("run")
        .arg(&config)
        .args(["--outputs", "csv", "--out"])
        .arg(&out)
        .arg("--wrap")
        .arg(format!("agent:3=gdb -batch -x {} --args", script.display()))
        .output()
        .expect("run");
    let err = text(&r.stderr);
    assert!(matches!(r.status.code(), Some(0 | 3)), "{err}");
    assert!(
        err.contains("still waiting") && err.contains("agent-3 holds tick 0"),
        "{err}"
    );
    assert!(err.contains("stopped by a tracer (a debugger)"), "{err}");
    assert!(!err.contains("its state is unknown"), "{err}");
    let ticks = common::summary(&out)["ticks_run"].as_u64();
    assert_eq!(ticks, Some(2000), "the run went on to its end: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}
