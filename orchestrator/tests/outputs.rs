//! `run --outputs`: a run writes the files it is asked for and no others, in the mode users run
//! (processes) as well as in process; the figures need no CSV; a bad list is a usage error.

mod common;

use std::collections::BTreeSet;
use std::path::Path;

use common::{assert_cleaned_up, out_dir, quadswarm, text};
use quadswarm_orchestrator::plot::FIGURES;

/// The entries of `dir`, top level.
fn entries(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .expect("the output folder")
        .map(|e| {
            e.expect("an entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .collect()
}

/// Runs paper5-calm for 3 s with `extra` arguments; the output folder.
fn run_with(tag: &str, extra: &[&str]) -> std::path::PathBuf {
    let out = out_dir(tag);
    let o = out.display().to_string();
    let mut args = vec![
        "run",
        "configs/paper5-calm.toml",
        "-q",
        "--out",
        &o,
        "--set",
        "duration=3",
        "--set",
        "check.settle_time=2",
    ];
    args.extend_from_slice(extra);
    let r = quadswarm(&args);
    // 3 s is too short to converge: exit 3 (not converged) is the run having run.
    assert!(
        matches!(r.status.code(), Some(0 | 3)),
        "{extra:?}: {}",
        text(&r.stderr)
    );
    out
}

fn set(names: &[&str]) -> BTreeSet<String> {
    names.iter().map(|s| s.to_string()).collect()
}

#[test]
fn over_processes_only_the_csv_is_written_when_asked_for() {
    let out = run_with("outputs-csv", &["--outputs", "csv"]);
    assert_eq!(
        entries(&out),
        set(&[
            "commands.txt",
            "logs",
            "scenario.toml",
            "summary.json",
            "timeseries.csv"
        ])
    );
    // 3 s at dt = 1 ms, every 10th tick kept: a header and 300 rows.
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 301);
    assert_cleaned_up(&out);
}

/// Width and height of a PNG, from its header.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("a PNG");
    let be = |k: usize| u32::from_be_bytes([bytes[k], bytes[k + 1], bytes[k + 2], bytes[k + 3]]);
    assert_eq!(&bytes[1..4], b"PNG", "{}", path.display());
    (be(16), be(20))
}

#[test]
fn over_processes_the_figures_are_drawn_without_a_csv() {
    let out = out_dir("outputs-plots");
    // A generated swarm beyond the bundled ones: 7 UAVs on a random graph, 3 s.
    let config = common::generated(
        &out_dir("outputs-plots-config"),
        "random7",
        &[
            "--uavs",
            "7",
            "--graph",
            "random",
            "--seed",
            "5",
            "--duration",
            "3",
        ],
    );
    let config = config.display().to_string();
    let o = out.display().to_string();
    let r = quadswarm(&["run", &config, "-q", "--out", &o, "--outputs", "plots"]);
    assert!(
        matches!(r.status.code(), Some(0 | 3)),
        "{}",
        text(&r.stderr)
    );
    assert_eq!(
        entries(&out),
        set(&[
            "commands.txt",
            "logs",
            "plots",
            "scenario.toml",
            "summary.json"
        ])
    );
    for name in FIGURES {
        for ext in ["png", "svg"] {
            let f = out.join("plots").join(format!("{name}.{ext}"));
            let len = std::fs::metadata(&f).map(|m| m.len()).unwrap_or(0);
            assert!(len > 10_000, "{} is {len} bytes", f.display());
        }
    }
    // Seven UAVs' commands: six columns, then a second block of four rows for UAV 7; their
    // rotors on a 3 x 3 grid.
    let plots = out.join("plots");
    assert_eq!(
        png_size(&plots.join("commands.png")),
        (160 + 330 * 6, 100 + 4 * 240 * 2)
    );
    assert_eq!(
        png_size(&plots.join("rotor_speeds.png")),
        (420 + 520 * 3, 100 + 380 * 3)
    );
    assert_cleaned_up(&out);
}

#[test]
fn none_leaves_the_verdict_only_and_the_default_is_everything() {
    let none = run_with("outputs-none", &["--inproc", "--outputs", "none"]);
    assert_eq!(entries(&none), set(&["scenario.toml", "summary.json"]));
    // Nothing to redraw from: `plot` says why, naming the folder.
    let r = quadswarm(&["plot", &none.display().to_string()]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&none.display().to_string()) && err.contains("--outputs"),
        "{err}"
    );
    let all = run_with("outputs-all", &["--inproc"]);
    assert_eq!(
        entries(&all),
        set(&[
            "plots",
            "run.mcap",
            "scenario.toml",
            "summary.json",
            "timeseries.csv"
        ])
    );
    let mixed = run_with("outputs-mixed", &["--inproc", "--outputs", "mcap,csv"]);
    assert_eq!(
        entries(&mixed),
        set(&[
            "run.mcap",
            "scenario.toml",
            "summary.json",
            "timeseries.csv"
        ])
    );
}

#[test]
fn a_bad_list_is_a_usage_error() {
    for (list, says) in [
        ("csv,bogus", "bogus"),
        ("none,csv", "none cannot be combined"),
    ] {
        let out = out_dir(&format!("outputs-bad-{}", list.replace(',', "-")));
        let o = out.display().to_string();
        let r = quadswarm(&["run", "--inproc", "--out", &o, "--outputs", list]);
        let err = text(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{list}: {err}");
        assert!(err.contains(says), "{list}: {err}");
        assert!(
            !out.exists(),
            "{list}: a refused run wrote {}",
            out.display()
        );
    }
}
