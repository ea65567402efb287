//! gdb on one agent of a swarm, in the build a debugger can read (`cargo build --profile
//! debugger`): a breakpoint in the agent's step at a chosen tick shows the step's locals and the
//! controller's fields, and after `continue` the run is byte-identical to the in-process run
//! of the release build.
//!
//! It needs gdb and the debugger build (`target/debugger/quadswarm`, about 11 minutes to build
//! on 2 cores, so the test suite does not build it itself); without either it says why and
//! passes.

mod common;

use std::path::{Path, PathBuf};

use common::{out_dir, quadswarm, repo, shortened, text};

/// The debugger build's binary beside this test's release build, or why there is none.
fn debugger_build() -> Result<PathBuf, String> {
    let bin = Path::new(common::BIN)
        .parent()
        .and_then(Path::parent)
        .map(|target| target.join("debugger/quadswarm"))
        .ok_or("no target folder")?;
    if bin.exists() {
        Ok(bin)
    } else {
        Err(format!(
            "{} is not built (cargo build --profile debugger)",
            bin.display()
        ))
    }
}

#[test]
fn gdb_stops_an_agent_at_a_tick_shows_its_state_and_the_run_is_unchanged() {
    let gdb = std::process::Command::new("gdb").arg("--version").output();
    if !gdb.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: gdb is not on this machine");
        return;
    }
    let bin = match debugger_build() {
        Ok(b) => b,
        Err(why) => {
            eprintln!("skipped: {why}");
            return;
        }
    };
    let dir = out_dir("gdb");
    let config = shortened("configs/paper5.toml", 20.0, &dir);
    let script = dir.join("gdb.cmds");
    std::fs::write(
        &script,
        "set pagination off\n\
         break agent/src/lib.rs:237 if self.tick == 500\n\
         run\n\
         info locals\n\
         print self.tick\n\
         print self.position.gains.k_h\n\
         delete\n\
         continue\n",
    )
    .expect("write");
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
    // The breakpoint, a local of the step (its time, 500 ticks of 1 ms) and fields of the
    // controller (the tick, the position loop's k_h of paper5).
    assert!(
        log.contains("Breakpoint 1, quadswarm_agent::Agent::step"),
        "{log}"
    );
    assert!(log.contains("\nt = 0.5\n"), "{log}");
    assert!(log.contains("$1 = 500"), "{log}");
    let k_h = std::fs::read_to_string(&config)
        .expect("config")
        .lines()
        .find_map(|l| l.trim().strip_prefix("k_h = ")?.parse::<f64>().ok())
        .expect("k_h in the scenario");
    // gdb prints a double as Rust's Display does for these (1.0 as `1`).
    assert!(log.contains(&format!("$2 = {k_h}")), "k_h = {k_h}: {log}");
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
