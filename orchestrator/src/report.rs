//! The per-UAV table and verdict printed at the end of a run.

use std::fmt::Write;

use crate::monitor::{Outcome, REPORT_TIMES, Summary};
use quadswarm::config::OnCollision;

/// `; UAVs 3 and 7 in a bounded oscillation ...` when some UAV's error is within the tolerance
/// but oscillating rather than settling (empty otherwise).
fn oscillating(summary: &Summary) -> String {
    let ids: Vec<String> = summary
        .uavs
        .iter()
        .filter(|u| u.bounded_oscillation)
        .map(|u| u.uav.to_string())
        .collect();
    if ids.is_empty() {
        return String::new();
    }
    let (lo, hi) = summary.uavs.iter().filter(|u| u.bounded_oscillation).fold(
        (f64::INFINITY, 0.0_f64),
        |(lo, hi), u| {
            (
                lo.min(u.window_second_half_min),
                hi.max(u.window_second_half_max),
            )
        },
    );
    format!(
        "; UAV{} {} in a bounded oscillation within it ({:.4}-{:.4} m), not settling",
        if ids.len() == 1 { "" } else { "s" },
        ids.join(", "),
        lo,
        hi
    )
}

/// `COLLISION: ...`: the first overlap, the deepest, and how many ticks were in overlap.
fn collision(summary: &Summary) -> String {
    let sf = &summary.safety;
    let (Some(first), Some(deepest)) = (sf.first_collision, sf.deepest_collision) else {
        return "COLLISION".to_string();
    };
    let flew = match sf.on_collision {
        OnCollision::Report => "the run flew on",
        OnCollision::Stop => "the run stopped there",
    };
    format!(
        "COLLISION: two collision envelopes overlapped, first {first} ({flew}); the deepest \
         {deepest}; {} tick{} with an overlap",
        sf.collision_ticks,
        if sf.collision_ticks == 1 { "" } else { "s" }
    )
}

/// `cut off from the leader by switching: UAV 3 for 2.10 s (longest 12.40-13.90 s); ...`, for
/// a run in which some UAV had no path of edges to the leader.
fn cut_off(summary: &Summary) -> Option<String> {
    let cut: Vec<String> = summary
        .uavs
        .iter()
        .filter_map(|u| {
            let [a, b] = u.longest_cut_off_s?;
            Some(format!(
                "UAV {} for {:.2} s (longest {a:.2}-{b:.2} s)",
                u.uav, u.cut_off_s
            ))
        })
        .collect();
    (!cut.is_empty()).then(|| format!("cut off from the leader by switching: {}", cut.join("; ")))
}

/// `after rejoining: UAV 3 back within 0.05 m 2.40 s after its rejoin at 16.52 s (given 13.09
/// s after a cut of 8.09 s); ...`: per UAV that switching cut off, the judged rejoin that used
/// the most of its time, and how many missed theirs.
fn rejoins(summary: &Summary) -> Option<String> {
    let tol = summary.tolerance;
    let lines: Vec<String> = summary
        .uavs
        .iter()
        .filter(|u| u.rejoin.rejoins > 0)
        .map(|u| {
            let r = &u.rejoin;
            let worst = r.worst.map_or_else(
                || "none judged (cut off again or the run ended first)".to_string(),
                |w| {
                    let back = w.back_within_s.map_or_else(
                        || "not back".to_string(),
                        |b| format!("back within {tol} m {b:.2} s"),
                    );
                    format!(
                        "{back} after its rejoin at {:.2} s (given {:.2} s after a cut of {:.2} s)",
                        w.at_s, w.bound_s, w.cut_s
                    )
                },
            );
            let missed = if r.missed > 0 {
                format!(", {} of {} rejoins missed", r.missed, r.rejoins)
            } else {
                String::new()
            };
            format!("UAV {} {worst}{missed}", u.uav)
        })
        .collect();
    (!lines.is_empty()).then(|| format!("after rejoining: {}", lines.join("; ")))
}

/// `closest approach: ...`, for every run of two or more UAVs.
fn closest_approach(summary: &Summary) -> String {
    let sf = &summary.safety;
    if !sf.min_separation.is_finite() {
        return "closest approach: one UAV, nothing to approach".to_string();
    }
    let [a, b] = sf.min_separation_pair;
    format!(
        "closest approach: UAVs {a} and {b}, {:.3} m apart at t = {:.3} s, {:.2} of the distance \
         at which their collision envelopes touch{}",
        sf.min_separation_distance,
        sf.min_separation_t,
        sf.min_separation,
        if sf.min_separation >= 1.0 {
            ": no envelopes overlapped"
        } else {
            ""
        }
    )
}

pub fn render(summary: &Summary) -> String {
    let mut s = String::new();
    let times: Vec<f64> = REPORT_TIMES
        .iter()
        .copied()
        .filter(|&t| t <= summary.simulated_time + 1e-9)
        .collect();
    let _ = write!(s, "{:>4}", "UAV");
    for t in &times {
        let _ = write!(s, " {:>9}", format!("e@{t}s"));
    }
    let _ = writeln!(
        s,
        " {:>9} {:>10} {:>9} {:>9} {:>6} {:>7}  verdict",
        "final", "window max", "peak Us", "peak tilt", "sat", "overlap"
    );
    for u in &summary.uavs {
        let _ = write!(s, "{:>4}", u.uav);
        for t in &times {
            let e = u.error_at.iter().find(|(rt, _)| rt == t).map(|&(_, e)| e);
            let _ = write!(s, " {:>9}", e.map_or("-".into(), |e| format!("{e:.4}")));
        }
        // A run that stopped before the window has no window max: "-", as in summary.json's null.
        let window_max = if summary.simulated_time > summary.window.0 {
            format!("{:.4}", u.window_max)
        } else {
            "-".to_string()
        };
        let _ = writeln!(
            s,
            " {:>9.4} {:>10} {:>9.2} {:>8.1}° {:>6} {:>7}  {}",
            u.final_error,
            window_max,
            u.peak_thrust,
            u.peak_tilt_deg,
            u.saturated_ticks,
            u.overlap_ticks,
            match (u.overlap_ticks > 0, u.converged, u.bounded_oscillation) {
                (true, _, _) => "COLLIDED",
                (false, true, true) => "ok (oscillating)",
                (false, true, false) => "ok",
                (false, false, _) => "FAIL",
            }
        );
    }
    let (a, b) = summary.window;
    let verdict = match summary.outcome {
        Outcome::Converged => format!(
            "CONVERGED: every UAV's formation error over [{a}, {b}] s is below {} m{}",
            summary.tolerance,
            oscillating(summary)
        ),
        Outcome::NotConverged => format!(
            "NOT CONVERGED: some UAV's formation error over [{a}, {b}] s is not below {} m{}",
            summary.tolerance,
            if summary.infeasible.is_empty() {
                ""
            } else {
                " (an infeasible path)"
            }
        ),
        Outcome::Diverged => format!(
            "DIVERGED: {}",
            summary
                .divergence
                .as_ref()
                .map_or(String::new(), |d| d.to_string())
        ),
        Outcome::Collision => collision(summary),
        Outcome::Incomplete => format!(
            "INCOMPLETE: the run stopped at t = {:.3} s",
            summary.simulated_time
        ),
    };
    let _ = writeln!(s, "{}", closest_approach(summary));
    let _ = writeln!(s, "{verdict}");
    if let Some(line) = cut_off(summary) {
        let _ = writeln!(s, "{line}");
    }
    if let Some(line) = rejoins(summary) {
        let _ = writeln!(s, "{line}");
    }
    if !summary.safety.deadlocks.is_empty() {
        let pairs: Vec<String> = summary
            .safety
            .deadlocks
            .iter()
            .map(|[a, b]| format!("{a}-{b}"))
            .collect();
        let _ = writeln!(
            s,
            "deadlock: UAVs held apart short of their slots by the safety layer (pairs {})",
            pairs.join(", ")
        );
    }
    // A path the vehicles cannot fly is the reason, not the controller.
    if matches!(
        summary.outcome,
        Outcome::NotConverged | Outcome::Diverged | Outcome::Collision
    ) && !summary.infeasible.is_empty()
    {
        let _ = writeln!(
            s,
            "the path is infeasible for this swarm: {}",
            summary.infeasible.join("; ")
        );
    }
    s
}
