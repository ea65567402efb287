//! `quadswarm new` end to end: the real binary writes a scenario that `quadswarm check` accepts,
//! refuses to overwrite without `--force`, prints to stdout with `-o -`, and names bad input.

mod common;

use std::path::PathBuf;
use std::process::Output;

use common::{quadswarm, text};

fn assert_ok(r: &Output, what: &str) {
    assert!(
        r.status.success(),
        "{what}: {:?}\nstdout: {}\nstderr: {}",
        r.status,
        text(&r.stdout),
        text(&r.stderr)
    );
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qs-new-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

const NEW: [&str; 9] = [
    "new", "--uavs", "12", "--graph", "random", "--seed", "7", "--mass", "2,3",
];

#[test]
fn new_writes_a_scenario_that_check_accepts() {
    let dir = scratch("check");
    let file = dir.join("x.toml");
    let file_s = file.display().to_string();

    let r = quadswarm(&[&NEW[..], &["-o", &file_s]].concat());
    assert_ok(&r, "new");
    let summary = text(&r.stderr);
    for part in [
        "12 UAVs",
        "edges",
        "leader links [1]",
        "smallest eigenvalue",
        "hops",
    ] {
        assert!(
            summary.contains(part),
            "no `{part}` in the summary: {summary}"
        );
    }
    assert!(
        r.stdout.is_empty(),
        "the scenario went to the file, not stdout"
    );

    let r = quadswarm(&["check", &file_s]);
    assert_ok(&r, "check");
    assert!(text(&r.stdout).contains("12 UAVs"), "{}", text(&r.stdout));

    // The file is kept unless --force; `-o -` prints the same text.
    let written = std::fs::read_to_string(&file).expect("written");
    let r = quadswarm(&[&NEW[..], &["-o", &file_s]].concat());
    assert_eq!(r.status.code(), Some(1));
    assert!(text(&r.stderr).contains("--force"), "{}", text(&r.stderr));
    let r = quadswarm(&[&NEW[..], &["-o", &file_s, "--force"]].concat());
    assert_ok(&r, "new --force");
    let r = quadswarm(&[&NEW[..], &["-o", "-"]].concat());
    assert_ok(&r, "new -o -");
    assert_eq!(text(&r.stdout), written, "same flags, same file");

    // The command in the file's header makes the file again.
    let command = written.lines().nth(1).expect("a second line");
    let args: Vec<&str> = command
        .strip_prefix("#   quadswarm ")
        .unwrap_or_else(|| panic!("no command in `{command}`"))
        .split_whitespace()
        .collect();
    let r = quadswarm(&args);
    assert_ok(&r, command);
    assert_eq!(text(&r.stdout), written, "`{command}` gives another file");

    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn new_names_bad_input() {
    for (args, message) in [
        (
            &["new", "--uavs", "1", "--graph", "star"][..],
            "needs at least 2 UAVs",
        ),
        (
            &["new", "--uavs", "5", "--leaders", "1,9"][..],
            "UAV id 9 out of range 1..=5",
        ),
        (
            &["new", "--uavs", "5", "--mass", "3..2"][..],
            "0 < min <= max",
        ),
        (
            &["new", "--uavs", "5", "--mass", "heavy"][..],
            "expected MIN,MAX or MIN..MAX",
        ),
        (
            &["new", "--uavs", "5", "--graph", "tree"][..],
            "possible values",
        ),
        (
            &["new", "--uavs", "5", "--hub", "2"][..],
            "only the star graph",
        ),
    ] {
        let r = quadswarm(args);
        assert!(!r.status.success(), "{args:?} was accepted");
        assert!(
            text(&r.stderr).contains(message),
            "{args:?}: no `{message}` in {}",
            text(&r.stderr)
        );
    }
}
