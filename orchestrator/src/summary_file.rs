//! `summary.json`, as written: the monitor's [`Summary`] plus what the run was (tool, mode,
//! wall time), with `null` for every figure the run did not reach. Units: metres, seconds,
//! newtons (thrust), newton-metres (torque), degrees where the name says `_deg`. Its fields are documented in
//! `docs/summary.schema.json` (a JSON Schema), which a test checks every written file against.

use serde::Serialize;

use crate::kept::Kept;
use crate::monitor::{Divergence, Outcome, Summary, UavSummary};

/// Bumped whenever a field changes meaning or goes; new fields keep it.
pub const SCHEMA_VERSION: u32 = 1;

/// What the run was, beyond the monitor's figures.
#[derive(Debug, Clone)]
pub struct RunFacts {
    /// `inproc`, `threads`, `processes` or `hosts`.
    pub mode: &'static str,
    pub wall_time_s: f64,
    /// Why the run is incomplete (Ctrl-C, a failed process, a file that could not be written).
    pub reason: Option<String>,
    /// What each output file holds.
    pub outputs: Vec<Kept>,
}

#[derive(Debug, Serialize)]
pub struct SummaryFile<'a> {
    pub schema_version: u32,
    pub tool: &'static str,
    pub tool_version: &'static str,
    pub mode: &'static str,
    pub scenario: &'a str,
    pub outcome: Outcome,
    /// Why an incomplete run stopped (`null` for any other outcome).
    pub reason: Option<&'a str>,
    pub ticks_run: u64,
    pub simulated_time: f64,
    pub wall_time_s: f64,
    /// Ticks per second of wall time (`null` for a run of no tick).
    pub ticks_per_s: Option<f64>,
    pub tolerance: f64,
    /// `[start, end]` of the check window, s.
    pub window: (f64, f64),
    pub lemma1_min_eigenvalue: f64,
    pub divergence: Option<&'a Divergence>,
    /// Why the leader's path cannot be flown by this swarm (empty if it can).
    pub infeasible: &'a [String],
    /// What each output file written tick by tick holds (and the figures, when they will not
    /// be drawn).
    pub outputs: &'a [Kept],
    pub uavs: Vec<UavFile>,
}

#[derive(Debug, Serialize)]
pub struct UavFile {
    pub uav: u32,
    /// `[t, error]` at each report time the run reached (s, m).
    pub error_at: Vec<(f64, f64)>,
    /// The error at the last tick run, m (`null` for a run of no tick).
    pub final_error: Option<f64>,
    /// The max error over the check window and over its halves, m: `null` where the run did
    /// not get into that part of the window.
    pub window_max: Option<f64>,
    pub window_first_half_max: Option<f64>,
    pub window_second_half_max: Option<f64>,
    pub peak_thrust: f64,
    pub peak_torque: [f64; 3],
    pub peak_tilt_deg: f64,
    pub saturated_ticks: u32,
    pub converged: bool,
    /// Converged as a bounded oscillation within the tolerance, not settling.
    pub bounded_oscillation: bool,
}

impl<'a> SummaryFile<'a> {
    pub fn new(s: &'a Summary, run: &'a RunFacts) -> Self {
        let (start, end) = s.window;
        let mid = 0.5 * (start + end);
        let t = s.simulated_time;
        let reached = |from: f64, x: f64| (s.ticks_run > 0 && t > from).then_some(x);
        Self {
            schema_version: SCHEMA_VERSION,
            tool: "quadswarm",
            tool_version: env!("CARGO_PKG_VERSION"),
            mode: run.mode,
            scenario: &s.scenario,
            outcome: s.outcome,
            reason: run
                .reason
                .as_deref()
                .filter(|_| s.outcome == Outcome::Incomplete),
            ticks_run: s.ticks_run,
            simulated_time: t,
            wall_time_s: run.wall_time_s,
            ticks_per_s: (s.ticks_run > 0 && run.wall_time_s > 0.0)
                .then(|| s.ticks_run as f64 / run.wall_time_s),
            tolerance: s.tolerance,
            window: s.window,
            lemma1_min_eigenvalue: s.lemma1_min_eigenvalue,
            divergence: s.divergence.as_ref(),
            infeasible: &s.infeasible,
            outputs: &run.outputs,
            uavs: s
                .uavs
                .iter()
                .map(|u: &UavSummary| UavFile {
                    uav: u.uav,
                    error_at: u.error_at.clone(),
                    final_error: (s.ticks_run > 0).then_some(u.final_error),
                    window_max: reached(start, u.window_max),
                    window_first_half_max: reached(start, u.window_first_half_max),
                    window_second_half_max: reached(mid, u.window_second_half_max),
                    peak_thrust: u.peak_thrust,
                    peak_torque: u.peak_torque,
                    peak_tilt_deg: u.peak_tilt_deg,
                    saturated_ticks: u.saturated_ticks,
                    converged: u.converged,
                    bounded_oscillation: u.bounded_oscillation,
                })
                .collect(),
        }
    }
}
