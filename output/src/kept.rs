//! What a run's output files hold once it has ended: each complete, cut short after a tick, or
//! not written. The console says it when a file could not be written (a full disk), and
//! `summary.json` always does (`outputs`).

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use serde::Serialize;

/// A file of the run that could not be written: which, when and why.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {} {}", path.display(), when)]
pub struct WriteFailed {
    pub path: PathBuf,
    pub when: When,
    #[source]
    pub source: io::Error,
}

/// When a write failed: while recording a tick, or while closing the file after the last.
#[derive(Debug, Clone, Copy)]
pub enum When {
    Tick { tick: u64, t: f64 },
    Closing { after_tick: Option<u64> },
}

impl fmt::Display for When {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            When::Tick { tick, t } => write!(f, "at tick {tick} (t = {t:.3} s)"),
            When::Closing {
                after_tick: Some(k),
            } => write!(f, "while closing it after tick {k}"),
            When::Closing { after_tick: None } => write!(f, "while closing it"),
        }
    }
}

impl WriteFailed {
    /// The failure of `path`, from whatever error the writer gave: its I/O error, so that the
    /// message ends with the system's own words (`No space left on device (os error 28)`).
    pub fn new(path: &Path, when: When, e: &(dyn std::error::Error + 'static)) -> Self {
        Self {
            path: path.to_path_buf(),
            when,
            source: io_cause(e),
        }
    }

    /// The headline: the file, the tick and the system's error.
    pub fn headline(&self) -> String {
        format!("{self}: {}", self.source)
    }
}

/// A file written tick by tick: where it is, whether a write has failed (then nothing more is
/// written, and it is cut at its close) and the last tick it took.
#[derive(Debug)]
pub struct TickFile {
    pub path: PathBuf,
    pub failed: bool,
    pub last: Option<(u64, f64)>,
}

impl TickFile {
    pub fn new(path: PathBuf) -> Self {
        Self {
            path,
            failed: false,
            last: None,
        }
    }

    /// Takes the outcome of writing tick `tick` (at `t` s): a failure names the file and the
    /// tick, and nothing more is to be written.
    pub fn took(
        &mut self,
        tick: u64,
        t: f64,
        written: anyhow::Result<()>,
    ) -> Result<(), WriteFailed> {
        match written {
            Ok(()) => {
                self.last = Some((tick, t));
                Ok(())
            }
            Err(e) => {
                self.failed = true;
                Err(WriteFailed::new(
                    &self.path,
                    When::Tick { tick, t },
                    e.as_ref(),
                ))
            }
        }
    }
}

/// The I/O error at the root of `e` (a copy: the chain only lends it), or `e` itself.
fn io_cause(e: &(dyn std::error::Error + 'static)) -> io::Error {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cause {
        if let Some(io) = c.downcast_ref::<io::Error>() {
            return match io.raw_os_error() {
                Some(code) => io::Error::from_raw_os_error(code),
                None => io::Error::new(io.kind(), io.to_string()),
            };
        }
        cause = c.source();
    }
    io::Error::other(e.to_string())
}

/// How much of an output file is there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// Every tick the run recorded, and the file closed as it should be.
    Complete,
    /// Cut short: it holds the ticks up to `last_tick` (see `detail`).
    Truncated,
    /// Nothing of it was written.
    NotWritten,
}

/// What one output file holds.
#[derive(Debug, Clone, Serialize)]
pub struct Kept {
    /// `timeseries.csv`, `run.mcap` or `plots`.
    pub file: &'static str,
    pub state: State,
    /// The last tick it holds whole (`None`: none).
    pub last_tick: Option<u64>,
    /// Its simulated time, s.
    pub last_t: Option<f64>,
    /// What that means for a reader of the file.
    pub detail: String,
}

impl Kept {
    pub fn new(
        file: &'static str,
        state: State,
        last: Option<(u64, f64)>,
        detail: impl Into<String>,
    ) -> Self {
        Self {
            file,
            state,
            last_tick: last.map(|(k, _)| k),
            last_t: last.map(|(_, t)| t),
            detail: detail.into(),
        }
    }
}

impl fmt::Display for Kept {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let state = match self.state {
            State::Complete => "complete",
            State::Truncated => "truncated",
            State::NotWritten => "not written",
        };
        write!(f, "{}: {state}: {}", self.file, self.detail)
    }
}

/// ` up to tick 480 (t = 0.480 s)`, or `` for none.
pub fn up_to(last: Option<(u64, f64)>) -> String {
    last.map_or_else(String::new, |(k, t)| {
        format!(" up to tick {k} (t = {t:.3} s)")
    })
}

/// A run that stopped because one of its files could not be written: the failure, and what
/// each file holds (the swarm was stopped at that tick; `summary.json` says the same).
#[derive(Debug)]
pub struct OutputFailed {
    pub failed: WriteFailed,
    pub kept: Vec<Kept>,
    /// What became of `summary.json`.
    pub summary: String,
    pub dir: PathBuf,
}

// No `source`: the headline already ends with the I/O error, and a source would print it twice
// in the one line the CLI makes of the error chain.
impl std::error::Error for OutputFailed {}

impl fmt::Display for OutputFailed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}\nthe swarm was stopped there; what is kept in {}:",
            self.failed.headline(),
            self.dir.display()
        )?;
        for k in &self.kept {
            write!(f, "\n  {k}")?;
        }
        write!(f, "\n  summary.json: {}", self.summary)
    }
}
