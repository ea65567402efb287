//! A disk that fills during a run, and an `--out` that cannot be written at all.
//!
//! * The run's folder on a 2 MB tmpfs: paper5 for 10 s fills it, over processes and in
//!   process, and once with the CSV alone (so that it is the file that fails, and nothing
//!   frees room after it: summary.json lives on the room taken at the start). The run ends with exit code 1, names the file and the tick, keeps a
//!   `timeseries.csv` that is a prefix of a complete run's (whole rows only), a `run.mcap`
//!   that a reader streams to its end, and a `summary.json` that says `incomplete`, why and
//!   what each file holds; no process and no shared memory of the run is left.
//! * `--out` under a regular file, or on a read-only mount: the error names the path, exit
//!   code 1, and no process was started.
//!
//! Mounting needs root (CI runs as root). Without it these tests say why and pass, unless
//! `QS_TMPFS=1` makes that a failure.

mod common;
mod schema;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use common::{BIN, live_processes, out_dir, repo, run_id, text};
use serde_json::Value;

/// paper5 cut to 10 s: its files (about 2.2 MB of CSV and 3.2 MB of MCAP) fill 2 MB.
const SETS: [&str; 4] = ["--set", "duration=10", "--set", "check.settle_time=8"];

/// `output.every` of paper5.
const EVERY: u64 = 10;

/// A tmpfs mounted at a fresh folder, unmounted (and the folder removed) when dropped.
struct Tmpfs {
    dir: PathBuf,
}

impl Tmpfs {
    /// Mounts a tmpfs with `options` (`size=2m`, `ro`); `Err` says why it could not.
    fn mount(tag: &str, options: &str) -> Result<Self, String> {
        let dir = std::env::temp_dir().join(format!("qs-tmpfs-{}-{tag}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| format!("cannot make {}: {e}", dir.display()))?;
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(&dir)
            .output();
        match o {
            Ok(o) if o.status.success() => Ok(Self { dir }),
            Ok(o) => {
                let _ = std::fs::remove_dir(&dir);
                Err(format!(
                    "cannot mount a tmpfs (it needs root): {}",
                    text(&o.stderr).trim()
                ))
            }
            Err(e) => {
                let _ = std::fs::remove_dir(&dir);
                Err(format!("cannot run mount: {e}"))
            }
        }
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let umount = |lazy: bool| {
            let mut c = Command::new("umount");
            if lazy {
                c.arg("-l");
            }
            c.arg(&self.dir)
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        };
        // Lazily if still busy (a process of a failed test): detached now, gone once free.
        if umount(false) || umount(true) {
            let _ = std::fs::remove_dir(&self.dir);
        } else {
            eprintln!("could not unmount {}", self.dir.display());
        }
    }
}

/// A tmpfs, or `None` after saying why there is none (a failure with `QS_TMPFS=1`).
fn tmpfs_or_skip(tag: &str, options: &str) -> Option<Tmpfs> {
    match Tmpfs::mount(tag, options) {
        Ok(t) => Some(t),
        Err(why) => {
            assert!(
                std::env::var("QS_TMPFS").as_deref() != Ok("1"),
                "{why} (QS_TMPFS=1: the tmpfs tests must run)"
            );
            eprintln!("skipped: {why}");
            None
        }
    }
}

/// `quadswarm run` with `args`, its pid and how it ended.
fn run(args: &[&str], env: &[(&str, &str)]) -> (u32, Output) {
    let child = Command::new(BIN)
        .args(args)
        .envs(env.iter().copied())
        .current_dir(repo())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("quadswarm starts");
    let pid = child.id();
    (pid, child.wait_with_output().expect("quadswarm ends"))
}

/// Files in /dev/shm and run folders under the iceoryx2 root base of the runs of the orchestrator
/// `pid` (a run id starts with its orchestrator's pid).
fn leftovers_of(pid: u32) -> Vec<PathBuf> {
    let matching = |dir: &str, prefix: String| -> Vec<PathBuf> {
        std::fs::read_dir(dir)
            .map(|d| {
                d.filter_map(Result::ok)
                    .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                    .map(|e| e.path())
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut left = matching("/dev/shm", format!("qs{pid}-"));
    left.extend(matching(
        quadswarm_runtime::iceoryx::ROOT_BASE,
        format!("{pid}-"),
    ));
    left
}

/// The `timeseries.csv` of the same run to a folder with room (in process: the runtimes give
/// the same bytes).
fn complete_csv() -> &'static [u8] {
    static CSV: OnceLock<Vec<u8>> = OnceLock::new();
    CSV.get_or_init(|| {
        let out = out_dir("full-disk-reference");
        let out_s = out.display().to_string();
        let mut args = vec!["run", "--inproc", "--quiet", "--out", &out_s];
        args.extend_from_slice(&SETS);
        let (_, r) = run(&args, &[]);
        assert!(r.status.code().is_some(), "{}", text(&r.stderr));
        let csv = std::fs::read(out.join("timeseries.csv")).expect("the reference CSV");
        let _ = std::fs::remove_dir_all(&out);
        csv
    })
}

/// The tick of every message of `run.mcap`, read as a stream from its start; the error that
/// ended the stream, if any.
fn mcap_ticks(path: &Path) -> (Vec<u64>, Option<String>) {
    let bytes = std::fs::read(path).expect("run.mcap");
    let mut ticks = Vec::new();
    let stream = match mcap::MessageStream::new(&bytes) {
        Ok(s) => s,
        Err(e) => return (ticks, Some(e.to_string())),
    };
    for m in stream {
        match m {
            Ok(m) => {
                let v: Value = serde_json::from_slice(&m.data).expect("a JSON message");
                ticks.extend(v["tick"].as_u64());
            }
            Err(e) => return (ticks, Some(e.to_string())),
        }
    }
    (ticks, None)
}

/// The entry of `file` in summary.json's `outputs`.
fn kept<'a>(summary: &'a Value, file: &str) -> &'a Value {
    summary["outputs"]
        .as_array()
        .and_then(|a| a.iter().find(|k| k["file"] == file))
        .unwrap_or_else(|| panic!("no `{file}` in outputs: {}", summary["outputs"]))
}

/// The run fills a 2 MB disk; everything the module's docs promise of that. `csv_only`: only
/// the CSV is written, so it is the file that fails, and nothing frees room after it.
fn fill_the_disk(tag: &str, inproc: bool, csv_only: bool) {
    let Some(disk) = tmpfs_or_skip(tag, "size=2m") else {
        return;
    };
    let out = disk.dir.join("run");
    let out_s = out.display().to_string();
    let mut args = vec!["run", "--quiet", "--out", &out_s];
    args.extend_from_slice(&SETS);
    if inproc {
        args.push("--inproc");
    }
    if csv_only {
        args.extend(["--outputs", "csv"]);
    }
    let (pid, r) = run(&args, &[]);
    let stderr = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{stderr}");

    // The headline names the file, the tick and the system's error.
    let headline = stderr
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or_else(|| panic!("no headline: {stderr}"));
    let prefix = format!("cannot write {out_s}/");
    let at = headline
        .find(&prefix)
        .unwrap_or_else(|| panic!("the file is not named: {headline}"));
    let failure = &headline[at..];
    let named = &failure[prefix.len()..];
    let file = ["timeseries.csv", "run.mcap"]
        .into_iter()
        .find(|f| named.starts_with(&format!("{f} at tick ")))
        .unwrap_or_else(|| panic!("not a file of the run, or no tick: {headline}"));
    let tick: u64 = named[file.len() + " at tick ".len()..]
        .split(' ')
        .next()
        .and_then(|k| k.parse().ok())
        .unwrap_or_else(|| panic!("no tick: {headline}"));
    assert!(
        failure.ends_with(&format!(
            "(t = {:.3} s): No space left on device (os error 28)",
            tick as f64 * 0.001
        )),
        "{headline}"
    );
    // Well into the run: 2 MB hold some 4 s of it.
    assert!((1000..10_000).contains(&tick), "{headline}");

    // summary.json: incomplete, why, what each file holds.
    let summary = common::summary(&out);
    schema::check(&schema::schema(), &summary, "summary").unwrap();
    assert_eq!(summary["outcome"], "incomplete");
    assert_eq!(summary["reason"].as_str(), Some(failure));
    assert_eq!(summary["ticks_run"].as_u64(), Some(tick));
    assert!(
        stderr.contains("\n  summary.json: written"),
        "the console does not say summary.json was written: {stderr}"
    );
    assert_eq!(summary["mode"], if inproc { "inproc" } else { "processes" });
    assert_eq!(kept(&summary, file)["state"], "truncated");
    if csv_only {
        assert_eq!(file, "timeseries.csv");
    } else {
        assert_eq!(kept(&summary, "plots")["state"], "not_written");
    }

    // The CSV: whole rows, a prefix of the complete run's, as far as summary.json says.
    let csv = std::fs::read(out.join("timeseries.csv")).expect("timeseries.csv");
    let whole = complete_csv();
    assert!(csv.len() < whole.len(), "the CSV is not cut short");
    assert!(
        whole.starts_with(&csv),
        "the CSV kept is not a prefix of the complete one"
    );
    assert!(csv.ends_with(b"\n"), "the CSV ends in a part row");
    let rows = csv.iter().filter(|&&b| b == b'\n').count() as u64 - 1;
    let csv_kept = kept(&summary, "timeseries.csv");
    let last = csv_kept["last_tick"].as_u64().expect("a last tick");
    assert_eq!(rows, last / EVERY + 1, "{csv_kept}");
    assert!(last <= tick, "{csv_kept}");
    assert!(
        stderr.contains(&format!(
            "timeseries.csv: {}: every row up to tick {last} ",
            csv_kept["state"].as_str().unwrap_or("?")
        )),
        "the console does not say what the CSV holds: {stderr}"
    );

    // Nothing of the run left.
    if !inproc {
        let id = run_id(&out);
        assert_eq!(live_processes(&id), 0, "processes of run {id} outlived it");
    }
    let left = leftovers_of(pid);
    assert!(left.is_empty(), "left behind: {left:?}");

    // The MCAP file: read to its end, every message of the ticks up to the one it is said
    // to hold whole.
    if csv_only {
        assert!(!out.join("run.mcap").exists());
        return;
    }
    let mcap_kept = kept(&summary, "run.mcap");
    let (ticks, error) = mcap_ticks(&out.join("run.mcap"));
    assert_eq!(error, None, "run.mcap does not read to its end");
    if let Some(last) = mcap_kept["last_tick"].as_u64() {
        // The reference topic: one message per recorded tick.
        let per_tick = ticks.iter().filter(|&&k| k == 0).count();
        assert!(per_tick > 0);
        for k in (0..=last).step_by(EVERY as usize) {
            let n = ticks.iter().filter(|&&x| x == k).count();
            assert_eq!(
                n, per_tick,
                "run.mcap lacks messages of tick {k}: {mcap_kept}"
            );
        }
    } else {
        assert_eq!(mcap_kept["state"], "truncated", "{mcap_kept}");
    }
    assert!(
        stderr.contains("\n  run.mcap: "),
        "the console does not say what run.mcap holds: {stderr}"
    );
}

#[test]
fn a_full_disk_over_processes_keeps_whole_rows_and_a_summary() {
    fill_the_disk("procs", false, false);
}

#[test]
fn a_full_disk_in_process_keeps_whole_rows_and_a_summary() {
    fill_the_disk("inproc", true, false);
}

#[test]
fn a_disk_filled_by_the_csv_alone_keeps_its_whole_rows_and_a_summary() {
    fill_the_disk("csv", true, true);
}

/// `--out` that cannot be written: the path and the system's error, exit code 1, before any
/// process is started (with RUST_LOG=info, the orchestrator logs each spawn).
fn refused(out: &Path, why: &str) {
    let out_s = out.display().to_string();
    let mut args = vec!["run", "--quiet", "--out", &out_s];
    args.extend_from_slice(&SETS);
    let (pid, r) = run(&args, &[("RUST_LOG", "info")]);
    let stderr = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{stderr}");
    let headline = stderr
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or_else(|| panic!("no headline: {stderr}"));
    assert!(
        headline.contains(&out_s) && headline.ends_with(why),
        "{headline}"
    );
    assert!(
        !stderr.contains("spawn "),
        "a process was started: {stderr}"
    );
    assert!(leftovers_of(pid).is_empty(), "{:?}", leftovers_of(pid));
}

#[test]
fn an_out_under_a_regular_file_is_refused_before_any_process_starts() {
    let dir = out_dir("out-under-a-file");
    std::fs::create_dir_all(&dir).expect("mkdir");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").expect("a file");
    refused(&file.join("run"), "Not a directory (os error 20)");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_out_on_a_read_only_mount_is_refused_before_any_process_starts() {
    let Some(disk) = tmpfs_or_skip("read-only", "size=1m,ro") else {
        return;
    };
    // A folder to make, and one that is there but cannot take a file.
    refused(&disk.dir.join("run"), "Read-only file system (os error 30)");
    refused(&disk.dir, "Read-only file system (os error 30)");
}

/// replay.mcap fills the disk: the run names it and the tick, summary.json says what it
/// holds, and every role replays identically from what was kept.
#[test]
fn a_recording_for_replay_cut_by_a_full_disk_still_replays_what_it_kept() {
    let Some(disk) = tmpfs_or_skip("replay", "size=4m") else {
        return;
    };
    let out = disk.dir.join("run");
    let out_s = out.display().to_string();
    let mut args = vec!["run", "--quiet", "--out", &out_s];
    args.extend_from_slice(&SETS);
    args.extend(["--outputs", "none", "--replayable"]);
    let (pid, r) = run(&args, &[]);
    let stderr = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!("cannot write {out_s}/replay.mcap at tick ")),
        "{stderr}"
    );
    let summary = common::summary(&out);
    schema::check(&schema::schema(), &summary, "summary").unwrap();
    assert_eq!(summary["outcome"], "incomplete");
    let replay_kept = kept(&summary, "replay.mcap");
    assert_eq!(replay_kept["state"], "truncated", "{replay_kept}");
    let last = replay_kept["last_tick"].as_u64().expect("a last tick");
    assert!((500..10_000).contains(&last), "{replay_kept}");
    let replayed = Command::new(BIN)
        .args(["replay", &out_s, "all"])
        .output()
        .expect("replay");
    let said = text(&replayed.stdout);
    assert_eq!(
        replayed.status.code(),
        Some(0),
        "{}",
        text(&replayed.stderr)
    );
    let roles: Vec<&str> = said.lines().filter(|l| !l.starts_with(' ')).collect();
    assert_eq!(roles.len(), 11, "{said}");
    for l in roles {
        // Every tick summary.json says is kept whole, replayed bit for bit.
        let to: u64 = l
            .split(" to tick ")
            .nth(1)
            .and_then(|r| r.split(':').next())
            .and_then(|k| k.parse().ok())
            .unwrap_or_else(|| panic!("{l}"));
        assert!(
            l.contains(": identical from tick 0 ") && to >= last,
            "{l} (kept: {last})"
        );
    }
    let left = leftovers_of(pid);
    assert!(left.is_empty(), "left behind: {left:?}");
}
