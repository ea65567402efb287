//! The per-UAV table and verdict printed at the end of a run.

use std::fmt::Write;

use crate::monitor::{Outcome, REPORT_TIMES, Summary};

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
        " {:>9} {:>10} {:>9} {:>9} {:>6}  verdict",
        "final", "window max", "peak Us", "peak tilt", "sat"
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
            " {:>9.4} {:>10} {:>9.2} {:>8.1}° {:>6}  {}",
            u.final_error,
            window_max,
            u.peak_thrust,
            u.peak_tilt_deg,
            u.saturated_ticks,
            if u.converged { "ok" } else { "FAIL" }
        );
    }
    let (a, b) = summary.window;
    let verdict = match summary.outcome {
        Outcome::Converged => format!(
            "CONVERGED: every UAV's formation error over [{a}, {b}] s is below {} m",
            summary.tolerance
        ),
        Outcome::NotConverged => format!(
            "NOT CONVERGED: some UAV's formation error over [{a}, {b}] s is not below {} m{}",
            summary.tolerance, ""
        ),
        Outcome::Diverged => format!(
            "DIVERGED: {}",
            summary
                .divergence
                .as_ref()
                .map_or(String::new(), |d| d.to_string())
        ),
        Outcome::Incomplete => format!(
            "INCOMPLETE: the run stopped at t = {:.3} s",
            summary.simulated_time
        ),
    };
    let _ = writeln!(s, "{verdict}");
    s
}
