//! The paper5 scenarios, run in process end to end (release mode: `cargo test --release`).
//! These assert on the physics: divergence of the printed law, boundedness of the disturbed
//! swarm with the remedies, convergence of the calm swarm.

use std::path::Path;

use quadswarm::Scenario;
use quadswarm_orchestrator::inproc::InProcessSwarm;
use quadswarm_orchestrator::monitor::{Outcome, Summary};
use quadswarm_orchestrator::runtime::drive;

fn run(config: &str) -> Summary {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(config);
    let scenario = Scenario::load(&path).expect("shipped config loads");
    let out = std::env::temp_dir().join(format!("qs-test-{}-{config}", std::process::id()));
    let mut swarm = InProcessSwarm::new(&scenario);
    let result = drive(&scenario, &mut swarm, &out, false).expect("run completes");
    assert!(out.join("timeseries.csv").is_file());
    assert!(out.join("summary.json").is_file());
    let _ = std::fs::remove_dir_all(&out);
    result.summary
}

fn error_at(s: &Summary, uav: usize, t: f64) -> f64 {
    s.uavs[uav]
        .error_at
        .iter()
        .find(|(rt, _)| *rt == t)
        .map(|&(_, e)| e)
        .unwrap_or_else(|| panic!("no error recorded at {t} s"))
}

#[test]
fn printed_law_is_reported_as_diverged_early() {
    let s = run("paper5-printed.toml");
    assert_eq!(s.outcome, Outcome::Diverged);
    let d = s.divergence.as_ref().expect("divergence details");
    assert!(d.t < 5.0, "diverged only at {} s", d.t);
    assert!(d.value.abs() > d.bound || !d.value.is_finite());
    assert!(s.uavs.iter().all(|u| !u.converged));
}

#[test]
fn disturbed_swarm_with_remedies_stays_below_5_cm() {
    let s = run("paper5.toml");
    assert_eq!(s.ticks_run, 120_000);
    assert!(s.divergence.is_none());
    // paper5's own verdict now asks for 0.05 m: a regression fails the default run.
    assert_eq!(s.tolerance, 0.05);
    assert_eq!(
        s.outcome,
        Outcome::Converged,
        "within paper5's 0.05 m tolerance"
    );
    for u in &s.uavs {
        // The recommended remedies reach 0.008 m (docs/control.md), the earlier set 0.14 m.
        assert!(
            u.window_max < 0.05,
            "UAV {}: {} m over [110, 120] s",
            u.uav,
            u.window_max
        );
        assert!(
            u.final_error < 0.05,
            "UAV {} final {}",
            u.uav,
            u.final_error
        );
    }
}

#[test]
fn calm_swarm_converges_below_5_mm() {
    let s = run("paper5-calm.toml");
    assert_eq!(s.outcome, Outcome::Converged);
    for (i, u) in s.uavs.iter().enumerate() {
        // 0.2 mm here (docs/control.md); 5 mm is a tenth of the check's tolerance.
        assert!(u.window_max < 0.005, "UAV {}: {} m", u.uav, u.window_max);
        // Converging, not merely small: far below the error at 1 s (0.7-2.8 m).
        assert!(u.window_max < 0.01 * error_at(&s, i, 1.0));
    }
}

#[test]
fn untuned_line8_converges() {
    let s = run("line8.toml");
    assert_eq!(s.outcome, Outcome::Converged);
    for u in &s.uavs {
        assert!(u.window_max < 0.02, "UAV {}: {} m", u.uav, u.window_max);
    }
}
