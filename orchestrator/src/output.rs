//! The output folder of a run: which files it gets ([`Outputs`]), and [`RunRecorder`], which
//! keeps `timeseries.csv` and `summary.json` of a run (both written by the output crate:
//! [`crate::timeseries`], [`crate::summary_file`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use quadswarm::Scenario;

use crate::frame::SwarmFrame;
use crate::kept::{Kept, WriteFailed};
use crate::monitor::{Summary, SwarmMonitor};
use crate::summary_file::{SummaryFile, SummarySlot, summary_text};
use crate::timeseries::TimeseriesCsv;

pub use crate::summary_file::{RunFacts, SUMMARY_FILE, SummaryNotWritten, SummaryWritten};
pub use crate::timeseries::CSV_FILE;

/// Picks a fresh folder `runs/<scenario>-<n>` when the user gave none.
pub fn default_out_dir(scenario: &str) -> PathBuf {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let base = Path::new("runs");
    let mut k = 0;
    loop {
        let name = if k == 0 {
            format!("{scenario}-{stamp}")
        } else {
            format!("{scenario}-{stamp}-{k}")
        };
        let p = base.join(name);
        if !p.exists() {
            return p;
        }
        k += 1;
    }
}

/// Creates the output folder `out` (and its missing parents) owner-only, 0700: a run's files
/// are its user's. A folder that exists keeps its mode.
pub fn create_out_dir(out: &Path) -> Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(out)
        .with_context(|| format!("cannot create the output folder {}", out.display()))
}

/// One of the files a run may leave out (`--outputs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Output {
    /// `timeseries.csv`: every kept tick.
    Csv,
    /// `run.mcap`: every kept tick, for Foxglove.
    Mcap,
    /// `plots/`: the figures, from the run's rows reduced on the fly (no CSV needed).
    Plots,
    /// None of them: only `summary.json`, `scenario.toml` (and the process logs).
    None,
}

impl Output {
    /// Every file: the default of `--outputs`.
    pub const EVERY: [Output; 3] = [Output::Csv, Output::Mcap, Output::Plots];
}

/// Which of the optional files a run writes. `summary.json` and `scenario.toml` are always
/// written: they are the verdict and how to reproduce it.
#[derive(Clone, Debug, PartialEq)]
pub struct Outputs {
    pub csv: bool,
    pub mcap: bool,
    pub plots: bool,
    /// `replay.mcap` (`run --replayable`), with what it records besides the ticks.
    pub replay: Option<crate::replay::ReplaySource>,
    /// `run --live`: the address of the live view ([`crate::live`]).
    pub live: Option<std::net::SocketAddr>,
    /// `run --realtime`: simulated seconds per wall-clock second.
    pub realtime: Option<f64>,
}

impl Outputs {
    pub const ALL: Outputs = Outputs {
        csv: true,
        mcap: true,
        plots: true,
        replay: None,
        live: None,
        realtime: None,
    };

    /// The files named in `--outputs`; `none` alone means none of them.
    pub fn from_list(list: &[Output]) -> Result<Self, String> {
        if list.contains(&Output::None) {
            if list.len() > 1 {
                return Err("--outputs none cannot be combined with other outputs".into());
            }
            return Ok(Self {
                csv: false,
                mcap: false,
                plots: false,
                replay: None,
                live: None,
                realtime: None,
            });
        }
        Ok(Self {
            csv: list.contains(&Output::Csv),
            mcap: list.contains(&Output::Mcap),
            plots: list.contains(&Output::Plots),
            replay: None,
            live: None,
            realtime: None,
        })
    }
}

/// Writes `timeseries.csv` row by row (every `every`-th tick), if asked to, and `summary.json`
/// at the end. Memory does not grow with the run: rows go straight to a buffered file.
pub struct RunRecorder {
    dir: PathBuf,
    csv: Option<TimeseriesCsv>,
    /// What `timeseries.csv` held when it was closed.
    csv_kept: Option<Kept>,
    every: u64,
    run: RunFacts,
    summary: SummarySlot,
}

impl RunRecorder {
    /// Records `timeseries.csv` and `summary.json` into `dir` (created if missing).
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self> {
        Self::with_csv(dir, scenario, true, "inproc")
    }

    /// Records `summary.json`, and `timeseries.csv` if `csv`, into `dir`, for a run in `mode`.
    /// The room `summary.json` needs is taken now, so that it can be written however full the
    /// disk is by the end.
    pub fn with_csv(
        dir: &Path,
        scenario: &Scenario,
        csv: bool,
        mode: &'static str,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        let run = RunFacts {
            mode,
            wall_time_s: 0.0,
            reason: Some(
                "the run has not ended: it is still running, or it stopped before writing its \
                 summary"
                    .into(),
            ),
            outputs: Vec::new(),
        };
        let none_run = SwarmMonitor::new(scenario).finish(false);
        let summary = SummarySlot::reserve(
            &dir.join(SUMMARY_FILE),
            &summary_text(&SummaryFile::new(&none_run, &run))?,
            SummarySlot::room_for(scenario.uavs()),
        )?;
        let csv = if csv {
            Some(TimeseriesCsv::create(dir, scenario.uavs())?)
        } else {
            None
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            csv,
            csv_kept: None,
            every: scenario.spec.output.every,
            run: RunFacts {
                reason: None,
                ..run
            },
            summary,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Records the frame if it is one of the kept ticks.
    pub fn record(
        &mut self,
        frame: &SwarmFrame,
        monitor: &SwarmMonitor,
    ) -> Result<(), WriteFailed> {
        let Some(csv) = &mut self.csv else {
            return Ok(());
        };
        if !frame.tick.is_multiple_of(self.every) {
            return Ok(());
        }
        csv.record(frame, monitor)
    }

    /// Closes `timeseries.csv` ([`TimeseriesCsv::close`]) and says what it holds; `None`
    /// without a CSV.
    pub fn close_csv(&mut self, after_tick: Option<u64>) -> Option<(Kept, Option<WriteFailed>)> {
        let csv = self.csv.take()?;
        let (kept, failure) = csv.close(after_tick);
        self.csv_kept = Some(kept.clone());
        Some((kept, failure))
    }

    /// What summary.json says of the run itself (mode, wall time, why it stopped, the files).
    pub fn set_run(&mut self, run: RunFacts) {
        self.run = run;
    }

    /// Writes `summary.json` into the room taken for it at the start (after closing the CSV,
    /// if [`RunRecorder::close_csv`] has not). A failed write of the CSV is an error.
    pub fn finish(mut self, summary: &Summary) -> Result<()> {
        if let Some((_, Some(failed))) = self.close_csv(None) {
            return Err(failed.into());
        }
        if let Some(kept) = self.csv_kept.take()
            && !self.run.outputs.iter().any(|k| k.file == CSV_FILE)
        {
            self.run.outputs.insert(0, kept);
        }
        self.write_summary(summary)?;
        Ok(())
    }

    /// Writes `summary.json` as it is: the CSV, if still open, is not closed first.
    pub fn write_summary(self, summary: &Summary) -> Result<SummaryWritten, SummaryNotWritten> {
        let text = summary_text(&SummaryFile::new(summary, &self.run))
            .map_err(|e| SummaryNotWritten::Other(format!("{e:#}")))?;
        self.summary.write(&text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figures of a run draw the same data from its frames as from its `timeseries.csv`
    /// read back, also once the rows are reduced.
    #[test]
    fn figures_from_the_frames_equal_figures_from_the_csv() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5-calm.toml");
        let text = std::fs::read_to_string(&file).expect("paper5-calm");
        let sets = ["duration=25".to_owned(), "check.settle_time=20".to_owned()];
        let text = quadswarm::config::overrides::apply(&text, &file, &sets).expect("--set");
        let scenario = quadswarm::Scenario::from_toml(&text, &file).expect("a scenario");
        let dir = std::env::temp_dir().join(format!("qs-figrec-{}", std::process::id()));
        let mut swarm = crate::inproc::InProcessSwarm::new(&scenario);
        let mut monitor = crate::monitor::SwarmMonitor::new(&scenario);
        let mut csv = RunRecorder::create(&dir, &scenario).expect("csv");
        let mut figures = crate::plot::FigureRecorder::new(&scenario);
        let ran = crate::runtime::run_ticks(
            &scenario,
            &mut swarm,
            &mut monitor,
            true,
            &std::sync::atomic::AtomicBool::new(false),
            |frame, monitor| {
                csv.record(frame, monitor)?;
                figures.record(frame, monitor);
                Ok(())
            },
        )
        .expect("the rows are written");
        ran.expect("every tick runs");
        csv.finish(&monitor.finish(true)).expect("summary.json");
        assert!(
            figures.rows().width() > 1,
            "{} rows: not reduced",
            figures.rows().rows()
        );
        let live = crate::plot::data::RunData::from_rows(&dir, scenario.uavs(), figures.rows())
            .expect("live");
        let read = crate::plot::data::RunData::load(&dir).expect("from the CSV");
        let bits = |s: &crate::plot::data::Series| -> Vec<u64> {
            let mut v: Vec<u64> = s.t.iter().map(|x| x.to_bits()).collect();
            for i in 1..=scenario.uavs() {
                for k in 0..crate::plot::data::PER_UAV.len() {
                    v.extend(s.uav(i, k).iter().map(|x| x.to_bits()));
                }
            }
            v.extend(s.leader.iter().flatten().map(|x| x.to_bits()));
            v
        };
        assert_eq!(bits(&live.lines), bits(&read.lines));
        assert_eq!(bits(&live.rows), bits(&read.rows));
        assert_eq!(live.status, read.status);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
