//! `summary.json`, as written: the monitor's [`Summary`] plus what the run was (tool, mode,
//! wall time), with `null` for every figure the run did not reach. Units: metres, seconds,
//! newtons (thrust), newton-metres (torque), degrees where the name says `_deg`. Its fields are documented in
//! `docs/summary.schema.json` (a JSON Schema), which a test checks every written file against.
//! Its room on the disk is taken at the start of the run ([`SummarySlot`]), so that a run that
//! fills the disk still says how it ended.

use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

use crate::kept::Kept;
use crate::monitor::{Collision, Divergence, Outcome, SafetySummary, Summary, UavSummary};
use crate::rejoin::RejoinSummary;
use quadswarm::config::OnCollision;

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
    /// How close the vehicles' collision envelopes came (`[safety]`).
    pub safety: SafetyFile<'a>,
    pub uavs: Vec<UavFile<'a>>,
}

/// The `safety` object: the closest approach of any two envelopes, and every overlap.
#[derive(Debug, Serialize)]
pub struct SafetyFile<'a> {
    /// The least normalised separation of two envelopes over the run (below 1: they
    /// overlapped), the pair, the tick and time, and the centres' distance then (m); `null`
    /// for one UAV or a run of no tick.
    pub min_separation: Option<f64>,
    pub min_separation_pair: Option<[u32; 2]>,
    pub min_separation_tick: Option<u64>,
    pub min_separation_t: Option<f64>,
    pub min_separation_distance: Option<f64>,
    /// The first overlap and the deepest (`null` if none).
    pub first_collision: Option<&'a Collision>,
    pub deepest_collision: Option<&'a Collision>,
    /// Ticks in which some pair overlapped.
    pub collision_ticks: u64,
    pub on_collision: OnCollision,
    /// Pairs held apart short of their slots at the end (the safety layer's deadlocks).
    pub deadlocks: &'a [[u32; 2]],
}

impl<'a> SafetyFile<'a> {
    fn new(s: &'a SafetySummary) -> Self {
        let some = s.min_separation.is_finite();
        Self {
            min_separation: some.then_some(s.min_separation),
            min_separation_pair: some.then_some(s.min_separation_pair),
            min_separation_tick: some.then_some(s.min_separation_tick),
            min_separation_t: some.then_some(s.min_separation_t),
            min_separation_distance: some.then_some(s.min_separation_distance),
            first_collision: s.first_collision.as_ref(),
            deepest_collision: s.deepest_collision.as_ref(),
            collision_ticks: s.collision_ticks,
            on_collision: s.on_collision,
            deadlocks: &s.deadlocks,
        }
    }
}

#[derive(Debug, Serialize)]
pub struct UavFile<'a> {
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
    /// Ticks in which its collision envelope overlapped another's.
    pub overlap_ticks: u64,
    /// How long (s) switching cut it off from the leader (`[links]`), and the longest such
    /// stretch, `[from, to]` (s; `null` if never).
    pub cut_off_s: f64,
    pub longest_cut_off_s: Option<[f64; 2]>,
    /// Its rejoins after those stretches and how they went (`crate::rejoin`).
    pub rejoin: &'a RejoinSummary,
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
            safety: SafetyFile::new(&s.safety),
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
                    overlap_ticks: u.overlap_ticks,
                    cut_off_s: u.cut_off_s,
                    longest_cut_off_s: u.longest_cut_off_s,
                    rejoin: &u.rejoin,
                })
                .collect(),
        }
    }
}

/// The file name of the summary inside the output folder.
pub const SUMMARY_FILE: &str = "summary.json";

/// `summary.json` as written: pretty JSON and a newline.
pub fn summary_text(file: &SummaryFile) -> Result<Vec<u8>> {
    let mut text = serde_json::to_vec_pretty(file).context("cannot serialise the summary")?;
    text.push(b'\n');
    Ok(text)
}

/// `summary.json`, made at the start of the run with a placeholder (an incomplete run of no
/// tick) padded with spaces to more than the final summary needs, and written over in place at
/// the end: that needs no new block of the disk, so a run that fills the disk still says how
/// it ended. (A copy-on-write file system, btrfs or ZFS, needs new blocks even then.)
pub struct SummarySlot {
    path: PathBuf,
    file: File,
    reserved: u64,
}

/// How `summary.json` was written at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SummaryWritten {
    /// Into the room taken at the start.
    InPlace,
    /// Larger than that room: written beside and renamed over it.
    Grown,
}

/// `summary.json` could not be written at the end; it still holds its placeholder, or (for an
/// I/O error while writing in place) whatever part was written.
#[derive(Debug, thiserror::Error)]
pub enum SummaryNotWritten {
    #[error(
        "the final summary ({needed} bytes) does not fit the {reserved} bytes taken for it at \
         the start, and no more room could be had ({error}): {} still holds what it said at the \
         start (outcome incomplete, no figures)",
        path.display()
    )]
    NoRoom {
        path: PathBuf,
        needed: usize,
        reserved: u64,
        error: std::io::Error,
    },
    #[error("cannot write {}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{0}")]
    Other(String),
}

impl SummarySlot {
    /// Room for the final summary of `uavs` UAVs. Measured: 5 474 bytes for paper5 (5 UAVs)
    /// and 41 774 for a random graph of 40, after 120 s (every report time reached): about
    /// 1 040 bytes per UAV and 300 besides. Twice that per UAV (longer numbers) and 16 KiB for
    /// the rest (the reason, which may quote the last lines of a process's log, the list of
    /// files, an infeasible path).
    pub fn room_for(uavs: usize) -> u64 {
        16 * 1024 + 2048 * uavs as u64
    }

    /// Creates `path` with `text`, padded with spaces (JSON allows them) to `size` bytes.
    pub fn reserve(path: &Path, text: &[u8], size: u64) -> Result<Self> {
        let size = size.max(text.len() as u64 + 1);
        let mut file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let written = (|| {
            file.write_all(text)?;
            let pad = vec![b' '; (size - text.len() as u64 - 1) as usize];
            file.write_all(&pad)?;
            file.write_all(b"\n")?;
            file.flush()
        })();
        if let Err(e) = written {
            let _ = std::fs::remove_file(path);
            return Err(e).with_context(|| {
                format!(
                    "cannot write {} (the room for the run's summary, {size} bytes, is taken \
                     at the start)",
                    path.display()
                )
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
            reserved: size,
        })
    }

    /// Writes `text` over the placeholder: in place if it fits, else beside and renamed over
    /// it, so that a failure leaves the placeholder whole.
    pub fn write(mut self, text: &[u8]) -> Result<SummaryWritten, SummaryNotWritten> {
        let len = text.len() as u64;
        if len <= self.reserved {
            let written = (|| {
                self.file.seek(SeekFrom::Start(0))?;
                self.file.write_all(text)?;
                self.file.set_len(len)?;
                self.file.flush()
            })();
            return match written {
                Ok(()) => Ok(SummaryWritten::InPlace),
                Err(error) => Err(SummaryNotWritten::Io {
                    path: self.path,
                    error,
                }),
            };
        }
        let beside = self.path.with_extension("json.new");
        match std::fs::write(&beside, text).and_then(|()| std::fs::rename(&beside, &self.path)) {
            Ok(()) => Ok(SummaryWritten::Grown),
            Err(error) => {
                let _ = std::fs::remove_file(&beside);
                Err(SummaryNotWritten::NoRoom {
                    path: self.path,
                    needed: text.len(),
                    reserved: self.reserved,
                    error,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("qs-slot-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("mkdir");
        d
    }

    /// The placeholder takes the room (and parses as it is); the final summary goes over it
    /// in place, the rest of the room given back.
    #[test]
    fn the_summary_goes_into_the_room_taken_for_it() {
        let d = dir("fits");
        let path = d.join(SUMMARY_FILE);
        let slot = SummarySlot::reserve(&path, b"{\"outcome\": \"incomplete\"}\n", 4096)
            .expect("reserved");
        assert_eq!(std::fs::metadata(&path).expect("made").len(), 4096);
        let placeholder: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("JSON");
        assert_eq!(placeholder["outcome"], "incomplete");
        let text = b"{\"outcome\": \"converged\"}\n";
        assert!(matches!(slot.write(text), Ok(SummaryWritten::InPlace)));
        assert_eq!(std::fs::read(&path).expect("read"), text);
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A final summary larger than its room is written beside and renamed over it.
    #[test]
    fn a_summary_larger_than_its_room_replaces_it_whole() {
        let d = dir("grows");
        let path = d.join(SUMMARY_FILE);
        let slot = SummarySlot::reserve(&path, b"{}\n", 16).expect("reserved");
        let text = format!("{{\"reason\": \"{}\"}}\n", "x".repeat(100));
        assert!(matches!(
            slot.write(text.as_bytes()),
            Ok(SummaryWritten::Grown)
        ));
        assert_eq!(std::fs::read(&path).expect("read"), text.as_bytes());
        let left: Vec<_> = std::fs::read_dir(&d).expect("ls").collect();
        assert_eq!(left.len(), 1, "{left:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// The room holds the largest summary a swarm can have: every report time reached, every
    /// number as long as a float's shortest form gets, a reason quoting a long log tail.
    #[test]
    fn the_room_holds_the_longest_summary() {
        use crate::kept::{Kept, State};
        let x = -1.234_567_890_123_456_7e-300;
        for uavs in [1, 5, 40, 512] {
            let summary = Summary {
                scenario: "a-scenario-with-a-long-name-of-sixty-four-characters-or-so-yes".into(),
                outcome: Outcome::Incomplete,
                ticks_run: u64::MAX,
                simulated_time: x,
                tolerance: x,
                window: (x, x),
                lemma1_min_eigenvalue: x,
                divergence: Some(Divergence {
                    uav: u32::MAX,
                    tick: u64::MAX,
                    t: x,
                    signal: "tilt max(|roll|, |pitch|) (deg)".into(),
                    value: x,
                    bound: x,
                }),
                infeasible: vec!["z".repeat(200); 3],
                safety: {
                    let c = Collision {
                        pair: [u32::MAX; 2],
                        tick: u64::MAX,
                        t: x,
                        separation: x,
                        depth: x,
                    };
                    SafetySummary {
                        min_separation: x,
                        min_separation_pair: [u32::MAX; 2],
                        min_separation_tick: u64::MAX,
                        min_separation_t: x,
                        min_separation_distance: x,
                        first_collision: Some(c),
                        deepest_collision: Some(c),
                        collision_ticks: u64::MAX,
                        on_collision: OnCollision::Report,
                        deadlocks: vec![[u32::MAX; 2]; crate::monitor::DEADLOCKS_LISTED],
                    }
                },
                uavs: (0..uavs)
                    .map(|_| UavSummary {
                        uav: u32::MAX,
                        error_at: vec![(x, x); crate::monitor::REPORT_TIMES.len()],
                        final_error: x,
                        window_max: x,
                        window_first_half_max: x,
                        window_second_half_max: x,
                        window_second_half_min: x,
                        peak_thrust: x,
                        peak_torque: [x; 3],
                        peak_tilt_deg: x,
                        saturated_ticks: u32::MAX,
                        converged: false,
                        bounded_oscillation: false,
                        overlap_ticks: u64::MAX,
                        cut_off_s: x,
                        longest_cut_off_s: Some([x, x]),
                        rejoin: crate::rejoin::RejoinSummary {
                            rejoins: u32::MAX,
                            met: u32::MAX,
                            missed: u32::MAX,
                            cut_short: u32::MAX,
                            worst: Some(crate::rejoin::RejoinRecord {
                                at_s: x,
                                cut_s: x,
                                bound_s: x,
                                back_within_s: Some(x),
                            }),
                            judged_window_max: x,
                            judged_window_ticks: u64::MAX,
                        },
                    })
                    .collect(),
            };
            let kept =
                |file| Kept::new(file, State::Truncated, Some((u64::MAX, x)), "d".repeat(300));
            let run = RunFacts {
                mode: "processes",
                wall_time_s: x,
                reason: Some("r".repeat(4000)),
                outputs: vec![
                    kept(crate::timeseries::CSV_FILE),
                    kept("run.mcap"),
                    kept("plots"),
                ],
            };
            let text = summary_text(&SummaryFile::new(&summary, &run)).expect("JSON");
            assert!(
                (text.len() as u64) < SummarySlot::room_for(uavs),
                "{uavs} UAVs: {} bytes, room for {}",
                text.len(),
                SummarySlot::room_for(uavs)
            );
        }
    }
}
