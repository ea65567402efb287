//! `timeseries.csv`: a row of [`crate::columns`] per kept tick, written as the run goes (memory
//! does not grow with the run). A file cut short by a full disk is cut after its last whole row
//! and says up to which tick it holds.

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::columns;
use crate::frame::SwarmFrame;
use crate::kept::{Kept, State, When, WriteFailed, up_to};
use crate::monitor::SwarmMonitor;

/// The file name of the CSV inside the output folder.
pub const CSV_FILE: &str = "timeseries.csv";

/// `timeseries.csv` being written, a row per call of [`TimeseriesCsv::record`]. It knows which rows have reached the file (not only its
/// buffer), so that a file cut short by a full disk can be said to hold every row up to a tick,
/// and a part row after that can be cut off.
pub struct TimeseriesCsv {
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

impl TimeseriesCsv {
    /// Creates `<dir>/timeseries.csv` for a swarm of `uavs` and puts its header in the buffer
    /// (a failure to write it shows when the buffer is flushed, at a tick).
    pub fn create(dir: &Path, uavs: usize) -> Result<Self> {
        let path = dir.join(CSV_FILE);
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut line = columns::header(uavs).join(",");
        line.push('\n');
        let mut writer = BufWriter::new(Counted { file, written: 0 });
        writer
            .write_all(line.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        let header_end = line.len() as u64;
        Ok(Self {
            path,
            writer,
            values: Vec::with_capacity(columns::width(uavs)),
            line,
            produced: header_end,
            pending: VecDeque::from([(header_end, None)]),
            in_file: (None, 0),
            last: None,
            failed: false,
        })
    }

    /// Writes the frame's row. Numbers are written in Rust's shortest round-trip form, so
    /// equal runs give byte-identical files. After a failed write nothing more is written.
    pub fn record(
        &mut self,
        frame: &SwarmFrame,
        monitor: &SwarmMonitor,
    ) -> Result<(), WriteFailed> {
        if self.failed {
            return Ok(());
        }
        columns::row(frame, monitor, &mut self.values);
        self.line.clear();
        for (k, v) in self.values.iter().enumerate() {
            if k > 0 {
                self.line.push(',');
            }
            let _ = write!(self.line, "{v}");
        }
        self.line.push('\n');
        if let Err(e) = self.writer.write_all(self.line.as_bytes()) {
            self.failed = true;
            let when = When::Tick {
                tick: frame.tick,
                t: frame.t,
            };
            return Err(WriteFailed::new(&self.path, when, &e));
        }
        self.produced += self.line.len() as u64;
        self.last = Some((frame.tick, frame.t));
        self.pending.push_back((self.produced, self.last));
        self.settle();
        Ok(())
    }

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

    /// Flushes the file (once more after a failure: closing another file may have freed room)
    /// and says what it holds; a part row at the end of a truncated file is cut off, so that
    /// what is left is a CSV file whose every row is whole. The error is a failure of this
    /// flush (the first one was told at its tick).
    pub fn close(mut self, after_tick: Option<u64>) -> (Kept, Option<WriteFailed>) {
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
