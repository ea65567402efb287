//! The output folder of a run: which files it gets ([`Outputs`]), `timeseries.csv` and
//! `summary.json` (whose room on the disk is taken at the start of the run).

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use quadswarm::Scenario;

use crate::columns;
use crate::frame::SwarmFrame;
use crate::kept::{Kept, State, When, WriteFailed, up_to};
use crate::monitor::{Summary, SwarmMonitor};
use crate::summary_file::SummaryFile;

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
    csv: Option<CsvRows>,
    /// What `timeseries.csv` held when it was closed.
    csv_kept: Option<Kept>,
    every: u64,
    run: RunFacts,
    summary: SummarySlot,
}

/// The file name of the CSV inside the output folder.
pub const CSV_FILE: &str = "timeseries.csv";

/// `timeseries.csv` being written. It knows which rows have reached the file (not only its
/// buffer), so that a file cut short by a full disk can be said to hold every row up to a tick,
/// and a part row after that can be cut off.
struct CsvRows {
    path: PathBuf,
    writer: BufWriter<Counted>,
    values: Vec<f64>,
    line: String,
    /// Bytes handed to the writer so far.
    produced: u64,
    /// Where the header and each row not yet known to be in the file end, with the row's tick
    /// and time, oldest first (a buffer's worth at most).
    pending: VecDeque<(u64, Option<(u64, f64)>)>,
    /// The last row known to be in the file (`None`: none), and where the last whole line in
    /// the file ends.
    in_file: (Option<(u64, f64)>, u64),
    /// The last row recorded.
    last: Option<(u64, f64)>,
    /// A write has failed: nothing more is written, and the file is truncated.
    failed: bool,
}

/// A file that counts the bytes it has taken: those are in the file, whatever is still in
/// the buffer above it.
struct Counted {
    file: File,
    written: u64,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

pub use crate::summary_file::RunFacts;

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
            let path = dir.join(CSV_FILE);
            let file =
                File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            let mut line = columns::header(scenario.uavs()).join(",");
            line.push('\n');
            let mut writer = BufWriter::new(Counted { file, written: 0 });
            // Into the buffer: a failure shows when it is flushed, at a tick.
            writer
                .write_all(line.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
            let header_end = line.len() as u64;
            Some(CsvRows {
                path,
                writer,
                values: Vec::with_capacity(columns::width(scenario.uavs())),
                line,
                produced: header_end,
                pending: VecDeque::from([(header_end, None)]),
                in_file: (None, 0),
                last: None,
                failed: false,
            })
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

    /// Records the frame if it is one of the kept ticks. Numbers are written in Rust's
    /// shortest round-trip form, so equal runs give byte-identical files.
    pub fn record(
        &mut self,
        frame: &SwarmFrame,
        monitor: &SwarmMonitor,
    ) -> Result<(), WriteFailed> {
        let Some(csv) = &mut self.csv else {
            return Ok(());
        };
        if csv.failed || !frame.tick.is_multiple_of(self.every) {
            return Ok(());
        }
        columns::row(frame, monitor, &mut csv.values);
        csv.line.clear();
        for (k, v) in csv.values.iter().enumerate() {
            if k > 0 {
                csv.line.push(',');
            }
            let _ = write!(csv.line, "{v}");
        }
        csv.line.push('\n');
        if let Err(e) = csv.writer.write_all(csv.line.as_bytes()) {
            csv.failed = true;
            let when = When::Tick {
                tick: frame.tick,
                t: frame.t,
            };
            return Err(WriteFailed::new(&csv.path, when, &e));
        }
        csv.produced += csv.line.len() as u64;
        csv.last = Some((frame.tick, frame.t));
        csv.pending.push_back((csv.produced, csv.last));
        csv.settle();
        Ok(())
    }

    /// Flushes `timeseries.csv` (once more after a failure: closing another file may have
    /// freed room) and says what it holds; a part row at the end of a truncated file is cut
    /// off, so that what is left is a CSV file whose every row is whole. `None` without a
    /// CSV. The error is a failure of this flush (the first one was told at its tick).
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

impl CsvRows {
    /// Notes the rows that have reached the file.
    fn settle(&mut self) {
        let written = self.writer.get_ref().written;
        while let Some(&(end, at)) = self.pending.front() {
            if end > written {
                break;
            }
            self.in_file = (at.or(self.in_file.0), end);
            self.pending.pop_front();
        }
    }

    fn close(mut self, after_tick: Option<u64>) -> (Kept, Option<WriteFailed>) {
        let flushed = self.writer.flush();
        self.settle();
        let last = self.last;
        let failure = flushed
            .err()
            .map(|e| WriteFailed::new(&self.path, When::Closing { after_tick }, &e));
        if !self.failed && failure.is_none() {
            let detail = format!("every row{}", up_to(last));
            return (Kept::new(CSV_FILE, State::Complete, last, detail), None);
        }
        // What the buffer still holds is dropped, not written (a part row would come after
        // the cut); the file is cut after its last whole row.
        let (counted, _) = self.writer.into_parts();
        let (last, end) = self.in_file;
        let cut = counted.file.set_len(end);
        let detail = match (last, cut) {
            (Some(_), Ok(())) => format!(
                "every row{}, and nothing after it (`quadswarm plot` draws from it)",
                up_to(last)
            ),
            (None, Ok(())) if end > 0 => "its header and no row".to_string(),
            (None, Ok(())) => "empty: not even its header reached the disk".to_string(),
            (_, Err(e)) => format!(
                "every row{}, then part of the next one (it could not be cut off: {e})",
                up_to(last)
            ),
        };
        (Kept::new(CSV_FILE, State::Truncated, last, detail), failure)
    }
}

/// The file name of the summary inside the output folder.
pub const SUMMARY_FILE: &str = "summary.json";

/// `summary.json` as written: pretty JSON and a newline.
fn summary_text(file: &SummaryFile) -> Result<Vec<u8>> {
    let mut text = serde_json::to_vec_pretty(file).context("cannot serialise the summary")?;
    text.push(b'\n');
    Ok(text)
}

/// `summary.json`, made at the start of the run with a placeholder (an incomplete run of no
/// tick) padded with spaces to more than the final summary needs, and written over in place at
/// the end: that needs no new block of the disk, so a run that fills the disk still says how
/// it ended. (A copy-on-write file system, btrfs or ZFS, needs new blocks even then.)
struct SummarySlot {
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
    fn room_for(uavs: usize) -> u64 {
        16 * 1024 + 2048 * uavs as u64
    }

    /// Creates `path` with `text`, padded with spaces (JSON allows them) to `size` bytes.
    fn reserve(path: &Path, text: &[u8], size: u64) -> Result<Self> {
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
    fn write(mut self, text: &[u8]) -> Result<SummaryWritten, SummaryNotWritten> {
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
        use crate::monitor::{Divergence, Outcome, UavSummary};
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
                    })
                    .collect(),
            };
            let kept =
                |file| Kept::new(file, State::Truncated, Some((u64::MAX, x)), "d".repeat(300));
            let run = RunFacts {
                mode: "processes",
                wall_time_s: x,
                reason: Some("r".repeat(4000)),
                outputs: vec![kept(CSV_FILE), kept("run.mcap"), kept("plots")],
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
