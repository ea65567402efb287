//! Helpers of the end-to-end tests that run the real `quadswarm` binary.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const BIN: &str = env!("CARGO_BIN_EXE_quadswarm");

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh folder for one test's outputs.
pub fn out_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qs-proc-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Lossy UTF-8 of a process's output.
pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

pub fn quadswarm(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(repo())
        .output()
        .expect("the quadswarm binary runs")
}

pub fn run(config: &str, out: &Path, inproc: bool) -> Output {
    let out_s = out.display().to_string();
    let mut args = vec!["run", config, "--out", &out_s, "--quiet"];
    if inproc {
        args.push("--inproc");
    }
    quadswarm(&args)
}

/// A process run that must end with exit code `code` (stderr shown otherwise).
pub fn run_expecting(config: &str, out: &Path, code: i32) -> Output {
    let r = run(config, out, false);
    assert_eq!(
        r.status.code(),
        Some(code),
        "{}: {}",
        out.display(),
        String::from_utf8_lossy(&r.stderr)
    );
    r
}

pub fn summary(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("valid JSON")
}

/// The run id the orchestrator used, from the command lines it wrote.
pub fn run_id(out: &Path) -> String {
    let cmds = std::fs::read_to_string(out.join("commands.txt")).expect("commands.txt");
    let words: Vec<&str> = cmds.split_whitespace().collect();
    let k = words
        .iter()
        .position(|w| *w == "--run-id")
        .expect("--run-id");
    words[k + 1].to_string()
}

/// Files of run `id` in /dev/shm and its root folder, if any.
pub fn leftovers(id: &str) -> Vec<PathBuf> {
    let prefix = format!("qs{id}_");
    let mut out: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                .map(|e| e.path())
                .collect()
        })
        .unwrap_or_default();
    let root = Path::new(quadswarm_runtime::iceoryx::ROOT_BASE).join(id);
    if root.exists() {
        out.push(root);
    }
    out
}

/// Nothing of the run is left in /dev/shm or under the run's root folder.
pub fn assert_cleaned_up(out: &Path) {
    let id = run_id(out);
    let left = leftovers(&id);
    assert!(left.is_empty(), "leftovers of run {id}: {left:?}");
}

/// Processes of run `id` still alive (their command lines name the run id).
pub fn live_processes(id: &str) -> usize {
    let out = Command::new("pgrep")
        .args(["-f", "--", &format!("--run-id {id} ")])
        .output()
        .expect("pgrep");
    String::from_utf8_lossy(&out.stdout).lines().count()
}

/// A bundled scenario shortened to `seconds` (its check window scaled along), written into
/// `dir`; returns its path.
pub fn shortened(config: &str, seconds: f64, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo().join(config)).expect("config");
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with("duration = ") {
            out.push_str(&format!("duration = {seconds:?}\n"));
        } else if line.starts_with("settle_time = ") {
            out.push_str(&format!("settle_time = {:?}\n", 0.5 * seconds));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    std::fs::create_dir_all(dir).expect("mkdir");
    let name = Path::new(config).file_name().expect("file name");
    let path = dir.join(name);
    std::fs::write(&path, out).expect("write");
    path
}

/// The wall-clock time of the first line of `log` that contains `needle`, from its
/// `tracing` timestamp (`2026-12-15T16:28:44.524065Z`).
pub fn log_time(log: &Path, needle: &str) -> Option<std::time::SystemTime> {
    let text = std::fs::read_to_string(log).ok()?;
    let line = text.lines().find(|l| l.contains(needle))?;
    let stamp = line.split_whitespace().next()?.strip_suffix('Z')?;
    let (date, time) = stamp.split_once('T')?;
    let d: Vec<i64> = date
        .split('-')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    let (hms, frac) = time.split_once('.').unwrap_or((time, "0"));
    let t: Vec<i64> = hms
        .split(':')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    let nanos: u64 = format!("{frac:0<9}")[..9].parse().ok()?;
    // Days from the civil date (Howard Hinnant's algorithm).
    let (y, m) = if d[1] <= 2 {
        (d[0] - 1, d[1] + 9)
    } else {
        (d[0], d[1] - 3)
    };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * m + 2) / 5 + d[2] - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let secs = days * 86_400 + t[0] * 3600 + t[1] * 60 + t[2];
    Some(
        std::time::UNIX_EPOCH
            + std::time::Duration::from_secs(u64::try_from(secs).ok()?)
            + std::time::Duration::from_nanos(nanos),
    )
}

/// Writes a scenario with `quadswarm new` into `dir`.
pub fn generated(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    let path = dir.join(format!("{name}.toml"));
    let path_s = path.display().to_string();
    let mut all = vec!["new", "--name", name, "-o", &path_s, "--force"];
    all.extend_from_slice(args);
    let r = quadswarm(&all);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    path
}

/// Runs `config` over processes and in process; asserts the same exit code and the same
/// `timeseries.csv`, and that the run went the distance it should (`min_ticks`); returns the
/// process run's summary.json.
pub fn assert_process_equals_inproc(config: &Path, tag: &str, min_ticks: u64) -> serde_json::Value {
    let (p, i) = (
        out_dir(&format!("{tag}-proc")),
        out_dir(&format!("{tag}-inproc")),
    );
    let config_s = config.display().to_string();
    let rp = run(&config_s, &p, false);
    let ri = run(&config_s, &i, true);
    let err = String::from_utf8_lossy(&rp.stderr);
    assert_ne!(
        rp.status.code(),
        Some(1),
        "{tag} over processes failed: {err}"
    );
    assert_eq!(rp.status.code(), ri.status.code(), "{tag}: {err}");
    let summary = summary(&p);
    let ticks = summary["ticks_run"].as_u64().expect("ticks_run");
    assert!(ticks >= min_ticks, "{tag}: only {ticks} ticks");
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    assert!(
        csv(&p) == csv(&i),
        "{tag}: the process run differs from the in-process run"
    );
    assert_cleaned_up(&p);
    for d in [&p, &i] {
        let _ = std::fs::remove_dir_all(d);
    }
    summary
}

/// A Python 3 that imports `probe`: the system's `python3` if it does, otherwise the virtual
/// environment `target/tmp/<venv>`, made (python3 -m venv) and filled with `packages` (pip)
/// if missing. `Err` says why there is none. A failed pip install (PyPI out of reach) is a
/// failure, not a skip: python3 is there and says it can install.
pub fn python_with(venv: &str, packages: &[&str], probe: &str) -> Result<PathBuf, String> {
    let imports = |python: &Path| {
        Command::new(python)
            .args(["-c", probe])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    let system = PathBuf::from("python3");
    match Command::new(&system).arg("--version").output() {
        Ok(o) if o.status.success() => {}
        _ => return Err("python3 is not on PATH".into()),
    }
    if imports(&system) {
        return Ok(system);
    }
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(venv);
    let venv_python = dir.join("bin/python");
    if imports(&venv_python) {
        return Ok(venv_python);
    }
    // Built beside and renamed into place, so that a concurrent test run never sees half a
    // venv (a venv may be moved: `python -m` finds its packages relative to itself).
    let building = dir.with_file_name(format!("{venv}.{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&building);
    let o = Command::new(&system)
        .args(["-m", "venv"])
        .arg(&building)
        .output()
        .map_err(|e| format!("python3 -m venv did not run: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "python3 cannot make a virtual environment (Debian: apt-get install python3-venv): {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    eprintln!("installing {packages:?} into {}", dir.display());
    let o = Command::new(building.join("bin/python"))
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .args(packages)
        .output()
        .expect("the venv's python runs");
    assert!(
        o.status.success(),
        "pip could not install {packages:?} into {} (is PyPI reachable?): {}",
        building.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    if std::fs::rename(&building, &dir).is_err() {
        // Another run put its own there first; use that one.
        let _ = std::fs::remove_dir_all(&building);
    }
    assert!(
        imports(&venv_python),
        "{} lacks {packages:?}",
        dir.display()
    );
    Ok(venv_python)
}

/// The Python of [`python_with`], or why there is none; with `QS_PYTHON=1` (as `.ci/run`
/// sets) having none is a failure instead of a skip.
pub fn python_or_skip(found: &Result<PathBuf, String>) -> Result<&Path, &str> {
    match found {
        Ok(p) => Ok(p.as_path()),
        Err(why) => {
            assert!(
                std::env::var("QS_PYTHON").as_deref() != Ok("1"),
                "{why} (QS_PYTHON=1: the Python checks must run)"
            );
            Err(why.as_str())
        }
    }
}
