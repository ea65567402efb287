//! What every swarm runtime (in-process, or processes over shared memory) provides, and the
//! one driver loop that turns ticks into outputs and a verdict.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Result;
use indicatif::ProgressBar;
use quadswarm::Scenario;
use quadswarm::links::LinkTracker;
use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Reference, SharedData};
use quadswarm::safety::{Closest, SeparationScan};

use crate::frame::SwarmFrame;
use crate::kept::{Kept, OutputFailed, State, WriteFailed};
use crate::live::{LiveView, Pacer};
use crate::monitor::{Summary, SwarmMonitor};
use crate::output::{Outputs, RunFacts, RunRecorder};
use crate::plot::FigureRecorder;
use crate::recording::McapRecorder;
use crate::replay::ReplayRecorder;

/// Reusable per-tick buffers filled by a runtime.
#[derive(Debug, Default)]
pub struct FrameBuffers {
    pub states: Vec<PlantState>,
    pub reference: Reference,
    pub shared: Vec<SharedData>,
    pub commands: Vec<Command>,
    pub telemetry: Vec<ControllerTelemetry>,
    /// The closest pair of the tick's states, and who overlaps ([`FrameBuffers::scan_separation`]).
    pub closest: Closest,
    pub overlapping: Vec<bool>,
    positions: Vec<[f64; 3]>,
    /// With `[links]` and an output that shows them: every message followed through the link
    /// models, once a tick for every output ([`FrameBuffers::track_links`]).
    links: Option<LinkTracker>,
}

impl FrameBuffers {
    /// Finds the closest envelopes of the tick's states: once a tick, for every output.
    pub fn scan_separation(&mut self, scan: &mut SeparationScan) {
        self.positions.clear();
        self.positions
            .extend(self.states.iter().map(|s| s.position));
        self.overlapping.resize(self.states.len(), false);
        self.closest = scan.scan(&self.positions, &mut self.overlapping);
    }

    /// Follows the tick's messages through the link models (the states give the ranges);
    /// nothing without `[links]` or unless `follow` (no output shows them).
    pub fn track_links(&mut self, scenario: &Scenario, tick: u64, follow: bool) {
        if !follow {
            return;
        }
        if self.links.is_none() {
            self.links = scenario
                .link_models()
                .map(|m| LinkTracker::new(m, &scenario.graph));
        }
        if let Some(tracker) = &mut self.links {
            // The positions of the separation scan, just taken from these states.
            tracker.step(tick, &self.positions, self.reference.n);
        }
    }

    /// Tick `tick` (at `t` s) as the outputs see it.
    pub fn frame(&self, tick: u64, t: f64) -> SwarmFrame<'_> {
        SwarmFrame {
            tick,
            t,
            states: &self.states,
            reference: &self.reference,
            shared: &self.shared,
            commands: &self.commands,
            telemetry: &self.telemetry,
            closest: self.closest,
            overlapping: &self.overlapping,
            links: self.links.as_ref(),
        }
    }
}

/// The run was stopped by Ctrl-C (or SIGTERM); the CLI exits with 130.
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[error("interrupted (Ctrl-C)")]
pub struct Interrupted;

/// A runtime runs tick `k` of the swarm: it fills in the states and the reference of tick `k`
/// and the commands computed from them, and lets the plants advance to `k + 1`.
pub trait SwarmRuntime {
    fn tick(&mut self, tick: u64, out: &mut FrameBuffers) -> Result<()>;

    /// How the swarm runs, for summary.json: `inproc`, `threads`, `processes` or `hosts`.
    fn mode(&self) -> &'static str;
}

/// How a run ended.
pub struct RunResult {
    pub summary: Summary,
    pub wall_seconds: f64,
}

/// What [`drive_until`] leaves: how the run ended (its files are written either way), and the
/// figures' data when they were asked for, to draw after the verdict is told.
pub struct Driven {
    pub result: Result<RunResult>,
    pub figures: Option<FigureRecorder>,
}

/// Drives `runtime` through every tick of the scenario, writing `summary.json`,
/// `timeseries.csv` and `run.mcap` into `out_dir` (not the figures), stopping early on
/// divergence. Shows progress on a terminal.
pub fn drive(
    scenario: &Scenario,
    runtime: &mut dyn SwarmRuntime,
    out_dir: &Path,
    show_progress: bool,
) -> Result<RunResult> {
    let outputs = Outputs {
        plots: false,
        ..Outputs::ALL
    };
    let interrupted = AtomicBool::new(false);
    drive_until(
        scenario,
        runtime,
        out_dir,
        &outputs,
        show_progress,
        &interrupted,
    )?
    .result
}

/// [`drive`] writing the chosen `outputs`, also stopping once `interrupted` is set (Ctrl-C).
/// The outputs of the ticks run are written however the run ends.
///
/// A file that cannot be written (a full disk) stops the run at that tick, as Ctrl-C does:
/// the other files are closed as far as they can be, the one that failed is cut after what
/// reached the disk whole, `summary.json` (whose room was taken at the start) says `incomplete`,
/// why and what each file holds, and the result is an [`OutputFailed`] that says the same.
/// The caller then stops the swarm, by dropping it, as after any other failure. The outer
/// error is a failure before the first tick (a file that cannot be created) or one to write
/// `summary.json` at the end of a run whose files were all written.
pub fn drive_until(
    scenario: &Scenario,
    runtime: &mut dyn SwarmRuntime,
    out_dir: &Path,
    outputs: &Outputs,
    show_progress: bool,
    interrupted: &AtomicBool,
) -> Result<Driven> {
    let mut monitor = SwarmMonitor::new(scenario);
    let mut recorder = RunRecorder::with_csv(out_dir, scenario, outputs.csv, runtime.mode())?;
    // One start for run.mcap and the live view, so that their log times are the same.
    let start_clock = std::time::SystemTime::now();
    let mut mcap = if outputs.mcap {
        Some(McapRecorder::create_at(out_dir, scenario, start_clock)?)
    } else {
        None
    };
    let mut live = match outputs.live {
        Some(addr) => Some(LiveView::start(
            scenario,
            addr,
            crate::recording::unix_ns(start_clock)?,
        )?),
        None => None,
    };
    let mut pacer = outputs
        .realtime
        .or(live.as_ref().map(|_| 1.0))
        .map(|factor| Pacer::new(factor, live.as_ref().map(LiveView::pacer_controls)));
    let mut replay = match &outputs.replay {
        Some(source) => Some(ReplayRecorder::create(out_dir, scenario, source)?),
        None => None,
    };
    let mut figures = outputs.plots.then(|| FigureRecorder::new(scenario));
    let progress = if show_progress {
        ProgressBar::new(scenario.ticks)
    } else {
        ProgressBar::hidden()
    };
    progress.set_style(crate::progress::style(
        "{spinner} [{bar:30}] tick {pos}/{len}  {msg}  {rate}  eta {eta}",
        "ticks",
    ));
    let start = Instant::now();
    let follow_links = mcap.is_some() || live.is_some() || figures.is_some();
    let ticked = run_ticks(
        scenario,
        runtime,
        &mut monitor,
        follow_links,
        interrupted,
        |frame, monitor| {
            recorder.record(frame, monitor)?;
            if let Some(mcap) = &mut mcap {
                mcap.record(frame)?;
            }
            if let Some(replay) = &mut replay {
                replay.record(frame)?;
            }
            if let Some(figures) = &mut figures {
                figures.record(frame, monitor);
            }
            if let Some(live) = &mut live {
                live.publish(frame)?;
            }
            if let Some(pacer) = &mut pacer
                && frame.tick.is_multiple_of(scenario.spec.output.every)
            {
                pacer.pace(frame.t, interrupted);
            }
            if frame.tick % 1000 == 0 {
                progress.set_position(frame.tick);
                progress.set_message(format!(
                    "t = {:.1} s  max error {:.3} m",
                    frame.t,
                    monitor.max_error(frame)
                ));
            }
            Ok(())
        },
    );
    progress.finish_and_clear();
    let (ran, mut failure) = match ticked {
        Ok(ran) => (ran, None),
        Err(e) => (Ok(()), Some(e.downcast::<WriteFailed>()?)),
    };
    let after_tick = monitor.ticks_run().checked_sub(1);
    let mut kept = Vec::new();
    // The MCAP files first: cutting a part-written chunk off frees room for the CSV's buffer.
    if let Some(replay) = replay {
        let stopped = monitor.divergence().map(|d| format!("DIVERGED: {d}"));
        let (k, closing) = replay.close(after_tick, stopped.as_deref());
        kept.push(k);
        failure = failure.or(closing);
    }
    if let Some(mcap) = mcap {
        let (k, closing) = mcap.close(after_tick);
        kept.push(k);
        failure = failure.or(closing);
    }
    if let Some((k, closing)) = recorder.close_csv(after_tick) {
        kept.insert(0, k);
        failure = failure.or(closing);
    }
    let stopped_by_ctrl_c = matches!(&ran, Err(e) if e.downcast_ref::<Interrupted>().is_some());
    // The figures are not drawn after a failed write (the disk is full) nor after Ctrl-C (the
    // CLI gives the prompt back at once).
    if outputs.plots && (failure.is_some() || stopped_by_ctrl_c) {
        let why = if failure.is_some() {
            "after a file could not be written"
        } else {
            "after Ctrl-C"
        };
        let later = if outputs.csv {
            format!(
                "`quadswarm plot {}` draws them from timeseries.csv",
                out_dir.display()
            )
        } else {
            "there is no timeseries.csv to draw them from".to_string()
        };
        kept.push(Kept::new(
            "plots",
            State::NotWritten,
            None,
            format!("the figures are not drawn {why}; {later}"),
        ));
    }
    let summary = monitor.finish(ran.is_ok() && failure.is_none());
    let wall = start.elapsed().as_secs_f64();
    recorder.set_run(RunFacts {
        mode: runtime.mode(),
        wall_time_s: wall,
        reason: match (&failure, &ran) {
            (Some(failed), _) => Some(failed.headline()),
            (None, Err(e)) => Some(format!("{e:#}")),
            (None, Ok(())) => None,
        },
        outputs: kept.clone(),
    });
    let written = recorder.write_summary(&summary);
    let Some(failed) = failure else {
        written?;
        return Ok(Driven {
            result: ran.map(|()| RunResult {
                summary,
                wall_seconds: start.elapsed().as_secs_f64(),
            }),
            figures,
        });
    };
    let said = match written {
        Ok(_) => "written: outcome incomplete, with the reason and this list".to_string(),
        Err(e) => format!("NOT written: {e}"),
    };
    Ok(Driven {
        result: Err(OutputFailed {
            failed,
            kept,
            summary: said,
            dir: out_dir.to_path_buf(),
        }
        .into()),
        figures: None,
    })
}

/// The tick loop every run shares, whatever it records: runs `runtime` through the scenario's
/// ticks, handing each frame to `each_frame` (with the monitor as it was before the frame) and
/// then to `monitor`, until the last tick, a divergence, a runtime error or `interrupted`.
///
/// The outer error is `each_frame`'s: the run is abandoned at once. The inner result is how
/// the run itself ended (a runtime error, or [`Interrupted`]); the monitor has seen every
/// tick run either way, so the caller can still give a verdict. The battery calls this with a
/// hook that records nothing: the same verdict as `quadswarm run --inproc`, without the files.
/// With `follow_links`, the frames carry the links' state (`SwarmFrame::links`), for the
/// outputs that show it.
pub fn run_ticks(
    scenario: &Scenario,
    runtime: &mut dyn SwarmRuntime,
    monitor: &mut SwarmMonitor,
    follow_links: bool,
    interrupted: &AtomicBool,
    mut each_frame: impl FnMut(&SwarmFrame, &SwarmMonitor) -> Result<()>,
) -> Result<Result<()>> {
    let mut buf = FrameBuffers::default();
    let mut scan = SeparationScan::new(scenario.envelopes.clone());
    for tick in 0..scenario.ticks {
        if interrupted.load(Ordering::Relaxed) {
            return Ok(Err(Interrupted.into()));
        }
        if let Err(e) = runtime.tick(tick, &mut buf) {
            return Ok(Err(e));
        }
        buf.scan_separation(&mut scan);
        buf.track_links(scenario, tick, follow_links);
        let frame = buf.frame(tick, scenario.time(tick));
        each_frame(&frame, monitor)?;
        monitor.observe(&frame);
        if monitor.stops() {
            break;
        }
    }
    Ok(Ok(()))
}
