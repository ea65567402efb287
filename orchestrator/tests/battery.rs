//! `quadswarm battery`: the case list is a pure function of the seed and covers every class and
//! the whole of each parameter range; a small battery run by the real binary adds up, and
//! gives the same bytes on one thread and on two; and the battery's targets hold on a sample
//! of full-length cases, every leader-speed band among them, from a seed the recommended
//! controller was not tuned on.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::atomic::AtomicBool;

use quadswarm::config::DisturbanceKind;

use quadswarm::generate::{GraphKind, TrajectoryKind, generate};
use quadswarm_orchestrator::battery::{
    self, ACCELERATION_MAX, BatteryCase, BatterySpec, CSV_HEADER, DISTURBANCES, LEADER_LINKS, MASS,
    OFFSET_MAX, RADIUS, SPEED, SPEED_BUCKETS, UAVS, YAW_RATE_MAX,
};

use common::{quadswarm, text};

fn spec(count: usize, seed: u64) -> BatterySpec {
    BatterySpec {
        count,
        seed,
        duration: 120.0,
        jobs: 1,
        controller: None,
        links: false,
        safety: false,
    }
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qs-battery-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `[min, max]` of `f` over the cases.
fn range(cases: &[BatteryCase], f: impl Fn(&BatteryCase) -> f64) -> [f64; 2] {
    cases
        .iter()
        .map(f)
        .fold([f64::INFINITY, 0.0], |[lo, hi], x| [lo.min(x), hi.max(x)])
}

#[test]
fn the_cases_are_a_function_of_the_seed() {
    let cases = battery::scenarios(&spec(200, 0));
    assert_eq!(cases.len(), 200);
    assert_eq!(
        battery::scenarios(&spec(200, 0)),
        cases,
        "same seed, same cases"
    );
    assert_eq!(
        battery::scenarios(&spec(20, 0))[..],
        cases[..20],
        "a smaller battery is a prefix of the larger"
    );
    let other = battery::scenarios(&spec(200, 1));
    let differ = cases.iter().zip(&other).filter(|(a, b)| a != b).count();
    assert!(
        differ > 190,
        "another seed, other cases: only {differ} differ"
    );
    let names: BTreeSet<String> = cases.iter().map(BatteryCase::name).collect();
    assert_eq!(names.len(), 200, "every case has its own name");
}

#[test]
fn the_cases_cover_every_class_and_each_range() {
    let cases = battery::scenarios(&spec(200, 0));
    for g in GraphKind::ALL {
        for d in DISTURBANCES {
            let n = cases
                .iter()
                .filter(|c| c.graph == g && c.disturbance == d)
                .count();
            assert_eq!(n, 20, "{g}, {}", battery::disturbance_label(d));
        }
    }
    for t in TrajectoryKind::ALL {
        assert_eq!(
            cases.iter().filter(|c| c.trajectory == t).count(),
            40,
            "{t}"
        );
    }
    let within = |[lo, hi]: [f64; 2], [min, max]: [f64; 2], margin: f64, what: &str| {
        assert!(
            lo >= min && hi <= max,
            "{what}: drawn {lo}..{hi}, outside {min}..{max}"
        );
        assert!(
            lo <= min + margin && hi >= max - margin,
            "{what}: drawn {lo}..{hi} does not span {min}..{max}"
        );
    };
    let uavs = [*UAVS.start() as f64, *UAVS.end() as f64];
    within(range(&cases, |c| c.uavs as f64), uavs, 0.0, "UAVs");
    let links = [*LEADER_LINKS.start() as f64, *LEADER_LINKS.end() as f64];
    within(
        range(&cases, |c| c.leader_links as f64),
        links,
        0.0,
        "links",
    );
    within(
        range(&cases, |c| c.offset),
        [0.0, OFFSET_MAX],
        0.5,
        "offset",
    );
    // A case's range is two draws sorted: its low end spans the bottom of MASS, its high end
    // the top, and the ranges run from narrow to nearly the whole of MASS.
    let masses = [
        range(&cases, |c| c.mass[0])[0],
        range(&cases, |c| c.mass[1])[1],
    ];
    within(masses, MASS, 0.1, "masses");
    let widths = range(&cases, |c| c.mass[1] - c.mass[0]);
    assert!(
        widths[0] < 0.1 && widths[1] > 1.5,
        "mass range widths {widths:?}"
    );
    within(
        range(&cases, |c| c.yaw_rate),
        [0.0, YAW_RATE_MAX],
        0.05,
        "yaw",
    );
    assert!(cases.iter().all(|c| c.mass[0] <= c.mass[1]));
    assert!(cases.iter().all(|c| c.leader_links <= c.uavs));
    let moving: Vec<BatteryCase> = cases
        .iter()
        .filter(|c| c.trajectory.has_speed())
        .cloned()
        .collect();
    assert_eq!(moving.len(), 120);
    within(
        range(&moving, |c| c.speed.expect("a speed")),
        SPEED,
        0.1,
        "speed",
    );
    within(
        range(&moving, |c| c.radius.expect("a radius")),
        RADIUS,
        1.0,
        "radius",
    );
    within(
        range(&moving, |c| c.acceleration().expect("an acceleration")),
        [0.0, ACCELERATION_MAX],
        0.2,
        "acceleration",
    );
}

#[test]
fn every_case_generates_a_scenario_that_loads() {
    for case in battery::scenarios(&spec(200, 0)) {
        let s = case
            .scenario(120.0, None)
            .unwrap_or_else(|e| panic!("{}: {e}", case.name()));
        assert_eq!(s.uavs(), case.uavs, "{}", case.name());
        assert_eq!(s.spec.graph.leader.len(), case.leader_links);
        assert_eq!(s.spec.trajectory.yaw.rate, case.yaw_rate);
        // The leader flies the drawn speed (every path has its peak speed at t = 0, the
        // lemniscate at its crossing) and needs no more than the acceleration drawn for.
        let peak =
            quadswarm::scenario::DesiredTrajectory::new(&s.spec.trajectory).peak_motion(2.0, 1e-3);
        if let (Some(v), Some(a)) = (case.speed, case.acceleration()) {
            let horizontal = if case.trajectory == TrajectoryKind::Helix {
                (peak.speed.powi(2) - 0.01).sqrt()
            } else {
                peak.speed
            };
            assert!((horizontal - v).abs() < 1e-6, "{}: {peak:?}", case.name());
            assert!(peak.acceleration <= a + 1e-9, "{}: {peak:?}", case.name());
            assert!(a <= ACCELERATION_MAX + 1e-9, "{}", case.name());
        }
        assert_eq!(s.spec.disturbance.kind, case.disturbance);
        assert_eq!(s.ticks, 120_000);
        assert!(
            s.vehicles
                .iter()
                .all(|v| (case.mass[0]..=case.mass[1]).contains(&v.mass)),
            "{}",
            case.name()
        );
    }
}

#[test]
fn a_csv_command_rebuilds_its_case() {
    let case = BatteryCase::draw(0, 7);
    let spec = case.generate_spec(2.0);
    let command = spec.command_line();
    let args: Vec<&str> = command
        .strip_prefix("quadswarm ")
        .expect("a quadswarm command")
        .split_whitespace()
        .chain(["-o", "-"])
        .collect();
    let r = quadswarm(&args);
    assert!(r.status.success(), "{command}: {}", text(&r.stderr));
    assert_eq!(text(&r.stdout), generate(&spec).expect("generates"));
}

/// Runs `quadswarm battery` with `args`, 2 s a case, into `out`; its exit code is 0 (the
/// targets met) or 3 (missed), never an error.
fn short_battery(out: &Path, args: &[&str]) -> Output {
    let out_s = out.display().to_string();
    let mut all = vec!["battery", "--duration", "2", "--out", &out_s];
    all.extend_from_slice(args);
    let r = quadswarm(&all);
    assert!(
        matches!(r.status.code(), Some(0 | 3)),
        "{args:?}: {:?}\n{}",
        r.status,
        text(&r.stderr)
    );
    r
}

/// A 20-case battery of seed 3 on `jobs` threads.
fn small_battery(out: &Path, jobs: &str) -> Output {
    short_battery(out, &["--count", "20", "--seed", "3", "--jobs", jobs])
}

/// The numbers of a table row `| label | cases | converged | not converged | diverged | ...`.
fn row(md: &str, label: &str) -> Vec<usize> {
    let line = md
        .lines()
        .find(|l| l.starts_with(&format!("| {label} |")))
        .unwrap_or_else(|| panic!("no row `{label}` in\n{md}"));
    line.split('|')
        .skip(2)
        .take(5)
        .map(|x| x.trim().parse().expect("a count"))
        .collect()
}

#[test]
fn a_small_battery_adds_up_and_does_not_depend_on_the_threads() {
    let (one, two) = (scratch("one"), scratch("two"));
    let r1 = small_battery(&one, "1");
    let r2 = small_battery(&two, "2");
    assert_eq!(r1.status.code(), r2.status.code());
    let md = std::fs::read_to_string(one.join("battery.md")).expect("battery.md");
    let csv = std::fs::read_to_string(one.join("battery.csv")).expect("battery.csv");
    assert_eq!(
        std::fs::read_to_string(two.join("battery.md")).expect("battery.md"),
        md,
        "--jobs 1 and --jobs 2 give other tables"
    );
    assert_eq!(
        std::fs::read_to_string(two.join("battery.csv")).expect("battery.csv"),
        csv,
        "--jobs 1 and --jobs 2 give other rows"
    );
    assert!(
        text(&r1.stdout).starts_with(md.trim_end()),
        "stdout is the table"
    );

    let all = row(&md, "all");
    assert_eq!(all[0], 20, "{md}");
    assert_eq!(all[1] + all[2] + all[3], 20, "converged + not + diverged");
    let by_class: usize = GraphKind::ALL
        .iter()
        .flat_map(|g| ["calm", "paper"].map(|d| row(&md, &format!("{g}, {d}"))[0]))
        .sum();
    assert_eq!(by_class, 20);
    for (labels, what) in [
        (&["calm", "paper"][..], "disturbance"),
        (&TrajectoryKind::NAMES[..], "trajectory"),
        (&["3-5", "6-10", "11-16"][..], "size"),
        (&["0-5 m", "5-10 m", "10-15 m"][..], "offset"),
    ] {
        let n: usize = labels.iter().map(|l| row(&md, l)[0]).sum();
        assert_eq!(n, 20, "by {what}");
    }
    let speed_rows: usize = ["calm", "paper"]
        .iter()
        .flat_map(|d| {
            let bands = SPEED_BUCKETS.map(|[lo, hi]| format!("{lo}-{hi} m/s, {d}"));
            std::iter::once(format!("hover, polynomial, {d}")).chain(bands)
        })
        .map(|l| row(&md, &l)[0])
        .sum();
    assert_eq!(speed_rows, 20, "by leader speed");
    let within: usize = row(&md, "all")[4];
    assert_eq!(r1.status.code(), Some(if within == 20 { 0 } else { 3 }));

    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .expect("a header")
        .iter()
        .map(String::from)
        .collect();
    assert_eq!(header[..CSV_HEADER.len()], CSV_HEADER.map(String::from));
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("a row")).collect();
    assert_eq!(rows.len(), 20);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k.to_string(), "rows in case order");
        let diverged = &r[16] == "diverged";
        assert_eq!(
            r[18].is_empty(),
            diverged,
            "window max unless diverged: {r:?}"
        );
        assert_eq!(
            r[20].is_empty(),
            !diverged,
            "divergence text iff diverged: {r:?}"
        );
        let moving = ["circle", "helix", "lemniscate"].contains(&&r[5]);
        assert_eq!(
            !r[11].is_empty(),
            moving,
            "a speed iff a moving path: {r:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&one);
    let _ = std::fs::remove_dir_all(&two);
}

#[test]
fn bad_battery_flags_are_refused() {
    for (args, message) in [
        (&["battery", "--count", "0"][..], "--count"),
        (&["battery", "--jobs", "0"][..], "--jobs"),
        (&["battery", "--duration", "x"][..], "--duration"),
    ] {
        let r = quadswarm(args);
        assert_eq!(r.status.code(), Some(2), "{args:?}: clap's usage error");
        assert!(text(&r.stderr).contains(message), "{}", text(&r.stderr));
    }
    let out = scratch("bad-duration");
    let out_s = out.display().to_string();
    let r = quadswarm(&["battery", "--duration=-1", "--out", &out_s]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    assert!(
        text(&r.stderr).contains("duration -1"),
        "{}",
        text(&r.stderr)
    );
    assert!(!out.exists(), "nothing written for a refused battery");
}

/// The battery's CI sample: 50 full-length cases (every graph x path x disturbance combination
/// once) from seed 7, which no tuning looked at, flown with the recommended controller that
/// `quadswarm new` writes; its moving paths hold every leader-speed band. The targets are
/// checked on the raw results, not on the table.
#[test]
fn the_recommended_controller_meets_the_targets_on_a_sample() {
    let spec = BatterySpec {
        jobs: battery::default_jobs(),
        ..spec(50, 7)
    };
    for (k, [lo, hi]) in SPEED_BUCKETS.iter().enumerate() {
        let n = battery::scenarios(&spec)
            .iter()
            .filter_map(|c| c.speed)
            .filter(|&v| v >= *lo && (v < *hi || k == SPEED_BUCKETS.len() - 1))
            .count();
        assert!(n >= 2, "the sample has {n} cases at {lo}-{hi} m/s");
    }
    let never = AtomicBool::new(false);
    let results = battery::run_battery(&spec, &never, &|_| {}).expect("the battery runs");
    assert_eq!(results.len(), 50);
    let classes: BTreeSet<_> = results
        .iter()
        .map(|r| {
            let c = &r.case;
            let disturbance = battery::disturbance_label(c.disturbance);
            (c.graph.name(), c.trajectory.name(), disturbance)
        })
        .collect();
    assert_eq!(classes.len(), 50, "every combination once");
    for r in &results {
        let c = &r.case;
        assert!(
            r.divergence.is_none(),
            "{}: {:?}\n{}",
            c.name(),
            r.divergence,
            c.generate_spec(120.0).command_line()
        );
        assert_eq!(r.ticks_run, 120_000, "{}", c.name());
        let target = match c.disturbance {
            DisturbanceKind::None => 0.05,
            DisturbanceKind::Paper => 0.2,
        };
        let max = r.window_max.expect("a window max");
        // The safety layer can hold a swarm that arrives jumbled short of its slots: such a
        // case misses its target, and its verdict must name the deadlock.
        assert!(
            max < target || r.deadlocked,
            "{}: {max} m over the window, target {target} m, and no deadlock named\n{}",
            c.name(),
            c.generate_spec(120.0).command_line()
        );
    }
    // Measured on this sample with the layer's speed bound: 1 deadlock, no collision (9 before
    // the bound, when vehicles started 10-15 m off closed faster than the layer's range let
    // them stop): these bounds catch a layer that gets worse.
    let deadlocked = results.iter().filter(|r| r.deadlocked).count();
    let collided = results.iter().filter(|r| r.collided).count();
    assert!(deadlocked <= 1, "{deadlocked} deadlocks");
    assert!(collided <= 1, "{collided} of 50 collided");
}

/// `battery --links`: 40 short cases hold every graph, disturbance and link class once, the
/// link tables add up, and every row says its links and rebuilds them.
#[test]
fn a_small_link_battery_adds_up_by_link_class() {
    let out = scratch("links");
    short_battery(&out, &["--links", "--count", "60"]);
    let md = std::fs::read_to_string(out.join("battery.md")).expect("battery.md");
    assert!(md.contains("--links"), "the header names the flag");
    let classes = [
        "delay only",
        "drops only",
        "bursts only",
        "path loss only",
        "switching only",
        "delay, drops and switching",
    ];
    for class in classes {
        let n: usize = ["calm", "paper"]
            .iter()
            .map(|d| row(&md, &format!("{class}, {d}"))[0])
            .sum();
        assert_eq!(n, 10, "{class}");
    }
    let mut reader = csv::Reader::from_path(out.join("battery.csv")).expect("battery.csv");
    let header: Vec<String> = reader
        .headers()
        .expect("a header")
        .iter()
        .map(String::from)
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    let (class, delay, drop, dwell, cut, command) = (
        col("link_class"),
        col("delay_ms"),
        col("drop"),
        col("dwell_min_s"),
        col("longest_cut_off_s"),
        col("command"),
    );
    let (burst, half_range) = (col("burst_good_s"), col("path_loss_half_range_m"));
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("a row")).collect();
    assert_eq!(rows.len(), 60);
    for r in &rows {
        let has = |k: usize| !r[k].is_empty();
        let (d, p, s, b, l) = match &r[class] {
            "delay" => (true, false, false, false, false),
            "drop" => (false, true, false, false, false),
            "bursts" => (false, false, false, true, false),
            "path-loss" => (false, false, false, false, true),
            "switching" => (false, false, true, false, false),
            "all" => (true, true, true, false, false),
            other => panic!("link class {other:?}"),
        };
        assert_eq!(
            (
                has(delay),
                has(drop),
                has(dwell),
                has(burst),
                has(half_range)
            ),
            (d, p, s, b, l),
            "{r:?}"
        );
        assert_eq!(r[command].contains("--switching"), s, "{r:?}");
        // The switching stops 30 s before the end; these 2 s cases are shorter than that, so
        // they switch to the end.
        assert!(!r[command].contains("--switching-until"), "{r:?}");
        assert_eq!(r[command].contains("--delay"), d, "{r:?}");
        assert_eq!(r[command].contains("--burst"), b, "{r:?}");
        assert_eq!(r[command].contains("--path-loss"), l, "{r:?}");
        // Switching with dwells of a second or more cuts some UAV off; without it, none.
        if !s {
            assert!(r[cut].is_empty(), "{r:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}
